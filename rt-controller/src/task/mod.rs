//! A task in the `rt-controller` process: the chop loop's robot and vision
//! as a [`LoopIo`] on the supervisor thread, and [`run_task`], the wiring
//! of controller, loop and record. The planner itself sees only
//! detections and skill results; this is where it meets the process.
//!
//! - [`LoopIo::run_skill`] runs the request through [`Supervisor::drive`],
//!   the same path an external skill request takes.
//! - [`LoopIo::observe`] runs the observe skill, holds for
//!   [`IceoryxIoConfig::settle_s`] so the arm is at rest, notes the robot
//!   time at that moment (the clock the plant stamps its frames with), and
//!   then waits, holding, for a [`Detections`] message whose
//!   `capture_time_s` is later than it. With
//!   [`IceoryxIoConfig::request_frames`] it asks the plant for a frame
//!   (PlantControl RequestFrame, for `plant-sim --fps 0`; a streaming camera
//!   does not need it) and asks again every
//!   [`IceoryxIoConfig::frame_request_interval_s`], since a frame published
//!   while vision-host is down is lost. After
//!   [`IceoryxIoConfig::detections_timeout_s`] the call fails with
//!   [`LoopIoError::Timeout`] and the loop's own retries apply; the
//!   controller's health says the vision is stale meanwhile.
//!
//! While it waits nothing moves: the arm holds the observe pose, and no
//! detection captured before the arm settled is ever returned.
//!
//! [`run_task`] puts it together: start the controller, run the loop on the
//! goals, lift and shut down.

pub mod io_config;

pub use io_config::{IceoryxIoConfig, IoConfigError};

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use robochop_shared::ipc::{self, IpcError};
use robochop_shared::messages::{
    Detections, PlantControl, PlantControlKind, SkillRequest, SkillState, Validate,
};

use crate::config::ControllerConfig;
use crate::executor::SkillResult;
use crate::planner::chop_loop::{ChopLoop, LoopError, LoopIo, LoopIoError, LoopReport};
use crate::planner::goals::Goal;
use crate::planner::run_record::RecordSink;
use crate::skills::SkillPlan;
use crate::skills::session::{self, SkillRunner};
use crate::supervisor::{PlanEnd, Supervisor, SupervisorError, SupervisorSummary, VisionHealth};

/// The chop loop's [`LoopIo`] on the supervisor thread.
pub struct IceoryxIo<'s, 'a> {
    supervisor: &'s mut Supervisor<'a>,
    config: IceoryxIoConfig,
    detections: Subscriber<ipc::Service, Detections, ()>,
    plant_control: Option<Publisher<ipc::Service, PlantControl, ()>>,
    newest_capture_time_s: Option<f64>,
    /// Robot error recoveries so far this task.
    recoveries: u32,
}

/// How many times a task clears a robot error (a reflex, lost commands)
/// and goes on; past it a robot error ends the skills that meet it, for a
/// person to look at the arm.
pub const MAX_ROBOT_RECOVERIES: u32 = 3;

/// Whether a stop with the robot's error `flags` is cleared by the robot's
/// automatic error recovery: there is an error, and `recoveries` (the
/// task's count, raised here when it is) is below [`MAX_ROBOT_RECOVERIES`].
pub fn take_recovery(flags: u32, recoveries: &mut u32) -> bool {
    if flags == 0 || *recoveries >= MAX_ROBOT_RECOVERIES {
        return false;
    }
    *recoveries += 1;
    true
}

impl<'s, 'a> IceoryxIo<'s, 'a> {
    /// Opens the detections subscriber (and, with
    /// [`IceoryxIoConfig::request_frames`], the plant-control publisher) on
    /// the supervisor's node and instance.
    pub fn new(
        supervisor: &'s mut Supervisor<'a>,
        config: IceoryxIoConfig,
    ) -> Result<Self, IpcError> {
        let instance = supervisor.instance().to_string();
        let detections = ipc::detections(supervisor.node(), &instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError {
                what: "detections subscriber".into(),
                detail: format!("{e:?}"),
            })?;
        let plant_control = if config.request_frames {
            Some(
                ipc::plant_control(supervisor.node(), &instance)?
                    .publisher_builder()
                    .create()
                    .map_err(|e| IpcError {
                        what: "plant control publisher".into(),
                        detail: format!("{e:?}"),
                    })?,
            )
        } else {
            None
        };
        Ok(Self {
            supervisor,
            config,
            detections,
            plant_control,
            newest_capture_time_s: None,
            recoveries: 0,
        })
    }

