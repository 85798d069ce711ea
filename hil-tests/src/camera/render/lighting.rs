//! Pass 4, the shading: each pixel's material and light. The board reads
//! its static inputs from the background pass and adds this frame's light
//! and the shadow map; walls, bench and board edge add the light only;
//! produce is shaded in full (Lambert + Blinn-Phong, hemispherical ambient,
//! shadows of the other pieces, a darkening towards the silhouette). The
//! [`sensor`](super::sensor) then turns the light into 8-bit colour.

use nalgebra::Vector3;

use super::super::raycast::piece_sdf;
use super::super::shading::{self, Material, Palette, Rgb};
use super::background::code_normal;
use super::sensor::Exposure;
use super::shadows::soft_shadow;
use super::{K_BOARD, K_PIECE, K_SKY, K_TABLE, K_WALL, RenderPiece, Renderer, Variation};
use robochop_shared::cell::PinholeIntrinsics;
use robochop_shared::food::FoodClass;

/// The lighting of a frame, in the forms the shading wants.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lights {
    /// Unit vector towards the main light, board frame.
    l: Vector3<f32>,
    /// The same in double precision, for shadow rays.
    light: Vector3<f64>,
    /// Main light irradiance.
    li: f32,
    /// Ambient irradiance.
    amb: f32,
    /// Angular radius of the main light, radians.
    softness_rad: f64,
}

impl Lights {
    /// The frame's lights: the main light from `light` (unit, board frame).
    fn new(light: &Vector3<f64>, var: &Variation) -> Lights {
        Lights {
            l: Vector3::new(light.x as f32, light.y as f32, light.z as f32),
            light: *light,
            li: var.light_intensity as f32,
            amb: var.ambient_intensity as f32,
            softness_rad: var.light_softness_rad,
        }
    }
}

/// The frame's look of the board and the bench ([`Variation`]'s board and
/// bench fields), as gains on the static albedo the background pass keeps.
#[derive(Debug, Clone, Copy)]
pub(super) struct Surfaces {
    /// Gain on the wood, per linear channel (used when `plain` is `None`).
    wood_gain: Rgb,
    /// A board of one colour, linear, and the wood's mean it replaces.
    plain: Option<(Rgb, Rgb)>,
    /// Gain on the bench's albedo, per linear channel.
    bench_gain: Rgb,
}

impl Surfaces {
    fn new(var: &Variation, pal: &Palette) -> Surfaces {
        let lin = |c: [f64; 3]| shading::srgb(c[0] as f32, c[1] as f32, c[2] as f32);
        let bench = lin(var.bench_srgb);
        let default_bench = pal.bench();
        Surfaces {
            wood_gain: var.board_tint.map(|g| g as f32),
            plain: var.board_plain_srgb.map(|c| (lin(c), pal.wood_mean())),
            bench_gain: [0, 1, 2].map(|k| bench[k] / default_bench[k].max(1e-6)),
        }
    }

    /// The board's albedo from the wood's.
    #[inline]
    fn board(&self, wood: Rgb) -> Rgb {
        match self.plain {
            None => [0, 1, 2].map(|k| wood[k] * self.wood_gain[k]),
            Some((colour, mean)) => {
                // The grain shows through faintly: knife marks, a worn surface.
                let luma = |c: Rgb| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
                let t = 1.0 + 0.15 * (luma(wood) / luma(mean).max(1e-6) - 1.0);
                colour.map(|c| c * t)
            }
        }
    }
}

