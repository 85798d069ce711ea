//! `multi-object` (the paper's Table IV): random cluttered scenes, a
//! target count per food above the one on the board; a task is fully
//! successful when every target is reached exactly.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_hil::scene::SceneSpec;
use robochop_rt::planner::cut_plan::CutPoint;
use robochop_rt::planner::goals::{CutStyle, Goal, MAX_PIECES};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::seams::reachable_pieces;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::Detections;
use robochop_vision::config::VisionHostConfig;
use serde::Serialize;

use super::cut_audit::{CutAudit, all_readings};
use super::failure_class::FailureTally;
use super::outcome::{TrialOutcome, true_count_of};
use super::probe::run_probe;
use super::records::TrialRecords;
use super::scenes::{ideal_detections, random_scene_with_food};
use super::{
    ExperimentsArgs, Rate, Setup, Suite, SuiteOutputs, derive_seed, say, style_name, write_outputs,
    write_trial_scene,
};
use crate::cmd::run_task::{Failures, TaskSpec};
use crate::output::progress_bar;
use crate::plots::Panel;

/// The paper's Table IV: 7 of 10 multi-object tasks fully successful.
const PAPER_MULTI_SUCCESS: (u32, u32) = (7, 10);

/// The largest target the paper's Table IV asked for (8 pieces).
const PAPER_MAX_TARGET: u32 = 8;

/// The largest target per start piece drawn: the paper's Table IV asked for
/// at most 3.5 times the start count (2 apples to 7), never 5 or 8 pieces
/// from a single one.
const MAX_TARGET_PER_START_PIECE: u32 = 4;

/// Pieces of one food at the start and the target.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FoodTarget {
    /// Food.
    pub food: &'static str,
    /// Pieces at the start (the scene).
    pub initial: u32,
    /// Target (0 when the food is absent: no goal).
    pub target: u32,
    /// Cut style asked for.
    pub style: Option<&'static str>,
    /// Pieces at the end (ground truth).
    pub final_true: u32,
    /// Pieces the loop's goal counted from (its report's
    /// `observed_at_start`): where it differs from `initial`, the camera
    /// miscounted the whole pieces before any cut. `None`: no goal, or the
    /// loop stopped before its report.
    pub loop_start: Option<u32>,
}

impl FoodTarget {
    /// `food` with `initial` pieces and no goal (absent, or no target the
    /// cut rules reach).
    fn no_goal(food: FoodClass, initial: u32) -> Self {
        Self {
            food: food.name(),
            initial,
            target: 0,
            style: None,
            final_true: 0,
            loop_start: None,
        }
    }
}

/// One multi-object trial.
#[derive(Debug, Clone, Serialize)]
pub struct MultiTrial {
    /// Experiment number, from 1.
    pub experiment: usize,
    /// Scene and plant seed.
    pub seed: u64,
    /// Objects on the board at the start.
    pub objects: usize,
    /// Per food.
    pub foods: Vec<FoodTarget>,
    /// The goals as a prompt `robochop parse` reads.
    pub prompt: String,
    /// The command that replays this trial with pictures (the scene is
    /// written beside the results).
    pub rerun: String,
    /// The loop's reading of each of its cuts, against the plant.
    pub cut_readings: CutAudit,
    /// How the task ended.
    #[serde(flatten)]
    pub outcome: TrialOutcome,
}

impl MultiTrial {
    /// The trial's line on stderr.
    fn line(&self) -> String {
        format!(
            "multi-object #{}: {} [{}] ({} stuck) ({} cut, {} push, {} disturb, {} rolled away){}",
            self.experiment,
            if self.outcome.success {
                "success"
            } else {
                "FAILED"
            },
            self.foods
                .iter()
                .filter(|f| f.target > 0)
                .map(|f| {
                    let from = match f.loop_start {
                        Some(n) if n != f.initial => format!(" (counted from {n})"),
                        _ => String::new(),
                    };
                    format!(
                        "{} {}->{} got {}{from}",
                        f.food, f.initial, f.target, f.final_true
                    )
                })
                .collect::<Vec<_>>()
                .join(", "),
            self.outcome.stuck_pieces,
            self.outcome.actions.cut,
            self.outcome.actions.push,
            self.outcome.actions.disturb,
            self.outcome.notes.rolled_away,
            self.outcome.why_suffix(true)
        )
    }
}

