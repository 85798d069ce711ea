//! One goal of the chop loop: its running state ([`GoalRun`]) and one
//! method per branch the loop takes on each look at the board. The rules
//! are stated in [`super`]'s module doc; the judgement of what a cut did in
//! [`crate::planner::cut_judgement`].

use robochop_shared::food::FoodClass;
use robochop_shared::messages::{Detections, SkillRequest};

use super::{LoopError, LoopIo, Run};
use crate::executor::SkillResult;
use crate::planner::area_ledger::AreaLedger;
use crate::planner::blade_placement::place_blade;
use crate::planner::collision::{BladeFootprint, WallCheck, colliding_objects, wall_check};
use crate::planner::cut_judgement::{
    AfterCut, AfterDisturbs, count_with_record, disturb_met_whole_piece, is_round,
    judge_after_disturbs, judge_cut, lay_beside_line, nearest_of, record_seam, seam_after,
};
use crate::planner::cut_plan::{
    CutPlan, CutRefusal, count_of, pieces_by_area, plan_cut, plan_cut_at, plan_cut_on,
};
use crate::planner::geometry::centroid_xy;
use crate::planner::glued::{GluedCut, in_the_way, through_cut};
use crate::planner::goals::Goal;
use crate::planner::loop_config::LoopConfig;
use crate::planner::loop_report::{GoalOutcome, GoalReport, Unreachable};
use crate::planner::piece_tracking::{
    MergeEvidence, cut_merge_seam, lies_at, pair_merge_seams, push_merge_seams, unmoved_pieces,
};
use crate::planner::push_plan::{
    MIN_PUSH_SHIFT_M, PushPlan, PushReason, plan_neighbour_push, plan_target_away_push,
    plan_wall_pushes,
};
use crate::planner::run_record::{Decision, DecisionRecord, Note, RecordSink, RunEvent};
use crate::planner::seams::{GluedPair, Seam, glued_to};

/// Between the lines tried when a round target's cut is turned to find a
/// clear path, rad (15 degrees).
const TURN_STEP_RAD: f64 = std::f64::consts::PI / 12.0;

/// What the loop does after a branch.
enum Flow {
    /// Look at the count again (the next pass of the goal's loop).
    Again,
    /// The goal is over.
    Done(GoalOutcome),
}

/// The goal is over: it cannot be reached, for `reason`.
fn unreachable(reason: Unreachable) -> Flow {
    Flow::Done(GoalOutcome::Unreachable { reason })
}

/// A cut whose path is clear, and how many glued pieces it also cuts.
struct Planned {
    plan: CutPlan,
    /// Pieces glued to the target that the blade cuts through as well.
    through_glued: u32,
}

impl Planned {
    /// A cut of its target alone.
    fn alone(plan: CutPlan) -> Self {
        Self {
            plan,
            through_glued: 0,
        }
    }
}

/// What planning the next target gave ([`GoalRun::plan_target`]).
enum Target {
    /// A cut placed on a piece.
    Placed(CutPlan),
    /// The piece planned on refused its cut and is passed over: plan again.
    PassedOver,
    /// Every piece refused: the goal goes on (or ends) as this says.
    Refused(Flow),
}

/// How clearing the blade's path ended.
enum Cleared {
    /// Cut this: its path is clear.
    Plan(Planned),
    /// No cut now: the goal's loop goes on (or ends) as this says.
    Flow(Flow),
}

/// How an attempt to part the last cut's pieces ended.
enum Parting {
    /// Acted (or could not act): the goal's loop goes on as this says.
    Flow(Flow),
    /// The disturb met a whole piece in the cut line: the skill's detail.
    MetWholePiece(String),
}

/// One way to read a push round's merges ([`GoalRun::split_push_merges`]).
#[derive(Clone, Copy)]
enum MergeReading {
    /// A pushed piece with what it met ([`push_merge_seams`]).
    Pushed(MergeEvidence),
    /// Any two pieces no longer seen alone ([`pair_merge_seams`]).
    Pair,
}

impl MergeReading {
    /// The readings tried while the count is short, surest first.
    const IN_ORDER: [MergeReading; 3] = [
        MergeReading::Pushed(MergeEvidence::Area),
        MergeReading::Pair,
        MergeReading::Pushed(MergeEvidence::CountShort),
    ];
}

/// A planned cut, checked against the walls and the other pieces.
struct Checked {
    plan: CutPlan,
    footprint: BladeFootprint,
    wall: WallCheck,
    /// Other pieces under the footprint: pushed out of the way.
    colliding: Vec<usize>,
    /// Pieces glued to the target that the cut goes through.
    through: Vec<usize>,
    pushes: Vec<PushPlan>,
}

impl Checked {
    /// The footprint reaches over a wall or hits another piece it does not
    /// cut through.
    fn blocked(&self) -> bool {
        self.wall != WallCheck::Clear || !self.colliding.is_empty()
    }
}

/// The running state of one goal: the counters its bounds are kept by and
/// what its branches share, over the loop's [`Run`].
pub(super) struct GoalRun<'g, 'a, I: ?Sized, S: ?Sized> {
    run: &'g mut Run<'a, I, S>,
    goal: &'g Goal,
    food: FoodClass,
    cfg: LoopConfig,
    /// Pieces of the food before the goal's first cut: the most any look
    /// has shown until then ([`Self::raise_start`]).
    start: u32,
    /// Pieces the loop expects to see: one more than before the last
    /// counted cut, or what was seen since.
    expected: u32,
    /// Cuts counted (reached the board, not rolled away).
    cuts: u32,
    /// Attempts in a row to part the last cut's pieces (disturbs and
    /// separating pushes), bounded by [`LoopConfig::max_disturbs`].
    disturbs: u32,
    /// Cuts in a row that did not reach the board, bounded by
    /// [`LoopConfig::max_cut_retries`].
    cut_failures: u32,
    /// Cuts in a row the target rolled away from, bounded by
    /// [`LoopConfig::max_roll_replans`].
    rolls: u32,
    /// Cuts found, after they were counted, not to have split the piece
    /// (bounded per goal by [`LoopConfig::max_roll_replans`]).
    uncut: u32,
    /// Cuts run for the goal, counted or not.
    cuts_run: u32,
    /// Glued pieces those cuts went through.
    through_run: u32,
    /// The last counted cut, until its pieces are seen apart or judged.
    last_cut: Option<CutPlan>,
    /// Whether the last cut's target was a whole round fruit.
    last_round: bool,
    /// Whether the piece lay beside the last cut's line on the first look
    /// after it ([`lay_beside_line`]); unset until that look.
    beside_after_cut: Option<bool>,
    /// Where pieces lie that a push did not move ([`unmoved_pieces`]): not
    /// pushed again in this goal.
    unmoved: Vec<[f64; 2]>,
    /// Where the targets lay of the cuts in a row that did not reach the
    /// board: planned on last.
    missed_at: Vec<[f64; 2]>,
    /// The areas the food's pieces should have: as seen before the first
    /// cut, then as the counted cuts planned them ([`AreaLedger`]).
    ledger: AreaLedger,
    /// The ledger before the last counted cut, for when it is found uncut.
    ledger_before_cut: Option<AreaLedger>,
}

