//! `robochop experiments`: the paper's three experiments (section
//! "Results") rerun in lockstep on seeded scenes, with the plant's failure
//! modes on, judged from the plant's ground truth.
//!
//! - `single-chop` (the paper's Table III): one whole piece of each food on
//!   an otherwise empty board, halved even or long.
//! - `multi-object` (Table IV): random cluttered scenes with a target count
//!   per food above the current one; fully successful or not.
//! - `components` (Table I): per-component success of one "chop the target
//!   in half" task on a random cluttered scene, from the run record and
//!   ground-truth snapshots taken at every observation.
//!
//! The loop never sees the truth: the snapshots are taken by a [`LoopIo`]
//! wrapper after each observation has been handed over, and are read only
//! after the run. Every trial's seed is derived from `--seed`, the suite,
//! the cell and the trial number, so trials are independent and the same
//! seed gives the same table.

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_hil::board_world::geometry::convex_polygons_separated;
use robochop_hil::board_world::{BoardWorld, FailureModes, PieceId, WorldConfig};
use robochop_hil::camera::{Renderer, Variation};
use robochop_hil::scene::{ObjectSpec, RandomSceneConfig, SceneSpec};
use robochop_hil::truth::{GroundTruth, TruthPiece};
use robochop_rt::executor::SkillResult;
use robochop_rt::planner::chop_loop::{ChopLoop, GoalOutcome, LoopIo, LoopIoError};
use robochop_rt::planner::cut_plan::CutRefusal;
use robochop_rt::planner::geometry::point_in_polygon;
use robochop_rt::planner::geometry::signed_area;
use robochop_rt::planner::goals::{CutStyle, Goal, MAX_PIECES};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::push_plan::PushReason;
use robochop_rt::planner::run_record::{Decision, DecisionRecord, Note, RunEvent};
use robochop_rt::planner::seams::{reachable_pieces, with_outline};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections, SkillRequest};
use robochop_vision::config::VisionHostConfig;
use robochop_vision::mask_geometry::BinaryMask;
use serde::Serialize;

use super::run_task::{Actions, Failures, TaskOutcome, TaskSpec, counts, judge};
use crate::lockstep_io::LockstepIo;
use crate::output::{BadInput, bench_dir, print_json, progress_bar, write_json};
use crate::plots::{Panel, write_png};

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Suite {
    /// Table I: per-component success on cluttered scenes.
    Components,
    /// Table III: one chop per food and style.
    SingleChop,
    /// Table IV: multi-step targets on cluttered scenes.
    MultiObject,
}

impl Suite {
    fn name(self) -> &'static str {
        match self {
            Suite::Components => "components",
            Suite::SingleChop => "single-chop",
            Suite::MultiObject => "multi-object",
        }
    }

    fn tag(self) -> u64 {
        match self {
            Suite::Components => 1,
            Suite::SingleChop => 2,
            Suite::MultiObject => 3,
        }
    }
}

/// Arguments of `robochop experiments`.
#[derive(Debug, Args)]
pub struct ExperimentsArgs {
    /// The experiment to rerun.
    #[arg(long, value_enum)]
    suite: Suite,
    /// Trials per cell (single-chop, default 5), scenes (multi-object,
    /// default 10), or trials of each class set (components: default 25
    /// two-food and 10 three-food).
    #[arg(long)]
    trials: Option<usize>,
    /// Base seed; every trial's scene and plant seeds derive from it.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (default: target/bench/experiments).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Foods to use, comma separated (single-chop: all three by default;
    /// multi-object: apple,cucumber as the paper; components: ignored, it
    /// uses the paper's two- and three-food sets).
    #[arg(long, value_delimiter = ',')]
    foods: Vec<String>,
    /// vision-host TOML configuration (models, mode, threads).
    #[arg(long)]
    vision_config: Option<PathBuf>,
    /// Print the result as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// Mixes `parts` into `base` (splitmix64 steps): independent trial seeds.
fn derive_seed(base: u64, parts: &[u64]) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    parts.iter().fold(mix(base), |acc, &p| mix(acc ^ mix(p)))
}

fn style_name(s: CutStyle) -> &'static str {
    match s {
        CutStyle::Even => "even",
        CutStyle::Long => "long",
    }
}

fn parse_foods(names: &[String]) -> Result<Vec<FoodClass>> {
    let mut out = Vec::new();
    for n in names {
        let f = FoodClass::from_name(n.trim()).ok_or_else(|| {
            BadInput(format!(
                "unknown food {n:?} in --foods; accepted: apple, cucumber, carrot"
            ))
        })?;
        if !out.contains(&f) {
            out.push(f);
        }
    }
    Ok(out)
}

/// A success count out of the trials (or actions) judged.
#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct Rate {
    /// Succeeded.
    pub succeeded: u32,
    /// Judged.
    pub judged: u32,
    /// `succeeded / judged`, absent when nothing was judged.
    pub rate: Option<f64>,
}

impl Rate {
    fn of(succeeded: u32, judged: u32) -> Rate {
        Rate {
            succeeded,
            judged,
            rate: (judged > 0).then(|| f64::from(succeeded) / f64::from(judged)),
        }
    }

    fn add(&mut self, ok: bool) {
        *self = Rate::of(self.succeeded + u32::from(ok), self.judged + 1);
    }

    fn cell(&self) -> String {
        match self.rate {
            Some(r) => format!("{}/{} ({:.1} %)", self.succeeded, self.judged, 100.0 * r),
            None => "- (not exercised)".to_string(),
        }
    }

    fn percent(&self) -> f64 {
        self.rate.map_or(0.0, |r| 100.0 * r)
    }
}

/// Counts of the loop's notes in a record.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct NoteCounts {
    /// Stuck pieces seen (a disturb followed).
    pub stuck: u32,
    /// The target rolled away from a cut.
    pub rolled_away: u32,
    /// The target moved after a push.
    pub target_moved: u32,
    /// Cuts that did not reach the board.
    pub cut_not_counted: u32,
    /// Cuts refused by the planner.
    pub cut_refused: u32,
}

fn note_counts(events: &[RunEvent]) -> NoteCounts {
    let mut n = NoteCounts::default();
    for e in events {
        if let RunEvent::Note(r) = e {
            match &r.note {
                Note::Stuck { .. } => n.stuck += 1,
                Note::RolledAway { .. } => n.rolled_away += 1,
                Note::TargetMoved { .. } => n.target_moved += 1,
                Note::CutNotCounted { .. } => n.cut_not_counted += 1,
                Note::CutRefused { .. } => n.cut_refused += 1,
                _ => {}
            }
        }
    }
    n
}

