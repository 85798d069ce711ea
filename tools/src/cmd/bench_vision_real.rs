//! `robochop bench vision-real`: the detector on real, labelled photographs
//! instead of the plant's renders.
//!
//! The set is a YOLO-format folder: `data.yaml` naming the classes, and
//! `<split>/images/*` with `<split>/labels/<stem>.txt` (Roboflow's layout;
//! Ultralytics' `images/<split>`, `labels/<split>` reads too): one `class
//! cx cy w h` line a box, normalised; polygon lines are taken by their
//! bounding box; a missing label file is an image with nothing in it. The original
//! authors' repository holds one, a Roboflow "Fruits" set (CC BY 4.0) in
//! `Dataset/Fruits`, and their board photograph `original_frame.jpg`.
//! Nothing is downloaded: the user points at a copy.
//!
//! Reported: AP50 of the target class (apple) on the split, false
//! detections per image on the split's images that hold no target, and
//! what the whole pipeline finds on a board photograph. AP50 is given
//! twice: over the detections the configured score threshold keeps (what
//! the planner sees), and over every detection scoring above
//! [`RANKED_CONF`], as Ultralytics' `val` and COCO rank them (how well the
//! detector orders true above false, whatever the threshold). With thresholds
//! to try, the same figures at each of them from the one pass (a
//! detection above a threshold is found the same at any lower one), and
//! the lowest threshold whose false detections stay within a limit: how a
//! configuration's `[detector] conf_threshold` is chosen on a validation
//! split. The segmenter is judged on the same photos by its masks' extent
//! ([`mask_extent`]).

mod mask_extent;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use robochop_vision::config::{VisionHostConfig, resolve_path};
use robochop_vision::detector::names::ClassNames;
use robochop_vision::detector::{Detection, Detector};
use robochop_vision::image_file::{has_image_extension, read_rgb};
use robochop_vision::overlay::{draw_scene, polygon_outline};
use robochop_vision::pipeline::VisionPipeline;
use serde::Serialize;

use mask_extent::{MaskExtent, MaskTally, Masked};

use crate::output::{BadInput, progress_bar};

/// The score above which every detection is ranked for the
/// threshold-free AP50 (Ultralytics' `val` default).
pub const RANKED_CONF: f32 = 0.001;

/// What to measure.
#[derive(Debug, Clone)]
pub struct RealPhotoOptions {
    /// The YOLO-format set (holds `data.yaml`).
    pub dataset: PathBuf,
    /// The split to measure on (never one the models were trained on).
    pub split: String,
    /// The set's class measured for AP50 (one of the detector's foods).
    pub target_class: String,
    /// A board photograph to run the whole pipeline on.
    pub board_frame: Option<PathBuf>,
    /// vision-host configuration (models, thresholds, runtime).
    pub config: Option<PathBuf>,
    /// Measure only the first this many images (sorted by name).
    pub max_images: Option<usize>,
    /// Score thresholds to report the figures at, none below the
    /// configured one.
    pub thresholds: Vec<f32>,
    /// False detections per image without a target a threshold may give
    /// to be chosen.
    pub max_false_per_image: f64,
    /// Write each photo with a target, its masks and its labelled boxes
    /// (white) drawn, into this folder.
    pub masks_dir: Option<PathBuf>,
}

/// The figures at one score threshold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AtThreshold {
    /// The score a detection needs.
    pub threshold: f32,
    /// AP at IoU 0.5 over the detections above it.
    pub target_ap50: f64,
    /// Recall reached at it.
    pub target_recall: f64,
    /// Detections above it on the images without a target, per image.
    pub false_detections_per_image_without_target: f64,
    /// The board photograph's objects above it, by food.
    pub board_frame_objects_by_food: Option<BTreeMap<String, usize>>,
}

/// What the pipeline found on the board photograph.
#[derive(Debug, Clone, Serialize)]
pub struct BoardFrameResult {
    /// The photograph.
    pub image: String,
    /// Width and height, pixels.
    pub size_px: [u32; 2],
    /// Objects found, by food.
    pub objects_by_food: BTreeMap<String, usize>,
    /// Each object: food, confidence, box.
    pub objects: Vec<(String, f32, [f32; 4])>,
}

