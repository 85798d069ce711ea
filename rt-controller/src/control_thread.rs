//! The hard real-time control thread and its proxy on the supervisor side.
//!
//! The control thread owns the control core and the robot link, any
//! [`RobotBackend`]. Each cycle it waits for the robot, applies the commands
//! the supervisor sent (through a lock-free SPSC ring) and runs the one
//! [`control_cycle`]; segment buffers go back to the
//! supervisor through a second ring, reports through a telemetry channel (dropped, and counted, when the supervisor lags). Nothing in the
//! cycle allocates, locks, blocks or formats text.
//!
//! [`RemoteCore`] is the supervisor's view of the core: it implements
//! [`CoreLink`], so the same [`crate::executor::SkillExecutor`] drives the core
//! in lockstep and across threads.

use rtrb::{Consumer, Producer, RingBuffer};

use crate::backend::franka::{FrankaBackend, FrankaSettings};
use crate::backend::iceoryx::IceoryxBackend;
use crate::backend::{BackendError, RobotBackend};
use crate::control_core::{ControlCore, CycleEvent, PressParams, StopReason};
use crate::control_cycle::control_cycle;
use crate::executor::CoreLink;
use crate::rt::{
    IntervalCollector, IntervalRecorder, RealtimeConfig, RealtimeError, RealtimeReport, RtThread,
    TelemetryReceiver, TelemetrySender, monotonic_ns, no_alloc, telemetry_channel,
};
use crate::trajectory::{Setpoint, SetpointBuffer};

/// Orders from the supervisor to the control thread.
#[derive(Debug)]
pub enum CoreCommand {
    /// Follow a planned segment.
    Follow {
        /// The segment.
        buffer: SetpointBuffer,
        /// Contact is expected.
        contact: bool,
    },
    /// Press from the hold pose.
    Press(PressParams),
    /// Stop and hold.
    Stop,
    /// Clear a stop.
    Reset,
    /// Ask the robot to clear its errors, then clear the stop.
    Recover,
    /// End the robot's motion and the control loop.
    Shutdown,
}

/// What the control thread tells the supervisor.
#[derive(Debug, Clone, Copy)]
pub struct CoreReport {
    /// Number of commands the control thread has taken so far.
    pub commands_taken: u64,
    /// The event of the cycle (None for a periodic report).
    pub event: CycleEvent,
    /// The setpoint held between motions.
    pub hold: Setpoint,
    /// No segment is running.
    pub idle: bool,
    /// The arm is stopped, and why.
    pub stopped: Option<StopReason>,
    /// Robot time, seconds.
    pub robot_time_s: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines missed.
    pub overruns: u64,
    /// Largest wake-up latency since the last periodic report, microseconds.
    pub max_wakeup_us: f64,
    /// Largest compute time since the last periodic report, microseconds.
    pub max_compute_us: f64,
    /// TCP height of the last cycle, metres (base frame).
    pub tcp_z_m: f64,
    /// TCP speed of the last cycle, m/s.
    pub tcp_speed_m_s: f64,
    /// The robot's error flags in the last state (`robot_errors`).
    pub robot_error_flags: u32,
}

/// What the control thread returns when it ends.
#[derive(Debug)]
pub struct ControlThreadSummary {
    /// Cycles run.
    pub cycles: u64,
    /// Deadlines missed.
    pub overruns: u64,
    /// The latency histograms, interval by interval.
    pub recorder: IntervalRecorder,
    /// Real-time set-up as obtained.
    pub realtime: RealtimeReport,
    /// Why it ended, if not by a shutdown order.
    pub error: Option<String>,
}

/// A started control thread: the supervisor's end of it, the latency
/// collector and the thread.
pub type Started = (
    RemoteCore,
    IntervalCollector,
    RtThread<ControlThreadSummary>,
);

/// Capacity of each ring: far more than the supervisor ever has in flight.
const RING: usize = 64;
/// Cycles between periodic reports (10 ms).
const REPORT_EVERY: u64 = 10;
/// Cycles between latency interval rotations (1 s).
const ROTATE_EVERY: u64 = 1000;

/// Start the control thread against `plant-sim` (or any robot serving the
/// same iceoryx2 services) on the iceoryx2 `instance`.
pub fn start_iceoryx(
    instance: String,
    state_timeout_cycles: u64,
    core: ControlCore,
    realtime: &RealtimeConfig,
) -> Result<Started, RealtimeError> {
    start(
        move || IceoryxBackend::connect(&instance, state_timeout_cycles),
        core,
        realtime,
    )
}

/// Start the control thread against a Franka robot over FCI (or
/// `plant-sim --fci`).
pub fn start_franka(
    settings: FrankaSettings,
    core: ControlCore,
    realtime: &RealtimeConfig,
) -> Result<Started, RealtimeError> {
    start(move || FrankaBackend::connect(&settings), core, realtime)
}

