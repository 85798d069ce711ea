//! Cartesian impedance control of the blade TCP.
//!
//! `tau = J^T (-K e - D (J dq - v_d) + Lambda a_d + F_ff + F_i) + c(q, dq) + tau_ns`
//!
//! as libfranka's `cartesian_impedance_control` example, with three
//! additions a cutting task needs: the trajectory's velocity and
//! acceleration as feed-forward (so tracking a moving setpoint does not lag
//! by `D v / K`), a commanded feed-forward wrench (the cut presses down with
//! a set force), and a small clamped integral on the translation error that
//! removes the static offset an unmodelled load leaves. Gravity is left to
//! the robot, which compensates it itself. The orientation error is the
//! vector part of `q^-1 q_d`, sign-corrected and rotated to the base frame,
//! exactly as the example does.
//!
//! Everything is on the stack: the law runs inside the 1 kHz cycle.

use nalgebra::{Matrix6, SMatrix, UnitQuaternion, Vector3, Vector6};
use robochop_shared::model::{JointVector, ModelUpdate};
use serde::{Deserialize, Serialize};

use crate::trajectory::Setpoint;

/// Stiffness and damping of the impedance, per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImpedanceGains {
    /// Translational stiffness along base x, y, z, N/m.
    pub translational_stiffness_n_m: [f64; 3],
    /// Rotational stiffness about base x, y, z, Nm/rad.
    pub rotational_stiffness_nm_rad: [f64; 3],
    /// Damping ratio; 1.0 is critical damping against the arm's actual
    /// Cartesian inertia at the current configuration.
    pub damping_ratio: f64,
    /// Integral gain on the translation error, 1/s (0 switches it off).
    pub integral_gain_per_s: f64,
    /// Largest force the integral may add, newtons.
    pub integral_limit_n: f64,
    /// Null-space stiffness pulling the joints towards the posture, Nm/rad.
    pub nullspace_stiffness_nm_rad: f64,
    /// Use the trajectory's acceleration as feed-forward (Lambda a_d).
    pub acceleration_feedforward: bool,
}

impl Default for ImpedanceGains {
    /// Stiff enough to track within a couple of millimetres against the
    /// plant's model errors and friction, soft enough that contact with
    /// produce and board stays gentle, and far from the limits of a 1 kHz
    /// discrete loop (omega dt around 0.05).
    fn default() -> Self {
        Self {
            translational_stiffness_n_m: [3000.0, 3000.0, 3000.0],
            rotational_stiffness_nm_rad: [150.0, 150.0, 150.0],
            damping_ratio: 1.0,
            integral_gain_per_s: 8.0,
            integral_limit_n: 15.0,
            nullspace_stiffness_nm_rad: 10.0,
            acceleration_feedforward: true,
        }
    }
}

/// What the law needs besides the model for one cycle.
#[derive(Debug, Clone, Copy)]
pub struct ImpedanceInput<'a> {
    /// Joint positions, radians.
    pub q_rad: &'a [f64; 7],
    /// Joint velocities, rad/s.
    pub dq_rad_s: &'a [f64; 7],
    /// Desired TCP motion.
    pub setpoint: &'a Setpoint,
    /// Feed-forward wrench on the environment at the TCP, base frame (N, Nm).
    pub wrench_ff: Vector6<f64>,
    /// Translational stiffness to use this cycle (a press phase softens z).
    pub translational_stiffness_n_m: [f64; 3],
    /// Run the integral this cycle (off in contact phases).
    pub integrate: bool,
}

/// Diagnostics of one cycle of the law.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImpedanceDiagnostics {
    /// Position error (actual - desired), metres, base frame.
    pub position_error_m: Vector3<f64>,
    /// Orientation error angle, radians.
    pub orientation_error_rad: f64,
    /// TCP linear velocity, m/s.
    pub tcp_velocity_m_s: Vector3<f64>,
}

/// The impedance law with its integral state and posture.
#[derive(Debug, Clone)]
pub struct CartesianImpedance {
    gains: ImpedanceGains,
    q_nullspace_rad: JointVector,
    integral_n: Vector3<f64>,
    period_s: f64,
}

impl CartesianImpedance {
    /// A law with `gains`, a null-space posture and the control period.
    pub fn new(gains: ImpedanceGains, q_nullspace_rad: [f64; 7], period_s: f64) -> Self {
        Self {
            gains,
            q_nullspace_rad: JointVector::from(q_nullspace_rad),
            integral_n: Vector3::zeros(),
            period_s,
        }
    }

    /// The gains.
    pub fn gains(&self) -> &ImpedanceGains {
        &self.gains
    }

    /// Forget the integral (at a new segment or after a stop).
    pub fn reset_integral(&mut self) {
        self.integral_n = Vector3::zeros();
    }

