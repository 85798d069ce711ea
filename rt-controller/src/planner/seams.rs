//! Seams the camera cannot see.
//!
//! Right after a cut the two pieces often lie against each other, and the
//! camera reads them as one. The loop first tries to part them (disturbs and
//! separating pushes, as the paper's Algorithm 1 does). When they still read
//! as one, the robot's own record is stronger evidence than the picture: the
//! blade reached the board through the piece, and the piece still covers
//! the cut point, so it did not roll away. The loop then keeps the cut's line
//! as a [`Seam`] and splits the mask that covers it into the two pieces the
//! blade made ([`split`]). Counting and planning work on that view, so the
//! next cut goes into one of the pieces. The two pieces stay known as a
//! [`GluedPair`]: when the next cut must cross their seam anyway, the loop
//! cuts them through as one (see the loop's rule 4 in
//! [`super::chop_loop`]).
//!
//! A seam follows its pieces when a push or disturb moves them (the mask of
//! about the same area that lies nearest), turning with them when their
//! mask's axis turns ([`turn_rad`]: a disturb turns its blade in the cut,
//! and can turn a stuck pair with it), and is dropped when the camera
//! sees the pieces apart (the mask around the seam is much smaller than the
//! pair was) or when nothing of that size is near any more. A smaller mask
//! that lies where the pair lay and that the seam still cuts through is the
//! pair partly masked, not the pieces apart: each piece of a parted pair
//! lies on its own side of a blade's line. A seam at the waist of two
//! pieces pressed together ([`super::piece_tracking`]) is not a blade's
//! line, and a piece's outline may cross it; the rule holds for those too,
//! which the experiments measured as a gain (docs/figures.md).

use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{
    DetectedObject, Detections, MAX_CONTOUR_POINTS, MAX_OBJECTS, fold_axis_angle,
};

use super::cut_plan::{CutPoint, count_of, plan_largest};
use super::geometry::{
    EPS_M, add_scaled, centroid_xy, clip_half_plane, convex_hull, distance, dot, near_outline,
    object_polygon, polygon_centroid, signed_area, sub, unit,
};
use super::goals::CutStyle;
use super::loop_config::LoopConfig;

/// A mask whose area differs from the pair's by less than this fraction
/// (either way) is still the pair.
const SAME_AREA_FRACTION: f64 = 0.3;

/// Farthest a pair may have moved between two observations and still be
/// followed, m: a push moves pieces by a few centimetres.
const MAX_FOLLOW_M: f64 = 0.06;

/// The smaller side of a split must hold at least this fraction of the
/// mask; a line that leaves less does not run through the pair any more.
const MIN_SIDE_FRACTION: f64 = 0.15;

/// A mask at least this elongated (its longest diameter squared over its
/// area: a disc is 1.27, a 3:2 ellipse 1.9) has a principal axis that
/// shows how it turned; a rounder one's axis is the camera's noise.
const MIN_TURN_ELONGATION: f64 = 1.9;

/// A change of a mask's axis below this is taken for the camera's noise,
/// rad (10 degrees).
const MIN_TURN_RAD: f64 = 0.1745;

/// How far a pair whose mask's principal axis was `axis_before_rad` has
/// turned, seen in its mask `now`: the change of the axis, in
/// `[-pi/2, pi/2)`, when the mask is elongated enough for its axis to mean
/// something ([`MIN_TURN_ELONGATION`]) and the change is above
/// [`MIN_TURN_RAD`]; else 0.
pub fn turn_rad(axis_before_rad: f64, now: &DetectedObject) -> f64 {
    let area_m2 = f64::from(now.area_board_m2);
    let length_m = f64::from(now.longest_diameter_m());
    if area_m2 <= EPS_M * EPS_M || length_m * length_m / area_m2 < MIN_TURN_ELONGATION {
        return 0.0;
    }
    let pi = std::f64::consts::PI;
    let turn =
        (f64::from(now.principal_axis_rad) - axis_before_rad + pi / 2.0).rem_euclid(pi) - pi / 2.0;
    if turn.abs() < MIN_TURN_RAD { 0.0 } else { turn }
}

