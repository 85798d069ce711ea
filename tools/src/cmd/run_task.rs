//! `robochop run`: one chopping task for scripts, and the task runner the
//! demo and the experiments share.
//!
//! The loop (rt-controller's planner) drives the controller against the
//! plant and reads vision's detections; it never sees ground truth. After
//! the run the plant's ground truth judges it: `success` means every goal's
//! food has exactly its target number of pieces on the board.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use robochop_hil::board_world::{FailureModes, WorldConfig};
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::SceneSpec;
use robochop_rt::config::ControllerConfig;
use robochop_rt::planner::chop_loop::{ChopLoop, LoopError, LoopReport};
use robochop_rt::planner::goals::{Goal, parse_goals};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::run_record::{JsonLinesSink, RecordSink};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::WorkCell;
use robochop_shared::food::FoodClass;
use robochop_vision::config::VisionHostConfig;
use serde::Serialize;

use crate::lockstep_io::{LockstepIo, ObservationHook, TraceSample};
use crate::output::{BadInput, print_json};

/// Arguments of `robochop run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scene file (TOML).
    #[arg(long)]
    scene: PathBuf,
    /// The goal, e.g. "cut the apple into 4 even slices".
    #[arg(long)]
    prompt: String,
    /// Run in one process in simulated time (the only mode `run` has; the
    /// three-process run is `robochop demo`).
    #[arg(long)]
    lockstep: bool,
    /// Seed of the plant's random effects (failure modes, lighting, noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The plant's failure modes: `all` (the realistic defaults: stuck
    /// pieces, rolls on long cuts, wall slips), `none`, or one mode always
    /// happening: `stuck`, `roll`.
    #[arg(long, default_value = "all")]
    failures: Failures,
    /// vision-host TOML configuration (models, mode, threads).
    #[arg(long)]
    vision_config: Option<PathBuf>,
    /// The work cell (TOML: board, walls, camera, observe pose, blade) for
    /// the plant, the controller and the vision alike (default: the
    /// built-in cell).
    #[arg(long, value_name = "FILE")]
    cell: Option<PathBuf>,
    /// The chop loop's settings: a TOML file with the fields of
    /// rt-controller's `[chop_loop]` section at its top level (unset fields
    /// keep their defaults).
    #[arg(long)]
    loop_config: Option<PathBuf>,
    /// Write the run record (JSON lines) here.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the result as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// Which failure modes the plant plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Failures {
    /// The realistic defaults.
    #[default]
    All,
    /// None.
    None,
    /// The two children of every cut stay stuck together.
    Stuck,
    /// Every long cut rolls the piece.
    Roll,
}

impl Failures {
    /// The plant's settings.
    pub fn modes(self) -> FailureModes {
        match self {
            Failures::All => WorldConfig::default().failure_modes,
            Failures::None => FailureModes::none(),
            Failures::Stuck => FailureModes::stuck_only(1.0),
            Failures::Roll => FailureModes::roll_only(1.0),
        }
    }
}

/// A task to run.
#[derive(Debug, Clone)]
pub struct TaskSpec {
    /// The scene.
    pub scene: SceneSpec,
    /// The goals.
    pub goals: Vec<Goal>,
    /// Plant seed.
    pub seed: u64,
    /// Failure modes.
    pub failures: Failures,
    /// Vision configuration.
    pub vision: VisionHostConfig,
    /// Loop settings.
    pub loop_config: LoopConfig,
}

/// Pieces of one food.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
pub struct Count {
    /// Food name.
    pub food: &'static str,
    /// Pieces.
    pub count: u32,
}

/// Actions by kind (the JSON's `actions`).
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Actions {
    /// Observations.
    pub observe: u32,
    /// Cuts.
    pub cut: u32,
    /// Pushes.
    pub push: u32,
    /// Disturbs.
    pub disturb: u32,
}

/// What a task ended with.
#[derive(Debug, Clone, Serialize)]
pub struct TaskOutcome {
    /// Every goal's food has exactly its target on the board (ground truth).
    pub success: bool,
    /// The goals.
    pub goals: Vec<Goal>,
    /// Pieces per food on the board at the end (ground truth), every food.
    pub true_counts: Vec<Count>,
    /// Pieces per food in the loop's last observation.
    pub observed_counts: Vec<Count>,
    /// Actions run.
    pub actions: Actions,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// Wall-clock time spent in vision, s.
    pub vision_wall_s: f64,
    /// The loop's own report (per goal outcome, reasons), when it finished.
    pub report: Option<LoopReport>,
    /// Why the loop stopped early, if it did.
    pub error: Option<String>,
    /// The loop refused the goal as impossible from the start (a target
    /// below the board's count): bad input, exit code 2.
    #[serde(skip)]
    pub refused: bool,
}

