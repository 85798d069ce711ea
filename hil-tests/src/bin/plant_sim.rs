//! `plant-sim`: the simulated Panda, board and wrist camera as a process,
//! speaking iceoryx2 at 1 kHz wall clock where a real robot would sit.
//!
//! Every option and file is checked before anything runs. An error is one
//! line, `plant-sim: error: ...`; the exit code is 2 for input the user can
//! fix (an option, the scene, the plant config or the cell file) and 1 for
//! anything else.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use clap::Parser;
use clap::error::ErrorKind;
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::plant_sim::{self, PlantSimOptions};
use robochop_hil::scene::{RandomSceneConfig, SceneError, SceneSpec};
use robochop_shared::cell::{BoardGeometry, CellError, WorkCell};
use robochop_shared::error_text::{BadInput, chain_text, exit_code};
use robochop_shared::instance_owner::{self, Role};

/// Above this the camera thread would only render back to back; real
/// cameras give 30 to 90 frames a second.
const MAX_FPS: f64 = 240.0;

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
    /// iceoryx2 instance name: services are `robochop/<instance>/...`
    #[arg(long, default_value = robochop_shared::services::DEFAULT_INSTANCE,
          value_parser = parse_instance)]
    instance: String,
    /// Stop after this many seconds, above 0 (default: run until
    /// SIGINT/SIGTERM).
    #[arg(long, value_parser = parse_seconds, allow_negative_numbers = true)]
    seconds: Option<f64>,
    /// Camera frames per second, 0 to 240 (0: only on request).
    #[arg(long, default_value_t = 30.0, value_parser = parse_fps, allow_negative_numbers = true)]
    fps: f64,
    /// Cycles without a command before the arm stops with a communication
    /// error, at least 1. The robot's rule is 20 (the default); tests on
    /// machines without real-time guarantees raise it so a scheduler stall
    /// is not a failure.
    #[arg(long, default_value_t = robochop_shared::limits::MAX_MISSED_COMMANDS,
          value_parser = parse_missed_commands_limit, allow_negative_numbers = true)]
    missed_commands_limit: u32,
    /// Be a Franka robot over FCI at this address (`IP:port`, for example
    /// `127.0.0.2:1337`) instead of publishing the robot state over
    /// iceoryx2; the camera and plant control stay on iceoryx2.
    #[arg(long, value_name = "ADDR", value_parser = parse_fci_address)]
    fci: Option<std::net::SocketAddr>,
    /// With --fci: the FCI protocol version to speak, 5 (Panda) to 8.
    #[arg(long, default_value_t = 5, value_parser = parse_fci_version, requires = "fci")]
    fci_version: u16,
    /// Print the run report as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

fn parse_fci_address(text: &str) -> Result<std::net::SocketAddr, String> {
    text.parse()
        .map_err(|_| "allowed: IP:port, for example 127.0.0.2:1337".to_string())
}

fn parse_fci_version(text: &str) -> Result<u16, String> {
    match text.parse::<u16>() {
        Ok(v) if robochop_fci::ProtocolVersion::from_number(v).is_ok() => Ok(v),
        _ => Err("allowed: 5 (Panda), 6, 7 or 8 (FR3)".into()),
    }
}

fn parse_instance(text: &str) -> Result<String, String> {
    if robochop_shared::services::valid_instance(text) {
        Ok(text.to_string())
    } else {
        Err("use 1-64 characters of A-Z, a-z, 0-9, '_' or '-'".into())
    }
}

/// A number of seconds that ends: NaN would never compare as reached.
fn parse_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err(
            "allowed: a finite number of seconds above 0 (leave it out to run until stopped)"
                .into(),
        ),
    }
}

fn parse_fps(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(f) if (0.0..=MAX_FPS).contains(&f) => Ok(f),
        _ => Err(format!(
            "allowed: 0 (frames on request only) to {MAX_FPS} frames per second"
        )),
    }
}

/// 0 would stop the arm on the first cycle that has no command yet.
fn parse_missed_commands_limit(text: &str) -> Result<u32, String> {
    match text.parse::<u32>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!(
            "allowed: a whole number of cycles from 1 to {}",
            u32::MAX
        )),
    }
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    let args = match Args::try_parse() {
        Ok(args) => args,
        Err(e) => return option_error(e),
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant-sim: error: {}", chain_text(e.as_ref()));
            ExitCode::from(exit_code(e.as_ref(), |c| {
                c.is::<SceneError>() || c.is::<CellError>()
            }))
        }
    }
}

