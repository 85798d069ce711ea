//! The sensor: exposure and white balance, lens vignetting, the sRGB curve
//! (through a table) and Gaussian sensor noise from a per-pixel hash (a
//! table of levels per noise sigma, three 10-bit indices per hash).

use super::super::noise::{gauss, hash_u32};
use super::Variation;
use robochop_shared::cell::PinholeIntrinsics;

/// Entries of the linear-to-sRGB table.
const LUT_SIZE: usize = 4096;
/// Entries of the sensor-noise table (indexed by 10 bits of a hash).
const NOISE_TABLE: usize = 1024;

/// The sensor's tables, kept between frames.
#[derive(Debug, Clone)]
pub(super) struct Sensor {
    /// Linear light to 8-bit sRGB.
    lut: Vec<u8>,
    /// The sigma the noise table was made for, as bits.
    noise_sigma_bits: Option<u64>,
    /// Gaussian noise levels for that sigma.
    noise_table: Vec<i16>,
}

impl Sensor {
    /// The sRGB table; the noise table comes with the first frame.
    pub(super) fn new() -> Sensor {
        // Linear light to 8-bit sRGB.
        let lut = (0..LUT_SIZE)
            .map(|i| {
                let c = i as f32 / (LUT_SIZE - 1) as f32;
                let s = if c <= 0.003_130_8 {
                    12.92 * c
                } else {
                    1.055 * c.powf(1.0 / 2.4) - 0.055
                };
                (255.0 * s + 0.5).clamp(0.0, 255.0) as u8
            })
            .collect();
        Sensor {
            lut,
            noise_sigma_bits: None,
            noise_table: Vec::with_capacity(NOISE_TABLE),
        }
    }

    /// Sensor noise: a table of Gaussian levels for this sigma, indexed by
    /// a per-pixel hash (3 x 10 bits: one hash serves the three channels).
    pub(super) fn set_noise_sigma(&mut self, sigma_levels: f64) {
        let sigma_bits = sigma_levels.to_bits();
        if self.noise_sigma_bits != Some(sigma_bits) {
            self.noise_table.clear();
            let sigma = sigma_levels.clamp(0.0, 1000.0) as f32;
            self.noise_table.extend(
                (0..NOISE_TABLE as u32)
                    .map(|j| (sigma * gauss(hash_u32(j ^ 0x6e6f_6973))).round() as i16),
            );
            self.noise_sigma_bits = Some(sigma_bits);
        }
    }
}

/// What the sensor does to every pixel of one frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct Exposure {
    gain: [f32; 3],
    vig: f32,
    cx: f32,
    cy: f32,
    inv_fx: f32,
    inv_fy: f32,
    inv_r2: f32,
    frame_seed: u32,
    lut_scale: f32,
}

impl Exposure {
    /// The frame's exposure, white balance, vignetting and noise seed.
    pub(super) fn new(var: &Variation, k: &PinholeIntrinsics) -> Exposure {
        Exposure {
            gain: [
                (var.exposure * var.white_balance[0]) as f32,
                (var.exposure * var.white_balance[1]) as f32,
                (var.exposure * var.white_balance[2]) as f32,
            ],
            vig: var.vignetting as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            inv_fx: 1.0 / k.fx as f32,
            inv_fy: 1.0 / k.fy as f32,
            inv_r2: 1.0 / ((k.cx / k.fx).powi(2) + (k.cy / k.fy).powi(2)) as f32,
            frame_seed: hash_u32((var.seed as u32) ^ hash_u32((var.seed >> 32) as u32 ^ 0x5eed)),
            lut_scale: (LUT_SIZE - 1) as f32,
        }
    }

    /// Normalised image-plane coordinate of row `v`.
    #[inline]
    pub(super) fn row(&self, v: usize) -> f32 {
        (v as f32 - self.cy) * self.inv_fy
    }

    /// Vignetting at column `u` of a row at `b` ([`Exposure::row`]): a
    /// quadratic falloff set by the corner loss.
    #[inline]
    pub(super) fn vignetting(&self, u: usize, b: f32) -> f32 {
        let a = (u as f32 - self.cx) * self.inv_fx;
        1.0 - self.vig * (a * a + b * b) * self.inv_r2
    }

    /// Writes pixel `i`'s 8-bit sRGB: `(albedo * diffuse + spec) * scale`
    /// through the gain, the sRGB table and the noise.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn write(
        &self,
        sensor: &Sensor,
        rgb: &mut [u8],
        i: usize,
        albedo: [f32; 3],
        diffuse: f32,
        spec: f32,
        scale: f32,
    ) {
        let hsh = hash_u32(i as u32 ^ self.frame_seed);
        for c in 0..3 {
            let lin = (albedo[c] * diffuse + spec) * scale * self.gain[c];
            // Clamped first, so the i32 cast is exact and cheap.
            let idx = (lin * self.lut_scale).clamp(0.0, self.lut_scale) as i32 as usize;
            let noise = sensor.noise_table[((hsh >> (10 * c)) as usize) & (NOISE_TABLE - 1)];
            rgb[c] = (sensor.lut[idx.min(LUT_SIZE - 1)] as i32 + noise as i32).clamp(0, 255) as u8;
        }
    }
}