/// Why goals were given up, from the loop's report.
fn unreachable_reasons(o: &TaskOutcome) -> Vec<String> {
    o.report
        .as_ref()
        .map(|r| {
            r.goals
                .iter()
                .filter_map(|g| {
                    g.outcome
                        .unreachable()
                        .map(|u| format!("{}: {u}", g.goal.food.name()))
                })
                .collect()
        })
        .unwrap_or_default()
}

fn true_count_of(o: &TaskOutcome, food: FoodClass) -> u32 {
    o.true_counts
        .iter()
        .find(|c| c.food == food.name())
        .map_or(0, |c| c.count)
}

fn observed_count_of(o: &TaskOutcome, food: FoodClass) -> u32 {
    o.observed_counts
        .iter()
        .find(|c| c.food == food.name())
        .map_or(0, |c| c.count)
}

/// Pieces of `food` still stuck to another piece (ground truth).
fn stuck_pieces(truth: &GroundTruth, food: FoodClass) -> u32 {
    truth
        .pieces
        .iter()
        .filter(|p| {
            p.food == food
                && p.stuck_group.is_some()
                && truth
                    .pieces
                    .iter()
                    .any(|q| q.id != p.id && q.stuck_group == p.stuck_group)
        })
        .count() as u32
}

/// The loop itself reported every goal reached.
fn loop_reached(o: &TaskOutcome) -> bool {
    o.error.is_none()
        && o.report.as_ref().is_some_and(|r| {
            r.goals
                .iter()
                .all(|g| matches!(g.outcome, GoalOutcome::Reached))
        })
}

/// One per-trial line on stderr (above the bar when it is drawn).
fn say(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// What every suite's JSON starts with.
#[derive(Debug, Clone, Serialize)]
pub struct Setup {
    /// The suite.
    pub suite: &'static str,
    /// Base seed.
    pub seed: u64,
    /// Failure modes: "all" (the plant's realistic defaults).
    pub failures: Failures,
    /// The plant's failure-mode settings the trials ran with.
    pub failure_modes: FailureModes,
    /// Lockstep (one process, simulated time).
    pub lockstep: bool,
    /// Wall-clock time of the suite, s.
    pub wall_time_s: f64,
}

fn setup(suite: Suite, seed: u64) -> Setup {
    Setup {
        suite: suite.name(),
        seed,
        failures: Failures::All,
        failure_modes: Failures::All.modes(),
        lockstep: true,
        wall_time_s: 0.0,
    }
}

fn out_dir(args: &ExperimentsArgs) -> Result<PathBuf> {
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => bench_dir()?.join("experiments"),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

fn write_outputs<T: Serialize>(
    dir: &Path,
    suite: Suite,
    value: &T,
    markdown: &str,
    chart_title: &str,
    panels: &[Panel],
) -> Result<()> {
    write_json(&dir.join(format!("{}.json", suite.name())), value)?;
    let md = dir.join(format!("{}.md", suite.name()));
    std::fs::write(&md, markdown).with_context(|| format!("writing {}", md.display()))?;
    write_png(
        &dir.join(format!("{}.png", suite.name())),
        chart_title,
        panels,
        1000,
    )?;
    eprintln!("wrote {}/{}.{{json,md,png}}", dir.display(), suite.name());
    Ok(())
}

/// Runs `robochop experiments`.
pub fn run(args: &ExperimentsArgs) -> Result<ExitCode> {
    if args.trials == Some(0) {
        return Err(BadInput("--trials must be at least 1".to_string()).into());
    }
    let foods = parse_foods(&args.foods)?;
    let vision = super::run_task::vision_config(args.vision_config.as_deref())?;
    let dir = out_dir(args)?;
    match args.suite {
        Suite::SingleChop => single_chop(args, &foods, &vision, &dir),
        Suite::MultiObject => multi_object(args, &foods, &vision, &dir),
        Suite::Components => components(args, &vision, &dir),
    }
}

// ---------------------------------------------------------------- single-chop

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
    /// Every trial.
    pub trials: Vec<SingleTrial>,
    /// What the simulation makes easy, and what was not reproduced.
    pub notes: Vec<String>,
}

fn single_chop(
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
    let bar = progress_bar(foods.len() * styles.len() * n, "single-chop");
    let loop_config = LoopConfig::default();
    // Pieces drawn that the cut rules could not halve, drawn again.
    let mut redrawn = 0u32;
    let mut trials = Vec::new();
    let mut cells = Vec::new();
    for &food in &foods {
        for &style in &styles {
            let mut rate = Rate::default();
            let mut strict = Rate::default();
            let mut first = Rate::default();
            for t in 0..n {
                let seed = derive_seed(
                    args.seed,
                    &[
                        Suite::SingleChop.tag(),
                        food.id() as u64,
                        style as u64,
                        t as u64,
                    ],
                );
                // The paper's sizes, whole to 1/8; a piece the cut rules
                // could not halve even with a perfect cut (below the
                // minimum piece size, or longer than the blade along the
                // cut) is drawn again.
                let mut scene = SceneSpec::default();
                for k in 0..32u64 {
                    let draw_seed = if k == 0 {
                        seed
                    } else {
                        derive_seed(seed, &[0x51CE, k])
                    };
                    scene = SceneSpec::random(
                        draw_seed,
                        &RandomSceneConfig {
                            object_count: (1, 1),
                            foods: vec![food],
                            ..RandomSceneConfig::default()
                        },
                    );
                    let ideal = ideal_detections(&scene, draw_seed)?;
                    if reachable_pieces(&ideal, food, style, &loop_config, 2) >= 2 {
                        break;
                    }
                    redrawn += 1;
                }
                let goal = Goal {
                    food,
                    pieces: 2,
                    style,
                };
                let spec = TaskSpec {
                    scene: scene.clone(),
                    goals: vec![goal],
                    seed,
                    failures: Failures::All,
                    vision: vision.clone(),
                    loop_config,
                };
                let mut events = Vec::new();
                let (o, probe) = run_probe(&spec, &mut events)?;
                let stuck = stuck_pieces(&probe.inner.plant().truth(), food);
                let agreed = loop_reached(&o);
                rate.add(o.success);
                strict.add(o.success && stuck == 0 && agreed);
                let notes = note_counts(&events);
                first.add(
                    o.success
                        && o.actions.cut == 1
                        && notes.rolled_away == 0
                        && notes.cut_not_counted == 0,
                );
                let trial = SingleTrial {
                    food: food.name(),
                    style: style_name(style),
                    trial: t + 1,
                    seed,
                    object: scene.objects.first().cloned(),
                    target: 2,
                    true_count: true_count_of(&o, food),
                    observed_count: observed_count_of(&o, food),
                    outcome: TrialOutcome::of(&o, &events, stuck, agreed),
                };
                say(
                    &bar,
                    format!(
                        "single-chop {:<8} {:<4} #{}: {} ({} pieces, {} stuck, {} cut, {} disturb, {} rolled away){}",
                        trial.food,
                        trial.style,
                        trial.trial,
                        if trial.outcome.strict_success {
                            "success"
                        } else if o.success {
                            "2 pieces, not confirmed by the loop"
                        } else {
                            "FAILED"
                        },
                        trial.true_count,
                        trial.outcome.stuck_pieces,
                        o.actions.cut,
                        o.actions.disturb,
                        trial.outcome.notes.rolled_away,
                        trial
                            .outcome
                            .unreachable
                            .first()
                            .map(|r| format!("; {r}"))
                            .unwrap_or_default()
                    ),
                );
                trials.push(trial);
                bar.inc(1);
            }
            cells.push(SingleCell {
                food: food.name(),
                style: style_name(style),
                ours: rate,
                ours_strict: strict,
                first_chop: first,
                paper_rate: paper_single_chop(food, style),
            });
        }
    }
    bar.finish_and_clear();
    let notes = vec![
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
    ];
    let mut setup = setup(Suite::SingleChop, args.seed);
    setup.wall_time_s = t0.elapsed().as_secs_f64();
    let result = SingleChopResult {
        setup,
        trials_per_cell: n,
        pieces_redrawn: redrawn,
        cells,
        trials,
        notes,
    };
    let mut md = format!(
        "# Single chop (paper Table III), lockstep, failure modes on\n\n\
         `robochop experiments --suite single-chop --trials {n} --seed {}`\n\n\
         | Food | Style | Ours: 2 pieces (truth) | Ours: and none stuck, loop saw 2 | Ours: the first chop split it | Paper |\n\
         |---|---|---|---|---|---|\n",
        args.seed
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
    for note in &result.notes {
        let _ = writeln!(md, "- {note}");
    }
    print!("{md}");
    let panels = [Panel::Bars {
        title: "Single chop: success per food and style (log axis; 0 % is not drawn)".to_string(),
        y_label: "success, %".to_string(),
        categories: result
            .cells
            .iter()
            .map(|c| format!("{} {}", c.food, c.style))
            .collect(),
        series: vec![
            (
                "ours (2 pieces)".to_string(),
                result.cells.iter().map(|c| c.ours.percent()).collect(),
            ),
            (
                "ours (none stuck, loop confirmed)".to_string(),
                result
                    .cells
                    .iter()
                    .map(|c| c.ours_strict.percent())
                    .collect(),
            ),
            (
                "ours (the first chop split it)".to_string(),
                result
                    .cells
                    .iter()
                    .map(|c| c.first_chop.percent())
                    .collect(),
            ),
            (
                "paper".to_string(),
                result.cells.iter().map(|c| 100.0 * c.paper_rate).collect(),
            ),
        ],
    }];
    write_outputs(
        dir,
        Suite::SingleChop,
        &result,
        &md,
        "robochop experiments: single chop",
        &panels,
    )?;
    if args.json {
        print_json(&result)?;
    }
    Ok(ExitCode::SUCCESS)
}

// --------------------------------------------------------------- multi-object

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
        }
    }
}

