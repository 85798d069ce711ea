//! PNG output: colour frames, 16-bit instance masks (for data sets), a
//! coloured instance visualisation (for people) and 16-bit depth.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageBuffer, ImageEncoder, Luma, Rgb, RgbImage};

use super::render::RenderOutput;

/// What can go wrong writing camera images.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A buffer does not hold `width * height` pixels.
    #[error("image buffer holds {len} values, {width}x{height} needs {expected}")]
    BufferSize {
        /// Values in the buffer.
        len: usize,
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
        /// Values needed.
        expected: usize,
    },
    /// Encoding or writing the file failed.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: image::ImageError,
    },
}

fn check(len: usize, width: u32, height: u32, per_pixel: usize) -> Result<(), CameraError> {
    let expected = width as usize * height as usize * per_pixel;
    if len == expected {
        Ok(())
    } else {
        Err(CameraError::BufferSize {
            len,
            width,
            height,
            expected,
        })
    }
}

fn write_err(path: &Path) -> impl FnOnce(image::ImageError) -> CameraError + '_ {
    move |source| CameraError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes an RGB8 row-major buffer as a PNG.
pub fn save_rgb_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), CameraError> {
    check(rgb.len(), width, height, 3)?;
    let file = File::create(path).map_err(|e| write_err(path)(image::ImageError::IoError(e)))?;
    // Best compression: noisy renders are large, and docs and data sets
    // are written once and read many times.
    let encoder = PngEncoder::new_with_quality(
        BufWriter::new(file),
        CompressionType::Best,
        FilterType::Adaptive,
    );
    encoder
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(write_err(path))
}

/// Writes an instance image as a 16-bit grayscale PNG (pixel value = instance
/// id, 0 = background): the mask format of the data set.
pub fn save_instance_u16_png(
    path: &Path,
    width: u32,
    height: u32,
    instance: &[u16],
) -> Result<(), CameraError> {
    check(instance.len(), width, height, 1)?;
    let img: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(width, height, instance.to_vec()).ok_or(CameraError::BufferSize {
            len: instance.len(),
            width,
            height,
            expected: width as usize * height as usize,
        })?;
    img.save(path).map_err(write_err(path))
}

/// A distinct, saturated colour per instance id (black for 0), spread
/// around the hue circle by the golden ratio so neighbours differ.
pub fn instance_colour(id: u16) -> [u8; 3] {
    if id == 0 {
        return [0, 0, 0];
    }
    let hue = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let (s, v) = (0.85, if id.is_multiple_of(2) { 1.0 } else { 0.8 });
    let c = v * s;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [
        ((r + m) * 255.0) as u8,
        ((g + m) * 255.0) as u8,
        ((b + m) * 255.0) as u8,
    ]
}

/// An RGB8 picture of the instance mask: each instance in its colour,
/// blended over a darkened copy of `rgb` (pass `None` for a plain mask), with
/// instance borders drawn white so touching pieces are told apart.
pub fn instance_overlay(width: u32, height: u32, instance: &[u16], rgb: Option<&[u8]>) -> Vec<u8> {
    let (w, h) = (width as usize, height as usize);
    let mut out = vec![0u8; 3 * w * h];
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let Some(&id) = instance.get(i) else { continue };
            let under = rgb.and_then(|x| x.get(3 * i..3 * i + 3));
            let border = id != 0
                && [
                    (u > 0, i.wrapping_sub(1)),
                    (u + 1 < w, i + 1),
                    (v > 0, i.wrapping_sub(w)),
                    (v + 1 < h, i + w),
                ]
                .iter()
                .any(|&(ok, j)| ok && instance.get(j).is_some_and(|&o| o != id));
            let c = if border {
                [255, 255, 255]
            } else if id == 0 {
                under.map_or([0, 0, 0], |p| [p[0] / 3, p[1] / 3, p[2] / 3])
            } else {
                let k = instance_colour(id);
                under.map_or(k, |p| {
                    [
                        ((k[0] as u16 * 3 + p[0] as u16) / 4) as u8,
                        ((k[1] as u16 * 3 + p[1] as u16) / 4) as u8,
                        ((k[2] as u16 * 3 + p[2] as u16) / 4) as u8,
                    ]
                })
            };
            out[3 * i..3 * i + 3].copy_from_slice(&c);
        }
    }
    out
}

impl RenderOutput {
    /// Writes the colour image as a PNG.
    pub fn save_rgb_png(&self, path: &Path) -> Result<(), CameraError> {
        save_rgb_png(path, self.width, self.height, &self.rgb)
    }

    /// Writes the instance ids as a 16-bit PNG (data-set mask format).
    pub fn save_instance_u16_png(&self, path: &Path) -> Result<(), CameraError> {
        save_instance_u16_png(path, self.width, self.height, &self.instance)
    }

    /// Writes a coloured instance visualisation over the darkened colour
    /// image (`over_rgb`) or on black.
    pub fn save_instance_png(&self, path: &Path, over_rgb: bool) -> Result<(), CameraError> {
        let vis = instance_overlay(
            self.width,
            self.height,
            &self.instance,
            over_rgb.then_some(&self.rgb[..]),
        );
        save_rgb_png(path, self.width, self.height, &vis)
    }

    /// Writes depth as a 16-bit PNG in millimetres (the RealSense's own depth
    /// unit), 0 where there is no return.
    pub fn save_depth_png(&self, path: &Path) -> Result<(), CameraError> {
        check(self.depth_m.len(), self.width, self.height, 1)?;
        let mm: Vec<u16> = self
            .depth_m
            .iter()
            .map(|&d| (d * 1000.0).round().clamp(0.0, 65535.0) as u16)
            .collect();
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_raw(self.width, self.height, mm).ok_or(CameraError::BufferSize {
                len: self.depth_m.len(),
                width: self.width,
                height: self.height,
                expected: self.width as usize * self.height as usize,
            })?;
        img.save(path).map_err(write_err(path))
    }

    /// The colour image as an `image` buffer (a copy).
    pub fn to_rgb_image(&self) -> Option<RgbImage> {
        ImageBuffer::<Rgb<u8>, Vec<u8>>::from_raw(self.width, self.height, self.rgb.clone())
    }
}
