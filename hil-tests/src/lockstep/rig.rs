//! The lockstep rig: the control core, the skill executor and the lockstep
//! backend stepped together, one [`control_cycle`] a cycle.

use crate::plant::Plant;
use robochop_shared::messages::{RobotState, SkillFailure, SkillState, TorqueCommand};

use super::LockstepBackend;
use robochop_rt::backend::RobotBackend;
use robochop_rt::config::ControllerConfig;
use robochop_rt::control::impedance::ImpedanceDiagnostics;
use robochop_rt::control_core::{ControlCore, CycleEvent};
use robochop_rt::control_cycle::{Cycle, control_cycle};
use robochop_rt::executor::{SkillExecutor, SkillResult};
use robochop_rt::skills::{SkillContext, SkillPlan};
use robochop_rt::trajectory::Setpoint;

/// What one cycle looked like, for tests and recorders.
#[derive(Debug, Clone, Copy)]
pub struct CycleView<'a> {
    /// The state the command answered.
    pub state: &'a RobotState,
    /// The command sent.
    pub command: &'a TorqueCommand,
    /// The setpoint tracked.
    pub setpoint: &'a Setpoint,
    /// Tracking errors and TCP velocity.
    pub diagnostics: &'a ImpedanceDiagnostics,
    /// The event of this cycle.
    pub event: &'a CycleEvent,
    /// A press is running (the setpoint is a force, not a path).
    pub pressing: bool,
}

/// The lockstep rig.
pub struct LockstepRig {
    backend: LockstepBackend,
    core: ControlCore,
    executor: SkillExecutor,
    context: SkillContext,
}

impl LockstepRig {
    /// A rig controlling `plant` with `config`.
    pub fn new(plant: Plant, config: &ControllerConfig) -> Self {
        Self {
            backend: LockstepBackend::new(plant),
            core: ControlCore::new(config.model(), &config.control, config.posture()),
            executor: SkillExecutor::new(),
            context: config.skill_context(),
        }
    }

    /// The plant (ground truth: for scoring and assertions only).
    pub fn plant(&self) -> &Plant {
        self.backend.plant()
    }

    /// The plant, mutable (camera captures, test set-up).
    pub fn plant_mut(&mut self) -> &mut Plant {
        self.backend.plant_mut()
    }

    /// The control core.
    pub fn core(&self) -> &ControlCore {
        &self.core
    }

    /// The control core, mutable (reset after a stop).
    pub fn core_mut(&mut self) -> &mut ControlCore {
        &mut self.core
    }

    /// Skill context (board calibration, skill settings).
    pub fn context(&self) -> &SkillContext {
        &self.context
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.backend.time_s()
    }

    /// One control cycle; `view` sees it. Returns a finished skill's result.
    pub fn cycle(&mut self, mut view: impl FnMut(&CycleView<'_>)) -> Option<SkillResult> {
        // The lockstep plant always has a state and its link never fails.
        let event = match control_cycle(&mut self.backend, &mut self.core) {
            Ok(Cycle {
                state: Some(state),
                command: Some(command),
                event,
            }) => {
                view(&CycleView {
                    state: &state,
                    command: &command,
                    setpoint: self.core.last_setpoint(),
                    diagnostics: self.core.diagnostics(),
                    event: &event,
                    pressing: self.core.pressing(),
                });
                event
            }
            Ok(cycle) => cycle.event,
            Err(_) => CycleEvent::None,
        };
        let result = self.executor.service(&mut self.core, &event);
        let _ = self.backend.wait_next_cycle();
        result
    }

    /// A stall of the controller (its machine did not schedule it): the
    /// plant runs `cycles` cycles without a command, holding the last torque
    /// as the robot does.
    pub fn stall_controller(&mut self, cycles: u32) {
        for _ in 0..cycles {
            self.backend.plant_mut().step(None);
        }
    }

    /// A stall of the robot's side: the controller runs `cycles` cycles on
    /// the last state while the plant stands still; the robot gets the last
    /// command when it runs again. Returns a skill's result if one ended.
    pub fn stall_plant(&mut self, cycles: u32) -> Option<SkillResult> {
        let state = self.backend.plant().state();
        let mut result = None;
        for _ in 0..cycles {
            let (command, event) = self.core.cycle(&state);
            let _ = self.backend.write_command(&command);
            result = result.or(self.executor.service(&mut self.core, &event));
        }
        result
    }

    /// Start `plan`; [`Self::cycle`] then drives it to its end.
    pub fn start(&mut self, plan: SkillPlan) {
        self.executor.start(plan);
        // Kick off the first segment.
        let _ = self.executor.service(&mut self.core, &CycleEvent::None);
    }

    /// Run `plan` to its end (or `timeout_s` of simulated time), calling
    /// `view` every cycle.
    pub fn run(
        &mut self,
        plan: SkillPlan,
        timeout_s: f64,
        mut view: impl FnMut(&CycleView<'_>),
    ) -> SkillResult {
        let kind = plan.kind;
        self.start(plan);
        let t_end = self.time_s() + timeout_s;
        while self.time_s() < t_end {
            if let Some(r) = self.cycle(&mut view) {
                return r;
            }
        }
        self.core.request_stop();
        let mut r = self.executor.cancel().unwrap_or(SkillResult {
            kind,
            state: SkillState::Failed,
            failure: SkillFailure::Timeout,
            detail: String::new(),
            board_reached: false,
            max_force_n: 0.0,
            min_tcp_z_m: 0.0,
            segments_done: 0,
        });
        r.state = SkillState::Failed;
        r.failure = SkillFailure::Timeout;
        r.detail = format!("did not finish within {timeout_s:.1} s");
        r
    }

    /// Hold still for `duration_s` of simulated time.
    pub fn settle(&mut self, duration_s: f64) {
        let t_end = self.time_s() + duration_s;
        while self.time_s() < t_end {
            self.cycle(|_| {});
        }
    }

    /// The robot's error flags in its newest state (0: none).
    pub fn robot_error_flags(&self) -> u32 {
        self.backend.plant().arm().error_flags()
    }

    /// The robot's automatic error recovery, through the robot backend as
    /// the deployed controller calls it.
    pub fn recover_robot(&mut self) {
        // The lockstep plant's recovery cannot fail.
        let _ = self.backend.recover();
    }

    /// Hold until the controller sees the TCP slower than `speed_m_s`, for
    /// at most `timeout_s` of simulated time; whether it came to rest.
    pub fn settle_to_rest(&mut self, speed_m_s: f64, timeout_s: f64) -> bool {
        let t_end = self.time_s() + timeout_s;
        loop {
            self.cycle(|_| {});
            if self.core.diagnostics().tcp_velocity_m_s.norm() < speed_m_s {
                return true;
            }
            if self.time_s() >= t_end {
                return false;
            }
        }
    }
}