/// Start the control thread on the robot that `connect` opens. The backend
/// is created inside the thread: robot links (iceoryx2 ports, sockets) stay
/// on the thread that made them.
pub fn start<B, F>(
    connect: F,
    core: ControlCore,
    realtime: &RealtimeConfig,
) -> Result<Started, RealtimeError>
where
    B: RobotBackend,
    F: FnOnce() -> Result<B, BackendError> + Send + 'static,
{
    let (cmd_tx, cmd_rx) = RingBuffer::<CoreCommand>::new(RING);
    let (ret_tx, ret_rx) = RingBuffer::<SetpointBuffer>::new(RING);
    let (rep_tx, rep_rx) = telemetry_channel::<CoreReport>(RING * 4);
    let (recorder, collector) = crate::rt::latency_intervals(3);
    let thread = crate::rt::spawn_rt_thread("robochop-control", realtime, move |rt| {
        let backend = match connect() {
            Ok(b) => b,
            Err(e) => {
                return ControlThreadSummary {
                    cycles: 0,
                    overruns: 0,
                    recorder,
                    realtime: rt,
                    error: Some(e.to_string()),
                };
            }
        };
        let mut control = ControlLoop {
            backend,
            core,
            commands: cmd_rx,
            returned: ret_tx,
            reports: rep_tx,
            recorder,
            stats: LoopStats::default(),
        };
        while !control.stats.shutdown {
            control.run_cycle();
        }
        control.finish(rt)
    })?;
    let remote = RemoteCore {
        commands: cmd_tx,
        returned: ret_rx,
        reports: rep_rx,
        sent: 0,
        last: None,
    };
    Ok((remote, collector, thread))
}

/// Counters of the control loop.
#[derive(Debug, Default)]
struct LoopStats {
    cycles: u64,
    commands_taken: u64,
    max_wakeup_ns: u64,
    max_compute_ns: u64,
    tcp_z_m: f64,
    robot_error_flags: u32,
    recover_requested: bool,
    shutdown: bool,
    error: Option<String>,
}

/// The control thread's state: the robot, the core and the rings to the
/// supervisor.
struct ControlLoop<B: RobotBackend> {
    backend: B,
    core: ControlCore,
    commands: Consumer<CoreCommand>,
    returned: Producer<SetpointBuffer>,
    reports: TelemetrySender<CoreReport>,
    recorder: IntervalRecorder,
    stats: LoopStats,
}

impl<B: RobotBackend> ControlLoop<B> {
    /// Wait for the robot, take the supervisor's orders, run the one
    /// control cycle, hand back a finished buffer, record and report.
    fn run_cycle(&mut self) {
        let _ = self.backend.wait_next_cycle();
        let timing = self.backend.last_timing();
        let t0 = monotonic_ns();
        // The body runs under the allocation guard: a test that installs
        // `no_alloc::AllocDisabler` as its allocator counts any heap use
        // here (tests/no_alloc.rs in the plant crate runs this thread).
        let outcome = no_alloc::assert_no_alloc(|| {
            self.take_commands();
            let outcome = control_cycle(&mut self.backend, &mut self.core);
            if let Ok(cycle) = &outcome
                && let Some(state) = &cycle.state
            {
                self.stats.robot_error_flags = state.error_flags;
                self.stats.tcp_z_m = self.core.diagnostics().position_error_m.z
                    + self.core.last_setpoint().position_m[2];
            }
            if let Some(b) = self.core.take_returned_buffer() {
                let _ = self.returned.push(b);
            }
            outcome
        });
        if std::mem::take(&mut self.stats.recover_requested)
            && let Err(e) = self.backend.recover()
        {
            // The supervisor sees the flags stay and reports the failed
            // recovery; why the request failed goes into the summary.
            self.stats.error = Some(e.to_string());
        }
        let event = match outcome {
            Ok(cycle) => cycle.event,
            Err(e) => {
                // A link failure is reported once, then the loop ends.
                self.stats.error = Some(e.to_string());
                self.stats.shutdown = true;
                CycleEvent::None
            }
        };
        self.stats.cycles += 1;
        let compute_ns = monotonic_ns().saturating_sub(t0);
        self.recorder.record_cycle(&timing, compute_ns);
        self.stats.max_wakeup_ns = self.stats.max_wakeup_ns.max(timing.wakeup_latency_ns);
        self.stats.max_compute_ns = self.stats.max_compute_ns.max(compute_ns);
        self.report(event);
        if self.stats.cycles.is_multiple_of(ROTATE_EVERY) {
            self.recorder.rotate();
        }
    }