impl Renderer {
    /// Shades every pixel into `out.rgb`. Background pixels (most of the
    /// image) read their static inputs from the background pass and only
    /// add this frame's light and shadows; produce is shaded in full.
    pub(super) fn shade_pass(
        &mut self,
        solids: &[RenderPiece],
        ray: &impl Fn(usize, usize) -> Vector3<f64>,
        light: &Vector3<f64>,
        k: &PinholeIntrinsics,
        var: &Variation,
    ) {
        let (w, h) = (k.width as usize, k.height as usize);
        let lights = Lights::new(light, var);
        let surfaces = Surfaces::new(var, &self.palette);
        self.sensor.set_noise_sigma(var.noise_sigma_levels);
        let exposure = Exposure::new(var, k);
        // The board top faces +z: its Lambert term is the same for every pixel.
        let board_direct = lights.li * lights.l.z.max(0.0);
        for v in 0..h {
            let b = exposure.row(v);
            for u in 0..w {
                let i = v * w + u;
                let kind = self.kind[i];
                let (albedo, diffuse, spec, edge) = if kind == K_BOARD {
                    self.shade_board(i, &lights, &surfaces, board_direct)
                } else if kind == K_PIECE {
                    self.shade_piece(solids, i, &ray(u, v), &lights)
                } else if kind == K_SKY {
                    ([0.0; 3], 0.0, 0.0, 1.0)
                } else {
                    self.shade_background(i, kind, &ray(u, v), &lights, &surfaces)
                };
                let vign = exposure.vignetting(u, b);
                let rgb = &mut self.out.rgb[3 * i..3 * i + 3];
                let scale = edge * vign;
                exposure.write(&self.sensor, rgb, i, albedo, diffuse, spec, scale);
            }
        }
        for (d, &kind) in self.out.depth_m.iter_mut().zip(&self.kind) {
            if kind == K_SKY {
                *d = 0.0;
            }
        }
    }

    /// The board top: its wood, the room's light and the main light through
    /// the shadow map (a bilinear tap set up by the background pass).
    #[inline]
    fn shade_board(
        &self,
        i: usize,
        lights: &Lights,
        surfaces: &Surfaces,
        board_direct: f32,
    ) -> (Rgb, f32, f32, f32) {
        const S: f32 = 1.0 / 255.0;
        let bg = self.bg[i];
        let c = &self.shadow.cells;
        let j = bg.shadow_cell as usize;
        let ny = self.shadow.ny;
        let (p00, p01, p10, p11) = (c[j], c[j + 1], c[j + ny], c[j + ny + 1]);
        let (fx, fy) = (bg.shadow_w[0] as f32 * S, bg.shadow_w[1] as f32 * S);
        let bil = |q: usize| {
            let near = p00[q] + (p01[q] - p00[q]) * fy;
            let far = p10[q] + (p11[q] - p10[q]) * fy;
            near + (far - near) * fx
        };
        let wood = [
            bg.albedo[0] as f32 * S,
            bg.albedo[1] as f32 * S,
            bg.albedo[2] as f32 * S,
        ];
        (
            surfaces.board(wood),
            lights.amb * bil(1) + board_direct * bil(0),
            0.0,
            1.0,
        )
    }

    /// Walls, bench and board edge: the static albedo from the background
    /// pass, this frame's light (these are not shadowed by the produce).
    #[inline]
    fn shade_background(
        &self,
        i: usize,
        kind: u8,
        d: &Vector3<f64>,
        lights: &Lights,
        surfaces: &Surfaces,
    ) -> (Rgb, f32, f32, f32) {
        const S: f32 = 1.0 / 255.0;
        let bg = self.bg[i];
        let mut albedo = [
            bg.albedo[0] as f32 * S,
            bg.albedo[1] as f32 * S,
            bg.albedo[2] as f32 * S,
        ];
        if kind == K_TABLE {
            albedo = [0, 1, 2].map(|k| albedo[k] * surfaces.bench_gain[k]);
        }
        let n = code_normal(self.face[i]);
        let ndl = n.dot(&lights.l).max(0.0);
        let hemi = 0.75 + 0.25 * n.z;
        let diffuse = lights.amb * hemi * bg.albedo[3] as f32 * S + lights.li * ndl;
        // Only the PLA walls have a sheen worth computing.
        let spec = if kind == K_WALL && ndl > 0.0 {
            let view = -Vector3::new(d.x as f32, d.y as f32, d.z as f32).normalize();
            let half = (lights.l + view).normalize();
            0.12 * lights.li * n.dot(&half).max(0.0).powi(24)
        } else {
            0.0
        };
        (albedo, diffuse, spec, 1.0)
    }

