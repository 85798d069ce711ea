//! `robochop bench plant`: how fast the plant model runs in lockstep, and
//! how fast its camera renders.
//!
//! * Lockstep: the control core and the plant stepped together in simulated
//!   time (1 ms cycles, a scene of 10 objects), once with the arm holding
//!   its pose and once moving back and forth over the board (the path of
//!   `bench loop`). Each cycle's controller time and plant time are
//!   recorded; the real-time factor is simulated time over wall time, for
//!   the plant alone and for the whole lockstep loop.
//! * Render: 640x480 frames of the same scene from the observe pose, one
//!   thread (the renderer is single-threaded), frames per second.
//!
//! Every phase runs for `--seconds` of wall clock.

use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};
use hdrhistogram::Histogram;
use robochop_hil::camera::{Renderer, Variation};
use robochop_hil::lockstep::LockstepBackend;
use robochop_hil::loop_bench::BackAndForth;
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_rt::backend::RobotBackend;
use robochop_rt::config::ControllerConfig;
use robochop_rt::control_core::{ControlCore, CycleEvent};
use robochop_rt::control_cycle::control_cycle;
use robochop_rt::rt::monotonic_ns;
use robochop_rt::trajectory::{CartesianPlanner, SetpointBuffer};
use robochop_shared::cell::default_observe_flange_pose_base;
use robochop_shared::limits::CONTROL_PERIOD_S;
use serde::Serialize;

use crate::plots::{self, Panel, Series};

/// Percentiles of a per-cycle or per-frame time, microseconds.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct TimeStats {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
}

impl TimeStats {
    fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Self {
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            mean_us: h.mean() / 1000.0,
        }
    }
}

/// One lockstep phase.
#[derive(Debug, Clone, Serialize)]
pub struct LockstepFigures {
    /// What the arm did.
    pub what: String,
    /// 1 ms cycles run.
    pub cycles: u64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall-clock time of the loop, s.
    pub wall_s: f64,
    /// The plant's step per cycle (arm dynamics + board world).
    pub plant_cycle_us: TimeStats,
    /// The control core per cycle (model, impedance law, guards, limits).
    pub controller_cycle_us: TimeStats,
    /// Simulated time over the plant's own time.
    pub plant_real_time_factor: f64,
    /// Simulated time over the loop's wall time (controller + plant).
    pub lockstep_real_time_factor: f64,
    /// Path segments finished (moving only).
    pub segments_done: u64,
}

/// The render phase.
#[derive(Debug, Clone, Serialize)]
pub struct RenderFigures {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Pieces in the scene.
    pub pieces: usize,
    /// Threads used.
    pub threads: usize,
    /// Frames rendered (after warm-up).
    pub frames: u64,
    /// Frame time.
    pub frame_us: TimeStats,
    /// 1 / median frame time.
    pub fps: f64,
    /// Frames over wall time.
    pub mean_fps: f64,
}

/// The whole report (`target/bench/plant.json`).
#[derive(Debug, Clone, Serialize)]
pub struct PlantReport {
    /// "plant".
    pub bench: &'static str,
    /// Wall-clock seconds per phase.
    pub seconds_per_phase: f64,
    /// Objects on the board.
    pub objects: usize,
    /// Arm holding its pose.
    pub holding: LockstepFigures,
    /// Arm moving over the board.
    pub moving: LockstepFigures,
    /// Camera renders.
    pub render: RenderFigures,
    /// CPUs available and the load average at the end.
    pub machine: super::bench_ipc::Machine,
}

fn new_histogram() -> Histogram<u64> {
    // Constant, valid bounds: 1 ns .. 100 s at 3 significant digits.
    Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("constant histogram bounds are valid")
}

/// The benchmark scene: 10 objects, the one `hil-tests`' plant benchmark uses.
pub fn ten_object_scene() -> SceneSpec {
    let config = RandomSceneConfig {
        object_count: (10, 10),
        ..RandomSceneConfig::default()
    };
    SceneSpec::random(7, &config)
}

struct Phase {
    figures: LockstepFigures,
    plant: Histogram<u64>,
    controller: Histogram<u64>,
}

