//! The camera calibration vision needs to put pixels on the board:
//! intrinsics, the hand-eye transform, the tool transform and the board's
//! placement, as a TOML section.
//!
//! The defaults are the plant's (the D415 at 640x480 on the default wrist
//! mount, the 0.15 m blade, the board at its default place); a test checks
//! them against the plant so the two cannot drift apart. A real cell puts
//! its own calibration in the vision-host configuration.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::board_projection::{BoardProjector, PinholeIntrinsics};
use crate::error::VisionError;

/// Calibration of the wrist camera and the board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Calibration {
    /// Camera intrinsics (`[calibration.intrinsics]`: width, height, fx,
    /// fy, cx, cy in pixels).
    pub intrinsics: PinholeIntrinsics,
    /// Camera origin in the flange frame (hand-eye calibration), m.
    pub flange_t_camera_m: [f64; 3],
    /// Camera orientation in the flange frame, roll-pitch-yaw, degrees.
    pub flange_t_camera_rpy_deg: [f64; 3],
    /// The frame header's pose is this point in the flange frame (the tool
    /// centre point, libfranka's `F_T_EE`), m.
    pub flange_t_ee_m: [f64; 3],
    /// Orientation of that frame in the flange frame, roll-pitch-yaw, degrees.
    pub flange_t_ee_rpy_deg: [f64; 3],
    /// Board frame origin (board centre, on its surface) in the robot base
    /// frame, m.
    pub board_origin_in_base_m: [f64; 3],
    /// Board yaw about base z, degrees.
    pub board_yaw_in_base_deg: f64,
}

impl Default for Calibration {
    /// The plant's camera, tool and board.
    fn default() -> Self {
        Self {
            intrinsics: PinholeIntrinsics::d415_640x480(),
            flange_t_camera_m: [-0.0375, -0.05, 0.03],
            flange_t_camera_rpy_deg: [0.0, 0.0, 90.0],
            flange_t_ee_m: [0.0, 0.0, 0.15],
            flange_t_ee_rpy_deg: [0.0, 0.0, 0.0],
            board_origin_in_base_m: [0.5125, 0.0125, 0.01],
            board_yaw_in_base_deg: 0.0,
        }
    }
}

fn pose(t: [f64; 3], rpy_deg: [f64; 3]) -> Isometry3<f64> {
    let [r, p, y] = rpy_deg.map(f64::to_radians);
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(r, p, y),
    )
}

impl Calibration {
    /// Checks that every number is finite and the image is not empty.
    pub fn validate(&self) -> Result<(), VisionError> {
        let k = &self.intrinsics;
        let nums = [k.fx, k.fy, k.cx, k.cy, self.board_yaw_in_base_deg]
            .into_iter()
            .chain(self.flange_t_camera_m)
            .chain(self.flange_t_camera_rpy_deg)
            .chain(self.flange_t_ee_m)
            .chain(self.flange_t_ee_rpy_deg)
            .chain(self.board_origin_in_base_m);
        if nums.into_iter().any(|v| !v.is_finite()) {
            return Err(VisionError::InvalidConfig(
                "calibration: every value must be a finite number".to_string(),
            ));
        }
        if k.width == 0 || k.height == 0 || k.fx <= 0.0 || k.fy <= 0.0 {
            return Err(VisionError::InvalidConfig(
                "calibration: width, height, fx and fy must be positive".to_string(),
            ));
        }
        Ok(())
    }

    /// The projector for this calibration.
    pub fn projector(&self) -> BoardProjector {
        BoardProjector::new(
            self.intrinsics,
            BoardProjector::ee_t_camera_from_flange(
                &pose(self.flange_t_ee_m, self.flange_t_ee_rpy_deg),
                &pose(self.flange_t_camera_m, self.flange_t_camera_rpy_deg),
            ),
            BoardProjector::base_t_board_from(
                self.board_origin_in_base_m,
                self.board_yaw_in_base_deg,
            ),
        )
    }
}
