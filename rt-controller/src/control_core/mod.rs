//! One control cycle: robot state in, torque command out.
//!
//! The core runs the active motion (hold, follow a planned segment, or
//! press with a set force), keeps the setpoint inside the workspace, checks
//! the guards, runs the impedance law and the torque limits. It never
//! allocates, locks or blocks: it is the body of the 1 kHz loop. Segment
//! buffers (their storage allocated once, off the control thread) are handed
//! in by move and handed back when done, so the
//! control thread never frees one either.

mod press;

pub use press::PressMotion;

use nalgebra::{Isometry3, Vector3, Vector6};
use robochop_shared::limits::CONTROL_PERIOD_S;
use robochop_shared::messages::{RobotState, TorqueCommand};
use robochop_shared::model::{JointVector, PandaModel};
use serde::{Deserialize, Serialize};

use crate::control::impedance::ImpedanceDiagnostics;
use crate::control::{
    CartesianImpedance, GuardConfig, GuardViolation, Guards, ImpedanceGains, ImpedanceInput,
    TorqueLimiter, TorqueLimitsConfig,
};
use crate::trajectory::{Setpoint, SetpointBuffer};

/// Parameters of a press (the cut's downward stroke).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PressParams {
    /// Downward force to press with, newtons (the original used 75-100 N).
    pub force_n: f64,
    /// Largest downward travel from where the press starts, metres.
    pub max_travel_m: f64,
    /// Height of the board surface in the base frame, metres (calibrated).
    pub board_z_m: f64,
    /// Speed at which the setpoint moves down, m/s.
    pub down_speed_m_s: f64,
    /// Time to ramp the force up, seconds.
    pub ramp_s: f64,
    /// Time to keep pressing once the board is reached, seconds.
    pub dwell_s: f64,
    /// Give up after this long, seconds.
    pub timeout_s: f64,
    /// Vertical stiffness during the press, N/m (soft, so the set force,
    /// not the position error, is what presses).
    pub stiffness_z_n_m: f64,
    /// The TCP within this distance of the board counts as on the board, metres.
    pub board_tolerance_m: f64,
    /// Fastest descent before the brake acts, m/s: when the flesh gives way
    /// (or nothing is under the blade) the set force would otherwise drive
    /// the blade into the board at speed.
    pub max_descent_m_s: f64,
    /// Damping of that brake, N s/m.
    pub brake_damping_n_s_m: f64,
}

impl Default for PressParams {
    fn default() -> Self {
        Self {
            force_n: 90.0,
            max_travel_m: 0.11,
            board_z_m: 0.01,
            down_speed_m_s: 0.05,
            ramp_s: 0.4,
            dwell_s: 0.25,
            timeout_s: 6.0,
            stiffness_z_n_m: 300.0,
            board_tolerance_m: 0.003,
            max_descent_m_s: 0.02,
            brake_damping_n_s_m: 3000.0,
        }
    }
}

/// What the control thread is doing.
#[derive(Debug)]
pub enum Motion {
    /// Hold the hold pose.
    Hold,
    /// Follow a planned segment, one setpoint per cycle.
    Follow {
        /// The setpoints.
        buffer: SetpointBuffer,
        /// Cycle index into the buffer.
        index: usize,
        /// Contact is expected (higher force limit), e.g. a push.
        contact: bool,
    },
    /// Press down from the hold pose.
    Press(PressMotion),
}

/// The end of a segment, reported to the supervisor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOutcome {
    /// Setpoint the arm now holds.
    pub final_setpoint: Setpoint,
    /// A press reached the board (the cut's success signal).
    pub board_reached: bool,
    /// Largest external force during the segment, newtons.
    pub max_force_n: f64,
    /// Lowest TCP height during the segment, metres (base frame).
    pub min_tcp_z_m: f64,
    /// The press gave up (timeout) or ran out of travel before the board.
    pub contact_not_reached: bool,
}

/// Why the core stopped the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// A guard tripped.
    Guard(GuardViolation),
    /// The robot reported an error (reflex, joint limit, communication).
    RobotError {
        /// The robot's error flags.
        flags: u32,
    },
    /// Robot state stopped arriving.
    StateTimeout,
    /// Asked to stop (e.g. SIGTERM).
    Requested,
}