/// How one trial's task ended: the fields every suite's trial shares.
#[derive(Debug, Clone, Serialize)]
pub struct TrialOutcome {
    /// Ground truth judged the task a success: every target reached exactly
    /// (stuck pieces count as separate pieces) and no error.
    pub success: bool,
    /// Pieces of the goals' foods still stuck to another (ground truth).
    pub stuck_pieces: u32,
    /// The loop itself reported every goal reached.
    pub loop_reached: bool,
    /// `success`, no stuck pieces left and the loop agreeing.
    pub strict_success: bool,
    /// Actions run.
    pub actions: Actions,
    /// The loop's notes.
    pub notes: NoteCounts,
    /// Goals given up, with the loop's reason.
    pub unreachable: Vec<String>,
    /// Why the loop stopped early.
    pub error: Option<String>,
    /// Simulated time, s.
    pub sim_time_s: f64,
}

impl TrialOutcome {
    /// From a task's outcome, its record, the stuck pieces left and whether
    /// the loop agreed.
    fn of(o: &TaskOutcome, events: &[RunEvent], stuck: u32, agreed: bool) -> Self {
        Self {
            success: o.success,
            stuck_pieces: stuck,
            loop_reached: agreed,
            strict_success: o.success && stuck == 0 && agreed,
            actions: o.actions,
            notes: note_counts(events),
            unreachable: unreachable_reasons(o),
            error: o.error.clone(),
            sim_time_s: o.sim_time_s,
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
    /// How the task ended.
    #[serde(flatten)]
    pub outcome: TrialOutcome,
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
    /// Every trial.
    pub trials: Vec<MultiTrial>,
    /// How targets were drawn, what the simulation makes easy.
    pub notes: Vec<String>,
}

/// A random scene of `foods` like the paper's, drawn again (up to 16 times,
/// from seeds derived from `seed`) while it holds no food: such a scene
/// would have no goal.
fn random_scene_with_food(seed: u64, foods: &[FoodClass]) -> SceneSpec {
    let config = RandomSceneConfig {
        foods: foods.to_vec(),
        ..RandomSceneConfig::default()
    };
    let mut scene = SceneSpec::default();
    for k in 0..16u64 {
        scene = SceneSpec::random(derive_seed(seed, &[k]), &config);
        if !scene.objects.is_empty() {
            break;
        }
    }
    scene
}

/// The scene's pieces as a perfect camera would report them: the true
/// outlines, areas and centroids, before anything moves.
fn ideal_detections(scene: &SceneSpec, seed: u64) -> Result<Detections> {
    let world = BoardWorld::from_scene(
        scene,
        BoardGeometry::default(),
        WorldConfig::default(),
        seed,
    )?;
    let mut d = Detections::new(0, 0.0);
    for piece in world.truth().pieces {
        let mut template = DetectedObject {
            confidence: 1.0,
            centroid_board_m: [0.0, 0.0, (0.5 * piece.height_m) as f32],
            ..DetectedObject::default()
        };
        template.set_food_class(piece.food);
        let area = signed_area(&piece.polygon_board_m).abs();
        let object = with_outline(&template, &piece.polygon_board_m, area);
        d.push(object).map_err(|_| {
            anyhow::anyhow!("the scene has more pieces than a detections message holds")
        })?;
    }
    Ok(d)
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

/// A random scene of `foods` and a target per food present, drawn as the
/// paper's Table IV (see the suite's notes), with targets the cut rules
/// cannot reach drawn again below what they reach (counted in `redrawn`).
fn draw_targets(
    seed: u64,
    foods: &[FoodClass],
    loop_config: &LoopConfig,
    redrawn: &mut u32,
) -> Result<(SceneSpec, Vec<Goal>, Vec<FoodTarget>)> {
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
        // A person sets targets the pieces on the board allow: one the
        // cut rules cannot reach even with perfect cuts is drawn again
        // below what they reach.
        let reachable = reachable_pieces(&ideal, food, style, loop_config, hi);
        if target > reachable {
            *redrawn += 1;
            if reachable <= initial {
                per_food.push(FoodTarget::no_goal(food, initial));
                continue;
            }
            target = rng.random_range(initial + 1..=reachable);
        }
        goals.push(Goal {
            food,
            pieces: target,
            style,
        });
        per_food.push(FoodTarget {
            food: food.name(),
            initial,
            target,
            style: Some(style_name(style)),
            final_true: 0,
        });
    }
    Ok((scene, goals, per_food))
}

fn multi_object(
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
    let bar = progress_bar(n, "multi-object");
    let mut trials = Vec::new();
    let mut rate = Rate::default();
    let mut strict = Rate::default();
    let loop_config = LoopConfig::default();
    // Targets drawn above what the cut rules reach, drawn again.
    let mut redrawn = 0u32;
    for t in 0..n {
        let seed = derive_seed(args.seed, &[Suite::MultiObject.tag(), t as u64]);
        // A scene whose pieces allow no target at all is drawn again.
        let mut draw = 0u64;
        let (scene, goals, mut per_food) = loop {
            let scene_seed = if draw == 0 {
                seed
            } else {
                derive_seed(seed, &[0x5CE7E, draw])
            };
            let drawn = draw_targets(scene_seed, &foods, &loop_config, &mut redrawn)?;
            if !drawn.1.is_empty() || draw >= 16 {
                break drawn;
            }
            draw += 1;
        };
        let prompt = goal_prompt(&goals);
        let scene_path = scenes_dir.join(format!("trial-{:02}.toml", t + 1));
        let toml = scene
            .to_toml_string()
            .map_err(|e| anyhow::anyhow!("trial {}: {e}", t + 1))?;
        std::fs::write(&scene_path, toml)
            .with_context(|| format!("writing {}", scene_path.display()))?;
        let rerun = format!(
            "robochop demo --lockstep --scene {} --seed {seed} --prompt \"{prompt}\"",
            scene_path.display()
        );
        let spec = TaskSpec {
            scene: scene.clone(),
            goals,
            seed,
            failures: Failures::All,
            vision: vision.clone(),
            loop_config,
        };
        let mut events = Vec::new();
        let (o, probe) = run_probe(&spec, &mut events)?;
        let final_truth = probe.inner.plant().truth();
        let stuck: u32 = spec
            .goals
            .iter()
            .map(|g| stuck_pieces(&final_truth, g.food))
            .sum();
        let agreed = loop_reached(&o);
        strict.add(o.success && stuck == 0 && agreed);
        for f in &mut per_food {
            if let Some(food) = FoodClass::from_name(f.food) {
                f.final_true = true_count_of(&o, food);
            }
        }
        rate.add(o.success);
        let trial = MultiTrial {
            experiment: t + 1,
            seed,
            objects: scene.objects.len(),
            foods: per_food,
            prompt,
            rerun,
            outcome: TrialOutcome::of(&o, &events, stuck, agreed),
        };
        say(
            &bar,
            format!(
                "multi-object #{}: {} [{}] ({} stuck) ({} cut, {} push, {} disturb, {} rolled away){}",
                trial.experiment,
                if o.success { "success" } else { "FAILED" },
                trial
                    .foods
                    .iter()
                    .filter(|f| f.target > 0)
                    .map(|f| format!(
                        "{} {}->{} got {}",
                        f.food, f.initial, f.target, f.final_true
                    ))
                    .collect::<Vec<_>>()
                    .join(", "),
                trial.outcome.stuck_pieces,
                o.actions.cut,
                o.actions.push,
                o.actions.disturb,
                trial.outcome.notes.rolled_away,
                trial
                    .outcome
                    .unreachable
                    .first()
                    .or(trial.outcome.error.as_ref())
                    .map(|r| format!("; {r}"))
                    .unwrap_or_default()
            ),
        );
        trials.push(trial);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let paper_rate = f64::from(PAPER_MULTI_SUCCESS.0) / f64::from(PAPER_MULTI_SUCCESS.1);
    let notes = vec![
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
             cannot reach even with perfect cuts on the scene's true outlines (pieces below the \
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
    ];
    let mut setup = setup(Suite::MultiObject, args.seed);
    setup.wall_time_s = t0.elapsed().as_secs_f64();
    let result = MultiObjectResult {
        setup,
        foods: foods.iter().map(|f| f.name()).collect(),
        ours: rate,
        ours_strict: strict,
        paper_rate,
        targets_redrawn: redrawn,
        trials,
        notes,
    };
    let mut md = format!(
        "# Multi-object scenes (paper Table IV), lockstep, failure modes on\n\n\
         `robochop experiments --suite multi-object --trials {n} --seed {}`\n\n",
        args.seed
    );
    let _ = write!(md, "| Experiment | Objects |");
    for f in &foods {
        let _ = write!(md, " Initial {} |", f.name());
    }
    for f in &foods {
        let _ = write!(md, " Target {} |", f.name());
    }
    for f in &foods {
        let _ = write!(md, " Final {} |", f.name());
    }
    md.push_str(" Stuck left | Loop agrees | Success? |\n|---|---|");
    for _ in 0..3 * foods.len() + 3 {
        md.push_str("---|");
    }
    md.push('\n');
    for t in &result.trials {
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
    let _ = writeln!(
        md,
        "\n**Fully successful (truth counts): {}; with no stuck pieces left and the loop \
         confirming every goal: {} (paper: {}/{}, {:.0} %)**\n",
        result.ours.cell(),
        result.ours_strict.cell(),
        PAPER_MULTI_SUCCESS.0,
        PAPER_MULTI_SUCCESS.1,
        100.0 * paper_rate
    );
    for note in &result.notes {
        let _ = writeln!(md, "- {note}");
    }
    print!("{md}");
    let panels = [Panel::Bars {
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
            ("paper".to_string(), vec![100.0 * paper_rate]),
        ],
    }];
    write_outputs(
        dir,
        Suite::MultiObject,
        &result,
        &md,
        "robochop experiments: multi-object scenes",
        &panels,
    )?;
    if args.json {
        print_json(&result)?;
    }
    Ok(ExitCode::SUCCESS)
}

// ----------------------------------------------------------------- components

/// Smallest visible area, pixels, for a true piece to count as visible.
const MIN_VISIBLE_PX: u32 = 100;
/// Mask IoU at which a detection matches a true piece.
const MATCH_IOU: f64 = 0.5;
/// Mask IoU at which a matched piece counts as well segmented.
const SEGMENT_IOU: f64 = 0.75;
/// How far a detection's centroid may lie outside every true piece of its
/// food and still be matched to the nearest one, m.
const MATCH_DISTANCE_M: f64 = 0.03;

/// What the truth said at one observation.
struct Snapshot {
    truth: GroundTruth,
}

/// The first observation's vision judgement.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VisionCheck {
    /// True pieces with at least [`MIN_VISIBLE_PX`] visible pixels, per food.
    pub visible: BTreeMap<&'static str, u32>,
    /// Pieces per food the loop counted.
    pub observed: BTreeMap<&'static str, u32>,
    /// Visible pieces matched by a detection of the right food (IoU >= 0.5).
    pub detected: u32,
    /// Visible pieces.
    pub visible_total: u32,
    /// Matched pieces whose mask IoU is at least 0.75.
    pub segmented: u32,
    /// Mask IoU of each matched piece.
    pub ious: Vec<f64>,
}

/// Shared between the observation hook and the probe.
#[derive(Default)]
struct FirstMasks {
    masks: Option<Vec<(Option<FoodClass>, BinaryMask)>>,
}

/// The lockstep I/O with a ground-truth snapshot after every observation,
/// kept for scoring after the run; the loop sees only what `inner` gives.
struct Probe<'a> {
    inner: LockstepIo<'a>,
    renderer: Renderer,
    first: Rc<RefCell<FirstMasks>>,
    snapshots: BTreeMap<u64, Snapshot>,
    vision: Option<VisionCheck>,
}

impl Probe<'_> {
    fn judge_first_vision(&mut self, d: &Detections) {
        let Some(masks) = self.first.borrow_mut().masks.take() else {
            return;
        };
        let plant = self.inner.plant();
        let cfg = plant.config();
        let board_t_camera = cfg
            .cell
            .camera
            .board_t_camera(&cfg.cell.board, &plant.base_t_flange());
        let scene = plant.render_scene();
        let r = self.renderer.render(
            &scene,
            &board_t_camera,
            &cfg.cell.camera.intrinsics,
            &Variation::default(),
        );
        let mut check = VisionCheck::default();
        for f in FoodClass::ALL {
            check.visible.insert(f.name(), 0);
            check.observed.insert(
                f.name(),
                d.objects()
                    .iter()
                    .filter(|o| o.food_class() == Some(f))
                    .count() as u32,
            );
        }
        for s in r.instance_stats() {
            if s.area_px < MIN_VISIBLE_PX {
                continue;
            }
            let Some(&food) = r.classes.get(s.index) else {
                continue;
            };
            let Ok(id) = u16::try_from(s.index + 1) else {
                continue;
            };
            let Some(truth) = BinaryMask::from_instance(r.width, r.height, &r.instance, id) else {
                continue;
            };
            *check.visible.entry(food.name()).or_insert(0) += 1;
            check.visible_total += 1;
            let best = masks
                .iter()
                .filter(|(f, m)| *f == Some(food) && m.width() == r.width && m.height() == r.height)
                .map(|(_, m)| m.iou(&truth))
                .fold(0.0f64, f64::max);
            if best >= MATCH_IOU {
                check.detected += 1;
                check.ious.push(best);
                if best >= SEGMENT_IOU {
                    check.segmented += 1;
                }
            }
        }
        self.vision = Some(check);
    }
}

