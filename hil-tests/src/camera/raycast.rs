//! Analytic ray casting against the board, its walls and the produce solids,
//! plus a signed-distance approximation of a piece for soft shadows and
//! ambient occlusion.
//!
//! Rays are `o + t d` with `d` *not* normalised: the renderer builds `d` so
//! that its camera-frame z component is 1, which makes `t` the depth along
//! the optical axis directly, in every frame (rigid transforms keep `t`).

use nalgebra::Vector3;

use crate::produce::{HalfPlane, PieceShape, WholeShape};
use robochop_shared::cell::BoardGeometry;

/// Smallest ray parameter accepted as a hit (metres of depth): keeps a
/// surface from hitting itself and the camera from seeing inside its lens.
pub(crate) const T_MIN: f64 = 1e-6;

/// Where a ray enters a piece.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PieceHit {
    /// Ray parameter (depth along the optical axis), metres.
    pub t: f64,
    /// Hit point in the piece's local frame, metres.
    pub p_local: Vector3<f64>,
    /// Outward unit normal in the piece's local frame.
    pub n_local: Vector3<f64>,
    /// 0 for the skin of the whole solid, `k + 1` for the flat flesh face of cut `k`.
    pub face: u8,
}

/// Both roots of `a t^2 + 2 h t + c = 0`, ascending, if real. Solving with the
/// half coefficient `h` keeps the common sphere case exact to the last bit.
#[inline]
fn roots(a: f64, h: f64, c: f64) -> Option<(f64, f64)> {
    if a.abs() < 1e-18 {
        // Degenerate (ray parallel to a cone generator): one linear root.
        if h.abs() < 1e-18 {
            return None;
        }
        let t = -c / (2.0 * h);
        return Some((t, t));
    }
    let disc = h * h - a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    // Numerically stable form: avoid cancelling `-h + s` when h ~ s.
    let q = -(h + s.copysign(h));
    let (t0, t1) = if q.abs() < 1e-300 {
        (0.0, 0.0)
    } else {
        (q / a, c / q)
    };
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// Front root of a ray against a sphere, if it hits.
#[inline]
fn sphere_front(o: &Vector3<f64>, d: &Vector3<f64>, c: &Vector3<f64>, r: f64) -> Option<f64> {
    let oc = o - c;
    roots(d.dot(d), oc.dot(d), oc.dot(&oc) - r * r).map(|(t0, _)| t0)
}

/// Taper coefficients of a capsule's cone part: radius = `a + b x` for
/// `|x| <= half_length`.
#[inline]
fn cone_coeffs(half_length_m: f64, r_neg: f64, r_pos: f64) -> (f64, f64) {
    (
        0.5 * (r_neg + r_pos),
        (r_pos - r_neg) / (2.0 * half_length_m.max(1e-12)),
    )
}

/// True when the local point is on the kept side of every cut except `skip`
/// (pass `usize::MAX` to check them all), with tolerance `eps_m`.
#[inline]
fn kept_except(cuts: &[HalfPlane], p: &Vector3<f64>, skip: usize, eps_m: f64) -> bool {
    cuts.iter()
        .enumerate()
        .all(|(i, c)| i == skip || c.signed_distance_m([p.x, p.y]) <= eps_m)
}

/// True when the local point lies inside the whole solid (before cuts), with
/// tolerance `eps_m`. The solid is exactly the one `produce` describes: the
/// union of spheres along the axis with the radius at the clamped axial
/// coordinate (a sphere, or a possibly tapered cylinder with round ends).
#[inline]
pub(crate) fn solid_contains(whole: &WholeShape, p: &Vector3<f64>, eps_m: f64) -> bool {
    match *whole {
        WholeShape::Sphere { radius_m } => {
            let dz = p.z - radius_m;
            p.x * p.x + p.y * p.y + dz * dz <= (radius_m + eps_m) * (radius_m + eps_m)
        }
        WholeShape::Capsule { half_length_m, .. } => {
            let zc = whole.axis_height_m();
            let xa = p.x.clamp(-half_length_m, half_length_m);
            let r = whole.radius_at_m(xa) + eps_m;
            let dx = p.x - xa;
            let dz = p.z - zc;
            dx * dx + p.y * p.y + dz * dz <= r * r
        }
    }
}

/// Outward unit normal of the whole solid's surface at (or near) a local point.
#[inline]
pub(crate) fn solid_normal(whole: &WholeShape, p: &Vector3<f64>) -> Vector3<f64> {
    let n = match *whole {
        WholeShape::Sphere { radius_m } => Vector3::new(p.x, p.y, p.z - radius_m),
        WholeShape::Capsule {
            half_length_m,
            radius_neg_m,
            radius_pos_m,
        } => {
            let zc = whole.axis_height_m();
            if p.x > half_length_m {
                Vector3::new(p.x - half_length_m, p.y, p.z - zc)
            } else if p.x < -half_length_m {
                Vector3::new(p.x + half_length_m, p.y, p.z - zc)
            } else {
                // Gradient of y^2 + z'^2 - (a + b x)^2, halved.
                let (a, b) = cone_coeffs(half_length_m, radius_neg_m, radius_pos_m);
                Vector3::new(-b * (a + b * p.x), p.y, p.z - zc)
            }
        }
    };
    let len = n.norm();
    if len > 1e-15 { n / len } else { Vector3::z() }
}

/// First point where the ray `o + t d` (local frame) enters the piece with
/// `T_MIN < t < t_max`.
///
/// The piece is the whole solid intersected with the kept half spaces of its
/// cuts. Its boundary is the solid's skin where every cut keeps it, plus each
/// cut plane where the solid contains it and the other cuts keep it (the flat
/// flesh face). From outside, the first crossing of that boundary is the
/// entry, so this takes the nearest candidate of both kinds.
pub(crate) fn intersect_piece(
    shape: &PieceShape,
    o: &Vector3<f64>,
    d: &Vector3<f64>,
    t_max: f64,
) -> Option<PieceHit> {
    let mut best_t = t_max;
    let mut best_face: Option<u8> = None;
    let cuts = &shape.cuts;
    // Skin candidates: up to four quadric roots; the entering ones matter.
    let consider_skin = |t: f64, best_t: &mut f64, best_face: &mut Option<u8>| {
        if t > T_MIN && t < *best_t {
            let p = o + d * t;
            if kept_except(cuts, &p, usize::MAX, 1e-12) {
                *best_t = t;
                *best_face = Some(0);
            }
        }
    };
    match shape.whole {
        WholeShape::Sphere { radius_m } => {
            // A sphere is convex: only the front root can be an entry.
            if let Some(t0) = sphere_front(o, d, &Vector3::new(0.0, 0.0, radius_m), radius_m) {
                consider_skin(t0, &mut best_t, &mut best_face);
            }
        }
        WholeShape::Capsule {
            half_length_m,
            radius_neg_m,
            radius_pos_m,
        } => {
            let zc = shape.whole.axis_height_m();
            // End caps: front root, valid only beyond the end of the cone part.
            if let Some(t) = sphere_front(o, d, &Vector3::new(half_length_m, 0.0, zc), radius_pos_m)
                && o.x + t * d.x >= half_length_m
            {
                consider_skin(t, &mut best_t, &mut best_face);
            }
            if let Some(t) =
                sphere_front(o, d, &Vector3::new(-half_length_m, 0.0, zc), radius_neg_m)
                && o.x + t * d.x <= -half_length_m
            {
                consider_skin(t, &mut best_t, &mut best_face);
            }
            if half_length_m > 1e-9 {
                // Cone part: y^2 + z'^2 = (a + b x)^2 for |x| <= half length.
                let (a, b) = cone_coeffs(half_length_m, radius_neg_m, radius_pos_m);
                let oz = o.z - zc;
                let ra = a + b * o.x;
                let qa = d.y * d.y + d.z * d.z - b * b * d.x * d.x;
                let qh = o.y * d.y + oz * d.z - b * d.x * ra;
                let qc = o.y * o.y + oz * oz - ra * ra;
                if let Some((t0, t1)) = roots(qa, qh, qc) {
                    for t in [t0, t1] {
                        let x = o.x + t * d.x;
                        let r = a + b * x;
                        if x.abs() > half_length_m || r <= 0.0 {
                            continue;
                        }
                        // Entering: the ray runs against the outward gradient.
                        let (y, z) = (o.y + t * d.y, oz + t * d.z);
                        if -b * r * d.x + y * d.y + z * d.z < 0.0 {
                            consider_skin(t, &mut best_t, &mut best_face);
                        }
                    }
                }
            }
        }
    }
    // Flat flesh faces: each cut plane, entered against its outward normal.
    for (k, cut) in cuts.iter().enumerate() {
        let denom = cut.normal[0] * d.x + cut.normal[1] * d.y;
        if denom >= -1e-15 {
            continue;
        }
        let t = (cut.offset_m - cut.normal[0] * o.x - cut.normal[1] * o.y) / denom;
        if t <= T_MIN || t >= best_t {
            continue;
        }
        let p = o + d * t;
        if solid_contains(&shape.whole, &p, 1e-9) && kept_except(cuts, &p, k, 1e-9) {
            best_t = t;
            best_face = Some(k as u8 + 1);
        }
    }
    let face = best_face?;
    let p_local = o + d * best_t;
    let n_local = if face == 0 {
        solid_normal(&shape.whole, &p_local)
    } else {
        let c = &cuts[face as usize - 1];
        Vector3::new(c.normal[0], c.normal[1], 0.0)
    };
    Some(PieceHit {
        t: best_t,
        p_local,
        n_local,
        face,
    })
}

/// Approximate signed distance from a local point to the piece, metres
/// (negative inside). Exact for a sphere and an untapered capsule, a close
/// bound for the tapered one; the cuts enter as a max, which never
/// overestimates, so sphere tracing with it is safe.
#[inline]
pub(crate) fn piece_sdf(shape: &PieceShape, p: &Vector3<f64>) -> f64 {
    let mut s = match shape.whole {
        WholeShape::Sphere { radius_m } => {
            let dz = p.z - radius_m;
            (p.x * p.x + p.y * p.y + dz * dz).sqrt() - radius_m
        }
        WholeShape::Capsule { half_length_m, .. } => {
            let zc = shape.whole.axis_height_m();
            let xa = p.x.clamp(-half_length_m, half_length_m);
            let dx = p.x - xa;
            let dz = p.z - zc;
            (dx * dx + p.y * p.y + dz * dz).sqrt() - shape.whole.radius_at_m(xa)
        }
    };
    for c in &shape.cuts {
        s = s.max(c.signed_distance_m([p.x, p.y]));
    }
    s
}

/// What a background ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BackgroundKind {
    /// The bench under the board.
    Table,
    /// The cutting board (top or edge).
    Board,
    /// One of the printed barrier walls.
    Wall,
}

