//! The 41 error flags of the robot state, in wire order.
//!
//! The state carries two `bool[41]` arrays: `errors` (what is wrong now) and
//! `reflex_reason` (what stopped the last motion; libfranka's
//! `last_motion_errors`). Their order is `enum class Error` in
//! libfranka-common's `error.h` (e6aa0fc lines 8-50, unchanged through
//! version 8); the names are that header's `getErrorName()` strings, which
//! libfranka prints. libfranka's `franka::Errors` declares its fields in
//! another order and spells a few differently (`tau_j_range_violation`,
//! `cartesian_position_motion_generator_invalid_frame`): only this order is
//! the wire's.

use core::fmt;

/// Number of error flags in each array.
pub const ERROR_FLAG_COUNT: usize = 41;

/// One error flag; its discriminant is its index in the state's arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ErrorFlag {
    /// `joint_position_limits_violation` (index 0).
    JointPositionLimitsViolation,
    /// `cartesian_position_limits_violation` (index 1).
    CartesianPositionLimitsViolation,
    /// `self_collision_avoidance_violation` (index 2).
    SelfcollisionAvoidanceViolation,
    /// `joint_velocity_violation` (index 3).
    JointVelocityViolation,
    /// `cartesian_velocity_violation` (index 4).
    CartesianVelocityViolation,
    /// `force_control_safety_violation` (index 5).
    ForceControlSafetyViolation,
    /// `joint_reflex` (index 6).
    JointReflex,
    /// `cartesian_reflex` (index 7).
    CartesianReflex,
    /// `max_goal_pose_deviation_violation` (index 8).
    MaxGoalPoseDeviationViolation,
    /// `max_path_pose_deviation_violation` (index 9).
    MaxPathPoseDeviationViolation,
    /// `cartesian_velocity_profile_safety_violation` (index 10).
    CartesianVelocityProfileSafetyViolation,
    /// `joint_position_motion_generator_start_pose_invalid` (index 11).
    JointPositionMotionGeneratorStartPoseInvalid,
    /// `joint_motion_generator_position_limits_violation` (index 12).
    JointMotionGeneratorPositionLimitsViolation,
    /// `joint_motion_generator_velocity_limits_violation` (index 13).
    JointMotionGeneratorVelocityLimitsViolation,
    /// `joint_motion_generator_velocity_discontinuity` (index 14).
    JointMotionGeneratorVelocityDiscontinuity,
    /// `joint_motion_generator_acceleration_discontinuity` (index 15).
    JointMotionGeneratorAccelerationDiscontinuity,
    /// `cartesian_position_motion_generator_start_pose_invalid` (index 16).
    CartesianPositionMotionGeneratorStartPoseInvalid,
    /// `cartesian_motion_generator_elbow_limit_violation` (index 17).
    CartesianMotionGeneratorElbowLimitViolation,
    /// `cartesian_motion_generator_velocity_limits_violation` (index 18).
    CartesianMotionGeneratorVelocityLimitsViolation,
    /// `cartesian_motion_generator_velocity_discontinuity` (index 19).
    CartesianMotionGeneratorVelocityDiscontinuity,
    /// `cartesian_motion_generator_acceleration_discontinuity` (index 20).
    CartesianMotionGeneratorAccelerationDiscontinuity,
    /// `cartesian_motion_generator_elbow_sign_inconsistent` (index 21).
    CartesianMotionGeneratorElbowSignInconsistent,
    /// `cartesian_motion_generator_start_elbow_invalid` (index 22).
    CartesianMotionGeneratorStartElbowInvalid,
    /// `force_controller_desired_force_tolerance_violation` (index 23).
    ForceControllerDesiredForceToleranceViolation,
    /// `start_elbow_sign_inconsistent` (index 24).
    StartElbowSignInconsistent,
    /// `communication_constraints_violation` (index 25).
    CommunicationConstraintsViolation,
    /// `power_limit_violation` (index 26).
    PowerLimitViolation,
    /// `cartesian_motion_generator_joint_position_limits_violation` (index 27).
    CartesianMotionGeneratorJointPositionLimitsViolation,
    /// `cartesian_motion_generator_joint_velocity_limits_violation` (index 28).
    CartesianMotionGeneratorJointVelocityLimitsViolation,
    /// `cartesian_motion_generator_joint_velocity_discontinuity` (index 29).
    CartesianMotionGeneratorJointVelocityDiscontinuity,
    /// `cartesian_motion_generator_joint_acceleration_discontinuity` (index 30).
    CartesianMotionGeneratorJointAccelerationDiscontinuity,
    /// `cartesian_position_motion_generator_invalid_frame_flag` (index 31).
    CartesianPositionMotionGeneratorInvalidFrame,
    /// `controller_torque_discontinuity` (index 32).
    ControllerTorqueDiscontinuity,
    /// `joint_p2p_insufficient_torque_for_planning` (index 33).
    JointP2PInsufficientTorqueForPlanning,
    /// `tau_J_range_violation` (index 34).
    TauJRangeViolation,
    /// `instability_detected` (index 35).
    InstabilityDetection,
    /// `joint_move_in_wrong_direction` (index 36).
    JointMoveInWrongDirection,
    /// `cartesian_spline_motion_generator_violation` (index 37).
    CartesianSplineViolation,
    /// `joint_via_motion_generator_planning_joint_limit_violation` (index 38).
    JointViaPlanLimitViolation,
    /// `base_acceleration_initialization_timeout` (index 39).
    BaseAccelerationInitializationTimeout,
    /// `base_acceleration_invalid_reading` (index 40).
    BaseAccelerationInvalidReading,
}

