//! The setters: requests that change a robot setting, each answered by a
//! [`SetterReply`](crate::tcp::SetterReply).
//!
//! The robot accepts them only while no motion runs
//! (`CommandNotPossibleRejected` otherwise). Matrices are column-major
//! 4x4 (`[f64; 16]`), inertia tensors column-major 3x3 (`[f64; 9]`), as in
//! the robot state. `SetFilters` exists in version 5 only; encoding it in a
//! later version is [`WireError::NotInVersion`].
//!
//! Layouts: `service_types.h` (e6aa0fc) lines 210-320.

use crate::error::WireError;
use crate::header::{Command, CommandHeader};
use crate::message::WireMessage;
use crate::tcp::{begin_decode_of, begin_encode};
use crate::version::ProtocolVersion;

const HEADER: usize = CommandHeader::SIZE_BYTES;

/// SetCollisionBehavior: the torque and force thresholds for contact
/// (lower) and collision (upper), separately while accelerating and at
/// nominal speed. 12 + 52 doubles = 428 bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetCollisionBehaviorRequest {
    /// The request's number.
    pub command_id: u32,
    /// Joint contact thresholds while accelerating, in Nm.
    pub lower_torque_thresholds_acceleration: [f64; 7],
    /// Joint collision thresholds while accelerating, in Nm.
    pub upper_torque_thresholds_acceleration: [f64; 7],
    /// Joint contact thresholds at nominal speed, in Nm.
    pub lower_torque_thresholds_nominal: [f64; 7],
    /// Joint collision thresholds at nominal speed, in Nm.
    pub upper_torque_thresholds_nominal: [f64; 7],
    /// Cartesian contact thresholds while accelerating (x, y, z, R, P, Y),
    /// in N and Nm.
    pub lower_force_thresholds_acceleration: [f64; 6],
    /// Cartesian collision thresholds while accelerating.
    pub upper_force_thresholds_acceleration: [f64; 6],
    /// Cartesian contact thresholds at nominal speed.
    pub lower_force_thresholds_nominal: [f64; 6],
    /// Cartesian collision thresholds at nominal speed.
    pub upper_force_thresholds_nominal: [f64; 6],
}

impl SetCollisionBehaviorRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = HEADER + (4 * 7 + 4 * 6) * 8;
}

impl WireMessage for SetCollisionBehaviorRequest {
    const NAME: &'static str = "Set Collision Behavior request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::SetCollisionBehavior,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.f64s(&self.lower_torque_thresholds_acceleration)?;
        w.f64s(&self.upper_torque_thresholds_acceleration)?;
        w.f64s(&self.lower_torque_thresholds_nominal)?;
        w.f64s(&self.upper_torque_thresholds_nominal)?;
        w.f64s(&self.lower_force_thresholds_acceleration)?;
        w.f64s(&self.upper_force_thresholds_acceleration)?;
        w.f64s(&self.lower_force_thresholds_nominal)?;
        w.f64s(&self.upper_force_thresholds_nominal)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::SetCollisionBehavior,
            Self::SIZE_BYTES,
        )?;
        Ok(Self {
            command_id,
            lower_torque_thresholds_acceleration: r.f64s()?,
            upper_torque_thresholds_acceleration: r.f64s()?,
            lower_torque_thresholds_nominal: r.f64s()?,
            upper_torque_thresholds_nominal: r.f64s()?,
            lower_force_thresholds_acceleration: r.f64s()?,
            upper_force_thresholds_acceleration: r.f64s()?,
            lower_force_thresholds_nominal: r.f64s()?,
            upper_force_thresholds_nominal: r.f64s()?,
        })
    }
}

simple_request!(
    /// SetJointImpedance: stiffness of the robot's joint impedance controller,
    /// `K_theta` in Nm/rad (68 bytes).
    SetJointImpedanceRequest,
    Command::SetJointImpedance,
    "Set Joint Impedance request",
    /// Joint stiffnesses (`K_theta`).
    k_theta: [f64; 7]
);

simple_request!(
    /// SetCartesianImpedance: stiffness of the robot's Cartesian impedance
    /// controller, `K_x` (x, y, z in N/m; R, P, Y in Nm/rad) (60 bytes).
    SetCartesianImpedanceRequest,
    Command::SetCartesianImpedance,
    "Set Cartesian Impedance request",
    /// Cartesian stiffnesses (`K_x`).
    k_x: [f64; 6]
);