    /// A produce pixel: its material, shadows from the other pieces, Lambert
    /// and Blinn-Phong, and a darkening towards the silhouette. Returns
    /// (albedo, diffuse irradiance, specular radiance, silhouette factor).
    #[inline(never)]
    fn shade_piece(
        &self,
        solids: &[RenderPiece],
        i: usize,
        d: &Vector3<f64>,
        lights: &Lights,
    ) -> (Rgb, f32, f32, f32) {
        let view = -Vector3::new(d.x as f32, d.y as f32, d.z as f32).normalize();
        let ([px, py, pz], [nx, ny, nz]) = (self.point[i], self.normal[i]);
        let (p, n) = (Vector3::new(px, py, pz), Vector3::new(nx, ny, nz));
        let idx = self.out.instance[i] as usize - 1;
        let piece = &solids[idx];
        let prep = &self.prepared[idx];
        // Distractors' solids follow the pieces.
        let first_other = solids.len() - self.others.len();
        let m = if idx >= first_other {
            let r = piece.shape.whole.max_radius_m() as f32;
            shading::distractor_skin(self.others[idx - first_other], &p, &n, r, prep.seed)
        } else {
            piece_material(&self.palette, piece, &p, &n, self.face[i], prep.seed)
        };
        // Shadows cast by the other pieces.
        let pb = Vector3::new(
            prep.tx + prep.cos * p.x as f64 - prep.sin * p.y as f64,
            prep.ty + prep.sin * p.x as f64 + prep.cos * p.y as f64,
            p.z as f64,
        );
        let mut vis = 1.0f32;
        for (j, other) in self.prepared.iter().enumerate() {
            if j == idx || pb.z > other.height_m || !other.in_shadow_rect(pb.x, pb.y) {
                continue;
            }
            let q = other.local_point(&pb);
            let s_max = (other.height_m - pb.z + 0.005) / lights.light.z.max(0.05);
            if piece_sdf(&solids[j].shape, &q) < s_max {
                let lj = other.local_dir(&lights.light);
                vis *= soft_shadow(&solids[j].shape, &q, &lj, s_max, lights.softness_rad) as f32;
            }
        }
        let nrm = prep.board_dir_f32(&m.normal);
        // Produce darkens towards its silhouette: the rim sees the board and
        // its neighbours more than the room, so touching pieces keep a dark
        // seam between them.
        let ndv = nrm.dot(&view).clamp(0.0, 1.0);
        let edge = 0.45 + 0.55 * ndv.sqrt();
        let ndl = nrm.dot(&lights.l).max(0.0);
        // Hemispherical ambient: the room above is brighter than the board below.
        let hemi = 0.75 + 0.25 * nrm.z;
        let diffuse = lights.amb * hemi + lights.li * ndl * vis;
        let spec = if ndl > 0.0 {
            let half = (lights.l + view).normalize();
            m.ks * lights.li * vis * nrm.dot(&half).max(0.0).powi(m.shininess)
        } else {
            0.0
        };
        (m.albedo, diffuse, spec, edge)
    }
}

/// The material of a piece at a local point, by food and face.
fn piece_material(
    pal: &Palette,
    piece: &RenderPiece,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    face: u8,
    seed: u32,
) -> Material {
    let whole = &piece.shape.whole;
    let flesh = face != 0;
    match (piece.shape.food, flesh) {
        (FoodClass::Apple, false) => {
            shading::apple_skin(pal, p, n, whole.max_radius_m() as f32, seed)
        }
        (FoodClass::Apple, true) => {
            shading::apple_flesh(pal, p, n, whole.max_radius_m() as f32, seed)
        }
        (FoodClass::Cucumber, false) => shading::cucumber_skin(pal, whole, p, n, seed),
        (FoodClass::Cucumber, true) => shading::cucumber_flesh(pal, whole, p, n, seed),
        (FoodClass::Carrot, false) => shading::carrot_skin(pal, whole, p, n, seed),
        (FoodClass::Carrot, true) => shading::carrot_flesh(pal, whole, p, n, seed),
    }
}
