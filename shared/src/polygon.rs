//! Area, centroid and inside test of simple polygons given as vertex lists in the board
//! plane (metres), the one implementation the planner, the vision and the
//! plant share.

/// Signed area by the shoelace formula (positive counter-clockwise), in
/// the vertices' unit squared; 0 for fewer than three vertices.
pub fn signed_area(poly: &[[f64; 2]]) -> f64 {
    if poly.len() < 3 {
        return 0.0;
    }
    let mut s = 0.0;
    for (i, a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        s += a[0] * b[1] - a[1] * b[0];
    }
    0.5 * s
}

/// Below this area (m^2) a polygon is degenerate: its centroid is the
/// vertex mean.
const DEGENERATE_AREA: f64 = 1e-18;

/// Area centroid of a simple polygon; the vertex mean when its area is
/// (near) zero, the origin for no vertices.
pub fn polygon_centroid(poly: &[[f64; 2]]) -> [f64; 2] {
    let a = signed_area(poly);
    if a.abs() <= DEGENERATE_AREA || poly.is_empty() {
        let n = poly.len().max(1) as f64;
        let s = poly
            .iter()
            .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        return [s[0] / n, s[1] / n];
    }
    let mut c = [0.0, 0.0];
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        let w = p[0] * q[1] - p[1] * q[0];
        c[0] += (p[0] + q[0]) * w;
        c[1] += (p[1] + q[1]) * w;
    }
    [c[0] / (6.0 * a), c[1] / (6.0 * a)]
}

/// Even-odd point-in-polygon test (points exactly on an edge may fall
/// either way).
pub fn point_in_polygon(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut inside = false;
    for (i, a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_and_a_triangle() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert_eq!(signed_area(&square), 4.0);
        let cw: [[f64; 2]; 4] = [square[3], square[2], square[1], square[0]];
        assert_eq!(signed_area(&cw), -4.0);
        assert_eq!(polygon_centroid(&square), [1.0, 1.0]);
        let tri = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]];
        let c = polygon_centroid(&tri);
        assert!((c[0] - 1.0).abs() < 1e-12 && (c[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn degenerate_polygons_give_the_vertex_mean() {
        assert_eq!(signed_area(&[[0.0, 0.0], [1.0, 1.0]]), 0.0);
        assert_eq!(
            polygon_centroid(&[[0.0, 0.0], [2.0, 2.0], [4.0, 4.0]]),
            [2.0, 2.0]
        );
        assert_eq!(polygon_centroid(&[]), [0.0, 0.0]);
    }
}