/// The line of a cut whose pieces the camera reads as one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seam {
    /// The food.
    pub food: FoodClass,
    /// A point on the seam, board frame, m.
    pub board_xy_m: [f64; 2],
    /// Direction of the seam (the blade edge's), board frame, rad.
    pub angle_rad: f64,
    /// Mask area of the pair when the seam was taken, m^2.
    pub pair_area_m2: f64,
    /// Mask centroid of the pair when last seen, board frame, m.
    pub pair_centroid_m: [f64; 2],
    /// Principal axis of the pair's mask when the seam last turned with
    /// it (or was taken), board frame, rad: a slow turn adds up.
    pub pair_axis_rad: f64,
}

impl Seam {
    /// The seam of the cut at `board_xy_m` along `angle_rad`, on the
    /// largest mask of `food` whose outline contains that point or passes
    /// within `tolerance_m` of it (`None` when there is none). The seam of
    /// a pair that slid with the blade may fall just outside its outline.
    /// `axis_at_cut_rad` is the cut piece's principal axis when the cut was
    /// planned: when the mask's axis has turned from it since, the pair
    /// turned, and the seam turns with it and runs `offset_m` from the
    /// mask's centroid along its normal (the cut line's signed distance
    /// from the cut piece's centroid: zero for an even cut, through the
    /// centroid; a long cut's lies off it).
    pub fn on(
        detections: &Detections,
        food: FoodClass,
        board_xy_m: [f64; 2],
        angle_rad: f64,
        tolerance_m: f64,
        (axis_at_cut_rad, offset_m): (f64, f64),
    ) -> Option<Self> {
        let owner = detections
            .objects()
            .iter()
            .filter(|o| o.food_class() == Some(food))
            .filter(|o| near_outline(board_xy_m, &object_polygon(o), tolerance_m))
            .max_by(|a, b| a.area_board_m2.total_cmp(&b.area_board_m2))?;
        let mut seam = Self {
            food,
            board_xy_m,
            angle_rad,
            pair_area_m2: f64::from(owner.area_board_m2),
            pair_centroid_m: centroid_xy(owner),
            pair_axis_rad: axis_at_cut_rad,
        };
        if seam.turn_with(owner) {
            // A pair that turned has moved too: the seam keeps its place
            // against the pair's centroid, turned with it.
            let normal = unit(seam.angle_rad + std::f64::consts::FRAC_PI_2);
            seam.board_xy_m = add_scaled(seam.pair_centroid_m, normal, offset_m);
        }
        Some(seam)
    }

    /// Turns the seam about its pair's centroid (already moved to `pair`'s)
    /// as far as the pair's mask `pair` has turned ([`turn_rad`]); whether
    /// it turned.
    fn turn_with(&mut self, pair: &DetectedObject) -> bool {
        let turn = turn_rad(self.pair_axis_rad, pair);
        if turn == 0.0 {
            return false;
        }
        let c = self.pair_centroid_m;
        let (s, k) = turn.sin_cos();
        let v = sub(self.board_xy_m, c);
        self.board_xy_m = [c[0] + k * v[0] - s * v[1], c[1] + s * v[0] + k * v[1]];
        self.angle_rad = (self.angle_rad + turn).rem_euclid(std::f64::consts::PI);
        self.pair_axis_rad = f64::from(pair.principal_axis_rad);
        true
    }
}

/// How the camera reads a seam's pair in one look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PairRead {
    /// A mask of about the pair's area, the nearest within
    /// [`MAX_FOLLOW_M`]: the pair, moved or not.
    Whole,
    /// A mask short of the pair's area that has not moved and that the
    /// seam still runs through: the camera masked only part of the pair.
    Partial,
}

/// A mask smaller than the pair that is still the pair holds more than
/// this fraction of the pair's area: a piece seen apart holds about half.
const MIN_PARTIAL_FRACTION: f64 = 0.5;

/// Farthest a partly masked pair's centroid may lie from where the pair's
/// was, m: a mask that covers most of an unmoved pair lies about where it
/// did.
const MAX_PARTIAL_SHIFT_M: f64 = 0.015;

