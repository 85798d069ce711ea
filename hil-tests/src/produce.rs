//! Geometry of the produce: a whole fruit or vegetable as a simple solid, and
//! a piece of it as that solid cut by vertical planes.
//!
//! One description serves the physics (a convex footprint polygon with a
//! height) and the camera (analytic ray casting against the solid and its
//! flat cut faces), so what the controller pushes is what the vision sees.
//!
//! Coordinates here are in the piece's *local* frame: the frame of the whole
//! object it came from, origin on the board surface under the whole's centre,
//! x along the whole's long axis, z up. Pieces keep the frame of their whole;
//! where the piece lies is the pose of that frame on the board.

use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

/// The shape of a whole food, resting on the board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WholeShape {
    /// A sphere resting on the board (apple): centre at z = radius.
    Sphere {
        /// Radius, metres.
        radius_m: f64,
    },
    /// A capsule lying along local x (cucumber, carrot): a cylinder of
    /// `half_length_m` each side of the origin with hemispherical ends; the
    /// radius may taper linearly from `radius_neg_m` at -x to `radius_pos_m`
    /// at +x (a carrot). The axis sits at the height of the larger radius, so
    /// the solid touches the board along its thick end.
    Capsule {
        /// Half length of the cylindrical part, metres.
        half_length_m: f64,
        /// Radius at the -x end of the axis, metres.
        radius_neg_m: f64,
        /// Radius at the +x end of the axis, metres.
        radius_pos_m: f64,
    },
}

impl WholeShape {
    /// Largest radius of the solid, metres.
    pub fn max_radius_m(&self) -> f64 {
        match *self {
            WholeShape::Sphere { radius_m } => radius_m,
            WholeShape::Capsule {
                radius_neg_m,
                radius_pos_m,
                ..
            } => radius_neg_m.max(radius_pos_m),
        }
    }

    /// Half length of a capsule's cylindrical part, metres (0 for a sphere).
    pub fn half_length_m(&self) -> f64 {
        match *self {
            WholeShape::Capsule { half_length_m, .. } => half_length_m,
            WholeShape::Sphere { .. } => 0.0,
        }
    }

    /// Height of the top of the whole solid above the board, metres.
    pub fn height_m(&self) -> f64 {
        2.0 * self.max_radius_m()
    }

    /// Height of the axis (capsule) or centre (sphere) above the board, metres.
    pub fn axis_height_m(&self) -> f64 {
        self.max_radius_m()
    }

    /// Radius of the capsule at axial coordinate `x_m` (clamped to the
    /// cylinder part); the sphere's radius for a sphere.
    pub fn radius_at_m(&self, x_m: f64) -> f64 {
        match *self {
            WholeShape::Sphere { radius_m } => radius_m,
            WholeShape::Capsule {
                half_length_m,
                radius_neg_m,
                radius_pos_m,
            } => {
                let t = ((x_m / half_length_m.max(1e-9)) * 0.5 + 0.5).clamp(0.0, 1.0);
                radius_neg_m + (radius_pos_m - radius_neg_m) * t
            }
        }
    }

