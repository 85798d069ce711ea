//! Pass 2, the produce: each piece's rays cast only inside its projected
//! bounding box and depth-tested against the background, so the cost goes
//! with the pixels the produce covers; and the per-frame bookkeeping of a
//! piece that the later passes share ([`Prepared`]).

use nalgebra::{Isometry3, Point3, Vector3};

use super::super::raycast::intersect_piece;
use super::super::shading;
use super::{AO_REACH_M, SHADOW_CELL_M};
use super::{K_PIECE, RenderPiece, Renderer, Variation};
use crate::produce::{PieceShape, WholeShape};
use robochop_shared::cell::PinholeIntrinsics;

/// Per-frame data about one piece.
#[derive(Debug, Clone, Copy)]
pub(super) struct Prepared {
    pub(super) cos: f64,
    pub(super) sin: f64,
    pub(super) tx: f64,
    pub(super) ty: f64,
    /// Camera centre in the piece's local frame.
    pub(super) o_local: Vector3<f64>,
    /// Pixel rectangle to cast in: u0, v0, u1, v1 (exclusive ends).
    pub(super) px_rect: [usize; 4],
    /// Board-frame xy rectangle it can shadow or darken: x0, y0, x1, y1.
    pub(super) shadow_rect: [f64; 4],
    /// Top of the piece's bounding box above the board, metres.
    pub(super) height_m: f64,
    pub(super) seed: u32,
}

impl Prepared {
    #[inline]
    pub(super) fn local_dir(&self, d: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos * d.x + self.sin * d.y,
            -self.sin * d.x + self.cos * d.y,
            d.z,
        )
    }

    #[inline]
    pub(super) fn local_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (x, y) = (p.x - self.tx, p.y - self.ty);
        Vector3::new(
            self.cos * x + self.sin * y,
            -self.sin * x + self.cos * y,
            p.z,
        )
    }

    #[inline]
    pub(super) fn board_dir_f32(&self, n: &Vector3<f32>) -> Vector3<f32> {
        let (c, s) = (self.cos as f32, self.sin as f32);
        Vector3::new(c * n.x - s * n.y, s * n.x + c * n.y, n.z)
    }

    #[inline]
    pub(super) fn in_shadow_rect(&self, x: f64, y: f64) -> bool {
        x >= self.shadow_rect[0]
            && x <= self.shadow_rect[2]
            && y >= self.shadow_rect[1]
            && y <= self.shadow_rect[3]
    }
}

impl Renderer {
    /// Prepares every piece for the frame and casts its rays into the
    /// G-buffer where it is nearer than what is there.
    pub(super) fn produce_pass(
        &mut self,
        solids: &[RenderPiece],
        board_t_camera: &Isometry3<f64>,
        intrinsics: &PinholeIntrinsics,
        light: &Vector3<f64>,
        variation: &Variation,
        ray: &impl Fn(usize, usize) -> Vector3<f64>,
    ) {
        let w = intrinsics.width as usize;
        let o = board_t_camera.translation.vector;
        let camera_t_board = board_t_camera.inverse();
        self.prepared.clear();
        self.out.classes.clear();
        self.out.piece_ids.clear();
        for piece in solids {
            let p = prepare(
                piece,
                &camera_t_board,
                &o,
                intrinsics,
                light,
                variation.light_softness_rad,
            );
            self.prepared.push(p);
            self.out.classes.push(piece.shape.food);
            self.out.piece_ids.push(piece.id);
        }
        for (k, (piece, prep)) in solids.iter().zip(&self.prepared).enumerate() {
            let [u0, v0, u1, v1] = prep.px_rect;
            for v in v0..v1 {
                for u in u0..u1 {
                    let i = v * w + u;
                    let d = prep.local_dir(&ray(u, v));
                    let t_max = self.out.depth_m[i] as f64;
                    if let Some(hit) = intersect_piece(&piece.shape, &prep.o_local, &d, t_max) {
                        self.out.depth_m[i] = hit.t as f32;
                        self.out.instance[i] = (k + 1).min(u16::MAX as usize) as u16;
                        self.kind[i] = K_PIECE;
                        self.face[i] = hit.face;
                        let (n, p) = (hit.n_local, hit.p_local);
                        self.normal[i] = [n.x as f32, n.y as f32, n.z as f32];
                        self.point[i] = [p.x as f32, p.y as f32, p.z as f32];
                    }
                }
            }
        }
    }
}

