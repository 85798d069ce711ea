//! `robochop bench ...`: benchmarks that write their figures to files.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Subcommand};
use robochop_rt::loop_bench::{self, LoopBenchOptions};
use robochop_rt::rt::RealtimeConfig;

use crate::output::{BadInput, bench_dir, print_json, write_json};

/// Arguments of `robochop bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchKind,
}

#[derive(Debug, Subcommand)]
enum BenchKind {
    /// The 1 kHz control loop against the plant in-process: wake-up latency
    /// and compute time.
    Loop {
        /// Wall-clock duration, seconds.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Run a CPU and memory load beside the loop (one thread per core).
        #[arg(long)]
        load: bool,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
}

/// Run a benchmark.
pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    match &args.what {
        BenchKind::Loop {
            seconds,
            load,
            json,
        } => {
            if !(seconds.is_finite() && *seconds > 0.0) {
                return Err(
                    BadInput(format!("--seconds {seconds} must be a positive number")).into(),
                );
            }
            let cores = std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1);
            let options = LoopBenchOptions {
                seconds: *seconds,
                load_threads: if *load { cores } else { 0 },
                load_memory_bytes: if *load { 256 * 1024 * 1024 } else { 0 },
                realtime: RealtimeConfig::default(),
            };
            eprintln!(
                "bench loop: {seconds} s at 1 kHz against the in-process plant{}",
                if *load {
                    format!(", with {} load threads beside it", options.load_threads)
                } else {
                    String::new()
                }
            );
            let report = loop_bench::run(&options)?;
            for w in &report.warnings {
                eprintln!("warning: {w}");
            }
            eprintln!(
                "cycles {}  overruns {}  wake-up p50/p99/p99.9/max {:.1}/{:.1}/{:.1}/{:.1} us  compute p50/p99/p99.9/max {:.1}/{:.1}/{:.1}/{:.1} us",
                report.cycles,
                report.overruns,
                report.wakeup_latency_us.p50,
                report.wakeup_latency_us.p99,
                report.wakeup_latency_us.p999,
                report.wakeup_latency_us.max,
                report.compute_us.p50,
                report.compute_us.p99,
                report.compute_us.p999,
                report.compute_us.max,
            );
            let file = bench_dir()?.join(if *load {
                "loop_load.json"
            } else {
                "loop_idle.json"
            });
            write_json(&file, &report)?;
            eprintln!("wrote {}", file.display());
            if *json {
                print_json(&report)?;
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
