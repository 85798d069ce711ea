//! `robochop demo` as the system is deployed: plant-sim, vision-host and
//! rt-controller as three processes over iceoryx2, in real time.
//!
//! The demo process starts them on an iceoryx2 instance of its own
//! (`demo-<pid>`), and while the controller runs the task it only watches:
//! it samples the robot state (TCP height and estimated contact force every
//! 10 ms of robot time, for `trace.png`), keeps the last camera frames, and
//! follows the run record the controller writes, printing each step and
//! drawing each observation on the frame it was made on. When the
//! controller exits it stops vision-host and plant-sim (SIGTERM, then
//! SIGKILL after a grace period); plant-sim's report carries the board's
//! ground-truth piece counts, which judge the run as in lockstep. Ctrl-C or
//! SIGTERM stops the controller first (it lifts the blade), then the other
//! two, and the run folder is still written from what was seen; a second
//! Ctrl-C ends the demo at once (the children get SIGTERM from the kernel
//! when their parent dies).

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2::port::subscriber::Subscriber;
use robochop_hil::plant::PlantConfig;
use robochop_hil::plant_sim::PlantSimReport;
use robochop_rt::planner::chop_loop::LoopReport;
use robochop_rt::planner::goals::Goal;
use robochop_rt::planner::run_record::{FoodCount, RunEvent};
use robochop_shared::ipc;
use robochop_shared::messages::{BridgeHealth, Detections, FrameHeader, RobotState};
use robochop_vision::board_projection::BoardProjector;
use robochop_vision::camera_source::{Frame, frame_from_payload};
use serde::Serialize;

use crate::cmd::run_task::{self, Actions, TaskOutcome};
use crate::lockstep_io::TraceSample;
use crate::run_folder::{self, ObservedFrame, RunPictures};

/// The three programs, found next to the running `robochop`.
#[derive(Debug, Clone)]
pub struct Binaries {
    plant_sim: PathBuf,
    vision_host: PathBuf,
    rt_controller: PathBuf,
    /// robochop-bridge, when the demo runs two instances.
    bridge: Option<PathBuf>,
}

/// (package, binary) of each program the demo starts.
const PROGRAMS: [(&str, &str); 3] = [
    ("robochop-hil", "plant-sim"),
    ("robochop-vision", "vision-host"),
    ("robochop-rt", "rt-controller"),
];

/// (package, binary) of the bridge, started by `--bridge` only.
const BRIDGE_PROGRAM: (&str, &str) = ("robochop-bridge", "robochop-bridge");

impl Binaries {
    /// Looks for plant-sim, vision-host and rt-controller (and
    /// robochop-bridge when `bridge`) in the folder of the running
    /// executable (the same target profile folder); names the missing
    /// ones and the cargo command that builds them.
    pub fn find(bridge: bool) -> Result<Self> {
        let exe = std::env::current_exe().context("locating the robochop executable")?;
        let dir = exe
            .parent()
            .context("the robochop executable has no folder")?;
        let wanted = PROGRAMS
            .iter()
            .copied()
            .chain(bridge.then_some(BRIDGE_PROGRAM));
        let missing: Vec<(&str, &str)> =
            wanted.filter(|(_, bin)| !dir.join(bin).is_file()).collect();
        if !missing.is_empty() {
            let release = if dir.file_name().is_some_and(|n| n == "release") {
                " --release"
            } else {
                ""
            };
            let names: Vec<&str> = missing.iter().map(|(_, b)| *b).collect();
            let build: Vec<String> = missing
                .iter()
                .map(|(p, b)| format!("cargo build{release} -p {p} --bin {b}"))
                .collect();
            bail!(
                "robochop demo runs plant-sim, vision-host and rt-controller as processes and looks for them \
                 next to robochop in {}; not found there: {}. Build them with:\n  {}\n\
                 (or run `robochop demo --lockstep` to have everything in one process)",
                dir.display(),
                names.join(", "),
                build.join(" && ")
            );
        }
        Ok(Self {
            plant_sim: dir.join("plant-sim"),
            vision_host: dir.join("vision-host"),
            rt_controller: dir.join("rt-controller"),
            bridge: bridge.then(|| dir.join(BRIDGE_PROGRAM.1)),
        })
    }
}

