//! Pieces followed across a round of pushes, or across a cut's slide.
//! Pieces do not merge on a board, so a mask that joins a pushed piece
//! with one seen apart before is those two pressed together, which the
//! camera reads as one ([`push_merge_seams`]). The blade's slide after a
//! cut carries the pieces on one side of it, and one of them can come to
//! rest against a neighbour in the same way ([`cut_merge_seam`]). And a
//! pushed piece still where it was did not move ([`unmoved_pieces`]).
//!
//! Cutting a joined mask cuts both pieces, one more piece than the loop
//! counts, and the joined mask looks like the largest piece, the one a cut
//! is planned on first.
//!
//! The pieces' identities say which mask that is: the one near where the
//! pushed piece should have gone whose area is the pushed piece's plus one
//! other's that the camera no longer sees on its own. Two convex pieces
//! pressed together meet at the joined outline's waist: the seam is the
//! shortest chord that leaves each side the area its piece had
//! (`narrowest_seam`; with no waist, square to the push). A piece the
//! cut's slide carried against one lying still meets it where the still
//! one's old outline ends (`resting_seam`). The loop keeps the seam as a
//! [`Seam`], so the mask splits into the two pieces for counting and
//! planning, and they are known glued ([`super::seams`]).

use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections};

use super::cut_plan::CutPlan;
use super::geometry::{
    centroid_xy, clip_half_plane, distance, distance_to_outline, dot, near_outline, object_polygon,
    point_in_polygon, signed_area, sub, unit,
};
use super::push_plan::PushPlan;
use super::seams::Seam;

/// A joined mask's area may be larger than the two pieces' sum by this
/// fraction of it (a shoved piece may tilt a little), and a piece seen
/// again may differ from its old area by as much either way.
pub const SUM_AREA_FRACTION: f64 = 0.25;

/// A joined mask may be smaller than its two pieces' masks together by
/// this fraction of their sum: pressed together, tall pieces hide the
/// sides they press against, which the camera sees beside each piece
/// when they lie apart (two apple halves in the plant's renders read 29
/// and 33 % smaller pressed together than apart).
pub const PRESSED_HIDDEN_FRACTION: f64 = 0.35;

/// How far a joined mask's area is from its pieces' sum, as a fraction of
/// the sum, when within the bounds (at most [`PRESSED_HIDDEN_FRACTION`]
/// smaller, at most [`SUM_AREA_FRACTION`] larger); `None` outside them.
fn sum_miss(joined_m2: f64, sum_m2: f64) -> Option<f64> {
    let miss = (joined_m2 - sum_m2) / sum_m2;
    (-PRESSED_HIDDEN_FRACTION..=SUM_AREA_FRACTION)
        .contains(&miss)
        .then_some(miss.abs())
}

/// A piece still seen on its own, or not moved by its push, lies within
/// this of where it was, m, with its area within [`SUM_AREA_FRACTION`].
pub const SAME_PLACE_M: f64 = 0.01;

/// Farthest the joined mask may lie from where the pushed piece should
/// have gone, m: a push slips by a few centimetres.
const NEAR_PUSH_END_M: f64 = 0.03;

/// Farthest a piece met by the push may have been from the joined mask's
/// centroid, beyond the push's own shift, m.
const MET_WITHIN_M: f64 = 0.06;

/// A push meant to move its piece at least this far, m, and the piece
/// still lies within [`SAME_PLACE_M`] of where it was: it did not move.
pub const MEANT_TO_MOVE_M: f64 = 0.01;

/// Bisection steps for a seam's offset (2^-30 of the mask's width).
const SEAM_BISECTIONS: u32 = 30;

/// Chords this close to the shortest are as narrow, m: a mask's outline is
/// good to about a pixel (1 mm).
const WAIST_TIE_M: f64 = 0.001;

/// Between the seam directions tried, rad (5 degrees).
const SEAM_ANGLE_STEP_RAD: f64 = std::f64::consts::PI / 36.0;

/// What a joined mask must show beyond fitting its two pieces' sum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MergeEvidence {
    /// Its area is above what the pushed piece alone can read as (its own
    /// area and [`SUM_AREA_FRACTION`] more): the area alone says it is two.
    Area,
    /// The count says some mask holds two pieces and no mask shows it by
    /// its area: a mask merely larger than the pushed piece may be it with
    /// the piece it met, pressed together (they hide up to
    /// [`PRESSED_HIDDEN_FRACTION`] of their sum, so a small piece pressed
    /// against a large one adds little to its mask).
    CountShort,
}

/// The seams of the masks of `food` in `after` that join a piece moved by
/// one of `pushes` (planned on `before`) with another piece of `before`
/// that the camera no longer sees on its own, at most one per mask, on
/// the `evidence` given. When the count fell by two or more, the pushed
/// piece may have met two pieces (it shoved one into the next): the seam
/// then parts it from both, and the two stay one mask for
/// [`pair_merge_seams`] to split.
pub fn push_merge_seams(
    before: &Detections,
    after: &Detections,
    food: FoodClass,
    pushes: &[PushPlan],
    evidence: MergeEvidence,
) -> Vec<Seam> {
    let now = of_food(after, food);
    let fell_by = of_food(before, food).len().saturating_sub(now.len());
    let mut seams: Vec<Seam> = Vec::new();
    for push in pushes {
        let Some(pushed) = before.objects().get(push.pushed_index) else {
            continue;
        };
        if pushed.food_class() != Some(food) {
            continue;
        }
        let end = push.predicted_centroid_board_m();
        let Some(joined) = joined_mask(&now, pushed, end, evidence) else {
            continue;
        };
        if seams
            .iter()
            .any(|s| distance(s.pair_centroid_m, centroid_xy(joined)) < 1e-9)
        {
            continue;
        }
        let Some(met) = met_pieces(before, &now, food, push, joined, fell_by.min(2)) else {
            continue;
        };
        let pushed_m2 = f64::from(pushed.area_board_m2);
        let share = pushed_m2 / (pushed_m2 + met.area_m2);
        let push_dir = Some(unit(push.direction_rad));
        if let Some(seam) = narrowest_seam(food, joined, share, met.centroid_m, push_dir) {
            seams.push(seam);
        }
    }
    seams
}