/// `--help` and `--version` as clap prints them; any other option error as
/// one line (clap's first; its usage and tips follow on others), exit 2.
fn option_error(e: clap::Error) -> ExitCode {
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return ExitCode::SUCCESS;
    }
    let text = e.to_string();
    let line = text.lines().next().unwrap_or_default();
    eprintln!(
        "plant-sim: error: {}",
        line.strip_prefix("error: ").unwrap_or(line)
    );
    ExitCode::from(2)
}

fn run(args: &Args) -> Result<()> {
    let mut config = load_config(args.config.as_deref())?;
    config.cell = WorkCell::from_optional_file(args.cell.as_deref())?;
    check_camera(&config.cell, args.cell.as_deref())?;
    if args.config.is_none() {
        config.seed = args.seed;
    }
    config.arm.missed_commands_limit = args.missed_commands_limit;
    let scene = load_scene(args, &config.cell.board)?;
    let plant = Plant::new(config, &scene).context("building the plant")?;
    // One robot per instance: two would both publish robot state, and the
    // controller would follow whichever it read last.
    let _owner = instance_owner::claim(&args.instance, Role::Robot, "plant-sim")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    let fci = match args.fci {
        Some(address) => Some((
            address,
            robochop_fci::ProtocolVersion::from_number(args.fci_version)
                .map_err(|e| BadInput(e.to_string()))?,
        )),
        None => None,
    };
    let options = PlantSimOptions {
        instance: args.instance.clone(),
        duration_s: args.seconds,
        frame_rate_hz: args.fps,
        fci,
        ..PlantSimOptions::default()
    };
    eprintln!(
        "plant-sim: {} objects on the board, services {} at 1 kHz",
        scene.objects.len(),
        robochop_shared::ipc::describe(&args.instance)
    );
    if let Some(address) = args.fci {
        eprintln!(
            "plant-sim: the arm is a Franka robot at {address} (FCI protocol version {})",
            args.fci_version
        );
    }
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
        // `println!` would panic on a closed pipe; a failed write is an
        // error like any other.
        writeln!(std::io::stdout(), "{}", serde_json::to_string(&report)?)
            .context("writing the report to stdout")?;
    }
    Ok(())
}

/// The plant config file, or the default. Its errors name the file (and
/// the line), once: the file's text is not repeated by a context.
fn load_config(path: Option<&Path>) -> Result<PlantConfig, BadInput> {
    let Some(path) = path else {
        return Ok(PlantConfig::default());
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput(format!("cannot read plant config {}: {e}", path.display())))?;
    let config: PlantConfig = toml::from_str(&text).map_err(|e| {
        let place = robochop_shared::toml_text::parse_error(&text, &e);
        BadInput(format!("plant config {}: {place}", path.display()))
    })?;
    config.validate().map_err(|e| {
        let line = robochop_shared::toml_text::line_of(&text, &e.field)
            .map(|l| format!(", line {l}"))
            .unwrap_or_default();
        BadInput(format!("plant config {}{line}: {e}", path.display()))
    })?;
    Ok(config)
}

/// The scene file checked against the cell's board (so a wall error names
/// the file's line), or a random scene placed inside that board.
fn load_scene(args: &Args, board: &BoardGeometry) -> Result<SceneSpec, SceneError> {
    match &args.scene {
        // The error names the file already; a context would repeat it.
        Some(path) => SceneSpec::from_file_on(path, board),
        None => Ok(SceneSpec::random(
            args.seed,
            &RandomSceneConfig {
                geometry: *board,
                ..RandomSceneConfig::default()
            },
        )),
    }
}

/// A camera whose frames do not fit the frame service would publish no
/// frame at all, without a word.
fn check_camera(cell: &WorkCell, path: Option<&Path>) -> Result<(), BadInput> {
    let i = &cell.camera.intrinsics;
    let bytes = i.width as usize * i.height as usize * 3;
    if bytes <= robochop_shared::ipc::MAX_FRAME_BYTES {
        return Ok(());
    }
    let file = path.map_or_else(|| "the built-in cell".into(), |p| p.display().to_string());
    Err(BadInput(format!(
        "{file}: camera.intrinsics {}x{} makes {bytes}-byte RGB frames; allowed: at most {} bytes \
         (848x480), what the camera service carries",
        i.width,
        i.height,
        robochop_shared::ipc::MAX_FRAME_BYTES
    )))
}
