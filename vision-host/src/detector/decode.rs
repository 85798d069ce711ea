//! Decoding the raw output of a YOLOv8 detection export.
//!
//! Ultralytics exports `output0` as `[1, 4 + nc, N]`: for each of the N
//! anchors, the box centre, width and height in model-input pixels, then
//! nc class scores (already through the sigmoid). Some converters write the
//! transposed `[1, N, 4 + nc]`; both are read, told apart by which axis is
//! `4 + nc`.

use super::letterbox::Letterbox;
use super::nms::Candidate;

/// The raw output's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputLayout {
    /// Number of classes.
    pub num_classes: usize,
    /// Number of anchors.
    pub num_anchors: usize,
    /// True for `[1, 4 + nc, N]` (Ultralytics), false for `[1, N, 4 + nc]`.
    pub channels_first: bool,
}

impl OutputLayout {
    /// The layout of an output of shape `shape`, if it is a detection head.
    /// `expected_classes` (from the names metadata) settles the axes when
    /// both could be `4 + nc`; otherwise the shorter axis is the channels.
    pub fn from_shape(shape: &[i64], expected_classes: Option<usize>) -> Option<OutputLayout> {
        let dims: Vec<i64> = match shape {
            [1, a, b] => vec![*a, *b],
            [a, b] => vec![*a, *b],
            _ => return None,
        };
        let (a, b) = (dims[0], dims[1]);
        if a < 5 && b < 5 {
            return None;
        }
        let first = match expected_classes {
            Some(nc) if a == nc as i64 + 4 && b != nc as i64 + 4 => true,
            Some(nc) if b == nc as i64 + 4 && a != nc as i64 + 4 => false,
            // Real heads have far more anchors than channels; a tiny
            // output is read whichever way leaves room for a class.
            _ => (a <= b && a >= 5) || b < 5,
        };
        let (ch, n) = if first { (a, b) } else { (b, a) };
        if ch < 5 || n < 1 {
            return None;
        }
        Some(OutputLayout {
            num_classes: (ch - 4) as usize,
            num_anchors: n as usize,
            channels_first: first,
        })
    }

    /// Values an output of this layout holds.
    pub fn len(&self) -> usize {
        (self.num_classes + 4) * self.num_anchors
    }

    /// True when the layout holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn at(&self, data: &[f32], channel: usize, anchor: usize) -> f32 {
        if self.channels_first {
            data[channel * self.num_anchors + anchor]
        } else {
            data[anchor * (self.num_classes + 4) + channel]
        }
    }
}

/// The anchors whose best class scores above `conf_threshold` (strictly,
/// as Ultralytics), as boxes in source-image pixels mapped back through
/// `letterbox`, not clipped: NMS runs on the unclipped boxes as in Python,
/// and [`clip_to_image`] comes after it. At most `max_candidates`, the best
/// ones, are returned, as Ultralytics' `max_nms` does before NMS.
///
/// `data.len()` must be `layout.len()`; a shorter buffer gives no boxes.
pub fn decode(
    data: &[f32],
    layout: &OutputLayout,
    letterbox: &Letterbox,
    conf_threshold: f32,
    max_candidates: usize,
) -> Vec<Candidate> {
    if data.len() < layout.len() {
        return Vec::new();
    }
    let mut out = Vec::new();
    for i in 0..layout.num_anchors {
        let mut best = (0usize, f32::NEG_INFINITY);
        for c in 0..layout.num_classes {
            let s = layout.at(data, 4 + c, i);
            if s > best.1 {
                best = (c, s);
            }
        }
        // NaN scores never beat NEG_INFINITY above, and a NaN threshold
        // is refused by the config check, so this drops them too.
        if best.1.is_nan() || best.1 <= conf_threshold {
            continue;
        }
        let (cx, cy, bw, bh) = (
            layout.at(data, 0, i) as f64,
            layout.at(data, 1, i) as f64,
            layout.at(data, 2, i) as f64,
            layout.at(data, 3, i) as f64,
        );
        let p0 = letterbox.to_source([cx - bw / 2.0, cy - bh / 2.0]);
        let p1 = letterbox.to_source([cx + bw / 2.0, cy + bh / 2.0]);
        let bbox = [p0[0] as f32, p0[1] as f32, p1[0] as f32, p1[1] as f32];
        if !bbox.iter().all(|v| v.is_finite()) {
            continue;
        }
        out.push(Candidate {
            class_id: best.0 as u32,
            score: best.1,
            bbox,
        });
    }
    if out.len() > max_candidates {
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        out.truncate(max_candidates);
    }
    out
}