impl TaskOutcome {
    /// The command's exit code: 2 for a goal refused as bad input, 0 for
    /// success, 1 otherwise.
    pub fn exit_code(&self) -> ExitCode {
        if self.refused {
            ExitCode::from(2)
        } else if self.success {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }
    }
}

/// Everything the run leaves behind for the demo's pictures.
pub struct TaskTrace {
    /// TCP height and force every 10 ms.
    pub samples: Vec<TraceSample>,
}

/// Pieces of every food, from `f`.
pub fn counts(f: impl Fn(FoodClass) -> u32) -> Vec<Count> {
    FoodClass::ALL
        .iter()
        .map(|&food| Count {
            food: food.name(),
            count: f(food),
        })
        .collect()
}

/// Judges a run from the plant's ground truth `true_counts` (every food;
/// `None` when the truth could not be had, which is never a success): a
/// success when the loop ended without `error` and every goal's food has
/// exactly its target on the board. Observed counts and actions come from
/// the loop's `report`; times are zero and `refused` false for the caller
/// to fill in.
pub fn judge(
    goals: &[Goal],
    true_counts: Option<Vec<Count>>,
    report: Option<LoopReport>,
    error: Option<String>,
) -> TaskOutcome {
    let success = error.is_none()
        && true_counts.as_ref().is_some_and(|truth| {
            goals.iter().all(|g| {
                truth
                    .iter()
                    .any(|c| c.food == g.food.name() && c.count == g.pieces)
            })
        });
    let observed_counts = match &report {
        Some(r) => counts(|f| {
            r.observed_counts
                .iter()
                .find(|c| c.food == f)
                .map_or(0, |c| c.count)
        }),
        None => Vec::new(),
    };
    let actions = report.as_ref().map_or_else(Actions::default, |r| Actions {
        observe: r.actions.observe,
        cut: r.actions.cut,
        push: r.actions.push,
        disturb: r.actions.disturb,
    });
    TaskOutcome {
        success,
        goals: goals.to_vec(),
        true_counts: true_counts.unwrap_or_default(),
        observed_counts,
        actions,
        sim_time_s: 0.0,
        wall_time_s: 0.0,
        vision_wall_s: 0.0,
        report,
        error,
        refused: false,
    }
}

/// Reads a scene file as bad input when it is wrong.
pub fn load_scene(path: &Path) -> Result<SceneSpec> {
    Ok(SceneSpec::from_file(path)?)
}

/// Parses a prompt as bad input when it is not understood.
pub fn goals_of(prompt: &str) -> Result<Vec<Goal>> {
    parse_goals(prompt)
        .map_err(|e| BadInput(format!("cannot understand the goal {prompt:?}: {e}")).into())
}

/// The plant (scene, seed, failure modes), the controller and the vision
/// models of a task in lockstep, and the board the loop plans on. All three
/// share the vision configuration's work cell.
pub fn lockstep_io_for<'a>(spec: &TaskSpec) -> Result<(LockstepIo<'a>, BoardGeometry)> {
    let cell = spec.vision.cell;
    let plant_config = PlantConfig {
        seed: spec.seed,
        cell,
        world: WorldConfig {
            failure_modes: spec.failures.modes(),
            ..WorldConfig::default()
        },
        ..PlantConfig::default()
    };
    let plant = Plant::new(plant_config, &spec.scene)?;
    let board = plant.config().cell.board;
    let pipeline = spec
        .vision
        .load_pipeline()
        .context("loading the vision models")?;
    let controller = ControllerConfig {
        cell,
        ..ControllerConfig::default()
    };
    let io = LockstepIo::new(plant, &controller, pipeline, spec.vision.projector());
    Ok((io, board))
}

/// Runs a task in lockstep. `hook` sees every observation; `sink` gets the
/// run record as the run goes; once `stop` is set (a stop signal) the loop
/// ends at the next action, and the record says so.
pub fn run_lockstep<'a>(
    spec: &TaskSpec,
    hook: Option<ObservationHook<'a>>,
    sink: &mut dyn RecordSink,
    stop: Option<&'a AtomicBool>,
) -> Result<(TaskOutcome, TaskTrace)> {
    let t0 = Instant::now();
    let (mut io, board) = lockstep_io_for(spec)?;
    if let Some(h) = hook {
        io.on_observation(h);
    }
    if let Some(s) = stop {
        io.stop_on(s);
    }
    let chop = ChopLoop::new(spec.loop_config, board).map_err(|e| BadInput(e.to_string()))?;
    let result = chop.run(&spec.goals, &mut io, sink);
    let truth = io.plant().truth();
    let (report, error, refused) = match result {
        Ok(r) => (Some(r), None, false),
        Err(e) => {
            let refused = matches!(
                e,
                LoopError::TargetBelowBoard { .. } | LoopError::DuplicateGoal { .. }
            );
            (None, Some(e.to_string()), refused)
        }
    };
    let mut outcome = judge(
        &spec.goals,
        Some(counts(|f| truth.count(f) as u32)),
        report,
        error,
    );
    outcome.refused = refused;
    outcome.sim_time_s = io.time_s();
    outcome.wall_time_s = t0.elapsed().as_secs_f64();
    outcome.vision_wall_s = io.vision_wall_s;
    Ok((
        outcome,
        TaskTrace {
            samples: std::mem::take(&mut io.trace),
        },
    ))
}