/// The mask of `seam`'s food that is its pair, and how it reads it. First
/// a mask of about the pair's area, the nearest to where the pair was,
/// within [`MAX_FOLLOW_M`]. Failing that, a partial read: the segmenter
/// sometimes masks only part of a resting pair, and that is not the pieces
/// seen apart. Pieces seen apart lie each on its own side of the cut's
/// line; a mask that still holds more than half the pair, lies where the
/// pair lay and that the seam cuts through (both sides at least
/// [`MIN_SIDE_FRACTION`]) is the pair, partly masked.
fn pair_of<'d>(
    detections: &'d Detections,
    seam: &Seam,
) -> Option<(usize, &'d DetectedObject, PairRead)> {
    let of_food = || {
        detections
            .objects()
            .iter()
            .enumerate()
            .filter(|(_, o)| o.food_class() == Some(seam.food))
            .map(|(i, o)| (i, o, distance(centroid_xy(o), seam.pair_centroid_m)))
    };
    let whole = of_food()
        .filter(|(_, o, _)| same_area(f64::from(o.area_board_m2), seam.pair_area_m2))
        .filter(|(_, _, d)| *d <= MAX_FOLLOW_M)
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(i, o, _)| (i, o, PairRead::Whole));
    whole.or_else(|| {
        of_food()
            .filter(|(_, o, d)| {
                let area_m2 = f64::from(o.area_board_m2);
                *d <= MAX_PARTIAL_SHIFT_M
                    && area_m2 > MIN_PARTIAL_FRACTION * seam.pair_area_m2
                    && area_m2 < seam.pair_area_m2
                    && split_object(o, seam).is_some()
            })
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(i, o, _)| (i, o, PairRead::Partial))
    })
}

fn same_area(a_m2: f64, b_m2: f64) -> bool {
    (a_m2 - b_m2).abs() <= SAME_AREA_FRACTION * b_m2.max(EPS_M * EPS_M)
}

/// Moves each seam with its pair in the newest `detections`, and drops the
/// seams whose pieces the camera now sees apart or cannot find. Returns the
/// dropped ones. A partly masked pair ([`PairRead::Partial`]) has not
/// moved, and its mask's centroid and axis are not the pair's: the seam
/// stays as it was.
pub fn follow(seams: &mut Vec<Seam>, detections: &Detections) -> Vec<Seam> {
    let mut dropped = Vec::new();
    seams.retain_mut(|seam| {
        let Some((_, pair, read)) = pair_of(detections, seam) else {
            dropped.push(*seam);
            return false;
        };
        if read == PairRead::Whole {
            let c = centroid_xy(pair);
            let shift = sub(c, seam.pair_centroid_m);
            seam.board_xy_m = [seam.board_xy_m[0] + shift[0], seam.board_xy_m[1] + shift[1]];
            seam.pair_centroid_m = c;
            seam.turn_with(pair);
        }
        true
    });
    dropped
}

/// The two pieces a seam split a mask into: glued to each other, as far
/// as the loop knows (the camera reads them as one; see [`glued_to`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GluedPair {
    /// Their indices in the split view.
    pub pieces: [usize; 2],
    /// The seam's direction, board frame, rad.
    pub seam_angle_rad: f64,
}

/// A view split at the seams, with the pieces the splits made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitView {
    /// The detections with every split mask replaced by its two pieces.
    pub detections: Detections,
    /// The pieces of each split.
    pub glued: FixedVec<GluedPair, MAX_OBJECTS>,
}

/// `detections` with every mask a seam runs through replaced by the two
/// pieces on either side of the seam (see [`split`]).
pub fn split_view(detections: &Detections, seams: &[Seam]) -> Detections {
    split(detections, seams).detections
}

/// `detections` with every mask a seam runs through replaced by the two
/// pieces on either side of the seam, and which pieces those are. The
/// pieces keep the mask's class, confidence and pixel fields; their
/// board-frame outline, area (the mask's, shared in the outline's
/// proportion), centroid, longest diameter (the widest pair of outline
/// points) and principal axis are the side's. The first piece takes the
/// mask's index and the second is appended, so earlier indices stay valid.
pub fn split(detections: &Detections, seams: &[Seam]) -> SplitView {
    let mut view = *detections;
    let mut glued = FixedVec::new();
    for seam in seams {
        let Some((index, &owner, _)) = pair_of(&view, seam) else {
            continue;
        };
        let Some([a, b]) = split_object(&owner, seam) else {
            continue;
        };
        if view.objects().len() >= MAX_OBJECTS {
            continue;
        }
        let mut next = Detections {
            objects: FixedVec::new(),
            ..view
        };
        for (i, o) in view.objects().iter().enumerate() {
            let o = if i == index { a } else { *o };
            // Capacity was checked above: one more than `view` holds.
            let _ = next.push(o);
        }
        let _ = next.push(b);
        // At most one pair per piece appended: within capacity.
        let _ = glued.push(GluedPair {
            pieces: [index, next.objects().len() - 1],
            seam_angle_rad: seam.angle_rad,
        });
        view = next;
    }
    SplitView {
        detections: view,
        glued,
    }
}

