//! How a run of skills goes on after one ends badly, the same in every
//! loop that runs them (the supervisor over iceoryx2, the lockstep rig):
//!
//! - a skill requested after a stop is the decision to go on, so a stopped
//!   arm is reset first (it then holds where it is, in contact allowed);
//! - a stop halts the motion, not the arm: it is let come to rest before
//!   any reset (its TCP under [`REST_SPEED_M_S`], for at most
//!   [`SETTLE_TIMEOUT_S`]), since a move started while it still moves
//!   trips the speed guard again at once (a push stopped at the speed
//!   limit would otherwise fail its lift, every later skill and the next
//!   look, all within a few cycles);
//! - after a failed skill the blade may rest on a piece: it is lifted
//!   straight up, contact allowed, so the next move does not trip the
//!   contact reflex again. A lift that fails is left to the next skill to
//!   report.

use nalgebra::Isometry3;
use robochop_shared::messages::SkillState;

use super::{SkillContext, SkillPlan, lift_clear};
use crate::executor::SkillResult;

/// What the session policy needs from whatever runs skills.
pub trait SkillRunner {
    /// How one plan's run ended.
    type End;
    /// Runs `plan` to its end.
    fn run_plan(&mut self, plan: SkillPlan) -> Self::End;
    /// The skill's result, when the run finished with one.
    fn result(end: &Self::End) -> Option<&SkillResult>;
    /// The arm is stopped (a reflex, a guard, a timeout).
    fn stopped(&self) -> bool;
    /// Clear the stop: hold where the arm is.
    fn reset(&mut self);
    /// Hold, stopped, until the arm is at rest (TCP speed under
    /// [`REST_SPEED_M_S`]) or [`SETTLE_TIMEOUT_S`] has passed.
    fn settle(&mut self);
    /// The pose the arm holds now, TCP in the base frame.
    fn hold_pose(&mut self) -> Option<Isometry3<f64>>;
}

/// The TCP speed under which a stopped arm counts as at rest, m/s: well
/// under the slowest planned move (the contact moves' 0.08 m/s) and the
/// 0.6 m/s speed guard.
pub const REST_SPEED_M_S: f64 = 0.02;

/// The longest a stopped arm is waited for to come to rest, s (the hold's
/// damping stops it from the speed guard's 0.6 m/s in about 0.1 s).
pub const SETTLE_TIMEOUT_S: f64 = 1.0;

/// Runs `plan` under the session policy (see the module doc).
pub fn run_skill<R: SkillRunner>(runner: &mut R, ctx: &SkillContext, plan: SkillPlan) -> R::End {
    if runner.stopped() {
        runner.settle();
        runner.reset();
    }
    let end = runner.run_plan(plan);
    if R::result(&end).is_some_and(|r| r.state == SkillState::Failed)
        && let Some(hold) = runner.hold_pose()
        && let Some(lift) = lift_clear(ctx, &hold)
    {
        if runner.stopped() {
            runner.settle();
            runner.reset();
        }
        let _ = runner.run_plan(lift);
    }
    end
}
