//! What a run of the chop loop reports: per goal how it ended and why, the
//! actions run, and the counts in the last look.
//!
//! These are the loop's own verdicts, from what it saw (the plant's ground
//! truth judges separately). They live apart from the loop so that the run
//! record, which carries them in its events, depends on them and not on the
//! loop.

use robochop_shared::food::FoodClass;
use robochop_shared::messages::Detections;
use serde::{Deserialize, Serialize};

use super::cut_plan::{CutRefusal, count_of};
use super::goals::Goal;
#[cfg(doc)]
use super::loop_config::LoopConfig;

/// Pieces of one food seen in one observation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FoodCount {
    /// The food.
    #[serde(with = "super::goals::food_name")]
    pub food: FoodClass,
    /// How many pieces.
    pub count: u32,
}

/// Every food's count in `detections`, in [`FoodClass::ALL`] order.
pub fn food_counts(detections: &Detections) -> Vec<FoodCount> {
    FoodClass::ALL
        .iter()
        .map(|&food| FoodCount {
            food,
            count: count_of(detections, food),
        })
        .collect()
}

/// Why a goal cannot be reached.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "why", rename_all = "snake_case")]
pub enum Unreachable {
    /// No cut can be planned (no piece, or a piece would be too small).
    #[error("{refusal}")]
    CutRefused {
        /// Why.
        refusal: CutRefusal,
    },
    /// The pieces stayed stuck through every attempt to part them
    /// (disturbs and separating pushes, [`LoopConfig::max_disturbs`] in all).
    #[error("pieces still stuck after {disturbs} attempt(s) to part them (disturbs and pushes)")]
    StuckAfterDisturbs {
        /// Attempts made (disturbs and separating pushes).
        disturbs: u32,
    },
    /// The cut did not reach the board, every time.
    #[error("the blade did not reach the board in {attempts} cut(s)")]
    BoardNotReached {
        /// Cuts made.
        attempts: u32,
    },
    /// The blade's path could not be cleared by pushing.
    #[error("the blade's path is still blocked after {rounds} push round(s)")]
    PathNotCleared {
        /// Push rounds made.
        rounds: u32,
        /// Indices of the objects still in the way (last observation).
        colliding: Vec<usize>,
        /// Whether the footprint still reaches over a wall.
        at_wall: bool,
    },
    /// The blade's footprint does not fit between the walls at this angle.
    #[error("the blade does not fit between the walls at the planned angle")]
    FootprintTooLarge,
    /// The target rolled away from every cut.
    #[error("the target rolled away from {rolls} cut(s)")]
    KeepsRollingAway {
        /// Cuts it rolled away from.
        rolls: u32,
    },
}

/// How a goal ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum GoalOutcome {
    /// Exactly the target count is on the board.
    Reached,
    /// More pieces than asked for are on the board (a cut split more).
    Exceeded {
        /// Seen.
        observed: u32,
    },
    /// It cannot be reached; not attempted further.
    Unreachable {
        /// Why.
        reason: Unreachable,
    },
    /// The run's action budget ran out first.
    BudgetExhausted,
}

impl core::fmt::Display for GoalOutcome {
    /// How it ended, in words: every outcome but `Reached` says why.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GoalOutcome::Reached => write!(f, "reached"),
            GoalOutcome::Exceeded { observed } => write!(
                f,
                "exceeded: {observed} pieces seen (a cut split more than planned; cuts cannot be undone)"
            ),
            GoalOutcome::Unreachable { reason } => write!(f, "unreachable: {reason}"),
            GoalOutcome::BudgetExhausted => write!(
                f,
                "not reached: the run's action budget (chop_loop.max_actions) ran out first"
            ),
        }
    }
}

impl GoalOutcome {
    /// The reason, for an unreachable goal.
    pub fn unreachable(&self) -> Option<&Unreachable> {
        match self {
            GoalOutcome::Unreachable { reason } => Some(reason),
            _ => None,
        }
    }
}