impl ErrorFlag {
    /// Every flag in wire order: `ALL[i]` is the flag at index `i`.
    pub const ALL: [ErrorFlag; ERROR_FLAG_COUNT] = [
        ErrorFlag::JointPositionLimitsViolation,
        ErrorFlag::CartesianPositionLimitsViolation,
        ErrorFlag::SelfcollisionAvoidanceViolation,
        ErrorFlag::JointVelocityViolation,
        ErrorFlag::CartesianVelocityViolation,
        ErrorFlag::ForceControlSafetyViolation,
        ErrorFlag::JointReflex,
        ErrorFlag::CartesianReflex,
        ErrorFlag::MaxGoalPoseDeviationViolation,
        ErrorFlag::MaxPathPoseDeviationViolation,
        ErrorFlag::CartesianVelocityProfileSafetyViolation,
        ErrorFlag::JointPositionMotionGeneratorStartPoseInvalid,
        ErrorFlag::JointMotionGeneratorPositionLimitsViolation,
        ErrorFlag::JointMotionGeneratorVelocityLimitsViolation,
        ErrorFlag::JointMotionGeneratorVelocityDiscontinuity,
        ErrorFlag::JointMotionGeneratorAccelerationDiscontinuity,
        ErrorFlag::CartesianPositionMotionGeneratorStartPoseInvalid,
        ErrorFlag::CartesianMotionGeneratorElbowLimitViolation,
        ErrorFlag::CartesianMotionGeneratorVelocityLimitsViolation,
        ErrorFlag::CartesianMotionGeneratorVelocityDiscontinuity,
        ErrorFlag::CartesianMotionGeneratorAccelerationDiscontinuity,
        ErrorFlag::CartesianMotionGeneratorElbowSignInconsistent,
        ErrorFlag::CartesianMotionGeneratorStartElbowInvalid,
        ErrorFlag::ForceControllerDesiredForceToleranceViolation,
        ErrorFlag::StartElbowSignInconsistent,
        ErrorFlag::CommunicationConstraintsViolation,
        ErrorFlag::PowerLimitViolation,
        ErrorFlag::CartesianMotionGeneratorJointPositionLimitsViolation,
        ErrorFlag::CartesianMotionGeneratorJointVelocityLimitsViolation,
        ErrorFlag::CartesianMotionGeneratorJointVelocityDiscontinuity,
        ErrorFlag::CartesianMotionGeneratorJointAccelerationDiscontinuity,
        ErrorFlag::CartesianPositionMotionGeneratorInvalidFrame,
        ErrorFlag::ControllerTorqueDiscontinuity,
        ErrorFlag::JointP2PInsufficientTorqueForPlanning,
        ErrorFlag::TauJRangeViolation,
        ErrorFlag::InstabilityDetection,
        ErrorFlag::JointMoveInWrongDirection,
        ErrorFlag::CartesianSplineViolation,
        ErrorFlag::JointViaPlanLimitViolation,
        ErrorFlag::BaseAccelerationInitializationTimeout,
        ErrorFlag::BaseAccelerationInvalidReading,
    ];