impl<'g, 'a, I: LoopIo + ?Sized, S: RecordSink + ?Sized> GoalRun<'g, 'a, I, S> {
    /// A goal about to start on `run`'s current view.
    pub(super) fn new(run: &'g mut Run<'a, I, S>, goal: &'g Goal) -> Self {
        let food = goal.food;
        let cfg = *run.cfg;
        let start = run.count(food);
        let ledger = run.fullest(food).clone();
        Self {
            run,
            goal,
            food,
            cfg,
            start,
            expected: start,
            cuts: 0,
            disturbs: 0,
            cut_failures: 0,
            rolls: 0,
            uncut: 0,
            cuts_run: 0,
            through_run: 0,
            last_cut: None,
            last_round: false,
            beside_after_cut: None,
            unmoved: Vec::new(),
            missed_at: Vec::new(),
            ledger,
            ledger_before_cut: None,
        }
    }

    /// Works on the goal until it is reached, exceeded, found unreachable
    /// or out of budget.
    pub(super) fn run(mut self) -> Result<GoalReport, LoopError> {
        loop {
            if let Flow::Done(outcome) = self.step()? {
                return Ok(self.finish(outcome));
            }
        }
    }

    fn finish(&self, outcome: GoalOutcome) -> GoalReport {
        GoalReport {
            goal: *self.goal,
            outcome,
            observed_at_start: self.start,
            observed_at_end: self.count(),
            cuts_counted: self.cuts,
        }
    }

    /// The pieces the loop works on: those seen, but with the record
    /// trusted never more than its cuts can have made ([`Self::most_made`]):
    /// a look showing more is the camera splitting a piece in view.
    fn count(&self) -> u32 {
        let seen = self.run.count(self.food);
        if self.cfg.trust_cut_record {
            seen.min(self.most_made())
        } else {
            seen
        }
    }

    /// The most pieces of the food the goal's cuts can have made: the start,
    /// plus one per cut run (counted or not: one that missed the board or
    /// was taken for a roll may still have split) and one per glued piece a
    /// cut went through. A cut makes at most one piece more per piece it
    /// cuts.
    fn most_made(&self) -> u32 {
        self.start + self.cuts_run + self.through_run
    }

    fn note(&mut self, note: Note) -> Result<(), LoopError> {
        self.run.note(self.food, note)
    }

    /// One look at the count: part the last cut's pieces when fewer are
    /// seen than it should have left, else stop at the target, else plan,
    /// clear and cut.
    fn step(&mut self) -> Result<Flow, LoopError> {
        self.raise_start()?;
        let n = self.count();
        if n < self.expected
            && let Some(cut) = self.last_cut.clone()
        {
            return self.part_stuck(n, &cut);
        }
        if let Some(outcome) = self.reached(n) {
            return Ok(Flow::Done(outcome));
        }
        self.follow_count(n)?;
        self.disturbs = 0;
        match self.clear_path(n)? {
            Cleared::Plan(planned) => self.cut(n, planned),
            Cleared::Flow(flow) => Ok(flow),
        }
    }

    /// Until the goal's first cut, the start follows the most pieces any
    /// look has shown (the module doc's rule 3), with a note when it rises.
    fn raise_start(&mut self) -> Result<(), LoopError> {
        if self.cuts_run == 0 {
            self.ledger = self.run.fullest(self.food).clone();
        }
        let most = self.run.most_seen(self.food);
        if self.cuts_run == 0 && most > self.start {
            self.note(Note::StartRaised {
                from: self.start,
                to: most,
            })?;
            self.start = most;
        }
        Ok(())
    }

    /// Notes a look that shows more pieces than the cuts can have made
    /// (the count the loop works on stays at what they can have made).
    fn note_count_above_cuts(&mut self) -> Result<(), LoopError> {
        let seen = self.run.count(self.food);
        if self.cfg.trust_cut_record && seen > self.most_made() {
            let bound = self.most_made();
            self.note(Note::CountAboveCuts {
                observed: seen,
                bound,
            })?;
        }
        Ok(())
    }

    /// The outcome when `n` seen pieces (never fewer than the start plus
    /// the cuts counted, with the record trusted: pieces do not merge on a
    /// board, the camera merges touching ones) reach the goal's target.
    fn reached(&self, n: u32) -> Option<GoalOutcome> {
        let counted = count_with_record(n, self.start, self.cuts, self.cfg.trust_cut_record);
        if counted < self.goal.pieces {
            return None;
        }
        Some(if counted == self.goal.pieces {
            GoalOutcome::Reached
        } else {
            GoalOutcome::Exceeded { observed: counted }
        })
    }

    /// The expectation follows what is seen, with a note when it differs:
    /// a push can merge two pieces in the camera's view, or separate stuck
    /// ones, and a cut that did not report the board can still split.
    fn follow_count(&mut self, n: u32) -> Result<(), LoopError> {
        let expected = self.expected;
        if n < expected {
            self.note(Note::CountDropped {
                expected,
                observed: n,
            })?;
            self.expected = n;
        } else if n > expected {
            self.note(Note::CountRose {
                expected,
                observed: n,
            })?;
            self.expected = n;
        }
        Ok(())
    }

    // ------------------------------------------------ the last cut's pieces

    /// Fewer pieces than the last cut should have left: the camera reads its
    /// pieces as one. Disturb them apart while attempts remain; then judge
    /// the cut ([`judge_after_disturbs`]).
    fn part_stuck(&mut self, n: u32, cut: &CutPlan) -> Result<Flow, LoopError> {
        let beside_line = self.beside_line(cut);
        let acted = self.disturbs < self.cfg.max_disturbs;
        let not_split = if acted {
            match self.disturb(n, cut)? {
                Parting::Flow(flow) => return Ok(flow),
                Parting::MetWholePiece(detail) => {
                    format!("the disturb met a whole piece in the cut line: {detail}")
                }
            }
        } else {
            match judge_after_disturbs(self.cfg.trust_cut_record, beside_line) {
                AfterDisturbs::Stuck => {
                    let disturbs = self.disturbs;
                    return Ok(unreachable(Unreachable::StuckAfterDisturbs { disturbs }));
                }
                AfterDisturbs::CountByRecord => return self.count_by_record(n, cut),
                AfterDisturbs::Rolled => "still one piece after the disturbs, and it lay beside \
                                          the cut's line: counted as a roll"
                    .to_owned(),
            }
        };
        self.not_split(n, not_split, acted)
    }

