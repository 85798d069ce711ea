//! The simulated Panda: forward dynamics of the arm under the commanded
//! torques, with the robot's own rules (gravity compensation, saturation,
//! torque-rate limit, joint-limit reflex, communication watchdog).
//!
//! `M(q) qdd = tau_cmd + g_comp(q) - c(q, dq) - g(q) - tau_f(dq) + J^T F_contact`
//!
//! The true parameters can differ from the controller's nominal ones (scaled
//! link masses, a heavier tool), and the robot compensates gravity with its
//! own model of the configured load, as the real arm does.

mod friction;

use nalgebra::{Vector3, Vector6};
use robochop_shared::limits::{
    CONTROL_PERIOD_S, DTAU_MAX_NM_S, MAX_MISSED_COMMANDS, Q_HOME_RAD, Q_MAX_RAD, Q_MIN_RAD,
    TAU_MAX_NM,
};
use robochop_shared::messages::{
    RobotMode, RobotState, TorqueCommand, robot_errors as error_flags,
};
use robochop_shared::model::{BladeDimensions, Frame, JointVector, PandaModel, Tool};
use serde::{Deserialize, Serialize};

pub use friction::GazFriction;

/// How the simulated arm differs from the nominal model, and how it is integrated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Factor on each link's true mass and inertia (1.0 = nominal).
    pub link_mass_scale: [f64; 7],
    /// Extra true tool mass the robot does not know about, kilograms.
    pub unmodelled_tool_mass_kg: f64,
    /// Joint friction; `None` for a frictionless arm.
    pub friction: Option<GazFriction>,
    /// The robot's own gravity compensation (the real arm always has it).
    pub gravity_compensation: bool,
    /// Reflected rotor inertia of each joint's motor and gearbox, kg m^2
    /// (MuJoCo Menagerie uses 0.1). It is not part of the rigid-body model
    /// the controller uses, and it keeps the light wrist joints from spinning
    /// up when a heavier joint hits its stop.
    pub armature_kg_m2: [f64; 7],
    /// Integration substeps per 1 ms command cycle.
    pub substeps: u32,
    /// Engage the brakes and stop with a reflex when a joint hits its limit
    /// (the real robot); when false, limits are inelastic hard stops only.
    pub brake_on_joint_limit: bool,
    /// Cut-off of the first-order filter on the external wrench estimate, hertz.
    pub wrench_filter_hz: f64,
    /// Initial joint positions, radians.
    pub q_initial_rad: [f64; 7],
    /// Consecutive cycles without a command after which the arm stops with
    /// a communication error (the robot's rule: 20).
    pub missed_commands_limit: u32,
}

impl Default for ArmConfig {
    /// Nominal arm with friction on, 4 substeps.
    fn default() -> Self {
        Self {
            link_mass_scale: [1.0; 7],
            unmodelled_tool_mass_kg: 0.0,
            friction: Some(GazFriction::default()),
            gravity_compensation: true,
            armature_kg_m2: [0.1; 7],
            substeps: 4,
            brake_on_joint_limit: true,
            wrench_filter_hz: 30.0,
            q_initial_rad: Q_HOME_RAD,
            missed_commands_limit: MAX_MISSED_COMMANDS,
        }
    }
}

impl ArmConfig {
    /// A plant that differs from the controller's model the way the tests
    /// ask: link masses +-10 % (alternating), a tool 0.1 kg heavier than
    /// configured, friction on.
    pub fn perturbed() -> Self {
        Self {
            link_mass_scale: [1.1, 0.9, 1.1, 0.9, 1.1, 0.9, 1.1],
            unmodelled_tool_mass_kg: 0.1,
            ..Self::default()
        }
    }
}

/// A contact wrench on the tool centre point, base frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TcpWrench {
    /// Force, newtons.
    pub force_n: Vector3<f64>,
    /// Moment about the TCP, newton metres.
    pub moment_nm: Vector3<f64>,
}

