//! The autonomous chop loop (Algorithm 1 of the RoboChop paper, made
//! robust), as a driver over [`LoopIo`], which the caller implements
//! (lockstep plant, the processes over iceoryx2, or a test's fake).
//!
//! This doc states the loop's rules, once; the judgement of what a cut did
//! is stated in [`super::cut_judgement`]. The loop sees only [`Detections`]
//! and [`SkillResult`]s, never the plant's ground truth, so every rule works
//! from the masks and the robot's record.
//!
//! **The run.** Duplicate goals stop it with [`LoopError::DuplicateGoal`].
//! It observes once at the start; a goal asking for fewer pieces than are
//! already on the board stops it with [`LoopError::TargetBelowBoard`] before
//! anything moves (cutting cannot reduce a count). The goals are then
//! worked on in order; one that cannot be reached ends with an
//! [`Unreachable`] reason and the loop moves on to the next. The whole run
//! is bounded by [`LoopConfig::max_actions`]: a skill (or a round of pushes)
//! starts only when it and the observation after it fit in the budget,
//! else the goal ends as [`GoalOutcome::BudgetExhausted`]. Observing retries
//! failed, stale (not newer than the last frame) and invalid observations,
//! [`LoopConfig::observe_retries`] times in a row, and never after a stop
//! signal or an observe move the arm stopped on contact
//! ([`LoopIoError::retryable`]).
//!
//! **Each look at the board** (one pass of a goal's loop, on the newest
//! observation with the kept seams splitting their masks):
//!
//! 1. *Stuck pieces.* Fewer pieces than the last counted cut should have
//!    left means the camera reads its pieces as one. A cut whose pieces
//!    were all seen on the look after it is done with: a later drop in the
//!    count comes from a push that pressed pieces together in view, and
//!    the expectation follows it (rule 3) rather than disturbing that cut. Whether the piece lay
//!    beside the cut's line is judged on the first such look. The loop
//!    disturbs at the cut's seam and looks again, every second attempt a
//!    separating push instead ([`LoopConfig::separate_push_m`]: turning the
//!    blade frees pieces that stick, only a push opens a gap the camera
//!    sees), at most [`LoopConfig::max_disturbs`] attempts in a row. When
//!    they are spent, the pieces are stuck for good (goal unreachable)
//!    unless [`LoopConfig::trust_cut_record`]; with it, the cut counts by
//!    the robot's record and its line is kept as a seam that splits the
//!    mask ([`super::seams`]; turned as far as the mask's axis turned since
//!    the cut, since a disturb can turn a stuck pair), except where the
//!    piece lay beside the line: then it rolled a little and the cut split
//!    nothing.
//! 2. *Uncut.* A cut found that way not to have split its piece, or one
//!    whose first disturb met a whole piece in the cut line (it stopped on
//!    the reflex after a cut that could roll its piece; later ones come
//!    after a separating push has moved the pieces), is no longer counted
//!    and is planned again, at most [`LoopConfig::max_roll_replans`] times
//!    in a goal.
//! 3. *Target.* The goal's start is the most pieces of its food any look
//!    has shown before the goal's first cut: no goal cuts another's food,
//!    so nothing makes or removes a piece of it before then, and a look
//!    showing fewer saw touching pieces merged. The count, never below the
//!    start plus the cuts counted when the record is trusted (pieces do not
//!    merge on a board; the camera merges touching ones), and then never
//!    above the start plus one piece per piece the goal's cuts went
//!    through, counted or not (a cut makes at most one piece more of each
//!    piece it cuts; a look showing more is the camera reading one piece as
//!    two), at or above the target ends the goal: reached, or exceeded.
//!    Otherwise the expectation follows what is seen (a push can merge two
//!    pieces in view or part stuck ones).
//! 4. *Plan and clear.* Plan the cut on the largest piece ([`plan_cut`]:
//!    a cut leaving a piece too small to count, or longer than the blade,
//!    is refused; the next largest piece is planned on instead, since which
//!    piece is cut does not change the count, and the goal is unreachable
//!    only when every piece refuses) and place the blade along its line.
//!    When the count (rule 3) holds pieces no mask shows, that many masks
//!    hold two pieces or more, the largest the likeliest, and a cut across
//!    one cuts both and makes a piece more than counted: those largest
//!    masks are passed over for the next largest piece that can be cut
//!    ([`super::run_record::Note::LargestMayHoldTwo`]). Which mask holds
//!    two, the areas say better than the size ([`super::area_ledger`]: the
//!    pieces seen before the goal's first cut, then those its counted cuts
//!    planned): while the ledger holds more pieces than the camera shows
//!    masks (before any seam splits one; a kept seam can split a single
//!    piece while a merge elsewhere goes unseen), a planned piece whose
//!    mask no piece's area explains but two pieces' do is two lying
//!    together, its centroid on their joint, where a cut splits neither
//!    and parts them in view. The largest piece that is one is cut
//!    instead, and the pair only when none can be
//!    ([`super::run_record::Note::AreaHoldsTwo`]). Check the blade's
//!    footprint against the walls and the other pieces' contours. A piece
//!    glued to the target (the other side of a kept seam) under the
//!    footprint is no neighbour to push away, since pushing one moves
//!    both. When the blade's own edge, grown by
//!    [`super::glued::SEAM_MARGIN_M`] instead of the footprint's margin for
//!    the camera's error, passes clear of it, it is not in the way (two
//!    long halves side by side are each cut along its own middle). When
//!    the cut's line already crosses the seam steeply (within
//!    45 degrees of square), the pair is cut as one piece, square across
//!    the seam through its joint centroid (which quarters a pair of
//!    halves), if every piece it cuts stays above the minimum size, the
//!    joint chord fits the blade and one more piece per glued piece cut
//!    stays within the target; it then counts that many more pieces.
//!    Otherwise the glued piece is treated as any neighbour (a push may
//!    yet part a pair the camera merged but the board did not). When the
//!    path is blocked and the target is a whole round fruit (no long axis:
//!    every line through its centroid cuts it alike, in either style), it
//!    is first cut along the nearest line, 15 degrees apart, whose path is
//!    clear. Else, still before any push, cut another piece of the food
//!    with at least [`LoopConfig::clear_piece_min_fraction`] of the area
//!    whose path is already clear (not one whose last cut the blade stopped
//!    above the board on: it would stop there again; nor a pair by the
//!    areas): every push risks shoving pieces together. Else push: the target off a wall it would reach over (the
//!    blade cannot go down on a wall), or each colliding neighbour out of
//!    the way (the blade would cut it too); then look and plan again, since
//!    the target may have moved, at most [`LoopConfig::max_clear_rounds`]
//!    rounds. A push planned to move its piece by nothing (no room at all)
//!    is not run. After each round the loop reads what the pushes did
//!    ([`super::piece_tracking`]): a mask that now joins a pushed piece with
//!    another it met (its area their sum, the other no longer seen alone;
//!    or two others, when the count fell by two: it shoved one into the
//!    next, and the seam parts it from both), or, while the count is still
//!    short, any two pieces no longer seen alone (one the push shoved
//!    along, two a piece of another food was pushed into), or, still
//!    short, a pushed piece and one it met whose sum the mask holds though
//!    it reads little larger than the pushed piece alone (a small piece
//!    pressed against a large one: the count says some mask holds two), is
//!    two pieces pressed together, split at the joined outline's waist and
//!    known glued, since a cut of it would cut both, or run down their
//!    joint and cut neither; a pushed piece
//!    still where it was is held (or is part of the piece beside it): it is
//!    not pushed again in the goal and, when of the goal's food, is glued
//!    to the target as above. A push that changes the count starts the
//!    look over. When no push helps, the rounds are spent or the blade does
//!    not fit between the walls, cut any other piece whose path is clear;
//!    else plan on the next largest piece not yet given up on and clear
//!    its path in turn; else the goal is unreachable.
//! 5. *Cut and look.* A cut that does not reach the board is not counted
//!    and is planned again, at most [`LoopConfig::max_cut_retries`] times
//!    in a row, on another piece while one remains (the blade stopped on
//!    something under or beside the target, and would again) and the same
//!    piece again when every other piece refuses its cut. One that
//!    reached it and left no more masks than before is first read for a
//!    piece the blade's slide carried against a neighbour
//!    ([`super::piece_tracking::cut_merge_seam`]: one piece of the cut seen
//!    alone, a mask holding the neighbour with the other's area added);
//!    that mask is split at its waist and the two are known glued. The cut
//!    is then judged on the next look
//!    ([`super::cut_judgement::judge_cut`]): split or held together, it
//!    counts (held together, the next look disturbs); rolled away (a piece
//!    that can roll, off the cut), it is not counted and is planned again,
//!    at most [`LoopConfig::max_roll_replans`] times in a row.
//!
//! Every observation, decision, action and note goes to a [`RecordSink`].

