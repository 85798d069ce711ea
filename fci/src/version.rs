//! The protocol version, and everything that differs between versions.
//!
//! The robot refuses a Connect whose version is not its own, so a client
//! speaks exactly one version per session. The Panda's last system release
//! speaks version 5 (libfranka 0.9); the FR3 speaks 6 (libfranka 0.10 to
//! 0.13.2), 7 (0.13.3) or 8 (0.14 on). Every per-version difference lives
//! in this one type, as data, so that adding a version is adding tables:
//!
//! | | 5 | 6 | 7 | 8 |
//! |---|---|---|---|---|
//! | `GetCartesianLimit`, `SetFilters` | yes | - | - | - |
//! | `GetRobotModel` | - | - | - | yes |
//! | "due to activated safety functions" statuses | - | yes | yes | yes |
//! | motion generator mode `None` | - | - | yes | yes |
//! | `torque_command_finished`, RobotCommand bytes | -, 370 | -, 370 | yes, 371 | yes, 371 |
//!
//! The robot state is 2373 bytes in all four.
//!
//! Sources (libfranka-common, `include/research_interface/robot/`):
//! version 5 is master `e6aa0fc` (libfranka 0.9.2's submodule); 6 is
//! `ea26b89` (libfranka 0.10.0) and `5adeec6` (0.13.2); 7 is `dd768c8`
//! (0.13.3); 8 is `3242028` (branch `PRCUN-2589-urdf-string-to-libfranka`,
//! the first commit with `kVersion = 8`).

use core::fmt;

use crate::error::WireError;
use crate::header::Command;
use crate::modes::{MotionGeneratorMode, MoveMotionGeneratorMode};
use crate::status::{AutomaticErrorRecoveryStatus, MoveStatus, SetterStatus, StopMoveStatus};
use crate::wire::{code_in, value_in};

/// An FCI protocol version (`kVersion` in `service_types.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub enum ProtocolVersion {
    /// Version 5: the Panda, system version 4.2.1 on; libfranka 0.9.
    #[default]
    V5,
    /// Version 6: FR3 system 5.2 on; libfranka 0.10 to 0.13.2.
    V6,
    /// Version 7: FR3 system 5.5 on; libfranka 0.13.3.
    V7,
    /// Version 8: FR3 system 5.7 on; libfranka 0.14 on.
    V8,
}

// Command codes are positions in these lists (`enum class Command`,
// service_types.h e6aa0fc lines 20-35; 3242028 lines 22-36).
const COMMANDS_V5: [Command; 14] = [
    Command::Connect,
    Command::Move,
    Command::StopMove,
    Command::GetCartesianLimit,
    Command::SetCollisionBehavior,
    Command::SetJointImpedance,
    Command::SetCartesianImpedance,
    Command::SetGuidingMode,
    Command::SetEeToK,
    Command::SetNeToEe,
    Command::SetLoad,
    Command::SetFilters,
    Command::AutomaticErrorRecovery,
    Command::LoadModelLibrary,
];
const COMMANDS_V6: [Command; 12] = [
    Command::Connect,
    Command::Move,
    Command::StopMove,
    Command::SetCollisionBehavior,
    Command::SetJointImpedance,
    Command::SetCartesianImpedance,
    Command::SetGuidingMode,
    Command::SetEeToK,
    Command::SetNeToEe,
    Command::SetLoad,
    Command::AutomaticErrorRecovery,
    Command::LoadModelLibrary,
];
const COMMANDS_V8: [Command; 13] = [
    Command::Connect,
    Command::Move,
    Command::StopMove,
    Command::SetCollisionBehavior,
    Command::SetJointImpedance,
    Command::SetCartesianImpedance,
    Command::SetGuidingMode,
    Command::SetEeToK,
    Command::SetNeToEe,
    Command::SetLoad,
    Command::AutomaticErrorRecovery,
    Command::LoadModelLibrary,
    Command::GetRobotModel,
];

