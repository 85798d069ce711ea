//! `robochop bench vision` (latency per stage, both modes) and
//! `robochop bench vision-accuracy` (masks and piece counts against the
//! plant's ground truth), on rendered scenes from seeds never used in
//! training (the training set used seed 1; these default to 7001).
//!
//! Latency is "frame to published detections": the pipeline plus the
//! conversion into the board-frame message (the iceoryx2 send itself is a
//! few microseconds, see `bench ipc`).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::output::progress_bar;
use anyhow::Result;
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_hil::camera::{Renderer, Variation};
use robochop_hil::observation_render::{ObservationFrame, render_observation};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_shared::cell::WorkCell;
use robochop_shared::food::FoodClass;
use robochop_vision::calibration;
use robochop_vision::config::VisionHostConfig;
use robochop_vision::mask_geometry::BinaryMask;
use robochop_vision::overlay::{draw_scene, tint};
use robochop_vision::pipeline::SceneResult;
use robochop_vision::scene_detections::to_detections;
use robochop_vision::{SegmentMode, VisionPipeline};
use serde::Serialize;

/// Options shared by both benches.
#[derive(Debug, Clone)]
pub struct VisionBenchOptions {
    /// Scenes per mode.
    pub scenes: usize,
    /// Scenes for the paper mode (it is slow), at most `scenes`.
    pub paper_scenes: usize,
    /// First scene seed.
    pub seed: u64,
    /// Objects per scene: inclusive range.
    pub objects: (usize, usize),
    /// Modes to run.
    pub modes: Vec<SegmentMode>,
    /// vision-host configuration (models, runtime threads).
    pub config: Option<PathBuf>,
    /// Accuracy bench: write an overlay of every scene whose counts are wrong
    /// here (`<mode>-seed<N>.png`), so a person can see what was misread.
    pub errors_dir: Option<PathBuf>,
}

/// Percentiles of one stage, ms.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Stats {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Mean.
    pub mean: f64,
    /// Largest.
    pub max: f64,
}

/// Stats of a sample of values.
pub fn stats(values: &[f64]) -> Stats {
    if values.is_empty() {
        return Stats::default();
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Stats {
        p50: q(0.5),
        p90: q(0.9),
        mean: v.iter().sum::<f64>() / v.len() as f64,
        max: v[v.len() - 1],
    }
}

/// Latency of one mode.
#[derive(Debug, Clone, Serialize)]
pub struct ModeLatency {
    /// Frames measured.
    pub frames: usize,
    /// Mean objects detected per frame.
    pub objects_mean: f64,
    /// Detector, ms.
    pub detect_ms: Stats,
    /// Encoder + decoder, ms.
    pub segment_ms: Stats,
    /// Label-and-merge, ms.
    pub merge_ms: Stats,
    /// Mask geometry, ms.
    pub geometry_ms: Stats,
    /// Frame to published detections (pipeline + board-frame message), ms.
    pub total_ms: Stats,
    /// Model inference (detect + segment), ms.
    pub inference_ms: Stats,
    /// Label-and-merge, geometry and the board-frame message, ms.
    pub merge_geometry_message_ms: Stats,
    /// Everything around the models: total less inference (the stages
    /// above, and cropping, allocation and the rest between them), ms.
    pub around_models_ms: Stats,
    /// Total over inference, per frame.
    pub total_over_inference: Stats,
    /// Mean encoder passes per frame.
    pub encoder_runs_mean: f64,
    /// Mean decoder passes per frame.
    pub decoder_runs_mean: f64,
    /// Mean detector passes on pasted masks per frame.
    pub classifications_mean: f64,
}

/// The latency report.
#[derive(Debug, Clone, Serialize)]
pub struct VisionLatencyReport {
    /// What was measured, in words.
    pub what: String,
    /// Scene seeds used: first, count.
    pub seeds: [u64; 2],
    /// Objects placed per scene (mean; placement may fit fewer than asked).
    pub objects_placed_mean: f64,
    /// ONNX Runtime intra-op threads (0 = its choice).
    pub intra_threads: usize,
    /// Per mode.
    pub modes: BTreeMap<String, ModeLatency>,
    /// Paper-mode median over fast-mode median.
    pub speedup_p50: Option<f64>,
    /// The goals, for the reader.
    pub goals: String,
}

/// A rendered scene with truth.
pub struct TruthScene {
    /// The scene.
    pub spec: SceneSpec,
    /// The frame and its truth.
    pub frame: ObservationFrame,
    /// The colour image.
    pub image: RgbImage,
    /// Generated with no gap between pieces (so some touch).
    pub touching: bool,
}

/// Renders scene `seed` (random like the paper's: random foods, sizes and
/// fractions; a third of the scenes with no gap between pieces, so pieces
/// touch).
pub fn truth_scene(
    seed: u64,
    objects: (usize, usize),
    renderer: &mut Renderer,
) -> Result<TruthScene> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x05ee_d0f5_ce0e);
    let touching = rng.random_bool(1.0 / 3.0);
    let config = RandomSceneConfig {
        object_count: objects,
        min_gap_m: if touching {
            0.0
        } else {
            RandomSceneConfig::default().min_gap_m
        },
        ..RandomSceneConfig::default()
    };
    let spec = SceneSpec::random(seed, &config);
    let frame = render_observation(&spec, &Variation::random(rng.random()), seed, renderer)?;
    let image = RgbImage::from_raw(
        frame.output.width,
        frame.output.height,
        frame.output.rgb.clone(),
    )
    .ok_or_else(|| anyhow::anyhow!("rendered frame has the wrong size"))?;
    Ok(TruthScene {
        spec,
        frame,
        image,
        touching,
    })
}

