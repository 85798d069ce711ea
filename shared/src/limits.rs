//! Published limits of the Franka Emika Panda (joint space, torque, Cartesian).
//!
//! Numbers from Franka's control-parameter tables; the controller clamps to
//! them before the robot would, and the plant enforces them as the robot does.

/// Number of joints of the arm.
pub const DOF: usize = 7;

/// Lower joint position limits, radians.
pub const Q_MIN_RAD: [f64; DOF] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint position limits, radians.
pub const Q_MAX_RAD: [f64; DOF] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Joint velocity limits, rad/s.
pub const DQ_MAX_RAD_S: [f64; DOF] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// Joint acceleration limits, rad/s^2.
pub const DDQ_MAX_RAD_S2: [f64; DOF] = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];
/// Joint jerk limits, rad/s^3.
pub const JERK_MAX_RAD_S3: [f64; DOF] = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0];
/// Joint torque limits, newton metres.
pub const TAU_MAX_NM: [f64; DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
/// Torque rate limit on every joint, newton metres per second.
pub const DTAU_MAX_NM_S: f64 = 1000.0;

/// Cartesian translation velocity limit, m/s.
pub const CART_V_MAX_M_S: f64 = 1.7;
/// Cartesian translation acceleration limit, m/s^2.
pub const CART_A_MAX_M_S2: f64 = 13.0;
/// Cartesian translation jerk limit, m/s^3.
pub const CART_J_MAX_M_S3: f64 = 6500.0;
/// Cartesian rotation velocity limit, rad/s.
pub const CART_W_MAX_RAD_S: f64 = 2.5;
/// Cartesian rotation acceleration limit, rad/s^2.
pub const CART_DW_MAX_RAD_S2: f64 = 25.0;
/// Cartesian rotation jerk limit, rad/s^3.
pub const CART_DDW_MAX_RAD_S3: f64 = 12500.0;

/// Rated payload of the Panda, kilograms (the tool counts against it).
pub const PAYLOAD_MAX_KG: f64 = 3.0;

/// Control period of the torque interface, seconds (1 kHz).
pub const CONTROL_PERIOD_S: f64 = 0.001;
/// Consecutive missed command cycles after which the robot stops with a
/// communication constraints violation (libfranka's behaviour).
pub const MAX_MISSED_COMMANDS: u32 = 20;

/// Home posture, radians: MuJoCo Menagerie's keyframe (0, 0, 0, -1.57079,
/// 0, 1.57079, -0.7853) written with exact fractions of pi.
pub const Q_HOME_RAD: [f64; DOF] = [
    0.0,
    0.0,
    0.0,
    -core::f64::consts::FRAC_PI_2,
    0.0,
    core::f64::consts::FRAC_PI_2,
    -core::f64::consts::FRAC_PI_4,
];

/// True when every joint of `q_rad` is inside the position limits.
pub fn within_joint_limits(q_rad: &[f64; DOF]) -> bool {
    q_rad
        .iter()
        .zip(Q_MIN_RAD.iter().zip(Q_MAX_RAD.iter()))
        .all(|(q, (lo, hi))| q >= lo && q <= hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_is_inside_limits() {
        assert!(within_joint_limits(&Q_HOME_RAD));
    }

    #[test]
    fn limits_are_ordered() {
        for i in 0..DOF {
            assert!(Q_MIN_RAD[i] < Q_MAX_RAD[i], "joint {}", i + 1);
        }
    }

    #[test]
    fn outside_is_detected() {
        let mut q = Q_HOME_RAD;
        q[3] = 0.0; // joint 4 must stay below -0.0698 rad
        assert!(!within_joint_limits(&q));
    }
}
