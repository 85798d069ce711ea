//! Cost of one `BoardWorld::step` (the plant calls it at 1 kHz, lockstep at
//! 20x real time, arm dynamics included, so it must stay well under 50 us).
//!
//! Cases: ten pieces at rest with the blade away (the common case), the
//! same with the blade lowered among them but touching nothing, and ten
//! pieces with one being pushed. Criterion's report goes to
//! target/criterion; the medians also go to target/bench/board_world.json.

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use robochop_hil::board_world::{BladeState, BoardWorld, FailureModes, WorldConfig};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_shared::cell::BoardGeometry;

fn ten_piece_world() -> BoardWorld {
    let cfg = RandomSceneConfig {
        object_count: (10, 10),
        max_tries_per_object: 2000,
        ..RandomSceneConfig::default()
    };
    // The first seed whose scene holds ten pieces.
    let scene = (0..1000u64)
        .map(|s| SceneSpec::random(s, &cfg))
        .find(|s| s.objects.len() == 10)
        .unwrap_or_default();
    let config = WorldConfig {
        failure_modes: FailureModes::none(),
        ..WorldConfig::default()
    };
    let mut w = BoardWorld::from_scene(&scene, BoardGeometry::default(), config, 1)
        .unwrap_or_else(|e| panic!("scene: {e}"));
    // Let contacts settle so that the world is at rest.
    for _ in 0..200 {
        w.step(0.001, None);
    }
    w
}

fn blade_at(x: f64, y: f64, z: f64, vy: f64) -> BladeState {
    BladeState {
        edge_centre_board_m: [x, y, z],
        yaw_rad: 0.0,
        velocity_board_m_s: [0.0, vy, 0.0],
        length_m: 0.18,
        thickness_m: 0.002,
    }
}

/// Median nanoseconds per call of `f` over `n` timed batches of `batch` calls.
fn median_ns(mut f: impl FnMut(), n: usize, batch: usize) -> f64 {
    let mut v: Vec<f64> = (0..n)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("board_world_step");
    g.measurement_time(Duration::from_secs(3));

    let mut rest = ten_piece_world();
    g.bench_function("10_pieces_at_rest_no_blade", |b| {
        b.iter(|| rest.step(0.001, None))
    });

    // Blade 5 mm above the board in a corner, away from every piece.
    let mut low = ten_piece_world();
    let corner = blade_at(0.17, 0.245, 0.005, 0.0);
    g.bench_function("10_pieces_blade_low_no_contact", |b| {
        b.iter(|| low.step(0.001, Some(&corner)))
    });

    // One piece pushed by the blade sliding back and forth.
    let mut push = BoardWorld::new(BoardGeometry::default(), WorldConfig::default(), 2);
    for i in 0..10 {
        let food = robochop_shared::food::FoodClass::ALL[i % 3];
        let shape = robochop_hil::produce::PieceShape::whole(
            food,
            robochop_hil::produce::FoodDimensions::nominal_shape(food),
        );
        let x = -0.12 + 0.08 * (i % 4) as f64;
        let y = -0.18 + 0.12 * (i / 4) as f64;
        push.add_piece(shape, [x, y, 0.0]);
    }
    let mut t = 0.0f64;
    g.bench_function("10_pieces_one_pushed", |b| {
        b.iter(|| {
            t += 0.001;
            let y = -0.23 + 0.02 * (t * 2.0).sin();
            push.step(
                0.001,
                Some(&blade_at(-0.12, y, 0.01, 0.04 * (t * 2.0).cos())),
            )
        })
    });
    g.finish();

    // Our own medians for the JSON figure file.
    let mut rest = ten_piece_world();
    let pieces = rest.pieces().len();
    let rest_ns = median_ns(|| drop(rest.step(0.001, None)), 51, 2000);
    let mut low = ten_piece_world();
    let low_ns = median_ns(|| drop(low.step(0.001, Some(&corner))), 51, 2000);
    let mut t = 0.0f64;
    let push_ns = median_ns(
        || {
            t += 0.001;
            let y = -0.23 + 0.02 * (t * 2.0).sin();
            drop(push.step(
                0.001,
                Some(&blade_at(-0.12, y, 0.01, 0.04 * (t * 2.0).cos())),
            ));
        },
        51,
        200,
    );
    let json = serde_json::json!({
        "bench": "board_world",
        "unit": "ns_per_step",
        "pieces": pieces,
        "median_10_pieces_at_rest_no_blade_ns": rest_ns,
        "median_10_pieces_blade_low_no_contact_ns": low_ns,
        "median_10_pieces_one_pushed_ns": push_ns,
        "budget_ns": 50_000,
    });
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench");
    if std::fs::create_dir_all(&dir).is_ok() {
        let path = dir.join("board_world.json");
        match std::fs::write(&path, format!("{json}\n")) {
            Ok(()) => eprintln!("wrote {}: {json}", path.display()),
            Err(e) => eprintln!("cannot write {}: {e}", path.display()),
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