use robochop_shared::cell::BoardGeometry;
use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{
    Detections, MAX_OBJECTS, SkillFailure, SkillKind, SkillRequest, Validate,
};

use super::area_ledger::AreaLedger;
use super::cut_plan::count_of;
#[cfg(doc)]
use super::cut_plan::plan_cut;
use super::goals::Goal;
use super::loop_config::{ConfigError, LoopConfig};
use super::loop_report::food_counts;
use super::run_record::{
    ActionRecord, Note, NoteRecord, ObservationRecord, RECORD_VERSION, RecordError, RecordSink,
    RunEvent, SkillOutcome, kind_name,
};
use super::seams::{GluedPair, Seam, follow, split};
use crate::executor::SkillResult;
use goal_run::GoalRun;

/// Re-exported: the report types, defined in [`super::loop_report`] so that
/// the run record does not depend on the loop.
pub use super::loop_report::{ActionCounts, GoalOutcome, GoalReport, LoopReport, Unreachable};

mod goal_run;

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
    /// The arm's move to the observing pose stopped short of it.
    #[error("the observe move failed: {detail}")]
    ObserveMoveStopped {
        /// Why the skill stopped ([`SkillFailure::Reflex`]: on contact).
        failure: SkillFailure,
        /// The skill's detail.
        detail: String,
    },
}