// Move::Status: e6aa0fc service_types.h lines 137-148; from version 6 two
// safety statuses sit after kPreempted (3242028 lines 209-222).
const MOVE_STATUSES_V5: [MoveStatus; 10] = [
    MoveStatus::Success,
    MoveStatus::MotionStarted,
    MoveStatus::Preempted,
    MoveStatus::CommandNotPossibleRejected,
    MoveStatus::StartAtSingularPoseRejected,
    MoveStatus::InvalidArgumentRejected,
    MoveStatus::ReflexAborted,
    MoveStatus::EmergencyAborted,
    MoveStatus::InputErrorAborted,
    MoveStatus::Aborted,
];
const MOVE_STATUSES_V6: [MoveStatus; 12] = [
    MoveStatus::Success,
    MoveStatus::MotionStarted,
    MoveStatus::Preempted,
    MoveStatus::PreemptedDueToActivatedSafetyFunctions,
    MoveStatus::CommandRejectedDueToActivatedSafetyFunctions,
    MoveStatus::CommandNotPossibleRejected,
    MoveStatus::StartAtSingularPoseRejected,
    MoveStatus::InvalidArgumentRejected,
    MoveStatus::ReflexAborted,
    MoveStatus::EmergencyAborted,
    MoveStatus::InputErrorAborted,
    MoveStatus::Aborted,
];

// StopMove::Status: e6aa0fc lines 175-183; 3242028 lines 317-326.
const STOP_MOVE_STATUSES_V5: [StopMoveStatus; 5] = [
    StopMoveStatus::Success,
    StopMoveStatus::CommandNotPossibleRejected,
    StopMoveStatus::EmergencyAborted,
    StopMoveStatus::ReflexAborted,
    StopMoveStatus::Aborted,
];
const STOP_MOVE_STATUSES_V6: [StopMoveStatus; 6] = [
    StopMoveStatus::Success,
    StopMoveStatus::CommandNotPossibleRejected,
    StopMoveStatus::CommandRejectedDueToActivatedSafetyFunctions,
    StopMoveStatus::EmergencyAborted,
    StopMoveStatus::ReflexAborted,
    StopMoveStatus::Aborted,
];

// GetterSetterCommandBase::Status: e6aa0fc line 103; from version 6 the
// safety status is appended (3242028 lines 169-174), so codes 0-2 stay.
const SETTER_STATUSES_V5: [SetterStatus; 3] = [
    SetterStatus::Success,
    SetterStatus::CommandNotPossibleRejected,
    SetterStatus::InvalidArgumentRejected,
];
const SETTER_STATUSES_V6: [SetterStatus; 4] = [
    SetterStatus::Success,
    SetterStatus::CommandNotPossibleRejected,
    SetterStatus::InvalidArgumentRejected,
    SetterStatus::CommandRejectedDueToActivatedSafetyFunctions,
];

// AutomaticErrorRecovery::Status: e6aa0fc lines 322-332; 3242028 419-430.
const RECOVERY_STATUSES_V5: [AutomaticErrorRecoveryStatus; 6] = [
    AutomaticErrorRecoveryStatus::Success,
    AutomaticErrorRecoveryStatus::CommandNotPossibleRejected,
    AutomaticErrorRecoveryStatus::ManualErrorRecoveryRequiredRejected,
    AutomaticErrorRecoveryStatus::ReflexAborted,
    AutomaticErrorRecoveryStatus::EmergencyAborted,
    AutomaticErrorRecoveryStatus::Aborted,
];
const RECOVERY_STATUSES_V6: [AutomaticErrorRecoveryStatus; 7] = [
    AutomaticErrorRecoveryStatus::Success,
    AutomaticErrorRecoveryStatus::CommandNotPossibleRejected,
    AutomaticErrorRecoveryStatus::CommandRejectedDueToActivatedSafetyFunctions,
    AutomaticErrorRecoveryStatus::ManualErrorRecoveryRequiredRejected,
    AutomaticErrorRecoveryStatus::ReflexAborted,
    AutomaticErrorRecoveryStatus::EmergencyAborted,
    AutomaticErrorRecoveryStatus::Aborted,
];

