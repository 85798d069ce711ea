//! Materials: procedural albedo, normal perturbation and gloss for the board,
//! the walls, the bench and each food's skin and flesh.
//!
//! Colours are given in sRGB (what a person picks from a photo) and turned
//! into linear light once, in [`Palette::new`]; shading happens in linear
//! light. Texture coordinates are the hit point in the piece's local frame
//! (the whole's frame), so a texture sticks to the produce when it moves and
//! a cut face shows the inside of the same fruit.

use nalgebra::Vector3;

use super::distractor::DistractorKind;
use super::noise::{fbm3, floor, hash2, hash3, smoothstep, unit, value2, value3};
use crate::produce::WholeShape;

/// A linear-light RGB colour.
pub(crate) type Rgb = [f32; 3];

#[inline]
fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

#[inline]
fn scale(a: Rgb, s: f32) -> Rgb {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// An sRGB colour (0..1 a channel) in linear light.
pub(crate) fn srgb(r: f32, g: f32, b: f32) -> Rgb {
    let f = |c: f32| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    [f(r), f(g), f(b)]
}

/// Every base colour, converted to linear light once.
#[derive(Debug, Clone)]
pub(crate) struct Palette {
    wood_light: Rgb,
    wood_dark: Rgb,
    wood_glue: Rgb,
    wood_edge: Rgb,
    table: Rgb,
    pla: Rgb,
    apple_red: Rgb,
    apple_dark_red: Rgb,
    apple_ground: Rgb,
    apple_lenticel: Rgb,
    apple_cavity: Rgb,
    apple_stem: Rgb,
    apple_flesh: Rgb,
    apple_core: Rgb,
    apple_core_line: Rgb,
    apple_seed: Rgb,
    apple_locule: Rgb,
    cucumber_dark: Rgb,
    cucumber_stripe: Rgb,
    cucumber_wart: Rgb,
    cucumber_scar: Rgb,
    cucumber_rind: Rgb,
    cucumber_flesh: Rgb,
    cucumber_pulp: Rgb,
    cucumber_seed: Rgb,
    carrot_skin: Rgb,
    carrot_crown: Rgb,
    carrot_cortex: Rgb,
    carrot_core: Rgb,
    carrot_ring: Rgb,
}

impl Palette {
    /// The palette (sRGB values picked to match photos of the real things).
    pub(crate) fn new() -> Palette {
        Palette {
            wood_light: srgb(0.86, 0.70, 0.50),
            wood_dark: srgb(0.62, 0.44, 0.27),
            wood_glue: srgb(0.55, 0.40, 0.25),
            wood_edge: srgb(0.66, 0.50, 0.33),
            table: srgb(0.24, 0.25, 0.28),
            pla: srgb(0.86, 0.87, 0.86),
            apple_red: srgb(0.72, 0.07, 0.07),
            apple_dark_red: srgb(0.45, 0.03, 0.05),
            apple_ground: srgb(0.80, 0.74, 0.30),
            apple_lenticel: srgb(0.88, 0.78, 0.45),
            apple_cavity: srgb(0.52, 0.50, 0.20),
            apple_stem: srgb(0.33, 0.21, 0.10),
            apple_flesh: srgb(0.96, 0.92, 0.72),
            apple_core: srgb(0.90, 0.87, 0.62),
            apple_core_line: srgb(0.78, 0.74, 0.48),
            apple_seed: srgb(0.30, 0.16, 0.07),
            apple_locule: srgb(0.97, 0.95, 0.86),
            cucumber_dark: srgb(0.10, 0.24, 0.07),
            cucumber_stripe: srgb(0.40, 0.52, 0.18),
            cucumber_wart: srgb(0.55, 0.62, 0.32),
            cucumber_scar: srgb(0.42, 0.38, 0.16),
            cucumber_rind: srgb(0.50, 0.70, 0.28),
            cucumber_flesh: srgb(0.82, 0.91, 0.62),
            cucumber_pulp: srgb(0.70, 0.82, 0.52),
            cucumber_seed: srgb(0.95, 0.95, 0.82),
            carrot_skin: srgb(0.93, 0.46, 0.08),
            carrot_crown: srgb(0.45, 0.40, 0.13),
            carrot_cortex: srgb(0.98, 0.55, 0.10),
            carrot_core: srgb(1.00, 0.72, 0.26),
            carrot_ring: srgb(0.90, 0.48, 0.10),
        }
    }
}

impl Palette {
    /// The wood's mean colour: what a board of one colour is compared with.
    pub(crate) fn wood_mean(&self) -> Rgb {
        mix(self.wood_light, self.wood_dark, 0.5)
    }

    /// The bench's colour.
    pub(crate) fn bench(&self) -> Rgb {
        self.table
    }
}

/// A local point of a sphere of `radius_m` resting on the board (centre at
/// z = radius), about its centre in units of its radius: where the round
/// fruits' textures are evaluated.
#[inline]
fn about_centre(p: &Vector3<f32>, radius_m: f32) -> Vector3<f32> {
    Vector3::new(p.x, p.y, p.z - radius_m) / radius_m
}

/// The material at a surface point: albedo, (perturbed) local normal and a
/// Blinn-Phong gloss.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Material {
    /// Diffuse reflectance, linear RGB.
    pub albedo: Rgb,
    /// Unit normal after the texture's bumps, in the frame the caller passed.
    pub normal: Vector3<f32>,
    /// Specular strength.
    pub ks: f32,
    /// Blinn-Phong exponent.
    pub shininess: i32,
}

