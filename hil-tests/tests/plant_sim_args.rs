//! plant-sim refuses bad input before anything runs (issue 14): one line
//! `plant-sim: error: ...` naming the option or file, exit code 2, and at
//! once (`--seconds nan` used to run forever).

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use robochop_shared::instance_owner::{self, Role};

/// Long enough for a cold start on a loaded machine; a refusal takes
/// milliseconds, a run that does not stop takes forever.
const PATIENCE: Duration = Duration::from_secs(20);

/// Runs plant-sim with `args` (and a fresh instance name unless `args`
/// gives one); kills it and fails if it is still running after
/// [`PATIENCE`].
fn plant_sim(args: &[&str]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_plant-sim"));
    if !args.contains(&"--instance") {
        let instance = format!("args{}_{}", std::process::id(), next_suffix());
        command.args(["--instance", &instance]);
    }
    let mut child = command
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("plant-sim starts");
    let start = Instant::now();
    while child.try_wait().expect("waits").is_none() {
        if start.elapsed() > PATIENCE {
            let _ = child.kill();
            let _ = child.wait();
            panic!("plant-sim {args:?} still running after {PATIENCE:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// Distinct per call within one test process.
fn next_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// A file under the test's scratch folder with `text` in it.
fn scratch(name: &str, text: &str) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("plant_sim_args_{}_{name}", std::process::id()));
    std::fs::write(&path, text).expect("writes");
    path
}

/// Exit code 2 and one stderr line that starts `plant-sim: error:` and
/// holds every needle; returns the line.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let out = plant_sim(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: one line, got:\n{stderr}");
    let line = lines[0];
    assert!(line.starts_with("plant-sim: error: "), "{args:?}: {line}");
    for n in needles {
        assert!(line.contains(n), "{args:?}: `{line}` should mention `{n}`");
    }
    line.to_string()
}

#[test]
fn bad_options_are_refused_at_once_naming_the_option() {
    let cases: [(&[&str], &[&str]); 12] = [
        (&["--seconds", "nan"], &["--seconds", "nan", "above 0"]),
        (&["--seconds", "inf"], &["--seconds", "inf"]),
        (&["--seconds", "0"], &["--seconds", "above 0"]),
        (&["--seconds", "-1"], &["--seconds", "-1"]),
        (&["--fps", "nan"], &["--fps", "nan", "0", "240"]),
        (&["--fps", "-1"], &["--fps", "-1", "240"]),
        (&["--fps", "1000"], &["--fps", "1000", "240"]),
        (&["--fps", "inf"], &["--fps", "inf"]),
        (
            &["--missed-commands-limit", "0"],
            &["--missed-commands-limit", "'0'", "from 1"],
        ),
        (&["--instance", "bad/name"], &["--instance", "bad/name"]),
        (&["--bogus"], &["--bogus"]),
        (&["--seconds"], &["--seconds"]),
    ];
    for (args, needles) in cases {
        refused(args, needles);
    }
}

#[test]
fn bad_files_are_refused_naming_the_file_once() {
    let dir = env!("CARGO_TARGET_TMPDIR");
    let missing = format!("{dir}/no_such_scene.toml");
    let line = refused(&["--scene", &missing], &["cannot read scene file"]);
    assert_eq!(line.matches(&missing).count(), 1, "{line}");

    let yaw = scratch(
        "yaw.toml",
        "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\ny_m = 0.0\nyaw_deg = 1e100\n",
    );
    let yaw = yaw.to_string_lossy().into_owned();
    let line = refused(
        &["--scene", &yaw],
        &["line 6", "yaw_deg", "1e100", "-360 to 360"],
    );
    assert_eq!(line.matches(&yaw).count(), 1, "{line}");

    let stacked = scratch(
        "stacked.toml",
        "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\ny_m = 0.0\n\n\
         [[object]]\nfood = \"cucumber\"\nfraction = 1.0\nx_m = 0.01\ny_m = 0.0\n",
    );
    refused(
        &["--scene", &stacked.to_string_lossy()],
        &["object[1] (cucumber)", "object[0] (apple)", "mm"],
    );

    let config = scratch("config.toml", "arm = 3\n");
    let config = config.to_string_lossy().into_owned();
    let line = refused(&["--config", &config], &["plant config", "line 1"]);
    assert_eq!(line.matches(&config).count(), 1, "{line}");
    refused(
        &["--config", &format!("{dir}/no_such_config.toml")],
        &["cannot read plant config"],
    );
    for (name, text, needles) in [
        (
            "gravity.toml",
            "[world]\ngravity_m_s2 = nan\n",
            ["line 2", "world.gravity_m_s2"],
        ),
        (
            "substeps.toml",
            "[arm]\nsubsteps = 0\n",
            ["line 2", "arm.substeps"],
        ),
        (
            "friction.toml",
            "[world]\nfriction_mu = -5.0\n",
            ["line 2", "world.friction_mu"],
        ),
    ] {
        let bad = scratch(name, text);
        refused(&["--config", &bad.to_string_lossy()], &needles);
    }

    let cell = scratch("cell.toml", "[board]\ninner_length_x_m = -1\n");
    refused(
        &["--cell", &cell.to_string_lossy()],
        &["cell file", "line 2", "inner_length_x_m"],
    );
}

#[test]
fn a_scene_is_checked_against_the_cells_board() {
    // The cluttered scene has an apple at y = 0.12 m; a 20 cm board's walls
    // are at 0.1 m.
    let cell = scratch(
        "small_cell.toml",
        "[board]\ninner_length_x_m = 0.2\ninner_width_y_m = 0.2\n",
    );
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cluttered.toml");
    refused(
        &["--cell", &cell.to_string_lossy(), "--scene", scene],
        &["cluttered.toml", "line ", "-0.1 to 0.1 m"],
    );
}

#[test]
fn good_options_still_run() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/single_apple.toml");
    let out = plant_sim(&[
        "--scene",
        scene,
        "--seconds",
        "0.05",
        "--fps",
        "0",
        "--missed-commands-limit",
        "1",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Two plant-sims on one instance would both publish robot state (a task
/// once "succeeded" with 0 cuts so): the second is refused naming the
/// first, and the role is free again once the first has gone.
#[test]
fn a_second_plant_sim_on_an_instance_is_refused_naming_the_first() {
    let instance = format!("owner{}_{}", std::process::id(), next_suffix());
    let mut first = Command::new(env!("CARGO_BIN_EXE_plant-sim"))
        .args(["--instance", &instance, "--fps", "0", "--seconds", "20"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("plant-sim starts");
    // Wait until the first holds the role (its pid in the lock file), so
    // the second cannot win the race and send the first away instead.
    let lock = instance_owner::lock_path(&instance, Role::Robot);
    let holder = format!("plant-sim, pid {}", first.id());
    let start = Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |t| t != holder) {
        assert!(
            start.elapsed() < PATIENCE,
            "the first plant-sim never claimed the robot role"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = plant_sim(&["--instance", &instance, "--fps", "0", "--seconds", "1"]);
    let line = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{line}");
    let _ = first.kill();
    let _ = first.wait();
    assert!(
        line.contains("already has a robot") && line.contains(&holder),
        "{line}"
    );
    let out = plant_sim(&["--instance", &instance, "--fps", "0", "--seconds", "0.2"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "after the first died: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
