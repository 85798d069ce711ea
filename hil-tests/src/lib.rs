//! RoboChop plant model: the simulated Panda, the cutting-board world and the
//! wrist camera that stand in for the hardware in tests and in the demo.

pub mod arm;
pub mod board_geometry;
pub mod board_world;
pub mod camera;
pub mod dataset;
pub mod observation_render;
pub mod plant;
pub mod plant_sim;
pub mod produce;
pub mod scene;
pub mod truth;
pub mod wall_clock;