/// Per-frame bookkeeping for a piece: transforms, the pixel box to cast in
/// and the board region it can darken.
fn prepare(
    piece: &RenderPiece,
    camera_t_board: &Isometry3<f64>,
    camera_in_board: &Vector3<f64>,
    k: &PinholeIntrinsics,
    light: &Vector3<f64>,
    softness_rad: f64,
) -> Prepared {
    let [tx, ty, yaw] = piece.pose_board;
    let (sin, cos) = yaw.sin_cos();
    let mut prep = Prepared {
        cos,
        sin,
        tx,
        ty,
        o_local: Vector3::zeros(),
        px_rect: [0; 4],
        shadow_rect: [0.0; 4],
        height_m: piece.shape.whole.height_m(),
        seed: shading::piece_seed(piece.id),
    };
    prep.o_local = prep.local_point(camera_in_board);
    let (lo, hi) = local_bounds(&piece.shape);
    let corners_xy = [
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [hi[0], hi[1]],
        [lo[0], hi[1]],
    ];
    let (mut umin, mut vmin, mut umax, mut vmax) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    let (mut bx0, mut by0, mut bx1, mut by1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    let mut behind = false;
    for [x, y] in corners_xy {
        let (bx, by) = (tx + cos * x - sin * y, ty + sin * x + cos * y);
        (bx0, by0, bx1, by1) = (bx0.min(bx), by0.min(by), bx1.max(bx), by1.max(by));
        for z in [0.0, prep.height_m] {
            let pc = camera_t_board * Point3::new(bx, by, z);
            match k.project(&pc) {
                Some([u, v]) if pc.z > 1e-3 => {
                    (umin, vmin, umax, vmax) = (umin.min(u), vmin.min(v), umax.max(u), vmax.max(v));
                }
                _ => behind = true,
            }
        }
    }
    let (w, h) = (k.width as f64, k.height as f64);
    prep.px_rect = if behind {
        [0, 0, k.width as usize, k.height as usize]
    } else {
        let clamp_w = |x: f64| x.clamp(0.0, w) as usize;
        let clamp_h = |x: f64| x.clamp(0.0, h) as usize;
        [
            clamp_w(umin.floor() - 1.0),
            clamp_h(vmin.floor() - 1.0),
            clamp_w(umax.ceil() + 2.0),
            clamp_h(vmax.ceil() + 2.0),
        ]
    };
    // Shadow region: the footprint box swept away from the light down to the
    // board, grown by the penumbra and the contact-darkening reach.
    let lz = light.z.max(0.05);
    let (sx, sy) = (-light.x / lz * prep.height_m, -light.y / lz * prep.height_m);
    let grow = AO_REACH_M + prep.height_m / lz * softness_rad + SHADOW_CELL_M;
    prep.shadow_rect = [
        bx0.min(bx0 + sx) - grow,
        by0.min(by0 + sy) - grow,
        bx1.max(bx1 + sx) + grow,
        by1.max(by1 + sy) + grow,
    ];
    prep
}

/// Local-frame xy bounding box of a piece: the whole's box clipped by the
/// cuts (on a fixed-size polygon, so no allocation).
fn local_bounds(shape: &PieceShape) -> ([f64; 2], [f64; 2]) {
    let (x0, x1, r) = match shape.whole {
        WholeShape::Sphere { radius_m } => (-radius_m, radius_m, radius_m),
        WholeShape::Capsule {
            half_length_m,
            radius_neg_m,
            radius_pos_m,
        } => (
            -half_length_m - radius_neg_m,
            half_length_m + radius_pos_m,
            radius_neg_m.max(radius_pos_m),
        ),
    };
    const CAP: usize = 24;
    let mut poly = [[0.0f64; 2]; CAP];
    let mut n = 4;
    poly[..4].copy_from_slice(&[[x0, -r], [x1, -r], [x1, r], [x0, r]]);
    if shape.cuts.len() <= CAP - 4 {
        for cut in &shape.cuts {
            let mut next = [[0.0f64; 2]; CAP];
            let mut m = 0;
            for i in 0..n {
                let (p, q) = (poly[i], poly[(i + 1) % n]);
                let (dp, dq) = (cut.signed_distance_m(p), cut.signed_distance_m(q));
                if dp <= 0.0 && m < CAP {
                    next[m] = p;
                    m += 1;
                }
                if ((dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0)) && m < CAP {
                    let t = dp / (dp - dq);
                    next[m] = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
                    m += 1;
                }
            }
            if m < 3 {
                // Nothing left: an empty box far away.
                return ([0.0, 0.0], [0.0, 0.0]);
            }
            poly = next;
            n = m;
        }
    }
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in &poly[..n] {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    (lo, hi)
}