    /// The point of the segment `a`-`b` (local frame) nearest the axis (a
    /// capsule's, within its length) or the centre (a sphere's): where the
    /// surface above the segment is highest.
    pub fn nearest_axis_on(&self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
        let half_length_m = match *self {
            WholeShape::Sphere { .. } => 0.0,
            WholeShape::Capsule { half_length_m, .. } => half_length_m,
        };
        // Distance to the axis segment (-L, 0)-(L, 0), minimised over the
        // edge by a few golden-section steps (it is convex along the edge).
        let dist = |t: f64| {
            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let dx = p[0] - p[0].clamp(-half_length_m, half_length_m);
            dx.hypot(p[1])
        };
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let g = 0.5 * (5.0_f64.sqrt() - 1.0);
        for _ in 0..40 {
            let (t1, t2) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if dist(t1) <= dist(t2) {
                hi = t2;
            } else {
                lo = t1;
            }
        }
        let t = 0.5 * (lo + hi);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// Height of the top surface above the board at local (x, y), or `None`
    /// outside the solid's footprint. The solid is treated as the union of
    /// spheres along its axis, which is exact for the sphere and the
    /// untapered capsule and close for the tapered one.
    pub fn top_height_m(&self, local_xy_m: [f64; 2]) -> Option<f64> {
        let [x, y] = local_xy_m;
        let zc = self.axis_height_m();
        match *self {
            WholeShape::Sphere { radius_m } => {
                let r2 = radius_m * radius_m - x * x - y * y;
                (r2 >= 0.0).then(|| zc + r2.sqrt())
            }
            WholeShape::Capsule { half_length_m, .. } => {
                let xa = x.clamp(-half_length_m, half_length_m);
                let r = self.radius_at_m(xa);
                let dx = x - xa;
                let r2 = r * r - dx * dx - y * y;
                (r2 >= 0.0).then(|| zc + r2.sqrt())
            }
        }
    }

    /// Convex outline of the footprint (the solid seen from above), counter-
    /// clockwise, `segments` points per full turn of a round end.
    pub fn footprint_polygon(&self, segments: usize) -> Vec<[f64; 2]> {
        let n = segments.max(8);
        match *self {
            WholeShape::Sphere { radius_m } => (0..n)
                .map(|i| {
                    let a = core::f64::consts::TAU * i as f64 / n as f64;
                    [radius_m * a.cos(), radius_m * a.sin()]
                })
                .collect(),
            WholeShape::Capsule {
                half_length_m,
                radius_neg_m,
                radius_pos_m,
            } => {
                // Two half circles joined by straight (possibly tapered) sides.
                let half = n / 2;
                let mut pts = Vec::with_capacity(2 * (half + 1));
                for i in 0..=half {
                    let a = -core::f64::consts::FRAC_PI_2
                        + core::f64::consts::PI * i as f64 / half as f64;
                    pts.push([
                        half_length_m + radius_pos_m * a.cos(),
                        radius_pos_m * a.sin(),
                    ]);
                }
                for i in 0..=half {
                    let a = core::f64::consts::FRAC_PI_2
                        + core::f64::consts::PI * i as f64 / half as f64;
                    pts.push([
                        -half_length_m + radius_neg_m * a.cos(),
                        radius_neg_m * a.sin(),
                    ]);
                }
                pts
            }
        }
    }

    /// Volume of the whole solid, cubic metres.
    pub fn volume_m3(&self) -> f64 {
        use core::f64::consts::PI;
        match *self {
            WholeShape::Sphere { radius_m } => 4.0 / 3.0 * PI * radius_m.powi(3),
            WholeShape::Capsule {
                half_length_m,
                radius_neg_m,
                radius_pos_m,
            } => {
                let (a, b) = (radius_neg_m, radius_pos_m);
                let frustum = PI * 2.0 * half_length_m * (a * a + a * b + b * b) / 3.0;
                frustum + 2.0 / 3.0 * PI * (a.powi(3) + b.powi(3))
            }
        }
    }
}

/// A vertical cut plane in the local frame: the piece keeps the side where
/// `normal . p <= offset_m` (the normal points out of the piece, through the
/// flat flesh face).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HalfPlane {
    /// Unit normal in the local xy plane, pointing out of the piece.
    pub normal: [f64; 2],
    /// Signed distance of the plane from the local origin along `normal`, metres.
    pub offset_m: f64,
}

impl HalfPlane {
    /// The half plane bounded by the line through `point_m` with direction
    /// angle `line_angle_rad`, keeping the side that contains `keep_m`.
    pub fn through(point_m: [f64; 2], line_angle_rad: f64, keep_m: [f64; 2]) -> HalfPlane {
        let mut normal = [-line_angle_rad.sin(), line_angle_rad.cos()];
        let mut offset_m = normal[0] * point_m[0] + normal[1] * point_m[1];
        if normal[0] * keep_m[0] + normal[1] * keep_m[1] > offset_m {
            normal = [-normal[0], -normal[1]];
            offset_m = -offset_m;
        }
        HalfPlane { normal, offset_m }
    }

    /// Signed distance of a local point outside the kept side (positive = cut away).
    pub fn signed_distance_m(&self, p: [f64; 2]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] - self.offset_m
    }

    /// The other side of the same plane.
    pub fn flipped(&self) -> HalfPlane {
        HalfPlane {
            normal: [-self.normal[0], -self.normal[1]],
            offset_m: -self.offset_m,
        }
    }
}

/// One piece on the board: the whole it came from, cut by vertical planes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PieceShape {
    /// The food it is a piece of.
    pub food: FoodClass,
    /// The whole solid before any cut, in the local frame.
    pub whole: WholeShape,
    /// The cuts that bound this piece; a whole object has none.
    pub cuts: Vec<HalfPlane>,
}

/// Points per full turn used for footprint outlines.
pub const FOOTPRINT_SEGMENTS: usize = 48;