/// Albedo of the wooden board at board-frame (x, y): an edge-grain board of
/// glued strips running along board y, each strip its own tone, with wavy
/// grain lines along the strip and fine fibres. Evaluated once per board into
/// a texture, so it may be slow.
pub(crate) fn wood_albedo(pal: &Palette, x_m: f32, y_m: f32) -> Rgb {
    const SEED: u32 = 0x0b0a_4d11;
    // Strips of irregular width: boundary k sits near k strip widths.
    let strip_w = 0.036;
    let xs = x_m / strip_w;
    let boundary = |k: i32| k as f32 + 0.35 * (unit(hash2(k, 0, SEED)) - 0.5);
    let mut strip = floor(xs) as i32;
    if xs < boundary(strip) {
        strip -= 1;
    }
    let joint = (xs - boundary(strip)).min(boundary(strip + 1) - xs) * strip_w;
    let tone = 0.82 + 0.26 * unit(hash2(strip, 1, SEED));
    let warm = unit(hash2(strip, 2, SEED));
    // Grain: lines along y whose x position wanders slowly with y.
    let freq = 260.0 + 180.0 * unit(hash2(strip, 3, SEED));
    let warp = 1.6 * value2(x_m * 25.0, y_m * 4.0, SEED ^ strip as u32)
        + 0.5 * value2(x_m * 90.0, y_m * 14.0, SEED);
    let phase = x_m * freq + warp * 3.0;
    let ring = 0.5 + 0.5 * (phase * core::f32::consts::TAU).sin();
    let line = smoothstep(0.72, 0.98, ring);
    let fibre = value2(x_m * 1400.0, y_m * 40.0, SEED ^ 0x77);
    let mut c = mix(
        pal.wood_light,
        pal.wood_dark,
        0.32 * line + 0.22 * fibre + 0.25 * warm,
    );
    c = scale(c, tone);
    // Glue joint: a thin darker line at the strip boundary.
    if joint < 0.0006 {
        c = mix(c, pal.wood_glue, 0.6);
    }
    c
}

/// The board's outer edge (end grain), slightly darker.
pub(crate) fn wood_edge(pal: &Palette, p: &Vector3<f32>) -> Rgb {
    scale(
        pal.wood_edge,
        0.9 + 0.2 * value2(p.x * 300.0 + p.y * 300.0, p.z * 400.0, 5),
    )
}

/// The bench under the board: dark grey laminate with a fine speckle.
pub(crate) fn table_albedo(pal: &Palette, p: &Vector3<f32>) -> Rgb {
    let h = hash2((p.x * 1500.0) as i32, (p.y * 1500.0) as i32, 17);
    scale(pal.table, 0.9 + 0.2 * unit(h))
}

