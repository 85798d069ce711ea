//! Control-law compute per cycle (model update, impedance law, guards,
//! torque limits, setpoint sample) and Ruckig planning time per segment.
//! Figures go to `target/bench/control.json`.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::SceneSpec;
use robochop_rt::config::ControllerConfig;
use robochop_rt::control_core::ControlCore;
use robochop_rt::trajectory::{CartesianPlanner, SetpointBuffer};
use robochop_shared::bench_files;

/// A core following a long segment, and a recorded stream of robot states
/// from the plant along it (so the bench measures the controller alone).
fn setup() -> (
    ControlCore,
    Vec<robochop_shared::messages::RobotState>,
    SetpointBuffer,
) {
    let config = ControllerConfig::default();
    let ctx = config.skill_context();
    let mut plant = match Plant::new(PlantConfig::default(), &SceneSpec::default()) {
        Ok(p) => p,
        Err(e) => panic!("bench plant: {e}"),
    };
    let mut core = ControlCore::new(config.model(), &config.control, config.posture());
    let mut planner = CartesianPlanner::new();
    let mut buf = SetpointBuffer::new();
    let from = plant.arm().o_t_ee();
    let to = ctx.blade_pose([0.1, -0.1], 0.1, 1.0);
    if let Err(e) = planner.plan_into(&from, &to, &config.skills.free_limits, &mut buf) {
        panic!("bench segment: {e}");
    }
    let spare = buf.clone();
    let _ = core.start_follow(buf, false);
    let mut states = Vec::with_capacity(spare.len());
    for _ in 0..spare.len() {
        let s = plant.state();
        let (cmd, _) = core.cycle(&s);
        states.push(s);
        plant.step(Some(&cmd));
    }
    let core = ControlCore::new(config.model(), &config.control, config.posture());
    (core, states, spare)
}

fn bench(c: &mut Criterion) {
    let (mut core, states, buf) = setup();
    let _ = core.start_follow(buf.clone(), false);
    let mut i = 0;
    c.bench_function("control_cycle", |b| {
        b.iter(|| {
            let s = &states[i % states.len()];
            i += 1;
            if core.idle() {
                let _ = core.start_follow(buf.clone(), false);
            }
            black_box(core.cycle(s));
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).sample_size(50);
    targets = bench
}

/// Percentiles of every single cycle's compute time (criterion reports
/// batch means; the tail needs single samples).
fn cycle_tail_us() -> serde_json::Value {
    let (mut core, states, buf) = setup();
    let mut samples = Vec::with_capacity(50_000);
    for k in 0..50_000 {
        if core.idle() {
            let _ = core.start_follow(buf.clone(), false);
        }
        let s = &states[k % states.len()];
        let t = Instant::now();
        black_box(core.cycle(s));
        samples.push(t.elapsed().as_secs_f64() * 1e6);
    }
    percentiles(&mut samples)
}

fn percentiles(v: &mut [f64]) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    serde_json::json!({ "p50": at(0.5), "p99": at(0.99), "p999": at(0.999), "max": v[v.len() - 1], "samples": v.len() })
}

/// Ruckig planning of typical skill segments: 4 synchronised DoF, sampled
/// into a 1 kHz buffer (what the supervisor does at each segment start).
fn planning_us() -> serde_json::Value {
    let config = ControllerConfig::default();
    let ctx = config.skill_context();
    let mut planner = CartesianPlanner::new();
    let mut buf = SetpointBuffer::new();
    let mut solve = Vec::new();
    let mut durations = Vec::new();
    for k in 0..400 {
        let a = ctx.blade_pose([-0.1 + 0.0005 * k as f64, 0.05], 0.15, 0.1 * (k % 7) as f64);
        let b = ctx.blade_pose(
            [0.08, -0.1 + 0.0004 * k as f64],
            0.05 + 0.0002 * k as f64,
            -0.2 * (k % 5) as f64,
        );
        let t = Instant::now();
        let d = planner.plan_into(&a, &b, &config.skills.free_limits, &mut buf);
        solve.push(t.elapsed().as_secs_f64() * 1e6);
        if let Ok(d) = d {
            durations.push(d);
        }
    }
    let mean_duration = durations.iter().sum::<f64>() / durations.len().max(1) as f64;
    serde_json::json!({
        "plan_and_sample_us": percentiles(&mut solve),
        "segments": solve.len(),
        "mean_segment_duration_s": mean_duration,
        "dof": 4,
    })
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let target = bench_files::target_dir(env!("CARGO_MANIFEST_DIR"));
    let median_ns = bench_files::criterion_median_ns(&target, "control_cycle");
    let out = serde_json::json!({
        "benchmark": "control",
        "control_cycle_criterion_median_us": median_ns.map(|ns| ns / 1000.0),
        "control_cycle_single_samples_us": cycle_tail_us(),
        "goal": "median under 10 us, p99.9 under 30 us",
        "ruckig_planning": planning_us(),
    });
    if let Err(e) = bench_files::write(&target, "control", &out) {
        eprintln!("{e}");
    }
}