    /// Whether the piece lay beside `cut`'s line, judged once, on the first
    /// look after the cut: a disturb can turn a whole piece that lay beside
    /// the line across it.
    fn beside_line(&mut self, cut: &CutPlan) -> bool {
        match self.beside_after_cut {
            Some(beside) => beside,
            None => {
                let beside = lay_beside_line(
                    self.run.current(),
                    self.food,
                    cut,
                    self.last_round,
                    self.cfg.roll_tolerance_m,
                );
                self.beside_after_cut = Some(beside);
                beside
            }
        }
    }

    /// One attempt to part the pieces at the last cut's seam: a separating
    /// push every second time (turning the blade frees pieces that stick,
    /// but only a push opens a gap the camera can see), else a disturb.
    fn disturb(&mut self, n: u32, cut: &CutPlan) -> Result<Parting, LoopError> {
        if !self.run.room_for(1) {
            return Ok(Parting::Flow(Flow::Done(GoalOutcome::BudgetExhausted)));
        }
        let food = self.food;
        let (xy, angle) = (seam_after(cut, self.run.current(), food), cut.angle_rad);
        self.note(Note::Stuck {
            observed: n,
            expected: self.expected,
        })?;
        let id = self.run.next_id();
        if self.disturbs % 2 == 1 && self.cfg.separate_push_m > 0.0 {
            self.separating_push(id, xy, angle)?;
            return Ok(Parting::Flow(Flow::Again));
        }
        let purpose = format!("separate {food:?} pieces stuck at the last cut");
        let r = self.run.act(
            SkillRequest::disturb(id, xy, angle, self.cfg.disturb_force_n),
            purpose,
        )?;
        // Only the first disturb looks into the cut as it was made: after a
        // separating push (every second attempt) the pieces lie elsewhere,
        // and a blade stopped by one says nothing about the cut.
        let into_the_cut = self.disturbs == 0;
        if !(into_the_cut && disturb_met_whole_piece(&r, food, cut.style, self.last_round)) {
            self.disturbs += 1;
            self.run.observe()?;
            return Ok(Parting::Flow(Flow::Again));
        }
        // The blade met a whole piece where the cut should be: the cut did
        // not split it (it rolled or slid from under the blade).
        Ok(Parting::MetWholePiece(r.detail))
    }

    /// Slides the blade down the cut at `xy` (direction `angle`) and sweeps
    /// the pieces on the side towards the board's centre, where they have
    /// the most room, [`LoopConfig::separate_push_m`] away from it; then
    /// looks.
    fn separating_push(&mut self, id: u64, xy: [f64; 2], angle: f64) -> Result<(), LoopError> {
        let (s, c) = angle.sin_cos();
        let mut n = [-s, c];
        if n[0] * -xy[0] + n[1] * -xy[1] < 0.0 {
            n = [-n[0], -n[1]];
        }
        let to = [
            xy[0] + n[0] * self.cfg.separate_push_m,
            xy[1] + n[1] * self.cfg.separate_push_m,
        ];
        let purpose = format!("push the {:?} pieces at the last cut apart", self.food);
        self.run.act(
            SkillRequest::push(id, xy, to, self.cfg.push_force_n),
            purpose,
        )?;
        self.disturbs += 1;
        self.run.observe()?;
        Ok(())
    }

    /// The pieces still read as one across the cut's line after every
    /// attempt to part them: the blade reached the board through a piece
    /// that did not roll away, so the cut counts by the robot's record, and
    /// its line is kept as a seam that splits the mask.
    fn count_by_record(&mut self, n: u32, cut: &CutPlan) -> Result<Flow, LoopError> {
        let seam = record_seam(
            self.run.current(),
            self.food,
            cut,
            self.cfg.roll_tolerance_m,
        );
        self.note(Note::CountFromRecord {
            observed: n,
            expected: self.expected,
            seam_board_xy_m: seam.map(|s| s.board_xy_m),
            seam_angle_rad: cut.angle_rad,
        })?;
        if let Some(seam) = seam {
            self.run.keep_seams(&[seam]);
        }
        self.last_cut = None;
        self.disturbs = 0;
        self.expected = self.count();
        Ok(Flow::Again)
    }

    /// The last cut is found not to have split its piece (it rolled or slid
    /// from under the blade, a little): it is no longer counted and is
    /// planned again, at most [`LoopConfig::max_roll_replans`] times in a
    /// goal. `acted`: a skill ran since the last look, so look again.
    fn not_split(&mut self, n: u32, reason: String, acted: bool) -> Result<Flow, LoopError> {
        self.note(Note::CutNotCounted { reason })?;
        self.cuts = self.cuts.saturating_sub(1);
        if let Some(ledger) = self.ledger_before_cut.take() {
            self.ledger = ledger;
        }
        self.uncut += 1;
        if self.uncut > self.cfg.max_roll_replans {
            let rolls = self.uncut;
            return Ok(unreachable(Unreachable::KeepsRollingAway { rolls }));
        }
        self.expected = n;
        self.last_cut = None;
        self.disturbs = 0;
        if acted {
            self.run.observe()?;
        }
        Ok(Flow::Again)
    }

    // ------------------------------------------------ the cut

