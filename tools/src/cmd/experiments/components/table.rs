//! The components suite's markdown: our figures beside the paper's Table I,
//! how each row is judged and what is left out.

use std::fmt::Write as _;

use super::super::ExperimentsArgs;
use super::{ComponentSummary, ComponentsResult};

/// The paper's Table I for one class set.
pub(super) struct PaperComponents {
    yolo: (f64, f64),
    sam: (f64, f64),
    cut_plan: f64,
    collision: f64,
    cut: f64,
    push: f64,
    disturb: Option<f64>,
}

/// The paper's two-food figures.
pub(super) const PAPER_TWO: PaperComponents = PaperComponents {
    yolo: (0.76, 0.934),
    sam: (0.92, 0.975),
    cut_plan: 1.0,
    collision: 1.0,
    cut: 0.765,
    push: 0.692,
    disturb: Some(0.667),
};

/// The paper's three-food figures.
pub(super) const PAPER_THREE: PaperComponents = PaperComponents {
    yolo: (0.80, 0.929),
    sam: (0.90, 0.90),
    cut_plan: 0.90,
    collision: 0.80,
    cut: 0.667,
    push: 0.50,
    disturb: None,
};

impl PaperComponents {
    /// The run-level rates in the chart's order, percent (0 for none).
    pub(super) fn percents(&self) -> Vec<f64> {
        vec![
            100.0 * self.yolo.0,
            100.0 * self.sam.0,
            100.0 * self.cut_plan,
            100.0 * self.collision,
            100.0 * self.cut,
            100.0 * self.push,
            self.disturb.map_or(0.0, |d| 100.0 * d),
        ]
    }
}

fn pct(v: f64) -> String {
    format!("{:.1} %", 100.0 * v)
}

/// One table row: group, component, our cell, the paper's cell.
type Row = (
    &'static str,
    &'static str,
    fn(&ComponentSummary) -> String,
    fn(&PaperComponents) -> String,
);

/// The table's rows.
fn rows() -> [Row; 8] {
    [
        (
            "Vision",
            "detection (YOLO)",
            |s| {
                format!(
                    "{} (OL {})",
                    s.detection_run.cell(),
                    s.detection_object.cell()
                )
            },
            |p| format!("{} (OL {})", pct(p.yolo.0), pct(p.yolo.1)),
        ),
        (
            "",
            "segmentation (SAM)",
            |s| {
                format!(
                    "{} (OL {}; mean IoU {})",
                    s.segmentation_run.cell(),
                    s.segmentation_object.cell(),
                    s.mean_iou.map_or("-".to_string(), |v| format!("{v:.3}"))
                )
            },
            |p| format!("{} (OL {})", pct(p.sam.0), pct(p.sam.1)),
        ),
        (
            "Planner",
            "cut",
            |s| s.cut_planning_run.cell(),
            |p| pct(p.cut_plan),
        ),
        (
            "",
            "collision",
            |s| {
                format!(
                    "{} (per decision {})",
                    s.collision_run.cell(),
                    s.collision_decisions.cell()
                )
            },
            |p| pct(p.collision),
        ),
        (
            "Action",
            "cut (per cut)",
            |s| s.cut_actions.cell(),
            |p| pct(p.cut),
        ),
        (
            "",
            "push (per push)",
            |s| s.push_actions.cell(),
            |p| pct(p.push),
        ),
        (
            "",
            "disturb (per disturb)",
            |s| s.disturb_actions.cell(),
            |p| p.disturb.map_or("-".to_string(), pct),
        ),
        (
            "Task",
            "goal reached",
            |s| s.task_success.cell(),
            |_| "-".to_string(),
        ),
    ]
}

/// The suite's markdown.
pub(super) fn components_markdown(args: &ExperimentsArgs, r: &ComponentsResult) -> String {
    let mut md = format!(
        "# Components (paper Table I), lockstep, failure modes on\n\n\
         `robochop experiments --suite components{} --seed {}`\n\n",
        args.trials
            .map(|n| format!(" --trials {n}"))
            .unwrap_or_default(),
        args.seed
    );
    let (two, three) = (r.sets.first(), r.sets.get(1));
    let _ = writeln!(
        md,
        "| Component | | Two-food ours ({} trials) | Two-food paper | Three-food ours ({} trials) | Three-food paper |\n|---|---|---|---|---|---|",
        two.map_or(0, |s| s.trials),
        three.map_or(0, |s| s.trials)
    );
    for (group, name, ours, paper) in rows() {
        let _ = writeln!(
            md,
            "| {group} | {name} | {} | {} | {} | {} |",
            two.map_or("-".to_string(), ours),
            paper(&PAPER_TWO),
            three.map_or("-".to_string(), ours),
            paper(&PAPER_THREE)
        );
    }
    md.push_str("\nHow each row is judged:\n\n");
    for m in &r.method {
        let _ = writeln!(md, "- {m}");
    }
    md.push_str("\nLeft out:\n\n");
    for m in &r.left_out {
        let _ = writeln!(md, "- {m}");
    }
    md.push_str(
        "\nThe simulated cut always splits what the blade presses to the board and the camera is \
         a renderer, so vision and cut rates reflect the seeded failure modes and the rendered \
         frames, not real produce. The random scenes keep pieces at least 8 mm apart and the \
         frames are rendered, so detection and segmentation at the first observation are easy \
         here; the vision's weak point is after a cut, when two adjacent halves can read as one \
         (the disturb row and the loop's 'still stuck' notes, with the truth showing them \
         apart).\n",
    );
    md
}