impl LoopIo for Probe<'_> {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let d = self.inner.observe()?;
        if self.vision.is_none() {
            self.judge_first_vision(&d);
        }
        self.snapshots.insert(
            d.frame_sequence,
            Snapshot {
                truth: self.inner.plant().truth(),
            },
        );
        Ok(d)
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.inner.run_skill(request)
    }
}

/// One components trial: the task and every judgement.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentTrial {
    /// Class set: "two-food" or "three-food".
    pub set: &'static str,
    /// Trial number, from 1.
    pub trial: usize,
    /// Scene and plant seed.
    pub seed: u64,
    /// Objects on the board.
    pub objects: usize,
    /// The goal (the target food's count plus one).
    pub goal: Goal,
    /// The task reached its goal (ground truth).
    pub task_success: bool,
    /// The first observation's vision check.
    pub vision: Option<VisionCheck>,
    /// Run level: per-food observed count equals the visible count.
    pub detection_ok: Option<bool>,
    /// Run level: every visible piece segmented at IoU >= 0.75.
    pub segmentation_ok: Option<bool>,
    /// Cut plans whose cut point lies inside a true piece of the food.
    pub cut_plans: Rate,
    /// Refusals the truth backs (no piece of the food, or the largest true
    /// piece's half below the minimum area); refusals on thickness are not
    /// judged.
    pub refusals: Rate,
    /// Decisions whose colliding set matches the true overlaps.
    pub collision_checks: Rate,
    /// Cuts that reached the board and raised the true count.
    pub cuts: Rate,
    /// Pushes that cleared the footprint (neighbour) or moved the target at
    /// least half the planned shift (wall).
    pub pushes: Rate,
    /// Disturbs after which more pieces of the food were seen.
    pub disturbs: Rate,
    /// Actions run.
    pub actions: Actions,
    /// Why the loop stopped early.
    pub error: Option<String>,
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
    let dist = |p: &TruthPiece| (p.centroid_board_m[0] - c[0]).hypot(p.centroid_board_m[1] - c[1]);
    let same: Vec<&TruthPiece> = truth.pieces.iter().filter(|p| p.food == food).collect();
    let inside = same
        .iter()
        .copied()
        .filter(|p| point_in_polygon(c, &p.polygon_board_m))
        .min_by(|a, b| dist(a).total_cmp(&dist(b)));
    inside.or_else(|| {
        same.into_iter()
            .filter(|p| dist(p) <= MATCH_DISTANCE_M)
            .min_by(|a, b| dist(a).total_cmp(&dist(b)))
    })
}

