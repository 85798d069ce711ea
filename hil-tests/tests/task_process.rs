//! `rt-controller --task`: the chop loop in the controller process against
//! plant-sim and vision-host, three processes over iceoryx2.
//!
//! - A whole task: one cucumber cut in half, exit 0, the cut reached the
//!   board.
//! - vision-host killed with SIGKILL mid-task: the controller holds the arm
//!   still, reports observe timeouts (record and health), and finishes the
//!   task once a new vision-host is up, without cutting anything twice.
//! - The same with vision-host on an instance of its own (the vision PC)
//!   behind two robochop-bridge processes, and the vision side's bridge
//!   killed instead.
//!
//! The scene is one cucumber: the two halves of an apple lie against each
//! other after a clean cut and vision reports them as one piece (in
//! lockstep too: `robochop run --scene hil-tests/scenes/single_apple.toml
//! --prompt "cut the apple in half" --failures none`), so an apple task
//! cannot end as observed-reached yet. The plant runs with its failure modes off (no rolling, no stuck pieces):
//! these tests are about the processes, the loop's handling of those modes
//! is tested in lockstep. The camera renders only on request (`--fps 0`),
//! so the controller's frame requests are exercised too.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{Process, binary, unique_instance};
use robochop_hil::board_world::{FailureModes, WorldConfig};
use robochop_hil::plant::PlantConfig;
use robochop_rt::planner::run_record::{RunEvent, read_record};
use robochop_shared::instance_owner::{self, Role};
use robochop_shared::ipc;
use robochop_shared::messages::{
    ControllerHealth, PlantControl, PlantControlKind, RobotState, health_flags,
};

const CUCUMBER: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/scenes/single_cucumber.toml"
);
const TASK: &str = "cut the cucumber in half";

/// A folder for one test's files, emptied first.
fn work_dir(instance: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("robochop-{instance}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("test folder");
    dir
}

fn log(dir: &Path, name: &str) -> String {
    dir.join(name).to_string_lossy().into_owned()
}

/// plant-sim with failure modes off, frames on request only.
fn start_plant(instance: &str, dir: &Path) -> Process {
    start_plant_with(instance, dir, &[])
}

/// [`start_plant`] with `extra` arguments.
fn start_plant_with(instance: &str, dir: &Path, extra: &[&str]) -> Process {
    let config = PlantConfig {
        world: WorldConfig {
            failure_modes: FailureModes::none(),
            ..WorldConfig::default()
        },
        ..PlantConfig::default()
    };
    let path = dir.join("plant.toml");
    std::fs::write(&path, toml::to_string(&config).expect("plant config")).expect("write");
    let path = path.to_string_lossy().into_owned();
    let mut args = vec![
        "--instance",
        instance,
        "--scene",
        CUCUMBER,
        "--config",
        &path,
        "--fps",
        "0",
        "--seconds",
        "90",
        // No real-time guarantees on this machine (see multi_process.rs).
        "--missed-commands-limit",
        "500",
    ];
    args.extend(extra);
    Process::start(
        &binary("robochop-hil", "plant-sim"),
        &args,
        &log(dir, "plant.log"),
    )
}

fn start_vision(instance: &str, dir: &Path, name: &str) -> Process {
    Process::start(
        &binary("robochop-vision", "vision-host"),
        &["run", "--instance", instance, "--verbose"],
        &log(dir, name),
    )
}

fn start_controller(instance: &str, dir: &Path, config: Option<&str>) -> Process {
    let record = dir.join("record.jsonl").to_string_lossy().into_owned();
    let summary = dir.join("summary.json").to_string_lossy().into_owned();
    let mut args = vec![
        "--instance",
        instance,
        "--state-timeout-cycles",
        "500",
        "--task",
        TASK,
        "--record",
        &record,
        "--summary",
        &summary,
    ];
    let config_path = dir.join("controller.toml").to_string_lossy().into_owned();
    if let Some(text) = config {
        std::fs::write(&config_path, text).expect("write controller config");
        args.extend(["--config", &config_path]);
    }
    Process::start(
        &binary("robochop-rt", "rt-controller"),
        &args,
        &log(dir, "controller.log"),
    )
}

/// The record's event tags so far (lines still being written are skipped).
fn event_tags(path: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    text.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["event"].as_str().map(str::to_owned))
        .collect()
}

fn count(tags: &[String], tag: &str) -> usize {
    tags.iter().filter(|t| *t == tag).count()
}

