//! SAM's image preprocessing: the longest side resized to the encoder size,
//! normalised with SAM's pixel mean and standard deviation, padded at the
//! bottom and right with zeros (after normalisation, as SAM pads).
//!
//! Prompts live in the resized frame, so [`SamTransform`] also maps pixel
//! coordinates of the original image into it (SAM's `apply_coords`).

use image::RgbImage;
use image::imageops::FilterType;

/// SAM's pixel mean, RGB, 0-255 scale.
pub const SAM_PIXEL_MEAN: [f32; 3] = [123.675, 116.28, 103.53];
/// SAM's pixel standard deviation, RGB, 0-255 scale.
pub const SAM_PIXEL_STD: [f32; 3] = [58.395, 57.12, 57.375];

/// How an image of one size maps into the encoder's square input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamTransform {
    /// Original image size, pixels: width, height.
    pub original_size: [u32; 2],
    /// Size after the longest-side resize, before padding: width, height.
    pub resized_size: [u32; 2],
    /// The encoder's square input side.
    pub encoder_size: u32,
}

impl SamTransform {
    /// The transform for an image of `width` x `height`; `None` for an empty
    /// image or encoder.
    pub fn new(width: u32, height: u32, encoder_size: u32) -> Option<SamTransform> {
        if width == 0 || height == 0 || encoder_size == 0 {
            return None;
        }
        // SAM's ResizeLongestSide.get_preprocess_shape: scale, then round half up.
        let scale = f64::from(encoder_size) / f64::from(width.max(height));
        let rw = ((f64::from(width) * scale) + 0.5).floor() as u32;
        let rh = ((f64::from(height) * scale) + 0.5).floor() as u32;
        Some(SamTransform {
            original_size: [width, height],
            resized_size: [rw.clamp(1, encoder_size), rh.clamp(1, encoder_size)],
            encoder_size,
        })
    }

    /// Original pixel coordinates to the resized frame (SAM's `apply_coords`:
    /// each axis by its own ratio).
    pub fn to_resized(&self, xy_px: [f64; 2]) -> [f64; 2] {
        [
            xy_px[0] * f64::from(self.resized_size[0]) / f64::from(self.original_size[0]),
            xy_px[1] * f64::from(self.resized_size[1]) / f64::from(self.original_size[1]),
        ]
    }

    /// Fills `out` (length 3 S S, CHW) with the normalised, padded image.
    /// `image` must have the transform's original size.
    pub fn fill_tensor(&self, image: &RgbImage, out: &mut Vec<f32>) {
        let s = self.encoder_size as usize;
        out.clear();
        out.resize(3 * s * s, 0.0);
        let [rw, rh] = self.resized_size;
        let resized;
        let src = if [image.width(), image.height()] == [rw, rh] {
            image
        } else {
            // Triangle = bilinear with antialiasing when shrinking, like PIL's
            // bilinear resize that SAM's preprocessing uses.
            resized = image::imageops::resize(image, rw, rh, FilterType::Triangle);
            &resized
        };
        let plane = s * s;
        for (y, row) in src.rows().enumerate() {
            for (x, px) in row.enumerate() {
                let i = y * s + x;
                for c in 0..3 {
                    out[c * plane + i] =
                        (f32::from(px.0[c]) - SAM_PIXEL_MEAN[c]) / SAM_PIXEL_STD[c];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn longest_side_goes_to_the_encoder_size() {
        let t = SamTransform::new(640, 480, 1024).expect("transform");
        assert_eq!(t.resized_size, [1024, 768]);
        let t = SamTransform::new(100, 301, 640).expect("transform");
        assert_eq!(t.resized_size, [213, 640]);
        assert!(SamTransform::new(0, 10, 640).is_none());
    }

    #[test]
    fn coordinates_scale_per_axis() {
        let t = SamTransform::new(640, 480, 1024).expect("transform");
        let p = t.to_resized([320.0, 240.0]);
        assert!((p[0] - 512.0).abs() < 1e-9 && (p[1] - 384.0).abs() < 1e-9);
    }

    #[test]
    fn normalises_and_pads_with_zero() {
        let img = RgbImage::from_pixel(4, 2, image::Rgb([255, 0, 128]));
        let t = SamTransform::new(4, 2, 4).expect("transform");
        let mut out = Vec::new();
        t.fill_tensor(&img, &mut out);
        assert_eq!(out.len(), 3 * 16);
        let r0 = (255.0 - SAM_PIXEL_MEAN[0]) / SAM_PIXEL_STD[0];
        assert!((out[0] - r0).abs() < 1e-6);
        // Rows 2 and 3 are padding.
        assert_eq!(out[8], 0.0);
        assert_eq!(out[16 + 15], 0.0);
        let g0 = (0.0 - SAM_PIXEL_MEAN[1]) / SAM_PIXEL_STD[1];
        assert!((out[16] - g0).abs() < 1e-6);
    }
}
