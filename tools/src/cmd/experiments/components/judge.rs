//! The components suite's judge: walks one run record beside the truth
//! snapshots taken at its observations and scores each planner decision
//! and each action. What the truth says (which piece a detection shows,
//! what a footprint overlaps, what is still stuck) comes from the plant's
//! [`robochop_hil::truth::scoring`]; this module only knows the record.

use std::collections::{BTreeMap, BTreeSet};

use robochop_hil::board_world::PieceId;
use robochop_hil::truth::{GroundTruth, TruthPiece};
use robochop_rt::planner::cut_plan::CutRefusal;
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::push_plan::PushReason;
use robochop_rt::planner::run_record::{
    ActionRecord, Decision, DecisionRecord, Note, NoteRecord, ObservationRecord, RunEvent,
};
use robochop_shared::food::FoodClass;
use robochop_shared::messages::Detections;

use super::super::Rate;
use super::super::probe::Snapshot;

/// How far a detection's centroid may lie outside every true piece of its
/// food and still be matched to the nearest one, m.
pub(super) const MATCH_DISTANCE_M: f64 = 0.03;

/// The judgements of one record.
#[derive(Debug, Default)]
pub(super) struct Judged {
    /// Cut plans whose cut point lies inside a true piece of the food.
    pub(super) cut_plans: Rate,
    /// Refusals the truth backs.
    pub(super) refusals: Rate,
    /// Decisions whose colliding set matches the true overlaps.
    pub(super) collision_checks: Rate,
    /// Cuts that reached the board and raised the true count.
    pub(super) cuts: Rate,
    /// Pushes that cleared the footprint or moved the target far enough.
    pub(super) pushes: Rate,
    /// Disturbs after which more pieces of the food were seen.
    pub(super) disturbs: Rate,
}

/// Maps a detection to the true piece it shows: a piece of its food whose
/// outline holds the centroid (nearest centroid among several), else the
/// nearest within [`MATCH_DISTANCE_M`].
fn truth_of<'t>(d: &Detections, index: usize, truth: &'t GroundTruth) -> Option<&'t TruthPiece> {
    let o = d.objects().get(index)?;
    let food = o.food_class()?;
    let c = [
        f64::from(o.centroid_board_m[0]),
        f64::from(o.centroid_board_m[1]),
    ];
    truth.piece_seen_at(food, c, MATCH_DISTANCE_M)
}

/// An action waiting for the next observation to be judged.
enum Pending {
    Cut {
        food: FoodClass,
        before: usize,
        board_reached: bool,
    },
    Push {
        piece: Option<PieceId>,
        footprint: [[f64; 2]; 4],
        /// For a push whose piece was not in the footprint (off a wall, or
        /// out of the target's way): its planned shift and where it lay,
        /// judged by how far it moved.
        moved_by: Option<(f64, [f64; 2])>,
    },
    Disturb {
        food: FoodClass,
        seen_before: u32,
    },
}

/// Pieces seen per food at an observation.
type Seen = BTreeMap<FoodClass, u32>;

/// Walking one record: the observation each event follows, the decision
/// each action carries out, and the actions waiting to be judged.
struct Judge<'a> {
    snapshots: &'a BTreeMap<u64, Snapshot>,
    config: &'a LoopConfig,
    /// The last observation's detections, its truth snapshot, the counts.
    latest: Option<(&'a Detections, &'a GroundTruth, Seen)>,
    /// The last decision, with the detections and truth it was made on.
    decision: Option<(&'a DecisionRecord, &'a Detections, &'a GroundTruth)>,
    /// Pushes of the last decision carried out so far.
    push_k: usize,
    pending: Vec<Pending>,
    judged: Judged,
}

impl<'a> Judge<'a> {
    /// Judges the waiting actions against `truth` and, when there is a
    /// later observation, what it saw.
    fn settle(&mut self, truth: &GroundTruth, seen: Option<&Seen>) {
        for p in std::mem::take(&mut self.pending) {
            self.settle_one(p, truth, seen);
        }
    }

    fn settle_one(&mut self, p: Pending, truth: &GroundTruth, seen: Option<&Seen>) {
        match p {
            Pending::Cut {
                food,
                before,
                board_reached,
            } => self
                .judged
                .cuts
                .add(board_reached && truth.count(food) > before),
            Pending::Push {
                piece,
                footprint,
                moved_by,
            } => {
                let Some(id) = piece else { return };
                let Some(now) = truth.piece(id) else {
                    return;
                };
                match moved_by {
                    Some((shift, from)) => {
                        let moved = (now.centroid_board_m[0] - from[0])
                            .hypot(now.centroid_board_m[1] - from[1]);
                        self.judged.pushes.add(moved >= 0.5 * shift);
                    }
                    None => self.judged.pushes.add(!now.overlaps(&footprint)),
                }
            }
            Pending::Disturb { food, seen_before } => {
                // Without a later observation the result was not seen.
                if let Some(seen) = seen {
                    self.judged
                        .disturbs
                        .add(seen.get(&food).copied().unwrap_or(0) > seen_before);
                }
            }
        }
    }

