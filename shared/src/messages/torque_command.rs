//! Joint torque command, controller to robot, one per received state.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{MessageError, Validate, check_finite64, check_flag, flag};
use crate::limits::DOF;

/// Desired joint torques (gravity excluded, as libfranka's torque interface).
///
/// 72 bytes ([`TorqueCommand::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::TorqueCommand")]
pub struct TorqueCommand {
    /// Desired joint torques, Nm. The receiver still clamps to the limits;
    /// validation only rejects non-finite values.
    pub tau_nm: [f64; DOF],
    /// [`super::RobotState::sequence`] of the state this command answers,
    /// so the receiver can detect late or duplicated commands.
    pub sequence: u64,
    /// 1 when this is the last command of the motion; read with
    /// [`TorqueCommand::motion_finished`].
    pub motion_finished: u8,
}

impl TorqueCommand {
    /// `size_of::<TorqueCommand>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 72;

    /// A command answering state `sequence`, motion continuing.
    pub const fn new(tau_nm: [f64; DOF], sequence: u64) -> Self {
        Self {
            tau_nm,
            sequence,
            motion_finished: 0,
        }
    }

    /// True when the motion ends with this command.
    pub const fn motion_finished(&self) -> bool {
        flag(self.motion_finished)
    }

    /// Marks (or unmarks) this command as the last of the motion.
    pub fn set_motion_finished(&mut self, finished: bool) {
        self.motion_finished = u8::from(finished);
    }
}

const _: () = assert!(core::mem::size_of::<TorqueCommand>() == TorqueCommand::SIZE_BYTES);

impl Validate for TorqueCommand {
    fn validate(&self) -> Result<(), MessageError> {
        check_finite64("tau_nm", &self.tau_nm)?;
        check_flag("motion_finished", self.motion_finished)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn postcard_round_trip() {
        let mut c = TorqueCommand::new([1.5, -2.0, 0.25, 30.0, -1.0, 0.5, 0.125], u64::MAX - 3);
        c.set_motion_finished(true);
        let mut buf = [0u8; 2 * TorqueCommand::SIZE_BYTES];
        let bytes = postcard::to_slice(&c, &mut buf).expect("buffer large enough");
        let back: TorqueCommand = postcard::from_bytes(bytes).expect("valid encoding");
        assert_eq!(back, c);
        assert_eq!(back.validate(), Ok(()));
    }

    #[test]
    fn accessors() {
        let mut c = TorqueCommand::new([0.0; DOF], 7);
        assert!(!c.motion_finished());
        c.set_motion_finished(true);
        assert!(c.motion_finished());
        assert_eq!(c.motion_finished, 1);
        c.set_motion_finished(false);
        assert_eq!(c.motion_finished, 0);
    }

    #[test]
    fn validation_errors() {
        let mut c = TorqueCommand::new([0.0; DOF], 1);
        c.motion_finished = 2;
        assert_eq!(
            c.validate(),
            Err(MessageError::InvalidFlag {
                field: "motion_finished",
                value: 2
            })
        );
        let mut c = TorqueCommand::new([0.0; DOF], 1);
        c.tau_nm[0] = f64::INFINITY;
        assert_eq!(
            c.validate(),
            Err(MessageError::NonFinite { field: "tau_nm" })
        );
    }

    #[test]
    fn layout() {
        assert_eq!(core::mem::offset_of!(TorqueCommand, sequence), 56);
        assert_eq!(core::mem::offset_of!(TorqueCommand, motion_finished), 64);
    }
}
