//! Wrist-camera frame time: 640x480, ten pieces (whole and cut apples,
//! cucumbers, carrots), the default observe pose, one thread.
//!
//! Besides criterion's own report, writes the median frame time and frame
//! rate of a plain timed loop to `target/bench/render.json` for the
//! `robochop bench` harness (figures go to files, never into test asserts).

use std::time::Instant;

use nalgebra::Isometry3;

use criterion::{Criterion, criterion_group};
use robochop_hil::camera::{RenderPiece, RenderScene, Renderer, Variation};
use robochop_hil::produce::{FoodDimensions, fraction_piece};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::{PinholeIntrinsics, WristCamera, default_observe_flange_pose_base};
use robochop_shared::food::FoodClass;

fn scene() -> RenderScene {
    use FoodClass::*;
    let spec: [(FoodClass, f64, [f64; 3]); 10] = [
        (Apple, 1.0, [0.06, 0.10, 0.3]),
        (Apple, 1.0, [0.06, 0.178, 1.0]),
        (Cucumber, 1.0, [-0.08, 0.05, 0.2]),
        (Carrot, 1.0, [0.02, -0.12, -0.4]),
        (Apple, 0.5, [-0.10, -0.12, 2.5]),
        (Apple, 0.25, [0.11, -0.03, 0.9]),
        (Cucumber, 0.5, [-0.11, 0.17, 2.9]),
        (Carrot, 0.5, [0.13, -0.17, 1.3]),
        (Cucumber, 0.125, [0.03, 0.0, 0.1]),
        (Carrot, 0.25, [-0.02, -0.05, -0.7]),
    ];
    let pieces = spec
        .iter()
        .enumerate()
        .filter_map(|(i, &(food, fraction, pose_board))| {
            let shape = fraction_piece(food, FoodDimensions::nominal_shape(food), fraction)?;
            Some(RenderPiece {
                id: i as u32 + 1,
                shape,
                pose_board,
            })
        })
        .collect();
    RenderScene {
        geometry: BoardGeometry::default(),
        pieces,
        others: Vec::new(),
    }
}

fn bench_render(c: &mut Criterion) {
    let scene = scene();
    let board_t_camera =
        WristCamera::default().board_t_camera(&scene.geometry, &default_observe_flange_pose_base());
    let k = PinholeIntrinsics::d415_640x480();
    let var = Variation::default();
    let mut renderer = Renderer::new();
    c.bench_function("render_640x480_10_pieces", |b| {
        b.iter(|| std::hint::black_box(renderer.render(&scene, &board_t_camera, &k, &var).rgb[0]))
    });
}

/// Median and sorted frame times of `frames` renders (after 5 warm-up
/// frames); `pose(i)` gives the camera pose of frame `i`.
fn timed(frames: usize, pose: impl Fn(usize) -> Isometry3<f64>) -> Vec<f64> {
    let scene = scene();
    let k = PinholeIntrinsics::d415_640x480();
    let mut renderer = Renderer::new();
    let mut times_ms = Vec::with_capacity(frames);
    for i in 0..frames + 5 {
        // A new lighting per frame, as the data-set writer does.
        let var = Variation::random(i as u64);
        let board_t_camera = pose(i);
        let t0 = Instant::now();
        std::hint::black_box(renderer.render(&scene, &board_t_camera, &k, &var).rgb[0]);
        if i >= 5 {
            times_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    times_ms.sort_by(f64::total_cmp);
    times_ms
}

/// A plain timed loop: the median is what the JSON reports. The headline
/// figure is the camera parked at the observe pose (how the system takes its
/// pictures); a camera that moves every frame (the data-set writer's
/// jitter) also pays for the background pass, reported beside it.
fn write_json() -> std::io::Result<()> {
    let geometry = BoardGeometry::default();
    let observe =
        WristCamera::default().board_t_camera(&geometry, &default_observe_flange_pose_base());
    let frames = 60;
    let parked = timed(frames, |_| observe);
    let moving = timed(frames, |i| {
        Isometry3::translation(0.0005 * (i % 7) as f64, -0.0004 * (i % 5) as f64, 0.0) * observe
    });
    let median = parked[frames / 2];
    let k = PinholeIntrinsics::d415_640x480();
    let json = serde_json::json!({
        "bench": "render",
        "width": k.width,
        "height": k.height,
        "pieces": scene().pieces.len(),
        "threads": 1,
        "frames": frames,
        "median_frame_ms": median,
        "min_frame_ms": parked[0],
        "p90_frame_ms": parked[frames * 9 / 10],
        "fps": 1e3 / median,
        "moving_camera_median_frame_ms": moving[frames / 2],
        "moving_camera_fps": 1e3 / moving[frames / 2],
    });
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target"))
        });
    let dir = target.join("bench");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("render.json");
    std::fs::write(&path, format!("{json}\n"))?;
    eprintln!(
        "render: median {median:.2} ms/frame ({:.1} fps) parked, {:.2} ms moving; written to {}",
        1e3 / median,
        moving[frames / 2],
        path.display()
    );
    Ok(())
}

criterion_group!(benches, bench_render);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    if let Err(e) = write_json() {
        eprintln!("render bench: cannot write target/bench/render.json: {e}");
        std::process::exit(1);
    }
}