    /// Cuts `plan` and looks; a cut that reached the board is judged
    /// ([`judge_cut`]): split or held together counts, a roll does not. A
    /// cut through glued pieces counts one more piece for each.
    fn cut(&mut self, n: u32, planned: Planned) -> Result<Flow, LoopError> {
        let Planned {
            plan,
            through_glued,
        } = planned;
        if !self.run.room_for(1) {
            return Ok(Flow::Done(GoalOutcome::BudgetExhausted));
        }
        // The judgement compares what the camera shows before and after,
        // whatever bound the count is held to.
        let seen_before = self.run.count(self.food);
        let before = *self.run.current();
        let id = self.run.next_id();
        let purpose = format!(
            "cut object {} ({:?}, {})",
            plan.target_index,
            self.food,
            plan.style.name()
        );
        let round = self
            .run
            .current()
            .objects()
            .get(plan.target_index)
            .is_some_and(is_round);
        let target_xy = self.target_xy(&plan);
        let through_a_pair = self.holds_two(plan.target_index);
        let result = self
            .run
            .act(plan.request(id, self.cfg.cut_force_n), purpose)?;
        self.cuts_run += 1;
        self.through_run += through_glued;
        self.run.observe()?;
        self.note_count_above_cuts()?;
        if !result.board_reached {
            return self.board_missed(&result, target_xy);
        }
        self.cut_failures = 0;
        self.missed_at.clear();
        if self.run.count(self.food) <= seen_before {
            self.split_cut_merge(&before, &plan)?;
        }
        let verdict = judge_cut(
            self.run.current(),
            self.food,
            seen_before,
            &plan,
            round,
            self.cfg.roll_tolerance_m,
        );
        if let AfterCut::RolledAway { nearest_m } = verdict {
            return self.rolled_away(&plan, nearest_m);
        }
        self.rolls = 0;
        self.cuts += 1 + through_glued;
        self.expected = n + 1 + through_glued;
        self.enter_cut(&plan, through_glued > 0 || through_a_pair);
        // Every piece the cut should make is seen: its pieces lie apart, so
        // a later drop in the count is a push's doing (it pressed pieces
        // together in view), not this cut's pieces sticking.
        let seen_apart = verdict == AfterCut::Split && self.count() >= self.expected;
        self.last_cut = (!seen_apart).then_some(plan);
        self.beside_after_cut = None;
        self.last_round = round;
        Ok(Flow::Again)
    }

    /// A cut that left no more masks than before: where the blade's slide
    /// carried one of its pieces against a neighbour ([`cut_merge_seam`]),
    /// the joined mask is split at its waist and the two are known glued,
    /// so the cut is judged on the pieces as they lie.
    fn split_cut_merge(&mut self, before: &Detections, plan: &CutPlan) -> Result<(), LoopError> {
        let Some(seam) = cut_merge_seam(before, self.run.current(), plan) else {
            return Ok(());
        };
        self.note(Note::CutMerged {
            seam_board_xy_m: seam.board_xy_m,
            seam_angle_rad: seam.angle_rad,
        })?;
        self.run.keep_seams(&[seam]);
        Ok(())
    }

    /// The blade did not reach the board (it stopped on the piece, or on
    /// something else), so nothing is known to be cut: not counted, planned
    /// again, at most [`LoopConfig::max_cut_retries`] times in a row. The
    /// same cut would stop on the same thing: while another piece of the
    /// food remains, the next plan is on another piece (the target at
    /// `target_xy` is kept in [`Self::missed_at`]).
    fn board_missed(
        &mut self,
        result: &SkillResult,
        target_xy: [f64; 2],
    ) -> Result<Flow, LoopError> {
        self.cut_failures += 1;
        self.missed_at.push(target_xy);
        self.note(Note::CutNotCounted {
            reason: format!("{:?}: {}", result.failure, result.detail),
        })?;
        if self.cut_failures > self.cfg.max_cut_retries {
            let attempts = self.cut_failures;
            return Ok(unreachable(Unreachable::BoardNotReached { attempts }));
        }
        Ok(Flow::Again)
    }

    /// The target rolled from under the blade (no more pieces, and none of
    /// the food left on the cut): not counted, planned again where it now
    /// lies, at most [`LoopConfig::max_roll_replans`] times in a row.
    fn rolled_away(&mut self, plan: &CutPlan, nearest_m: Option<f64>) -> Result<Flow, LoopError> {
        self.rolls += 1;
        self.note(Note::RolledAway {
            cut_board_xy_m: plan.cut_board_xy_m,
            nearest_m,
        })?;
        if self.rolls > self.cfg.max_roll_replans {
            let rolls = self.rolls;
            return Ok(unreachable(Unreachable::KeepsRollingAway { rolls }));
        }
        Ok(Flow::Again)
    }

    // ------------------------------------------------ the blade's path

    /// Plans the cut on the largest piece and clears its path: pushes the
    /// target off a wall or each colliding neighbour out of the way, looks
    /// and plans again (the target may have moved), at most
    /// [`LoopConfig::max_clear_rounds`] rounds. A clear piece of similar
    /// size is cut instead before any push.
    fn clear_path(&mut self, n: u32) -> Result<Cleared, LoopError> {
        let mut rounds = 0;
        // Where the pieces lie whose path could not be cleared, or whose
        // last cut did not reach the board.
        let mut tried: Vec<[f64; 2]> = self.missed_at.clone();
        loop {
            let plan = match self.plan_target(&mut tried)? {
                Target::Placed(plan) => plan,
                Target::PassedOver => {
                    rounds = 0;
                    continue;
                }
                Target::Refused(flow) => return Ok(Cleared::Flow(flow)),
            };
            self.glue_unmoved(plan.target_index);
            let checked = self.check(plan, n);
            let blocked = checked.blocked();
            // Every push risks shoving pieces together, which the camera
            // then counts as one: a clear piece of similar size first.
            if blocked
                && rounds == 0
                && let Some((turned, footprint)) = self.turned_clear(&checked.plan)
            {
                self.cut_turned(&checked.plan, &turned, footprint)?;
                return Ok(Cleared::Plan(Planned::alone(turned)));
            }
            if blocked
                && rounds == 0
                && let Some((alt, alt_footprint)) = self.clear_alternative(
                    checked.plan.target_index,
                    self.cfg.clear_piece_min_fraction * checked.plan.target_area_m2,
                )
            {
                self.cut_elsewhere(&checked.plan, &alt, alt_footprint)?;
                return Ok(Cleared::Plan(Planned::alone(alt)));
            }
            let decision = if checked.wall == WallCheck::TooLarge
                || (blocked && (rounds >= self.cfg.max_clear_rounds || checked.pushes.is_empty()))
            {
                Decision::GiveUp
            } else if blocked {
                Decision::Push
            } else {
                Decision::Cut
            };
            self.record_decision(&checked, decision)?;
            if decision == Decision::Cut && !checked.through.is_empty() {
                self.note(Note::CutThroughGlued {
                    target_index: checked.plan.target_index,
                    glued_indices: checked.through.clone(),
                })?;
            }
            match decision {
                Decision::Cut => {
                    let through_glued = u32::try_from(checked.through.len()).unwrap_or(u32::MAX);
                    return Ok(Cleared::Plan(Planned {
                        plan: checked.plan,
                        through_glued,
                    }));
                }
                Decision::GiveUp => {
                    let target_xy = self.target_xy(&checked.plan);
                    match self.give_up(checked, rounds, &tried)? {
                        Some(cleared) => return Ok(cleared),
                        None => {
                            self.note(Note::TryAnotherPiece {
                                blocked_board_xy_m: target_xy,
                            })?;
                            tried.push(target_xy);
                            rounds = 0;
                            continue;
                        }
                    }
                }
                Decision::Push => {}
            }
            rounds += 1;
            if let Some(flow) = self.push_round(&checked, n)? {
                return Ok(Cleared::Flow(flow));
            }
        }
    }