/// What a cycle produced besides the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CycleEvent {
    /// Nothing to report.
    None,
    /// The active segment ended.
    SegmentDone(SegmentOutcome),
    /// The arm was stopped and holds; new motions are refused until reset.
    Stopped(StopReason),
}

/// Configuration of the core.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CoreConfig {
    /// Impedance gains.
    pub gains: ImpedanceGains,
    /// Torque limiter.
    pub torque_limits: TorqueLimitsConfig,
    /// Guards.
    pub guards: GuardConfig,
}

/// The control core.
pub struct ControlCore {
    model: PandaModel,
    impedance: CartesianImpedance,
    limiter: TorqueLimiter,
    guards: Guards,
    motion: Motion,
    hold: Setpoint,
    stopped: Option<StopReason>,
    returned: Option<SetpointBuffer>,
    segment_max_force_n: f64,
    segment_min_z_m: f64,
    diagnostics: ImpedanceDiagnostics,
    last_setpoint: Setpoint,
    current_pose: Isometry3<f64>,
    /// The arm holds while touching something (after a press, a contact
    /// move, or a stop in contact): the contact force limit applies until the
    /// external force has dropped, so lifting off is not a "collision".
    hold_in_contact: bool,
    initialised: bool,
    /// The robot's sequence number in the last state seen.
    last_sequence: Option<u64>,
    /// The next command ends the robot's motion ([`Self::end_robot_motion`]).
    ending_robot_motion: bool,
}

/// The most robot cycles one controller cycle advances a trajectory by: a
/// longer gap trips the robot's communication limit anyway.
const MAX_ADVANCE_CYCLES: u64 = 50;

impl ControlCore {
    /// A core for the arm `model` (with its tool), holding until told otherwise.
    pub fn new(model: PandaModel, config: &CoreConfig, q_nullspace_rad: [f64; 7]) -> Self {
        Self {
            model,
            impedance: CartesianImpedance::new(config.gains, q_nullspace_rad, CONTROL_PERIOD_S),
            limiter: TorqueLimiter::new(config.torque_limits),
            guards: Guards::new(config.guards),
            motion: Motion::Hold,
            hold: Setpoint::default(),
            stopped: None,
            returned: None,
            segment_max_force_n: 0.0,
            segment_min_z_m: f64::INFINITY,
            diagnostics: ImpedanceDiagnostics::default(),
            last_setpoint: Setpoint::default(),
            current_pose: Isometry3::identity(),
            hold_in_contact: false,
            initialised: false,
            last_sequence: None,
            ending_robot_motion: false,
        }
    }

    /// The model the core controls with.
    pub fn model(&self) -> &PandaModel {
        &self.model
    }

    /// Why the arm is stopped, if it is.
    pub fn stopped(&self) -> Option<StopReason> {
        self.stopped
    }

    /// Diagnostics of the last cycle (tracking errors, TCP velocity).
    pub fn diagnostics(&self) -> &ImpedanceDiagnostics {
        &self.diagnostics
    }

    /// The setpoint of the last cycle.
    pub fn last_setpoint(&self) -> &Setpoint {
        &self.last_setpoint
    }

    /// The setpoint the arm holds between motions.
    pub fn hold_setpoint(&self) -> &Setpoint {
        &self.hold
    }

    /// True while a press runs.
    pub fn pressing(&self) -> bool {
        matches!(self.motion, Motion::Press(_))
    }

    /// True while no segment is running.
    pub fn idle(&self) -> bool {
        matches!(self.motion, Motion::Hold)
    }

    /// Take back a finished segment buffer (for reuse off the control thread).
    pub fn take_returned_buffer(&mut self) -> Option<SetpointBuffer> {
        self.returned.take()
    }

    /// Start following `buffer`. Refused (buffer handed back) while stopped
    /// or busy.
    pub fn start_follow(
        &mut self,
        buffer: SetpointBuffer,
        contact: bool,
    ) -> Result<(), SetpointBuffer> {
        if self.stopped.is_some() || !self.idle() || buffer.is_empty() {
            return Err(buffer);
        }
        self.begin_segment();
        self.motion = Motion::Follow {
            buffer,
            index: 0,
            contact,
        };
        Ok(())
    }

    /// Start a press from the hold pose. `false` when refused.
    pub fn start_press(&mut self, params: PressParams) -> bool {
        if self.stopped.is_some() || !self.idle() {
            return false;
        }
        self.begin_segment();
        self.motion = Motion::Press(PressMotion::new(params, self.hold.position_m[2]));
        true
    }

