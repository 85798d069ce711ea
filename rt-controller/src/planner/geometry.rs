//! Plane geometry in the board frame (metres, radians) for the planner:
//! polygons from detections, convex hulls, half-plane clipping, exact
//! polygon/polygon intersection and projections.
//!
//! Points are `[x, y]` in the board frame. Polygons are vertex lists in
//! either winding, implicitly closed (the last vertex joins the first).

use robochop_shared::messages::DetectedObject;

/// Vertices of the polygon that stands in for a detection without a usable
/// contour (fewer than three points): a regular polygon with the mask's
/// area around its centroid.
const FALLBACK_VERTICES: usize = 16;

/// Tolerance below which lengths and areas count as zero, in metres
/// (or square metres): far below anything the camera resolves.
pub const EPS_M: f64 = 1e-9;

/// A unit vector at `angle_rad` from board x.
pub fn unit(angle_rad: f64) -> [f64; 2] {
    [angle_rad.cos(), angle_rad.sin()]
}

/// Dot product.
pub fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `a - b`.
pub fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// `a + k * b`.
pub fn add_scaled(a: [f64; 2], b: [f64; 2], k: f64) -> [f64; 2] {
    [a[0] + k * b[0], a[1] + k * b[1]]
}

/// z component of the cross product of `a` and `b`.
pub fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Euclidean distance between two points.
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = sub(a, b);
    d[0].hypot(d[1])
}

/// The board-frame centroid (x, y) of a detection.
pub fn centroid_xy(object: &DetectedObject) -> [f64; 2] {
    [
        f64::from(object.centroid_board_m[0]),
        f64::from(object.centroid_board_m[1]),
    ]
}

/// The outline of a detection in the board frame. A contour with fewer than
/// three points cannot bound anything, so the detection is then stood in
/// for by a regular polygon of its mask area around its centroid.
pub fn object_polygon(object: &DetectedObject) -> Vec<[f64; 2]> {
    let contour = object.contour_board_m.as_slice();
    if contour.len() >= 3 {
        return contour
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
    }
    let c = centroid_xy(object);
    let area = f64::from(object.area_board_m2).max(0.0);
    // Area of a regular n-gon with circumradius r: n/2 r^2 sin(2 pi / n).
    let n = FALLBACK_VERTICES as f64;
    let r = (2.0 * area / (n * (std::f64::consts::TAU / n).sin())).sqrt();
    (0..FALLBACK_VERTICES)
        .map(|i| add_scaled(c, unit(i as f64 * std::f64::consts::TAU / n), r))
        .collect()
}

pub use robochop_shared::polygon::{point_in_polygon, polygon_centroid, signed_area};

/// Distance from `p` to the nearest edge of a closed polygon, m.
pub fn distance_to_outline(p: [f64; 2], poly: &[[f64; 2]]) -> f64 {
    (0..poly.len())
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let ab = [b[0] - a[0], b[1] - a[1]];
            let len2 = ab[0] * ab[0] + ab[1] * ab[1];
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            distance(p, [a[0] + t * ab[0], a[1] + t * ab[1]])
        })
        .fold(f64::INFINITY, f64::min)
}

/// Whether `p` lies inside the closed polygon or within `tolerance_m` of
/// its outline (a mask's outline is good to a few millimetres).
pub fn near_outline(p: [f64; 2], poly: &[[f64; 2]], tolerance_m: f64) -> bool {
    point_in_polygon(p, poly) || distance_to_outline(p, poly) <= tolerance_m
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, without
/// collinear points. Fewer than three distinct points give what there is.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut pts: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2 {
                let a = hull[hull.len() - 2];
                let b = hull[hull.len() - 1];
                if cross(sub(b, a), sub(*p, a)) <= 0.0 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(*p);
        }
        // The last point of each chain is the first of the other.
        hull.pop();
    }
    hull
}

/// The part of `poly` on the side `dot(normal, p - origin) >= 0` of a line
/// (Sutherland-Hodgman against one half-plane). For a simple, possibly
/// non-convex polygon the result may have edges running along the line,
/// but its area is the area of that part.
pub fn clip_half_plane(poly: &[[f64; 2]], origin: [f64; 2], normal: [f64; 2]) -> Vec<[f64; 2]> {
    let side = |p: [f64; 2]| dot(normal, sub(p, origin));
    let mut out = Vec::with_capacity(poly.len() + 2);
    for (i, a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        let (sa, sb) = (side(*a), side(b));
        if sa >= 0.0 {
            out.push(*a);
        }
        if (sa >= 0.0) != (sb >= 0.0) {
            let t = sa / (sa - sb);
            out.push(add_scaled(*a, sub(b, *a), t));
        }
    }
    out
}

