//! `rt-controller`: the real-time controller process. A 1 kHz control
//! thread (Cartesian impedance on the blade, skills, guards) and a
//! supervisor thread that takes skill requests over iceoryx2, or, with
//! `--task "PROMPT"`, runs the chop loop itself on the published detections.
//!
//! Exit codes: 0 ok (with `--task`: every goal reached, as observed); 1 the
//! controller or the task failed (a stop signal during a task included);
//! 2 bad input (configuration, a goal it cannot understand, a target below
//! what is already on the board).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use clap::Parser;
use robochop_rt::config::ControllerConfig;
use robochop_rt::planner::chop_loop::{LoopError, LoopReport};
use robochop_rt::planner::goals::{Goal, parse_goals};
use robochop_rt::planner::run_record::{JsonLinesSink, RecordSink};
use robochop_rt::supervisor::{self, SupervisorSummary};
use robochop_rt::task::{TaskOutcome, run_task};
use robochop_shared::cell::{CellError, WorkCell};
use robochop_shared::error_text::BadInput;
use robochop_shared::instance_owner::{self, Role};

/// The RoboChop real-time controller.
#[derive(Debug, Parser)]
#[command(name = "rt-controller", version, about)]
struct Args {
    /// Configuration file (TOML): gains, limits, poses, real-time settings,
    /// backend. Without it the built-in defaults are used.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The work cell (TOML: board, walls, camera, observe pose, blade), the
    /// same file vision-host and plant-sim read. Without it the built-in
    /// cell (the plant's) is used.
    #[arg(long, value_name = "FILE")]
    cell: Option<PathBuf>,
    /// iceoryx2 instance to use (overrides the config's backend instance).
    #[arg(long)]
    instance: Option<String>,
    /// Cycles without robot state before the arm is stopped (overrides the
    /// config; the robot's rule is 20).
    #[arg(long)]
    state_timeout_cycles: Option<u64>,
    /// Clear the robot's errors at start (error recovery) instead of
    /// refusing to start; the config's `recover_on_start` does it always.
    #[arg(long)]
    recover: bool,
    /// Print the configuration in effect (TOML), then the cell, and exit.
    #[arg(long)]
    print_config: bool,
    /// Print the run summary as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
    /// Run the chop loop on this goal ("cut the apple in half") after
    /// start-up instead of waiting for skill requests, then exit: 0 when
    /// every goal was reached as observed, 1 otherwise, 2 for a goal that
    /// is not understood or a target below what is on the board.
    #[arg(long, value_name = "PROMPT")]
    task: Option<String>,
    /// With --task: write the run record here (JSON lines, one event each).
    #[arg(long, value_name = "FILE", requires = "task")]
    record: Option<PathBuf>,
    /// With --task: write a JSON summary here at the end (the loop's report,
    /// the error if any, times).
    #[arg(long, value_name = "FILE", requires = "task")]
    summary: Option<PathBuf>,
}

/// What `--summary` writes.
#[derive(Debug, serde::Serialize)]
struct TaskSummary<'a> {
    /// The prompt as given.
    prompt: &'a str,
    /// The goals understood from it.
    goals: &'a [Goal],
    /// Every goal reached, as observed.
    success: bool,
    /// The process's exit code.
    exit_code: u8,
    /// The loop's report (absent when the loop stopped with an error).
    report: Option<&'a LoopReport>,
    /// Why the loop stopped early.
    error: Option<String>,
    /// Why each goal not reached was not (empty on success).
    shortfalls: Vec<String>,
    /// A stop signal ended the task.
    interrupted: bool,
    /// Robot time the task took, s.
    robot_time_s: f64,
    /// Wall-clock time the task took, s.
    wall_time_s: f64,
    /// The controller's own summary.
    controller: &'a SupervisorSummary,
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    let args = Args::parse();
    match run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!(
                "rt-controller: error: {}",
                robochop_shared::error_text::chain_text(e.as_ref())
            );
            ExitCode::from(robochop_shared::error_text::exit_code(e.as_ref(), |c| {
                c.is::<robochop_rt::config::ConfigError>()
                    || c.is::<CellError>()
                    || c.is::<robochop_rt::planner::loop_config::ConfigError>()
            }))
        }
    }
}

fn run(args: &Args) -> anyhow::Result<u8> {
    let config = load_config(args)?;
    if args.print_config {
        print!(
            "{}\n# The work cell (--cell)\n{}",
            toml::to_string(&config).context("serialising the configuration")?,
            config.cell.to_toml()
        );
        return Ok(0);
    }
    // The goal is checked before anything starts.
    let goals = match &args.task {
        Some(prompt) => Some(
            parse_goals(prompt)
                .map_err(|e| BadInput(format!("cannot understand the goal {prompt:?}: {e}")))?,
        ),
        None => None,
    };
    let instance = instance_of(args, &config)?;
    // One controller per instance: a second one would command the same arm.
    let _owner = instance_owner::claim(&instance, Role::Controller, "rt-controller")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    let (Some(prompt), Some(goals)) = (&args.task, goals) else {
        let summary = supervisor::run(&config, &instance, &stop)?;
        report_controller(&summary, args.json)?;
        return Ok(0);
    };
    let mut outputs = TaskOutputs::open(args)?;
    let (summary, outcome) = run_task(&config, &instance, &stop, &goals, outputs.record.as_mut())?;
    report_controller(&summary, args.json)?;
    let code = task_exit_code(&outcome);
    report_task(&outcome, code);
    if let Some((path, file)) = outputs.summary {
        let task = TaskSummary {
            prompt,
            goals: &goals,
            success: code == 0,
            exit_code: code,
            report: outcome.result.as_ref().ok(),
            error: outcome.result.as_ref().err().map(ToString::to_string),
            shortfalls: outcome
                .result
                .as_ref()
                .map(LoopReport::shortfalls)
                .unwrap_or_default(),
            interrupted: outcome.interrupted,
            robot_time_s: outcome.robot_time_s,
            wall_time_s: outcome.wall_time_s,
            controller: &summary,
        };
        write_json(path, file, &task)?;
    }
    Ok(code)
}