// rbk_types.h MotionGeneratorMode: e6aa0fc lines 13-19; kNone appended in
// dd768c8 (version 7).
const STATE_MG_MODES_V5: [MotionGeneratorMode; 5] = [
    MotionGeneratorMode::Idle,
    MotionGeneratorMode::JointPosition,
    MotionGeneratorMode::JointVelocity,
    MotionGeneratorMode::CartesianPosition,
    MotionGeneratorMode::CartesianVelocity,
];
const STATE_MG_MODES_V7: [MotionGeneratorMode; 6] = [
    MotionGeneratorMode::Idle,
    MotionGeneratorMode::JointPosition,
    MotionGeneratorMode::JointVelocity,
    MotionGeneratorMode::CartesianPosition,
    MotionGeneratorMode::CartesianVelocity,
    MotionGeneratorMode::None,
];

// service_types.h Move::MotionGeneratorMode: e6aa0fc lines 130-135; kNone
// appended in dd768c8 (version 7).
const MOVE_MG_MODES_V5: [MoveMotionGeneratorMode; 4] = [
    MoveMotionGeneratorMode::JointPosition,
    MoveMotionGeneratorMode::JointVelocity,
    MoveMotionGeneratorMode::CartesianPosition,
    MoveMotionGeneratorMode::CartesianVelocity,
];
const MOVE_MG_MODES_V7: [MoveMotionGeneratorMode; 5] = [
    MoveMotionGeneratorMode::JointPosition,
    MoveMotionGeneratorMode::JointVelocity,
    MoveMotionGeneratorMode::CartesianPosition,
    MoveMotionGeneratorMode::CartesianVelocity,
    MoveMotionGeneratorMode::None,
];

impl ProtocolVersion {
    /// Every supported version, oldest first.
    pub const ALL: [Self; 4] = [Self::V5, Self::V6, Self::V7, Self::V8];

    /// The version number sent in Connect (`kVersion`).
    pub const fn number(self) -> u16 {
        match self {
            Self::V5 => 5,
            Self::V6 => 6,
            Self::V7 => 7,
            Self::V8 => 8,
        }
    }

    /// The version with number `number`, or
    /// [`WireError::UnsupportedVersion`].
    pub const fn from_number(number: u16) -> Result<Self, WireError> {
        match number {
            5 => Ok(Self::V5),
            6 => Ok(Self::V6),
            7 => Ok(Self::V7),
            8 => Ok(Self::V8),
            version => Err(WireError::UnsupportedVersion { version }),
        }
    }

    /// `Ok` if the peer's version number `remote` is this one, else
    /// [`WireError::VersionMismatch`] naming both.
    pub const fn check_peer(self, remote: u16) -> Result<(), WireError> {
        if remote == self.number() {
            Ok(())
        } else {
            Err(WireError::VersionMismatch {
                local: self.number(),
                remote,
            })
        }
    }

