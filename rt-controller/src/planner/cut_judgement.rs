//! What a cut did, judged from the pictures after it: did it split its
//! piece, did the piece roll from under the blade, or are its pieces held
//! together where the camera reads them as one.
//!
//! The loop never sees the plant's truth, only the masks and the robot's
//! record of the cut (the blade reached the board, or not). These rules turn
//! those into a verdict; [`super::chop_loop`] acts on it.
//!
//! **Can the piece roll?** ([`rolls_possible`]) A whole round fruit (its
//! outline fills at least [`ROUND_FILL`] of the circle on its longest
//! diameter) can roll under any blade; long produce only under a lengthwise
//! cut, where the blade presses along its round side (the paper's failure).
//! A cut fruit lies on its flat face, and across a cucumber or carrot
//! nothing rolls.
//!
//! **Right after a cut that reached the board** ([`judge_cut`]): more
//! pieces of the food than before means the cut split its piece. Otherwise,
//! where the piece can roll, it rolled away when no centroid of the food
//! lies within [`ROLL_CENTROID_FACTOR`] times
//! [`LoopConfig::roll_tolerance_m`] of the cut point, or when the nearest
//! one lies more than half the tolerance from it and no outline of the food
//! passes within half the tolerance of the seam (the cut point, or the end
//! of the blade's slide when the nearest piece sits nearer that:
//! [`seam_after`]), unless the pieces by the cut (outline within twice the
//! tolerance of the cut point or the slide's end) are there but none has
//! the target's area ([`WHOLE_AREA_RATIO`]). A roll is not counted and the
//! cut is planned again. Anything else is taken for pieces held together:
//! the cut counts, and the loop's disturbs try to part them. Why: stuck
//! halves keep the cut inside their outline, or within vision's 5 mm error
//! of it, and a pair that slid with the blade stays within the slide; a
//! rolled piece has moved at least clear of the blade. Pieces the camera
//! merges with others have their centroid well off the cut, so the outline
//! decides, and the centroid only with the wide tolerance. And a piece that
//! rolls stays whole: beside the line it reads with the target's area. A
//! piece by the cut with another area is a part of the target (its other
//! part merged with a neighbour in the picture, or missed) or the target's
//! parts merged with a neighbour: the cut split it. Where nothing of the
//! food is by the cut, the target rolled further, or out of view.
//!
//! **Beside or across the line** ([`lay_beside_line`]): on the first look
//! after a cut counted that way, it is noted whether the piece lay beside
//! the cut's line rather than across it: after a cut of a whole round fruit
//! or of any long produce (a short round of it lies with its axis across
//! its outline, so its even cut runs along that axis and can roll it). The
//! blade reached the board, so a piece that rolled from under it lies
//! beside the line, whole; glued halves
//! lie across the line (through the cut point, or through the end of the
//! blade's slide when they slid with it) with at least
//! [`STRADDLE_MIN_SHARE`] of their area on each side. Beside: one piece of
//! the food lies within twice the tolerance of either point, alone, not
//! across the line through either, with the target's area (within
//! [`WHOLE_AREA_RATIO`]); a half pushed against a neighbour has neither.
//! Alone, since each part of a split lies by the line: a second piece
//! there is the cut's other part, and the one with the target's area a
//! part merged with a neighbour in the picture. It is judged on the first
//! look, not later, because a disturb can turn a whole piece that lay
//! beside the line across it.
//!
//! **When the disturbs are spent** ([`judge_after_disturbs`]) and the pieces
//! still read as one: without [`LoopConfig::trust_cut_record`] the goal is
//! unreachable (the paper's behaviour). With it, a piece that lay beside the
//! line rolled from under the blade a little: the cut split nothing, and is
//! planned again. Otherwise the cut counts by the robot's record, and its
//! line is kept as a seam that splits the mask ([`super::seams`]): the blade
//! reached the board through a piece that did not roll away. From then on
//! the count is never below the start plus the cuts counted
//! ([`count_with_record`]): pieces do not merge on a board, the camera
//! merges touching ones.
//!
//! **A disturb that meets a whole piece** ([`disturb_met_whole_piece`]): a
//! disturb that stops on the reflex, after a cut that could roll its piece,
//! met a whole piece where the cut should be: the cut did not split it.
//! Across a piece nothing rolls, so there the blade met one of the pieces
//! beside the seam and the disturbs go on.

