//! The run record: every step of the chop loop (what was seen, decided and
//! done) as serde events, written as JSON lines and read back for replay.
//!
//! Each line is one [`RunEvent`], tagged by `"event"`. Observations carry
//! the full [`Detections`] (contours included), so a reader can re-run the
//! planner on exactly what the loop saw; decisions carry the geometry a
//! picture of the step needs: the planned cut (centroid, angle, the chord it
//! cuts), the blade footprint polygon, the colliding objects and every push
//! (start, end, direction); actions carry the request and the skill's
//! result.

use std::io::{BufRead, Write};

use robochop_shared::food::FoodClass;
use robochop_shared::messages::{Detections, SkillKind, SkillRequest};
use serde::{Deserialize, Serialize};

use super::collision::{BladeFootprint, WallCheck};
use super::cut_plan::{CutPlan, CutRefusal};
use super::goals::Goal;
use super::loop_config::LoopConfig;
use super::loop_report::{GoalReport, LoopReport, Unreachable};
use super::push_plan::PushPlan;
use crate::executor::SkillResult;

/// Re-exported: the counts an observation record carries (defined with the
/// loop's report, which carries them too).
pub use super::loop_report::FoodCount;

/// Version of the record's layout, in [`RunEvent::Started`].
pub const RECORD_VERSION: u32 = 1;

/// Writing or reading a record failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The writer or reader failed.
    #[error("run record I/O: {0}")]
    Io(#[from] std::io::Error),
    /// An event could not be encoded.
    #[error("run record: cannot encode an event: {0}")]
    Encode(serde_json::Error),
    /// A line is not a valid event.
    #[error("run record line {line}: {source}")]
    Decode {
        /// 1-based line number.
        line: usize,
        /// What was wrong.
        source: serde_json::Error,
    },
}

/// One observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationRecord {
    /// Actions run before it (observes included).
    pub step: u32,
    /// Per-food counts, every food.
    pub counts: Vec<FoodCount>,
    /// What vision reported, as received.
    pub detections: Detections,
}

/// What the loop decided for a planned cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// The path is clear: cut.
    Cut,
    /// Push first (then observe and re-plan).
    Push,
    /// The path cannot be cleared: the goal is given up.
    GiveUp,
}

/// A planned cut with its collision check and pushes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    /// Actions run before it.
    pub step: u32,
    /// The cut as planned on the latest observation.
    pub cut: CutPlan,
    /// The blade's footprint at that cut.
    pub footprint: BladeFootprint,
    /// Indices (in the latest observation) of the objects it hits.
    pub colliding: Vec<usize>,
    /// The footprint against the walls.
    pub wall: WallCheck,
    /// Pushes planned to clear the path (none when cutting).
    pub pushes: Vec<PushPlan>,
    /// What the loop does.
    pub decision: Decision,
}

/// How a skill ended, as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillOutcome {
    /// Done, Failed or Cancelled.
    pub state: String,
    /// Why it failed ("None" unless failed).
    pub failure: String,
    /// Detail of a failure.
    pub detail: String,
    /// The blade reached the board (a cut's success signal).
    pub board_reached: bool,
    /// Largest external force felt, N (absent when not finite).
    pub max_force_n: Option<f64>,
    /// Lowest TCP height reached, m, base frame (absent when not finite).
    pub min_tcp_z_m: Option<f64>,
}

impl From<&SkillResult> for SkillOutcome {
    fn from(r: &SkillResult) -> Self {
        let finite = |v: f64| v.is_finite().then_some(v);
        Self {
            state: format!("{:?}", r.state),
            failure: format!("{:?}", r.failure),
            detail: r.detail.clone(),
            board_reached: r.board_reached,
            max_force_n: finite(r.max_force_n),
            min_tcp_z_m: finite(r.min_tcp_z_m),
        }
    }
}

/// One skill run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionRecord {
    /// Actions run before it.
    pub step: u32,
    /// The skill's name (cut, push, disturb, home).
    pub kind: String,
    /// Why it was run, in words.
    pub purpose: String,
    /// What was asked.
    pub request: SkillRequest,
    /// How it ended; absent when the skill could not be run.
    pub result: Option<SkillOutcome>,
    /// Why it could not be run.
    pub error: Option<String>,
}

