//! Cartesian trajectories: planned off the control thread with Ruckig and
//! handed to it as a preallocated buffer of 1 kHz setpoints, so the control
//! thread only indexes an array (the `ruckig` crate's `Trajectory::at_time`
//! builds `Vec`s on every call and may not run in the 1 kHz cycle).

mod cartesian_planner;
mod setpoint;

pub use cartesian_planner::{CartesianLimits, CartesianPlanner, PlanError};
pub use setpoint::{MAX_SETPOINTS, Setpoint, SetpointBuffer};