    /// The commands of this version in code order.
    pub const fn commands(self) -> &'static [Command] {
        match self {
            Self::V5 => &COMMANDS_V5,
            Self::V6 | Self::V7 => &COMMANDS_V6,
            Self::V8 => &COMMANDS_V8,
        }
    }

    /// Whether `command` exists in this version.
    pub fn has_command(self, command: Command) -> bool {
        code_in(self.commands(), command).is_some()
    }

    /// The header code of `command` in this version, or
    /// [`WireError::NotInVersion`].
    pub fn command_code(self, command: Command) -> Result<u32, WireError> {
        code_in(self.commands(), command)
            .and_then(|c| u32::try_from(c).ok())
            .ok_or(WireError::NotInVersion {
                item: command.name(),
                version: self.number(),
            })
    }

    /// The command with header code `code` in this version, or
    /// [`WireError::UnknownCommand`].
    pub fn command_from_code(self, code: u32) -> Result<Command, WireError> {
        value_in(self.commands(), code).ok_or(WireError::UnknownCommand {
            code,
            version: self.number(),
        })
    }

    /// Whether the "due to activated safety functions" statuses exist
    /// (version 6 on).
    pub const fn has_safety_statuses(self) -> bool {
        !matches!(self, Self::V5)
    }

    /// Whether motion generator mode `None` exists (version 7 on).
    pub const fn has_motion_generator_none(self) -> bool {
        matches!(self, Self::V7 | Self::V8)
    }

    /// Whether the robot command carries `torque_command_finished`
    /// (version 7 on).
    pub const fn has_torque_command_finished(self) -> bool {
        matches!(self, Self::V7 | Self::V8)
    }

    /// Size of the UDP robot state: 2373 bytes in every supported version.
    pub const fn robot_state_size(self) -> usize {
        crate::robot_state::RobotState::SIZE_BYTES
    }

    /// Size of the UDP robot command: 370 bytes, 371 from version 7 (the
    /// `torque_command_finished` byte).
    pub const fn robot_command_size(self) -> usize {
        if self.has_torque_command_finished() {
            371
        } else {
            370
        }
    }

    pub(crate) fn move_statuses(self) -> &'static [MoveStatus] {
        if self.has_safety_statuses() {
            &MOVE_STATUSES_V6
        } else {
            &MOVE_STATUSES_V5
        }
    }

    pub(crate) fn stop_move_statuses(self) -> &'static [StopMoveStatus] {
        if self.has_safety_statuses() {
            &STOP_MOVE_STATUSES_V6
        } else {
            &STOP_MOVE_STATUSES_V5
        }
    }

    pub(crate) fn setter_statuses(self) -> &'static [SetterStatus] {
        if self.has_safety_statuses() {
            &SETTER_STATUSES_V6
        } else {
            &SETTER_STATUSES_V5
        }
    }

    pub(crate) fn automatic_error_recovery_statuses(
        self,
    ) -> &'static [AutomaticErrorRecoveryStatus] {
        if self.has_safety_statuses() {
            &RECOVERY_STATUSES_V6
        } else {
            &RECOVERY_STATUSES_V5
        }
    }

    pub(crate) fn state_motion_generator_modes(self) -> &'static [MotionGeneratorMode] {
        if self.has_motion_generator_none() {
            &STATE_MG_MODES_V7
        } else {
            &STATE_MG_MODES_V5
        }
    }

    pub(crate) fn move_motion_generator_modes(self) -> &'static [MoveMotionGeneratorMode] {
        if self.has_motion_generator_none() {
            &MOVE_MG_MODES_V7
        } else {
            &MOVE_MG_MODES_V5
        }
    }
}

impl TryFrom<u16> for ProtocolVersion {
    type Error = WireError;

    fn try_from(number: u16) -> Result<Self, WireError> {
        Self::from_number(number)
    }
}

impl From<ProtocolVersion> for u16 {
    fn from(version: ProtocolVersion) -> u16 {
        version.number()
    }
}