fn load_pipeline(options: &VisionBenchOptions) -> Result<(VisionPipeline, VisionHostConfig)> {
    let config = match &options.config {
        Some(p) => VisionHostConfig::load(p)?,
        None => VisionHostConfig::default(),
    };
    Ok((config.load_pipeline()?, config))
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Runs the latency bench.
pub fn latency(options: &VisionBenchOptions) -> Result<VisionLatencyReport> {
    let (mut pipeline, config) = load_pipeline(options)?;
    let projector = calibration::projector(&WorkCell::default());
    let mut renderer = Renderer::new();
    let scenes: Vec<TruthScene> = (0..options.scenes)
        .map(|i| truth_scene(options.seed + i as u64, options.objects, &mut renderer))
        .collect::<Result<_>>()?;
    let placed = scenes.iter().map(|s| s.spec.objects.len()).sum::<usize>() as f64
        / scenes.len().max(1) as f64;
    let mut modes = BTreeMap::new();
    for &mode in &options.modes {
        pipeline.set_mode(mode);
        let n = if mode == SegmentMode::Paper {
            options.paper_scenes.min(scenes.len())
        } else {
            scenes.len()
        };
        // One warm-up frame: ONNX Runtime allocates its arenas on the first run.
        if let Some(s) = scenes.first() {
            pipeline.process(&s.image)?;
        }
        let bar = progress_bar(n, mode.name());
        let (mut det, mut seg, mut mer, mut geo, mut tot) =
            (vec![], vec![], vec![], vec![], vec![]);
        let (mut inf, mut around, mut ratio, mut post) = (vec![], vec![], vec![], vec![]);
        let (mut objs, mut enc, mut dec, mut cls) = (0usize, 0usize, 0usize, 0usize);
        for s in scenes.iter().take(n) {
            let t0 = Instant::now();
            let r = pipeline.process(&s.image)?;
            let t_message = Instant::now();
            let _ = to_detections(&r, &s.frame.header, &projector, t0.elapsed().as_secs_f64())?;
            let message = ms(t_message.elapsed());
            let total = ms(t0.elapsed());
            post.push(ms(r.timings.merge) + ms(r.timings.geometry) + message);
            let inference = ms(r.timings.detect) + ms(r.timings.segment);
            tot.push(total);
            inf.push(inference);
            around.push(total - inference);
            ratio.push(total / inference.max(1e-9));
            det.push(ms(r.timings.detect));
            seg.push(ms(r.timings.segment));
            mer.push(ms(r.timings.merge));
            geo.push(ms(r.timings.geometry));
            objs += r.objects.len();
            enc += r.counts.encoder_runs;
            dec += r.counts.decoder_runs;
            cls += r.counts.classifications;
            bar.inc(1);
        }
        bar.finish_and_clear();
        let nf = n.max(1) as f64;
        modes.insert(
            mode.name().to_string(),
            ModeLatency {
                frames: n,
                objects_mean: objs as f64 / nf,
                detect_ms: stats(&det),
                segment_ms: stats(&seg),
                merge_ms: stats(&mer),
                geometry_ms: stats(&geo),
                total_ms: stats(&tot),
                inference_ms: stats(&inf),
                merge_geometry_message_ms: stats(&post),
                around_models_ms: stats(&around),
                total_over_inference: stats(&ratio),
                encoder_runs_mean: enc as f64 / nf,
                decoder_runs_mean: dec as f64 / nf,
                classifications_mean: cls as f64 / nf,
            },
        );
    }
    let speedup_p50 = match (modes.get("paper"), modes.get("fast")) {
        (Some(p), Some(f)) if f.total_ms.p50 > 0.0 => Some(p.total_ms.p50 / f.total_ms.p50),
        _ => None,
    };
    Ok(VisionLatencyReport {
        what: "frame to board-frame detections message, per stage, rendered 640x480 scenes"
            .to_string(),
        seeds: [options.seed, options.scenes as u64],
        objects_placed_mean: placed,
        intra_threads: config.runtime.intra_threads,
        modes,
        speedup_p50,
        goals: "fast: median total under 300 ms on the 2-core machine, merge, geometry and \
                message under 10 ms for 10 objects, total at most 1.15x the inference; paper/fast \
                at least 5x"
            .to_string(),
    })
}

/// Accuracy of one group (a food, whole or cut).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct GroupAccuracy {
    /// Ground-truth pieces (visible at least `min_visible_px`).
    pub pieces: usize,
    /// Of them matched to a detection of the same food with mask IoU >= 0.5.
    pub matched: usize,
    /// Mean mask IoU over every piece (unmatched count 0).
    pub mean_iou: f64,
    /// Mean mask IoU over the matched pieces.
    pub mean_iou_matched: f64,
}

