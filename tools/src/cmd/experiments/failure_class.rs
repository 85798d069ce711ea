//! Why a trial failed, in one class, so that a suite's figures say what
//! fails and not only how often.
//!
//! The class is read from what the run left: the loop's verdict on the
//! first goal the ground truth says was missed, the truth's count against
//! the target, and the loop's notes. The loop's own reasons come first
//! (they name the remedy that ran out); where the loop believed it had
//! reached a goal the truth says it had not, the miscount is the vision's,
//! unless the count leaned on a cut the robot's record vouched for and the
//! camera never confirmed (a roll judged a split).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use robochop_hil::truth::GroundTruth;
use robochop_rt::planner::chop_loop::{GoalOutcome, Unreachable};
use robochop_rt::planner::run_record::{Note, RunEvent};
use robochop_shared::food::FoodClass;
use serde::Serialize;

use super::outcome::true_count_of;
use crate::cmd::run_task::TaskOutcome;

/// Why a trial failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureClass {
    /// The loop believed a goal reached, or over-shot, on a count the
    /// camera got wrong (pieces merged or split in its view).
    VisionMiscount,
    /// Pieces stayed stuck through every attempt to part them.
    StuckNeverParted,
    /// The blade stopped short of the board on every try.
    BladeNeverReachedBoard,
    /// The loop counted a cut by the robot's record that the truth says did
    /// not split its piece, or gave up on a piece that kept rolling away.
    RollMisjudged,
    /// The blade's path could not be cleared (neighbours, walls).
    BlockedPath,
    /// The run's action budget ran out.
    Budget,
    /// The planner refused every cut (a piece would be too small).
    CutRefused,
    /// A cut made more pieces than planned (it split a neighbour too).
    OverCut,
    /// The count is over by crumbs alone: a blade that grazed a neighbour
    /// clipped a corner off it ([`robochop_hil::truth::scoring::CRUMB_AREA_M2`]),
    /// too small for the camera to see beside its piece.
    CrumbClipped,
    /// The run stopped on an error (observing, a skill, the record).
    Stopped,
}

impl FailureClass {
    /// Every class, in report order.
    pub const ALL: [FailureClass; 10] = [
        FailureClass::VisionMiscount,
        FailureClass::StuckNeverParted,
        FailureClass::BladeNeverReachedBoard,
        FailureClass::RollMisjudged,
        FailureClass::BlockedPath,
        FailureClass::Budget,
        FailureClass::CutRefused,
        FailureClass::OverCut,
        FailureClass::CrumbClipped,
        FailureClass::Stopped,
    ];

    /// The class in words, for the markdown.
    pub fn describe(self) -> &'static str {
        match self {
            FailureClass::VisionMiscount => "vision miscount",
            FailureClass::StuckNeverParted => "stuck pieces never parted",
            FailureClass::BladeNeverReachedBoard => "blade never reached the board",
            FailureClass::RollMisjudged => "roll misjudged or kept rolling",
            FailureClass::BlockedPath => "blocked path",
            FailureClass::Budget => "action budget spent",
            FailureClass::CutRefused => "cut refused (piece too small)",
            FailureClass::OverCut => "a cut split more than planned",
            FailureClass::CrumbClipped => "a crumb clipped off a neighbour",
            FailureClass::Stopped => "run stopped on an error",
        }
    }
}

/// What one goal ended with: enough to classify a miss.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalEvidence {
    /// Pieces asked for.
    pub target: u32,
    /// Pieces at the end, by the ground truth.
    pub true_count: u32,
    /// The loop's verdict.
    pub outcome: GoalOutcome,
    /// The loop counted a cut by the record at least once for this food.
    pub counted_by_record: bool,
    /// Crumbs of this food at the end, by the ground truth
    /// ([`robochop_hil::truth::scoring::CRUMB_AREA_M2`]).
    pub crumbs: u32,
}

