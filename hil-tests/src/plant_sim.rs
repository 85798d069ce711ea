//! `plant-sim`: the plant as its own process, where a real robot would sit.
//!
//! At 1 kHz wall clock it reads the newest torque command, steps the plant
//! and publishes the robot state, over iceoryx2 or, with
//! [`PlantSimOptions::fci`], as a Franka robot over FCI
//! ([`crate::fci_robot`]); a camera thread renders and publishes frames
//! (30 fps or on request) over iceoryx2 so rendering never stalls the 1 kHz
//! loop. Fault injection arrives on the plant-control service, for either
//! link.

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use robochop_shared::food::FoodClass;
use robochop_shared::ipc::{self, IpcError, MAX_FRAME_BYTES};
use robochop_shared::messages::{
    PlantControl, PlantControlKind, RobotMode, RobotState, TorqueCommand, Validate,
};
use serde::{Deserialize, Serialize};

use crate::camera::Renderer;
use crate::fci_robot::FciRobot;
use crate::plant::{FrameRequest, Plant};
use crate::wall_clock::{PeriodicTimer, monotonic_ns};
use robochop_shared::cell::PinholeIntrinsics;

/// How to run the plant process.
#[derive(Debug, Clone)]
pub struct PlantSimOptions {
    /// iceoryx2 instance name (`robochop/<instance>/...`).
    pub instance: String,
    /// Stop after this long (wall clock); `None` runs until stopped.
    pub duration_s: Option<f64>,
    /// Camera frames per second; 0 publishes frames on request only.
    pub frame_rate_hz: f64,
    /// SCHED_FIFO priority of the 1 kHz loop (tried, not required).
    pub fifo_priority: i32,
    /// Be a Franka robot over FCI at this address, speaking this protocol
    /// version, instead of publishing the robot state over iceoryx2.
    pub fci: Option<(SocketAddr, robochop_fci::ProtocolVersion)>,
}

impl Default for PlantSimOptions {
    fn default() -> Self {
        Self {
            instance: robochop_shared::services::DEFAULT_INSTANCE.to_string(),
            duration_s: None,
            frame_rate_hz: 30.0,
            fifo_priority: 90,
            fci: None,
        }
    }
}

/// What happened during a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantSimReport {
    /// 1 ms cycles run.
    pub cycles: u64,
    /// Cycles whose deadline had passed before the loop got to them.
    pub overruns: u64,
    /// Largest wake-up latency, microseconds.
    pub max_wakeup_latency_us: f64,
    /// Torque commands that arrived (and were used).
    pub commands_received: u64,
    /// Cycles without a command.
    pub cycles_without_command: u64,
    /// Robot state messages published.
    pub states_published: u64,
    /// Camera frames published.
    pub frames_published: u64,
    /// Messages that failed validation and were dropped.
    pub invalid_messages: u64,
    /// Robot mode at the end.
    pub final_mode: String,
    /// Simulated time at the end, seconds.
    pub sim_time_s: f64,
    /// Height of the blade's tip above the base at the end, metres.
    #[serde(default)]
    pub final_tcp_z_m: f64,
    /// Pieces on the board at the end per food name, every food (the
    /// plant's ground truth: for judging a run, never for steering it).
    pub truth_counts: BTreeMap<String, u32>,
}