/// `multi-object` results.
#[derive(Debug, Clone, Serialize)]
pub struct MultiObjectResult {
    /// How it ran.
    #[serde(flatten)]
    pub setup: Setup,
    /// Foods the scenes were drawn from.
    pub foods: Vec<&'static str>,
    /// Fully successful tasks (`success`).
    pub ours: Rate,
    /// Tasks with `strict_success`.
    pub ours_strict: Rate,
    /// The paper's rate (7/10).
    pub paper_rate: f64,
    /// Targets drawn above what the cut rules reach on the true outlines,
    /// and so drawn again lower (or, for a food with no reachable target,
    /// dropped).
    pub targets_redrawn: u32,
    /// Failed trials by class.
    pub failure_classes: FailureTally,
    /// The loop's reading of every cut of every trial, against the plant.
    pub cut_readings: CutAudit,
    /// Every trial.
    pub trials: Vec<MultiTrial>,
    /// How targets were drawn, what the simulation makes easy.
    pub notes: Vec<String>,
}

/// The goals as a prompt `robochop parse` reads back to the same goals.
fn goal_prompt(goals: &[Goal]) -> String {
    let parts: Vec<String> = goals
        .iter()
        .map(|g| {
            format!(
                "{} into {} {} pieces",
                g.food.name(),
                g.pieces,
                style_name(g.style)
            )
        })
        .collect();
    format!("cut the {}", parts.join(" and the "))
}

/// A scene, its goals and the per-food start and targets.
type Drawn = (SceneSpec, Vec<Goal>, Vec<FoodTarget>);

/// The target of one food present with `initial` pieces, drawn as the
/// paper's Table IV (see the suite's notes); one the cut rules cannot reach
/// on the `ideal` detections is drawn again below what they reach (counted
/// in `redrawn`), and a food with no reachable target gets no goal.
fn draw_target(
    rng: &mut ChaCha8Rng,
    food: FoodClass,
    initial: u32,
    ideal: &Detections,
    loop_config: &LoopConfig,
    redrawn: &mut u32,
) -> (Option<Goal>, FoodTarget) {
    let hi = PAPER_MAX_TARGET
        .min(MAX_TARGET_PER_START_PIECE * initial)
        .max(initial + 1)
        .min(MAX_PIECES);
    let mut target = rng.random_range(initial + 1..=hi);
    let style = if rng.random_bool(0.5) {
        CutStyle::Even
    } else {
        CutStyle::Long
    };
    // A person sets targets the pieces on the board allow: one the cut
    // rules cannot reach even with perfect cuts is drawn again below what
    // they reach. The paper's cut point keeps the targets the same when
    // the loop's own rule changes.
    let reachable = reachable_pieces(ideal, food, style, CutPoint::Centroid, loop_config, hi);
    if target > reachable {
        *redrawn += 1;
        if reachable <= initial {
            return (None, FoodTarget::no_goal(food, initial));
        }
        target = rng.random_range(initial + 1..=reachable);
    }
    let goal = Goal {
        food,
        pieces: target,
        style,
    };
    let per_food = FoodTarget {
        food: food.name(),
        initial,
        target,
        style: Some(style_name(style)),
        final_true: 0,
        loop_start: None,
    };
    (Some(goal), per_food)
}

/// A random scene of `foods` and a target per food present (see
/// [`draw_target`]).
fn draw_targets(
    seed: u64,
    foods: &[FoodClass],
    loop_config: &LoopConfig,
    redrawn: &mut u32,
) -> Result<Drawn> {
    let scene = random_scene_with_food(seed, foods);
    let ideal = ideal_detections(&scene, seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, &[0x7A59]));
    let mut goals = Vec::new();
    let mut per_food = Vec::new();
    for &food in foods {
        let initial = scene.objects.iter().filter(|o| o.food == food).count() as u32;
        if initial == 0 {
            per_food.push(FoodTarget::no_goal(food, initial));
            continue;
        }
        let (goal, target) = draw_target(&mut rng, food, initial, &ideal, loop_config, redrawn);
        goals.extend(goal);
        per_food.push(target);
    }
    Ok((scene, goals, per_food))
}

/// The suite while it runs.
struct MultiObject<'a> {
    args: &'a ExperimentsArgs,
    vision: &'a VisionHostConfig,
    foods: Vec<FoodClass>,
    /// Where every trial's scene is written.
    scenes_dir: PathBuf,
    /// Where every trial's record and truth are kept (`--records`).
    records: TrialRecords,
    loop_config: LoopConfig,
    bar: ProgressBar,
    /// Targets drawn above what the cut rules reach, drawn again.
    redrawn: u32,
}