/// The printed PLA walls: light grey, layer lines on the side faces.
pub(crate) fn wall_material(pal: &Palette, p: &Vector3<f32>, n: &Vector3<f32>) -> Material {
    let layers = if n.z.abs() < 0.5 {
        // 0.3 mm layers are below a pixel; what shows is their slow banding.
        0.94 + 0.06 * value2(p.z * 1200.0, (p.x + p.y) * 30.0, 23)
    } else {
        0.96 + 0.04 * value2(p.x * 800.0, p.y * 800.0, 29)
    };
    Material {
        albedo: scale(pal.pla, layers),
        normal: *n,
        ks: 0.12,
        shininess: 24,
    }
}

/// Per-piece variety: a seed from the piece's id.
#[inline]
pub(crate) fn piece_seed(id: u32) -> u32 {
    super::noise::hash_u32(id.wrapping_mul(0x2545_f491) ^ 0x9e37_79b9)
}

/// Radial coordinates of a local point about a capsule's axis: (normalised
/// distance from the axis, 1 at the skin; angle about the axis, radians;
/// radius at that axial position).
#[inline]
fn capsule_polar(whole: &WholeShape, p: &Vector3<f32>) -> (f32, f32, f32) {
    let (hl, zc) = match *whole {
        WholeShape::Capsule { half_length_m, .. } => {
            (half_length_m as f32, whole.axis_height_m() as f32)
        }
        WholeShape::Sphere { radius_m } => (0.0, radius_m as f32),
    };
    let xa = p.x.clamp(-hl, hl);
    let r = whole.radius_at_m(xa as f64) as f32;
    let (dx, dy, dz) = (p.x - xa, p.y, p.z - zc);
    let rho = (dx * dx + dy * dy + dz * dz).sqrt() / r.max(1e-6);
    (rho, dz.atan2(dy), r)
}

/// Apple skin: red over a yellow-green ground with streaks and blush,
/// pale lenticel dots, a stem cavity and the stem at the top.
pub(crate) fn apple_skin(
    pal: &Palette,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    radius_m: f32,
    seed: u32,
) -> Material {
    let q = about_centre(p, radius_m);
    let off = unit(seed) * 50.0;
    let blotch = fbm3(q.x * 1.8 + off, q.y * 1.8, q.z * 1.8, seed);
    // Streaks run along meridians: noise stretched along z, fine across it.
    let rxy = (q.x * q.x + q.y * q.y).sqrt().max(0.15);
    let streak = value3(
        q.x / rxy * 9.0 + off,
        q.y / rxy * 9.0,
        q.z * 1.5,
        seed ^ 0x51,
    );
    // Mostly red; the yellow-green ground shows in patches low on the fruit.
    let redness = smoothstep(
        0.2,
        0.55,
        0.6 * blotch + 0.25 * streak + 0.45 * q.z + 0.1 * unit(seed >> 3),
    );
    let red = mix(
        pal.apple_red,
        pal.apple_dark_red,
        0.55 * value3(q.x * 4.0, q.y * 4.0, q.z * 4.0, seed ^ 0x99),
    );
    let streaked = mix(red, pal.apple_dark_red, 0.35 * smoothstep(0.5, 0.8, streak));
    let mut c = mix(pal.apple_ground, streaked, 0.15 + 0.85 * redness);
    // Lenticels: sparse pale dots, a few per square centimetre.
    let g = q * 40.0;
    let (ix, iy, iz) = (floor(g.x), floor(g.y), floor(g.z));
    let h = hash3(ix as i32, iy as i32, iz as i32, seed ^ 0x1e);
    if unit(h) < 0.3 {
        let j = Vector3::new(
            unit(h.rotate_left(8)),
            unit(h.rotate_left(16)),
            unit(h.rotate_left(24)),
        );
        let dist = (g - Vector3::new(ix, iy, iz) - j * 0.6 - Vector3::repeat(0.2)).norm();
        if dist < 0.14 {
            c = mix(c, pal.apple_lenticel, 0.3);
        }
    }
    let mut normal = *n;
    let mut ks = 0.22;
    // Stem cavity: the skin dips towards the axis around the top.
    if q.z > 0.93 {
        let t = smoothstep(0.93, 0.993, q.z);
        c = mix(c, pal.apple_cavity, 0.45 * t);
        // The cavity wall slopes down towards the stem: steepest mid-way.
        let tilt = 1.4 * t * (1.0 - t);
        let r_true = (q.x * q.x + q.y * q.y).sqrt().max(1e-3);
        normal = (normal - Vector3::new(q.x, q.y, 0.0) * (tilt / r_true)).normalize();
        // Darken the cavity floor: it is lit by less of the sky.
        c = scale(c, 1.0 - 0.45 * t);
        // The cavity is rougher and shaded by its rim: little gloss.
        ks *= 1.0 - 0.8 * t;
        if q.z > 0.9975 {
            c = pal.apple_stem;
            normal = *n;
        }
    }
    Material {
        albedo: c,
        normal,
        ks,
        shininess: 30,
    }
}

