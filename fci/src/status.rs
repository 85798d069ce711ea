//! The status byte the robot answers each TCP request with.
//!
//! Each command has its own status enum in `service_types.h`, and version 6
//! inserted "rejected/preempted due to activated safety functions" values in
//! the middle of several of them, shifting the later codes. So the variants
//! here are the union over versions 5 to 8, and the codes come from the
//! version's tables in [`ProtocolVersion`]: a status that a version lacks
//! cannot be encoded in it.

use crate::error::WireError;
use crate::header::Command;
use crate::version::ProtocolVersion;
use crate::wire::{code_in, value_in};

mod sealed {
    pub trait Sealed {}
}

/// A status enum carried in a [`StatusReply`](crate::tcp::StatusReply):
/// which commands it answers and its code table per version.
///
/// Sealed: the statuses are the protocol's, not extensible.
pub trait ReplyStatus: sealed::Sealed + Copy + PartialEq + core::fmt::Debug + 'static {
    /// Name of the reply for error messages.
    const REPLY_NAME: &'static str;

    /// Whether a reply to `command` carries this status type.
    fn answers(command: Command) -> bool;

    /// The statuses of `version` in code order.
    fn table(version: ProtocolVersion) -> &'static [Self];

    /// Whether this is a final "it worked" status.
    fn is_success(self) -> bool;

    /// The wire code in `version`, or [`WireError::NotInVersion`] for a
    /// status added later.
    fn code(self, version: ProtocolVersion) -> Result<u8, WireError> {
        code_in(Self::table(version), self)
            .and_then(|c| u8::try_from(c).ok())
            .ok_or(WireError::NotInVersion {
                item: "status (safety-function statuses exist from version 6)",
                version: version.number(),
            })
    }

    /// The status with wire code `code` in `version`.
    fn from_code(version: ProtocolVersion, code: u8) -> Result<Self, WireError> {
        value_in(Self::table(version), u32::from(code)).ok_or(WireError::UnknownValue {
            field: "status",
            value: u32::from(code),
            version: version.number(),
        })
    }
}

/// The status of a Connect reply (`Connect::Status`; the same in all
/// versions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ConnectStatus {
    /// Connected; the reply's version is the robot's, equal to the client's.
    Success,
    /// The client's version is not the robot's; the reply carries the
    /// robot's version.
    IncompatibleLibraryVersion,
}

/// The status of a Move reply (`Move::Status`). A Move is answered twice:
/// `MotionStarted` once it runs, then a final status when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MoveStatus {
    /// The motion finished as commanded (`motion_generation_finished`).
    Success,
    /// The motion is running; the final reply follows later.
    MotionStarted,
    /// Another motion or a StopMove ended it.
    Preempted,
    /// Ended because a safety function activated (version 6 on).
    PreemptedDueToActivatedSafetyFunctions,
    /// Refused because a safety function is active (version 6 on).
    CommandRejectedDueToActivatedSafetyFunctions,
    /// Refused in the robot's current mode (not idle, reflex, ...).
    CommandNotPossibleRejected,
    /// Refused: the motion would start at a singular pose.
    StartAtSingularPoseRejected,
    /// Refused: a request field is out of range.
    InvalidArgumentRejected,
    /// Ended by a reflex (collision, limit, communication loss, ...); the
    /// state's errors say which.
    ReflexAborted,
    /// Ended by the user stop.
    EmergencyAborted,
    /// Ended because the commanded values were invalid.
    InputErrorAborted,
    /// Ended for another reason.
    Aborted,
}

/// The status of a StopMove reply (`StopMove::Status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopMoveStatus {
    /// The motion was stopped.
    Success,
    /// Refused in the robot's current mode.
    CommandNotPossibleRejected,
    /// Refused because a safety function is active (version 6 on).
    CommandRejectedDueToActivatedSafetyFunctions,
    /// Ended by the user stop.
    EmergencyAborted,
    /// Ended by a reflex.
    ReflexAborted,
    /// Ended for another reason.
    Aborted,
}

