//! Geometry of a binary object mask: area, centroid, outer contour
//! (bounded, simplified polygon), principal axis, the longest diameter
//! through the centroid, and the blade angles for the two slicing
//! heuristics.
//!
//! Pixel coordinates follow OpenCV: pixel (u, v) has its centre at (u, v),
//! u to the right, v down. Angles are in the image plane, degrees, from +u
//! towards +v, folded to [0, 180): the blade is symmetric, so a line at
//! 135 deg is the same cut as one at -45 deg, and not the same as 45 deg
//! (the original code folded into [0, 90] by mirroring, which turned 135
//! into 45: the wrong cut). Turn an image angle into a board-frame angle by
//! projecting the line's endpoints (see [`crate::board_projection`]).

/// A binary mask, row-major, `true` inside the object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BinaryMask {
    width: u32,
    height: u32,
    data: Vec<bool>,
}

impl BinaryMask {
    /// An empty mask.
    pub fn new(width: u32, height: u32) -> BinaryMask {
        BinaryMask {
            width,
            height,
            data: vec![false; width as usize * height as usize],
        }
    }

    /// A mask from row-major values; `None` when the length is not
    /// `width * height`.
    pub fn from_vec(width: u32, height: u32, data: Vec<bool>) -> Option<BinaryMask> {
        (data.len() == width as usize * height as usize).then_some(BinaryMask {
            width,
            height,
            data,
        })
    }

    /// The pixels of instance `id` in an instance-id image (0 = background).
    pub fn from_instance(width: u32, height: u32, ids: &[u16], id: u16) -> Option<BinaryMask> {
        (ids.len() == width as usize * height as usize).then(|| BinaryMask {
            width,
            height,
            data: ids.iter().map(|&v| v == id).collect(),
        })
    }