impl LoopIoError {
    /// Whether trying the same call again can succeed. A stop signal ends
    /// the run; so does an observe move the arm stopped on a contact
    /// reflex, because the same move meets the same contact again (the
    /// blade resting on a piece, a person, a fallen tool), however often
    /// it is tried.
    pub fn retryable(&self) -> bool {
        !matches!(
            self,
            LoopIoError::Interrupted
                | LoopIoError::ObserveMoveStopped {
                    failure: SkillFailure::Reflex,
                    ..
                }
        )
    }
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
    /// allows, or in a way no retry mends ([`LoopIoError::retryable`]).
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
            glued: FixedVec::new(),
            seams: Vec::new(),
            last_sequence: None,
            truncated_observations: 0,
            most_seen: [0; FoodClass::ALL.len()],
            fullest: core::array::from_fn(|_| AreaLedger::default()),
            masks: [0; FoodClass::ALL.len()],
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

/// One run's state across its goals: the I/O and record, the action budget
/// spent, skill ids, and the view the goals count and plan on.
struct Run<'a, I: ?Sized, S: ?Sized> {
    cfg: &'a LoopConfig,
    board: &'a BoardGeometry,
    io: &'a mut I,
    sink: &'a mut S,
    actions: ActionCounts,
    next_id: u64,
    /// The last good observation with the [`Seam`]s applied: what counting and planning see.
    view: Detections,
    /// The pieces of `view` a seam split: glued together as far as the
    /// loop knows ([`super::seams::glued_to`]).
    glued: FixedVec<GluedPair, MAX_OBJECTS>,
    /// Cuts whose pieces the camera reads as one (see [`super::seams`]).
    seams: Vec<Seam>,
    /// Its frame sequence; `None` before the first.
    last_sequence: Option<u64>,
    /// Observations in which vision dropped pieces for the message's capacity.
    truncated_observations: u32,
    /// Per food (by [`FoodClass::id`]), the most pieces any look has shown:
    /// where a food's goal starts (rule 3).
    most_seen: [u32; FoodClass::ALL.len()],
    /// Per food, the areas of its pieces on the latest look that showed
    /// the most of them: where a goal's [`AreaLedger`] starts.
    fullest: [AreaLedger; FoodClass::ALL.len()],
    /// Per food, the masks the newest observation shows, before the seams
    /// split any.
    masks: [u32; FoodClass::ALL.len()],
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
            observed_counts: food_counts(self.current()),
            truncated_observations: self.truncated_observations,
        };
        self.sink.record(&RunEvent::Finished {
            report: report.clone(),
        })?;
        Ok(report)
    }

    /// Keeps `seams` from now on and splits the current view at them; the
    /// pieces each splits are known glued.
    fn keep_seams(&mut self, seams: &[Seam]) {
        self.seams.extend_from_slice(seams);
        let view = split(&self.view, seams);
        self.view = view.detections;
        for &pair in view.glued.as_slice() {
            // At most one pair per piece: within capacity.
            let _ = self.glued.push(pair);
        }
    }

    /// The newest observation with the kept seams splitting their masks.
    fn current(&self) -> &Detections {
        &self.view
    }

    fn count(&self, food: FoodClass) -> u32 {
        count_of(self.current(), food)
    }

    /// The most pieces of `food` any look so far has shown.
    fn most_seen(&self, food: FoodClass) -> u32 {
        self.most_seen[usize::from(food.id())]
    }

    /// The masks of `food` the newest observation shows, before the seams
    /// split any.
    fn masks(&self, food: FoodClass) -> u32 {
        self.masks[usize::from(food.id())]
    }

    /// The areas of `food`'s pieces on the latest look that showed the
    /// most of them.
    fn fullest(&self, food: FoodClass) -> &AreaLedger {
        &self.fullest[usize::from(food.id())]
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
                            counts: food_counts(&d),
                            detections: d,
                        })))?;
                    self.last_sequence = Some(d.frame_sequence);
                    if d.objects_dropped_over_capacity > 0 {
                        // The counts may be low: say so in the report.
                        self.truncated_observations += 1;
                        tracing::warn!(
                            dropped = d.objects_dropped_over_capacity,
                            "vision dropped pieces: the detections message holds at most {MAX_OBJECTS}"
                        );
                    }
                    for seam in follow(&mut self.seams, &d) {
                        self.note(
                            seam.food,
                            Note::SeamDropped {
                                seam_board_xy_m: seam.board_xy_m,
                            },
                        )?;
                    }
                    let view = split(&d, &self.seams);
                    (self.view, self.glued) = (view.detections, view.glued);
                    for food in FoodClass::ALL {
                        let k = usize::from(food.id());
                        self.masks[k] = count_of(&d, food);
                        let seen = count_of(&self.view, food);
                        if seen >= self.most_seen[k] {
                            self.most_seen[k] = seen;
                            self.fullest[k] = AreaLedger::seen(&self.view, food);
                        }
                    }
                    return Ok(d);
                }
                Err(e) => {
                    self.sink.record(&RunEvent::ObserveFailed {
                        step,
                        attempt,
                        error: e.to_string(),
                    })?;
                    if attempt > self.cfg.observe_retries || !e.retryable() {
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

    /// Works on one goal ([`GoalRun`]).
    fn goal(&mut self, goal: &Goal) -> Result<GoalReport, LoopError> {
        GoalRun::new(self, goal).run()
    }
}