/// The report.
#[derive(Debug, Clone, Serialize)]
pub struct RealPhotoReport {
    /// What was measured, in words.
    pub what: String,
    /// The set's folder, as given.
    pub dataset: String,
    /// The split.
    pub split: String,
    /// The set's class measured and the detector's food it is.
    pub target: [String; 2],
    /// The detector's score threshold (detections below it are not seen).
    pub conf_threshold: f32,
    /// Images measured.
    pub images: usize,
    /// Of them, holding at least one target.
    pub images_with_target: usize,
    /// Target boxes in them.
    pub target_boxes: usize,
    /// Target detections, true and false.
    pub target_detections: usize,
    /// AP at IoU 0.5, all-point interpolated (PASCAL VOC 2010 on), over
    /// the detections above the configured threshold.
    pub target_ap50: f64,
    /// The same over every detection above [`RANKED_CONF`] (Ultralytics'
    /// and COCO's AP50: the ranking, not the operating point).
    pub target_ap50_ranked: f64,
    /// Recall reached over those.
    pub target_recall_ranked: f64,
    /// Recall reached at the threshold.
    pub target_recall: f64,
    /// The precision-recall curve, `[recall, precision]`, best first.
    pub precision_recall: Vec<[f64; 2]>,
    /// Images with no target.
    pub images_without_target: usize,
    /// Detections of any food on them, per image.
    pub false_detections_per_image_without_target: f64,
    /// Those detections by food.
    pub false_detections_by_food: BTreeMap<String, usize>,
    /// Foods other than the target detected on the images with a target
    /// (the set holds none of the other foods).
    pub other_food_detections_with_target: usize,
    /// Detector time per image, ms (median).
    pub detect_ms_p50: f64,
    /// The board photograph, when one was given.
    pub board_frame: Option<BoardFrameResult>,
    /// The segmenter on the labelled targets the whole pipeline found:
    /// its masks' boxes against the labels' (`None` when it found none).
    pub segmenter_mask_extent: Option<MaskExtent>,
    /// The figures at each threshold asked for, lowest first.
    pub by_threshold: Vec<AtThreshold>,
    /// The false detections per image a threshold may give to be chosen.
    pub max_false_per_image: f64,
    /// The lowest threshold of `by_threshold` within that limit.
    pub chosen_threshold: Option<f32>,
    /// The goals, for the reader.
    pub goals: String,
}

/// One labelled image.
struct Labelled {
    image: PathBuf,
    /// Target boxes `[x0, y0, x1, y1]`, normalised to the image.
    targets: Vec<[f64; 4]>,
}

impl Labelled {
    /// The target boxes in pixels of an image `size` (width, height).
    fn targets_px(&self, size: [u32; 2]) -> Vec<[f64; 4]> {
        let (w, h) = (f64::from(size[0]), f64::from(size[1]));
        self.targets
            .iter()
            .map(|b| [b[0] * w, b[1] * h, b[2] * w, b[3] * h])
            .collect()
    }
}

/// One detection of the target, for the curve.
#[derive(Clone, Copy)]
struct Scored {
    confidence: f32,
    true_positive: bool,
}