    /// A mask from a predicate on pixel coordinates.
    pub fn from_fn(width: u32, height: u32, f: impl Fn(u32, u32) -> bool) -> BinaryMask {
        let mut m = BinaryMask::new(width, height);
        for v in 0..height {
            for u in 0..width {
                m.data[(v * width + u) as usize] = f(u, v);
            }
        }
        m
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Row-major values.
    pub fn as_slice(&self) -> &[bool] {
        &self.data
    }

    /// True when (u, v) lies in the image and inside the object.
    pub fn get(&self, u: i64, v: i64) -> bool {
        u >= 0
            && v >= 0
            && (u as u64) < self.width as u64
            && (v as u64) < self.height as u64
            && self.data[(v as usize) * self.width as usize + u as usize]
    }

    /// Sets pixel (u, v); outside the image does nothing.
    pub fn set(&mut self, u: u32, v: u32, inside: bool) {
        if u < self.width && v < self.height {
            self.data[(v * self.width + u) as usize] = inside;
        }
    }

    /// Sets every pixel that is inside `other` (same size; extra rows or
    /// columns of a larger `other` are ignored).
    pub fn or_assign(&mut self, other: &BinaryMask) {
        let w = self.width.min(other.width) as usize;
        for v in 0..self.height.min(other.height) as usize {
            let dst = &mut self.data[v * self.width as usize..][..w];
            let src = &other.data[v * other.width as usize..][..w];
            for (d, s) in dst.iter_mut().zip(src) {
                *d |= *s;
            }
        }
    }

    /// The `width` x `height` window whose top-left pixel is `(x0, y0)`;
    /// pixels outside this mask read as outside.
    pub fn crop(&self, x0: u32, y0: u32, width: u32, height: u32) -> BinaryMask {
        BinaryMask::from_fn(width, height, |u, v| {
            self.get(i64::from(x0 + u), i64::from(y0 + v))
        })
    }

    /// A `width` x `height` mask holding `window` with its top-left pixel at
    /// `(x0, y0)` (the inverse of [`crop`](Self::crop)).
    pub fn place(window: &BinaryMask, x0: u32, y0: u32, width: u32, height: u32) -> BinaryMask {
        let mut out = BinaryMask::new(width, height);
        for v in 0..window.height {
            for u in 0..window.width {
                if window.data[(v * window.width + u) as usize] {
                    let (x, y) = (x0 + u, y0 + v);
                    if x < width && y < height {
                        out.data[(y * width + x) as usize] = true;
                    }
                }
            }
        }
        out
    }

    /// The smallest pixel rectangle holding every inside pixel, `[u0, v0,
    /// u1, v1]` inclusive; `None` for an empty mask. Geometry works inside
    /// it: a piece covers a small part of the frame its mask spans.
    pub fn bounding_box(&self) -> Option<[u32; 4]> {
        let w = self.width as usize;
        if w == 0 {
            return None;
        }
        let mut bbox: Option<[u32; 4]> = None;
        for (v, row) in self.data.chunks_exact(w).enumerate() {
            // Most rows hold nothing: a branch-free OR over the row (which
            // the compiler vectorises) passes them faster than a search.
            if !row.iter().fold(false, |any, &b| any | b) {
                continue;
            }
            let Some(first) = row.iter().position(|&b| b) else {
                continue;
            };
            let last = row.iter().rposition(|&b| b).unwrap_or(first);
            let (first, last, v) = (first as u32, last as u32, v as u32);
            bbox = Some(match bbox {
                None => [first, v, last, v],
                Some([u0, v0, u1, _]) => [u0.min(first), v0, u1.max(last), v],
            });
        }
        bbox
    }

    /// Intersection over union with a mask of the same size (1 when both
    /// are empty).
    pub fn iou(&self, other: &BinaryMask) -> f64 {
        let (mut inter, mut union) = (0u64, 0u64);
        for (a, b) in self.data.iter().zip(&other.data) {
            inter += u64::from(*a && *b);
            union += u64::from(*a || *b);
        }
        if union == 0 {
            1.0
        } else {
            inter as f64 / union as f64
        }
    }

    /// Pixels inside.
    pub fn area(&self) -> u64 {
        self.data.iter().filter(|&&b| b).count() as u64
    }
}

/// Folds an angle in degrees into [0, 180).
pub fn fold_angle_deg(a: f64) -> f64 {
    let r = a.rem_euclid(180.0);
    // rem_euclid can round up to exactly 180 for tiny negative inputs.
    if r >= 180.0 { 0.0 } else { r }
}

/// Settings for [`MaskGeometry::compute`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometryConfig {
    /// Most vertices of the contour polygon (at least 3).
    pub max_contour_points: usize,
    /// Douglas-Peucker tolerance, pixels; doubled until the polygon fits.
    pub contour_epsilon_px: f64,
    /// Directions tried for the longest diameter over 180 deg.
    pub diameter_directions: usize,
}

impl Default for GeometryConfig {
    fn default() -> Self {
        Self {
            max_contour_points: 64,
            contour_epsilon_px: 1.0,
            diameter_directions: 360,
        }
    }
}

/// What a mask's shape says.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskGeometry {
    /// Pixels inside.
    pub area_px: u64,
    /// Mean pixel position `[u, v]`.
    pub centroid_px: [f64; 2],
    /// Outer boundary of the largest 8-connected part, simplified,
    /// clockwise in the image (v down), at most
    /// [`GeometryConfig::max_contour_points`] vertices.
    pub contour_px: Vec<[f64; 2]>,
    /// Direction of the principal (major) axis from the second moments,
    /// degrees in [0, 180).
    pub principal_axis_deg: f64,
    /// Standard deviations along the major and minor axes, pixels.
    pub axis_sigmas_px: [f64; 2],
    /// The longest chord through the centroid: its two ends (the farthest
    /// mask pixels along that line on either side of the centroid).
    pub longest_diameter_px: [[f64; 2]; 2],
    /// Its length, pixels: how far the line runs inside mask pixels
    /// (sampled every half pixel, so within about a pixel of the true
    /// extent).
    pub longest_diameter_len_px: f64,
    /// Its direction, degrees in [0, 180).
    pub longest_diameter_deg: f64,
    /// Blade angle for `even` slices: across the longest diameter.
    pub cut_angle_even_deg: f64,
    /// Blade angle for `long` pieces: along the longest diameter.
    pub cut_angle_long_deg: f64,
}

