//! `rt-controller`: the real-time controller process. A 1 kHz control
//! thread (Cartesian impedance on the blade, skills, guards) and a
//! supervisor thread that takes skill requests, over iceoryx2.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use clap::Parser;
use robochop_rt::config::{BackendConfig, ControllerConfig};
use robochop_rt::supervisor;

/// The RoboChop real-time controller.
#[derive(Debug, Parser)]
#[command(name = "rt-controller", version, about)]
struct Args {
    /// Configuration file (TOML): gains, limits, poses, real-time settings,
    /// backend. Without it the built-in defaults are used.
    #[arg(long)]
    config: Option<PathBuf>,
    /// iceoryx2 instance to use (overrides the config's backend instance).
    #[arg(long)]
    instance: Option<String>,
    /// Cycles without robot state before the arm is stopped (overrides the
    /// config; the robot's rule is 20).
    #[arg(long)]
    state_timeout_cycles: Option<u64>,
    /// Print the configuration in effect (TOML) and exit.
    #[arg(long)]
    print_config: bool,
    /// Print the run summary as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rt-controller: error: {e:#}");
            let bad_input = e
                .chain()
                .any(|c| c.is::<robochop_rt::config::ConfigError>());
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

fn run(args: &Args) -> anyhow::Result<()> {
    let mut config = match &args.config {
        Some(p) => ControllerConfig::from_file(p)?,
        None => ControllerConfig::default(),
    };
    if let Some(n) = args.state_timeout_cycles {
        config.state_timeout_cycles = n;
    }
    if args.print_config {
        print!(
            "{}",
            toml::to_string(&config).context("serialising the configuration")?
        );
        return Ok(());
    }
    let instance = match (&args.instance, &config.backend) {
        (Some(i), _) => i.clone(),
        (None, BackendConfig::PlantSim { instance }) => instance.clone(),
        (None, BackendConfig::Lockstep) => anyhow::bail!(
            "backend \"lockstep\" runs the plant in-process and is for `robochop demo --lockstep` and the tests; the rt-controller process needs backend kind = \"plant-sim\""
        ),
    };
    if !robochop_shared::services::valid_instance(&instance) {
        anyhow::bail!("instance {instance:?}: use 1-64 characters of A-Z, a-z, 0-9, '_' or '-'");
    }
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    let summary = supervisor::run(&config, &instance, &stop)?;
    eprintln!(
        "rt-controller: {} cycles, {} overruns, {} skills done, {} failed; blade lifted at shutdown: {}",
        summary.cycles,
        summary.overruns,
        summary.skills_done,
        summary.skills_failed,
        summary.lifted_at_shutdown
    );
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    }
    Ok(())
}
