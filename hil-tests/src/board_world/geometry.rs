//! Small planar geometry helpers for the board world and the scene
//! generator: poses, convex polygons, lines and segments (board or local
//! frame, metres, radians).

/// Board-frame point of a local point under a planar pose `[x_m, y_m, yaw_rad]`.
pub fn pose_point(pose: [f64; 3], p_local: [f64; 2]) -> [f64; 2] {
    let (s, c) = pose[2].sin_cos();
    [
        pose[0] + c * p_local[0] - s * p_local[1],
        pose[1] + s * p_local[0] + c * p_local[1],
    ]
}

/// Local point of a board-frame point under a planar pose (inverse of [`pose_point`]).
pub fn inverse_pose_point(pose: [f64; 3], p_board: [f64; 2]) -> [f64; 2] {
    let (s, c) = pose[2].sin_cos();
    let d = [p_board[0] - pose[0], p_board[1] - pose[1]];
    [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
}

/// Board-frame direction of a local direction (rotation only).
pub fn rotate(yaw_rad: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw_rad.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// A polygon moved from its local frame to the board by `pose`.
pub fn transform_polygon(poly: &[[f64; 2]], pose: [f64; 3]) -> Vec<[f64; 2]> {
    poly.iter().map(|&p| pose_point(pose, p)).collect()
}

/// Angle wrapped into (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let t = core::f64::consts::TAU;
    let mut w = a % t;
    if w > core::f64::consts::PI {
        w -= t;
    } else if w <= -core::f64::consts::PI {
        w += t;
    }
    w
}

/// Angle between two undirected lines, in [0, pi/2].
pub fn line_angle_between(a_rad: f64, b_rad: f64) -> f64 {
    let d = wrap_pi(a_rad - b_rad).abs();
    if d > core::f64::consts::FRAC_PI_2 {
        core::f64::consts::PI - d
    } else {
        d
    }
}

/// Difference of two undirected line angles, wrapped into (-pi/2, pi/2]:
/// a blade turned by 180 degrees is the same blade.
pub fn wrap_half_pi(a: f64) -> f64 {
    let mut w = wrap_pi(a);
    if w > core::f64::consts::FRAC_PI_2 {
        w -= core::f64::consts::PI;
    } else if w <= -core::f64::consts::FRAC_PI_2 {
        w += core::f64::consts::PI;
    }
    w
}

/// Dot product of two plane vectors.
pub(crate) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Projection interval of a polygon on an axis.
fn project(poly: &[[f64; 2]], axis: [f64; 2]) -> (f64, f64) {
    poly.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
            let d = dot(p, axis);
            (lo.min(d), hi.max(d))
        })
}

/// True when two convex polygons are at least `gap_m` apart along some edge
/// normal of either (separating-axis test; a slightly conservative distance).
pub fn convex_polygons_separated(a: &[[f64; 2]], b: &[[f64; 2]], gap_m: f64) -> bool {
    for poly in [a, b] {
        let n = poly.len();
        for i in 0..n {
            let p = poly[i];
            let q = poly[(i + 1) % n];
            let e = [q[0] - p[0], q[1] - p[1]];
            let len = (e[0] * e[0] + e[1] * e[1]).sqrt();
            if len < 1e-12 {
                continue;
            }
            let axis = [e[1] / len, -e[0] / len];
            let (alo, ahi) = project(a, axis);
            let (blo, bhi) = project(b, axis);
            if blo - ahi >= gap_m || alo - bhi >= gap_m {
                return true;
            }
        }
    }
    false
}

/// Parameter interval `[s0, s1]` of the infinite line `p0 + s * dir` (unit
/// `dir`) inside a convex counter-clockwise polygon (Cyrus-Beck), or `None`.
pub fn line_chord(poly: &[[f64; 2]], p0: [f64; 2], dir: [f64; 2]) -> Option<(f64, f64)> {
    let n = poly.len();
    if n < 3 {
        return None;
    }
    let (mut s0, mut s1) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        // Outward normal of a CCW edge.
        let nrm = [b[1] - a[1], -(b[0] - a[0])];
        let num = dot(nrm, [p0[0] - a[0], p0[1] - a[1]]);
        let den = dot(nrm, dir);
        if den.abs() < 1e-15 {
            if num > 0.0 {
                return None;
            }
            continue;
        }
        let t = -num / den;
        if den > 0.0 {
            s1 = s1.min(t);
        } else {
            s0 = s0.max(t);
        }
        if s0 > s1 {
            return None;
        }
    }
    (s1 > s0).then_some((s0, s1))
}

fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot([p[0] - a[0], p[1] - a[1]], ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0] - p[0], a[1] + t * ab[1] - p[1]];
    dot(q, q).sqrt()
}

/// Closest point of segment `a`-`b` to point `p`.
pub fn closest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot([p[0] - a[0], p[1] - a[1]], ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * ab[0], a[1] + t * ab[1]]
}

/// Distance between the segment `a`-`b` and a convex polygon (0 when they
/// intersect), with the polygon point closest to the segment.
pub fn segment_polygon_distance(poly: &[[f64; 2]], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let mut best = (f64::INFINITY, a);
    if len > 1e-12 {
        let dir = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
        if let Some((s0, s1)) = line_chord(poly, a, dir)
            && s1 >= 0.0
            && s0 <= len
        {
            let s = s0.max(0.0);
            return (0.0, [a[0] + s * dir[0], a[1] + s * dir[1]]);
        }
    }
    let n = poly.len();
    for i in 0..n {
        let p = poly[i];
        let q = poly[(i + 1) % n];
        for (pt, on_poly) in [(a, None), (b, None), (p, Some(p)), (q, Some(q))] {
            let (d, c) = match on_poly {
                None => (
                    point_segment_distance(pt, p, q),
                    closest_on_segment(pt, p, q),
                ),
                Some(v) => (point_segment_distance(v, a, b), v),
            };
            if d < best.0 {
                best = (d, c);
            }
        }
    }
    best
}

/// Smallest and largest signed distance of the polygon's vertices from the
/// line through `p0` with unit normal `normal`.
pub fn extent_along(poly: &[[f64; 2]], p0: [f64; 2], normal: [f64; 2]) -> (f64, f64) {
    poly.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
            let d = dot([p[0] - p0[0], p[1] - p0[1]], normal);
            (lo.min(d), hi.max(d))
        })
}

/// Drop vertices closer than `eps_m` to their predecessor (clipping leaves
/// near-duplicates where a cut passes close to a vertex), so the polygon is
/// safe to hand to the collision library.
pub fn dedup_polygon(poly: &[[f64; 2]], eps_m: f64) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(poly.len());
    for &p in poly {
        if let Some(&l) = out.last()
            && (p[0] - l[0]).hypot(p[1] - l[1]) < eps_m
        {
            continue;
        }
        out.push(p);
    }
    while out.len() > 1 {
        let (f, l) = (out[0], out[out.len() - 1]);
        if (f[0] - l[0]).hypot(f[1] - l[1]) < eps_m {
            out.pop();
        } else {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(h: f64) -> Vec<[f64; 2]> {
        vec![[-h, -h], [h, -h], [h, h], [-h, h]]
    }

    #[test]
    fn poses_invert() {
        let pose = [0.1, -0.05, 0.7];
        let p = [0.02, 0.03];
        let q = inverse_pose_point(pose, pose_point(pose, p));
        assert!((q[0] - p[0]).abs() < 1e-15 && (q[1] - p[1]).abs() < 1e-15);
    }

    #[test]
    fn chord_through_square() {
        let (s0, s1) = line_chord(&square(1.0), [-5.0, 0.5], [1.0, 0.0]).expect("crosses");
        assert!((s0 - 4.0).abs() < 1e-12 && (s1 - 6.0).abs() < 1e-12);
        assert!(line_chord(&square(1.0), [-5.0, 1.5], [1.0, 0.0]).is_none());
    }

    #[test]
    fn separation_and_distance() {
        let a = square(1.0);
        let b: Vec<_> = square(1.0).iter().map(|p| [p[0] + 2.5, p[1]]).collect();
        assert!(convex_polygons_separated(&a, &b, 0.4));
        assert!(!convex_polygons_separated(&a, &b, 0.6));
        let (d, _) = segment_polygon_distance(&a, [2.0, -3.0], [2.0, 3.0]);
        assert!((d - 1.0).abs() < 1e-12);
        assert_eq!(segment_polygon_distance(&a, [0.0, -3.0], [0.0, 3.0]).0, 0.0);
        assert!((wrap_half_pi(3.0) - (3.0 - core::f64::consts::PI)).abs() < 1e-12);
        assert!((line_angle_between(0.1, core::f64::consts::PI) - 0.1).abs() < 1e-12);
    }
}