/// The pieces glued to piece `index` through the `glued` pairs, directly or
/// through others (a stuck pair cut again stays one body), `index` left out.
pub fn glued_to(glued: &[GluedPair], index: usize) -> Vec<usize> {
    let mut group = vec![index];
    let mut grew = true;
    while grew {
        grew = false;
        for &GluedPair { pieces: [a, b], .. } in glued {
            for (x, y) in [(a, b), (b, a)] {
                if group.contains(&x) && !group.contains(&y) {
                    group.push(y);
                    grew = true;
                }
            }
        }
    }
    group.retain(|&i| i != index);
    group
}

/// The area of the smaller side when the line through `point` along
/// `angle_rad` cuts `object` through: both sides hold at least
/// 15 % of its area (a line that only clips its edge does
/// not cut it through), else `None`. The mask's area is shared in the
/// outline's proportion.
pub fn smaller_side_m2(object: &DetectedObject, point: [f64; 2], angle_rad: f64) -> Option<f64> {
    let probe = Seam {
        food: FoodClass::Apple,
        board_xy_m: point,
        angle_rad,
        pair_area_m2: 0.0,
        pair_centroid_m: point,
        pair_axis_rad: 0.0,
    };
    let [a, b] = split_object(object, &probe)?;
    Some(f64::from(a.area_board_m2.min(b.area_board_m2)))
}

/// The two sides of `object` on either side of `seam`'s line, or `None`
/// when one side is too small to be a piece.
fn split_object(object: &DetectedObject, seam: &Seam) -> Option<[DetectedObject; 2]> {
    let along = unit(seam.angle_rad);
    let normal = [-along[1], along[0]];
    let poly = object_polygon(object);
    let sides = [
        clip_half_plane(&poly, seam.board_xy_m, normal),
        clip_half_plane(&poly, seam.board_xy_m, [-normal[0], -normal[1]]),
    ];
    let areas = sides.each_ref().map(|s| signed_area(s).abs());
    let total = areas[0] + areas[1];
    if total <= EPS_M * EPS_M || areas[0].min(areas[1]) < MIN_SIDE_FRACTION * total {
        return None;
    }
    let mask_area = f64::from(object.area_board_m2).max(0.0);
    Some([0, 1].map(|k| with_outline(object, &sides[k], mask_area * areas[k] / total)))
}

/// `template` with its board-frame geometry replaced by `outline`'s: the
/// contour, `area_m2`, the outline's centroid, its widest pair of points as
/// the longest diameter and that direction as the principal axis. Class,
/// confidence and pixel fields stay the template's.
pub fn with_outline(
    template: &DetectedObject,
    outline: &[[f64; 2]],
    area_m2: f64,
) -> DetectedObject {
    let mut piece = *template;
    piece.contour_board_m = decimated(outline);
    piece.area_board_m2 = area_m2 as f32;
    let c = polygon_centroid(outline);
    piece.centroid_board_m = [c[0] as f32, c[1] as f32, template.centroid_board_m[2]];
    let [p, q] = widest_pair(outline);
    piece.longest_diameter_board_m = [[p[0] as f32, p[1] as f32], [q[0] as f32, q[1] as f32]];
    let d = sub(q, p);
    piece.principal_axis_rad = fold_axis_angle(d[1].atan2(d[0]) as f32);
    piece
}