/// Runs the bench.
pub fn run(options: &RealPhotoOptions) -> Result<RealPhotoReport> {
    if options.max_images == Some(0) {
        return Err(BadInput("--max-images must be at least 1".into()).into());
    }
    if options.max_false_per_image.is_nan() || options.max_false_per_image < 0.0 {
        return Err(BadInput(format!(
            "--max-false-per-image {}: must be 0 or more",
            options.max_false_per_image
        ))
        .into());
    }
    let names = class_names(&options.dataset.join("data.yaml"))?;
    let target_id = names
        .iter()
        .position(|n| n.eq_ignore_ascii_case(&options.target_class))
        .ok_or_else(|| {
            BadInput(format!(
                "--target {}: the set's classes are {}",
                options.target_class,
                names.join(", ")
            ))
        })?;
    let food = options.target_class.to_ascii_lowercase();
    let config = match &options.config {
        Some(p) => VisionHostConfig::load(p).map_err(|e| BadInput(e.to_string()))?,
        None => VisionHostConfig::default(),
    };
    config
        .check_model_files()
        .map_err(|e| BadInput(e.to_string()))?;
    let detector_config = config.detector_config();
    let thresholds = thresholds_from(&options.thresholds, detector_config.conf_threshold)?;
    let mut detector = detector_knowing(&config, &food, &options.target_class)?;
    let configured = detector_config.conf_threshold;
    let mut images = labelled_images(&options.dataset, &options.split, target_id)?;
    if let Some(n) = options.max_images {
        images.truncate(n);
    }
    let mut pipeline = config.load_pipeline()?;
    if let Some(dir) = &options.masks_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| BadInput(format!("cannot create {}: {e}", dir.display())))?;
    }
    let mut tally = Tally {
        threshold: configured,
        ..Tally::default()
    };
    let mut masks = MaskTally::default();
    let bar = progress_bar(images.len(), "photos");
    for l in &images {
        let image = read_rgb(&l.image)?;
        tally.measure(&mut detector, &image, l, &food)?;
        if !l.targets.is_empty() {
            judge_masks(
                &mut pipeline,
                &image,
                l,
                &food,
                &mut masks,
                options.masks_dir.as_deref(),
            )?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let board_frame = match &options.board_frame {
        Some(p) => Some(board_frame(&config, p)?),
        None => None,
    };
    let without = images.iter().filter(|l| l.targets.is_empty()).count();
    let by_threshold: Vec<AtThreshold> = thresholds
        .iter()
        .map(|&t| tally.at(t, without, board_frame.as_ref()))
        .collect();
    let chosen_threshold = by_threshold
        .iter()
        .find(|r| r.false_detections_per_image_without_target <= options.max_false_per_image)
        .map(|r| r.threshold);
    let mut kept = tally.scored_above(configured);
    let (ap, curve) = average_precision(&mut kept, tally.target_boxes);
    let recall = curve.last().map_or(0.0, |p| p[0]);
    let (ap_ranked, curve_ranked) = average_precision(&mut tally.scored, tally.target_boxes);
    let mut ms = tally.detect_ms.clone();
    ms.sort_by(f64::total_cmp);
    Ok(RealPhotoReport {
        what: "the configured detector (the shipped one unless --config names another) on real labelled photographs; the whole pipeline's masks on the photographs with a target, judged by their boxes; the whole pipeline on a board photograph"
            .to_string(),
        dataset: options.dataset.display().to_string(),
        split: options.split.clone(),
        target: [names[target_id].clone(), food],
        conf_threshold: detector_config.conf_threshold,
        images: images.len(),
        images_with_target: images.len() - without,
        target_boxes: tally.target_boxes,
        target_detections: kept.len(),
        target_ap50: ap,
        target_ap50_ranked: ap_ranked,
        target_recall_ranked: curve_ranked.last().map_or(0.0, |p| p[0]),
        target_recall: recall,
        precision_recall: curve,
        images_without_target: without,
        false_detections_per_image_without_target: tally.false_above(configured) as f64
            / without.max(1) as f64,
        false_detections_by_food: tally.false_by_food,
        other_food_detections_with_target: tally.other_food_with_target,
        detect_ms_p50: ms.get(ms.len() / 2).copied().unwrap_or(0.0),
        board_frame,
        segmenter_mask_extent: masks.summary(),
        by_threshold,
        max_false_per_image: options.max_false_per_image,
        chosen_threshold,
        goals: "apple AP50 at least 0.7 on the Fruits test split; at most 0.1 false detections per \
                image on its images without an apple; on the authors' board frame exactly the two \
                carrot pieces"
            .to_string(),
    })
}

/// `asked`, sorted and deduplicated; refused when one lies below the
/// configured threshold (detections under it are never seen) or above 1.
fn thresholds_from(asked: &[f32], configured: f32) -> Result<Vec<f32>, BadInput> {
    let mut t = asked.to_vec();
    t.sort_by(f32::total_cmp);
    t.dedup();
    match t.iter().find(|&&x| x.is_nan() || x < configured || x > 1.0) {
        Some(bad) => Err(BadInput(format!(
            "--thresholds {bad}: each must lie between the configured \
             [detector] conf_threshold ({configured}) and 1; lower that \
             to try lower ones"
        ))),
        None => Ok(t),
    }
}

/// Counts over the images. The detector runs down to [`RANKED_CONF`]:
/// `scored` and `false_scores` hold every detection, the counts only those
/// above `threshold`, the configured one.
#[derive(Default)]
struct Tally {
    threshold: f32,
    scored: Vec<Scored>,
    target_boxes: usize,
    /// The scores of the detections on images without a target.
    false_scores: Vec<f32>,
    false_by_food: BTreeMap<String, usize>,
    other_food_with_target: usize,
    detect_ms: Vec<f64>,
}

/// The configured detector scoring down to [`RANKED_CONF`], refused
/// unless it detects `food` (the set's class `target`).
fn detector_knowing(config: &VisionHostConfig, food: &str, target: &str) -> Result<Detector> {
    let mut detector_config = config.detector_config();
    detector_config.conf_threshold = detector_config.conf_threshold.min(RANKED_CONF);
    let detector = Detector::load(resolve_path(&config.models.detector), &detector_config)?;
    if detector.class_names().id_of(food).is_none() {
        let known: Vec<&str> = detector.class_names().iter().map(|(_, n)| n).collect();
        return Err(BadInput(format!(
            "--target {target}: the detector knows {}",
            known.join(", ")
        ))
        .into());
    }
    Ok(detector)
}

impl Tally {
    /// Runs `detector` on one labelled image and adds what it found.
    fn measure(
        &mut self,
        detector: &mut Detector,
        image: &image::RgbImage,
        l: &Labelled,
        food: &str,
    ) -> Result<()> {
        let t = std::time::Instant::now();
        let found = detector.detect(image)?;
        self.detect_ms.push(t.elapsed().as_secs_f64() * 1e3);
        self.add(l, &found, [image.width(), image.height()], food);
        Ok(())
    }

    /// Adds one image's detections `found` (of an image `size` pixels).
    fn add(&mut self, l: &Labelled, found: &[Detection], size: [u32; 2], food: &str) {
        self.target_boxes += l.targets.len();
        if l.targets.is_empty() {
            for d in found {
                self.false_scores.push(d.confidence);
                if d.confidence > self.threshold {
                    *self.false_by_food.entry(d.class_name.clone()).or_default() += 1;
                }
            }
            return;
        }
        let truth = l.targets_px(size);
        let mut used = vec![false; truth.len()];
        let mut mine: Vec<&Detection> = found.iter().filter(|d| d.class_name == food).collect();
        self.other_food_with_target += found
            .iter()
            .filter(|d| d.class_name != food && d.confidence > self.threshold)
            .count();
        mine.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
        for d in mine {
            let b = d.bbox_px.map(f64::from);
            let best = truth
                .iter()
                .enumerate()
                .map(|(i, t)| (i, iou(&b, t)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let true_positive = match best {
                Some((i, overlap)) if overlap >= 0.5 && !used[i] => {
                    used[i] = true;
                    true
                }
                _ => false,
            };
            self.scored.push(Scored {
                confidence: d.confidence,
                true_positive,
            });
        }
    }

    /// Detections on the images without a target scoring above
    /// `threshold`.
    fn false_above(&self, threshold: f32) -> usize {
        self.false_scores.iter().filter(|&&c| c > threshold).count()
    }

    /// The target detections scoring above `threshold` (strictly, as the
    /// decoder keeps them).
    fn scored_above(&self, threshold: f32) -> Vec<Scored> {
        self.scored
            .iter()
            .filter(|s| s.confidence > threshold)
            .copied()
            .collect()
    }

    /// The figures over the detections scoring above `threshold`, with
    /// `without` images holding no target. A detection's match does not
    /// depend on the ones below it (matching goes most confident first),
    /// so this is what a run at that threshold measures.
    fn at(&self, threshold: f32, without: usize, frame: Option<&BoardFrameResult>) -> AtThreshold {
        let mut kept = self.scored_above(threshold);
        let (ap, curve) = average_precision(&mut kept, self.target_boxes);
        let false_above = self.false_above(threshold);
        AtThreshold {
            threshold,
            target_ap50: ap,
            target_recall: curve.last().map_or(0.0, |p| p[0]),
            false_detections_per_image_without_target: false_above as f64 / without.max(1) as f64,
            board_frame_objects_by_food: frame.map(|f| {
                let mut by_food = BTreeMap::new();
                for (food, confidence, _) in &f.objects {
                    if *confidence > threshold {
                        *by_food.entry(food.clone()).or_default() += 1;
                    }
                }
                by_food
            }),
        }
    }
}

/// Runs the whole pipeline on a photo with targets and adds its masks of
/// `food` to `masks`; with `draw_into`, saves the photo there with the
/// masks and the labelled boxes (white) drawn.
fn judge_masks(
    pipeline: &mut VisionPipeline,
    image: &image::RgbImage,
    l: &Labelled,
    food: &str,
    masks: &mut MaskTally,
    draw_into: Option<&Path>,
) -> Result<()> {
    let result = pipeline.process(image)?;
    let truth = l.targets_px([image.width(), image.height()]);
    let found: Vec<Masked<'_>> = result
        .objects
        .iter()
        .map(|o| Masked {
            food: &o.detection.class_name,
            confidence: o.detection.confidence,
            bbox_px: o.detection.bbox_px,
            mask: &o.mask,
        })
        .collect();
    masks.add(&truth, &found, food);
    let Some(dir) = draw_into else {
        return Ok(());
    };
    let mut drawn = draw_scene(image, &result);
    for t in &truth {
        let corners = [[t[0], t[1]], [t[2], t[1]], [t[2], t[3]], [t[0], t[3]]];
        polygon_outline(&mut drawn, &corners, image::Rgb([255, 255, 255]), 2);
    }
    // The whole stem: Roboflow's names hold dots (`23_jpg.rf.<hash>.jpg`).
    let photo = &l.image;
    let stem = photo.file_stem().unwrap_or(photo.as_os_str());
    let path = dir.join(format!("{}.png", stem.to_string_lossy()));
    drawn
        .save(&path)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The whole pipeline on a board photograph.
fn board_frame(config: &VisionHostConfig, path: &Path) -> Result<BoardFrameResult> {
    let image = read_rgb(path).map_err(|e| BadInput(e.to_string()))?;
    let mut pipeline = config.load_pipeline()?;
    let result = pipeline.process(&image)?;
    let mut objects_by_food = BTreeMap::new();
    let mut objects = Vec::new();
    for o in &result.objects {
        let d = &o.detection;
        *objects_by_food.entry(d.class_name.clone()).or_default() += 1;
        objects.push((d.class_name.clone(), d.confidence, d.bbox_px));
    }
    Ok(BoardFrameResult {
        image: path.display().to_string(),
        size_px: [image.width(), image.height()],
        objects_by_food,
        objects,
    })
}

/// Intersection over union of two `[x0, y0, x1, y1]` boxes.
fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// AP of `scored` against `truths` true boxes: the area under the
/// precision-recall curve with precision made non-increasing (all-point
/// interpolation). Also returns the curve, most confident first.
fn average_precision(scored: &mut [Scored], truths: usize) -> (f64, Vec<[f64; 2]>) {
    if truths == 0 {
        return (0.0, Vec::new());
    }
    scored.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    let mut curve = Vec::with_capacity(scored.len());
    let (mut tp, mut fp) = (0usize, 0usize);
    for s in scored.iter() {
        if s.true_positive {
            tp += 1;
        } else {
            fp += 1;
        }
        curve.push([tp as f64 / truths as f64, tp as f64 / (tp + fp) as f64]);
    }
    let mut ap = 0.0;
    let mut envelope = 0.0f64;
    let mut previous_recall = curve.last().map_or(0.0, |p| p[0]);
    for p in curve.iter().rev() {
        // Walking from the lowest confidence up, recall falls: each step of
        // recall counts at the best precision reached at or beyond it.
        ap += (previous_recall - p[0]) * envelope;
        envelope = envelope.max(p[1]);
        previous_recall = p[0];
    }
    ap += previous_recall * envelope;
    (ap, curve)
}

/// The class names of a YOLO `data.yaml`: `names: ['A', 'B']`, a flow
/// map (`{0: A}`), a block list (`- A`) or a block map (`0: A`). One key
/// in four forms needs no YAML parser (and serde_yaml, the usual one, is deprecated).
fn class_names(path: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput(format!("cannot read {}: {e}", path.display())))?;
    let bad = || BadInput(format!("{}: no `names:` list of classes", path.display()));
    let mut lines = text
        .lines()
        .skip_while(|l| !l.trim_start().starts_with("names:"));
    let first = lines.next().ok_or_else(bad)?;
    let rest = first.trim_start()["names:".len()..].trim();
    let unquote = |s: &str| s.trim().trim_matches(['\'', '"']).trim().to_string();
    let names: Vec<String> = if rest.starts_with('[') {
        // The flow list is the form the detector's own metadata uses.
        let parsed =
            ClassNames::parse(rest).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
        parsed.iter().map(|(_, n)| n.to_string()).collect()
    } else if let Some(inner) = rest.strip_prefix('{').and_then(|r| r.strip_suffix('}')) {
        // A flow map `{0: apple, 1: lime}` (this project's `dataset`
        // writes one), quoted or not: its entries in id order.
        let mut by_id = BTreeMap::new();
        for entry in inner.split(',').filter(|e| !e.trim().is_empty()) {
            let (id, name) = entry.split_once(':').ok_or_else(bad)?;
            let id: u32 = id.trim().parse().map_err(|_| bad())?;
            by_id.insert(id, unquote(name));
        }
        by_id.into_values().collect()
    } else {
        lines
            .take_while(|l| l.starts_with(' ') || l.starts_with('\t') || l.starts_with('-'))
            .filter_map(|l| {
                let l = l.trim();
                l.strip_prefix('-')
                    .or_else(|| l.split_once(':').map(|(_, v)| v))
                    .map(unquote)
            })
            .collect()
    };
    if names.is_empty() {
        return Err(bad().into());
    }
    Ok(names)
}

/// The split's image and label folders: Roboflow's `<split>/images` and
/// `<split>/labels`, or Ultralytics' `images/<split>` and `labels/<split>`.
fn split_folders(dataset: &Path, split: &str) -> Result<(PathBuf, PathBuf), BadInput> {
    let roboflow = dataset.join(split).join("images");
    if roboflow.is_dir() {
        return Ok((roboflow, dataset.join(split).join("labels")));
    }
    let ultralytics = dataset.join("images").join(split);
    if ultralytics.is_dir() {
        return Ok((ultralytics, dataset.join("labels").join(split)));
    }
    Err(BadInput(format!(
        "split {split}: neither {} nor {} is a folder",
        roboflow.display(),
        ultralytics.display()
    )))
}

/// The split's images, sorted by name, with their target boxes.
fn labelled_images(dataset: &Path, split: &str, target_id: usize) -> Result<Vec<Labelled>> {
    let (dir, labels) = split_folders(dataset, split)?;
    let entries = std::fs::read_dir(&dir)
        .map_err(|e| BadInput(format!("cannot read {}: {e}", dir.display())))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| has_image_extension(p))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(BadInput(format!("{}: no images", dir.display())).into());
    }
    paths
        .into_iter()
        .map(|image| {
            // Roboflow's names hold dots (`a_jpg.rf.0123.jpg`): the label is
            // the whole stem plus `.txt`, not the stem with its last part
            // swapped.
            let mut name = image.file_stem().unwrap_or_default().to_os_string();
            name.push(".txt");
            let label = labels.join(name);
            let targets = read_labels(&label, target_id)?;
            Ok(Labelled { image, targets })
        })
        .collect()
}

/// The boxes of class `target_id` in a label file (none when it is missing).
fn read_labels(path: &Path, target_id: usize) -> Result<Vec<[f64; 4]>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let mut boxes = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let bad = || {
            BadInput(format!(
                "{}:{}: not a YOLO label line",
                path.display(),
                n + 1
            ))
        };
        let class: usize = fields[0].parse().map_err(|_| bad())?;
        let v: Vec<f64> = fields[1..]
            .iter()
            .map(|f| f.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        let b = match v.len() {
            4 => [
                v[0] - v[2] / 2.0,
                v[1] - v[3] / 2.0,
                v[0] + v[2] / 2.0,
                v[1] + v[3] / 2.0,
            ],
            n if n >= 6 && n % 2 == 0 => {
                let (xs, ys): (Vec<f64>, Vec<f64>) =
                    v.chunks_exact(2).map(|p| (p[0], p[1])).unzip();
                let lo = |s: &[f64]| s.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = |s: &[f64]| s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                [lo(&xs), lo(&ys), hi(&xs), hi(&ys)]
            }
            _ => return Err(bad().into()),
        };
        if class == target_id {
            boxes.push(b);
        }
    }
    Ok(boxes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(confidence: f32, true_positive: bool) -> Scored {
        Scored {
            confidence,
            true_positive,
        }
    }

    #[test]
    fn ap_of_perfect_and_of_useless_detections() {
        let (ap, _) = average_precision(&mut [s(0.9, true), s(0.8, true)], 2);
        assert!((ap - 1.0).abs() < 1e-12);
        let (ap, _) = average_precision(&mut [s(0.9, false), s(0.8, false)], 2);
        assert_eq!(ap, 0.0);
        // Nothing to find: nothing to score.
        assert_eq!(average_precision(&mut [s(0.9, false)], 0).0, 0.0);
    }

    #[test]
    fn ap_interpolates_precision_from_the_right() {
        // By confidence: TP, FP, TP of 4 truths. Recall 0.25 at precision
        // 1, then 0.5 at 2/3.
        let (ap, curve) = average_precision(&mut [s(0.5, true), s(0.9, true), s(0.7, false)], 4);
        assert_eq!(curve.len(), 3);
        assert!((ap - (0.25 * 1.0 + 0.25 * 2.0 / 3.0)).abs() < 1e-12, "{ap}");
        // A late true positive lifts the precision of the steps before it.
        let (ap, _) = average_precision(
            &mut [s(0.9, false), s(0.8, true), s(0.7, false), s(0.6, true)],
            2,
        );
        assert!((ap - (0.5 * 0.5 + 0.5 * 0.5)).abs() < 1e-12, "{ap}");
    }

    #[test]
    fn figures_at_a_higher_threshold_are_those_of_the_detections_above_it() {
        let tally = Tally {
            scored: vec![s(0.9, true), s(0.5, false), s(0.3, true)],
            target_boxes: 2,
            false_scores: vec![0.8, 0.35, 0.3],
            ..Tally::default()
        };
        let frame = BoardFrameResult {
            image: "frame.png".into(),
            size_px: [8, 8],
            objects_by_food: BTreeMap::new(),
            objects: vec![
                ("carrot".into(), 0.7, [0.0; 4]),
                ("carrot".into(), 0.28, [0.0; 4]),
            ],
        };
        let carrots = |r: &AtThreshold| {
            r.board_frame_objects_by_food
                .as_ref()
                .and_then(|m| m.get("carrot").copied())
        };
        let low = tally.at(0.25, 2, Some(&frame));
        assert!((low.target_recall - 1.0).abs() < 1e-12);
        assert!((low.false_detections_per_image_without_target - 1.5).abs() < 1e-12);
        assert_eq!(carrots(&low), Some(2));
        let high = tally.at(0.4, 2, Some(&frame));
        // Only the 0.9 true positive and the 0.5 false one are left.
        assert!((high.target_ap50 - 0.5).abs() < 1e-12, "{high:?}");
        assert!((high.target_recall - 0.5).abs() < 1e-12);
        assert!((high.false_detections_per_image_without_target - 0.5).abs() < 1e-12);
        assert_eq!(carrots(&high), Some(1));
        // The threshold is strict, as the decoder's.
        assert_eq!(
            tally
                .at(0.8, 2, None)
                .false_detections_per_image_without_target,
            0.0
        );
    }

    #[test]
    fn detections_under_the_configured_threshold_are_ranked_but_not_counted() {
        let d = |class_name: &str, confidence: f32, bbox_px: [f32; 4]| Detection {
            class_id: 0,
            class_name: class_name.into(),
            confidence,
            bbox_px,
        };
        let mut tally = Tally {
            threshold: 0.25,
            ..Tally::default()
        };
        let empty = Labelled {
            image: "lime.jpg".into(),
            targets: Vec::new(),
        };
        tally.add(
            &empty,
            &[d("apple", 0.8, [0.0; 4]), d("apple", 0.1, [0.0; 4])],
            [10, 10],
            "apple",
        );
        assert_eq!(tally.false_above(tally.threshold), 1);
        assert_eq!(tally.false_by_food.get("apple"), Some(&1));
        assert_eq!(tally.false_scores.len(), 2);
        let apple = Labelled {
            image: "apple.jpg".into(),
            targets: vec![[0.0, 0.0, 0.5, 0.5]],
        };
        tally.add(
            &apple,
            &[
                d("apple", 0.1, [0.0, 0.0, 5.0, 5.0]),
                d("carrot", 0.2, [5.0, 5.0, 9.0, 9.0]),
            ],
            [10, 10],
            "apple",
        );
        // The low-scored apple is the one true positive, ranked.
        assert_eq!(tally.scored.len(), 1);
        assert!(tally.scored[0].true_positive);
        assert_eq!(tally.other_food_with_target, 0);
        assert_eq!(tally.at(0.25, 1, None).target_recall, 0.0);
    }

    #[test]
    fn thresholds_below_the_configured_one_are_refused() {
        assert_eq!(
            thresholds_from(&[0.5, 0.3, 0.3], 0.25).expect("valid"),
            vec![0.3, 0.5]
        );
        let e = thresholds_from(&[0.2, 0.4], 0.25)
            .expect_err("below")
            .to_string();
        assert!(e.contains("0.2") && e.contains("conf_threshold"), "{e}");
        assert!(thresholds_from(&[1.5], 0.25).is_err());
        assert!(thresholds_from(&[], 0.25).expect("none").is_empty());
    }

    #[test]
    fn boxes_overlap() {
        assert!((iou(&[0.0, 0.0, 2.0, 2.0], &[1.0, 0.0, 3.0, 2.0]) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(iou(&[0.0, 0.0, 1.0, 1.0], &[2.0, 2.0, 3.0, 3.0]), 0.0);
    }

    #[test]
    fn class_names_in_each_form() {
        let dir = std::env::temp_dir().join(format!("robochop-yaml-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let file = dir.join("data.yaml");
        for (text, want) in [
            ("nc: 2\nnames: ['Apple', \"Lime\"]\n", vec!["Apple", "Lime"]),
            (
                "names:\n  - Apple\n  - Lime\nnc: 2\n",
                vec!["Apple", "Lime"],
            ),
            ("names:\n  0: Apple\n  1: Lime\n", vec!["Apple", "Lime"]),
            ("names: {1: 'Lime', 0: Apple}\n", vec!["Apple", "Lime"]),
        ] {
            std::fs::write(&file, text).expect("written");
            assert_eq!(class_names(&file).expect("names"), want, "{text}");
        }
        std::fs::write(&file, "nc: 2\n").expect("written");
        let e = class_names(&file).expect_err("no names").to_string();
        assert!(e.contains("data.yaml") && e.contains("names"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn labels_are_found_for_dotted_names() {
        let dir = std::env::temp_dir().join(format!("robochop-split-{}", std::process::id()));
        let split = dir.join("test");
        std::fs::create_dir_all(split.join("images")).expect("a folder");
        std::fs::create_dir_all(split.join("labels")).expect("a folder");
        std::fs::write(split.join("images/a_jpg.rf.01ab.jpg"), b"not read here").expect("written");
        std::fs::write(split.join("images/b.png"), b"not read here").expect("written");
        std::fs::write(split.join("labels/a_jpg.rf.01ab.txt"), "0 0.5 0.5 0.2 0.2")
            .expect("written");
        let images = labelled_images(&dir, "test", 0).expect("the split");
        assert_eq!(images.len(), 2);
        assert_eq!(images[0].targets.len(), 1);
        assert!(images[1].targets.is_empty());
        // Ultralytics' layout reads the same.
        std::fs::create_dir_all(dir.join("images")).expect("a folder");
        std::fs::create_dir_all(dir.join("labels")).expect("a folder");
        std::fs::rename(split.join("images"), dir.join("images/val")).expect("moved");
        std::fs::rename(split.join("labels"), dir.join("labels/val")).expect("moved");
        let images = labelled_images(&dir, "val", 0).expect("the split");
        assert_eq!(images.len(), 2);
        assert_eq!(images[0].targets.len(), 1);
        let e = labelled_images(&dir, "test", 0)
            .err()
            .map(|e| e.to_string());
        assert!(e.is_some_and(|e| e.contains("images/test")));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn label_lines_boxes_and_polygons() {
        let dir = std::env::temp_dir().join(format!("robochop-labels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let file = dir.join("a.txt");
        std::fs::write(
            &file,
            "0 0.5 0.5 0.2 0.4\n3 0.1 0.1 0.1 0.1\n0 0.1 0.2 0.3 0.2 0.2 0.6\n",
        )
        .expect("written");
        let b = read_labels(&file, 0).expect("boxes");
        assert_eq!(b.len(), 2);
        assert!((b[0][0] - 0.4).abs() < 1e-12 && (b[0][3] - 0.7).abs() < 1e-12);
        assert_eq!(b[1], [0.1, 0.2, 0.3, 0.6]);
        assert!(
            read_labels(&dir.join("missing.txt"), 0)
                .expect("none")
                .is_empty()
        );
        std::fs::write(&file, "0 0.5 x 0.2 0.4\n").expect("written");
        let e = read_labels(&file, 0).expect_err("bad").to_string();
        assert!(e.contains("a.txt:1"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