/// Something the loop noticed and how it reacted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "note", rename_all = "snake_case")]
pub enum Note {
    /// Fewer pieces than a successful cut should have left: stuck pieces,
    /// a disturb follows.
    Stuck {
        /// Seen.
        observed: u32,
        /// Expected.
        expected: u32,
    },
    /// The last cut's pieces still read as one after every attempt to part
    /// them; the cut counts by the robot's record (the blade reached the
    /// board through a piece that did not roll away).
    CountFromRecord {
        /// Seen.
        observed: u32,
        /// Expected.
        expected: u32,
        /// The seam kept to split the mask with, board frame, m (absent:
        /// no mask lies at the cut, so only the count is kept).
        seam_board_xy_m: Option<[f64; 2]>,
        /// The seam's direction, rad.
        seam_angle_rad: f64,
    },
    /// The camera now sees a seam's pieces apart (or lost the pair): the
    /// seam is no longer applied.
    SeamDropped {
        /// Where the seam was, board frame, m.
        seam_board_xy_m: [f64; 2],
    },
    /// Fewer pieces than before with no cut to blame (a push merged two in
    /// the camera's view, or one left the board): the expectation follows
    /// what is seen.
    CountDropped {
        /// Expected.
        expected: u32,
        /// Seen.
        observed: u32,
    },
    /// A round of pushes pressed a pushed piece against another, and the
    /// camera reads them as one mask: the mask is split at the waist of
    /// the joined outline ([`super::piece_tracking`]).
    PushMerged {
        /// A point on the seam, board frame, m.
        seam_board_xy_m: [f64; 2],
        /// The seam's direction, rad.
        seam_angle_rad: f64,
    },
    /// The blade's slide after a cut carried one of its pieces against a
    /// neighbour, and the camera reads the two as one mask: the mask is
    /// split at the waist of the joined outline
    /// ([`super::piece_tracking::cut_merge_seam`]).
    CutMerged {
        /// A point on the seam, board frame, m.
        seam_board_xy_m: [f64; 2],
        /// The seam's direction, rad.
        seam_angle_rad: f64,
    },
    /// A push did not move its piece (it is held, or is part of the piece
    /// beside it): it is not pushed again this goal, and, when of the
    /// goal's food and against the target, is cut through with it.
    PushDidNotMove {
        /// Where the piece lies, board frame, m.
        board_xy_m: [f64; 2],
    },
    /// The target's path could not be cleared (pushes spent, or none
    /// helps), and another piece of the food is planned on instead.
    TryAnotherPiece {
        /// Where the blocked piece lies, board frame, m.
        blocked_board_xy_m: [f64; 2],
    },
    /// Before the goal's first cut a look showed more pieces of the food
    /// than the goal started from: nothing makes or removes a piece before
    /// a cut, so the fewer were touching pieces the camera merged. The goal
    /// counts from the most seen.
    StartRaised {
        /// The count the goal started from.
        from: u32,
        /// The most pieces seen since, before any cut.
        to: u32,
    },
    /// More pieces than expected (a cut that did not report the board
    /// still split the piece, or a push separated stuck ones).
    CountRose {
        /// Expected.
        expected: u32,
        /// Seen.
        observed: u32,
    },
    /// The cut did not reach the board: not counted, retried.
    CutNotCounted {
        /// The skill's failure and detail.
        reason: String,
    },
    /// After a cut that did not raise the count, no piece of the food lies
    /// near the cut: the target rolled away; re-planned.
    RolledAway {
        /// Where the cut was, m.
        cut_board_xy_m: [f64; 2],
        /// Distance to the nearest piece of the food, m (none left: absent).
        nearest_m: Option<f64>,
    },
    /// After a push the target is not where it was expected; re-planned.
    TargetMoved {
        /// Where it was expected, m.
        expected_board_xy_m: [f64; 2],
        /// Distance to the nearest piece of the food, m.
        nearest_m: Option<f64>,
    },
    /// The largest piece's path could not be cleared, so another piece of
    /// the food whose path is already clear is cut instead.
    CutElsewhere {
        /// The piece that stayed blocked (index in the detections).
        blocked_index: usize,
        /// The piece cut instead.
        instead_index: usize,
    },
    /// The cut goes across a seam through pieces glued to the target (a
    /// pair the camera reads as one and a push cannot part: pushing one
    /// moves both), so it is counted as that many more pieces.
    CutThroughGlued {
        /// Index of the target in the detections.
        target_index: usize,
        /// The glued pieces the blade also cuts.
        glued_indices: Vec<usize>,
    },
    /// The look after a cut shows more pieces than the goal's cuts can
    /// have made (one more per piece cut): the camera reads a piece as two.
    /// The loop counts no more than the bound.
    CountAboveCuts {
        /// Seen.
        observed: u32,
        /// The most the cuts can have made.
        bound: u32,
    },
    /// The target is a whole round fruit whose planned cut's path is not
    /// clear: it is cut along another line through its centroid whose path
    /// is (a round fruit has no long axis, so either style cuts it alike).
    CutTurned {
        /// Index of the target in the detections.
        target_index: usize,
        /// The planned line's direction, rad.
        planned_angle_rad: f64,
        /// The line cut instead, rad.
        turned_angle_rad: f64,
    },
    /// The record counts pieces no mask shows, so some masks hold two
    /// (or more) pieces, the largest most likely; a cut through such a mask
    /// cuts both and makes one piece more than counted. The `hidden`
    /// largest masks are passed over for a smaller piece.
    LargestMayHoldTwo {
        /// Pieces the record counts beyond the masks seen.
        hidden: u32,
        /// Index of the piece cut instead, in the detections.
        instead_index: usize,
    },
    /// The piece planned on holds two by the areas the goal's cuts gave
    /// its pieces ([`crate::planner::area_ledger::AreaLedger::holds_two`]):
    /// its centroid lies on their joint, where a cut splits neither. The
    /// largest piece that is one is cut instead.
    AreaHoldsTwo {
        /// Index of the mask passed over, in the detections.
        pair_index: usize,
        /// Index of the piece cut instead.
        instead_index: usize,
    },
    /// The cut on one piece is refused (see [`CutRefusal`]): another piece
    /// of the food is planned on instead.
    PieceRefused {
        /// Why.
        refusal: CutRefusal,
        /// Where the piece lies, board frame, m.
        board_xy_m: [f64; 2],
    },
    /// No cut could be planned.
    CutRefused {
        /// Why.
        refusal: CutRefusal,
    },
    /// A goal asks for fewer pieces than are already on the board.
    TargetBelowBoard {
        /// Asked for.
        target: u32,
        /// On the board.
        observed: u32,
    },
}

