//! The loop's reading of each cut against the plant: for every cut the
//! loop ran, what it made of it (a split it saw, pieces held together, a
//! roll, a cut uncounted once the disturbs were spent, a blade that stopped
//! short of the board) beside how many pieces the plant's truth says the
//! cut made. A suite's table says how often each reading is right, so a
//! change to the cut judgement (`robochop_rt::planner::cut_judgement`) is
//! weighed on every cut it reads, not only on the trials it fixes.
//!
//! Only the record and the truth snapshots taken at its observations are
//! read; the loop never sees either table.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use robochop_hil::truth::GroundTruth;
use robochop_rt::planner::run_record::{Note, RunEvent};
use robochop_shared::food::FoodClass;
use serde::Serialize;

use super::probe::Snapshot;

/// What the loop made of one cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reading {
    /// The look after it showed more pieces of the food: counted.
    SplitSeen,
    /// No more pieces, taken for pieces held together: counted.
    HeldTogether,
    /// Planned through a glued pair as one piece: counted as one more
    /// piece per piece cut (two or more).
    ThroughGluedPair,
    /// Taken for a roll right after it: not counted.
    RolledAway,
    /// Counted at first, then not (a roll once the disturbs were spent,
    /// or a disturb that met a whole piece).
    UncountedLater,
    /// The blade stopped short of the board: not counted.
    BoardNotReached,
}

impl Reading {
    /// Every reading, in table order.
    pub const ALL: [Reading; 6] = [
        Reading::SplitSeen,
        Reading::HeldTogether,
        Reading::ThroughGluedPair,
        Reading::RolledAway,
        Reading::UncountedLater,
        Reading::BoardNotReached,
    ];

    /// Whether the loop counted the cut as a split in the end.
    pub fn counted(self) -> bool {
        self.right_column() > 0
    }

    /// The column of the table that reads it right: no piece made, one,
    /// or two or more.
    fn right_column(self) -> usize {
        match self {
            Reading::SplitSeen | Reading::HeldTogether => 1,
            Reading::ThroughGluedPair => 2,
            _ => 0,
        }
    }

    /// The reading in words, for the markdown.
    fn describe(self) -> &'static str {
        match self {
            Reading::SplitSeen => "more pieces seen (counted)",
            Reading::HeldTogether => "held together (counted)",
            Reading::ThroughGluedPair => "through a glued pair (counted as two or more)",
            Reading::RolledAway => "rolled away (not counted)",
            Reading::UncountedLater => "uncounted after the disturbs",
            Reading::BoardNotReached => "blade short of the board (not counted)",
        }
    }
}

/// Cuts per reading, by what the plant says each made: no piece, one, or
/// two or more (it went through two pieces).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CutAudit {
    /// `[none, one, two or more]` per reading (readings with no cut left out).
    pub by_reading: BTreeMap<Reading, [u32; 3]>,
}

/// A cut waiting for the look after it and for the notes that follow.
struct Pending {
    food: FoodClass,
    board_reached: bool,
    /// Planned through a glued pair ([`Note::CutThroughGlued`]).
    through_glued: bool,
    truth_before: Option<usize>,
    seen_before: u32,
    /// Set at the look after the cut.
    after: Option<(Reading, Option<usize>)>,
}

/// Walking one record: the food being cut, the last look, and the cut
/// waiting for its reading.
struct Walk<F> {
    truth_at: F,
    audit: CutAudit,
    /// The food of the last decision.
    food: Option<FoodClass>,
    /// The last decision planned its cut through a glued pair.
    through_glued: bool,
    /// The last look: its frame sequence and the pieces seen per food.
    look: Option<(u64, BTreeMap<FoodClass, u32>)>,
    pending: Option<Pending>,
}

impl<F: Fn(u64, FoodClass) -> Option<usize>> Walk<F> {
    fn on_decision(&mut self, food: FoodClass) {
        self.food = Some(food);
        self.through_glued = false;
    }

