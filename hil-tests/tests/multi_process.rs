//! plant-sim and rt-controller as two processes, driven by skill requests
//! from this test: a real cut, a clear error without a robot, and SIGTERM
//! in the middle of a cut lifting the blade clear; over iceoryx2, and with
//! the controller's Franka backend talking FCI to plant-sim as a Franka
//! robot on loopback (there also: lost commands, a version mismatch).

mod common;

use std::io::Read;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use common::{Process, binary, unique_instance};
use robochop_shared::ipc;
use robochop_shared::messages::{
    PlantControl, PlantControlKind, RobotState, SkillRequest, SkillState, SkillStatus,
};

const APPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/single_apple.toml");

/// How the controller reaches the arm.
#[derive(Debug, Clone, Copy)]
enum Link {
    /// The robot services over iceoryx2.
    Iceoryx,
    /// plant-sim as a Franka robot at this address, over FCI.
    Fci(SocketAddr),
}

/// A file path in the temporary folder for this test.
fn temp_path(instance: &str, name: &str) -> String {
    std::env::temp_dir()
        .join(format!("{instance}-{name}"))
        .to_string_lossy()
        .into_owned()
}

fn start_pair(instance: &str, tag: &str) -> (Process, Process) {
    start_pair_on(instance, tag, Link::Iceoryx, &[])
}

/// plant-sim (with `plant_args` added) and rt-controller on `link`.
fn start_pair_on(instance: &str, tag: &str, link: Link, plant_args: &[&str]) -> (Process, Process) {
    let sim = start_plant(instance, tag, link, plant_args);
    if matches!(link, Link::Iceoryx) {
        std::thread::sleep(Duration::from_millis(400));
    }
    let ctl = start_controller(instance, &format!("{tag}-ctl.log"), link, &[]);
    (sim, ctl)
}