/// An axis-aligned box in the board frame.
#[derive(Debug, Clone, Copy)]
struct Aabb {
    min: [f64; 3],
    max: [f64; 3],
}

impl Aabb {
    /// Entry parameter and outward normal axis/sign of a ray, if it enters
    /// the box in front of the origin.
    #[inline]
    fn enter(&self, o: &Vector3<f64>, inv_d: &[f64; 3]) -> Option<(f64, usize, f64)> {
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        let mut axis = 0;
        let mut sign = 1.0;
        for k in 0..3 {
            let (t0, t1) = (
                (self.min[k] - o[k]) * inv_d[k],
                (self.max[k] - o[k]) * inv_d[k],
            );
            let (lo, hi, s) = if t0 <= t1 {
                (t0, t1, -1.0)
            } else {
                (t1, t0, 1.0)
            };
            if lo > t_near {
                t_near = lo;
                axis = k;
                sign = s;
            }
            t_far = t_far.min(hi);
        }
        (t_near <= t_far && t_near > T_MIN).then_some((t_near, axis, sign))
    }
}

/// The static scene behind the produce: board slab, four walls and the bench.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Background {
    walls: [Aabb; 4],
    slab: Aabb,
    half_x_m: f64,
    half_y_m: f64,
    wall_height_m: f64,
    table_z_m: f64,
}