    fn drive(&mut self, plan: SkillPlan, id: u64) -> Result<SkillResult, LoopIoError> {
        if self.supervisor.should_stop() {
            return Err(LoopIoError::Interrupted);
        }
        let kind = plan.kind;
        let ctx = *self.supervisor.skill_context();
        let mut runner = SupervisorRunner {
            supervisor: self.supervisor,
            id: Some(id),
            timeout: Duration::from_secs_f64(self.config.skill_timeout_s),
            recoveries: &mut self.recoveries,
        };
        match session::run_skill(&mut runner, &ctx, plan) {
            PlanEnd::Finished(r) => Ok(r),
            PlanEnd::Interrupted => Err(LoopIoError::Interrupted),
            PlanEnd::TimedOut => Err(LoopIoError::Timeout {
                what: format!(
                    "the {kind:?} skill to end ({} s)",
                    self.config.skill_timeout_s
                ),
            }),
            PlanEnd::ControlThreadEnded => Err(LoopIoError::Backend {
                detail: "the control thread ended".into(),
            }),
        }
    }

    /// Takes every detections message waiting; returns the newest one
    /// captured after `after_s` (robot time), if any.
    fn receive_after(&mut self, after_s: f64) -> Option<Detections> {
        let mut found: Option<Detections> = None;
        while let Ok(Some(sample)) = self.detections.receive() {
            let d = *sample;
            if d.capture_time_s.is_finite() {
                self.newest_capture_time_s = Some(
                    self.newest_capture_time_s
                        .map_or(d.capture_time_s, |t| t.max(d.capture_time_s)),
                );
            }
            if d.capture_time_s > after_s
                && found.is_none_or(|f| d.capture_time_s >= f.capture_time_s)
            {
                found = Some(d);
            }
        }
        found
    }

    fn request_frame(&self) {
        if let Some(p) = &self.plant_control {
            let _ = p.send_copy(PlantControl::new(PlantControlKind::RequestFrame, 0, 0.0));
        }
    }

    fn set_stale(&mut self, stale: bool) {
        self.supervisor.set_vision_health(VisionHealth {
            newest_capture_time_s: self.newest_capture_time_s,
            stale,
        });
    }
}

impl LoopIo for IceoryxIo<'_, '_> {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let plan = crate::skills::observe(self.supervisor.skill_context());
        let r = self.drive(plan, 0)?;
        if r.state != SkillState::Done {
            // Let the arm come to rest before the loop retries: a retry that
            // starts while it still moves trips the same guard again.
            if !self
                .supervisor
                .hold(Duration::from_secs_f64(self.config.settle_s.max(0.5)))
            {
                return Err(LoopIoError::Interrupted);
            }
            return Err(LoopIoError::ObserveMoveStopped {
                failure: r.failure,
                detail: r.detail,
            });
        }
        if !self
            .supervisor
            .hold(Duration::from_secs_f64(self.config.settle_s))
        {
            return Err(LoopIoError::Interrupted);
        }
        let settled_s = self
            .supervisor
            .robot_time_s()
            .ok_or_else(|| LoopIoError::Backend {
                detail: "no robot state after the observe move".into(),
            })?;
        // Anything already waiting was captured before the arm settled.
        let _ = self.receive_after(f64::INFINITY);
        self.request_frame();
        let timeout = Duration::from_secs_f64(self.config.detections_timeout_s);
        let interval = Duration::from_secs_f64(self.config.frame_request_interval_s);
        let t0 = Instant::now();
        let mut last_request = t0;
        while t0.elapsed() < timeout {
            self.supervisor.pump();
            if self.supervisor.should_stop() {
                return Err(LoopIoError::Interrupted);
            }
            if let Some(d) = self.receive_after(settled_s) {
                self.set_stale(false);
                return Ok(d);
            }
            if last_request.elapsed() >= interval {
                self.request_frame();
                last_request = Instant::now();
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        self.set_stale(true);
        Err(LoopIoError::Timeout {
            what: format!(
                "detections of a frame captured after robot time {settled_s:.3} s \
                 ({} s; is vision-host running on instance {}?)",
                self.config.detections_timeout_s,
                self.supervisor.instance()
            ),
        })
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        request.validate().map_err(|e| LoopIoError::Backend {
            detail: format!("invalid skill request: {e:?}"),
        })?;
        let plan = crate::skills::plan_for(
            request,
            self.supervisor.skill_context(),
            self.supervisor.model(),
        )
        .ok_or_else(|| LoopIoError::Backend {
            detail: format!("skill kind {} is not known", request.kind),
        })?;
        self.drive(plan, request.id)
    }
}

/// How a task run by [`run_task`] went.
#[derive(Debug)]
pub struct TaskOutcome {
    /// The loop's report, or why it stopped.
    pub result: Result<LoopReport, LoopError>,
    /// Robot time the task took, s.
    pub robot_time_s: f64,
    /// Wall-clock time the task took, s.
    pub wall_time_s: f64,
    /// A stop signal ended the task early.
    pub interrupted: bool,
}

/// Starts the controller on `instance`, runs the chop loop on `goals`
/// (settings from `config.chop_loop` and `config.chop_loop_io`) recording
/// to `sink`, then lifts the blade and shuts down, as on a stop signal.
/// SIGINT / SIGTERM (`stop`) end the task early the same way.
pub fn run_task(
    config: &ControllerConfig,
    instance: &str,
    stop: &AtomicBool,
    goals: &[Goal],
    sink: &mut dyn RecordSink,
) -> Result<(SupervisorSummary, TaskOutcome), SupervisorError> {
    let chop = ChopLoop::new(config.chop_loop, config.cell.board)?;
    let mut supervisor = Supervisor::start(config, instance, stop)?;
    eprintln!("rt-controller: robot connected on instance {instance}; running the task");
    let t0 = Instant::now();
    let start_s = supervisor.robot_time_s().unwrap_or(0.0);
    let result = match IceoryxIo::new(&mut supervisor, config.chop_loop_io) {
        Ok(mut io) => chop.run(goals, &mut io, sink),
        Err(e) => {
            // Lift and release the resources before reporting.
            let _ = supervisor.finish();
            return Err(e.into());
        }
    };
    let outcome = TaskOutcome {
        interrupted: supervisor.should_stop(),
        result,
        robot_time_s: supervisor.robot_time_s().unwrap_or(start_s) - start_s,
        wall_time_s: t0.elapsed().as_secs_f64(),
    };
    let summary = supervisor.finish()?;
    Ok((summary, outcome))
}

/// The supervisor as the skill session's runner: the first plan reports
/// under the request's id, a lift after a failure under none.
struct SupervisorRunner<'s, 'n> {
    supervisor: &'s mut Supervisor<'n>,
    id: Option<u64>,
    timeout: Duration,
    /// The task's count of robot error recoveries.
    recoveries: &'s mut u32,
}

impl SkillRunner for SupervisorRunner<'_, '_> {
    type End = PlanEnd;

