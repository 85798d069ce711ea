//! `robochop bench loop`: the control loop at 1 kHz wall clock against the
//! plant in-process, with wake-up latency and compute time histograms.
//!
//! The control thread sleeps to absolute deadlines and runs the one control
//! cycle ([`robochop_rt::control_cycle`]) against the lockstep plant: its
//! state in, the control core (model, impedance law, guards, limits,
//! setpoint sample: the "compute" figure), the command out. Then the plant
//! steps, timed apart, as a real robot would do that work on its own
//! computer. The arm follows a
//! back-and-forth path over the board, planned before the loop starts, so
//! the body is the same as during a skill.

use std::time::Duration;

use crate::plant::{Plant, PlantConfig};
use crate::scene::SceneSpec;
use serde::Serialize;

use robochop_rt::backend::RobotBackend;
use robochop_rt::config::ControllerConfig;
use robochop_rt::control_core::{ControlCore, CycleEvent};
use robochop_rt::control_cycle::control_cycle;

use crate::lockstep::LockstepBackend;
use robochop_rt::rt::{
    CycleClock, LatencyStats, LatencySummary, LoadGenerator, PeriodicClock, RealtimeConfig,
    monotonic_ns,
};
use robochop_rt::skills::SkillContext;
use robochop_rt::trajectory::{CartesianPlanner, SetpointBuffer};

/// How to run the benchmark.
#[derive(Debug, Clone)]
pub struct LoopBenchOptions {
    /// Wall-clock duration, seconds.
    pub seconds: f64,
    /// CPU/memory load threads beside the loop (0: idle machine).
    pub load_threads: usize,
    /// Memory the load streams through, bytes.
    pub load_memory_bytes: usize,
    /// Real-time settings of the control thread.
    pub realtime: RealtimeConfig,
}

/// Percentiles in the JSON shape the issue asks for.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Percentiles {
    /// Median, microseconds.
    pub p50: f64,
    /// 99th percentile, microseconds.
    pub p99: f64,
    /// 99.9th percentile, microseconds.
    pub p999: f64,
    /// Largest, microseconds.
    pub max: f64,
}

impl From<LatencySummary> for Percentiles {
    fn from(s: LatencySummary) -> Self {
        Self {
            p50: s.p50_us,
            p99: s.p99_us,
            p999: s.p999_us,
            max: s.max_us,
        }
    }
}