/// How far the wooden board reaches beyond the outside of the walls, metres.
pub(crate) const BOARD_MARGIN_M: f64 = 0.015;
/// Thickness of the wooden board, metres (the bench is this far below the
/// board surface).
pub(crate) const BOARD_THICKNESS_M: f64 = 0.02;

impl Background {
    /// The background of a board geometry.
    pub(crate) fn new(g: &BoardGeometry) -> Background {
        let [hx, hy] = g.half_extents_m();
        let (t, h) = (g.wall_thickness_m, g.wall_height_m);
        let walls = [
            Aabb {
                min: [hx, -hy - t, 0.0],
                max: [hx + t, hy + t, h],
            },
            Aabb {
                min: [-hx - t, -hy - t, 0.0],
                max: [-hx, hy + t, h],
            },
            Aabb {
                min: [-hx, hy, 0.0],
                max: [hx, hy + t, h],
            },
            Aabb {
                min: [-hx, -hy - t, 0.0],
                max: [hx, -hy, h],
            },
        ];
        let m = t + BOARD_MARGIN_M;
        let slab = Aabb {
            min: [-hx - m, -hy - m, -BOARD_THICKNESS_M],
            max: [hx + m, hy + m, 0.0],
        };
        Background {
            walls,
            slab,
            half_x_m: hx,
            half_y_m: hy,
            wall_height_m: h,
            table_z_m: -BOARD_THICKNESS_M,
        }
    }