    /// The next target's cut, placed: on a piece that may be single while
    /// pieces are hidden ([`Self::plan_likely_single`]), else on the
    /// largest piece not in `tried`. A refused piece is passed over (added
    /// to `tried`) while another may be cut; when every piece refuses, the
    /// goal's flow says how it ends.
    fn plan_target(&mut self, tried: &mut Vec<[f64; 2]>) -> Result<Target, LoopError> {
        let planned = match self.plan_likely_single(tried) {
            Some((plan, hidden)) => {
                self.note(Note::LargestMayHoldTwo {
                    hidden,
                    instead_index: plan.target_index,
                })?;
                Ok(plan)
            }
            None => self.plan_untried(tried),
        };
        let planned = match planned {
            Ok(plan) if self.holds_two(plan.target_index) => match self.plan_single(tried) {
                Some(single) => {
                    self.note(Note::AreaHoldsTwo {
                        pair_index: plan.target_index,
                        instead_index: single.target_index,
                    })?;
                    Ok(single)
                }
                None => Ok(plan),
            },
            other => other,
        };
        let refusal = match planned {
            Ok(p) => {
                let placed = place_blade(&p, self.run.current(), self.run.board, &self.cfg);
                return Ok(Target::Placed(placed));
            }
            Err(refusal) => refusal,
        };
        let passed_over = match self.refused_here(&refusal, tried) {
            Some(xy) => {
                tried.push(xy);
                Some(xy)
            }
            None => self.missed_again(&refusal, tried),
        };
        match passed_over {
            Some(xy) => {
                self.note(Note::PieceRefused {
                    refusal,
                    board_xy_m: xy,
                })?;
                Ok(Target::PassedOver)
            }
            None => self.refused(refusal).map(Target::Refused),
        }
    }

    /// Runs the round of pushes `checked` asks for and looks again:
    /// `None` to plan again on the same count, else how the goal goes on
    /// (no room left for the round, or a push changed the count).
    fn push_round(&mut self, checked: &Checked, n: u32) -> Result<Option<Flow>, LoopError> {
        let skills = u32::try_from(checked.pushes.len()).unwrap_or(u32::MAX);
        if !self.run.room_for(skills) {
            return Ok(Some(Flow::Done(GoalOutcome::BudgetExhausted)));
        }
        let before = *self.run.current();
        self.push(&checked.pushes)?;
        self.run.observe()?;
        self.split_push_merges(&before, &checked.pushes)?;
        self.note_unmoved(&before, &checked.pushes)?;
        self.check_target_moved(&checked.plan, &checked.pushes)?;
        // A push changed the count (separated stuck pieces, merged two):
        // start over from the count.
        Ok((self.count() != n).then_some(Flow::Again))
    }

    /// Pieces do not merge on a board: for every food seen in fewer masks
    /// after the `pushes` than `before` them, the masks joining a pushed
    /// piece with another it met ([`push_merge_seams`]), and then, while
    /// the count is still short, those joining any two pieces no longer
    /// seen alone ([`pair_merge_seams`]: one the push shoved along, or two
    /// a piece of another food was pushed into), and last those that join
    /// a pushed piece with one it met by the count alone
    /// ([`MergeEvidence::CountShort`]: a small piece pressed against a
    /// large one adds little to its mask), are split at their seam and the
    /// two are known glued, so the next cut is not planned on both at
    /// once: its line would run down their joint.
    fn split_push_merges(
        &mut self,
        before: &Detections,
        pushes: &[PushPlan],
    ) -> Result<(), LoopError> {
        for food in FoodClass::ALL {
            for reading in MergeReading::IN_ORDER {
                if count_of(self.run.current(), food) >= count_of(before, food) {
                    break;
                }
                let now = self.run.current();
                let seams = match reading {
                    MergeReading::Pushed(evidence) => {
                        push_merge_seams(before, now, food, pushes, evidence)
                    }
                    MergeReading::Pair => pair_merge_seams(before, now, food),
                };
                self.keep_push_merges(food, &seams)?;
            }
        }
        Ok(())
    }

    /// Keeps `seams` of `food` that a push round made, with a note each.
    fn keep_push_merges(&mut self, food: FoodClass, seams: &[Seam]) -> Result<(), LoopError> {
        if seams.is_empty() {
            return Ok(());
        }
        for seam in seams {
            self.run.note(
                food,
                Note::PushMerged {
                    seam_board_xy_m: seam.board_xy_m,
                    seam_angle_rad: seam.angle_rad,
                },
            )?;
        }
        self.run.keep_seams(seams);
        Ok(())
    }

    /// Keeps where the pieces lie that `pushes` did not move, with a note.
    fn note_unmoved(&mut self, before: &Detections, pushes: &[PushPlan]) -> Result<(), LoopError> {
        for xy in unmoved_pieces(before, self.run.current(), pushes) {
            self.note(Note::PushDidNotMove { board_xy_m: xy })?;
            self.unmoved.push(xy);
        }
        Ok(())
    }

    /// Pieces of the goal's food a push did not move are held to the
    /// target or part of it, as far as the loop can tell: known glued to
    /// `target`, so a cut whose blade meets them goes through them with it
    /// when [`through_cut`] allows ([`Self::across_glued`]).
    fn glue_unmoved(&mut self, target: usize) {
        if self.unmoved.is_empty() {
            return;
        }
        let view = self.run.current();
        let Some(t) = view.objects().get(target) else {
            return;
        };
        let t_xy = centroid_xy(t);
        let already = glued_to(self.run.glued.as_slice(), target);
        let pairs: Vec<GluedPair> = view
            .objects()
            .iter()
            .enumerate()
            .filter(|&(i, o)| {
                i != target && o.food_class() == Some(self.food) && lies_at(o, &self.unmoved)
            })
            .filter(|(i, _)| !already.contains(i))
            .map(|(i, o)| {
                let xy = centroid_xy(o);
                GluedPair {
                    pieces: [target, i],
                    seam_angle_rad: (xy[1] - t_xy[1]).atan2(xy[0] - t_xy[0])
                        + std::f64::consts::FRAC_PI_2,
                }
            })
            .collect();
        for pair in pairs {
            // Within capacity: at most one pair per piece of the view.
            let _ = self.run.glued.push(pair);
        }
    }

