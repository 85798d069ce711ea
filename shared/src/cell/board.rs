//! The cutting board: its walled area, the barrier walls and where it sits
//! in the robot base frame.
//!
//! Board frame: origin at the centre of the board surface, x forward (away
//! from the robot base), y left, z up, metres.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// The board, the walls around it and its placement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoardGeometry {
    /// Inside length of the walled area along board x, metres.
    pub inner_length_x_m: f64,
    /// Inside width of the walled area along board y, metres.
    pub inner_width_y_m: f64,
    /// Height of the barrier walls above the board surface, metres.
    pub wall_height_m: f64,
    /// Thickness of the barrier walls, metres.
    pub wall_thickness_m: f64,
    /// Position of the board-frame origin in the robot base frame, metres.
    pub origin_in_base_m: [f64; 3],
    /// Rotation of the board frame about base z, degrees.
    pub yaw_in_base_deg: f64,
}

impl Default for BoardGeometry {
    /// The paper's setup: about 0.35 m x 0.50 m inside the walls, centred on
    /// the original workspace (x 0.335..0.69 m, y -0.235..0.26 m in the base
    /// frame), board surface 1 cm above the robot's mounting plane.
    fn default() -> Self {
        Self {
            inner_length_x_m: 0.35,
            inner_width_y_m: 0.50,
            wall_height_m: 0.04,
            wall_thickness_m: 0.012,
            origin_in_base_m: [0.5125, 0.0125, 0.01],
            yaw_in_base_deg: 0.0,
        }
    }
}

impl BoardGeometry {
    /// Pose of the board frame in the robot base frame (`base_T_board`).
    pub fn base_t_board(&self) -> Isometry3<f64> {
        let [x, y, z] = self.origin_in_base_m;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::z_axis(),
                self.yaw_in_base_deg.to_radians(),
            ),
        )
    }

    /// Half extents of the walled area, metres (x, y).
    pub fn half_extents_m(&self) -> [f64; 2] {
        [self.inner_length_x_m / 2.0, self.inner_width_y_m / 2.0]
    }

    /// True when a board-frame point (x, y) lies inside the walls.
    pub fn contains_xy(&self, board_xy_m: [f64; 2]) -> bool {
        let [hx, hy] = self.half_extents_m();
        board_xy_m[0].abs() <= hx && board_xy_m[1].abs() <= hy
    }

    /// Board-frame point expressed in the robot base frame.
    pub fn board_to_base(&self, p_board_m: Point3<f64>) -> Point3<f64> {
        self.base_t_board() * p_board_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_matches_the_original_workspace() {
        let b = BoardGeometry::default();
        let lo = b.board_to_base(Point3::new(-0.175, -0.25, 0.0));
        let hi = b.board_to_base(Point3::new(0.175, 0.25, 0.0));
        assert!((lo.x - 0.3375).abs() < 1e-9 && (hi.x - 0.6875).abs() < 1e-9);
        assert!((lo.y + 0.2375).abs() < 1e-9 && (hi.y - 0.2625).abs() < 1e-9);
        assert!(b.contains_xy([0.17, -0.24]));
        assert!(!b.contains_xy([0.18, 0.0]));
    }
}