/// The vision configuration from an optional file.
pub fn vision_config(path: Option<&Path>) -> Result<VisionHostConfig> {
    match path {
        Some(p) => Ok(VisionHostConfig::load(p).map_err(|e| BadInput(e.to_string()))?),
        None => Ok(VisionHostConfig::default()),
    }
}

/// One line per goal for people.
pub fn summary_lines(o: &TaskOutcome) -> Vec<String> {
    let mut lines = Vec::new();
    for g in &o.goals {
        let have = o
            .true_counts
            .iter()
            .find(|c| c.food == g.food.name())
            .map_or(0, |c| c.count);
        lines.push(format!(
            "  {:<9} target {:>2}  on the board {:>2}  {}",
            g.food.name(),
            g.pieces,
            have,
            if have == g.pieces { "ok" } else { "MISSED" }
        ));
    }
    lines.push(format!(
        "  actions: {} observe, {} cut, {} push, {} disturb; {:.1} s simulated, {:.1} s wall ({:.1} s vision)",
        o.actions.observe, o.actions.cut, o.actions.push, o.actions.disturb, o.sim_time_s, o.wall_time_s, o.vision_wall_s
    ));
    if let Some(r) = &o.report {
        lines.extend(r.shortfalls().into_iter().map(|l| format!("  {l}")));
    }
    if let Some(e) = &o.error {
        lines.push(format!("  stopped: {e}"));
    }
    lines
}

/// A flag SIGINT and SIGTERM set, for [`run_lockstep`]'s `stop`: the run
/// ends at its next action and says so, instead of the process dying with
/// its record half told.
pub fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    Ok(stop)
}

/// The run record's sink: the file, created before the run so a bad path
/// fails before anything runs, written and flushed event by event so an
/// interrupted run keeps what happened; no file, no record.
pub fn record_sink(path: Option<&Path>) -> Result<Box<dyn RecordSink>> {
    let Some(path) = path else {
        return Ok(Box::new(JsonLinesSink::new(std::io::sink())));
    };
    let file = std::fs::File::create(path)
        .map_err(|e| BadInput(format!("cannot create the record {}: {e}", path.display())))?;
    Ok(Box::new(JsonLinesSink::new(std::io::BufWriter::new(file))))
}

/// Reads and checks a chop-loop settings file; errors name the file, and
/// the line and field where TOML places them.
pub fn load_loop_config(path: &Path) -> Result<LoopConfig> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput(format!("reading {}: {e}", path.display())))?;
    let config: LoopConfig = toml::from_str(&text).map_err(|e| {
        BadInput(format!(
            "{}: {}",
            path.display(),
            robochop_shared::toml_text::parse_error(&text, &e)
        ))
    })?;
    config.validate().map_err(|e| {
        let line = robochop_shared::toml_text::line_of(&text, e.field)
            .map(|l| format!(", line {l}"))
            .unwrap_or_default();
        BadInput(format!("{}{line}: {e}", path.display()))
    })?;
    Ok(config)
}

/// Runs `robochop run`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let scene = load_scene(&args.scene)?;
    let goals = goals_of(&args.prompt)?;
    if !args.lockstep {
        eprintln!(
            "robochop run: runs in lockstep (one process, simulated time); `robochop demo` runs the three processes"
        );
    }
    let spec = TaskSpec {
        scene,
        goals,
        seed: args.seed,
        failures: args.failures,
        vision: VisionHostConfig {
            cell: WorkCell::from_optional_file(args.cell.as_deref())
                .map_err(|e| BadInput(e.to_string()))?,
            ..vision_config(args.vision_config.as_deref())?
        },
        loop_config: match &args.loop_config {
            Some(path) => load_loop_config(path)?,
            None => LoopConfig::default(),
        },
    };
    let mut sink = record_sink(args.record.as_deref())?;
    let stop = stop_on_signals()?;
    let (outcome, _) = run_lockstep(&spec, None, sink.as_mut(), Some(&stop))?;
    eprintln!(
        "robochop run: {}",
        if outcome.success {
            "success"
        } else {
            "not successful"
        }
    );
    for l in summary_lines(&outcome) {
        eprintln!("{l}");
    }
    if args.json {
        print_json(&outcome)?;
    }
    Ok(outcome.exit_code())
}
