//! The autonomous chop loop (Algorithm 1 of the RoboChop paper, made
//! robust), as a driver over [`LoopIo`], which the caller implements
//! (lockstep plant, the processes over iceoryx2, or a test's fake).
//!
//! The loop sees only [`Detections`] and [`SkillResult`]s, never the
//! plant's ground truth. For each goal in turn:
//!
//! 1. Observe once at the start; a goal asking for fewer pieces than are
//!    already on the board stops the run with
//!    [`LoopError::TargetBelowBoard`] before anything moves.
//! 2. While the food's count is below its target:
//!    - if the count is below the one expected after the last counted cut
//!      (pieces stuck together), disturb at that cut and observe, at most
//!      [`LoopConfig::max_disturbs`] times in a row. When the pieces still
//!      read as one, the cut counts by the robot's record and its line is
//!      kept as a seam that splits the mask ([`super::seams`],
//!      [`LoopConfig::trust_cut_record`]); from then on the count is never
//!      below the start plus the cuts counted. Where the cut could roll its
//!      piece and the piece lay beside the cut's line on the first look
//!      after the cut, rather than across it, it rolled a little instead:
//!      not counted, planned again;
//!    - else plan the cut on the largest piece ([`plan_cut`]), check the
//!      blade's footprint against the walls and the other pieces' contours,
//!      push the target off a wall or each colliding neighbour out of the
//!      way, observe and re-plan (the target may have moved), at most
//!      [`LoopConfig::max_clear_rounds`] rounds; then cut and observe.
//!    - A cut whose result says the board was not reached is not counted
//!      and is retried (re-planned), at most [`LoopConfig::max_cut_retries`]
//!      times in a row.
//!    - A cut that reached the board without raising the count, where a
//!      roll is possible (a whole apple, or long produce cut lengthwise),
//!      with no outline of the food left within half
//!      [`LoopConfig::roll_tolerance_m`] of the cut, or no centroid within
//!      2.5 times it, means the target rolled away: not counted,
//!      re-planned, at most [`LoopConfig::max_roll_replans`] times in a row.
//!      Otherwise the pieces are taken to be stuck (disturb).
//! 3. A goal that cannot be reached (a cut refused for the minimum piece
//!    size, retries exhausted, a path that cannot be cleared) ends with an
//!    [`Unreachable`] reason and the loop moves on to the next goal. The
//!    whole run is bounded by [`LoopConfig::max_actions`]: a skill starts
//!    only when it and the observation after it fit in the budget.
//!
//! Every observation, decision, action and note goes to a [`RecordSink`].

use robochop_shared::cell::BoardGeometry;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{
    DetectedObject, Detections, SkillFailure, SkillKind, SkillRequest, SkillState, Validate,
};
use serde::{Deserialize, Serialize};

use super::blade_placement::place_blade;
use super::collision::{BladeFootprint, WallCheck, colliding_objects, wall_check};
use super::cut_plan::{CutPlan, CutRefusal, count_of, pieces_by_area, plan_cut, plan_cut_on};
use super::geometry::{
    centroid_xy, clip_half_plane, distance, distance_to_outline, object_polygon, point_in_polygon,
    signed_area, unit,
};
use super::goals::{CutStyle, Goal};
use super::loop_config::{ConfigError, LoopConfig};
use super::push_plan::{PushPlan, PushReason, plan_neighbour_push, plan_wall_push};
use super::run_record::{
    ActionRecord, Decision, DecisionRecord, FoodCount, Note, NoteRecord, ObservationRecord,
    RECORD_VERSION, RecordError, RecordSink, RunEvent, SkillOutcome, kind_name,
};
use super::seams::{Seam, follow, split_view};
use crate::executor::SkillResult;

/// What the loop needs from the robot and the vision.
pub trait LoopIo {
    /// Moves to the observe pose, captures a fresh frame and returns the
    /// detections for it (newer than the call). Errors: timeouts, late
    /// frames and the like.
    fn observe(&mut self) -> Result<Detections, LoopIoError>;
    /// Runs one skill (cut, push, disturb, home) to completion.
    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError>;
}