/// One three-process demo run.
pub struct DemoRun<'a> {
    /// The goal as typed.
    pub prompt: &'a str,
    /// The goals understood from it (checked before anything starts).
    pub goals: Vec<Goal>,
    /// Scene file for plant-sim.
    pub scene: &'a Path,
    /// Plant seed (its random effects and failure modes).
    pub seed: u64,
    /// vision-host configuration file, if any.
    pub vision_config: Option<&'a Path>,
    /// The work cell file all three processes read, if not the built-in one.
    pub cell: Option<&'a Path>,
    /// plant-sim is a Franka robot at this address and the controller
    /// talks FCI to it (else both use the iceoryx2 robot services).
    pub fci: Option<std::net::SocketAddr>,
    /// vision-host runs on an iceoryx2 instance of its own, as on a second
    /// machine, and two robochop-bridge processes join the two instances
    /// over Zenoh on loopback TCP.
    pub bridge: bool,
    /// The calibration vision-host projects with, for the pictures.
    pub projector: BoardProjector,
    /// The run folder (exists).
    pub dir: &'a Path,
}

/// How a child process ended.
#[derive(Debug, Clone, Serialize)]
struct ProcessEnd {
    /// Program name.
    name: &'static str,
    /// Exit code, when it exited.
    exit_code: Option<i32>,
    /// The signal that ended it, when one did.
    signal: Option<i32>,
    /// "itself", "SIGTERM" (from the demo) or "SIGKILL" (after the grace
    /// period).
    ended_by: &'static str,
    /// Its stderr, in the run folder.
    log: String,
}

/// A child process; stopped (SIGTERM, then SIGKILL) when dropped.
struct Child {
    name: &'static str,
    child: std::process::Child,
    log: String,
    status: Option<ExitStatus>,
    ended_by: &'static str,
}

impl Child {
    /// Starts `path` with `args`; stderr goes to `<dir>/<name>.log`, stdout
    /// to `stdout`. The child gets its own process group, so a Ctrl-C in the
    /// terminal reaches only the demo, which stops the children in order.
    fn start(
        name: &'static str,
        path: &Path,
        args: &[&str],
        dir: &Path,
        stdout: Stdio,
    ) -> Result<Self> {
        let log = format!("{name}.log");
        let err = File::create(dir.join(&log))
            .with_context(|| format!("creating {}", dir.join(&log).display()))?;
        let mut cmd = Command::new(path);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(err)
            .process_group(0);
        // SAFETY: the closure runs in the forked child before exec and only
        // calls prctl(2), which is async-signal-safe: the child gets SIGTERM
        // should the demo die without stopping it.
        #[cfg(target_os = "linux")]
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {}", path.display()))?;
        eprintln!("  started {name} (pid {}), log {log}", child.id());
        Ok(Self {
            name,
            child,
            log,
            status: None,
            ended_by: "itself",
        })
    }

    fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child's pid (not yet reaped, so the pid
        // cannot have been reused) with a valid signal number.
        unsafe {
            libc::kill(self.child.id() as i32, sig);
        }
    }

    /// The exit status, once it has ended.
    fn try_wait(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Waits up to `timeout` for it to end.
    fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.try_wait() {
                return Some(s);
            }
            if t0.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGTERM (the programs then release their iceoryx2 resources and,
    /// for the controller, lift the blade), SIGKILL after `grace`.
    fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(s) = self.try_wait() {
            return Some(s);
        }
        self.signal(libc::SIGTERM);
        self.ended_by = "SIGTERM";
        if let Some(s) = self.wait_for(grace) {
            return Some(s);
        }
        eprintln!(
            "  {} did not stop within {:.0} s of SIGTERM: SIGKILL",
            self.name,
            grace.as_secs_f64()
        );
        self.ended_by = "SIGKILL";
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
        self.status
    }

    fn end(&self) -> ProcessEnd {
        use std::os::unix::process::ExitStatusExt;
        ProcessEnd {
            name: self.name,
            exit_code: self.status.and_then(|s| s.code()),
            signal: self.status.and_then(|s| s.signal()),
            ended_by: if self.status.is_some() {
                self.ended_by
            } else {
                "still running"
            },
            log: self.log.clone(),
        }
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(2));
    }
}

/// Follows the JSON-lines record the controller writes, one complete line
/// at a time.
struct RecordTail {
    path: PathBuf,
    offset: u64,
    partial: Vec<u8>,
}