impl PieceShape {
    /// A whole, uncut object.
    pub fn whole(food: FoodClass, whole: WholeShape) -> PieceShape {
        PieceShape {
            food,
            whole,
            cuts: Vec::new(),
        }
    }

    /// True when the local point (x, y) is on the kept side of every cut.
    pub fn keeps(&self, local_xy_m: [f64; 2]) -> bool {
        self.cuts
            .iter()
            .all(|c| c.signed_distance_m(local_xy_m) <= 0.0)
    }

    /// Height of the top surface at a local point, `None` outside the piece.
    pub fn top_height_m(&self, local_xy_m: [f64; 2]) -> Option<f64> {
        if self.keeps(local_xy_m) {
            self.whole.top_height_m(local_xy_m)
        } else {
            None
        }
    }

    /// Convex footprint polygon in the local frame, counter-clockwise: the
    /// whole's outline clipped by every cut (Sutherland-Hodgman; both are
    /// convex, so the result is convex). Empty if the cuts remove everything.
    pub fn footprint_local_m(&self) -> Vec<[f64; 2]> {
        let mut poly = self.whole.footprint_polygon(FOOTPRINT_SEGMENTS);
        for cut in &self.cuts {
            poly = clip_polygon(&poly, cut);
            if poly.len() < 3 {
                return Vec::new();
            }
        }
        poly
    }

    /// Footprint area, square metres.
    pub fn footprint_area_m2(&self) -> f64 {
        signed_area(&self.footprint_local_m())
    }

    /// Highest point of the piece above the board, metres: exact for pieces
    /// that contain the whole's top, else on the footprint's boundary. The
    /// whole's surface falls away from its axis (a sphere's from its
    /// centre), so a piece cut off it is highest on a cut edge where the
    /// edge comes nearest the axis: each edge is sampled there, at its
    /// midpoint and at its vertices, just inside the outline. The blade
    /// model starts a cut only when it comes down onto the piece from above
    /// this height; an estimate below the surface read a straight descent
    /// as a push from the side, and the blade pressed the piece down
    /// without cutting it.
    pub fn height_m(&self) -> f64 {
        let poly = self.footprint_local_m();
        let c = polygon_centroid(&poly);
        let mut best = self.top_height_m(c).unwrap_or(0.0);
        let inside = |p: [f64; 2]| [c[0] + 0.999 * (p[0] - c[0]), c[1] + 0.999 * (p[1] - c[1])];
        for (i, &a) in poly.iter().enumerate() {
            let b = poly[(i + 1) % poly.len()];
            let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            for p in [a, mid, self.whole.nearest_axis_on(a, b)] {
                if let Some(h) = self.top_height_m(inside(p)) {
                    best = best.max(h);
                }
            }
        }
        if self.keeps([0.0, 0.0]) {
            best = best.max(self.whole.height_m());
        }
        best
    }

    /// Split along a vertical line (local frame) into the two sides.
    /// Returns `None` if the line misses the piece (one side would be empty).
    pub fn split(
        &self,
        point_m: [f64; 2],
        line_angle_rad: f64,
    ) -> Option<(PieceShape, PieceShape)> {
        let normal = [-line_angle_rad.sin(), line_angle_rad.cos()];
        let offset_m = normal[0] * point_m[0] + normal[1] * point_m[1];
        let a_side = HalfPlane { normal, offset_m };
        let mut a = self.clone();
        a.cuts.push(a_side);
        let mut b = self.clone();
        b.cuts.push(a_side.flipped());
        (a.footprint_local_m().len() >= 3 && b.footprint_local_m().len() >= 3).then_some((a, b))
    }
}

/// Clip a convex polygon by a half plane, keeping `signed_distance <= 0`.
pub fn clip_polygon(poly: &[[f64; 2]], cut: &HalfPlane) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let p = poly[i];
        let q = poly[(i + 1) % poly.len()];
        let dp = cut.signed_distance_m(p);
        let dq = cut.signed_distance_m(q);
        if dp <= 0.0 {
            out.push(p);
        }
        if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
            let t = dp / (dp - dq);
            out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
        }
    }
    out
}

pub use robochop_shared::polygon::{polygon_centroid, signed_area};