    /// Nearest background hit: ray parameter, what it is and the outward
    /// normal in the board frame. `None` only for a ray that goes up into the
    /// sky.
    #[inline]
    pub(crate) fn hit(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
    ) -> Option<(f64, BackgroundKind, Vector3<f64>)> {
        // Fast path for the usual overhead view: the ray crosses the wall-top
        // plane and the board plane both inside the walled area, so (the
        // area being convex) the segment between cannot touch a wall.
        if d.z < 0.0 && o.z > self.wall_height_m {
            let inv_dz = 1.0 / d.z;
            let t0 = -o.z * inv_dz;
            let (x0, y0) = (o.x + t0 * d.x, o.y + t0 * d.y);
            if x0.abs() < self.half_x_m && y0.abs() < self.half_y_m {
                let tw = (self.wall_height_m - o.z) * inv_dz;
                let (xw, yw) = (o.x + tw * d.x, o.y + tw * d.y);
                if xw.abs() < self.half_x_m && yw.abs() < self.half_y_m {
                    return Some((t0, BackgroundKind::Board, Vector3::z()));
                }
            }
        }
        // The ray's footprint between the wall tops and the bench: only
        // boxes whose xy rectangle it overlaps can be hit (most rays that miss
        // the fast path see the bench or one wall, not all five boxes).
        let mut seg = [
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::INFINITY,
        ];
        if d.z < 0.0 && o.z > self.wall_height_m {
            let inv_dz = 1.0 / d.z;
            let (ta, tb) = (
                (self.wall_height_m - o.z) * inv_dz,
                (self.table_z_m - o.z) * inv_dz,
            );
            let (xa, ya, xb, yb) = (
                o.x + ta * d.x,
                o.y + ta * d.y,
                o.x + tb * d.x,
                o.y + tb * d.y,
            );
            seg = [xa.min(xb), ya.min(yb), xa.max(xb), ya.max(yb)];
        }
        let overlaps = |b: &Aabb| {
            seg[0] <= b.max[0] && seg[2] >= b.min[0] && seg[1] <= b.max[1] && seg[3] >= b.min[1]
        };
        let inv_d = [1.0 / d.x, 1.0 / d.y, 1.0 / d.z];
        let mut best: Option<(f64, BackgroundKind, Vector3<f64>)> = None;
        let mut consider = |t: f64, kind: BackgroundKind, n: Vector3<f64>| {
            if best.is_none_or(|(bt, _, _)| t < bt) {
                best = Some((t, kind, n));
            }
        };
        for w in self.walls.iter().filter(|w| overlaps(w)) {
            if let Some((t, axis, sign)) = w.enter(o, &inv_d) {
                let mut n = Vector3::zeros();
                n[axis] = sign;
                consider(t, BackgroundKind::Wall, n);
            }
        }
        if let Some((t, axis, sign)) = overlaps(&self.slab)
            .then(|| self.slab.enter(o, &inv_d))
            .flatten()
        {
            let mut n = Vector3::zeros();
            n[axis] = sign;
            consider(t, BackgroundKind::Board, n);
        }
        if d.z < 0.0 {
            let t = (self.table_z_m - o.z) / d.z;
            if t > T_MIN {
                consider(t, BackgroundKind::Table, Vector3::z());
            }
        }
        best
    }

