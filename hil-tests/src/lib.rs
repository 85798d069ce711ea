//! RoboChop plant model: the simulated Panda, the cutting-board world and the
//! wrist camera that stand in for the hardware in tests and in the demo.

pub mod arm;
pub mod board_geometry;
pub mod produce;
