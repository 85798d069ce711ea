//! Ultralytics' letterbox: scale the image to fit the model's input keeping
//! its aspect ratio, centre it, pad with grey 114; and the inverse mapping
//! from model-input pixels back to the source image.
//!
//! The numbers follow `ultralytics.data.augment.LetterBox` (auto=False, as
//! for a fixed-size ONNX export) and `ops.scale_boxes`, so boxes land where
//! Python's predictor puts them: `r = min(H/h, W/w)`, unpadded size
//! `round(w r) x round(h r)`, padding `round(d/2 - 0.1)` before and
//! `round(d/2 + 0.1)` after.

/// The padding value Ultralytics uses.
pub const PAD_VALUE: u8 = 114;

/// Where a source image sits inside the model input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// Source image size, pixels.
    pub src_size: [u32; 2],
    /// Model input size (width, height), pixels.
    pub dst_size: [u32; 2],
    /// Scale from source to input pixels.
    pub scale: f64,
    /// Size of the scaled image inside the input (width, height).
    pub scaled_size: [u32; 2],
    /// Left and top padding, pixels.
    pub pad: [u32; 2],
}

/// Python's `round` (half to even) on the values letterbox meets.
fn round_half_even(x: f64) -> f64 {
    let r = x.round();
    if (x - x.trunc()).abs() == 0.5 {
        2.0 * (x / 2.0).round()
    } else {
        r
    }
}

impl Letterbox {
    /// The letterbox of a `src_w x src_h` image into a `dst_w x dst_h` input.
    /// `None` for an empty size.
    pub fn new(src_w: u32, src_h: u32, dst_w: u32, dst_h: u32) -> Option<Letterbox> {
        if src_w == 0 || src_h == 0 || dst_w == 0 || dst_h == 0 {
            return None;
        }
        let scale = (dst_h as f64 / src_h as f64).min(dst_w as f64 / src_w as f64);
        let sw = (round_half_even(src_w as f64 * scale) as u32).clamp(1, dst_w);
        let sh = (round_half_even(src_h as f64 * scale) as u32).clamp(1, dst_h);
        let dw = (dst_w - sw) as f64 / 2.0;
        let dh = (dst_h - sh) as f64 / 2.0;
        let left = round_half_even(dw - 0.1).max(0.0) as u32;
        let top = round_half_even(dh - 0.1).max(0.0) as u32;
        Some(Letterbox {
            src_size: [src_w, src_h],
            dst_size: [dst_w, dst_h],
            scale,
            scaled_size: [sw, sh],
            pad: [left, top],
        })
    }

    /// A model-input point (pixels) in source-image pixels, as
    /// `ops.scale_boxes` maps it (not clipped).
    pub fn to_source(&self, xy: [f64; 2]) -> [f64; 2] {
        [
            (xy[0] - self.pad[0] as f64) / self.scale,
            (xy[1] - self.pad[1] as f64) / self.scale,
        ]
    }

    /// A source-image point in model-input pixels.
    pub fn to_input(&self, xy: [f64; 2]) -> [f64; 2] {
        [
            xy[0] * self.scale + self.pad[0] as f64,
            xy[1] * self.scale + self.pad[1] as f64,
        ]
    }