impl TcpWrench {
    /// As one 6-vector: force then moment.
    pub fn as_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.force_n.x,
            self.force_n.y,
            self.force_n.z,
            self.moment_nm.x,
            self.moment_nm.y,
            self.moment_nm.z,
        )
    }
}

/// The simulated arm.
#[derive(Debug, Clone)]
pub struct ArmPlant {
    config: ArmConfig,
    /// Physics: true links and the true (heavier) tool.
    true_model: PandaModel,
    /// The robot's own model of itself and its configured load.
    robot_model: PandaModel,
    q: JointVector,
    dq: JointVector,
    /// Torque applied last cycle after saturation and rate limiting (without
    /// gravity compensation).
    tau_applied: JointVector,
    tau_measured: JointVector,
    wrench_estimate: Vector6<f64>,
    time_s: f64,
    sequence: u64,
    mode: RobotMode,
    error_flags: u32,
    missed_in_a_row: u32,
    /// The robot's own joint hold is on: after a controller ended its
    /// motion (`motion_finished`) or after error recovery, the robot keeps
    /// the arm where it is until the next motion's first command.
    holding: bool,
    /// Ring of the last 100 cycles: whether a command arrived.
    received: [bool; 100],
    received_head: usize,
}

impl ArmPlant {
    /// A new arm at rest at `config.q_initial_rad`, carrying `blade` (the
    /// load configured in the robot; the true load adds
    /// `config.unmodelled_tool_mass_kg`).
    pub fn new(config: ArmConfig, blade: &BladeDimensions) -> Self {
        let configured_tool = Tool::blade(blade);
        let mut true_tool = configured_tool;
        true_tool.mass_kg += config.unmodelled_tool_mass_kg;
        let nominal = PandaModel::with_tool(configured_tool);
        let true_model =
            PandaModel::with_tool(true_tool).with_scaled_link_masses(&config.link_mass_scale);
        let q = JointVector::from(config.q_initial_rad);
        Self {
            true_model,
            robot_model: nominal,
            q,
            dq: JointVector::zeros(),
            tau_applied: JointVector::zeros(),
            tau_measured: JointVector::zeros(),
            wrench_estimate: Vector6::zeros(),
            time_s: 0.0,
            sequence: 0,
            mode: RobotMode::Idle,
            error_flags: 0,
            missed_in_a_row: 0,
            holding: false,
            received: [true; 100],
            received_head: 0,
            config,
        }
    }

    /// The configuration the arm was built with.
    pub fn config(&self) -> &ArmConfig {
        &self.config
    }

    /// The robot's own (nominal) model, the one the controller also uses.
    pub fn robot_model(&self) -> &PandaModel {
        &self.robot_model
    }

    /// Joint positions, radians.
    pub fn q_rad(&self) -> [f64; 7] {
        self.q.into()
    }

