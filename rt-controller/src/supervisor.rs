//! The supervisor thread of the `rt-controller` process: turns skill
//! requests (over iceoryx2, or from the chop loop) into segment programs,
//! drives them on the control thread through [`control_thread::RemoteCore`],
//! and publishes skill status and controller health. It is not real-time:
//! it may allocate, log and plan.
//!
//! [`Supervisor::drive`] is the one path a skill takes, whoever asked for
//! it; [`run`] serves external requests with it, and
//! [`crate::task`] runs the chop loop on it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use robochop_shared::ipc::{self, IpcError};
use robochop_shared::messages::{
    ControllerHealth, RtMode, SkillFailure, SkillRequest, SkillState, SkillStatus, Validate,
    health_flags,
};
use robochop_shared::services;

use robochop_shared::model::PandaModel;

use crate::backend::franka::FrankaSettings;
use crate::config::{BackendConfig, ControllerConfig};
use crate::control_core::{ControlCore, CycleEvent, StopReason};
use crate::control_thread::{self, ControlThreadSummary, CoreReport, RemoteCore};
use crate::executor::{SkillExecutor, SkillResult};
use crate::rt::{IntervalCollector, LatencyReport, RtThread};
use crate::skills::{self, SkillContext, SkillPlan};

/// Why the controller could not run.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The real-time thread could not start (enforce mode).
    #[error(transparent)]
    Realtime(#[from] crate::rt::RealtimeError),
    /// No robot answered.
    #[error("no robot state from {origin} within {waited_s:.0} s: {hint}")]
    NoRobot {
        /// Where the state was awaited (a service, an address).
        origin: String,
        /// What to start or check.
        hint: String,
        /// Seconds waited.
        waited_s: f64,
    },
    /// The chop loop's settings are out of range.
    #[error(transparent)]
    LoopConfig(#[from] crate::planner::loop_config::ConfigError),
    /// The control thread ended with an error.
    #[error("control thread: {0}")]
    ControlThread(String),
    /// The robot was in error when the controller started.
    #[error(
        "the robot is in error: {names} (0x{flags:x}). Make sure the arm is clear, then start with --recover (or set recover_on_start = true) to clear it"
    )]
    RobotInError {
        /// The robot's error flags.
        flags: u32,
        /// libfranka's names for them.
        names: String,
    },
    /// Error recovery did not clear the robot's errors.
    #[error(
        "error recovery did not clear the robot's errors within {waited_s:.0} s: {names} (0x{flags:x}); check the robot (user stop, Desk) and try again"
    )]
    RecoveryFailed {
        /// The flags still set.
        flags: u32,
        /// libfranka's names for them.
        names: String,
        /// Seconds waited.
        waited_s: f64,
    },
}

/// What a run of the controller did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SupervisorSummary {
    /// Control cycles.
    pub cycles: u64,
    /// Deadlines missed.
    pub overruns: u64,
    /// Skills completed / failed / cancelled.
    pub skills_done: u64,
    /// Skills that failed.
    pub skills_failed: u64,
    /// Latency over the whole run.
    pub latency: LatencyReport,
    /// The blade was lifted clear at shutdown.
    pub lifted_at_shutdown: bool,
}

/// How [`Supervisor::drive`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanEnd {
    /// The skill ran to its end (done, failed or cancelled by a stop of the arm).
    Finished(SkillResult),
    /// `stop` was set (SIGINT / SIGTERM) before the skill ended; it is left
    /// running for [`Supervisor::finish`] to cancel and lift clear.
    Interrupted,
    /// The skill took longer than its time limit: it was cancelled and the
    /// arm stopped where it was (holding).
    TimedOut,
    /// The control thread ended (its error comes from [`Supervisor::finish`]).
    ControlThreadEnded,
}

/// What the supervisor knows about the vision, for the health message.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VisionHealth {
    /// Capture time (robot time) of the newest detections received, s.
    pub newest_capture_time_s: Option<f64>,
    /// The detections waited for did not come in time.
    pub stale: bool,
}

