//! RoboChop plant model: the simulated Panda, the cutting-board world and the
//! wrist camera that stand in for the hardware in tests and in the demo.
//!
//! The plant depends on the controller, never the reverse (as a physics
//! engine's testbed depends on the engine): [`lockstep`] drives the
//! controller's own control cycle against the simulated arm, and
//! [`plant_sim`] serves the arm to a separate `rt-controller` process.

pub mod arm;
pub mod board_world;
pub mod camera;
pub mod dataset;
pub mod fci_robot;
pub mod link_bench;
pub mod lockstep;
pub mod loop_bench;
pub mod observation_render;
pub mod plant;
pub mod plant_sim;
pub mod produce;
pub mod scene;
pub mod truth;
pub mod wall_clock;