    /// Joint velocities, rad/s.
    pub fn dq_rad_s(&self) -> [f64; 7] {
        self.dq.into()
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Current robot mode.
    pub fn mode(&self) -> RobotMode {
        self.mode
    }

    /// Error flags raised so far (see `error_flags`).
    pub fn error_flags(&self) -> u32 {
        self.error_flags
    }

    /// The torque applied last cycle, after the robot's saturation and rate
    /// limit, without gravity compensation, newton metres.
    pub fn applied_torque_nm(&self) -> [f64; 7] {
        self.tau_applied.into()
    }

    /// Clear errors and release the brakes (libfranka's automatic error recovery).
    pub fn recover(&mut self) {
        self.mode = RobotMode::Idle;
        self.error_flags = 0;
        self.missed_in_a_row = 0;
        self.tau_applied = JointVector::zeros();
        self.holding = true;
    }

    /// A reflex stops the arm (the brakes close) with `flags` raised: the
    /// robot's collision reflex, or one injected by a test.
    pub fn reflex(&mut self, flags: u32) {
        self.mode = RobotMode::Reflex;
        self.error_flags |= flags;
        self.tau_applied = JointVector::zeros();
    }

    /// The load the robot compensates the weight of (SetLoad): mass,
    /// centre of mass and inertia on the flange. The physics keep the true
    /// tool; only the robot's own model changes.
    pub fn set_load(
        &mut self,
        mass_kg: f64,
        com_flange_m: Vector3<f64>,
        inertia: nalgebra::Matrix3<f64>,
    ) {
        let tool = Tool {
            mass_kg,
            com_flange_m,
            inertia_com_kg_m2: inertia,
            ..*self.robot_model.tool()
        };
        self.robot_model = PandaModel::with_tool(tool);
    }

    /// The controller ended its motion: back to idle, holding the arm, so
    /// commands may stop without a communication error (as libfranka's
    /// `motion_finished` does).
    fn finish_motion(&mut self) {
        self.mode = RobotMode::Idle;
        self.tau_applied = JointVector::zeros();
        self.holding = true;
    }

    /// Put the arm at rest at `q_rad` (test set-up).
    pub fn set_configuration(&mut self, q_rad: [f64; 7]) {
        self.q = JointVector::from(q_rad);
        self.dq = JointVector::zeros();
    }

    /// True while the brakes hold the arm after an error.
    pub fn braked(&self) -> bool {
        self.mode.is_error()
    }

    /// Pose of the tool centre point in the base frame (true kinematics).
    pub fn o_t_ee(&self) -> nalgebra::Isometry3<f64> {
        self.true_model.pose(Frame::EndEffector, &self.q.into())
    }

    /// Pose of the flange in the base frame (true kinematics).
    pub fn o_t_flange(&self) -> nalgebra::Isometry3<f64> {
        self.true_model.pose(Frame::Flange, &self.q.into())
    }

    /// Twist of the TCP (linear m/s, angular rad/s), base frame.
    pub fn tcp_twist(&self) -> Vector6<f64> {
        self.true_model
            .zero_jacobian(Frame::EndEffector, &self.q.into())
            * self.dq
    }

    /// Advance one 1 ms command cycle. `command` is `None` when no command
    /// arrived this cycle (the last torque is held, as the real robot does,
    /// and 20 misses in a row stop it). `contact` is the wrench the world
    /// applies to the TCP during this cycle.
    pub fn step(&mut self, command: Option<&TorqueCommand>, contact: &TcpWrench) {
        self.received[self.received_head] = command.is_some();
        self.received_head = (self.received_head + 1) % self.received.len();
        match command {
            Some(cmd) => {
                self.missed_in_a_row = 0;
                if self.braked() {
                    // Commands do not move a braked arm.
                } else if cmd.motion_finished() {
                    self.finish_motion();
                } else {
                    self.mode = RobotMode::Move;
                    self.holding = false;
                    self.tau_applied = self.limit(&JointVector::from(cmd.tau_nm));
                }
            }
            None => {
                self.missed_in_a_row += 1;
                if self.missed_in_a_row >= self.config.missed_commands_limit.max(1)
                    && !self.braked()
                    && self.mode == RobotMode::Move
                {
                    self.mode = RobotMode::CommunicationError;
                    self.error_flags |= error_flags::COMMUNICATION;
                }
            }
        }
        if self.braked() {
            self.tau_applied = JointVector::zeros();
        }

        let dt = CONTROL_PERIOD_S / self.config.substeps.max(1) as f64;
        for _ in 0..self.config.substeps.max(1) {
            if self.braked() || self.holding {
                // Brakes (or the robot's own hold) keep the joints where they are.
                self.dq = JointVector::zeros();
                break;
            }
            self.substep(dt, contact);
        }
        self.time_s += CONTROL_PERIOD_S;
        self.sequence += 1;
        self.update_wrench_estimate(contact);
    }

    /// One integration substep (semi-implicit Euler).
    fn substep(&mut self, dt: f64, contact: &TcpWrench) {
        let q: [f64; 7] = self.q.into();
        let dq: [f64; 7] = self.dq.into();
        let j = self.true_model.zero_jacobian(Frame::EndEffector, &q);
        let wrench = contact.as_vector();
        let tau_contact = j.transpose() * wrench;
        let g_comp = if self.config.gravity_compensation {
            self.robot_model.gravity(&q)
        } else {
            JointVector::zeros()
        };
        let mut tau_f = JointVector::zeros();
        if let Some(f) = &self.config.friction {
            for i in 0..7 {
                tau_f[i] = f.torque_nm(i, dq[i]);
            }
        }
        let rhs = self.tau_applied + g_comp
            - self.true_model.coriolis(&q, &dq)
            - self.true_model.gravity(&q)
            - tau_f
            + tau_contact;
        let mut mass = self.true_model.mass(&q);
        for i in 0..7 {
            mass[(i, i)] += self.config.armature_kg_m2[i];
        }
        let qdd = match mass.cholesky() {
            Some(ch) => ch.solve(&rhs),
            None => JointVector::zeros(),
        };
        self.dq += qdd * dt;
        self.q += self.dq * dt;
        self.tau_measured = self.tau_applied + g_comp - tau_f;
        self.enforce_joint_limits();
    }

    /// Joint limits as inelastic hard stops; the real robot also brakes.
    fn enforce_joint_limits(&mut self) {
        let mut hit = false;
        for i in 0..7 {
            if self.q[i] < Q_MIN_RAD[i] {
                self.q[i] = Q_MIN_RAD[i];
                self.dq[i] = self.dq[i].max(0.0);
                hit = true;
            } else if self.q[i] > Q_MAX_RAD[i] {
                self.q[i] = Q_MAX_RAD[i];
                self.dq[i] = self.dq[i].min(0.0);
                hit = true;
            }
        }
        if hit {
            self.error_flags |= error_flags::JOINT_LIMIT;
            if self.config.brake_on_joint_limit {
                self.mode = RobotMode::JointLimitError;
                self.dq = JointVector::zeros();
            }
        }
    }

    /// Saturate to tau_max and limit the rate to 1000 Nm/s against the last
    /// applied torque, as the robot does with what it receives.
    fn limit(&mut self, tau: &JointVector) -> JointVector {
        let max_step = DTAU_MAX_NM_S * CONTROL_PERIOD_S;
        let mut out = *tau;
        for i in 0..7 {
            let t = if out[i].is_finite() {
                out[i]
            } else {
                self.tau_applied[i]
            };
            let sat = t.clamp(-TAU_MAX_NM[i], TAU_MAX_NM[i]);
            if sat != t {
                self.error_flags |= error_flags::TORQUE_LIMIT;
            }
            let prev = self.tau_applied[i];
            out[i] = sat.clamp(prev - max_step, prev + max_step);
        }
        out
    }

    /// The robot's external wrench estimate: the true contact wrench seen
    /// through a first-order filter, as a momentum observer would report it.
    fn update_wrench_estimate(&mut self, contact: &TcpWrench) {
        let alpha =
            1.0 - (-core::f64::consts::TAU * self.config.wrench_filter_hz * CONTROL_PERIOD_S).exp();
        // O_F_ext_hat_K is the wrench the environment exerts on the robot.
        let w = contact.as_vector();
        self.wrench_estimate += (w - self.wrench_estimate) * alpha;
    }

    /// Share of the last 100 cycles in which a command arrived.
    pub fn command_success_rate(&self) -> f64 {
        self.received.iter().filter(|r| **r).count() as f64 / self.received.len() as f64
    }

    /// The robot state message for this cycle.
    pub fn state(&self) -> RobotState {
        let q: [f64; 7] = self.q.into();
        let mut s = RobotState {
            q_rad: q,
            dq_rad_s: self.dq.into(),
            tau_j_nm: self.tau_measured.into(),
            tau_j_d_nm: self.tau_applied.into(),
            o_t_ee: self.true_model.pose_column_major(Frame::EndEffector, &q),
            o_f_ext_hat_k: self.wrench_estimate.into(),
            time_s: self.time_s,
            sequence: self.sequence,
            error_flags: self.error_flags,
            control_command_success_rate: self.command_success_rate() as f32,
            ..RobotState::default()
        };
        s.set_robot_mode(self.mode);
        s
    }
}
