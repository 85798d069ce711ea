//! Robot I/O behind one trait, libfranka-like: read the state, write a
//! torque command, wait for the next cycle.
//!
//! Backends: the plant in-process in lockstep (simulated clock) and
//! `plant-sim` over iceoryx2 (wall clock). A real arm would be a third
//! backend (libfranka through FFI, or Franka's FCI UDP protocol); the control
//! code does not change for it. It is not built yet: see the README.

pub mod iceoryx;
pub mod lockstep;

use robochop_shared::messages::{RobotState, TorqueCommand};

/// Why the robot link failed.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// No robot state arrived in time.
    #[error("no robot state for {cycles} cycles")]
    StateTimeout {
        /// Cycles waited.
        cycles: u64,
    },
    /// No robot state has arrived yet (the robot side is not up).
    #[error("no robot state yet")]
    NotConnected,
    /// The transport failed.
    #[error("robot link: {0}")]
    Transport(String),
    /// The robot process ended.
    #[error("the robot side shut down")]
    Closed,
}

/// A robot to control at 1 kHz.
pub trait RobotBackend {
    /// The newest robot state (the one the next command answers).
    fn read_state(&mut self) -> Result<RobotState, BackendError>;
    /// Send the command for this cycle.
    fn write_command(&mut self, command: &TorqueCommand) -> Result<(), BackendError>;
    /// Wait until the next cycle (lockstep: advance the plant one cycle).
    fn wait_next_cycle(&mut self) -> Result<(), BackendError>;
    /// Seconds on the robot's clock.
    fn time_s(&self) -> f64;
}