    /// The look after a cut gives its first reading.
    fn on_observation(&mut self, seq: u64, seen: BTreeMap<FoodClass, u32>) {
        if let Some(p) = self.pending.as_mut().filter(|p| p.after.is_none()) {
            let now = seen.get(&p.food).copied().unwrap_or(0);
            let reading = if !p.board_reached {
                Reading::BoardNotReached
            } else if p.through_glued {
                Reading::ThroughGluedPair
            } else if now > p.seen_before {
                Reading::SplitSeen
            } else {
                Reading::HeldTogether
            };
            p.after = Some((reading, (self.truth_at)(seq, p.food)));
        }
        self.look = Some((seq, seen));
    }

    /// A note after the look can take the count back.
    fn on_note(&mut self, food: FoodClass, note: &Note) {
        if matches!(note, Note::CutThroughGlued { .. }) {
            self.through_glued = true;
        }
        if let Some(p) = self.pending.as_mut()
            && let Some((reading, _)) = p.after.as_mut()
            && reading.counted()
            && food == p.food
        {
            match note {
                Note::RolledAway { .. } => *reading = Reading::RolledAway,
                Note::CutNotCounted { .. } => *reading = Reading::UncountedLater,
                _ => {}
            }
        }
    }

    /// A new cut settles the one before it; `board_reached` is absent for
    /// a cut that could not be run.
    fn on_cut(&mut self, board_reached: Option<bool>, final_count: &impl Fn(FoodClass) -> usize) {
        if let Some(p) = self.pending.take() {
            self.audit.settle(p, final_count);
        }
        let (Some(food), Some(board_reached)) = (self.food, board_reached) else {
            return;
        };
        let look = self.look.as_ref();
        self.pending = Some(Pending {
            food,
            board_reached,
            through_glued: self.through_glued,
            truth_before: look.and_then(|(seq, _)| (self.truth_at)(*seq, food)),
            seen_before: look
                .and_then(|(_, seen)| seen.get(&food).copied())
                .unwrap_or(0),
            after: None,
        });
    }
}

impl CutAudit {
    /// The audit of one run: `events` is its record, `truth_at` the true
    /// count of a food at the observation with a frame sequence (absent
    /// where no snapshot was taken), `final_count` the true count at the
    /// end (for a cut with no look after it).
    pub fn of_record(
        events: &[RunEvent],
        truth_at: impl Fn(u64, FoodClass) -> Option<usize>,
        final_count: impl Fn(FoodClass) -> usize,
    ) -> Self {
        let mut walk = Walk {
            truth_at,
            audit: CutAudit::default(),
            food: None,
            through_glued: false,
            look: None,
            pending: None,
        };
        for e in events {
            match e {
                RunEvent::Decision(d) => walk.on_decision(d.cut.food),
                RunEvent::Observation(o) => walk.on_observation(
                    o.detections.frame_sequence,
                    o.counts.iter().map(|c| (c.food, c.count)).collect(),
                ),
                RunEvent::Note(n) => walk.on_note(n.food, &n.note),
                RunEvent::Action(a) if a.kind == "cut" => {
                    walk.on_cut(a.result.as_ref().map(|r| r.board_reached), &final_count);
                }
                _ => {}
            }
        }
        if let Some(p) = walk.pending.take() {
            walk.audit.settle(p, &final_count);
        }
        walk.audit
    }

    /// The audit of a run scored with the probe: its truth `snapshots`
    /// by frame sequence, and the board as the run left it.
    pub(super) fn of_probe(
        events: &[RunEvent],
        snapshots: &BTreeMap<u64, Snapshot>,
        final_truth: &GroundTruth,
    ) -> Self {
        Self::of_record(
            events,
            |seq, food| snapshots.get(&seq).map(|s| s.truth.count(food)),
            |food| final_truth.count(food),
        )
    }

    /// Adds a cut once nothing more can change its reading.
    fn settle(&mut self, p: Pending, final_count: &impl Fn(FoodClass) -> usize) {
        let Some(before) = p.truth_before else { return };
        let (reading, after) = match p.after {
            Some((r, after)) => (r, after),
            // No look after it: only the blade's report is known.
            None if !p.board_reached => (Reading::BoardNotReached, None),
            None if p.through_glued => (Reading::ThroughGluedPair, None),
            None => (Reading::HeldTogether, None),
        };
        let after = after.unwrap_or_else(|| final_count(p.food));
        let made = after.saturating_sub(before).min(2);
        self.by_reading.entry(reading).or_default()[made] += 1;
    }