    fn on_observation(&mut self, o: &'a ObservationRecord) {
        let Some(s) = self.snapshots.get(&o.detections.frame_sequence) else {
            self.latest = None;
            return;
        };
        let seen: Seen = o.counts.iter().map(|c| (c.food, c.count)).collect();
        self.settle(&s.truth, Some(&seen));
        self.latest = Some((&o.detections, &s.truth, seen));
    }

    /// Cut planning (the blade goes down on a true piece of the food) and
    /// collision detection (against the true outlines at this instant).
    fn on_decision(&mut self, rec: &'a DecisionRecord) {
        let Some((d, truth, _)) = &self.latest else {
            return;
        };
        let (d, truth) = (*d, *truth);
        self.decision = Some((rec, d, truth));
        self.push_k = 0;
        self.judged
            .cut_plans
            .add(truth.food_at(rec.cut.food, rec.cut.cut_board_xy_m));
        let target = truth_of(d, rec.cut.target_index, truth);
        let truly = truth.overlapping(&rec.footprint.corners_board_m, target);
        let mut predicted = BTreeSet::new();
        let mut phantom = false;
        for &j in &rec.colliding {
            match truth_of(d, j, truth) {
                Some(p) => {
                    predicted.insert(p.id.0);
                }
                None => phantom = true,
            }
        }
        if target.is_some() {
            self.judged
                .collision_checks
                .add(!phantom && predicted == truly);
        }
    }

    /// A refusal the truth can judge: no piece of the food, or half the
    /// largest true piece below the minimum area.
    fn on_note(&mut self, n: &NoteRecord) {
        let Note::CutRefused { refusal } = &n.note else {
            return;
        };
        let Some((_, truth, _)) = &self.latest else {
            return;
        };
        let largest = truth.largest_area_m2(n.food);
        match refusal {
            CutRefusal::NoObject { .. } => self.judged.refusals.add(truth.count(n.food) == 0),
            CutRefusal::PieceTooSmall {
                area_m2,
                min_area_m2,
                ..
            } if area_m2 < min_area_m2 => {
                self.judged
                    .refusals
                    .add(0.5 * largest < self.config.min_piece_area_m2);
            }
            // Thickness-bound refusals and outline misses: not judged.
            _ => {}
        }
    }

    fn on_action(&mut self, a: &ActionRecord) {
        let Some(result) = &a.result else { return };
        match a.kind.as_str() {
            "cut" => {
                if let (Some((rec, _, _)), Some((_, truth, _))) = (&self.decision, &self.latest) {
                    self.pending.push(Pending::Cut {
                        food: rec.cut.food,
                        before: truth.count(rec.cut.food),
                        board_reached: result.board_reached,
                    });
                }
            }
            "push" => self.on_push(),
            "disturb" => {
                if let (Some((rec, _, _)), Some((_, _, seen))) = (&self.decision, &self.latest) {
                    self.pending.push(Pending::Disturb {
                        food: rec.cut.food,
                        seen_before: seen.get(&rec.cut.food).copied().unwrap_or(0),
                    });
                }
            }
            _ => {}
        }
    }

    /// The next planned push of the last decision, waiting to be judged.
    fn on_push(&mut self) {
        let Some((rec, d, truth)) = self.decision else {
            return;
        };
        if rec.decision != Decision::Push {
            return;
        }
        let Some(plan) = rec.pushes.get(self.push_k) else {
            return;
        };
        self.push_k += 1;
        let piece = truth_of(d, plan.pushed_index, truth);
        self.pending.push(Pending::Push {
            piece: piece.map(|p| p.id),
            footprint: rec.footprint.corners_board_m,
            moved_by: matches!(plan.reason, PushReason::Wall | PushReason::MakeRoom).then(|| {
                (
                    plan.object_shift_m,
                    piece.map_or(plan.object_centroid_board_m, |p| p.centroid_board_m),
                )
            }),
        });
    }
}

/// Judges a trial's record against the truth snapshots taken at its
/// observations; actions after the last observation are judged against
/// `final_truth`.
pub(super) fn judge_record(
    events: &[RunEvent],
    snapshots: &BTreeMap<u64, Snapshot>,
    final_truth: &GroundTruth,
    config: &LoopConfig,
) -> Judged {
    let mut j = Judge {
        snapshots,
        config,
        latest: None,
        decision: None,
        push_k: 0,
        pending: Vec::new(),
        judged: Judged::default(),
    };
    for e in events {
        match e {
            RunEvent::Observation(o) => j.on_observation(o),
            RunEvent::Decision(rec) => j.on_decision(rec),
            RunEvent::Note(n) => j.on_note(n),
            RunEvent::Action(a) => j.on_action(a),
            _ => {}
        }
    }
    j.settle(final_truth, None);
    j.judged
}