fn overlaps(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    !convex_polygons_separated(a, b, 0.0)
}

/// Judges a trial's record against the snapshots.
fn judge_components(
    events: &[RunEvent],
    snapshots: &BTreeMap<u64, Snapshot>,
    final_truth: &GroundTruth,
    config: &LoopConfig,
    t: &mut ComponentTrial,
) {
    // The observation each event follows, its detections and snapshot.
    let mut latest: Option<(&Detections, &GroundTruth, BTreeMap<FoodClass, u32>)> = None;
    let mut decision: Option<(&DecisionRecord, &Detections, &GroundTruth)> = None;
    let mut push_k = 0usize;
    /// Actions waiting for the next observation to be judged.
    enum Pending {
        Cut {
            food: FoodClass,
            before: usize,
            board_reached: bool,
        },
        Push {
            piece: Option<PieceId>,
            footprint: [[f64; 2]; 4],
            wall: Option<(f64, [f64; 2])>,
        },
        Disturb {
            food: FoodClass,
            seen_before: u32,
        },
    }
    let mut pending: Vec<Pending> = Vec::new();
    let settle = |pending: &mut Vec<Pending>,
                  truth: &GroundTruth,
                  seen: Option<&BTreeMap<FoodClass, u32>>,
                  t: &mut ComponentTrial| {
        for p in pending.drain(..) {
            match p {
                Pending::Cut {
                    food,
                    before,
                    board_reached,
                } => t.cuts.add(board_reached && truth.count(food) > before),
                Pending::Push {
                    piece,
                    footprint,
                    wall,
                } => {
                    let Some(id) = piece else { continue };
                    let Some(now) = truth.pieces.iter().find(|q| q.id == id) else {
                        continue;
                    };
                    match wall {
                        Some((shift, from)) => {
                            let moved = (now.centroid_board_m[0] - from[0])
                                .hypot(now.centroid_board_m[1] - from[1]);
                            t.pushes.add(moved >= 0.5 * shift);
                        }
                        None => t.pushes.add(!overlaps(&footprint, &now.polygon_board_m)),
                    }
                }
                Pending::Disturb { food, seen_before } => {
                    // Without a later observation the result was not seen.
                    if let Some(seen) = seen {
                        t.disturbs
                            .add(seen.get(&food).copied().unwrap_or(0) > seen_before);
                    }
                }
            }
        }
    };
    for e in events {
        match e {
            RunEvent::Observation(o) => {
                let Some(s) = snapshots.get(&o.detections.frame_sequence) else {
                    latest = None;
                    continue;
                };
                let seen: BTreeMap<FoodClass, u32> =
                    o.counts.iter().map(|c| (c.food, c.count)).collect();
                settle(&mut pending, &s.truth, Some(&seen), t);
                latest = Some((&o.detections, &s.truth, seen));
            }
            RunEvent::Decision(rec) => {
                let Some((d, truth, _)) = &latest else {
                    continue;
                };
                decision = Some((rec, d, truth));
                push_k = 0;
                // Cut planning: the blade goes down on a true piece of the food.
                t.cut_plans.add(truth.pieces.iter().any(|p| {
                    p.food == rec.cut.food
                        && point_in_polygon(rec.cut.cut_board_xy_m, &p.polygon_board_m)
                }));
                // Collision detection against the true outlines at this instant.
                let target = truth_of(d, rec.cut.target_index, truth);
                let fp = rec.footprint.corners_board_m;
                let truly: BTreeSet<u32> = truth
                    .pieces
                    .iter()
                    .filter(|p| {
                        target.is_none_or(|tp| {
                            p.id != tp.id
                                && (tp.stuck_group.is_none() || p.stuck_group != tp.stuck_group)
                        })
                    })
                    .filter(|p| overlaps(&fp, &p.polygon_board_m))
                    .map(|p| p.id.0)
                    .collect();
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
                    t.collision_checks.add(!phantom && predicted == truly);
                }
            }
            RunEvent::Note(n) => {
                if let Note::CutRefused { refusal } = &n.note {
                    let Some((_, truth, _)) = &latest else {
                        continue;
                    };
                    let largest = truth
                        .pieces
                        .iter()
                        .filter(|p| p.food == n.food)
                        .map(|p| p.area_m2)
                        .fold(0.0f64, f64::max);
                    match refusal {
                        CutRefusal::NoObject { .. } => t.refusals.add(truth.count(n.food) == 0),
                        CutRefusal::PieceTooSmall {
                            area_m2,
                            min_area_m2,
                            ..
                        } if area_m2 < min_area_m2 => {
                            t.refusals.add(0.5 * largest < config.min_piece_area_m2);
                        }
                        // Thickness-bound refusals and outline misses: not judged.
                        _ => {}
                    }
                }
            }
            RunEvent::Action(a) => {
                let Some(result) = &a.result else { continue };
                match a.kind.as_str() {
                    "cut" => {
                        if let (Some((rec, _, _)), Some((_, truth, _))) = (&decision, &latest) {
                            pending.push(Pending::Cut {
                                food: rec.cut.food,
                                before: truth.count(rec.cut.food),
                                board_reached: result.board_reached,
                            });
                        }
                    }
                    "push" => {
                        if let Some((rec, d, truth)) = &decision
                            && rec.decision == Decision::Push
                            && let Some(plan) = rec.pushes.get(push_k)
                        {
                            push_k += 1;
                            let piece = truth_of(d, plan.pushed_index, truth);
                            pending.push(Pending::Push {
                                piece: piece.map(|p| p.id),
                                footprint: rec.footprint.corners_board_m,
                                wall: (plan.reason == PushReason::Wall).then(|| {
                                    (
                                        plan.object_shift_m,
                                        piece.map_or(plan.object_centroid_board_m, |p| {
                                            p.centroid_board_m
                                        }),
                                    )
                                }),
                            });
                        }
                    }
                    "disturb" => {
                        if let (Some((rec, _, _)), Some((_, _, seen))) = (&decision, &latest) {
                            pending.push(Pending::Disturb {
                                food: rec.cut.food,
                                seen_before: seen.get(&rec.cut.food).copied().unwrap_or(0),
                            });
                        }
                    }
                    _ => {}
                }
            }
            _ => {}
        }
    }
    settle(&mut pending, final_truth, None, t);
}

