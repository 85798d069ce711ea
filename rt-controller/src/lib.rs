//! RoboChop real-time controller.
//!
//! Not built yet: the 1 kHz torque loop, the Cartesian impedance law, the
//! skills and the task planner arrive with their own issues. This crate
//! exists so the workspace has its final shape.
