//! How produce resists a blade pressed into it, and how the board does.
//!
//! The numbers follow DiSECt (Heiden et al. 2021): a knife pressed straight
//! down at about 50 mm/s into a cucumber sees the force ramp to about 45 N
//! within a few millimetres, then a 50-60 N plateau while the cut runs, and
//! about 80 N in the last millimetres where the flesh is squeezed against
//! the board. The model here is elastic-plastic with a rising yield:
//!
//! - elastic: force = k * compression, k chosen so that the fracture force
//!   is reached at `ramp_depth_m` of compression;
//! - once k * compression exceeds the yield (the fracture force at first,
//!   rising to the plateau over `plateau_after_m` of cut depth, and by
//!   `near_board_gain` over the last `near_board_m`), the flesh parts: the
//!   compression stays at the yield and the cut front follows the edge down;
//! - a small viscous term adds rate dependence.
//!
//! A piece splits only when the cut has started (the yield was exceeded at
//! least once) and the edge is within `through_tolerance_m` of the board,
//! so a blade that never exceeds the cutting force never cuts.
//!
//! Forces scale with the length of the cut (fracture energy goes with the
//! crack front): the figures hold for a chord equal to `reference_width_m`
//! and are scaled by the chord over it, clamped to `width_factor_range`.

use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

/// How one food resists the blade (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FoodCutting {
    /// Force at which the flesh starts to part, newtons (at the reference width).
    pub fracture_force_n: f64,
    /// Resistance once the cut runs, newtons (at the reference width).
    pub plateau_force_n: f64,
    /// Cut depth over which the resistance rises from fracture to plateau, metres.
    pub plateau_after_m: f64,
    /// Elastic compression at the fracture force, metres.
    pub ramp_depth_m: f64,
    /// Extra resistance, as a fraction of the yield, with the edge at the board.
    pub near_board_gain: f64,
    /// Height above the board over which that extra builds up, metres.
    pub near_board_m: f64,
    /// Viscous resistance of the flesh, N s/m.
    pub damping_n_s_m: f64,
    /// Chord length at which the forces above hold, metres.
    pub reference_width_m: f64,
}

/// Cutting and board-contact settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CuttingConfig {
    /// Apple: the stiffest flesh (E 3.0 MPa) and the widest cut.
    pub apple: FoodCutting,
    /// Cucumber: DiSECt's measured case.
    pub cucumber: FoodCutting,
    /// Carrot: tough per area but thin, so similar totals.
    pub carrot: FoodCutting,
    /// Stiffness of the board under the blade edge, N/m.
    pub board_stiffness_n_m: f64,
    /// Damping of that contact, N s/m (about critical for a few kilograms of arm).
    pub board_damping_n_s_m: f64,
    /// The edge "touches" the board when it is this close or below, metres.
    pub board_contact_tolerance_m: f64,
    /// A cut is through when the edge is this close to the board, metres.
    pub through_tolerance_m: f64,
    /// A blade line that would leave a side thinner than this pushes the
    /// piece aside instead of cutting it, metres.
    pub min_sliver_width_m: f64,
    /// How far each child of a clean cut slides away from the blade, metres.
    pub separation_m: f64,
    /// The blade engages a piece from above when its edge first overlaps the
    /// piece no deeper than this below the surface (deeper means it came in
    /// from the side, and it pushes instead), metres.
    pub engage_depth_m: f64,
    /// Clamp of the chord-length scaling of the forces.
    pub width_factor_range: (f64, f64),
}

impl Default for CuttingConfig {
    fn default() -> Self {
        CuttingConfig {
            apple: FoodCutting {
                fracture_force_n: 50.0,
                plateau_force_n: 60.0,
                plateau_after_m: 0.005,
                ramp_depth_m: 0.003,
                near_board_gain: 0.3,
                near_board_m: 0.003,
                damping_n_s_m: 50.0,
                reference_width_m: 0.075,
            },
            cucumber: FoodCutting {
                fracture_force_n: 45.0,
                plateau_force_n: 55.0,
                plateau_after_m: 0.005,
                ramp_depth_m: 0.003,
                near_board_gain: 0.3,
                near_board_m: 0.003,
                damping_n_s_m: 50.0,
                reference_width_m: 0.041,
            },
            carrot: FoodCutting {
                fracture_force_n: 45.0,
                plateau_force_n: 50.0,
                plateau_after_m: 0.004,
                ramp_depth_m: 0.002,
                near_board_gain: 0.3,
                near_board_m: 0.003,
                damping_n_s_m: 50.0,
                reference_width_m: 0.029,
            },
            board_stiffness_n_m: 2.0e5,
            board_damping_n_s_m: 1.2e3,
            board_contact_tolerance_m: 0.001,
            through_tolerance_m: 0.001,
            min_sliver_width_m: 0.005,
            separation_m: 0.003,
            engage_depth_m: 0.004,
            width_factor_range: (0.35, 1.2),
        }
    }
}

impl CuttingConfig {
    /// The settings of one food.
    pub fn food(&self, food: FoodClass) -> &FoodCutting {
        match food {
            FoodClass::Apple => &self.apple,
            FoodClass::Cucumber => &self.cucumber,
            FoodClass::Carrot => &self.carrot,
        }
    }

    /// Upward force of the board on a blade edge at `edge_z_m` moving at
    /// `edge_vz_m_s`, newtons (never pulls).
    pub fn board_force_n(&self, edge_z_m: f64, edge_vz_m_s: f64) -> f64 {
        if edge_z_m >= 0.0 {
            return 0.0;
        }
        (self.board_stiffness_n_m * -edge_z_m - self.board_damping_n_s_m * edge_vz_m_s).max(0.0)
    }
}

