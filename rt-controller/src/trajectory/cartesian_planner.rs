//! Time-optimal, jerk-limited Cartesian segments with Ruckig.
//!
//! A segment goes from rest at pose A to rest at pose B along a straight
//! line while the orientation turns about one fixed axis (slerp). Ruckig
//! times four synchronised degrees of freedom: x, y, z and the rotation
//! angle, each within its own velocity, acceleration and jerk limit; the
//! result is sampled once per control cycle into a [`SetpointBuffer`].

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robochop_shared::limits::{
    CART_A_MAX_M_S2, CART_DDW_MAX_RAD_S3, CART_DW_MAX_RAD_S2, CART_J_MAX_M_S3, CART_V_MAX_M_S,
    CART_W_MAX_RAD_S, CONTROL_PERIOD_S,
};
use ruckig::{InputParameter, Ruckig, Trajectory};
use serde::{Deserialize, Serialize};

use super::setpoint::{MAX_SETPOINTS, Setpoint, SetpointBuffer};

/// Velocity, acceleration and jerk limits of a Cartesian segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartesianLimits {
    /// TCP translation speed (along the straight line, not per axis), m/s.
    pub velocity_m_s: f64,
    /// TCP translation acceleration, m/s^2.
    pub acceleration_m_s2: f64,
    /// TCP translation jerk, m/s^3.
    pub jerk_m_s3: f64,
    /// Rotation speed, rad/s.
    pub angular_velocity_rad_s: f64,
    /// Rotation acceleration, rad/s^2.
    pub angular_acceleration_rad_s2: f64,
    /// Rotation jerk, rad/s^3.
    pub angular_jerk_rad_s3: f64,
}

impl Default for CartesianLimits {
    /// Well inside the Panda's Cartesian limits (1.7 m/s, 13 m/s^2, 6500
    /// m/s^3; 2.5 rad/s, 25 rad/s^2, 12500 rad/s^3): a kitchen task near
    /// produce and walls has no use for the arm's top speed, and gentle
    /// profiles keep the impedance tracking error small.
    fn default() -> Self {
        Self {
            velocity_m_s: 0.25,
            acceleration_m_s2: 1.0,
            jerk_m_s3: 8.0,
            angular_velocity_rad_s: 1.0,
            angular_acceleration_rad_s2: 4.0,
            angular_jerk_rad_s3: 40.0,
        }
    }
}

impl CartesianLimits {
    /// The limits clamped to the Panda's published Cartesian limits, or an
    /// error naming a non-positive or non-finite one.
    pub fn checked(&self) -> Result<CartesianLimits, PlanError> {
        let fields = [
            ("velocity_m_s", self.velocity_m_s, CART_V_MAX_M_S),
            ("acceleration_m_s2", self.acceleration_m_s2, CART_A_MAX_M_S2),
            ("jerk_m_s3", self.jerk_m_s3, CART_J_MAX_M_S3),
            (
                "angular_velocity_rad_s",
                self.angular_velocity_rad_s,
                CART_W_MAX_RAD_S,
            ),
            (
                "angular_acceleration_rad_s2",
                self.angular_acceleration_rad_s2,
                CART_DW_MAX_RAD_S2,
            ),
            (
                "angular_jerk_rad_s3",
                self.angular_jerk_rad_s3,
                CART_DDW_MAX_RAD_S3,
            ),
        ];
        let mut v = [0.0; 6];
        for (i, (name, value, max)) in fields.iter().enumerate() {
            if !(value.is_finite() && *value > 0.0) {
                return Err(PlanError::BadLimit(name));
            }
            v[i] = value.min(*max);
        }
        Ok(CartesianLimits {
            velocity_m_s: v[0],
            acceleration_m_s2: v[1],
            jerk_m_s3: v[2],
            angular_velocity_rad_s: v[3],
            angular_acceleration_rad_s2: v[4],
            angular_jerk_rad_s3: v[5],
        })
    }
}

