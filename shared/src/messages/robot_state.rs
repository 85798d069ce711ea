//! Robot state published every control cycle (a libfranka `RobotState` subset).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{
    IDENTITY_POSE, MessageError, Validate, check_bits, check_finite64, check_known, check_pose,
    check_range32, wire_enum,
};
use crate::limits::DOF;

wire_enum! {
    /// What the robot is doing, as libfranka reports it (subset).
    pub enum RobotMode {
        /// Powered, brakes open, no motion running.
        Idle = 0,
        /// A control loop is commanding the robot.
        Move = 1,
        /// A safety reflex stopped the robot; needs error recovery.
        Reflex = 2,
        /// Commands stopped arriving in time; needs error recovery.
        CommunicationError = 3,
        /// A joint reached its position limit; needs error recovery.
        JointLimitError = 4,
        /// The user-stop button is pressed.
        UserStopped = 5,
    }
}

impl RobotMode {
    /// True for modes that stop motion until recovery or release.
    pub const fn is_error(self) -> bool {
        !matches!(self, RobotMode::Idle | RobotMode::Move)
    }
}

/// Bits of [`RobotState::error_flags`] (a subset of libfranka's `Errors`).
pub mod robot_errors {
    /// A joint position limit was violated.
    pub const JOINT_LIMIT: u32 = 1 << 0;
    /// A joint velocity limit was violated.
    pub const JOINT_VELOCITY_LIMIT: u32 = 1 << 1;
    /// A commanded or measured torque left the allowed range.
    pub const TORQUE_LIMIT: u32 = 1 << 2;
    /// Commands missed their deadline too often (communication constraints).
    pub const COMMUNICATION: u32 = 1 << 3;
    /// A joint-space collision reflex triggered.
    pub const JOINT_REFLEX: u32 = 1 << 4;
    /// A Cartesian collision reflex triggered (e.g. too much contact force).
    pub const CARTESIAN_REFLEX: u32 = 1 << 5;
    /// The commanded motion would have made the arm hit itself.
    pub const SELF_COLLISION: u32 = 1 << 6;
    /// The robot's power limit was exceeded.
    pub const POWER_LIMIT: u32 = 1 << 7;
    /// Any other of the robot's errors (a real arm has 41; the robot's own
    /// log and Desk name it).
    pub const OTHER: u32 = 1 << 8;
    /// Each bit with libfranka's name for it, for messages.
    pub const NAMES: [(u32, &str); 9] = [
        (JOINT_LIMIT, "joint_position_limits_violation"),
        (JOINT_VELOCITY_LIMIT, "joint_velocity_violation"),
        (TORQUE_LIMIT, "tau_j_range_violation"),
        (COMMUNICATION, "communication_constraints_violation"),
        (JOINT_REFLEX, "joint_reflex"),
        (CARTESIAN_REFLEX, "cartesian_reflex"),
        (SELF_COLLISION, "self_collision_avoidance_violation"),
        (POWER_LIMIT, "power_limit_violation"),
        (OTHER, "another robot error"),
    ];

    /// The names of the bits set in `flags`.
    pub fn names(flags: u32) -> impl Iterator<Item = &'static str> {
        NAMES
            .into_iter()
            .filter(move |(bit, _)| flags & bit != 0)
            .map(|(_, name)| name)
    }

    /// Every defined bit; others are rejected by validation.
    pub const ALL: u32 = JOINT_LIMIT
        | JOINT_VELOCITY_LIMIT
        | TORQUE_LIMIT
        | COMMUNICATION
        | JOINT_REFLEX
        | CARTESIAN_REFLEX
        | SELF_COLLISION
        | POWER_LIMIT
        | OTHER;
}

/// Measured robot state for one control cycle, robot to controller.
///
/// 432 bytes ([`RobotState::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::RobotState")]
pub struct RobotState {
    /// Measured joint positions, rad.
    pub q_rad: [f64; DOF],
    /// Measured joint velocities, rad/s.
    pub dq_rad_s: [f64; DOF],
    /// Measured link-side joint torques, Nm.
    pub tau_j_nm: [f64; DOF],
    /// Last commanded joint torques, Nm.
    pub tau_j_d_nm: [f64; DOF],
    /// End-effector pose in the base frame, column-major 4x4.
    pub o_t_ee: [f64; 16],
    /// Estimated external wrench on the end effector, base frame:
    /// force x, y, z in N, then torque x, y, z in Nm.
    pub o_f_ext_hat_k: [f64; 6],
    /// Robot time of this sample, s.
    pub time_s: f64,
    /// Increments every cycle; a [`super::TorqueCommand`] echoes it.
    pub sequence: u64,
    /// [`RobotMode`] value; read with [`RobotState::robot_mode`].
    pub robot_mode: u8,
    /// Bit set of [`robot_errors`] active now.
    pub error_flags: u32,
    /// Fraction of the last 100 commands that arrived in time, in `[0, 1]`.
    pub control_command_success_rate: f32,
}

impl RobotState {
    /// `size_of::<RobotState>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 432;

    /// The robot mode, or `None` for a value no variant has.
    pub const fn robot_mode(&self) -> Option<RobotMode> {
        RobotMode::from_u8(self.robot_mode)
    }

    /// Stores `mode`.
    pub fn set_robot_mode(&mut self, mode: RobotMode) {
        self.robot_mode = mode.to_u8();
    }

    /// True when every bit of `flags` (from [`robot_errors`]) is set.
    pub const fn has_error(&self, flags: u32) -> bool {
        self.error_flags & flags == flags
    }