/// The configuration file (or the defaults) with the cell and the command
/// line's overrides, checked again as a whole: the board must lie inside
/// the workspace box, and an override obeys the file's ranges.
fn load_config(args: &Args) -> anyhow::Result<ControllerConfig> {
    let mut config = match &args.config {
        Some(p) => ControllerConfig::from_file(p)?,
        None => ControllerConfig::default(),
    };
    config.cell = WorkCell::from_optional_file(args.cell.as_deref())?;
    if let Some(n) = args.state_timeout_cycles {
        config.state_timeout_cycles = n;
    }
    config.recover_on_start |= args.recover;
    let origin = match &args.config {
        Some(p) => p.display().to_string(),
        None => "the built-in configuration with --cell and --state-timeout-cycles".into(),
    };
    config.validate(&origin)?;
    Ok(config)
}

/// The iceoryx2 instance: `--instance`, else the config's backend's.
fn instance_of(args: &Args, config: &ControllerConfig) -> Result<String, BadInput> {
    let instance = match (&args.instance, config.backend.instance()) {
        (Some(i), _) => i.clone(),
        (None, Some(instance)) => instance.to_string(),
        (None, None) => return Err(BadInput(
            "backend \"lockstep\" runs the plant in-process and is for `robochop demo --lockstep` and the tests; the rt-controller process needs backend kind = \"plant-sim\" or \"franka\"".into(),
        )),
    };
    if !robochop_shared::services::valid_instance(&instance) {
        return Err(BadInput(format!(
            "instance {instance:?}: use 1-64 characters of A-Z, a-z, 0-9, '_' or '-'"
        )));
    }
    Ok(instance)
}

/// Where a task writes: both files are created before the task, so a path
/// that cannot be written fails before the arm moves.
struct TaskOutputs<'a> {
    /// The run record, written event by event.
    record: Box<dyn RecordSink>,
    /// The summary, written at the end.
    summary: Option<(&'a Path, File)>,
}

impl<'a> TaskOutputs<'a> {
    fn open(args: &'a Args) -> Result<Self, BadInput> {
        let create = |path: &Path, what: &str| {
            File::create(path)
                .map_err(|e| BadInput(format!("cannot create the {what} {}: {e}", path.display())))
        };
        let record: Box<dyn RecordSink> = match &args.record {
            Some(path) => Box::new(JsonLinesSink::new(BufWriter::new(create(path, "record")?))),
            None => Box::new(JsonLinesSink::new(std::io::sink())),
        };
        let summary = match &args.summary {
            Some(path) => Some((path.as_path(), create(path, "summary")?)),
            None => None,
        };
        Ok(Self { record, summary })
    }
}

/// The task's last words on stderr: what it did, and why it fell short.
fn report_task(outcome: &TaskOutcome, code: u8) {
    match &outcome.result {
        Ok(r) => {
            eprintln!(
                "rt-controller: task {}: {} observe, {} cut, {} push, {} disturb in {:.1} s{}",
                if code == 0 { "done" } else { "not done" },
                r.actions.observe,
                r.actions.cut,
                r.actions.push,
                r.actions.disturb,
                outcome.wall_time_s,
                if outcome.interrupted {
                    " (interrupted)"
                } else {
                    ""
                }
            );
            for line in r.shortfalls() {
                eprintln!("rt-controller:   {line}");
            }
            if outcome.interrupted {
                eprintln!("rt-controller:   a stop signal ended the task early");
            }
        }
        Err(e) => eprintln!("rt-controller: task stopped: {e}"),
    }
}

/// 0 when every goal was reached as observed (and no stop signal cut the
/// task short), 2 for a target below the board's count or duplicate goals,
/// 1 otherwise.
fn task_exit_code(outcome: &TaskOutcome) -> u8 {
    match &outcome.result {
        Ok(r) if r.all_reached() && !outcome.interrupted => 0,
        Ok(_) => 1,
        Err(LoopError::TargetBelowBoard { .. } | LoopError::DuplicateGoal { .. }) => 2,
        Err(_) => 1,
    }
}

fn write_json(path: &Path, file: File, value: &impl serde::Serialize) -> anyhow::Result<()> {
    let mut file = BufWriter::new(file);
    serde_json::to_writer_pretty(&mut file, value)
        .with_context(|| format!("writing {}", path.display()))?;
    file.write_all(b"\n")
        .and_then(|()| file.flush())
        .with_context(|| format!("writing {}", path.display()))
}

fn report_controller(summary: &SupervisorSummary, json: bool) -> anyhow::Result<()> {
    eprintln!(
        "rt-controller: {} cycles, {} overruns, {} skills done, {} failed; blade lifted at shutdown: {}",
        summary.cycles,
        summary.overruns,
        summary.skills_done,
        summary.skills_failed,
        summary.lifted_at_shutdown
    );
    if json {
        println!("{}", serde_json::to_string(summary)?);
    }
    Ok(())
}