use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections, SkillFailure, SkillState};

use super::cut_plan::{CutPlan, count_of};
use super::geometry::{
    centroid_xy, clip_half_plane, distance, dot, near_outline, object_polygon, signed_area, sub,
    unit,
};
use super::goals::CutStyle;
#[cfg(doc)]
use super::loop_config::LoopConfig;
use super::seams::Seam;
use crate::executor::SkillResult;

/// Whether a cut of `food` in `style` can roll the piece from under the
/// blade: a whole round fruit (`round`: its outline fills most of the
/// circle on its longest diameter) under any blade, long produce only
/// lengthwise, where the blade presses along its round side (the paper's
/// failure). A cut fruit lies on its flat face, and across a cucumber or
/// carrot nothing rolls: a cut there that left no more pieces in view left
/// them together, however they moved, unless its piece lies whole beside
/// the line once the disturbs are spent ([`lay_beside_line`]: the style is
/// judged on the mask's axes, which a short round has the other way about).
pub fn rolls_possible(food: FoodClass, style: CutStyle, round: bool) -> bool {
    match food {
        FoodClass::Apple => round,
        _ => style == CutStyle::Long,
    }
}

/// A whole round fruit seen from above fills at least this fraction of the
/// circle on its longest diameter (a half fills 0.5, a quarter less).
pub const ROUND_FILL: f64 = 0.75;

/// Whether `object`'s outline is round: see [`ROUND_FILL`].
pub fn is_round(object: &DetectedObject) -> bool {
    let d = f64::from(object.longest_diameter_m());
    d > 0.0 && f64::from(object.area_board_m2) >= ROUND_FILL * std::f64::consts::FRAC_PI_4 * d * d
}

/// After a cut, a target whose nearest centroid lies more than this many
/// [`LoopConfig::roll_tolerance_m`] from the cut point has rolled away even
/// when its outline still reaches the end of the blade's slide: a stuck
/// pair that slid with the blade stays within the slide (2 cm).
pub const ROLL_CENTROID_FACTOR: f64 = 2.5;

/// Smallest share of a piece's area on either side of a cut line for the
/// line to count as running through it.
pub const STRADDLE_MIN_SHARE: f64 = 0.2;

/// Largest ratio between the target's mask area before a cut and a piece's
/// after it (either way) for the piece to be the target, whole.
pub const WHOLE_AREA_RATIO: f64 = 1.3;

/// Distance from `xy` to the nearest centroid of a piece of `food`.
pub fn nearest_of(detections: &Detections, food: FoodClass, xy: [f64; 2]) -> Option<f64> {
    detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .map(|o| distance(centroid_xy(o), xy))
        .min_by(f64::total_cmp)
}

/// Where the seam of a cut's pieces is now, if they are still together:
/// the cut point, or the cut point moved by the blade's slide when the
/// nearest piece of the food sits nearer the target's centroid so moved
/// (the stuck pair slid with the blade).
pub fn seam_after(plan: &CutPlan, detections: &Detections, food: FoodClass) -> [f64; 2] {
    let stayed = nearest_of(detections, food, plan.target_board_xy_m);
    let slid = nearest_of(detections, food, plan.swept_target_board_xy_m());
    match (stayed, slid) {
        (Some(c), Some(s)) if s < c => plan.swept_board_xy_m(),
        _ => plan.cut_board_xy_m,
    }
}

/// Whether some piece of `food` covers the point `xy`: its outline contains
/// it or passes within `tolerance_m` of it. Pieces stuck together after a
/// cut still cover the cut point (it is on their seam, which the outline of
/// the larger half may leave just outside); a piece that rolled off the
/// blade's line no longer does.
fn covered(detections: &Detections, food: FoodClass, xy: [f64; 2], tolerance_m: f64) -> bool {
    detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .any(|o| {
            let poly = object_polygon(o);
            near_outline(xy, &poly, tolerance_m)
        })
}