impl MaskGeometry {
    /// The geometry of a mask; `None` when it is empty.
    pub fn compute(mask: &BinaryMask, config: &GeometryConfig) -> Option<MaskGeometry> {
        let bbox = mask.bounding_box()?;
        let [u0, v0, u1, v1] = bbox.map(|x| x as usize);
        let w = mask.width as usize;
        let (mut n, mut su, mut sv) = (0u64, 0f64, 0f64);
        for v in v0..=v1 {
            for u in u0..=u1 {
                if mask.data[v * w + u] {
                    n += 1;
                    su += u as f64;
                    sv += v as f64;
                }
            }
        }
        let c = [su / n as f64, sv / n as f64];
        let (mut m20, mut m02, mut m11) = (0f64, 0f64, 0f64);
        for v in v0..=v1 {
            for u in u0..=u1 {
                if mask.data[v * w + u] {
                    let (du, dv) = (u as f64 - c[0], v as f64 - c[1]);
                    m20 += du * du;
                    m02 += dv * dv;
                    m11 += du * dv;
                }
            }
        }
        let (m20, m02, m11) = (m20 / n as f64, m02 / n as f64, m11 / n as f64);
        let principal = 0.5 * (2.0 * m11).atan2(m20 - m02);
        let mean = 0.5 * (m20 + m02);
        let spread = (0.25 * (m20 - m02).powi(2) + m11 * m11).sqrt();
        let sigmas = [
            (mean + spread).max(0.0).sqrt(),
            (mean - spread).max(0.0).sqrt(),
        ];

        let (ends, len, dir_deg) =
            longest_diameter(mask, bbox, c, config.diameter_directions.max(4));
        let contour = simplify_bounded(
            &trace_largest_outer_contour(mask, bbox),
            config.contour_epsilon_px.max(0.01),
            config.max_contour_points.max(3),
        );
        let long = fold_angle_deg(dir_deg);
        Some(MaskGeometry {
            area_px: n,
            centroid_px: c,
            contour_px: contour,
            principal_axis_deg: fold_angle_deg(principal.to_degrees()),
            axis_sigmas_px: sigmas,
            longest_diameter_px: ends,
            longest_diameter_len_px: len,
            longest_diameter_deg: long,
            cut_angle_even_deg: fold_angle_deg(long + 90.0),
            cut_angle_long_deg: long,
        })
    }
}

/// The longest chord through `c`: for each of `directions` directions over
/// 180 deg, the farthest mask pixel centres along the line on either side
/// (scanning the whole line within the mask's bounding box `bbox`, so a
/// concave mask's far lobe counts).
fn longest_diameter(
    mask: &BinaryMask,
    bbox: [u32; 4],
    c: [f64; 2],
    directions: usize,
) -> ([[f64; 2]; 2], f64, f64) {
    // A sample rounds onto an inside pixel only within half a pixel of the
    // box; from where the ray leaves that, the scan runs back towards `c`
    // and stops at the first inside pixel: the farthest one.
    let [u0, v0, u1, v1] = bbox.map(f64::from);
    let (lo, hi) = ([u0 - 0.5, v0 - 0.5], [u1 + 0.5, v1 + 0.5]);
    let step = 0.5;
    let mut best = ([c, c], 0.0, 0.0);
    for k in 0..directions {
        let a = std::f64::consts::PI * k as f64 / directions as f64;
        let d = [a.cos(), a.sin()];
        let far = |sign: f64| -> f64 {
            let dir = [sign * d[0], sign * d[1]];
            let exit = (0..2)
                .map(|axis| match dir[axis] {
                    x if x > 1e-12 => (hi[axis] - c[axis]) / x,
                    x if x < -1e-12 => (lo[axis] - c[axis]) / x,
                    _ => f64::INFINITY,
                })
                .fold(f64::INFINITY, f64::min);
            // One sample beyond the exit, for rounding at the edge.
            let top = (exit.max(0.0) / step).ceil() as usize + 1;
            (0..=top)
                .rev()
                .map(|i| i as f64 * step)
                .find(|&t| {
                    let p = [c[0] + t * dir[0], c[1] + t * dir[1]];
                    mask.get(round_px(p[0]), round_px(p[1]))
                })
                .unwrap_or(0.0)
        };
        let (tp, tn) = (far(1.0), far(-1.0));
        let len = tp + tn;
        if len > best.1 {
            best = (
                [
                    [c[0] - tn * d[0], c[1] - tn * d[1]],
                    [c[0] + tp * d[0], c[1] + tp * d[1]],
                ],
                len,
                a.to_degrees(),
            );
        }
    }
    (best.0, best.1, best.2)
}

