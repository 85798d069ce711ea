//! The supervisor thread of the `rt-controller` process: takes skill
//! requests over iceoryx2, turns them into segment programs, drives them on
//! the control thread through [`control_thread::RemoteCore`], and publishes skill status and
//! controller health. It is not real-time: it may allocate, log and plan.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use robochop_shared::ipc::{self, IpcError};
use robochop_shared::messages::{
    ControllerHealth, RtMode, SkillFailure, SkillKind, SkillRequest, SkillState, SkillStatus,
    Validate, health_flags,
};
use robochop_shared::services;

use crate::config::ControllerConfig;
use crate::control_core::{ControlCore, CycleEvent, StopReason};
use crate::control_thread::{self, ControlThreadSummary};
use crate::executor::{SkillExecutor, SkillResult};
use crate::rt::LatencyReport;
use crate::skills::{self, SegmentSpec, SkillPlan};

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
    #[error(
        "no robot state on {service} within {waited_s:.0} s: start the robot side first (`plant-sim --instance {instance}`, or the robot bridge)"
    )]
    NoRobot {
        /// The service waited on.
        service: String,
        /// The instance.
        instance: String,
        /// Seconds waited.
        waited_s: f64,
    },
    /// The control thread ended with an error.
    #[error("control thread: {0}")]
    ControlThread(String),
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

