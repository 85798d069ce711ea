//! Guards around the impedance law: joint-limit repulsion, a workspace box
//! the blade may not leave, a TCP speed limit and force reflexes.
//!
//! The robot has its own reflexes; these trip first, with the controller
//! still in charge, so the arm stops and holds instead of faulting.

use nalgebra::Vector3;
use robochop_shared::limits::{Q_MAX_RAD, Q_MIN_RAD};
use robochop_shared::model::JointVector;
use serde::{Deserialize, Serialize};

use crate::trajectory::Setpoint;

/// An axis-aligned box in the robot base frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceBox {
    /// Lower corner (x, y, z), metres.
    pub min_m: [f64; 3],
    /// Upper corner (x, y, z), metres.
    pub max_m: [f64; 3],
}

impl WorkspaceBox {
    /// True when `p` is inside the box grown by `margin_m`.
    pub fn contains(&self, p: &Vector3<f64>, margin_m: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min_m[i] - margin_m && p[i] <= self.max_m[i] + margin_m)
    }

    /// `p` moved into the box. Written with `max`/`min`, not `f64::clamp`,
    /// which panics on an inverted box: the loader refuses one
    /// (`config::checks`), but the control thread must not panic on a box a
    /// library user built by hand.
    pub fn clamp(&self, p: [f64; 3]) -> [f64; 3] {
        core::array::from_fn(|i| p[i].max(self.min_m[i]).min(self.max_m[i]))
    }
}

/// Thresholds of the guards.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuardConfig {
    /// Where the blade may be (board area plus margin, base frame).
    pub workspace: WorkspaceBox,
    /// How far outside the box the measured TCP may drift before the arm
    /// stops (setpoints are clamped into the box), metres.
    pub workspace_tolerance_m: f64,
    /// Largest TCP speed, m/s; faster stops the arm.
    pub max_tcp_speed_m_s: f64,
    /// External force that stops the arm outside a planned contact phase, N.
    pub free_space_force_limit_n: f64,
    /// External force that stops the arm even in a contact phase, N.
    pub contact_force_limit_n: f64,
    /// Width of the zone before a joint limit where repulsion acts, rad.
    pub joint_limit_zone_rad: f64,
    /// Repulsion stiffness at the limit, Nm/rad.
    pub joint_limit_stiffness_nm_rad: f64,
}

impl Default for GuardConfig {
    /// The default board (base x 0.3375..0.6875, y -0.2375..0.2625, surface
    /// at z 0.01) plus 0.1 m around it, from 15 mm below the surface (a
    /// pressing blade aims just below it) up to 0.8 m.
    fn default() -> Self {
        Self {
            workspace: WorkspaceBox {
                min_m: [0.2375, -0.3375, -0.005],
                max_m: [0.7875, 0.3625, 0.8],
            },
            workspace_tolerance_m: 0.03,
            max_tcp_speed_m_s: 0.6,
            free_space_force_limit_n: 30.0,
            contact_force_limit_n: 220.0,
            joint_limit_zone_rad: 0.12,
            joint_limit_stiffness_nm_rad: 60.0,
        }
    }
}

/// Why a guard stopped the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GuardViolation {
    /// An external force above the threshold.
    ForceReflex {
        /// Magnitude of the external force, N.
        force_n: f64,
    },
    /// The TCP left the workspace box.
    Workspace,
    /// The TCP moved faster than allowed.
    Speed {
        /// Measured speed, m/s.
        speed_m_s: f64,
    },
}

/// The guards.
#[derive(Debug, Clone)]
pub struct Guards {
    config: GuardConfig,
}

impl Guards {
    /// Guards with `config`.
    pub fn new(config: GuardConfig) -> Self {
        Self { config }
    }

    /// The thresholds.
    pub fn config(&self) -> &GuardConfig {
        &self.config
    }

    /// Keep the setpoint inside the workspace box.
    pub fn clamp_setpoint(&self, sp: &mut Setpoint) {
        let clamped = self.config.workspace.clamp(sp.position_m);
        if clamped != sp.position_m {
            sp.position_m = clamped;
            sp.velocity_m_s = [0.0; 3];
            sp.acceleration_m_s2 = [0.0; 3];
        }
    }