    /// Index of the flag in the state's `errors` and `reflex_reason`.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The flag at `index`, if any.
    pub fn from_index(index: usize) -> Option<Self> {
        Self::ALL.get(index).copied()
    }

    /// libfranka's name for the flag (`getErrorName()` in `error.h`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::JointPositionLimitsViolation => "joint_position_limits_violation",
            Self::CartesianPositionLimitsViolation => "cartesian_position_limits_violation",
            Self::SelfcollisionAvoidanceViolation => "self_collision_avoidance_violation",
            Self::JointVelocityViolation => "joint_velocity_violation",
            Self::CartesianVelocityViolation => "cartesian_velocity_violation",
            Self::ForceControlSafetyViolation => "force_control_safety_violation",
            Self::JointReflex => "joint_reflex",
            Self::CartesianReflex => "cartesian_reflex",
            Self::MaxGoalPoseDeviationViolation => "max_goal_pose_deviation_violation",
            Self::MaxPathPoseDeviationViolation => "max_path_pose_deviation_violation",
            Self::CartesianVelocityProfileSafetyViolation => {
                "cartesian_velocity_profile_safety_violation"
            }
            Self::JointPositionMotionGeneratorStartPoseInvalid => {
                "joint_position_motion_generator_start_pose_invalid"
            }
            Self::JointMotionGeneratorPositionLimitsViolation => {
                "joint_motion_generator_position_limits_violation"
            }
            Self::JointMotionGeneratorVelocityLimitsViolation => {
                "joint_motion_generator_velocity_limits_violation"
            }
            Self::JointMotionGeneratorVelocityDiscontinuity => {
                "joint_motion_generator_velocity_discontinuity"
            }
            Self::JointMotionGeneratorAccelerationDiscontinuity => {
                "joint_motion_generator_acceleration_discontinuity"
            }
            Self::CartesianPositionMotionGeneratorStartPoseInvalid => {
                "cartesian_position_motion_generator_start_pose_invalid"
            }
            Self::CartesianMotionGeneratorElbowLimitViolation => {
                "cartesian_motion_generator_elbow_limit_violation"
            }
            Self::CartesianMotionGeneratorVelocityLimitsViolation => {
                "cartesian_motion_generator_velocity_limits_violation"
            }
            Self::CartesianMotionGeneratorVelocityDiscontinuity => {
                "cartesian_motion_generator_velocity_discontinuity"
            }
            Self::CartesianMotionGeneratorAccelerationDiscontinuity => {
                "cartesian_motion_generator_acceleration_discontinuity"
            }
            Self::CartesianMotionGeneratorElbowSignInconsistent => {
                "cartesian_motion_generator_elbow_sign_inconsistent"
            }
            Self::CartesianMotionGeneratorStartElbowInvalid => {
                "cartesian_motion_generator_start_elbow_invalid"
            }
            Self::ForceControllerDesiredForceToleranceViolation => {
                "force_controller_desired_force_tolerance_violation"
            }
            Self::StartElbowSignInconsistent => "start_elbow_sign_inconsistent",
            Self::CommunicationConstraintsViolation => "communication_constraints_violation",
            Self::PowerLimitViolation => "power_limit_violation",
            Self::CartesianMotionGeneratorJointPositionLimitsViolation => {
                "cartesian_motion_generator_joint_position_limits_violation"
            }
            Self::CartesianMotionGeneratorJointVelocityLimitsViolation => {
                "cartesian_motion_generator_joint_velocity_limits_violation"
            }
            Self::CartesianMotionGeneratorJointVelocityDiscontinuity => {
                "cartesian_motion_generator_joint_velocity_discontinuity"
            }
            Self::CartesianMotionGeneratorJointAccelerationDiscontinuity => {
                "cartesian_motion_generator_joint_acceleration_discontinuity"
            }
            Self::CartesianPositionMotionGeneratorInvalidFrame => {
                "cartesian_position_motion_generator_invalid_frame_flag"
            }
            Self::ControllerTorqueDiscontinuity => "controller_torque_discontinuity",
            Self::JointP2PInsufficientTorqueForPlanning => {
                "joint_p2p_insufficient_torque_for_planning"
            }
            Self::TauJRangeViolation => "tau_J_range_violation",
            Self::InstabilityDetection => "instability_detected",
            Self::JointMoveInWrongDirection => "joint_move_in_wrong_direction",
            Self::CartesianSplineViolation => "cartesian_spline_motion_generator_violation",
            Self::JointViaPlanLimitViolation => {
                "joint_via_motion_generator_planning_joint_limit_violation"
            }
            Self::BaseAccelerationInitializationTimeout => {
                "base_acceleration_initialization_timeout"
            }
            Self::BaseAccelerationInvalidReading => "base_acceleration_invalid_reading",
        }
    }
}

