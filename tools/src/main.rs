//! The `robochop` command: one front door to the RoboChop system.
//!
//! Machine-readable output (`--json`) is one JSON document on the last line
//! of stdout; human output goes to stderr. Exit codes: 0 ok, 1 the task
//! failed, 2 bad input.

mod cmd;
mod output;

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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => cmd::render::run(&a),
        Command::Dataset(a) => cmd::dataset::run(&a),
        Command::Bench(a) => cmd::bench::run(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("robochop: error: {e:#}");
            ExitCode::from(output::exit_code_for(&e))
        }
    }
}
