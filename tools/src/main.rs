//! The `robochop` command: one front door to the RoboChop system.
//!
//! Machine-readable output (`--json`) is one JSON document on the last line
//! of stdout; human output goes to stderr. Exit codes: 0 ok, 1 the task
//! failed, 2 bad input.

mod cmd;
mod demo_processes;
mod lockstep_io;
mod output;
mod plots;
mod run_folder;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// RoboChop-RS: autonomous fruit and vegetable chopping with a Franka Panda.
#[derive(Debug, Parser)]
#[command(name = "robochop", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Render the observation view of a scene (and its ground truth).
    Render(cmd::render::RenderArgs),
    /// Write a YOLO-format detection data set of rendered random scenes.
    Dataset(cmd::dataset::DatasetArgs),
    /// Latency and speed benchmarks.
    Bench(cmd::bench::BenchArgs),
    /// Check this machine for real-time operation: kernel, limits, CPUs,
    /// shared memory, ONNX Runtime, models, configuration files.
    Doctor(cmd::doctor::DoctorArgs),
    /// Find the produce in an image: detect, segment, label-and-merge, cut
    /// angles; JSON and an overlay picture.
    Detect(cmd::detect::DetectArgs),
    /// The whole system on a cluttered board: a goal in, the board chopped,
    /// a run folder with pictures, plots and an HTML page out.
    Demo(cmd::demo::DemoArgs),
    /// One chopping task for scripts (lockstep); `--json` for the result.
    Run(cmd::run_task::RunArgs),
    /// The paper's experiments (components, single chop, multi-object) in
    /// lockstep, judged from ground truth, beside the paper's numbers.
    Experiments(cmd::experiments::ExperimentsArgs),
    /// Show how a one-line goal is understood, as JSON.
    Parse(cmd::parse::ParseArgs),
    /// The sending process of `bench ipc` (started by it, not by hand).
    #[command(hide = true)]
    BenchIpcPeer(cmd::bench_ipc::PeerArgs),
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => cmd::render::run(&a),
        Command::Dataset(a) => cmd::dataset::run(&a),
        Command::Bench(a) => cmd::bench::run(&a),
        Command::Doctor(a) => cmd::doctor::run(&a),
        Command::Parse(a) => cmd::parse::run(&a),
        Command::Detect(a) => cmd::detect::run(&a),
        Command::Demo(a) => cmd::demo::run(&a),
        Command::Run(a) => cmd::run_task::run(&a),
        Command::Experiments(a) => cmd::experiments::run(&a),
        Command::BenchIpcPeer(a) => cmd::bench_ipc::peer(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!(
                "robochop: error: {}",
                robochop_shared::error_text::chain_text(e.as_ref())
            );
            ExitCode::from(output::exit_code_for(&e))
        }
    }
}