/// What the first look after a cut that reached the board says about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AfterCut {
    /// More pieces of the food than before: the cut split its piece.
    Split,
    /// No more pieces, and the piece did not roll (or cannot): its pieces
    /// are taken to be held together. The cut counts; the disturbs part
    /// them.
    HeldTogether,
    /// No more pieces, and the target moved off the cut: it rolled away.
    /// Not counted; planned again.
    RolledAway {
        /// Distance from the seam ([`seam_after`]) to the nearest centroid
        /// of the food, m (none left: absent).
        nearest_m: Option<f64>,
    },
}

/// Judges a cut of `food` that reached the board, on `after` (the first
/// look after it): `count_before` pieces of the food were seen before it,
/// `round` says whether its target was a whole round fruit ([`is_round`]).
/// See the module doc for the rule.
pub fn judge_cut(
    after: &Detections,
    food: FoodClass,
    count_before: u32,
    plan: &CutPlan,
    round: bool,
    roll_tolerance_m: f64,
) -> AfterCut {
    if count_of(after, food) > count_before {
        return AfterCut::Split;
    }
    // Pieces that stayed stuck slid with the blade: their seam is where
    // the slide ended, not where the cut went down.
    let seam = seam_after(plan, after, food);
    let nearest = nearest_of(after, food, seam);
    // The outline decides, and the centroid only with a wide tolerance:
    // pieces the camera merges with others have their centroid well off the
    // cut. A whole piece that still covers the cut is found by the disturb
    // (it meets the piece).
    let from_cut = nearest_of(after, food, plan.target_board_xy_m);
    // A centroid still where the target's was (within half the tolerance)
    // has not rolled, whatever its outline: a roll moves the piece at least a
    // centimetre sideways.
    let moved = from_cut.is_none_or(|d| {
        d > ROLL_CENTROID_FACTOR * roll_tolerance_m
            || (d > 0.5 * roll_tolerance_m && !covered(after, food, seam, 0.5 * roll_tolerance_m))
    });
    let reach_m = 2.0 * roll_tolerance_m;
    // A rolled piece is whole: pieces by the cut with none of the target's
    // area are its parts, one of them hidden in the picture.
    let by_cut = near_cut(after, food, plan, reach_m);
    let parts_by_cut = !by_cut.is_empty() && !by_cut.iter().any(|&(_, a)| has_target_area(a, plan));
    if moved && !parts_by_cut && rolls_possible(food, plan.style, round) {
        AfterCut::RolledAway { nearest_m: nearest }
    } else {
        AfterCut::HeldTogether
    }
}

/// Whether the target of `cut` rolled clear of it, judged on `detections`,
/// the first look after it: one piece of `food` alone lies within `reach_m`
/// of the cut point or of the end of the blade's slide, not across the
/// line through either (less than [`STRADDLE_MIN_SHARE`] of its area on a
/// side), with the target's area (within [`WHOLE_AREA_RATIO`]). The blade
/// reached the board, so a piece that rolled from under it lies beside the
/// line, whole and alone; glued halves lie across it; the parts of a split
/// both lie by it, and a half that merged in the picture with a neighbour
/// has neither the area nor the place, and keeps the record.
fn rolled_clear_of_cut(
    detections: &Detections,
    food: FoodClass,
    plan: &CutPlan,
    reach_m: f64,
) -> bool {
    let points = [plan.cut_board_xy_m, plan.swept_board_xy_m()];
    let normal = unit(plan.angle_rad + std::f64::consts::FRAC_PI_2);
    let near = near_cut(detections, food, plan, reach_m);
    let across = near.iter().any(|(poly, _)| {
        let total = signed_area(poly).abs();
        points.iter().any(|&xy| {
            let one_side = signed_area(&clip_half_plane(poly, xy, normal)).abs() / total;
            one_side.min(1.0 - one_side) >= STRADDLE_MIN_SHARE
        })
    });
    !across && near.len() == 1 && has_target_area(near[0].1, plan)
}