fn record(dir: &Path) -> Vec<RunEvent> {
    let file = std::fs::File::open(dir.join("record.jsonl")).expect("record file");
    read_record(std::io::BufReader::new(file)).expect("record reads back")
}

fn cut_actions(events: &[RunEvent]) -> Vec<bool> {
    events
        .iter()
        .filter_map(|e| match e {
            RunEvent::Action(a) if a.kind == "cut" => {
                Some(a.result.as_ref().is_some_and(|r| r.board_reached))
            }
            _ => None,
        })
        .collect()
}

fn logs(dir: &Path) -> String {
    [
        "controller.log",
        "vision-1.log",
        "vision-2.log",
        "bridge-robot.log",
        "bridge-vision-1.log",
        "bridge-vision-2.log",
        "plant.log",
    ]
    .iter()
    .map(|n| {
        let text = std::fs::read_to_string(dir.join(n)).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(15).collect();
        format!(
            "--- {n}\n{}",
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        )
    })
    .collect::<Vec<_>>()
    .join("\n")
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary file");
    serde_json::from_str(&text).expect("summary is JSON")
}

#[test]
fn a_task_cuts_the_cucumber_in_half_and_exits_0() {
    let t0 = Instant::now();
    let instance = unique_instance("task");
    let dir = work_dir(&instance);
    let _plant = start_plant(&instance, &dir);
    let _vision = start_vision(&instance, &dir, "vision-1.log");
    std::thread::sleep(Duration::from_millis(400));
    let mut ctl = start_controller(&instance, &dir, None);
    let status = ctl
        .wait_timeout(Duration::from_secs(50))
        .unwrap_or_else(|| panic!("the task ended in time\n{}", logs(&dir)));
    assert_eq!(status.code(), Some(0), "{}", logs(&dir));

    let events = record(&dir);
    let cuts = cut_actions(&events);
    assert_eq!(cuts, vec![true], "one cut, and it reached the board");
    let Some(RunEvent::Finished { report }) = events.last() else {
        panic!("the record ends with the report: {:?}", events.last());
    };
    assert!(report.all_reached(), "{report:?}");
    assert_eq!(report.goals[0].observed_at_end, 2, "{report:?}");
    let s = summary(&dir);
    assert_eq!(s["success"], true, "{s}");
    assert_eq!(s["exit_code"], 0, "{s}");
    assert_eq!(s["controller"]["lifted_at_shutdown"], true, "{s}");
    assert!(s["wall_time_s"].as_f64().is_some_and(|t| t > 0.0), "{s}");
    eprintln!("task test took {:.1} s", t0.elapsed().as_secs_f64());
}

/// TCP speed from the robot state, m/s, over windows of at least 20 ms.
struct SpeedMeter {
    last: Option<RobotState>,
    max_m_s: f64,
}

