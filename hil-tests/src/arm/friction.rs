//! Joint friction of the Panda, Gaz et al. sigmoid model.

use serde::{Deserialize, Serialize};

/// Per-joint parameters of `tau_f(dq) = p1 / (1 + exp(-p2 (dq + p3))) - p1 / (1 + exp(-p2 p3))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GazFriction {
    /// Amplitude p1 per joint, newton metres.
    pub p1_nm: [f64; 7],
    /// Steepness p2 per joint, seconds per radian.
    pub p2_s_rad: [f64; 7],
    /// Velocity offset p3 per joint, rad/s.
    pub p3_rad_s: [f64; 7],
}

impl Default for GazFriction {
    /// The identified values of Gaz et al. (reference sheet).
    fn default() -> Self {
        Self {
            p1_nm: [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489],
            p2_s_rad: [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336],
            p3_rad_s: [
                0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526,
            ],
        }
    }
}

impl GazFriction {
    /// Friction torque of joint `i` at velocity `dq_rad_s`; it opposes the
    /// motion, so the plant subtracts it from the applied torque. Zero at rest
    /// by construction (the second term removes the offset).
    pub fn torque_nm(&self, i: usize, dq_rad_s: f64) -> f64 {
        let (p1, p2, p3) = (self.p1_nm[i], self.p2_s_rad[i], self.p3_rad_s[i]);
        p1 / (1.0 + (-p2 * (dq_rad_s + p3)).exp()) - p1 / (1.0 + (-p2 * p3).exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_is_zero_at_rest_and_opposes_motion() {
        let f = GazFriction::default();
        for i in 0..7 {
            assert!(f.torque_nm(i, 0.0).abs() < 1e-12);
            assert!(f.torque_nm(i, 1.0) > 0.0 && f.torque_nm(i, -1.0) < 0.0);
            // Saturates near p1 (Coulomb-like) at speed.
            assert!(f.torque_nm(i, 5.0) < f.p1_nm[i]);
        }
    }
}
