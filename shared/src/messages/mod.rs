//! Cross-process message payloads.
//!
//! Every payload is `#[repr(C)]`, `Copy`, fixed size and pointer-free, so it
//! can live in iceoryx2 shared memory (`ZeroCopySend`) and be logged with
//! postcard (see [`crate::codec`]). Units are in field names, frames too
//! (`o_` = robot base, `board_` = cutting-board frame, `_px` = image pixels);
//! poses are column-major 4x4 homogeneous transforms as `[f64; 16]`.
//!
//! Enumerations and booleans are stored as plain integers with typed
//! accessors: another process can write any byte into shared memory, and an
//! out-of-range Rust enum or `bool` would be undefined behaviour. A reader
//! gets `None` from an accessor for an unknown value, and [`Validate`]
//! rejects the whole message.

mod bridge_health;
mod detections;
mod frame_header;
mod health;
mod plant_control;
mod robot_state;
mod skill;
mod torque_command;

pub use bridge_health::{BridgeHealth, BridgeSide};
pub use detections::{
    DetectedObject, Detections, MAX_CONTOUR_POINTS, MAX_OBJECTS, fold_axis_angle,
};
pub use frame_header::{FrameHeader, PixelFormat};
pub use health::{ControllerHealth, RtMode, health_flags};
pub use plant_control::{PlantControl, PlantControlKind};
pub use robot_state::{RobotMode, RobotState, robot_errors};
pub use skill::{SkillFailure, SkillKind, SkillRequest, SkillState, SkillStatus};
pub use torque_command::TorqueCommand;

/// The identity pose, column-major: the neutral value for pose fields.
pub const IDENTITY_POSE: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, //
    0.0, 1.0, 0.0, 0.0, //
    0.0, 0.0, 1.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
];

/// Why a message is not acceptable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    /// A floating-point field holds NaN or an infinity.
    #[error("{field} is not finite")]
    NonFinite {
        /// Offending field.
        field: &'static str,
    },
    /// An enumeration field holds a value no variant has.
    #[error("{field} = {value} is not a known value")]
    UnknownDiscriminant {
        /// Offending field (or enumeration name for `TryFrom` conversions).
        field: &'static str,
        /// The stored value.
        value: u8,
    },
    /// A boolean flag holds something other than 0 or 1.
    #[error("{field} = {value} is not a flag (0 or 1)")]
    InvalidFlag {
        /// Offending field.
        field: &'static str,
        /// The stored value.
        value: u8,
    },
    /// A bit set holds bits that have no meaning.
    #[error("{field} has unknown bits {bits:#x}")]
    UnknownFlagBits {
        /// Offending field.
        field: &'static str,
        /// The unknown bits alone.
        bits: u32,
    },
    /// A value is outside its documented domain.
    #[error("{field} is out of range")]
    OutOfRange {
        /// Offending field.
        field: &'static str,
    },
    /// Two fields contradict each other.
    #[error("{field}: {why}")]
    Inconsistent {
        /// Offending field.
        field: &'static str,
        /// What is contradictory.
        why: &'static str,
    },
    /// A bounded list's stored length exceeds its capacity (corrupt memory).
    #[error("{field} claims {len} items, capacity is {capacity}")]
    TooManyItems {
        /// Offending field.
        field: &'static str,
        /// Stored length.
        len: u32,
        /// Capacity.
        capacity: u32,
    },
    /// A pose's bottom row is not `0 0 0 1`.
    #[error("{field} is not a homogeneous transform")]
    NotHomogeneous {
        /// Offending field.
        field: &'static str,
    },
    /// A frame has a zero width, height or stride.
    #[error("frame has a zero dimension")]
    ZeroFrameSize,
    /// A frame's row stride is shorter than one row of pixels.
    #[error("stride of {stride_bytes} B is shorter than a row of {row_bytes} B")]
    StrideTooSmall {
        /// Stored stride.
        stride_bytes: u32,
        /// Bytes one row of pixels needs.
        row_bytes: u64,
    },
    /// A frame's row stride is not a whole number of pixels, so rows would
    /// start misaligned for multi-byte pixels.
    #[error("stride of {stride_bytes} B is not a multiple of {bytes_per_pixel} B pixels")]
    StrideMisaligned {
        /// Stored stride.
        stride_bytes: u32,
        /// Pixel size.
        bytes_per_pixel: u32,
    },
    /// A frame's pixel payload is shorter than its header says.
    #[error("payload of {len} B is shorter than the {expected} B the header describes")]
    PayloadTooShort {
        /// Payload length.
        len: u64,
        /// Bytes the header requires.
        expected: u64,
    },
}

/// Self-check of a message that arrived from another process or from bytes.
///
/// Checks what the type system cannot: enumeration and flag values, finite
/// floats, documented ranges, list lengths and cross-field consistency. Call
/// it on anything read from shared memory; [`crate::codec::decode_message`]
/// calls it after decoding.
pub trait Validate {
    /// `Ok` when every field is meaningful.
    fn validate(&self) -> Result<(), MessageError>;
}

