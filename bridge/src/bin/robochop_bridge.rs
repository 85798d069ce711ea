//! `robochop-bridge`: one host's end of the link between the robot PC and
//! a vision PC. See the crate's documentation and `docs/deploying.md`.
//!
//! ```text
//! robot PC:  robochop-bridge --side robot  --endpoint tcp/192.168.1.20:7447
//! vision PC: robochop-bridge --side vision --endpoint tcp/192.168.1.20:7447
//! ```

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use robochop_bridge::link::{DEFAULT_ENDPOINT, DEFAULT_LEASE};
use robochop_bridge::{Bridge, BridgeConfig, BridgeError, Endpoint, LinkChange};
use robochop_shared::messages::{BridgeHealth, BridgeSide};
use robochop_shared::services::DEFAULT_INSTANCE;

/// Which host this bridge stands on.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum Side {
    /// The robot PC (plant-sim or the arm, rt-controller): listens.
    Robot,
    /// The vision PC (vision-host): connects to the robot PC.
    Vision,
}

/// Forwards camera frames robot -> vision and detections vision -> robot
/// between this host's iceoryx2 and the other host's bridge, over Zenoh.
#[derive(Debug, Parser)]
#[command(name = "robochop-bridge", version)]
struct Args {
    /// Which host this is: the robot side listens on the endpoint, the
    /// vision side connects to it.
    #[arg(long, value_enum)]
    side: Side,
    /// The robot PC's address, tcp/<ip>:<port>.
    #[arg(long, default_value = DEFAULT_ENDPOINT)]
    endpoint: String,
    /// This host's iceoryx2 instance.
    #[arg(long, default_value = DEFAULT_INSTANCE)]
    instance: String,
    /// A peer silent this long is taken as gone, ms (100 to 60000).
    #[arg(long, default_value_t = DEFAULT_LEASE.as_millis() as u64)]
    lease_ms: u64,
    /// Seconds between status lines on stderr (0: none).
    #[arg(long, default_value_t = 10.0)]
    status_every_s: f64,
    /// Print the final counters as JSON on stdout at exit.
    #[arg(long)]
    json: bool,
}

fn status_line(h: &BridgeHealth) -> String {
    format!(
        "link {} ({} peer{}): out {}, in {}, duplicates {}, invalid {}, lost {}, link losses {}",
        if h.link_up() { "up" } else { "down" },
        h.peers,
        if h.peers == 1 { "" } else { "s" },
        h.forwarded_out,
        h.forwarded_in,
        h.duplicates,
        h.invalid,
        h.lost,
        h.link_losses
    )
}

fn run(args: &Args) -> Result<BridgeHealth> {
    if !(100..=60_000).contains(&args.lease_ms) {
        anyhow::bail!("--lease-ms {}: must be 100 to 60000 ms", args.lease_ms);
    }
    if !(args.status_every_s.is_finite() && args.status_every_s >= 0.0) {
        anyhow::bail!(
            "--status-every-s {}: must be 0 or more",
            args.status_every_s
        );
    }
    let endpoint: Endpoint = args.endpoint.parse()?;
    let side = match args.side {
        Side::Robot => BridgeSide::Robot,
        Side::Vision => BridgeSide::Vision,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("signal handler")?;
    }
    let mut bridge = Bridge::open(&BridgeConfig {
        side,
        instance: args.instance.clone(),
        endpoint,
        lease: Duration::from_millis(args.lease_ms),
    })?;
    eprintln!(
        "robochop-bridge: {} side, instance {}, {} {endpoint}",
        match side {
            BridgeSide::Robot => "robot",
            BridgeSide::Vision => "vision",
        },
        args.instance,
        match side {
            BridgeSide::Robot => "listening on",
            BridgeSide::Vision => "connecting to",
        }
    );
    let tick = if args.status_every_s > 0.0 {
        Duration::from_secs_f64(args.status_every_s)
    } else {
        Duration::MAX
    };
    bridge.run(
        &stop,
        tick,
        |change, h| match change {
            LinkChange::Up => eprintln!("robochop-bridge: link up, {} peer(s)", h.peers),
            LinkChange::Down => eprintln!(
                "robochop-bridge: link down (no peer within the {} ms lease); nothing is forwarded until it is back",
                args.lease_ms
            ),
        },
        |h| eprintln!("robochop-bridge: {}", status_line(h)),
    )?;
    let h = bridge.health();
    eprintln!("robochop-bridge: stopping; {}", status_line(&h));
    Ok(h)
}

fn main() -> ExitCode {
    robochop_shared::logging::init();
    let args = Args::parse();
    match run(&args) {
        Ok(h) => {
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({
                        "forwarded_out": h.forwarded_out,
                        "forwarded_in": h.forwarded_in,
                        "duplicates": h.duplicates,
                        "invalid": h.invalid,
                        "lost": h.lost,
                        "link_losses": h.link_losses,
                        "uptime_s": h.uptime_s,
                    })
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("robochop-bridge: {e:#}");
            // Bad input (endpoint, instance, options) is 2, as for the
            // other binaries.
            let bad_input = e
                .downcast_ref::<BridgeError>()
                .is_some_and(|b| matches!(b, BridgeError::Endpoint { .. } | BridgeError::Owner(_)))
                || e.to_string().starts_with("--");
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}
