//! plant-sim and rt-controller as two processes over iceoryx2, driven by
//! skill requests from this test: a real cut, a clear error without a robot,
//! and SIGTERM in the middle of a cut lifting the blade clear.

mod common;

use std::io::Read;
use std::time::{Duration, Instant};

use common::{Process, binary, unique_instance};
use robochop_shared::ipc;
use robochop_shared::messages::{RobotState, SkillRequest, SkillState, SkillStatus};

const APPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/single_apple.toml");

fn start_pair(instance: &str, tag: &str) -> (Process, Process) {
    let sim = Process::start(
        &binary("robochop-hil", "plant-sim"),
        // This machine has no real-time guarantees: a scheduler stall of
        // 20 ms must not end these tests, which are about skills and
        // shutdown, not the watchdog (plant_sim_process tests that one).
        &[
            "--instance",
            instance,
            "--scene",
            APPLE,
            "--fps",
            "0",
            "--seconds",
            "60",
            "--missed-commands-limit",
            "500",
        ],
        &std::env::temp_dir()
            .join(format!("{instance}-{tag}-plant.log"))
            .to_string_lossy(),
    );
    std::thread::sleep(Duration::from_millis(400));
    let ctl = Process::start(
        &binary("robochop-rt", "rt-controller"),
        &[
            "--instance",
            instance,
            "--json",
            "--state-timeout-cycles",
            "500",
        ],
        &std::env::temp_dir()
            .join(format!("{instance}-{tag}-ctl.log"))
            .to_string_lossy(),
    );
    (sim, ctl)
}

/// Send `request` and wait for its final status.
fn run_skill(instance: &str, request: SkillRequest, timeout: Duration) -> Option<SkillStatus> {
    let node = ipc::node("multi-process-test").expect("node");
    let req_pub = ipc::skill_request(&node, instance)
        .expect("service")
        .publisher_builder()
        .create()
        .expect("pub");
    let status_sub = ipc::skill_status(&node, instance)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("sub");
    let t = Instant::now();
    let mut sent = false;
    while t.elapsed() < timeout {
        if !sent && t.elapsed() > Duration::from_millis(300) {
            req_pub.send_copy(request).expect("send");
            sent = true;
        }
        while let Ok(Some(s)) = status_sub.receive() {
            let s = *s;
            if s.request_id == request.id
                && matches!(
                    s.state(),
                    Some(SkillState::Done | SkillState::Failed | SkillState::Cancelled)
                )
            {
                return Some(s);
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

#[test]
fn a_cut_over_iceoryx2_reaches_the_board() {
    let instance = unique_instance("cut");
    let (_sim, _ctl) = start_pair(&instance, "cut");
    // The apple of single_apple.toml lies at the board centre.
    let status = run_skill(
        &instance,
        SkillRequest::cut(1, [0.0, 0.0], 0.0, 0.0),
        Duration::from_secs(20),
    )
    .expect("the cut finished");
    assert_eq!(status.state(), Some(SkillState::Done), "{status:?}");
    assert!(status.board_reached(), "{status:?}");
    assert!(status.max_contact_force_n > 50.0, "{status:?}");
}

#[test]
fn without_a_robot_the_controller_says_what_to_start() {
    let instance = unique_instance("norobot");
    let mut ctl = Process::start(
        &binary("robochop-rt", "rt-controller"),
        &["--instance", &instance],
        &std::env::temp_dir()
            .join(format!("{instance}-ctl.log"))
            .to_string_lossy(),
    );
    let status = ctl.wait_timeout(Duration::from_secs(10)).expect("exits");
    assert_eq!(status.code(), Some(1));
    let log = std::fs::read_to_string(std::env::temp_dir().join(format!("{instance}-ctl.log")))
        .expect("log");
    assert!(
        log.contains("no robot state") && log.contains("plant-sim --instance"),
        "{log}"
    );
}

#[test]
fn sigterm_mid_cut_lifts_the_blade_and_exits_cleanly() {
    let instance = unique_instance("sigterm");
    let (_sim, mut ctl) = start_pair(&instance, "sigterm");
    let node = ipc::node("multi-process-test-sigterm").expect("node");
    let req_pub = ipc::skill_request(&node, &instance)
        .expect("service")
        .publisher_builder()
        .create()
        .expect("pub");
    let state_sub = ipc::robot_state(&node, &instance)
        .expect("service")
        .subscriber_builder()
        .create()
        .expect("sub");
    std::thread::sleep(Duration::from_millis(500));
    req_pub
        .send_copy(SkillRequest::cut(7, [0.0, 0.0], 0.0, 0.0))
        .expect("send");
    // Wait until the blade is low (in the press), then SIGTERM.
    let t = Instant::now();
    let mut low = false;
    let mut last: Option<RobotState> = None;
    while t.elapsed() < Duration::from_secs(15) {
        while let Ok(Some(s)) = state_sub.receive() {
            last = Some(*s);
        }
        if let Some(s) = last
            && s.o_t_ee[14] < 0.06
        {
            low = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(low, "the blade went down into the apple");
    ctl.signal(libc::SIGTERM);
    let status = ctl
        .wait_timeout(Duration::from_secs(10))
        .expect("rt-controller exits after SIGTERM");
    assert!(status.success(), "{status:?}");
    let mut out = String::new();
    if let Some(stdout) = ctl.0.stdout.as_mut() {
        let _ = stdout.read_to_string(&mut out);
    }
    let summary: serde_json::Value =
        serde_json::from_str(out.lines().last().unwrap_or("{}")).expect("JSON summary");
    assert_eq!(summary["lifted_at_shutdown"], true, "{out}");
    // The blade is up, clear of the produce.
    std::thread::sleep(Duration::from_millis(100));
    while let Ok(Some(s)) = state_sub.receive() {
        last = Some(*s);
    }
    let z = last.expect("state").o_t_ee[14];
    assert!(z > 0.12, "blade height after shutdown {z}");
}