/// Why the plant process stopped early.
#[derive(Debug, thiserror::Error)]
pub enum PlantSimError {
    /// iceoryx2 could not be set up or failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The camera thread could not start.
    #[error("camera thread: {0}")]
    Camera(String),
    /// The FCI address could not be served.
    #[error("cannot serve FCI at {address}: {source}")]
    Fci {
        /// The address.
        address: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
}

/// Run the plant until `stop` is set, a shutdown request arrives, or the
/// duration runs out.
pub fn run(
    plant: Plant,
    options: &PlantSimOptions,
    stop: &AtomicBool,
) -> Result<PlantSimReport, PlantSimError> {
    let ports = Ports::open(&options.instance, options.fci)?;
    let frames_published = Arc::new(AtomicU64::new(0));
    let camera = CameraThread::start(
        options.instance.clone(),
        plant.config().cell.camera.intrinsics,
        Arc::clone(&frames_published),
    )?;
    let mut cycles = PlantLoop::new(plant, ports, camera, options);
    // The robot's own 1 kHz loop is hard real time; so is its stand-in's,
    // where the system allows it (below the controller's default of 99).
    if let Err(why) = crate::wall_clock::try_fifo_priority(options.fifo_priority) {
        eprintln!("plant-sim: running without SCHED_FIFO ({why})");
    }
    let start_ns = monotonic_ns();
    let mut timer = PeriodicTimer::new(Duration::from_millis(1));
    while !stop.load(Ordering::Relaxed) && !cycles.shutdown {
        if let Some(limit) = options.duration_s
            && (monotonic_ns() - start_ns) as f64 * 1e-9 >= limit
        {
            break;
        }
        cycles.cycle();
        let late_ns = timer.wait();
        let report = &mut cycles.report;
        report.max_wakeup_latency_us = report.max_wakeup_latency_us.max(late_ns as f64 / 1000.0);
    }
    Ok(cycles.finish(timer.overruns(), &frames_published))
}

/// Where the robot state goes and the commands come from.
enum RobotLink {
    /// The iceoryx2 robot services.
    Iceoryx {
        command_sub: Subscriber<ipc::Service, TorqueCommand, ()>,
        state_pub: Publisher<ipc::Service, RobotState, ()>,
    },
    /// A Franka robot over FCI. The state is also published on the
    /// iceoryx2 robot-state service, for watching (the demo's traces, the
    /// tests); torque commands there are not read.
    Fci {
        robot: Box<FciRobot>,
        monitor: Publisher<ipc::Service, RobotState, ()>,
    },
}

/// The plant process's ports (dropped in this order, the node last).
struct Ports {
    control_sub: Subscriber<ipc::Service, PlantControl, ()>,
    link: RobotLink,
    _node: Node<ipc::Service>,
}

impl Ports {
    /// The node and its ports on the services of `instance`; the robot
    /// link over FCI instead when `fci` says where.
    fn open(
        instance: &str,
        fci: Option<(SocketAddr, robochop_fci::ProtocolVersion)>,
    ) -> Result<Ports, PlantSimError> {
        let node = ipc::node("plant-sim")?;
        let control_sub = ipc::plant_control(&node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError {
                what: "plant control subscriber".into(),
                detail: format!("{e:?}"),
            })?;
        // The robot link last: once it answers, fault injection is already
        // listened for.
        let link = match (fci, Self::iceoryx_link(&node, instance)?) {
            (Some((address, version)), RobotLink::Iceoryx { state_pub, .. }) => RobotLink::Fci {
                robot: Box::new(
                    FciRobot::bind(address, version)
                        .map_err(|source| PlantSimError::Fci { address, source })?,
                ),
                monitor: state_pub,
            },
            (_, link) => link,
        };
        Ok(Ports {
            control_sub,
            link,
            _node: node,
        })
    }

    fn iceoryx_link(node: &Node<ipc::Service>, instance: &str) -> Result<RobotLink, IpcError> {
        let state_pub = ipc::robot_state(node, instance)?
            .publisher_builder()
            .create()
            .map_err(|e| IpcError {
                what: "robot state publisher".into(),
                detail: format!("{e:?}"),
            })?;
        let command_sub = ipc::torque_command(node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError {
                what: "torque command subscriber".into(),
                detail: format!("{e:?}"),
            })?;
        Ok(RobotLink::Iceoryx {
            command_sub,
            state_pub,
        })
    }
}

/// The faults injected over the plant-control service.
#[derive(Debug, Default)]
struct Faults {
    /// Robot state messages still to drop.
    drop_states: u64,
    /// Cycles still to run as if no command had come.
    ignore_commands: u64,
    /// Cycles each command is held back before it is applied.
    delay_commands: u64,
    /// The commands held back, oldest first.
    delayed: VecDeque<Option<TorqueCommand>>,
    /// A reflex is due once the external force passes this, newtons.
    reflex_above_n: Option<f64>,
    /// Cycles still to send a malformed state datagram in.
    corrupt_states: u64,
    /// Delay of each camera frame, seconds.
    frame_delay_s: f64,
    /// Standard deviation of the noise on the published joint angles, radians.
    noise_rad: f64,
}

impl Faults {
    /// `command` after the delay in force: held back `delay_commands`
    /// cycles; when the delay shrinks, the newest of those due goes out.
    fn delay(&mut self, command: Option<TorqueCommand>) -> Option<TorqueCommand> {
        if self.delay_commands == 0 && self.delayed.is_empty() {
            return command;
        }
        self.delayed.push_back(command);
        let mut due = None;
        while self.delayed.len() as u64 > self.delay_commands {
            if let Some(Some(c)) = self.delayed.pop_front() {
                due = Some(c);
            }
        }
        due
    }
}

/// The 1 kHz loop between cycles: the plant, its ports and camera, the
/// faults in force and the report so far.
struct PlantLoop {
    plant: Plant,
    ports: Ports,
    camera: CameraThread,
    report: PlantSimReport,
    rng: ChaCha8Rng,
    faults: Faults,
    /// Publish a frame every this many cycles (0: on request only).
    frame_every: u64,
    /// A shutdown request came.
    shutdown: bool,
}

impl PlantLoop {
    fn new(
        mut plant: Plant,
        ports: Ports,
        camera: CameraThread,
        options: &PlantSimOptions,
    ) -> Self {
        if matches!(ports.link, RobotLink::Fci { .. }) {
            // A Franka compensates only the load it is told of (SetLoad),
            // beyond the end effector configured in Desk (none here).
            plant
                .arm_mut()
                .set_load(0.0, nalgebra::Vector3::zeros(), nalgebra::Matrix3::zeros());
        }
        let rng = ChaCha8Rng::seed_from_u64(plant.config().seed ^ 0x5eed);
        let frame_every = if options.frame_rate_hz > 0.0 {
            (1000.0 / options.frame_rate_hz).round().max(1.0) as u64
        } else {
            0
        };
        PlantLoop {
            plant,
            ports,
            camera,
            report: PlantSimReport::default(),
            rng,
            faults: Faults::default(),
            frame_every,
            shutdown: false,
        }
    }