/// One goal's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalReport {
    /// The goal.
    pub goal: Goal,
    /// How it ended.
    pub outcome: GoalOutcome,
    /// Pieces the goal counted from: the most any look showed before its
    /// first cut (see the chop loop's rule 3).
    pub observed_at_start: u32,
    /// Pieces seen when it ended.
    pub observed_at_end: u32,
    /// Cuts counted (reached the board, not rolled away).
    pub cuts_counted: u32,
}

/// Actions run, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ActionCounts {
    /// Observations (attempts, failed ones included).
    pub observe: u32,
    /// Cuts.
    pub cut: u32,
    /// Pushes.
    pub push: u32,
    /// Disturbs.
    pub disturb: u32,
    /// Home moves.
    pub home: u32,
}

impl ActionCounts {
    /// Every action.
    pub fn total(&self) -> u32 {
        self.observe + self.cut + self.push + self.disturb + self.home
    }
}

/// The run's result, as the loop saw it (ground truth judges separately).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopReport {
    /// Per goal, in order.
    pub goals: Vec<GoalReport>,
    /// Actions run.
    pub actions: ActionCounts,
    /// Counts in the last observation, every food.
    pub observed_counts: Vec<FoodCount>,
    /// Observations in which vision found more pieces than the detections
    /// message holds (`MAX_OBJECTS`) and dropped the least confident: their
    /// counts may be low. Zero in a trustworthy run.
    #[serde(default)]
    pub truncated_observations: u32,
}

impl LoopReport {
    /// One line per goal not reached: the food, the count seen against the
    /// target, and why.
    pub fn shortfalls(&self) -> Vec<String> {
        let mut lines: Vec<String> = self
            .goals
            .iter()
            .filter(|g| !matches!(g.outcome, GoalOutcome::Reached))
            .map(|g| {
                format!(
                    "{}: {} of {} pieces seen, {}",
                    g.goal.food.name(),
                    g.observed_at_end,
                    g.goal.pieces,
                    g.outcome
                )
            })
            .collect();
        if self.truncated_observations > 0 {
            lines.push(format!(
                "{} observation(s) held more pieces than the detections message carries ({}): their counts may be low",
                self.truncated_observations,
                robochop_shared::messages::MAX_OBJECTS
            ));
        }
        lines
    }

    /// True when every goal was reached, as observed.
    pub fn all_reached(&self) -> bool {
        self.goals
            .iter()
            .all(|g| matches!(g.outcome, GoalOutcome::Reached))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::goals::CutStyle;

    fn report(outcome: GoalOutcome) -> LoopReport {
        LoopReport {
            goals: vec![GoalReport {
                goal: Goal {
                    food: FoodClass::Apple,
                    pieces: 4,
                    style: CutStyle::Even,
                },
                outcome,
                observed_at_start: 1,
                observed_at_end: 3,
                cuts_counted: 2,
            }],
            actions: ActionCounts::default(),
            observed_counts: Vec::new(),
            truncated_observations: 0,
        }
    }

    #[test]
    fn every_goal_not_reached_says_why() {
        assert!(report(GoalOutcome::Reached).shortfalls().is_empty());
        let budget = report(GoalOutcome::BudgetExhausted).shortfalls();
        assert_eq!(budget.len(), 1);
        assert!(
            budget[0].starts_with("apple: 3 of 4 pieces seen") && budget[0].contains("max_actions"),
            "{budget:?}"
        );
        let stuck = report(GoalOutcome::Unreachable {
            reason: Unreachable::StuckAfterDisturbs { disturbs: 3 },
        })
        .shortfalls();
        assert!(stuck[0].contains("still stuck after 3"), "{stuck:?}");
        let over = report(GoalOutcome::Exceeded { observed: 5 }).shortfalls();
        assert!(over[0].contains("5 pieces seen"), "{over:?}");
        let mut truncated = report(GoalOutcome::Reached);
        truncated.truncated_observations = 2;
        let lines = truncated.shortfalls();
        assert_eq!(lines.len(), 1);
        assert!(lines[0].contains("counts may be low"), "{lines:?}");
    }
}
