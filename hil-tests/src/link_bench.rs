//! The robot link's round trip: from the robot sending its state to the
//! robot holding the command that answers it, over FCI (the Franka backend,
//! UDP on loopback) and over iceoryx2 (shared memory), in one run
//! (`robochop bench fci`).
//!
//! # Phases
//! Each phase runs the plant as the robot on a thread of its own at 1 kHz
//! (absolute deadlines): step the plant with the newest command, stamp
//! `CLOCK_MONOTONIC`, send the state, then take commands until just before
//! the next deadline, each timed against the stamp of the state it answers
//! (a command can answer an older state; a ring of stamps covers 64
//! states). The controller side differs per phase:
//!
//! - `fci`, `iceoryx2`: the controller's real control thread (Cartesian
//!   impedance holding the arm, the one control cycle) on that backend. The
//!   Franka backend is paced by the robot (a blocking receive, as
//!   libfranka's loop is); the iceoryx2 backend runs on its own 1 kHz clock
//!   and polls, so its round trip carries the phase between the two clocks,
//!   up to one period.
//! - `fci_busy_poll`, `fci_link_only_busy_poll`: the same with the
//!   backend spinning for states instead of sleeping in the kernel, which
//!   takes the scheduler's wake-up out of the round trip.
//! - `fci_link_only`, `iceoryx2_link_only`: a client that answers each
//!   state at once with zero torques, nothing else: the link's own cost.
//!   For FCI that is the datagram each way, decoding, the state's
//!   translation, the rate limit and encoding: what the FCI path adds to a
//!   cycle.
//!
//! - `udp_floor`: bare datagrams of a state's and a command's size, both
//!   ends spinning, nothing encoded: what loopback UDP itself costs on the
//!   machine, below which no UDP link can go.
//!
//! Both sides are on one machine, so the stamps share one clock. The arm
//! holds; its missed-command limit is raised so a scheduler stall of the
//! machine running the bench is measured, not turned into a reflex.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use robochop_fci::ProtocolVersion;
use robochop_rt::backend::RobotBackend;
use robochop_rt::backend::franka::{FrankaBackend, FrankaSettings};
use robochop_rt::config::ControllerConfig;
use robochop_rt::control_core::ControlCore;
use robochop_rt::control_thread;
use robochop_rt::rt::{LatencySummary, RealtimeConfig};
use robochop_shared::ipc::{self, IpcError};
use robochop_shared::messages::{RobotState, TorqueCommand};
use serde::Serialize;

use crate::fci_robot::FciRobot;
use crate::loop_bench::Percentiles;
use crate::plant::{Plant, PlantConfig};
use crate::scene::SceneSpec;
use crate::wall_clock::{PeriodicTimer, monotonic_ns};

/// How long each phase runs.
#[derive(Debug, Clone, Copy)]
pub struct LinkBenchOptions {
    /// Wall-clock seconds per phase (seven phases).
    pub seconds_per_phase: f64,
}