impl fmt::Display for ProtocolVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FCI protocol version {}", self.number())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v5_command_codes_match_service_types_h() {
        // service_types.h (e6aa0fc) lines 20-35: kConnect = 0 ... kLoadModelLibrary = 13.
        let v = ProtocolVersion::V5;
        let expected = [
            (Command::Connect, 0),
            (Command::Move, 1),
            (Command::StopMove, 2),
            (Command::GetCartesianLimit, 3),
            (Command::SetCollisionBehavior, 4),
            (Command::SetJointImpedance, 5),
            (Command::SetCartesianImpedance, 6),
            (Command::SetGuidingMode, 7),
            (Command::SetEeToK, 8),
            (Command::SetNeToEe, 9),
            (Command::SetLoad, 10),
            (Command::SetFilters, 11),
            (Command::AutomaticErrorRecovery, 12),
            (Command::LoadModelLibrary, 13),
        ];
        for (command, code) in expected {
            assert_eq!(v.command_code(command), Ok(code), "{command}");
            assert_eq!(v.command_from_code(code), Ok(command));
        }
        assert!(v.command_code(Command::GetRobotModel).is_err());
        assert_eq!(
            v.command_from_code(14),
            Err(WireError::UnknownCommand {
                code: 14,
                version: 5
            })
        );
    }

    #[test]
    fn later_versions_shift_codes_down() {
        // ea26b89 / dd768c8 / 3242028 service_types.h: no kGetCartesianLimit,
        // no kSetFilters; version 8 appends kGetRobotModel (3242028 line 35).
        for v in [
            ProtocolVersion::V6,
            ProtocolVersion::V7,
            ProtocolVersion::V8,
        ] {
            assert_eq!(v.command_code(Command::Move), Ok(1));
            assert_eq!(v.command_code(Command::SetCollisionBehavior), Ok(3));
            assert_eq!(v.command_code(Command::SetLoad), Ok(9));
            assert_eq!(v.command_code(Command::AutomaticErrorRecovery), Ok(10));
            assert_eq!(v.command_code(Command::LoadModelLibrary), Ok(11));
            assert!(!v.has_command(Command::GetCartesianLimit));
            assert!(!v.has_command(Command::SetFilters));
        }
        assert_eq!(
            ProtocolVersion::V8.command_code(Command::GetRobotModel),
            Ok(12)
        );
        assert!(!ProtocolVersion::V7.has_command(Command::GetRobotModel));
    }

    #[test]
    fn version_numbers_round_trip_and_mismatch_names_both() {
        for v in ProtocolVersion::ALL {
            assert_eq!(ProtocolVersion::try_from(v.number()), Ok(v));
            assert_eq!(v.check_peer(v.number()), Ok(()));
        }
        assert_eq!(ProtocolVersion::default(), ProtocolVersion::V5);
        assert_eq!(
            ProtocolVersion::from_number(4),
            Err(WireError::UnsupportedVersion { version: 4 })
        );
        assert_eq!(
            ProtocolVersion::V5.check_peer(8),
            Err(WireError::VersionMismatch {
                local: 5,
                remote: 8
            })
        );
    }

    #[test]
    fn status_codes_shift_from_version_6() {
        use crate::status::ReplyStatus;
        // e6aa0fc service_types.h lines 137-148 (v5) vs 3242028 lines 209-222.
        assert_eq!(MoveStatus::ReflexAborted.code(ProtocolVersion::V5), Ok(6));
        assert_eq!(MoveStatus::ReflexAborted.code(ProtocolVersion::V6), Ok(8));
        assert_eq!(MoveStatus::MotionStarted.code(ProtocolVersion::V8), Ok(1));
        assert!(
            MoveStatus::PreemptedDueToActivatedSafetyFunctions
                .code(ProtocolVersion::V5)
                .is_err()
        );
        assert_eq!(StopMoveStatus::Aborted.code(ProtocolVersion::V5), Ok(4));
        assert_eq!(StopMoveStatus::Aborted.code(ProtocolVersion::V7), Ok(5));
        assert_eq!(
            SetterStatus::InvalidArgumentRejected.code(ProtocolVersion::V8),
            Ok(2)
        );
        assert_eq!(
            AutomaticErrorRecoveryStatus::ManualErrorRecoveryRequiredRejected
                .code(ProtocolVersion::V5),
            Ok(2)
        );
        assert_eq!(
            AutomaticErrorRecoveryStatus::ManualErrorRecoveryRequiredRejected
                .code(ProtocolVersion::V6),
            Ok(3)
        );
    }

    #[test]
    fn robot_command_grows_in_version_7() {
        assert_eq!(ProtocolVersion::V5.robot_command_size(), 370);
        assert_eq!(ProtocolVersion::V6.robot_command_size(), 370);
        assert_eq!(ProtocolVersion::V7.robot_command_size(), 371);
        assert_eq!(ProtocolVersion::V8.robot_command_size(), 371);
        for v in ProtocolVersion::ALL {
            assert_eq!(v.robot_state_size(), 2373);
        }
    }
}
