//! `push(from, to)`: the blade lowered beside the neighbour, its face
//! across the push direction, slid along the push vector, lifted.

use robochop_shared::messages::SkillKind;

use super::{SegmentSpec, SkillContext, SkillPlan};

/// Push from board point `from_m` to `to_m` (the blade's edge centre path).
pub fn push(ctx: &SkillContext, from_m: [f64; 2], to_m: [f64; 2]) -> SkillPlan {
    let c = &ctx.config;
    // The blade's face pushes: its edge runs across the push direction.
    let yaw = (to_m[1] - from_m[1]).atan2(to_m[0] - from_m[0]) + core::f64::consts::FRAC_PI_2;
    SkillPlan {
        kind: SkillKind::Push,
        segments: vec![
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose(from_m, c.approach_height_m, yaw),
                limits: c.free_limits,
                contact: false,
            },
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose(from_m, c.push_height_m, yaw),
                limits: c.contact_limits,
                contact: true,
            },
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose(to_m, c.push_height_m, yaw),
                limits: c.contact_limits,
                contact: true,
            },
            ctx.lift(to_m, yaw),
        ],
    }
}