/// The figures of one phase.
#[derive(Debug, Clone, Serialize)]
pub struct LinkFigures {
    /// State sent to its command received, microseconds.
    pub round_trip_us: Percentiles,
    /// Mean round trip, microseconds.
    pub round_trip_mean_us: f64,
    /// States sent once the controller answered the first.
    pub states: u64,
    /// Of those, states no command answered.
    pub unanswered: u64,
    /// The control thread's compute time per cycle, microseconds (phases
    /// with the real controller).
    pub controller_compute_us: Option<Percentiles>,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct LinkBenchReport {
    /// Seconds per phase.
    pub seconds_per_phase: f64,
    /// The Franka backend over FCI with the control thread.
    pub fci: LinkFigures,
    /// The same, the backend spinning for states (`busy_poll`).
    pub fci_busy_poll: LinkFigures,
    /// The iceoryx2 backend with the control thread.
    pub iceoryx2: LinkFigures,
    /// An FCI client answering at once: the FCI path alone.
    pub fci_link_only: LinkFigures,
    /// The same, spinning for states: the path without the kernel's
    /// wake-up of a sleeping thread.
    pub fci_link_only_busy_poll: LinkFigures,
    /// An iceoryx2 client answering at once: the shared-memory path alone.
    pub iceoryx2_link_only: LinkFigures,
    /// Bare UDP datagrams of the same sizes, both ends spinning, nothing
    /// encoded or decoded: this machine's floor for any UDP link.
    pub udp_floor: LinkFigures,
    /// The goal: the FCI path adds under this to a cycle, p99.
    pub goal_fci_added_p99_us: f64,
    /// What the FCI path adds, p99: `fci_link_only`'s round trip.
    pub fci_added_p99_us: f64,
    /// The same with `busy_poll`: `fci_link_only_busy_poll`'s.
    pub fci_added_p99_us_busy_poll: f64,
}

/// Why the bench could not run.
#[derive(Debug, thiserror::Error)]
pub enum LinkBenchError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// A socket could not be opened.
    #[error("the fake robot's sockets: {0}")]
    Socket(#[from] std::io::Error),
    /// The controller side failed.
    #[error("the controller side: {0}")]
    Controller(String),
    /// The plant could not be built.
    #[error("the plant: {0}")]
    Plant(String),
}

/// Runs the four phases; `progress` hears each phase's name as it starts.
pub fn run(
    options: &LinkBenchOptions,
    mut progress: impl FnMut(&str),
) -> Result<LinkBenchReport, LinkBenchError> {
    let seconds = options.seconds_per_phase;
    progress("fci");
    let fci = fci_phase(seconds, Client::ControlThread, false)?;
    progress("fci_busy_poll");
    let fci_busy_poll = fci_phase(seconds, Client::ControlThread, true)?;
    progress("iceoryx2");
    let iceoryx2 = iceoryx_phase(seconds, Client::ControlThread)?;
    progress("fci_link_only");
    let fci_link_only = fci_phase(seconds, Client::Echo, false)?;
    progress("fci_link_only_busy_poll");
    let fci_link_only_busy_poll = fci_phase(seconds, Client::Echo, true)?;
    progress("iceoryx2_link_only");
    let iceoryx2_link_only = iceoryx_phase(seconds, Client::Echo)?;
    progress("udp_floor");
    let udp_floor = udp_floor_phase(seconds)?;
    Ok(LinkBenchReport {
        seconds_per_phase: seconds,
        fci_added_p99_us: fci_link_only.round_trip_us.p99,
        fci_added_p99_us_busy_poll: fci_link_only_busy_poll.round_trip_us.p99,
        goal_fci_added_p99_us: 50.0,
        fci,
        fci_busy_poll,
        iceoryx2,
        fci_link_only,
        fci_link_only_busy_poll,
        iceoryx2_link_only,
        udp_floor,
    })
}

/// What answers the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Client {
    /// The controller's control thread.
    ControlThread,
    /// A loop answering each state at once with zero torques.
    Echo,
}

/// The robot's side of a link, for the timing loop.
trait BenchRobot {
    /// Between cycles: anything besides the datagrams (FCI's TCP).
    fn serve(&mut self, plant: &mut Plant);
    /// Sends the state; false when there is no one to send it to yet.
    fn send(&mut self, plant: &mut Plant, state: &RobotState) -> bool;
    /// The next command, waiting until `deadline_ns` at most.
    fn receive(&mut self, deadline_ns: i64) -> Option<TorqueCommand>;
}

/// The plant at rest, as the bench's robot.
fn bench_plant() -> Result<Plant, LinkBenchError> {
    let mut config = PlantConfig::default();
    config.arm.missed_commands_limit = 1000;
    Plant::new(config, &SceneSpec::default()).map_err(|e| LinkBenchError::Plant(e.to_string()))
}

/// Stamps of the states in flight, by sequence.
const STAMPS: usize = 64;

/// The robot's timing loop until `stop`.
fn time_robot(robot: &mut dyn BenchRobot, plant: &mut Plant, stop: &AtomicBool) -> Timing {
    let mut stamps = [(u64::MAX, 0i64); STAMPS];
    let mut timing = Timing::new();
    let mut timer = PeriodicTimer::new(Duration::from_millis(1));
    let mut command: Option<TorqueCommand> = None;
    while !stop.load(Ordering::Relaxed) {
        timer.wait();
        robot.serve(plant);
        let state = plant.step(command.as_ref());
        let slot = (state.sequence % STAMPS as u64) as usize;
        stamps[slot] = (state.sequence, monotonic_ns());
        let sent = robot.send(plant, &state);
        if sent && timing.started {
            timing.states += 1;
        }
        // Leave the robot time to step before its next deadline.
        let until = timer.next_deadline_ns() - 150_000;
        while let Some(c) = robot.receive(until) {
            let now = monotonic_ns();
            let (sequence, at) = stamps[(c.sequence % STAMPS as u64) as usize];
            if sequence == c.sequence {
                if !timing.started {
                    timing.started = true;
                    timing.states = 1;
                }
                timing.record(now - at);
            }
            command = Some(c);
        }
    }
    timing
}