/// Runs one task with the probe.
fn run_probe(spec: &TaskSpec, events: &mut Vec<RunEvent>) -> Result<(TaskOutcome, Probe<'static>)> {
    let (mut inner, board) = super::run_task::lockstep_io_for(spec)?;
    let first = Rc::new(RefCell::new(FirstMasks::default()));
    let hook_first = Rc::clone(&first);
    let mut taken = false;
    inner.on_observation(Box::new(move |obs| {
        if !taken {
            taken = true;
            hook_first.borrow_mut().masks = Some(
                obs.result
                    .objects
                    .iter()
                    .map(|o| (o.food, o.mask.clone()))
                    .collect(),
            );
        }
    }));
    let mut probe = Probe {
        inner,
        renderer: Renderer::new(),
        first,
        snapshots: BTreeMap::new(),
        vision: None,
    };
    let chop = ChopLoop::new(spec.loop_config, board).map_err(|e| BadInput(e.to_string()))?;
    let result = chop.run(&spec.goals, &mut probe, events);
    let truth = probe.inner.plant().truth();
    let (report, error) = match result {
        Ok(r) => (Some(r), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let mut outcome = judge(
        &spec.goals,
        Some(counts(|f| truth.count(f) as u32)),
        report,
        error,
    );
    outcome.sim_time_s = probe.inner.time_s();
    Ok((outcome, probe))
}

/// The paper's Table I for one class set.
struct PaperComponents {
    yolo: (f64, f64),
    sam: (f64, f64),
    cut_plan: f64,
    collision: f64,
    cut: f64,
    push: f64,
    disturb: Option<f64>,
}

const PAPER_TWO: PaperComponents = PaperComponents {
    yolo: (0.76, 0.934),
    sam: (0.92, 0.975),
    cut_plan: 1.0,
    collision: 1.0,
    cut: 0.765,
    push: 0.692,
    disturb: Some(0.667),
};

const PAPER_THREE: PaperComponents = PaperComponents {
    yolo: (0.80, 0.929),
    sam: (0.90, 0.90),
    cut_plan: 0.90,
    collision: 0.80,
    cut: 0.667,
    push: 0.50,
    disturb: None,
};

/// Aggregates of one class set.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ComponentSummary {
    /// "two-food" or "three-food".
    pub set: &'static str,
    /// Foods drawn from.
    pub foods: Vec<&'static str>,
    /// Trials.
    pub trials: usize,
    /// Run level: observed count per food == visible count (first observation).
    pub detection_run: Rate,
    /// Object level: visible pieces matched by a same-food mask at IoU >= 0.5.
    pub detection_object: Rate,
    /// Run level: every visible piece segmented at IoU >= 0.75.
    pub segmentation_run: Rate,
    /// Object level: matched pieces at IoU >= 0.75.
    pub segmentation_object: Rate,
    /// Mean IoU of matched pieces.
    pub mean_iou: Option<f64>,
    /// Run level: every cut plan on a true piece of the food and every
    /// judged refusal backed by the truth (runs with a plan or refusal).
    pub cut_planning_run: Rate,
    /// Run level: every collision check right (runs with a decision).
    pub collision_run: Rate,
    /// Per decision.
    pub collision_decisions: Rate,
    /// Per cut action.
    pub cut_actions: Rate,
    /// Per push action.
    pub push_actions: Rate,
    /// Per disturb action.
    pub disturb_actions: Rate,
    /// Tasks that reached their goal.
    pub task_success: Rate,
}

/// `components` results.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentsResult {
    /// How it ran.
    #[serde(flatten)]
    pub setup: Setup,
    /// Two-food and three-food summaries.
    pub sets: Vec<ComponentSummary>,
    /// Every trial.
    pub trials: Vec<ComponentTrial>,
    /// How each component is judged.
    pub method: Vec<String>,
    /// What is not judged, and why.
    pub left_out: Vec<String>,
}