    /// Writes the letterboxed image as the model's input tensor: planar
    /// (CHW) RGB scaled to [0, 1], `out.len() == 3 * W * H`.
    ///
    /// `rgb` is packed 8-bit RGB rows `stride` bytes apart. Resampling is
    /// bilinear with pixel centres at +0.5 (OpenCV's `INTER_LINEAR`, what
    /// Ultralytics uses), so the tensor matches Python's within rounding.
    ///
    /// Returns false, writing nothing, when `rgb` or `out` is too small for
    /// the sizes this letterbox was made for.
    pub fn fill_tensor(&self, rgb: &[u8], stride: usize, out: &mut [f32]) -> bool {
        let [sw, sh] = [self.src_size[0] as usize, self.src_size[1] as usize];
        let [dw, dh] = [self.dst_size[0] as usize, self.dst_size[1] as usize];
        let plane = dw * dh;
        let needed = stride
            .checked_mul(sh - 1)
            .and_then(|v| v.checked_add(3 * sw));
        if out.len() != 3 * plane || stride < 3 * sw || needed.is_none_or(|n| rgb.len() < n) {
            return false;
        }
        let pad = PAD_VALUE as f32 / 255.0;
        out.fill(pad);
        let [nw, nh] = [self.scaled_size[0] as usize, self.scaled_size[1] as usize];
        let [px, py] = [self.pad[0] as usize, self.pad[1] as usize];
        // Sampling positions, per column and row of the scaled image: the
        // scale is the one OpenCV derives from the two sizes.
        let taps = |n_dst: usize, n_src: usize| -> Vec<(usize, usize, f32)> {
            let s = n_src as f64 / n_dst as f64;
            (0..n_dst)
                .map(|i| {
                    let x = ((i as f64 + 0.5) * s - 0.5).max(0.0);
                    let x0 = (x.floor() as usize).min(n_src - 1);
                    let x1 = (x0 + 1).min(n_src - 1);
                    (x0, x1, (x - x0 as f64) as f32)
                })
                .collect()
        };
        let xs = taps(nw, sw);
        let ys = taps(nh, sh);
        let inv = 1.0 / 255.0;
        for (j, &(y0, y1, fy)) in ys.iter().enumerate() {
            let r0 = &rgb[y0 * stride..];
            let r1 = &rgb[y1 * stride..];
            let row = (py + j) * dw + px;
            for (i, &(x0, x1, fx)) in xs.iter().enumerate() {
                for c in 0..3 {
                    let a = r0[3 * x0 + c] as f32;
                    let b = r0[3 * x1 + c] as f32;
                    let d = r1[3 * x0 + c] as f32;
                    let e = r1[3 * x1 + c] as f32;
                    let top = a + (b - a) * fx;
                    let bot = d + (e - d) * fx;
                    out[c * plane + row + i] = (top + (bot - top) * fy) * inv;
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn d415_frame_into_640() {
        // 640x480 -> 640x640: scale 1, 80 px of grey above and below.
        let l = Letterbox::new(640, 480, 640, 640).expect("sizes");
        assert_eq!(l.scale, 1.0);
        assert_eq!(l.scaled_size, [640, 480]);
        assert_eq!(l.pad, [0, 80]);
        assert_eq!(l.to_source([100.0, 180.0]), [100.0, 100.0]);
    }

    #[test]
    fn ultralytics_rounding_of_odd_padding() {
        // 848x480 -> 416x416: r = 416/848, scaled 416x235.47 -> 235, 181 px
        // of padding: 90 on top (round(90.4)), 91 below (round(90.6)).
        let l = Letterbox::new(848, 480, 416, 416).expect("sizes");
        assert_eq!(l.scaled_size, [416, 235]);
        assert_eq!(l.pad, [0, 90]);
        // 640x480 -> 480x480: scale 0.75, 480x360, 60 px each side.
        let l = Letterbox::new(640, 480, 480, 480).expect("sizes");
        assert_eq!((l.scale, l.scaled_size, l.pad), (0.75, [480, 360], [0, 60]));
        let p = l.to_input([320.0, 240.0]);
        assert_eq!(p, [240.0, 240.0]);
        assert_eq!(l.to_source(p), [320.0, 240.0]);
        // Portrait input: padding left and right.
        let l = Letterbox::new(300, 600, 320, 320).expect("sizes");
        assert_eq!((l.scaled_size, l.pad), ([160, 320], [80, 0]));
        assert!(Letterbox::new(0, 10, 320, 320).is_none());
    }

    #[test]
    fn tensor_is_planar_normalised_and_padded() {
        // A 4x2 image, left half red, right half blue, into 4x4: no scaling,
        // one row of padding above and below.
        let mut rgb = Vec::new();
        for _ in 0..2 {
            for x in 0..4 {
                rgb.extend_from_slice(if x < 2 { &[255, 0, 0] } else { &[0, 0, 255] });
            }
        }
        let l = Letterbox::new(4, 2, 4, 4).expect("sizes");
        assert_eq!(l.pad, [0, 1]);
        let mut t = vec![0.0; 3 * 16];
        assert!(l.fill_tensor(&rgb, 12, &mut t));
        assert!(!l.fill_tensor(&rgb[..20], 12, &mut t));
        assert!(!l.fill_tensor(&rgb, 12, &mut t[..10]));
        let pad = 114.0 / 255.0;
        let at = |c: usize, x: usize, y: usize| t[c * 16 + y * 4 + x];
        assert!((at(0, 0, 0) - pad).abs() < 1e-6 && (at(2, 3, 3) - pad).abs() < 1e-6);
        assert_eq!(at(0, 0, 1), 1.0);
        assert_eq!(at(2, 0, 1), 0.0);
        assert_eq!(at(2, 3, 2), 1.0);
        assert_eq!(at(0, 3, 2), 0.0);
    }

    #[test]
    fn downscaling_averages_neighbours() {
        // 2x1 -> 1x1 bilinear at the half-pixel centre: the mean.
        let rgb = [0u8, 0, 0, 200, 100, 50];
        let l = Letterbox::new(2, 1, 1, 1).expect("sizes");
        let mut t = vec![0.0; 3];
        assert!(l.fill_tensor(&rgb, 6, &mut t));
        assert!((t[0] - 100.0 / 255.0).abs() < 1e-6, "{t:?}");
        assert!((t[1] - 50.0 / 255.0).abs() < 1e-6);
    }
}