/// The supervisor: the non-real-time side of the controller. It owns the
/// iceoryx2 ports, the control thread's proxy and the skill executor, and
/// keeps skill status and controller health published whatever drives it
/// (external skill requests in [`Supervisor::serve_requests`], or the chop
/// loop through [`crate::task::IceoryxIo`]).
pub struct Supervisor<'a> {
    stop: &'a AtomicBool,
    instance: String,
    node: iceoryx2::node::Node<ipc::Service>,
    requests: iceoryx2::port::subscriber::Subscriber<ipc::Service, SkillRequest, ()>,
    status_pub: iceoryx2::port::publisher::Publisher<ipc::Service, SkillStatus, ()>,
    health_pub: iceoryx2::port::publisher::Publisher<ipc::Service, ControllerHealth, ()>,
    remote: RemoteCore,
    collector: IntervalCollector,
    thread: RtThread<ControlThreadSummary>,
    executor: SkillExecutor,
    ctx: SkillContext,
    model: PandaModel,
    rt_mode: RtMode,
    last_health: Instant,
    done: u64,
    failed: u64,
    vision: VisionHealth,
}

/// Run the controller until `stop` is set, serving skill requests on the
/// iceoryx2 services of `instance`.
pub fn run(
    config: &ControllerConfig,
    instance: &str,
    stop: &AtomicBool,
) -> Result<SupervisorSummary, SupervisorError> {
    let mut supervisor = Supervisor::start(config, instance, stop)?;
    eprintln!("rt-controller: robot connected on instance {instance}; waiting for skill requests");
    supervisor.serve_requests();
    supervisor.finish()
}

/// What a panic said, when it said it as text.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> &str {
    panic
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| panic.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("no message")
}

/// How long the robot has to send its first state: past the Franka
/// backend's own connection timeouts, whose errors say more.
const ROBOT_WAIT: Duration = Duration::from_secs(5);
/// How long the robot has to clear its errors once asked.
const RECOVERY_WAIT: Duration = Duration::from_secs(2);

