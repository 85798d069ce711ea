//! The cut's press: down from the hold pose with a set force, ramped in and
//! out, braked when the blade descends too fast, until the board is reached
//! (and dwelt on), the travel runs out or the press times out.

use nalgebra::Vector3;
use robochop_shared::model::{JointVector, ModelUpdate};

use super::{PressParams, SegmentOutcome};
use crate::trajectory::Setpoint;

/// A press under way.
#[derive(Debug)]
pub struct PressMotion {
    /// Parameters.
    pub params: PressParams,
    /// Time since the press started, seconds.
    pub elapsed_s: f64,
    /// Height of the TCP when the press started, metres.
    pub start_z_m: f64,
    /// How long the TCP has been on the board, seconds.
    pub on_board_s: f64,
    /// The board was reached.
    pub board_reached: bool,
    /// Time since the force started ramping down, seconds.
    pub releasing_s: Option<f64>,
}

/// What one press cycle asks of the impedance law.
pub(super) struct PressStep {
    /// The setpoint: the hold pose, lowered.
    pub setpoint: Setpoint,
    /// Stiffness along base z, N/m.
    pub stiffness_z_n_m: f64,
    /// Feed-forward force along base z, N (down is negative).
    pub force_z_n: f64,
    /// The press ended this cycle.
    pub done: Option<SegmentOutcome>,
}

impl PressMotion {
    /// A press starting with the TCP at height `start_z_m`.
    pub fn new(params: PressParams, start_z_m: f64) -> Self {
        Self {
            params,
            elapsed_s: 0.0,
            start_z_m,
            on_board_s: 0.0,
            board_reached: false,
            releasing_s: None,
        }
    }

    /// One cycle of `robot_dt_s` robot time.
    pub(super) fn step(
        &mut self,
        hold: &Setpoint,
        m: &ModelUpdate,
        dq: &[f64; 7],
        tcp: &Vector3<f64>,
        robot_dt_s: f64,
    ) -> PressStep {
        let params = &self.params;
        self.elapsed_s += robot_dt_s;
        let floor = (params.board_z_m - 0.01).max(self.start_z_m - params.max_travel_m);
        let mut sp = *hold;
        sp.position_m[2] = (self.start_z_m - params.down_speed_m_s * self.elapsed_s).max(floor);
        let vz = m
            .zero_jacobian_ee
            .row(2)
            .dot(&JointVector::from(*dq).transpose());
        let force_z_n = self.force_z_n(vz);
        self.track_board(tcp, vz, robot_dt_s);
        PressStep {
            setpoint: sp,
            stiffness_z_n_m: self.params.stiffness_z_n_m,
            force_z_n,
            done: self.end(hold, m),
        }
    }

    /// The feed-forward is the force on the environment: down, ramped in,
    /// ramped out over half the ramp-up time (so the force does not vanish
    /// in one cycle under a blade still on the board), less the brake when
    /// the blade descends faster than allowed.
    fn force_z_n(&self, vz: f64) -> f64 {
        let params = &self.params;
        let ramp_up = if params.ramp_s > 0.0 {
            (self.elapsed_s / params.ramp_s).min(1.0)
        } else {
            1.0
        };
        let ramp_down = match self.releasing_s {
            Some(t) if params.ramp_s > 0.0 => (1.0 - t / (0.5 * params.ramp_s)).max(0.0),
            Some(_) => 0.0,
            None => 1.0,
        };
        let brake = params.brake_damping_n_s_m * (-vz - params.max_descent_m_s).max(0.0);
        (-params.force_n * ramp_up * ramp_down + brake).min(0.0)
    }

    /// The board counts as reached after 30 ms on it at rest; the release
    /// starts after the dwell, at the end of the travel or at the timeout.
    fn track_board(&mut self, tcp: &Vector3<f64>, vz: f64, robot_dt_s: f64) {
        let params = &self.params;
        let on_board = tcp.z <= params.board_z_m + params.board_tolerance_m && vz.abs() < 0.02;
        if on_board {
            self.on_board_s += robot_dt_s;
            if self.on_board_s >= 0.03 {
                self.board_reached = true;
            }
        } else {
            self.on_board_s = 0.0;
        }
        let out_of_travel =
            tcp.z <= self.start_z_m - params.max_travel_m + 0.002 && vz.abs() < 0.01;
        let dwell_over = self.board_reached && self.on_board_s >= params.dwell_s;
        if self.releasing_s.is_none()
            && (dwell_over || out_of_travel || self.elapsed_s >= params.timeout_s)
        {
            self.releasing_s = Some(0.0);
        }
        if let Some(t) = &mut self.releasing_s {
            *t += robot_dt_s;
        }
    }

    /// Once the force has ramped out: hold where the blade ended, at the
    /// press height.
    fn end(&self, hold: &Setpoint, m: &ModelUpdate) -> Option<SegmentOutcome> {
        if !self
            .releasing_s
            .is_some_and(|t| t >= 0.5 * self.params.ramp_s)
        {
            return None;
        }
        let mut end = Setpoint::at_rest(&m.o_t_ee);
        end.orientation_xyzw = hold.orientation_xyzw;
        Some(SegmentOutcome {
            final_setpoint: end,
            board_reached: self.board_reached,
            max_force_n: 0.0,
            min_tcp_z_m: 0.0,
            contact_not_reached: !self.board_reached,
        })
    }
}