    fn run_plan(&mut self, plan: SkillPlan) -> PlanEnd {
        let id = self.id.take();
        self.supervisor.drive(plan, id, self.timeout, true)
    }

    fn result(end: &PlanEnd) -> Option<&SkillResult> {
        match end {
            PlanEnd::Finished(r) => Some(r),
            _ => None,
        }
    }

    fn stopped(&self) -> bool {
        self.supervisor.stopped()
    }

    fn settle(&mut self) {
        self.supervisor.wait_at_rest(
            session::REST_SPEED_M_S,
            Duration::from_secs_f64(session::SETTLE_TIMEOUT_S),
        );
    }

    /// A stop by a robot error (a reflex mid-cut, lost commands) is
    /// cleared by the robot's automatic error recovery, so the loop lifts
    /// and goes on as after any failed skill, at most
    /// [`MAX_ROBOT_RECOVERIES`] times a task; any other stop is reset.
    fn reset(&mut self) {
        let flags = self.supervisor.robot_error_flags();
        if !take_recovery(flags, self.recoveries) {
            self.supervisor.reset();
            return;
        }
        let names = crate::executor::robot_error_names(flags);
        match self.supervisor.recover_robot() {
            Ok(()) => eprintln!(
                "rt-controller: the robot stopped with {names} (0x{flags:x}); recovered it ({} of {MAX_ROBOT_RECOVERIES} this task)",
                self.recoveries
            ),
            Err(left) => eprintln!(
                "rt-controller: the robot stopped with {names} (0x{flags:x}); error recovery left {} (0x{left:x})",
                crate::executor::robot_error_names(left)
            ),
        }
    }

    fn hold_pose(&mut self) -> Option<nalgebra::Isometry3<f64>> {
        self.supervisor.hold_pose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn io_config_defaults_are_valid_and_bad_values_named() {
        assert_eq!(IceoryxIoConfig::default().validate(), Ok(()));
        let c: IceoryxIoConfig = toml::from_str("detections_timeout_s = 2.5").expect("parses");
        assert_eq!(c.detections_timeout_s, 2.5);
        assert_eq!(c.settle_s, IceoryxIoConfig::default().settle_s);
        assert!(toml::from_str::<IceoryxIoConfig>("detection_timeout_s = 2.5").is_err());
        let c = IceoryxIoConfig {
            detections_timeout_s: 0.0,
            ..IceoryxIoConfig::default()
        };
        assert_eq!(
            c.validate().map_err(|e| e.field),
            Err("detections_timeout_s")
        );
        let c = IceoryxIoConfig {
            skill_timeout_s: f64::NAN,
            ..IceoryxIoConfig::default()
        };
        assert!(c.validate().is_err());
    }
}