/// The seams of the masks of `food` in `after` that join two pieces of
/// `before` neither of which the camera still sees on its own, at most one
/// per mask. Pieces do not merge on a board, so such a mask is the two
/// pressed together, whatever pressed them: a piece shoved along ahead of
/// a pushed one, a piece of another food pushed into them. The evidence:
/// the mask's area is the two pieces' sum (at most
/// [`PRESSED_HIDDEN_FRACTION`] less, [`SUM_AREA_FRACTION`] more) and more
/// than either alone by [`SUM_AREA_FRACTION`], and both lay within
/// [`MET_WITHIN_M`] of its outline. Of several pairs, the one whose sum
/// fits best.
pub fn pair_merge_seams(before: &Detections, after: &Detections, food: FoodClass) -> Vec<Seam> {
    let (was, now) = (of_food(before, food), of_food(after, food));
    let mut used = vec![false; was.len()];
    let mut seams = Vec::new();
    for joined in &now {
        let poly = object_polygon(joined);
        let joined_m2 = f64::from(joined.area_board_m2);
        let reaches = |o: &DetectedObject| {
            let xy = centroid_xy(o);
            near_outline(xy, &poly, MET_WITHIN_M)
        };
        let gone: Vec<usize> = (0..was.len())
            .filter(|&i| !used[i] && reaches(&was[i]) && !seen_alone(&now, &was[i], joined))
            .collect();
        let mut best: Option<(f64, usize, usize)> = None;
        for (k, &p) in gone.iter().enumerate() {
            for &q in &gone[k + 1..] {
                let (p_m2, q_m2) = (
                    f64::from(was[p].area_board_m2),
                    f64::from(was[q].area_board_m2),
                );
                let Some(fit) = sum_miss(joined_m2, p_m2 + q_m2) else {
                    continue;
                };
                if joined_m2 > (1.0 + SUM_AREA_FRACTION) * p_m2.max(q_m2)
                    && best.is_none_or(|b| fit < b.0)
                {
                    best = Some((fit, p, q));
                }
            }
        }
        let Some((_, p, q)) = best else {
            continue;
        };
        let share = f64::from(was[p].area_board_m2)
            / f64::from(was[p].area_board_m2 + was[q].area_board_m2);
        if let Some(seam) = narrowest_seam(food, joined, share, centroid_xy(&was[q]), None) {
            used[p] = true;
            used[q] = true;
            seams.push(seam);
        }
    }
    seams
}

/// Farthest a mask may lie from the cut point or the end of the blade's
/// slide to be one the cut's pieces are in, m: the slide carries them 2 cm.
const NEAR_CUT_M: f64 = 0.03;

/// After a cut (`plan`, planned on `before`) that left no more masks of its
/// food in `after`: the seam of the mask that joins one of the cut's two
/// pieces with a neighbour of `before` that the camera no longer sees on
/// its own, if the pictures show that.
///
/// The evidence, all of it: the cut's other piece is seen alone near the
/// cut (the target did split); a mask near the cut holds the neighbour's
/// old centroid and has the area of the neighbour plus the first piece (at
/// most [`PRESSED_HIDDEN_FRACTION`] less or [`SUM_AREA_FRACTION`] more, and
/// nearer that than the neighbour plus the whole target, which would be
/// the target slid whole against it); the
/// neighbour is not seen alone. Without the seam the joined mask reads as
/// one piece, the largest, and the next cut goes through both.
pub fn cut_merge_seam(before: &Detections, after: &Detections, plan: &CutPlan) -> Option<Seam> {
    let food = plan.food;
    let target = before.objects().get(plan.target_index)?;
    let now = of_food(after, food);
    let points = [plan.cut_board_xy_m, plan.swept_board_xy_m()];
    let near_cut = |o: &DetectedObject| {
        let poly = object_polygon(o);
        points.iter().any(|&xy| near_outline(xy, &poly, NEAR_CUT_M))
    };
    let miss =
        |area_m2: f32, expected_m2: f64| (f64::from(area_m2) - expected_m2).abs() / expected_m2;
    let parts = [plan.pieces[0].area_m2, plan.pieces[1].area_m2];
    let whole = f64::from(target.area_board_m2);
    let mut best: Option<(f64, &DetectedObject, &DetectedObject, f64)> = None;
    for (index, neighbour) in before.objects().iter().enumerate() {
        if index == plan.target_index || neighbour.food_class() != Some(food) {
            continue;
        }
        let old_xy = centroid_xy(neighbour);
        let neighbour_m2 = f64::from(neighbour.area_board_m2);
        for joined in now.iter().filter(|o| near_cut(o)) {
            if !point_in_polygon(old_xy, &object_polygon(joined))
                || seen_alone(&now, neighbour, joined)
            {
                continue;
            }
            for (carried, other) in [(parts[0], parts[1]), (parts[1], parts[0])] {
                let joined_m2 = f64::from(joined.area_board_m2);
                let Some(fit) = sum_miss(joined_m2, neighbour_m2 + carried) else {
                    continue;
                };
                let other_alone = now
                    .iter()
                    .filter(|o| !std::ptr::eq(*o, joined))
                    .any(|o| near_cut(o) && miss(o.area_board_m2, other) <= SUM_AREA_FRACTION);
                if fit < miss(joined.area_board_m2, neighbour_m2 + whole)
                    && other_alone
                    && best.is_none_or(|b| fit < b.0)
                {
                    best = Some((fit, joined, neighbour, carried / (carried + neighbour_m2)));
                }
            }
        }
    }
    let (_, joined, neighbour, share) = best?;
    resting_seam(food, joined, share, neighbour)
}