/// Round trips recorded by the robot.
struct Timing {
    histogram: Histogram<u64>,
    answered: u64,
    states: u64,
    started: bool,
}

impl Timing {
    fn new() -> Self {
        Self {
            // 1 us to 100 ms, 3 significant digits: fits any round trip.
            histogram: Histogram::new_with_bounds(1_000, 100_000_000, 3)
                .unwrap_or_else(|_| Histogram::new(3).unwrap_or_else(|_| unreachable_histogram())),
            answered: 0,
            states: 0,
            started: false,
        }
    }

    fn record(&mut self, ns: i64) {
        let ns = u64::try_from(ns).unwrap_or(0).clamp(1_000, 100_000_000);
        let _ = self.histogram.record(ns);
        self.answered += 1;
    }

    fn figures(&self, compute: Option<Percentiles>) -> LinkFigures {
        let s = LatencySummary::of(&self.histogram);
        LinkFigures {
            round_trip_us: Percentiles::from(s),
            round_trip_mean_us: s.mean_us,
            states: self.states,
            unanswered: self.states.saturating_sub(self.answered),
            controller_compute_us: compute,
        }
    }
}

/// hdrhistogram's constructors fail only for invalid bounds; the bounds
/// above are valid, so this is never reached.
fn unreachable_histogram() -> Histogram<u64> {
    unreachable!("valid histogram bounds")
}

/// Runs the robot `make_robot` opens, on its own thread, while `client`
/// runs for `seconds`; returns the robot's timing with the client's compute
/// figures. The client starts once the robot is up.
fn run_phase<R, M, C>(seconds: f64, make_robot: M, client: C) -> Result<LinkFigures, LinkBenchError>
where
    R: BenchRobot,
    M: FnOnce() -> Result<R, LinkBenchError> + Send + 'static,
    C: FnOnce(&AtomicBool) -> Result<Option<Percentiles>, LinkBenchError> + Send,
{
    let stop_robot = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), LinkBenchError>>();
    let robot_thread = {
        let stop = Arc::clone(&stop_robot);
        thread::Builder::new()
            .name("bench-robot".into())
            .spawn(move || -> Option<Timing> {
                let setup = bench_plant().and_then(|p| Ok((p, make_robot()?)));
                let (mut plant, mut robot) = match setup {
                    Ok(s) => {
                        let _ = ready_tx.send(Ok(()));
                        s
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return None;
                    }
                };
                Some(time_robot(&mut robot, &mut plant, &stop))
            })?
    };
    let ready = ready_rx
        .recv()
        .unwrap_or_else(|_| Err(LinkBenchError::Controller("the robot thread ended".into())));
    let stop_client = AtomicBool::new(false);
    let client_result = match ready {
        Ok(()) => thread::scope(|scope| {
            let handle = scope.spawn(|| client(&stop_client));
            thread::sleep(Duration::from_secs_f64(seconds));
            stop_client.store(true, Ordering::Relaxed);
            handle
                .join()
                .unwrap_or_else(|_| Err(LinkBenchError::Controller("the client panicked".into())))
        }),
        Err(e) => Err(e),
    };
    stop_robot.store(true, Ordering::Relaxed);
    let timing = robot_thread
        .join()
        .map_err(|_| LinkBenchError::Controller("the robot thread panicked".into()))?;
    let compute = client_result?;
    let timing =
        timing.ok_or_else(|| LinkBenchError::Controller("the robot did not start".into()))?;
    Ok(timing.figures(compute))
}

/// The control thread on `start`'s backend until `stop`; its compute time.
fn control_thread_client<S>(
    stop: &AtomicBool,
    start: S,
) -> Result<Option<Percentiles>, LinkBenchError>
where
    S: FnOnce(
        ControlCore,
        &RealtimeConfig,
    ) -> Result<control_thread::Started, robochop_rt::rt::RealtimeError>,
{
    let config = ControllerConfig::default();
    let core = ControlCore::new(config.model(), &config.control, config.posture());
    let realtime = RealtimeConfig {
        lock_memory: false,
        ..RealtimeConfig::default()
    };
    let (mut remote, collector, thread) =
        start(core, &realtime).map_err(|e| LinkBenchError::Controller(e.to_string()))?;
    while !stop.load(Ordering::Relaxed) {
        while remote.next_report().is_some() {}
        thread::sleep(Duration::from_millis(5));
    }
    remote.shutdown();
    let summary = thread
        .join()
        .map_err(|_| LinkBenchError::Controller("the control thread panicked".into()))?;
    if let Some(e) = summary.error {
        return Err(LinkBenchError::Controller(e));
    }
    let stats = collector.finish(summary.recorder);
    Ok(Some(Percentiles::from(stats.compute_summary())))
}

