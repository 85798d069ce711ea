//! `cut(x, y, angle)`: above the target with the blade turned, press down
//! with the set force until the board is reached or the travel runs out,
//! lift.

use robochop_shared::messages::SkillKind;

use super::{SegmentSpec, SkillContext, SkillPlan};

/// Cut through the board point `board_xy_m` along board direction `angle_rad`.
pub fn cut(ctx: &SkillContext, board_xy_m: [f64; 2], angle_rad: f64) -> SkillPlan {
    let c = &ctx.config;
    SkillPlan {
        kind: SkillKind::Cut,
        segments: vec![
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose(board_xy_m, c.approach_height_m, angle_rad),
                limits: c.free_limits,
                contact: false,
            },
            SegmentSpec::Press(ctx.press()),
            // Leaving the board is still contact: the blade may drag produce.
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose(board_xy_m, c.lift_height_m, angle_rad),
                limits: c.free_limits,
                contact: true,
            },
        ],
    }
}
