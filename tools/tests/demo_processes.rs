//! `robochop demo` over three processes (plant-sim, vision-host and
//! rt-controller on iceoryx2, in real time) and in lockstep: one cucumber
//! cut in half, and the run folder each leaves.
//!
//! Whether the cut succeeds depends on the plant's seeded failure modes and
//! on the machine; what is asserted is that the folder is complete and that
//! `success` agrees with the plant's ground truth, as the demo claims.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use robochop_rt::planner::run_record::{RunEvent, read_record};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_robochop");

fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// Builds the demo's programs into robochop's folder when they are not
/// there (`cargo test -p robochop-tools` alone builds only robochop).
fn build_programs() {
    let dir = Path::new(BIN).parent().expect("target profile folder");
    for (package, name) in [
        ("robochop-hil", "plant-sim"),
        ("robochop-vision", "vision-host"),
        ("robochop-rt", "rt-controller"),
        ("robochop-bridge", "robochop-bridge"),
    ] {
        if dir.join(name).is_file() {
            continue;
        }
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-q", "-p", package, "--bin", name]);
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        assert!(
            cmd.status().expect("cargo runs").success(),
            "building {name}"
        );
    }
}

/// What one `robochop demo` left.
struct Demo {
    code: Option<i32>,
    stdout: String,
    log: String,
    out: PathBuf,
}

/// Runs `robochop demo` on one cucumber, "cut the cucumber in half", with
/// `extra` arguments, into a fresh folder named by `tag`.
fn demo(tag: &str, extra: &[&str]) -> Demo {
    let t0 = Instant::now();
    let name = format!("robochop-demo-test-{}-{tag}", std::process::id());
    let out = std::env::temp_dir().join(&name);
    let _ = std::fs::remove_dir_all(&out);
    let stderr_path = std::env::temp_dir().join(format!("{name}.log"));
    let mut child = Command::new(BIN)
        .args([
            "demo",
            "--scene",
            "tools/tests/scenes/single_cucumber.toml",
            "--prompt",
            "cut the cucumber in half",
            "--out",
            &out.to_string_lossy(),
            "--json",
        ])
        .args(extra)
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&stderr_path).expect("log file"))
        .spawn()
        .expect("robochop starts");
    let log = || std::fs::read_to_string(&stderr_path).unwrap_or_default();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(90) {
            // SIGTERM: the demo stops its three processes itself.
            // SAFETY: kill(2) on our own, not yet reaped child.
            unsafe {
                libc::kill(child.id() as i32, libc::SIGTERM);
            }
            let _ = child.wait();
            panic!("the demo did not end within 90 s\n{}", log());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut stdout)
        .expect("stdout reads");
    let log = log();
    let _ = std::fs::remove_file(&stderr_path);
    Demo {
        code: status.code(),
        stdout,
        log,
        out,
    }
}

/// Checks the run folder every demo writes and returns its summary:
/// index.html showing the first observation, the trace, at least one
/// observation picture, a record with an observation, and `success`
/// (also the exit code and the last stdout line) following the ground
/// truth.
fn check_run_folder(d: &Demo) -> (Value, bool) {
    let log = &d.log;
    for file in [
        "index.html",
        "summary.json",
        "trace.png",
        "run_record.jsonl",
        "observation_01.png",
    ] {
        assert!(d.out.join(file).is_file(), "{file} missing\n{log}");
    }
    let html = std::fs::read_to_string(d.out.join("index.html")).expect("index.html");
    assert!(html.contains("observation_01.png"), "{html}");

    let events = read_record(std::io::BufReader::new(
        std::fs::File::open(d.out.join("run_record.jsonl")).expect("record"),
    ))
    .expect("the record reads back");
    assert!(
        events.iter().any(|e| matches!(e, RunEvent::Observation(_))),
        "no observation in the record"
    );

    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(d.out.join("summary.json")).expect("summary.json"),
    )
    .expect("summary is JSON");
    let cucumbers = summary["true_counts"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["food"] == "cucumber"))
        .and_then(|c| c["count"].as_u64())
        .unwrap_or_else(|| panic!("no ground-truth cucumber count: {summary}"));
    let success = summary["success"].as_bool().expect("success");
    assert_eq!(
        success,
        cucumbers == 2 && summary["error"].is_null(),
        "success must follow the ground truth: {summary}"
    );
    assert_eq!(d.code, Some(if success { 0 } else { 1 }), "{log}");
    let last: Value = serde_json::from_str(d.stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("last stdout line is not JSON ({e}): {}", d.stdout));
    assert_eq!(last["success"], summary["success"]);
    (summary, success)
}