/// Apple flesh on a flat cut face: cream, a thin red rim of skin, a darker
/// core outline around the axis and brown seeds in pale seed cavities.
pub(crate) fn apple_flesh(
    pal: &Palette,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    radius_m: f32,
    seed: u32,
) -> Material {
    let q = about_centre(p, radius_m);
    let rho = q.norm();
    let mut c;
    if 1.0 - rho < 0.032 {
        c = pal.apple_red;
    } else {
        c = scale(
            pal.apple_flesh,
            0.95 + 0.08 * value3(q.x * 20.0, q.y * 20.0, q.z * 20.0, seed),
        );
        // Slight browning right under the skin.
        c = mix(c, pal.apple_core_line, 0.25 * smoothstep(0.9, 0.968, rho));
        let rxy = (q.x * q.x + q.y * q.y).sqrt();
        let e = (rxy / 0.30).powi(2) + ((q.z - 0.02) / 0.5).powi(2);
        if e < 1.0 {
            c = pal.apple_core;
        }
        if (0.78..1.0).contains(&e) {
            c = mix(c, pal.apple_core_line, 0.8);
        }
        // Five seeds in a star around the axis, just above the middle.
        let phase = unit(seed) * core::f32::consts::TAU;
        for k in 0..5 {
            let a = phase + k as f32 * (core::f32::consts::TAU / 5.0);
            let (s, co) = a.sin_cos();
            let rel = q - Vector3::new(0.17 * co, 0.17 * s, 0.05);
            // Seed ellipsoid: radial, tangential, vertical half axes.
            let radial = rel.x * co + rel.y * s;
            let tangential = -rel.x * s + rel.y * co;
            let m =
                (radial / 0.065).powi(2) + (tangential / 0.045).powi(2) + (rel.z / 0.11).powi(2);
            if m < 1.0 {
                c = if m > 0.6 {
                    scale(pal.apple_seed, 0.7)
                } else {
                    pal.apple_seed
                };
                break;
            } else if m < 2.4 {
                c = pal.apple_locule;
            }
        }
    }
    Material {
        albedo: c,
        normal: *n,
        ks: 0.12,
        shininess: 20,
    }
}

/// Cucumber skin: dark green, pale stripes along its length, small warts
/// that catch the light, a yellowish scar at the stem end (-x).
pub(crate) fn cucumber_skin(
    pal: &Palette,
    whole: &WholeShape,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    seed: u32,
) -> Material {
    let (_, phi, r) = capsule_polar(whole, p);
    let hl = whole.half_length_m() as f32;
    let off = unit(seed) * 40.0;
    let wobble = 1.8 * value2(p.x * 14.0 + off, phi * 1.5, seed);
    let s = (phi * 9.0 + wobble).sin();
    let stripe =
        smoothstep(0.45, 0.95, s) * (0.55 + 0.45 * value2(p.x * 45.0, phi * 6.0, seed ^ 3));
    let mut c = mix(pal.cucumber_dark, pal.cucumber_stripe, 0.6 * stripe);
    c = scale(
        c,
        0.85 + 0.3 * value2(p.x * 70.0 + off, phi * 9.0, seed ^ 7),
    );
    let mut normal = *n;
    // Warts on a jittered grid of about 7 mm.
    let cell_m = 0.007;
    let (gx, ga) = (p.x / cell_m, phi * r / cell_m);
    let (ix, ia) = (floor(gx), floor(ga));
    let h = hash2(ix as i32, ia as i32, seed ^ 0xc0c);
    if unit(h) < 0.55 {
        let cxj = ix + 0.2 + 0.6 * unit(h.rotate_left(11));
        let caj = ia + 0.2 + 0.6 * unit(h.rotate_left(21));
        let (dx, da) = ((gx - cxj) * cell_m, (ga - caj) * cell_m);
        let rb = 0.0014;
        let d2 = dx * dx + da * da;
        if d2 < rb * rb {
            let fall = 1.0 - d2.sqrt() / rb;
            c = mix(c, pal.cucumber_wart, 0.35 * fall);
            // Tilt the normal away from the wart centre: a small dome.
            let tangent = Vector3::new(0.0, -phi.sin(), phi.cos());
            normal = (normal + (Vector3::x() * dx + tangent * da) * (0.8 / rb)).normalize();
        }
    }
    // Stem end: a pale scar with a brown dot.
    if p.x < -hl {
        let t = smoothstep(0.55, 0.95, (-hl - p.x) / r);
        c = mix(c, pal.cucumber_stripe, 0.5 * t);
        if t > 0.9 {
            c = pal.cucumber_scar;
        }
    }
    Material {
        albedo: c,
        normal,
        ks: 0.28,
        shininess: 28,
    }
}

