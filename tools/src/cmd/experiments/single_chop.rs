//! `single-chop` (the paper's Table III): one piece of each food alone on
//! the board, halved even or long, five trials per food and style.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use indicatif::ProgressBar;
use robochop_hil::scene::{ObjectSpec, SceneSpec};
use robochop_rt::planner::goals::{CutStyle, Goal};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_shared::food::FoodClass;
use robochop_vision::config::VisionHostConfig;
use serde::Serialize;

use super::failure_class::FailureTally;
use super::outcome::{TrialOutcome, observed_count_of, true_count_of};
use super::probe::run_probe;
use super::records::TrialRecords;
use super::scenes::one_piece_scene;
use super::{
    ExperimentsArgs, Rate, Setup, Suite, SuiteOutputs, derive_seed, say, style_name, write_outputs,
};
use crate::cmd::run_task::{Failures, TaskSpec};
use crate::output::progress_bar;
use crate::plots::Panel;

/// The paper's Table III: single-chop success per food and style.
fn paper_single_chop(food: FoodClass, style: CutStyle) -> f64 {
    match (food, style) {
        (FoodClass::Apple, _) => 1.0,
        (FoodClass::Cucumber, CutStyle::Even) => 1.0,
        (FoodClass::Cucumber, CutStyle::Long) => 0.8,
        (FoodClass::Carrot, CutStyle::Even) => 0.8,
        (FoodClass::Carrot, CutStyle::Long) => 0.4,
    }
}

/// One single-chop trial.
#[derive(Debug, Clone, Serialize)]
pub struct SingleTrial {
    /// Food.
    pub food: &'static str,
    /// Style.
    pub style: &'static str,
    /// Trial number in its cell, from 1.
    pub trial: usize,
    /// Seed of the scene and the plant.
    pub seed: u64,
    /// The piece placed.
    pub object: Option<ObjectSpec>,
    /// Pieces wanted (2).
    pub target: u32,
    /// Pieces of the food on the board at the end (ground truth).
    pub true_count: u32,
    /// Pieces in the loop's last observation.
    pub observed_count: u32,
    /// How the task ended.
    #[serde(flatten)]
    pub outcome: TrialOutcome,
}

impl SingleTrial {
    /// The paper's measure: the first cut split the piece (2 pieces after
    /// one cut, no roll re-planned, no cut short of the board).
    fn first_chop_split(&self) -> bool {
        let o = &self.outcome;
        o.success && o.actions.cut == 1 && o.notes.rolled_away == 0 && o.notes.cut_not_counted == 0
    }

    /// The trial's line on stderr.
    fn line(&self) -> String {
        format!(
            "single-chop {:<8} {:<4} #{}: {} ({} pieces, {} stuck, {} cut, {} disturb, {} rolled away){}",
            self.food,
            self.style,
            self.trial,
            if self.outcome.strict_success {
                "success"
            } else if self.outcome.success {
                "2 pieces, not confirmed by the loop"
            } else {
                "FAILED"
            },
            self.true_count,
            self.outcome.stuck_pieces,
            self.outcome.actions.cut,
            self.outcome.actions.disturb,
            self.outcome.notes.rolled_away,
            self.outcome.why_suffix(false)
        )
    }
}

/// One food x style cell.
#[derive(Debug, Clone, Serialize)]
pub struct SingleCell {
    /// Food.
    pub food: &'static str,
    /// Style.
    pub style: &'static str,
    /// Ours: trials with `success`.
    pub ours: Rate,
    /// Ours: trials with `strict_success`.
    pub ours_strict: Rate,
    /// Ours: the first cut split the piece (2 pieces after one cut, no roll
    /// re-planned): the paper's measure, a single chop.
    pub first_chop: Rate,
    /// The paper's rate (Table III).
    pub paper_rate: f64,
}

impl SingleCell {
    /// The cell of `food` and `style` from its trials.
    fn of(food: FoodClass, style: CutStyle, trials: &[SingleTrial]) -> Self {
        let mut cell = SingleCell {
            food: food.name(),
            style: style_name(style),
            ours: Rate::default(),
            ours_strict: Rate::default(),
            first_chop: Rate::default(),
            paper_rate: paper_single_chop(food, style),
        };
        for t in trials {
            cell.ours.add(t.outcome.success);
            cell.ours_strict.add(t.outcome.strict_success);
            cell.first_chop.add(t.first_chop_split());
        }
        cell
    }
}

