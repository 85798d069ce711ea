//! `robochop bench fci`: the robot link's round trip, state sent to its
//! command back, over FCI (the Franka backend against the plant as a
//! Franka robot, UDP on loopback) beside iceoryx2, in one run
//! (`robochop_hil::link_bench` says how it measures).

use std::process::ExitCode;

use anyhow::Result;
use robochop_hil::link_bench::{self, LinkBenchOptions, LinkBenchReport, LinkFigures};
use robochop_hil::loop_bench::Percentiles;

use super::bench::finish;
use crate::plots::Panel;

/// Runs the seven phases of `seconds` each and writes `fci.json` and
/// `fci.png` under the bench folder.
pub fn run(seconds: f64, json: bool) -> Result<ExitCode> {
    eprintln!(
        "bench fci: seven phases of {seconds} s at 1 kHz (FCI and iceoryx2, with the control thread and the link alone; bare UDP)"
    );
    let report = link_bench::run(
        &LinkBenchOptions {
            seconds_per_phase: seconds,
        },
        |phase| eprintln!("  phase {phase} ..."),
    )?;
    for (name, f) in phases(&report) {
        eprintln!(
            "{name:<24} round trip p50/p99/p99.9/max {:.1}/{:.1}/{:.1}/{:.1} us  {} states, {} unanswered",
            f.round_trip_us.p50,
            f.round_trip_us.p99,
            f.round_trip_us.p999,
            f.round_trip_us.max,
            f.states,
            f.unanswered
        );
    }
    eprintln!(
        "the FCI path adds {:.1} us p99 to a cycle, {:.1} us with busy_poll (goal: under {:.0} us)",
        report.fci_added_p99_us, report.fci_added_p99_us_busy_poll, report.goal_fci_added_p99_us
    );
    finish(
        "fci",
        &format!(
            "Robot link round trip on loopback, {seconds} s per phase: the FCI path adds {:.1} us p99",
            report.fci_added_p99_us
        ),
        &report,
        &panels(&report),
        json,
    )
}

fn phases(r: &LinkBenchReport) -> [(&'static str, &LinkFigures); 7] {
    [
        ("fci", &r.fci),
        ("fci_busy_poll", &r.fci_busy_poll),
        ("iceoryx2", &r.iceoryx2),
        ("fci_link_only", &r.fci_link_only),
        ("fci_link_only_busy_poll", &r.fci_link_only_busy_poll),
        ("iceoryx2_link_only", &r.iceoryx2_link_only),
        ("udp_floor", &r.udp_floor),
    ]
}

fn panels(r: &LinkBenchReport) -> Vec<Panel> {
    let p = |x: &Percentiles| vec![x.p50, x.p99, x.p999, x.max];
    vec![Panel::Bars {
        title: "State sent to command received, as the robot times it".into(),
        y_label: "microseconds (log scale)".into(),
        categories: vec!["p50".into(), "p99".into(), "p99.9".into(), "max".into()],
        series: phases(r)
            .into_iter()
            .map(|(name, f)| (name.replace('_', " "), p(&f.round_trip_us)))
            .collect(),
    }]
}
