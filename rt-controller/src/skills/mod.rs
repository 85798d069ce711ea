//! The action primitives as segment programs: each skill is a short list of
//! Cartesian moves (planned with Ruckig when they start) and presses.
//!
//! Skills take board-frame targets (metres, radians) and produce base-frame
//! TCP poses through the board calibration. The blade's TCP frame has z
//! pointing away from the flange (down, when cutting) and x along the edge;
//! the blade is symmetric, so a yaw and the yaw plus 180 deg are the same
//! cut, and skills pick the one nearer the arm's neutral wrist.

mod cut;
mod disturb;
mod observe;
mod push;
pub mod session;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robochop_shared::cell::{BoardGeometry, ObservePose};
use robochop_shared::messages::{SkillKind, SkillRequest};
use serde::{Deserialize, Serialize};

use crate::control_core::PressParams;
use crate::trajectory::CartesianLimits;

pub use cut::cut;
pub use disturb::disturb;
pub use observe::{home, observe};
pub use push::push;

/// One step of a skill.
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentSpec {
    /// Move the TCP to `pose` (base frame), from rest to rest.
    MoveTo {
        /// Target pose, base frame.
        pose: Isometry3<f64>,
        /// Timing limits.
        limits: CartesianLimits,
        /// Contact is expected on the way (raises the force reflex limit).
        contact: bool,
    },
    /// Press down with a set force until the board or the travel limit.
    Press(PressParams),
}

/// A skill ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillPlan {
    /// Which skill.
    pub kind: SkillKind,
    /// Its segments, in order.
    pub segments: Vec<SegmentSpec>,
}

/// Heights, speeds and forces of the skills (board frame heights, metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SkillConfig {
    /// Height of the blade edge above the board before a cut or push, metres.
    pub approach_height_m: f64,
    /// Height the blade lifts to after a skill, metres.
    pub lift_height_m: f64,
    /// Height of the blade edge above the board while pushing, metres.
    pub push_height_m: f64,
    /// Height of the blade edge above the board while disturbing, metres.
    pub disturb_height_m: f64,
    /// Blade turns of the disturb, degrees (relative to the cut).
    pub disturb_turns_deg: [f64; 2],
    /// The cut's press.
    pub press: PressParams,
    /// Free-space moves.
    pub free_limits: CartesianLimits,
    /// Moves near or in contact with produce (descents, pushes, disturbs).
    pub contact_limits: CartesianLimits,
}

impl Default for SkillConfig {
    fn default() -> Self {
        Self {
            approach_height_m: 0.12,
            lift_height_m: 0.15,
            push_height_m: 0.008,
            disturb_height_m: 0.008,
            disturb_turns_deg: [20.0, 40.0],
            press: PressParams::default(),
            free_limits: CartesianLimits::default(),
            contact_limits: CartesianLimits {
                velocity_m_s: 0.08,
                acceleration_m_s2: 0.5,
                jerk_m_s3: 4.0,
                angular_velocity_rad_s: 0.6,
                angular_acceleration_rad_s2: 3.0,
                angular_jerk_rad_s3: 30.0,
            },
        }
    }
}

/// What skills need to turn board targets into robot poses.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SkillContext {
    /// Where the board is (calibration).
    pub board: BoardGeometry,
    /// The overhead observe pose (the work cell's).
    pub observe: ObservePose,
    /// Heights, forces, limits.
    pub config: SkillConfig,
}

