//! `disturb(x, y, angle)`: back to the last cut, blade down in the cut
//! line, turned +20 deg and then +40 deg in place (the paper's fix for
//! pieces that stay stuck together), lifted.

use robochop_shared::messages::SkillKind;

use super::{SegmentSpec, SkillContext, SkillPlan};

/// Disturb the pieces around the cut at `board_xy_m` made along `angle_rad`.
pub fn disturb(ctx: &SkillContext, board_xy_m: [f64; 2], angle_rad: f64) -> SkillPlan {
    let c = &ctx.config;
    let mut segments = vec![
        SegmentSpec::MoveTo {
            pose: ctx.blade_pose(board_xy_m, c.approach_height_m, angle_rad),
            limits: c.free_limits,
            contact: false,
        },
        SegmentSpec::MoveTo {
            pose: ctx.blade_pose(board_xy_m, c.disturb_height_m, angle_rad),
            limits: c.contact_limits,
            contact: true,
        },
    ];
    for turn in c.disturb_turns_deg {
        segments.push(SegmentSpec::MoveTo {
            pose: ctx.blade_pose(
                board_xy_m,
                c.disturb_height_m,
                angle_rad + turn.to_radians(),
            ),
            limits: c.contact_limits,
            contact: true,
        });
    }
    let last = angle_rad + c.disturb_turns_deg[1].to_radians();
    segments.push(ctx.lift(board_xy_m, last));
    SkillPlan {
        kind: SkillKind::Disturb,
        segments,
    }
}
