//! plant-sim as a separate process: another process reads its state over
//! iceoryx2, commands it, gets camera frames, and sees the robot's
//! communication watchdog trip when commands stop.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;

use robochop_shared::ipc;
use robochop_shared::messages::{
    PlantControl, PlantControlKind, RobotMode, TorqueCommand, Validate,
};

/// A plant-sim child process that is killed when the test ends.
struct PlantSim(Child);

impl PlantSim {
    fn start(instance: &str, seconds: f64, missed_commands_limit: u32) -> PlantSim {
        let child = Command::new(env!("CARGO_BIN_EXE_plant-sim"))
            .args([
                "--instance",
                instance,
                "--seconds",
                &seconds.to_string(),
                "--fps",
                "0",
            ])
            .args([
                "--scene",
                concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/single_apple.toml"),
            ])
            .args([
                "--missed-commands-limit",
                &missed_commands_limit.to_string(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("plant-sim starts");
        PlantSim(child)
    }
}

impl Drop for PlantSim {
    /// SIGTERM first, so plant-sim releases its iceoryx2 resources; SIGKILL
    /// only if it has not ended within a second.
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid with a valid signal number.
        unsafe {
            libc::kill(self.0.id() as i32, libc::SIGTERM);
        }
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(1) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn unique_instance(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// Read state for `duration`, answering every state with a zero torque
/// command while `answer` says so; returns (states seen, last mode).
fn run_client(
    instance: &str,
    duration: Duration,
    mut answer: impl FnMut(f64) -> bool,
) -> (u64, Vec<RobotMode>) {
    let node = ipc::node("plant-sim-test").expect("node");
    let state_sub = ipc::robot_state(&node, instance)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("sub");
    let cmd_pub = ipc::torque_command(&node, instance)
        .expect("service")
        .publisher_builder()
        .create()
        .expect("pub");
    let start = Instant::now();
    let mut seen = 0;
    let mut last_seq = 0;
    let mut modes = Vec::new();
    while start.elapsed() < duration {
        let mut got = false;
        while let Ok(Some(sample)) = state_sub.receive() {
            let s = *sample;
            s.validate().expect("plant-sim publishes valid state");
            assert!(s.sequence > last_seq, "sequence increases");
            last_seq = s.sequence;
            seen += 1;
            if let Some(m) = s.robot_mode()
                && modes.last() != Some(&m)
            {
                modes.push(m);
            }
            got = true;
            if answer(start.elapsed().as_secs_f64()) {
                let _ = cmd_pub.send_copy(TorqueCommand::new([0.0; 7], s.sequence));
            }
        }
        if !got {
            std::thread::sleep(Duration::from_micros(100));
        }
    }
    (seen, modes)
}

#[test]
fn another_process_reads_the_state_at_1khz() {
    let instance = unique_instance("rate");
    // The client here is not real-time; this test is about the rate, so a
    // scheduler stall of the client must not trip the watchdog.
    let _sim = PlantSim::start(&instance, 4.0, 500);
    // Give the process time to start and create its services.
    std::thread::sleep(Duration::from_millis(700));
    let (seen, modes) = run_client(&instance, Duration::from_secs(2), |_| true);
    // 2 s at 1 kHz: allow for start-up and a loaded CI machine.
    assert!(seen > 1200, "only {seen} states in 2 s");
    assert!(
        modes.contains(&RobotMode::Move),
        "commands were taken: {modes:?}"
    );
    assert!(
        !modes.contains(&RobotMode::CommunicationError),
        "no spurious watchdog: {modes:?}"
    );
}

#[test]
fn commands_stopping_trips_the_communication_watchdog() {
    let instance = unique_instance("watchdog");
    let _sim = PlantSim::start(&instance, 4.0, 20);
    std::thread::sleep(Duration::from_millis(700));
    // Answer for 1 s, then go silent.
    let (_, modes) = run_client(&instance, Duration::from_millis(1600), |t| t < 1.0);
    assert!(modes.contains(&RobotMode::Move), "{modes:?}");
    assert_eq!(
        modes.last(),
        Some(&RobotMode::CommunicationError),
        "{modes:?}"
    );
}

#[test]
fn frames_come_on_request_and_ignored_commands_count_as_missed() {
    let instance = unique_instance("frames");
    let _sim = PlantSim::start(&instance, 4.0, 20);
    std::thread::sleep(Duration::from_millis(700));
    let node = ipc::node("plant-sim-test-frames").expect("node");
    let frame_sub = ipc::camera_frame(&node, &instance)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("sub");
    let control = common::plant_control(&node, &instance);
    control
        .send_copy(PlantControl::new(PlantControlKind::RequestFrame, 0, 0.0))
        .expect("send");
    let start = Instant::now();
    let mut frame = None;
    while start.elapsed() < Duration::from_secs(2) && frame.is_none() {
        if let Ok(Some(sample)) = frame_sub.receive() {
            let header = *sample.user_header();
            header
                .validate_payload(sample.payload().len())
                .expect("header matches the pixels");
            let mean = sample.payload().iter().map(|&b| b as f64).sum::<f64>()
                / sample.payload().len() as f64;
            frame = Some((header, mean));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let (header, mean) = frame.expect("a frame arrived");
    assert_eq!((header.width, header.height), (640, 480));
    assert!(
        mean > 20.0 && mean < 235.0,
        "an image, not a blank: mean {mean}"
    );

    // Lost commands (the plant ignores what arrives) trip the watchdog too.
    let mut sent = false;
    let (_, modes) = run_client(&instance, Duration::from_millis(1200), |t| {
        if t > 0.5 && !sent {
            sent = true;
            let _ = control.send_copy(PlantControl::new(PlantControlKind::IgnoreCommands, 25, 0.0));
        }
        true
    });
    assert!(modes.contains(&RobotMode::CommunicationError), "{modes:?}");
}

/// A minute of plant-sim at 1 kHz, read by this process. Two things are
/// told apart: the plant's clock (every deadline either run or counted as
/// missed, so cycles + missed = 60 000) and the transport (this process
/// reads every state plant-sim published). On a machine without real-time
/// guarantees deadlines are missed; the test prints how many.
#[test]
#[ignore = "runs for a minute; run by hand: cargo test --release -p robochop-hil --test plant_sim_process -- --ignored --nocapture"]
fn plant_sim_runs_for_a_minute_at_1khz() {
    use std::io::Read;
    let instance = unique_instance("minute");
    let mut child = Command::new(env!("CARGO_BIN_EXE_plant-sim"))
        .args([
            "--instance",
            &instance,
            "--seconds",
            "61",
            "--fps",
            "0",
            "--json",
        ])
        .args(["--missed-commands-limit", "100000"])
        .args([
            "--scene",
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/single_apple.toml"),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("plant-sim starts");
    std::thread::sleep(Duration::from_millis(500));
    let (seen, modes) = run_client(&instance, Duration::from_secs(63), |_| true);
    let _ = child.wait();
    let mut out = String::new();
    if let Some(mut stdout) = child.stdout.take() {
        let _ = stdout.read_to_string(&mut out);
    }
    let report: serde_json::Value =
        serde_json::from_str(out.lines().last().unwrap_or("{}")).expect("plant-sim report");
    let cycles = report["cycles"].as_u64().unwrap_or(0);
    let overruns = report["overruns"].as_u64().unwrap_or(0);
    let published = report["states_published"].as_u64().unwrap_or(0);
    eprintln!(
        "plant-sim: {cycles} cycles + {overruns} missed deadlines in 61 s (max wake-up latency {} us); \
         published {published} states, this process read {seen}; modes {modes:?}",
        report["max_wakeup_latency_us"]
    );
    let deadlines = cycles + overruns;
    assert!(
        (60_000..=62_000).contains(&deadlines),
        "the 1 kHz clock ran {deadlines} deadlines in 61 s"
    );
    // The reader here is an ordinary process polling a 4-sample buffer (as
    // the controller keeps only the newest state): a stall of more than 4 ms
    // loses samples, so a few per cent may go unread on a loaded machine.
    assert!(
        seen as f64 >= 0.95 * published as f64,
        "read {seen} of {published} published states"
    );
    assert!(!modes.contains(&RobotMode::CommunicationError), "{modes:?}");
}
