//! Published kinematic and inertial parameters of the Franka Emika Panda.
//!
//! Kinematics: Franka's modified (Craig) DH table. Dynamics: Gaz et al.,
//! RA-L 2019 retrieved parameters, as used by MuJoCo Menagerie. Link frames
//! are the DH frames; centres of mass are in the link frame, inertia tensors
//! about the centre of mass in the link frame.

use nalgebra::{Matrix3, Vector3};

/// One row of the modified DH table: the transform from frame i-1 to frame i
/// is `RotX(alpha) * TransX(a) * RotZ(q_i) * TransZ(d)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    /// Link length a, metres.
    pub a_m: f64,
    /// Link offset d, metres.
    pub d_m: f64,
    /// Link twist alpha, radians.
    pub alpha_rad: f64,
}

const FRAC_PI_2: f64 = core::f64::consts::FRAC_PI_2;

/// Franka's modified DH rows for joints 1..7.
pub const DH_JOINTS: [DhRow; 7] = [
    DhRow {
        a_m: 0.0,
        d_m: 0.333,
        alpha_rad: 0.0,
    },
    DhRow {
        a_m: 0.0,
        d_m: 0.0,
        alpha_rad: -FRAC_PI_2,
    },
    DhRow {
        a_m: 0.0,
        d_m: 0.316,
        alpha_rad: FRAC_PI_2,
    },
    DhRow {
        a_m: 0.0825,
        d_m: 0.0,
        alpha_rad: FRAC_PI_2,
    },
    DhRow {
        a_m: -0.0825,
        d_m: 0.384,
        alpha_rad: -FRAC_PI_2,
    },
    DhRow {
        a_m: 0.0,
        d_m: 0.0,
        alpha_rad: FRAC_PI_2,
    },
    DhRow {
        a_m: 0.088,
        d_m: 0.0,
        alpha_rad: FRAC_PI_2,
    },
];

/// Offset of the flange from the joint-7 frame along its z axis, metres.
pub const FLANGE_D_M: f64 = 0.107;

/// Mass, centre of mass and inertia of one rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyInertia {
    /// Mass, kilograms.
    pub mass_kg: f64,
    /// Centre of mass in the body's frame, metres.
    pub com_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the body's frame, kg m^2.
    pub inertia_com_kg_m2: Matrix3<f64>,
}

impl RigidBodyInertia {
    /// A body from its mass, centre of mass and the six inertia entries
    /// (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the centre of mass.
    pub fn new(mass_kg: f64, com_m: [f64; 3], i: [f64; 6]) -> Self {
        let [ixx, iyy, izz, ixy, ixz, iyz] = i;
        Self {
            mass_kg,
            com_m: Vector3::from(com_m),
            inertia_com_kg_m2: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        }
    }

    /// A body with no mass.
    pub fn zero() -> Self {
        Self {
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            inertia_com_kg_m2: Matrix3::zeros(),
        }
    }

    /// This body and `other` (both expressed in the same frame) as one rigid
    /// body: masses add, the centre of mass is the weighted mean and the
    /// inertias are moved to it with the parallel-axis theorem.
    pub fn combined(&self, other: &RigidBodyInertia) -> RigidBodyInertia {
        let mass_kg = self.mass_kg + other.mass_kg;
        if mass_kg <= 0.0 {
            return RigidBodyInertia::zero();
        }
        let com_m = (self.com_m * self.mass_kg + other.com_m * other.mass_kg) / mass_kg;
        let shift = |b: &RigidBodyInertia| {
            let r = b.com_m - com_m;
            b.inertia_com_kg_m2
                + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * b.mass_kg
        };
        RigidBodyInertia {
            mass_kg,
            com_m,
            inertia_com_kg_m2: shift(self) + shift(other),
        }
    }
}

/// Gaz et al. inertial parameters of links 1..7 (Menagerie values).
pub fn gaz_links() -> [RigidBodyInertia; 7] {
    [
        RigidBodyInertia::new(
            4.970684,
            [0.003875, 0.002081, -0.04762],
            [0.70337, 0.70661, 0.009117, -1.39e-4, 6.772e-3, 1.9169e-2],
        ),
        RigidBodyInertia::new(
            0.646926,
            [-0.003141, -0.02872, 0.003495],
            [7.962e-3, 2.811e-2, 2.5995e-2, -3.925e-3, 1.0254e-2, 7.04e-4],
        ),
        RigidBodyInertia::new(
            3.228604,
            [0.027518, 0.039252, -0.066502],
            [
                3.7242e-2, 3.6155e-2, 1.083e-2, -4.761e-3, -1.1396e-2, -1.2805e-2,
            ],
        ),
        RigidBodyInertia::new(
            3.587895,
            [-0.05317, 0.104419, 0.027454],
            [
                2.5853e-2, 1.9552e-2, 2.8323e-2, 7.796e-3, -1.332e-3, 8.641e-3,
            ],
        ),
        RigidBodyInertia::new(
            1.225946,
            [-0.011953, 0.041065, -0.038437],
            [
                3.5549e-2, 2.9474e-2, 8.627e-3, -2.117e-3, -4.037e-3, 2.29e-4,
            ],
        ),
        RigidBodyInertia::new(
            1.666555,
            [0.060149, -0.014117, -0.010517],
            [1.964e-3, 4.354e-3, 5.433e-3, 1.09e-4, -1.158e-3, 3.41e-4],
        ),
        RigidBodyInertia::new(
            0.735522,
            [0.010517, -0.004252, 0.061597],
            [
                1.2516e-2, 1.0027e-2, 4.815e-3, -4.28e-4, -1.196e-3, -7.41e-4,
            ],
        ),
    ]
}

/// Standard gravity, m/s^2, acting along -z of the base frame.
pub const GRAVITY_M_S2: f64 = 9.81;
