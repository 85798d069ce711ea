//! Non-maximum suppression, per class (Ultralytics' default,
//! `agnostic=False`): a box suppresses only lower-scored boxes of its own
//! class that overlap it by more than the IoU threshold.

/// A scored, classed box in pixels `[x0, y0, x1, y1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Class id.
    pub class_id: u32,
    /// Score in [0, 1].
    pub score: f32,
    /// Box corners, pixels.
    pub bbox: [f32; 4],
}

/// Intersection over union of two boxes (0 for empty ones).
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 { 0.0 } else { inter / union }
}

/// Keeps the best boxes of each class: sorted by score (highest first,
/// ties in input order), greedily dropping any box whose IoU with a kept
/// box of the same class exceeds `iou_threshold`; at most `max_keep` boxes.
pub fn nms_per_class(
    mut candidates: Vec<Candidate>,
    iou_threshold: f32,
    max_keep: usize,
) -> Vec<Candidate> {
    // Stable sort: equal scores keep their order, so the result does not
    // depend on the sort algorithm.
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Candidate> = Vec::new();
    for c in candidates {
        if kept.len() >= max_keep {
            break;
        }
        let suppressed = kept
            .iter()
            .any(|k| k.class_id == c.class_id && iou(&k.bbox, &c.bbox) > iou_threshold);
        if !suppressed {
            kept.push(c);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(class_id: u32, score: f32, bbox: [f32; 4]) -> Candidate {
        Candidate {
            class_id,
            score,
            bbox,
        }
    }

    #[test]
    fn iou_values() {
        let a = [0.0, 0.0, 10.0, 10.0];
        assert_eq!(iou(&a, &a), 1.0);
        assert_eq!(iou(&a, &[20.0, 20.0, 30.0, 30.0]), 0.0);
        // Half overlap: 50 / 150.
        assert!((iou(&a, &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(iou(&[0.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn suppresses_within_a_class_only() {
        let boxes = vec![
            c(0, 0.6, [1.0, 1.0, 11.0, 11.0]),
            c(0, 0.9, [0.0, 0.0, 10.0, 10.0]),
            c(1, 0.8, [0.0, 0.0, 10.0, 10.0]),
            c(0, 0.7, [50.0, 50.0, 60.0, 60.0]),
        ];
        let kept = nms_per_class(boxes, 0.45, 300);
        let scores: Vec<f32> = kept.iter().map(|k| k.score).collect();
        assert_eq!(scores, vec![0.9, 0.8, 0.7]);
    }

    #[test]
    fn threshold_and_cap() {
        // IoU 1/3: kept at 0.45, suppressed at 0.3.
        let boxes = vec![
            c(0, 0.9, [0.0, 0.0, 10.0, 10.0]),
            c(0, 0.8, [5.0, 0.0, 15.0, 10.0]),
        ];
        assert_eq!(nms_per_class(boxes.clone(), 0.45, 300).len(), 2);
        assert_eq!(nms_per_class(boxes.clone(), 0.3, 300).len(), 1);
        assert_eq!(nms_per_class(boxes, 0.45, 1).len(), 1);
        assert!(nms_per_class(Vec::new(), 0.45, 300).is_empty());
    }
}