/// SetGuidingMode: which Cartesian axes are free when guided by hand, and
/// whether the null space is (19 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SetGuidingModeRequest {
    /// The request's number.
    pub command_id: u32,
    /// Free axes: x, y, z, R, P, Y.
    pub guiding_mode: [bool; 6],
    /// Whether the elbow (null space) is free.
    pub nullspace: bool,
}

impl SetGuidingModeRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = HEADER + 7;
}

impl WireMessage for SetGuidingModeRequest {
    const NAME: &'static str = "Set Guiding Mode request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::SetGuidingMode,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.bools(&self.guiding_mode)?;
        w.bool(self.nullspace)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::SetGuidingMode,
            Self::SIZE_BYTES,
        )?;
        Ok(Self {
            command_id,
            guiding_mode: r.bools("guiding_mode")?,
            nullspace: r.bool("nullspace")?,
        })
    }
}

simple_request!(
    /// SetEEToK: the stiffness frame K relative to the end effector,
    /// `EE_T_K`, column-major 4x4 (140 bytes).
    SetEeToKRequest,
    Command::SetEeToK,
    "Set EE to K request",
    /// `EE_T_K`, column-major.
    ee_t_k: [f64; 16]
);

simple_request!(
    /// SetNEToEE: the end effector relative to the nominal end effector,
    /// `NE_T_EE`, column-major 4x4 (140 bytes).
    SetNeToEeRequest,
    Command::SetNeToEe,
    "Set NE to EE request",
    /// `NE_T_EE`, column-major.
    ne_t_ee: [f64; 16]
);

/// SetLoad: the payload beyond the configured hand (for the chopper: the
/// knife), as mass, centre of mass and inertia (116 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetLoadRequest {
    /// The request's number.
    pub command_id: u32,
    /// Mass in kg (`m_load`).
    pub m_load: f64,
    /// Centre of mass in the flange frame, in m (`F_x_Cload`).
    pub f_x_cload: [f64; 3],
    /// Inertia about the centre of mass, column-major 3x3, in kg m²
    /// (`I_load`).
    pub i_load: [f64; 9],
}

impl SetLoadRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = HEADER + (1 + 3 + 9) * 8;
}

impl WireMessage for SetLoadRequest {
    const NAME: &'static str = "Set Load request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::SetLoad,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.f64(self.m_load)?;
        w.f64s(&self.f_x_cload)?;
        w.f64s(&self.i_load)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::SetLoad,
            Self::SIZE_BYTES,
        )?;
        Ok(Self {
            command_id,
            m_load: r.f64()?,
            f_x_cload: r.f64s()?,
            i_load: r.f64s()?,
        })
    }
}

/// SetFilters: cutoff frequencies of the robot's command filters, in Hz
/// (52 bytes; version 5 only, removed in version 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetFiltersRequest {
    /// The request's number.
    pub command_id: u32,
    /// For commanded joint positions.
    pub joint_position_filter_frequency: f64,
    /// For commanded joint velocities.
    pub joint_velocity_filter_frequency: f64,
    /// For commanded Cartesian poses.
    pub cartesian_position_filter_frequency: f64,
    /// For commanded Cartesian velocities.
    pub cartesian_velocity_filter_frequency: f64,
    /// For commanded torques.
    pub controller_filter_frequency: f64,
}

impl SetFiltersRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = HEADER + 5 * 8;
}