    /// Adds another run's audit.
    pub fn add(&mut self, other: &CutAudit) {
        for (r, n) in &other.by_reading {
            let row = self.by_reading.entry(*r).or_default();
            for (a, b) in row.iter_mut().zip(n) {
                *a += b;
            }
        }
    }

    /// Cuts audited.
    pub fn cuts(&self) -> u32 {
        self.by_reading.values().flatten().sum()
    }

    /// Cuts the loop read right: the pieces it counted are the pieces
    /// the plant made (none, one, or two or more through a glued pair).
    pub fn right(&self) -> u32 {
        self.by_reading
            .iter()
            .map(|(r, n)| n[r.right_column()])
            .sum()
    }

    /// The table, for a suite's markdown.
    pub fn markdown(&self) -> String {
        let mut md = String::from("### The loop's reading of each cut, against the plant\n\n");
        if self.cuts() == 0 {
            md.push_str("No cut was run.\n");
            return md;
        }
        md.push_str("| Reading | Made no piece | One piece | Two or more |\n|---|---|---|---|\n");
        for r in Reading::ALL {
            if let Some(n) = self.by_reading.get(&r) {
                let _ = writeln!(md, "| {} | {} | {} | {} |", r.describe(), n[0], n[1], n[2]);
            }
        }
        let _ = writeln!(
            md,
            "\n{} of {} cuts read right (the pieces counted are the pieces made); a cut \
             that made two pieces or more went through two.",
            self.right(),
            self.cuts()
        );
        md
    }
}

/// The sum of many runs' audits.
pub(super) fn all_readings<'a>(audits: impl IntoIterator<Item = &'a CutAudit>) -> CutAudit {
    let mut all = CutAudit::default();
    for a in audits {
        all.add(a);
    }
    all
}

#[cfg(test)]
mod tests {
    use robochop_rt::planner::loop_report::FoodCount;
    use robochop_rt::planner::run_record::{
        ActionRecord, NoteRecord, ObservationRecord, SkillOutcome,
    };
    use robochop_shared::messages::{Detections, SkillRequest};

    use super::*;

    const APPLE: FoodClass = FoodClass::Apple;

    fn look(seq: u64, seen: u32) -> RunEvent {
        RunEvent::Observation(Box::new(ObservationRecord {
            step: 0,
            counts: vec![FoodCount {
                food: APPLE,
                count: seen,
            }],
            detections: Detections::new(seq, 0.0),
        }))
    }

    fn cut(board_reached: bool) -> RunEvent {
        RunEvent::Action(ActionRecord {
            step: 0,
            kind: "cut".into(),
            purpose: String::new(),
            request: SkillRequest::observe(0),
            result: Some(SkillOutcome {
                state: "Done".into(),
                failure: "None".into(),
                detail: String::new(),
                board_reached,
                max_force_n: None,
                min_tcp_z_m: None,
            }),
            error: None,
        })
    }

    fn note(note: Note) -> RunEvent {
        RunEvent::Note(NoteRecord {
            step: 0,
            food: APPLE,
            note,
        })
    }

    /// A decision on the apple: read from a planned record, so the test
    /// does not build one by hand.
    fn decision() -> RunEvent {
        let line = r#"{"event":"decision","step":0,"cut":{"food":"apple","target_index":0,"target_area_m2":0.004,"target_axis_rad":0.0,"target_board_xy_m":[0.0,0.0],"cut_board_xy_m":[0.0,0.0],"blade_centre_board_m":[0.0,0.0],"angle_rad":0.0,"style":"even","chord_board_m":[[0.0,0.0],[0.0,0.0]],"pieces":[{"area_m2":0.002,"thickness_m":0.03},{"area_m2":0.002,"thickness_m":0.03}],"sweep_board_m":[0.0,0.0]},"footprint":{"centre_board_m":[0.0,0.0],"angle_rad":0.0,"half_length_m":0.1,"half_width_m":0.01,"corners_board_m":[[0.0,0.0],[0.0,0.0],[0.0,0.0],[0.0,0.0]]},"colliding":[],"wall":{"wall":"clear"},"pushes":[],"decision":"cut"}"#;
        serde_json::from_str(line).expect("a decision line")
    }

