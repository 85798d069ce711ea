//! Lockstep plant speed: one 1 ms cycle of the arm (4 substeps of forward
//! dynamics) and the board world with 10 pieces, arm holding still, and the
//! real-time factor that follows. Figures go to `target/bench/plant_lockstep.json`.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group};
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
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

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("target")
        })
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let path = target_dir()
        .join("criterion")
        .join("plant_lockstep_cycle")
        .join("new")
        .join("estimates.json");
    let median_ns = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["median"]["point_estimate"].as_f64());
    let out = serde_json::json!({
        "benchmark": "plant_lockstep",
        "what": "one 1 ms plant cycle: arm forward dynamics (4 substeps) + board world, 10 objects, one core",
        "objects": ten_object_scene().objects.len(),
        "median_cycle_us": median_ns.map(|ns| ns / 1000.0),
        "real_time_factor": median_ns.map(|ns| 1.0e6 / ns),
        "goal_real_time_factor": 20.0,
    });
    let dir = target_dir().join("bench");
    if std::fs::create_dir_all(&dir).is_ok() {
        let file = dir.join("plant_lockstep.json");
        match std::fs::write(&file, format!("{out:#}\n")) {
            Ok(()) => eprintln!("wrote {}", file.display()),
            Err(e) => eprintln!("could not write {}: {e}", file.display()),
        }
    }
}
