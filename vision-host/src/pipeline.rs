//! The vision pipeline of one frame: detect, segment each box, label and
//! merge, measure the masks.
//!
//! Two segmentation modes ([`SegmentMode`]), both real:
//! - `paper`, as RoboChop ran it: for each detector box, the crop is encoded
//!   and SAM's automatic mask generator runs on it ([`crate::automatic_masks`]);
//!   its masks go through label-and-merge. One encoder pass and
//!   `points_per_side^2` decoder passes per object: the scaling limit the
//!   paper named.
//! - `fast`: the whole frame is encoded once, and the decoder is prompted
//!   with each box (plus `points_per_box` points inside it); those masks go
//!   through label-and-merge. One encoder pass per observation.
//!
//! In both modes, when the segmenter offers no mask for a box (the
//! generator's filters rejected everything) the box itself prompts the
//! decoder once more on the same embedding, so no detected object is
//! dropped for want of a mask; [`SceneObject::fallback`] says so.

use std::time::{Duration, Instant};

use image::RgbImage;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use crate::automatic_masks::{self, AutoMaskConfig};
use crate::checks;
use crate::detector::{Detection, Detector};
use crate::error::VisionError;
use crate::label_merge::{self, MergeConfig, MergeOutcome};
use crate::mask_geometry::{BinaryMask, GeometryConfig, MaskGeometry};
use crate::mask_nms;
use crate::segmenter::{ImageEmbedding, PointLabel, Prompt, Segmenter};

/// How masks are found for the detector's boxes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SegmentMode {
    /// The automatic mask generator on each box's crop (the original).
    Paper,
    /// One encoder pass per frame, the decoder prompted per box.
    #[default]
    Fast,
}

impl SegmentMode {
    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            SegmentMode::Paper => "paper",
            SegmentMode::Fast => "fast",
        }
    }
}

impl std::str::FromStr for SegmentMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(SegmentMode::Paper),
            "fast" => Ok(SegmentMode::Fast),
            other => Err(format!(
                "unknown mode `{other}`; expected `paper` or `fast`"
            )),
        }
    }
}

/// Pipeline settings (the models are loaded by the caller).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// Segmentation mode.
    pub mode: SegmentMode,
    /// Crops (paper mode, and the classification window in both modes) are
    /// the box grown by this fraction of its size on every side.
    pub crop_margin: f64,
    /// Smallest crop side, pixels: a tiny box is grown to this so the
    /// encoder does not magnify it beyond what it was trained for.
    pub min_crop_px: u32,
    /// Fast mode: extra prompts per box, the box plus one point each, spread
    /// along the box's long axis (0 = the box prompt alone).
    pub points_per_box: u32,
    /// The automatic mask generator (paper mode).
    pub automatic_masks: AutoMaskConfig,
    /// Label-and-merge.
    pub merge: MergeConfig,
    /// Two merged masks of the same food with at least this IoU are one
    /// piece seen by two boxes; the less confident goes (above 1: off).
    pub duplicate_mask_iou: f64,
    /// Two merged masks of different foods with at least this IoU are one
    /// piece read as two foods; the less confident reading goes (above 1:
    /// off).
    pub other_food_mask_iou: f64,
    /// A mask with at least this fraction of its area inside exactly one
    /// other mask of its food is the same piece (the less confident of the
    /// two goes); a mask with two or more such masks inside is a box over
    /// touching pieces and goes instead (above 1: off).
    pub nested_mask_fraction: f64,
    /// A candidate mask needs at least this fraction of its area inside the
    /// detector's box: the crop is larger than the box, and a mask mostly
    /// outside it is a neighbour or the board, not the boxed object (0: off).
    pub min_mask_in_box: f64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            mode: SegmentMode::Fast,
            crop_margin: 0.1,
            min_crop_px: 160,
            points_per_box: 0,
            automatic_masks: AutoMaskConfig::default(),
            merge: MergeConfig::default(),
            duplicate_mask_iou: 0.6,
            other_food_mask_iou: 0.7,
            nested_mask_fraction: 0.6,
            min_mask_in_box: 0.5,
        }
    }
}

impl PipelineConfig {
    /// Checks the ranges (named as in the vision-host TOML's `[pipeline]`
    /// section).
    pub fn validate(&self) -> Result<(), VisionError> {
        checks::within("pipeline.crop_margin", self.crop_margin, 0.0, 1.0)?;
        checks::above_zero(
            "pipeline.duplicate_mask_iou",
            self.duplicate_mask_iou,
            " (above 1 turns it off)",
        )?;
        checks::above_zero(
            "pipeline.other_food_mask_iou",
            self.other_food_mask_iou,
            " (above 1 turns it off)",
        )?;
        checks::above_zero(
            "pipeline.nested_mask_fraction",
            self.nested_mask_fraction,
            " (above 1 turns it off)",
        )?;
        checks::within("pipeline.min_mask_in_box", self.min_mask_in_box, 0.0, 1.0)?;
        checks::within("pipeline.points_per_box", self.points_per_box, 0, 16)?;
        self.automatic_masks.validate()?;
        self.merge.validate()
    }
}

