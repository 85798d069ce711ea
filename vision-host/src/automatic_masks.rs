//! SAM's automatic mask generator, as RoboChop ran it on each detector crop:
//! a regular grid of single-point prompts, each mask kept only if the
//! decoder's predicted IoU and the mask's stability score pass their
//! thresholds, then non-maximum suppression on the masks' boxes.
//!
//! SAM's defaults are the defaults here. Multi-crop layers (SAM's
//! `crop_n_layers`, 0 by default) and small-region removal
//! (`min_mask_region_area`, 0 by default) are not implemented: at their
//! defaults they do nothing.

use serde::{Deserialize, Serialize};

use crate::checks;
use crate::error::VisionError;
use crate::mask_geometry::BinaryMask;
use crate::segmenter::{ImageEmbedding, MaskPrediction, Prompt, Segmenter};

/// The generator's settings (SAM's `SamAutomaticMaskGenerator` names).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoMaskConfig {
    /// Grid points along each side (SAM: 32, so 1024 prompts).
    pub points_per_side: u32,
    /// Keep masks whose predicted IoU is at least this (SAM: 0.88).
    pub pred_iou_thresh: f32,
    /// Keep masks whose stability score is at least this (SAM: 0.95).
    pub stability_score_thresh: f32,
    /// Logit offset of the stability score (SAM: 1.0).
    pub stability_score_offset: f32,
    /// Box IoU above which the lower-scored mask is dropped (SAM: 0.7).
    pub box_nms_thresh: f32,
}

impl Default for AutoMaskConfig {
    fn default() -> Self {
        Self {
            points_per_side: 32,
            pred_iou_thresh: 0.88,
            stability_score_thresh: 0.95,
            stability_score_offset: 1.0,
            box_nms_thresh: 0.7,
        }
    }
}

impl AutoMaskConfig {
    /// Checks the ranges (named as in the vision-host TOML's
    /// `[pipeline.automatic_masks]` section).
    pub fn validate(&self) -> Result<(), VisionError> {
        checks::within(
            "pipeline.automatic_masks.points_per_side",
            self.points_per_side,
            1,
            128,
        )?;
        for (name, v) in [
            (
                "pipeline.automatic_masks.pred_iou_thresh",
                self.pred_iou_thresh,
            ),
            (
                "pipeline.automatic_masks.stability_score_thresh",
                self.stability_score_thresh,
            ),
            (
                "pipeline.automatic_masks.box_nms_thresh",
                self.box_nms_thresh,
            ),
        ] {
            checks::within(name, v, 0.0, 1.0)?;
        }
        if self.stability_score_offset.is_finite() && self.stability_score_offset >= 0.0 {
            Ok(())
        } else {
            Err(checks::not_allowed(
                "pipeline.automatic_masks.stability_score_offset",
                self.stability_score_offset,
                "a finite number, 0 or more",
            ))
        }
    }
}

/// One mask the generator kept.
#[derive(Debug, Clone)]
pub struct AutoMask {
    /// The mask, at the embedded image's size.
    pub mask: BinaryMask,
    /// Its box: x0, y0, x1, y1 (pixel edges, x1 exclusive).
    pub bbox_px: [u32; 4],
    /// The decoder's predicted IoU.
    pub predicted_iou: f32,
    /// SAM's stability score.
    pub stability: f32,
}

/// Counts of what the generator did, for reports and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct AutoMaskStats {
    /// Point prompts decoded.
    pub prompts: usize,
    /// Masks that passed both filters.
    pub passed_filters: usize,
    /// Masks left after NMS.
    pub kept: usize,
}

/// The grid points of an image of `width` x `height`: cell centres, as
/// SAM's `build_point_grid`.
pub fn point_grid(points_per_side: u32, width: u32, height: u32) -> Vec<[f64; 2]> {
    let n = points_per_side.max(1);
    let step = 1.0 / f64::from(n);
    let mut out = Vec::with_capacity((n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            out.push([
                (f64::from(i) + 0.5) * step * f64::from(width),
                (f64::from(j) + 0.5) * step * f64::from(height),
            ]);
        }
    }
    out
}

/// Box of a mask (`None` when empty).
pub fn mask_box(mask: &BinaryMask) -> Option<[u32; 4]> {
    let (w, h) = (mask.width(), mask.height());
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (i, &m) in mask.as_slice().iter().enumerate() {
        if m {
            let (x, y) = (i as u32 % w, i as u32 / w);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x + 1);
            y1 = y1.max(y + 1);
        }
    }
    (x0 < x1 && y0 < y1 && x1 <= w && y1 <= h).then_some([x0, y0, x1, y1])
}

