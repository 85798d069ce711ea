//! Pass 1, the background: every pixel's ray against the board slab, the
//! walls and the bench, with the shading inputs that do not change while
//! the camera stays put (albedo, the board's shadow-map tap). Kept from
//! frame to frame while the pose, intrinsics and board stay the same.

use nalgebra::{Isometry3, Vector3};

use super::super::raycast::{Background, BackgroundKind};
use super::super::shading::{self, Palette, Rgb};
use super::SHADOW_CELL_M;
use super::{K_BOARD, K_BOARD_SIDE, K_SKY, K_TABLE, K_WALL, Renderer};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::PinholeIntrinsics;

/// Resolution of the wood texture, metres per texel.
const WOOD_CELL_M: f64 = 0.00075;

/// What the background pass depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BackgroundKey {
    pub(super) board_t_camera: Isometry3<f64>,
    pub(super) intrinsics: PinholeIntrinsics,
    pub(super) geometry: BoardGeometry,
}

/// What the background pass leaves per pixel for the shading, besides depth,
/// kind and normal: everything about the board, walls and bench that does
/// not change while the camera stays put.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct BgPixel {
    /// Linear albedo x 255, and in `[3]` the surface's own ambient factor x 255
    /// (the foot of a wall sees less of the room).
    pub(super) albedo: [u8; 4],
    /// First shadow-map cell of the bilinear tap (board top only).
    pub(super) shadow_cell: u32,
    /// Bilinear weights x 255 along board x and y.
    pub(super) shadow_w: [u8; 2],
}

/// The board's wood albedo, sampled once per board geometry.
///
/// Stored y-fastest as 8-bit linear RGB: at the observe pose consecutive
/// pixels of an image row step along board y, so a row of pixels reads the
/// texture almost sequentially (a 4.8 MB float texture read across its rows
/// missed the cache on every pixel and cost a third of the frame). Sampled
/// nearest: a texel (0.75 mm) is smaller than a pixel's footprint (~0.95 mm).
#[derive(Debug, Clone, Default)]
pub(super) struct WoodTexture {
    key: Option<[u64; 2]>,
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    albedo: Vec<[u8; 4]>,
}

impl WoodTexture {
    /// The albedo at board point (x, y), nearest texel.
    #[inline]
    fn sample(&self, x: f32, y: f32) -> Rgb {
        let inv = (1.0 / WOOD_CELL_M) as f32;
        let gx = ((x - self.x0 as f32) * inv + 0.5).clamp(0.0, (self.nx - 1) as f32) as i32;
        let gy = ((y - self.y0 as f32) * inv + 0.5).clamp(0.0, (self.ny - 1) as f32) as i32;
        let t = self.albedo[gx as usize * self.ny + gy as usize];
        const S: f32 = 1.0 / 255.0;
        [t[0] as f32 * S, t[1] as f32 * S, t[2] as f32 * S]
    }

