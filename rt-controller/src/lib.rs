//! RoboChop real-time controller.
//!
//! - [`rt`]: the real-time runtime (periodic clock, RT thread set-up,
//!   latency histograms, lock-free handoffs).
//! - [`control`]: the Cartesian impedance law, torque limits and guards.
//! - [`trajectory`]: Ruckig-timed Cartesian segments as setpoint buffers.
//! - [`control_core`]: one 1 kHz control cycle.
//! - [`skills`]: observe, cut, push, disturb and home as segment programs.
//! - [`executor`]: runs a skill's segments against the control core.
//! - [`backend`]: robot I/O (plant in lockstep, plant-sim over iceoryx2).

pub mod backend;
pub mod config;
pub mod control;
pub mod control_core;
pub mod control_thread;
pub mod executor;
pub mod lockstep;
pub mod loop_bench;
pub mod planner;
pub mod skills;
pub mod supervisor;
pub mod trajectory;

pub mod rt;