/// A [`LoopIo`] call failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopIoError {
    /// Nothing came in time.
    #[error("timed out waiting for {what}")]
    Timeout {
        /// What was waited for.
        what: String,
    },
    /// The frame was older than asked for.
    #[error("stale frame: {detail}")]
    StaleFrame {
        /// Which frame and why.
        detail: String,
    },
    /// The detections did not validate (found by the loop).
    #[error("invalid detections: {detail}")]
    InvalidDetections {
        /// The validation error.
        detail: String,
    },
    /// A stop signal (SIGINT / SIGTERM) ended the call; the loop stops
    /// without retrying.
    #[error("interrupted by a stop signal")]
    Interrupted,
    /// The robot, the vision or the transport failed.
    #[error("{detail}")]
    Backend {
        /// What failed.
        detail: String,
    },
}

/// The run stopped.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// A goal asks for fewer pieces than are already on the board (checked
    /// before anything moves).
    #[error(
        "the goal asks for {target} {food} piece(s) but {observed} are already on the board; \
         cutting cannot reduce the count"
    )]
    TargetBelowBoard {
        /// The food.
        food: String,
        /// Pieces asked for.
        target: u32,
        /// Pieces seen.
        observed: u32,
    },
    /// Two goals name the same food.
    #[error("two goals for {food}")]
    DuplicateGoal {
        /// The food.
        food: String,
    },
    /// Observing failed more often than [`LoopConfig::observe_retries`]
    /// allows (or was interrupted by a stop signal).
    #[error("observing failed {attempts} time(s) in a row, last: {last}")]
    Observe {
        /// Attempts made.
        attempts: u32,
        /// The last error.
        last: LoopIoError,
    },
    /// A skill could not be run.
    #[error("running {kind} failed: {source}")]
    Skill {
        /// The skill.
        kind: String,
        /// Why.
        source: LoopIoError,
    },
    /// The run record could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The settings are out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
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
    /// Pieces seen when work on it began.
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
}

impl LoopReport {
    /// True when every goal was reached, as observed.
    pub fn all_reached(&self) -> bool {
        self.goals
            .iter()
            .all(|g| matches!(g.outcome, GoalOutcome::Reached))
    }
}

/// The loop's settings and the board it works on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChopLoop {
    config: LoopConfig,
    board: BoardGeometry,
}

impl ChopLoop {
    /// A loop with `config` (validated) on `board`.
    pub fn new(config: LoopConfig, board: BoardGeometry) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self { config, board })
    }

    /// The settings.
    pub fn config(&self) -> &LoopConfig {
        &self.config
    }

    /// Works through `goals` in order with `io`, recording every step to
    /// `sink`. Unreachable goals are reported in the [`LoopReport`]; errors
    /// are a target below the board's count, duplicate goals, I/O that
    /// keeps failing and a failing record.
    pub fn run<I, S>(
        &self,
        goals: &[Goal],
        io: &mut I,
        sink: &mut S,
    ) -> Result<LoopReport, LoopError>
    where
        I: LoopIo + ?Sized,
        S: RecordSink + ?Sized,
    {
        let mut run = Run {
            cfg: &self.config,
            board: &self.board,
            io,
            sink,
            actions: ActionCounts::default(),
            next_id: 1,
            view: Detections::default(),
            seams: Vec::new(),
            last_sequence: None,
        };
        let result = run.all(goals);
        if let Err(e) = &result {
            // Best effort: the record's own failure is the error then.
            if !matches!(e, LoopError::Record(_)) {
                let step = run.actions.total();
                run.sink.record(&RunEvent::Aborted {
                    step,
                    error: e.to_string(),
                })?;
            }
        }
        result
    }
}

struct Run<'a, I: ?Sized, S: ?Sized> {
    cfg: &'a LoopConfig,
    board: &'a BoardGeometry,
    io: &'a mut I,
    sink: &'a mut S,
    actions: ActionCounts,
    next_id: u64,
    /// The last good observation with the [`Seam`]s applied: what counting and planning see.
    view: Detections,
    /// Cuts whose pieces the camera reads as one (see [`super::seams`]).
    seams: Vec<Seam>,
    /// Its frame sequence; `None` before the first.
    last_sequence: Option<u64>,
}

/// Whether a cut of `food` in `style` can roll the piece from under the
/// blade: a whole round fruit (`round`: its outline fills most of the
/// circle on its longest diameter) under any blade, long produce only
/// lengthwise, where the blade presses along its round side (the paper's
/// failure). A cut fruit lies on its flat face, and across a cucumber or
/// carrot nothing rolls: a cut there that left no more pieces in view left
/// them together, however they moved.
fn rolls_possible(food: FoodClass, style: CutStyle, round: bool) -> bool {
    match food {
        FoodClass::Apple => round,
        _ => style == CutStyle::Long,
    }
}