impl MultiObject<'_> {
    /// The trial's scene and goals; a scene whose pieces allow no target at
    /// all is drawn again (up to 16 times).
    fn draw(&mut self, seed: u64) -> Result<Drawn> {
        let mut draw = 0u64;
        loop {
            let scene_seed = if draw == 0 {
                seed
            } else {
                derive_seed(seed, &[0x5CE7E, draw])
            };
            let drawn = draw_targets(
                scene_seed,
                &self.foods,
                &self.loop_config,
                &mut self.redrawn,
            )?;
            if !drawn.1.is_empty() || draw >= 16 {
                return Ok(drawn);
            }
            draw += 1;
        }
    }

    /// Trial `t` (from 0).
    fn trial(&mut self, t: usize) -> Result<MultiTrial> {
        let seed = derive_seed(self.args.seed, &[Suite::MultiObject.tag(), t as u64]);
        let (scene, goals, mut per_food) = self.draw(seed)?;
        let prompt = goal_prompt(&goals);
        let rerun = write_trial_scene(&self.scenes_dir, t, &scene, seed, &prompt)?;
        let spec = TaskSpec {
            scene,
            goals,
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
        for f in &mut per_food {
            if let Some(food) = FoodClass::from_name(f.food) {
                f.final_true = true_count_of(&o, food);
                f.loop_start = o.report.as_ref().and_then(|r| {
                    r.goals
                        .iter()
                        .find(|g| g.goal.food == food)
                        .map(|g| g.observed_at_start)
                });
            }
        }
        let trial = MultiTrial {
            experiment: t + 1,
            seed,
            objects: spec.scene.objects.len(),
            foods: per_food,
            prompt,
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
    let foods = if foods.is_empty() {
        vec![FoodClass::Apple, FoodClass::Cucumber]
    } else {
        foods.to_vec()
    };
    let n = args.trials.unwrap_or(10);
    // Every trial's scene is written so a failure can be replayed with
    // pictures (`robochop demo --lockstep`, the command in the trial's JSON).
    let scenes_dir = dir.join("multi-object-scenes");
    std::fs::create_dir_all(&scenes_dir)
        .with_context(|| format!("creating {}", scenes_dir.display()))?;
    let mut suite = MultiObject {
        args,
        vision,
        foods,
        scenes_dir,
        records: TrialRecords::new(args, dir, "multi-object"),
        loop_config: LoopConfig::default(),
        bar: progress_bar(n, "multi-object"),
        redrawn: 0,
    };
    let trials = (0..n).map(|t| suite.trial(t)).collect::<Result<Vec<_>>>()?;
    suite.bar.finish_and_clear();
    let result = summarise(&suite, trials, t0.elapsed().as_secs_f64());
    write_outputs(
        args,
        dir,
        Suite::MultiObject,
        &result,
        &SuiteOutputs {
            markdown: &markdown(args, &suite.foods, &result),
            chart_title: "robochop experiments: multi-object scenes",
            panels: &panels(&result),
        },
    )
}

/// The suite's result from its trials.
fn summarise(
    suite: &MultiObject<'_>,
    trials: Vec<MultiTrial>,
    wall_time_s: f64,
) -> MultiObjectResult {
    let mut rate = Rate::default();
    let mut strict = Rate::default();
    for t in &trials {
        rate.add(t.outcome.success);
        strict.add(t.outcome.strict_success);
    }
    MultiObjectResult {
        setup: Setup::new(Suite::MultiObject, suite.args.seed, wall_time_s),
        foods: suite.foods.iter().map(|f| f.name()).collect(),
        ours: rate,
        ours_strict: strict,
        paper_rate: paper_rate(),
        targets_redrawn: suite.redrawn,
        failure_classes: FailureTally::of(trials.iter().map(|t| t.outcome.failure)),
        cut_readings: all_readings(trials.iter().map(|t| &t.cut_readings)),
        trials,
        notes: notes(&suite.foods, suite.redrawn),
    }
}

/// The paper's fully successful share.
fn paper_rate() -> f64 {
    f64::from(PAPER_MULTI_SUCCESS.0) / f64::from(PAPER_MULTI_SUCCESS.1)
}

/// How targets were drawn, what the simulation makes easy.
fn notes(foods: &[FoodClass], redrawn: u32) -> Vec<String> {
    vec![
        format!(
            "Scenes: SceneSpec::random with 1-10 objects of {} (the paper's Table IV used apples \
             and cucumbers), fractions whole to 1/8, random sizes and poses.",
            foods
                .iter()
                .map(|f| f.name())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        format!(
            "Targets: for every food present, uniform in (count + 1)..=max(min({PAPER_MAX_TARGET}, \
             {MAX_TARGET_PER_START_PIECE} x count), count + 1) as the paper's Table IV (targets \
             above the start count, at most 8, at most 3.5x the start there); style even or long \
             with equal odds (the paper does not say which it used). A target the cut rules \
             cannot reach even with perfect cuts through each piece's centroid (the paper's rule, \
             whatever the loop's) on the scene's true outlines (pieces below the \
             3 cm^2 / 10 mm minimum, a chord longer than the blade) is drawn again below what they \
             reach, as a person setting the goal for those pieces would: {redrawn} of this run's \
             targets were; a food with no reachable target gets no goal, a scene with none is drawn \
             again."
        ),
        "Success: every target reached exactly, judged from the plant's ground truth. The \
         simulated cut always splits what the blade presses to the board; failures come from the \
         seeded failure modes (stuck halves, rolls on lengthwise cuts, wall slips), the vision \
         pipeline on rendered frames, and the loop's own limits (minimum piece size, retries)."
            .to_string(),
    ]
}

/// The table's header: the per-food columns of start, target and end.
fn table_header(md: &mut String, foods: &[FoodClass]) {
    let _ = write!(md, "| Experiment | Objects |");
    for f in foods {
        let _ = write!(md, " Initial {} |", f.name());
    }
    for f in foods {
        let _ = write!(md, " Target {} |", f.name());
    }
    for f in foods {
        let _ = write!(md, " Final {} |", f.name());
    }
    md.push_str(" Stuck left | Loop agrees | Success? |\n|---|---|");
    for _ in 0..3 * foods.len() + 3 {
        md.push_str("---|");
    }
    md.push('\n');
}

/// One trial's row of the table.
fn table_row(md: &mut String, t: &MultiTrial) {
    let _ = write!(md, "| {} | {} |", t.experiment, t.objects);
    for f in &t.foods {
        let _ = write!(md, " {} |", f.initial);
    }
    for f in &t.foods {
        match f.style {
            Some(s) => {
                let _ = write!(md, " {} {s} |", f.target);
            }
            None => md.push_str(" - |"),
        }
    }
    for f in &t.foods {
        let _ = write!(md, " {} |", f.final_true);
    }
    let _ = writeln!(
        md,
        " {} | {} | {} |",
        t.outcome.stuck_pieces,
        if t.outcome.loop_reached { "yes" } else { "no" },
        if t.outcome.success { "Yes" } else { "No" }
    );
}

/// The suite's markdown: the table, the rates and the notes.
fn markdown(args: &ExperimentsArgs, foods: &[FoodClass], result: &MultiObjectResult) -> String {
    let mut md = format!(
        "# Multi-object scenes (paper Table IV), lockstep, failure modes on\n\n\
         `robochop experiments --suite multi-object --trials {} --seed {}`\n\n",
        result.trials.len(),
        args.seed
    );
    table_header(&mut md, foods);
    for t in &result.trials {
        table_row(&mut md, t);
    }
    let _ = writeln!(
        md,
        "\n**Fully successful (truth counts): {}; with no stuck pieces left and the loop \
         confirming every goal: {} (paper: {}/{}, {:.0} %)**\n",
        result.ours.cell(),
        result.ours_strict.cell(),
        PAPER_MULTI_SUCCESS.0,
        PAPER_MULTI_SUCCESS.1,
        100.0 * result.paper_rate
    );
    md.push_str(&result.failure_classes.markdown());
    md.push('\n');
    md.push_str(&result.cut_readings.markdown());
    md.push('\n');
    for note in &result.notes {
        let _ = writeln!(md, "- {note}");
    }
    md
}

/// The suite's chart: the fully successful share, ours and the paper's.
fn panels(result: &MultiObjectResult) -> Vec<Panel> {
    vec![Panel::Bars {
        title: "Multi-object: tasks fully successful (log axis; 0 % is not drawn)".to_string(),
        y_label: "success, %".to_string(),
        categories: vec!["fully successful".to_string()],
        series: vec![
            (
                "ours (truth counts)".to_string(),
                vec![result.ours.percent()],
            ),
            (
                "ours (none stuck, loop confirmed)".to_string(),
                vec![result.ours_strict.percent()],
            ),
            ("paper".to_string(), vec![100.0 * result.paper_rate]),
        ],
    }]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trial_prompts_parse_back_to_their_goals() {
        let goals = vec![
            Goal {
                food: FoodClass::Apple,
                pieces: 7,
                style: CutStyle::Even,
            },
            Goal {
                food: FoodClass::Cucumber,
                pieces: 3,
                style: CutStyle::Long,
            },
        ];
        let back = robochop_rt::planner::goals::parse_goals(&goal_prompt(&goals));
        assert_eq!(back.ok(), Some(goals));
    }
}