/// The class of a trial whose task failed: `None` when it succeeded.
/// `error` is why the loop stopped early; `goals` are in the loop's order.
pub fn classify(success: bool, error: bool, goals: &[GoalEvidence]) -> Option<FailureClass> {
    if success {
        return None;
    }
    if error {
        return Some(FailureClass::Stopped);
    }
    // The first goal the truth says was missed; a goal the truth says was
    // met while another failed cannot carry the blame.
    let missed = goals
        .iter()
        .find(|g| g.true_count != g.target)
        .or_else(|| goals.first())?;
    // Over by exactly its crumbs, on a count the loop stood by: the pieces
    // the goal asked for are there, and a grazing blade made the rest.
    let over_by_crumbs = missed.crumbs > 0
        && missed.true_count == missed.target + missed.crumbs
        && matches!(
            missed.outcome,
            GoalOutcome::Reached | GoalOutcome::Exceeded { .. }
        );
    if over_by_crumbs {
        return Some(FailureClass::CrumbClipped);
    }
    Some(match &missed.outcome {
        GoalOutcome::Unreachable { reason } => match reason {
            Unreachable::StuckAfterDisturbs { .. } => FailureClass::StuckNeverParted,
            Unreachable::BoardNotReached { .. } => FailureClass::BladeNeverReachedBoard,
            Unreachable::PathNotCleared { .. } | Unreachable::FootprintTooLarge => {
                FailureClass::BlockedPath
            }
            Unreachable::KeepsRollingAway { .. } => FailureClass::RollMisjudged,
            Unreachable::CutRefused { .. } => FailureClass::CutRefused,
        },
        GoalOutcome::BudgetExhausted => FailureClass::Budget,
        GoalOutcome::Exceeded { .. } if missed.true_count > missed.target => FailureClass::OverCut,
        GoalOutcome::Exceeded { .. } => FailureClass::VisionMiscount,
        GoalOutcome::Reached if missed.true_count < missed.target && missed.counted_by_record => {
            FailureClass::RollMisjudged
        }
        GoalOutcome::Reached => FailureClass::VisionMiscount,
    })
}

/// The class of a finished task (see [`classify`]), from its outcome, its
/// run record and the board it left.
pub fn of_task(o: &TaskOutcome, events: &[RunEvent], truth: &GroundTruth) -> Option<FailureClass> {
    let goals: Vec<GoalEvidence> = o
        .report
        .as_ref()
        .map(|r| {
            r.goals
                .iter()
                .map(|g| GoalEvidence {
                    target: g.goal.pieces,
                    true_count: true_count_of(o, g.goal.food),
                    outcome: g.outcome.clone(),
                    counted_by_record: counted_by_record(events, g.goal.food),
                    crumbs: truth.crumbs(g.goal.food),
                })
                .collect()
        })
        .unwrap_or_default();
    classify(o.success, o.error.is_some(), &goals).or_else(|| {
        // A failed task with no goal report and no error: the loop stopped
        // before reporting; say so rather than hide the trial.
        (!o.success).then_some(FailureClass::Stopped)
    })
}

/// Whether the record holds a cut of `food` counted by the robot's record.
fn counted_by_record(events: &[RunEvent], food: FoodClass) -> bool {
    events.iter().any(|e| {
        matches!(e, RunEvent::Note(r) if r.food == food && matches!(r.note, Note::CountFromRecord { .. }))
    })
}

/// Failed trials per class, over a suite's trials.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FailureTally {
    /// Trials judged.
    pub trials: u32,
    /// Failed trials per class (classes with none left out).
    pub by_class: BTreeMap<FailureClass, u32>,
}

impl FailureTally {
    /// The tally of `classes`, one per trial (`None`: it succeeded).
    pub fn of(classes: impl IntoIterator<Item = Option<FailureClass>>) -> Self {
        let mut tally = FailureTally::default();
        for c in classes {
            tally.trials += 1;
            if let Some(c) = c {
                *tally.by_class.entry(c).or_default() += 1;
            }
        }
        tally
    }

    /// The largest class's share of the trials (0 when none failed).
    pub fn worst_share(&self) -> f64 {
        let worst = self.by_class.values().copied().max().unwrap_or(0);
        f64::from(worst) / f64::from(self.trials.max(1))
    }