/// The outlines of `food` on `detections` that pass within `reach_m` of
/// `plan`'s cut point or the end of its slide, with their areas (m^2).
fn near_cut(
    detections: &Detections,
    food: FoodClass,
    plan: &CutPlan,
    reach_m: f64,
) -> Vec<(Vec<[f64; 2]>, f64)> {
    let points = [plan.cut_board_xy_m, plan.swept_board_xy_m()];
    detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .map(|o| (object_polygon(o), f64::from(o.area_board_m2)))
        .filter(|(poly, _)| poly.len() >= 3 && signed_area(poly).abs() > 0.0)
        .filter(|(poly, _)| points.iter().any(|&xy| near_outline(xy, poly, reach_m)))
        .collect()
}

/// Whether a piece of `area_m2` has the area of `plan`'s target, within
/// [`WHOLE_AREA_RATIO`] either way: the target, whole.
fn has_target_area(area_m2: f64, plan: &CutPlan) -> bool {
    area_m2 > 0.0
        && plan.target_area_m2 > 0.0
        && (area_m2 / plan.target_area_m2).max(plan.target_area_m2 / area_m2) <= WHOLE_AREA_RATIO
}

/// Whether the piece of `food` that `cut` went into lay beside the cut's
/// line, not across it, on `first_look` (the first observation after the
/// cut), with pieces within twice `roll_tolerance_m` of the cut taken as
/// near: only where the piece could leave the blade (`round`: its target
/// was a whole round fruit). That is every cut of long produce, not only
/// those [`rolls_possible`] allows: the style is judged on the mask's axes,
/// and a short round lies with its axis across its outline, so its even cut
/// runs along that axis and can roll it. See the module doc.
pub fn lay_beside_line(
    first_look: &Detections,
    food: FoodClass,
    cut: &CutPlan,
    round: bool,
    roll_tolerance_m: f64,
) -> bool {
    let reach_m = 2.0 * roll_tolerance_m;
    let beside = rolled_clear_of_cut(first_look, food, cut, reach_m);
    // A cut fruit lies on its flat face; long produce can roll whatever
    // the style says (a part of the target by the line, which says the cut
    // split it, is already ruled out: the piece lies there alone).
    beside && (rolls_possible(food, cut.style, round) || food != FoodClass::Apple)
}

/// What to believe about the last cut once the disturbs are spent and its
/// pieces still read as one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AfterDisturbs {
    /// The camera is believed (the record is not trusted): the pieces are
    /// stuck for good, the goal is unreachable.
    Stuck,
    /// The cut counts by the robot's record; its line is kept as a seam.
    CountByRecord,
    /// The piece lay beside the cut's line: it rolled from under the blade
    /// a little and the cut split nothing. Not counted, planned again.
    Rolled,
}

/// The verdict once the disturbs are spent: `trust_cut_record` is
/// [`LoopConfig::trust_cut_record`], `beside_line` what
/// [`lay_beside_line`] said on the first look after the cut.
pub fn judge_after_disturbs(trust_cut_record: bool, beside_line: bool) -> AfterDisturbs {
    if !trust_cut_record {
        AfterDisturbs::Stuck
    } else if !beside_line {
        AfterDisturbs::CountByRecord
    } else {
        AfterDisturbs::Rolled
    }
}

/// Whether a disturb at the last cut (a cut of `food` in `style`, `round`
/// as for [`rolls_possible`]) that ended in `result` met a whole piece
/// where the cut should be: it stopped on the reflex, and the cut could
/// roll its piece. Across a piece nothing rolls, so there the blade met one
/// of the pieces beside the seam.
pub fn disturb_met_whole_piece(
    result: &SkillResult,
    food: FoodClass,
    style: CutStyle,
    round: bool,
) -> bool {
    result.state == SkillState::Failed
        && result.failure == SkillFailure::Reflex
        && rolls_possible(food, style, round)
}

