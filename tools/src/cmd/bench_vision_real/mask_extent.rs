//! The segmenter on real photographs, judged by extent.
//!
//! Labelled photo sets hold boxes, not outlines, so a mask is judged by the
//! box around it: the whole pipeline runs on each photo with a target, and
//! each labelled box the detector found (box IoU at least 0.5, most
//! confident first) is compared with the bounding box of the mask the
//! pipeline gave that detection. A mask that follows a colour patch (the
//! red cheek of an apple, a highlight) or spills onto the table shows as a
//! low IoU; errors inside the box (a hole, a wrong edge within it) do not.

use robochop_vision::mask_geometry::BinaryMask;
use serde::Serialize;

use super::iou;

/// A labelled box is found by a detection whose box overlaps it this much.
const FOUND_IOU: f64 = 0.5;

/// A mask whose box overlaps the labelled one this much spans the object.
const TIGHT_IOU: f64 = 0.75;

/// One object the pipeline found: its food, score, box and mask.
pub struct Masked<'a> {
    /// The detector's class name.
    pub food: &'a str,
    /// The detection's score.
    pub confidence: f32,
    /// The detection's box, pixels `[x0, y0, x1, y1]`.
    pub bbox_px: [f32; 4],
    /// Its mask, at the photo's size.
    pub mask: &'a BinaryMask,
}

/// The figures over every labelled box that was found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MaskExtent {
    /// Labelled boxes found by the pipeline (each with a mask judged).
    pub masks: usize,
    /// Mean IoU of a mask's bounding box with its labelled box.
    pub box_iou_mean: f64,
    /// Its median.
    pub box_iou_p50: f64,
    /// Share of the masks whose box has IoU at least 0.75 with the label's.
    pub share_box_iou_at_least_0_75: f64,
    /// Mean of mask area over labelled box area (a disc fills 0.785 of its
    /// square box; a sliver of colour far less).
    pub fill_mean: f64,
}

/// The IoUs and fills gathered photo by photo.
#[derive(Debug, Default)]
pub struct MaskTally {
    ious: Vec<f64>,
    fills: Vec<f64>,
}

impl MaskTally {
    /// Adds one photo: `targets_px` its labelled boxes in pixels, `found`
    /// the pipeline's objects, `food` the detector's name of the target.
    pub fn add(&mut self, targets_px: &[[f64; 4]], found: &[Masked<'_>], food: &str) {
        let mut mine: Vec<&Masked<'_>> = found.iter().filter(|m| m.food == food).collect();
        mine.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
        let mut used = vec![false; targets_px.len()];
        for m in mine {
            let b = m.bbox_px.map(f64::from);
            let best = targets_px
                .iter()
                .enumerate()
                .filter(|(i, _)| !used[*i])
                .map(|(i, t)| (i, iou(&b, t)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((i, overlap)) = best else { break };
            if overlap < FOUND_IOU {
                continue;
            }
            used[i] = true;
            let t = targets_px[i];
            let label_area = ((t[2] - t[0]) * (t[3] - t[1])).max(1.0);
            let (box_iou, fill) = match m.mask.bounding_box() {
                // Inclusive pixel bounds: the box ends past the last pixel.
                Some([u0, v0, u1, v1]) => {
                    let mb = [u0, v0, u1 + 1, v1 + 1].map(f64::from);
                    (iou(&mb, &t), m.mask.area() as f64 / label_area)
                }
                None => (0.0, 0.0),
            };
            self.ious.push(box_iou);
            self.fills.push(fill);
        }
    }

    /// The figures, `None` when no labelled box was found.
    pub fn summary(&self) -> Option<MaskExtent> {
        let n = self.ious.len();
        if n == 0 {
            return None;
        }
        let mut sorted = self.ious.clone();
        sorted.sort_by(f64::total_cmp);
        Some(MaskExtent {
            masks: n,
            box_iou_mean: self.ious.iter().sum::<f64>() / n as f64,
            box_iou_p50: sorted[n / 2],
            share_box_iou_at_least_0_75: self.ious.iter().filter(|&&x| x >= TIGHT_IOU).count()
                as f64
                / n as f64,
            fill_mean: self.fills.iter().sum::<f64>() / n as f64,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 x 100 photo's mask holding the rectangle `[u0, v0, u1, v1)`.
    fn rect(r: [u32; 4]) -> BinaryMask {
        BinaryMask::from_fn(100, 100, |u, v| {
            u >= r[0] && u < r[2] && v >= r[1] && v < r[3]
        })
    }

    fn masked<'a>(
        food: &'a str,
        confidence: f32,
        bbox_px: [f32; 4],
        mask: &'a BinaryMask,
    ) -> Masked<'a> {
        Masked {
            food,
            confidence,
            bbox_px,
            mask,
        }
    }

    #[test]
    fn a_mask_that_fills_its_label_scores_one_and_a_colour_patch_less() {
        let label = [[10.0, 10.0, 50.0, 50.0], [60.0, 60.0, 90.0, 90.0]];
        let whole = rect([10, 10, 50, 50]);
        // The detector boxed the second apple right but its mask took only
        // the left third (a red cheek).
        let patch = rect([60, 60, 70, 90]);
        let found = [
            masked("apple", 0.9, [10.0, 10.0, 50.0, 50.0], &whole),
            masked("apple", 0.8, [61.0, 60.0, 90.0, 89.0], &patch),
        ];
        let mut tally = MaskTally::default();
        tally.add(&label, &found, "apple");
        let s = tally.summary().expect("two found");
        assert_eq!(s.masks, 2);
        assert!(
            (s.box_iou_mean - (1.0 + 1.0 / 3.0) / 2.0).abs() < 1e-9,
            "{s:?}"
        );
        assert_eq!(s.share_box_iou_at_least_0_75, 0.5);
        assert!(
            (s.fill_mean - (1.0 + 1.0 / 3.0) / 2.0).abs() < 1e-9,
            "{s:?}"
        );
    }

    #[test]
    fn boxes_not_found_and_other_foods_are_not_judged() {
        let label = [[10.0, 10.0, 50.0, 50.0]];
        let m = rect([10, 10, 50, 50]);
        let found = [
            // Another food on the apple, and an apple box beside it.
            masked("carrot", 0.9, [10.0, 10.0, 50.0, 50.0], &m),
            masked("apple", 0.7, [40.0, 40.0, 90.0, 90.0], &m),
        ];
        let mut tally = MaskTally::default();
        tally.add(&label, &found, "apple");
        assert!(tally.summary().is_none());
    }
}