/// Accuracy of one mode.
#[derive(Debug, Clone, Serialize)]
pub struct ModeAccuracy {
    /// Scenes evaluated.
    pub scenes: usize,
    /// Over every piece.
    pub all: GroupAccuracy,
    /// Per food and whole/cut (`apple/whole`, `apple/cut`, ...).
    pub groups: BTreeMap<String, GroupAccuracy>,
    /// Scenes whose piece count was exactly right for every food.
    pub count_exact_scenes: usize,
    /// That as a fraction.
    pub count_exact_fraction: f64,
    /// Scenes generated with no gap between pieces.
    pub touching_scenes: usize,
    /// Exact-count fraction among the touching scenes.
    pub touching_count_exact_fraction: f64,
    /// Every wrong count: scene seed, food, true pieces, detected pieces.
    pub count_errors: Vec<CountError>,
}

/// One food counted wrong in one scene.
#[derive(Debug, Clone, Serialize)]
pub struct CountError {
    /// The scene's seed.
    pub seed: u64,
    /// The food.
    pub food: &'static str,
    /// Pieces visible in the frame.
    pub truth: usize,
    /// Pieces vision reported.
    pub detected: usize,
    /// The scene has no gap between pieces.
    pub touching: bool,
}

/// The accuracy report.
#[derive(Debug, Clone, Serialize)]
pub struct VisionAccuracyReport {
    /// What was measured.
    pub what: String,
    /// First seed and count.
    pub seeds: [u64; 2],
    /// Pieces with fewer visible pixels are not counted (mostly hidden).
    pub min_visible_px: u32,
    /// Per mode.
    pub modes: BTreeMap<String, ModeAccuracy>,
    /// The goals.
    pub goals: String,
}

#[derive(Default)]
struct GroupSums {
    pieces: usize,
    matched: usize,
    iou_sum: f64,
    iou_matched_sum: f64,
}

impl GroupSums {
    fn add(&mut self, iou: Option<f64>) {
        self.pieces += 1;
        if let Some(i) = iou {
            self.matched += 1;
            self.iou_sum += i;
            self.iou_matched_sum += i;
        }
    }
    fn finish(&self) -> GroupAccuracy {
        GroupAccuracy {
            pieces: self.pieces,
            matched: self.matched,
            mean_iou: self.iou_sum / self.pieces.max(1) as f64,
            mean_iou_matched: self.iou_matched_sum / self.matched.max(1) as f64,
        }
    }
}