/// Result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct LoopBenchReport {
    /// Loop rate, hertz.
    pub rate_hz: f64,
    /// Wall-clock duration, seconds.
    pub seconds: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines missed (cycles skipped because the previous one overran).
    pub overruns: u64,
    /// Wake-up latency: actual wake time minus the deadline.
    pub wakeup_latency_us: Percentiles,
    /// Control compute per cycle (model + law + guards + limits + setpoint).
    pub compute_us: Percentiles,
    /// The plant's own step per cycle (not part of the controller's budget).
    pub plant_step_us: Percentiles,
    /// Which robot the loop ran against.
    pub backend: String,
    /// Load threads beside the loop.
    pub load_threads: usize,
    /// Memory the load streamed through, MiB.
    pub load_memory_mib: f64,
    /// The kernel is PREEMPT_RT.
    pub preempt_rt: bool,
    /// SCHED_FIFO priority obtained, if any.
    pub fifo_priority: Option<i32>,
    /// Memory locked with mlockall.
    pub memory_locked: bool,
    /// Real-time set-up warnings (ignore mode).
    pub warnings: Vec<String>,
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum LoopBenchError {
    /// Bad option.
    #[error("{0}")]
    Options(String),
    /// The plant or the path could not be set up.
    #[error("set-up: {0}")]
    Setup(String),
    /// The real-time thread could not start.
    #[error(transparent)]
    Realtime(#[from] robochop_rt::rt::RealtimeError),
}

/// Run the benchmark.
pub fn run(options: &LoopBenchOptions) -> Result<LoopBenchReport, LoopBenchError> {
    if !(options.seconds.is_finite() && options.seconds > 0.0 && options.seconds <= 3600.0) {
        return Err(LoopBenchError::Options(format!(
            "--seconds {} must be in (0, 3600]",
            options.seconds
        )));
    }
    let config = ControllerConfig::default();
    let plant = Plant::new(PlantConfig::default(), &SceneSpec::default())
        .map_err(|e| LoopBenchError::Setup(e.to_string()))?;
    let mut core = ControlCore::new(config.model(), &config.control, config.posture());
    // Two segments, there and back, over the board near the observe height.
    let ctx: SkillContext = config.skill_context();
    let start = plant.arm().o_t_ee();
    let a = ctx.blade_pose([-0.08, -0.12], 0.25, 0.0);
    let b = ctx.blade_pose([0.08, 0.12], 0.15, 0.8);
    let mut planner = CartesianPlanner::new();
    let mut plan = |from, to| -> Result<SetpointBuffer, LoopBenchError> {
        let mut buf = SetpointBuffer::new();
        planner
            .plan_into(from, to, &ctx.config.free_limits, &mut buf)
            .map_err(|e| LoopBenchError::Setup(e.to_string()))?;
        Ok(buf)
    };
    let to_a = plan(&start, &a)?;
    let a_to_b = plan(&a, &b)?;
    let b_to_a = plan(&b, &a)?;
    let cycles_wanted = (options.seconds * 1000.0).round() as u64;
    let _load = if options.load_threads > 0 {
        Some(
            LoadGenerator::start(options.load_threads, options.load_memory_bytes)
                .map_err(|e| LoopBenchError::Setup(e.to_string()))?,
        )
    } else {
        None
    };
    let thread =
        robochop_rt::rt::spawn_rt_thread("robochop-bench-loop", &options.realtime, move |rt| {
            let mut backend = LockstepBackend::new(plant);
            let mut stats = LatencyStats::new();
            let mut plant_stats = LatencyStats::new();
            let mut clock = match PeriodicClock::new(Duration::from_millis(1)) {
                Ok(c) => c,
                Err(e) => return Err(e.to_string()),
            };
            let mut segments = BackAndForth::new(a_to_b, b_to_a);
            let _ = core.start_follow(to_a, false);
            for _ in 0..cycles_wanted {
                let timing = clock.wait_next();
                let t0 = monotonic_ns();
                let event = control_cycle(&mut backend, &mut core)
                    .map(|c| c.event)
                    .unwrap_or(CycleEvent::None);
                if let CycleEvent::SegmentDone(_) = event {
                    segments.next(&mut core);
                }
                let t1 = monotonic_ns();
                stats.record_cycle(&timing, t1.saturating_sub(t0));
                // The plant stands for the robot's own computer: timed apart.
                let _ = backend.wait_next_cycle();
                plant_stats.record_compute_ns(monotonic_ns().saturating_sub(t1));
            }
            drop(segments);
            Ok((stats, plant_stats, clock.overruns(), rt))
        })?;
    let (stats, plant_stats, overruns, rt) = thread
        .join()
        .map_err(|e| LoopBenchError::Setup(format!("control thread: {e:?}")))?
        .map_err(LoopBenchError::Setup)?;
    let summary = stats.summary();
    Ok(LoopBenchReport {
        rate_hz: 1000.0,
        seconds: options.seconds,
        cycles: summary.compute.count,
        overruns,
        wakeup_latency_us: summary.wakeup.into(),
        compute_us: summary.compute.into(),
        plant_step_us: plant_stats.compute_summary().into(),
        backend: "plant in-process (stepped in the control thread after each command; its time is reported apart)".into(),
        load_threads: options.load_threads,
        load_memory_mib: options.load_memory_bytes as f64 / (1024.0 * 1024.0),
        preempt_rt: rt.preempt_rt,
        fifo_priority: rt.fifo_priority,
        memory_locked: rt.memory_locked,
        warnings: rt.warnings,
    })
}

/// Segments alternating A->B, B->A, for the loop benchmarks: the core hands
/// each finished buffer back, and it becomes the one after next. The first
/// approach segment is parked, not freed: the control thread never
/// deallocates.
pub struct BackAndForth {
    ring: [Option<SetpointBuffer>; 2],
    next: usize,
    parked: Option<SetpointBuffer>,
    /// Segments finished so far.
    pub segments_done: u64,
}

impl BackAndForth {
    /// The two planned segments, A->B and B->A.
    pub fn new(a_to_b: SetpointBuffer, b_to_a: SetpointBuffer) -> Self {
        Self {
            ring: [Some(a_to_b), Some(b_to_a)],
            next: 0,
            parked: None,
            segments_done: 0,
        }
    }

    /// A segment ended: start the next one and keep the finished buffer.
    pub fn next(&mut self, core: &mut ControlCore) {
        self.segments_done += 1;
        let finished = core.take_returned_buffer();
        if let Some(buf) = self.ring[self.next].take()
            && let Err(back) = core.start_follow(buf, false)
        {
            self.ring[self.next] = Some(back);
        }
        if self.parked.is_none() {
            self.parked = finished;
        } else {
            self.ring[1 - self.next] = finished;
        }
        self.next = 1 - self.next;
    }
}
