//! The overhead observe pose: where the arm holds the wrist camera to look
//! at the whole board.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::pose::{pose_from_rpy_deg, rpy_deg_of};
use crate::model::BladeDimensions;

/// The observe pose of the tool centre point (the blade edge), base frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservePose {
    /// TCP position, base frame, metres.
    pub tcp_position_m: [f64; 3],
    /// TCP orientation, roll-pitch-yaw in degrees, base frame.
    pub tcp_rpy_deg: [f64; 3],
}

impl Default for ObservePose {
    /// [`default_observe_flange_pose_base`] with the default blade.
    fn default() -> Self {
        let reach = BladeDimensions::default().reach_m;
        let tcp = default_observe_flange_pose_base() * Isometry3::translation(0.0, 0.0, reach);
        let (tcp_position_m, tcp_rpy_deg) = rpy_deg_of(&tcp);
        Self {
            tcp_position_m,
            tcp_rpy_deg,
        }
    }
}

impl ObservePose {
    /// The TCP pose, base frame.
    pub fn base_t_tcp(&self) -> Isometry3<f64> {
        pose_from_rpy_deg(self.tcp_position_m, self.tcp_rpy_deg)
    }
}

/// The default overhead observe pose of the flange in the robot base frame.
///
/// Flange z points straight down (a half turn about base x, so flange x stays
/// along base x). With the default camera mount the camera is then at base
/// (0.5125, 0.0125, 0.59), 0.58 m straight above the centre of the default
/// board, and sees all four walls of the 640x480 image with about 20 px to
/// spare (room for a few mm and a degree of pose jitter). The blade tip is
/// at base z 0.47, far above the produce.
pub fn default_observe_flange_pose_base() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.55, -0.0375, 0.62),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI),
    )
}
