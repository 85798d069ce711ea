//! Pass 3, the board's shadows: a board-plane grid of light visibility and
//! ambient occlusion at 2 mm, from the walls analytically and from each
//! piece by sphere tracing its signed distance towards the light (a soft
//! penumbra), only in the region that piece can darken.

use nalgebra::Vector3;

use super::super::raycast::{Background, piece_sdf};
use super::produce::Prepared;
use super::{AO_REACH_M, RenderPiece, Renderer, SHADOW_CELL_M};
use crate::produce::PieceShape;

/// A board-plane grid of light visibility and ambient occlusion, stored
/// y-fastest and interleaved (see [`WoodTexture`] for why y-fastest).
#[derive(Debug, Clone, Default)]
pub(super) struct ShadowMap {
    pub(super) x0: f64,
    pub(super) y0: f64,
    pub(super) nx: usize,
    pub(super) ny: usize,
    /// [visibility of the main light, ambient left], per cell.
    pub(super) cells: Vec<[f32; 2]>,
}

impl ShadowMap {
    /// Sizes the grid to cover the board slab `+-ex` x `+-ey`.
    pub(super) fn cover(&mut self, ex: f64, ey: f64) {
        let nx = (2.0 * ex / SHADOW_CELL_M).ceil() as usize + 2;
        let ny = (2.0 * ey / SHADOW_CELL_M).ceil() as usize + 2;
        self.x0 = -ex;
        self.y0 = -ey;
        self.nx = nx;
        self.ny = ny;
        self.cells.resize(nx * ny, [1.0, 1.0]);
    }

    /// Every cell from the walls alone: their shadow reaches at most wall
    /// height / tan(elevation) plus the penumbra into the board, and the
    /// corner darkening a few centimetres; cells farther in are simply lit.
    fn fill_from_walls(&mut self, bg: &Background, light: &Vector3<f64>, softness_rad: f64) {
        let sm = self;
        let reach_m = bg.wall_height_m() / light.z.max(0.05) * (1.0 + softness_rad) + 0.06;
        for ix in 0..sm.nx {
            let x = sm.x0 + ix as f64 * SHADOW_CELL_M;
            for iy in 0..sm.ny {
                let y = sm.y0 + iy as f64 * SHADOW_CELL_M;
                let dw = bg.distance_to_wall_m(x, y);
                sm.cells[ix * sm.ny + iy] = if dw > reach_m {
                    [1.0, 1.0]
                } else {
                    let vis = bg.wall_light_visibility(x, y, light, softness_rad) as f32;
                    // The corner between board and wall sees less of the room.
                    let ao = if dw >= 0.0 {
                        1.0 - 0.35 * (-dw / 0.012).exp() as f32
                    } else {
                        1.0
                    };
                    [vis, ao]
                };
            }
        }
    }

    /// Darkens the cells in a piece's shadow region by its shadow and its
    /// contact occlusion.
    fn darken_by(
        &mut self,
        piece: &RenderPiece,
        prep: &Prepared,
        light: &Vector3<f64>,
        softness_rad: f64,
    ) {
        let sm = self;
        let ix0 = (((prep.shadow_rect[0] - sm.x0) / SHADOW_CELL_M)
            .floor()
            .max(0.0) as usize)
            .min(sm.nx);
        let iy0 = (((prep.shadow_rect[1] - sm.y0) / SHADOW_CELL_M)
            .floor()
            .max(0.0) as usize)
            .min(sm.ny);
        let ix1 = (((prep.shadow_rect[2] - sm.x0) / SHADOW_CELL_M)
            .ceil()
            .max(0.0) as usize
            + 1)
        .min(sm.nx);
        let iy1 = (((prep.shadow_rect[3] - sm.y0) / SHADOW_CELL_M)
            .ceil()
            .max(0.0) as usize
            + 1)
        .min(sm.ny);
        let l_local = prep.local_dir(light);
        let s_max = (prep.height_m + 0.005) / light.z.max(0.05);
        for ix in ix0..ix1 {
            let x = sm.x0 + ix as f64 * SHADOW_CELL_M;
            for iy in iy0..iy1 {
                let y = sm.y0 + iy as f64 * SHADOW_CELL_M;
                let cell = &mut sm.cells[ix * sm.ny + iy];
                let p = prep.local_point(&Vector3::new(x, y, 0.0));
                let d0 = piece_sdf(&piece.shape, &p);
                if d0 < s_max {
                    cell[0] *= soft_shadow(&piece.shape, &p, &l_local, s_max, softness_rad) as f32;
                }
                if d0 < AO_REACH_M {
                    cell[1] *= ambient_occlusion(&piece.shape, &p) as f32;
                }
            }
        }
    }
}

impl Renderer {
    /// Fills the shadow map for this frame's light: walls, then each piece.
    pub(super) fn shadow_pass(
        &mut self,
        solids: &[RenderPiece],
        bg: &Background,
        light: &Vector3<f64>,
        softness_rad: f64,
    ) {
        self.shadow.fill_from_walls(bg, light, softness_rad);
        for (piece, prep) in solids.iter().zip(&self.prepared) {
            self.shadow.darken_by(piece, prep, light, softness_rad);
        }
    }
}

/// Fraction of the main light that reaches local point `p` past the piece
/// (1 lit .. 0 umbra), by sphere tracing towards the light and keeping the
/// narrowest clearance relative to the distance travelled (a penumbra whose
/// width grows with the distance to the occluder, as for a real lamp).
#[inline]
pub(super) fn soft_shadow(
    shape: &PieceShape,
    p: &Vector3<f64>,
    l: &Vector3<f64>,
    s_max: f64,
    softness_rad: f64,
) -> f64 {
    let k = softness_rad.max(1e-3);
    let mut res: f64 = 1.0;
    let mut s = 0.0015;
    for _ in 0..40 {
        let h = piece_sdf(shape, &(p + l * s));
        if h < 1e-4 {
            return 0.0;
        }
        res = res.min(h / (k * s));
        s += h.clamp(0.0015, 0.03);
        if s > s_max {
            break;
        }
    }
    let r = res.clamp(0.0, 1.0);
    r * r * (3.0 - 2.0 * r)
}

/// Ambient light left at a board point (local frame) next to a piece: a few
/// distance samples straight up, the way the piece closes off the sky.
#[inline]
fn ambient_occlusion(shape: &PieceShape, p: &Vector3<f64>) -> f64 {
    let mut occ = 0.0;
    for (h, wgt) in [(0.003, 0.45), (0.009, 0.3), (0.02, 0.25)] {
        let d = piece_sdf(shape, &Vector3::new(p.x, p.y, p.z + h));
        occ += wgt * ((h - d) / h).clamp(0.0, 1.0);
    }
    1.0 - 0.75 * occ
}
