//! `cut(x, y, angle, sweep)`: above the target with the blade turned, press
//! down with the set force until the board is reached or the travel runs
//! out, optionally slide the blade sideways at the height of a push, lift.
//!
//! The slide is how a cook parts the slices: right after the cut the blade
//! stands in the cut, the one place sure to be between the two pieces, so
//! moving it across the cut line pushes one piece away from the other. Two
//! halves left touching are otherwise hard to tell from one piece.

use robochop_shared::messages::SkillKind;

use super::{SegmentSpec, SkillContext, SkillPlan};

/// Cut through the board point `board_xy_m` along board direction
/// `angle_rad`, then slide the blade by `sweep_board_m` (an offset, m; zero
/// for none) before lifting.
pub fn cut(
    ctx: &SkillContext,
    board_xy_m: [f64; 2],
    angle_rad: f64,
    sweep_board_m: [f64; 2],
) -> SkillPlan {
    let c = &ctx.config;
    let mut segments = vec![
        SegmentSpec::MoveTo {
            pose: ctx.blade_pose(board_xy_m, c.approach_height_m, angle_rad),
            limits: c.free_limits,
            contact: false,
        },
        SegmentSpec::Press(ctx.press()),
    ];
    let mut lift_xy = board_xy_m;
    if sweep_board_m[0].hypot(sweep_board_m[1]) > 1e-4 {
        lift_xy = [
            board_xy_m[0] + sweep_board_m[0],
            board_xy_m[1] + sweep_board_m[1],
        ];
        segments.push(SegmentSpec::MoveTo {
            pose: ctx.blade_pose(lift_xy, c.push_height_m, angle_rad),
            limits: c.contact_limits,
            contact: true,
        });
    }
    // Leaving the board is still contact: the blade may drag produce.
    segments.push(SegmentSpec::MoveTo {
        pose: ctx.blade_pose(lift_xy, c.lift_height_m, angle_rad),
        limits: c.free_limits,
        contact: true,
    });
    SkillPlan {
        kind: SkillKind::Cut,
        segments,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_adds_one_slide_at_push_height_and_lifts_where_it_ends() {
        let ctx = SkillContext::default();
        let plain = cut(&ctx, [0.05, 0.0], 0.4, [0.0, 0.0]);
        assert_eq!(plain.segments.len(), 3);
        let swept = cut(&ctx, [0.05, 0.0], 0.4, [0.0, 0.02]);
        assert_eq!(swept.segments.len(), 4);
        let SegmentSpec::MoveTo { pose, contact, .. } = &swept.segments[2] else {
            panic!("the slide is a move");
        };
        assert!(contact);
        let expected = ctx.blade_pose([0.05, 0.02], ctx.config.push_height_m, 0.4);
        assert!((pose.translation.vector - expected.translation.vector).norm() < 1e-12);
        let SegmentSpec::MoveTo { pose: lift, .. } = &swept.segments[3] else {
            panic!("the lift is a move");
        };
        let above = ctx.blade_pose([0.05, 0.02], ctx.config.lift_height_m, 0.4);
        assert!((lift.translation.vector - above.translation.vector).norm() < 1e-12);
    }
}
