//! Poses as people write them in a cell file: a position in metres and a
//! roll-pitch-yaw orientation in degrees (rotations about x, then y, then z
//! of the parent frame).

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// The pose with origin `position_m` and orientation `rpy_deg`.
pub fn pose_from_rpy_deg(position_m: [f64; 3], rpy_deg: [f64; 3]) -> Isometry3<f64> {
    let [r, p, y] = rpy_deg.map(f64::to_radians);
    Isometry3::from_parts(
        Translation3::new(position_m[0], position_m[1], position_m[2]),
        UnitQuaternion::from_euler_angles(r, p, y),
    )
}

/// Position (metres) and roll-pitch-yaw (degrees) of a pose: the inverse of
/// [`pose_from_rpy_deg`] up to rounding.
pub fn rpy_deg_of(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 3]) {
    let (r, p, y) = pose.rotation.euler_angles();
    let t = pose.translation.vector;
    (
        [t.x, t.y, t.z],
        [r.to_degrees(), p.to_degrees(), y.to_degrees()],
    )
}
