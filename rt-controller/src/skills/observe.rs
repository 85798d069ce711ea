//! `observe` (the overhead camera pose) and `home`.

use nalgebra::Isometry3;
use robochop_shared::limits::Q_HOME_RAD;
use robochop_shared::messages::SkillKind;
use robochop_shared::model::{Frame, PandaModel};

use super::{SegmentSpec, SkillContext, SkillPlan};

/// Move to the overhead observe pose.
pub fn observe(ctx: &SkillContext) -> SkillPlan {
    SkillPlan {
        kind: SkillKind::Observe,
        segments: vec![SegmentSpec::MoveTo {
            pose: ctx.observe_pose(),
            limits: ctx.config.free_limits,
            contact: false,
        }],
    }
}

/// Move to the TCP pose of the home posture.
pub fn home(ctx: &SkillContext, model: &PandaModel) -> SkillPlan {
    let pose: Isometry3<f64> = model.pose(Frame::EndEffector, &Q_HOME_RAD);
    SkillPlan {
        kind: SkillKind::Home,
        segments: vec![SegmentSpec::MoveTo {
            pose,
            limits: ctx.config.free_limits,
            contact: false,
        }],
    }
}