    /// The joint torques for this cycle (before limits).
    pub fn torque(
        &mut self,
        m: &ModelUpdate,
        input: &ImpedanceInput<'_>,
    ) -> (JointVector, ImpedanceDiagnostics) {
        let j = &m.zero_jacobian_ee;
        let dq = JointVector::from(*input.dq_rad_s);
        let q = JointVector::from(*input.q_rad);
        let sp = input.setpoint;
        let pose_d = sp.pose();

        // Error: position and orientation (libfranka's convention).
        let p = m.o_t_ee.translation.vector;
        let mut error = Vector6::zeros();
        let e_p = p - pose_d.translation.vector;
        error.fixed_rows_mut::<3>(0).copy_from(&e_p);
        let mut orientation = m.o_t_ee.rotation;
        if orientation.coords.dot(&pose_d.rotation.coords) < 0.0 {
            orientation = UnitQuaternion::new_unchecked(-orientation.into_inner());
        }
        let e_q = orientation.inverse() * pose_d.rotation;
        let e_r = -(orientation.to_rotation_matrix() * e_q.imag());
        error.fixed_rows_mut::<3>(3).copy_from(&e_r);

        // Cartesian inertia Lambda = (J M^-1 J^T)^-1, for damping and feed-forward.
        let lambda = cartesian_inertia(&m.mass, j);
        let k = stiffness(
            &input.translational_stiffness_n_m,
            &self.gains.rotational_stiffness_nm_rad,
        );
        let d = damping(&k, &lambda, self.gains.damping_ratio);

        let twist = j * dq;
        let mut twist_d = Vector6::zeros();
        twist_d.fixed_rows_mut::<3>(0).copy_from(&sp.velocity());
        twist_d
            .fixed_rows_mut::<3>(3)
            .copy_from(&sp.angular_velocity());

        if input.integrate && self.gains.integral_gain_per_s > 0.0 {
            // Integrate the restoring force K e, clamped (anti-windup).
            let kp = Vector3::new(k[(0, 0)], k[(1, 1)], k[(2, 2)]);
            self.integral_n -=
                kp.component_mul(&e_p) * (self.gains.integral_gain_per_s * self.period_s);
            // `max(0)` maps a NaN or negative limit to none, so the clamp
            // never panics (the loader refuses such a limit anyway).
            let lim = self.gains.integral_limit_n.max(0.0);
            self.integral_n = self.integral_n.map(|v| v.clamp(-lim, lim));
        }
        let mut wrench = -k * error - d * (twist - twist_d) + input.wrench_ff;
        {
            let mut force = wrench.fixed_rows_mut::<3>(0);
            force += self.integral_n;
        }
        if self.gains.acceleration_feedforward {
            let mut acc = Vector6::zeros();
            acc.fixed_rows_mut::<3>(0).copy_from(&sp.acceleration());
            wrench += lambda * acc;
        }
        let tau_task = j.transpose() * wrench;

        // Null space: a posture spring that does not disturb the TCP.
        let k_ns = self.gains.nullspace_stiffness_nm_rad;
        let d_ns = 2.0 * k_ns.sqrt();
        let jt_pinv = pseudo_inverse_of_transpose(j);
        let projector = SMatrix::<f64, 7, 7>::identity() - j.transpose() * jt_pinv;
        let tau_ns = projector * ((self.q_nullspace_rad - q) * k_ns - dq * d_ns);

        let diag = ImpedanceDiagnostics {
            position_error_m: e_p,
            orientation_error_rad: e_q.angle(),
            tcp_velocity_m_s: twist.fixed_rows::<3>(0).into_owned(),
        };
        (tau_task + tau_ns + m.coriolis_nm, diag)
    }
}

fn stiffness(trans: &[f64; 3], rot: &[f64; 3]) -> Matrix6<f64> {
    Matrix6::from_diagonal(&Vector6::new(
        trans[0], trans[1], trans[2], rot[0], rot[1], rot[2],
    ))
}

/// D = 2 zeta sqrt(K_ii Lambda_ii) on the diagonal: critical damping of each
/// axis against the arm's own inertia along it.
fn damping(k: &Matrix6<f64>, lambda: &Matrix6<f64>, zeta: f64) -> Matrix6<f64> {
    let mut d = Matrix6::zeros();
    for i in 0..6 {
        d[(i, i)] = 2.0 * zeta * (k[(i, i)] * lambda[(i, i)].max(1e-3)).sqrt();
    }
    d
}

/// Lambda = (J M^-1 J^T)^-1, with a small regularisation near singularities.
fn cartesian_inertia(mass: &SMatrix<f64, 7, 7>, j: &SMatrix<f64, 6, 7>) -> Matrix6<f64> {
    let m_inv_jt = match mass.cholesky() {
        Some(ch) => ch.solve(&j.transpose()),
        None => return Matrix6::identity(),
    };
    let inv = j * m_inv_jt + Matrix6::identity() * 1e-6;
    inv.try_inverse().unwrap_or_else(Matrix6::identity)
}

/// pinv(J^T) = (J J^T)^-1 J, damped near singularities.
fn pseudo_inverse_of_transpose(j: &SMatrix<f64, 6, 7>) -> SMatrix<f64, 6, 7> {
    let jjt = j * j.transpose() + Matrix6::identity() * 1e-6;
    match jjt.try_inverse() {
        Some(inv) => inv * j,
        None => SMatrix::zeros(),
    }
}