impl SpeedMeter {
    fn update(&mut self, s: RobotState) {
        match self.last {
            Some(prev) if s.time_s - prev.time_s >= 0.02 => {
                let d: f64 = (12..15)
                    .map(|i| (s.o_t_ee[i] - prev.o_t_ee[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                self.max_m_s = self.max_m_s.max(d / (s.time_s - prev.time_s));
                self.last = Some(s);
            }
            Some(_) => {}
            None => self.last = Some(s),
        }
    }
}

/// What a test kills with SIGKILL mid-task, and later starts again.
#[derive(Debug, Clone, Copy)]
enum Killed {
    /// vision-host, on the robot's instance.
    VisionHost,
    /// The vision PC's bridge: vision-host runs on an instance of its
    /// own, joined to the robot's by two robochop-bridge processes over
    /// loopback TCP.
    VisionBridge,
}

/// The vision side of a task: the process that gets killed, and the ones
/// that stay up.
struct VisionSide {
    killed: Killed,
    dir: PathBuf,
    /// vision-host's instance, or the vision PC's.
    instance: String,
    endpoint: String,
    victim: Option<Process>,
    starts: usize,
    _others: Vec<Process>,
}

impl VisionSide {
    /// Starts vision-host (and with [`Killed::VisionBridge`] the two
    /// bridges) for the robot's `instance`.
    fn start(killed: Killed, instance: &str, dir: &Path) -> Self {
        let endpoint = format!("tcp/{}", common::free_address_on([127, 0, 0, 3]));
        let mut side = Self {
            killed,
            dir: dir.to_path_buf(),
            instance: instance.to_string(),
            endpoint,
            victim: None,
            starts: 0,
            _others: Vec::new(),
        };
        match killed {
            Killed::VisionHost => side.start_victim(),
            Killed::VisionBridge => {
                side.instance = format!("{instance}-vision");
                side._others
                    .push(side.bridge("robot", instance, "bridge-robot.log"));
                side._others
                    .push(start_vision(&side.instance, dir, "vision-1.log"));
                side.start_victim();
            }
        }
        side
    }

    fn bridge(&self, side: &str, instance: &str, log_name: &str) -> Process {
        Process::start(
            &binary("robochop-bridge", "robochop-bridge"),
            &[
                "--side",
                side,
                "--endpoint",
                &self.endpoint,
                "--instance",
                instance,
                "--lease-ms",
                "500",
            ],
            &log(&self.dir, log_name),
        )
    }

    /// Starts the process that will be killed (again).
    fn start_victim(&mut self) {
        self.starts += 1;
        let log_name = match self.killed {
            Killed::VisionHost => format!("vision-{}.log", self.starts),
            Killed::VisionBridge => format!("bridge-vision-{}.log", self.starts),
        };
        self.victim = Some(match self.killed {
            Killed::VisionHost => start_vision(&self.instance, &self.dir, &log_name),
            Killed::VisionBridge => self.bridge("vision", &self.instance, &log_name),
        });
    }

    /// SIGKILL.
    fn kill(&mut self) {
        if let Some(mut p) = self.victim.take() {
            p.0.kill().expect("SIGKILL");
            let _ = p.0.wait();
        }
    }
}

/// The process `killed` dies with SIGKILL right after the first
/// observation: the controller holds the arm still, reports observe
/// timeouts (record and health), and finishes the task once the process
/// is back, without cutting anything twice.
fn killed_mid_task_the_arm_holds_and_the_task_resumes(killed: Killed) {
    let t0 = Instant::now();
    let instance = unique_instance(match killed {
        Killed::VisionHost => "visionkill",
        Killed::VisionBridge => "bridgekill",
    });
    let dir = work_dir(&instance);
    let record_path = dir.join("record.jsonl");
    let _plant = start_plant(&instance, &dir);
    let mut vision = VisionSide::start(killed, &instance, &dir);
    std::thread::sleep(Duration::from_millis(400));
    // Retries enough for a restart, a short timeout to keep the test short.
    let mut ctl = start_controller(
        &instance,
        &dir,
        Some("[chop_loop]\nobserve_retries = 30\n[chop_loop_io]\ndetections_timeout_s = 2.0\n"),
    );
    let node = ipc::node("task-process-test").expect("node");
    let states = ipc::robot_state(&node, &instance)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("state subscriber");
    let health = ipc::controller_health(&node, &instance)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("health subscriber");

    let deadline = Instant::now() + Duration::from_secs(25);
    while count(&event_tags(&record_path), "observation") == 0 {
        assert!(
            Instant::now() < deadline,
            "no first observation\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    vision.kill();

    // The cut planned on that observation goes on; the observation after it
    // times out. From then on the arm must hold still.
    let deadline = Instant::now() + Duration::from_secs(25);
    while count(&event_tags(&record_path), "observe_failed") == 0 {
        assert!(
            Instant::now() < deadline,
            "no observe timeout\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut meter = SpeedMeter {
        last: None,
        max_m_s: 0.0,
    };
    let mut stale_seen = false;
    let watch = Instant::now();
    // Long enough for another timeout and an observe retry (2 s each).
    while watch.elapsed() < Duration::from_secs(3) {
        while let Ok(Some(s)) = states.receive() {
            meter.update(*s);
        }
        while let Ok(Some(h)) = health.receive() {
            let h: ControllerHealth = *h;
            stale_seen |= h.flags & health_flags::VISION_STALE != 0;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let failed_while_down = count(&event_tags(&record_path), "observe_failed");
    assert!(
        meter.max_m_s < 0.01,
        "the arm moved at {:.4} m/s while {killed:?} was down",
        meter.max_m_s
    );
    assert!(stale_seen, "health reports the vision as stale");
    assert!(
        failed_while_down >= 2,
        "observe kept timing out: {failed_while_down}"
    );

    vision.start_victim();
    let status = ctl
        .wait_timeout(Duration::from_secs(30))
        .unwrap_or_else(|| panic!("the task ended after the restart\n{}", logs(&dir)));
    assert_eq!(status.code(), Some(0), "{}", logs(&dir));

    let events = record(&dir);
    let failures: Vec<&String> = events
        .iter()
        .filter_map(|e| match e {
            RunEvent::ObserveFailed { error, .. } => Some(error),
            _ => None,
        })
        .collect();
    assert!(
        failures.len() >= failed_while_down && failures.iter().all(|e| e.contains("timed out")),
        "{failures:?}"
    );
    // One cut halves the cucumber: nothing was cut twice.
    assert_eq!(cut_actions(&events), vec![true]);
    let Some(RunEvent::Finished { report }) = events.last() else {
        panic!("the record ends with the report: {:?}", events.last());
    };
    assert!(report.all_reached(), "{report:?}");
    assert_eq!(summary(&dir)["exit_code"], 0);
    eprintln!(
        "{killed:?} kill test took {:.1} s; max TCP speed while it was down {:.5} m/s, {} observe failures",
        t0.elapsed().as_secs_f64(),
        meter.max_m_s,
        failures.len()
    );
}

#[test]
fn vision_killed_mid_task_holds_the_arm_and_the_task_resumes() {
    killed_mid_task_the_arm_holds_and_the_task_resumes(Killed::VisionHost);
}

#[test]
fn the_vision_bridge_killed_mid_task_holds_the_arm_and_the_task_resumes() {
    killed_mid_task_the_arm_holds_and_the_task_resumes(Killed::VisionBridge);
}

#[test]
fn a_goal_it_cannot_understand_exits_2_before_anything_starts() {
    let instance = unique_instance("badgoal");
    let dir = work_dir(&instance);
    // No robot runs: the goal is refused before the controller looks for one.
    let mut ctl = Process::start(
        &binary("robochop-rt", "rt-controller"),
        &[
            "--instance",
            &instance,
            "--task",
            "cut the banana into 3 pieces",
        ],
        &log(&dir, "controller.log"),
    );
    let status = ctl.wait_timeout(Duration::from_secs(10)).expect("exits");
    assert_eq!(status.code(), Some(2));
    let text = std::fs::read_to_string(dir.join("controller.log")).expect("log");
    assert!(
        text.contains("cannot understand the goal") && text.contains("banana"),
        "{text}"
    );
    assert!(!text.contains("robot connected"), "{text}");
}

/// An rt-controller on `instance` with a task (or serving skill requests
/// when `task` is `None`) and extra arguments, its log in `log_name`.
fn start_controller_on(
    instance: &str,
    dir: &Path,
    task: Option<&str>,
    extra: &[&str],
    log_name: &str,
) -> Process {
    let mut args = vec!["--instance", instance, "--state-timeout-cycles", "500"];
    if let Some(t) = task {
        args.extend(["--task", t]);
    }
    args.extend(extra);
    Process::start(
        &binary("robochop-rt", "rt-controller"),
        &args,
        &log(dir, log_name),
    )
}

fn finish(mut ctl: Process, dir: &Path, log_name: &str) -> (Option<i32>, String) {
    let status = ctl
        .wait_timeout(Duration::from_secs(50))
        .unwrap_or_else(|| panic!("{log_name}: the controller ended in time\n{}", logs(dir)));
    let text = std::fs::read_to_string(dir.join(log_name)).unwrap_or_default();
    (status.code(), text)
}

/// The reproducer, fixed: a controller that exits ends its motion,
/// so the next one on the same plant-sim starts without recovery. A
/// controller that dies leaves the robot in its communication error; the
/// next one says so and refuses to move, and `--recover` clears it.
#[test]
fn tasks_run_one_after_another_and_a_robot_in_error_needs_recover() {
    let instance = unique_instance("again");
    let dir = work_dir(&instance);
    let _plant = start_plant(&instance, &dir);
    let _vision = start_vision(&instance, &dir, "vision-1.log");
    std::thread::sleep(Duration::from_millis(400));

    let first = start_controller_on(&instance, &dir, Some(TASK), &[], "controller-1.log");
    let (code, text) = finish(first, &dir, "controller-1.log");
    assert_eq!(code, Some(0), "first task\n{text}");
    // Past the plant's missed-command limit (500 cycles here): before the
    // fix, the robot was in its communication error by now.
    std::thread::sleep(Duration::from_millis(1000));
    let second = start_controller_on(
        &instance,
        &dir,
        Some("cut the cucumber into 2 pieces"),
        &[],
        "controller-2.log",
    );
    let (code, text) = finish(second, &dir, "controller-2.log");
    assert_eq!(code, Some(0), "second task on the same plant\n{text}");

    // A controller killed while commanding: no motion_finished.
    let killed = start_controller_on(&instance, &dir, None, &[], "controller-3.log");
    std::thread::sleep(Duration::from_millis(1500));
    killed.signal(libc::SIGKILL);
    drop(killed);
    std::thread::sleep(Duration::from_millis(1000));

    let refused = start_controller_on(
        &instance,
        &dir,
        Some("cut the cucumber into 2 pieces"),
        &[],
        "controller-4.log",
    );
    let (code, text) = finish(refused, &dir, "controller-4.log");
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("communication_constraints_violation") && text.contains("--recover"),
        "{text}"
    );
    assert!(!text.contains("observe"), "it moved: {text}");

    let recovered = start_controller_on(
        &instance,
        &dir,
        Some("cut the cucumber into 2 pieces"),
        &["--recover"],
        "controller-5.log",
    );
    let (code, text) = finish(recovered, &dir, "controller-5.log");
    assert_eq!(code, Some(0), "after --recover\n{text}");
    assert!(text.contains("recovering"), "{text}");
}

#[test]
fn a_second_controller_on_an_instance_is_refused_naming_the_first() {
    let instance = unique_instance("owner");
    let dir = work_dir(&instance);
    let _plant = start_plant(&instance, &dir);
    std::thread::sleep(Duration::from_millis(300));
    let first = start_controller_on(&instance, &dir, None, &[], "controller-1.log");
    // The first must hold the role before the second asks for it.
    let lock = instance_owner::lock_path(&instance, Role::Controller);
    let holder = format!("rt-controller, pid {}", first.0.id());
    let t0 = Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |t| t != holder) {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the first controller never claimed its role\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let second = start_controller_on(&instance, &dir, None, &[], "controller-2.log");
    let (code, text) = finish(second, &dir, "controller-2.log");
    assert_ne!(code, Some(0), "{text}");
    assert!(
        text.contains("already has a controller") && text.contains(&holder),
        "{text}"
    );
    drop(first);
}

/// The task over FCI, the controller's Franka backend against plant-sim as
/// a Franka robot, with a reflex when the blade first pushes into the
/// cucumber: the cut fails, the loop has the robot recover, lifts and cuts
/// again, and the task ends reached.
#[test]
fn a_reflex_mid_cut_over_fci_fails_the_cut_and_the_task_recovers() {
    let instance = unique_instance("fcireflex");
    let dir = work_dir(&instance);
    let address = robochop_hil::fci_robot::private_loopback_address();
    let address_text = address.to_string();
    let _plant = start_plant_with(&instance, &dir, &["--fci", &address_text]);
    let t = Instant::now();
    while std::net::TcpStream::connect(address).is_err() {
        assert!(t.elapsed() < Duration::from_secs(20), "{}", logs(&dir));
        std::thread::sleep(Duration::from_millis(20));
    }
    let node = ipc::node("task-process-test-reflex").expect("node");
    let control = common::plant_control(&node, &instance);
    control
        .send_copy(PlantControl::new(PlantControlKind::TriggerReflex, 0, 15.0))
        .expect("the reflex is armed");
    let _vision = start_vision(&instance, &dir, "vision-1.log");
    let config = dir.join("franka.toml");
    std::fs::write(
        &config,
        format!(
            "[backend]\nkind = \"franka\"\naddress = \"{address}\"\ninstance = \"{instance}\"\n"
        ),
    )
    .expect("controller config");
    let record_path = dir.join("record.jsonl").to_string_lossy().into_owned();
    let config = config.to_string_lossy().into_owned();
    let ctl = start_controller_on(
        &instance,
        &dir,
        Some(TASK),
        &["--config", &config, "--record", &record_path],
        "controller.log",
    );
    let (code, text) = finish(ctl, &dir, "controller.log");
    assert_eq!(code, Some(0), "{text}\n{}", logs(&dir));
    assert!(
        text.contains("cartesian_reflex") && text.contains("recovered it"),
        "{text}"
    );
    let cuts = cut_actions(&record(&dir));
    assert!(
        cuts.len() >= 2 && !cuts[0] && cuts.last() == Some(&true),
        "the reflex failed the first cut, a later one reached the board: {cuts:?}"
    );
}