/// The masks of `food` in `detections`.
fn of_food(detections: &Detections, food: FoodClass) -> Vec<DetectedObject> {
    detections
        .objects()
        .iter()
        .copied()
        .filter(|o| o.food_class() == Some(food))
        .collect()
}

/// The mask of `now` near `end` (inside it or within [`NEAR_PUSH_END_M`]
/// of its outline) larger than `pushed` alone, as `evidence` says; the
/// nearest such.
fn joined_mask<'a>(
    now: &'a [DetectedObject],
    pushed: &DetectedObject,
    end: [f64; 2],
    evidence: MergeEvidence,
) -> Option<&'a DetectedObject> {
    let margin = match evidence {
        MergeEvidence::Area => SUM_AREA_FRACTION,
        MergeEvidence::CountShort => 0.0,
    };
    let alone = f64::from(pushed.area_board_m2) * (1.0 + margin);
    now.iter()
        .filter(|o| f64::from(o.area_board_m2) > alone)
        .map(|o| {
            let poly = object_polygon(o);
            let gap = if point_in_polygon(end, &poly) {
                0.0
            } else {
                distance_to_outline(end, &poly)
            };
            (o, gap)
        })
        .filter(|(_, gap)| *gap <= NEAR_PUSH_END_M)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(o, _)| o)
}

/// What a push pressed its piece against: one piece of `before`, or two.
struct Met {
    /// Their area together, m^2.
    area_m2: f64,
    /// Their centroid together (area-weighted), board frame, m.
    centroid_m: [f64; 2],
}