/// One object found in the frame.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// The detection (class, confidence, box in pixels).
    pub detection: Detection,
    /// The food of the class name, when it is one the planner knows.
    pub food: Option<FoodClass>,
    /// The merged mask at the frame's size.
    pub mask: BinaryMask,
    /// Its geometry, `None` for an empty mask.
    pub geometry: Option<MaskGeometry>,
    /// How label-and-merge decided.
    pub merge: MergeOutcome,
    /// The box had to prompt the decoder because the segmenter offered no mask.
    pub fallback: bool,
}

impl mask_nms::MaskedObject for SceneObject {
    fn food(&self) -> Option<FoodClass> {
        self.food
    }
    fn confidence(&self) -> f32 {
        self.detection.confidence
    }
    fn bbox_px(&self) -> [f32; 4] {
        self.detection.bbox_px
    }
    fn mask(&self) -> &BinaryMask {
        &self.mask
    }
}

/// Time spent per stage on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimings {
    /// The detector on the frame.
    pub detect: Duration,
    /// Encoder and decoder passes (including the automatic generator).
    pub segment: Duration,
    /// Label-and-merge classification and merging.
    pub merge: Duration,
    /// Mask geometry.
    pub geometry: Duration,
    /// All of it.
    pub total: Duration,
}

/// Work counts per frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StageCounts {
    /// Encoder passes.
    pub encoder_runs: usize,
    /// Decoder passes.
    pub decoder_runs: usize,
    /// Detector passes on pasted masks.
    pub classifications: usize,
    /// Detections dropped as a second mask of a piece already found.
    pub duplicates: usize,
}

/// The result for one frame.
#[derive(Debug, Clone)]
pub struct SceneResult {
    /// Frame size: width, height.
    pub size: [u32; 2],
    /// The objects, in the detector's order (best first).
    pub objects: Vec<SceneObject>,
    /// Per-stage time.
    pub timings: StageTimings,
    /// Per-stage work.
    pub counts: StageCounts,
    /// The mode used.
    pub mode: SegmentMode,
}

/// A crop window: x0, y0, width, height in frame pixels.
type Window = [u32; 4];

fn crop_window(bbox: [f32; 4], margin: f64, min_side: u32, width: u32, height: u32) -> Window {
    let [x0, y0, x1, y1] = bbox.map(f64::from);
    let (bw, bh) = ((x1 - x0).max(1.0), (y1 - y0).max(1.0));
    let grow = |lo: f64, hi: f64, size: f64, limit: u32| -> (u32, u32) {
        let mut a = lo - margin * size;
        let mut b = hi + margin * size;
        let min = f64::from(min_side.min(limit));
        if b - a < min {
            let c = 0.5 * (a + b);
            a = c - 0.5 * min;
            b = c + 0.5 * min;
        }
        // Shift inside the frame, then clip.
        if a < 0.0 {
            b -= a;
            a = 0.0;
        }
        if b > f64::from(limit) {
            a -= b - f64::from(limit);
            b = f64::from(limit);
        }
        let a = a.max(0.0).floor() as u32;
        let b = (b.ceil() as u32).clamp(a + 1, limit);
        (a, b - a)
    };
    let (cx, cw) = grow(x0, x1, bw, width);
    let (cy, ch) = grow(y0, y1, bh, height);
    [cx, cy, cw, ch]
}

fn crop_image(image: &RgbImage, w: &Window) -> RgbImage {
    image::imageops::crop_imm(image, w[0], w[1], w[2], w[3]).to_image()
}

/// Detector, segmenter and settings.
#[derive(Debug)]
pub struct VisionPipeline {
    detector: Detector,
    segmenter: Segmenter,
    config: PipelineConfig,
    geometry: GeometryConfig,
}

impl VisionPipeline {
    /// A pipeline from loaded models.
    pub fn new(
        detector: Detector,
        segmenter: Segmenter,
        config: PipelineConfig,
    ) -> Result<VisionPipeline, VisionError> {
        config.validate()?;
        Ok(VisionPipeline {
            detector,
            segmenter,
            config,
            geometry: GeometryConfig {
                max_contour_points: robochop_shared::messages::MAX_CONTOUR_POINTS,
                ..GeometryConfig::default()
            },
        })
    }