    /// Check the measured state; `contact_phase` raises the force limit.
    pub fn check(
        &self,
        tcp_position_m: &Vector3<f64>,
        tcp_velocity_m_s: &Vector3<f64>,
        external_force_n: &Vector3<f64>,
        contact_phase: bool,
    ) -> Option<GuardViolation> {
        let force_n = external_force_n.norm();
        let limit = if contact_phase {
            self.config.contact_force_limit_n
        } else {
            self.config.free_space_force_limit_n
        };
        if force_n > limit {
            return Some(GuardViolation::ForceReflex { force_n });
        }
        if !self
            .config
            .workspace
            .contains(tcp_position_m, self.config.workspace_tolerance_m)
        {
            return Some(GuardViolation::Workspace);
        }
        let speed_m_s = tcp_velocity_m_s.norm();
        if speed_m_s > self.config.max_tcp_speed_m_s {
            return Some(GuardViolation::Speed { speed_m_s });
        }
        None
    }

    /// Torque pushing joints away from their limits inside the zone: a
    /// spring growing to `joint_limit_stiffness` x zone at the limit, with
    /// damping against motion towards the limit.
    pub fn joint_limit_torque(&self, q_rad: &[f64; 7], dq_rad_s: &[f64; 7]) -> JointVector {
        let zone = self.config.joint_limit_zone_rad;
        let k = self.config.joint_limit_stiffness_nm_rad;
        let d = 2.0 * k.sqrt() * 0.5;
        let mut tau = JointVector::zeros();
        for i in 0..7 {
            let to_min = q_rad[i] - Q_MIN_RAD[i];
            let to_max = Q_MAX_RAD[i] - q_rad[i];
            if to_min < zone {
                tau[i] += k * (zone - to_min) - d * dq_rad_s[i].min(0.0);
            }
            if to_max < zone {
                tau[i] -= k * (zone - to_max) + d * dq_rad_s[i].max(0.0);
            }
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflex_thresholds_depend_on_the_phase() {
        let g = Guards::new(GuardConfig::default());
        let p = Vector3::new(0.5, 0.0, 0.2);
        let v = Vector3::zeros();
        let f = Vector3::new(0.0, 0.0, 60.0);
        assert!(matches!(
            g.check(&p, &v, &f, false),
            Some(GuardViolation::ForceReflex { .. })
        ));
        assert_eq!(g.check(&p, &v, &f, true), None);
        assert_eq!(
            g.check(&Vector3::new(1.2, 0.0, 0.2), &v, &Vector3::zeros(), false),
            Some(GuardViolation::Workspace)
        );
        assert!(matches!(
            g.check(&p, &Vector3::new(1.0, 0.0, 0.0), &Vector3::zeros(), false),
            Some(GuardViolation::Speed { .. })
        ));
    }

    #[test]
    fn repulsion_pushes_away_from_limits() {
        let g = Guards::new(GuardConfig::default());
        let mut q = robochop_shared::limits::Q_HOME_RAD;
        assert_eq!(g.joint_limit_torque(&q, &[0.0; 7]), JointVector::zeros());
        q[3] = Q_MAX_RAD[3] - 0.02;
        assert!(g.joint_limit_torque(&q, &[0.0; 7])[3] < 0.0);
        q[3] = Q_MIN_RAD[3] + 0.02;
        assert!(g.joint_limit_torque(&q, &[0.0; 7])[3] > 0.0);
    }

    #[test]
    fn setpoints_are_clamped_into_the_box() {
        let g = Guards::new(GuardConfig::default());
        let mut sp = Setpoint {
            position_m: [0.5, 0.0, -0.5],
            velocity_m_s: [0.0, 0.0, -0.1],
            ..Setpoint::default()
        };
        g.clamp_setpoint(&mut sp);
        assert_eq!(sp.position_m[2], -0.005);
        assert_eq!(sp.velocity_m_s, [0.0; 3]);
    }
}