/// A whole round fruit seen from above fills at least this fraction of the
/// circle on its longest diameter (a half fills 0.5, a quarter less).
const ROUND_FILL: f64 = 0.75;

/// Whether `object`'s outline is round: see [`ROUND_FILL`].
fn is_round(object: &DetectedObject) -> bool {
    let d = f64::from(object.longest_diameter_m());
    d > 0.0 && f64::from(object.area_board_m2) >= ROUND_FILL * std::f64::consts::FRAC_PI_4 * d * d
}

/// After a cut, a target whose nearest centroid lies more than this many
/// [`LoopConfig::roll_tolerance_m`] from the cut point has rolled away even
/// when its outline still reaches the end of the blade's slide: a stuck
/// pair that slid with the blade stays within the slide (2 cm).
const ROLL_CENTROID_FACTOR: f64 = 2.5;

/// Where the target should be after a round of pushes.
fn expected_target_xy(plan: &CutPlan, pushes: &[PushPlan]) -> [f64; 2] {
    pushes
        .iter()
        .find(|p| p.reason == PushReason::Wall)
        .map_or(plan.cut_board_xy_m, PushPlan::predicted_centroid_board_m)
}

/// Distance from `xy` to the nearest piece of `food`.
fn nearest_of(detections: &Detections, food: FoodClass, xy: [f64; 2]) -> Option<f64> {
    detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .map(|o| distance(centroid_xy(o), xy))
        .min_by(f64::total_cmp)
}

/// Where the seam of a cut's pieces is now, if they are still together:
/// the cut point, or the end of the blade's slide when the nearest piece of
/// the food sits nearer that (the stuck pair slid with the blade).
fn seam_after(plan: &CutPlan, detections: &Detections, food: FoodClass) -> [f64; 2] {
    let swept = plan.swept_board_xy_m();
    let at_cut = nearest_of(detections, food, plan.cut_board_xy_m);
    let at_swept = nearest_of(detections, food, swept);
    match (at_cut, at_swept) {
        (Some(c), Some(s)) if s < c => swept,
        _ => plan.cut_board_xy_m,
    }
}

/// Smallest share of a piece's area on either side of a cut line for the
/// line to count as running through it.
const STRADDLE_MIN_SHARE: f64 = 0.2;

/// Largest ratio between the target's mask area before a cut and a piece's
/// after it (either way) for the piece to be the target, whole.
const WHOLE_AREA_RATIO: f64 = 1.3;

/// Whether the target rolled clear of the cut, judged on the first look
/// after it. The blade reached the board, so a piece that rolled from
/// under it lies beside the cut's line, whole. Glued halves lie across the
/// line, through the cut point or through the end of the blade's slide
/// (they slid with it), with at least [`STRADDLE_MIN_SHARE`] of their area
/// on each side. So: no piece of `food` within `reach_m` of either point
/// lies across the line through either, and one of them has the target's
/// area (within [`WHOLE_AREA_RATIO`]); a half that merged in the picture
/// with a neighbour has neither, and keeps the record.
fn rolled_clear_of_cut(
    detections: &Detections,
    food: FoodClass,
    plan: &CutPlan,
    reach_m: f64,
) -> bool {
    let points = [plan.cut_board_xy_m, plan.swept_board_xy_m()];
    let normal = unit(plan.angle_rad + std::f64::consts::FRAC_PI_2);
    let near: Vec<(Vec<[f64; 2]>, f64)> = detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .map(|o| (object_polygon(o), f64::from(o.area_board_m2)))
        .filter(|(poly, _)| poly.len() >= 3 && signed_area(poly).abs() > 0.0)
        .filter(|(poly, _)| {
            points
                .iter()
                .any(|&xy| point_in_polygon(xy, poly) || distance_to_outline(xy, poly) <= reach_m)
        })
        .collect();
    let across = near.iter().any(|(poly, _)| {
        let total = signed_area(poly).abs();
        points.iter().any(|&xy| {
            let one_side = signed_area(&clip_half_plane(poly, xy, normal)).abs() / total;
            one_side.min(1.0 - one_side) >= STRADDLE_MIN_SHARE
        })
    });
    let whole = near.iter().any(|&(_, area_m2)| {
        area_m2 > 0.0
            && plan.target_area_m2 > 0.0
            && (area_m2 / plan.target_area_m2).max(plan.target_area_m2 / area_m2)
                <= WHOLE_AREA_RATIO
    });
    !across && whole
}