    /// Every command from now on carries `motion_finished`: the robot ends
    /// the motion and holds the arm itself, so commands may stop without a
    /// communication error (libfranka's `MotionFinished`). The controller's
    /// last cycle before it exits.
    pub fn end_robot_motion(&mut self) {
        self.ending_robot_motion = true;
    }

    /// Stop now and hold where the arm is.
    pub fn request_stop(&mut self) {
        self.stop(StopReason::Requested);
    }

    /// Stop now for `reason` (e.g. the watchdog) and hold where the arm is.
    pub fn stop_now(&mut self, reason: StopReason) {
        self.stop(reason);
    }

    /// Clear a stop (after the operator or supervisor decided it is safe):
    /// hold where the arm is now.
    pub fn reset(&mut self) {
        self.stopped = None;
        self.initialised = false;
        // The arm may be resting on produce; contact limits until it is not.
        self.hold_in_contact = true;
    }

    /// Robot cycles since the last state seen, from its sequence number. 0
    /// for a stale state (the robot sent nothing new), more than 1 when this
    /// controller missed cycles; 1 for the first state or after the robot
    /// restarted its count.
    fn robot_cycles_since_last(&mut self, sequence: u64) -> u64 {
        let cycles = match self.last_sequence {
            Some(last) if sequence >= last => (sequence - last).min(MAX_ADVANCE_CYCLES),
            _ => 1,
        };
        self.last_sequence = Some(sequence);
        cycles
    }

    fn begin_segment(&mut self) {
        self.segment_max_force_n = 0.0;
        self.segment_min_z_m = f64::INFINITY;
    }

    fn stop(&mut self, reason: StopReason) {
        if self.stopped.is_none() {
            self.stopped = Some(reason);
        }
        if matches!(
            self.motion,
            Motion::Press(_) | Motion::Follow { contact: true, .. }
        ) {
            self.hold_in_contact = true;
        }
        self.finish_motion();
        // Hold where the arm is, not where it was going.
        self.hold = Setpoint::at_rest(&self.current_pose);
        self.impedance.reset_integral();
    }

    fn finish_motion(&mut self) {
        let old = core::mem::replace(&mut self.motion, Motion::Hold);
        if let Motion::Follow { buffer, .. } = old {
            self.returned = Some(buffer);
        }
    }