impl SkillContext {
    /// Blade pose over the board point `board_xy_m` with the edge `height_m`
    /// above the board and the edge along board direction `yaw_rad`.
    pub fn blade_pose(&self, board_xy_m: [f64; 2], height_m: f64, yaw_rad: f64) -> Isometry3<f64> {
        let p = self.board.board_to_base(nalgebra::Point3::new(
            board_xy_m[0],
            board_xy_m[1],
            height_m,
        ));
        let yaw_base = fold_blade_yaw(yaw_rad + self.board.yaw_in_base_deg.to_radians());
        Isometry3::from_parts(
            Translation3::new(p.x, p.y, p.z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_base)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI),
        )
    }

    /// Height of the board surface in the base frame, metres.
    pub fn board_z_m(&self) -> f64 {
        self.board.origin_in_base_m[2]
    }

    /// The press with the board height filled in from the calibration.
    pub fn press(&self) -> PressParams {
        PressParams {
            board_z_m: self.board_z_m(),
            ..self.config.press
        }
    }

    /// The observe pose of the TCP, base frame.
    pub fn observe_pose(&self) -> Isometry3<f64> {
        self.observe.base_t_tcp()
    }

    fn lift(&self, board_xy_m: [f64; 2], yaw_rad: f64) -> SegmentSpec {
        SegmentSpec::MoveTo {
            pose: self.blade_pose(board_xy_m, self.config.lift_height_m, yaw_rad),
            limits: self.config.free_limits,
            contact: false,
        }
    }
}

/// The segment program for a request.
pub fn plan_for(
    request: &SkillRequest,
    ctx: &SkillContext,
    model: &robochop_shared::model::PandaModel,
) -> Option<SkillPlan> {
    let mut ctx = *ctx;
    if request.force_n > 0.0 {
        ctx.config.press.force_n = request.force_n;
    }
    Some(match request.kind()? {
        SkillKind::Observe => observe(&ctx),
        SkillKind::Cut => cut(
            &ctx,
            request.target_board_m,
            request.angle_rad,
            request.push_to_board_m,
        ),
        SkillKind::Push => push(&ctx, request.target_board_m, request.push_to_board_m),
        SkillKind::Disturb => disturb(&ctx, request.target_board_m, request.angle_rad),
        SkillKind::Home => home(&ctx, model),
    })
}

/// A straight lift from `hold` (the pose the arm holds now) up to the
/// clearance height above the board, with contact allowed: after a reflex
/// stop the blade may rest on a piece, and a free-space move would trip the
/// contact reflex again at once. `None` when the blade is already clear.
pub fn lift_clear(ctx: &SkillContext, hold: &Isometry3<f64>) -> Option<SkillPlan> {
    let clear_z = ctx.board_z_m() + ctx.config.lift_height_m;
    if hold.translation.vector.z >= clear_z {
        return None;
    }
    let mut pose = *hold;
    pose.translation.vector.z = clear_z;
    Some(SkillPlan {
        kind: SkillKind::Home,
        segments: vec![SegmentSpec::MoveTo {
            pose,
            limits: ctx.config.contact_limits,
            contact: true,
        }],
    })
}

/// A blade yaw folded into (-90, 90] degrees: the blade is symmetric, and
/// this keeps the wrist near its middle.
pub fn fold_blade_yaw(yaw_rad: f64) -> f64 {
    use core::f64::consts::{FRAC_PI_2, PI};
    let mut y = yaw_rad.rem_euclid(PI);
    if y > FRAC_PI_2 {
        y -= PI;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_folding_keeps_the_cut_line() {
        use core::f64::consts::PI;
        for deg in [
            -170.0_f64, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0, 270.0,
        ] {
            let y = fold_blade_yaw(deg.to_radians());
            assert!(y > -PI / 2.0 - 1e-12 && y <= PI / 2.0 + 1e-12, "{deg}");
            // Same line: the difference is a multiple of 180 degrees.
            let d = (y - deg.to_radians()) / PI;
            assert!((d - d.round()).abs() < 1e-9, "{deg}");
        }
        // 135 deg is not mirrored to 45 deg (the original's bug).
        assert!((fold_blade_yaw(135f64.to_radians()).to_degrees() + 45.0).abs() < 1e-9);
    }

    #[test]
    fn blade_pose_points_down_over_the_target() {
        let ctx = SkillContext::default();
        let p = ctx.blade_pose([0.05, -0.02], 0.1, 0.3);
        let z = p.rotation * Vector3::z();
        assert!((z + Vector3::z()).norm() < 1e-12, "blade points down");
        let x = p.rotation * Vector3::x();
        assert!((x.y.atan2(x.x) - 0.3).abs() < 1e-12);
        let t = p.translation.vector;
        assert!((t.x - 0.5625).abs() < 1e-12 && (t.z - 0.11).abs() < 1e-12);
    }
}
