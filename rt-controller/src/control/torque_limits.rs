//! What the command stream obeys before the robot has to: torque
//! saturation, torque-rate limiting (libfranka's `limitRate` for torques)
//! and an optional first-order low-pass filter (libfranka's
//! `lowpassFilter`, default cut-off 100 Hz).

use robochop_shared::limits::{CONTROL_PERIOD_S, DTAU_MAX_NM_S, TAU_MAX_NM};
use robochop_shared::model::JointVector;
use serde::{Deserialize, Serialize};

/// Configuration of the limiter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TorqueLimitsConfig {
    /// Share of the robot's torque limits the controller may use (0..1].
    pub torque_margin: f64,
    /// Torque rate limit, Nm/s (the robot's is 1000).
    pub rate_limit_nm_s: f64,
    /// Low-pass cut-off, hertz; `None` switches the filter off.
    pub lowpass_cutoff_hz: Option<f64>,
}

impl Default for TorqueLimitsConfig {
    fn default() -> Self {
        // A hair inside the robot's rate limit so rounding never trips it.
        Self {
            torque_margin: 1.0,
            rate_limit_nm_s: 0.99 * DTAU_MAX_NM_S,
            lowpass_cutoff_hz: None,
        }
    }
}

/// Saturation, rate limit and filter with their state.
#[derive(Debug, Clone)]
pub struct TorqueLimiter {
    /// Largest torque per joint, Nm (the robot's times the margin).
    saturation_nm: [f64; 7],
    /// Largest change per cycle, Nm.
    max_step_nm: f64,
    last: JointVector,
    filtered: JointVector,
    alpha: f64,
}

impl TorqueLimiter {
    /// A limiter starting from zero torque.
    pub fn new(config: TorqueLimitsConfig) -> Self {
        // libfranka's filter gain: alpha = dt / (dt + 1 / (2 pi fc)).
        let alpha = match config.lowpass_cutoff_hz {
            Some(fc) if fc > 0.0 && fc.is_finite() => {
                let tau = 1.0 / (core::f64::consts::TAU * fc);
                CONTROL_PERIOD_S / (CONTROL_PERIOD_S + tau)
            }
            _ => 1.0,
        };
        // The loader refuses a NaN, negative or oversized limit
        // (`config::checks`); here such a value becomes the safe end (no
        // torque, no change), so `f64::clamp` in the 1 kHz path never sees
        // an inverted or NaN range and the limits can never loosen.
        let margin = if config.torque_margin.is_finite() {
            config.torque_margin.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let rate_nm_s = if config.rate_limit_nm_s.is_finite() {
            config.rate_limit_nm_s.clamp(0.0, DTAU_MAX_NM_S)
        } else {
            0.0
        };
        Self {
            saturation_nm: TAU_MAX_NM.map(|t| t * margin),
            max_step_nm: rate_nm_s * CONTROL_PERIOD_S,
            last: JointVector::zeros(),
            filtered: JointVector::zeros(),
            alpha,
        }
    }

    /// The last command sent.
    pub fn last(&self) -> &JointVector {
        &self.last
    }

    /// Start from `tau` (e.g. what the robot reports as last commanded).
    pub fn reset_to(&mut self, tau: &JointVector) {
        self.last = *tau;
        self.filtered = *tau;
    }

    /// The command for this cycle: filtered, saturated, rate limited.
    /// Non-finite inputs hold the last command.
    pub fn apply(&mut self, desired: &JointVector) -> JointVector {
        let max_step = self.max_step_nm;
        let mut out = JointVector::zeros();
        for i in 0..7 {
            let d = if desired[i].is_finite() {
                desired[i]
            } else {
                self.last[i]
            };
            self.filtered[i] += self.alpha * (d - self.filtered[i]);
            let limit = self.saturation_nm[i];
            let sat = self.filtered[i].clamp(-limit, limit);
            out[i] = sat.clamp(self.last[i] - max_step, self.last[i] + max_step);
        }
        self.last = out;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_rate_limited_and_saturated() {
        let mut l = TorqueLimiter::new(TorqueLimitsConfig::default());
        let want = JointVector::from([200.0, -200.0, 5.0, 0.0, 50.0, -50.0, 0.5]);
        let first = l.apply(&want);
        assert!((first[0] - 0.99).abs() < 1e-12 && (first[1] + 0.99).abs() < 1e-12);
        assert!((first[6] - 0.5).abs() < 1e-12, "small steps pass");
        for _ in 0..200 {
            l.apply(&want);
        }
        let settled = *l.last();
        assert!((settled[0] - 87.0).abs() < 1e-9 && (settled[4] - 12.0).abs() < 1e-9);
    }

    #[test]
    fn nan_holds_the_last_command() {
        let mut l = TorqueLimiter::new(TorqueLimitsConfig::default());
        l.apply(&JointVector::repeat(0.5));
        let out = l.apply(&JointVector::repeat(f64::NAN));
        assert!(out.iter().all(|v| (*v - 0.5).abs() < 1e-12));
    }

    #[test]
    fn the_filter_smooths() {
        let config = TorqueLimitsConfig {
            lowpass_cutoff_hz: Some(10.0),
            ..TorqueLimitsConfig::default()
        };
        let mut l = TorqueLimiter::new(config);
        let out = l.apply(&JointVector::repeat(0.5));
        assert!(out[0] > 0.0 && out[0] < 0.05, "{}", out[0]);
    }
}