/// The FCI phase: plant-sim's fake robot on a free loopback port.
fn fci_phase(seconds: f64, client: Client, busy_poll: bool) -> Result<LinkFigures, LinkBenchError> {
    let address: SocketAddr = {
        let probe = std::net::TcpListener::bind("127.0.0.1:0")?;
        probe.local_addr()?
    };
    let make_robot = move || Ok(FciRobot::bind(address, ProtocolVersion::V5)?);
    let config = ControllerConfig::default();
    let settings = FrankaSettings {
        busy_poll,
        ..FrankaSettings::new(
            address,
            ProtocolVersion::V5,
            1000,
            &config.control.guards,
            &config.cell.tool(),
        )
    };
    run_phase(seconds, make_robot, move |stop| match client {
        Client::ControlThread => control_thread_client(stop, move |core, realtime| {
            control_thread::start_franka(settings, core, realtime)
        }),
        Client::Echo => {
            let mut backend = FrankaBackend::connect(&settings)
                .map_err(|e| LinkBenchError::Controller(e.to_string()))?;
            let mut answered = None;
            while !stop.load(Ordering::Relaxed) {
                let _ = backend.wait_next_cycle();
                if let Ok(s) = backend.read_state()
                    && answered != Some(s.sequence)
                {
                    answered = Some(s.sequence);
                    let _ = backend.write_command(&TorqueCommand::new([0.0; 7], s.sequence));
                }
            }
            // End the motion, so the robot idles.
            let mut last = TorqueCommand::new([0.0; 7], answered.unwrap_or(0) + 1);
            last.set_motion_finished(true);
            let _ = backend.wait_next_cycle();
            if let Ok(s) = backend.read_state() {
                last.sequence = s.sequence;
            }
            let _ = backend.write_command(&last);
            Ok(None)
        }
    })
}

impl BenchRobot for FciRobot {
    fn serve(&mut self, plant: &mut Plant) {
        FciRobot::serve(self, plant.arm_mut());
    }

    fn send(&mut self, plant: &mut Plant, state: &RobotState) -> bool {
        self.publish(plant.arm_mut(), state, false);
        self.connected()
    }

    /// Spins on the non-blocking socket, as the iceoryx2 robot spins on
    /// its subscriber: a socket timeout would round up to the kernel's
    /// tick, milliseconds.
    fn receive(&mut self, deadline_ns: i64) -> Option<TorqueCommand> {
        while monotonic_ns() < deadline_ns {
            if let Some(c) = self.next_command() {
                // A command outside a motion still answers a state: time
                // it, with zero torques for the arm.
                return Some(
                    self.apply(&c)
                        .unwrap_or(TorqueCommand::new([0.0; 7], c.message_id)),
                );
            }
            std::hint::spin_loop();
        }
        None
    }
}

/// The robot's iceoryx2 ports.
struct IceoryxRobot {
    state_pub: Publisher<ipc::Service, RobotState, ()>,
    command_sub: Subscriber<ipc::Service, TorqueCommand, ()>,
    _node: Node<ipc::Service>,
}

impl BenchRobot for IceoryxRobot {
    fn serve(&mut self, _plant: &mut Plant) {}

    fn send(&mut self, _plant: &mut Plant, state: &RobotState) -> bool {
        self.state_pub.send_copy(*state).is_ok()
    }

    /// Spins on the subscriber: iceoryx2 has no blocking receive, and the
    /// control thread polls the same way.
    fn receive(&mut self, deadline_ns: i64) -> Option<TorqueCommand> {
        while monotonic_ns() < deadline_ns {
            if let Ok(Some(sample)) = self.command_sub.receive() {
                return Some(*sample);
            }
            std::hint::spin_loop();
        }
        None
    }
}

