//! One control cycle against a robot: the newest robot state in, the
//! torque command for it out. Every loop runs exactly this body: the
//! real-time control thread, the lockstep rig, both loop benchmarks and any
//! robot backend, so what is measured and tested is what runs on the arm.
//!
//! The robot's pace is the backend's: call [`RobotBackend::wait_next_cycle`]
//! between cycles. Nothing here allocates, locks or blocks.

use robochop_shared::messages::{RobotState, TorqueCommand};

use crate::backend::{BackendError, RobotBackend};
use crate::control_core::{ControlCore, CycleEvent, StopReason};

/// What one cycle did.
#[derive(Debug, Clone, Copy)]
pub struct Cycle {
    /// The state the command answered; `None` when no state came.
    pub state: Option<RobotState>,
    /// The command sent; `None` when none was (no state to answer).
    pub command: Option<TorqueCommand>,
    /// The control core's event.
    pub event: CycleEvent,
}

/// Runs one cycle: reads the newest state, runs the core on it and sends
/// the command.
///
/// - No state for the backend's timeout: no command (the robot brakes on
///   its own after 20 missed cycles), and the core stops with
///   [`StopReason::StateTimeout`], to hold where the arm is once state comes
///   back.
/// - No state yet (the robot side is not up): nothing happens; the
///   supervisor waits for the robot and says so.
/// - Any other link failure, reading or writing, is returned: the loop ends.
pub fn control_cycle<B: RobotBackend + ?Sized>(
    backend: &mut B,
    core: &mut ControlCore,
) -> Result<Cycle, BackendError> {
    match backend.read_state() {
        Ok(state) => {
            let (command, event) = core.cycle(&state);
            backend.write_command(&command)?;
            Ok(Cycle {
                state: Some(state),
                command: Some(command),
                event,
            })
        }
        Err(BackendError::StateTimeout { .. }) => {
            let mut event = CycleEvent::None;
            if core.stopped().is_none() {
                core.stop_now(StopReason::StateTimeout);
                event = CycleEvent::Stopped(StopReason::StateTimeout);
            }
            Ok(Cycle {
                state: None,
                command: None,
                event,
            })
        }
        Err(BackendError::NotConnected) => Ok(Cycle {
            state: None,
            command: None,
            event: CycleEvent::None,
        }),
        Err(e) => Err(e),
    }
}