    /// Apply every order the supervisor has sent since the last cycle.
    fn take_commands(&mut self) {
        while let Ok(command) = self.commands.pop() {
            self.stats.commands_taken += 1;
            match command {
                CoreCommand::Follow { buffer, contact } => {
                    if let Err(back) = self.core.start_follow(buffer, contact) {
                        let _ = self.returned.push(back);
                    }
                }
                CoreCommand::Press(p) => {
                    self.core.start_press(p);
                }
                CoreCommand::Stop => self.core.request_stop(),
                CoreCommand::Reset => self.core.reset(),
                CoreCommand::Recover => {
                    // Asked after the cycle, outside the allocation guard:
                    // a failed request's message allocates.
                    self.stats.recover_requested = true;
                    self.core.reset();
                }
                CoreCommand::Shutdown => {
                    // This cycle's command ends the robot's motion, so the
                    // robot holds and waits for the next controller instead
                    // of faulting on the missing commands.
                    self.core.end_robot_motion();
                    self.stats.shutdown = true;
                }
            }
        }
    }

    /// Report every 10 ms, on every event and at the end.
    fn report(&mut self, event: CycleEvent) {
        let stats = &mut self.stats;
        let periodic = stats.cycles.is_multiple_of(REPORT_EVERY);
        if periodic || !matches!(event, CycleEvent::None) || stats.shutdown {
            let report = CoreReport {
                commands_taken: stats.commands_taken,
                event,
                hold: *self.core.hold_setpoint(),
                idle: self.core.idle(),
                stopped: self.core.stopped(),
                robot_time_s: self.backend.time_s(),
                cycles: stats.cycles,
                overruns: self.backend.overruns(),
                max_wakeup_us: stats.max_wakeup_ns as f64 / 1000.0,
                max_compute_us: stats.max_compute_ns as f64 / 1000.0,
                tcp_z_m: stats.tcp_z_m,
                tcp_speed_m_s: self.core.diagnostics().tcp_velocity_m_s.norm(),
                robot_error_flags: stats.robot_error_flags,
            };
            self.reports.try_send(report);
            if periodic {
                stats.max_wakeup_ns = 0;
                stats.max_compute_ns = 0;
            }
        }
    }

    /// The summary the thread returns.
    fn finish(self, realtime: RealtimeReport) -> ControlThreadSummary {
        ControlThreadSummary {
            cycles: self.stats.cycles,
            overruns: self.backend.overruns(),
            recorder: self.recorder,
            realtime,
            error: self.stats.error,
        }
    }
}

/// The supervisor's view of the control core on the control thread.
pub struct RemoteCore {
    commands: Producer<CoreCommand>,
    returned: Consumer<SetpointBuffer>,
    reports: TelemetryReceiver<CoreReport>,
    sent: u64,
    last: Option<CoreReport>,
}

impl RemoteCore {
    /// The next report from the control thread, if one is waiting.
    pub fn next_report(&mut self) -> Option<CoreReport> {
        let r = self.reports.try_recv()?;
        self.last = Some(r);
        Some(r)
    }

    /// The newest report seen.
    pub fn last_report(&self) -> Option<&CoreReport> {
        self.last.as_ref()
    }

    /// True once the control thread has taken every command sent so far
    /// (reports before that describe an older state).
    pub fn caught_up(&self) -> bool {
        self.last.is_some_and(|r| r.commands_taken >= self.sent)
    }

    fn send(&mut self, command: CoreCommand) -> Result<(), CoreCommand> {
        match self.commands.push(command) {
            Ok(()) => {
                self.sent += 1;
                Ok(())
            }
            Err(rtrb::PushError::Full(c)) => Err(c),
        }
    }

    /// Stop and hold.
    pub fn stop(&mut self) {
        let _ = self.send(CoreCommand::Stop);
    }

    /// Clear a stop.
    pub fn reset(&mut self) {
        let _ = self.send(CoreCommand::Reset);
    }

    /// Ask the robot to clear its errors, then clear the stop.
    pub fn recover(&mut self) {
        let _ = self.send(CoreCommand::Recover);
    }

    /// End the control loop.
    pub fn shutdown(&mut self) {
        let _ = self.send(CoreCommand::Shutdown);
    }
}

impl CoreLink for RemoteCore {
    fn hold_setpoint(&self) -> Setpoint {
        self.last.map(|r| r.hold).unwrap_or_default()
    }

    fn idle(&self) -> bool {
        self.caught_up() && self.last.is_some_and(|r| r.idle && r.stopped.is_none())
    }

    fn start_follow(
        &mut self,
        buffer: SetpointBuffer,
        contact: bool,
    ) -> Result<(), SetpointBuffer> {
        match self.send(CoreCommand::Follow { buffer, contact }) {
            Ok(()) => Ok(()),
            Err(CoreCommand::Follow { buffer, .. }) => Err(buffer),
            Err(_) => Err(SetpointBuffer::new()),
        }
    }

    fn start_press(&mut self, params: PressParams) -> bool {
        self.send(CoreCommand::Press(params)).is_ok()
    }

    fn take_returned_buffer(&mut self) -> Option<SetpointBuffer> {
        self.returned.pop().ok()
    }
}