    /// One cycle: the torque command answering `state`, and what happened.
    pub fn cycle(&mut self, state: &RobotState) -> (TorqueCommand, CycleEvent) {
        let q = state.q_rad;
        let dq = state.dq_rad_s;
        let m = self.model.update(&q, &dq);
        self.current_pose = m.o_t_ee;
        if !self.initialised {
            // First cycle (or after a reset): hold the current pose, start the
            // limiter from what the robot last applied.
            self.hold = Setpoint::at_rest(&m.o_t_ee);
            self.limiter.reset_to(&JointVector::from(state.tau_j_d_nm));
            self.initialised = true;
        }
        // Trajectories advance in the robot's time, as libfranka's `period`
        // does: a stale state holds the setpoint where it is, and cycles this
        // controller missed are skipped. Advancing on its own clock instead
        // let the setpoint run ahead of a stalled robot, which then had to
        // catch up faster than planned.
        let robot_cycles = self.robot_cycles_since_last(state.sequence);
        let robot_dt_s = CONTROL_PERIOD_S * robot_cycles as f64;
        let mut event = CycleEvent::None;
        if self.stopped.is_none() && state.has_errors() {
            self.stop(StopReason::RobotError {
                flags: state.error_flags,
            });
            event = CycleEvent::Stopped(StopReason::RobotError {
                flags: state.error_flags,
            });
        }

        let f_ext = Vector3::new(
            state.o_f_ext_hat_k[0],
            state.o_f_ext_hat_k[1],
            state.o_f_ext_hat_k[2],
        );
        let tcp = m.o_t_ee.translation.vector;
        self.segment_max_force_n = self.segment_max_force_n.max(f_ext.norm());
        self.segment_min_z_m = self.segment_min_z_m.min(tcp.z);

        // The setpoint, the feed-forward wrench and the z stiffness of this cycle.
        let mut stiffness = self.impedance.gains().translational_stiffness_n_m;
        let mut wrench_ff = Vector6::zeros();
        let contact_phase;
        let mut integrate = robot_cycles > 0;
        let mut done: Option<SegmentOutcome> = None;
        let hold = self.hold;
        if self.hold_in_contact
            && f_ext.norm() < 0.5 * self.guards.config().free_space_force_limit_n
        {
            self.hold_in_contact = false;
        }
        let sp = match &mut self.motion {
            Motion::Hold => {
                contact_phase = self.hold_in_contact;
                hold
            }
            Motion::Follow {
                buffer,
                index,
                contact,
            } => {
                contact_phase = *contact;
                let (sp, end) = follow_step(buffer, index, robot_cycles, &hold);
                done = end;
                sp
            }
            Motion::Press(press) => {
                contact_phase = true;
                integrate = false;
                let step = press.step(&hold, &m, &dq, &tcp, robot_dt_s);
                stiffness[2] = step.stiffness_z_n_m;
                wrench_ff[2] = step.force_z_n;
                done = step.done;
                step.setpoint
            }
        };
        let mut sp = sp;
        self.guards.clamp_setpoint(&mut sp);

        if self.stopped.is_none()
            && let Some(v) = self.guards.check(
                &tcp,
                &self.diagnostics.tcp_velocity_m_s,
                &f_ext,
                contact_phase,
            )
        {
            self.stop(StopReason::Guard(v));
            self.hold_in_contact = contact_phase;
            event = CycleEvent::Stopped(StopReason::Guard(v));
            sp = self.hold;
            stiffness = self.impedance.gains().translational_stiffness_n_m;
            wrench_ff = Vector6::zeros();
            done = None;
        }
        if let Some(outcome) = done {
            event = self.end_segment(outcome, contact_phase);
        }

        let input = ImpedanceInput {
            q_rad: &q,
            dq_rad_s: &dq,
            setpoint: &sp,
            wrench_ff,
            translational_stiffness_n_m: stiffness,
            integrate,
        };
        let (tau, diag) = self.impedance.torque(&m, &input);
        self.diagnostics = diag;
        self.last_setpoint = sp;
        let tau = tau + self.guards.joint_limit_torque(&q, &dq);
        let tau = self.limiter.apply(&tau);
        let mut command = TorqueCommand::new(tau.into(), state.sequence);
        command.set_motion_finished(self.ending_robot_motion);
        (command, event)
    }
}

impl ControlCore {
    /// A segment ended: hold its final setpoint at rest, report it.
    fn end_segment(&mut self, mut outcome: SegmentOutcome, contact_phase: bool) -> CycleEvent {
        self.hold_in_contact = contact_phase;
        outcome.max_force_n = self.segment_max_force_n;
        outcome.min_tcp_z_m = self.segment_min_z_m;
        self.hold = outcome.final_setpoint;
        self.hold.velocity_m_s = [0.0; 3];
        self.hold.angular_velocity_rad_s = [0.0; 3];
        self.hold.acceleration_m_s2 = [0.0; 3];
        self.finish_motion();
        CycleEvent::SegmentDone(outcome)
    }
}

/// The setpoint of a segment for a robot that advanced `robot_cycles`
/// cycles since the last state (0: a stale state, the last setpoint again;
/// more than 1: cycles this controller missed are skipped), and the
/// segment's end when this was its last setpoint.
fn follow_step(
    buffer: &SetpointBuffer,
    index: &mut usize,
    robot_cycles: u64,
    hold: &Setpoint,
) -> (Setpoint, Option<SegmentOutcome>) {
    if robot_cycles == 0 {
        // The last setpoint again; `index` is the next one.
        return (
            buffer.at(index.saturating_sub(1)).copied().unwrap_or(*hold),
            None,
        );
    }
    let skipped = usize::try_from(robot_cycles - 1).unwrap_or(usize::MAX);
    *index = index
        .saturating_add(skipped)
        .min(buffer.len().saturating_sub(1));
    let sp = buffer.at(*index).copied().unwrap_or(*hold);
    *index += 1;
    let done = (*index >= buffer.len()).then_some(SegmentOutcome {
        final_setpoint: sp,
        board_reached: false,
        max_force_n: 0.0,
        min_tcp_z_m: 0.0,
        contact_not_reached: false,
    });
    (sp, done)
}
