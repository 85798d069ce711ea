//! `vision-host`: the vision process.
//!
//! `vision-host run --config FILE --instance NAME` subscribes to camera
//! frames (iceoryx2, or image files), runs detect -> segment ->
//! label-and-merge on each newest frame and publishes the scene's
//! detections over iceoryx2 with the sequence of the frame they answer.
//! SIGINT / SIGTERM end it cleanly (its iceoryx2 ports are released).

use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use robochop_shared::cell::{CellError, WorkCell};
use robochop_shared::error_text::{BadInput, chain_text, exit_code};
use robochop_shared::instance_owner::{self, Role};
use robochop_shared::services::{DEFAULT_INSTANCE, valid_instance};
use robochop_vision::camera_source::{FrameSource, IceoryxFrames, ImageFiles};
use robochop_vision::config::{SourceKind, VisionHostConfig, resolve_path};
use robochop_vision::host::{self, HostOptions, IceoryxDetections};
use robochop_vision::{SegmentMode, VisionError};

/// Command-line interface.
#[derive(Debug, Parser)]
#[command(name = "vision-host", version, about = "RoboChop vision host")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the vision process: frames in, detections out over iceoryx2.
    Run(RunArgs),
}

/// Arguments of `vision-host run`.
#[derive(Debug, Args)]
struct RunArgs {
    /// TOML configuration (default: the built-in defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The work cell (TOML: camera intrinsics and mount, blade, board),
    /// the same file rt-controller and plant-sim read (default: the
    /// built-in cell, the plant's).
    #[arg(long, value_name = "FILE")]
    cell: Option<PathBuf>,
    /// iceoryx2 service instance (`robochop/<instance>/...`), the same as
    /// plant-sim's and rt-controller's.
    #[arg(long, default_value = DEFAULT_INSTANCE)]
    instance: String,
    /// Override the configured segmentation mode.
    #[arg(long)]
    mode: Option<SegmentMode>,
    /// Stop after this many frames (0 = run until stopped).
    #[arg(long, default_value_t = 0)]
    max_frames: u64,
    /// Log a line per frame.
    #[arg(long)]
    verbose: bool,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vision-host: error: {}", chain_text(e.as_ref()));
            ExitCode::from(exit_code(e.as_ref(), is_bad_input))
        }
    }
}

/// Errors in what the user gave (besides [`BadInput`]): exit code 2.
fn is_bad_input(e: &(dyn Error + 'static)) -> bool {
    e.is::<CellError>()
        || e.downcast_ref::<VisionError>()
            .is_some_and(VisionError::is_bad_input)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(args) => run_host(&args),
    }
}

/// `vision-host run`: every argument and file is checked before a model
/// loads, so a mistake is named in a second, not blamed on ONNX Runtime
/// after the models took their time.
fn run_host(args: &RunArgs) -> Result<()> {
    let config = checked_config(args)?;
    if args.print_config {
        return print_config(&config);
    }
    // One vision host per instance: two would publish competing detections.
    let _owner = instance_owner::claim(&args.instance, Role::Vision, "vision-host")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    // The source before the models: a wrong camera path is the user's, and
    // is named before the seconds the models take.
    let mut source = open_source(&config, &args.instance)?;
    config.check_model_files()?;
    let mut pipeline = config.load_pipeline()?;
    let mut sink = IceoryxDetections::open(&args.instance, "vision-host")?;
    let (enc, dec) = pipeline.segmenter().paths();
    eprintln!(
        "vision-host: {} mode, detector {}, segmenter {} + {} ({} layout); reading {}",
        pipeline.config().mode.name(),
        pipeline.detector().path().display(),
        enc.display(),
        dec.display(),
        pipeline.segmenter().layout().name(),
        source.describe()
    );
    let options = HostOptions {
        max_frames: args.max_frames,
        verbose: args.verbose,
        ..HostOptions::default()
    };
    let stats = host::run(
        &mut pipeline,
        source.as_mut(),
        &mut sink,
        &config.projector(),
        &stop,
        &options,
    )?;
    eprintln!(
        "vision-host: stopped after {} frames ({} published, {} rejected, {} objects left out \
         as unusable, {} dropped over a message's capacity)",
        stats.frames,
        stats.published,
        stats.rejected,
        stats.objects_left_out,
        stats.objects_dropped_over_capacity
    );
    Ok(())
}

/// The instance, the configuration, the cell and the mode, checked.
fn checked_config(args: &RunArgs) -> Result<VisionHostConfig> {
    if !valid_instance(&args.instance) {
        return Err(BadInput(format!(
            "--instance {:?}: use 1-64 characters of A-Z, a-z, 0-9, '_' or '-'",
            args.instance
        ))
        .into());
    }
    let mut config = match &args.config {
        Some(p) => VisionHostConfig::load(p)?,
        None => VisionHostConfig::default(),
    };
    config.cell = WorkCell::from_optional_file(args.cell.as_deref())?;
    if let Some(m) = args.mode {
        config.pipeline.mode = m;
    }
    Ok(config)
}

fn print_config(config: &VisionHostConfig) -> Result<()> {
    print!(
        "{}\n# The work cell (--cell)\n{}",
        toml::to_string(config).context("writing the configuration")?,
        config.cell.to_toml()
    );
    Ok(())
}

/// The configured frame source.
fn open_source(config: &VisionHostConfig, instance: &str) -> Result<Box<dyn FrameSource>> {
    Ok(match config.camera.source {
        SourceKind::Iceoryx => Box::new(IceoryxFrames::open(instance, "vision-host-frames")?),
        SourceKind::Files => {
            // The configuration's check already requires the path; the pose
            // only this process needs (other users of the file read no frames).
            let path = config
                .camera
                .path
                .as_deref()
                .ok_or_else(|| BadInput("camera.path is required for image files".into()))?;
            let pose = config.camera.o_t_ee_at_capture.ok_or_else(|| {
                BadInput(
                    "image files carry no capture pose: set camera.o_t_ee_at_capture \
                     (column-major 4x4, base frame) to publish board-frame detections"
                        .into(),
                )
            })?;
            Box::new(ImageFiles::open(
                &resolve_path(path),
                pose,
                config.camera.repeat,
            )?)
        }
    })
}
