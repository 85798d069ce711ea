//! `robochop experiments`: the paper's three experiments (section
//! "Results") rerun in lockstep on seeded scenes, with the plant's failure
//! modes on, judged from the plant's ground truth.
//!
//! - `single-chop` (the paper's Table III, [`single_chop`]): one whole
//!   piece of each food on an otherwise empty board, halved even or long.
//! - `multi-object` (Table IV, [`multi_object`]): random cluttered scenes
//!   with a target count per food above the current one; fully successful
//!   or not.
//! - `components` (Table I, [`components`]): per-component success of one
//!   "chop the target in half" task on a random cluttered scene, from the
//!   run record and ground-truth snapshots taken at every observation.
//! - `single-piece` ([`single_piece`], not a table of the paper): one piece
//!   of any food anywhere inside the walls, into 2, 3 or 4 pieces of either
//!   style.
//!
//! Every failed trial of single-chop, multi-object and single-piece gets
//! one class ([`failure_class`]) in the JSON and a table in the markdown;
//! multi-object and single-piece also read each cut against the plant
//! ([`cut_audit`]). With `--records`, every trial's record and truth are
//! kept ([`records`]).
//!
//! The loop never sees the truth: the snapshots are taken by a [`LoopIo`]
//! wrapper ([`probe`]) after each observation has been handed over, and are
//! read only after the run. Every trial's seed is derived from `--seed`, the
//! suite, the cell and the trial number, so trials are independent and the
//! same seed gives the same table.
//!
//! [`LoopIo`]: robochop_rt::planner::chop_loop::LoopIo

mod components;
mod cut_audit;
mod failure_class;
mod multi_object;
mod outcome;
mod probe;
mod records;
mod scenes;
mod single_chop;
mod single_piece;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use indicatif::ProgressBar;
use robochop_hil::board_world::FailureModes;
use robochop_rt::planner::goals::CutStyle;
use robochop_rt::planner::run_record::{Note, RunEvent};
use robochop_shared::food::FoodClass;
use serde::Serialize;

use super::run_task::Failures;
use crate::output::{BadInput, bench_dir, write_json};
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
    /// One piece anywhere on the board into 2, 3 or 4 pieces of either
    /// style (not a table of the paper).
    SinglePiece,
}

impl Suite {
    fn name(self) -> &'static str {
        match self {
            Suite::Components => "components",
            Suite::SingleChop => "single-chop",
            Suite::MultiObject => "multi-object",
            Suite::SinglePiece => "single-piece",
        }
    }

    fn tag(self) -> u64 {
        match self {
            Suite::Components => 1,
            Suite::SingleChop => 2,
            Suite::MultiObject => 3,
            Suite::SinglePiece => 4,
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
    /// default 10), placements (single-piece, default 100), or trials of each class set (components: default 25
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
    /// multi-object: apple,cucumber as the paper; single-piece: all three;
    /// components: ignored, it
    /// uses the paper's two- and three-food sets).
    #[arg(long, value_delimiter = ',')]
    foods: Vec<String>,
    /// vision-host TOML configuration (models, mode, threads).
    #[arg(long)]
    vision_config: Option<PathBuf>,
    /// Print the result as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
    /// Also write each trial's run record and the plant's truth at every
    /// look (`run_record.jsonl`, `truth.jsonl`, as in a demo's run folder)
    /// to `<suite>-records/<trial>/` in the output folder (single-chop,
    /// multi-object, single-piece), to read a failure without a replay.
    #[arg(long)]
    records: bool,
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

    /// Both counts added up.
    fn sum(a: Rate, b: Rate) -> Rate {
        Rate::of(a.succeeded + b.succeeded, a.judged + b.judged)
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

impl NoteCounts {
    /// The notes of a run record, counted.
    fn of(events: &[RunEvent]) -> NoteCounts {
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
}

/// Writes trial `t`'s scene (from 0) into `dir`, so a failure can be
/// replayed with pictures; returns the command that does (`robochop demo
/// --lockstep`).
fn write_trial_scene(
    dir: &Path,
    t: usize,
    scene: &robochop_hil::scene::SceneSpec,
    seed: u64,
    prompt: &str,
) -> Result<String> {
    let scene_path = dir.join(format!("trial-{:02}.toml", t + 1));
    let toml = scene
        .to_toml_string()
        .map_err(|e| anyhow::anyhow!("trial {}: {e}", t + 1))?;
    std::fs::write(&scene_path, toml)
        .with_context(|| format!("writing {}", scene_path.display()))?;
    Ok(format!(
        "robochop demo --lockstep --scene {} --seed {seed} --prompt \"{prompt}\"",
        scene_path.display()
    ))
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

impl Setup {
    /// The setup of `suite` run from `seed`, with its wall-clock time.
    fn new(suite: Suite, seed: u64, wall_time_s: f64) -> Setup {
        Setup {
            suite: suite.name(),
            seed,
            failures: Failures::All,
            failure_modes: Failures::All.modes(),
            lockstep: true,
            wall_time_s,
        }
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

/// What a suite writes: `<suite>.json`, `<suite>.md` and `<suite>.png`.
struct SuiteOutputs<'a> {
    /// The markdown table (also printed).
    markdown: &'a str,
    /// Title of the chart.
    chart_title: &'a str,
    /// Its panels.
    panels: &'a [Panel],
}

/// Prints the markdown, writes the suite's three files and, with `--json`,
/// prints the result as JSON.
fn write_outputs<T: Serialize>(
    args: &ExperimentsArgs,
    dir: &Path,
    suite: Suite,
    value: &T,
    out: &SuiteOutputs<'_>,
) -> Result<ExitCode> {
    print!("{}", out.markdown);
    write_json(&dir.join(format!("{}.json", suite.name())), value)?;
    let md = dir.join(format!("{}.md", suite.name()));
    std::fs::write(&md, out.markdown).with_context(|| format!("writing {}", md.display()))?;
    write_png(
        &dir.join(format!("{}.png", suite.name())),
        out.chart_title,
        out.panels,
        1000,
    )?;
    eprintln!("wrote {}/{}.{{json,md,png}}", dir.display(), suite.name());
    if args.json {
        crate::output::print_json(value)?;
    }
    Ok(ExitCode::SUCCESS)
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
        Suite::SingleChop => single_chop::run(args, &foods, &vision, &dir),
        Suite::MultiObject => multi_object::run(args, &foods, &vision, &dir),
        Suite::Components => components::run(args, &vision, &dir),
        Suite::SinglePiece => single_piece::run(args, &foods, &vision, &dir),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(Rate::sum(r, Rate::of(1, 1)), Rate::of(2, 3));
    }
}
