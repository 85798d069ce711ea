//! `single-piece`: one piece of any food anywhere inside the walls, cut
//! into 2, 3 or 4 pieces of either style; the food, the target, the style,
//! the piece and its pose all drawn anew per trial. Not one of the paper's
//! tables: the simplest task the loop must not fail, over many placements.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_hil::scene::{ObjectSpec, SceneSpec};
use robochop_rt::planner::goals::{CutStyle, Goal};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_shared::food::FoodClass;
use robochop_vision::config::VisionHostConfig;
use serde::Serialize;

use super::cut_audit::{CutAudit, all_readings};
use super::failure_class::FailureTally;
use super::outcome::{TrialOutcome, observed_count_of, true_count_of};
use super::probe::run_probe;
use super::records::TrialRecords;
use super::scenes::one_piece_scene;
use super::{
    ExperimentsArgs, Rate, Setup, Suite, SuiteOutputs, derive_seed, say, style_name, write_outputs,
    write_trial_scene,
};
use crate::cmd::run_task::{Failures, TaskSpec};
use crate::output::progress_bar;
use crate::plots::Panel;

/// Targets drawn: 2, 3 or 4 pieces.
const TARGETS: std::ops::RangeInclusive<u32> = 2..=4;

/// Draws of a piece per target before the target is lowered (see
/// [`one_piece_scene`]).
const DRAWS: u32 = 32;

/// The goal: at least this share of trials successful.
const GOAL_RATE: f64 = 0.98;

/// One trial.
#[derive(Debug, Clone, Serialize)]
pub struct PieceTrial {
    /// Trial number, from 1.
    pub trial: usize,
    /// Seed of the draw and the plant.
    pub seed: u64,
    /// Food.
    pub food: &'static str,
    /// Style.
    pub style: &'static str,
    /// Pieces wanted.
    pub target: u32,
    /// The piece placed.
    pub object: Option<ObjectSpec>,
    /// Pieces of the food at the end (ground truth).
    pub true_count: u32,
    /// Pieces in the loop's last observation.
    pub observed_count: u32,
    /// The command that replays this trial with pictures (the scene is
    /// written beside the results).
    pub rerun: String,
    /// The loop's reading of each of its cuts, against the plant.
    pub cut_readings: CutAudit,
    /// How the task ended.
    #[serde(flatten)]
    pub outcome: TrialOutcome,
}

impl PieceTrial {
    fn line(&self) -> String {
        format!(
            "single-piece #{}: {} ({} {} into {} {}, got {}; {} cut, {} push, {} disturb){}",
            self.trial,
            if self.outcome.success {
                "success"
            } else {
                "FAILED"
            },
            self.food,
            self.object.as_ref().map_or(String::new(), |o| {
                if o.fraction >= 1.0 {
                    "(whole)".to_string()
                } else {
                    format!("({:.2})", o.fraction)
                }
            }),
            self.target,
            self.style,
            self.true_count,
            self.outcome.actions.cut,
            self.outcome.actions.push,
            self.outcome.actions.disturb,
            self.outcome.why_suffix(true)
        )
    }
}

/// Successes in one slice of the trials.
#[derive(Debug, Clone, Serialize)]
pub struct Slice {
    /// What the slice holds ("apple", "3 pieces", "long").
    pub name: String,
    /// Its successes.
    pub ours: Rate,
}

/// `single-piece` results.
#[derive(Debug, Clone, Serialize)]
pub struct SinglePieceResult {
    /// How it ran.
    #[serde(flatten)]
    pub setup: Setup,
    /// Fully successful trials.
    pub ours: Rate,
    /// The goal's rate.
    pub goal_rate: f64,
    /// By food, by target and by style.
    pub slices: Vec<Slice>,
    /// Pieces drawn that the cut rules could not cut into the target, and
    /// so drawn again.
    pub pieces_redrawn: u32,
    /// Targets lowered because no drawn piece allowed them.
    pub targets_lowered: u32,
    /// Failed trials by class.
    pub failure_classes: FailureTally,
    /// The loop's reading of every cut of every trial, against the plant.
    pub cut_readings: CutAudit,
    /// Every trial.
    pub trials: Vec<PieceTrial>,
}

