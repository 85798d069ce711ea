//! RoboChop's label-and-merge step: which of the segmenter's candidate
//! masks inside a detector box belong to the detected object.
//!
//! Each candidate is pasted on white (every pixel outside the mask set to
//! 255, plus a white border) and classified by the detector. The candidates
//! whose best class is the box's class are OR-ed into one mask; when none
//! is, the largest candidate is kept. A pasted mask on which the detector
//! finds nothing counts as "not the box's class" (it is usually a sliver of
//! board or a fragment too small to recognise).
//!
//! With a single candidate the result is that candidate whatever the
//! classifier says (it is either the match or the largest), so no
//! classification is run: an exact shortcut, not an approximation.

use image::{Rgb, RgbImage};
use serde::{Deserialize, Serialize};

use crate::checks;
use crate::detector::Detector;
use crate::error::VisionError;
use crate::mask_geometry::BinaryMask;

/// Label-and-merge settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MergeConfig {
    /// Classify and merge; when false the best-scored candidate is kept
    /// (plain SAM output, for comparison).
    pub enabled: bool,
    /// White border added around the pasted crop, pixels (the original: 10).
    pub white_border_px: u32,
}

impl Default for MergeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            white_border_px: 10,
        }
    }
}

impl MergeConfig {
    /// Most white border, pixels: the border is added on every side before
    /// the detector letterboxes the pasted crop, so a wide one only shrinks
    /// the object it is meant to frame (and a huge one overflows the image
    /// size).
    pub const MAX_WHITE_BORDER_PX: u32 = 256;

    /// Checks the ranges (named as in the vision-host TOML's
    /// `[pipeline.merge]` section).
    pub fn validate(&self) -> Result<(), VisionError> {
        checks::within(
            "pipeline.merge.white_border_px",
            self.white_border_px,
            0,
            Self::MAX_WHITE_BORDER_PX,
        )
    }
}

/// What classifies a pasted mask: the detector, or a stand-in in tests.
pub trait MaskClassifier {
    /// The best class and its confidence, or `None` when nothing is found.
    fn classify(&mut self, image: &RgbImage) -> Result<Option<(u32, f32)>, VisionError>;
}

impl MaskClassifier for Detector {
    fn classify(&mut self, image: &RgbImage) -> Result<Option<(u32, f32)>, VisionError> {
        // Detections come sorted best first; the original used the first.
        Ok(self
            .detect(image)?
            .first()
            .map(|d| (d.class_id, d.confidence)))
    }
}

/// How the merged mask came about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MergeOutcome {
    /// This many candidates had the box's class and were OR-ed.
    Merged(usize),
    /// None had the box's class; the largest was kept.
    LargestKept,
    /// Only one candidate: kept as it is.
    Single,
    /// Merging disabled: the first (best-scored) candidate was kept.
    Disabled,
    /// No candidates at all.
    Empty,
}

/// The merged mask and how it came about.
#[derive(Debug, Clone)]
pub struct MergeResult {
    /// The mask (the crop's size), empty for [`MergeOutcome::Empty`].
    pub mask: BinaryMask,
    /// How.
    pub outcome: MergeOutcome,
    /// Classifier calls made.
    pub classifications: usize,
}

/// The crop with everything outside `mask` white, inside a white border.
pub fn paste_on_white(crop: &RgbImage, mask: &BinaryMask, border_px: u32) -> RgbImage {
    let (w, h) = (crop.width(), crop.height());
    let mut out = RgbImage::from_pixel(w + 2 * border_px, h + 2 * border_px, Rgb([255, 255, 255]));
    for y in 0..h.min(mask.height()) {
        for x in 0..w.min(mask.width()) {
            if mask.get(i64::from(x), i64::from(y)) {
                out.put_pixel(x + border_px, y + border_px, *crop.get_pixel(x, y));
            }
        }
    }
    out
}

