//! A tool mounted on the flange: its inertia and its tool centre point.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use super::params::RigidBodyInertia;

/// A rigid tool on the flange (the chopping blade in this project).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tool {
    /// Tool mass, kilograms.
    pub mass_kg: f64,
    /// Centre of mass in the flange frame, metres.
    pub com_flange_m: Vector3<f64>,
    /// Inertia about the centre of mass, in the flange frame, kg m^2.
    pub inertia_com_kg_m2: Matrix3<f64>,
    /// Tool centre point in the flange frame (`F_T_EE` in libfranka's terms).
    pub flange_t_tcp: Isometry3<f64>,
}

/// Dimensions of the chopping blade, used for its inertia and its TCP (the
/// `[blade]` table of a cell file).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BladeDimensions {
    /// Length of the cutting edge, metres (along the TCP x axis).
    pub length_m: f64,
    /// Blade thickness, metres (along the TCP y axis).
    pub thickness_m: f64,
    /// Distance from the flange to the cutting edge along flange z, metres.
    pub reach_m: f64,
    /// Mass of blade and holder, kilograms.
    pub mass_kg: f64,
}

impl Default for BladeDimensions {
    /// A 3D-printed chopping blade like the paper's: 0.18 m edge, 2 mm
    /// thick, 0.3 kg, its edge 0.15 m below the flange.
    fn default() -> Self {
        Self {
            length_m: 0.18,
            thickness_m: 0.002,
            reach_m: 0.15,
            mass_kg: 0.3,
        }
    }
}

impl Tool {
    /// No tool: zero mass, TCP at the flange.
    pub fn none() -> Tool {
        Tool {
            mass_kg: 0.0,
            com_flange_m: Vector3::zeros(),
            inertia_com_kg_m2: Matrix3::zeros(),
            flange_t_tcp: Isometry3::identity(),
        }
    }

    /// The chopping blade: a flat plate hanging from the flange, modelled as
    /// a uniform box `length x thickness x reach`; the TCP is the centre of the
    /// cutting edge with its axes parallel to the flange's (z pointing away
    /// from the flange, x along the edge).
    pub fn blade(dim: &BladeDimensions) -> Tool {
        let (a, b, c) = (dim.length_m, dim.thickness_m, dim.reach_m);
        let m = dim.mass_kg;
        let inertia = Matrix3::from_diagonal(&Vector3::new(
            m * (b * b + c * c) / 12.0,
            m * (a * a + c * c) / 12.0,
            m * (a * a + b * b) / 12.0,
        ));
        Tool {
            mass_kg: m,
            com_flange_m: Vector3::new(0.0, 0.0, 0.5 * c),
            inertia_com_kg_m2: inertia,
            flange_t_tcp: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, c),
                UnitQuaternion::identity(),
            ),
        }
    }

    /// The tool as a rigid body in the flange frame.
    pub fn inertia(&self) -> RigidBodyInertia {
        RigidBodyInertia {
            mass_kg: self.mass_kg,
            com_m: self.com_flange_m,
            inertia_com_kg_m2: self.inertia_com_kg_m2,
        }
    }
}