/// The suite while it runs.
struct SinglePiece<'a> {
    args: &'a ExperimentsArgs,
    /// Where every trial's scene is written.
    scenes_dir: PathBuf,
    /// Where every trial's record and truth are kept (`--records`).
    records: TrialRecords,
    vision: &'a VisionHostConfig,
    foods: Vec<FoodClass>,
    loop_config: LoopConfig,
    bar: ProgressBar,
    redrawn: u32,
    lowered: u32,
}

impl SinglePiece<'_> {
    /// The trial's food, style, target and scene: a target no drawn piece
    /// allows is lowered (never below 2).
    fn draw(&mut self, seed: u64) -> Result<(FoodClass, CutStyle, u32, SceneSpec)> {
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, &[0x9E7E]));
        let food = self.foods[rng.random_range(0..self.foods.len())];
        let style = if rng.random_bool(0.5) {
            CutStyle::Even
        } else {
            CutStyle::Long
        };
        let mut target = rng.random_range(TARGETS);
        loop {
            let (scene, redrawn) = one_piece_scene(seed, food, style, target, &self.loop_config)?;
            self.redrawn += redrawn;
            if redrawn < DRAWS || target == *TARGETS.start() {
                return Ok((food, style, target, scene));
            }
            target -= 1;
            self.lowered += 1;
        }
    }

    fn trial(&mut self, t: usize) -> Result<PieceTrial> {
        let seed = derive_seed(self.args.seed, &[Suite::SinglePiece.tag(), t as u64]);
        let (food, style, target, scene) = self.draw(seed)?;
        let prompt = format!(
            "cut the {} into {target} {} pieces",
            food.name(),
            style_name(style)
        );
        let rerun = write_trial_scene(&self.scenes_dir, t, &scene, seed, &prompt)?;
        let spec = TaskSpec {
            scene,
            goals: vec![Goal {
                food,
                pieces: target,
                style,
            }],
            seed,
            failures: Failures::All,
            vision: self.vision.clone(),
            loop_config: self.loop_config,
        };
        let mut events = Vec::new();
        let (o, probe) = run_probe(&spec, &mut events)?;
        let name = format!("trial-{:02}", t + 1);
        self.records.keep(&name, &events, &probe)?;
        let final_truth = probe.inner.plant().truth();
        let trial = PieceTrial {
            trial: t + 1,
            seed,
            food: food.name(),
            style: style_name(style),
            target,
            object: spec.scene.objects.first().cloned(),
            true_count: true_count_of(&o, food),
            observed_count: observed_count_of(&o, food),
            rerun,
            cut_readings: CutAudit::of_probe(&events, &probe.snapshots, &final_truth),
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
    let n = args.trials.unwrap_or(100);
    let scenes_dir = dir.join("single-piece-scenes");
    std::fs::create_dir_all(&scenes_dir)
        .with_context(|| format!("creating {}", scenes_dir.display()))?;
    let mut suite = SinglePiece {
        args,
        scenes_dir,
        records: TrialRecords::new(args, dir, "single-piece"),
        vision,
        foods: if foods.is_empty() {
            FoodClass::ALL.to_vec()
        } else {
            foods.to_vec()
        },
        loop_config: LoopConfig::default(),
        bar: progress_bar(n, "single-piece"),
        redrawn: 0,
        lowered: 0,
    };
    let trials = (0..n).map(|t| suite.trial(t)).collect::<Result<Vec<_>>>()?;
    suite.bar.finish_and_clear();
    let result = SinglePieceResult {
        setup: Setup::new(Suite::SinglePiece, args.seed, t0.elapsed().as_secs_f64()),
        ours: rate_of(trials.iter()),
        goal_rate: GOAL_RATE,
        slices: slices(&suite.foods, &trials),
        pieces_redrawn: suite.redrawn,
        targets_lowered: suite.lowered,
        failure_classes: FailureTally::of(trials.iter().map(|t| t.outcome.failure)),
        cut_readings: all_readings(trials.iter().map(|t| &t.cut_readings)),
        trials,
    };
    write_outputs(
        args,
        dir,
        Suite::SinglePiece,
        &result,
        &SuiteOutputs {
            markdown: &markdown(args, &result),
            chart_title: "robochop experiments: one piece into 2-4",
            panels: &panels(&result),
        },
    )
}

fn rate_of<'t>(trials: impl Iterator<Item = &'t PieceTrial>) -> Rate {
    let mut r = Rate::default();
    for t in trials {
        r.add(t.outcome.success);
    }
    r
}