/// Clips a box to a `width x height` image, as `ops.clip_boxes` does.
pub fn clip_to_image(bbox: [f32; 4], width: u32, height: u32) -> [f32; 4] {
    let (w, h) = (width as f32, height as f32);
    [
        bbox[0].clamp(0.0, w),
        bbox[1].clamp(0.0, h),
        bbox[2].clamp(0.0, w),
        bbox[3].clamp(0.0, h),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `[1, 4 + nc, n]` tensor with the given anchors
    /// `(cx, cy, w, h, scores)`.
    fn tensor(nc: usize, anchors: &[([f32; 4], Vec<f32>)]) -> Vec<f32> {
        let n = anchors.len();
        let mut t = vec![0.0; (4 + nc) * n];
        for (i, (b, s)) in anchors.iter().enumerate() {
            for k in 0..4 {
                t[k * n + i] = b[k];
            }
            for c in 0..nc {
                t[(4 + c) * n + i] = s[c];
            }
        }
        t
    }

    #[test]
    fn layouts_from_shapes() {
        let l = OutputLayout::from_shape(&[1, 7, 8400], None).expect("layout");
        assert_eq!(
            (l.num_classes, l.num_anchors, l.channels_first),
            (3, 8400, true)
        );
        let l = OutputLayout::from_shape(&[1, 2100, 7], Some(3)).expect("layout");
        assert_eq!(
            (l.num_classes, l.num_anchors, l.channels_first),
            (3, 2100, false)
        );
        // Ambiguous square-ish output settled by the names.
        let l = OutputLayout::from_shape(&[1, 7, 6], Some(2)).expect("layout");
        assert_eq!((l.num_classes, l.channels_first), (2, false));
        assert!(OutputLayout::from_shape(&[1, 3, 4], None).is_none());
        assert!(OutputLayout::from_shape(&[1, 2, 3, 4], None).is_none());
    }

    #[test]
    fn boxes_map_back_through_the_letterbox() {
        // 640x480 frame in a 480x480 input: scale 0.75, 60 px on top.
        let lb = Letterbox::new(640, 480, 480, 480).expect("sizes");
        let t = tensor(
            3,
            &[
                // Centre (240, 240) in the input = (320, 240) in the frame,
                // 60x30 input px = 80x40 frame px.
                ([240.0, 240.0, 60.0, 30.0], vec![0.1, 0.9, 0.2]),
                // Below the threshold.
                ([100.0, 100.0, 10.0, 10.0], vec![0.2, 0.1, 0.24]),
                // Sticks out of the frame: clipped after NMS.
                ([5.0, 70.0, 20.0, 20.0], vec![0.5, 0.0, 0.0]),
            ],
        );
        let layout = OutputLayout::from_shape(&[1, 7, 3], None).expect("layout");
        let c = decode(&t, &layout, &lb, 0.25, 1000);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].class_id, 1);
        assert_eq!(c[0].score, 0.9);
        let b = c[0].bbox;
        for (got, want) in b.iter().zip([280.0, 220.0, 360.0, 260.0]) {
            assert!((got - want).abs() < 1e-3, "{b:?}");
        }
        // Input (5, 70) +- 10 = frame (-6.67, 0) .. (20, 26.67).
        assert!((c[1].bbox[0] + 20.0 / 3.0).abs() < 1e-3, "{:?}", c[1].bbox);
        let clipped = clip_to_image(c[1].bbox, 640, 480);
        assert_eq!(clipped[0], 0.0);
        assert!(clipped[1].abs() < 1e-3);
        assert!((clipped[2] - 20.0).abs() < 1e-3);
    }

    #[test]
    fn transposed_layout_and_candidate_cap() {
        let lb = Letterbox::new(100, 100, 100, 100).expect("sizes");
        // [1, n, 4 + nc] with nc = 1.
        let rows = [
            [10.0, 10.0, 4.0, 4.0, 0.3],
            [50.0, 50.0, 4.0, 4.0, 0.8],
            [80.0, 80.0, 4.0, 4.0, 0.5],
        ];
        let t: Vec<f32> = rows.iter().flatten().copied().collect();
        let layout = OutputLayout::from_shape(&[1, 3, 5], Some(1)).expect("layout");
        assert!(!layout.channels_first);
        let c = decode(&t, &layout, &lb, 0.25, 2);
        let scores: Vec<f32> = c.iter().map(|k| k.score).collect();
        assert_eq!(scores, vec![0.8, 0.5]);
        assert!(decode(&t[..4], &layout, &lb, 0.25, 2).is_empty());
    }

    #[test]
    fn nan_scores_are_dropped() {
        let lb = Letterbox::new(10, 10, 10, 10).expect("sizes");
        let t = tensor(1, &[([5.0, 5.0, 2.0, 2.0], vec![f32::NAN])]);
        let layout = OutputLayout::from_shape(&[1, 5, 1], Some(1)).expect("layout");
        assert!(decode(&t, &layout, &lb, 0.25, 10).is_empty());
    }
}