/// `x.round() as i64` (halves away from zero) without the libm call that
/// `round` is on baseline x86-64: this runs for every sample of every
/// diameter direction. Exact for |x| < 2^52, where `x - trunc(x)` is.
fn round_px(x: f64) -> i64 {
    let t = x as i64;
    let frac = x - t as f64;
    if frac >= 0.5 {
        t + 1
    } else if frac <= -0.5 {
        t - 1
    } else {
        t
    }
}

/// Outer boundary pixels of the largest 8-connected part of the mask, in
/// tracing order (Moore-neighbour tracing with Jacob's stopping rule),
/// traced in the mask's bounding box `bbox` (labels for its pixels only).
fn trace_largest_outer_contour(mask: &BinaryMask, bbox: [u32; 4]) -> Vec<[f64; 2]> {
    let [u0, v0, u1, v1] = bbox;
    let window = mask.crop(u0, v0, u1 - u0 + 1, v1 - v0 + 1);
    trace_in_window(&window)
        .into_iter()
        .map(|[u, v]| [u + f64::from(u0), v + f64::from(v0)])
        .collect()
}

/// [`trace_largest_outer_contour`] in window coordinates.
fn trace_in_window(mask: &BinaryMask) -> Vec<[f64; 2]> {
    let (w, h) = (mask.width as usize, mask.height as usize);
    // Label 8-connected parts to find the largest and its first pixel in
    // raster order (a pixel on its outer boundary, with its west neighbour
    // outside).
    let mut label = vec![0u32; w * h];
    let mut best: Option<(usize, usize)> = None; // (size, start index)
    let mut next = 0u32;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !mask.data[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let mut size = 0usize;
        while let Some(i) = stack.pop() {
            size += 1;
            let (u, v) = ((i % w) as i64, (i / w) as i64);
            for dv in -1..=1 {
                for du in -1..=1 {
                    let (x, y) = (u + du, v + dv);
                    if mask.get(x, y) {
                        let j = y as usize * w + x as usize;
                        if label[j] == 0 {
                            label[j] = next;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        if best.is_none_or(|(s, _)| size > s) {
            best = Some((size, start));
        }
    }
    let Some((_, start)) = best else {
        return Vec::new();
    };
    let id = label[start];
    let inside = |u: i64, v: i64| mask.get(u, v) && label[v as usize * w + u as usize] == id;
    // Clockwise in image coordinates (v down), starting west.
    const DIRS: [(i64, i64); 8] = [
        (-1, 0),
        (-1, -1),
        (0, -1),
        (1, -1),
        (1, 0),
        (1, 1),
        (0, 1),
        (-1, 1),
    ];
    let s = ((start % w) as i64, (start / w) as i64);
    let mut out = vec![[s.0 as f64, s.1 as f64]];
    let mut cur = s;
    // We entered the start pixel from its west neighbour (outside).
    let mut back = 0usize;
    let limit = 4 * w * h + 8;
    for _ in 0..limit {
        let mut found = None;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let p = (cur.0 + DIRS[d].0, cur.1 + DIRS[d].1);
            if inside(p.0, p.1) {
                found = Some((p, d));
                break;
            }
        }
        let Some((p, d)) = found else {
            break; // a single isolated pixel
        };
        // The neighbour examined just before `p` is outside; tracing
        // continues from it, seen from `p`.
        let prev = (d + 7) % 8;
        let from = (cur.0 + DIRS[prev].0, cur.1 + DIRS[prev].1);
        back = DIRS
            .iter()
            .position(|&q| (p.0 + q.0, p.1 + q.1) == from)
            .unwrap_or(0);
        if p == s && out.len() > 1 {
            break;
        }
        out.push([p.0 as f64, p.1 as f64]);
        cur = p;
    }
    out
}

/// Douglas-Peucker on a closed polygon, the tolerance doubled until at most
/// `max_points` vertices remain.
pub fn simplify_bounded(poly: &[[f64; 2]], epsilon: f64, max_points: usize) -> Vec<[f64; 2]> {
    if poly.len() <= 3 {
        return poly.to_vec();
    }
    let mut eps = epsilon;
    loop {
        let s = simplify_closed(poly, eps);
        if s.len() <= max_points || eps > 1e6 {
            return s;
        }
        eps *= 2.0;
    }
}

/// Douglas-Peucker on a closed polygon: split at the vertex farthest from
/// the first, simplify both open halves.
fn simplify_closed(poly: &[[f64; 2]], eps: f64) -> Vec<[f64; 2]> {
    let p0 = poly[0];
    let far = (1..poly.len())
        .max_by(|&a, &b| dist2(poly[a], p0).total_cmp(&dist2(poly[b], p0)))
        .unwrap_or(1);
    let mut first: Vec<[f64; 2]> = poly[..=far].to_vec();
    let mut second: Vec<[f64; 2]> = poly[far..].to_vec();
    second.push(p0);
    first = douglas_peucker(&first, eps);
    second = douglas_peucker(&second, eps);
    first.pop();
    second.pop();
    first.extend(second);
    first
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Distance from `p` to the segment `a`-`b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    if l2 == 0.0 {
        return dist2(p, a).sqrt();
    }
    let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
    dist2(p, [a[0] + t * dx, a[1] + t * dy]).sqrt()
}

/// Douglas-Peucker on an open polyline (keeps both ends).
fn douglas_peucker(line: &[[f64; 2]], eps: f64) -> Vec<[f64; 2]> {
    if line.len() <= 2 {
        return line.to_vec();
    }
    let mut keep = vec![false; line.len()];
    keep[0] = true;
    keep[line.len() - 1] = true;
    let mut stack = vec![(0usize, line.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let mut best = (0.0, a);
        for i in a + 1..b {
            let d = segment_distance(line[i], line[a], line[b]);
            if d > best.0 {
                best = (d, i);
            }
        }
        if best.0 > eps {
            keep[best.1] = true;
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
    line.iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angle_close(a: f64, b: f64, tol: f64) -> bool {
        let d = fold_angle_deg(a - b);
        d < tol || 180.0 - d < tol
    }

    /// A filled rectangle of half-lengths (a, b) centred at c, rotated by
    /// `deg`.
    fn rect(c: [f64; 2], a: f64, b: f64, deg: f64) -> BinaryMask {
        let (s, co) = deg.to_radians().sin_cos();
        BinaryMask::from_fn(200, 160, |u, v| {
            let (x, y) = (u as f64 - c[0], v as f64 - c[1]);
            let (p, q) = (co * x + s * y, -s * x + co * y);
            p.abs() <= a && q.abs() <= b
        })
    }

    #[test]
    fn folding() {
        assert_eq!(fold_angle_deg(0.0), 0.0);
        assert_eq!(fold_angle_deg(180.0), 0.0);
        assert_eq!(fold_angle_deg(-45.0), 135.0);
        assert_eq!(fold_angle_deg(135.0), 135.0);
        assert_eq!(fold_angle_deg(270.0), 90.0);
        assert!(fold_angle_deg(-1e-18) < 180.0);
    }

    #[test]
    fn empty_mask_has_no_geometry() {
        assert!(
            MaskGeometry::compute(&BinaryMask::new(10, 10), &GeometryConfig::default()).is_none()
        );
        assert!(BinaryMask::from_vec(2, 2, vec![true; 3]).is_none());
    }

    #[test]
    fn axis_aligned_rectangle() {
        let m = rect([100.0, 80.0], 40.0, 10.0, 0.0);
        let g = MaskGeometry::compute(&m, &GeometryConfig::default()).expect("geometry");
        assert_eq!(g.area_px, 81 * 21);
        assert!((g.centroid_px[0] - 100.0).abs() < 1e-9 && (g.centroid_px[1] - 80.0).abs() < 1e-9);
        assert!(
            angle_close(g.principal_axis_deg, 0.0, 0.5),
            "{}",
            g.principal_axis_deg
        );
        // The longest chord through the centre of an 81x21 rectangle is its
        // diagonal: between atan(20/80) = 14.0 deg (pixel centres) and
        // atan(21/81) = 14.5 deg (pixel edges), either way; 0.5 deg steps and
        // pixel sampling blur it by about a degree.
        assert!(
            angle_close(g.longest_diameter_deg, 14.2, 2.0)
                || angle_close(g.longest_diameter_deg, -14.2, 2.0),
            "{}",
            g.longest_diameter_deg
        );
        assert!(
            (g.longest_diameter_len_px - 83.7).abs() < 2.0,
            "{}",
            g.longest_diameter_len_px
        );
        // Contour: the 4 corners.
        assert_eq!(g.contour_px.len(), 4, "{:?}", g.contour_px);
        for corner in [[60.0, 70.0], [140.0, 70.0], [140.0, 90.0], [60.0, 90.0]] {
            assert!(g.contour_px.contains(&corner), "{:?}", g.contour_px);
        }
        assert!(g.axis_sigmas_px[0] > 3.0 * g.axis_sigmas_px[1]);
    }

    #[test]
    fn rotated_ellipse_cut_angles_fold_to_the_right_half_turn() {
        // Major axis at 135 deg (down-left to up-right in image terms, v
        // down): the even cut is at 45 deg, the long cut at 135 deg, not
        // mirrored to 45 as the original did.
        for deg in [135.0f64, 30.0, 100.0] {
            let (s, c) = deg.to_radians().sin_cos();
            let m = BinaryMask::from_fn(200, 200, |u, v| {
                let (x, y) = (u as f64 - 100.0, v as f64 - 100.0);
                let (p, q) = (c * x + s * y, -s * x + c * y);
                (p / 60.0).powi(2) + (q / 15.0).powi(2) <= 1.0
            });
            let g = MaskGeometry::compute(&m, &GeometryConfig::default()).expect("geometry");
            assert!(
                angle_close(g.principal_axis_deg, deg, 1.0),
                "{deg}: {}",
                g.principal_axis_deg
            );
            // The longest digital chord wanders a little more than the
            // moments do.
            assert!(
                angle_close(g.cut_angle_long_deg, deg, 3.0),
                "{deg}: {}",
                g.cut_angle_long_deg
            );
            assert!(
                angle_close(g.cut_angle_even_deg, deg + 90.0, 3.0),
                "{deg}: {}",
                g.cut_angle_even_deg
            );
            assert!((0.0..180.0).contains(&g.cut_angle_even_deg));
            assert!(
                (g.longest_diameter_len_px - 121.0).abs() < 3.0,
                "{}",
                g.longest_diameter_len_px
            );
            // The ends lie on the ellipse, either side of the centre.
            for e in g.longest_diameter_px {
                let r = ((e[0] - 100.0).powi(2) + (e[1] - 100.0).powi(2)).sqrt();
                assert!((r - 60.0).abs() < 1.5, "{e:?}");
            }
        }
    }

    #[test]
    fn contour_is_bounded_and_follows_the_largest_part() {
        // A big disc and a small square elsewhere.
        let m = BinaryMask::from_fn(200, 200, |u, v| {
            let (x, y) = (u as f64 - 80.0, v as f64 - 90.0);
            x * x + y * y <= 50.0 * 50.0 || (170..180).contains(&u) && (10..20).contains(&v)
        });
        let cfg = GeometryConfig {
            max_contour_points: 16,
            ..GeometryConfig::default()
        };
        let g = MaskGeometry::compute(&m, &cfg).expect("geometry");
        assert!(
            g.contour_px.len() <= 16 && g.contour_px.len() >= 8,
            "{}",
            g.contour_px.len()
        );
        for p in &g.contour_px {
            let r = ((p[0] - 80.0).powi(2) + (p[1] - 90.0).powi(2)).sqrt();
            assert!((r - 50.0).abs() < 1.5, "{p:?}");
        }
        // Clockwise in the image (v down): positive shoelace sum.
        let n = g.contour_px.len();
        let area2: f64 = (0..n)
            .map(|i| {
                let (a, b) = (g.contour_px[i], g.contour_px[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        assert!(area2 > 0.0);
    }

    #[test]
    fn single_pixel_and_line() {
        let mut m = BinaryMask::new(5, 5);
        m.set(2, 3, true);
        let g = MaskGeometry::compute(&m, &GeometryConfig::default()).expect("geometry");
        assert_eq!(g.area_px, 1);
        assert_eq!(g.centroid_px, [2.0, 3.0]);
        assert_eq!(g.contour_px, vec![[2.0, 3.0]]);
        assert!(
            g.longest_diameter_len_px <= 1.5,
            "{}",
            g.longest_diameter_len_px
        );
        let m = BinaryMask::from_fn(20, 20, |u, v| v == u && u < 10);
        let g = MaskGeometry::compute(&m, &GeometryConfig::default()).expect("geometry");
        assert!(
            angle_close(g.longest_diameter_deg, 45.0, 1.0),
            "{}",
            g.longest_diameter_deg
        );
        assert!(angle_close(g.cut_angle_even_deg, 135.0, 1.0));
    }

    /// Geometry works in the mask's bounding box: a shape placed anywhere
    /// in a large frame has the geometry it has in a frame of its own size,
    /// moved by the offset.
    #[test]
    fn geometry_follows_the_shape_not_the_frame() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        let config = GeometryConfig::default();
        for _ in 0..40 {
            // Two overlapping rotated ellipses (concave, like a cut piece).
            let e: Vec<[f64; 5]> = (0..2)
                .map(|_| {
                    [
                        rng.random_range(25.0..55.0),
                        rng.random_range(20.0..40.0),
                        rng.random_range(6.0..22.0),
                        rng.random_range(3.0..12.0),
                        rng.random_range(0.0..std::f64::consts::PI),
                    ]
                })
                .collect();
            let small = BinaryMask::from_fn(80, 60, |u, v| {
                e.iter().any(|&[cu, cv, a, b, t]| {
                    let (du, dv) = (f64::from(u) - cu, f64::from(v) - cv);
                    let (x, y) = (du * t.cos() + dv * t.sin(), -du * t.sin() + dv * t.cos());
                    (x / a).powi(2) + (y / b).powi(2) <= 1.0
                })
            });
            let (du, dv) = (rng.random_range(0..560u32), rng.random_range(0..420u32));
            let big = BinaryMask::place(&small, du, dv, 640, 480);
            let g = MaskGeometry::compute(&small, &config).expect("a shape");
            let h = MaskGeometry::compute(&big, &config).expect("a shape");
            let moved = |p: [f64; 2]| [p[0] + f64::from(du), p[1] + f64::from(dv)];
            let near = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-6;
            assert_eq!(g.area_px, h.area_px);
            assert!(near(moved(g.centroid_px), h.centroid_px));
            // The traced outline exactly (its simplification may break a
            // tie between equally far vertices differently once moved).
            let (a, b) = (
                trace_largest_outer_contour(&small, small.bounding_box().expect("a box")),
                trace_largest_outer_contour(&big, big.bounding_box().expect("a box")),
            );
            assert_eq!(a.len(), b.len());
            assert!(a.iter().zip(&b).all(|(&p, &q)| moved(p) == q));
            assert!((g.longest_diameter_len_px - h.longest_diameter_len_px).abs() < 1e-6);
            assert!(angle_close(
                g.longest_diameter_deg,
                h.longest_diameter_deg,
                1e-6
            ));
            assert!(angle_close(
                g.principal_axis_deg,
                h.principal_axis_deg,
                1e-6
            ));
        }
    }

    /// The diameter scan, started where the ray leaves the box and run
    /// inwards, finds what a scan of the whole line across the frame finds.
    #[test]
    fn the_diameter_scan_misses_no_far_pixel() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        for _ in 0..30 {
            // Scattered specks and a blob: far lobes in every direction.
            let specks: Vec<[u32; 2]> = (0..6)
                .map(|_| [rng.random_range(0..120), rng.random_range(0..90)])
                .collect();
            let mask = BinaryMask::from_fn(120, 90, |u, v| {
                specks.contains(&[u, v]) || (u.abs_diff(60).pow(2) + v.abs_diff(45).pow(2) < 200)
            });
            let bbox = mask.bounding_box().expect("a shape");
            let n = mask.area() as f64;
            let (mut su, mut sv) = (0.0, 0.0);
            for v in 0..90 {
                for u in 0..120 {
                    if mask.get(u, v) {
                        su += u as f64;
                        sv += v as f64;
                    }
                }
            }
            let c = [su / n, sv / n];
            let (_, len, deg) = longest_diameter(&mask, bbox, c, 90);
            // The whole line, both ways, out to the frame's diagonal.
            let mut best = 0.0f64;
            for k in 0..90 {
                let a = std::f64::consts::PI * k as f64 / 90.0;
                let reach = |sign: f64| {
                    (0..=300)
                        .map(|i| i as f64 * 0.5)
                        .filter(|&t| {
                            let p = [c[0] + sign * t * a.cos(), c[1] + sign * t * a.sin()];
                            mask.get(p[0].round() as i64, p[1].round() as i64)
                        })
                        .fold(0.0, f64::max)
                };
                best = best.max(reach(1.0) + reach(-1.0));
            }
            assert_eq!(len, best, "at {deg} deg");
        }
    }

    #[test]
    fn pixel_rounding_is_rounds() {
        for x in [
            -3.5,
            -2.5,
            -0.5,
            -0.49,
            -0.0,
            0.0,
            0.49,
            0.5,
            1.5,
            2.5,
            7.2,
            -7.7,
            1e9 + 0.5,
        ] {
            assert_eq!(round_px(x), x.round() as i64, "{x}");
        }
    }

    #[test]
    fn bounding_boxes() {
        assert_eq!(BinaryMask::new(4, 3).bounding_box(), None);
        let m = BinaryMask::from_fn(8, 6, |u, v| (u == 2 && v == 1) || (u == 6 && v == 4));
        assert_eq!(m.bounding_box(), Some([2, 1, 6, 4]));
    }

    #[test]
    fn instance_masks() {
        let ids = [0u16, 1, 1, 2, 0, 1];
        let m = BinaryMask::from_instance(3, 2, &ids, 1).expect("size");
        assert_eq!(m.area(), 3);
        assert!(m.get(1, 0) && m.get(2, 1) && !m.get(0, 1) && !m.get(-1, 0) && !m.get(3, 0));
    }
}
