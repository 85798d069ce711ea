//! Pieces glued across a seam, cut through as one.
//!
//! A kept [`super::seams::Seam`] splits a mask the camera reads as one into
//! the two pieces the blade made; the loop knows them as a [`GluedPair`].
//! Whether the board holds them stuck together or only pressed against each
//! other, a push against one moves both, so a glued piece under the next
//! cut's blade is no neighbour to push out of the way. When that cut's line
//! crosses the seam steeply anyway, the pair is cut as one piece: square
//! across the seam through the pair's joint centroid, which cuts a pair of
//! halves into even quarters, counted as one more piece per glued piece cut
//! ([`through_cut`]). Each reason not to is a [`NotThrough`]. A glued piece
//! the blade itself passes clear of is not in the way at all
//! ([`in_the_way`]).

use robochop_shared::messages::{DetectedObject, Detections};

use super::blade_placement::place_blade;
use super::collision::{BladeFootprint, colliding_objects};
use super::cut_plan::{CutPlan, plan_cut_at};
use super::geometry::{convex_hull, object_polygon};
use super::loop_config::LoopConfig;
use super::seams::{GluedPair, glued_to, smaller_side_m2, with_outline};
use robochop_shared::cell::BoardGeometry;

/// A cut through glued pieces goes square across their seam only when the
/// style's own line is within this of that direction, rad: further off, the
/// pieces would not be the style's.
pub const THROUGH_MAX_TURN_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// How far the blade's own edge must pass from a piece glued to its
/// target, m: the arm's placement precision, not the camera's.
pub const SEAM_MARGIN_M: f64 = 0.003;

/// Why the pair is not cut through as one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotThrough {
    /// One more piece per glued piece would pass the goal's target.
    Overshoots,
    /// The target is in no glued pair (nothing to cut through).
    NotGlued,
    /// The style's line crosses the seam at a shallow angle: cut square to
    /// the seam, the pieces would not be the style's.
    ShallowCrossing,
    /// The line square to the seam would leave a piece below the loop's
    /// minimum, or only clip one of the pieces.
    PieceTooSmall,
    /// The joint chord is longer than the blade can cut in one press (or
    /// the joint outline does not split).
    NoPlan,
}

/// What the loop knows when a glued piece lies under the blade.
#[derive(Debug, Clone, Copy)]
pub struct GluedCut<'a> {
    /// The view the plan was made on (seams applied).
    pub view: &'a Detections,
    /// Its glued pairs.
    pub glued: &'a [GluedPair],
    /// The board, for placing the blade.
    pub board: &'a BoardGeometry,
    /// The loop's settings.
    pub config: &'a LoopConfig,
    /// Pieces the loop counts now.
    pub counted: u32,
    /// The goal's target.
    pub target: u32,
}

/// The angle between two undirected lines, rad, in `[0, pi/2]`.
pub fn axis_difference_rad(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d)
}

/// Pieces glued together as the one piece the camera saw: the convex hull
/// of their outlines, their areas summed, the first one's class and pixel
/// fields. `None` for no pieces.
pub fn joint_piece(pieces: &[&DetectedObject]) -> Option<DetectedObject> {
    let first = pieces.first()?;
    let points: Vec<[f64; 2]> = pieces.iter().flat_map(|o| object_polygon(o)).collect();
    let area_m2: f64 = pieces.iter().map(|o| f64::from(o.area_board_m2)).sum();
    Some(with_outline(first, &convex_hull(&points), area_m2))
}

/// `colliding`, the pieces under `plan`'s footprint, less those glued to
/// its target that the blade itself, grown by [`SEAM_MARGIN_M`] rather than
/// the footprint's margin, passes clear of. The footprint's margin allows
/// for the camera's error on a neighbour's outline; a glued piece's side
/// toward the target is the seam between them, and a push against it
/// would move the target too. Two long halves lying side by side are cut
/// each along its own middle that way.
pub fn in_the_way(
    view: &Detections,
    glued: &[GluedPair],
    plan: &CutPlan,
    config: &LoopConfig,
    colliding: Vec<usize>,
) -> Vec<usize> {
    let partners = glued_to(glued, plan.target_index);
    if partners.is_empty() {
        return colliding;
    }
    let blade = BladeFootprint::new(
        plan.blade_centre_board_m,
        plan.angle_rad,
        config.blade_length_m,
        config.blade_thickness_m,
        SEAM_MARGIN_M,
    );
    let met = colliding_objects(&blade, view, plan.target_index);
    colliding
        .into_iter()
        .filter(|i| !partners.contains(i) || met.contains(i))
        .collect()
}

