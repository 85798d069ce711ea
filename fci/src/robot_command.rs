//! The UDP robot command, the client's answer to each robot state.
//!
//! `rbk_types.h` `RobotCommand` (e6aa0fc lines 87-105): the message id of
//! the state it answers, the motion generator block and the controller
//! block; packed, 370 bytes. Version 7 appends `torque_command_finished` to
//! the controller block (dd768c8 line 100), making it 371. Offsets:
//!
//! | field | offset |
//! |---|---|
//! | `message_id` | 0 |
//! | `motion.q_c` | 8 |
//! | `motion.dq_c` | 64 |
//! | `motion.O_T_EE_c` | 120 |
//! | `motion.O_dP_EE_c` | 248 |
//! | `motion.elbow_c` | 296 |
//! | `motion.valid_elbow` | 312 |
//! | `motion.motion_generation_finished` | 313 |
//! | `control.tau_J_d` | 314 |
//! | `control.torque_command_finished` (version 7 on) | 370 |
//!
//! Under torque control with libfranka's joint-velocity motion generator,
//! the motion block is all zero but for `motion_generation_finished`, which
//! ends the motion (the robot then answers the Move with `Success`).

use crate::error::WireError;
use crate::message::WireMessage;
use crate::version::ProtocolVersion;
use crate::wire::{Reader, Writer};

/// The motion generator block (`MotionGeneratorCommand`); only the fields
/// of the running motion generator mode are read by the robot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotionGeneratorCommand {
    /// Commanded joint positions (`q_c`).
    pub q_c: [f64; 7],
    /// Commanded joint velocities (`dq_c`); zero under torque control.
    pub dq_c: [f64; 7],
    /// Commanded end-effector pose, column-major (`O_T_EE_c`).
    pub o_t_ee_c: [f64; 16],
    /// Commanded end-effector twist (`O_dP_EE_c`).
    pub o_dp_ee_c: [f64; 6],
    /// Commanded elbow (`elbow_c`), read only if `valid_elbow`.
    pub elbow_c: [f64; 2],
    /// Whether `elbow_c` is to be used.
    pub valid_elbow: bool,
    /// Set on the last command of a motion to end it.
    pub motion_generation_finished: bool,
}

impl MotionGeneratorCommand {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = (7 + 7 + 16 + 6 + 2) * 8 + 2;

    fn write(&self, w: &mut Writer<'_>) -> Result<(), WireError> {
        w.f64s(&self.q_c)?;
        w.f64s(&self.dq_c)?;
        w.f64s(&self.o_t_ee_c)?;
        w.f64s(&self.o_dp_ee_c)?;
        w.f64s(&self.elbow_c)?;
        w.bool(self.valid_elbow)?;
        w.bool(self.motion_generation_finished)
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, WireError> {
        Ok(Self {
            q_c: r.f64s()?,
            dq_c: r.f64s()?,
            o_t_ee_c: r.f64s()?,
            o_dp_ee_c: r.f64s()?,
            elbow_c: r.f64s()?,
            valid_elbow: r.bool("valid_elbow")?,
            motion_generation_finished: r.bool("motion_generation_finished")?,
        })
    }
}

/// The controller block (`ControllerCommand`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerCommand {
    /// Commanded joint torques without gravity, in Nm (`tau_J_d`); the
    /// robot adds gravity compensation itself.
    pub tau_j_d: [f64; 7],
    /// Ends a torque-only motion (protocol version 7 on; must stay `false`
    /// in versions 5 and 6, which have no such byte).
    pub torque_command_finished: bool,
}

/// The robot command datagram.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotCommand {
    /// The `message_id` of the state this command answers.
    pub message_id: u64,
    /// The motion generator block.
    pub motion: MotionGeneratorCommand,
    /// The controller block.
    pub control: ControllerCommand,
}

impl RobotCommand {
    /// The largest size in any supported version (371, version 7 on): a
    /// buffer this big holds a command of any version.
    pub const MAX_SIZE_BYTES: usize = 8 + MotionGeneratorCommand::SIZE_BYTES + 7 * 8 + 1;

    /// A torque command answering state `message_id`: zero motion block,
    /// as libfranka sends under torque control.
    pub fn torques(message_id: u64, tau_j_d: [f64; 7]) -> Self {
        Self {
            message_id,
            motion: MotionGeneratorCommand::default(),
            control: ControllerCommand {
                tau_j_d,
                torque_command_finished: false,
            },
        }
    }
}

impl WireMessage for RobotCommand {
    const NAME: &'static str = "robot command";