fn summarise(
    set: &'static str,
    foods: &[FoodClass],
    trials: &[ComponentTrial],
) -> ComponentSummary {
    let mut s = ComponentSummary {
        set,
        foods: foods.iter().map(|f| f.name()).collect(),
        trials: trials.len(),
        ..ComponentSummary::default()
    };
    let mut ious = Vec::new();
    let sum = |a: Rate, b: Rate| Rate::of(a.succeeded + b.succeeded, a.judged + b.judged);
    for t in trials {
        if let Some(ok) = t.detection_ok {
            s.detection_run.add(ok);
        }
        if let Some(ok) = t.segmentation_ok {
            s.segmentation_run.add(ok);
        }
        if let Some(v) = &t.vision {
            s.detection_object = sum(s.detection_object, Rate::of(v.detected, v.visible_total));
            s.segmentation_object = sum(s.segmentation_object, Rate::of(v.segmented, v.detected));
            ious.extend(v.ious.iter().copied());
        }
        let planning = sum(t.cut_plans, t.refusals);
        if planning.judged > 0 {
            s.cut_planning_run
                .add(planning.succeeded == planning.judged);
        }
        if t.collision_checks.judged > 0 {
            s.collision_run
                .add(t.collision_checks.succeeded == t.collision_checks.judged);
        }
        s.collision_decisions = sum(s.collision_decisions, t.collision_checks);
        s.cut_actions = sum(s.cut_actions, t.cuts);
        s.push_actions = sum(s.push_actions, t.pushes);
        s.disturb_actions = sum(s.disturb_actions, t.disturbs);
        s.task_success.add(t.task_success);
    }
    s.mean_iou = (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64);
    s
}