/// `single-chop` results.
#[derive(Debug, Clone, Serialize)]
pub struct SingleChopResult {
    /// How it ran.
    #[serde(flatten)]
    pub setup: Setup,
    /// Trials per cell.
    pub trials_per_cell: usize,
    /// Pieces drawn that the cut rules could not halve, and so drawn again.
    pub pieces_redrawn: u32,
    /// Per cell.
    pub cells: Vec<SingleCell>,
    /// Failed trials by class.
    pub failure_classes: FailureTally,
    /// Every trial.
    pub trials: Vec<SingleTrial>,
    /// What the simulation makes easy, and what was not reproduced.
    pub notes: Vec<String>,
}

/// The suite while it runs.
struct SingleChop<'a> {
    args: &'a ExperimentsArgs,
    vision: &'a VisionHostConfig,
    /// Where every trial's record and truth are kept (`--records`).
    records: TrialRecords,
    loop_config: LoopConfig,
    bar: ProgressBar,
    /// Pieces drawn that the cut rules could not halve, drawn again.
    redrawn: u32,
}

impl SingleChop<'_> {
    /// The paper's sizes, whole to 1/8; a piece the cut rules could not
    /// halve even with a perfect cut is drawn again ([`one_piece_scene`]).
    fn draw_scene(&mut self, food: FoodClass, style: CutStyle, seed: u64) -> Result<SceneSpec> {
        let (scene, redrawn) = one_piece_scene(seed, food, style, 2, &self.loop_config)?;
        self.redrawn += redrawn;
        Ok(scene)
    }

    /// Trial `t` (from 0) of the cell `food` x `style`.
    fn trial(&mut self, food: FoodClass, style: CutStyle, t: usize) -> Result<SingleTrial> {
        let seed = derive_seed(
            self.args.seed,
            &[
                Suite::SingleChop.tag(),
                food.id() as u64,
                style as u64,
                t as u64,
            ],
        );
        let scene = self.draw_scene(food, style, seed)?;
        let goal = Goal {
            food,
            pieces: 2,
            style,
        };
        let spec = TaskSpec {
            scene,
            goals: vec![goal],
            seed,
            failures: Failures::All,
            vision: self.vision.clone(),
            loop_config: self.loop_config,
        };
        let mut events = Vec::new();
        let (o, probe) = run_probe(&spec, &mut events)?;
        let name = format!("{}-{}-{:02}", food.name(), style_name(style), t + 1);
        self.records.keep(&name, &events, &probe)?;
        let final_truth = probe.inner.plant().truth();
        let trial = SingleTrial {
            food: food.name(),
            style: style_name(style),
            trial: t + 1,
            seed,
            object: spec.scene.objects.first().cloned(),
            target: 2,
            true_count: true_count_of(&o, food),
            observed_count: observed_count_of(&o, food),
            outcome: TrialOutcome::of(&o, &events, &final_truth),
        };
        say(&self.bar, trial.line());
        self.bar.inc(1);
        Ok(trial)
    }
}

