//! Runs a skill's segments against the control core, off the control
//! thread: when the core finishes a segment, the executor plans the next
//! one with Ruckig (from where the core holds, so there is no jump) into a
//! spare buffer and starts it.

use std::collections::VecDeque;

use robochop_shared::messages::{SkillFailure, SkillKind, SkillState};

use crate::control::GuardViolation;
use crate::control_core::{ControlCore, CycleEvent, PressParams, StopReason};
use crate::skills::{SegmentSpec, SkillPlan};
use crate::trajectory::Setpoint;
use crate::trajectory::{CartesianPlanner, PlanError, SetpointBuffer};

/// How a skill ended.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillResult {
    /// Which skill.
    pub kind: SkillKind,
    /// Done, Failed or Cancelled.
    pub state: SkillState,
    /// Why it failed (`SkillFailure::None` unless `state` is Failed).
    pub failure: SkillFailure,
    /// Human-readable detail of a failure.
    pub detail: String,
    /// A press of this skill reached the board (the cut's success signal).
    pub board_reached: bool,
    /// Largest external force felt, newtons.
    pub max_force_n: f64,
    /// Lowest TCP height reached, metres (base frame).
    pub min_tcp_z_m: f64,
    /// Segments completed.
    pub segments_done: usize,
}

/// What the executor needs from the control core: the core itself in
/// lockstep, or its proxy on the supervisor thread when the core runs on the
/// real-time thread.
pub trait CoreLink {
    /// The setpoint the arm holds between motions.
    fn hold_setpoint(&self) -> Setpoint;
    /// True while no segment runs.
    fn idle(&self) -> bool;
    /// Start following a planned segment; refused (handed back) when busy or stopped.
    fn start_follow(&mut self, buffer: SetpointBuffer, contact: bool)
    -> Result<(), SetpointBuffer>;
    /// Start a press from the hold pose; `false` when refused.
    fn start_press(&mut self, params: PressParams) -> bool;
    /// A finished segment buffer, for reuse.
    fn take_returned_buffer(&mut self) -> Option<SetpointBuffer>;
}

impl CoreLink for ControlCore {
    fn hold_setpoint(&self) -> Setpoint {
        *ControlCore::hold_setpoint(self)
    }

    fn idle(&self) -> bool {
        ControlCore::idle(self)
    }

    fn start_follow(
        &mut self,
        buffer: SetpointBuffer,
        contact: bool,
    ) -> Result<(), SetpointBuffer> {
        ControlCore::start_follow(self, buffer, contact)
    }

    fn start_press(&mut self, params: PressParams) -> bool {
        ControlCore::start_press(self, params)
    }

    fn take_returned_buffer(&mut self) -> Option<SetpointBuffer> {
        ControlCore::take_returned_buffer(self)
    }
}

/// The executor.
pub struct SkillExecutor {
    planner: CartesianPlanner,
    spares: Vec<SetpointBuffer>,
    queue: VecDeque<SegmentSpec>,
    current: Option<SkillResult>,
}

impl Default for SkillExecutor {
    fn default() -> Self {
        Self::new()
    }
}

impl SkillExecutor {
    /// An executor with two preallocated segment buffers.
    pub fn new() -> Self {
        Self {
            planner: CartesianPlanner::new(),
            spares: vec![SetpointBuffer::new(), SetpointBuffer::new()],
            queue: VecDeque::new(),
            current: None,
        }
    }

    /// True while a skill runs.
    pub fn busy(&self) -> bool {
        self.current.is_some()
    }

    /// Start `plan`; the first segment starts on the next [`SkillExecutor::service`].
    pub fn start(&mut self, plan: SkillPlan) {
        self.queue = plan.segments.into();
        self.current = Some(SkillResult {
            kind: plan.kind,
            state: SkillState::Running,
            failure: SkillFailure::None,
            detail: String::new(),
            board_reached: false,
            max_force_n: 0.0,
            min_tcp_z_m: f64::INFINITY,
            segments_done: 0,
        });
    }