/// Run the controller until `stop` is set. `instance` names the iceoryx2
/// services.
pub fn run(
    config: &ControllerConfig,
    instance: &str,
    stop: &AtomicBool,
) -> Result<SupervisorSummary, SupervisorError> {
    let node = ipc::node("rt-controller")?;
    let requests = ipc::skill_request(&node, instance)?
        .subscriber_builder()
        .create()
        .map_err(|e| IpcError {
            what: "skill request subscriber".into(),
            detail: format!("{e:?}"),
        })?;
    let status_pub = ipc::skill_status(&node, instance)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError {
            what: "skill status publisher".into(),
            detail: format!("{e:?}"),
        })?;
    let health_pub = ipc::controller_health(&node, instance)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError {
            what: "controller health publisher".into(),
            detail: format!("{e:?}"),
        })?;

    let core = ControlCore::new(config.model(), &config.control, config.posture());
    let (mut remote, mut collector, thread) = control_thread::start_iceoryx(
        instance.to_string(),
        config.state_timeout_cycles,
        core,
        &config.realtime,
    )?;

    // Wait for the robot: a report whose robot time has started.
    let t0 = Instant::now();
    let wait = Duration::from_secs(3);
    loop {
        while remote.next_report().is_some() {}
        if let Some(r) = remote.last_report()
            && r.robot_time_s > 0.0
        {
            // A hiccup while both sides were starting may have tripped the
            // watchdog; the link is up now, so start from a clean hold.
            if r.stopped.is_some() {
                remote.reset();
            }
            break;
        }
        if t0.elapsed() > wait || thread.is_finished() {
            remote.shutdown();
            let summary = thread.join().ok();
            if let Some(ControlThreadSummary { error: Some(e), .. }) = summary {
                return Err(SupervisorError::ControlThread(e));
            }
            return Err(SupervisorError::NoRobot {
                service: services::service_name(instance, services::ROBOT_STATE)
                    .map(|s| s.as_str().to_string())
                    .unwrap_or_default(),
                instance: instance.to_string(),
                waited_s: wait.as_secs_f64(),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    eprintln!("rt-controller: robot connected on instance {instance}; waiting for skill requests");

    let ctx = config.skill_context();
    let model = config.model();
    let mut executor = SkillExecutor::new();
    let mut active: Option<u64> = None;
    let mut done = 0u64;
    let mut failed = 0u64;
    let mut last_health = Instant::now();
    let rt_mode = if config.realtime.mode == crate::rt::RealtimeMode::Enforce {
        RtMode::Enforced
    } else {
        RtMode::Ignored
    };
    while !stop.load(Ordering::Relaxed) && !thread.is_finished() {
        // Reports from the control thread drive the executor.
        let mut any = false;
        while let Some(report) = remote.next_report() {
            any = true;
            if let Some(result) = executor.service(&mut remote, &report.event) {
                finish(&status_pub, active.take(), &result, &mut done, &mut failed);
            }
            if let CycleEvent::Stopped(reason) = report.event {
                eprintln!(
                    "rt-controller: arm stopped: {}",
                    crate::executor::describe_stop(&reason).1
                );
            }
        }
        if !any && let Some(result) = executor.service(&mut remote, &CycleEvent::None) {
            finish(&status_pub, active.take(), &result, &mut done, &mut failed);
        }
        // New requests.
        while let Ok(Some(sample)) = requests.receive() {
            let request = *sample;
            if request.validate().is_err() {
                eprintln!("rt-controller: dropped an invalid skill request");
                continue;
            }
            if executor.busy() {
                let _ = status_pub.send_copy(SkillStatus::new(request.id, SkillState::Cancelled));
                continue;
            }
            if remote.last_report().is_some_and(|r| r.stopped.is_some()) {
                // A stopped arm refuses motion until reset; the request after a
                // stop is the reset (the supervisor's decision to go on).
                remote.reset();
            }
            let Some(plan) = plan_for(&request, &ctx, &model) else {
                continue;
            };
            executor.start(plan);
            active = Some(request.id);
            let _ = status_pub.send_copy(SkillStatus::new(request.id, SkillState::Running));
        }
        if last_health.elapsed() >= Duration::from_millis(100)
            && let Some(r) = remote.last_report()
        {
            last_health = Instant::now();
            collector.collect();
            let interval = collector.last_interval().copied();
            let mut flags = 0;
            if matches!(r.stopped, Some(StopReason::StateTimeout)) {
                flags |= health_flags::WATCHDOG_TRIPPED;
            }
            if matches!(r.stopped, Some(StopReason::RobotError { .. })) {
                flags |= health_flags::ROBOT_ERROR;
            }
            let health = ControllerHealth {
                time_s: r.robot_time_s,
                cycles: r.cycles,
                overruns: r.overruns.min(r.cycles),
                wakeup_latency_p99_us: interval.map(|i| i.wakeup.p99_us as f32).unwrap_or(0.0),
                wakeup_latency_max_us: r.max_wakeup_us as f32,
                compute_p99_us: interval.map(|i| i.compute.p99_us as f32).unwrap_or(0.0),
                compute_max_us: r.max_compute_us as f32,
                rt_mode: rt_mode.to_u8(),
                flags,
                ..ControllerHealth::default()
            };
            let _ = health_pub.send_copy(health);
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    // Shutdown: cancel what runs, lift the blade clear, then end the loop.
    let mut lifted = false;
    if !thread.is_finished() {
        if let Some(result) = executor.cancel() {
            finish(&status_pub, active.take(), &result, &mut done, &mut failed);
        }
        remote.stop();
        remote.reset();
        // Give the control thread a few cycles to hold where it is.
        std::thread::sleep(Duration::from_millis(20));
        while remote.next_report().is_some() {}
        let hold = remote.last_report().map(|r| r.hold);
        if let Some(hold) = hold {
            let mut pose = hold.pose();
            let clear_z = ctx.board_z_m() + ctx.config.lift_height_m;
            if pose.translation.vector.z < clear_z {
                pose.translation.vector.z = clear_z;
                executor.start(SkillPlan {
                    kind: SkillKind::Home,
                    segments: vec![SegmentSpec::MoveTo {
                        pose,
                        limits: ctx.config.contact_limits,
                        contact: true,
                    }],
                });
                let t = Instant::now();
                while t.elapsed() < Duration::from_secs(5) && !thread.is_finished() {
                    let mut ended = None;
                    while let Some(report) = remote.next_report() {
                        if let Some(r) = executor.service(&mut remote, &report.event) {
                            ended = Some(r);
                        }
                    }
                    if ended.is_none() {
                        ended = executor.service(&mut remote, &CycleEvent::None);
                    }
                    if let Some(r) = ended {
                        lifted = r.state == SkillState::Done;
                        if !lifted {
                            eprintln!(
                                "rt-controller: lifting the blade at shutdown failed: {}",
                                r.detail
                            );
                        }
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            } else {
                lifted = true;
            }
        }
        if !lifted {
            eprintln!(
                "rt-controller: the blade was not lifted at shutdown (hold {:?})",
                hold.map(|h| h.position_m)
            );
        }
        remote.shutdown();
    }
    let summary = thread
        .join()
        .map_err(|_| SupervisorError::ControlThread("the control thread panicked".into()))?;
    if let Some(e) = summary.error {
        return Err(SupervisorError::ControlThread(e));
    }
    let total = collector.finish(summary.recorder);
    Ok(SupervisorSummary {
        cycles: summary.cycles,
        overruns: summary.overruns,
        skills_done: done,
        skills_failed: failed,
        latency: total.summary(),
        lifted_at_shutdown: lifted,
    })
}

/// The segment program for a request.
pub fn plan_for(
    request: &SkillRequest,
    ctx: &crate::skills::SkillContext,
    model: &robochop_shared::model::PandaModel,
) -> Option<SkillPlan> {
    let mut ctx = *ctx;
    if request.force_n > 0.0 {
        ctx.config.press.force_n = request.force_n;
    }
    Some(match request.kind()? {
        SkillKind::Observe => skills::observe(&ctx),
        SkillKind::Cut => skills::cut(&ctx, request.target_board_m, request.angle_rad),
        SkillKind::Push => skills::push(&ctx, request.target_board_m, request.push_to_board_m),
        SkillKind::Disturb => skills::disturb(&ctx, request.target_board_m, request.angle_rad),
        SkillKind::Home => skills::home(&ctx, model),
    })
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