/// Why a segment could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A limit is zero, negative or not finite.
    #[error("Cartesian limit {0} must be a positive number")]
    BadLimit(&'static str),
    /// A pose is not finite.
    #[error("segment pose is not finite")]
    NonFinitePose,
    /// Ruckig rejected the input.
    #[error("Ruckig could not time the segment: {0}")]
    Ruckig(String),
    /// The segment is longer than one buffer holds.
    #[error("segment lasts {duration_s:.1} s, more than the {max_s:.0} s a buffer holds")]
    TooLong {
        /// Planned duration, seconds.
        duration_s: f64,
        /// Largest duration, seconds.
        max_s: f64,
    },
}

/// Plans segments. Holds Ruckig's (allocating) state; lives off the
/// control thread.
pub struct CartesianPlanner {
    ruckig: Ruckig,
    input: InputParameter,
    trajectory: Trajectory,
}

impl Default for CartesianPlanner {
    fn default() -> Self {
        Self::new()
    }
}

impl CartesianPlanner {
    /// A planner for 4 synchronised DoF (x, y, z, rotation angle).
    pub fn new() -> Self {
        Self {
            ruckig: Ruckig::new_direct_and_offline(4),
            input: InputParameter::new(4),
            trajectory: Trajectory::new_direct(4),
        }
    }

    /// Plan from rest at `from` to rest at `to` and write one setpoint per
    /// control cycle into `out` (cleared first). Returns the duration, s.
    pub fn plan_into(
        &mut self,
        from: &Isometry3<f64>,
        to: &Isometry3<f64>,
        limits: &CartesianLimits,
        out: &mut SetpointBuffer,
    ) -> Result<f64, PlanError> {
        let limits = limits.checked()?;
        let p0 = from.translation.vector;
        let p1 = to.translation.vector;
        if !(p0.iter().chain(p1.iter()).all(|v| v.is_finite())
            && from
                .rotation
                .coords
                .iter()
                .chain(to.rotation.coords.iter())
                .all(|v| v.is_finite()))
        {
            return Err(PlanError::NonFinitePose);
        }
        // The rotation from A to B as one turn about a fixed base-frame axis.
        let delta = from.rotation.rotation_to(&to.rotation);
        let (axis, angle) = match delta.axis_angle() {
            Some((axis, angle)) => (axis.into_inner(), angle),
            None => (Vector3::z(), 0.0),
        };
        self.input.current_position = vec![p0.x, p0.y, p0.z, 0.0];
        self.input.current_velocity = vec![0.0; 4];
        self.input.current_acceleration = vec![0.0; 4];
        self.input.target_position = vec![p1.x, p1.y, p1.z, angle];
        self.input.target_velocity = vec![0.0; 4];
        self.input.target_acceleration = vec![0.0; 4];
        let (v, a, j) = (
            limits.velocity_m_s,
            limits.acceleration_m_s2,
            limits.jerk_m_s3,
        );
        let (w, dw, ddw) = (
            limits.angular_velocity_rad_s,
            limits.angular_acceleration_rad_s2,
            limits.angular_jerk_rad_s3,
        );
        // Each axis gets the limits in proportion to its share of the move,
        // so the TCP's speed (not each axis's) stays within the limit: the
        // speed guard judges the speed, and a diagonal move at the full
        // per-axis limit would run at sqrt(3) times it. The floor keeps
        // Ruckig's limits positive on axes that do not move.
        let d = p1 - p0;
        let share = if d.norm() > 1e-9 {
            d.abs() / d.norm()
        } else {
            Vector3::repeat(1.0)
        }
        .map(|s| s.max(1e-3));
        self.input.max_velocity = vec![v * share.x, v * share.y, v * share.z, w];
        self.input.max_acceleration = vec![a * share.x, a * share.y, a * share.z, dw];
        self.input.max_jerk = vec![j * share.x, j * share.y, j * share.z, ddw];
        let result = self.ruckig.calculate(&mut self.input, &mut self.trajectory);
        if !matches!(result, ruckig::Result::Working | ruckig::Result::Finished) {
            return Err(PlanError::Ruckig(format!("{result:?}")));
        }
        let duration_s = self.trajectory.get_duration();
        let cycles = (duration_s / CONTROL_PERIOD_S).ceil() as usize + 1;
        if cycles > MAX_SETPOINTS {
            return Err(PlanError::TooLong {
                duration_s,
                max_s: MAX_SETPOINTS as f64 * CONTROL_PERIOD_S,
            });
        }
        out.clear();
        for k in 0..cycles {
            let t = (k as f64 * CONTROL_PERIOD_S).min(duration_s);
            let (pos, vel, acc) = self.trajectory.at_time(t);
            // `delta` is a turn in the base frame (to = delta * from), so the
            // partial turn multiplies from the left and the angular velocity
            // is the base-frame axis times the angle's rate.
            let rot = UnitQuaternion::from_scaled_axis(axis * pos[3]) * from.rotation;
            let w_base = axis * vel[3];
            let pose = Isometry3::from_parts(Translation3::new(pos[0], pos[1], pos[2]), rot);
            let mut s = Setpoint::at_rest(&pose);
            s.velocity_m_s = [vel[0], vel[1], vel[2]];
            s.angular_velocity_rad_s = [w_base.x, w_base.y, w_base.z];
            s.acceleration_m_s2 = [acc[0], acc[1], acc[2]];
            out.push(s);
        }
        // End exactly at the target, at rest.
        if let Some(last) = out.as_slice().last().copied() {
            let mut end = Setpoint::at_rest(to);
            end.orientation_xyzw = fix_sign(&last.orientation_xyzw, &end.orientation_xyzw);
            out.truncate(out.len() - 1);
            out.push(end);
        }
        Ok(duration_s)
    }
}