    /// Where the piece lies whose cut `refusal` refuses (too long a chord
    /// for the blade, a piece left too small, a line that misses it), when
    /// another piece of the food not in `tried` remains to plan on: which
    /// piece is cut does not change the count, and a narrower or shorter
    /// piece may take the cut this one cannot.
    fn refused_here(&self, refusal: &CutRefusal, tried: &[[f64; 2]]) -> Option<[f64; 2]> {
        let xy = self.refused_xy(refusal)?;
        let mut tried = tried.to_vec();
        tried.push(xy);
        self.untried_piece(&tried).map(|_| xy)
    }

    /// Every piece but those whose last cut stopped short of the board is
    /// refused: the blade stopped on something once, which the retries
    /// allow for, while a refused piece cannot be cut at all. So the missed
    /// pieces are planned on again (they leave `tried`, the refused one
    /// joins it), once; the place of the refused piece when there is one to
    /// go back to.
    fn missed_again(&self, refusal: &CutRefusal, tried: &mut Vec<[f64; 2]>) -> Option<[f64; 2]> {
        if !tried.iter().any(|xy| self.missed_at.contains(xy)) {
            return None;
        }
        let xy = self.refused_xy(refusal)?;
        let mut again: Vec<[f64; 2]> = tried
            .iter()
            .copied()
            .filter(|t| !self.missed_at.contains(t))
            .collect();
        again.push(xy);
        self.untried_piece(&again)?;
        *tried = again;
        Some(xy)
    }

    /// Where the piece lies that `refusal` names; `None` when it names none.
    fn refused_xy(&self, refusal: &CutRefusal) -> Option<[f64; 2]> {
        let index = match refusal {
            CutRefusal::NoObject { .. } => return None,
            CutRefusal::LineMissesObject { index }
            | CutRefusal::ChordLongerThanBlade { index, .. }
            | CutRefusal::PieceTooSmall { index, .. } => *index,
        };
        self.run.current().objects().get(index).map(centroid_xy)
    }

    /// No cut can be planned on any piece (none left, or every piece's cut
    /// would leave one too small to count or is too long for the blade):
    /// the goal cannot be reached.
    fn refused(&mut self, refusal: CutRefusal) -> Result<Flow, LoopError> {
        self.note(Note::CutRefused {
            refusal: refusal.clone(),
        })?;
        Ok(unreachable(Unreachable::CutRefused { refusal }))
    }

    /// `plan`'s blade footprint against the walls and the other pieces'
    /// contours, with the pushes that would clear it; glued pieces under
    /// it may be cut through ([`Self::across_glued`]). `n` pieces are seen.
    fn check(&self, plan: CutPlan, n: u32) -> Checked {
        let (plan, through) = self.across_glued(plan, n);
        let footprint = BladeFootprint::for_cut(&plan, &self.cfg);
        let wall = wall_check(&footprint, self.run.board, self.cfg.wall_clearance_m);
        let colliding: Vec<usize> = self
            .in_the_way(&plan, &footprint)
            .into_iter()
            .filter(|i| !through.contains(i))
            .collect();
        let mut pushes = match wall {
            WallCheck::TooLarge => Vec::new(),
            WallCheck::Shift { shift_board_m } => self.wall_push(&plan, &footprint, shift_board_m),
            WallCheck::Clear => {
                // A piece a push did not move is not pushed again; while
                // it stays in the footprint, pushing the others cannot
                // clear the path, so none is pushed.
                let view = self.run.current();
                let held = colliding.iter().any(|&i| {
                    view.objects()
                        .get(i)
                        .is_some_and(|o| lies_at(o, &self.unmoved))
                });
                if held {
                    Vec::new()
                } else {
                    self.neighbour_pushes(&plan, &footprint, &colliding)
                }
            }
        };
        pushes.retain(|p| p.object_shift_m >= MIN_PUSH_SHIFT_M);
        Checked {
            plan,
            footprint,
            wall,
            colliding,
            through,
            pushes,
        }
    }

    /// The other pieces under `plan`'s footprint that are in its way: all
    /// but glued ones the blade itself passes clear of ([`in_the_way`]).
    fn in_the_way(&self, plan: &CutPlan, footprint: &BladeFootprint) -> Vec<usize> {
        let view = self.run.current();
        in_the_way(
            view,
            self.run.glued.as_slice(),
            plan,
            &self.cfg,
            colliding_objects(footprint, view, plan.target_index),
        )
    }

    /// The pieces glued to `plan`'s target (a seam's other side) under its
    /// blade, cut through as one with it when [`through_cut`] allows: then
    /// that cut and those pieces, else `plan` and none (the glued pieces
    /// are then neighbours like any other).
    fn across_glued(&self, plan: CutPlan, n: u32) -> (CutPlan, Vec<usize>) {
        let partners = glued_to(self.run.glued.as_slice(), plan.target_index);
        if partners.is_empty() {
            return (plan, Vec::new());
        }
        let footprint = BladeFootprint::for_cut(&plan, &self.cfg);
        let hits: Vec<usize> = colliding_objects(&footprint, self.run.current(), plan.target_index)
            .into_iter()
            .filter(|i| partners.contains(i))
            .collect();
        if hits.is_empty() {
            return (plan, Vec::new());
        }
        let ctx = GluedCut {
            view: self.run.current(),
            glued: self.run.glued.as_slice(),
            board: self.run.board,
            config: &self.cfg,
            counted: count_with_record(n, self.start, self.cuts, self.cfg.trust_cut_record),
            target: self.goal.pieces,
        };
        match through_cut(&ctx, &plan, &hits) {
            Ok(through) => (through, hits),
            Err(_) => (plan, Vec::new()),
        }
    }

    /// The blade would reach over a wall: push the target `shift_board_m`
    /// away from it, since the blade cannot go down on the wall; first the
    /// pieces it would shove on its way, on ahead of it, where they can
    /// move ([`plan_wall_pushes`]). Pieces glued to it move with it.
    fn wall_push(
        &self,
        plan: &CutPlan,
        footprint: &BladeFootprint,
        shift_board_m: [f64; 2],
    ) -> Vec<PushPlan> {
        plan_wall_pushes(
            self.run.current(),
            plan.target_index,
            &glued_to(self.run.glued.as_slice(), plan.target_index),
            footprint,
            shift_board_m,
            self.run.board,
            &self.cfg,
        )
    }