    /// The settings.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Switches the segmentation mode.
    pub fn set_mode(&mut self, mode: SegmentMode) {
        self.config.mode = mode;
    }

    /// The detector (for its class names and thresholds).
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    /// The segmenter.
    pub fn segmenter(&self) -> &Segmenter {
        &self.segmenter
    }

    /// Runs the whole pipeline on a frame.
    pub fn process(&mut self, image: &RgbImage) -> Result<SceneResult, VisionError> {
        let t0 = Instant::now();
        let (width, height) = (image.width(), image.height());
        let detections = self.detector.detect(image)?;
        let mut timings = StageTimings {
            detect: t0.elapsed(),
            ..StageTimings::default()
        };
        let mut counts = StageCounts::default();
        let mode = self.config.mode;
        // Fast mode: one embedding of the whole frame, shared by every box.
        let frame_embedding = if mode == SegmentMode::Fast && !detections.is_empty() {
            let t = Instant::now();
            let e = self.segmenter.embed(image)?;
            counts.encoder_runs += 1;
            timings.segment += t.elapsed();
            Some(e)
        } else {
            None
        };
        let mut objects = Vec::with_capacity(detections.len());
        for det in detections {
            let window = crop_window(
                det.bbox_px,
                self.config.crop_margin,
                self.config.min_crop_px,
                width,
                height,
            );
            let crop = crop_image(image, &window);
            let t = Instant::now();
            let (candidates, embedding_for_fallback) = match &frame_embedding {
                Some(frame) => {
                    let masks = self.fast_candidates(frame, &det, &window, &mut counts)?;
                    (masks, None)
                }
                None => {
                    let emb = self.segmenter.embed(&crop)?;
                    counts.encoder_runs += 1;
                    let (auto, stats) = automatic_masks::generate(
                        &mut self.segmenter,
                        &emb,
                        &self.config.automatic_masks,
                    )?;
                    counts.decoder_runs += stats.prompts;
                    (auto.into_iter().map(|m| m.mask).collect(), Some(emb))
                }
            };
            timings.segment += t.elapsed();

            let t = Instant::now();
            let local_box = [
                f64::from(det.bbox_px[0]) - f64::from(window[0]),
                f64::from(det.bbox_px[1]) - f64::from(window[1]),
                f64::from(det.bbox_px[2]) - f64::from(window[0]),
                f64::from(det.bbox_px[3]) - f64::from(window[1]),
            ];
            let candidates = keep_mostly_in_box(candidates, local_box, self.config.min_mask_in_box);
            let merged = label_merge::label_and_merge(
                &mut self.detector,
                &crop,
                &candidates,
                det.class_id,
                &self.config.merge,
            )?;
            counts.classifications += merged.classifications;
            timings.merge += t.elapsed();

            let (window_mask, outcome, fallback) = if merged.outcome == MergeOutcome::Empty {
                let t = Instant::now();
                let emb = match embedding_for_fallback {
                    Some(e) => e,
                    None => {
                        counts.encoder_runs += 1;
                        self.segmenter.embed(&crop)?
                    }
                };
                let best = best_of(self.segmenter.decode(&emb, &Prompt::from_box(local_box))?);
                counts.decoder_runs += 1;
                timings.segment += t.elapsed();
                (best, MergeOutcome::Empty, true)
            } else {
                (merged.mask, merged.outcome, false)
            };

            let t = Instant::now();
            let mask = BinaryMask::place(&window_mask, window[0], window[1], width, height);
            timings.merge += t.elapsed();
            objects.push(SceneObject {
                food: FoodClass::from_name(&det.class_name),
                detection: det,
                mask,
                geometry: None,
                merge: outcome,
                fallback,
            });
        }
        let t = Instant::now();
        counts.duplicates = mask_nms::suppress(&mut objects, self.config.duplicate_mask_iou)
            + mask_nms::suppress_other_food(&mut objects, self.config.other_food_mask_iou)
            + mask_nms::suppress_nested(&mut objects, self.config.nested_mask_fraction);
        timings.merge += t.elapsed();
        let t = Instant::now();
        for obj in &mut objects {
            obj.geometry = MaskGeometry::compute(&obj.mask, &self.geometry);
        }
        timings.geometry += t.elapsed();
        timings.total = t0.elapsed();
        Ok(SceneResult {
            size: [width, height],
            objects,
            timings,
            counts,
            mode,
        })
    }