impl RecordTail {
    /// The events completed since the last call (none while the file does
    /// not exist yet); unreadable lines are reported and skipped.
    fn poll(&mut self) -> Vec<RunEvent> {
        let Ok(mut file) = File::open(&self.path) else {
            return Vec::new();
        };
        let mut buf = Vec::new();
        if file.seek(SeekFrom::Start(self.offset)).is_err() || file.read_to_end(&mut buf).is_err() {
            return Vec::new();
        }
        self.offset += buf.len() as u64;
        self.partial.extend_from_slice(&buf);
        let mut events = Vec::new();
        while let Some(end) = self.partial.iter().position(|&b| b == b'\n') {
            let line: Vec<u8> = self.partial.drain(..=end).collect();
            let text = String::from_utf8_lossy(&line);
            if text.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<RunEvent>(&text) {
                Ok(e) => events.push(e),
                Err(e) => eprintln!("  (a run record line could not be read: {e})"),
            }
        }
        events
    }
}

/// What the record told so far, beyond the pictures.
#[derive(Default)]
struct Tally {
    report: Option<LoopReport>,
    aborted: Option<String>,
    last_counts: Vec<FoodCount>,
    actions: Actions,
    vision_s: f64,
}

/// Everything the demo watches while the task runs.
struct Watch {
    pictures: RunPictures,
    projector: BoardProjector,
    record: RecordTail,
    /// The newest frames, for the observations that name them.
    frames: VecDeque<Frame>,
    trace: Vec<TraceSample>,
    next_sample_s: f64,
    board_z_m: f64,
    tally: Tally,
}

/// Frames kept for observations still to be read from the record. With
/// frames on request (a handful per observation) this spans many seconds.
const FRAMES_KEPT: usize = 8;

impl Watch {
    fn on_event(&mut self, e: &RunEvent) {
        match e {
            RunEvent::Observation(o) => {
                self.tally.actions.observe += 1;
                self.tally.vision_s += f64::from(o.detections.processing_time_s);
                self.tally.last_counts.clone_from(&o.counts);
                let frame = self.observed_frame(&o.detections);
                self.pictures.observation(&o.detections, frame);
            }
            RunEvent::Action(a) => {
                match a.kind.as_str() {
                    "cut" => self.tally.actions.cut += 1,
                    "push" => self.tally.actions.push += 1,
                    "disturb" => self.tally.actions.disturb += 1,
                    _ => {}
                }
                self.pictures.event(e);
            }
            RunEvent::Finished { report } => {
                self.tally.report = Some(report.clone());
                self.pictures.event(e);
            }
            RunEvent::Aborted { error, .. } => {
                self.tally.aborted = Some(error.clone());
                self.pictures.event(e);
            }
            _ => self.pictures.event(e),
        }
    }

    fn observed_frame(&self, d: &Detections) -> Option<ObservedFrame> {
        let f = self
            .frames
            .iter()
            .find(|f| f.header.sequence == d.frame_sequence)?;
        Some(ObservedFrame {
            header: f.header,
            image: f.image.clone(),
            drawn: run_folder::draw_detections(&f.image, &f.header, d, &self.projector),
        })
    }

    fn follow_record(&mut self) {
        for e in self.record.poll() {
            self.on_event(&e);
        }
    }
}

type StateSub = Subscriber<ipc::Service, RobotState, ()>;
type FrameSub = Subscriber<ipc::Service, [u8], FrameHeader>;
type BridgeHealthSub = Subscriber<ipc::Service, BridgeHealth, ()>;

impl Watch {
    /// Takes in what the robot state and camera services have; true when a
    /// robot state arrived.
    fn drain(&mut self, states: &StateSub, frames: &FrameSub) -> bool {
        let mut got_state = false;
        while let Ok(Some(s)) = states.receive() {
            got_state = true;
            if s.time_s >= self.next_sample_s {
                self.trace.push(TraceSample {
                    time_s: s.time_s,
                    tcp_height_m: s.o_t_ee[14] - self.board_z_m,
                    force_z_n: s.o_f_ext_hat_k[2],
                });
                self.next_sample_s = s.time_s + 0.01;
            }
        }
        while let Ok(Some(sample)) = frames.receive() {
            match frame_from_payload(sample.user_header(), sample.payload()) {
                Ok(frame) => {
                    if self.frames.len() == FRAMES_KEPT {
                        self.frames.pop_front();
                    }
                    self.frames.push_back(frame);
                }
                Err(why) => eprintln!("  (a camera frame was not usable: {why})"),
            }
        }
        got_state
    }
}

