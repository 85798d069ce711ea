//! The hard real-time control thread and its proxy on the supervisor side.
//!
//! The control thread owns the control core and the robot link. Each cycle
//! it waits for the deadline, reads the newest robot state, applies the
//! commands the supervisor sent (through a lock-free SPSC ring), runs the
//! core and sends the torque command; segment buffers go back to the
//! supervisor through a second ring, reports through a third. Nothing in the
//! cycle allocates, locks, blocks or formats text.
//!
//! [`RemoteCore`] is the supervisor's view of the core: it implements
//! [`CoreLink`], so the same [`crate::executor::SkillExecutor`] drives the core
//! in lockstep and across threads.

use rtrb::{Consumer, Producer, RingBuffer};

use crate::backend::iceoryx::IceoryxBackend;
use crate::backend::{BackendError, RobotBackend};
use crate::control_core::{ControlCore, CycleEvent, PressParams, StopReason};
use crate::executor::CoreLink;
use crate::rt::{
    IntervalCollector, IntervalRecorder, RealtimeConfig, RealtimeError, RealtimeReport, RtThread,
    monotonic_ns,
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
    /// End the control loop.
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

/// Capacity of each ring: far more than the supervisor ever has in flight.
const RING: usize = 64;
/// Cycles between periodic reports (10 ms).
const REPORT_EVERY: u64 = 10;
/// Cycles between latency interval rotations (1 s).
const ROTATE_EVERY: u64 = 1000;

/// Start the control thread against `plant-sim` (or a robot bridge) on the
/// iceoryx2 `instance`. The backend is created inside the thread (iceoryx2
/// ports stay on the thread that made them).
pub fn start_iceoryx(
    instance: String,
    state_timeout_cycles: u64,
    mut core: ControlCore,
    realtime: &RealtimeConfig,
) -> Result<
    (
        RemoteCore,
        IntervalCollector,
        RtThread<ControlThreadSummary>,
    ),
    RealtimeError,
> {
    let (cmd_tx, mut cmd_rx) = RingBuffer::<CoreCommand>::new(RING);
    let (mut ret_tx, ret_rx) = RingBuffer::<SetpointBuffer>::new(RING);
    let (mut rep_tx, rep_rx) = RingBuffer::<CoreReport>::new(RING * 4);
    let (mut recorder, collector) = crate::rt::latency_intervals(3);
    let thread = crate::rt::spawn_rt_thread("robochop-control", realtime, move |rt| {
        let mut backend = match IceoryxBackend::connect(&instance, state_timeout_cycles) {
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
        let mut cycles = 0u64;
        let mut taken = 0u64;
        let mut max_wakeup_ns = 0u64;
        let mut max_compute_ns = 0u64;
        let mut tcp_z_m = 0.0;
        let mut shutdown = false;
        let mut error = None;
        while !shutdown {
            let _ = backend.wait_next_cycle();
            let timing = backend.last_timing();
            let t0 = monotonic_ns();
            let mut event = CycleEvent::None;
            while let Ok(command) = cmd_rx.pop() {
                taken += 1;
                match command {
                    CoreCommand::Follow { buffer, contact } => {
                        if let Err(back) = core.start_follow(buffer, contact) {
                            let _ = ret_tx.push(back);
                        }
                    }
                    CoreCommand::Press(p) => {
                        core.start_press(p);
                    }
                    CoreCommand::Stop => core.request_stop(),
                    CoreCommand::Reset => core.reset(),
                    CoreCommand::Shutdown => shutdown = true,
                }
            }
            match backend.read_state() {
                Ok(state) => {
                    let (command, ev) = core.cycle(&state);
                    event = ev;
                    tcp_z_m =
                        core.diagnostics().position_error_m.z + core.last_setpoint().position_m[2];
                    if let Err(e) = backend.write_command(&command) {
                        // A transport failure is reported once, then the loop ends.
                        error = Some(e.to_string());
                        shutdown = true;
                    }
                }
                Err(BackendError::StateTimeout { .. }) => {
                    // Watchdog: no state, no command (the robot brakes on its
                    // own after 20 missed cycles); the core stops and will hold
                    // where the arm is once state comes back.
                    if core.stopped().is_none() {
                        core.stop_now(StopReason::StateTimeout);
                        event = CycleEvent::Stopped(StopReason::StateTimeout);
                    }
                }
                // Not up yet: the supervisor waits for the robot and says so.
                Err(BackendError::NotConnected) => {}
                Err(e) => {
                    error = Some(e.to_string());
                    shutdown = true;
                }
            }
            if let Some(b) = core.take_returned_buffer() {
                let _ = ret_tx.push(b);
            }
            cycles += 1;
            let compute_ns = monotonic_ns().saturating_sub(t0);
            recorder.record_cycle(&timing, compute_ns);
            max_wakeup_ns = max_wakeup_ns.max(timing.wakeup_latency_ns);
            max_compute_ns = max_compute_ns.max(compute_ns);
            let periodic = cycles.is_multiple_of(REPORT_EVERY);
            if periodic || !matches!(event, CycleEvent::None) || shutdown {
                let report = CoreReport {
                    commands_taken: taken,
                    event,
                    hold: *core.hold_setpoint(),
                    idle: core.idle(),
                    stopped: core.stopped(),
                    robot_time_s: backend.time_s(),
                    cycles,
                    overruns: backend.clock_overruns(),
                    max_wakeup_us: max_wakeup_ns as f64 / 1000.0,
                    max_compute_us: max_compute_ns as f64 / 1000.0,
                    tcp_z_m,
                };
                let _ = rep_tx.push(report);
                if periodic {
                    max_wakeup_ns = 0;
                    max_compute_ns = 0;
                }
            }
            if cycles.is_multiple_of(ROTATE_EVERY) {
                recorder.rotate();
            }
        }
        ControlThreadSummary {
            cycles,
            overruns: backend.clock_overruns(),
            recorder,
            realtime: rt,
            error,
        }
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

/// The supervisor's view of the control core on the control thread.
pub struct RemoteCore {
    commands: Producer<CoreCommand>,
    returned: Consumer<SetpointBuffer>,
    reports: Consumer<CoreReport>,
    sent: u64,
    last: Option<CoreReport>,
}

impl RemoteCore {
    /// The next report from the control thread, if one is waiting.
    pub fn next_report(&mut self) -> Option<CoreReport> {
        let r = self.reports.pop().ok()?;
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
