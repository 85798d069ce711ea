//! The work cell: everything physical that the controller, the vision host
//! and the plant must agree on, described once.
//!
//! - [`board`]: the cutting board, its walls and its placement in the base frame.
//! - [`camera`]: the wrist camera's intrinsics and hand-eye mount.
//! - [`observe`]: the overhead pose the arm holds to look at the board.
//! - the blade on the flange: [`crate::model::BladeDimensions`].
//!
//! Every process loads the same `cell.toml` (`--cell FILE`; the defaults are
//! the plant's cell, written out in `deploy/cell.toml`), so a lab measures its
//! cell once and no process can drift from another.

pub mod board;
pub mod camera;
#[cfg(feature = "std")]
mod file;
pub mod observe;
pub mod pose;

use serde::{Deserialize, Serialize};

pub use board::BoardGeometry;
pub use camera::{PinholeIntrinsics, WristCamera, project_board_point};
#[cfg(feature = "std")]
pub use file::CellError;
pub use observe::{ObservePose, default_observe_flange_pose_base};

use crate::model::{BladeDimensions, Tool};

/// The work cell.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorkCell {
    /// The board, its walls and where it sits (`[board]`).
    pub board: BoardGeometry,
    /// The wrist camera (`[camera]`, `[camera.intrinsics]`).
    pub camera: WristCamera,
    /// The overhead observe pose (`[observe]`).
    pub observe: ObservePose,
    /// The chopping blade on the flange (`[blade]`).
    pub blade: BladeDimensions,
}

/// A value of a cell file outside what the cell can physically be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellViolation {
    /// Dotted path of the field, e.g. `board.inner_length_x_m`.
    pub field: &'static str,
    /// The value found.
    pub value: f64,
    /// What is allowed, in words.
    pub allowed: &'static str,
}

impl WorkCell {
    /// The blade as a tool on the flange (its inertia and its TCP).
    pub fn tool(&self) -> Tool {
        Tool::blade(&self.blade)
    }

    /// The first value that no real cell can have: not finite, not
    /// positive where a size must be, a heavier blade than the arm carries.
    pub fn violation(&self) -> Option<CellViolation> {
        self.checks()
            .into_iter()
            .find(|(_, v, ok, _)| !ok(*v))
            .map(|(field, value, _, allowed)| CellViolation {
                field,
                value,
                allowed,
            })
    }

    fn checks(&self) -> [(&'static str, f64, fn(f64) -> bool, &'static str); 26] {
        let b = &self.board;
        let c = &self.camera;
        let k = &c.intrinsics;
        let o = &self.observe;
        let d = &self.blade;
        let finite: fn(f64) -> bool = f64::is_finite;
        let positive: fn(f64) -> bool = |v| v.is_finite() && v > 0.0;
        let board_size: fn(f64) -> bool = |v| v.is_finite() && v > 0.0 && v <= 2.0;
        let mount: fn(f64) -> bool = |v| v.is_finite() && v.abs() <= 0.5;
        let angle: fn(f64) -> bool = |v| v.is_finite() && v.abs() <= 360.0;
        let reach: fn(f64) -> bool = |v| v.is_finite() && v.abs() <= 1.5;
        let pixels: fn(f64) -> bool = |v| v >= 1.0 && v <= 16384.0;
        let blade_mass: fn(f64) -> bool =
            |v| v.is_finite() && (0.0..=crate::limits::PAYLOAD_MAX_KG).contains(&v);
        const SIZE: &str = "a finite number above 0 and at most 2 m";
        const MOUNT: &str = "a finite number within 0.5 m of the flange";
        const ANGLE: &str = "a finite angle within +-360 deg";
        const REACH: &str = "a finite number within the arm's reach (1.5 m)";
        [
            (
                "board.inner_length_x_m",
                b.inner_length_x_m,
                board_size,
                SIZE,
            ),
            ("board.inner_width_y_m", b.inner_width_y_m, board_size, SIZE),
            (
                "board.wall_height_m",
                b.wall_height_m,
                positive,
                "a finite number above 0",
            ),
            (
                "board.wall_thickness_m",
                b.wall_thickness_m,
                positive,
                "a finite number above 0",
            ),
            (
                "board.origin_in_base_m[0]",
                b.origin_in_base_m[0],
                reach,
                REACH,
            ),
            (
                "board.origin_in_base_m[1]",
                b.origin_in_base_m[1],
                reach,
                REACH,
            ),
            (
                "board.origin_in_base_m[2]",
                b.origin_in_base_m[2],
                reach,
                REACH,
            ),
            ("board.yaw_in_base_deg", b.yaw_in_base_deg, angle, ANGLE),
            (
                "camera.intrinsics.width",
                f64::from(k.width),
                pixels,
                "1 to 16384 pixels",
            ),
            (
                "camera.intrinsics.height",
                f64::from(k.height),
                pixels,
                "1 to 16384 pixels",
            ),
            (
                "camera.intrinsics.fx",
                k.fx,
                positive,
                "a finite number of pixels above 0",
            ),
            (
                "camera.intrinsics.fy",
                k.fy,
                positive,
                "a finite number of pixels above 0",
            ),
            (
                "camera.intrinsics.cx",
                k.cx,
                finite,
                "a finite number of pixels",
            ),
            (
                "camera.intrinsics.cy",
                k.cy,
                finite,
                "a finite number of pixels",
            ),
            (
                "camera.flange_t_camera_m[0]",
                c.flange_t_camera_m[0],
                mount,
                MOUNT,
            ),
            (
                "camera.flange_t_camera_m[1]",
                c.flange_t_camera_m[1],
                mount,
                MOUNT,
            ),
            (
                "camera.flange_t_camera_m[2]",
                c.flange_t_camera_m[2],
                mount,
                MOUNT,
            ),
            (
                "camera.flange_t_camera_rpy_deg",
                max_abs(c.flange_t_camera_rpy_deg),
                angle,
                ANGLE,
            ),
            (
                "observe.tcp_position_m[0]",
                o.tcp_position_m[0],
                reach,
                REACH,
            ),
            (
                "observe.tcp_position_m[1]",
                o.tcp_position_m[1],
                reach,
                REACH,
            ),
            (
                "observe.tcp_position_m[2]",
                o.tcp_position_m[2],
                reach,
                REACH,
            ),
            ("observe.tcp_rpy_deg", max_abs(o.tcp_rpy_deg), angle, ANGLE),
            (
                "blade.length_m",
                d.length_m,
                positive,
                "a finite number above 0",
            ),
            (
                "blade.thickness_m",
                d.thickness_m,
                positive,
                "a finite number above 0",
            ),
            (
                "blade.reach_m",
                d.reach_m,
                |v| v.is_finite() && v > 0.0 && v <= 0.5,
                "above 0 and at most 0.5 m",
            ),
            (
                "blade.mass_kg",
                d.mass_kg,
                blade_mass,
                "0 to the arm's payload, 3 kg",
            ),
        ]
    }
}