fn lockstep(scene: &SceneSpec, moving: bool, seconds: f64) -> Result<Phase> {
    let config = ControllerConfig::default();
    let plant = Plant::new(PlantConfig::default(), scene).map_err(|e| anyhow!("plant: {e}"))?;
    let mut core = ControlCore::new(config.model(), &config.control, config.posture());
    let mut segments = None;
    if moving {
        // There and back over the board near the observe height, as in
        // `bench loop`: free motion, no contact.
        let ctx = config.skill_context();
        let start = plant.arm().o_t_ee();
        let a = ctx.blade_pose([-0.08, -0.12], 0.25, 0.0);
        let b = ctx.blade_pose([0.08, 0.12], 0.15, 0.8);
        let mut planner = CartesianPlanner::new();
        let mut plan = |from, to| -> Result<SetpointBuffer> {
            let mut buf = SetpointBuffer::new();
            planner
                .plan_into(from, to, &ctx.config.free_limits, &mut buf)
                .map_err(|e| anyhow!("planning the path: {e}"))?;
            Ok(buf)
        };
        let to_a = plan(&start, &a)?;
        segments = Some(BackAndForth::new(plan(&a, &b)?, plan(&b, &a)?));
        core.start_follow(to_a, false)
            .map_err(|_| anyhow!("the control core refused the first segment"))?;
    }
    let mut backend = LockstepBackend::new(plant);
    let mut plant_h = new_histogram();
    let mut ctrl_h = new_histogram();
    let mut cycles = 0u64;
    let budget = Duration::from_secs_f64(seconds);
    let t_start = Instant::now();
    while t_start.elapsed() < budget {
        // Check the clock every 100 cycles only: elapsed() is cheap, but
        // the loop is what is being measured.
        for _ in 0..100 {
            let t0 = monotonic_ns();
            let event = control_cycle(&mut backend, &mut core)
                .map(|c| c.event)
                .unwrap_or(CycleEvent::None);
            if let (CycleEvent::SegmentDone(_), Some(s)) = (event, segments.as_mut()) {
                s.next(&mut core);
            }
            let t1 = monotonic_ns();
            let _ = backend.wait_next_cycle();
            let t2 = monotonic_ns();
            ctrl_h.saturating_record((t1 - t0).max(1));
            plant_h.saturating_record((t2 - t1).max(1));
            cycles += 1;
        }
    }
    let segments = segments.map_or(0, |s| s.segments_done);
    let wall_s = t_start.elapsed().as_secs_f64();
    let simulated_s = cycles as f64 * CONTROL_PERIOD_S;
    let plant_s = plant_h.mean() * plant_h.len() as f64 * 1e-9;
    Ok(Phase {
        figures: LockstepFigures {
            what: if moving {
                "arm moving back and forth over the board (Ruckig path, impedance control)".into()
            } else {
                "arm holding its pose".into()
            },
            cycles,
            simulated_s,
            wall_s,
            plant_cycle_us: TimeStats::of(&plant_h),
            controller_cycle_us: TimeStats::of(&ctrl_h),
            plant_real_time_factor: if plant_s > 0.0 {
                simulated_s / plant_s
            } else {
                0.0
            },
            lockstep_real_time_factor: if wall_s > 0.0 {
                simulated_s / wall_s
            } else {
                0.0
            },
            segments_done: segments,
        },
        plant: plant_h,
        controller: ctrl_h,
    })
}