/// Runs the suite and writes its outputs.
pub(super) fn run(
    args: &ExperimentsArgs,
    foods: &[FoodClass],
    vision: &VisionHostConfig,
    dir: &Path,
) -> Result<ExitCode> {
    let t0 = Instant::now();
    let foods = if foods.is_empty() {
        FoodClass::ALL.to_vec()
    } else {
        foods.to_vec()
    };
    let n = args.trials.unwrap_or(5);
    let styles = [CutStyle::Even, CutStyle::Long];
    let mut suite = SingleChop {
        args,
        vision,
        records: TrialRecords::new(args, dir, "single-chop"),
        loop_config: LoopConfig::default(),
        bar: progress_bar(foods.len() * styles.len() * n, "single-chop"),
        redrawn: 0,
    };
    let mut trials = Vec::new();
    let mut cells = Vec::new();
    for &food in &foods {
        for &style in &styles {
            let cell = (0..n)
                .map(|t| suite.trial(food, style, t))
                .collect::<Result<Vec<_>>>()?;
            cells.push(SingleCell::of(food, style, &cell));
            trials.extend(cell);
        }
    }
    suite.bar.finish_and_clear();
    let result = SingleChopResult {
        setup: Setup::new(Suite::SingleChop, args.seed, t0.elapsed().as_secs_f64()),
        trials_per_cell: n,
        pieces_redrawn: suite.redrawn,
        cells,
        failure_classes: FailureTally::of(trials.iter().map(|t| t.outcome.failure)),
        trials,
        notes: notes(suite.redrawn),
    };
    write_outputs(
        args,
        dir,
        Suite::SingleChop,
        &result,
        &SuiteOutputs {
            markdown: &markdown(args, &result),
            chart_title: "robochop experiments: single chop",
            panels: &panels(&result),
        },
    )
}

/// What the simulation makes easy, and what was not reproduced.
fn notes(redrawn: u32) -> Vec<String> {
    vec![
        format!(
            "Placement: a random pose inside the walls (the paper placed the piece at the board \
             centre); as the paper, a piece from a whole to 1/8 of one, of random size within the \
             food's nominal range. A piece the cut rules could not halve even with a perfect cut \
             (a half below 3 cm^2 or 10 mm, or a cut longer than the 18 cm blade, as lengthwise \
             through most whole cucumbers and carrots) is drawn again: {redrawn} were."
        ),
        "The simulated cut always splits a piece the blade presses through to the board; what \
         fails is set by the seeded failure modes (stuck halves, rolls of round or long produce \
         on lengthwise cuts, slips at walls) with the plant's default probabilities listed under \
         failure_modes; lengthwise rolls are calibrated to the paper's own single-chop failures \
         (60 % of carrots, 20 % of cucumbers when the blade is centred). The loop retries a cut \
         that rolled the piece and disturbs stuck halves, so the first columns count tasks \
         reaching 2 pieces; 'the first chop split it' (one cut, no roll) is the paper's measure. \
         Differences from the paper's numbers reflect these settings, not a better chop."
            .to_string(),
    ]
}

/// The suite's markdown: the table and the notes.
fn markdown(args: &ExperimentsArgs, result: &SingleChopResult) -> String {
    let mut md = format!(
        "# Single chop (paper Table III), lockstep, failure modes on\n\n\
         `robochop experiments --suite single-chop --trials {} --seed {}`\n\n\
         | Food | Style | Ours: 2 pieces (truth) | Ours: and none stuck, loop saw 2 | Ours: the first chop split it | Paper |\n\
         |---|---|---|---|---|---|\n",
        result.trials_per_cell, args.seed
    );
    for c in &result.cells {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.0} % |",
            c.food,
            c.style,
            c.ours.cell(),
            c.ours_strict.cell(),
            c.first_chop.cell(),
            100.0 * c.paper_rate
        );
    }
    md.push('\n');
    md.push_str(&result.failure_classes.markdown());
    md.push('\n');
    for note in &result.notes {
        let _ = writeln!(md, "- {note}");
    }
    md
}

/// The suite's chart: success per cell, ours and the paper's.
fn panels(result: &SingleChopResult) -> Vec<Panel> {
    let series = |name: &str, f: fn(&SingleCell) -> f64| {
        (name.to_string(), result.cells.iter().map(f).collect())
    };
    vec![Panel::Bars {
        title: "Single chop: success per food and style (log axis; 0 % is not drawn)".to_string(),
        y_label: "success, %".to_string(),
        categories: result
            .cells
            .iter()
            .map(|c| format!("{} {}", c.food, c.style))
            .collect(),
        series: vec![
            series("ours (2 pieces)", |c| c.ours.percent()),
            series("ours (none stuck, loop confirmed)", |c| {
                c.ours_strict.percent()
            }),
            series("ours (the first chop split it)", |c| c.first_chop.percent()),
            series("paper", |c| 100.0 * c.paper_rate),
        ],
    }]
}