/// The cut through `plan`'s target and the glued pieces `hits` (under its
/// blade) as one piece, square across the target's seam through their
/// joint centroid, its blade placed as any cut's; or why not: it would
/// overshoot the target, the style's line crosses the seam by more than
/// [`THROUGH_MAX_TURN_RAD`] off square, a piece would fall below the
/// minimum, or the joint chord does not fit the blade.
pub fn through_cut(
    ctx: &GluedCut<'_>,
    plan: &CutPlan,
    hits: &[usize],
) -> Result<CutPlan, NotThrough> {
    let gain = 1 + u32::try_from(hits.len()).unwrap_or(u32::MAX);
    if ctx.counted.saturating_add(gain) > ctx.target {
        return Err(NotThrough::Overshoots);
    }
    let seam_angle = ctx
        .glued
        .iter()
        .find(|p| p.pieces.contains(&plan.target_index))
        .ok_or(NotThrough::NotGlued)?
        .seam_angle_rad;
    let angle = seam_angle + std::f64::consts::FRAC_PI_2;
    if axis_difference_rad(angle, plan.angle_rad) > THROUGH_MAX_TURN_RAD {
        return Err(NotThrough::ShallowCrossing);
    }
    let members: Vec<&DetectedObject> = std::iter::once(plan.target_index)
        .chain(hits.iter().copied())
        .map(|i| ctx.view.objects().get(i))
        .collect::<Option<_>>()
        .ok_or(NotThrough::NotGlued)?;
    let joint = joint_piece(&members).ok_or(NotThrough::NotGlued)?;
    let mut as_one = *ctx.view;
    *as_one
        .objects
        .as_mut_slice()
        .get_mut(plan.target_index)
        .ok_or(NotThrough::NotGlued)? = joint;
    let through = plan_cut_at(&as_one, plan.target_index, plan.style, angle, ctx.config)
        .map_err(|_| NotThrough::NoPlan)?;
    let cuts_each = members.iter().all(|o| {
        smaller_side_m2(o, through.cut_board_xy_m, angle)
            .is_some_and(|a| a >= ctx.config.min_piece_area_m2)
    });
    if !cuts_each {
        return Err(NotThrough::PieceTooSmall);
    }
    Ok(place_blade(&through, ctx.view, ctx.board, ctx.config))
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;
    use crate::planner::cut_plan::plan_cut_on;
    use crate::planner::goals::CutStyle;
    use crate::planner::test_support::{bar, scene};
    use robochop_shared::food::FoodClass;

    /// Two 4 x 8 cm halves of one piece glued along the y axis (the seam),
    /// the first (x < 0) the target.
    fn halves(width_m: f64) -> Detections {
        scene(&[
            bar(
                FoodClass::Apple,
                [-width_m / 2.0, 0.0],
                FRAC_PI_2,
                0.08,
                width_m,
            ),
            bar(
                FoodClass::Apple,
                [width_m / 2.0, 0.0],
                FRAC_PI_2,
                0.08,
                width_m,
            ),
        ])
    }

    fn pair() -> [GluedPair; 1] {
        [GluedPair {
            pieces: [0, 1],
            seam_angle_rad: FRAC_PI_2,
        }]
    }

    /// The target's cut at `angle_rad` through its centroid.
    fn plan_at(view: &Detections, angle_rad: f64) -> CutPlan {
        plan_cut_at(view, 0, CutStyle::Even, angle_rad, &LoopConfig::default())
            .expect("the half can be cut")
    }

    /// Each situation the rule handles, and what it decides.
    #[test]
    fn a_glued_pair_is_cut_through_only_when_the_rule_allows() {
        let config = LoopConfig::default();
        let board = BoardGeometry::default();
        let wide = halves(0.04);
        // 6 mm wide halves: their quarters would hold 2.4 cm^2, below the
        // 3 cm^2 minimum.
        let thin = halves(0.006);
        let glued = pair();
        let base = GluedCut {
            view: &wide,
            glued: &glued,
            board: &board,
            config: &config,
            counted: 2,
            target: 4,
        };
        let square = plan_at(&wide, 0.0);
        let cases: Vec<(&str, GluedCut<'_>, CutPlan, Result<(), NotThrough>)> = vec![
            ("two halves into four", base, square.clone(), Ok(())),
            (
                "within a larger target",
                GluedCut { target: 6, ..base },
                square.clone(),
                Ok(()),
            ),
            (
                "four would pass a target of three",
                GluedCut { target: 3, ..base },
                square.clone(),
                Err(NotThrough::Overshoots),
            ),
            (
                "30 degrees off square still crosses steeply",
                base,
                plan_at(&wide, 30f64.to_radians()),
                Ok(()),
            ),
            (
                "60 degrees off square is the other style",
                base,
                plan_at(&wide, 60f64.to_radians()),
                Err(NotThrough::ShallowCrossing),
            ),
            (
                "quarters below the minimum size",
                GluedCut {
                    view: &thin,
                    ..base
                },
                square.clone(),
                Err(NotThrough::PieceTooSmall),
            ),
            (
                "a piece in no pair",
                GluedCut { glued: &[], ..base },
                square.clone(),
                Err(NotThrough::NotGlued),
            ),
        ];
        for (situation, ctx, plan, expected) in cases {
            let got = through_cut(&ctx, &plan, &[1]).map(|_| ());
            assert_eq!(got, expected, "{situation}");
        }
    }

    #[test]
    fn a_glued_piece_the_blade_passes_clear_of_is_not_in_the_way() {
        // Two 2.2 cm wide halves side by side, the cut along the target's
        // middle, parallel to the seam: the blade passes 1.1 cm from the
        // partner, inside the footprint's (here 1.5 cm) margin.
        let config = LoopConfig {
            footprint_margin_m: 0.015,
            ..LoopConfig::default()
        };
        let view = halves(0.022);
        let along = plan_cut_at(&view, 0, CutStyle::Long, FRAC_PI_2, &config).expect("plans");
        let footprint = BladeFootprint::for_cut(&along, &config);
        let under = colliding_objects(&footprint, &view, 0);
        assert_eq!(under, vec![1]);
        assert_eq!(
            in_the_way(&view, &pair(), &along, &config, under.clone()),
            Vec::<usize>::new(),
            "glued, clear of the blade"
        );
        assert_eq!(
            in_the_way(&view, &[], &along, &config, under),
            vec![1],
            "not glued: a neighbour like any other"
        );
        // Across the seam the blade itself meets the partner.
        let across = plan_at(&view, 0.0);
        let under = colliding_objects(&BladeFootprint::for_cut(&across, &config), &view, 0);
        assert_eq!(in_the_way(&view, &pair(), &across, &config, under), vec![1]);
    }

    #[test]
    fn the_cut_through_goes_square_to_the_seam_through_the_joint_centroid() {
        let config = LoopConfig::default();
        let board = BoardGeometry::default();
        let view = halves(0.04);
        let glued = pair();
        let ctx = GluedCut {
            view: &view,
            glued: &glued,
            board: &board,
            config: &config,
            counted: 2,
            target: 4,
        };
        // The target's own even cut: across its 8 cm length, square to the
        // seam but through the target's centroid, 2 cm off the pair's.
        let own = plan_cut_on(&view, 0, CutStyle::Even, &config).expect("plans");
        let through = through_cut(&ctx, &own, &[1]).expect("cut through");
        assert!(axis_difference_rad(through.angle_rad, 0.0) < 1e-6);
        assert!(through.cut_board_xy_m[0].abs() < 1e-6, "{through:?}");
        assert!(through.cut_board_xy_m[1].abs() < 1e-6, "{through:?}");
        // The chord spans both halves: 8 cm.
        let [a, b] = through.chord_board_m;
        assert!(((a[0] - b[0]).abs() - 0.08).abs() < 1e-3, "{through:?}");
        assert!((through.target_area_m2 - 64e-4).abs() < 1e-6);
    }

    #[test]
    fn axis_differences_fold_to_a_quarter_turn() {
        assert!(axis_difference_rad(0.1, std::f64::consts::PI - 0.1) - 0.2 < 1e-12);
        assert!((axis_difference_rad(0.0, FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
        assert!(axis_difference_rad(1.0, 1.0).abs() < 1e-12);
    }
}
