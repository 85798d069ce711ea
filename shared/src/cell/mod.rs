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
        self.board_values()
            .into_iter()
            .chain(self.camera_values())
            .chain(self.observe_values())
            .chain(self.blade_values())
            .find(|(_, value, rule)| !rule.admits(*value))
            .map(|(field, value, rule)| CellViolation {
                field,
                value,
                allowed: rule.allowed,
            })
    }

    fn board_values(&self) -> [(&'static str, f64, Rule); 8] {
        let b = &self.board;
        let [x, y, z] = b.origin_in_base_m;
        [
            ("board.inner_length_x_m", b.inner_length_x_m, BOARD_SIZE),
            ("board.inner_width_y_m", b.inner_width_y_m, BOARD_SIZE),
            ("board.wall_height_m", b.wall_height_m, POSITIVE),
            ("board.wall_thickness_m", b.wall_thickness_m, POSITIVE),
            ("board.origin_in_base_m[0]", x, REACH),
            ("board.origin_in_base_m[1]", y, REACH),
            ("board.origin_in_base_m[2]", z, REACH),
            ("board.yaw_in_base_deg", b.yaw_in_base_deg, ANGLE),
        ]
    }

    fn camera_values(&self) -> [(&'static str, f64, Rule); 12] {
        let c = &self.camera;
        let k = &c.intrinsics;
        let [x, y, z] = c.flange_t_camera_m;
        let [r, p, w] = c.flange_t_camera_rpy_deg;
        [
            ("camera.intrinsics.width", f64::from(k.width), PIXELS),
            ("camera.intrinsics.height", f64::from(k.height), PIXELS),
            ("camera.intrinsics.fx", k.fx, POSITIVE),
            ("camera.intrinsics.fy", k.fy, POSITIVE),
            ("camera.intrinsics.cx", k.cx, FINITE),
            ("camera.intrinsics.cy", k.cy, FINITE),
            ("camera.flange_t_camera_m[0]", x, MOUNT),
            ("camera.flange_t_camera_m[1]", y, MOUNT),
            ("camera.flange_t_camera_m[2]", z, MOUNT),
            ("camera.flange_t_camera_rpy_deg[0]", r, ANGLE),
            ("camera.flange_t_camera_rpy_deg[1]", p, ANGLE),
            ("camera.flange_t_camera_rpy_deg[2]", w, ANGLE),
        ]
    }

    fn observe_values(&self) -> [(&'static str, f64, Rule); 6] {
        let [x, y, z] = self.observe.tcp_position_m;
        let [r, p, w] = self.observe.tcp_rpy_deg;
        [
            ("observe.tcp_position_m[0]", x, REACH),
            ("observe.tcp_position_m[1]", y, REACH),
            ("observe.tcp_position_m[2]", z, REACH),
            ("observe.tcp_rpy_deg[0]", r, ANGLE),
            ("observe.tcp_rpy_deg[1]", p, ANGLE),
            ("observe.tcp_rpy_deg[2]", w, ANGLE),
        ]
    }

    fn blade_values(&self) -> [(&'static str, f64, Rule); 4] {
        let d = &self.blade;
        [
            ("blade.length_m", d.length_m, POSITIVE),
            ("blade.thickness_m", d.thickness_m, POSITIVE),
            ("blade.reach_m", d.reach_m, BLADE_REACH),
            ("blade.mass_kg", d.mass_kg, BLADE_MASS),
        ]
    }
}

/// What a value of a cell file may be: a finite number in a range.
#[derive(Debug, Clone, Copy)]
struct Rule {
    min: f64,
    max: f64,
    /// The minimum itself is not allowed (a size must be above 0).
    above_min: bool,
    allowed: &'static str,
}

impl Rule {
    fn admits(&self, v: f64) -> bool {
        v.is_finite()
            && v <= self.max
            && if self.above_min {
                v > self.min
            } else {
                v >= self.min
            }
    }
}

const FINITE: Rule = Rule {
    min: f64::MIN,
    max: f64::MAX,
    above_min: false,
    allowed: "a finite number",
};
const POSITIVE: Rule = Rule {
    min: 0.0,
    max: f64::MAX,
    above_min: true,
    allowed: "a finite number above 0",
};
const BOARD_SIZE: Rule = Rule {
    min: 0.0,
    max: 2.0,
    above_min: true,
    allowed: "above 0 and at most 2 m",
};
const MOUNT: Rule = Rule {
    min: -0.5,
    max: 0.5,
    above_min: false,
    allowed: "within 0.5 m of the flange",
};
const ANGLE: Rule = Rule {
    min: -360.0,
    max: 360.0,
    above_min: false,
    allowed: "an angle within +-360 deg",
};
const REACH: Rule = Rule {
    min: -1.5,
    max: 1.5,
    above_min: false,
    allowed: "within the arm's reach, 1.5 m",
};
const PIXELS: Rule = Rule {
    min: 1.0,
    max: 16384.0,
    above_min: false,
    allowed: "1 to 16384 pixels",
};
const BLADE_REACH: Rule = Rule {
    min: 0.0,
    max: 0.5,
    above_min: true,
    allowed: "above 0 and at most 0.5 m",
};
const BLADE_MASS: Rule = Rule {
    min: 0.0,
    max: crate::limits::PAYLOAD_MAX_KG,
    above_min: false,
    allowed: "0 to the arm's payload, 3 kg",
};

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
            Some("camera.flange_t_camera_rpy_deg[1]")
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