    /// Samples the wood over the board slab `+-ex` x `+-ey` (unless it
    /// already covers exactly that).
    pub(super) fn cover(&mut self, ex: f64, ey: f64, palette: &Palette) {
        let key = [ex.to_bits(), ey.to_bits()];
        if self.key != Some(key) {
            let nx = (2.0 * ex / WOOD_CELL_M).ceil() as usize + 2;
            let ny = (2.0 * ey / WOOD_CELL_M).ceil() as usize + 2;
            self.x0 = -ex;
            self.y0 = -ey;
            self.nx = nx;
            self.ny = ny;
            self.albedo.clear();
            self.albedo.reserve(nx * ny);
            for ix in 0..nx {
                for iy in 0..ny {
                    let (x, y) = (-ex + ix as f64 * WOOD_CELL_M, -ey + iy as f64 * WOOD_CELL_M);
                    let c = shading::wood_albedo(palette, x as f32, y as f32);
                    let q = |v: f32| (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
                    self.albedo.push([q(c[0]), q(c[1]), q(c[2]), 0]);
                }
            }
            self.key = Some(key);
        }
    }
}

impl Renderer {
    /// Lays the background into the G-buffer (depth, kind, normal code; no
    /// produce), casting it anew only when `key` changed.
    pub(super) fn background_pass(
        &mut self,
        key: BackgroundKey,
        background: &Background,
        o: &Vector3<f64>,
        ray: &impl Fn(usize, usize) -> Vector3<f64>,
    ) {
        if self.bg_key != Some(key) {
            let (w, h) = (
                key.intrinsics.width as usize,
                key.intrinsics.height as usize,
            );
            self.bg_depth.resize(w * h, 0.0);
            self.bg_kind.resize(w * h, 0);
            self.bg_face.resize(w * h, 0);
            self.bg.resize(w * h, BgPixel::default());
            for v in 0..h {
                for u in 0..w {
                    let i = v * w + u;
                    // Background pixels keep depth, kind, a normal code and
                    // their static shading inputs; no point or float normal.
                    let d = ray(u, v);
                    let (t, kind, code) = match background.hit(o, &d) {
                        Some((t, kind, n)) => (
                            t as f32,
                            match kind {
                                BackgroundKind::Table => K_TABLE,
                                BackgroundKind::Board if n.z > 0.5 => K_BOARD,
                                BackgroundKind::Board => K_BOARD_SIDE,
                                BackgroundKind::Wall => K_WALL,
                            },
                            normal_code(&n),
                        ),
                        None => (f32::INFINITY, K_SKY, 4),
                    };
                    self.bg_depth[i] = t;
                    self.bg_kind[i] = kind;
                    self.bg_face[i] = code;
                    let p = o + d * t as f64;
                    self.bg[i] = self.background_pixel(kind, code, &p);
                }
            }
            self.bg_key = Some(key);
        }
        self.out.depth_m.copy_from_slice(&self.bg_depth);
        self.kind.copy_from_slice(&self.bg_kind);
        self.face.copy_from_slice(&self.bg_face);
        self.out.instance.fill(0);
    }

    /// The static shading inputs of a background pixel (see [`BgPixel`]).
    fn background_pixel(&self, kind: u8, code: u8, p: &Vector3<f64>) -> BgPixel {
        let q = |v: f32| (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
        let pf = Vector3::new(p.x as f32, p.y as f32, p.z as f32);
        let n = code_normal(code);
        let pal = &self.palette;
        let (albedo, ao) = match kind {
            K_BOARD => (self.wood.sample(pf.x, pf.y), 1.0),
            K_BOARD_SIDE => (shading::wood_edge(pal, &pf), 1.0),
            // Wall faces are darker near the board they stand on.
            K_WALL => (
                shading::wall_material(pal, &pf, &n).albedo,
                if n.z < 0.5 {
                    1.0 - 0.3 * (-(pf.z / 0.01)).exp()
                } else {
                    1.0
                },
            ),
            K_TABLE => (shading::table_albedo(pal, &pf), 1.0),
            _ => ([0.0; 3], 1.0),
        };
        let mut px = BgPixel {
            albedo: [q(albedo[0]), q(albedo[1]), q(albedo[2]), q(ao)],
            ..BgPixel::default()
        };
        if kind == K_BOARD {
            let sm = &self.shadow;
            let gx = ((p.x - sm.x0) * (1.0 / SHADOW_CELL_M)).clamp(0.0, (sm.nx - 2) as f64);
            let gy = ((p.y - sm.y0) * (1.0 / SHADOW_CELL_M)).clamp(0.0, (sm.ny - 2) as f64);
            let (ix, iy) = (gx as usize, gy as usize);
            px.shadow_cell = (ix * sm.ny + iy) as u32;
            px.shadow_w = [q((gx - ix as f64) as f32), q((gy - iy as f64) as f32)];
        }
        px
    }
}

/// Packs an axis-aligned unit normal (background surfaces) into a byte.
#[inline]
fn normal_code(n: &Vector3<f64>) -> u8 {
    let axis = if n.x.abs() > 0.5 {
        0
    } else if n.y.abs() > 0.5 {
        1
    } else {
        2
    };
    2 * axis as u8 + u8::from(n[axis] < 0.0)
}

/// The normal a [`normal_code`] stands for.
#[inline]
pub(super) fn code_normal(code: u8) -> Vector3<f32> {
    let mut n = Vector3::zeros();
    n[(code as usize / 2).min(2)] = if code.is_multiple_of(2) { 1.0 } else { -1.0 };
    n
}