/// The last non-empty line of a child's log, for error messages.
fn last_log_line(dir: &Path, log: &str) -> String {
    std::fs::read_to_string(dir.join(log))
        .ok()
        .and_then(|t| {
            t.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_owned)
        })
        .unwrap_or_default()
}

/// The iceoryx2 node and the robot-state and camera subscriptions the demo
/// watches through; dropped (frames, states, node, in that order) once the
/// children are stopped.
struct Subscriptions {
    frames: FrameSub,
    states: StateSub,
    /// Kept open while the subscriptions live; the bridge's health is
    /// watched through it too.
    node: iceoryx2::node::Node<ipc::Service>,
}

impl Subscriptions {
    fn open(instance: &str) -> Result<Self> {
        let node = ipc::node(&format!("robochop-demo-{}", std::process::id()))?;
        let states: StateSub = ipc::robot_state(&node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("robot state subscriber: {e:?}"))?;
        let frames: FrameSub = ipc::camera_frame(&node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("camera frame subscriber: {e:?}"))?;
        Ok(Self {
            frames,
            states,
            node,
        })
    }
}

/// Ctrl-C and SIGTERM set the returned flag; a second signal while the
/// first is being handled ends the demo at once (exit 1), and the children
/// then get SIGTERM from the kernel.
fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))
            .context("installing the signal handler")?;
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    Ok(stop)
}

/// How the task part of the run ended.
struct TaskEnd {
    /// The controller's exit status, if it ended.
    controller_status: Option<ExitStatus>,
    /// A stop signal ended the run.
    interrupted: bool,
    /// Wall-clock time from the controller's start, s.
    wall_time_s: f64,
}

/// A running three-process demo: its instance, the stop flag, what it
/// watches and the files the children write.
struct Demo<'r, 'a> {
    run: &'r DemoRun<'a>,
    instance: String,
    /// vision-host's instance: `instance` itself, or with `--bridge` one of
    /// its own standing for the vision PC.
    vision_instance: String,
    stop: Arc<AtomicBool>,
    subs: Subscriptions,
    watch: Watch,
    record_path: PathBuf,
    plant_report_path: PathBuf,
    controller_summary: PathBuf,
}

impl<'r, 'a> Demo<'r, 'a> {
    /// Installs the stop signals, subscribes to the demo's own iceoryx2
    /// instance and prepares the watch.
    fn open(run: &'r DemoRun<'a>) -> Result<Self> {
        let dir = run.dir;
        let instance = format!("demo-{}", std::process::id());
        let vision_instance = if run.bridge {
            format!("{instance}-vision")
        } else {
            instance.clone()
        };
        let stop = stop_on_signals()?;
        let subs = Subscriptions::open(&instance)?;
        let record_path = dir.join("run_record.jsonl");
        // A record left by an earlier run in the same folder must not be read
        // as this run's.
        let _ = std::fs::remove_file(&record_path);
        let watch = Watch {
            pictures: RunPictures::new(dir, run.projector),
            projector: run.projector,
            record: RecordTail {
                path: record_path.clone(),
                offset: 0,
                partial: Vec::new(),
            },
            frames: VecDeque::with_capacity(FRAMES_KEPT),
            trace: Vec::new(),
            next_sample_s: f64::NEG_INFINITY,
            // plant-sim is started without --config, so it runs the default
            // plant (with the demo's seed): this is its board.
            board_z_m: PlantConfig::default().cell.board.origin_in_base_m[2],
            tally: Tally::default(),
        };
        Ok(Self {
            run,
            instance,
            vision_instance,
            stop,
            subs,
            watch,
            record_path,
            plant_report_path: dir.join("plant-sim.json"),
            controller_summary: dir.join("controller_summary.json"),
        })
    }

