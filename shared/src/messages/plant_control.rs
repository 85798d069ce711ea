//! Requests to the simulated plant (`plant-sim`): camera frames on demand
//! and fault injection for the multi-process tests. A real robot has no such
//! service; the controller's iceoryx2 backend sends only `Recover` on it
//! (its `RobotBackend::recover`), where a real arm's link has a recovery
//! command of its own.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{MessageError, Validate, check_finite64, check_known, wire_enum};

wire_enum! {
    /// What the plant is asked to do.
    pub enum PlantControlKind {
        /// Publish a camera frame now.
        RequestFrame = 0,
        /// Publish no robot state for `count` cycles.
        DropStateMessages = 1,
        /// Publish the next camera frames `value` seconds late.
        DelayFrames = 2,
        /// Add joint-position noise of `value` radians (standard deviation).
        SensorNoise = 3,
        /// Ignore torque commands for `count` cycles (as if they were lost).
        IgnoreCommands = 4,
        /// Clear the robot's errors (libfranka's automatic error recovery).
        Recover = 5,
        /// Stop the plant process cleanly.
        Shutdown = 6,
        /// Apply each torque command `count` cycles after it came (a
        /// delayed link; 0 ends the delay).
        DelayCommands = 7,
        /// A reflex: the arm stops with `cartesian_reflex`, as a collision
        /// would stop it; at once for `value` 0, else the first time the
        /// external force passes `value` newtons (mid-cut).
        TriggerReflex = 8,
        /// For `count` cycles, also send a malformed robot-state datagram
        /// each cycle (truncated, over-long or with an unknown mode byte;
        /// the FCI link only).
        CorruptStates = 9,
    }
}

/// One request to the plant.
///
/// 24 bytes ([`PlantControl::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::PlantControl")]
pub struct PlantControl {
    /// A count (cycles) for the kinds that take one.
    pub count: u64,
    /// A value (seconds or radians) for the kinds that take one.
    pub value: f64,
    /// [`PlantControlKind`] value; read with [`PlantControl::kind`].
    pub kind: u8,
}

impl PlantControl {
    /// `size_of::<PlantControl>()`.
    pub const SIZE_BYTES: usize = 24;

    /// A request of `kind` with a count and a value.
    pub const fn new(kind: PlantControlKind, count: u64, value: f64) -> Self {
        Self {
            count,
            value,
            kind: kind.to_u8(),
        }
    }

    /// The kind, if known.
    pub const fn kind(&self) -> Option<PlantControlKind> {
        PlantControlKind::from_u8(self.kind)
    }
}

impl Validate for PlantControl {
    fn validate(&self) -> Result<(), MessageError> {
        check_known("kind", self.kind, self.kind().is_some())?;
        check_finite64("value", &[self.value])
    }
}

const _: () = assert!(core::mem::size_of::<PlantControl>() == PlantControl::SIZE_BYTES);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{decode_message, encode};

    #[test]
    fn round_trip_and_validation() {
        let m = PlantControl::new(PlantControlKind::IgnoreCommands, 20, 0.0);
        let mut buf = [0u8; 64];
        let bytes = encode(&m, &mut buf).expect("fits");
        let back: PlantControl = decode_message(bytes).expect("valid");
        assert_eq!(back, m);
        assert_eq!(back.kind(), Some(PlantControlKind::IgnoreCommands));
        let bad = PlantControl { kind: 99, ..m };
        assert!(bad.validate().is_err());
        let nan = PlantControl {
            value: f64::NAN,
            ..m
        };
        assert!(nan.validate().is_err());
    }
}