    /// A markdown table of the classes that occurred, with each share of
    /// the trials, or a line saying none failed.
    pub fn markdown(&self) -> String {
        let mut md = String::from("### Failures by class\n\n");
        if self.by_class.is_empty() {
            md.push_str("No trial failed.\n");
            return md;
        }
        md.push_str("| Class | Trials | Share of all trials |\n|---|---|---|\n");
        for class in FailureClass::ALL {
            if let Some(&n) = self.by_class.get(&class) {
                let _ = writeln!(
                    md,
                    "| {} | {n} | {:.1} % |",
                    class.describe(),
                    100.0 * f64::from(n) / f64::from(self.trials.max(1))
                );
            }
        }
        let _ = writeln!(
            md,
            "\nThe largest class holds {:.1} % of the trials.",
            100.0 * self.worst_share()
        );
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robochop_rt::planner::cut_plan::CutRefusal;

    fn goal(target: u32, true_count: u32, outcome: GoalOutcome) -> GoalEvidence {
        GoalEvidence {
            target,
            true_count,
            outcome,
            counted_by_record: false,
            crumbs: 0,
        }
    }

    fn unreachable(reason: Unreachable) -> GoalOutcome {
        GoalOutcome::Unreachable { reason }
    }

    /// Each situation a failed trial can end in, and the class it gets.
    #[test]
    fn every_way_a_goal_is_missed_has_its_class() {
        use FailureClass::*;
        let by_record = GoalEvidence {
            counted_by_record: true,
            ..goal(4, 3, GoalOutcome::Reached)
        };
        let cases: Vec<(&str, GoalEvidence, FailureClass)> = vec![
            (
                "stuck after every disturb",
                goal(
                    4,
                    3,
                    unreachable(Unreachable::StuckAfterDisturbs { disturbs: 4 }),
                ),
                StuckNeverParted,
            ),
            (
                "the blade stopped short every time",
                goal(
                    2,
                    1,
                    unreachable(Unreachable::BoardNotReached { attempts: 3 }),
                ),
                BladeNeverReachedBoard,
            ),
            (
                "pushes did not clear the path",
                goal(
                    4,
                    2,
                    unreachable(Unreachable::PathNotCleared {
                        rounds: 5,
                        colliding: vec![1],
                        at_wall: false,
                    }),
                ),
                BlockedPath,
            ),
            (
                "the blade does not fit between the walls",
                goal(3, 2, unreachable(Unreachable::FootprintTooLarge)),
                BlockedPath,
            ),
            (
                "it kept rolling away",
                goal(
                    2,
                    1,
                    unreachable(Unreachable::KeepsRollingAway { rolls: 3 }),
                ),
                RollMisjudged,
            ),
            (
                "the planner refused",
                goal(
                    6,
                    5,
                    unreachable(Unreachable::CutRefused {
                        refusal: CutRefusal::NoObject {
                            food: "apple".into(),
                        },
                    }),
                ),
                CutRefused,
            ),
            ("budget", goal(8, 6, GoalOutcome::BudgetExhausted), Budget),
            (
                "a cut split a neighbour too",
                goal(3, 4, GoalOutcome::Exceeded { observed: 4 }),
                OverCut,
            ),
            (
                "the camera saw more than there were",
                goal(3, 2, GoalOutcome::Exceeded { observed: 4 }),
                VisionMiscount,
            ),
            (
                "reached by a count the camera merged",
                goal(3, 4, GoalOutcome::Reached),
                VisionMiscount,
            ),
            (
                "reached by a count the camera split",
                goal(3, 2, GoalOutcome::Reached),
                VisionMiscount,
            ),
            (
                "reached by a record count of a cut that did not split",
                by_record,
                RollMisjudged,
            ),
            (
                "reached, and over by a crumb a grazing blade clipped off",
                GoalEvidence {
                    crumbs: 1,
                    ..goal(4, 5, GoalOutcome::Reached)
                },
                CrumbClipped,
            ),
            (
                "over by more than its crumbs: the camera merged pieces too",
                GoalEvidence {
                    crumbs: 1,
                    ..goal(4, 6, GoalOutcome::Reached)
                },
                VisionMiscount,
            ),
            (
                "a crumb beside a goal given up: the loop's reason stands",
                GoalEvidence {
                    crumbs: 1,
                    ..goal(
                        2,
                        3,
                        unreachable(Unreachable::BoardNotReached { attempts: 3 }),
                    )
                },
                BladeNeverReachedBoard,
            ),
        ];
        for (situation, g, class) in cases {
            assert_eq!(classify(false, false, &[g]), Some(class), "{situation}");
        }
    }

    #[test]
    fn a_success_has_no_class_and_an_error_is_a_stop() {
        let met = goal(2, 2, GoalOutcome::Reached);
        assert_eq!(classify(true, false, std::slice::from_ref(&met)), None);
        assert_eq!(classify(false, true, &[]), Some(FailureClass::Stopped));
    }

    #[test]
    fn the_first_goal_the_truth_missed_carries_the_blame() {
        let met = goal(2, 2, GoalOutcome::Reached);
        let missed = goal(4, 3, GoalOutcome::BudgetExhausted);
        assert_eq!(
            classify(false, false, &[met, missed]),
            Some(FailureClass::Budget)
        );
    }

    #[test]
    fn the_tally_counts_each_class_and_its_worst_share() {
        let t = FailureTally::of([
            None,
            Some(FailureClass::Budget),
            Some(FailureClass::Budget),
            Some(FailureClass::BlockedPath),
        ]);
        assert_eq!(t.trials, 4);
        assert_eq!(t.by_class.get(&FailureClass::Budget), Some(&2));
        assert!((t.worst_share() - 0.5).abs() < 1e-12);
        let md = t.markdown();
        assert!(md.contains("| action budget spent | 2 | 50.0 % |"), "{md}");
        assert!(md.contains("| blocked path | 1 | 25.0 % |"), "{md}");
        assert!(
            FailureTally::of([None])
                .markdown()
                .contains("No trial failed")
        );
    }
}
