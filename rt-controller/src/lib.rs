//! RoboChop real-time controller.
//!
//! - [`rt`]: the real-time runtime (periodic clock, RT thread set-up,
//!   latency histograms, lock-free handoffs).
//! - [`control`]: the Cartesian impedance law, torque limits and guards.
//! - [`trajectory`]: Ruckig-timed Cartesian segments as setpoint buffers.
//! - [`control_core`]: one 1 kHz control cycle.
//! - [`skills`]: observe, cut, push, disturb and home as segment programs.
//! - [`executor`]: runs a skill's segments against the control core.
//! - [`control_cycle`]: the one cycle every loop runs: state in, torques out.
//! - [`backend`]: robot I/O behind [`backend::RobotBackend`] (plant-sim over
//!   iceoryx2 here; the lockstep plant lives in the plant crate, which
//!   depends on this one, never the reverse).
//! - [`control_thread`]: the 1 kHz thread over any robot backend, and its
//!   proxy on the supervisor side.
//! - [`supervisor`]: the non-real-time side: skill requests, health, shutdown.
//! - [`planner`]: goals from text and the chop loop (Algorithm 1); it sees
//!   only detections and skill results.
//! - [`task`]: a task in the controller process: the chop loop wired to the
//!   supervisor and the vision over iceoryx2.
//! - [`config`]: the controller's configuration file.

pub mod backend;
pub mod config;
pub mod control;
pub mod control_core;
pub mod control_cycle;
pub mod control_thread;
pub mod executor;
pub mod planner;
pub mod skills;
pub mod supervisor;
pub mod task;
pub mod trajectory;

pub mod rt;
