//! The modes the robot reports in its state and a Move request asks for.
//!
//! The state's modes (`rbk_types.h`) and the Move request's modes
//! (`service_types.h`, `Move::`) are different enums on the wire: the
//! state's motion generator mode has `Idle` at 0, the request's has no idle
//! and starts at joint position; the state's are one byte, the request's
//! four. They are kept as separate types so one cannot be sent as the other.
//!
//! Which motion generator modes exist depends on the protocol version
//! (`None` from version 7); their codes are in [`ProtocolVersion`].

use crate::error::WireError;
use crate::version::ProtocolVersion;
use crate::wire::{code_in, value_in};

/// The motion generator running on the robot, as its state reports it
/// (`rbk_types.h` `MotionGeneratorMode`, one byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MotionGeneratorMode {
    /// No motion running (code 0).
    #[default]
    Idle,
    /// Joint positions commanded.
    JointPosition,
    /// Joint velocities commanded (also what a torque-controlled motion
    /// runs, with zero velocities).
    JointVelocity,
    /// Cartesian pose commanded.
    CartesianPosition,
    /// Cartesian velocity commanded.
    CartesianVelocity,
    /// Torque control with no motion generator (protocol version 7 on).
    None,
}

impl MotionGeneratorMode {
    /// The one-byte wire code in `version`, or [`WireError::NotInVersion`].
    pub fn code(self, version: ProtocolVersion) -> Result<u8, WireError> {
        code_in(version.state_motion_generator_modes(), self)
            .and_then(|c| u8::try_from(c).ok())
            .ok_or(WireError::NotInVersion {
                item: "motion generator mode None",
                version: version.number(),
            })
    }

    /// The mode with wire code `code` in `version`.
    pub fn from_code(version: ProtocolVersion, code: u8) -> Result<Self, WireError> {
        value_in(version.state_motion_generator_modes(), u32::from(code)).ok_or(
            WireError::UnknownValue {
                field: "motion_generator_mode",
                value: u32::from(code),
                version: version.number(),
            },
        )
    }
}

/// The controller running on the robot, as its state reports it
/// (`rbk_types.h` `ControllerMode`, one byte; the same in versions 5 to 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ControllerMode {
    /// The robot's joint impedance controller (code 0).
    #[default]
    JointImpedance,
    /// The robot's Cartesian impedance controller.
    CartesianImpedance,
    /// Torques from the client (`tau_J_d` in the command) are applied.
    ExternalController,
    /// Anything else (no motion, guiding, ...).
    Other,
}

const CONTROLLER_MODES: [ControllerMode; 4] = [
    ControllerMode::JointImpedance,
    ControllerMode::CartesianImpedance,
    ControllerMode::ExternalController,
    ControllerMode::Other,
];

impl ControllerMode {
    /// The one-byte wire code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The mode with wire code `code`.
    pub fn from_code(version: ProtocolVersion, code: u8) -> Result<Self, WireError> {
        value_in(&CONTROLLER_MODES, u32::from(code)).ok_or(WireError::UnknownValue {
            field: "controller_mode",
            value: u32::from(code),
            version: version.number(),
        })
    }
}

/// What the robot as a whole is doing (`rbk_types.h` `RobotMode`, one byte;
/// the same in versions 5 to 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum RobotMode {
    /// Not ready for FCI commands (brakes closed, ...) (code 0).
    #[default]
    Other,
    /// Ready, no motion running.
    Idle,
    /// A motion (Move) is running.
    Move,
    /// Guided by hand.
    Guiding,
    /// A reflex stopped the robot; automatic error recovery is needed.
    Reflex,
    /// The user stop is pressed.
    UserStopped,
    /// Automatic error recovery is running.
    AutomaticErrorRecovery,
}

const ROBOT_MODES: [RobotMode; 7] = [
    RobotMode::Other,
    RobotMode::Idle,
    RobotMode::Move,
    RobotMode::Guiding,
    RobotMode::Reflex,
    RobotMode::UserStopped,
    RobotMode::AutomaticErrorRecovery,
];

impl RobotMode {
    /// The one-byte wire code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The mode with wire code `code`.
    pub fn from_code(version: ProtocolVersion, code: u8) -> Result<Self, WireError> {
        value_in(&ROBOT_MODES, u32::from(code)).ok_or(WireError::UnknownValue {
            field: "robot_mode",
            value: u32::from(code),
            version: version.number(),
        })
    }
}

/// The controller a Move request asks for (`service_types.h`
/// `Move::ControllerMode`, four bytes; the same in versions 5 to 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MoveControllerMode {
    /// The robot's joint impedance controller (code 0).
    #[default]
    JointImpedance,
    /// The robot's Cartesian impedance controller.
    CartesianImpedance,
    /// Torque control by the client: what this project uses.
    ExternalController,
}

const MOVE_CONTROLLER_MODES: [MoveControllerMode; 3] = [
    MoveControllerMode::JointImpedance,
    MoveControllerMode::CartesianImpedance,
    MoveControllerMode::ExternalController,
];

impl MoveControllerMode {
    /// The four-byte wire code.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The mode with wire code `code`.
    pub fn from_code(version: ProtocolVersion, code: u32) -> Result<Self, WireError> {
        value_in(&MOVE_CONTROLLER_MODES, code).ok_or(WireError::UnknownValue {
            field: "controller_mode",
            value: code,
            version: version.number(),
        })
    }

    /// The state's controller mode once this motion runs, which is what a
    /// client waits for after `MotionStarted` (libfranka does the same).
    pub fn running(self) -> ControllerMode {
        match self {
            Self::JointImpedance => ControllerMode::JointImpedance,
            Self::CartesianImpedance => ControllerMode::CartesianImpedance,
            Self::ExternalController => ControllerMode::ExternalController,
        }
    }
}

/// The motion generator a Move request asks for (`service_types.h`
/// `Move::MotionGeneratorMode`, four bytes). Unlike the state's mode it has
/// no `Idle`, so its codes are one lower.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MoveMotionGeneratorMode {
    /// Joint positions (code 0).
    #[default]
    JointPosition,
    /// Joint velocities: what libfranka asks for under torque control, with
    /// `dq_c` left at zero.
    JointVelocity,
    /// Cartesian pose.
    CartesianPosition,
    /// Cartesian velocity.
    CartesianVelocity,
    /// No motion generator, torque control only (protocol version 7 on).
    None,
}

impl MoveMotionGeneratorMode {
    /// The four-byte wire code in `version`, or [`WireError::NotInVersion`].
    pub fn code(self, version: ProtocolVersion) -> Result<u32, WireError> {
        code_in(version.move_motion_generator_modes(), self)
            .and_then(|c| u32::try_from(c).ok())
            .ok_or(WireError::NotInVersion {
                item: "Move motion generator mode None",
                version: version.number(),
            })
    }

    /// The mode with wire code `code` in `version`.
    pub fn from_code(version: ProtocolVersion, code: u32) -> Result<Self, WireError> {
        value_in(version.move_motion_generator_modes(), code).ok_or(WireError::UnknownValue {
            field: "motion_generator_mode",
            value: code,
            version: version.number(),
        })
    }

    /// The state's motion generator mode once this motion runs.
    pub fn running(self) -> MotionGeneratorMode {
        match self {
            Self::JointPosition => MotionGeneratorMode::JointPosition,
            Self::JointVelocity => MotionGeneratorMode::JointVelocity,
            Self::CartesianPosition => MotionGeneratorMode::CartesianPosition,
            Self::CartesianVelocity => MotionGeneratorMode::CartesianVelocity,
            Self::None => MotionGeneratorMode::None,
        }
    }
}
