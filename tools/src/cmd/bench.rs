//! `robochop bench ...`: benchmarks that write their figures to files.
//!
//! Each writes its JSON and a PNG plot under `target/bench/` (or
//! `$CARGO_TARGET_DIR/bench/`); `--json` also prints the JSON as the last
//! line of stdout. Nothing here judges the figures: goals are reported.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Subcommand};
use robochop_hil::loop_bench::{self, LoopBenchOptions, LoopBenchReport};
use robochop_rt::rt::RealtimeConfig;

use robochop_vision::SegmentMode;

use super::{
    bench_bridge, bench_fci, bench_ipc, bench_plant, bench_soak, bench_vision, bench_vision_real,
};
use crate::output::{BadInput, bench_dir, print_json, write_json};
use crate::plots::{self, Panel};

/// Arguments of `robochop bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchKind,
}

#[derive(Debug, Subcommand)]
enum BenchKind {
    /// The 1 kHz control loop against the plant in-process: wake-up latency
    /// and compute time.
    Loop {
        /// Wall-clock duration, seconds.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        seconds: f64,
        /// Run a CPU and memory load beside the loop (one thread per core).
        #[arg(long)]
        load: bool,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// One-way latency between two processes of a detections message and of
    /// camera frames: iceoryx2 (polled and event-driven), UDP over loopback,
    /// Unix socket.
    Ipc {
        /// Wall-clock seconds per phase (detections at 1 kHz, frames at
        /// 200 Hz; ten phases). Default 2.
        #[arg(long, conflicts_with = "samples", allow_negative_numbers = true)]
        seconds: Option<f64>,
        /// Messages per phase instead of a duration.
        #[arg(long)]
        samples: Option<u64>,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// Lockstep real-time factor of the plant (arm holding and moving, 10
    /// objects) and camera frames per second at 640x480 on one core.
    Plant {
        /// Wall-clock seconds per phase (three phases).
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
        seconds: f64,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// The demo task (three processes, real time) repeated for a wall-clock
    /// duration: success, overruns, wake-up tails and memory per run.
    Soak {
        /// Wall-clock minutes; no run starts after them. Default 30.
        #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
        minutes: f64,
        /// Run a CPU and memory load beside it (one thread per core).
        #[arg(long)]
        load: bool,
        /// Folder for the runs and the report (default: target/bench/soak).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// The robot link's round trip, state to command, over FCI (UDP on
    /// loopback, the Franka backend against the plant as a Franka robot)
    /// beside iceoryx2: with the control thread, and the link alone.
    Fci {
        /// Wall-clock seconds per phase (seven phases).
        #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
        seconds: f64,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// One-way latency of detections and of a 640x480 frame through two
    /// robochop-bridge ends over Zenoh on loopback TCP, beside iceoryx2
    /// alone.
    Bridge {
        /// Wall-clock seconds per phase (four phases, each after a 1 s
        /// warm-up).
        #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
        seconds: f64,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// The arm model's fused update (pose, Jacobian, mass matrix, Coriolis,
    /// gravity) the control cycle runs, timed one call at a time.
    Model {
        /// Calls to time.
        #[arg(long, default_value_t = 200_000)]
        calls: u64,
        /// Print the report as JSON on the last line of stdout.
        #[arg(long)]
        json: bool,
    },
    /// Vision latency per stage (detect, segment, merge) on rendered
    /// 10-object scenes, in the fast and the paper mode.
    Vision(VisionArgs),
    /// Vision accuracy against the plant's ground truth: mask IoU per food,
    /// whole and cut, and exact piece counts, per mode.
    VisionAccuracy(VisionArgs),
    /// The detector on real, labelled photographs (a YOLO-format set such
    /// as the Fruits set in the original authors' repository): AP50 of one
    /// class, false detections on images without it, and the whole
    /// pipeline on a board photograph.
    VisionReal(VisionRealArgs),
}

/// Options of `bench vision-real`.
#[derive(Debug, Args)]
struct VisionRealArgs {
    /// The set's folder, holding `data.yaml` and `<split>/images`,
    /// `<split>/labels` (or `images/<split>`, `labels/<split>`), for
    /// example `Dataset/Fruits` of a copy of
    /// github.com/Atharva4320/RoboChop (CC BY 4.0).
    #[arg(long)]
    dataset: std::path::PathBuf,
    /// The split measured: never one the detector was trained on.
    #[arg(long, default_value = "test")]
    split: String,
    /// The set's class measured for AP50 (one of the detector's foods).
    #[arg(long, default_value = "Apple")]
    target: String,
    /// A board photograph for the whole pipeline (for example the authors'
    /// `original_frame.jpg`).
    #[arg(long)]
    board_frame: Option<std::path::PathBuf>,
    /// vision-host TOML configuration (models, thresholds, runtime).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Measure only the first N images (by name).
    #[arg(long)]
    max_images: Option<usize>,
    /// Also report the figures at these score thresholds (comma-separated,
    /// none below the configuration's), from the same pass, and choose the
    /// lowest within --max-false-per-image: run it on a validation split.
    #[arg(long, value_delimiter = ',')]
    thresholds: Vec<f32>,
    /// False detections per image without the target a threshold may give
    /// to be chosen.
    #[arg(long, default_value_t = 0.1)]
    max_false_per_image: f64,
    /// Write each photo with a target, with the pipeline's masks and the
    /// labelled boxes (white) drawn, into this folder.
    #[arg(long)]
    masks_dir: Option<std::path::PathBuf>,
    /// Print the report as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// Options of the two vision benches.
#[derive(Debug, Args)]
struct VisionArgs {
    /// Rendered scenes per mode.
    #[arg(long, default_value_t = 20)]
    scenes: usize,
    /// Scenes for the paper mode (slow: one encoder pass and a 32x32 point
    /// grid of decoder passes per object).
    #[arg(long, default_value_t = 3)]
    paper_scenes: usize,
    /// First scene seed (the training set used seed 1).
    #[arg(long, default_value_t = 7001)]
    seed: u64,
    /// Objects per scene: `N` or `MIN-MAX`.
    #[arg(long, default_value = "10")]
    objects: String,
    /// Modes: fast, paper or both.
    #[arg(long, default_value = "both")]
    modes: String,
    /// vision-host TOML configuration (models, runtime threads).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// vision-accuracy: write a picture of every scene whose piece counts
    /// are wrong into this folder (detections left, true pieces right).
    #[arg(long)]
    errors_dir: Option<std::path::PathBuf>,
    /// Print the report as JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

impl VisionArgs {
    fn options(&self) -> Result<bench_vision::VisionBenchOptions> {
        let objects = match self.objects.split_once('-') {
            Some((a, b)) => (a.trim().parse(), b.trim().parse()),
            None => (self.objects.trim().parse(), self.objects.trim().parse()),
        };
        let objects = match objects {
            (Ok(a), Ok(b)) if (1..=24).contains(&a) && a <= b && b <= 24 => (a, b),
            _ => {
                return Err(BadInput(format!(
                    "--objects {}: expected N or MIN-MAX with 1 <= MIN <= MAX <= 24",
                    self.objects
                ))
                .into());
            }
        };
        let modes = match self.modes.as_str() {
            "both" => vec![SegmentMode::Fast, SegmentMode::Paper],
            m => vec![m.parse::<SegmentMode>().map_err(BadInput)?],
        };
        if self.scenes == 0 {
            return Err(BadInput("--scenes must be at least 1".into()).into());
        }
        Ok(bench_vision::VisionBenchOptions {
            scenes: self.scenes,
            paper_scenes: self.paper_scenes,
            seed: self.seed,
            objects,
            modes,
            config: self.config.clone(),
            errors_dir: self.errors_dir.clone(),
        })
    }
}

/// `--seconds` must be a positive, finite number of at most an hour.
fn check_seconds(seconds: f64) -> Result<()> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0 {
        Ok(())
    } else {
        Err(BadInput(format!(
            "--seconds {seconds}: must be a positive number of seconds, at most 3600"
        ))
        .into())
    }
}

/// Run a benchmark.
pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    match &args.what {
        BenchKind::Loop {
            seconds,
            load,
            json,
        } => run_loop(*seconds, *load, *json),
        BenchKind::Soak {
            minutes,
            load,
            out,
            json,
        } => run_soak(*minutes, *load, out.clone(), *json),
        BenchKind::Ipc {
            seconds,
            samples,
            json,
        } => {
            let length = match (seconds, samples) {
                (_, Some(0)) => {
                    return Err(BadInput("--samples must be at least 1".into()).into());
                }
                (_, Some(n)) => bench_ipc::PhaseLength::Samples(*n),
                (Some(s), None) => {
                    check_seconds(*s)?;
                    bench_ipc::PhaseLength::Seconds(*s)
                }
                (None, None) => bench_ipc::PhaseLength::Seconds(2.0),
            };
            let (report, panels) = bench_ipc::run(length)?;
            let g = &report.goals;
            eprintln!(
                "goals (reported, not asserted): polled iceoryx2 detections p50 {:.2} us (< 2 us: {}); UDP/iceoryx2 p50 {:.1}x (>= 10x: {}); iceoryx2 frame p50 spread {:.2}x over a {:.1}x range of frame sizes",
                g.iceoryx2_detections_p50_us,
                yes_no(g.iceoryx2_detections_p50_under_2us),
                g.udp_over_iceoryx2_detections_p50,
                yes_no(g.udp_at_least_10x_iceoryx2),
                g.iceoryx2_frame_p50_spread,
                g.frame_bytes_ratio,
            );
            if let Some(l) = report.machine.load_average {
                eprintln!(
                    "machine: {} CPUs, load average {:.2} {:.2} {:.2}",
                    report.machine.cpus, l[0], l[1], l[2]
                );
            }
            finish(
                "ipc",
                "robochop bench ipc: one-way latency between two processes",
                &report,
                &panels,
                *json,
            )
        }
        BenchKind::Model { calls, json } => run_model(*calls, *json),
        BenchKind::Fci { seconds, json } => {
            check_seconds(*seconds)?;
            bench_fci::run(*seconds, *json)
        }
        BenchKind::Bridge { seconds, json } => {
            check_seconds(*seconds)?;
            bench_bridge::run(*seconds, *json)
        }
        BenchKind::Vision(v) => run_vision(v),
        BenchKind::VisionAccuracy(v) => run_vision_accuracy(v),
        BenchKind::VisionReal(v) => run_vision_real(v),
        BenchKind::Plant { seconds, json } => {
            check_seconds(*seconds)?;
            let (report, panels) = bench_plant::run(*seconds)?;
            for (name, f) in [("holding", &report.holding), ("moving", &report.moving)] {
                eprintln!(
                    "arm {name}: {} cycles; plant p50 {:.1} us, controller p50 {:.1} us; real-time factor {:.1} (plant alone {:.1})",
                    f.cycles,
                    f.plant_cycle_us.p50_us,
                    f.controller_cycle_us.p50_us,
                    f.lockstep_real_time_factor,
                    f.plant_real_time_factor
                );
            }
            eprintln!(
                "render {}x{}: median {:.2} ms, {:.1} fps (one thread, {} frames)",
                report.render.width,
                report.render.height,
                report.render.frame_us.p50_us / 1000.0,
                report.render.fps,
                report.render.frames
            );
            finish(
                "plant",
                "robochop bench plant: lockstep speed and render rate",
                &report,
                &panels,
                *json,
            )
        }
    }
}

/// Figures of `bench model`.
#[derive(Debug, serde::Serialize)]
struct ModelBenchReport {
    what: String,
    calls: u64,
    p50_ns: u64,
    p99_ns: u64,
    p999_ns: u64,
    max_ns: u64,
    mean_ns: f64,
    goal: String,
}

fn run_model(calls: u64, json: bool) -> Result<ExitCode> {
    use rand::{Rng, SeedableRng};
    use robochop_shared::limits::{Q_MAX_RAD, Q_MIN_RAD};
    use robochop_shared::model::{BladeDimensions, PandaModel, Tool};
    if calls == 0 || calls > 100_000_000 {
        return Err(BadInput(format!("--calls {calls}: must be 1..=100000000")).into());
    }
    let model = PandaModel::with_tool(Tool::blade(&BladeDimensions::default()));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let states: Vec<([f64; 7], [f64; 7])> = (0..1024)
        .map(|_| {
            let mut q = [0.0; 7];
            let mut dq = [0.0; 7];
            for i in 0..7 {
                q[i] = rng.random_range(Q_MIN_RAD[i]..Q_MAX_RAD[i]);
                dq[i] = rng.random_range(-2.0..2.0);
            }
            (q, dq)
        })
        .collect();
    let mut hist = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 10_000_000, 3)?;
    for k in 0..calls {
        let (q, dq) = &states[(k % 1024) as usize];
        let t = std::time::Instant::now();
        std::hint::black_box(model.update(std::hint::black_box(q), std::hint::black_box(dq)));
        let ns = t.elapsed().as_nanos() as u64;
        hist.saturating_record(ns.max(1));
    }
    let report = ModelBenchReport {
        what: "PandaModel::update (pose, zero Jacobian, M, C dq, g) with the blade, one timed call each (timer overhead included)".to_string(),
        calls,
        p50_ns: hist.value_at_quantile(0.5),
        p99_ns: hist.value_at_quantile(0.99),
        p999_ns: hist.value_at_quantile(0.999),
        max_ns: hist.max(),
        mean_ns: hist.mean(),
        goal: "median under 5 us".to_string(),
    };
    eprintln!(
        "model update: p50 {:.2} us, p99 {:.2} us, p99.9 {:.2} us, max {:.1} us over {calls} calls",
        report.p50_ns as f64 / 1e3,
        report.p99_ns as f64 / 1e3,
        report.p999_ns as f64 / 1e3,
        report.max_ns as f64 / 1e3
    );
    let panels = [Panel::Lines {
        title: "model update time".to_string(),
        x_label: "time (us)".to_string(),
        y_label: "share of calls (%)".to_string(),
        log_x: true,
        series: vec![plots::Series {
            name: "update".to_string(),
            points: plots::latency_distribution(&hist, 20),
        }],
    }];
    finish(
        "model",
        "robochop bench model: the arm model's update",
        &report,
        &panels,
        json,
    )
}

fn run_vision(args: &VisionArgs) -> Result<ExitCode> {
    let options = args.options()?;
    let report = bench_vision::latency(&options)?;
    for (mode, m) in &report.modes {
        eprintln!(
            "{mode}: {} frames, {:.1} objects; total p50 {:.0} ms p90 {:.0} ms (detect {:.0}, segment {:.0}, merge {:.1}, geometry {:.1}); merge + geometry + message p50 {:.1} ms, all around the models {:.1} ms, total / inference p50 {:.3}; {:.1} encoder, {:.0} decoder, {:.1} classifier passes per frame",
            m.frames,
            m.objects_mean,
            m.total_ms.p50,
            m.total_ms.p90,
            m.detect_ms.p50,
            m.segment_ms.p50,
            m.merge_ms.p50,
            m.geometry_ms.p50,
            m.merge_geometry_message_ms.p50,
            m.around_models_ms.p50,
            m.total_over_inference.p50,
            m.encoder_runs_mean,
            m.decoder_runs_mean,
            m.classifications_mean
        );
    }
    if let Some(x) = report.speedup_p50 {
        eprintln!("paper / fast median: {x:.1}x");
    }
    let stages = ["detect", "segment", "merge", "geometry", "total"];
    let series = report
        .modes
        .iter()
        .map(|(mode, m)| {
            (
                mode.clone(),
                [
                    m.detect_ms,
                    m.segment_ms,
                    m.merge_ms,
                    m.geometry_ms,
                    m.total_ms,
                ]
                .iter()
                .map(|s| s.p50.max(1e-3))
                .collect(),
            )
        })
        .collect();
    let panels = [Panel::Bars {
        title: "median per stage, 10-object scenes".to_string(),
        y_label: "ms".to_string(),
        categories: stages.iter().map(|s| s.to_string()).collect(),
        series,
    }];
    finish(
        "vision",
        "robochop bench vision: frame to detections, per stage",
        &report,
        &panels,
        args.json,
    )
}

fn run_vision_real(args: &VisionRealArgs) -> Result<ExitCode> {
    let report = bench_vision_real::run(&bench_vision_real::RealPhotoOptions {
        dataset: args.dataset.clone(),
        split: args.split.clone(),
        target_class: args.target.clone(),
        board_frame: args.board_frame.clone(),
        config: args.config.clone(),
        max_images: args.max_images,
        thresholds: args.thresholds.clone(),
        max_false_per_image: args.max_false_per_image,
        masks_dir: args.masks_dir.clone(),
    })?;
    eprintln!(
        "{} split, {} images: {} AP50 {:.3} ({} boxes in {} images, recall {:.2} at score {}); {:.2} false detections per image on the {} images without one",
        report.split,
        report.images,
        report.target[1],
        report.target_ap50,
        report.target_boxes,
        report.images_with_target,
        report.target_recall,
        report.conf_threshold,
        report.false_detections_per_image_without_target,
        report.images_without_target,
    );
    eprintln!(
        "  every detection above score {} ranked (Ultralytics' and COCO's AP50): AP50 {:.3} (recall {:.2})",
        bench_vision_real::RANKED_CONF,
        report.target_ap50_ranked,
        report.target_recall_ranked,
    );
    if let Some(b) = &report.board_frame {
        eprintln!("{}: {:?}", b.image, b.objects_by_food);
    }
    match &report.segmenter_mask_extent {
        Some(m) => eprintln!(
            "segmenter on the {} {} boxes found: mask box IoU with the label mean {:.3}, median {:.3}, {:.0} % at least 0.75; mask area over label box {:.2}",
            m.masks,
            report.target[1],
            m.box_iou_mean,
            m.box_iou_p50,
            100.0 * m.share_box_iou_at_least_0_75,
            m.fill_mean,
        ),
        None => eprintln!("segmenter: no labelled box was found, no mask judged"),
    }
    for r in &report.by_threshold {
        eprintln!(
            "  at score {}: AP50 {:.3} (recall {:.2}), {:.3} false per image without one{}",
            r.threshold,
            r.target_ap50,
            r.target_recall,
            r.false_detections_per_image_without_target,
            r.board_frame_objects_by_food
                .as_ref()
                .map_or(String::new(), |m| format!(", board photograph {m:?}")),
        );
    }
    if !report.by_threshold.is_empty() {
        match report.chosen_threshold {
            Some(t) => eprintln!(
                "chosen: {t}, the lowest with at most {} false detections per image (set [detector] conf_threshold = {t})",
                report.max_false_per_image
            ),
            None => eprintln!(
                "chosen: none; no threshold tried keeps to {} false detections per image",
                report.max_false_per_image
            ),
        }
    }
    let foods: Vec<String> = report.false_detections_by_food.keys().cloned().collect();
    let mut panels = vec![Panel::Lines {
        title: format!("{} precision against recall, IoU 0.5", report.target[1]),
        x_label: "recall".to_string(),
        y_label: "precision".to_string(),
        log_x: false,
        series: vec![plots::Series {
            name: format!("AP50 {:.3}", report.target_ap50),
            points: report
                .precision_recall
                .iter()
                .map(|p| (p[0], p[1]))
                .collect(),
        }],
    }];
    // Every food listed was detected at least once (the log axis needs it).
    if !foods.is_empty() {
        panels.push(Panel::Bars {
            title: format!(
                "detections on the {} images without a {}",
                report.images_without_target, report.target[1]
            ),
            y_label: "detections".to_string(),
            categories: foods.clone(),
            series: vec![(
                "false".to_string(),
                foods
                    .iter()
                    .map(|f| report.false_detections_by_food[f] as f64)
                    .collect(),
            )],
        });
    }
    finish(
        "vision_real",
        "robochop bench vision-real: the detector on real photographs",
        &report,
        &panels,
        args.json,
    )
}

fn run_vision_accuracy(args: &VisionArgs) -> Result<ExitCode> {
    let options = args.options()?;
    let report = bench_vision::accuracy(&options)?;
    for (mode, m) in &report.modes {
        eprintln!(
            "{mode}: {} scenes; mask IoU mean {:.3} over {} pieces ({} matched); counts exact in {:.1} % of scenes ({:.1} % of {} touching)",
            m.scenes,
            m.all.mean_iou,
            m.all.pieces,
            m.all.matched,
            100.0 * m.count_exact_fraction,
            100.0 * m.touching_count_exact_fraction,
            m.touching_scenes
        );
        for (g, a) in &m.groups {
            eprintln!(
                "  {g:<16} {:>4} pieces, IoU {:.3} (matched {:.3})",
                a.pieces, a.mean_iou, a.mean_iou_matched
            );
        }
    }
    let categories: Vec<String> = report
        .modes
        .values()
        .next()
        .map(|m| m.groups.keys().cloned().collect())
        .unwrap_or_default();
    let series = report
        .modes
        .iter()
        .map(|(mode, m)| {
            (
                mode.clone(),
                categories
                    .iter()
                    .map(|c| m.groups.get(c).map_or(1e-3, |g| g.mean_iou.max(1e-3)))
                    .collect(),
            )
        })
        .collect();
    let panels = [Panel::Bars {
        title: "mean mask IoU per food, whole and cut".to_string(),
        y_label: "IoU".to_string(),
        categories,
        series,
    }];
    finish(
        "vision_accuracy",
        "robochop bench vision-accuracy: masks against ground truth",
        &report,
        &panels,
        args.json,
    )
}

/// "yes" or "no", for the goal lines.
pub(super) fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// Writes `<name>.json` and `<name>.png` and prints the JSON if asked.
/// Writes `<name>.json` and `<name>.png` under the bench folder, and the
/// JSON on stdout with `json`.
pub(super) fn finish<T: serde::Serialize>(
    name: &str,
    title: &str,
    report: &T,
    panels: &[Panel],
    json: bool,
) -> Result<ExitCode> {
    let dir = bench_dir()?;
    let file = dir.join(format!("{name}.json"));
    write_json(&file, report)?;
    let png = dir.join(format!("{name}.png"));
    plots::write_png(&png, title, panels, 1100)?;
    eprintln!("wrote {} and {}", file.display(), png.display());
    if json {
        print_json(report)?;
    }
    Ok(ExitCode::SUCCESS)
}

fn run_soak(
    minutes: f64,
    load: bool,
    out: Option<std::path::PathBuf>,
    json: bool,
) -> Result<ExitCode> {
    if !(minutes.is_finite() && minutes > 0.0 && minutes <= 24.0 * 60.0) {
        return Err(BadInput(format!(
            "--minutes {minutes}: must be a positive number of minutes, at most 1440"
        ))
        .into());
    }
    let options = bench_soak::SoakOptions {
        duration_s: minutes * 60.0,
        load,
        out,
    };
    let (r, dir) = bench_soak::run(&options)?;
    eprintln!(
        "soak: {} runs in {:.0} s{}, {} successful; {} overruns in {} cycles; worst wake-up p99.9 {:.0} us, max {:.0} us",
        r.runs,
        r.wall_s,
        if r.load {
            " with the load beside it"
        } else {
            ""
        },
        r.successes,
        r.overruns,
        r.cycles,
        r.worst_wakeup_p999_us,
        r.worst_wakeup_max_us
    );
    let [first, last] = r.child_peak_first_last_kib;
    eprintln!(
        "memory: robochop {} -> {} KiB (peak {}); peak per run, first -> last: plant-sim {} -> {}, vision-host {} -> {}, rt-controller {} -> {} KiB",
        r.own_rss_kib[0],
        r.own_rss_kib[1],
        r.own_rss_kib[2],
        first.plant_sim,
        last.plant_sim,
        first.vision_host,
        last.vision_host,
        first.rt_controller,
        last.rt_controller
    );
    eprintln!("wrote {}", dir.join("soak.json").display());
    if json {
        print_json(&r)?;
    }
    Ok(if r.runs > 0 && r.successes == r.runs {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn run_loop(seconds: f64, load: bool, json: bool) -> Result<ExitCode> {
    check_seconds(seconds)?;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let options = LoopBenchOptions {
        seconds,
        load_threads: if load { cores } else { 0 },
        load_memory_bytes: if load { 256 * 1024 * 1024 } else { 0 },
        realtime: RealtimeConfig::default(),
    };
    eprintln!(
        "bench loop: {seconds} s at 1 kHz against the in-process plant{}",
        if load {
            format!(", with {} load threads beside it", options.load_threads)
        } else {
            String::new()
        }
    );
    let report = loop_bench::run(&options)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!(
        "cycles {}  overruns {}  wake-up p50/p99/p99.9/max {:.1}/{:.1}/{:.1}/{:.1} us  compute p50/p99/p99.9/max {:.1}/{:.1}/{:.1}/{:.1} us",
        report.cycles,
        report.overruns,
        report.wakeup_latency_us.p50,
        report.wakeup_latency_us.p99,
        report.wakeup_latency_us.p999,
        report.wakeup_latency_us.max,
        report.compute_us.p50,
        report.compute_us.p99,
        report.compute_us.p999,
        report.compute_us.max,
    );
    let stem = if load { "loop_load" } else { "loop_idle" };
    let dir = bench_dir()?;
    let file = dir.join(format!("{stem}.json"));
    write_json(&file, &report)?;
    let png = dir.join(format!("{stem}.png"));
    plots::write_png(&png, &loop_title(&report), &loop_panels(&report), 1000)?;
    eprintln!("wrote {} and {}", file.display(), png.display());
    if json {
        print_json(&report)?;
    }
    Ok(ExitCode::SUCCESS)
}

fn loop_title(r: &LoopBenchReport) -> String {
    format!(
        "robochop bench loop: {} cycles at {:.0} Hz, {} overruns, {} load threads, {}",
        r.cycles,
        r.rate_hz,
        r.overruns,
        r.load_threads,
        if r.preempt_rt {
            "PREEMPT_RT"
        } else {
            "not PREEMPT_RT"
        }
    )
}

/// The loop report carries percentiles, not the histograms, so the plot
/// shows those: one group per percentile, one bar per figure.
fn loop_panels(r: &LoopBenchReport) -> Vec<Panel> {
    let p = |x: &loop_bench::Percentiles| vec![x.p50, x.p99, x.p999, x.max];
    vec![Panel::Bars {
        title: "Wake-up latency and compute time per 1 ms cycle".into(),
        y_label: "microseconds (log scale)".into(),
        categories: vec!["p50".into(), "p99".into(), "p99.9".into(), "max".into()],
        series: vec![
            ("wake-up latency".into(), p(&r.wakeup_latency_us)),
            ("controller compute".into(), p(&r.compute_us)),
            ("plant step (not in the budget)".into(), p(&r.plant_step_us)),
        ],
    }]
}
