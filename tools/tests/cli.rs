//! The `robochop` command from the outside: doctor, bench ipc/plant/loop
//! output shapes, and bad inputs. No timing is asserted: the figures depend
//! on the machine; only their shape and sanity are.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_robochop");

/// A fresh folder for one test's bench output (bench writes under
/// `$CARGO_TARGET_DIR/bench`, so the real target/bench is left alone).
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robochop-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn robochop(args: &[&str], target: &Path) -> Output {
    Command::new(BIN)
        .args(args)
        .env("CARGO_TARGET_DIR", target)
        // Run from the workspace root, as people do (models/, .venv).
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("robochop runs")
}

/// The last line of stdout, parsed as JSON.
fn last_json(out: &Output) -> Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_else(|| {
        panic!(
            "no stdout; stderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {line}"))
}

/// `out` exited 0; else its stderr says why.
fn assert_succeeded(out: &Output) {
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn assert_percentiles(v: &Value, what: &str) {
    for key in ["p50_us", "p99_us", "p999_us", "max_us"] {
        let x = v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{what}.{key} missing in {v}"));
        assert!(x.is_finite() && x > 0.0, "{what}.{key} = {x}");
    }
    let (p50, p99, p999, max) = (
        v["p50_us"].as_f64().unwrap_or(0.0),
        v["p99_us"].as_f64().unwrap_or(0.0),
        v["p999_us"].as_f64().unwrap_or(0.0),
        v["max_us"].as_f64().unwrap_or(0.0),
    );
    assert!(p50 <= p99 && p99 <= p999 && p999 <= max, "{what}: {v}");
}

#[test]
fn doctor_json_lists_every_check_with_a_known_status() {
    let dir = temp_dir("doctor");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../hil-tests/scenes/cluttered.toml"
    );
    let out = robochop(&["doctor", "--json", "--scene", scene], &dir);
    // Development machines and CI are not real-time workstations: a fail
    // (exit 1) is an honest answer; bad input (2) or a crash is not.
    let code = out.status.code();
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}");
    let checks = last_json(&out);
    let checks = checks.as_array().expect("a JSON list");
    let names: Vec<&str> = checks.iter().filter_map(|c| c["name"].as_str()).collect();
    for want in [
        "preempt-rt",
        "rtprio-limit",
        "memlock-limit",
        "cpu-governor",
        "isolated-cpus",
        "dev-shm",
        "iceoryx2-stale",
        "iceoryx2-abandoned",
        "onnx-runtime",
        "models",
        "config-files",
        "robot-address",
    ] {
        assert!(names.contains(&want), "no {want} check in {names:?}");
    }
    let mut failed = false;
    for c in checks {
        let status = c["status"].as_str().expect("status");
        assert!(matches!(status, "pass" | "warn" | "fail"), "{c}");
        assert!(!c["detail"].as_str().unwrap_or("").is_empty(), "{c}");
        failed |= status == "fail";
    }
    assert_eq!(
        code == Some(1),
        failed,
        "exit code must say whether a check failed"
    );
    // The given scene was parsed and found valid.
    let config = checks
        .iter()
        .find(|c| c["name"] == "config-files")
        .expect("config check");
    assert_eq!(config["status"], "pass", "{config}");
    // Human lines go to stderr, one per check.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr
            .lines()
            .filter(|l| l.starts_with("pass") || l.starts_with("warn") || l.starts_with("fail"))
            .count()
            >= checks.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn doctor_fails_on_an_invalid_config_file() {
    let dir = temp_dir("doctor-bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[realtime]\npriority = 400\n").expect("write");
    let bad = bad.to_string_lossy().into_owned();
    let out = robochop(&["doctor", "--json", "--config", &bad], &dir);
    assert_eq!(out.status.code(), Some(1));
    let checks = last_json(&out);
    let config = checks
        .as_array()
        .and_then(|a| a.iter().find(|c| c["name"] == "config-files"))
        .expect("config check")
        .clone();
    assert_eq!(config["status"], "fail", "{config}");
    assert!(
        config["detail"].as_str().unwrap_or("").contains("bad.toml"),
        "{config}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A Franka backend whose address nothing answers at: the robot check
/// fails naming the address (nothing listens on the port taken here).
#[test]
fn doctor_fails_when_the_configured_robot_does_not_answer() {
    let dir = temp_dir("doctor-robot");
    let address = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port");
    let config = dir.join("franka.toml");
    std::fs::write(
        &config,
        format!("[backend]\nkind = \"franka\"\naddress = \"{address}\"\n"),
    )
    .expect("write");
    let config = config.to_string_lossy().into_owned();
    let out = robochop(&["doctor", "--json", "--config", &config], &dir);
    assert_eq!(out.status.code(), Some(1));
    let checks = last_json(&out);
    let robot = checks
        .as_array()
        .and_then(|a| a.iter().find(|c| c["name"] == "robot-address"))
        .expect("robot check")
        .clone();
    assert_eq!(robot["status"], "fail", "{robot}");
    assert!(
        robot["detail"]
            .as_str()
            .unwrap_or("")
            .contains(&address.to_string()),
        "{robot}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `bench fci`: the round trip of every phase, in the JSON shape
/// (`fci.round_trip_us.p50`, ...), written to `bench/fci.json` too.
#[test]
fn bench_fci_reports_the_round_trip_of_both_links() {
    let dir = temp_dir("fci");
    let out = robochop(&["bench", "fci", "--seconds", "1", "--json"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = last_json(&out);
    for phase in [
        "fci",
        "fci_busy_poll",
        "iceoryx2",
        "fci_link_only",
        "fci_link_only_busy_poll",
        "iceoryx2_link_only",
        "udp_floor",
    ] {
        let rt = &report[phase]["round_trip_us"];
        let p: Vec<f64> = ["p50", "p99", "p999", "max"]
            .iter()
            .map(|k| {
                rt[k]
                    .as_f64()
                    .unwrap_or_else(|| panic!("{phase}.{k} in {report}"))
            })
            .collect();
        assert!(
            p[0] > 0.0 && p.windows(2).all(|w| w[0] <= w[1]),
            "{phase}: {rt}"
        );
        assert!(
            report[phase]["states"].as_u64() > Some(100),
            "{phase}: {report}"
        );
    }
    assert!(report["fci"]["controller_compute_us"]["p50"].as_f64() > Some(0.0));
    assert!(dir.join("bench/fci.json").is_file());
    assert!(dir.join("bench/fci.png").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `bench bridge`: both paths, both messages, in the JSON shape
/// (`bridge.detections.p50_us`, ...), written to `bench/bridge.json` too.
#[test]
fn bench_bridge_reports_both_paths() {
    let dir = temp_dir("bridge");
    let out = robochop(&["bench", "bridge", "--seconds", "1", "--json"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = last_json(&out);
    for path in ["bridge", "iceoryx2"] {
        for message in ["detections", "frame"] {
            let w = &report[path][message];
            let p: Vec<f64> = ["p50_us", "p99_us", "max_us"]
                .iter()
                .map(|k| {
                    w[k].as_f64()
                        .unwrap_or_else(|| panic!("{path}.{message}.{k} in {report}"))
                })
                .collect();
            assert!(
                p[0] > 0.0 && p.windows(2).all(|x| x[0] <= x[1]),
                "{path}.{message}: {w}"
            );
            let (sent, received) = (w["sent"].as_u64(), w["received"].as_u64());
            assert!(
                received > Some(10) && received <= sent,
                "{path}.{message}: {w}"
            );
        }
    }
    assert_eq!(report["counters"]["invalid"], 0, "{report}");
    assert!(dir.join("bench/bridge.json").is_file());
    assert!(dir.join("bench/bridge.png").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The `bridge` check of `doctor --bridge INSTANCE`.
fn doctor_bridge_check(instance: &str, dir: &Path) -> Value {
    let out = robochop(&["doctor", "--json", "--bridge", instance], dir);
    let checks = last_json(&out);
    checks
        .as_array()
        .and_then(|a| a.iter().find(|c| c["name"] == "bridge"))
        .unwrap_or_else(|| panic!("no bridge check: {checks}"))
        .clone()
}

/// `doctor --bridge`: fails with no bridge on the instance, fails while the
/// bridge there has no peer, passes once the other side has connected.
#[test]
fn doctor_checks_a_running_bridge() {
    use robochop_bridge::{BridgeConfig, BridgeThread, Endpoint};
    use robochop_shared::messages::BridgeSide;
    let dir = temp_dir("doctor-bridge");
    let robot = format!("doctor-bridge-{}-robot", std::process::id());
    let vision = format!("doctor-bridge-{}-vision", std::process::id());
    let none = doctor_bridge_check(&robot, &dir);
    assert_eq!(none["status"], "fail", "{none}");
    assert!(
        none["detail"]
            .as_str()
            .is_some_and(|d| d.contains("no robochop-bridge")),
        "{none}"
    );

    let endpoint = Endpoint::free_loopback().expect("a free port");
    let config = |side, instance: &str| BridgeConfig {
        side,
        instance: instance.to_string(),
        endpoint,
        lease: std::time::Duration::from_millis(500),
    };
    let _robot_bridge = BridgeThread::start(config(BridgeSide::Robot, &robot)).expect("robot side");
    let down = doctor_bridge_check(&robot, &dir);
    assert_eq!(down["status"], "fail", "{down}");
    assert!(
        down["detail"]
            .as_str()
            .is_some_and(|d| d.contains("link is down") && d.contains("robot side")),
        "{down}"
    );

    let _vision_bridge =
        BridgeThread::start(config(BridgeSide::Vision, &vision)).expect("vision side");
    // The link comes up within a few reconnect periods.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let up = doctor_bridge_check(&robot, &dir);
        if up["status"] == "pass" {
            assert!(
                up["detail"].as_str().is_some_and(|d| d.contains("link up")),
                "{up}"
            );
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the link was not reported up: {up}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `robochop detect` reads a JPEG as it reads a PNG (the held-out render,
/// re-encoded), and refuses a file that is not an image, naming it.
#[test]
fn detect_reads_jpeg_and_names_a_file_it_cannot_read() {
    let dir = temp_dir("detect");
    let png = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../vision-host/tests/data/heldout_s9001_000006.png"
    );
    let jpeg = dir.join("frame.jpg");
    image::open(png)
        .expect("the held-out render")
        .to_rgb8()
        .save_with_format(&jpeg, image::ImageFormat::Jpeg)
        .expect("write JPEG");
    let objects = |path: &str| -> usize {
        let out = robochop(&["detect", path, "--mode", "fast", "--json"], &dir);
        assert!(
            out.status.success(),
            "{path}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        last_json(&out)["objects"].as_array().map_or(0, Vec::len)
    };
    let from_png = objects(png);
    let from_jpeg = objects(&jpeg.to_string_lossy());
    assert!(from_png >= 3, "the render's objects: {from_png}");
    assert!(
        from_jpeg.abs_diff(from_png) <= 1,
        "JPEG {from_jpeg} objects against PNG {from_png}"
    );

    let junk = dir.join("notes.jpg");
    std::fs::write(&junk, b"not a picture").expect("write");
    let out = robochop(&["detect", &junk.to_string_lossy()], &dir);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("notes.jpg"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_ipc_reports_every_transport() {
    let dir = temp_dir("ipc");
    let out = robochop(&["bench", "ipc", "--samples", "200", "--json"], &dir);
    assert!(
        out.status.success(),
        "exit {:?}; stderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    let r = last_json(&out);
    for (transport, messages) in [
        ("iceoryx2", ["detections", "frame"]),
        ("iceoryx2_event", ["detections", "frame"]),
        ("udp", ["detections", "frame"]),
        ("unix_socket", ["detections", "frame"]),
    ] {
        for m in messages {
            assert_percentiles(&r[transport][m], &format!("{transport}.{m}"));
            assert!(r[transport][m]["count"].as_u64().unwrap_or(0) > 0);
        }
    }
    let sizes = r["iceoryx2"]["frame_sizes"]
        .as_array()
        .expect("frame sizes");
    assert_eq!(sizes.len(), 3);
    for s in sizes {
        assert_percentiles(s, "iceoryx2.frame_sizes[]");
    }
    assert!(
        r["goals"]["udp_over_iceoryx2_detections_p50"]
            .as_f64()
            .is_some_and(f64::is_finite)
    );
    // The same document went to the file, beside a PNG.
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("bench/ipc.json")).expect("ipc.json written"),
    )
    .expect("ipc.json is JSON");
    assert_eq!(file["iceoryx2"]["detections"], r["iceoryx2"]["detections"]);
    let png = std::fs::read(dir.join("bench/ipc.png")).expect("ipc.png written");
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_plant_reports_real_time_factors_and_fps() {
    let dir = temp_dir("plant");
    let out = robochop(&["bench", "plant", "--seconds", "0.3", "--json"], &dir);
    assert!(
        out.status.success(),
        "stderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = last_json(&out);
    assert_eq!(r["objects"], 10);
    for phase in ["holding", "moving"] {
        for key in ["plant_real_time_factor", "lockstep_real_time_factor"] {
            let x = r[phase][key].as_f64().unwrap_or(-1.0);
            assert!(x.is_finite() && x > 0.0, "{phase}.{key} = {x}");
        }
        assert!(r[phase]["cycles"].as_u64().unwrap_or(0) > 0);
    }
    assert_eq!(r["render"]["width"], 640);
    assert_eq!(r["render"]["height"], 480);
    assert!(r["render"]["fps"].as_f64().is_some_and(|f| f > 0.0));
    assert!(dir.join("bench/plant.json").is_file());
    assert!(dir.join("bench/plant.png").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_loop_keeps_its_json_shape_and_draws_a_plot() {
    let dir = temp_dir("loop");
    let out = robochop(&["bench", "loop", "--seconds", "0.2", "--json"], &dir);
    assert!(
        out.status.success(),
        "stderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = last_json(&out);
    for key in ["rate_hz", "seconds", "cycles", "overruns"] {
        assert!(r[key].is_number(), "{key} in {r}");
    }
    for group in ["wakeup_latency_us", "compute_us"] {
        for key in ["p50", "p99", "p999", "max"] {
            assert!(r[group][key].is_number(), "{group}.{key} in {r}");
        }
    }
    let png = std::fs::read(dir.join("bench/loop_idle.png")).expect("loop_idle.png written");
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

fn assert_bad_input(args: &[&str], needle: &str) {
    let dir = temp_dir("bad");
    let out = robochop(args, &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: stderr {stderr}");
    assert!(stderr.contains(needle), "{args:?}: stderr {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_inputs_exit_2_with_a_clear_message() {
    assert_bad_input(&["bench", "loop", "--seconds", "-1"], "--seconds -1");
    assert_bad_input(&["bench", "loop", "--seconds", "nan"], "--seconds NaN");
    assert_bad_input(&["bench", "plant", "--seconds", "0"], "--seconds 0");
    assert_bad_input(&["bench", "ipc", "--samples", "0"], "--samples");
    assert_bad_input(
        &["bench", "ipc", "--samples", "5", "--seconds", "1"],
        "cannot be used with",
    );
    assert_bad_input(
        &["render", "--scene", "missing.toml", "--out", "x.png"],
        "missing.toml",
    );
    assert_bad_input(&["frobnicate"], "unrecognized subcommand");
}

#[test]
fn bench_vision_real_names_what_is_wrong_with_the_set() {
    let dir = temp_dir("vision-real");
    let set = dir.join("set");
    std::fs::create_dir_all(set.join("test/images")).expect("a folder");
    let set_arg = set.to_string_lossy().to_string();
    let refused = |extra: &[&str], needle: &str| {
        let mut args = vec!["bench", "vision-real", "--dataset", &set_arg];
        args.extend(extra);
        assert_bad_input(&args, needle);
    };
    refused(&[], "data.yaml");
    std::fs::write(set.join("data.yaml"), "nc: 2\nnames: ['Apple', 'Lime']\n").expect("written");
    refused(&["--target", "Kiwi"], "Apple, Lime");
    refused(&["--target", "Lime"], "the detector knows");
    refused(&["--split", "valid"], "valid");
    refused(&[], "no images");
    refused(&["--max-images", "0"], "--max-images");
    refused(&["--max-false-per-image=-1"], "--max-false-per-image");
    // Detections under the configured score are never seen.
    refused(&["--thresholds", "0.4,0.1"], "conf_threshold");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_vision_real_measures_a_set_the_dataset_command_wrote() {
    // Renders stand in for photographs: the set's own labels and
    // layout (a flow map of names, images/val) as the dataset command
    // writes them, and the shipped models, which know these scenes.
    let dir = temp_dir("vision-real-renders");
    let set = dir.join("set");
    let set_arg = set.to_string_lossy().to_string();
    let masks_dir = dir.join("masks");
    let masks_arg = masks_dir.to_string_lossy().to_string();
    let out = robochop(
        &[
            "dataset",
            "--out",
            &set_arg,
            "--count",
            "3",
            "--seed",
            "5",
            "--val-fraction",
            "1.0",
        ],
        &dir,
    );
    assert_succeeded(&out);
    let out = robochop(
        &[
            "bench",
            "vision-real",
            "--dataset",
            &set_arg,
            "--split",
            "val",
            "--target",
            "apple",
            "--masks-dir",
            &masks_arg,
            "--json",
        ],
        &dir,
    );
    assert_succeeded(&out);
    let v = last_json(&out);
    let boxes = v["target_boxes"].as_u64().expect("boxes");
    assert!(boxes > 0, "{v}");
    let ap50 = v["target_ap50"].as_f64().expect("AP50");
    assert!(ap50 > 0.9, "{v}");
    // Ranking every detection can only add recall.
    assert!(
        v["target_ap50_ranked"].as_f64().expect("ranked AP50") >= ap50 - 1e-9,
        "{v}"
    );
    let masks = &v["segmenter_mask_extent"];
    assert_eq!(masks["masks"].as_u64(), Some(boxes), "{v}");
    assert!(masks["box_iou_mean"].as_f64().expect("IoU") > 0.85, "{v}");
    // A picture of each photo with a target.
    let drawn = std::fs::read_dir(&masks_dir)
        .expect("the masks folder")
        .count();
    assert_eq!(
        drawn as u64,
        v["images_with_target"].as_u64().expect("images"),
        "{v}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn parse_prints_goals_as_json_and_rejects_unknown_foods() {
    let dir = temp_dir("parse");
    let out = robochop(&["parse", "cut", "the", "apple", "in", "half"], &dir);
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = last_json(&out);
    assert_eq!(
        v,
        serde_json::json!({"goals": [{"food": "apple", "pieces": 2, "style": "even"}]})
    );
    let _ = std::fs::remove_dir_all(&dir);
    assert_bad_input(&["parse", "cut", "the", "banana"], "'banana' is not a food");
}