/// The count of a food the loop believes: what is `observed`, and with the
/// record trusted never below `start` plus the `cuts_counted` (pieces do not
/// merge on a board; the camera merges touching ones).
pub fn count_with_record(
    observed: u32,
    start: u32,
    cuts_counted: u32,
    trust_cut_record: bool,
) -> u32 {
    let floor = if trust_cut_record {
        start + cuts_counted
    } else {
        0
    };
    observed.max(floor)
}

/// The seam to keep when `cut` counts by the record: at [`seam_after`] on
/// `view`, along the cut, on the mask of `food` within `tolerance_m`, turned
/// as far as that mask turned since the cut was planned ([`Seam::on`],
/// keeping the cut line's offset from the target's centroid); `None` when
/// no mask lies there (only the count is kept).
pub fn record_seam(
    view: &Detections,
    food: FoodClass,
    cut: &CutPlan,
    tolerance_m: f64,
) -> Option<Seam> {
    let normal = unit(cut.angle_rad + std::f64::consts::FRAC_PI_2);
    let offset_m = dot(normal, sub(cut.cut_board_xy_m, cut.target_board_xy_m));
    Seam::on(
        view,
        food,
        seam_after(cut, view, food),
        cut.angle_rad,
        tolerance_m,
        (cut.target_axis_rad, offset_m),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::cut_plan::plan_cut;
    use crate::planner::loop_config::LoopConfig;
    use crate::planner::test_support::{bar, outlined, scene, skill_result};
    use robochop_shared::messages::SkillKind;

    /// The default roll tolerance, m (half: 6 mm, 2.5 times: 30 mm).
    const TOL: f64 = 0.012;
    /// Where the test's target lies: off the board's centre, so the blade's
    /// slide has a direction (towards the centre: -y for a cut along x).
    const AT: [f64; 2] = [0.05, 0.05];

    /// A whole carrot 12 x 2.5 cm along x at `c`.
    fn carrot(c: [f64; 2]) -> DetectedObject {
        bar(FoodClass::Carrot, c, 0.0, 0.12, 0.025)
    }

    /// Half of that carrot, lengthwise, centred at `c`.
    fn half_carrot(c: [f64; 2]) -> DetectedObject {
        bar(FoodClass::Carrot, c, 0.0, 0.12, 0.0125)
    }

    /// A short round of cucumber (1.9 cm long, 4.1 cm across) lying on its
    /// side at `c`: its mask is longest across its axis (the axis runs
    /// along y), so its even cut runs along the axis.
    fn short_round(c: [f64; 2]) -> DetectedObject {
        bar(FoodClass::Cucumber, c, 0.0, 0.041, 0.019)
    }

    /// A whole apple (7 cm, round by [`is_round`]) at `c`.
    fn apple(c: [f64; 2]) -> DetectedObject {
        bar(FoodClass::Apple, c, 0.0, 0.07, 0.07)
    }

    /// Half an apple (7 x 3.5 cm, not round) at `c`.
    fn half_apple(c: [f64; 2]) -> DetectedObject {
        bar(FoodClass::Apple, c, 0.0, 0.07, 0.035)
    }

    fn up(dy: f64) -> [f64; 2] {
        [AT[0], AT[1] + dy]
    }

    /// The cut planned on `target` alone, and whether the target is round.
    fn cut_on(target: DetectedObject, style: CutStyle) -> (FoodClass, CutPlan, bool) {
        let food = target.food_class().expect("a food");
        let plan = plan_cut(&scene(&[target]), food, style, &LoopConfig::default())
            .expect("the cut plans");
        (food, plan, is_round(&target))
    }

    /// The verdict's kind, for the tables.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    enum Kind {
        Split,
        Held,
        Rolled,
    }

    struct CutRow {
        situation: &'static str,
        target: DetectedObject,
        style: CutStyle,
        after: Vec<DetectedObject>,
        /// Pieces of the food seen before the cut.
        seen_before: u32,
        expected: Kind,
    }

    #[test]
    fn the_first_look_after_a_cut_judges_it() {
        let rows = [
            CutRow {
                situation: "two halves seen apart: split",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![half_carrot(up(0.008)), half_carrot(up(-0.008))],
                seen_before: 1,
                expected: Kind::Split,
            },
            CutRow {
                situation: "one piece still on the cut: halves held together",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![carrot(AT)],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "lengthwise carrot 5 cm off the cut: rolled away",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![carrot(up(0.05))],
                seen_before: 1,
                expected: Kind::Rolled,
            },
            CutRow {
                situation: "nothing of the food left in view: rolled away",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![apple([-0.1, -0.1])],
                seen_before: 1,
                expected: Kind::Rolled,
            },
            CutRow {
                situation: "carrot cut across, 5 cm off: nothing rolls across, held",
                target: carrot(AT),
                style: CutStyle::Even,
                after: vec![carrot(up(0.05))],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "whole apple 5 cm off the cut: rolled away",
                target: apple(AT),
                style: CutStyle::Even,
                after: vec![apple(up(0.05))],
                seen_before: 1,
                expected: Kind::Rolled,
            },
            CutRow {
                situation: "half apple 5 cm off: a cut fruit lies flat, held",
                target: half_apple(AT),
                style: CutStyle::Even,
                after: vec![half_apple(up(0.05))],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "centroid 1 cm off, outline still over the cut: held",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![carrot(up(0.01))],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "centroid 2.5 cm off, outline clear of the cut: rolled away",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![carrot(up(0.025))],
                seen_before: 1,
                expected: Kind::Rolled,
            },
            CutRow {
                situation: "pair slid with the blade to the end of its slide: held",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![carrot(up(-0.02))],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "whole carrot 4 cm off, its outline by the end of the slide: rolled",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![carrot(up(-0.04))],
                seen_before: 1,
                expected: Kind::Rolled,
            },
            CutRow {
                situation: "a half 2 cm off the cut, the other unseen: a part, so it split",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![half_carrot(up(0.02))],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "twice the target's area 4 cm off, by the slide: parts merged, held",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![bar(FoodClass::Carrot, up(-0.04), 0.0, 0.12, 0.05)],
                seen_before: 1,
                expected: Kind::Held,
            },
            CutRow {
                situation: "a merged mask by the cut and the whole carrot beside it: rolled",
                target: carrot(AT),
                style: CutStyle::Long,
                after: vec![
                    carrot(up(0.025)),
                    bar(FoodClass::Carrot, up(-0.05), 0.0, 0.12, 0.05),
                ],
                seen_before: 2,
                expected: Kind::Rolled,
            },
        ];
        for row in rows {
            let (food, plan, round) = cut_on(row.target, row.style);
            let verdict = judge_cut(&scene(&row.after), food, row.seen_before, &plan, round, TOL);
            let kind = match verdict {
                AfterCut::Split => Kind::Split,
                AfterCut::HeldTogether => Kind::Held,
                AfterCut::RolledAway { .. } => Kind::Rolled,
            };
            assert_eq!(kind, row.expected, "{}: {verdict:?}", row.situation);
        }
    }

    #[test]
    fn a_roll_reports_the_nearest_piece_from_the_seam() {
        let (food, plan, round) = cut_on(carrot(AT), CutStyle::Long);
        let after = scene(&[carrot(up(0.05))]);
        match judge_cut(&after, food, 1, &plan, round, TOL) {
            AfterCut::RolledAway { nearest_m: Some(d) } => assert!((d - 0.05).abs() < 1e-6),
            other => panic!("{other:?}"),
        }
        let empty = scene(&[]);
        assert_eq!(
            judge_cut(&empty, food, 1, &plan, round, TOL),
            AfterCut::RolledAway { nearest_m: None }
        );
    }

    struct LineRow {
        situation: &'static str,
        target: DetectedObject,
        style: CutStyle,
        first_look: Vec<DetectedObject>,
        beside: bool,
    }

    #[test]
    fn the_first_look_says_whether_the_piece_lay_beside_the_cut_line() {
        let rows = [
            LineRow {
                situation: "glued halves across the line",
                target: carrot(AT),
                style: CutStyle::Long,
                first_look: vec![carrot(AT)],
                beside: false,
            },
            LineRow {
                situation: "glued halves slid across the end of the blade's slide",
                target: carrot(AT),
                style: CutStyle::Long,
                first_look: vec![carrot(up(-0.02))],
                beside: false,
            },
            LineRow {
                situation: "whole carrot rolled 2 cm, beside the line",
                target: carrot(AT),
                style: CutStyle::Long,
                first_look: vec![carrot(up(0.02))],
                beside: true,
            },
            LineRow {
                situation: "a half beside the line (the area is not the target's)",
                target: carrot(AT),
                style: CutStyle::Long,
                first_look: vec![half_carrot(up(0.015))],
                beside: false,
            },
            LineRow {
                situation: "the target's area by the line and a half beside it: a split",
                target: carrot(AT),
                style: CutStyle::Long,
                first_look: vec![carrot(up(0.025)), half_carrot(up(-0.015))],
                beside: false,
            },
            LineRow {
                situation: "nothing of the food near the cut",
                target: carrot(AT),
                style: CutStyle::Long,
                first_look: vec![carrot(up(0.1))],
                beside: false,
            },
            LineRow {
                situation: "short round of cucumber cut even, rolled beside the line",
                target: short_round(AT),
                style: CutStyle::Even,
                first_look: vec![short_round([AT[0] + 0.035, AT[1]])],
                beside: true,
            },
            LineRow {
                situation: "carrot cut across, a half by the line: it split, others merged",
                target: carrot(AT),
                style: CutStyle::Even,
                first_look: vec![
                    bar(FoodClass::Carrot, [AT[0] + 0.032, AT[1]], 0.0, 0.06, 0.025),
                    carrot([AT[0] + 0.07, AT[1]]),
                ],
                beside: false,
            },
            LineRow {
                situation: "carrot cut across, glued halves across the line",
                target: carrot(AT),
                style: CutStyle::Even,
                first_look: vec![carrot(AT)],
                beside: false,
            },
            LineRow {
                situation: "whole apple rolled beside the line",
                target: apple(AT),
                style: CutStyle::Even,
                first_look: vec![apple([AT[0] + 0.045, AT[1] + 0.045])],
                beside: true,
            },
            LineRow {
                situation: "half apple beside the line: a cut fruit does not roll",
                target: half_apple(AT),
                style: CutStyle::Even,
                first_look: vec![half_apple([AT[0] + 0.045, AT[1]])],
                beside: false,
            },
        ];
        for row in rows {
            let (food, plan, round) = cut_on(row.target, row.style);
            let beside = lay_beside_line(&scene(&row.first_look), food, &plan, round, TOL);
            assert_eq!(beside, row.beside, "{}: {plan:?}", row.situation);
        }
    }

    #[test]
    fn spent_disturbs_are_judged_by_the_record_and_the_line() {
        let rows = [
            (
                "camera believed, across the line",
                false,
                false,
                AfterDisturbs::Stuck,
            ),
            (
                "camera believed, beside the line",
                false,
                true,
                AfterDisturbs::Stuck,
            ),
            (
                "record trusted, across the line",
                true,
                false,
                AfterDisturbs::CountByRecord,
            ),
            (
                "record trusted, beside the line",
                true,
                true,
                AfterDisturbs::Rolled,
            ),
        ];
        for (situation, trust, beside, expected) in rows {
            assert_eq!(judge_after_disturbs(trust, beside), expected, "{situation}");
        }
    }

    #[test]
    fn a_disturb_meets_a_whole_piece_only_on_the_reflex_after_a_rolling_cut() {
        let reflex = skill_result(SkillKind::Disturb, SkillState::Failed, SkillFailure::Reflex);
        let done = skill_result(SkillKind::Disturb, SkillState::Done, SkillFailure::None);
        let other = skill_result(
            SkillKind::Disturb,
            SkillState::Failed,
            SkillFailure::ContactNotReached,
        );
        let (apple, carrot) = (FoodClass::Apple, FoodClass::Carrot);
        let rows = [
            (
                "reflex on a whole apple",
                &reflex,
                apple,
                CutStyle::Even,
                true,
                true,
            ),
            (
                "reflex on a cut apple",
                &reflex,
                apple,
                CutStyle::Even,
                false,
                false,
            ),
            (
                "reflex after a lengthwise carrot cut",
                &reflex,
                carrot,
                CutStyle::Long,
                false,
                true,
            ),
            (
                "reflex after a carrot cut across",
                &reflex,
                carrot,
                CutStyle::Even,
                false,
                false,
            ),
            ("disturb done", &done, carrot, CutStyle::Long, false, false),
            (
                "another failure",
                &other,
                apple,
                CutStyle::Even,
                true,
                false,
            ),
        ];
        for (situation, result, food, style, round, expected) in rows {
            assert_eq!(
                disturb_met_whole_piece(result, food, style, round),
                expected,
                "{situation}"
            );
        }
    }

    #[test]
    fn the_count_with_the_record_never_falls_below_the_cuts_counted() {
        // (situation, observed, start, cuts counted, trust, expected)
        let rows = [
            ("camera sees more than the record", 4, 1, 2, true, 4),
            ("pair read as one, record trusted", 2, 1, 2, true, 3),
            ("pair read as one, camera believed", 2, 1, 2, false, 2),
            ("nothing cut yet", 1, 1, 0, true, 1),
        ];
        for (situation, observed, start, cuts, trust, expected) in rows {
            assert_eq!(
                count_with_record(observed, start, cuts, trust),
                expected,
                "{situation}"
            );
        }
    }

    #[test]
    fn a_whole_fruit_is_round_and_a_half_is_not() {
        assert!(is_round(&apple(AT)));
        assert!(!is_round(&half_apple(AT)));
        assert!(!is_round(&carrot(AT)));
    }

    /// A cucumber half from above, half an ellipse 15 cm along its flat
    /// edge and 2.2 cm across, turned by `turn_rad` about the origin and
    /// moved to `c`.
    fn half_cucumber(c: [f64; 2], turn_rad: f64) -> DetectedObject {
        let (s, k) = turn_rad.sin_cos();
        let outline: Vec<[f64; 2]> = (0..=24)
            .map(|i| f64::from(i) * std::f64::consts::PI / 24.0)
            .map(|t| [0.075 * t.cos(), 0.022 * t.sin()])
            .map(|[x, y]| [c[0] + k * x - s * y, c[1] + s * x + k * y])
            .collect();
        outlined(FoodClass::Cucumber, &outline)
    }

    #[test]
    fn a_turned_record_seam_keeps_the_long_cut_off_the_centroid() {
        let (food, plan, _) = cut_on(half_cucumber(AT, 0.0), CutStyle::Long);
        let offset_m = plan.cut_board_xy_m[1] - plan.target_board_xy_m[1];
        assert!(offset_m > 0.001, "{plan:?}");
        // The stuck strips, turned 40 degrees by a disturb.
        let turn = 40f64.to_radians();
        let turned = half_cucumber(AT, turn);
        let seam = record_seam(&scene(&[turned]), food, &plan, TOL).expect("a mask there");
        assert!((seam.angle_rad - turn).abs() < 0.02, "{seam:?}");
        let normal = unit(seam.angle_rad + std::f64::consts::FRAC_PI_2);
        let off = dot(normal, sub(seam.board_xy_m, centroid_xy(&turned)));
        assert!((off - offset_m).abs() < 2e-4, "{off} against {offset_m}");
    }

    #[test]
    fn the_record_seam_lies_on_the_pieces_at_the_cut() {
        let (food, plan, _) = cut_on(carrot(AT), CutStyle::Long);
        let seam = record_seam(&scene(&[carrot(AT)]), food, &plan, TOL).expect("a mask there");
        assert!(distance(seam.board_xy_m, AT) < 1e-6, "{seam:?}");
        assert!(record_seam(&scene(&[carrot(up(0.1))]), food, &plan, TOL).is_none());
    }
}