fn components(args: &ExperimentsArgs, vision: &VisionHostConfig, dir: &Path) -> Result<ExitCode> {
    let t0 = Instant::now();
    let sets: [(&'static str, Vec<FoodClass>, usize); 2] = [
        (
            "two-food",
            vec![FoodClass::Apple, FoodClass::Cucumber],
            args.trials.unwrap_or(25),
        ),
        (
            "three-food",
            FoodClass::ALL.to_vec(),
            args.trials.unwrap_or(10),
        ),
    ];
    let bar = progress_bar(sets.iter().map(|s| s.2).sum(), "components");
    let loop_config = LoopConfig::default();
    let mut all = Vec::new();
    let mut summaries = Vec::new();
    for (si, (set, foods, n)) in sets.iter().enumerate() {
        let mut trials = Vec::new();
        for t in 0..*n {
            let seed = derive_seed(args.seed, &[Suite::Components.tag(), si as u64, t as u64]);
            let scene = random_scene_with_food(seed, foods);
            let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, &[0x7A59]));
            let present: Vec<FoodClass> = foods
                .iter()
                .copied()
                .filter(|f| scene.objects.iter().any(|o| o.food == *f))
                .collect();
            let Some(&food) = present.get(rng.random_range(0..present.len().max(1))) else {
                continue;
            };
            let count = scene.objects.iter().filter(|o| o.food == food).count() as u32;
            let style = if rng.random_bool(0.5) {
                CutStyle::Even
            } else {
                CutStyle::Long
            };
            let goal = Goal {
                food,
                pieces: (count + 1).min(MAX_PIECES),
                style,
            };
            let spec = TaskSpec {
                scene: scene.clone(),
                goals: vec![goal],
                seed,
                failures: Failures::All,
                vision: vision.clone(),
                loop_config,
            };
            let mut events = Vec::new();
            let (o, probe) = run_probe(&spec, &mut events)?;
            let final_truth = probe.inner.plant().truth();
            let vision_check = probe.vision.clone();
            let mut trial = ComponentTrial {
                set,
                trial: t + 1,
                seed,
                objects: scene.objects.len(),
                goal,
                task_success: o.success,
                detection_ok: vision_check.as_ref().map(|v| v.visible == v.observed),
                segmentation_ok: vision_check
                    .as_ref()
                    .map(|v| v.segmented == v.visible_total),
                vision: vision_check,
                cut_plans: Rate::default(),
                refusals: Rate::default(),
                collision_checks: Rate::default(),
                cuts: Rate::default(),
                pushes: Rate::default(),
                disturbs: Rate::default(),
                actions: o.actions,
                error: o.error.clone(),
            };
            judge_components(
                &events,
                &probe.snapshots,
                &final_truth,
                &loop_config,
                &mut trial,
            );
            say(
                &bar,
                format!(
                    "components {set} #{}: {} objects, {} -> {} {}: task {}; detection {}, segmentation {}, \
                 plans {}, collisions {}, cuts {}, pushes {}, disturbs {}",
                    trial.trial,
                    trial.objects,
                    food.name(),
                    goal.pieces,
                    style_name(style),
                    if o.success { "success" } else { "FAILED" },
                    ok_word(trial.detection_ok),
                    ok_word(trial.segmentation_ok),
                    short(&sum_rates(trial.cut_plans, trial.refusals)),
                    short(&trial.collision_checks),
                    short(&trial.cuts),
                    short(&trial.pushes),
                    short(&trial.disturbs),
                ),
            );
            trials.push(trial);
            bar.inc(1);
        }
        summaries.push(summarise(set, foods, &trials));
        all.extend(trials);
    }
    bar.finish_and_clear();
    let method = vec![
        format!(
            "Vision detection (paper: YOLO): run level, the loop's per-food count at the first \
             observation equals the number of true pieces with at least {MIN_VISIBLE_PX} visible \
             pixels; object level, visible pieces matched by a detection of the right food whose \
             mask has IoU >= {MATCH_IOU} with the rendered instance mask. Our row judges the whole \
             pipeline (detector, segmenter, label-and-merge), not the detector alone."
        ),
        format!(
            "Segmentation (paper: SAM): mask IoU against the plant's rendered instance mask of the \
             same frame pose; object level, matched pieces with IoU >= {SEGMENT_IOU}; run level, \
             every visible piece so segmented (a missed piece fails the run)."
        ),
        "Cut planning: every planned cut point lies inside a true piece of the goal's food at \
         that instant, and every refusal the truth can judge is backed by it (no piece of the \
         food, or half the largest true piece below the minimum area)."
            .to_string(),
        "Collision detection: per decision, the true pieces the colliding detections map to equal \
         the true pieces (other than the target and pieces stuck to it) whose outline overlaps \
         the decision's blade footprint (margin included), from the truth snapshot at the \
         observation the decision was planned on; a colliding detection that maps to no true \
         piece is a failure."
            .to_string(),
        "Cut action: per cut, the blade reached the board and the food's true count rose by the \
         next observation. Push: per push, the pushed piece (by identity) no longer overlaps the \
         footprint at the next observation (wall pushes: the target moved at least half the \
         planned shift). Disturb: per disturb, more pieces of the food seen at the next \
         observation than before it."
            .to_string(),
        "Truth snapshots come from a LoopIo wrapper that reads the plant after each observation \
         has been handed to the loop; the loop never sees them."
            .to_string(),
    ];
    let left_out = vec![
        "The paper's split of vision into YOLO and SAM rows: here detection and segmentation are \
         judged on the whole pipeline's output (a mask the detector never boxed counts against \
         detection)."
            .to_string(),
        "Cut angle correctness (even/long against the true principal axis): not judged."
            .to_string(),
        "Refusals bound by the minimum thickness, and 'the cut line misses the outline' \
         refusals: the truth has no thickness-across-the-cut to compare with."
            .to_string(),
        "The wall check of the footprint: not judged against truth.".to_string(),
        "Vision at later observations: only the first observation is scored.".to_string(),
        "Collision checks where the cut's target maps to no true piece: not judged.".to_string(),
        "Polygon overlap uses a separating-axis test, exact for convex outlines; concave true \
         outlines are treated as their convex hull."
            .to_string(),
    ];
    let mut setup = setup(Suite::Components, args.seed);
    setup.wall_time_s = t0.elapsed().as_secs_f64();
    let result = ComponentsResult {
        setup,
        sets: summaries,
        trials: all,
        method,
        left_out,
    };
    let md = components_markdown(args, &result);
    print!("{md}");
    let labels = [
        "detect",
        "segment",
        "cut plan",
        "collision",
        "cut",
        "push",
        "disturb",
    ];
    let panels: Vec<Panel> = result
        .sets
        .iter()
        .zip([&PAPER_TWO, &PAPER_THREE])
        .map(|(s, p)| Panel::Bars {
            title: format!(
                "{}: run-level / per-action success (log axis; 0 % and '-' not drawn)",
                s.set
            ),
            y_label: "success, %".to_string(),
            categories: labels.iter().map(|l| (*l).to_string()).collect(),
            series: vec![
                (
                    "ours".to_string(),
                    vec![
                        s.detection_run.percent(),
                        s.segmentation_run.percent(),
                        s.cut_planning_run.percent(),
                        s.collision_run.percent(),
                        s.cut_actions.percent(),
                        s.push_actions.percent(),
                        s.disturb_actions.percent(),
                    ],
                ),
                (
                    "paper".to_string(),
                    vec![
                        100.0 * p.yolo.0,
                        100.0 * p.sam.0,
                        100.0 * p.cut_plan,
                        100.0 * p.collision,
                        100.0 * p.cut,
                        100.0 * p.push,
                        p.disturb.map_or(0.0, |d| 100.0 * d),
                    ],
                ),
            ],
        })
        .collect();
    write_outputs(
        dir,
        Suite::Components,
        &result,
        &md,
        "robochop experiments: components",
        &panels,
    )?;
    if args.json {
        print_json(&result)?;
    }
    Ok(ExitCode::SUCCESS)
}

fn sum_rates(a: Rate, b: Rate) -> Rate {
    Rate::of(a.succeeded + b.succeeded, a.judged + b.judged)
}

fn short(r: &Rate) -> String {
    if r.judged == 0 {
        "-".to_string()
    } else {
        format!("{}/{}", r.succeeded, r.judged)
    }
}

fn ok_word(v: Option<bool>) -> &'static str {
    match v {
        Some(true) => "ok",
        Some(false) => "MISSED",
        None => "-",
    }
}

fn pct(v: f64) -> String {
    format!("{:.1} %", 100.0 * v)
}

fn components_markdown(args: &ExperimentsArgs, r: &ComponentsResult) -> String {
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
    type Row = (
        &'static str,
        &'static str,
        fn(&ComponentSummary) -> String,
        fn(&PaperComponents) -> String,
    );
    let rows: [Row; 8] = [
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
    ];
    for (group, name, ours, paper) in rows {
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

    #[test]
    fn seeds_differ_per_part_and_repeat() {
        let a = derive_seed(1, &[2, 0, 0, 0]);
        assert_eq!(a, derive_seed(1, &[2, 0, 0, 0]));
        assert_ne!(a, derive_seed(1, &[2, 0, 0, 1]));
        assert_ne!(a, derive_seed(2, &[2, 0, 0, 0]));
    }

    #[test]
    fn rates() {
        let mut r = Rate::default();
        assert_eq!(r.rate, None);
        r.add(true);
        r.add(false);
        assert_eq!(r, Rate::of(1, 2));
        assert_eq!(r.cell(), "1/2 (50.0 %)");
    }
}