    /// True when any error bit is set.
    pub const fn has_errors(&self) -> bool {
        self.error_flags != 0
    }
}

const _: () = assert!(core::mem::size_of::<RobotState>() == RobotState::SIZE_BYTES);

/// At rest, idle, identity pose, perfect command rate.
impl Default for RobotState {
    fn default() -> Self {
        Self {
            q_rad: [0.0; DOF],
            dq_rad_s: [0.0; DOF],
            tau_j_nm: [0.0; DOF],
            tau_j_d_nm: [0.0; DOF],
            o_t_ee: IDENTITY_POSE,
            o_f_ext_hat_k: [0.0; 6],
            time_s: 0.0,
            sequence: 0,
            robot_mode: RobotMode::Idle.to_u8(),
            error_flags: 0,
            control_command_success_rate: 1.0,
        }
    }
}

impl Validate for RobotState {
    fn validate(&self) -> Result<(), MessageError> {
        check_finite64("q_rad", &self.q_rad)?;
        check_finite64("dq_rad_s", &self.dq_rad_s)?;
        check_finite64("tau_j_nm", &self.tau_j_nm)?;
        check_finite64("tau_j_d_nm", &self.tau_j_d_nm)?;
        check_pose("o_t_ee", &self.o_t_ee)?;
        check_finite64("o_f_ext_hat_k", &self.o_f_ext_hat_k)?;
        check_finite64("time_s", &[self.time_s])?;
        check_known("robot_mode", self.robot_mode, self.robot_mode().is_some())?;
        check_bits("error_flags", self.error_flags, robot_errors::ALL)?;
        check_range32(
            "control_command_success_rate",
            self.control_command_success_rate,
            0.0,
            1.0,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RobotState {
        let mut s = RobotState {
            q_rad: crate::limits::Q_HOME_RAD,
            dq_rad_s: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7],
            tau_j_nm: [1.0, 2.0, 3.0, 4.0, 0.5, 0.6, 0.7],
            tau_j_d_nm: [1.1, 2.1, 3.1, 4.1, 0.51, 0.61, 0.71],
            o_t_ee: IDENTITY_POSE,
            o_f_ext_hat_k: [0.0, 0.0, -4.5, 0.01, 0.02, 0.0],
            time_s: 12.345,
            sequence: 987_654_321,
            error_flags: robot_errors::CARTESIAN_REFLEX,
            control_command_success_rate: 0.97,
            ..RobotState::default()
        };
        s.o_t_ee[12] = 0.4; // translation x
        s.set_robot_mode(RobotMode::Reflex);
        s
    }

    #[test]
    fn postcard_round_trip() {
        let s = sample();
        let mut buf = [0u8; 2 * RobotState::SIZE_BYTES];
        let bytes = postcard::to_slice(&s, &mut buf).expect("buffer large enough");
        let back: RobotState = postcard::from_bytes(bytes).expect("valid encoding");
        assert_eq!(back, s);
        assert_eq!(back.validate(), Ok(()));
    }

    #[test]
    fn accessors() {
        let s = sample();
        assert_eq!(s.robot_mode(), Some(RobotMode::Reflex));
        assert!(s.robot_mode().is_some_and(RobotMode::is_error));
        assert!(!RobotMode::Move.is_error());
        assert!(s.has_errors());
        assert!(s.has_error(robot_errors::CARTESIAN_REFLEX));
        assert!(!s.has_error(robot_errors::CARTESIAN_REFLEX | robot_errors::JOINT_LIMIT));
        assert!(!RobotState::default().has_errors());
        assert_eq!(RobotState::default().validate(), Ok(()));
    }

    #[test]
    fn validation_errors() {
        let mut s = sample();
        s.robot_mode = 6;
        assert_eq!(s.robot_mode(), None);
        assert_eq!(
            s.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "robot_mode",
                value: 6
            })
        );

        let mut s = sample();
        s.error_flags |= 1 << 31;
        assert_eq!(
            s.validate(),
            Err(MessageError::UnknownFlagBits {
                field: "error_flags",
                bits: 1 << 31
            })
        );

        let mut s = sample();
        s.dq_rad_s[6] = f64::NAN;
        assert_eq!(
            s.validate(),
            Err(MessageError::NonFinite { field: "dq_rad_s" })
        );

        let mut s = sample();
        s.o_t_ee[3] = 0.1;
        assert_eq!(
            s.validate(),
            Err(MessageError::NotHomogeneous { field: "o_t_ee" })
        );

        let mut s = sample();
        s.control_command_success_rate = 1.5;
        assert_eq!(
            s.validate(),
            Err(MessageError::OutOfRange {
                field: "control_command_success_rate"
            })
        );
    }

    #[test]
    fn layout() {
        assert_eq!(core::mem::align_of::<RobotState>(), 8);
        assert_eq!(core::mem::offset_of!(RobotState, o_t_ee), 4 * DOF * 8);
        assert_eq!(core::mem::offset_of!(RobotState, sequence), 408);
        assert_eq!(core::mem::offset_of!(RobotState, robot_mode), 416);
        assert_eq!(core::mem::offset_of!(RobotState, error_flags), 420);
        // SAFETY: `type_name` has no preconditions; it is unsafe only to
        // remind implementors that names must match across processes.
        assert_eq!(
            unsafe { <RobotState as ZeroCopySend>::type_name() },
            "robochop::RobotState"
        );
    }
}
