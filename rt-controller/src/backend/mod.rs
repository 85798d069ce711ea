//! Robot I/O behind one trait, libfranka-like: read the state, write a
//! torque command, wait for the next cycle. The control loop
//! ([`crate::control_cycle`]) is written once against it.
//!
//! Backends: `plant-sim` (or any process publishing robot state) over
//! iceoryx2 at wall clock ([`iceoryx`]); the plant in-process in lockstep
//! lives in the plant crate (`robochop_hil::lockstep`), which depends on
//! this one; a Franka Panda or FR3 over FCI ([`franka`]), whose tests run
//! it against `plant-sim --fci`. The control code is the same for all.
//! Every backend must pass [`conformance`].

pub mod conformance;
pub mod franka;
pub mod iceoryx;

use robochop_shared::messages::{RobotState, TorqueCommand};

use crate::rt::CycleTiming;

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
    /// Timing of the last wait: wake-up latency and deadlines skipped (all
    /// zero where the robot's side sets the pace in simulated time).
    fn last_timing(&self) -> CycleTiming;
    /// Deadlines missed so far by this side's clock.
    fn overruns(&self) -> u64;
    /// Ask the robot to clear its errors (libfranka's automatic error
    /// recovery). Returns once asked; the next states show whether the
    /// errors cleared. Called while the arm holds, never mid-motion.
    fn recover(&mut self) -> Result<(), BackendError>;
}