    /// One cycle: control messages, the newest command, a plant step, the
    /// state published and a frame requested when due.
    fn cycle(&mut self) {
        let frame_requested = self.read_control();
        let command = self.read_command();
        let mut state = self.plant.step(command.as_ref());
        self.injected_reflex(&mut state);
        let report = &mut self.report;
        report.cycles += 1;
        if self.faults.noise_rad > 0.0
            && let Ok(normal) = Normal::new(0.0, self.faults.noise_rad)
        {
            for q in &mut state.q_rad {
                *q += normal.sample(&mut self.rng);
            }
        }
        let drop = self.faults.drop_states > 0;
        if drop {
            self.faults.drop_states -= 1;
        }
        match &mut self.ports.link {
            RobotLink::Iceoryx { state_pub, .. } => {
                if !drop && state_pub.send_copy(state).is_ok() {
                    report.states_published += 1;
                }
            }
            RobotLink::Fci { robot, monitor } => {
                let _ = monitor.send_copy(state);
                if self.faults.corrupt_states > 0 {
                    self.faults.corrupt_states -= 1;
                    robot.send_malformed(&state, self.faults.corrupt_states);
                }
                let before = robot.counts().states_sent;
                robot.publish(self.plant.arm_mut(), &state, drop);
                report.states_published += robot.counts().states_sent - before;
            }
        }
        if frame_requested
            || (self.frame_every > 0 && report.cycles.is_multiple_of(self.frame_every))
        {
            self.camera
                .request(self.plant.frame_request(), self.faults.frame_delay_s);
        }
    }