/// The pieces of `before` the push pressed its piece against, one or (when
/// `most` is 2) two: not pushed, near the joined mask, no longer seen on
/// their own in `now`, and with the pushed piece summing to the joined
/// mask's area; the best fitting such.
fn met_pieces(
    before: &Detections,
    now: &[DetectedObject],
    food: FoodClass,
    push: &PushPlan,
    joined: &DetectedObject,
    most: usize,
) -> Option<Met> {
    let pushed = before.objects().get(push.pushed_index)?;
    let reach = MET_WITHIN_M + push.object_shift_m.max(0.0);
    let candidates: Vec<&DetectedObject> = before
        .objects()
        .iter()
        .enumerate()
        .filter(|(i, o)| *i != push.pushed_index && o.food_class() == Some(food))
        .map(|(_, o)| o)
        .filter(|o| distance(centroid_xy(o), centroid_xy(joined)) <= reach)
        .filter(|o| !seen_alone(now, o, joined))
        .collect();
    let mut groups: Vec<Vec<&DetectedObject>> = candidates.iter().map(|&o| vec![o]).collect();
    if most >= 2 {
        for (k, &a) in candidates.iter().enumerate() {
            for &b in &candidates[k + 1..] {
                groups.push(vec![a, b]);
            }
        }
    }
    let joined_m2 = f64::from(joined.area_board_m2);
    groups
        .into_iter()
        .filter_map(|group| {
            let area_m2: f64 = group.iter().map(|o| f64::from(o.area_board_m2)).sum();
            if area_m2 <= 0.0 {
                return None;
            }
            let miss = sum_miss(joined_m2, f64::from(pushed.area_board_m2) + area_m2)?;
            let moment = group.iter().fold([0.0, 0.0], |m, o| {
                let (a, c) = (f64::from(o.area_board_m2), centroid_xy(o));
                [m[0] + a * c[0], m[1] + a * c[1]]
            });
            let centroid_m = [moment[0] / area_m2, moment[1] / area_m2];
            Some((
                Met {
                    area_m2,
                    centroid_m,
                },
                miss,
            ))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(met, _)| met)
}

/// Whether a mask of `now` other than `joined` (an element of `now`) is
/// `piece` where it was.
fn seen_alone(now: &[DetectedObject], piece: &DetectedObject, joined: &DetectedObject) -> bool {
    now.iter()
        .filter(|o| !std::ptr::eq(*o, joined))
        .any(|o| still_there(o, piece))
}

/// Whether mask `o` is `piece` where it was: the same food, within
/// [`SAME_PLACE_M`], its area within [`SUM_AREA_FRACTION`].
fn still_there(o: &DetectedObject, piece: &DetectedObject) -> bool {
    let area = f64::from(piece.area_board_m2);
    o.food_class() == piece.food_class()
        && distance(centroid_xy(o), centroid_xy(piece)) <= SAME_PLACE_M
        && (f64::from(o.area_board_m2) - area).abs() <= SUM_AREA_FRACTION * area
}

/// One line that splits a joined mask into two pieces' shares: a seam
/// candidate.
#[derive(Debug, Clone, Copy)]
struct SeamLine {
    /// Direction of the line, board frame, rad.
    along_rad: f64,
    /// A point on it, board frame, m.
    point: [f64; 2],
    /// Length of the line inside the mask, m.
    chord_m: f64,
    /// Whether the met (or resting) piece's share lies left of the line.
    met_left: bool,
}

impl SeamLine {
    /// Unit normal pointing to the met piece's side.
    fn met_normal(&self) -> [f64; 2] {
        let d = unit(self.along_rad);
        if self.met_left {
            [-d[1], d[0]]
        } else {
            [d[1], -d[0]]
        }
    }

    /// Whether `xy` lies on the met piece's side.
    fn on_met_side(&self, xy: [f64; 2]) -> bool {
        dot(sub(xy, self.point), self.met_normal()) > 0.0
    }

    /// The line as the seam of `joined`.
    fn seam(&self, food: FoodClass, joined: &DetectedObject) -> Seam {
        Seam {
            food,
            board_xy_m: self.point,
            angle_rad: self.along_rad,
            pair_area_m2: f64::from(joined.area_board_m2),
            pair_centroid_m: centroid_xy(joined),
            pair_axis_rad: f64::from(joined.principal_axis_rad),
        }
    }
}

/// The lines that leave the moved piece's `share` of `poly`'s area on one
/// side and the met piece's on the other, either way round (where
/// each lies now is not known), one every [`SEAM_ANGLE_STEP_RAD`]. Empty
/// for a degenerate outline or share.
fn seam_lines(poly: &[[f64; 2]], share: f64) -> Vec<SeamLine> {
    let total = signed_area(poly).abs();
    if total <= 0.0 || !(0.0..1.0).contains(&share) {
        return Vec::new();
    }
    let steps = (std::f64::consts::PI / SEAM_ANGLE_STEP_RAD).round() as u32;
    (0..steps)
        .map(|k| f64::from(k) * SEAM_ANGLE_STEP_RAD)
        .flat_map(|along| [(along, share, false), (along, 1.0 - share, true)])
        .map(|(along_rad, left_share, met_left)| {
            let point = line_with_share(poly, total, along_rad, left_share);
            SeamLine {
                along_rad,
                point,
                chord_m: chord_length_m(poly, point, unit(along_rad)),
                met_left,
            }
        })
        .collect()
}

/// The seam between two convex pieces pressed together: of the
/// [`seam_lines`], the one with the shortest chord through the mask, its
/// waist. Among chords within [`WAIST_TIE_M`] of the shortest (an outline
/// with no waist: two halves of a round slice pressed into a disc), a
/// piece pushed along `push_dir` met the other head-on, so the line most
/// square to the push with the met piece ahead is taken when one lies
/// within [`HEAD_ON_MAX_RAD`] of square; else one that leaves the met
/// piece's centroid as it was before the push on the met piece's side,
/// the shortest of those (a resting piece did not move).
fn narrowest_seam(
    food: FoodClass,
    joined: &DetectedObject,
    share: f64,
    met_before_xy: [f64; 2],
    push_dir: Option<[f64; 2]>,
) -> Option<Seam> {
    let lines = seam_lines(&object_polygon(joined), share);
    let shortest = lines
        .iter()
        .map(|l| l.chord_m)
        .fold(f64::INFINITY, f64::min);
    let ties: Vec<&SeamLine> = lines
        .iter()
        .filter(|l| l.chord_m <= shortest + WAIST_TIE_M)
        .collect();
    let ahead = |l: &SeamLine, d: [f64; 2]| dot(l.met_normal(), d);
    let head_on = push_dir.and_then(|d| {
        ties.iter()
            .copied()
            .filter(|l| ahead(l, d) >= HEAD_ON_MAX_RAD.cos())
            .max_by(|a, b| ahead(a, d).total_cmp(&ahead(b, d)))
    });
    let line = head_on
        .or_else(|| {
            ties.iter()
                .copied()
                .filter(|l| l.on_met_side(met_before_xy))
                .min_by(|a, b| a.chord_m.total_cmp(&b.chord_m))
        })
        .or_else(|| lines.iter().find(|l| l.chord_m == shortest))?;
    Some(line.seam(food, joined))
}

/// A waistless seam counts as square to the push within this, rad (30
/// degrees): a push slips and turns its piece a little.
const HEAD_ON_MAX_RAD: f64 = std::f64::consts::PI / 6.0;

/// Lines that keep within this share of the best of the resting piece's
/// old outline on its side keep it as well: a piece met by another is
/// nudged a little.
const KEPT_TIE: f64 = 0.05;

/// The seam between a piece carried against one that lay still (a cut's
/// slide pressed a piece of the cut against `resting`): of the
/// [`seam_lines`], those that keep the most of `resting`'s outline as it
/// was on its side (within [`KEPT_TIE`]), the shortest chord of those.
/// The piece at rest is where it was, so its old outline says where the
/// seam runs: the waist alone would split two strips lying side by side
/// across their length, where no waist is.
fn resting_seam(
    food: FoodClass,
    joined: &DetectedObject,
    share: f64,
    resting: &DetectedObject,
) -> Option<Seam> {
    let old = object_polygon(resting);
    let old_m2 = signed_area(&old).abs();
    if old_m2 <= 0.0 {
        return None;
    }
    let lines = seam_lines(&object_polygon(joined), share);
    let kept =
        |l: &SeamLine| signed_area(&clip_half_plane(&old, l.point, l.met_normal())).abs() / old_m2;
    let scored: Vec<(f64, &SeamLine)> = lines.iter().map(|l| (kept(l), l)).collect();
    let most = scored.iter().map(|s| s.0).fold(0.0, f64::max);
    let (_, line) = scored
        .iter()
        .filter(|s| s.0 >= most - KEPT_TIE)
        .min_by(|a, b| a.1.chord_m.total_cmp(&b.1.chord_m))?;
    Some(line.seam(food, joined))
}

/// A point on the line along `along_rad` that leaves `share` of `poly`'s
/// area (`total`) on its left, found by bisection across the outline.
fn line_with_share(poly: &[[f64; 2]], total: f64, along_rad: f64, share: f64) -> [f64; 2] {
    let along = unit(along_rad);
    let left = [-along[1], along[0]];
    let (lo, hi) = poly
        .iter()
        .map(|p| dot(*p, left))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s), hi.max(s))
        });
    let at = |s: f64| [left[0] * s, left[1] * s];
    // The area left of the line at offset `s` shrinks as `s` grows.
    let left_share = |s: f64| signed_area(&clip_half_plane(poly, at(s), left)).abs() / total;
    let (mut a, mut b) = (lo, hi);
    for _ in 0..SEAM_BISECTIONS {
        let mid = 0.5 * (a + b);
        if left_share(mid) > share {
            a = mid;
        } else {
            b = mid;
        }
    }
    at(0.5 * (a + b))
}