fn box_iou(a: &[u32; 4], b: &[u32; 4]) -> f32 {
    let iw = a[2].min(b[2]).saturating_sub(a[0].max(b[0]));
    let ih = a[3].min(b[3]).saturating_sub(a[1].max(b[1]));
    let inter = f64::from(iw) * f64::from(ih);
    let area = |r: &[u32; 4]| f64::from(r[2] - r[0]) * f64::from(r[3] - r[1]);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 {
        0.0
    } else {
        (inter / union) as f32
    }
}

/// The masks of a point prompt that the generator judges. SAM's decoder
/// has four mask tokens: the first answers an unambiguous prompt with one
/// mask, the other three give the multimask output, and SAM's generator
/// uses only those three. A four-mask export (segment-anything's with
/// `return_single_mask` off) therefore loses its first mask here; exports
/// with one or three masks keep all.
fn multimask_outputs(preds: Vec<MaskPrediction>) -> impl Iterator<Item = MaskPrediction> {
    let skip = usize::from(preds.len() == 4);
    preds.into_iter().skip(skip)
}

/// Runs the generator on an embedded image.
pub fn generate(
    segmenter: &mut Segmenter,
    embedding: &ImageEmbedding,
    config: &AutoMaskConfig,
) -> Result<(Vec<AutoMask>, AutoMaskStats), VisionError> {
    let [w, h] = embedding.transform().original_size;
    let mut stats = AutoMaskStats::default();
    let mut passed: Vec<AutoMask> = Vec::new();
    for point in point_grid(config.points_per_side, w, h) {
        stats.prompts += 1;
        let preds = segmenter.decode(embedding, &Prompt::from_point(point))?;
        for pred in multimask_outputs(preds) {
            if pred.predicted_iou < config.pred_iou_thresh {
                continue;
            }
            let stability = pred.stability_score(config.stability_score_offset);
            if stability < config.stability_score_thresh {
                continue;
            }
            let mask = pred.to_mask();
            let Some(bbox_px) = mask_box(&mask) else {
                continue;
            };
            passed.push(AutoMask {
                mask,
                bbox_px,
                predicted_iou: pred.predicted_iou,
                stability,
            });
        }
    }
    stats.passed_filters = passed.len();
    // SAM ranks by predicted IoU for the box NMS.
    passed.sort_by(|a, b| b.predicted_iou.total_cmp(&a.predicted_iou));
    let mut kept: Vec<AutoMask> = Vec::new();
    for m in passed {
        if kept
            .iter()
            .all(|k| box_iou(&k.bbox_px, &m.bbox_px) <= config.box_nms_thresh)
        {
            kept.push(m);
        }
    }
    stats.kept = kept.len();
    Ok((kept, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_four_mask_decode_loses_its_single_mask_output() {
        let pred = |iou: f32| MaskPrediction {
            logits: vec![1.0],
            width: 1,
            height: 1,
            predicted_iou: iou,
        };
        let ious = |n: usize| -> Vec<f32> {
            multimask_outputs((0..n).map(|k| pred(k as f32)).collect())
                .map(|p| p.predicted_iou)
                .collect()
        };
        assert_eq!(ious(4), vec![1.0, 2.0, 3.0]);
        assert_eq!(ious(3), vec![0.0, 1.0, 2.0]);
        assert_eq!(ious(1), vec![0.0]);
    }

    #[test]
    fn grid_covers_cell_centres() {
        let g = point_grid(2, 100, 50);
        assert_eq!(
            g,
            vec![[25.0, 12.5], [75.0, 12.5], [25.0, 37.5], [75.0, 37.5]]
        );
        assert_eq!(point_grid(32, 10, 10).len(), 1024);
    }

    #[test]
    fn boxes_of_masks() {
        let m = BinaryMask::from_fn(10, 8, |x, y| (2..5).contains(&x) && (3..7).contains(&y));
        assert_eq!(mask_box(&m), Some([2, 3, 5, 7]));
        assert_eq!(mask_box(&BinaryMask::new(4, 4)), None);
    }

    #[test]
    fn box_iou_values() {
        assert_eq!(box_iou(&[0, 0, 10, 10], &[0, 0, 10, 10]), 1.0);
        assert!((box_iou(&[0, 0, 10, 10], &[5, 0, 15, 10]) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(box_iou(&[0, 0, 1, 1], &[2, 2, 3, 3]), 0.0);
    }

    #[test]
    fn config_ranges() {
        assert!(AutoMaskConfig::default().validate().is_ok());
        let bad = AutoMaskConfig {
            points_per_side: 0,
            ..AutoMaskConfig::default()
        };
        assert!(bad.validate().is_err());
        let bad = AutoMaskConfig {
            pred_iou_thresh: 1.5,
            ..AutoMaskConfig::default()
        };
        assert!(bad.validate().is_err());
    }
}