    /// Fast mode's candidates for one box, cropped to its window.
    fn fast_candidates(
        &mut self,
        frame: &ImageEmbedding,
        det: &Detection,
        window: &Window,
        counts: &mut StageCounts,
    ) -> Result<Vec<BinaryMask>, VisionError> {
        let bbox = det.bbox_px.map(f64::from);
        let mut prompts = vec![Prompt::from_box(bbox)];
        let n = self.config.points_per_box;
        let (bw, bh) = (bbox[2] - bbox[0], bbox[3] - bbox[1]);
        for k in 0..n {
            // Points spread along the box's long axis, inside its middle.
            let f = (f64::from(k) + 1.0) / (f64::from(n) + 1.0);
            let p = if bw >= bh {
                [bbox[0] + f * bw, 0.5 * (bbox[1] + bbox[3])]
            } else {
                [0.5 * (bbox[0] + bbox[2]), bbox[1] + f * bh]
            };
            prompts.push(Prompt::from_box(bbox).with_point(p, PointLabel::Foreground));
        }
        let mut scored: Vec<(f32, BinaryMask)> = Vec::new();
        for prompt in &prompts {
            counts.decoder_runs += 1;
            for pred in self.segmenter.decode(frame, prompt)? {
                let m = pred
                    .to_mask()
                    .crop(window[0], window[1], window[2], window[3]);
                if m.area() > 0 {
                    scored.push((pred.predicted_iou, m));
                }
            }
        }
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        Ok(scored.into_iter().map(|(_, m)| m).collect())
    }
}

/// The best-scored mask of a decode, or an empty one.
/// The candidates with at least `min_fraction` of their area inside `bbox`
/// (crop pixels, x0, y0, x1, y1); empty masks go too.
fn keep_mostly_in_box(
    candidates: Vec<BinaryMask>,
    bbox: [f64; 4],
    min_fraction: f64,
) -> Vec<BinaryMask> {
    if min_fraction <= 0.0 {
        return candidates;
    }
    candidates
        .into_iter()
        .filter(|m| {
            let (mut inside, mut all) = (0u64, 0u64);
            let w = m.width() as usize;
            for (i, _) in m.as_slice().iter().enumerate().filter(|(_, b)| **b) {
                all += 1;
                let (u, v) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                inside += u64::from(u >= bbox[0] && u <= bbox[2] && v >= bbox[1] && v <= bbox[3]);
            }
            all > 0 && inside as f64 >= min_fraction * all as f64
        })
        .collect()
}

fn best_of(preds: Vec<crate::segmenter::MaskPrediction>) -> BinaryMask {
    preds
        .into_iter()
        .max_by(|a, b| a.predicted_iou.total_cmp(&b.predicted_iou))
        .map(|p| p.to_mask())
        .unwrap_or_else(|| BinaryMask::new(0, 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_windows_grow_and_stay_inside() {
        // A 100x50 box with 10 % margin.
        let w = crop_window([100.0, 100.0, 200.0, 150.0], 0.1, 0, 640, 480);
        assert_eq!(w, [90, 95, 120, 60]);
        // A tiny box grows to the minimum side, shifted inside the frame.
        let w = crop_window([0.0, 470.0, 10.0, 480.0], 0.1, 160, 640, 480);
        assert_eq!(w, [0, 320, 160, 160]);
        // Never larger than the frame.
        let w = crop_window([0.0, 0.0, 640.0, 480.0], 0.5, 160, 640, 480);
        assert_eq!(w, [0, 0, 640, 480]);
    }

    #[test]
    fn candidates_mostly_outside_the_box_go() {
        let rect = |x0: u32, x1: u32| {
            BinaryMask::from_fn(100, 50, move |u, v| (x0..x1).contains(&u) && v < 20)
        };
        let kept = keep_mostly_in_box(
            vec![
                rect(10, 40),
                rect(30, 90),
                rect(60, 90),
                BinaryMask::new(100, 50),
            ],
            [0.0, 0.0, 50.0, 50.0],
            0.5,
        );
        // Inside, a third inside (goes), outside (goes), empty (goes).
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].area(), 30 * 20);
        assert_eq!(
            keep_mostly_in_box(vec![rect(60, 90)], [0.0, 0.0, 50.0, 50.0], 0.0).len(),
            1
        );
    }

    #[test]
    fn modes_parse() {
        assert_eq!("paper".parse::<SegmentMode>(), Ok(SegmentMode::Paper));
        assert_eq!("fast".parse::<SegmentMode>(), Ok(SegmentMode::Fast));
        assert!("slow".parse::<SegmentMode>().is_err());
    }

    #[test]
    fn config_ranges() {
        assert!(PipelineConfig::default().validate().is_ok());
        let bad = PipelineConfig {
            crop_margin: 2.0,
            ..PipelineConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