impl fmt::Display for ErrorFlag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One of the state's 41-flag arrays (`errors` or `reflex_reason`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ErrorFlags(pub [bool; ERROR_FLAG_COUNT]);

impl Default for ErrorFlags {
    // Arrays this long have no derived Default.
    fn default() -> Self {
        Self::NONE
    }
}

impl ErrorFlags {
    /// No flag set.
    pub const NONE: Self = Self([false; ERROR_FLAG_COUNT]);

    /// Whether `flag` is set.
    pub const fn is_set(&self, flag: ErrorFlag) -> bool {
        self.0[flag.index()]
    }

    /// Sets or clears `flag` (the fake robot raises errors this way).
    pub fn set(&mut self, flag: ErrorFlag, value: bool) {
        self.0[flag.index()] = value;
    }

    /// `self` with `flag` set.
    #[must_use]
    pub const fn with(mut self, flag: ErrorFlag) -> Self {
        self.0[flag.index()] = true;
        self
    }

    /// Whether any flag is set.
    pub fn any(&self) -> bool {
        self.0.iter().any(|&b| b)
    }

    /// The number of flags set.
    pub fn count(&self) -> usize {
        self.0.iter().filter(|&&b| b).count()
    }

    /// The set flags, in wire order.
    pub fn iter(&self) -> impl Iterator<Item = ErrorFlag> + '_ {
        ErrorFlag::ALL.into_iter().filter(move |&f| self.is_set(f))
    }

    /// The names of the set flags, in wire order, without allocating.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.iter().map(ErrorFlag::name)
    }
}

impl fmt::Display for ErrorFlags {
    /// The set flags as libfranka prints them: `["a", "b"]`, `[]` if none.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (i, name) in self.names().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "\"{name}\"")?;
        }
        f.write_str("]")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::format;

    #[test]
    fn order_matches_error_h() {
        // error.h (e6aa0fc): the enum's first entry is on line 9, so
        // index = line - 9.
        assert_eq!(ErrorFlag::ALL.len(), 41);
        for (i, flag) in ErrorFlag::ALL.iter().enumerate() {
            assert_eq!(flag.index(), i);
            assert_eq!(ErrorFlag::from_index(i), Some(*flag));
        }
        assert_eq!(ErrorFlag::from_index(41), None);
        // Line 34: the reflex after 20 missed commands.
        assert_eq!(ErrorFlag::CommunicationConstraintsViolation.index(), 25);
        assert_eq!(
            ErrorFlag::CommunicationConstraintsViolation.name(),
            "communication_constraints_violation"
        );
        assert_eq!(ErrorFlag::JointPositionLimitsViolation.index(), 0);
        assert_eq!(ErrorFlag::BaseAccelerationInvalidReading.index(), 40);
        assert_eq!(
            ErrorFlag::TauJRangeViolation.name(),
            "tau_J_range_violation"
        );
    }

    #[test]
    fn names_are_unique() {
        for a in ErrorFlag::ALL {
            for b in ErrorFlag::ALL {
                assert!(a == b || a.name() != b.name());
            }
        }
    }

    #[test]
    fn set_flags_are_named_in_order() {
        let flags = ErrorFlags::NONE
            .with(ErrorFlag::PowerLimitViolation)
            .with(ErrorFlag::JointReflex);
        assert!(flags.any());
        assert_eq!(flags.count(), 2);
        let mut names = flags.names();
        assert_eq!(names.next(), Some("joint_reflex"));
        assert_eq!(names.next(), Some("power_limit_violation"));
        assert_eq!(names.next(), None);
        assert_eq!(
            format!("{flags}"),
            "[\"joint_reflex\", \"power_limit_violation\"]"
        );
        assert_eq!(format!("{}", ErrorFlags::NONE), "[]");
        assert!(!ErrorFlags::default().any());
    }
}
