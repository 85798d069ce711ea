//! The task planner: what the person asked for, and (later) the loop that
//! gets the board there.
//!
//! - [`goals`]: one-line goal text to per-food piece targets.

pub mod goals;