/// Smallest and largest projection of `poly`'s vertices on `axis`.
pub fn project(poly: &[[f64; 2]], axis: [f64; 2]) -> (f64, f64) {
    poly.iter()
        .map(|p| dot(*p, axis))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

/// True when segments `a0-a1` and `b0-b1` share a point (touching counts).
pub fn segments_intersect(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> bool {
    let d1 = cross(sub(a1, a0), sub(b0, a0));
    let d2 = cross(sub(a1, a0), sub(b1, a0));
    let d3 = cross(sub(b1, b0), sub(a0, b0));
    let d4 = cross(sub(b1, b0), sub(a1, b0));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: [f64; 2], q0: [f64; 2], q1: [f64; 2], d: f64| {
        d == 0.0
            && p[0] >= q0[0].min(q1[0])
            && p[0] <= q0[0].max(q1[0])
            && p[1] >= q0[1].min(q1[1])
            && p[1] <= q0[1].max(q1[1])
    };
    on(b0, a0, a1, d1) || on(b1, a0, a1, d2) || on(a0, b0, b1, d3) || on(a1, b0, b1, d4)
}

/// Exact intersection test of two simple polygons (convex or not): they
/// intersect when an edge of one crosses or touches an edge of the other,
/// or when one lies wholly inside the other.
pub fn polygons_intersect(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    if a.is_empty() || b.is_empty() {
        return false;
    }
    for (i, a0) in a.iter().enumerate() {
        let a1 = a[(i + 1) % a.len()];
        for (j, b0) in b.iter().enumerate() {
            let b1 = b[(j + 1) % b.len()];
            if segments_intersect(*a0, a1, *b0, b1) {
                return true;
            }
        }
    }
    (a.len() >= 3 && point_in_polygon(b[0], a)) || (b.len() >= 3 && point_in_polygon(a[0], b))
}

/// Corners (counter-clockwise) of a rectangle centred at `centre` whose
/// long side runs along `angle_rad`, with half sizes along and across it.
pub fn oriented_rectangle(
    centre: [f64; 2],
    angle_rad: f64,
    half_along_m: f64,
    half_across_m: f64,
) -> [[f64; 2]; 4] {
    let u = unit(angle_rad);
    let n = [-u[1], u[0]];
    let corner = |ka: f64, kn: f64| add_scaled(add_scaled(centre, u, ka), n, kn);
    [
        corner(-half_along_m, -half_across_m),
        corner(half_along_m, -half_across_m),
        corner(half_along_m, half_across_m),
        corner(-half_along_m, half_across_m),
    ]
}

/// Unit normals of the edges of a polygon (for separating-axis tests).
pub fn edge_normals(poly: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(poly.len());
    for (i, a) in poly.iter().enumerate() {
        let e = sub(poly[(i + 1) % poly.len()], *a);
        let len = e[0].hypot(e[1]);
        if len > EPS_M {
            out.push([-e[1] / len, e[0] / len]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: [f64; 2], h: f64) -> Vec<[f64; 2]> {
        vec![
            [c[0] - h, c[1] - h],
            [c[0] + h, c[1] - h],
            [c[0] + h, c[1] + h],
            [c[0] - h, c[1] + h],
        ]
    }

    #[test]
    fn areas_and_hulls() {
        let s = square([0.0, 0.0], 0.5);
        assert!((signed_area(&s) - 1.0).abs() < 1e-12);
        let mut rev = s.clone();
        rev.reverse();
        assert!((signed_area(&rev) + 1.0).abs() < 1e-12);
        // An interior point and a collinear one are not on the hull.
        let mut pts = s.clone();
        pts.push([0.1, 0.1]);
        pts.push([0.0, -0.5]);
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!((signed_area(&h) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn clipping_halves_a_square() {
        let s = square([0.0, 0.0], 0.5);
        let right = clip_half_plane(&s, [0.25, 0.0], [1.0, 0.0]);
        assert!((signed_area(&right) - 0.25).abs() < 1e-12);
        let left = clip_half_plane(&s, [0.25, 0.0], [-1.0, 0.0]);
        assert!((signed_area(&left) - 0.75).abs() < 1e-12);
        // A line that misses leaves nothing on the far side.
        assert!(signed_area(&clip_half_plane(&s, [2.0, 0.0], [1.0, 0.0])).abs() < 1e-12);
    }

    #[test]
    fn non_convex_intersection_is_exact() {
        // A U shape: the notch between its arms is empty.
        let u = vec![
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 3.0],
            [2.0, 3.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ];
        // A small square inside the notch: the hull would say it collides.
        let in_notch = square([1.5, 2.0], 0.2);
        assert!(!polygons_intersect(&u, &in_notch));
        assert!(polygons_intersect(&convex_hull(&u), &in_notch));
        // Overlapping an arm, and wholly inside the body.
        assert!(polygons_intersect(&u, &square([2.0, 2.0], 0.2)));
        assert!(polygons_intersect(&u, &square([0.5, 0.5], 0.1)));
        assert!(polygons_intersect(&square([0.5, 0.5], 0.1), &u));
        // Far away.
        assert!(!polygons_intersect(&u, &square([5.0, 5.0], 0.5)));
    }

    #[test]
    fn rectangles_and_segments() {
        let r = oriented_rectangle([1.0, 1.0], std::f64::consts::FRAC_PI_2, 2.0, 0.5);
        let (lo, hi) = project(&r, [0.0, 1.0]);
        assert!((lo + 1.0).abs() < 1e-12 && (hi - 3.0).abs() < 1e-12);
        let (lo, hi) = project(&r, [1.0, 0.0]);
        assert!((lo - 0.5).abs() < 1e-12 && (hi - 1.5).abs() < 1e-12);
        assert!(segments_intersect(
            [0.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [1.0, 0.0]
        ));
        assert!(!segments_intersect(
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [1.0, 1.0]
        ));
        // Touching at an end point counts.
        assert!(segments_intersect(
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0]
        ));
    }

    #[test]
    fn fallback_polygon_has_the_mask_area() {
        let o = DetectedObject {
            centroid_board_m: [0.1, -0.05, 0.02],
            area_board_m2: 0.004,
            ..DetectedObject::default()
        };
        let p = object_polygon(&o);
        assert_eq!(p.len(), FALLBACK_VERTICES);
        assert!((signed_area(&p) - 0.004).abs() < 1e-9);
    }
}
