//! Move and StopMove: starting and stopping a motion.
//!
//! A Move asks the robot to run a controller and a motion generator; the
//! robot answers `MotionStarted` when the state shows them running, and a
//! final [`MoveStatus`](crate::status::MoveStatus) (with the same
//! `command_id`) when the motion ends: `Success` after the client sets
//! `motion_generation_finished`, `ReflexAborted` after a reflex, `Preempted`
//! after a StopMove. Torque control is Move with
//! [`MoveControllerMode::ExternalController`] and, as libfranka does it,
//! [`MoveMotionGeneratorMode::JointVelocity`] with zero velocities.
//!
//! Layouts: `service_types.h` (e6aa0fc) lines 123-183.

use crate::error::WireError;
use crate::header::{Command, CommandHeader};
use crate::message::WireMessage;
use crate::modes::{MoveControllerMode, MoveMotionGeneratorMode};
use crate::tcp::{begin_decode_of, begin_encode};
use crate::version::ProtocolVersion;
use crate::wire::{Reader, Writer};

/// How far the robot may stray from the commanded motion before it stops
/// (`Move::Deviation`: three doubles).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Deviation {
    /// Translation, in metres.
    pub translation: f64,
    /// Rotation, in radians.
    pub rotation: f64,
    /// Elbow, in radians.
    pub elbow: f64,
}

impl Deviation {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = 24;

    /// The deviations libfranka sends with every motion (`kDefaultDeviation`
    /// in libfranka's `src/control_loop.h`): wide enough never to trigger,
    /// so the client's own guards decide.
    pub const LIBFRANKA_DEFAULT: Self = Self {
        translation: 10.0,
        rotation: 3.12,
        elbow: 2.0 * core::f64::consts::PI,
    };

    fn write(&self, w: &mut Writer<'_>) -> Result<(), WireError> {
        w.f64(self.translation)?;
        w.f64(self.rotation)?;
        w.f64(self.elbow)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, WireError> {
        Ok(Self {
            translation: r.f64()?,
            rotation: r.f64()?,
            elbow: r.f64()?,
        })
    }
}

/// The Move request: header, `controller_mode u32`, `motion_generator_mode
/// u32`, `maximum_path_deviation`, `maximum_goal_pose_deviation` (68 bytes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveRequest {
    /// The request's number; both replies carry it.
    pub command_id: u32,
    /// The controller to run.
    pub controller_mode: MoveControllerMode,
    /// The motion generator to run.
    pub motion_generator_mode: MoveMotionGeneratorMode,
    /// Largest deviation from the path during the motion.
    pub maximum_path_deviation: Deviation,
    /// Largest deviation from the goal pose at the end.
    pub maximum_goal_pose_deviation: Deviation,
}

impl MoveRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = CommandHeader::SIZE_BYTES + 4 + 4 + 2 * Deviation::SIZE_BYTES;

    /// The request libfranka sends to start torque control: external
    /// controller, joint-velocity motion generator, default deviations.
    pub fn torque_control(command_id: u32) -> Self {
        Self {
            command_id,
            controller_mode: MoveControllerMode::ExternalController,
            motion_generator_mode: MoveMotionGeneratorMode::JointVelocity,
            maximum_path_deviation: Deviation::LIBFRANKA_DEFAULT,
            maximum_goal_pose_deviation: Deviation::LIBFRANKA_DEFAULT,
        }
    }
}

impl WireMessage for MoveRequest {
    const NAME: &'static str = "Move request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::Move,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.u32(self.controller_mode.code())?;
        w.u32(self.motion_generator_mode.code(version)?)?;
        self.maximum_path_deviation.write(&mut w)?;
        self.maximum_goal_pose_deviation.write(&mut w)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) =
            begin_decode_of(version, bytes, Self::NAME, Command::Move, Self::SIZE_BYTES)?;
        Ok(Self {
            command_id,
            controller_mode: MoveControllerMode::from_code(version, r.u32()?)?,
            motion_generator_mode: MoveMotionGeneratorMode::from_code(version, r.u32()?)?,
            maximum_path_deviation: Deviation::read(&mut r)?,
            maximum_goal_pose_deviation: Deviation::read(&mut r)?,
        })
    }
}

simple_request!(
    /// The StopMove request: the header alone (12 bytes).
    StopMoveRequest,
    Command::StopMove,
    "Stop Move request"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn move_request_is_68_bytes_in_header_order() {
        // service_types.h (e6aa0fc) lines 150-172: two u32 modes, then two
        // Deviations of three doubles; 12 + 4 + 4 + 24 + 24 = 68.
        assert_eq!(MoveRequest::SIZE_BYTES, 68);
        let request = MoveRequest {
            command_id: 9,
            controller_mode: MoveControllerMode::ExternalController,
            motion_generator_mode: MoveMotionGeneratorMode::JointVelocity,
            maximum_path_deviation: Deviation {
                translation: 1.0,
                rotation: 2.0,
                elbow: 3.0,
            },
            maximum_goal_pose_deviation: Deviation {
                translation: 4.0,
                rotation: 5.0,
                elbow: 6.0,
            },
        };
        let mut buf = [0u8; 68];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(68));
        assert_eq!(&buf[..12], &[1, 0, 0, 0, 9, 0, 0, 0, 68, 0, 0, 0]);
        assert_eq!(&buf[12..16], &2u32.to_le_bytes(), "kExternalController");
        assert_eq!(&buf[16..20], &1u32.to_le_bytes(), "kJointVelocity");
        for (i, v) in [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0].iter().enumerate() {
            let at = 20 + 8 * i;
            assert_eq!(&buf[at..at + 8], &v.to_le_bytes());
        }
        assert_eq!(MoveRequest::decode(ProtocolVersion::V5, &buf), Ok(request));
    }

    #[test]
    fn motion_generator_none_needs_version_7() {
        let mut request = MoveRequest::torque_control(1);
        request.motion_generator_mode = MoveMotionGeneratorMode::None;
        let mut buf = [0u8; 68];
        assert!(matches!(
            request.encode(ProtocolVersion::V6, &mut buf),
            Err(WireError::NotInVersion { version: 6, .. })
        ));
        assert_eq!(request.encode(ProtocolVersion::V7, &mut buf), Ok(68));
        assert_eq!(&buf[16..20], &4u32.to_le_bytes());
        assert!(matches!(
            MoveRequest::decode(ProtocolVersion::V5, &buf),
            Err(WireError::UnknownValue { value: 4, .. })
        ));
    }

    #[test]
    fn stop_move_is_the_header_alone() {
        let mut buf = [0u8; 12];
        let request = StopMoveRequest { command_id: 5 };
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(12));
        assert_eq!(buf, [2, 0, 0, 0, 5, 0, 0, 0, 12, 0, 0, 0]);
        assert_eq!(
            StopMoveRequest::decode(ProtocolVersion::V8, &buf),
            Ok(request)
        );
    }
}