    /// Takes in what the robot state and camera services have; true when a
    /// robot state arrived.
    fn drain(&mut self) -> bool {
        self.watch.drain(&self.subs.states, &self.subs.frames)
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Starts plant-sim and waits (up to 20 s) for its first robot state.
    fn start_plant(&mut self, binaries: &Binaries) -> Result<Child> {
        let dir = self.run.dir;
        let scene = self.run.scene.to_string_lossy().into_owned();
        let seed = self.run.seed.to_string();
        let plant_stdout = File::create(&self.plant_report_path)
            .with_context(|| format!("creating {}", self.plant_report_path.display()))?;
        // This machine gives no real-time guarantees (no PREEMPT_RT, shared
        // CPUs): plant-sim tolerates 500 missed commands instead of the robot's
        // 20 and the controller waits 500 cycles for a state instead of 20, so
        // a scheduler stall is not a communication fault. Frames are rendered
        // on request only (--fps 0): the controller asks for one per
        // observation, and no CPU goes to frames nobody looks at.
        let cell = self.cell_arg();
        let mut plant_args = vec![
            "--instance",
            &self.instance,
            "--scene",
            &scene,
            "--seed",
            &seed,
            "--fps",
            "0",
            "--missed-commands-limit",
            "500",
            "--json",
        ];
        if let Some(c) = &cell {
            plant_args.extend(["--cell", c]);
        }
        let fci = self.run.fci.map(|a| a.to_string());
        if let Some(a) = &fci {
            plant_args.extend(["--fci", a]);
        }
        let mut plant = Child::start(
            "plant-sim",
            &binaries.plant_sim,
            &plant_args,
            dir,
            Stdio::from(plant_stdout),
        )?;
        // The robot is there once its state arrives.
        let t0 = Instant::now();
        while !self.drain() {
            if let Some(s) = plant.try_wait() {
                bail!(
                    "plant-sim ended at start-up ({s}): {}",
                    last_log_line(dir, &plant.log)
                );
            }
            if self.stopped() {
                bail!("stopped by a signal while plant-sim started");
            }
            if t0.elapsed() > Duration::from_secs(20) {
                bail!(
                    "plant-sim published no robot state within 20 s; see {}",
                    dir.join(&plant.log).display()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(plant)
    }

    /// The cell file, as an argument.
    fn cell_arg(&self) -> Option<String> {
        self.run.cell.map(|p| p.to_string_lossy().into_owned())
    }

    /// Starts vision-host and gives it 400 ms to subscribe.
    fn start_vision(&mut self, binaries: &Binaries) -> Result<Child> {
        let mut vision_args = vec!["run", "--instance", &self.vision_instance, "--verbose"];
        let vision_config = self
            .run
            .vision_config
            .map(|p| p.to_string_lossy().into_owned());
        if let Some(c) = &vision_config {
            vision_args.extend(["--config", c]);
        }
        let cell = self.cell_arg();
        if let Some(c) = &cell {
            vision_args.extend(["--cell", c]);
        }
        let vision = Child::start(
            "vision-host",
            &binaries.vision_host,
            &vision_args,
            self.run.dir,
            Stdio::null(),
        )?;
        // As in rt-controller's task tests: vision-host subscribes before the
        // controller's first frame request (observe retries cover a slow start).
        let settle = Instant::now();
        while settle.elapsed() < Duration::from_millis(400) {
            if self.stopped() {
                bail!("stopped by a signal before the task started");
            }
            self.drain();
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(vision)
    }

    /// With `--bridge`: starts robochop-bridge on the robot instance
    /// (listening on a free loopback port) and on vision-host's instance
    /// (connecting to it), and waits (up to 20 s) for the robot side to
    /// report the link up. Without: none.
    fn start_bridges(&mut self, binaries: &Binaries) -> Result<Vec<Child>> {
        let Some(program) = binaries.bridge.as_deref() else {
            return Ok(Vec::new());
        };
        let endpoint = robochop_bridge::Endpoint::free_loopback()
            .context("finding a free loopback port for the bridge")?
            .to_string();
        let health: BridgeHealthSub = ipc::bridge_health(&self.subs.node, &self.instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("bridge health subscriber: {e:?}"))?;
        let mut bridges = Vec::with_capacity(2);
        for (name, side, instance) in [
            ("bridge-robot", "robot", &self.instance),
            ("bridge-vision", "vision", &self.vision_instance),
        ] {
            let args = [
                "--side",
                side,
                "--endpoint",
                &endpoint,
                "--instance",
                instance,
                "--status-every-s",
                "5",
            ];
            bridges.push(Child::start(
                name,
                program,
                &args,
                self.run.dir,
                Stdio::null(),
            )?);
        }
        let t0 = Instant::now();
        loop {
            let mut up = false;
            while let Ok(Some(h)) = health.receive() {
                up = h.link_up();
            }
            if up {
                eprintln!("  bridge link up on {endpoint}");
                return Ok(bridges);
            }
            for b in &mut bridges {
                if let Some(s) = b.try_wait() {
                    bail!(
                        "{} ended at start-up ({s}): {}",
                        b.name,
                        last_log_line(self.run.dir, &b.log)
                    );
                }
            }
            if self.stopped() {
                bail!("stopped by a signal while the bridges started");
            }
            if t0.elapsed() > Duration::from_secs(20) {
                bail!(
                    "the bridges reported no link within 20 s; see {}",
                    self.run.dir.join(&bridges[0].log).display()
                );
            }
            self.drain();
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Starts rt-controller on the task.
    fn start_controller(&self, binaries: &Binaries) -> Result<Child> {
        let record_arg = self.record_path.to_string_lossy().into_owned();
        let summary_arg = self.controller_summary.to_string_lossy().into_owned();
        let cell = self.cell_arg();
        let mut args = vec![
            "--instance",
            &self.instance,
            "--state-timeout-cycles",
            "500",
            "--task",
            self.run.prompt,
            "--record",
            &record_arg,
            "--summary",
            &summary_arg,
        ];
        if let Some(c) = &cell {
            args.extend(["--cell", c]);
        }
        let config = match self.run.fci {
            Some(address) => Some(self.franka_config(address)?),
            None => None,
        };
        if let Some(c) = &config {
            args.extend(["--config", c]);
        }
        Child::start(
            "rt-controller",
            &binaries.rt_controller,
            &args,
            self.run.dir,
            Stdio::null(),
        )
    }

    /// Writes the controller configuration for the Franka backend at
    /// `address` into the run folder; returns its path.
    fn franka_config(&self, address: std::net::SocketAddr) -> Result<String> {
        let path = self.run.dir.join("controller.toml");
        let text = format!(
            "# robochop demo --fci: the controller's Franka backend, talking FCI to plant-sim.\n\
             [backend]\nkind = \"franka\"\naddress = \"{address}\"\nprotocol_version = 5\ninstance = \"{}\"\n",
            self.instance
        );
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        Ok(path.to_string_lossy().into_owned())
    }

    /// Watches until the controller ends (or a stop signal stops it);
    /// reports plant-sim or vision-host ending early, once each.
    fn watch_task(
        &mut self,
        controller: &mut Child,
        others: &mut [&mut Child],
    ) -> (Option<ExitStatus>, bool) {
        let mut last_record_poll = Instant::now();
        let mut reported_early_end = vec![false; others.len()];
        loop {
            self.drain();
            if last_record_poll.elapsed() >= Duration::from_millis(50) {
                self.watch.follow_record();
                last_record_poll = Instant::now();
            }
            if let Some(s) = controller.try_wait() {
                return (Some(s), false);
            }
            for (k, child) in others.iter_mut().enumerate() {
                if !reported_early_end[k]
                    && let Some(s) = child.try_wait()
                {
                    reported_early_end[k] = true;
                    eprintln!(
                        "  {} ended during the task ({s}): {}",
                        child.name,
                        last_log_line(self.run.dir, &child.log)
                    );
                }
            }
            if self.stopped() {
                return (self.interrupt(controller), true);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// A stop signal: stops the controller (it lifts the blade), watching
    /// while it shuts down so the last steps are seen.
    fn interrupt(&mut self, controller: &mut Child) -> Option<ExitStatus> {
        eprintln!("  stop signal: stopping rt-controller (it lifts the blade), then the others");
        controller.signal(libc::SIGTERM);
        controller.ended_by = "SIGTERM";
        let t = Instant::now();
        while controller.try_wait().is_none() && t.elapsed() < Duration::from_secs(10) {
            self.drain();
            std::thread::sleep(Duration::from_millis(5));
        }
        controller.stop(Duration::from_secs(1))
    }

    /// Takes in the last of what was published and recorded, stops the
    /// others (vision-host, the bridges, plant-sim: `others` in that
    /// order), and closes the subscriptions.
    fn shut_down(mut self, others: &mut [&mut Child]) -> Finished<'r, 'a> {
        self.drain();
        self.watch.follow_record();
        for child in others.iter_mut() {
            child.stop(Duration::from_secs(3));
        }
        let Demo {
            run,
            instance,
            vision_instance,
            subs,
            watch,
            plant_report_path,
            controller_summary,
            ..
        } = self;
        drop(subs);
        Finished {
            run,
            instance,
            vision_instance,
            watch,
            plant_report_path,
            controller_summary,
        }
    }
}

/// The demo after its processes are stopped: what was watched and where
/// the children's reports are.
struct Finished<'r, 'a> {
    run: &'r DemoRun<'a>,
    instance: String,
    vision_instance: String,
    watch: Watch,
    plant_report_path: PathBuf,
    controller_summary: PathBuf,
}

impl Finished<'_, '_> {
    /// plant-sim's report: the last line of its stdout.
    fn plant_report(&self) -> Option<PlantSimReport> {
        std::fs::read_to_string(&self.plant_report_path)
            .ok()
            .and_then(|t| {
                t.lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .and_then(|l| serde_json::from_str(l).ok())
            })
    }

    /// Why the run did not succeed as a run, if it did not: the loop
    /// aborted, a stop signal, the controller ending early, no ground truth.
    fn error(
        &self,
        tally: &Tally,
        end: &TaskEnd,
        truth_known: bool,
        plant: &Child,
        controller: &Child,
    ) -> Option<String> {
        let dir = self.run.dir;
        let mut error = tally.aborted.clone();
        if error.is_none() && end.interrupted {
            error = Some("interrupted by a stop signal (Ctrl-C or SIGTERM)".to_string());
        }
        if error.is_none() && tally.report.is_none() {
            error = Some(format!(
                "rt-controller ended ({}) before the loop finished: {}",
                end.controller_status
                    .map_or_else(|| "status unknown".to_string(), |s| s.to_string()),
                last_log_line(dir, &controller.log)
            ));
        }
        if error.is_none() && !truth_known {
            error = Some(format!(
                "plant-sim left no report, so there is no ground truth to judge by: {}",
                last_log_line(dir, &plant.log)
            ));
        }
        error
    }

    /// The outcome, judged from plant-sim's ground truth as in lockstep.
    fn outcome(
        &mut self,
        end: &TaskEnd,
        plant_report: Option<&PlantSimReport>,
        plant: &Child,
        controller: &Child,
    ) -> TaskOutcome {
        let controller_json: Option<serde_json::Value> =
            std::fs::read_to_string(&self.controller_summary)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
        let controller_code = end.controller_status.and_then(|s| s.code());
        let tally = std::mem::take(&mut self.watch.tally);
        let finished = tally.report.is_some();
        let true_counts = plant_report
            .map(|r| run_task::counts(|f| r.truth_counts.get(f.name()).copied().unwrap_or(0)));
        let error = self.error(&tally, end, true_counts.is_some(), plant, controller);
        let mut outcome =
            run_task::judge(&self.run.goals, true_counts, tally.report.clone(), error);
        if !finished {
            // No report: what the record showed before the end.
            outcome.actions = tally.actions;
            outcome.observed_counts = run_task::counts(|f| {
                tally
                    .last_counts
                    .iter()
                    .find(|c| c.food == f)
                    .map_or(0, |c| c.count)
            });
        }
        outcome.refused = controller_code == Some(2);
        outcome.sim_time_s = controller_json
            .as_ref()
            .and_then(|v| v["robot_time_s"].as_f64())
            .unwrap_or_else(
                || match (self.watch.trace.first(), self.watch.trace.last()) {
                    (Some(a), Some(b)) => b.time_s - a.time_s,
                    _ => 0.0,
                },
            );
        outcome.wall_time_s = end.wall_time_s;
        outcome.vision_wall_s = tally.vision_s;
        outcome
    }

    /// Writes the run folder: the pictures, the trace, `summary.json` with
    /// how each process ended, and the processes' table in the page.
    fn write_folder(
        mut self,
        outcome: &TaskOutcome,
        end: &TaskEnd,
        plant_report: Option<&PlantSimReport>,
        processes: Vec<ProcessEnd>,
    ) -> Result<()> {
        let summary = DemoSummary {
            outcome,
            mode: match (self.run.fci.is_some(), self.run.bridge) {
                (true, true) => "three processes, the robot over FCI, vision bridged over Zenoh",
                (true, false) => "three processes, the robot over FCI",
                (false, true) => {
                    "three processes, vision on its own iceoryx2 instance bridged over Zenoh"
                }
                (false, false) => "three processes over iceoryx2",
            },
            instance: &self.instance,
            vision_instance: self.run.bridge.then_some(self.vision_instance.as_str()),
            seed: self.run.seed,
            interrupted: end.interrupted,
            processes: processes.clone(),
            plant: plant_report,
        };
        let extra = processes_html(
            &self.instance,
            summary.vision_instance,
            self.run.fci,
            &processes,
        );
        let trace = std::mem::take(&mut self.watch.trace);
        self.watch
            .pictures
            .finish(self.run.prompt, outcome, &summary, &trace, &extra)
    }
}

/// Runs the demo's three processes and writes the run folder; the outcome
/// is judged from plant-sim's ground truth.
pub fn run(binaries: &Binaries, run: &DemoRun<'_>) -> Result<TaskOutcome> {
    let mut demo = Demo::open(run)?;
    let mut plant = demo.start_plant(binaries)?;
    let mut bridges = demo.start_bridges(binaries)?;
    let mut vision = demo.start_vision(binaries)?;
    let started = Instant::now();
    let mut controller = demo.start_controller(binaries)?;
    let (controller_status, interrupted) = {
        let mut others: Vec<&mut Child> = vec![&mut plant, &mut vision];
        others.extend(bridges.iter_mut());
        demo.watch_task(&mut controller, &mut others)
    };
    let end = TaskEnd {
        controller_status,
        interrupted,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let mut finished = {
        let mut others: Vec<&mut Child> = vec![&mut vision];
        others.extend(bridges.iter_mut());
        others.push(&mut plant);
        demo.shut_down(&mut others)
    };
    let plant_report = finished.plant_report();
    let outcome = finished.outcome(&end, plant_report.as_ref(), &plant, &controller);
    let mut processes = vec![plant.end(), vision.end(), controller.end()];
    processes.extend(bridges.iter().map(Child::end));
    finished.write_folder(&outcome, &end, plant_report.as_ref(), processes)?;
    Ok(outcome)
}

/// `summary.json` of a three-process run: the lockstep outcome's fields,
/// and how each process ended.
#[derive(Serialize)]
struct DemoSummary<'a> {
    #[serde(flatten)]
    outcome: &'a TaskOutcome,
    /// How the loop ran.
    mode: &'static str,
    /// The iceoryx2 instance used.
    instance: &'a str,
    /// vision-host's own instance, when bridged.
    #[serde(skip_serializing_if = "Option::is_none")]
    vision_instance: Option<&'a str>,
    /// Plant seed.
    seed: u64,
    /// A stop signal ended the run.
    interrupted: bool,
    /// How each process ended.
    processes: Vec<ProcessEnd>,
    /// plant-sim's report (1 kHz loop figures, ground-truth counts).
    plant: Option<&'a PlantSimReport>,
}

fn processes_html(
    instance: &str,
    vision_instance: Option<&str>,
    fci: Option<std::net::SocketAddr>,
    processes: &[ProcessEnd],
) -> String {
    let robot = match fci {
        Some(a) => format!(
            "; the controller talks FCI to plant-sim as a Franka robot at <code>{a}</code> (<a href=\"controller.toml\">controller.toml</a>)"
        ),
        None => String::new(),
    };
    let bridge = match vision_instance {
        Some(v) => format!(
            "; vision-host on instance <code>{}</code>, as on a second machine, its frames and detections carried by two robochop-bridge processes over Zenoh on loopback TCP",
            run_folder::escape(v)
        ),
        None => String::new(),
    };
    let mut h = format!(
        "<h2>Processes</h2><p>plant-sim, vision-host and rt-controller over iceoryx2 (instance <code>{}</code>){robot}{bridge}, in real time. \
         <a href=\"controller_summary.json\">controller_summary.json</a>, <a href=\"plant-sim.json\">plant-sim.json</a>.</p>\
         <table><tr><th>process</th><th>ended</th><th>by</th><th>log</th></tr>",
        run_folder::escape(instance)
    );
    for p in processes {
        let ended = match (p.exit_code, p.signal) {
            (Some(c), _) => format!("exit {c}"),
            (None, Some(s)) => format!("signal {s}"),
            (None, None) => "?".to_string(),
        };
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{ended}</td><td>{}</td><td><a href=\"{}\">{}</a></td></tr>",
            p.name, p.ended_by, p.log, p.log
        );
    }
    h.push_str("</table>");
    h
}