/// The entry of largest magnitude (NaN if any entry is NaN).
fn max_abs(v: [f64; 3]) -> f64 {
    v.into_iter().fold(0.0, |m: f64, x| {
        if x.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(x.abs())
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    #[test]
    fn the_default_cell_is_valid() {
        assert_eq!(WorkCell::default().violation(), None);
    }

    #[test]
    fn a_nan_or_a_negative_size_is_named() {
        let mut cell = WorkCell::default();
        cell.board.inner_width_y_m = -0.3;
        let v = cell.violation().expect("refused");
        assert_eq!(v.field, "board.inner_width_y_m");
        let mut cell = WorkCell::default();
        cell.camera.flange_t_camera_rpy_deg[1] = f64::NAN;
        assert_eq!(
            cell.violation().map(|v| v.field),
            Some("camera.flange_t_camera_rpy_deg")
        );
        let mut cell = WorkCell::default();
        cell.blade.mass_kg = 5.0;
        assert_eq!(cell.violation().map(|v| v.field), Some("blade.mass_kg"));
    }

    /// The cell's poses are built from degrees; they must equal, bit for
    /// bit, the poses the plant and the controller were tuned with (a
    /// quarter turn about z, a half turn about x), so that every seeded run
    /// replays exactly.
    #[test]
    fn degrees_give_the_exact_turns() {
        let mount = WristCamera::default().flange_t_camera();
        let exact = Isometry3::from_parts(
            Translation3::new(-0.0375, -0.05, 0.03),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), core::f64::consts::FRAC_PI_2),
        );
        assert_eq!(mount, exact);
        let half = pose::pose_from_rpy_deg([0.0; 3], [180.0, 0.0, 0.0]);
        let exact = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI);
        assert_eq!(half.rotation, exact);
    }

    #[test]
    fn the_observe_pose_looks_straight_down_at_the_board_centre() {
        let cell = WorkCell::default();
        let base_t_board = cell.board.base_t_board();
        let base_t_camera = cell
            .camera
            .base_t_camera(&default_observe_flange_pose_base());
        let board_t_camera = base_t_board.inverse() * base_t_camera;
        let axis = board_t_camera.rotation * Vector3::z();
        assert!((axis - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        let o = board_t_camera.translation.vector;
        assert!(o.x.abs() < 1e-9 && o.y.abs() < 1e-9 && (o.z - 0.58).abs() < 1e-9);
        let tcp = cell.observe.base_t_tcp();
        let flange = default_observe_flange_pose_base() * Isometry3::translation(0.0, 0.0, 0.15);
        assert!((tcp.translation.vector - flange.translation.vector).norm() < 1e-12);
    }
}
