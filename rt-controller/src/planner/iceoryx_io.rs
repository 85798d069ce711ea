//! The chop loop's robot and vision in the `rt-controller` process: a
//! [`LoopIo`] on the supervisor thread.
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

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use robochop_shared::ipc::{self, IpcError};
use robochop_shared::messages::{
    Detections, PlantControl, PlantControlKind, SkillRequest, SkillState, Validate,
};
use serde::{Deserialize, Serialize};

use super::chop_loop::{ChopLoop, LoopError, LoopIo, LoopIoError, LoopReport};
use super::goals::Goal;
use super::run_record::RecordSink;
use crate::config::ControllerConfig;
use crate::executor::SkillResult;
use crate::skills::{self, SkillPlan};
use crate::supervisor::{PlanEnd, Supervisor, SupervisorError, SupervisorSummary, VisionHealth};

/// A setting of [`IceoryxIoConfig`] out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("chop loop I/O config: {field} = {value} is out of range ({why})")]
pub struct IoConfigError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is allowed.
    pub why: &'static str,
}

/// How the loop observes and runs skills over iceoryx2 (`[chop_loop_io]`
/// in the controller's TOML). Every field has a default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IceoryxIoConfig {
    /// Hold after the observe move before the frame counts, s. Default
    /// 0.2 s: the impedance law's residual swing has died down, as a
    /// camera exposure needs (lockstep uses 0.1 s of simulated time).
    pub settle_s: f64,
    /// Longest wait for detections of a frame captured after the arm
    /// settled, s (wall clock). Default 5 s: vision-host answers a frame in
    /// well under a second, so this is a dead or stalled vision.
    pub detections_timeout_s: f64,
    /// Ask the plant for a frame (PlantControl RequestFrame) after settling,
    /// for a camera that only renders on request (`plant-sim --fps 0`).
    /// Default true; a streaming camera just publishes one frame more.
    pub request_frames: bool,
    /// While waiting, ask for a frame again after this long, s. Default 1 s.
    pub frame_request_interval_s: f64,
    /// Longest a skill may run before it is cancelled and the arm holds,
    /// s (wall clock). Default 60 s.
    pub skill_timeout_s: f64,
}

impl Default for IceoryxIoConfig {
    fn default() -> Self {
        Self {
            settle_s: 0.2,
            detections_timeout_s: 5.0,
            request_frames: true,
            frame_request_interval_s: 1.0,
            skill_timeout_s: 60.0,
        }
    }
}

impl IceoryxIoConfig {
    /// Checks that every duration is finite and in range.
    pub fn validate(&self) -> Result<(), IoConfigError> {
        let check = |field, value: f64, min: f64, why| {
            if value.is_finite() && value >= min && value <= 3600.0 {
                Ok(())
            } else {
                Err(IoConfigError { field, value, why })
            }
        };
        check("settle_s", self.settle_s, 0.0, "0 to 3600 s")?;
        check(
            "detections_timeout_s",
            self.detections_timeout_s,
            0.01,
            "0.01 to 3600 s",
        )?;
        check(
            "frame_request_interval_s",
            self.frame_request_interval_s,
            0.01,
            "0.01 to 3600 s",
        )?;
        check(
            "skill_timeout_s",
            self.skill_timeout_s,
            0.1,
            "0.1 to 3600 s",
        )
    }
}

/// The chop loop's [`LoopIo`] on the supervisor thread.
pub struct IceoryxIo<'s, 'a> {
    supervisor: &'s mut Supervisor<'a>,
    config: IceoryxIoConfig,
    detections: Subscriber<ipc::Service, Detections, ()>,
    plant_control: Option<Publisher<ipc::Service, PlantControl, ()>>,
    newest_capture_time_s: Option<f64>,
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
        })
    }

    fn drive(&mut self, plan: SkillPlan, id: u64) -> Result<SkillResult, LoopIoError> {
        if self.supervisor.should_stop() {
            return Err(LoopIoError::Interrupted);
        }
        let kind = plan.kind;
        let timeout = Duration::from_secs_f64(self.config.skill_timeout_s);
        match self.supervisor.drive(plan, Some(id), timeout, true) {
            PlanEnd::Finished(r) => {
                if r.state == SkillState::Failed {
                    self.lift_clear();
                }
                Ok(r)
            }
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

    /// After a failed skill the blade may rest on a piece: lift it straight
    /// up, contact allowed, so the next move does not trip the contact
    /// reflex again. A lift that fails is left to the next skill to report.
    fn lift_clear(&mut self) {
        let Some(hold) = self.supervisor.hold_pose() else {
            return;
        };
        if let Some(plan) = skills::lift_clear(self.supervisor.skill_context(), &hold) {
            let timeout = Duration::from_secs_f64(self.config.skill_timeout_s);
            let _ = self.supervisor.drive(plan, None, timeout, true);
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
        let plan = skills::observe(self.supervisor.skill_context());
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
            return Err(LoopIoError::Backend {
                detail: format!("the observe move failed: {}", r.detail),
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
        let plan = crate::supervisor::plan_for(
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
    let chop = ChopLoop::new(config.chop_loop, config.board)?;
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