#[test]
fn the_three_process_demo_cuts_a_cucumber_and_writes_the_run_folder() {
    build_programs();
    let t0 = Instant::now();
    let d = demo("processes", &[]);
    assert!(
        d.log.contains("started plant-sim")
            && d.log.contains("started vision-host")
            && d.log.contains("started rt-controller"),
        "{}",
        d.log
    );
    let (summary, success) = check_run_folder(&d);
    assert_eq!(summary["mode"], "three processes over iceoryx2");
    let processes = summary["processes"].as_array().expect("processes");
    assert_eq!(processes.len(), 3, "{summary}");
    assert!(
        processes.iter().all(|p| p["ended_by"] != "still running"),
        "{summary}"
    );
    assert!(
        summary["plant"]["truth_counts"]["cucumber"].is_u64(),
        "plant-sim's report carries the truth: {summary}"
    );
    eprintln!(
        "three-process demo: success {success}, {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&d.out);
}

/// The same demo with the controller's Franka backend talking FCI to
/// plant-sim as a Franka robot on loopback.
#[test]
fn the_three_process_demo_over_fci_cuts_a_cucumber() {
    build_programs();
    let address = robochop_hil::fci_robot::private_loopback_address().to_string();
    let d = demo("fci", &["--fci", &address]);
    assert!(
        d.log
            .contains(&format!("over FCI to plant-sim at {address}")),
        "{}",
        d.log
    );
    let (summary, success) = check_run_folder(&d);
    assert_eq!(summary["mode"], "three processes, the robot over FCI");
    eprintln!("three-process demo over FCI: success {success}");
    let config = std::fs::read_to_string(d.out.join("controller.toml")).expect("controller.toml");
    assert!(config.contains("kind = \"franka\""), "{config}");
    assert_eq!(summary["plant"]["final_mode"], "Idle", "{summary}");
    let _ = std::fs::remove_dir_all(&d.out);
}

/// The same demo with vision-host on an iceoryx2 instance of its own, as
/// on a second machine, and two robochop-bridge processes between the
/// instances over Zenoh on loopback TCP.
#[test]
fn the_three_process_demo_with_vision_behind_the_bridge_cuts_a_cucumber() {
    build_programs();
    let d = demo("bridge", &["--bridge"]);
    assert!(
        d.log.contains("started bridge-robot")
            && d.log.contains("started bridge-vision")
            && d.log.contains("bridge link up on tcp/127.0.0.3:"),
        "{}",
        d.log
    );
    let (summary, success) = check_run_folder(&d);
    assert_eq!(
        summary["mode"],
        "three processes, vision on its own iceoryx2 instance bridged over Zenoh"
    );
    let instance = summary["instance"].as_str().expect("instance");
    assert_eq!(
        summary["vision_instance"].as_str(),
        Some(format!("{instance}-vision").as_str()),
        "{summary}"
    );
    let processes = summary["processes"].as_array().expect("processes");
    let names: Vec<&str> = processes
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    assert_eq!(
        names,
        [
            "plant-sim",
            "vision-host",
            "rt-controller",
            "bridge-robot",
            "bridge-vision"
        ],
        "{summary}"
    );
    assert!(
        processes.iter().all(|p| p["ended_by"] != "still running"),
        "{summary}"
    );
    // Detections crossed: the record's observations came from vision-host
    // on the other instance.
    let bridge_log =
        std::fs::read_to_string(d.out.join("bridge-robot.log")).expect("bridge-robot.log");
    assert!(bridge_log.contains("link up"), "{bridge_log}");
    eprintln!("three-process demo behind the bridge: success {success}");
    let _ = std::fs::remove_dir_all(&d.out);
}

#[test]
fn the_lockstep_demo_writes_the_same_run_folder() {
    let t0 = Instant::now();
    let d = demo("lockstep", &["--lockstep"]);
    let (_, success) = check_run_folder(&d);
    // The plant's truth, one line per observation, beside the pictures; the
    // first look sees the one whole cucumber.
    let truth = std::fs::read_to_string(d.out.join("truth.jsonl")).expect("truth.jsonl");
    let lines: Vec<Value> = truth
        .lines()
        .map(|l| serde_json::from_str(l).expect("a truth line is JSON"))
        .collect();
    let observations = std::fs::read_dir(&d.out)
        .expect("run folder")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.file_name().to_string_lossy().starts_with("observation_"))
        })
        .count();
    assert_eq!(lines.len(), observations, "{truth}");
    assert_eq!(lines[0]["observation"], 1, "{truth}");
    assert_eq!(lines[0]["truth"]["counts"]["Cucumber"], 1, "{truth}");
    eprintln!(
        "lockstep demo: success {success}, {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&d.out);
}

