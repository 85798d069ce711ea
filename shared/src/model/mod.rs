//! The Franka Emika Panda arm model, libfranka `Model`-like.
//!
//! Kinematics from Franka's modified DH table, dynamics by the recursive
//! Newton-Euler algorithm (Coriolis and gravity torques) and the composite
//! rigid body algorithm (mass matrix), all in f64 on the stack: no heap, so
//! the 1 kHz control thread and the plant can call it every cycle.
//!
//! ```
//! use robochop_shared::model::{Frame, PandaModel, Tool};
//! let m = PandaModel::nominal();
//! let q = robochop_shared::limits::Q_HOME_RAD;
//! let o_t_f = m.pose(Frame::Flange, &q);
//! assert!(o_t_f.translation.vector.z > 0.3);
//! let _blade = PandaModel::with_tool(Tool::blade(&Default::default()));
//! ```

mod dynamics;
mod kinematics;
pub mod params;
pub mod tool;

use nalgebra::{Isometry3, Matrix3, Matrix4, SMatrix, SVector, Vector3};

pub use kinematics::Kinematics;
pub use params::{DhRow, GRAVITY_M_S2, RigidBodyInertia};
pub use tool::{BladeDimensions, Tool};

/// Joint-space vector (7 joints).
pub type JointVector = SVector<f64, 7>;
/// Geometric Jacobian, rows vx vy vz wx wy wz, base frame.
pub type Jacobian = SMatrix<f64, 6, 7>;
/// Joint-space mass matrix.
pub type MassMatrix = SMatrix<f64, 7, 7>;

/// Frames of the arm, as in libfranka.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Frame {
    /// Frame of link 1 (after joint 1).
    Joint1,
    /// Frame of link 2.
    Joint2,
    /// Frame of link 3.
    Joint3,
    /// Frame of link 4.
    Joint4,
    /// Frame of link 5.
    Joint5,
    /// Frame of link 6.
    Joint6,
    /// Frame of link 7.
    Joint7,
    /// The flange, 0.107 m along joint 7's z axis.
    Flange,
    /// The tool centre point (the blade edge centre); the flange with no tool.
    EndEffector,
}

impl Frame {
    /// Index of the link that carries the frame (0-based) and the number of
    /// joints that move it.
    const fn joints_moving(self) -> usize {
        match self {
            Frame::Joint1 => 1,
            Frame::Joint2 => 2,
            Frame::Joint3 => 3,
            Frame::Joint4 => 4,
            Frame::Joint5 => 5,
            Frame::Joint6 => 6,
            Frame::Joint7 | Frame::Flange | Frame::EndEffector => 7,
        }
    }
}

/// Everything the controller needs for one cycle, from one pass of the
/// kinematics (cheaper than calling each query on its own).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelUpdate {
    /// End-effector pose in the base frame.
    pub o_t_ee: Isometry3<f64>,
    /// Zero Jacobian of the end effector.
    pub zero_jacobian_ee: Jacobian,
    /// Mass matrix.
    pub mass: MassMatrix,
    /// Coriolis and centrifugal torques, C(q, dq) dq.
    pub coriolis_nm: JointVector,
    /// Gravity torques.
    pub gravity_nm: JointVector,
}

/// Kinematic and dynamic model of the Panda with an optional tool.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaModel {
    /// Inertia of the bare links, link frames.
    arm_links: [RigidBodyInertia; 7],
    /// The tool on the flange.
    tool: Tool,
    /// Links used by the dynamics: link 7 carries the tool.
    links: [RigidBodyInertia; 7],
    /// Joint-7 frame to end effector (flange offset, then the tool's TCP).
    j7_t_ee: Isometry3<f64>,
    /// Gravity magnitude along -z, m/s^2.
    gravity_m_s2: f64,
}

impl PandaModel {
    /// The published parameters with no tool: `EndEffector == Flange`.
    pub fn nominal() -> Self {
        Self::from_parts(params::gaz_links(), Tool::none())
    }

    /// The published parameters with a tool on the flange.
    pub fn with_tool(tool: Tool) -> Self {
        Self::from_parts(params::gaz_links(), tool)
    }

    /// A model from explicit link inertias (for perturbed "true" plants).
    pub fn from_parts(arm_links: [RigidBodyInertia; 7], tool: Tool) -> Self {
        let j7_t_flange = Isometry3::translation(0.0, 0.0, params::FLANGE_D_M);
        // The flange frame is the joint-7 frame shifted along z, so the tool's
        // centre of mass moves by the same offset and its inertia is unchanged.
        let mut tool_in_j7 = tool.inertia();
        tool_in_j7.com_m += Vector3::new(0.0, 0.0, params::FLANGE_D_M);
        let mut links = arm_links;
        links[6] = arm_links[6].combined(&tool_in_j7);
        Self {
            arm_links,
            tool,
            links,
            j7_t_ee: j7_t_flange * tool.flange_t_tcp,
            gravity_m_s2: GRAVITY_M_S2,
        }
    }

