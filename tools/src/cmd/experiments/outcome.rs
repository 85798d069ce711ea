//! How one trial's task ended, as every suite reports it: the ground
//! truth's verdict, the stuck pieces left, whether the loop agreed, and the
//! record's actions and notes.

use robochop_hil::truth::GroundTruth;
use robochop_rt::planner::chop_loop::GoalOutcome;
use robochop_rt::planner::run_record::RunEvent;
use robochop_shared::food::FoodClass;
use serde::Serialize;

use super::NoteCounts;
use super::failure_class::{self, FailureClass};
use crate::cmd::run_task::{Actions, Count, TaskOutcome};

/// How one trial's task ended: the fields every suite's trial shares.
#[derive(Debug, Clone, Serialize)]
pub struct TrialOutcome {
    /// Ground truth judged the task a success: every target reached exactly
    /// (stuck pieces count as separate pieces) and no error.
    pub success: bool,
    /// Pieces of the goals' foods still stuck to another (ground truth).
    pub stuck_pieces: u32,
    /// The loop itself reported every goal reached.
    pub loop_reached: bool,
    /// `success`, no stuck pieces left and the loop agreeing.
    pub strict_success: bool,
    /// Actions run.
    pub actions: Actions,
    /// The loop's notes.
    pub notes: NoteCounts,
    /// Goals given up, with the loop's reason.
    pub unreachable: Vec<String>,
    /// Why the loop stopped early.
    pub error: Option<String>,
    /// Why the trial failed, in one class (absent on success).
    pub failure: Option<FailureClass>,
    /// Simulated time, s.
    pub sim_time_s: f64,
}

impl TrialOutcome {
    /// From a task's outcome, its record and the board as it was left.
    pub(super) fn of(o: &TaskOutcome, events: &[RunEvent], truth: &GroundTruth) -> Self {
        let agreed = loop_reached(o);
        let stuck = o.goals.iter().map(|g| truth.stuck_pieces(g.food)).sum();
        Self {
            success: o.success,
            stuck_pieces: stuck,
            loop_reached: agreed,
            strict_success: o.success && stuck == 0 && agreed,
            actions: o.actions,
            notes: NoteCounts::of(events),
            unreachable: unreachable_reasons(o),
            error: o.error.clone(),
            failure: failure_class::of_task(o, events, truth),
            sim_time_s: o.sim_time_s,
        }
    }

    /// The first goal given up (else the error), as "; why" for a trial's
    /// line, or nothing.
    pub(super) fn why_suffix(&self, or_error: bool) -> String {
        let error = if or_error { self.error.as_ref() } else { None };
        self.unreachable
            .first()
            .or(error)
            .map(|r| format!("; {r}"))
            .unwrap_or_default()
    }
}

/// Why goals were given up, from the loop's report.
fn unreachable_reasons(o: &TaskOutcome) -> Vec<String> {
    o.report
        .as_ref()
        .map(|r| {
            r.goals
                .iter()
                .filter_map(|g| {
                    g.outcome
                        .unreachable()
                        .map(|u| format!("{}: {u}", g.goal.food.name()))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The loop itself reported every goal reached.
fn loop_reached(o: &TaskOutcome) -> bool {
    o.error.is_none()
        && o.report.as_ref().is_some_and(|r| {
            r.goals
                .iter()
                .all(|g| matches!(g.outcome, GoalOutcome::Reached))
        })
}

/// The count of `food` in a list of per-food counts (0 when absent).
fn count_of(counts: &[Count], food: FoodClass) -> u32 {
    counts
        .iter()
        .find(|c| c.food == food.name())
        .map_or(0, |c| c.count)
}

/// Pieces of `food` at the end, by the ground truth the task was judged on.
pub(super) fn true_count_of(o: &TaskOutcome, food: FoodClass) -> u32 {
    count_of(&o.true_counts, food)
}

/// Pieces of `food` in the loop's last observation.
pub(super) fn observed_count_of(o: &TaskOutcome, food: FoodClass) -> u32 {
    count_of(&o.observed_counts, food)
}