/// Typical whole sizes per food (reference sheet: apple 55-90 mm diameter,
/// cucumber 110-300 mm long and 35-50 mm wide, carrot 150-230 mm long and
/// 20-40 mm thick), as a nominal value and a range for random scenes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoodDimensions {
    /// Overall length range along the long axis (diameter for an apple), metres.
    pub length_m: (f64, f64),
    /// Largest thickness range (diameter), metres.
    pub thickness_m: (f64, f64),
    /// Density, kg/m^3 (DiSECt material data; carrot assumed like cucumber).
    pub density_kg_m3: f64,
}

impl FoodDimensions {
    /// Dimensions for a food.
    pub const fn of(food: FoodClass) -> FoodDimensions {
        match food {
            FoodClass::Apple => FoodDimensions {
                length_m: (0.065, 0.085),
                thickness_m: (0.065, 0.085),
                density_kg_m3: 787.0,
            },
            // Shorter than the longest supermarket cucumbers so that one fits
            // on the 0.35 m x 0.50 m board with room to push.
            FoodClass::Cucumber => FoodDimensions {
                length_m: (0.14, 0.20),
                thickness_m: (0.036, 0.046),
                density_kg_m3: 950.0,
            },
            FoodClass::Carrot => FoodDimensions {
                length_m: (0.15, 0.20),
                thickness_m: (0.024, 0.034),
                density_kg_m3: 1000.0,
            },
        }
    }

    /// The whole solid for a given overall length and thickness.
    pub fn shape(food: FoodClass, length_m: f64, thickness_m: f64) -> WholeShape {
        match food {
            FoodClass::Apple => WholeShape::Sphere {
                radius_m: 0.5 * length_m.max(thickness_m),
            },
            FoodClass::Cucumber => {
                let r = 0.5 * thickness_m;
                WholeShape::Capsule {
                    half_length_m: (0.5 * length_m - r).max(0.0),
                    radius_neg_m: r,
                    radius_pos_m: r,
                }
            }
            FoodClass::Carrot => {
                // Tapers to about a third of its thickness at the tip (+x).
                let r = 0.5 * thickness_m;
                let tip = r * 0.35;
                WholeShape::Capsule {
                    half_length_m: (0.5 * length_m - 0.5 * (r + tip)).max(0.0),
                    radius_neg_m: r,
                    radius_pos_m: tip,
                }
            }
        }
    }

    /// The nominal (mid-range) whole solid of a food.
    pub fn nominal_shape(food: FoodClass) -> WholeShape {
        let d = FoodDimensions::of(food);
        FoodDimensions::shape(
            food,
            0.5 * (d.length_m.0 + d.length_m.1),
            0.5 * (d.thickness_m.0 + d.thickness_m.1),
        )
    }
}

/// A piece that is `fraction` (1, 1/2, 1/4 or 1/8) of a whole, made the way
/// a cook would: an apple in wedges through its centre; a cucumber or carrot
/// in rounds across its length. `None` for other fractions.
pub fn fraction_piece(food: FoodClass, whole: WholeShape, fraction: f64) -> Option<PieceShape> {
    let mut piece = PieceShape::whole(food, whole);
    let close = |f: f64| (fraction - f).abs() < 1e-6;
    if close(1.0) {
        return Some(piece);
    }
    if !(close(0.5) || close(0.25) || close(0.125)) {
        return None;
    }
    match whole {
        WholeShape::Sphere { .. } => {
            // Wedges: 1/2 keeps y >= 0, 1/4 adds x >= 0, 1/8 adds the diagonal.
            piece.cuts.push(HalfPlane {
                normal: [0.0, -1.0],
                offset_m: 0.0,
            });
            if fraction < 0.4 {
                piece.cuts.push(HalfPlane {
                    normal: [-1.0, 0.0],
                    offset_m: 0.0,
                });
            }
            if fraction < 0.2 {
                let s = core::f64::consts::FRAC_1_SQRT_2;
                piece.cuts.push(HalfPlane {
                    normal: [s, -s],
                    offset_m: 0.0,
                });
            }
        }
        WholeShape::Capsule { .. } => {
            // Rounds: keep the -x end, cut where the kept volume is `fraction`.
            let total = whole.volume_m3();
            let poly = whole.footprint_polygon(FOOTPRINT_SEGMENTS);
            let (mut lo, mut hi) = (
                poly.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min),
                poly.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max),
            );
            // Bisect on the cut position using footprint-weighted volume.
            let kept = |x_cut: f64| capsule_volume_below(&whole, x_cut) / total;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if kept(mid) < fraction {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            piece.cuts.push(HalfPlane {
                normal: [1.0, 0.0],
                offset_m: 0.5 * (lo + hi),
            });
        }
    }
    Some(piece)
}