/// Length of the line through `point` along unit `along` inside `poly`, m
/// (every inside stretch, for a polygon the line crosses more than twice).
fn chord_length_m(poly: &[[f64; 2]], point: [f64; 2], along: [f64; 2]) -> f64 {
    let normal = [-along[1], along[0]];
    let mut crossings: Vec<f64> = Vec::new();
    for (i, &a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        let (da, db) = (dot(sub(a, point), normal), dot(sub(b, point), normal));
        if (da < 0.0) != (db < 0.0) {
            let t = da / (da - db);
            let x = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            crossings.push(dot(sub(x, point), along));
        }
    }
    crossings.sort_by(f64::total_cmp);
    crossings.chunks_exact(2).map(|c| c[1] - c[0]).sum()
}

/// Where the pieces pushed by `pushes` (planned on `before`, those meant
/// to move their piece at least [`MEANT_TO_MOVE_M`]) lie that are still
/// where they were in `after` (a mask of the same food within
/// [`SAME_PLACE_M`], its area within [`SUM_AREA_FRACTION`]): the push met
/// something that holds them (the target they stick to, a wall) or the
/// mask is part of the piece beside it. Pushing them again the same way
/// would do the same.
pub fn unmoved_pieces(
    before: &Detections,
    after: &Detections,
    pushes: &[PushPlan],
) -> Vec<[f64; 2]> {
    pushes
        .iter()
        .filter(|p| p.object_shift_m >= MEANT_TO_MOVE_M)
        .filter_map(|p| before.objects().get(p.pushed_index))
        .filter(|piece| after.objects().iter().any(|o| still_there(o, piece)))
        .map(centroid_xy)
        .collect()
}