/// A planned displacement of a piece by the blade pressing on it (a roll
/// out from under the blade, or a slip along a wall), board frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Displacement {
    /// Unit direction, board frame.
    pub dir_board: [f64; 2],
    /// Distance to slide, metres.
    pub distance_m: f64,
}

/// The blade in one piece: the state of one cut in progress.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Engagement {
    /// Surface height where the blade met the piece, metres.
    pub top_z_m: f64,
    /// Height of the uncompressed flesh under the edge, metres.
    pub front_z_m: f64,
    /// Elastic stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Fracture force scaled by the chord, newtons.
    pub fracture_n: f64,
    /// Plateau force scaled by the chord, newtons.
    pub plateau_n: f64,
    /// Whether the blade spans the piece's whole chord (else it cannot split it).
    pub full_coverage: bool,
    /// A roll that will happen instead of the cut.
    pub displacement: Option<Displacement>,
    /// A slip along a wall that will happen before the cut goes on.
    pub slip: Option<Displacement>,
    /// Simulated time of that slip, while the piece slides under the blade.
    pub slip_time_s: Option<f64>,
    /// Force of this piece on the blade at the last update, newtons.
    pub force_n: f64,
}

impl Engagement {
    /// A cut starting at surface height `top_z_m`, with forces scaled by `width_factor`.
    pub fn new(
        top_z_m: f64,
        food: &FoodCutting,
        width_factor: f64,
        full_coverage: bool,
    ) -> Engagement {
        let fracture_n = food.fracture_force_n * width_factor;
        Engagement {
            top_z_m,
            front_z_m: top_z_m,
            stiffness_n_m: fracture_n / food.ramp_depth_m.max(1e-5),
            fracture_n,
            plateau_n: food.plateau_force_n * width_factor,
            full_coverage,
            displacement: None,
            slip: None,
            slip_time_s: None,
            force_n: 0.0,
        }
    }

    /// Whether the flesh has parted (the yield was exceeded at least once).
    pub fn started(&self) -> bool {
        self.front_z_m < self.top_z_m - 1e-9
    }

    /// Elastic part of the force with the edge at `edge_z_m`, newtons.
    pub fn elastic_force_n(&self, edge_z_m: f64) -> f64 {
        self.stiffness_n_m * (self.front_z_m - edge_z_m).max(0.0)
    }

    /// Advance the cut with the edge at `edge_z_m` moving at `edge_vz_m_s`;
    /// returns the upward force on the blade, newtons.
    pub fn update(&mut self, edge_z_m: f64, edge_vz_m_s: f64, food: &FoodCutting) -> f64 {
        let progress = (self.top_z_m - self.front_z_m).max(0.0);
        let ramp = (progress / food.plateau_after_m.max(1e-6)).min(1.0);
        let mut yield_n = self.fracture_n + (self.plateau_n - self.fracture_n) * ramp;
        if edge_z_m < food.near_board_m {
            let t = 1.0 - edge_z_m.max(0.0) / food.near_board_m.max(1e-6);
            yield_n *= 1.0 + food.near_board_gain * t;
        }
        let c_yield = yield_n / self.stiffness_n_m;
        if self.front_z_m - edge_z_m > c_yield {
            // The flesh parts: the front follows the edge.
            self.front_z_m = edge_z_m + c_yield;
        }
        let c = self.front_z_m - edge_z_m;
        let force = if c > 0.0 {
            (self.stiffness_n_m * c - food.damping_n_s_m * edge_vz_m_s).max(0.0)
        } else {
            0.0
        };
        self.force_n = force;
        force
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cucumber_force_ramps_then_plateaus() {
        let cfg = CuttingConfig::default();
        let food = cfg.cucumber;
        let mut e = Engagement::new(0.04, &food, 1.0, true);
        let mut z = 0.04;
        let mut peak_early = 0.0f64;
        let mut mid = 0.0;
        while z > 0.0 {
            z -= 0.05e-3; // 50 mm/s at 1 kHz
            let f = e.update(z, -0.05, &food);
            if z > 0.035 {
                peak_early = peak_early.max(f);
            }
            if (z - 0.02).abs() < 0.03e-3 {
                mid = f;
            }
        }
        assert!(e.started());
        assert!(peak_early > 40.0 && peak_early < 60.0, "{peak_early}");
        assert!(mid > 50.0 && mid < 62.0, "plateau {mid}");
        assert!(
            e.force_n > 65.0 && e.force_n < 85.0,
            "near the board {}",
            e.force_n
        );
    }

    #[test]
    fn below_fracture_force_nothing_parts() {
        let food = CuttingConfig::default().apple;
        let mut e = Engagement::new(0.07, &food, 1.0, true);
        let z = 0.07 - 0.9 * food.ramp_depth_m;
        for _ in 0..1000 {
            e.update(z, 0.0, &food);
        }
        assert!(!e.started());
        assert!(e.force_n < food.fracture_force_n);
    }

    #[test]
    fn board_pushes_only_when_pressed() {
        let cfg = CuttingConfig::default();
        assert_eq!(cfg.board_force_n(0.001, -1.0), 0.0);
        assert!((cfg.board_force_n(-0.0005, 0.0) - 100.0).abs() < 1e-9);
        assert_eq!(
            cfg.board_force_n(-0.0001, 1.0),
            0.0,
            "a lifting edge is not pulled down"
        );
    }
}
