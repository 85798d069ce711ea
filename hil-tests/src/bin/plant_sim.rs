//! `plant-sim`: the simulated Panda, board and wrist camera as a process,
//! speaking iceoryx2 at 1 kHz wall clock where a real robot would sit.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use clap::Parser;
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::plant_sim::{self, PlantSimOptions};
use robochop_hil::scene::SceneSpec;
use robochop_shared::cell::WorkCell;

/// Run the plant model (arm, board, camera) as the robot's stand-in.
#[derive(Debug, Parser)]
#[command(name = "plant-sim", version, about)]
struct Args {
    /// Scene file (TOML) to put on the board.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Random scene from this seed when no scene file is given.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Plant configuration (TOML: arm, world, seed).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The work cell (TOML: board, walls, camera, observe pose, blade), the
    /// same file rt-controller and vision-host read (default: the built-in
    /// cell).
    #[arg(long, value_name = "FILE")]
    cell: Option<PathBuf>,
    /// iceoryx2 instance name: services are robochop/<instance>/...
    #[arg(long, default_value = robochop_shared::services::DEFAULT_INSTANCE)]
    instance: String,
    /// Stop after this many seconds (default: run until SIGINT/SIGTERM).
    #[arg(long)]
    seconds: Option<f64>,
    /// Camera frames per second (0: only on request).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Cycles without a command before the arm stops with a communication
    /// error. The robot's rule is 20 (the default); tests on machines without
    /// real-time guarantees raise it so a scheduler stall is not a failure.
    #[arg(long, default_value_t = robochop_shared::limits::MAX_MISSED_COMMANDS)]
    missed_commands_limit: u32,
    /// Print the run report as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "plant-sim: error: {}",
                robochop_shared::error_text::chain_text(e.as_ref())
            );
            ExitCode::from(1)
        }
    }
}

fn run(args: &Args) -> Result<()> {
    if !robochop_shared::services::valid_instance(&args.instance) {
        anyhow::bail!(
            "--instance {:?}: use 1-64 characters of A-Z, a-z, 0-9, '_' or '-'",
            args.instance
        );
    }
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<PlantConfig>(&text)
                .with_context(|| format!("in plant config {}", path.display()))?
        }
        None => PlantConfig::default(),
    };
    config.cell = WorkCell::from_optional_file(args.cell.as_deref())?;
    if args.config.is_none() {
        config.seed = args.seed;
    }
    config.arm.missed_commands_limit = args.missed_commands_limit;
    let scene = match &args.scene {
        Some(path) => SceneSpec::from_file(path)
            .with_context(|| format!("in scene file {}", path.display()))?,
        None => SceneSpec::random(args.seed, &Default::default()),
    };
    let plant = Plant::new(config, &scene).context("building the plant")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    let options = PlantSimOptions {
        instance: args.instance.clone(),
        duration_s: args.seconds,
        frame_rate_hz: args.fps,
        ..PlantSimOptions::default()
    };
    eprintln!(
        "plant-sim: {} objects on the board, services {} at 1 kHz",
        scene.objects.len(),
        robochop_shared::ipc::describe(&args.instance)
    );
    let report = plant_sim::run(plant, &options, &stop)?;
    eprintln!(
        "plant-sim: {} cycles, {} overruns, {} commands, {} frames, mode {}",
        report.cycles,
        report.overruns,
        report.commands_received,
        report.frames_published,
        report.final_mode
    );
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(())
}
