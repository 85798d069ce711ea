//! `robochop demo`: the whole system on a cluttered board, from a one-line
//! goal, with a run folder a person can look at.
//!
//! The run folder holds an annotated picture per observation (masks tinted
//! by food, centroids, the planned cut line, the blade footprint, push
//! arrows), the final board, plots of TCP height and contact force, the run
//! record (JSON lines, replayable with `read_record`), `summary.json` and
//! `index.html`, which shows it all.
//!
//! By default the loop runs as the system is deployed: plant-sim,
//! vision-host and rt-controller as three processes over iceoryx2, in real
//! time ([`crate::demo_processes`]); `--lockstep` runs it all in this
//! process in simulated time. Both write the same folder
//! ([`crate::run_folder`]).

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;

use anyhow::{Context, Result};
use clap::Args;
use robochop_hil::scene::SceneSpec;
use robochop_rt::planner::goals::Goal;
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::run_record::{JsonLinesSink, RecordError, RecordSink, RunEvent};
use robochop_shared::cell::WorkCell;
use robochop_vision::config::{VisionHostConfig, resolve_path};
use robochop_vision::overlay;

use super::run_task::{self, TaskOutcome, TaskSpec};
use crate::demo_processes;
use crate::lockstep_io::Observation;
use crate::output::print_json;
use crate::run_folder::{ObservedFrame, RunPictures};

/// The goal the bare command chops.
pub const DEFAULT_PROMPT: &str = "cut the apples into 4 pieces and the carrot into 2 long pieces";
/// The scene the bare command uses.
pub const DEFAULT_SCENE: &str = "hil-tests/scenes/cluttered.toml";

/// Arguments of `robochop demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// The goal.
    #[arg(long, default_value = DEFAULT_PROMPT)]
    prompt: String,
    /// Scene file (TOML).
    #[arg(long, default_value = DEFAULT_SCENE)]
    scene: PathBuf,
    /// Everything in one process in simulated time (default: plant-sim,
    /// vision-host and rt-controller as three processes, in real time).
    #[arg(long)]
    lockstep: bool,
    /// The controller talks FCI (its Franka backend, UDP on loopback) to
    /// plant-sim as a Franka robot at this address, instead of iceoryx2.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = "127.0.0.2:1337", conflicts_with = "lockstep")]
    fci: Option<std::net::SocketAddr>,
    /// vision-host on an iceoryx2 instance of its own, as on a second
    /// machine, joined to the robot's by two robochop-bridge processes over
    /// Zenoh on loopback TCP.
    #[arg(long, conflicts_with = "lockstep")]
    bridge: bool,
    /// Run folder (default: runs/demo-<time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of the plant's random effects.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// vision-host TOML configuration.
    #[arg(long)]
    vision_config: Option<PathBuf>,
    /// The work cell (TOML: board, walls, camera, observe pose, blade),
    /// given to all three processes (default: the built-in cell).
    #[arg(long, value_name = "FILE")]
    cell: Option<PathBuf>,
    /// Print the summary as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// The lockstep record sink: every event is drawn and printed, then written.
struct Shared {
    pictures: Rc<RefCell<RunPictures>>,
    record: JsonLinesSink<std::io::BufWriter<std::fs::File>>,
}

impl RecordSink for Shared {
    fn record(&mut self, event: &RunEvent) -> Result<(), RecordError> {
        self.pictures.borrow_mut().event(event);
        self.record.record(event)
    }
}

fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("demo-{secs}"))
}

/// Runs `robochop demo`.
pub fn run(args: &DemoArgs) -> Result<ExitCode> {
    let scene_path = resolve_path(&args.scene);
    let scene = run_task::load_scene(&scene_path)?;
    let goals = run_task::goals_of(&args.prompt)?;
    let mut vision = run_task::vision_config(args.vision_config.as_deref())?;
    vision.cell = WorkCell::from_optional_file(args.cell.as_deref())
        .map_err(|e| crate::output::BadInput(e.to_string()))?;
    // The programs are looked for before anything is written.
    let binaries = if args.lockstep {
        None
    } else {
        Some(demo_processes::Binaries::find(args.bridge)?)
    };
    let dir = args.out.clone().unwrap_or_else(default_out);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let outcome = if let Some(binaries) = binaries {
        let mut link = match args.fci {
            Some(a) => format!("rt-controller over FCI to plant-sim at {a}"),
            None => "rt-controller over iceoryx2".into(),
        };
        if args.bridge {
            link.push_str(", vision bridged over Zenoh");
        }
        eprintln!(
            "robochop demo (plant-sim, vision-host, {link}, real time): \"{}\" on {}",
            args.prompt,
            scene_path.display()
        );
        demo_processes::run(
            &binaries,
            &demo_processes::DemoRun {
                prompt: &args.prompt,
                goals,
                scene: &scene_path,
                seed: args.seed,
                vision_config: args.vision_config.as_deref(),
                cell: args.cell.as_deref(),
                fci: args.fci,
                bridge: args.bridge,
                projector: vision.projector(),
                dir: &dir,
            },
        )?
    } else {
        eprintln!(
            "robochop demo (one process, simulated time): \"{}\" on {}",
            args.prompt,
            scene_path.display()
        );
        run_lockstep(args, scene, goals, vision, &dir)?
    };
    eprintln!(
        "robochop demo: {}",
        if outcome.success {
            "success"
        } else {
            "not successful"
        }
    );
    for l in run_task::summary_lines(&outcome) {
        eprintln!("{l}");
    }
    eprintln!("run folder: {} (open index.html)", dir.display());
    if args.json {
        print_json(&outcome)?;
    }
    Ok(outcome.exit_code())
}

/// The demo in one process, in simulated time.
fn run_lockstep(
    args: &DemoArgs,
    scene: SceneSpec,
    goals: Vec<Goal>,
    vision: VisionHostConfig,
    dir: &Path,
) -> Result<TaskOutcome> {
    let record_path = dir.join("run_record.jsonl");
    let file = std::fs::File::create(&record_path)
        .with_context(|| format!("creating {}", record_path.display()))?;
    // The pictures project with the cell the loop runs in.
    let pictures = Rc::new(RefCell::new(RunPictures::new(dir, vision.projector())));
    let spec = TaskSpec {
        scene,
        goals,
        seed: args.seed,
        failures: run_task::Failures::All,
        vision,
        loop_config: LoopConfig::default(),
    };
    let stop = run_task::stop_on_signals()?;
    let hook_pictures = Rc::clone(&pictures);
    let hook = Box::new(move |o: &Observation| {
        let frame = ObservedFrame {
            header: o.header,
            image: o.image.clone(),
            drawn: overlay::draw_scene(&o.image, &o.result),
        };
        let mut pictures = hook_pictures.borrow_mut();
        pictures.observation(&o.detections, Some(frame));
        pictures.plant_truth(&o.detections, &o.truth);
    });
    let mut sink = Shared {
        pictures: Rc::clone(&pictures),
        record: JsonLinesSink::new(std::io::BufWriter::new(file)),
    };
    let (outcome, trace) = run_task::run_lockstep(&spec, Some(hook), &mut sink, Some(&stop))?;
    drop(sink);
    let pictures = Rc::try_unwrap(pictures)
        .map_err(|_| anyhow::anyhow!("the run's pictures are still shared after the run"))?
        .into_inner();
    pictures.finish(&args.prompt, &outcome, &outcome, &trace.samples, "")?;
    Ok(outcome)
}