/// Whether some piece of `food` covers the point `xy`: its outline contains
/// it or passes within `tolerance_m` of it. Pieces stuck together after a
/// cut still cover the cut point (it is on their seam, which the outline of
/// the larger half may leave just outside); a piece that rolled off the
/// blade's line no longer does.
fn covered(detections: &Detections, food: FoodClass, xy: [f64; 2], tolerance_m: f64) -> bool {
    detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .any(|o| {
            let poly = object_polygon(o);
            point_in_polygon(xy, &poly) || distance_to_outline(xy, &poly) <= tolerance_m
        })
}

fn counts(detections: &Detections) -> Vec<FoodCount> {
    FoodClass::ALL
        .iter()
        .map(|&food| FoodCount {
            food,
            count: count_of(detections, food),
        })
        .collect()
}

impl<I: LoopIo + ?Sized, S: RecordSink + ?Sized> Run<'_, I, S> {
    fn all(&mut self, goals: &[Goal]) -> Result<LoopReport, LoopError> {
        self.sink.record(&RunEvent::Started {
            version: RECORD_VERSION,
            goals: goals.to_vec(),
            config: *self.cfg,
            board_half_extents_m: self.board.half_extents_m(),
        })?;
        for (i, g) in goals.iter().enumerate() {
            if goals[..i].iter().any(|h| h.food == g.food) {
                return Err(LoopError::DuplicateGoal {
                    food: g.food.name().into(),
                });
            }
        }
        let first = self.observe()?;
        for g in goals {
            let observed = count_of(&first, g.food);
            if observed > g.pieces {
                self.note(
                    g.food,
                    Note::TargetBelowBoard {
                        target: g.pieces,
                        observed,
                    },
                )?;
                return Err(LoopError::TargetBelowBoard {
                    food: g.food.name().into(),
                    target: g.pieces,
                    observed,
                });
            }
        }
        let mut reports = Vec::with_capacity(goals.len());
        for g in goals {
            let report = self.goal(g)?;
            self.sink.record(&RunEvent::GoalFinished(report.clone()))?;
            reports.push(report);
        }
        let report = LoopReport {
            goals: reports,
            actions: self.actions,
            observed_counts: counts(self.current()),
        };
        self.sink.record(&RunEvent::Finished {
            report: report.clone(),
        })?;
        Ok(report)
    }

    /// The newest observation with the kept seams splitting their masks.
    fn current(&self) -> &Detections {
        &self.view
    }

    fn count(&self, food: FoodClass) -> u32 {
        count_of(self.current(), food)
    }

    /// True when `skills` skills and the observation after them fit in the budget.
    fn room_for(&self, skills: u32) -> bool {
        // The `+ 1` observation: `total + skills + 1 <= max`.
        self.actions.total() + skills < self.cfg.max_actions
    }

    fn note(&mut self, food: FoodClass, note: Note) -> Result<(), LoopError> {
        let step = self.actions.total();
        self.sink
            .record(&RunEvent::Note(NoteRecord { step, food, note }))?;
        Ok(())
    }

    /// Observes, retrying failed, stale (not newer than the last frame) and
    /// invalid observations.
    fn observe(&mut self) -> Result<Detections, LoopError> {
        let mut attempt = 0;
        loop {
            attempt += 1;
            self.actions.observe += 1;
            let step = self.actions.total();
            let result = self.io.observe().and_then(|d| {
                d.validate().map_err(|e| LoopIoError::InvalidDetections {
                    detail: format!("{e:?}"),
                })?;
                match self.last_sequence {
                    Some(last) if d.frame_sequence <= last => Err(LoopIoError::StaleFrame {
                        detail: format!(
                            "frame {} is not newer than frame {last}",
                            d.frame_sequence
                        ),
                    }),
                    _ => Ok(d),
                }
            });
            match result {
                Ok(d) => {
                    self.sink
                        .record(&RunEvent::Observation(Box::new(ObservationRecord {
                            step,
                            counts: counts(&d),
                            detections: d,
                        })))?;
                    self.last_sequence = Some(d.frame_sequence);
                    for seam in follow(&mut self.seams, &d) {
                        self.note(
                            seam.food,
                            Note::SeamDropped {
                                seam_board_xy_m: seam.board_xy_m,
                            },
                        )?;
                    }
                    self.view = split_view(&d, &self.seams);
                    return Ok(d);
                }
                Err(e) => {
                    self.sink.record(&RunEvent::ObserveFailed {
                        step,
                        attempt,
                        error: e.to_string(),
                    })?;
                    if attempt > self.cfg.observe_retries || e == LoopIoError::Interrupted {
                        return Err(LoopError::Observe {
                            attempts: attempt,
                            last: e,
                        });
                    }
                }
            }
        }
    }

    /// Runs one skill, counting and recording it.
    fn act(&mut self, request: SkillRequest, purpose: String) -> Result<SkillResult, LoopError> {
        let step = self.actions.total();
        match request.kind() {
            Some(SkillKind::Cut) => self.actions.cut += 1,
            Some(SkillKind::Push) => self.actions.push += 1,
            Some(SkillKind::Disturb) => self.actions.disturb += 1,
            Some(SkillKind::Home) => self.actions.home += 1,
            Some(SkillKind::Observe) | None => self.actions.observe += 1,
        }
        let kind = kind_name(&request).to_owned();
        let result = self.io.run_skill(&request);
        self.sink.record(&RunEvent::Action(ActionRecord {
            step,
            kind: kind.clone(),
            purpose,
            request,
            result: result.as_ref().ok().map(SkillOutcome::from),
            error: result.as_ref().err().map(ToString::to_string),
        }))?;
        result.map_err(|source| LoopError::Skill { kind, source })
    }

    fn next_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// Notes and records that `alt` is cut because `blocked`'s path is not
    /// clear.
    fn cut_elsewhere(
        &mut self,
        food: FoodClass,
        blocked: &CutPlan,
        alt: &CutPlan,
        footprint: BladeFootprint,
    ) -> Result<(), LoopError> {
        self.note(
            food,
            Note::CutElsewhere {
                blocked_index: blocked.target_index,
                instead_index: alt.target_index,
            },
        )?;
        let step = self.actions.total();
        self.sink.record(&RunEvent::Decision(DecisionRecord {
            step,
            cut: alt.clone(),
            footprint,
            colliding: Vec::new(),
            wall: WallCheck::Clear,
            pushes: Vec::new(),
            decision: Decision::Cut,
        }))?;
        Ok(())
    }

    /// Another piece of `food` (largest first, not `blocked`, at least
    /// `min_area_m2`) whose cut is allowed and whose blade footprint is
    /// already clear of walls and neighbours, with that footprint.
    fn clear_alternative(
        &self,
        food: FoodClass,
        style: CutStyle,
        blocked: usize,
        min_area_m2: f64,
        cfg: &LoopConfig,
    ) -> Option<(CutPlan, BladeFootprint)> {
        let detections = self.current();
        pieces_by_area(detections, food)
            .into_iter()
            .filter(|&i| i != blocked)
            .filter(|&i| {
                detections
                    .objects()
                    .get(i)
                    .is_some_and(|o| f64::from(o.area_board_m2) >= min_area_m2)
            })
            .find_map(|i| {
                let plan = plan_cut_on(detections, i, style, cfg).ok()?;
                let plan = place_blade(&plan, detections, self.board, cfg);
                let footprint = BladeFootprint::for_cut(&plan, cfg);
                let clear = wall_check(&footprint, self.board, cfg.wall_clearance_m)
                    == WallCheck::Clear
                    && colliding_objects(&footprint, detections, i).is_empty();
                clear.then_some((plan, footprint))
            })
    }

    fn finish(&self, goal: &Goal, start: u32, cuts: u32, outcome: GoalOutcome) -> GoalReport {
        GoalReport {
            goal: *goal,
            outcome,
            observed_at_start: start,
            observed_at_end: self.count(goal.food),
            cuts_counted: cuts,
        }
    }

    fn goal(&mut self, goal: &Goal) -> Result<GoalReport, LoopError> {
        let food = goal.food;
        let cfg = *self.cfg;
        let start = self.count(food);
        let mut expected = start;
        let mut cuts = 0;
        let mut disturbs = 0;
        let mut cut_failures = 0;
        let mut rolls = 0;
        // Cuts found not to have split the piece (bounded per goal).
        let mut uncut = 0;
        let mut last_cut: Option<CutPlan> = None;
        // Whether the last cut's target was a whole round fruit.
        let mut last_round = false;
        // Whether the piece lay beside the last cut's line on the first look
        // after it (see `rolled_clear_of_cut`); unset until that look.
        let mut beside_after_cut: Option<bool> = None;
        let unreachable = |reason| GoalOutcome::Unreachable { reason };

        'goal: loop {
            let n = self.count(food);
            if n < expected
                && let Some(cut) = &last_cut
            {
                // Judged on the first look after the cut: a disturb can turn
                // a whole piece that lay beside the line across it.
                let beside_line = *beside_after_cut.get_or_insert_with(|| {
                    let reach_m = 2.0 * cfg.roll_tolerance_m;
                    rolls_possible(food, cut.style, last_round)
                        && rolled_clear_of_cut(self.current(), food, cut, reach_m)
                });
                // Why the last cut is found not to have split its piece.
                let not_split: String;
                let acted = disturbs < cfg.max_disturbs;
                if !acted {
                    if !cfg.trust_cut_record {
                        let reason = Unreachable::StuckAfterDisturbs { disturbs };
                        return Ok(self.finish(goal, start, cuts, unreachable(reason)));
                    }
                    if !beside_line {
                        // The pieces still read as one, across the cut's
                        // line: count the cut by the robot's record, and keep
                        // its line to split the mask.
                        let xy = seam_after(cut, self.current(), food);
                        let seam = Seam::on(
                            self.current(),
                            food,
                            xy,
                            cut.angle_rad,
                            cfg.roll_tolerance_m,
                        );
                        self.note(
                            food,
                            Note::CountFromRecord {
                                observed: n,
                                expected,
                                seam_board_xy_m: seam.map(|s| s.board_xy_m),
                                seam_angle_rad: cut.angle_rad,
                            },
                        )?;
                        if let Some(seam) = seam {
                            self.seams.push(seam);
                            self.view = split_view(&self.view, &[seam]);
                        }
                        last_cut = None;
                        disturbs = 0;
                        expected = self.count(food);
                        continue 'goal;
                    }
                    // The piece lay beside the cut's line: it rolled from
                    // under the blade, a little, and the cut split nothing.
                    not_split = "still one piece after the disturbs, and it lay beside the \
                                 cut's line: counted as a roll"
                        .to_owned();
                } else {
                    if !self.room_for(1) {
                        return Ok(self.finish(goal, start, cuts, GoalOutcome::BudgetExhausted));
                    }
                    let (xy, angle) = (seam_after(cut, self.current(), food), cut.angle_rad);
                    self.note(
                        food,
                        Note::Stuck {
                            observed: n,
                            expected,
                        },
                    )?;
                    let id = self.next_id();
                    if disturbs % 2 == 1 && cfg.separate_push_m > 0.0 {
                        // Slide the blade down the cut and sweep the pieces
                        // on the side towards the board's centre away from it.
                        let (s, c) = angle.sin_cos();
                        let mut n = [-s, c];
                        if n[0] * -xy[0] + n[1] * -xy[1] < 0.0 {
                            n = [-n[0], -n[1]];
                        }
                        let to = [
                            xy[0] + n[0] * cfg.separate_push_m,
                            xy[1] + n[1] * cfg.separate_push_m,
                        ];
                        let purpose = format!("push the {food:?} pieces at the last cut apart");
                        self.act(SkillRequest::push(id, xy, to, cfg.push_force_n), purpose)?;
                        disturbs += 1;
                        self.observe()?;
                        continue 'goal;
                    }
                    let purpose = format!("separate {food:?} pieces stuck at the last cut");
                    let r = self.act(
                        SkillRequest::disturb(id, xy, angle, cfg.disturb_force_n),
                        purpose,
                    )?;
                    if r.state != SkillState::Failed
                        || r.failure != SkillFailure::Reflex
                        || !rolls_possible(food, cut.style, last_round)
                    {
                        disturbs += 1;
                        self.observe()?;
                        continue 'goal;
                    }
                    // The blade met a whole piece where the cut should be:
                    // the cut did not split it (it rolled or slid from under
                    // the blade). Across a piece nothing rolls, so there the
                    // blade met one of the pieces beside the seam.
                    not_split = format!(
                        "the disturb met a whole piece in the cut line: {}",
                        r.detail
                    );
                }
                // The cut is not counted and is planned again, at most
                // `max_roll_replans` times in a goal.
                self.note(food, Note::CutNotCounted { reason: not_split })?;
                cuts = cuts.saturating_sub(1);
                uncut += 1;
                if uncut > cfg.max_roll_replans {
                    let reason = Unreachable::KeepsRollingAway { rolls: uncut };
                    return Ok(self.finish(goal, start, cuts, unreachable(reason)));
                }
                expected = n;
                last_cut = None;
                disturbs = 0;
                if acted {
                    self.observe()?;
                }
                continue 'goal;
            }
            // Pieces do not merge on a board; the camera merges touching
            // ones. With the record trusted, the count is never below the
            // start plus the cuts counted.
            let floor = if cfg.trust_cut_record {
                start + cuts
            } else {
                0
            };
            let counted = n.max(floor);
            if counted >= goal.pieces {
                let outcome = if counted == goal.pieces {
                    GoalOutcome::Reached
                } else {
                    GoalOutcome::Exceeded { observed: counted }
                };
                return Ok(self.finish(goal, start, cuts, outcome));
            }
            if n < expected {
                self.note(
                    food,
                    Note::CountDropped {
                        expected,
                        observed: n,
                    },
                )?;
                expected = n;
            } else if n > expected {
                self.note(
                    food,
                    Note::CountRose {
                        expected,
                        observed: n,
                    },
                )?;
                expected = n;
            }
            disturbs = 0;

            // Plan, and clear the blade's path.
            let mut rounds = 0;
            let plan = loop {
                let plan = match plan_cut(self.current(), food, goal.style, &cfg) {
                    Ok(p) => place_blade(&p, self.current(), self.board, &cfg),
                    Err(refusal) => {
                        self.note(
                            food,
                            Note::CutRefused {
                                refusal: refusal.clone(),
                            },
                        )?;
                        let reason = Unreachable::CutRefused { refusal };
                        return Ok(self.finish(goal, start, cuts, unreachable(reason)));
                    }
                };
                let footprint = BladeFootprint::for_cut(&plan, &cfg);
                let wall = wall_check(&footprint, self.board, cfg.wall_clearance_m);
                let colliding = colliding_objects(&footprint, self.current(), plan.target_index);
                let pushes: Vec<PushPlan> = match wall {
                    WallCheck::TooLarge => Vec::new(),
                    WallCheck::Shift { shift_board_m } => plan_wall_push(
                        self.current(),
                        plan.target_index,
                        &footprint,
                        shift_board_m,
                        self.board,
                        &cfg,
                    )
                    .into_iter()
                    .collect(),
                    WallCheck::Clear => colliding
                        .iter()
                        .filter_map(|&i| {
                            plan_neighbour_push(
                                self.current(),
                                plan.target_index,
                                i,
                                &footprint,
                                self.board,
                                &cfg,
                            )
                        })
                        .collect(),
                };
                let blocked = wall != WallCheck::Clear || !colliding.is_empty();
                if blocked
                    && rounds == 0
                    && let Some((alt, alt_footprint)) = self.clear_alternative(
                        food,
                        goal.style,
                        plan.target_index,
                        cfg.clear_piece_min_fraction * plan.target_area_m2,
                        &cfg,
                    )
                {
                    self.cut_elsewhere(food, &plan, &alt, alt_footprint)?;
                    break alt;
                }
                let decision = if wall == WallCheck::TooLarge
                    || (blocked && (rounds >= cfg.max_clear_rounds || pushes.is_empty()))
                {
                    Decision::GiveUp
                } else if blocked {
                    Decision::Push
                } else {
                    Decision::Cut
                };
                let step = self.actions.total();
                self.sink.record(&RunEvent::Decision(DecisionRecord {
                    step,
                    cut: plan.clone(),
                    footprint,
                    colliding: colliding.clone(),
                    wall,
                    pushes: pushes.clone(),
                    decision,
                }))?;
                match decision {
                    Decision::Cut => break plan,
                    Decision::GiveUp => {
                        if wall != WallCheck::TooLarge
                            && let Some((alt, alt_footprint)) = self.clear_alternative(
                                food,
                                goal.style,
                                plan.target_index,
                                0.0,
                                &cfg,
                            )
                        {
                            self.cut_elsewhere(food, &plan, &alt, alt_footprint)?;
                            break alt;
                        }
                        let reason = if wall == WallCheck::TooLarge {
                            Unreachable::FootprintTooLarge
                        } else {
                            Unreachable::PathNotCleared {
                                rounds,
                                colliding,
                                at_wall: wall != WallCheck::Clear,
                            }
                        };
                        return Ok(self.finish(goal, start, cuts, unreachable(reason)));
                    }
                    Decision::Push => {}
                }
                let skills = u32::try_from(pushes.len()).unwrap_or(u32::MAX);
                if !self.room_for(skills) {
                    return Ok(self.finish(goal, start, cuts, GoalOutcome::BudgetExhausted));
                }
                for p in &pushes {
                    let id = self.next_id();
                    let purpose = match p.reason {
                        PushReason::Wall => "push the target off the wall".to_owned(),
                        PushReason::Neighbour => {
                            format!("push object {} out of the blade's way", p.pushed_index)
                        }
                    };
                    self.act(p.request(id, cfg.push_force_n), purpose)?;
                }
                self.observe()?;
                rounds += 1;
                let expected_xy = expected_target_xy(&plan, &pushes);
                let nearest = nearest_of(self.current(), food, expected_xy);
                if nearest.is_none_or(|d| d > cfg.roll_tolerance_m) {
                    self.note(
                        food,
                        Note::TargetMoved {
                            expected_board_xy_m: expected_xy,
                            nearest_m: nearest,
                        },
                    )?;
                }
                if self.count(food) != n {
                    // A push changed the count (separated stuck pieces,
                    // merged two): start over from the count.
                    continue 'goal;
                }
            };

            // Cut.
            if !self.room_for(1) {
                return Ok(self.finish(goal, start, cuts, GoalOutcome::BudgetExhausted));
            }
            let id = self.next_id();
            let purpose = format!(
                "cut object {} ({:?}, {})",
                plan.target_index,
                food,
                plan.style.name()
            );
            let round = self
                .current()
                .objects()
                .get(plan.target_index)
                .is_some_and(is_round);
            let result = self.act(plan.request(id, cfg.cut_force_n), purpose)?;
            self.observe()?;
            if !result.board_reached {
                cut_failures += 1;
                self.note(
                    food,
                    Note::CutNotCounted {
                        reason: format!("{:?}: {}", result.failure, result.detail),
                    },
                )?;
                if cut_failures > cfg.max_cut_retries {
                    let reason = Unreachable::BoardNotReached {
                        attempts: cut_failures,
                    };
                    return Ok(self.finish(goal, start, cuts, unreachable(reason)));
                }
                continue 'goal;
            }
            cut_failures = 0;
            if self.count(food) <= n {
                // Pieces that stayed stuck slid with the blade: their seam
                // is where the slide ended, not where the cut went down.
                let seam = seam_after(&plan, self.current(), food);
                let nearest = nearest_of(self.current(), food, seam);
                // The outline decides, and the centroid only with a wide
                // tolerance: pieces the camera merges with others have their
                // centroid well off the cut. A whole piece that still covers
                // the cut is found by the disturb (it meets the piece).
                let from_cut = nearest_of(self.current(), food, plan.cut_board_xy_m);
                // A centroid still on the cut (within half the tolerance)
                // has not rolled, whatever its outline: a roll moves the
                // piece at least a centimetre sideways.
                let moved = from_cut.is_none_or(|d| {
                    d > ROLL_CENTROID_FACTOR * cfg.roll_tolerance_m
                        || (d > 0.5 * cfg.roll_tolerance_m
                            && !covered(self.current(), food, seam, 0.5 * cfg.roll_tolerance_m))
                });
                if moved && rolls_possible(food, plan.style, round) {
                    rolls += 1;
                    self.note(
                        food,
                        Note::RolledAway {
                            cut_board_xy_m: plan.cut_board_xy_m,
                            nearest_m: nearest,
                        },
                    )?;
                    if rolls > cfg.max_roll_replans {
                        let reason = Unreachable::KeepsRollingAway { rolls };
                        return Ok(self.finish(goal, start, cuts, unreachable(reason)));
                    }
                    continue 'goal;
                }
            }
            rolls = 0;
            cuts += 1;
            expected = n + 1;
            last_cut = Some(plan);
            beside_after_cut = None;
            last_round = round;
        }
    }
}