    /// The reflex a test asked for, once its force is reached; it shows in
    /// this cycle's state.
    fn injected_reflex(&mut self, state: &mut RobotState) {
        let Some(above_n) = self.faults.reflex_above_n else {
            return;
        };
        let f = &state.o_f_ext_hat_k;
        if (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() >= above_n {
            self.faults.reflex_above_n = None;
            let arm = self.plant.arm_mut();
            arm.reflex(robochop_shared::messages::robot_errors::CARTESIAN_REFLEX);
            *state = self.plant.state();
        }
    }

    /// Applies the plant-control messages that arrived; returns whether a
    /// frame was requested.
    fn read_control(&mut self) -> bool {
        let mut frame_requested = false;
        while let Ok(Some(sample)) = self.ports.control_sub.receive() {
            let c = *sample;
            if c.validate().is_err() {
                self.report.invalid_messages += 1;
                continue;
            }
            let faults = &mut self.faults;
            match c.kind() {
                Some(PlantControlKind::RequestFrame) => frame_requested = true,
                Some(PlantControlKind::DropStateMessages) => faults.drop_states = c.count,
                Some(PlantControlKind::DelayFrames) => faults.frame_delay_s = c.value.max(0.0),
                Some(PlantControlKind::SensorNoise) => faults.noise_rad = c.value.max(0.0),
                Some(PlantControlKind::IgnoreCommands) => faults.ignore_commands = c.count,
                Some(PlantControlKind::DelayCommands) => faults.delay_commands = c.count,
                Some(PlantControlKind::TriggerReflex) => faults.reflex_above_n = Some(c.value),
                Some(PlantControlKind::CorruptStates) => faults.corrupt_states = c.count,
                Some(PlantControlKind::Recover) => self.plant.arm_mut().recover(),
                Some(PlantControlKind::Shutdown) => self.shutdown = true,
                None => self.report.invalid_messages += 1,
            }
        }
        frame_requested
    }

    /// The newest valid command of this cycle (older ones are stale), or
    /// none while commands are being ignored, held back by the delay in
    /// force; counted in the report.
    fn read_command(&mut self) -> Option<TorqueCommand> {
        let mut command = match &mut self.ports.link {
            RobotLink::Iceoryx { command_sub, .. } => {
                let mut command: Option<TorqueCommand> = None;
                while let Ok(Some(sample)) = command_sub.receive() {
                    let c = *sample;
                    if c.validate().is_ok() {
                        command = Some(c);
                    } else {
                        self.report.invalid_messages += 1;
                    }
                }
                command
            }
            RobotLink::Fci { robot, .. } => {
                // Datagrams first: a client's last command (the one that
                // finishes its motion) and its closing connection can
                // arrive in the same millisecond.
                let command = robot.command();
                robot.serve(self.plant.arm_mut());
                command
            }
        };
        if self.faults.ignore_commands > 0 {
            self.faults.ignore_commands -= 1;
            command = None;
        }
        command = self.faults.delay(command);
        match command {
            Some(_) => self.report.commands_received += 1,
            None => self.report.cycles_without_command += 1,
        }
        command
    }

    /// The report at the end of the run; stops the camera thread.
    fn finish(self, overruns: u64, frames_published: &AtomicU64) -> PlantSimReport {
        let PlantLoop {
            plant,
            camera,
            mut report,
            ports,
            ..
        } = self;
        if let RobotLink::Fci { robot, .. } = &ports.link {
            report.invalid_messages += robot.counts().malformed;
        }
        report.overruns = overruns;
        report.final_mode = format!(
            "{:?}",
            plant.state().robot_mode().unwrap_or(RobotMode::Idle)
        );
        report.sim_time_s = plant.time_s();
        report.final_tcp_z_m = plant.arm().o_t_ee().translation.vector.z;
        let truth = plant.truth();
        report.truth_counts = FoodClass::ALL
            .iter()
            .map(|&f| (f.name().to_string(), truth.count(f) as u32))
            .collect();
        camera.stop();
        report.frames_published = frames_published.load(Ordering::Relaxed);
        report
    }
}

/// The camera thread: renders requested frames and publishes them.
struct CameraThread {
    sender: Option<mpsc::SyncSender<(FrameRequest, f64)>>,
    handle: Option<thread::JoinHandle<()>>,
}

impl CameraThread {
    fn start(
        instance: String,
        intrinsics: PinholeIntrinsics,
        published: Arc<AtomicU64>,
    ) -> Result<Self, PlantSimError> {
        // One frame in flight: a request made while the renderer is busy is
        // dropped, like a camera that cannot go faster.
        let (sender, receiver) = mpsc::sync_channel::<(FrameRequest, f64)>(1);
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let handle = thread::Builder::new()
            .name("plant-camera".into())
            .spawn(move || {
                let setup = || -> Result<_, IpcError> {
                    let node = ipc::node("plant-sim-camera")?;
                    let publisher = ipc::camera_frame(&node, &instance)?
                        .publisher_builder()
                        .initial_max_slice_len(MAX_FRAME_BYTES)
                        .create()
                        .map_err(|e| IpcError {
                            what: "camera frame publisher".into(),
                            detail: format!("{e:?}"),
                        })?;
                    Ok((node, publisher))
                };
                let (_node, publisher) = match setup() {
                    Ok(p) => {
                        let _ = ready_tx.send(Ok(()));
                        p
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let mut renderer = Renderer::new();
                for (request, delay_s) in receiver {
                    let out = renderer.render(
                        &request.scene,
                        &request.board_t_camera,
                        &intrinsics,
                        &request.variation,
                    );
                    if delay_s > 0.0 {
                        thread::sleep(Duration::from_secs_f64(delay_s));
                    }
                    let Ok(mut sample) = publisher.loan_slice_uninit(out.rgb.len()) else {
                        continue;
                    };
                    *sample.user_header_mut() = request.header;
                    let sample = sample.write_from_slice(&out.rgb);
                    if sample.send().is_ok() {
                        published.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .map_err(|e| PlantSimError::Camera(e.to_string()))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                sender: Some(sender),
                handle: Some(handle),
            }),
            Ok(Err(e)) => Err(PlantSimError::Camera(e)),
            Err(_) => Err(PlantSimError::Camera(
                "camera thread ended during start-up".into(),
            )),
        }
    }

    fn request(&self, request: FrameRequest, delay_s: f64) {
        if let Some(s) = &self.sender {
            let _ = s.try_send((request, delay_s));
        }
    }

    fn stop(mut self) {
        self.sender.take();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