/// How many pieces of `food` the cut rules can make out of `detections`,
/// up to `limit`, if every cut went as planned: the largest piece is cut
/// ([`plan_largest`], the cut point placed by `rule`), it splits along the
/// planned line and the pieces lie apart. A refused cut (a piece below the
/// minimum size, a chord longer than the blade) ends it. The experiments
/// draw only targets this reaches on the true outlines with the paper's
/// [`CutPoint::Centroid`], as a person setting a goal for the pieces on
/// the board would, and the same targets whatever the loop's own rule.
pub fn reachable_pieces(
    detections: &Detections,
    food: FoodClass,
    style: CutStyle,
    rule: CutPoint,
    config: &LoopConfig,
    limit: u32,
) -> u32 {
    let mut view = *detections;
    let mut count = count_of(&view, food);
    while count < limit {
        let Ok(plan) = plan_largest(&view, food, style, rule, config) else {
            break;
        };
        let Some(target) = view.objects().get(plan.target_index) else {
            break;
        };
        let seam = Seam {
            food,
            board_xy_m: plan.cut_board_xy_m,
            angle_rad: plan.angle_rad,
            pair_area_m2: f64::from(target.area_board_m2),
            pair_centroid_m: centroid_xy(target),
            pair_axis_rad: f64::from(target.principal_axis_rad),
        };
        let next = split_view(&view, &[seam]);
        let n = count_of(&next, food);
        if n <= count {
            break;
        }
        (view, count) = (next, n);
    }
    count
}

/// The two outline points farthest apart (on the convex hull).
fn widest_pair(poly: &[[f64; 2]]) -> [[f64; 2]; 2] {
    let hull = convex_hull(poly);
    let mut best = (0.0, [hull.first().copied().unwrap_or_default(); 2]);
    for (i, p) in hull.iter().enumerate() {
        for q in &hull[i + 1..] {
            let d = dot(sub(*q, *p), sub(*q, *p));
            if d > best.0 {
                best = (d, [*p, *q]);
            }
        }
    }
    best.1
}