    /// Pieces under the blade's footprint would be cut too: push each
    /// colliding neighbour out of the blade's way.
    fn neighbour_pushes(
        &self,
        plan: &CutPlan,
        footprint: &BladeFootprint,
        colliding: &[usize],
    ) -> Vec<PushPlan> {
        let (view, board, cfg) = (self.run.current(), self.run.board, &self.cfg);
        let mut target_moves = false;
        colliding
            .iter()
            .filter_map(|&i| {
                let push = plan_neighbour_push(view, plan.target_index, i, footprint, board, cfg);
                if push.is_some_and(|p| p.clears) || target_moves {
                    return push;
                }
                // No room to push the neighbour clear: move the target away
                // from it instead, at most once a round.
                match plan_target_away_push(view, plan.target_index, i, footprint, board, cfg) {
                    Some(away) => {
                        target_moves = true;
                        Some(away)
                    }
                    None => push,
                }
            })
            .collect()
    }

    fn record_decision(&mut self, checked: &Checked, decision: Decision) -> Result<(), LoopError> {
        let step = self.run.actions.total();
        self.run.sink.record(&RunEvent::Decision(DecisionRecord {
            step,
            cut: checked.plan.clone(),
            footprint: checked.footprint,
            colliding: checked.colliding.clone(),
            wall: checked.wall,
            pushes: checked.pushes.clone(),
            decision,
        }))?;
        Ok(())
    }