/// Cucumber flesh on a cut face: dark rind, a light green ring under it,
/// pale flesh and a three-lobed seed region with white seeds.
pub(crate) fn cucumber_flesh(
    pal: &Palette,
    whole: &WholeShape,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    seed: u32,
) -> Material {
    let (rho, phi, _) = capsule_polar(whole, p);
    let c = if rho > 0.95 {
        pal.cucumber_dark
    } else if rho > 0.86 {
        mix(
            pal.cucumber_rind,
            pal.cucumber_flesh,
            smoothstep(0.95, 0.86, rho),
        )
    } else {
        let boundary = 0.56 * (0.86 + 0.14 * (3.0 * phi + unit(seed) * 6.0).cos());
        let mut c = scale(
            pal.cucumber_flesh,
            0.96 + 0.08 * value2(p.y * 900.0, p.z * 900.0, seed),
        );
        if rho < boundary {
            c = pal.cucumber_pulp;
            // Seeds: three carpels, two rows each, long axis radial.
            let base = unit(seed) * 6.0 + core::f32::consts::FRAC_PI_3;
            for k in 0..6 {
                let a = base
                    + (k / 2) as f32 * (core::f32::consts::TAU / 3.0)
                    + if k % 2 == 0 { -0.33 } else { 0.33 };
                let (s, co) = a.sin_cos();
                let (py, pz) = (rho * phi.cos(), rho * phi.sin());
                let (ry, rz) = (py - 0.36 * co, pz - 0.36 * s);
                let radial = ry * co + rz * s;
                let tangential = -ry * s + rz * co;
                if (radial / 0.11).powi(2) + (tangential / 0.055).powi(2) < 1.0 {
                    c = pal.cucumber_seed;
                    break;
                }
            }
        } else if rho < boundary + 0.03 {
            c = mix(pal.cucumber_pulp, c, 0.5);
        }
        c
    };
    Material {
        albedo: c,
        normal: *n,
        ks: 0.2,
        shininess: 24,
    }
}

/// Carrot skin: orange with faint rings across its length and fine
/// streaks along it, a greenish-brown crown at the thick end (-x).
pub(crate) fn carrot_skin(
    pal: &Palette,
    whole: &WholeShape,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    seed: u32,
) -> Material {
    let (_, phi, r) = capsule_polar(whole, p);
    let hl = whole.half_length_m() as f32;
    let mut c = scale(
        pal.carrot_skin,
        0.88 + 0.2 * value2(p.x * 30.0, phi * 10.0, seed),
    );
    let mut normal = *n;
    // Rings: thin creases at irregular spacing of a few millimetres.
    let cell_m = 0.0045;
    let gx = p.x / cell_m;
    let ix = floor(gx);
    let h = hash2(ix as i32, 0, seed ^ 0xca);
    if unit(h) < 0.65 {
        let centre = ix + 0.25 + 0.5 * unit(h.rotate_left(13));
        let dx = (gx - centre) * cell_m;
        // Rings run only part of the way around.
        let partial = value2(ix * 3.1, phi * 1.2, seed ^ 0x3) > 0.35;
        if dx.abs() < 0.00055 && partial {
            c = scale(c, 0.72);
            normal = (normal + Vector3::x() * (dx / 0.00055) * 0.6).normalize();
        }
    }
    if p.x < -hl {
        let t = smoothstep(0.6, 0.92, (-hl - p.x) / r);
        c = mix(c, pal.carrot_crown, t);
    }
    Material {
        albedo: c,
        normal,
        ks: 0.08,
        shininess: 10,
    }
}

