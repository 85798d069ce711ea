//! From decoder logits to masks: SAM's upsampling of low-resolution logits
//! to the original image, and its stability score.

use super::preprocess::SamTransform;

/// Resamples low-resolution logits (`low_w` x `low_h`, covering the padded
/// `S x S` encoder frame) to the original image size, as SAM's
/// `postprocess_masks` does (to `S x S`, crop the unpadded part, to the
/// original size), in one bilinear pass: the two-step result differs only
/// by the second interpolation's rounding.
pub fn upsample_to_original(low: &[f32], low_w: usize, low_h: usize, t: &SamTransform) -> Vec<f32> {
    let [w, h] = t.original_size.map(|v| v as usize);
    let [rw, rh] = t.resized_size.map(f64::from);
    let s = f64::from(t.encoder_size);
    let mut out = vec![0.0; w * h];
    if low_w == 0 || low_h == 0 || low.len() < low_w * low_h {
        return out;
    }
    // Source coordinate along one axis (align_corners = false at both steps).
    let map = |i: usize, n: usize, resized: f64, low_n: usize| -> (usize, usize, f32) {
        let xr = (i as f64 + 0.5) * resized / n as f64; // in the resized (= S) frame
        let xl = (xr * low_n as f64 / s - 0.5).clamp(0.0, (low_n - 1) as f64);
        let i0 = xl.floor() as usize;
        let i1 = (i0 + 1).min(low_n - 1);
        (i0, i1, (xl - i0 as f64) as f32)
    };
    let cols: Vec<(usize, usize, f32)> = (0..w).map(|x| map(x, w, rw, low_w)).collect();
    for y in 0..h {
        let (y0, y1, fy) = map(y, h, rh, low_h);
        let r0 = &low[y0 * low_w..(y0 + 1) * low_w];
        let r1 = &low[y1 * low_w..(y1 + 1) * low_w];
        let row = &mut out[y * w..(y + 1) * w];
        for (o, &(x0, x1, fx)) in row.iter_mut().zip(&cols) {
            let top = r0[x0] + (r0[x1] - r0[x0]) * fx;
            let bottom = r1[x0] + (r1[x1] - r1[x0]) * fx;
            *o = top + (bottom - top) * fy;
        }
    }
    out
}

/// SAM's stability score: the IoU of the masks thresholded at
/// `threshold + offset` and `threshold - offset` (pixels above the higher
/// threshold over pixels above the lower). 0 for an empty mask.
pub fn stability_score(logits: &[f32], threshold: f32, offset: f32) -> f32 {
    let (mut inter, mut union) = (0u64, 0u64);
    for &l in logits {
        inter += u64::from(l > threshold + offset);
        union += u64::from(l > threshold - offset);
    }
    if union == 0 {
        0.0
    } else {
        inter as f32 / union as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stability_of_sharp_and_soft_masks() {
        let sharp = [-10.0, -10.0, 10.0, 10.0];
        assert_eq!(stability_score(&sharp, 0.0, 1.0), 1.0);
        let soft = [-0.5, 0.5, 1.5, 10.0];
        assert!((stability_score(&soft, 0.0, 1.0) - 0.5).abs() < 1e-6);
        assert_eq!(stability_score(&[-5.0; 4], 0.0, 1.0), 0.0);
    }

    #[test]
    fn upsampling_keeps_a_constant_and_crops_the_padding() {
        // 640x480 into a 64x64 low-res frame of a 1024 encoder: the bottom
        // quarter of the low-res frame is padding and must not show.
        let t = SamTransform::new(640, 480, 1024).expect("transform");
        let mut low = vec![1.0f32; 64 * 64];
        for v in low.iter_mut().skip(48 * 64) {
            *v = -100.0;
        }
        let out = upsample_to_original(&low, 64, 64, &t);
        assert_eq!(out.len(), 640 * 480);
        // Only the last rows blend with the padding boundary.
        assert!(out[..640 * 470].iter().all(|&v| (v - 1.0).abs() < 1e-5));
    }

    #[test]
    fn upsampling_places_a_feature_where_it_was() {
        // A positive square at low-res cells 8..16 of 32 (S = 256) on a
        // 256x256 image: pixels 64..128.
        let t = SamTransform::new(256, 256, 256).expect("transform");
        let mut low = vec![-1.0f32; 32 * 32];
        for y in 8..16 {
            for x in 8..16 {
                low[y * 32 + x] = 1.0;
            }
        }
        let out = upsample_to_original(&low, 32, 32, &t);
        assert!(out[96 * 256 + 96] > 0.9);
        assert!(out[32 * 256 + 32] < -0.9);
        assert!(out[96 * 256 + 200] < -0.9);
    }
}