/// Per truth piece: its IoU with the detection matched to it (greedy by
/// IoU, same food, IoU >= 0.5), or `None`.
fn match_pieces(
    scene: &TruthScene,
    result: &SceneResult,
    min_visible_px: u32,
) -> Vec<(usize, Option<f64>)> {
    let out = &scene.frame.output;
    let (w, h) = (out.width, out.height);
    let truths: Vec<(usize, BinaryMask)> = (0..scene.frame.foods.len())
        .filter_map(|k| {
            let m = BinaryMask::from_instance(w, h, &out.instance, k as u16 + 1)?;
            (m.area() >= u64::from(min_visible_px)).then_some((k, m))
        })
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (ti, (k, tm)) in truths.iter().enumerate() {
        for (pi, p) in result.objects.iter().enumerate() {
            if p.food == Some(scene.frame.foods[*k]) {
                let iou = tm.iou(&p.mask);
                if iou >= 0.5 {
                    pairs.push((iou, ti, pi));
                }
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut truth_iou: Vec<Option<f64>> = vec![None; truths.len()];
    let mut used = vec![false; result.objects.len()];
    for (iou, ti, pi) in pairs {
        if truth_iou[ti].is_none() && !used[pi] {
            truth_iou[ti] = Some(iou);
            used[pi] = true;
        }
    }
    truths.iter().map(|(k, _)| *k).zip(truth_iou).collect()
}

/// The detections drawn over the frame, beside the plant's true instances
/// (one tint per piece), in one PNG.
fn write_error_overlay(
    dir: &std::path::Path,
    mode: SegmentMode,
    seed: u64,
    scene: &TruthScene,
    result: &SceneResult,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let drawn = draw_scene(&scene.image, result);
    let out = &scene.frame.output;
    let mut truth = scene.image.clone();
    for k in 0..scene.frame.foods.len() {
        if let Some(m) =
            BinaryMask::from_instance(out.width, out.height, &out.instance, k as u16 + 1)
        {
            // Neighbouring instances get far-apart hues so touching pieces show.
            let hue = (k as f32 * 0.618_034).fract();
            tint(&mut truth, &m, hue_colour(hue), 0.6);
        }
    }
    let (w, h) = (drawn.width(), drawn.height());
    let mut both = RgbImage::new(2 * w, h);
    image::imageops::replace(&mut both, &drawn, 0, 0);
    image::imageops::replace(&mut both, &truth, i64::from(w), 0);
    let path = dir.join(format!("{}-seed{seed}.png", mode.name()));
    both.save(&path)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    Ok(())
}

/// A saturated colour for `hue` in [0, 1).
fn hue_colour(hue: f32) -> image::Rgb<u8> {
    let h = hue * 6.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    image::Rgb([(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8])
}

/// Runs the accuracy bench.
pub fn accuracy(options: &VisionBenchOptions) -> Result<VisionAccuracyReport> {
    let (mut pipeline, _) = load_pipeline(options)?;
    let mut renderer = Renderer::new();
    let min_visible_px = 150;
    let mut modes = BTreeMap::new();
    for &mode in &options.modes {
        pipeline.set_mode(mode);
        let n = if mode == SegmentMode::Paper {
            options.paper_scenes.min(options.scenes)
        } else {
            options.scenes
        };
        let bar = progress_bar(n, mode.name());
        let mut all = GroupSums::default();
        let mut groups: BTreeMap<String, GroupSums> = BTreeMap::new();
        let (mut exact, mut touching, mut touching_exact) = (0usize, 0usize, 0usize);
        let mut count_errors = Vec::new();
        for i in 0..n {
            let scene = truth_scene(options.seed + i as u64, options.objects, &mut renderer)?;
            let result = pipeline.process(&scene.image)?;
            let matches = match_pieces(&scene, &result, min_visible_px);
            let mut truth_counts: BTreeMap<FoodClass, usize> = BTreeMap::new();
            for (k, iou) in &matches {
                let food = scene.frame.foods[*k];
                *truth_counts.entry(food).or_default() += 1;
                let kind = if scene.frame.fractions[*k] >= 0.999 {
                    "whole"
                } else {
                    "cut"
                };
                all.add(*iou);
                groups
                    .entry(format!("{}/{kind}", food.name()))
                    .or_default()
                    .add(*iou);
            }
            let mut seen: BTreeMap<FoodClass, usize> = BTreeMap::new();
            for o in &result.objects {
                if let Some(f) = o.food {
                    *seen.entry(f).or_default() += 1;
                }
            }
            let mut ok = true;
            for f in FoodClass::ALL {
                let (t, d) = (
                    truth_counts.get(&f).copied().unwrap_or(0),
                    seen.get(&f).copied().unwrap_or(0),
                );
                if t != d {
                    ok = false;
                    count_errors.push(CountError {
                        seed: options.seed + i as u64,
                        food: f.name(),
                        truth: t,
                        detected: d,
                        touching: scene.touching,
                    });
                }
            }
            if !ok && let Some(dir) = &options.errors_dir {
                write_error_overlay(dir, mode, options.seed + i as u64, &scene, &result)?;
            }
            exact += usize::from(ok);
            if scene.touching {
                touching += 1;
                touching_exact += usize::from(ok);
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        modes.insert(
            mode.name().to_string(),
            ModeAccuracy {
                scenes: n,
                all: all.finish(),
                groups: groups
                    .iter()
                    .map(|(k, v)| (k.clone(), v.finish()))
                    .collect(),
                count_exact_scenes: exact,
                count_exact_fraction: exact as f64 / n.max(1) as f64,
                touching_scenes: touching,
                touching_count_exact_fraction: touching_exact as f64 / touching.max(1) as f64,
                count_errors,
            },
        );
    }
    Ok(VisionAccuracyReport {
        what: "masks after label-and-merge against the plant's instance masks; piece counts per food"
            .to_string(),
        seeds: [options.seed, options.scenes as u64],
        min_visible_px,
        modes,
        goals: "mean mask IoU >= 0.85; piece count per food exact in >= 95 % of scenes (up to 10 objects, touching pieces included)"
            .to_string(),
    })
}