/// Declares a `#[repr(u8)]` enumeration that messages store as its `u8`
/// value, with `from_u8`/`to_u8`, `TryFrom<u8>` and `From<Self> for u8`.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u8)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value, )+
        }

        impl $name {
            /// Every variant, in wire-value order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The value stored in messages.
            pub const fn to_u8(self) -> u8 {
                self as u8
            }

            /// The variant stored as `value`, if there is one.
            pub const fn from_u8(value: u8) -> Option<Self> {
                match value {
                    $( $value => Some($name::$variant), )+
                    _ => None,
                }
            }
        }

        impl From<$name> for u8 {
            fn from(v: $name) -> u8 {
                v as u8
            }
        }

        impl TryFrom<u8> for $name {
            type Error = $crate::messages::MessageError;

            fn try_from(value: u8) -> Result<Self, Self::Error> {
                Self::from_u8(value).ok_or($crate::messages::MessageError::UnknownDiscriminant {
                    field: stringify!($name),
                    value,
                })
            }
        }
    };
}
pub(crate) use wire_enum;

/// Reads a `u8` flag: anything non-zero is set (validation rejects values other than 0 and 1).
pub(crate) const fn flag(value: u8) -> bool {
    value != 0
}

pub(crate) fn check_flag(field: &'static str, value: u8) -> Result<(), MessageError> {
    if value <= 1 {
        Ok(())
    } else {
        Err(MessageError::InvalidFlag { field, value })
    }
}

pub(crate) fn check_known(field: &'static str, value: u8, known: bool) -> Result<(), MessageError> {
    if known {
        Ok(())
    } else {
        Err(MessageError::UnknownDiscriminant { field, value })
    }
}

pub(crate) fn check_bits(field: &'static str, bits: u32, known: u32) -> Result<(), MessageError> {
    let unknown = bits & !known;
    if unknown == 0 {
        Ok(())
    } else {
        Err(MessageError::UnknownFlagBits {
            field,
            bits: unknown,
        })
    }
}

pub(crate) fn check_finite64(field: &'static str, values: &[f64]) -> Result<(), MessageError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(MessageError::NonFinite { field })
    }
}

pub(crate) fn check_finite32(field: &'static str, values: &[f32]) -> Result<(), MessageError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(MessageError::NonFinite { field })
    }
}

/// Finite and inside `[lo, hi]`.
pub(crate) fn check_range32(
    field: &'static str,
    value: f32,
    lo: f32,
    hi: f32,
) -> Result<(), MessageError> {
    check_finite32(field, &[value])?;
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(MessageError::OutOfRange { field })
    }
}

/// Finite and `>= 0`.
pub(crate) fn check_non_negative32(field: &'static str, value: f32) -> Result<(), MessageError> {
    check_range32(field, value, 0.0, f32::MAX)
}

/// Finite, with the exact `0 0 0 1` bottom row of a homogeneous transform
/// (column-major: elements 3, 7, 11, 15). Producers write those constants,
/// so an exact comparison is right and catches garbage cheaply.
pub(crate) fn check_pose(field: &'static str, pose: &[f64; 16]) -> Result<(), MessageError> {
    check_finite64(field, pose)?;
    if pose[3] == 0.0 && pose[7] == 0.0 && pose[11] == 0.0 && pose[15] == 1.0 {
        Ok(())
    } else {
        Err(MessageError::NotHomogeneous { field })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    wire_enum! {
        /// Test enumeration.
        pub enum Probe {
            /// First.
            A = 0,
            /// Second, with a gap before it.
            B = 5,
        }
    }

    #[test]
    fn wire_enum_conversions() {
        assert_eq!(Probe::ALL, &[Probe::A, Probe::B]);
        assert_eq!(Probe::from_u8(5), Some(Probe::B));
        assert_eq!(Probe::from_u8(1), None);
        assert_eq!(u8::from(Probe::B), 5);
        assert_eq!(Probe::B.to_u8(), 5);
        assert_eq!(Probe::try_from(0), Ok(Probe::A));
        assert_eq!(
            Probe::try_from(2),
            Err(MessageError::UnknownDiscriminant {
                field: "Probe",
                value: 2
            })
        );
    }

    #[test]
    fn checks() {
        assert!(check_flag("f", 1).is_ok());
        assert_eq!(
            check_flag("f", 2),
            Err(MessageError::InvalidFlag {
                field: "f",
                value: 2
            })
        );
        assert_eq!(
            check_bits("b", 0b1011, 0b0011),
            Err(MessageError::UnknownFlagBits {
                field: "b",
                bits: 0b1000
            })
        );
        assert!(check_bits("b", 0b0010, 0b0011).is_ok());
        assert!(check_finite64("x", &[1.0, f64::NAN]).is_err());
        assert!(check_finite32("x", &[f32::NEG_INFINITY]).is_err());
        assert!(check_range32("r", 1.0, 0.0, 1.0).is_ok());
        assert_eq!(
            check_range32("r", 1.01, 0.0, 1.0),
            Err(MessageError::OutOfRange { field: "r" })
        );
        assert!(check_non_negative32("n", -0.1).is_err());
        assert!(check_pose("p", &IDENTITY_POSE).is_ok());
        let mut p = IDENTITY_POSE;
        p[15] = 0.5;
        assert_eq!(
            check_pose("p", &p),
            Err(MessageError::NotHomogeneous { field: "p" })
        );
        p = IDENTITY_POSE;
        p[12] = f64::INFINITY; // translation x
        assert_eq!(
            check_pose("p", &p),
            Err(MessageError::NonFinite { field: "p" })
        );
    }
}