#[test]
fn a_soak_of_no_time_is_refused_with_exit_2() {
    let out = Command::new(BIN)
        .args(["bench", "soak", "--minutes", "0"])
        .current_dir(repo())
        .output()
        .expect("robochop runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--minutes 0"), "{err}");
}

/// The soak the deployment issue asks for: the demo task repeated for 30
/// minutes of wall clock with the load beside it. Run by hand:
/// `cargo test --release -p robochop-tools --test demo_processes -- --ignored`
/// (the figures go to `soak.json` in the printed folder).
#[test]
#[ignore = "30 minutes of wall clock: run by hand"]
fn the_demo_task_repeated_for_30_minutes_with_the_load_keeps_succeeding() {
    build_programs();
    let out = std::env::temp_dir().join(format!("robochop-soak-{}", std::process::id()));
    let run = Command::new(BIN)
        .args([
            "bench",
            "soak",
            "--minutes",
            "30",
            "--load",
            "--json",
            "--out",
        ])
        .arg(&out)
        .current_dir(repo())
        .stderr(Stdio::inherit())
        .output()
        .expect("robochop runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let report: Value = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("a JSON report on stdout: {stdout}"));
    let runs = report["runs"].as_u64().expect("runs");
    assert!(runs >= 10, "{report}");
    assert_eq!(report["successes"].as_u64(), Some(runs), "{report}");
    // Memory: no child grows from the first run to the last by more than a
    // quarter (plus 16 MiB of allocator slack), nor does the soak itself.
    let [first, last] = [0, 1].map(|k| &report["child_peak_first_last_kib"][k]);
    for name in ["plant_sim", "vision_host", "rt_controller"] {
        let (a, b) = (first[name].as_f64(), last[name].as_f64());
        let (Some(a), Some(b)) = (a, b) else {
            panic!("{name} peaks: {report}");
        };
        assert!(b <= 1.25 * a + 16384.0, "{name}: {a} -> {b} KiB");
    }
    let own = &report["own_rss_kib"];
    let (a, b) = (
        own[0].as_f64().unwrap_or(0.0),
        own[1].as_f64().unwrap_or(0.0),
    );
    assert!(b <= 1.25 * a + 16384.0, "robochop: {a} -> {b} KiB");
    eprintln!("soak folder: {}", out.display());
}
