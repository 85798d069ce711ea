//! The task planner: what the person asked for, and the loop that gets the
//! board there.
//!
//! - [`goals`]: one-line goal text to per-food piece targets.
//! - [`chop_loop`]: the autonomous loop (Algorithm 1, made robust) over a
//!   caller's [`chop_loop::LoopIo`]; its module doc states the loop's rules.
//! - [`cut_judgement`]: what a cut did, from the pictures after it (split,
//!   rolled, held together; beside or across its line; by the record).
//! - [`loop_report`]: what a run reports, per goal and in all.
//! - [`cut_plan`]: the cut on the largest piece, and the minimum piece size.
//! - [`blade_placement`]: where along the cut line the blade goes down.
//! - [`collision`]: the blade's footprint against other pieces and walls.
//! - [`push_plan`]: pushes that clear the footprint and keep off the walls.
//! - [`area_ledger`]: the areas the goal's cuts gave its pieces; a mask
//!   two of them explain, and no one, holds two.
//! - [`seams`]: cuts whose pieces the camera reads as one, kept as lines
//!   that split the mask for counting and planning.
//! - [`piece_tracking`]: pieces followed across a round of pushes: those
//!   it pressed together (split at their waist), those it did not move.
//! - [`glued`]: the two sides of a seam cut through as one piece.
//! - [`run_record`]: every step as JSON-lines events, and their reader.
//! - [`loop_config`]: the loop's settings.
//! - [`geometry`]: the plane geometry these share.

pub mod area_ledger;
pub mod blade_placement;
pub mod chop_loop;
pub mod collision;
pub mod cut_judgement;
pub mod cut_plan;
pub mod geometry;
pub mod glued;
pub mod goals;
pub mod loop_config;
pub mod loop_report;
pub mod piece_tracking;
pub mod push_plan;
pub mod run_record;
pub mod seams;
#[cfg(test)]
mod test_support;