    /// The path cannot be cleared (no push helps, the rounds are spent, or
    /// the blade does not fit between the walls): cut another piece whose
    /// path is clear, of any size; else `None` while a piece of the food
    /// not in `tried` (where pieces lay whose paths could not be cleared)
    /// remains, to be planned on and cleared in turn; else the goal cannot
    /// be reached.
    fn give_up(
        &mut self,
        checked: Checked,
        rounds: u32,
        tried: &[[f64; 2]],
    ) -> Result<Option<Cleared>, LoopError> {
        let target_xy = self.target_xy(&checked.plan);
        let Checked {
            plan,
            wall,
            colliding,
            ..
        } = checked;
        if let Some((turned, footprint)) = self.turned_clear(&plan) {
            self.cut_turned(&plan, &turned, footprint)?;
            return Ok(Some(Cleared::Plan(Planned::alone(turned))));
        }
        if wall != WallCheck::TooLarge
            && let Some((alt, alt_footprint)) = self.clear_alternative(plan.target_index, 0.0)
        {
            self.cut_elsewhere(&plan, &alt, alt_footprint)?;
            return Ok(Some(Cleared::Plan(Planned::alone(alt))));
        }
        let mut tried = tried.to_vec();
        tried.push(target_xy);
        if wall != WallCheck::TooLarge && self.untried_piece(&tried).is_some() {
            return Ok(None);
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
        Ok(Some(Cleared::Flow(unreachable(reason))))
    }

    /// The cut on the largest piece of the food not lying where a piece
    /// in `tried` lay; on the largest piece when every piece is in it.
    fn plan_untried(&self, tried: &[[f64; 2]]) -> Result<CutPlan, CutRefusal> {
        let view = self.run.current();
        if tried.is_empty() {
            return plan_cut(view, self.food, self.goal.style, &self.cfg);
        }
        match self.untried_piece(tried) {
            Some(i) => plan_cut_on(view, i, self.goal.style, &self.cfg),
            None => plan_cut(view, self.food, self.goal.style, &self.cfg),
        }
    }

    /// Pieces the record counts that no mask of the current view shows
    /// ([`count_with_record`]): the camera reads them merged with others.
    fn hidden(&self) -> u32 {
        let seen = self.run.count(self.food);
        count_with_record(seen, self.start, self.cuts, self.cfg.trust_cut_record)
            .saturating_sub(seen)
    }

    /// With `hidden` pieces in merged masks, the `hidden` largest masks
    /// are the likeliest to hold two: a cut through one splits both and
    /// leaves a piece more than the loop counts. The cut then goes on the
    /// next largest piece that can be cut, with `hidden`; `None` when
    /// nothing is hidden, pieces were tried, or no smaller piece can be cut
    /// (then [`Self::plan_untried`] as usual).
    fn plan_likely_single(&self, tried: &[[f64; 2]]) -> Option<(CutPlan, u32)> {
        let hidden = self.hidden();
        if hidden == 0 || !tried.is_empty() {
            return None;
        }
        let view = self.run.current();
        pieces_by_area(view, self.food)
            .into_iter()
            .skip(usize::try_from(hidden).unwrap_or(usize::MAX))
            .find_map(|i| plan_cut_on(view, i, self.goal.style, &self.cfg).ok())
            .map(|plan| (plan, hidden))
    }

    /// Whether the mask at `index` in the current view holds two pieces:
    /// the ledger holds more pieces than the camera shows masks (before the
    /// seams split any), so some mask holds two, and by the areas this one
    /// ([`AreaLedger::holds_two`]). With every piece seen, a mask that has
    /// drifted from its planned area (a cut fruit's piece lying on another
    /// face) is still one.
    fn holds_two(&self, index: usize) -> bool {
        let hiding = self.ledger.len() > usize::try_from(self.run.masks(self.food)).unwrap_or(0);
        hiding
            && self
                .run
                .current()
                .objects()
                .get(index)
                .is_some_and(|o| self.ledger.holds_two(f64::from(o.area_board_m2)))
    }

    /// The cut on the largest piece of the food that holds one piece by
    /// the ledger and does not lie at a place in `tried`.
    fn plan_single(&self, tried: &[[f64; 2]]) -> Option<CutPlan> {
        let view = self.run.current();
        pieces_by_area(view, self.food)
            .into_iter()
            .filter(|&i| !self.holds_two(i))
            .filter(|&i| view.objects().get(i).is_some_and(|o| !lies_at(o, tried)))
            .find_map(|i| plan_cut_on(view, i, self.goal.style, &self.cfg).ok())
    }

    /// A counted cut enters the ledger: its target gives way to the pieces
    /// it planned. A cut that also went through glued pieces, or through a
    /// mask the ledger took for two, made pieces no plan sized: the ledger
    /// is then emptied, and holds no pair for the rest of the goal.
    fn enter_cut(&mut self, plan: &CutPlan, unplanned: bool) {
        self.ledger_before_cut = Some(self.ledger.clone());
        if unplanned {
            self.ledger = AreaLedger::default();
        } else {
            self.ledger
                .cut(plan.target_area_m2, plan.pieces.map(|p| p.area_m2));
        }
    }

    /// The largest piece of the food not lying at a place in `tried`
    /// ([`lies_at`]).
    fn untried_piece(&self, tried: &[[f64; 2]]) -> Option<usize> {
        let view = self.run.current();
        pieces_by_area(view, self.food)
            .into_iter()
            .find(|&i| view.objects().get(i).is_some_and(|o| !lies_at(o, tried)))
    }

    /// Where `plan`'s target lies in the current view, board frame, m.
    fn target_xy(&self, plan: &CutPlan) -> [f64; 2] {
        self.run
            .current()
            .objects()
            .get(plan.target_index)
            .map_or(plan.target_board_xy_m, centroid_xy)
    }

    /// Runs one round of pushes.
    fn push(&mut self, pushes: &[PushPlan]) -> Result<(), LoopError> {
        for p in pushes {
            let id = self.run.next_id();
            let purpose = match p.reason {
                PushReason::Wall => "push the target off the wall".to_owned(),
                PushReason::AwayFromNeighbour => {
                    "push the target away from a neighbour with no room to move".to_owned()
                }
                PushReason::Neighbour => {
                    format!("push object {} out of the blade's way", p.pushed_index)
                }
                PushReason::MakeRoom => {
                    format!("push object {} out of the target's way", p.pushed_index)
                }
            };
            self.run
                .act(p.request(id, self.cfg.push_force_n), purpose)?;
        }
        Ok(())
    }

    /// After a round of pushes, notes when no piece of the food lies within
    /// [`LoopConfig::roll_tolerance_m`] of where the target should be: a
    /// push can drag or roll it (the next plan is made on where it is).
    fn check_target_moved(&mut self, plan: &CutPlan, pushes: &[PushPlan]) -> Result<(), LoopError> {
        let expected_xy = expected_target_xy(plan, pushes);
        let nearest = nearest_of(self.run.current(), self.food, expected_xy);
        if nearest.is_none_or(|d| d > self.cfg.roll_tolerance_m) {
            self.note(Note::TargetMoved {
                expected_board_xy_m: expected_xy,
                nearest_m: nearest,
            })?;
        }
        Ok(())
    }

    /// Another piece of the food (largest first, not `blocked`, at least
    /// `min_area_m2`, not one whose last cut missed the board: it would
    /// stop there again) whose cut is allowed and whose blade footprint is
    /// already clear of walls and neighbours, with that footprint.
    fn clear_alternative(
        &self,
        blocked: usize,
        min_area_m2: f64,
    ) -> Option<(CutPlan, BladeFootprint)> {
        let (cfg, board) = (&self.cfg, self.run.board);
        let detections = self.run.current();
        pieces_by_area(detections, self.food)
            .into_iter()
            .filter(|&i| i != blocked && !self.holds_two(i))
            .filter(|&i| {
                detections.objects().get(i).is_some_and(|o| {
                    f64::from(o.area_board_m2) >= min_area_m2 && !lies_at(o, &self.missed_at)
                })
            })
            .find_map(|i| {
                let plan = plan_cut_on(detections, i, self.goal.style, cfg).ok()?;
                let plan = place_blade(&plan, detections, board, cfg);
                let footprint = BladeFootprint::for_cut(&plan, cfg);
                let clear = wall_check(&footprint, board, cfg.wall_clearance_m) == WallCheck::Clear
                    && self.in_the_way(&plan, &footprint).is_empty();
                clear.then_some((plan, footprint))
            })
    }

    /// `plan`'s target cut along another line whose footprint is already
    /// clear of the walls and the other pieces, when the target is a whole
    /// round fruit: seen from above it has no long axis, so every direction
    /// through its centroid cuts it the same (either style). Lines are tried
    /// [`TURN_STEP_RAD`] apart, nearest the planned one first.
    fn turned_clear(&self, plan: &CutPlan) -> Option<(CutPlan, BladeFootprint)> {
        let (cfg, board, view) = (&self.cfg, self.run.board, self.run.current());
        if !view.objects().get(plan.target_index).is_some_and(is_round) {
            return None;
        }
        let steps = (std::f64::consts::FRAC_PI_2 / TURN_STEP_RAD).round() as i32;
        (1..=steps).flat_map(|k| [k, -k]).find_map(|k| {
            let angle = plan.angle_rad + f64::from(k) * TURN_STEP_RAD;
            let turned = plan_cut_at(view, plan.target_index, plan.style, angle, cfg).ok()?;
            let turned = place_blade(&turned, view, board, cfg);
            let footprint = BladeFootprint::for_cut(&turned, cfg);
            let clear = wall_check(&footprint, board, cfg.wall_clearance_m) == WallCheck::Clear
                && self.in_the_way(&turned, &footprint).is_empty();
            clear.then_some((turned, footprint))
        })
    }

    /// Notes and records that the round target is cut along `turned`'s
    /// line because `planned`'s path is not clear.
    fn cut_turned(
        &mut self,
        planned: &CutPlan,
        turned: &CutPlan,
        footprint: BladeFootprint,
    ) -> Result<(), LoopError> {
        self.note(Note::CutTurned {
            target_index: planned.target_index,
            planned_angle_rad: planned.angle_rad,
            turned_angle_rad: turned.angle_rad,
        })?;
        self.record_clear_cut(turned, footprint)
    }

    /// Records the decision to cut `plan`, whose footprint is clear.
    fn record_clear_cut(
        &mut self,
        plan: &CutPlan,
        footprint: BladeFootprint,
    ) -> Result<(), LoopError> {
        let step = self.run.actions.total();
        self.run.sink.record(&RunEvent::Decision(DecisionRecord {
            step,
            cut: plan.clone(),
            footprint,
            colliding: Vec::new(),
            wall: WallCheck::Clear,
            pushes: Vec::new(),
            decision: Decision::Cut,
        }))?;
        Ok(())
    }

    /// Notes and records that `alt` is cut because `blocked`'s path is not
    /// clear.
    fn cut_elsewhere(
        &mut self,
        blocked: &CutPlan,
        alt: &CutPlan,
        footprint: BladeFootprint,
    ) -> Result<(), LoopError> {
        self.note(Note::CutElsewhere {
            blocked_index: blocked.target_index,
            instead_index: alt.target_index,
        })?;
        self.record_clear_cut(alt, footprint)
    }
}

/// Where the target should be after a round of pushes: where a wall push
/// predicts it, else where it was (neighbour pushes leave it).
fn expected_target_xy(plan: &CutPlan, pushes: &[PushPlan]) -> [f64; 2] {
    pushes
        .iter()
        .find(|p| p.reason.moves_target())
        .map_or(plan.target_board_xy_m, PushPlan::predicted_centroid_board_m)
}
