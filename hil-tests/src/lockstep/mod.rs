//! The controller and the plant in one process, in simulated time: each
//! control cycle the plant advances 1 ms with the command just written.
//! Deterministic and faster than real time; the tests, the benchmarks,
//! `robochop demo --lockstep` and the experiments run on it.
//!
//! - [`LockstepBackend`]: the plant behind the controller's
//!   [`robochop_rt::backend::RobotBackend`], as a robot would be.
//! - [`LockstepRig`]: the control core, the skill executor and that
//!   backend stepped together, one [`robochop_rt::control_cycle`] a cycle.

mod backend;
mod rig;

pub use backend::LockstepBackend;
pub use rig::{CycleView, LockstepRig};
