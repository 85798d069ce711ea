//! `vision-host`: the vision process.
//!
//! `vision-host run --config FILE --instance NAME` subscribes to camera
//! frames (iceoryx2, or image files), runs detect -> segment ->
//! label-and-merge on each newest frame and publishes the scene's
//! detections over iceoryx2 with the sequence of the frame they answer.
//! SIGINT / SIGTERM end it cleanly (its iceoryx2 ports are released).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use robochop_shared::cell::WorkCell;
use robochop_vision::SegmentMode;
use robochop_vision::camera_source::{FrameSource, IceoryxFrames, ImageFiles};
use robochop_vision::config::{SourceKind, VisionHostConfig, resolve_path};
use robochop_vision::host::{self, HostOptions, IceoryxDetections};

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
    Run {
        /// TOML configuration (default: the built-in defaults).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The work cell (TOML: camera intrinsics and mount, blade, board),
        /// the same file rt-controller and plant-sim read (default: the
        /// built-in cell, the plant's).
        #[arg(long, value_name = "FILE")]
        cell: Option<PathBuf>,
        /// iceoryx2 service instance (robochop/<instance>/...).
        #[arg(long, default_value = "default")]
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
    },
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "vision-host: error: {}",
                robochop_shared::error_text::chain_text(e.as_ref())
            );
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            config,
            cell,
            instance,
            mode,
            max_frames,
            verbose,
            print_config,
        } => {
            let mut config = match &config {
                Some(p) => VisionHostConfig::load(p)?,
                None => VisionHostConfig::default(),
            };
            config.cell = WorkCell::from_optional_file(cell.as_deref())?;
            if let Some(m) = mode {
                config.pipeline.mode = m;
            }
            if print_config {
                print!(
                    "{}\n# The work cell (--cell)\n{}",
                    toml::to_string(&config).context("writing the configuration")?,
                    config.cell.to_toml()
                );
                return Ok(());
            }
            let stop = Arc::new(AtomicBool::new(false));
            for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(signal, Arc::clone(&stop))
                    .context("installing the signal handler")?;
            }
            // Models first: a missing or corrupt file stops start-up naming it.
            let mut pipeline = config.load_pipeline()?;
            let mut source: Box<dyn FrameSource> = match config.camera.source {
                SourceKind::Iceoryx => {
                    Box::new(IceoryxFrames::open(&instance, "vision-host-frames")?)
                }
                SourceKind::Files => {
                    let path = config
                        .camera
                        .path
                        .as_deref()
                        .context("camera.path is required for image files")?;
                    let pose = config.camera.o_t_ee_at_capture.context(
                        "image files carry no capture pose: set camera.o_t_ee_at_capture \
                         (column-major 4x4, base frame) to publish board-frame detections",
                    )?;
                    Box::new(ImageFiles::open(
                        &resolve_path(path),
                        pose,
                        config.camera.repeat,
                    )?)
                }
            };
            let mut sink = IceoryxDetections::open(&instance, "vision-host")?;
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
            let projector = config.projector();
            let options = HostOptions {
                max_frames,
                verbose,
                ..HostOptions::default()
            };
            let stats = host::run(
                &mut pipeline,
                source.as_mut(),
                &mut sink,
                &projector,
                &stop,
                &options,
            )?;
            eprintln!(
                "vision-host: stopped after {} frames ({} published, {} rejected, {} objects left out)",
                stats.frames, stats.published, stats.rejected, stats.objects_left_out
            );
            Ok(())
        }
    }
}