/// `poly` as a contour of at most [`MAX_CONTOUR_POINTS`], dropping evenly
/// spaced vertices when the clip added too many.
fn decimated(poly: &[[f64; 2]]) -> FixedVec<[f32; 2], MAX_CONTOUR_POINTS> {
    let mut out = FixedVec::new();
    let n = poly.len();
    let keep = n.min(MAX_CONTOUR_POINTS);
    for k in 0..keep {
        let p = poly[k * n / keep];
        // At most MAX_CONTOUR_POINTS pushes.
        let _ = out.push([p[0] as f32, p[1] as f32]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::test_support::{bar, outlined, scene};

    /// Two 4 x 3 cm halves touching along x = 0 read as one 8 x 3 cm mask.
    fn pair() -> Detections {
        scene(&[bar(FoodClass::Apple, [0.0, 0.0], 0.0, 0.08, 0.03)])
    }

    /// The seam of [`pair`]'s cut, square across it at x = 0.
    fn square_seam(d: &Detections) -> Seam {
        Seam::on(
            d,
            FoodClass::Apple,
            [0.0, 0.0],
            std::f64::consts::FRAC_PI_2,
            0.006,
            (0.0, 0.0),
        )
        .expect("the cut point is on the mask")
    }

    #[test]
    fn a_seam_splits_the_pair_into_its_two_pieces() {
        let d = pair();
        let seam = square_seam(&d);
        let split = split(&d, &[seam]);
        assert_eq!(split.glued.len(), 1);
        assert_eq!(split.glued.as_slice()[0].pieces, [0, 1]);
        let view = split.detections;
        assert_eq!(count_of(&view, FoodClass::Apple), 2);
        let total: f32 = view.objects().iter().map(|o| o.area_board_m2).sum();
        assert!((total - d.objects()[0].area_board_m2).abs() < 1e-6);
        let mut xs: Vec<f32> = view
            .objects()
            .iter()
            .map(|o| o.centroid_board_m[0])
            .collect();
        xs.sort_by(f32::total_cmp);
        assert!(
            (xs[0] + 0.02).abs() < 1e-3 && (xs[1] - 0.02).abs() < 1e-3,
            "{xs:?}"
        );
        for o in view.objects() {
            // Each half is 4 cm long along x, 3 cm across: its widest pair
            // is the 5 cm diagonal.
            assert!((o.longest_diameter_m() - 0.05).abs() < 1e-3);
        }
    }

    #[test]
    fn a_line_across_a_piece_cuts_it_through_and_one_at_its_edge_does_not() {
        // The 8 x 3 cm bar along x, centred at the origin: 24 cm^2.
        let bar = pair().objects()[0];
        let half = smaller_side_m2(&bar, [0.0, 0.0], std::f64::consts::FRAC_PI_2)
            .expect("a cut across the middle");
        assert!((half - 12e-4).abs() < 1e-5, "{half}");
        assert!(smaller_side_m2(&bar, [0.038, 0.0], std::f64::consts::FRAC_PI_2).is_none());
    }

    #[test]
    fn glued_pieces_are_found_through_every_pair() {
        let pairs = [[0, 3], [3, 4], [1, 2]].map(|pieces| GluedPair {
            pieces,
            seam_angle_rad: 0.0,
        });
        let mut of_0 = glued_to(&pairs, 0);
        of_0.sort_unstable();
        assert_eq!(of_0, vec![3, 4]);
        assert_eq!(glued_to(&pairs, 2), vec![1]);
        assert!(glued_to(&pairs, 5).is_empty());
    }

    #[test]
    fn a_line_at_the_edge_does_not_split() {
        let d = pair();
        let seam = Seam {
            board_xy_m: [0.038, 0.0],
            ..Seam::on(
                &d,
                FoodClass::Apple,
                [0.0, 0.0],
                std::f64::consts::FRAC_PI_2,
                0.006,
                (0.0, 0.0),
            )
            .expect("on the mask")
        };
        assert_eq!(count_of(&split_view(&d, &[seam]), FoodClass::Apple), 1);
    }

    #[test]
    fn a_seam_follows_its_pair_and_is_dropped_once_the_pieces_read_apart() {
        let d = pair();
        let mut seams = vec![
            Seam::on(&d, FoodClass::Apple, [0.0, 0.0], 0.5, 0.006, (0.0, 0.0))
                .expect("on the mask"),
        ];
        let moved = scene(&[bar(FoodClass::Apple, [0.03, 0.01], 0.0, 0.08, 0.03)]);
        assert!(follow(&mut seams, &moved).is_empty());
        assert!((seams[0].board_xy_m[0] - 0.03).abs() < 1e-6);
        assert!((seams[0].board_xy_m[1] - 0.01).abs() < 1e-6);
        let apart = scene(&[
            bar(FoodClass::Apple, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FoodClass::Apple, [0.07, 0.0], 0.0, 0.04, 0.03),
        ]);
        assert_eq!(follow(&mut seams, &apart).len(), 1);
        assert!(seams.is_empty());
    }

    #[test]
    fn a_partly_masked_pair_keeps_its_seam_and_a_half_seen_alone_drops_it() {
        // The 8 x 3 cm pair cut square along x = 0.
        let seam = square_seam(&pair());
        // The segmenter masks 5.5 of its 8 cm (69 % of the area, under the
        // 70 % a whole read needs), over the seam: still the pair, and
        // still split into two pieces, the seam where it was.
        let partial = scene(&[bar(FoodClass::Apple, [-0.0125, 0.0], 0.0, 0.055, 0.03)]);
        let mut seams = vec![seam];
        assert!(follow(&mut seams, &partial).is_empty());
        assert_eq!(seams, vec![seam]);
        assert_eq!(count_of(&split_view(&partial, &seams), FoodClass::Apple), 2);
        // One half seen alone where it lay: on one side of the line only.
        let half = scene(&[bar(FoodClass::Apple, [-0.02, 0.0], 0.0, 0.04, 0.03)]);
        assert_eq!(follow(&mut seams, &half).len(), 1);
        // A mask of 60 % across the line that lies 2 cm off the pair is
        // not the resting pair.
        let mut seams = vec![seam];
        let moved = scene(&[bar(FoodClass::Apple, [-0.005, 0.02], 0.0, 0.048, 0.03)]);
        assert_eq!(follow(&mut seams, &moved).len(), 1);
    }

    /// Two 10 x 2 cm halves side by side along a lengthwise seam (the x
    /// axis), the pair's mask 10 x 4 cm, turned by `turn_rad` about `c`.
    fn long_pair(c: [f64; 2], turn_rad: f64) -> Detections {
        scene(&[bar(FoodClass::Cucumber, c, turn_rad, 0.10, 0.04)])
    }

    #[test]
    fn a_seam_turns_with_a_long_pair_a_disturb_turned() {
        // Cut lengthwise along x through the centroid; since, a disturb
        // turned the stuck pair by 50 degrees and moved it 1 cm.
        let turn = 50f64.to_radians();
        let d = long_pair([0.01, 0.0], turn);
        let seam = Seam::on(&d, FoodClass::Cucumber, [0.0, 0.0], 0.0, 0.006, (0.0, 0.0))
            .expect("on the mask");
        assert!((seam.angle_rad - turn).abs() < 1e-3, "{seam:?}");
        assert!(distance(seam.board_xy_m, [0.01, 0.0]) < 1e-6, "{seam:?}");
        // Each piece is one half: its centroid 1 cm off the pair's, square
        // to the turned seam.
        let normal = unit(turn + std::f64::consts::FRAC_PI_2);
        let split = split_view(&d, &[seam]);
        assert_eq!(split.objects().len(), 2);
        for o in split.objects() {
            let off = dot(sub(centroid_xy(o), [0.01, 0.0]), normal);
            assert!((off.abs() - 0.01).abs() < 1e-3, "{off}");
        }
    }

    #[test]
    fn a_seam_follows_a_turn_over_looks_and_not_a_round_pairs_noise() {
        let d = long_pair([0.0, 0.0], 0.0);
        let mut seams = vec![
            Seam::on(&d, FoodClass::Cucumber, [0.0, 0.0], 0.0, 0.006, (0.0, 0.0)).expect("seam"),
        ];
        // 6 degrees a look: noise alone, then a turn once it adds up.
        follow(&mut seams, &long_pair([0.0, 0.0], 6f64.to_radians()));
        assert_eq!(seams[0].angle_rad, 0.0);
        follow(&mut seams, &long_pair([0.0, 0.0], 12f64.to_radians()));
        assert!((seams[0].angle_rad - 12f64.to_radians()).abs() < 1e-3);
        // A round pair's axis says nothing: the seam keeps its direction.
        let round = scene(&[bar(FoodClass::Apple, [0.0, 0.0], 0.9, 0.05, 0.045)]);
        let seam =
            Seam::on(&round, FoodClass::Apple, [0.0, 0.0], 0.3, 0.006, (0.0, 0.0)).expect("seam");
        assert_eq!(seam.angle_rad, 0.3);
        assert_eq!(seam.board_xy_m, [0.0, 0.0]);
    }

    #[test]
    fn the_paper_s_cut_point_reaches_fewer_long_strips() {
        // A cucumber half from above (half an ellipse, 2.2 cm across): a
        // long cut through the centroid leaves a 9.3 mm strip, refused;
        // halfway across it leaves two 11 mm strips.
        let outline: Vec<[f64; 2]> = (0..=24)
            .map(|k| std::f64::consts::PI * f64::from(k) / 24.0)
            .map(|t| [0.075 * t.cos(), 0.022 * t.sin()])
            .collect();
        let d = scene(&[outlined(FoodClass::Cucumber, &outline)]);
        let reach = |rule| {
            let cfg = LoopConfig::default();
            reachable_pieces(&d, FoodClass::Cucumber, CutStyle::Long, rule, &cfg, 4)
        };
        assert_eq!(reach(CutPoint::Centroid), 1);
        assert_eq!(reach(CutPoint::ByStyle), 2);
    }

    #[test]
    fn reachable_pieces_stop_at_the_minimum_size() {
        // 8 x 3 cm = 24 cm^2: even cuts halve it to 12, 6 and 3 cm^2
        // pieces; the 3 cm^2 minimum allows four pieces by halving twice,
        // then a cut of a 6 cm^2 piece (two 3 cm^2 pieces) gives more.
        let d = pair();
        let cfg = LoopConfig::default();
        let n = reachable_pieces(
            &d,
            FoodClass::Apple,
            CutStyle::Even,
            CutPoint::Centroid,
            &cfg,
            20,
        );
        assert!((4..=8).contains(&n), "{n}");
        assert_eq!(
            reachable_pieces(
                &d,
                FoodClass::Apple,
                CutStyle::Even,
                CutPoint::Centroid,
                &cfg,
                3
            ),
            3
        );
        let strict = LoopConfig {
            min_piece_area_m2: 1.3e-3,
            ..cfg
        };
        assert_eq!(
            reachable_pieces(
                &d,
                FoodClass::Apple,
                CutStyle::Even,
                CutPoint::Centroid,
                &strict,
                20
            ),
            1
        );
    }

    #[test]
    fn another_food_is_not_split() {
        let d = pair();
        let seam = Seam {
            food: FoodClass::Cucumber,
            ..Seam::on(&d, FoodClass::Apple, [0.0, 0.0], 0.0, 0.006, (0.0, 0.0))
                .expect("on the mask")
        };
        assert_eq!(split_view(&d, &[seam]).objects().len(), 1);
    }
}
