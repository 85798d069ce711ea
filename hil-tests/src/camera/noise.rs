//! Cheap, deterministic hashing and value noise for the procedural textures
//! and the sensor noise.
//!
//! Everything is a pure function of integer coordinates and a seed, so a
//! frame is a function of its inputs alone (same scene, pose and
//! [`Variation`](super::Variation) give the same pixels) and nothing needs a
//! random-number generator with state inside the pixel loops.

/// A well-mixing 32-bit integer hash ("lowbias32").
#[inline]
pub fn hash_u32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hash of a 2D integer lattice point and a seed.
#[inline]
pub fn hash2(x: i32, y: i32, seed: u32) -> u32 {
    hash_u32(
        (x as u32).wrapping_mul(0x9e37_79b1)
            ^ hash_u32((y as u32) ^ seed.wrapping_mul(0x85eb_ca77)),
    )
}

/// Hash of a 3D integer lattice point and a seed.
#[inline]
pub fn hash3(x: i32, y: i32, z: i32, seed: u32) -> u32 {
    hash2(
        x,
        (y as u32 ^ hash_u32(z as u32 ^ 0x68e3_1da4)) as i32,
        seed,
    )
}

/// Maps a hash to a uniform value in [0, 1).
#[inline]
pub fn unit(h: u32) -> f32 {
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// An approximately standard-normal value from one hash: the sum of its four
/// bytes (Irwin-Hall), centred and scaled. Good enough for sensor noise and
/// far cheaper than Box-Muller.
#[inline]
pub fn gauss(h: u32) -> f32 {
    let s = (h & 0xff) + ((h >> 8) & 0xff) + ((h >> 16) & 0xff) + (h >> 24);
    // Sum of 4 uniforms on 0..=255: mean 510, standard deviation ~147.8.
    (s as f32 - 510.0) * (1.0 / 147.8)
}

/// `x.floor()` for the texture coordinates here (|x| < 2^31). The standard
/// `floor` is a library call on the baseline x86-64 target (no SSE4.1
/// `roundss`), and it was the single hottest function of a frame.
#[inline]
pub fn floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

#[inline]
fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// Smooth 2D value noise in [0, 1), unit lattice spacing.
#[inline]
pub fn value2(x: f32, y: f32, seed: u32) -> f32 {
    let (xf, yf) = (floor(x), floor(y));
    let (xi, yi) = (xf as i32, yf as i32);
    let (tx, ty) = (smooth(x - xf), smooth(y - yf));
    let a = unit(hash2(xi, yi, seed));
    let b = unit(hash2(xi + 1, yi, seed));
    let c = unit(hash2(xi, yi + 1, seed));
    let d = unit(hash2(xi + 1, yi + 1, seed));
    lerp(lerp(a, b, tx), lerp(c, d, tx), ty)
}

/// Smooth 3D value noise in [0, 1), unit lattice spacing.
#[inline]
pub fn value3(x: f32, y: f32, z: f32, seed: u32) -> f32 {
    let (xf, yf, zf) = (floor(x), floor(y), floor(z));
    let (xi, yi, zi) = (xf as i32, yf as i32, zf as i32);
    let (tx, ty, tz) = (smooth(x - xf), smooth(y - yf), smooth(z - zf));
    let h = |dx: i32, dy: i32, dz: i32| unit(hash3(xi + dx, yi + dy, zi + dz, seed));
    let x00 = lerp(h(0, 0, 0), h(1, 0, 0), tx);
    let x10 = lerp(h(0, 1, 0), h(1, 1, 0), tx);
    let x01 = lerp(h(0, 0, 1), h(1, 0, 1), tx);
    let x11 = lerp(h(0, 1, 1), h(1, 1, 1), tx);
    lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz)
}

/// Two octaves of 3D value noise, in [0, 1).
#[inline]
pub fn fbm3(x: f32, y: f32, z: f32, seed: u32) -> f32 {
    0.65 * value3(x, y, z, seed) + 0.35 * value3(2.03 * x, 2.03 * y, 2.03 * z, seed ^ 0x5bd1_e995)
}

/// Hermite step from 0 at `e0` to 1 at `e1`.
#[inline]
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    smooth(((x - e0) / (e1 - e0)).clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_floor_matches_floor() {
        for i in -2000..2000 {
            let x = i as f32 * 0.37 + 0.001;
            assert_eq!(floor(x), x.floor(), "{x}");
        }
        assert_eq!(floor(-1.0), -1.0);
        assert_eq!(floor(2.0), 2.0);
    }

    #[test]
    fn noise_is_in_range_and_deterministic() {
        for i in 0..1000 {
            let x = i as f32 * 0.137 - 40.0;
            let v = value2(x, 0.7 * x, 3);
            assert!((0.0..1.0).contains(&v));
            assert_eq!(v, value2(x, 0.7 * x, 3));
            let w = value3(x, -x, 0.3 * x, 9);
            assert!((0.0..1.0).contains(&w));
        }
    }

    #[test]
    fn gauss_has_unit_spread() {
        let n = 20_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let g = gauss(hash_u32(i)) as f64;
            s += g;
            s2 += g * g;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
