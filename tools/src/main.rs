//! The `robochop` command: one front door to the RoboChop system.

use clap::Parser;

/// RoboChop-RS: autonomous fruit and vegetable chopping with a Franka Panda.
#[derive(Debug, Parser)]
#[command(name = "robochop", version, about, long_about = None)]
struct Cli {}

fn main() -> anyhow::Result<()> {
    let _cli = Cli::parse();
    eprintln!("robochop: no subcommands are built yet; run `robochop --help`.");
    Ok(())
}