/// The quaternion `q` with the sign that is nearest `reference`.
fn fix_sign(reference: &[f64; 4], q: &[f64; 4]) -> [f64; 4] {
    let dot: f64 = reference.iter().zip(q).map(|(a, b)| a * b).sum();
    if dot < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        *q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI),
        )
    }

    #[test]
    fn segment_starts_and_ends_at_rest_within_limits() {
        let mut planner = CartesianPlanner::new();
        let mut buf = SetpointBuffer::new();
        let limits = CartesianLimits::default();
        let a = pose(0.5, 0.0, 0.4, 0.0);
        let b = pose(0.6, 0.1, 0.2, 1.0);
        let d = planner.plan_into(&a, &b, &limits, &mut buf).expect("plans");
        assert!(d > 0.5 && d < 5.0, "{d}");
        let first = buf.at(0).expect("points");
        let last = buf.last().expect("points");
        assert!((first.pose().translation.vector - a.translation.vector).norm() < 1e-9);
        assert!((last.pose().translation.vector - b.translation.vector).norm() < 1e-9);
        assert!(last.pose().rotation.angle_to(&b.rotation) < 1e-9);
        for s in buf.as_slice() {
            // The TCP's speed, not only each axis's.
            assert!(s.velocity().norm() <= limits.velocity_m_s + 1e-6);
            assert!(s.angular_velocity().norm() <= limits.angular_velocity_rad_s + 1e-6);
        }
        // Consecutive setpoints agree with the velocities they carry.
        for w in buf.as_slice().windows(2) {
            let dp = w[1].pose().translation.vector - w[0].pose().translation.vector;
            assert!((dp / CONTROL_PERIOD_S - w[0].velocity()).norm() < 0.02);
        }
    }

    #[test]
    fn bad_limits_are_rejected() {
        let mut planner = CartesianPlanner::new();
        let mut buf = SetpointBuffer::new();
        let limits = CartesianLimits {
            velocity_m_s: 0.0,
            ..CartesianLimits::default()
        };
        let a = pose(0.5, 0.0, 0.4, 0.0);
        assert_eq!(
            planner.plan_into(&a, &a, &limits, &mut buf),
            Err(PlanError::BadLimit("velocity_m_s"))
        );
    }

    #[test]
    fn staying_put_is_a_short_segment() {
        let mut planner = CartesianPlanner::new();
        let mut buf = SetpointBuffer::new();
        let a = pose(0.5, 0.0, 0.4, 0.3);
        let d = planner
            .plan_into(&a, &a, &CartesianLimits::default(), &mut buf)
            .expect("plans");
        assert!(d < 1e-6);
        assert_eq!(buf.len(), 1);
    }
}