impl WireMessage for SetFiltersRequest {
    const NAME: &'static str = "Set Filters request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::SetFilters,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.f64(self.joint_position_filter_frequency)?;
        w.f64(self.joint_velocity_filter_frequency)?;
        w.f64(self.cartesian_position_filter_frequency)?;
        w.f64(self.cartesian_velocity_filter_frequency)?;
        w.f64(self.controller_filter_frequency)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::SetFilters,
            Self::SIZE_BYTES,
        )?;
        Ok(Self {
            command_id,
            joint_position_filter_frequency: r.f64()?,
            joint_velocity_filter_frequency: r.f64()?,
            cartesian_position_filter_frequency: r.f64()?,
            cartesian_velocity_filter_frequency: r.f64()?,
            controller_filter_frequency: r.f64()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_service_types_h() {
        // service_types.h (e6aa0fc), 12-byte header plus the Request fields:
        assert_eq!(SetCollisionBehaviorRequest::SIZE_BYTES, 428); // lines 230-240: 4x7 + 4x6 doubles
        assert_eq!(SetJointImpedanceRequest::SIZE_BYTES, 68); // line 249
        assert_eq!(SetCartesianImpedanceRequest::SIZE_BYTES, 60); // line 258
        assert_eq!(SetGuidingModeRequest::SIZE_BYTES, 19); // lines 267-268
        assert_eq!(SetEeToKRequest::SIZE_BYTES, 140); // line 276
        assert_eq!(SetNeToEeRequest::SIZE_BYTES, 140); // line 284
        assert_eq!(SetLoadRequest::SIZE_BYTES, 116); // lines 295-297
        assert_eq!(SetFiltersRequest::SIZE_BYTES, 52); // lines 314-318
    }

    #[test]
    fn set_load_fields_in_header_order() {
        // service_types.h (e6aa0fc) lines 295-297: m_load, F_x_Cload[3], I_load[9].
        let request = SetLoadRequest {
            command_id: 2,
            m_load: 0.5,
            f_x_cload: [1.0, 2.0, 3.0],
            i_load: [4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0],
        };
        let mut buf = [0u8; 116];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(116));
        assert_eq!(&buf[..12], &[10, 0, 0, 0, 2, 0, 0, 0, 116, 0, 0, 0]);
        assert_eq!(&buf[12..20], &0.5f64.to_le_bytes());
        assert_eq!(&buf[20..28], &1.0f64.to_le_bytes());
        assert_eq!(&buf[36..44], &3.0f64.to_le_bytes(), "F_x_Cload[2]");
        assert_eq!(&buf[44..52], &4.0f64.to_le_bytes(), "I_load[0]");
        assert_eq!(&buf[108..116], &12.0f64.to_le_bytes());
        assert_eq!(
            SetLoadRequest::decode(ProtocolVersion::V5, &buf),
            Ok(request)
        );
    }

    #[test]
    fn collision_behavior_fields_in_header_order() {
        let mut request = SetCollisionBehaviorRequest {
            command_id: 1,
            lower_torque_thresholds_acceleration: [1.0; 7],
            upper_torque_thresholds_acceleration: [2.0; 7],
            lower_torque_thresholds_nominal: [3.0; 7],
            upper_torque_thresholds_nominal: [4.0; 7],
            lower_force_thresholds_acceleration: [5.0; 6],
            upper_force_thresholds_acceleration: [6.0; 6],
            lower_force_thresholds_nominal: [7.0; 6],
            upper_force_thresholds_nominal: [8.0; 6],
        };
        request.upper_force_thresholds_nominal[5] = 9.0;
        let mut buf = [0u8; 428];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(428));
        assert_eq!(buf[0], 4, "kSetCollisionBehavior in version 5");
        assert_eq!(&buf[12..20], &1.0f64.to_le_bytes());
        // The first Cartesian array follows 28 joint doubles.
        assert_eq!(&buf[12 + 28 * 8..12 + 29 * 8], &5.0f64.to_le_bytes());
        assert_eq!(&buf[420..428], &9.0f64.to_le_bytes());
        assert_eq!(
            SetCollisionBehaviorRequest::decode(ProtocolVersion::V5, &buf),
            Ok(request)
        );
        assert_eq!(request.encode(ProtocolVersion::V8, &mut buf), Ok(428));
        assert_eq!(buf[0], 3, "kSetCollisionBehavior from version 6");
    }

    #[test]
    fn set_filters_is_version_5_only() {
        let request = SetFiltersRequest {
            command_id: 1,
            joint_position_filter_frequency: 100.0,
            joint_velocity_filter_frequency: 100.0,
            cartesian_position_filter_frequency: 100.0,
            cartesian_velocity_filter_frequency: 100.0,
            controller_filter_frequency: 100.0,
        };
        let mut buf = [0u8; 52];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(52));
        assert_eq!(buf[0], 11);
        assert_eq!(
            request.encode(ProtocolVersion::V6, &mut buf),
            Err(WireError::NotInVersion {
                item: "Set Filters",
                version: 6
            })
        );
    }

    #[test]
    fn guiding_mode_refuses_a_bad_bool() {
        let request = SetGuidingModeRequest {
            command_id: 1,
            guiding_mode: [true, false, true, false, true, false],
            nullspace: true,
        };
        let mut buf = [0u8; 19];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(19));
        assert_eq!(&buf[12..], &[1, 0, 1, 0, 1, 0, 1]);
        buf[14] = 2;
        assert_eq!(
            SetGuidingModeRequest::decode(ProtocolVersion::V5, &buf),
            Err(WireError::BadBool {
                field: "guiding_mode",
                offset: 14,
                value: 2
            })
        );
    }
}