    fn size_bytes(version: ProtocolVersion) -> usize {
        version.robot_command_size()
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let has_finished = version.has_torque_command_finished();
        if self.control.torque_command_finished && !has_finished {
            // Dropping the flag would keep the motion running unseen.
            return Err(WireError::NotInVersion {
                item: "torque_command_finished",
                version: version.number(),
            });
        }
        let mut w = Writer::new(out, version.robot_command_size(), Self::NAME)?;
        w.u64(self.message_id)?;
        self.motion.write(&mut w)?;
        w.f64s(&self.control.tau_j_d)?;
        if has_finished {
            w.bool(self.control.torque_command_finished)?;
        }
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::new(bytes, version.robot_command_size(), Self::NAME)?;
        let message_id = r.u64()?;
        let motion = MotionGeneratorCommand::read(&mut r)?;
        let tau_j_d = r.f64s()?;
        let torque_command_finished = if version.has_torque_command_finished() {
            r.bool("torque_command_finished")?
        } else {
            false
        };
        Ok(Self {
            message_id,
            motion,
            control: ControllerCommand {
                tau_j_d,
                torque_command_finished,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f64_at(buf: &[u8], offset: usize) -> f64 {
        let mut b = [0u8; 8];
        b.copy_from_slice(&buf[offset..offset + 8]);
        f64::from_le_bytes(b)
    }

    fn seq<const N: usize>(start: f64) -> [f64; N] {
        core::array::from_fn(|i| start + i as f64)
    }

    fn numbered_command() -> RobotCommand {
        RobotCommand {
            message_id: 42,
            motion: MotionGeneratorCommand {
                q_c: seq(100.0),
                dq_c: seq(200.0),
                o_t_ee_c: seq(300.0),
                o_dp_ee_c: seq(400.0),
                elbow_c: seq(500.0),
                valid_elbow: true,
                motion_generation_finished: true,
            },
            control: ControllerCommand {
                tau_j_d: seq(600.0),
                torque_command_finished: false,
            },
        }
    }

    #[test]
    fn sizes_match_rbk_types_h() {
        // rbk_types.h (e6aa0fc) lines 87-105: 8 + 38 * 8 + 2 + 7 * 8 = 370.
        assert_eq!(ProtocolVersion::V5.robot_command_size(), 370);
        // dd768c8 line 100: one more bool.
        assert_eq!(RobotCommand::MAX_SIZE_BYTES, 371);
        assert_eq!(MotionGeneratorCommand::SIZE_BYTES, 306);
    }

    #[test]
    fn fields_are_at_their_documented_offsets() {
        let command = numbered_command();
        let mut buf = [0u8; RobotCommand::MAX_SIZE_BYTES];
        assert_eq!(command.encode(ProtocolVersion::V5, &mut buf), Ok(370));
        assert_eq!(&buf[0..8], &42u64.to_le_bytes());
        assert_eq!(f64_at(&buf, 8), 100.0, "q_c");
        assert_eq!(f64_at(&buf, 64), 200.0, "dq_c");
        assert_eq!(f64_at(&buf, 120), 300.0, "O_T_EE_c");
        assert_eq!(f64_at(&buf, 248), 400.0, "O_dP_EE_c");
        assert_eq!(f64_at(&buf, 296), 500.0, "elbow_c");
        assert_eq!(buf[312], 1, "valid_elbow");
        assert_eq!(buf[313], 1, "motion_generation_finished");
        assert_eq!(f64_at(&buf, 314), 600.0, "tau_J_d[0]");
        assert_eq!(f64_at(&buf, 362), 606.0, "tau_J_d[6]");
        assert_eq!(
            RobotCommand::decode(ProtocolVersion::V5, &buf[..370]),
            Ok(command)
        );
    }

    #[test]
    fn torque_command_finished_is_byte_370_from_version_7() {
        let mut command = numbered_command();
        command.control.torque_command_finished = true;
        let mut buf = [0u8; RobotCommand::MAX_SIZE_BYTES];
        assert_eq!(command.encode(ProtocolVersion::V7, &mut buf), Ok(371));
        assert_eq!(buf[370], 1);
        assert_eq!(RobotCommand::decode(ProtocolVersion::V8, &buf), Ok(command));
        assert_eq!(
            command.encode(ProtocolVersion::V6, &mut buf),
            Err(WireError::NotInVersion {
                item: "torque_command_finished",
                version: 6
            })
        );
        // A 371-byte datagram is not a version 5 command, nor 370 a version 7 one.
        assert!(matches!(
            RobotCommand::decode(ProtocolVersion::V5, &buf),
            Err(WireError::WrongLength {
                expected: 370,
                actual: 371,
                ..
            })
        ));
        assert!(matches!(
            RobotCommand::decode(ProtocolVersion::V7, &buf[..370]),
            Err(WireError::WrongLength {
                expected: 371,
                actual: 370,
                ..
            })
        ));
    }
}