    /// Give the executor the event of the last cycle and let it start the
    /// next segment. Returns the skill's result when it has ended.
    pub fn service(&mut self, core: &mut impl CoreLink, event: &CycleEvent) -> Option<SkillResult> {
        if let Some(buf) = core.take_returned_buffer() {
            self.spares.push(buf);
        }
        let current = self.current.as_mut()?;
        match event {
            CycleEvent::SegmentDone(outcome) => {
                current.segments_done += 1;
                current.board_reached |= outcome.board_reached;
                current.max_force_n = current.max_force_n.max(outcome.max_force_n);
                current.min_tcp_z_m = current.min_tcp_z_m.min(outcome.min_tcp_z_m);
                if outcome.contact_not_reached {
                    // Keep going (lift), but remember the press fell short.
                    current.failure = SkillFailure::ContactNotReached;
                    current.detail = "the blade did not reach the board".into();
                }
            }
            CycleEvent::Stopped(reason) => {
                let (failure, detail) = describe_stop(reason);
                current.state = if failure == SkillFailure::None {
                    SkillState::Cancelled
                } else {
                    SkillState::Failed
                };
                current.failure = failure;
                current.detail = detail;
                self.queue.clear();
                return self.current.take();
            }
            CycleEvent::None => {}
        }
        if !core.idle() {
            return None;
        }
        let Some(next) = self.queue.pop_front() else {
            let mut done = self.current.take()?;
            done.state = if done.failure == SkillFailure::None {
                SkillState::Done
            } else {
                SkillState::Failed
            };
            return Some(done);
        };
        if let Err(e) = self.start_segment(core, next) {
            let current = self.current.as_mut()?;
            current.state = SkillState::Failed;
            current.failure = SkillFailure::WorkspaceViolation;
            current.detail = format!("could not plan the next segment: {e}");
            self.queue.clear();
            return self.current.take();
        }
        None
    }

    fn start_segment(
        &mut self,
        core: &mut impl CoreLink,
        spec: SegmentSpec,
    ) -> Result<(), PlanError> {
        match spec {
            SegmentSpec::MoveTo {
                pose,
                limits,
                contact,
            } => {
                let mut buf = self.spares.pop().unwrap_or_default();
                let from = core.hold_setpoint().pose();
                if let Err(e) = self.planner.plan_into(&from, &pose, &limits, &mut buf) {
                    self.spares.push(buf);
                    return Err(e);
                }
                if let Err(buf) = core.start_follow(buf, contact) {
                    self.spares.push(buf);
                }
            }
            SegmentSpec::Press(params) => {
                core.start_press(params);
            }
        }
        Ok(())
    }

    /// Abandon the running skill (the core keeps holding).
    pub fn cancel(&mut self) -> Option<SkillResult> {
        self.queue.clear();
        let mut r = self.current.take()?;
        r.state = SkillState::Cancelled;
        r.detail = "cancelled".into();
        Some(r)
    }
}

/// The skill failure and a sentence for a stop (`SkillFailure::None` for a
/// requested stop, which cancels rather than fails).
pub fn describe_stop(reason: &StopReason) -> (SkillFailure, String) {
    match reason {
        StopReason::Guard(GuardViolation::ForceReflex { force_n }) => (
            SkillFailure::Reflex,
            format!("unexpected contact: {force_n:.0} N external force"),
        ),
        StopReason::Guard(GuardViolation::Workspace) => (
            SkillFailure::WorkspaceViolation,
            "the blade left the workspace box".into(),
        ),
        StopReason::Guard(GuardViolation::Speed { speed_m_s }) => (
            SkillFailure::Reflex,
            format!("TCP speed {speed_m_s:.2} m/s above the limit"),
        ),
        StopReason::RobotError { flags } => (
            SkillFailure::Reflex,
            format!(
                "the robot reported errors 0x{flags:x} ({}); it needs error recovery (rt-controller --recover)",
                robot_error_names(*flags)
            ),
        ),
        StopReason::StateTimeout => (
            SkillFailure::Communication,
            "robot state stopped arriving".into(),
        ),
        StopReason::Requested => (SkillFailure::None, "stop requested".into()),
    }
}

/// libfranka's names of the error bits in `flags`, comma-separated.
pub fn robot_error_names(flags: u32) -> String {
    let names: Vec<&str> = robochop_shared::messages::robot_errors::names(flags).collect();
    if names.is_empty() {
        "unknown bits".into()
    } else {
        names.join(", ")
    }
}
