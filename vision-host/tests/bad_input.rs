//! The vision-host binary from the outside: bad input is refused at once,
//! before any model loads, with exit code 2 and one line naming what is
//! wrong.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_vision-host");

/// Refusing input loads nothing, so it takes well under a second; the
/// models alone take longer than this, and 100000 threads never finish.
const PROMPT: Duration = Duration::from_secs(5);

/// What a run said and how it ended.
struct Outcome {
    code: Option<i32>,
    stderr: String,
    took: Duration,
}

/// Runs `vision-host` with `args`, killing it if it is not done in twice
/// [`PROMPT`] (so a hang fails the test instead of stalling it).
fn vision_host(args: &[&str]) -> Outcome {
    let start = Instant::now();
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vision-host starts");
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > 2 * PROMPT {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    Outcome {
        code: out.status.code(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        took: start.elapsed(),
    }
}

/// Asserts exit code 2, promptly, with one error line holding every `needle`.
fn assert_refused(o: &Outcome, needles: &[&str]) {
    assert!(o.took < PROMPT, "took {:?}; stderr:\n{}", o.took, o.stderr);
    assert_eq!(o.code, Some(2), "stderr:\n{}", o.stderr);
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line, got:\n{}", o.stderr);
    assert!(lines[0].starts_with("vision-host: error: "), "{}", lines[0]);
    for n in needles {
        assert!(lines[0].contains(n), "no {n:?} in: {}", lines[0]);
    }
}

fn temp_file(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!(
        "robochop-vision-bad-input-{}-{name}",
        std::process::id()
    ));
    std::fs::write(&p, text).expect("write temp file");
    p
}

#[test]
fn a_bad_instance_is_refused_naming_the_option() {
    let o = vision_host(&["run", "--instance", "no spaces/allowed"]);
    assert_refused(&o, &["--instance", "no spaces/allowed", "1-64 characters"]);
}

#[test]
fn too_many_threads_are_refused_naming_field_value_and_range() {
    let config = temp_file("threads.toml", "[runtime]\nintra_threads = 100000\n");
    let path = config.display().to_string();
    let o = vision_host(&["run", "--config", &path]);
    let _ = std::fs::remove_file(&config);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_refused(
        &o,
        &[
            &path,
            "line 2",
            "runtime.intra_threads = 100000",
            &format!("0 (ONNX Runtime's choice) to {cores}"),
        ],
    );
}

#[test]
fn a_missing_cell_file_is_bad_input() {
    let o = vision_host(&["run", "--cell", "/no/such/cell.toml"]);
    assert_refused(&o, &["/no/such/cell.toml"]);
}

#[test]
fn a_missing_model_is_named_by_its_field_before_any_model_loads() {
    let config = temp_file(
        "model.toml",
        "[models]\ndecoder = \"/no/such/decoder.onnx\"\n",
    );
    let o = vision_host(&["run", "--config", &config.display().to_string()]);
    let _ = std::fs::remove_file(&config);
    assert_refused(&o, &["models.decoder", "/no/such/decoder.onnx"]);
}
