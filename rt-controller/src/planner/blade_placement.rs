//! Where along the cut line the blade goes down.
//!
//! The cut line is fixed (through the cut point, at the style's angle),
//! but the blade is much longer than most pieces: 0.18 m against a chord
//! of a few centimetres. Any blade position along the line that keeps
//! the chord on the edge, with [`END_OVERHANG_M`] to spare at both ends,
//! cuts the same. Centred on the cut point, the blade reaches equally far
//! both ways, often over a neighbour or a wall; slid along the line it can
//! reach into empty board instead, and the pushes it would have needed are
//! not made at all.
//!
//! Candidates are spread evenly over the allowed range (the centred one
//! included); the best has the fewest colliding neighbours, then a clear
//! wall check, then the least slide.
//!
//! A chord too long for the overhang at both ends (a carrot cut along its
//! length) leaves no range: the blade is centred on the chord, reaching
//! equally past both ends. Centred on the centroid instead, it would miss
//! a tapered piece's thin end, which sits farther from the centroid than
//! the thick one, and a piece the edge does not span stays joined.

use robochop_shared::cell::BoardGeometry;
use robochop_shared::messages::Detections;

use super::collision::{BladeFootprint, WallCheck, colliding_objects, wall_check};
use super::cut_plan::CutPlan;
use super::geometry::{add_scaled, dot, sub, unit};
use super::loop_config::LoopConfig;

/// Blade length kept beyond each end of the chord, m: the controller's
/// tracking error and vision's centroid error stay well inside it.
pub const END_OVERHANG_M: f64 = 0.015;

/// Candidate positions tried on each side of the cut point.
const STEPS_PER_SIDE: u32 = 6;

/// The range of blade-centre offsets along the cut direction (from the
/// cut point, m) that keep the chord on the blade with the overhang; `None`
/// when the chord is longer than that allows (then the blade is centred on
/// the chord).
pub fn offset_range_m(plan: &CutPlan, blade_length_m: f64) -> Option<(f64, f64)> {
    let along = unit(plan.angle_rad);
    let [a, b] = plan
        .chord_board_m
        .map(|p| dot(along, sub(p, plan.cut_board_xy_m)));
    let (lo, hi) = (a.min(b), a.max(b));
    let half = 0.5 * blade_length_m - END_OVERHANG_M;
    let (min, max) = (hi - half, lo + half);
    (min <= max).then_some((min, max))
}

