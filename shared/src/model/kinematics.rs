//! Forward kinematics of the modified DH chain and geometric Jacobians.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::params::{DH_JOINTS, FLANGE_D_M};
use super::{Frame, Jacobian};

/// Poses of every link frame for one joint configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Rotation of frame i relative to frame i-1 (index 0 = joint 1).
    pub(crate) local_r: [Matrix3<f64>; 7],
    /// Origin of frame i in frame i-1, metres.
    pub(crate) local_p: [Vector3<f64>; 7],
    /// Rotation of frame i in the base frame.
    base_r: [Matrix3<f64>; 7],
    /// Origin of frame i in the base frame, metres.
    base_p: [Vector3<f64>; 7],
    /// Joint-7 frame to end effector.
    j7_t_ee: Isometry3<f64>,
}

impl Kinematics {
    /// Compute every frame for `q` (radians).
    pub fn new(q: &[f64; 7], j7_t_ee: &Isometry3<f64>) -> Self {
        let mut local_r = [Matrix3::identity(); 7];
        let mut local_p = [Vector3::zeros(); 7];
        let mut base_r = [Matrix3::identity(); 7];
        let mut base_p = [Vector3::zeros(); 7];
        let mut r_prev = Matrix3::identity();
        let mut p_prev = Vector3::zeros();
        for i in 0..7 {
            let row = DH_JOINTS[i];
            let (sa, ca) = libm::sincos(row.alpha_rad);
            let (sq, cq) = libm::sincos(q[i]);
            // RotX(alpha) * RotZ(q), written out.
            let r = Matrix3::new(cq, -sq, 0.0, ca * sq, ca * cq, -sa, sa * sq, sa * cq, ca);
            // TransX(a) then RotX(alpha) * (0, 0, d).
            let p = Vector3::new(row.a_m, -sa * row.d_m, ca * row.d_m);
            p_prev += r_prev * p;
            r_prev *= r;
            local_r[i] = r;
            local_p[i] = p;
            base_r[i] = r_prev;
            base_p[i] = p_prev;
        }
        Self {
            local_r,
            local_p,
            base_r,
            base_p,
            j7_t_ee: *j7_t_ee,
        }
    }

    /// Rotation and origin of link frame `i` (0-based) in the base frame.
    pub fn link(&self, i: usize) -> (Matrix3<f64>, Vector3<f64>) {
        (self.base_r[i], self.base_p[i])
    }

    /// Rotation and origin of `frame` in the base frame.
    pub fn frame(&self, frame: Frame) -> (Matrix3<f64>, Vector3<f64>) {
        match frame {
            Frame::Flange => {
                let (r, p) = self.link(6);
                (r, p + r.column(2) * FLANGE_D_M)
            }
            Frame::EndEffector => {
                let (r, p) = self.link(6);
                let r_ee = self.j7_t_ee.rotation.to_rotation_matrix();
                (r * r_ee.matrix(), p + r * self.j7_t_ee.translation.vector)
            }
            other => self.link(other.joints_moving() - 1),
        }
    }

    /// Pose of `frame` in the base frame.
    pub fn pose(&self, frame: Frame) -> Isometry3<f64> {
        let (r, p) = self.frame(frame);
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        Isometry3::from_parts(Translation3::from(p), rot)
    }

    /// Geometric Jacobian of `frame`'s origin, base frame.
    pub fn zero_jacobian(&self, frame: Frame) -> Jacobian {
        let (_, point) = self.frame(frame);
        let mut j = Jacobian::zeros();
        for i in 0..frame.joints_moving() {
            let z: Vector3<f64> = self.base_r[i].column(2).into();
            let v = z.cross(&(point - self.base_p[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }
}