/// Label-and-merge of `candidates` (masks at the crop's size, best-scored
/// first) for a box of class `box_class`.
pub fn label_and_merge(
    classifier: &mut impl MaskClassifier,
    crop: &RgbImage,
    candidates: &[BinaryMask],
    box_class: u32,
    config: &MergeConfig,
) -> Result<MergeResult, VisionError> {
    let empty = || BinaryMask::new(crop.width(), crop.height());
    match candidates {
        [] => {
            return Ok(MergeResult {
                mask: empty(),
                outcome: MergeOutcome::Empty,
                classifications: 0,
            });
        }
        [only] => {
            return Ok(MergeResult {
                mask: only.clone(),
                outcome: if config.enabled {
                    MergeOutcome::Single
                } else {
                    MergeOutcome::Disabled
                },
                classifications: 0,
            });
        }
        [first, ..] if !config.enabled => {
            return Ok(MergeResult {
                mask: first.clone(),
                outcome: MergeOutcome::Disabled,
                classifications: 0,
            });
        }
        _ => {}
    }
    let mut merged = empty();
    let mut matched = 0usize;
    for c in candidates {
        let pasted = paste_on_white(crop, c, config.white_border_px);
        if let Some((class, _)) = classifier.classify(&pasted)?
            && class == box_class
        {
            matched += 1;
            merged.or_assign(c);
        }
    }
    if matched > 0 {
        return Ok(MergeResult {
            mask: merged,
            outcome: MergeOutcome::Merged(matched),
            classifications: candidates.len(),
        });
    }
    let largest = candidates
        .iter()
        .max_by_key(|m| m.area())
        .cloned()
        .unwrap_or_else(empty);
    Ok(MergeResult {
        mask: largest,
        outcome: MergeOutcome::LargestKept,
        classifications: candidates.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Says "class 0" when the pasted image has red pixels, "class 1" for
    /// green, nothing for all white: what a detector would see.
    struct ColourClassifier {
        calls: usize,
    }

    impl MaskClassifier for ColourClassifier {
        fn classify(&mut self, image: &RgbImage) -> Result<Option<(u32, f32)>, VisionError> {
            self.calls += 1;
            let red = image.pixels().filter(|p| p.0 == [200, 0, 0]).count();
            let green = image.pixels().filter(|p| p.0 == [0, 200, 0]).count();
            Ok(match (red, green) {
                (0, 0) => None,
                (r, g) if r >= g => Some((0, 0.9)),
                _ => Some((1, 0.9)),
            })
        }
    }

    /// Left half red, right half green, 20x10.
    fn crop() -> RgbImage {
        RgbImage::from_fn(20, 10, |x, _| {
            if x < 10 {
                Rgb([200, 0, 0])
            } else {
                Rgb([0, 200, 0])
            }
        })
    }

    fn cols(a: u32, b: u32) -> BinaryMask {
        BinaryMask::from_fn(20, 10, move |x, _| (a..b).contains(&x))
    }

    #[test]
    fn paste_keeps_the_mask_and_whitens_the_rest() {
        let p = paste_on_white(&crop(), &cols(0, 5), 3);
        assert_eq!((p.width(), p.height()), (26, 16));
        assert_eq!(p.get_pixel(3, 3).0, [200, 0, 0]);
        assert_eq!(p.get_pixel(3 + 7, 3).0, [255, 255, 255]);
        assert_eq!(p.get_pixel(0, 0).0, [255, 255, 255]);
    }

    #[test]
    fn matching_candidates_are_or_ed() {
        let mut c = ColourClassifier { calls: 0 };
        let cands = [cols(0, 4), cols(4, 9), cols(12, 20)];
        let r =
            label_and_merge(&mut c, &crop(), &cands, 0, &MergeConfig::default()).expect("merge");
        assert_eq!(r.outcome, MergeOutcome::Merged(2));
        assert_eq!(r.mask.area(), 9 * 10);
        assert_eq!(c.calls, 3);
    }

    #[test]
    fn no_match_keeps_the_largest() {
        let mut c = ColourClassifier { calls: 0 };
        let cands = [cols(10, 12), cols(12, 20)];
        let r =
            label_and_merge(&mut c, &crop(), &cands, 0, &MergeConfig::default()).expect("merge");
        assert_eq!(r.outcome, MergeOutcome::LargestKept);
        assert_eq!(r.mask.area(), 8 * 10);
    }

    #[test]
    fn nothing_detected_on_a_pasted_mask_is_not_a_match() {
        let mut c = ColourClassifier { calls: 0 };
        // Empty candidates paste to all white: the classifier finds nothing.
        let cands = [BinaryMask::new(20, 10), cols(0, 3)];
        let r =
            label_and_merge(&mut c, &crop(), &cands, 0, &MergeConfig::default()).expect("merge");
        assert_eq!(r.outcome, MergeOutcome::Merged(1));
        assert_eq!(r.mask.area(), 30);
        let r =
            label_and_merge(&mut c, &crop(), &cands, 1, &MergeConfig::default()).expect("merge");
        assert_eq!(r.outcome, MergeOutcome::LargestKept);
    }

    #[test]
    fn single_and_empty_and_disabled() {
        let mut c = ColourClassifier { calls: 0 };
        let r = label_and_merge(&mut c, &crop(), &[cols(12, 20)], 0, &MergeConfig::default())
            .expect("merge");
        assert_eq!(r.outcome, MergeOutcome::Single);
        assert_eq!(c.calls, 0);
        let r = label_and_merge(&mut c, &crop(), &[], 0, &MergeConfig::default()).expect("merge");
        assert_eq!(r.outcome, MergeOutcome::Empty);
        assert_eq!(r.mask.area(), 0);
        let off = MergeConfig {
            enabled: false,
            ..MergeConfig::default()
        };
        let r =
            label_and_merge(&mut c, &crop(), &[cols(12, 20), cols(0, 4)], 0, &off).expect("merge");
        assert_eq!(r.outcome, MergeOutcome::Disabled);
        assert_eq!(r.mask.area(), 80);
        assert_eq!(c.calls, 0);
    }
}