/// Whether `piece` lies at one of `places` (where pieces lay that the loop
/// keeps, such as [`unmoved_pieces`]), within [`SAME_PLACE_M`].
pub fn lies_at(piece: &DetectedObject, places: &[[f64; 2]]) -> bool {
    places
        .iter()
        .any(|&xy| distance(centroid_xy(piece), xy) <= SAME_PLACE_M)
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_2, PI};

    use super::*;
    use crate::planner::cut_plan::{count_of, plan_cut};
    use crate::planner::goals::CutStyle;
    use crate::planner::loop_config::LoopConfig;
    use crate::planner::push_plan::PushReason;
    use crate::planner::seams::{split, with_outline};
    use crate::planner::test_support::{bar, outlined, scene};

    const FOOD: FoodClass = FoodClass::Cucumber;

    /// A push of piece `index` (centroid `from`) along `direction_rad` by
    /// `shift_m`.
    fn push(index: usize, from: [f64; 2], direction_rad: f64, shift_m: f64) -> PushPlan {
        PushPlan {
            reason: PushReason::Neighbour,
            pushed_index: index,
            object_centroid_board_m: from,
            direction_rad,
            deviation_rad: 0.0,
            start_board_m: from,
            end_board_m: from,
            standoff_m: 0.01,
            object_shift_m: shift_m,
            clears: true,
        }
    }

    /// A 4 x 3 cm piece resting at the origin and a 4 x 3 cm piece 10 cm
    /// along +x (index 1), pushed 6 cm towards it.
    fn before() -> Detections {
        scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [0.10, 0.0], 0.0, 0.04, 0.03),
        ])
    }

    fn towards_the_resting_piece() -> [PushPlan; 1] {
        [push(1, [0.10, 0.0], PI, 0.06)]
    }

    /// The pushed piece pressed against the resting one along x = 0.02:
    /// one 8 x 3 cm mask centred at x = 0.02.
    fn pressed_together() -> Detections {
        scene(&[bar(FOOD, [0.02, 0.0], 0.0, 0.08, 0.03)])
    }

    #[test]
    fn a_pushed_piece_pressed_against_a_resting_one_is_split_at_their_seam() {
        let seams = push_merge_seams(
            &before(),
            &pressed_together(),
            FOOD,
            &towards_the_resting_piece(),
            MergeEvidence::Area,
        );
        assert_eq!(seams.len(), 1, "{seams:?}");
        let seam = seams[0];
        // The seam is the resting piece's edge at x = 0.02, square to x.
        assert!((seam.board_xy_m[0] - 0.02).abs() < 1e-6, "{seam:?}");
        assert!(seam.board_xy_m[1].abs() < 1e-9);
        assert!(seam.angle_rad.cos().abs() < 1e-9, "{seam:?}");
        let view = split(&pressed_together(), &seams);
        assert_eq!(count_of(&view.detections, FOOD), 2);
        assert_eq!(view.glued.len(), 1);
    }

    /// A 2 x 3 cm piece resting at the origin and a 6 x 3 cm piece 10 cm
    /// along +x (index 1), and its push 6 cm towards the small one.
    fn small_and_pushed_large() -> (Detections, [PushPlan; 1]) {
        let before = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.02, 0.03),
            bar(FOOD, [0.10, 0.0], 0.0, 0.06, 0.03),
        ]);
        (before, [push(1, [0.10, 0.0], PI, 0.06)])
    }

    #[test]
    fn the_seam_leaves_each_piece_its_own_area() {
        // The large piece pressed against the small one: the seam is at
        // the small one's edge (x = 0.01), not halfway between the
        // centroids.
        let (before, pushes) = small_and_pushed_large();
        let after = scene(&[bar(FOOD, [0.03, 0.0], 0.0, 0.08, 0.03)]);
        let seams = push_merge_seams(&before, &after, FOOD, &pushes, MergeEvidence::Area);
        assert_eq!(seams.len(), 1);
        assert!((seams[0].board_xy_m[0] - 0.01).abs() < 1e-6, "{seams:?}");
    }

    #[test]
    fn a_small_piece_pressed_against_a_large_one_is_found_once_the_count_says_so() {
        // The large piece pressed against the small one, reading only 13 %
        // larger than itself alone (they hide 15 % of their sum): too
        // little for the area alone to say two, enough once the count says
        // some mask holds two.
        let (before, pushes) = small_and_pushed_large();
        let after = scene(&[bar(FOOD, [0.024, 0.0], 0.0, 0.068, 0.03)]);
        assert!(push_merge_seams(&before, &after, FOOD, &pushes, MergeEvidence::Area).is_empty());
        let seams = push_merge_seams(&before, &after, FOOD, &pushes, MergeEvidence::CountShort);
        assert_eq!(seams.len(), 1, "{seams:?}");
        // The small piece's share of the mask (a quarter) on its side.
        assert!((seams[0].board_xy_m[0] - 0.007).abs() < 1e-3, "{seams:?}");
        // The pushed piece seen alone, moved and no larger, is no merge.
        let apart = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.02, 0.03),
            bar(FOOD, [0.04, 0.0], 0.0, 0.06, 0.03),
        ]);
        assert!(
            push_merge_seams(&before, &apart, FOOD, &pushes, MergeEvidence::CountShort).is_empty()
        );
    }

    #[test]
    fn a_pushed_piece_that_met_two_is_parted_from_both() {
        // Two 2 x 3 cm pieces side by side along x (from -4 to 0 cm) and
        // a 6 x 3 cm piece pushed 7 cm against them: one 10 x 3 cm mask,
        // two pieces fewer. The seam parts the pushed piece from both, at
        // x = 0 (its share of the sum: 18 of 30 cm^2), not from one of
        // them (24 cm^2 would put it inside the pair, at x = -0.015).
        let before = scene(&[
            bar(FOOD, [-0.03, 0.0], 0.0, 0.02, 0.03),
            bar(FOOD, [-0.01, 0.0], 0.0, 0.02, 0.03),
            bar(FOOD, [0.10, 0.0], 0.0, 0.06, 0.03),
        ]);
        let after = scene(&[bar(FOOD, [0.01, 0.0], 0.0, 0.10, 0.03)]);
        let pushes = [push(2, [0.10, 0.0], PI, 0.07)];
        let seams = push_merge_seams(&before, &after, FOOD, &pushes, MergeEvidence::Area);
        assert_eq!(seams.len(), 1, "{seams:?}");
        assert!(seams[0].board_xy_m[0].abs() < 1e-3, "{seams:?}");
        // The two it met stay one mask, which the pair rule then splits.
        let parted = split(&after, &seams).detections;
        let pair = pair_merge_seams(&before, &parted, FOOD);
        assert_eq!(pair.len(), 1, "{pair:?}");
        assert!((pair[0].board_xy_m[0] + 0.02).abs() < 1e-3, "{pair:?}");
        assert_eq!(count_of(&split(&parted, &pair).detections, FOOD), 3);
    }

    #[test]
    fn a_piece_shoved_along_ahead_of_the_pushed_one_is_found_too() {
        // The pushed piece (index 1, at x = -0.16) meets the one at
        // x = -0.10 and shoves it on: both end up as one mask around
        // x = -0.05, away from where the met piece was.
        let before = scene(&[
            bar(FOOD, [-0.10, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [-0.16, 0.0], 0.0, 0.04, 0.03),
        ]);
        let after = scene(&[bar(FOOD, [-0.05, 0.0], 0.0, 0.08, 0.03)]);
        let seams = push_merge_seams(
            &before,
            &after,
            FOOD,
            &[push(1, [-0.16, 0.0], 0.0, 0.09)],
            MergeEvidence::Area,
        );
        assert_eq!(seams.len(), 1, "{seams:?}");
        assert!((seams[0].board_xy_m[0] + 0.05).abs() < 1e-6, "{seams:?}");
        assert_eq!(count_of(&split(&after, &seams).detections, FOOD), 2);
    }

    #[test]
    fn a_glancing_push_is_split_at_the_waist_along_the_push() {
        // The pushed piece slid along the resting one's side: they touch
        // along y = 0 for 2 cm, offset by half a piece along the push (+x).
        // The seam is that contact, parallel to the push, not square to it.
        let resting = bar(FOOD, [0.0, -0.015], 0.0, 0.04, 0.03);
        let before = scene(&[resting, bar(FOOD, [-0.10, 0.015], 0.0, 0.04, 0.03)]);
        let outline = [
            [-0.02, -0.03],
            [0.02, -0.03],
            [0.02, 0.0],
            [0.04, 0.0],
            [0.04, 0.03],
            [0.0, 0.03],
            [0.0, 0.0],
            [-0.02, 0.0],
        ];
        let after = scene(&[with_outline(&resting, &outline, 24e-4)]);
        let seams = push_merge_seams(
            &before,
            &after,
            FOOD,
            &[push(1, [-0.10, 0.015], 0.0, 0.12)],
            MergeEvidence::Area,
        );
        assert_eq!(seams.len(), 1, "{seams:?}");
        let seam = seams[0];
        // Within a step of the contact's direction, through the contact.
        assert!(seam.angle_rad.sin().abs() < 0.1, "{seam:?}");
        assert!(seam.board_xy_m[1].abs() < 0.002, "{seam:?}");
        let view = split(&after, &seams).detections;
        assert_eq!(count_of(&view, FOOD), 2);
        for piece in view.objects() {
            assert!((piece.area_board_m2 - 12e-4).abs() < 0.5e-4, "{piece:?}");
        }
    }

    #[test]
    fn two_halves_of_a_slice_pushed_into_a_disc_are_split_square_to_the_push() {
        // A 5 cm slice's halves: one resting right of x = 0, the other 6
        // cm to the left, pushed 6 cm along +x against it. The camera sees
        // the whole disc again, which has no waist.
        let r = 0.025;
        let arc = |c: [f64; 2], from_rad: f64| -> Vec<[f64; 2]> {
            (0..=16)
                .map(|k| from_rad + std::f64::consts::PI * f64::from(k) / 16.0)
                .map(|a| [c[0] + r * a.cos(), c[1] + r * a.sin()])
                .collect()
        };
        let resting = outlined(FOOD, &arc([0.0, 0.0], -FRAC_PI_2));
        let pushed = outlined(FOOD, &arc([-0.06, 0.0], FRAC_PI_2));
        let before = scene(&[pushed, resting]);
        let disc: Vec<[f64; 2]> = (0..32)
            .map(|k| std::f64::consts::TAU * f64::from(k) / 32.0)
            .map(|a| [r * a.cos(), r * a.sin()])
            .collect();
        let after = scene(&[outlined(FOOD, &disc)]);
        let from = centroid_xy(&before.objects()[0]);
        let seams = push_merge_seams(
            &before,
            &after,
            FOOD,
            &[push(0, from, 0.0, 0.06)],
            MergeEvidence::Area,
        );
        assert_eq!(seams.len(), 1, "{seams:?}");
        let seam = seams[0];
        assert!(seam.angle_rad.cos().abs() < 0.1, "{seam:?}");
        assert!(seam.board_xy_m[0].abs() < 0.002, "{seam:?}");
    }

    #[test]
    fn a_piece_still_where_it_was_after_its_push_did_not_move() {
        let pushes = towards_the_resting_piece();
        let held = before();
        let unmoved = unmoved_pieces(&before(), &held, &pushes);
        assert_eq!(unmoved.len(), 1);
        assert!(distance(unmoved[0], [0.10, 0.0]) < 1e-6, "{unmoved:?}");
        assert!(lies_at(&held.objects()[1], &unmoved));
        assert!(!lies_at(&held.objects()[0], &unmoved));
        let moved = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [0.05, 0.0], 0.0, 0.04, 0.03),
        ]);
        assert!(unmoved_pieces(&before(), &moved, &pushes).is_empty());
        // A mask of another size where the piece was is something else.
        let other = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [0.10, 0.0], 0.0, 0.08, 0.03),
        ]);
        assert!(unmoved_pieces(&before(), &other, &pushes).is_empty());
    }

    #[test]
    fn masks_that_are_no_merge_give_no_seam() {
        let pushes = towards_the_resting_piece();
        // The push moved the piece without meeting anything.
        let apart = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [0.05, 0.0], 0.0, 0.04, 0.03),
        ]);
        assert!(push_merge_seams(&before(), &apart, FOOD, &pushes, MergeEvidence::Area).is_empty());
        // Nothing was pushed: a large mask is not explained by a push.
        assert!(
            push_merge_seams(
                &before(),
                &pressed_together(),
                FOOD,
                &[],
                MergeEvidence::Area
            )
            .is_empty()
        );
        // A mask far larger than the two pieces is not them.
        let huge = scene(&[bar(FOOD, [0.03, 0.0], 0.0, 0.14, 0.03)]);
        assert!(push_merge_seams(&before(), &huge, FOOD, &pushes, MergeEvidence::Area).is_empty());
        // The resting piece still seen on its own was not met.
        let beside = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [0.04, 0.0], 0.0, 0.08, 0.03),
        ]);
        assert!(
            push_merge_seams(&before(), &beside, FOOD, &pushes, MergeEvidence::Area).is_empty()
        );
        // Another food's masks are not looked at.
        assert!(
            push_merge_seams(
                &before(),
                &pressed_together(),
                FoodClass::Apple,
                &pushes,
                MergeEvidence::Area
            )
            .is_empty()
        );
    }

    /// What a cut's look shows, and whether a seam should come of it.
    struct CutMergeRow {
        situation: &'static str,
        after: Vec<DetectedObject>,
        /// Where the seam should cross the x axis (square to it), if any.
        seam_x_m: Option<f64>,
    }

    /// A 6 x 3 cm cucumber piece at the origin, cut square across its
    /// middle (even), and a 3 x 3 cm neighbour centred 5 cm along +x.
    fn cut_scene() -> (Detections, CutPlan) {
        planned(
            &[
                bar(FOOD, [0.0, 0.0], 0.0, 0.06, 0.03),
                bar(FOOD, [0.05, 0.0], 0.0, 0.03, 0.03),
            ],
            CutStyle::Even,
        )
    }

    /// `pieces` and the cut planned on them in `style`, on the first.
    fn planned(pieces: &[DetectedObject], style: CutStyle) -> (Detections, CutPlan) {
        let before = scene(pieces);
        let plan = plan_cut(&before, FOOD, style, &LoopConfig::default()).expect("the cut plans");
        assert_eq!(plan.target_index, 0);
        (before, plan)
    }

    #[test]
    fn a_cut_piece_carried_against_a_neighbour_is_split_from_it() {
        let left_half = bar(FOOD, [-0.015, 0.0], 0.0, 0.03, 0.03);
        let rows = [
            CutMergeRow {
                situation: "the right half slid against the neighbour: one 6 cm mask \
                            from x = 0.005 to 0.065, split at the neighbour's edge",
                after: vec![left_half, bar(FOOD, [0.035, 0.0], 0.0, 0.06, 0.03)],
                seam_x_m: Some(0.035),
            },
            CutMergeRow {
                situation: "the whole piece slid against the neighbour, uncut: \
                            no half is seen alone",
                after: vec![bar(FOOD, [0.02, 0.0], 0.0, 0.09, 0.03)],
                seam_x_m: None,
            },
            CutMergeRow {
                situation: "no half is seen alone near the cut: nothing says the \
                            target split",
                after: vec![
                    bar(FOOD, [-0.15, 0.0], 0.0, 0.03, 0.03),
                    bar(FOOD, [0.035, 0.0], 0.0, 0.06, 0.03),
                ],
                seam_x_m: None,
            },
            CutMergeRow {
                situation: "a half and the neighbour's mask grown by far more than \
                            a half: not a half against it",
                after: vec![left_half, bar(FOOD, [0.05, 0.0], 0.0, 0.10, 0.03)],
                seam_x_m: None,
            },
            CutMergeRow {
                situation: "the two halves lie apart and the neighbour where it \
                            was: nothing merged",
                after: vec![
                    left_half,
                    bar(FOOD, [0.015, 0.0], 0.0, 0.03, 0.03),
                    bar(FOOD, [0.05, 0.0], 0.0, 0.03, 0.03),
                ],
                seam_x_m: None,
            },
        ];
        let (before, plan) = cut_scene();
        for row in rows {
            let after = scene(&row.after);
            let seam = cut_merge_seam(&before, &after, &plan);
            match (row.seam_x_m, seam) {
                (None, None) => {}
                (Some(x), Some(seam)) => {
                    assert!(
                        (seam.board_xy_m[0] - x).abs() < 1e-3 && seam.angle_rad.cos().abs() < 1e-6,
                        "{}: {seam:?}",
                        row.situation
                    );
                    let view = split(&after, &[seam]);
                    assert_eq!(count_of(&view.detections, FOOD), 3, "{}", row.situation);
                    assert_eq!(view.glued.len(), 1, "{}", row.situation);
                }
                (expected, got) => panic!("{}: expected {expected:?}, got {got:?}", row.situation),
            }
        }
    }

    #[test]
    fn a_strip_carried_against_the_strip_beside_it_is_split_along_them() {
        // A cucumber's two halves, 15 x 2.2 cm, lying along x 0.8 cm
        // apart; the upper one is cut along its length (y = 0.03) and the
        // slide carries its lower strip against the other half.
        let (before, plan) = planned(
            &[
                bar(FOOD, [0.0, 0.03], 0.0, 0.15, 0.022),
                bar(FOOD, [0.0, 0.0], 0.0, 0.149, 0.022),
            ],
            CutStyle::Long,
        );
        let after = scene(&[
            bar(FOOD, [0.0, 0.0355], 0.0, 0.15, 0.011),
            // The other half and the carried strip, y = -0.011 to 0.022.
            bar(FOOD, [0.0, 0.0055], 0.0, 0.15, 0.033),
        ]);
        let seam = cut_merge_seam(&before, &after, &plan).expect("a seam");
        // Along the strips where they meet, not across them at a waist
        // (a rectangle has none).
        assert!(seam.angle_rad.sin().abs() < 1e-6, "{seam:?}");
        assert!((seam.board_xy_m[1] - 0.011).abs() < 1e-3, "{seam:?}");
        let view = split(&after, &[seam]);
        assert_eq!(count_of(&view.detections, FOOD), 3);
    }

    #[test]
    fn another_food_beside_the_cut_is_not_merged_with_it() {
        let (mut before, plan) = cut_scene();
        let other = bar(FoodClass::Apple, [0.05, 0.0], 0.0, 0.03, 0.03);
        before = scene(&[before.objects()[0], other]);
        let after = scene(&[
            bar(FOOD, [-0.015, 0.0], 0.0, 0.03, 0.03),
            bar(FoodClass::Apple, [0.035, 0.0], 0.0, 0.06, 0.03),
        ]);
        assert!(cut_merge_seam(&before, &after, &plan).is_none());
    }

    #[test]
    fn two_pieces_pressed_together_by_something_else_are_split_apart() {
        // A 4 x 3 cm piece at the origin and another 4 x 3 cm piece at
        // x = 0.07; rows: what the camera shows after a push of neither.
        let before = scene(&[
            bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
            bar(FOOD, [0.07, 0.0], 0.0, 0.04, 0.03),
        ]);
        let rows: [(&str, Vec<DetectedObject>, Option<f64>); 7] = [
            (
                "the first shoved against the second: one 8 cm mask from \
                 x = 0.01 to 0.09, split where they meet",
                vec![bar(FOOD, [0.05, 0.0], 0.0, 0.08, 0.03)],
                Some(0.05),
            ),
            (
                "pressed together, a third smaller than the two apart (tall \
                 pieces hide the sides they press): still the two",
                vec![bar(FOOD, [0.05, 0.0], 0.0, 0.08, 0.02)],
                Some(0.05),
            ),
            (
                "half the two's area: not them",
                vec![bar(FOOD, [0.05, 0.0], 0.0, 0.08, 0.015)],
                None,
            ),
            (
                "one piece's mask and the other gone: no pair",
                vec![bar(FOOD, [0.07, 0.0], 0.0, 0.04, 0.03)],
                None,
            ),
            (
                "a mask far larger than the two: not them",
                vec![bar(FOOD, [0.05, 0.0], 0.0, 0.14, 0.03)],
                None,
            ),
            (
                "the first still seen on its own: the second grew, no pair",
                vec![
                    bar(FOOD, [0.0, 0.0], 0.0, 0.04, 0.03),
                    bar(FOOD, [0.07, 0.0], 0.0, 0.08, 0.03),
                ],
                None,
            ),
            (
                "a mask of the pair's area far from where both lay",
                vec![bar(FOOD, [0.0, 0.2], 0.0, 0.08, 0.03)],
                None,
            ),
        ];
        for (situation, after, seam_x_m) in rows {
            let after = scene(&after);
            let seams = pair_merge_seams(&before, &after, FOOD);
            match seam_x_m {
                None => assert!(seams.is_empty(), "{situation}: {seams:?}"),
                Some(x) => {
                    assert_eq!(seams.len(), 1, "{situation}: {seams:?}");
                    let seam = seams[0];
                    assert!(
                        (seam.board_xy_m[0] - x).abs() < 1e-3 && seam.angle_rad.cos().abs() < 1e-6,
                        "{situation}: {seam:?}"
                    );
                    let view = split(&after, &seams);
                    assert_eq!(count_of(&view.detections, FOOD), 2, "{situation}");
                }
            }
        }
        // Another food's masks are not looked at.
        let joined = scene(&[bar(FOOD, [0.05, 0.0], 0.0, 0.08, 0.03)]);
        assert!(pair_merge_seams(&before, &joined, FoodClass::Apple).is_empty());
    }
}