    /// The truth per frame sequence, for the apple.
    fn audit(events: &[RunEvent], truth: &[(u64, usize)], end: usize) -> CutAudit {
        let truth: BTreeMap<u64, usize> = truth.iter().copied().collect();
        CutAudit::of_record(events, |seq, _| truth.get(&seq).copied(), |_| end)
    }

    #[test]
    fn each_cut_is_read_beside_what_the_plant_made() {
        let events = [
            look(1, 1),
            decision(),
            cut(true), // seen 1 -> 2, truth 1 -> 2: a split seen, right
            look(2, 2),
            decision(),
            cut(true), // seen 2 -> 2, truth 2 -> 3, taken for a roll: wrong
            look(3, 2),
            note(Note::RolledAway {
                cut_board_xy_m: [0.0, 0.0],
                nearest_m: None,
            }),
            decision(),
            cut(true), // seen 2 -> 2, truth 3 -> 5: held, through two pieces
            look(4, 2),
            decision(),
            cut(false), // short of the board, nothing made: right
            look(5, 2),
            note(Note::CutNotCounted {
                reason: "ContactNotReached".into(),
            }),
        ];
        let a = audit(&events, &[(1, 1), (2, 2), (3, 3), (4, 5), (5, 5)], 5);
        assert_eq!(a.by_reading[&Reading::SplitSeen], [0, 1, 0]);
        assert_eq!(a.by_reading[&Reading::RolledAway], [0, 1, 0]);
        assert_eq!(a.by_reading[&Reading::HeldTogether], [0, 0, 1]);
        assert_eq!(a.by_reading[&Reading::BoardNotReached], [1, 0, 0]);
        assert_eq!((a.right(), a.cuts()), (2, 4));
    }

    #[test]
    fn a_cut_uncounted_after_its_disturbs_is_read_so() {
        let events = [
            look(1, 1),
            decision(),
            cut(true),
            look(2, 1),
            note(Note::Stuck {
                observed: 1,
                expected: 2,
            }),
            look(3, 1),
            note(Note::CutNotCounted {
                reason: "counted as a roll".into(),
            }),
        ];
        // The plant rolled it: nothing made, and the loop took it back.
        let a = audit(&events, &[(1, 1), (2, 1), (3, 1)], 1);
        assert_eq!(a.by_reading[&Reading::UncountedLater], [1, 0, 0]);
        assert_eq!(a.right(), 1);
    }

    #[test]
    fn a_cut_planned_through_a_glued_pair_is_right_when_it_made_two() {
        let through = || {
            note(Note::CutThroughGlued {
                target_index: 0,
                glued_indices: vec![1],
            })
        };
        let events = [
            look(1, 1),
            decision(),
            through(),
            cut(true), // truth 2 -> 4: both halves cut, as counted
            look(2, 2),
            decision(),
            through(),
            cut(true), // truth 4 -> 5: only one of the pair cut
            look(3, 3),
            decision(),
            cut(true), // no glued pair this time
            look(4, 4),
        ];
        let a = audit(&events, &[(1, 2), (2, 4), (3, 5), (4, 6)], 6);
        assert_eq!(a.by_reading[&Reading::ThroughGluedPair], [0, 1, 1]);
        assert_eq!(a.by_reading[&Reading::SplitSeen], [0, 1, 0]);
        assert_eq!(a.right(), 2);
    }

    #[test]
    fn audits_add_and_the_table_names_every_reading_seen() {
        let events = [look(1, 1), decision(), cut(true), look(2, 2)];
        let mut a = audit(&events, &[(1, 1), (2, 2)], 2);
        let b = a.clone();
        a.add(&b);
        assert_eq!(a.by_reading[&Reading::SplitSeen], [0, 2, 0]);
        let md = a.markdown();
        assert!(
            md.contains("| more pieces seen (counted) | 0 | 2 | 0 |"),
            "{md}"
        );
        assert!(md.contains("2 of 2 cuts read right"), "{md}");
        assert!(CutAudit::default().markdown().contains("No cut was run"));
    }
}