/// The rate by food, by target and by style.
fn slices(foods: &[FoodClass], trials: &[PieceTrial]) -> Vec<Slice> {
    let mut out: Vec<Slice> = foods
        .iter()
        .map(|f| Slice {
            name: f.name().to_string(),
            ours: rate_of(trials.iter().filter(|t| t.food == f.name())),
        })
        .collect();
    out.extend(TARGETS.map(|n| Slice {
        name: format!("{n} pieces"),
        ours: rate_of(trials.iter().filter(|t| t.target == n)),
    }));
    out.extend([CutStyle::Even, CutStyle::Long].map(|s| Slice {
        name: style_name(s).to_string(),
        ours: rate_of(trials.iter().filter(|t| t.style == style_name(s))),
    }));
    out
}

fn markdown(args: &ExperimentsArgs, result: &SinglePieceResult) -> String {
    let mut md = format!(
        "# One piece into 2, 3 or 4, lockstep, failure modes on\n\n\
         `robochop experiments --suite single-piece --trials {} --seed {}`\n\n\
         **Fully successful (truth counts): {} (goal: at least {:.0} %)**\n\n\
         | Slice | Successful |\n|---|---|\n",
        result.trials.len(),
        args.seed,
        result.ours.cell(),
        100.0 * result.goal_rate
    );
    for s in &result.slices {
        let _ = writeln!(md, "| {} | {} |", s.name, s.ours.cell());
    }
    md.push('\n');
    md.push_str(&result.failure_classes.markdown());
    md.push('\n');
    md.push_str(&result.cut_readings.markdown());
    let failed: Vec<String> = result
        .trials
        .iter()
        .filter(|t| !t.outcome.success)
        .map(|t| {
            format!(
                "- #{} (seed {}): {} into {} {}, got {}{}",
                t.trial,
                t.seed,
                t.food,
                t.target,
                t.style,
                t.true_count,
                t.outcome.why_suffix(true)
            )
        })
        .collect();
    if !failed.is_empty() {
        let _ = writeln!(md, "\nFailed trials:\n\n{}", failed.join("\n"));
    }
    let _ = writeln!(
        md,
        "\n- Each trial draws a food, a style, a target of 2-4 pieces and one piece (whole to \
         1/8, random size and pose inside the walls) from its seed; a piece the cut rules cannot \
         cut into the target even with perfect cuts through each piece's centroid (the paper's \
         rule) is drawn again ({} were), and a target no \
         piece allowed in {DRAWS} draws is lowered ({} were).",
        result.pieces_redrawn, result.targets_lowered
    );
    md
}

fn panels(result: &SinglePieceResult) -> Vec<Panel> {
    vec![Panel::Bars {
        title: "One piece into 2-4: success by slice (log axis; 0 % is not drawn)".to_string(),
        y_label: "success, %".to_string(),
        categories: std::iter::once("all".to_string())
            .chain(result.slices.iter().map(|s| s.name.clone()))
            .collect(),
        series: vec![
            (
                "ours".to_string(),
                std::iter::once(result.ours.percent())
                    .chain(result.slices.iter().map(|s| s.ours.percent()))
                    .collect(),
            ),
            (
                "goal".to_string(),
                vec![100.0 * result.goal_rate; result.slices.len() + 1],
            ),
        ],
    }]
}
