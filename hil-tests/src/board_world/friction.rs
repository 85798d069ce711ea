//! Friction of the produce on the board. The world is top-down, so rapier
//! has no gravity and no floor: the floor's Coulomb friction (mu m g, plus
//! the blade's downward load on a piece being cut) and a torsional friction
//! are added here each step, clamped so they stop a piece, never reverse it.

use rapier2d::prelude::Vector;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use super::{BoardWorld, WorldConfig};

/// Per-food floor friction coefficients; `None` uses [`WorldConfig::friction_mu`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FoodFriction {
    /// Apple skin on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub apple: Option<f64>,
    /// Cucumber skin on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cucumber: Option<f64>,
    /// Carrot skin on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub carrot: Option<f64>,
}

impl WorldConfig {
    /// Floor friction coefficient of a food.
    pub fn friction_mu_for(&self, food: FoodClass) -> f64 {
        let o = &self.friction_mu_by_food;
        match food {
            FoodClass::Apple => o.apple,
            FoodClass::Cucumber => o.cucumber,
            FoodClass::Carrot => o.carrot,
        }
        .unwrap_or(self.friction_mu)
    }
}

/// Speed that a piece sliding on the board with friction `mu` needs to
/// travel `distance_m` before it stops.
pub(super) fn slide_speed_m_s(mu: f64, g: f64, distance_m: f64) -> f64 {
    (2.0 * mu * g * distance_m.max(0.0)).sqrt()
}

impl BoardWorld {
    /// Coulomb floor friction and torsional friction, per rigid body, as a
    /// velocity change clamped so that it stops a piece but never reverses it.
    pub(super) fn apply_floor_friction(&mut self, dt_s: f64) {
        let g = self.config.gravity_m_s2;
        let scratch = &mut self.body_scratch;
        scratch.clear();
        for (p, st) in self.pieces.iter().zip(&self.states) {
            let mu = self.config.friction_mu_for(p.shape.food);
            match scratch.iter_mut().find(|e| e.0 == st.body) {
                Some(e) => {
                    e.1 += st.area_m2;
                    e.2 += st.normal_load_n;
                }
                None => scratch.push((st.body, st.area_m2, st.normal_load_n, mu)),
            }
        }
        for &(h, area, load, mu) in scratch.iter() {
            let Some(body) = self.physics.bodies.get_mut(h) else {
                continue;
            };
            let (v, w) = (body.linvel(), body.angvel());
            if v == Vector::ZERO && w == 0.0 {
                continue;
            }
            let m = f64::from(body.mass()).max(1e-6);
            let normal_n = m * g + load;
            let dv = mu * normal_n / m * dt_s;
            let speed = f64::from(v.length());
            let new_v = if speed <= dv {
                Vector::ZERO
            } else {
                v * ((1.0 - dv / speed) as f32)
            };
            let inv_i = f64::from(body.mass_properties().effective_world_inv_inertia);
            let r_eff =
                self.config.torsional_radius_fraction * (area / core::f64::consts::PI).sqrt();
            let dw = mu * normal_n * r_eff * inv_i * dt_s;
            let wf = f64::from(w);
            let new_w = if wf.abs() <= dw {
                0.0
            } else {
                (wf - dw * wf.signum()) as f32
            };
            body.set_linvel(new_v, false);
            body.set_angvel(new_w, false);
        }
    }
}