/// plant-sim on `link`; `extra` options replace the defaults of the same
/// name. Over FCI, returns once the robot listens.
fn start_plant(instance: &str, tag: &str, link: Link, extra: &[&str]) -> Process {
    let fci = match link {
        Link::Fci(address) => address.to_string(),
        Link::Iceoryx => String::new(),
    };
    let defaults = [
        ("--scene", APPLE),
        ("--fps", "0"),
        ("--seconds", "60"),
        // This machine has no real-time guarantees: a scheduler stall of
        // 20 ms must not end these tests, which are about skills and
        // shutdown, not the watchdog (plant_sim_process tests that one).
        ("--missed-commands-limit", "500"),
    ];
    let mut args = vec!["--instance", instance, "--json"];
    for (flag, value) in defaults {
        if !extra.contains(&flag) {
            args.extend([flag, value]);
        }
    }
    if !fci.is_empty() {
        args.extend(["--fci", &fci]);
    }
    args.extend(extra);
    let sim = Process::start(
        &binary("robochop-hil", "plant-sim"),
        &args,
        &temp_path(instance, &format!("{tag}-plant.log")),
    );
    if let Link::Fci(address) = link {
        let t = Instant::now();
        while std::net::TcpStream::connect(address).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "plant-sim listens at {address}\n{}",
                read_log(instance, &format!("{tag}-plant.log"))
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    sim
}

/// rt-controller on `link` (`extra` added to its arguments), its stderr in
/// `log`.
fn start_controller(instance: &str, log: &str, link: Link, extra: &[&str]) -> Process {
    let mut args = vec![
        "--instance".to_string(),
        instance.to_string(),
        "--json".into(),
        "--state-timeout-cycles".into(),
        "500".into(),
    ];
    if let Link::Fci(address) = link {
        let config = temp_path(instance, "franka.toml");
        std::fs::write(
            &config,
            format!(
                "[backend]\nkind = \"franka\"\naddress = \"{address}\"\ninstance = \"{instance}\"\n"
            ),
        )
        .expect("controller config");
        args.extend(["--config".into(), config]);
    }
    args.extend(extra.iter().map(|a| a.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Process::start(
        &binary("robochop-rt", "rt-controller"),
        &args,
        &temp_path(instance, log),
    )
}

/// The JSON report plant-sim prints on its last line of stdout when it
/// ends (SIGTERM).
fn plant_report(mut sim: Process) -> serde_json::Value {
    sim.signal(libc::SIGTERM);
    sim.wait_timeout(Duration::from_secs(10))
        .expect("plant-sim exits after SIGTERM");
    let mut out = String::new();
    if let Some(stdout) = sim.0.stdout.as_mut() {
        let _ = stdout.read_to_string(&mut out);
    }
    serde_json::from_str(out.lines().last().unwrap_or("{}")).expect("plant-sim's JSON report")
}

/// The log of `name`, for assertions and failure messages.
fn read_log(instance: &str, name: &str) -> String {
    std::fs::read_to_string(temp_path(instance, name)).unwrap_or_default()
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

/// A cut on `link`, SIGTERM once the blade is in the apple: the
/// controller lifts the blade on its braking trajectory and exits 0.
/// Returns plant-sim, still running.
fn sigterm_mid_cut(instance: &str, tag: &str, link: Link) -> Process {
    let (sim, mut ctl) = start_pair_on(instance, tag, link, &[]);
    let node = ipc::node(&format!("multi-process-test-{tag}")).expect("node");
    let req_pub = ipc::skill_request(&node, instance)
        .expect("service")
        .publisher_builder()
        .create()
        .expect("pub");
    // Over FCI too: plant-sim publishes the arm's state for watching.
    let state_sub = ipc::robot_state(&node, instance)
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
    let log = format!("{tag}-ctl.log");
    assert!(
        low,
        "the blade went down into the apple\n{}",
        read_log(instance, &log)
    );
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
    sim
}

#[test]
fn sigterm_mid_cut_lifts_the_blade_and_exits_cleanly() {
    let instance = unique_instance("sigterm");
    sigterm_mid_cut(&instance, "sigterm", Link::Iceoryx);
}

#[test]
fn sigterm_mid_cut_over_fci_lifts_the_blade_and_ends_the_robots_motion() {
    let instance = unique_instance("fcisigterm");
    let link = Link::Fci(robochop_hil::fci_robot::private_loopback_address());
    let sim = sigterm_mid_cut(&instance, "fcisigterm", link);
    // Well past the robot's missed-command limit: had the motion not been
    // ended, the robot would be in its communication reflex.
    std::thread::sleep(Duration::from_millis(700));
    let report = plant_report(sim);
    assert_eq!(report["final_mode"], "Idle", "{report}");
}

#[test]
fn a_cut_over_fci_reaches_the_board() {
    let instance = unique_instance("fcicut");
    let link = Link::Fci(robochop_hil::fci_robot::private_loopback_address());
    let (sim, mut ctl) = start_pair_on(&instance, "fcicut", link, &[]);
    let status = run_skill(
        &instance,
        SkillRequest::cut(1, [0.0, 0.0], 0.0, 0.0),
        Duration::from_secs(20),
    )
    .unwrap_or_else(|| {
        panic!(
            "the cut finished\n{}",
            read_log(&instance, "fcicut-ctl.log")
        )
    });
    assert_eq!(status.state(), Some(SkillState::Done), "{status:?}");
    assert!(status.board_reached(), "{status:?}");
    assert!(status.max_contact_force_n > 50.0, "{status:?}");
    ctl.signal(libc::SIGTERM);
    assert!(
        ctl.wait_timeout(Duration::from_secs(10))
            .is_some_and(|s| s.success())
    );
    let report = plant_report(sim);
    // The controller ended the motion on the robot: idle, no error.
    assert_eq!(report["final_mode"], "Idle", "{report}");
    assert!(
        report["commands_received"].as_u64() > Some(1000),
        "{report}"
    );
}

#[test]
fn lost_commands_over_fci_stop_the_arm_until_recovered() {
    let instance = unique_instance("fcilost");
    let link = Link::Fci(robochop_hil::fci_robot::private_loopback_address());
    // The robot's own rule: 20 missed commands.
    let (sim, ctl) = start_pair_on(
        &instance,
        "fcilost",
        link,
        &["--missed-commands-limit", "20"],
    );
    std::thread::sleep(Duration::from_millis(800));
    let node = ipc::node("multi-process-test-fci-lost").expect("node");
    let control = common::plant_control(&node, &instance);
    control
        .send_copy(PlantControl::new(PlantControlKind::IgnoreCommands, 40, 0.0))
        .expect("send");
    std::thread::sleep(Duration::from_millis(300));
    // The controller refuses to move the stopped arm, and says why.
    let status = run_skill(
        &instance,
        SkillRequest::cut(2, [0.0, 0.0], 0.0, 0.0),
        Duration::from_secs(10),
    )
    .expect("the skill ended");
    assert_eq!(status.state(), Some(SkillState::Failed), "{status:?}");
    drop(ctl);
    let log = read_log(&instance, "fcilost-ctl.log");
    assert!(log.contains("communication_constraints_violation"), "{log}");
    // A new controller refuses to start on the robot in error ...
    let mut refused = start_controller(&instance, "fcilost-ctl2.log", link, &[]);
    let code = refused
        .wait_timeout(Duration::from_secs(10))
        .and_then(|s| s.code());
    let log = read_log(&instance, "fcilost-ctl2.log");
    assert_eq!(code, Some(1), "{log}");
    assert!(
        log.contains("communication_constraints_violation") && log.contains("--recover"),
        "{log}"
    );
    // ... and with --recover clears it and cuts.
    let _ctl = start_controller(&instance, "fcilost-ctl3.log", link, &["--recover"]);
    let status = run_skill(
        &instance,
        SkillRequest::cut(3, [0.0, 0.0], 0.0, 0.0),
        Duration::from_secs(20),
    )
    .unwrap_or_else(|| panic!("the cut ended\n{}", read_log(&instance, "fcilost-ctl3.log")));
    assert_eq!(
        status.state(),
        Some(SkillState::Done),
        "{status:?}\n{}",
        read_log(&instance, "fcilost-ctl3.log")
    );
    drop(sim);
}

#[test]
fn a_robot_of_another_protocol_version_is_named() {
    let instance = unique_instance("fciversion");
    let link = Link::Fci(robochop_hil::fci_robot::private_loopback_address());
    let _sim = start_plant(&instance, "fciversion", link, &["--fci-version", "6"]);
    let mut ctl = start_controller(&instance, "fciversion-ctl.log", link, &[]);
    let code = ctl
        .wait_timeout(Duration::from_secs(10))
        .and_then(|s| s.code());
    let log = read_log(&instance, "fciversion-ctl.log");
    assert_eq!(code, Some(1), "{log}");
    assert!(
        log.contains("speaks FCI protocol version 6") && log.contains("version 5"),
        "{log}"
    );
}

#[test]
fn no_robot_at_the_address_is_a_clear_error_within_5_s() {
    let instance = unique_instance("fcinone");
    let address = robochop_hil::fci_robot::private_loopback_address();
    let t = Instant::now();
    let mut ctl = start_controller(&instance, "fcinone-ctl.log", Link::Fci(address), &[]);
    let code = ctl
        .wait_timeout(Duration::from_secs(10))
        .and_then(|s| s.code());
    let elapsed = t.elapsed();
    let log = read_log(&instance, "fcinone-ctl.log");
    assert_eq!(code, Some(1), "{log}");
    assert!(log.contains(&address.to_string()), "{log}");
    assert!(elapsed < Duration::from_secs(5), "took {elapsed:?}");
}