/// A note about one food.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoteRecord {
    /// Actions run before it.
    pub step: u32,
    /// The food the loop was working on.
    #[serde(with = "super::goals::food_name")]
    pub food: FoodClass,
    /// What.
    #[serde(flatten)]
    pub note: Note,
}

/// One line of the run record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum RunEvent {
    /// The run started.
    Started {
        /// [`RECORD_VERSION`].
        version: u32,
        /// The goals, in the order worked on.
        goals: Vec<Goal>,
        /// The loop's settings.
        config: LoopConfig,
        /// Inner half extents of the board, m (x, y), for drawing the walls.
        board_half_extents_m: [f64; 2],
    },
    /// A fresh observation (boxed: it carries a whole [`Detections`]).
    Observation(Box<ObservationRecord>),
    /// An observation failed (timeout, stale or invalid detections).
    ObserveFailed {
        /// Actions run before it.
        step: u32,
        /// Attempt number, from 1.
        attempt: u32,
        /// Why.
        error: String,
    },
    /// A planned cut and what to do about it.
    Decision(DecisionRecord),
    /// A skill run.
    Action(ActionRecord),
    /// Something noticed.
    Note(NoteRecord),
    /// A goal ended.
    GoalFinished(GoalReport),
    /// The run ended with this report.
    Finished {
        /// The report.
        report: LoopReport,
    },
    /// The run stopped with an error.
    Aborted {
        /// Actions run before it.
        step: u32,
        /// The error.
        error: String,
    },
}

impl RunEvent {
    /// The unreachable reason of a finished goal, if this is one.
    pub fn unreachable(&self) -> Option<&Unreachable> {
        match self {
            RunEvent::GoalFinished(g) => g.outcome.unreachable(),
            _ => None,
        }
    }
}