/// Waits for the control thread's first report with robot time started.
fn wait_for_robot(
    remote: &mut RemoteCore,
    thread: &RtThread<ControlThreadSummary>,
    backend: &BackendConfig,
    instance: &str,
) -> Result<CoreReport, SupervisorError> {
    let t0 = Instant::now();
    loop {
        while remote.next_report().is_some() {}
        if let Some(r) = remote.last_report()
            && r.robot_time_s > 0.0
        {
            return Ok(*r);
        }
        if t0.elapsed() > ROBOT_WAIT || thread.is_finished() {
            let (origin, hint) = match backend {
                BackendConfig::Franka { address, .. } => (
                    format!("the robot at {address}"),
                    "check that FCI is active in Desk (or that `plant-sim --fci` runs)".to_string(),
                ),
                _ => (
                    services::service_name(instance, services::ROBOT_STATE)
                        .map(|s| s.as_str().to_string())
                        .unwrap_or_default(),
                    format!(
                        "start the robot side first (`plant-sim --instance {instance}`, or the robot bridge)"
                    ),
                ),
            };
            return Err(SupervisorError::NoRobot {
                origin,
                hint,
                waited_s: ROBOT_WAIT.as_secs_f64(),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A robot found in error is reported, or recovered when `recover` says
/// so (`--recover`, `recover_on_start`); a robot without errors starts
/// from a clean hold (a hiccup while both sides were starting may have
/// tripped the watchdog).
fn clear_robot_errors(
    remote: &mut RemoteCore,
    first: CoreReport,
    recover: bool,
) -> Result<(), SupervisorError> {
    let flags = first.robot_error_flags;
    if flags == 0 {
        if first.stopped.is_some() {
            remote.reset();
        }
        return Ok(());
    }
    let names = crate::executor::robot_error_names(flags);
    if !recover {
        return Err(SupervisorError::RobotInError { flags, names });
    }
    eprintln!("rt-controller: the robot reports {names} (0x{flags:x}); recovering (--recover)");
    recover_robot(remote).map_err(|left| SupervisorError::RecoveryFailed {
        flags: left,
        names: crate::executor::robot_error_names(left),
        waited_s: RECOVERY_WAIT.as_secs_f64(),
    })
}

/// Asks the robot to clear its errors and waits (2 s at most) until its
/// states show none, then holds where the arm is. `Err` carries the error
/// bits left.
fn recover_robot(remote: &mut RemoteCore) -> Result<(), u32> {
    remote.recover();
    let t0 = Instant::now();
    while t0.elapsed() < RECOVERY_WAIT {
        std::thread::sleep(Duration::from_millis(5));
        while remote.next_report().is_some() {}
        if remote.caught_up()
            && let Some(r) = remote.last_report()
            && r.robot_error_flags == 0
        {
            if r.stopped.is_some() {
                remote.reset();
            }
            return Ok(());
        }
    }
    Err(remote.last_report().map_or(0, |r| r.robot_error_flags))
}

/// The Franka backend's settings from a checked configuration.
fn franka_settings(
    config: &ControllerConfig,
    address: &str,
    protocol_version: u16,
) -> Result<FrankaSettings, SupervisorError> {
    let bad = |what: String| SupervisorError::ControlThread(what);
    let address = crate::backend::franka::parse_address(address)
        .ok_or_else(|| bad(format!("backend.address {address:?} is not an IP address")))?;
    let version = robochop_fci::ProtocolVersion::from_number(protocol_version)
        .map_err(|e| bad(format!("backend.protocol_version: {e}")))?;
    Ok(FrankaSettings::new(
        address,
        version,
        config.state_timeout_cycles,
        &config.control.guards,
        &config.cell.tool(),
    ))
}

fn ipc_error(what: &str, e: impl std::fmt::Debug) -> IpcError {
    IpcError {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

impl<'a> Supervisor<'a> {
    /// Opens the services of `instance`, starts the control thread and
    /// waits (3 s at most) for the robot's state.
    pub fn start(
        config: &ControllerConfig,
        instance: &str,
        stop: &'a AtomicBool,
    ) -> Result<Self, SupervisorError> {
        let node = ipc::node("rt-controller")?;
        let requests = ipc::skill_request(&node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_error("skill request subscriber", e))?;
        let status_pub = ipc::skill_status(&node, instance)?
            .publisher_builder()
            .create()
            .map_err(|e| ipc_error("skill status publisher", e))?;
        let health_pub = ipc::controller_health(&node, instance)?
            .publisher_builder()
            .create()
            .map_err(|e| ipc_error("controller health publisher", e))?;

        let core = ControlCore::new(config.model(), &config.control, config.posture());
        let (mut remote, collector, thread) = match &config.backend {
            BackendConfig::Franka {
                address,
                protocol_version,
                busy_poll,
                ..
            } => control_thread::start_franka(
                FrankaSettings {
                    busy_poll: *busy_poll,
                    ..franka_settings(config, address, *protocol_version)?
                },
                core,
                &config.realtime,
            )?,
            _ => control_thread::start_iceoryx(
                instance.to_string(),
                config.state_timeout_cycles,
                core,
                &config.realtime,
            )?,
        };

        let first = match wait_for_robot(&mut remote, &thread, &config.backend, instance) {
            Ok(r) => r,
            Err(e) => {
                remote.shutdown();
                // The thread's own word beats "no robot state": a link that
                // failed, or a panic (which no accepted config can cause).
                return Err(match thread.join() {
                    Ok(ControlThreadSummary { error: Some(e), .. }) => {
                        SupervisorError::ControlThread(e)
                    }
                    Ok(_) => e,
                    Err(panic) => SupervisorError::ControlThread(format!(
                        "panicked: {}",
                        panic_text(panic.as_ref())
                    )),
                });
            }
        };
        if let Err(e) = clear_robot_errors(&mut remote, first, config.recover_on_start) {
            remote.shutdown();
            let _ = thread.join();
            return Err(e);
        }
        let rt_mode = if config.realtime.mode == crate::rt::RealtimeMode::Enforce {
            RtMode::Enforced
        } else {
            RtMode::Ignored
        };
        Ok(Self {
            stop,
            instance: instance.to_string(),
            node,
            requests,
            status_pub,
            health_pub,
            remote,
            collector,
            thread,
            executor: SkillExecutor::new(),
            ctx: config.skill_context(),
            model: config.model(),
            rt_mode,
            last_health: Instant::now(),
            done: 0,
            failed: 0,
            vision: VisionHealth::default(),
        })
    }

    /// The iceoryx2 node (for more ports on this thread).
    pub fn node(&self) -> &iceoryx2::node::Node<ipc::Service> {
        &self.node
    }

    /// The iceoryx2 instance.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// The arm is stopped, as of the control thread's newest report.
    pub fn stopped(&self) -> bool {
        self.remote
            .last_report()
            .is_some_and(|r| r.stopped.is_some())
    }

    /// Waits, the control thread holding, until its reports show the TCP
    /// slower than `speed_m_s`, for at most `timeout`; whether it came to
    /// rest.
    pub fn wait_at_rest(&mut self, speed_m_s: f64, timeout: Duration) -> bool {
        let t0 = Instant::now();
        loop {
            while self.remote.next_report().is_some() {}
            if self
                .remote
                .last_report()
                .is_some_and(|r| r.tcp_speed_m_s < speed_m_s)
            {
                return true;
            }
            if t0.elapsed() >= timeout || self.thread.is_finished() {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Clear a stop: the arm holds where it is.
    pub fn reset(&mut self) {
        self.remote.reset();
    }

    /// The robot's error bits in the newest state (0: none).
    pub fn robot_error_flags(&mut self) -> u32 {
        while self.remote.next_report().is_some() {}
        self.remote.last_report().map_or(0, |r| r.robot_error_flags)
    }

    /// Clears the robot's errors (automatic error recovery) and holds
    /// where the arm is; `Err` carries the error bits left after 2 s.
    pub fn recover_robot(&mut self) -> Result<(), u32> {
        recover_robot(&mut self.remote)
    }

    /// The pose the arm holds now, from the control thread's newest report.
    pub fn hold_pose(&mut self) -> Option<nalgebra::Isometry3<f64>> {
        while self.remote.next_report().is_some() {}
        self.remote.last_report().map(|r| r.hold.pose())
    }

    /// What skills are planned with.
    pub fn skill_context(&self) -> &SkillContext {
        &self.ctx
    }

    /// The arm model.
    pub fn model(&self) -> &PandaModel {
        &self.model
    }

    /// True once SIGINT / SIGTERM asked the process to stop, or the control
    /// thread ended.
    pub fn should_stop(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.thread.is_finished()
    }

    /// Robot time of the newest report from the control thread, s.
    pub fn robot_time_s(&self) -> Option<f64> {
        self.remote.last_report().map(|r| r.robot_time_s)
    }

    /// Sets what the health message says about the vision.
    pub fn set_vision_health(&mut self, vision: VisionHealth) {
        self.vision = vision;
    }

    /// Takes the control thread's reports, lets the executor start the next
    /// segment, answers skill requests that arrive while a skill runs
    /// (cancelled: busy) and publishes health every 100 ms. Returns the
    /// result of a skill that ended.
    pub fn pump(&mut self) -> Option<SkillResult> {
        let mut ended = None;
        let mut any = false;
        while let Some(report) = self.remote.next_report() {
            any = true;
            if let Some(result) = self.executor.service(&mut self.remote, &report.event) {
                ended = Some(result);
            }
            if let CycleEvent::Stopped(reason) = report.event {
                eprintln!(
                    "rt-controller: arm stopped: {}",
                    crate::executor::describe_stop(&reason).1
                );
            }
        }
        if !any && let Some(result) = self.executor.service(&mut self.remote, &CycleEvent::None) {
            ended = Some(result);
        }
        if self.executor.busy() {
            while let Ok(Some(sample)) = self.requests.receive() {
                let _ = self
                    .status_pub
                    .send_copy(SkillStatus::new(sample.id, SkillState::Cancelled));
            }
        }
        self.publish_health();
        ended
    }

    fn publish_health(&mut self) {
        if self.last_health.elapsed() < Duration::from_millis(100) {
            return;
        }
        let Some(r) = self.remote.last_report() else {
            return;
        };
        self.last_health = Instant::now();
        self.collector.collect();
        let interval = self.collector.last_interval().copied();
        let mut flags = 0;
        if matches!(r.stopped, Some(StopReason::StateTimeout)) {
            flags |= health_flags::WATCHDOG_TRIPPED;
        }
        if matches!(r.stopped, Some(StopReason::RobotError { .. })) {
            flags |= health_flags::ROBOT_ERROR;
        }
        if self.vision.stale {
            flags |= health_flags::VISION_STALE;
        }
        let detections_age_s =
            (r.robot_time_s - self.vision.newest_capture_time_s.unwrap_or(0.0)).max(0.0) as f32;
        let health = ControllerHealth {
            time_s: r.robot_time_s,
            cycles: r.cycles,
            overruns: r.overruns.min(r.cycles),
            wakeup_latency_p99_us: interval.map(|i| i.wakeup.p99_us as f32).unwrap_or(0.0),
            wakeup_latency_max_us: r.max_wakeup_us as f32,
            compute_p99_us: interval.map(|i| i.compute.p99_us as f32).unwrap_or(0.0),
            compute_max_us: r.max_compute_us as f32,
            rt_mode: self.rt_mode.to_u8(),
            detections_age_s,
            flags,
            ..ControllerHealth::default()
        };
        let _ = self.health_pub.send_copy(health);
    }

    /// Runs `plan` to its end while keeping health published: the one path
    /// every skill takes, whether an external request or the chop loop asked
    /// for it. A stopped arm is reset first (the request after a stop is the
    /// supervisor's decision to go on). `id` is the request id its status is
    /// published under. With `interruptible`, a stop signal ends the wait
    /// ([`PlanEnd::Interrupted`]); after `timeout` the skill is cancelled and
    /// the arm holds where it is ([`PlanEnd::TimedOut`]).
    pub fn drive(
        &mut self,
        plan: SkillPlan,
        id: Option<u64>,
        timeout: Duration,
        interruptible: bool,
    ) -> PlanEnd {
        if self
            .remote
            .last_report()
            .is_some_and(|r| r.stopped.is_some())
        {
            self.remote.reset();
        }
        self.executor.start(plan);
        if let Some(id) = id {
            let _ = self
                .status_pub
                .send_copy(SkillStatus::new(id, SkillState::Running));
        }
        let t0 = Instant::now();
        loop {
            if let Some(result) = self.pump() {
                self.report(id, &result);
                return PlanEnd::Finished(result);
            }
            if self.thread.is_finished() {
                return PlanEnd::ControlThreadEnded;
            }
            if interruptible && self.stop.load(Ordering::Relaxed) {
                return PlanEnd::Interrupted;
            }
            if t0.elapsed() > timeout {
                if let Some(mut result) = self.executor.cancel() {
                    result.detail = format!("timed out after {:.1} s", timeout.as_secs_f64());
                    self.report(id, &result);
                }
                self.remote.stop();
                self.remote.reset();
                return PlanEnd::TimedOut;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Keeps the arm holding (no skill runs) for `duration` while health is
    /// published. Returns `false` when a stop signal cut it short.
    pub fn hold(&mut self, duration: Duration) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < duration {
            self.pump();
            if self.should_stop() {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    /// Serves skill requests until a stop signal (or the control thread's end).
    pub fn serve_requests(&mut self) {
        while !self.should_stop() {
            self.pump();
            let Ok(Some(sample)) = self.requests.receive() else {
                std::thread::sleep(Duration::from_millis(1));
                continue;
            };
            let request = *sample;
            drop(sample);
            if request.validate().is_err() {
                eprintln!("rt-controller: dropped an invalid skill request");
                continue;
            }
            let Some(plan) = skills::plan_for(&request, &self.ctx, &self.model) else {
                continue;
            };
            // No time limit: a skill ends by itself or the arm stops it.
            self.drive(plan, Some(request.id), Duration::MAX, true);
        }
    }

    fn report(&mut self, id: Option<u64>, result: &SkillResult) {
        finish(
            &self.status_pub,
            id,
            result,
            &mut self.done,
            &mut self.failed,
        );
    }

    /// Shutdown: cancels what runs, lifts the blade clear of the board,
    /// ends the control thread and returns the run's summary.
    pub fn finish(mut self) -> Result<SupervisorSummary, SupervisorError> {
        let mut lifted = false;
        if !self.thread.is_finished() {
            if let Some(result) = self.executor.cancel() {
                self.report(None, &result);
            }
            self.remote.stop();
            self.remote.reset();
            // Give the control thread a few cycles to hold where it is.
            std::thread::sleep(Duration::from_millis(20));
            while self.remote.next_report().is_some() {}
            let hold = self.remote.last_report().map(|r| r.hold);
            if let Some(hold) = hold {
                match crate::skills::lift_clear(&self.ctx, &hold.pose()) {
                    Some(plan) => match self.drive(plan, None, Duration::from_secs(5), false) {
                        PlanEnd::Finished(r) => {
                            lifted = r.state == SkillState::Done;
                            if !lifted {
                                eprintln!(
                                    "rt-controller: lifting the blade at shutdown failed: {}",
                                    r.detail
                                );
                            }
                        }
                        other => {
                            eprintln!("rt-controller: lifting the blade at shutdown: {other:?}")
                        }
                    },
                    None => lifted = true,
                }
            }
            if !lifted {
                eprintln!(
                    "rt-controller: the blade was not lifted at shutdown (hold {:?})",
                    hold.map(|h| h.position_m)
                );
            }
            self.remote.shutdown();
        }
        let summary = self
            .thread
            .join()
            .map_err(|_| SupervisorError::ControlThread("the control thread panicked".into()))?;
        if let Some(e) = summary.error {
            return Err(SupervisorError::ControlThread(e));
        }
        let total = self.collector.finish(summary.recorder);
        Ok(SupervisorSummary {
            cycles: summary.cycles,
            overruns: summary.overruns,
            skills_done: self.done,
            skills_failed: self.failed,
            latency: total.summary(),
            lifted_at_shutdown: lifted,
        })
    }
}

fn finish(
    status_pub: &iceoryx2::port::publisher::Publisher<ipc::Service, SkillStatus, ()>,
    id: Option<u64>,
    result: &SkillResult,
    done: &mut u64,
    failed: &mut u64,
) {
    match result.state {
        SkillState::Failed => *failed += 1,
        _ => *done += 1,
    }
    let Some(id) = id else { return };
    let mut status = match result.state {
        SkillState::Failed => SkillStatus::failed(
            id,
            if result.failure == SkillFailure::None {
                SkillFailure::Timeout
            } else {
                result.failure
            },
        ),
        state => SkillStatus::new(id, state),
    };
    status.set_board_reached(result.board_reached);
    status.progress = 1.0;
    status.max_contact_force_n = result.max_force_n as f32;
    let _ = status_pub.send_copy(status);
    eprintln!(
        "rt-controller: skill {id} {:?}: {:?}{}",
        result.kind,
        result.state,
        if result.detail.is_empty() {
            String::new()
        } else {
            format!(" ({})", result.detail)
        }
    );
}