/// The plan with its blade moved along the cut line to the best place (see
/// the module text); the cut line, the pieces and the sweep are unchanged.
pub fn place_blade(
    plan: &CutPlan,
    detections: &Detections,
    board: &BoardGeometry,
    config: &LoopConfig,
) -> CutPlan {
    let Some((min, max)) = offset_range_m(plan, config.blade_length_m) else {
        let [a, b] = plan.chord_board_m;
        let mut centred = plan.clone();
        centred.blade_centre_board_m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        return centred;
    };
    let along = unit(plan.angle_rad);
    let mut offsets = vec![0.0_f64.clamp(min, max)];
    for k in 1..=STEPS_PER_SIDE {
        let f = f64::from(k) / f64::from(STEPS_PER_SIDE);
        offsets.push(f * max.max(0.0));
        offsets.push(f * min.min(0.0));
    }
    let score = |offset: f64| {
        let mut p = plan.clone();
        p.blade_centre_board_m = add_scaled(plan.cut_board_xy_m, along, offset);
        let footprint = BladeFootprint::for_cut(&p, config);
        let colliding = colliding_objects(&footprint, detections, plan.target_index).len();
        let wall = wall_check(&footprint, board, config.wall_clearance_m) != WallCheck::Clear;
        ((colliding, wall, offset.abs()), p)
    };
    offsets
        .into_iter()
        .map(score)
        .min_by(|(a, _), (b, _)| a.0.cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.total_cmp(&b.2)))
        .map_or_else(|| plan.clone(), |(_, p)| p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::cut_plan::plan_cut;
    use crate::planner::goals::CutStyle;
    use crate::planner::test_support::{bar, outlined, scene};
    use robochop_shared::food::FoodClass;
    use robochop_shared::messages::DetectedObject;

    /// An axis-aligned piece centred at (cx, cy), half extents hx, hy.
    fn rect(food: FoodClass, cx: f64, cy: f64, hx: f64, hy: f64) -> DetectedObject {
        if hx >= hy {
            bar(food, [cx, cy], 0.0, 2.0 * hx, 2.0 * hy)
        } else {
            bar(
                food,
                [cx, cy],
                std::f64::consts::FRAC_PI_2,
                2.0 * hy,
                2.0 * hx,
            )
        }
    }

    #[test]
    fn the_chord_always_stays_on_the_blade() {
        let d = scene(&[rect(FoodClass::Apple, 0.0, 0.0, 0.03, 0.035)]);
        let config = LoopConfig::default();
        let plan = plan_cut(&d, FoodClass::Apple, CutStyle::Even, &config).unwrap();
        let (min, max) = offset_range_m(&plan, config.blade_length_m).unwrap();
        assert!(min < 0.0 && max > 0.0);
        let half = 0.5 * config.blade_length_m;
        // The chord's ends, seen from the blade centre at either extreme.
        for offset in [min, max] {
            let along = unit(plan.angle_rad);
            for p in plan.chord_board_m {
                let t = dot(along, sub(p, plan.cut_board_xy_m)) - offset;
                assert!(t.abs() <= half - END_OVERHANG_M + 1e-9, "{t}");
            }
        }
    }

    #[test]
    fn the_blade_slides_away_from_a_neighbour_on_its_line() {
        // An apple with a cucumber 6 cm beyond its end, on the line of an
        // even cut (the cut runs along y for a piece longest along x).
        let apple = rect(FoodClass::Apple, 0.0, 0.0, 0.035, 0.025);
        let cucumber = rect(FoodClass::Cucumber, 0.0, 0.085, 0.05, 0.015);
        let d = scene(&[apple, cucumber]);
        let config = LoopConfig::default();
        let board = BoardGeometry::default();
        let plan = plan_cut(&d, FoodClass::Apple, CutStyle::Even, &config).unwrap();
        let centred = BladeFootprint::for_cut(&plan, &config);
        assert_eq!(colliding_objects(&centred, &d, 0), vec![1]);
        let placed = place_blade(&plan, &d, &board, &config);
        let footprint = BladeFootprint::for_cut(&placed, &config);
        assert!(colliding_objects(&footprint, &d, 0).is_empty());
        // Same cut: the line and the point it goes through are unchanged.
        assert_eq!(placed.cut_board_xy_m, plan.cut_board_xy_m);
        assert_eq!(placed.angle_rad, plan.angle_rad);
        assert!(placed.blade_centre_board_m[1] < -0.01);
    }

    #[test]
    fn a_chord_too_long_for_the_overhang_is_centred_on_the_blade() {
        // A carrot from above, 16.5 cm long, a round top 3 cm wide and a
        // 0.6 cm tip: its centroid lies 2 cm towards the top, so a blade
        // centred there would end about 1 cm short of the tip.
        let (half, top, tip) = (0.0825, 0.015, 0.003);
        let mut outline = vec![[half, -tip], [half, tip]];
        outline.extend((0..=12).map(|k| {
            let a = std::f64::consts::FRAC_PI_2 * (1.0 + f64::from(k) / 6.0);
            [-half + top + top * a.cos(), top * a.sin()]
        }));
        let carrot = outlined(FoodClass::Carrot, &outline);
        let d = scene(&[carrot]);
        let config = LoopConfig::default();
        let plan = plan_cut(&d, FoodClass::Carrot, CutStyle::Long, &config).unwrap();
        assert!(
            offset_range_m(&plan, config.blade_length_m).is_none(),
            "{plan:?}"
        );
        assert!(plan.cut_board_xy_m[0] < -0.015, "{plan:?}");
        let placed = place_blade(&plan, &d, &BoardGeometry::default(), &config);
        let along = unit(placed.angle_rad);
        for p in placed.chord_board_m {
            let t = dot(along, sub(p, placed.blade_centre_board_m));
            assert!(t.abs() < 0.5 * config.blade_length_m - 0.004, "{t}");
        }
    }

    #[test]
    fn with_nothing_around_the_blade_stays_centred() {
        let d = scene(&[rect(FoodClass::Apple, 0.0, 0.0, 0.03, 0.035)]);
        let config = LoopConfig::default();
        let plan = plan_cut(&d, FoodClass::Apple, CutStyle::Even, &config).unwrap();
        let placed = place_blade(&plan, &d, &BoardGeometry::default(), &config);
        assert_eq!(placed.blade_centre_board_m, plan.cut_board_xy_m);
    }
}
