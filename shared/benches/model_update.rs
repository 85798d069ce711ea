//! Benchmark of one full model update (pose, zero Jacobian, mass, Coriolis,
//! gravity) for random q, dq. Figures go to `target/bench/model_update.json`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::bench_files;
use robochop_shared::limits::{Q_MAX_RAD, Q_MIN_RAD};
use robochop_shared::model::{BladeDimensions, Frame, PandaModel, Tool};

fn samples(n: usize) -> Vec<([f64; 7], [f64; 7])> {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    (0..n)
        .map(|_| {
            let mut q = [0.0; 7];
            let mut dq = [0.0; 7];
            for i in 0..7 {
                q[i] = rng.random_range(Q_MIN_RAD[i]..Q_MAX_RAD[i]);
                dq[i] = rng.random_range(-2.0..2.0);
            }
            (q, dq)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let model = PandaModel::with_tool(Tool::blade(&BladeDimensions::default()));
    let data = samples(256);
    let mut i = 0;
    c.bench_function("model_update_separate_calls", |b| {
        b.iter(|| {
            let (q, dq) = &data[i % data.len()];
            i += 1;
            black_box(model.pose(Frame::EndEffector, q));
            black_box(model.zero_jacobian(Frame::EndEffector, q));
            black_box(model.mass(q));
            black_box(model.coriolis(q, dq));
            black_box(model.gravity(q));
        })
    });
    let mut i = 0;
    c.bench_function("model_update_fused", |b| {
        b.iter(|| {
            let (q, dq) = &data[i % data.len()];
            i += 1;
            black_box(model.update(q, dq));
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).sample_size(60);
    targets = bench
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let target = bench_files::target_dir(env!("CARGO_MANIFEST_DIR"));
    let separate = bench_files::criterion_median_ns(&target, "model_update_separate_calls");
    let fused = bench_files::criterion_median_ns(&target, "model_update_fused");
    let out = serde_json::json!({
        "benchmark": "model_update",
        "what": "pose + zero Jacobian + mass + Coriolis + gravity of the Panda with the blade, random q, dq",
        "median_us_separate_calls": separate.map(|ns| ns / 1000.0),
        "median_us_fused": fused.map(|ns| ns / 1000.0),
        "goal_median_us": 5.0,
    });
    if let Err(e) = bench_files::write(&target, "model_update", &out) {
        eprintln!("{e}");
    }
}