    /// Visibility of a directional light from a point on the board surface
    /// inside the walls (1 lit, 0 in the walls' shadow), with a penumbra
    /// that grows with the distance to the wall's top edge.
    #[inline]
    pub(crate) fn wall_light_visibility(
        &self,
        x: f64,
        y: f64,
        l: &Vector3<f64>,
        softness_rad: f64,
    ) -> f64 {
        if x.abs() >= self.half_x_m || y.abs() >= self.half_y_m || l.z <= 1e-6 {
            return 1.0;
        }
        // Travel along the light's horizontal direction to the inner wall face.
        let mut s_exit = f64::INFINITY;
        if l.x > 1e-12 {
            s_exit = s_exit.min((self.half_x_m - x) / l.x);
        } else if l.x < -1e-12 {
            s_exit = s_exit.min((-self.half_x_m - x) / l.x);
        }
        if l.y > 1e-12 {
            s_exit = s_exit.min((self.half_y_m - y) / l.y);
        } else if l.y < -1e-12 {
            s_exit = s_exit.min((-self.half_y_m - y) / l.y);
        }
        if !s_exit.is_finite() {
            return 1.0;
        }
        let height_at_wall = s_exit * l.z;
        let half_width = (s_exit * softness_rad).max(1e-4);
        (((height_at_wall - self.wall_height_m) / half_width) * 0.5 + 0.5).clamp(0.0, 1.0)
    }

    /// Height of the walls above the board, metres.
    #[inline]
    pub(crate) fn wall_height_m(&self) -> f64 {
        self.wall_height_m
    }