/// The status of a reply to a setter (SetCollisionBehavior, SetLoad,
/// SetJointImpedance, ...: `GetterSetterCommandBase::Status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SetterStatus {
    /// The setting was applied.
    Success,
    /// Refused in the robot's current mode (for example during a motion).
    CommandNotPossibleRejected,
    /// Refused: a value is out of range.
    InvalidArgumentRejected,
    /// Refused because a safety function is active (version 6 on).
    CommandRejectedDueToActivatedSafetyFunctions,
}

/// The status of an AutomaticErrorRecovery reply
/// (`AutomaticErrorRecovery::Status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AutomaticErrorRecoveryStatus {
    /// The errors were cleared; the robot is idle again.
    Success,
    /// Refused in the robot's current mode.
    CommandNotPossibleRejected,
    /// Refused because a safety function is active (version 6 on).
    CommandRejectedDueToActivatedSafetyFunctions,
    /// The error needs manual recovery (at the robot's Desk).
    ManualErrorRecoveryRequiredRejected,
    /// Ended by a reflex.
    ReflexAborted,
    /// Ended by the user stop.
    EmergencyAborted,
    /// Ended for another reason.
    Aborted,
}

impl sealed::Sealed for MoveStatus {}
impl sealed::Sealed for StopMoveStatus {}
impl sealed::Sealed for SetterStatus {}
impl sealed::Sealed for AutomaticErrorRecoveryStatus {}

impl ReplyStatus for MoveStatus {
    const REPLY_NAME: &'static str = "Move reply";

    fn answers(command: Command) -> bool {
        command == Command::Move
    }

    fn table(version: ProtocolVersion) -> &'static [Self] {
        version.move_statuses()
    }

    fn is_success(self) -> bool {
        self == Self::Success
    }
}

impl ReplyStatus for StopMoveStatus {
    const REPLY_NAME: &'static str = "Stop Move reply";

    fn answers(command: Command) -> bool {
        command == Command::StopMove
    }

    fn table(version: ProtocolVersion) -> &'static [Self] {
        version.stop_move_statuses()
    }

    fn is_success(self) -> bool {
        self == Self::Success
    }
}

impl ReplyStatus for SetterStatus {
    const REPLY_NAME: &'static str = "setter reply";

    fn answers(command: Command) -> bool {
        // GetCartesianLimit shares the status enum but its reply carries
        // more than a status, so it is not a plain status reply.
        matches!(
            command,
            Command::SetCollisionBehavior
                | Command::SetJointImpedance
                | Command::SetCartesianImpedance
                | Command::SetGuidingMode
                | Command::SetEeToK
                | Command::SetNeToEe
                | Command::SetLoad
                | Command::SetFilters
        )
    }

    fn table(version: ProtocolVersion) -> &'static [Self] {
        version.setter_statuses()
    }

    fn is_success(self) -> bool {
        self == Self::Success
    }
}

impl ReplyStatus for AutomaticErrorRecoveryStatus {
    const REPLY_NAME: &'static str = "Automatic Error Recovery reply";

    fn answers(command: Command) -> bool {
        command == Command::AutomaticErrorRecovery
    }

    fn table(version: ProtocolVersion) -> &'static [Self] {
        version.automatic_error_recovery_statuses()
    }

    fn is_success(self) -> bool {
        self == Self::Success
    }
}

impl ConnectStatus {
    /// The wire code (the same in all versions).
    pub fn code(self) -> u8 {
        match self {
            Self::Success => 0,
            Self::IncompatibleLibraryVersion => 1,
        }
    }

    /// The status with wire code `code`.
    pub fn from_code(version: ProtocolVersion, code: u8) -> Result<Self, WireError> {
        match code {
            0 => Ok(Self::Success),
            1 => Ok(Self::IncompatibleLibraryVersion),
            _ => Err(WireError::UnknownValue {
                field: "status",
                value: u32::from(code),
                version: version.number(),
            }),
        }
    }
}