fn render(scene: &SceneSpec, seconds: f64) -> Result<(RenderFigures, Histogram<u64>)> {
    let plant = Plant::new(PlantConfig::default(), scene).map_err(|e| anyhow!("plant: {e}"))?;
    let cfg = plant.config();
    let k = cfg.cell.camera.intrinsics;
    let board_t_camera = cfg
        .cell
        .camera
        .board_t_camera(&cfg.cell.board, &default_observe_flange_pose_base());
    let render_scene = plant.render_scene();
    let variation = Variation::default();
    let mut renderer = Renderer::new();
    // Warm-up: the first frames allocate the renderer's buffers.
    for _ in 0..3 {
        std::hint::black_box(
            renderer
                .render(&render_scene, &board_t_camera, &k, &variation)
                .rgb[0],
        );
    }
    let mut h = new_histogram();
    let budget = Duration::from_secs_f64(seconds);
    let t_start = Instant::now();
    let mut frames = 0u64;
    // At least 5 frames, so a short run still has a median.
    while frames < 5 || t_start.elapsed() < budget {
        let t0 = monotonic_ns();
        std::hint::black_box(
            renderer
                .render(&render_scene, &board_t_camera, &k, &variation)
                .rgb[0],
        );
        h.saturating_record((monotonic_ns() - t0).max(1));
        frames += 1;
    }
    let wall_s = t_start.elapsed().as_secs_f64();
    let stats = TimeStats::of(&h);
    Ok((
        RenderFigures {
            width: k.width,
            height: k.height,
            pieces: render_scene.pieces.len(),
            threads: 1,
            frames,
            frame_us: stats,
            fps: if stats.p50_us > 0.0 {
                1e6 / stats.p50_us
            } else {
                0.0
            },
            mean_fps: frames as f64 / wall_s,
        },
        h,
    ))
}

/// Runs the benchmark; each phase takes `seconds` of wall clock.
pub fn run(seconds: f64) -> Result<(PlantReport, Vec<Panel>)> {
    let scene = ten_object_scene();
    eprintln!("bench plant: lockstep, arm holding ({seconds} s)");
    let holding = lockstep(&scene, false, seconds)?;
    eprintln!("bench plant: lockstep, arm moving ({seconds} s)");
    let moving = lockstep(&scene, true, seconds)?;
    eprintln!("bench plant: rendering 640x480 on one thread ({seconds} s)");
    let (render_fig, render_h) = render(&scene, seconds)?;
    let report = PlantReport {
        bench: "plant",
        seconds_per_phase: seconds,
        objects: scene.objects.len(),
        holding: holding.figures.clone(),
        moving: moving.figures.clone(),
        render: render_fig,
        machine: super::bench_ipc::Machine {
            cpus: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            load_average: super::bench_ipc::load_average(),
            receiver_cpu: None,
            sender_cpu: None,
        },
    };
    let dist = |name: &str, h: &Histogram<u64>| Series {
        name: name.into(),
        points: plots::latency_distribution(h, 20),
    };
    let frame_ms: Vec<(f64, f64)> = plots::latency_distribution(&render_h, 40)
        .into_iter()
        .map(|(us, share)| (us / 1000.0, share))
        .collect();
    let panels = vec![
        Panel::Bars {
            title: format!(
                "Lockstep real-time factor, 1 ms cycles, {} objects (simulated time / wall time)",
                report.objects
            ),
            y_label: "real-time factor (log scale)".into(),
            categories: vec!["arm holding".into(), "arm moving".into()],
            series: vec![
                (
                    "plant alone".into(),
                    vec![
                        report.holding.plant_real_time_factor,
                        report.moving.plant_real_time_factor,
                    ],
                ),
                (
                    "controller + plant".into(),
                    vec![
                        report.holding.lockstep_real_time_factor,
                        report.moving.lockstep_real_time_factor,
                    ],
                ),
            ],
        },
        Panel::Lines {
            title: "Time per 1 ms cycle".into(),
            x_label: "time per cycle (us, log scale)".into(),
            y_label: "share of cycles (%)".into(),
            log_x: true,
            series: vec![
                dist("plant, arm holding", &holding.plant),
                dist("plant, arm moving", &moving.plant),
                dist("controller, arm holding", &holding.controller),
                dist("controller, arm moving", &moving.controller),
            ],
        },
        Panel::Lines {
            title: format!(
                "Render {}x{}, {} pieces, one thread: median {:.1} ms ({:.1} fps)",
                report.render.width,
                report.render.height,
                report.render.pieces,
                report.render.frame_us.p50_us / 1000.0,
                report.render.fps
            ),
            x_label: "frame time (ms, log scale)".into(),
            y_label: "share of frames (%)".into(),
            log_x: true,
            series: vec![Series {
                name: "frame time".into(),
                points: frame_ms,
            }],
        },
    ];
    Ok((report, panels))
}
