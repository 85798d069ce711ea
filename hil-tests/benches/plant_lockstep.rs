//! Lockstep plant speed: one 1 ms cycle of the arm (4 substeps of forward
//! dynamics) and the board world with 10 pieces, arm holding still, and the
//! real-time factor that follows. Figures go to `target/bench/plant_lockstep.json`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_shared::bench_files;
use robochop_shared::messages::TorqueCommand;

fn ten_object_scene() -> SceneSpec {
    let config = RandomSceneConfig {
        object_count: (10, 10),
        ..RandomSceneConfig::default()
    };
    SceneSpec::random(7, &config)
}

fn bench(c: &mut Criterion) {
    let scene = ten_object_scene();
    let mut plant = match Plant::new(PlantConfig::default(), &scene) {
        Ok(p) => p,
        Err(e) => panic!("bench scene: {e}"),
    };
    let mut seq = 0;
    c.bench_function("plant_lockstep_cycle", |b| {
        b.iter(|| {
            seq += 1;
            black_box(plant.step(Some(&TorqueCommand::new([0.0; 7], seq))));
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).sample_size(40);
    targets = bench
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let target = bench_files::target_dir(env!("CARGO_MANIFEST_DIR"));
    let median_ns = bench_files::criterion_median_ns(&target, "plant_lockstep_cycle");
    let out = serde_json::json!({
        "benchmark": "plant_lockstep",
        "what": "one 1 ms plant cycle: arm forward dynamics (4 substeps) + board world, 10 objects, one core",
        "objects": ten_object_scene().objects.len(),
        "median_cycle_us": median_ns.map(|ns| ns / 1000.0),
        "real_time_factor": median_ns.map(|ns| 1.0e6 / ns),
        "goal_real_time_factor": 20.0,
    });
    if let Err(e) = bench_files::write(&target, "plant_lockstep", &out) {
        eprintln!("{e}");
    }
}