fn ipc_error(what: &str, e: impl std::fmt::Debug) -> IpcError {
    IpcError {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

/// The iceoryx2 phase on an instance of its own.
fn iceoryx_phase(seconds: f64, client: Client) -> Result<LinkFigures, LinkBenchError> {
    let instance = format!("bench-link-{}", std::process::id());
    let robot_instance = instance.clone();
    let make_robot = move || -> Result<IceoryxRobot, LinkBenchError> {
        let node = ipc::node("bench-link-robot")?;
        Ok(IceoryxRobot {
            state_pub: ipc::robot_state(&node, &robot_instance)?
                .publisher_builder()
                .create()
                .map_err(|e| ipc_error("robot state publisher", e))?,
            command_sub: ipc::torque_command(&node, &robot_instance)?
                .subscriber_builder()
                .create()
                .map_err(|e| ipc_error("torque command subscriber", e))?,
            _node: node,
        })
    };
    run_phase(seconds, make_robot, move |stop| match client {
        Client::ControlThread => control_thread_client(stop, move |core, realtime| {
            control_thread::start_iceoryx(instance, 1000, core, realtime)
        }),
        Client::Echo => {
            let node = ipc::node("bench-link-client")?;
            let states = ipc::robot_state(&node, &instance)?
                .subscriber_builder()
                .create()
                .map_err(|e| ipc_error("robot state subscriber", e))?;
            let commands = ipc::torque_command(&node, &instance)?
                .publisher_builder()
                .create()
                .map_err(|e| ipc_error("torque command publisher", e))?;
            let started = Instant::now();
            while !stop.load(Ordering::Relaxed) && started.elapsed().as_secs_f64() < seconds + 5.0 {
                match states.receive() {
                    Ok(Some(s)) => {
                        let _ = commands.send_copy(TorqueCommand::new([0.0; 7], s.sequence));
                    }
                    _ => std::hint::spin_loop(),
                }
            }
            Ok(None)
        }
    })
}

/// The robot side of the UDP floor: datagrams of a state's size carrying
/// only the sequence.
struct RawUdpRobot {
    socket: std::net::UdpSocket,
    peer: SocketAddr,
    buf: [u8; robochop_fci::RobotState::SIZE_BYTES],
}

impl BenchRobot for RawUdpRobot {
    fn serve(&mut self, _plant: &mut Plant) {}

    fn send(&mut self, _plant: &mut Plant, state: &RobotState) -> bool {
        self.buf[..8].copy_from_slice(&state.sequence.to_le_bytes());
        self.socket.send_to(&self.buf, self.peer).is_ok()
    }

    fn receive(&mut self, deadline_ns: i64) -> Option<TorqueCommand> {
        let mut reply = [0u8; robochop_fci::RobotCommand::MAX_SIZE_BYTES];
        while monotonic_ns() < deadline_ns {
            if let Ok(n) = self.socket.recv(&mut reply)
                && n >= 8
            {
                let mut id = [0u8; 8];
                id.copy_from_slice(&reply[..8]);
                return Some(TorqueCommand::new([0.0; 7], u64::from_le_bytes(id)));
            }
            std::hint::spin_loop();
        }
        None
    }
}

/// The UDP floor phase: an echo thread answers each datagram with a
/// command-sized one carrying the same sequence.
fn udp_floor_phase(seconds: f64) -> Result<LinkFigures, LinkBenchError> {
    let client = std::net::UdpSocket::bind("127.0.0.1:0")?;
    client.set_nonblocking(true)?;
    let client_addr = client.local_addr()?;
    let robot_socket = std::net::UdpSocket::bind("127.0.0.1:0")?;
    robot_socket.set_nonblocking(true)?;
    let make_robot = move || {
        Ok(RawUdpRobot {
            socket: robot_socket,
            peer: client_addr,
            buf: [0; robochop_fci::RobotState::SIZE_BYTES],
        })
    };
    run_phase(seconds, make_robot, move |stop| {
        let mut buf = [0u8; robochop_fci::RobotState::SIZE_BYTES + 1];
        let mut reply = [0u8; robochop_fci::RobotCommand::MAX_SIZE_BYTES - 1];
        while !stop.load(Ordering::Relaxed) {
            match client.recv_from(&mut buf) {
                Ok((n, from)) if n >= 8 => {
                    reply[..8].copy_from_slice(&buf[..8]);
                    let _ = client.send_to(&reply, from);
                }
                _ => std::hint::spin_loop(),
            }
        }
        Ok(None)
    })
}