    /// The same model with every link mass (and its inertia) scaled by a
    /// factor per link; centres of mass stay put.
    pub fn with_scaled_link_masses(&self, factors: &[f64; 7]) -> Self {
        let mut links = self.arm_links;
        for (link, f) in links.iter_mut().zip(factors) {
            link.mass_kg *= f;
            link.inertia_com_kg_m2 *= *f;
        }
        let mut m = Self::from_parts(links, self.tool);
        m.gravity_m_s2 = self.gravity_m_s2;
        m
    }

    /// The same model with another gravity magnitude (0 for a weightless arm).
    pub fn with_gravity(mut self, gravity_m_s2: f64) -> Self {
        self.gravity_m_s2 = gravity_m_s2;
        self
    }

    /// The tool on the flange.
    pub fn tool(&self) -> &Tool {
        &self.tool
    }

    /// Inertia of the bare links (no tool).
    pub fn arm_links(&self) -> &[RigidBodyInertia; 7] {
        &self.arm_links
    }

    /// Flange to end-effector transform (`F_T_EE`).
    pub fn flange_t_ee(&self) -> Isometry3<f64> {
        self.tool.flange_t_tcp
    }

    /// Gravity magnitude used by [`PandaModel::gravity`], m/s^2.
    pub fn gravity_m_s2(&self) -> f64 {
        self.gravity_m_s2
    }

    /// Forward kinematics of every link frame.
    pub fn kinematics(&self, q: &[f64; 7]) -> Kinematics {
        Kinematics::new(q, &self.j7_t_ee)
    }

    /// Pose of `frame` in the base frame.
    pub fn pose(&self, frame: Frame, q: &[f64; 7]) -> Isometry3<f64> {
        self.kinematics(q).pose(frame)
    }

    /// Pose of `frame` as a 4x4 matrix, column-major (libfranka's `O_T_EE`
    /// layout).
    pub fn pose_column_major(&self, frame: Frame, q: &[f64; 7]) -> [f64; 16] {
        let m: Matrix4<f64> = self.pose(frame, q).to_homogeneous();
        let mut out = [0.0; 16];
        out.copy_from_slice(m.as_slice());
        out
    }

    /// Geometric Jacobian of `frame`'s origin in the base frame; rows vx vy
    /// vz wx wy wz, columns of joints that do not move the frame are zero.
    pub fn zero_jacobian(&self, frame: Frame, q: &[f64; 7]) -> Jacobian {
        self.kinematics(q).zero_jacobian(frame)
    }

    /// Joint-space mass matrix M(q).
    pub fn mass(&self, q: &[f64; 7]) -> MassMatrix {
        dynamics::mass_matrix(&self.links, &self.kinematics(q))
    }

    /// Coriolis and centrifugal torques C(q, dq) dq.
    pub fn coriolis(&self, q: &[f64; 7], dq: &[f64; 7]) -> JointVector {
        dynamics::rnea(&self.links, q, dq, &[0.0; 7], 0.0)
    }

    /// Torques that hold the arm against gravity (9.81 m/s^2 along -z).
    pub fn gravity(&self, q: &[f64; 7]) -> JointVector {
        dynamics::rnea(&self.links, q, &[0.0; 7], &[0.0; 7], self.gravity_m_s2)
    }

    /// Inverse dynamics: tau = M(q) ddq + C(q, dq) dq + g(q).
    pub fn inverse_dynamics(&self, q: &[f64; 7], dq: &[f64; 7], ddq: &[f64; 7]) -> JointVector {
        dynamics::rnea(&self.links, q, dq, ddq, self.gravity_m_s2)
    }

    /// Kinetic energy 0.5 dq^T M dq, joules.
    pub fn kinetic_energy_j(&self, q: &[f64; 7], dq: &[f64; 7]) -> f64 {
        let v = JointVector::from(*dq);
        0.5 * (v.transpose() * self.mass(q) * v)[(0, 0)]
    }

    /// Gravitational potential energy relative to the base plane, joules.
    pub fn potential_energy_j(&self, q: &[f64; 7]) -> f64 {
        let k = self.kinematics(q);
        (0..7)
            .map(|i| {
                let (r, o) = k.link(i);
                let com: Vector3<f64> = o + r * self.links[i].com_m;
                self.links[i].mass_kg * self.gravity_m_s2 * com.z
            })
            .sum()
    }

    /// Everything the controller needs for one cycle from one kinematic pass.
    pub fn update(&self, q: &[f64; 7], dq: &[f64; 7]) -> ModelUpdate {
        let k = self.kinematics(q);
        ModelUpdate {
            o_t_ee: k.pose(Frame::EndEffector),
            zero_jacobian_ee: k.zero_jacobian(Frame::EndEffector),
            mass: dynamics::mass_matrix(&self.links, &k),
            coriolis_nm: dynamics::rnea_with(&self.links, &k, dq, &[0.0; 7], 0.0),
            gravity_nm: dynamics::rnea_with(
                &self.links,
                &k,
                &[0.0; 7],
                &[0.0; 7],
                self.gravity_m_s2,
            ),
        }
    }
}

/// Skew-symmetric cross-product matrix of `v`.
pub(crate) fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}