    /// Distance from a board point to the nearest inner wall face, metres
    /// (for the darkening in the corner between board and wall).
    #[inline]
    pub(crate) fn distance_to_wall_m(&self, x: f64, y: f64) -> f64 {
        (self.half_x_m - x.abs()).min(self.half_y_m - y.abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::produce::{FoodDimensions, fraction_piece};
    use robochop_shared::food::FoodClass;

    #[test]
    fn straight_down_ray_hits_the_top_of_an_apple() {
        let shape = PieceShape::whole(FoodClass::Apple, WholeShape::Sphere { radius_m: 0.04 });
        let hit = intersect_piece(
            &shape,
            &Vector3::new(0.0, 0.0, 0.5),
            &Vector3::new(0.0, 0.0, -1.0),
            10.0,
        )
        .expect("hits");
        assert!((hit.t - 0.42).abs() < 1e-12);
        assert_eq!(hit.face, 0);
        assert!((hit.n_local - Vector3::z()).norm() < 1e-9);
    }

    #[test]
    fn capsule_top_matches_the_produce_height_map() {
        for food in [FoodClass::Cucumber, FoodClass::Carrot] {
            let shape = PieceShape::whole(food, FoodDimensions::nominal_shape(food));
            for i in 0..40 {
                let x = -0.1 + 0.005 * i as f64;
                let y = 0.003 * (i % 5) as f64;
                let hit = intersect_piece(
                    &shape,
                    &Vector3::new(x, y, 0.5),
                    &Vector3::new(0.0, 0.0, -1.0),
                    10.0,
                );
                let expect = shape.top_height_m([x, y]);
                match (hit, expect) {
                    (Some(h), Some(z)) => assert!(
                        (0.5 - h.t - z).abs() < 1e-9,
                        "{food} x={x}: {} vs {z}",
                        0.5 - h.t
                    ),
                    (None, None) => {}
                    other => panic!("{food} x={x} y={y}: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn cut_face_is_seen_from_its_side() {
        let whole = FoodDimensions::nominal_shape(FoodClass::Apple);
        // Half keeps y >= 0: its flat face looks along -y.
        let half = fraction_piece(FoodClass::Apple, whole, 0.5).expect("half");
        let r = whole.max_radius_m();
        let hit = intersect_piece(
            &half,
            &Vector3::new(0.0, -1.0, r),
            &Vector3::new(0.0, 1.0, 0.0),
            10.0,
        )
        .expect("hits");
        assert_eq!(hit.face, 1);
        assert!((hit.t - 1.0).abs() < 1e-12);
        // From the other side it is the skin.
        let hit = intersect_piece(
            &half,
            &Vector3::new(0.0, 1.0, r),
            &Vector3::new(0.0, -1.0, 0.0),
            10.0,
        )
        .expect("hits");
        assert_eq!(hit.face, 0);
        // A ray through the removed half misses.
        assert!(
            intersect_piece(
                &half,
                &Vector3::new(0.0, -0.02, 1.0),
                &Vector3::new(0.0, 0.0, -1.0),
                10.0
            )
            .is_none()
        );
    }

    #[test]
    fn sdf_sign_matches_containment() {
        let whole = FoodDimensions::nominal_shape(FoodClass::Carrot);
        let piece = fraction_piece(FoodClass::Carrot, whole, 0.5).expect("half");
        for i in 0..200 {
            let p = Vector3::new(-0.1 + 0.001 * i as f64, 0.004, 0.012);
            let inside = solid_contains(&piece.whole, &p, 0.0) && piece.keeps([p.x, p.y]);
            assert_eq!(piece_sdf(&piece, &p) < 0.0, inside, "x={}", p.x);
        }
    }

    #[test]
    fn background_sees_board_walls_and_table() {
        let bg = Background::new(&BoardGeometry::default());
        let o = Vector3::new(0.0, 0.0, 0.58);
        let (t, kind, _) = bg.hit(&o, &Vector3::new(0.0, 0.0, -1.0)).expect("board");
        assert_eq!(kind, BackgroundKind::Board);
        assert!((t - 0.58).abs() < 1e-12);
        // Straight down onto the +x wall top.
        let o = Vector3::new(0.18, 0.0, 0.58);
        let (t, kind, n) = bg.hit(&o, &Vector3::new(0.0, 0.0, -1.0)).expect("wall");
        assert_eq!(kind, BackgroundKind::Wall);
        assert!((t - 0.54).abs() < 1e-12 && n.z > 0.99);
        let o = Vector3::new(0.5, 0.0, 0.58);
        let (_, kind, _) = bg.hit(&o, &Vector3::new(0.0, 0.0, -1.0)).expect("table");
        assert_eq!(kind, BackgroundKind::Table);
    }
}