/// Volume of a capsule for local x below `x_cut`, by slicing along x.
fn capsule_volume_below(whole: &WholeShape, x_cut: f64) -> f64 {
    let WholeShape::Capsule {
        half_length_m,
        radius_neg_m,
        radius_pos_m,
    } = *whole
    else {
        return 0.0;
    };
    let x0 = -half_length_m - radius_neg_m;
    let x1 = x_cut.min(half_length_m + radius_pos_m);
    if x1 <= x0 {
        return 0.0;
    }
    let n = 400;
    let dx = (x1 - x0) / n as f64;
    (0..n)
        .map(|i| {
            let x = x0 + (i as f64 + 0.5) * dx;
            let xa = x.clamp(-half_length_m, half_length_m);
            let r = whole.radius_at_m(xa);
            let rr = (r * r - (x - xa) * (x - xa)).max(0.0);
            core::f64::consts::PI * rr * dx
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_areas_add_up() {
        let apple = PieceShape::whole(
            FoodClass::Apple,
            FoodDimensions::nominal_shape(FoodClass::Apple),
        );
        let whole = apple.footprint_area_m2();
        let (a, b) = apple
            .split([0.01, 0.0], 0.3)
            .expect("line crosses the apple");
        let sum = a.footprint_area_m2() + b.footprint_area_m2();
        assert!((sum - whole).abs() / whole < 1e-9, "{sum} vs {whole}");
        assert!(
            apple
                .split([0.5, 0.0], core::f64::consts::FRAC_PI_2)
                .is_none(),
            "a line far away misses"
        );
    }

    #[test]
    fn fractions_have_the_right_size() {
        for food in FoodClass::ALL {
            let whole = FoodDimensions::nominal_shape(food);
            let full = fraction_piece(food, whole, 1.0)
                .expect("whole")
                .footprint_area_m2();
            let half = fraction_piece(food, whole, 0.5)
                .expect("half")
                .footprint_area_m2();
            assert!(
                half < 0.62 * full && half > 0.38 * full,
                "{food}: {half} of {full}"
            );
            let eighth = fraction_piece(food, whole, 0.125)
                .expect("eighth")
                .footprint_area_m2();
            assert!(eighth < half * 0.4, "{food}");
            assert!(fraction_piece(food, whole, 0.3).is_none());
        }
    }

    /// A piece cut off the side of a whole is highest where a cut edge
    /// comes nearest the axis: `height_m` finds that point (a dense grid
    /// over the footprint finds nothing higher), for quarters and eighths
    /// of every food, cut both ways.
    #[test]
    fn the_height_of_a_piece_cut_off_the_side_is_its_highest_point() {
        for food in FoodClass::ALL {
            let whole = FoodDimensions::nominal_shape(food);
            let wedge = PieceShape::whole(food, whole)
                .split([0.0, 0.0], 0.0)
                .and_then(|(a, _)| a.split([0.012, 0.0], 1.2))
                .map(|(a, b)| [a, b]);
            let Some(pieces) = wedge else {
                panic!("{food}: the cuts cross the piece");
            };
            for p in pieces {
                let poly = p.footprint_local_m();
                let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                for q in &poly {
                    (x0, x1, y0, y1) = (x0.min(q[0]), x1.max(q[0]), y0.min(q[1]), y1.max(q[1]));
                }
                let mut grid_max = 0.0_f64;
                for i in 0..=200 {
                    for j in 0..=200 {
                        let q = [
                            x0 + (x1 - x0) * i as f64 / 200.0,
                            y0 + (y1 - y0) * j as f64 / 200.0,
                        ];
                        if let Some(h) = p.top_height_m(q) {
                            grid_max = grid_max.max(h);
                        }
                    }
                }
                let h = p.height_m();
                assert!(
                    h >= grid_max - 2e-4,
                    "{food}: height {h} below the surface's {grid_max}"
                );
                assert!(
                    h <= grid_max + 2e-4,
                    "{food}: height {h} above the surface's {grid_max}"
                );
            }
        }
    }

    #[test]
    fn top_height_is_inside_and_cut_side_is_empty() {
        let whole = FoodDimensions::nominal_shape(FoodClass::Apple);
        let half = fraction_piece(FoodClass::Apple, whole, 0.5).expect("half");
        assert!(half.top_height_m([0.0, 0.01]).is_some());
        assert!(half.top_height_m([0.0, -0.01]).is_none());
        assert!((half.height_m() - whole.height_m()).abs() < 1e-6);
    }
}