/// Where the loop writes its events.
pub trait RecordSink {
    /// Stores one event.
    fn record(&mut self, event: &RunEvent) -> Result<(), RecordError>;
}

/// Keeps the events in memory.
impl RecordSink for Vec<RunEvent> {
    fn record(&mut self, event: &RunEvent) -> Result<(), RecordError> {
        self.push(event.clone());
        Ok(())
    }
}

/// Writes events as JSON lines, flushing after each so a crash keeps
/// every step before it.
#[derive(Debug)]
pub struct JsonLinesSink<W: Write> {
    writer: W,
}

impl<W: Write> JsonLinesSink<W> {
    /// A sink writing to `writer`.
    pub fn new(writer: W) -> Self {
        Self { writer }
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.writer
    }
}

impl<W: Write> RecordSink for JsonLinesSink<W> {
    fn record(&mut self, event: &RunEvent) -> Result<(), RecordError> {
        serde_json::to_writer(&mut self.writer, event).map_err(RecordError::Encode)?;
        self.writer.write_all(b"\n")?;
        self.writer.flush()?;
        Ok(())
    }
}

/// Reads a JSON-lines record back; blank lines are skipped.
pub fn read_record<R: BufRead>(reader: R) -> Result<Vec<RunEvent>, RecordError> {
    let mut events = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let event = serde_json::from_str(&line).map_err(|source| RecordError::Decode {
            line: i + 1,
            source,
        })?;
        events.push(event);
    }
    Ok(events)
}

/// The skill's name for a request.
pub fn kind_name(request: &SkillRequest) -> &'static str {
    match request.kind() {
        Some(SkillKind::Observe) => "observe",
        Some(SkillKind::Cut) => "cut",
        Some(SkillKind::Push) => "push",
        Some(SkillKind::Disturb) => "disturb",
        Some(SkillKind::Home) => "home",
        None => "unknown",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robochop_shared::messages::{SkillFailure, SkillState};

    #[test]
    fn events_round_trip_through_json_lines() {
        let result = SkillResult {
            kind: SkillKind::Cut,
            state: SkillState::Failed,
            failure: SkillFailure::ContactNotReached,
            detail: "the blade did not reach the board".into(),
            board_reached: false,
            max_force_n: 42.5,
            min_tcp_z_m: f64::INFINITY,
            segments_done: 2,
        };
        let request = SkillRequest::cut(4, [0.01, -0.02], 1.2, 90.0);
        let events = vec![
            RunEvent::Started {
                version: RECORD_VERSION,
                goals: vec![],
                config: LoopConfig::default(),
                board_half_extents_m: [0.175, 0.25],
            },
            RunEvent::Action(ActionRecord {
                step: 3,
                kind: kind_name(&request).into(),
                purpose: "cut".into(),
                request,
                result: Some(SkillOutcome::from(&result)),
                error: None,
            }),
            RunEvent::Note(NoteRecord {
                step: 4,
                food: FoodClass::Carrot,
                note: Note::RolledAway {
                    cut_board_xy_m: [0.01, -0.02],
                    nearest_m: None,
                },
            }),
        ];
        let mut sink = JsonLinesSink::new(Vec::new());
        for e in &events {
            sink.record(e).unwrap();
        }
        let bytes = sink.into_inner();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert!(text.contains(r#""event":"note""#) && text.contains(r#""food":"carrot""#));
        let back = read_record(bytes.as_slice()).unwrap();
        assert_eq!(back, events);
        // The infinite height became "absent", not an unreadable number.
        let RunEvent::Action(a) = &back[1] else {
            panic!()
        };
        assert_eq!(a.result.as_ref().unwrap().min_tcp_z_m, None);
        assert_eq!(a.result.as_ref().unwrap().failure, "ContactNotReached");
    }

    #[test]
    fn a_broken_line_is_reported_with_its_number() {
        let text = "\n{\"event\":\"aborted\",\"step\":1,\"error\":\"x\"}\n{\"event\":\"nope\"}\n";
        match read_record(text.as_bytes()) {
            Err(RecordError::Decode { line, .. }) => assert_eq!(line, 3),
            other => panic!("{other:?}"),
        }
    }
}