/// Carrot flesh on a cut face: orange cortex, a thin darker ring and a
/// lighter yellow-orange core.
pub(crate) fn carrot_flesh(
    pal: &Palette,
    whole: &WholeShape,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    seed: u32,
) -> Material {
    let (rho, phi, _) = capsule_polar(whole, p);
    let core_r = 0.44 + 0.012 * (5.0 * phi + unit(seed) * 6.0).sin();
    let c = if rho > 0.94 {
        scale(pal.carrot_skin, 0.85)
    } else if rho > core_r + 0.05 {
        pal.carrot_cortex
    } else if rho > core_r {
        pal.carrot_ring
    } else {
        mix(
            pal.carrot_core,
            pal.carrot_cortex,
            0.25 * smoothstep(0.0, core_r, rho),
        )
    };
    Material {
        albedo: c,
        normal: *n,
        ks: 0.15,
        shininess: 20,
    }
}

/// The skin of a fruit that is not ours (see [`DistractorKind`]), at local
/// point `p` of a sphere of `radius_m` resting on the board (centre at
/// z = radius). Colours are from photographs of each fruit.
pub(crate) fn distractor_skin(
    kind: DistractorKind,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    radius_m: f32,
    seed: u32,
) -> Material {
    let q = about_centre(p, radius_m);
    let off = unit(seed) * 40.0;
    let tone = fbm3(q.x * 2.0 + off, q.y * 2.0, q.z * 2.0, seed);
    // Dimples (citrus oil glands): fine value noise bends the normal.
    let dimpled = |strength: f32, freq: f32| -> Vector3<f32> {
        let f = |x: f32, y: f32, z: f32| value3(x * freq, y * freq, z * freq, seed ^ 0xd1);
        // Central differences half a noise cell wide.
        let e = 0.5 / freq;
        let gradient = Vector3::new(
            f(q.x + e, q.y, q.z) - f(q.x - e, q.y, q.z),
            f(q.x, q.y + e, q.z) - f(q.x, q.y - e, q.z),
            f(q.x, q.y, q.z + e) - f(q.x, q.y, q.z - e),
        );
        (n - gradient * strength).normalize()
    };
    let (base, dark, ks, shininess, normal) = match kind {
        DistractorKind::Orange => (
            srgb(0.96, 0.52, 0.06),
            srgb(0.85, 0.38, 0.03),
            0.25,
            28,
            dimpled(0.35, 60.0),
        ),
        DistractorKind::Lime => (
            srgb(0.42, 0.66, 0.14),
            srgb(0.22, 0.45, 0.08),
            0.35,
            36,
            dimpled(0.3, 70.0),
        ),
        DistractorKind::Tomato => (srgb(0.86, 0.13, 0.06), srgb(0.65, 0.06, 0.04), 0.6, 70, *n),
        DistractorKind::Guava => (
            srgb(0.72, 0.78, 0.36),
            srgb(0.52, 0.62, 0.22),
            0.08,
            12,
            dimpled(0.12, 25.0),
        ),
    };
    let mut c = mix(base, dark, smoothstep(0.3, 0.8, tone));
    match kind {
        DistractorKind::Tomato if q.z > 0.9 => {
            // The calyx: a green star round the stem.
            let angle = q.y.atan2(q.x);
            let star = 0.5 + 0.5 * (5.0 * angle + off).cos();
            if q.z > 0.985 - 0.06 * star {
                c = srgb(0.25, 0.42, 0.12);
            }
        }
        DistractorKind::Guava => {
            // Dark speckles.
            let g = q * 30.0;
            let h = hash3(
                floor(g.x) as i32,
                floor(g.y) as i32,
                floor(g.z) as i32,
                seed ^ 0x9a,
            );
            if unit(h) < 0.12 {
                c = scale(c, 0.6);
            }
        }
        _ => {}
    }
    Material {
        albedo: c,
        normal,
        ks,
        shininess,
    }
}
