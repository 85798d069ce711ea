//! End to end in lockstep: `robochop run --lockstep` with the real
//! controller, the plant and the shipped vision models; the plant's ground
//! truth judges each run (the loop never sees it).

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_robochop");

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scene(name: &str) -> PathBuf {
    let own = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(name);
    if own.exists() {
        own
    } else {
        repo().join("hil-tests/scenes").join(name)
    }
}

struct Run {
    code: i32,
    json: Option<Value>,
    stderr: String,
    record: Vec<Value>,
}

/// Runs one task; `tag` names the test so parallel tests keep apart.
fn run(tag: &str, scene_file: &str, prompt: &str, failures: &str, seed: u64) -> Run {
    run_with(tag, scene_file, prompt, failures, seed, None)
}

/// [`run`] with the chop loop's settings (`--loop-config`) from `loop_toml`.
fn run_with(
    tag: &str,
    scene_file: &str,
    prompt: &str,
    failures: &str,
    seed: u64,
    loop_toml: Option<&str>,
) -> Run {
    let dir = std::env::temp_dir().join(format!("robochop-e2e-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let record = dir.join(format!("{}-{seed}.jsonl", failures));
    let mut command = std::process::Command::new(BIN);
    command
        .current_dir(repo())
        .args(["run", "--lockstep", "--json", "--scene"])
        .arg(scene(scene_file))
        .args([
            "--prompt",
            prompt,
            "--failures",
            failures,
            "--seed",
            &seed.to_string(),
            "--record",
        ])
        .arg(&record);
    if let Some(text) = loop_toml {
        let path = dir.join("loop.toml");
        std::fs::write(&path, text).expect("loop config written");
        command.arg("--loop-config").arg(path);
    }
    let out: Output = command.output().expect("robochop runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = stdout
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok());
    let record_lines = read_record(&record);
    let _ = std::fs::remove_dir_all(&dir);
    Run {
        code: out.status.code().unwrap_or(-1),
        json,
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        record: record_lines,
    }
}

fn read_record(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .map(|t| {
            t.lines()
                .filter_map(|l| serde_json::from_str(l).ok())
                .collect()
        })
        .unwrap_or_default()
}

fn true_count(json: &Value, food: &str) -> u64 {
    json["true_counts"]
        .as_array()
        .and_then(|a| a.iter().find(|c| c["food"] == food))
        .and_then(|c| c["count"].as_u64())
        .unwrap_or(0)
}

fn actions(r: &Run, kind: &str) -> usize {
    r.record
        .iter()
        .filter(|e| e["event"] == "action" && e["kind"] == kind)
        .count()
}

fn notes(r: &Run, what: &str) -> usize {
    r.record
        .iter()
        .filter(|e| e["event"] == "note" && e.to_string().contains(what))
        .count()
}

fn expect_json(r: &Run) -> &Value {
    r.json
        .as_ref()
        .unwrap_or_else(|| panic!("no JSON result; stderr:\n{}", r.stderr))
}

#[test]
fn one_apple_into_four_even_pieces() {
    let r = run(
        "apple4",
        "single_apple.toml",
        "cut the apple into 4 even slices",
        "none",
        1,
    );
    let j = expect_json(&r);
    assert_eq!(j["success"], true, "{}\n{}", j, r.stderr);
    assert_eq!(true_count(j, "apple"), 4);
    assert_eq!(r.code, 0);
    assert!(actions(&r, "cut") >= 2, "4 pieces need at least 2 cuts");
}

#[test]
fn a_neighbour_in_the_blades_path_is_pushed_first() {
    let r = run(
        "push",
        "cucumber_between_apples.toml",
        "cut the cucumber in half",
        "none",
        1,
    );
    let j = expect_json(&r);
    assert_eq!(j["success"], true, "{}\n{}", j, r.stderr);
    assert!(
        actions(&r, "push") >= 1,
        "no push before the cut:\n{}",
        r.stderr
    );
    assert_eq!(true_count(j, "apple"), 2, "an apple was cut");
    let first_push = r
        .record
        .iter()
        .position(|e| e["event"] == "action" && e["kind"] == "push");
    let first_cut = r
        .record
        .iter()
        .position(|e| e["event"] == "action" && e["kind"] == "cut");
    assert!(first_push < first_cut, "the push comes before the cut");
}

#[test]
fn pieces_stuck_together_are_disturbed_apart() {
    // With the cut's sideways slide off (the paper's cut): the slide itself
    // often parts stuck halves, and this test is about the disturb.
    let r = run_with(
        "stuck",
        "single_apple.toml",
        "cut the apple in half",
        "stuck",
        3,
        Some("cut_sweep_m = 0.0\n"),
    );
    let j = expect_json(&r);
    assert!(actions(&r, "disturb") >= 1, "no disturb:\n{}", r.stderr);
    assert!(notes(&r, "stuck") >= 1);
    assert_eq!(j["success"], true, "{}\n{}", j, r.stderr);
    assert_eq!(true_count(j, "apple"), 2);
}

#[test]
fn a_bad_loop_config_names_the_file_and_the_field() {
    let r = run_with(
        "badloop",
        "single_apple.toml",
        "cut the apple in half",
        "none",
        1,
        Some("cut_sweep_m = 0.2\n"),
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("loop.toml"), "{}", r.stderr);
    assert!(r.stderr.contains("cut_sweep_m"), "{}", r.stderr);
    let r = run_with(
        "badloop2",
        "single_apple.toml",
        "cut the apple in half",
        "none",
        1,
        Some("cut_swep_m = 0.01\n"),
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("cut_swep_m"), "{}", r.stderr);
}

#[test]
fn a_cucumber_that_rolls_on_a_long_cut_is_noticed() {
    let r = run(
        "roll",
        "single_cucumber.toml",
        "cut the cucumber into 2 long pieces",
        "roll",
        5,
    );
    let j = expect_json(&r);
    assert!(
        notes(&r, "rolled_away") + notes(&r, "target_moved") >= 1,
        "the roll went unnoticed:\n{}",
        r.stderr
    );
    // Judged from the truth, never claimed: success means 2 pieces.
    assert_eq!(j["success"] == true, true_count(j, "cucumber") == 2, "{j}");
}

#[test]
fn a_goal_below_the_minimum_piece_size_is_unreachable_not_attempted() {
    let r = run(
        "minsize",
        "small_carrot_piece.toml",
        "cut the carrot into 3 pieces",
        "none",
        1,
    );
    let j = expect_json(&r);
    assert_eq!(j["success"], false);
    assert_eq!(r.code, 1);
    assert_eq!(actions(&r, "cut"), 0, "a refused cut was attempted");
    let outcome = &j["report"]["goals"][0]["outcome"];
    assert_eq!(outcome["outcome"], "unreachable", "{j}");
    assert!(r.stderr.contains("unreachable"), "{}", r.stderr);
}

#[test]
fn a_target_below_the_board_is_refused_before_anything_moves() {
    // The cluttered scene has two apple pieces already.
    let r = run(
        "below",
        "cluttered.toml",
        "cut the apple into 1 piece",
        "none",
        1,
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("already on the board"), "{}", r.stderr);
    assert_eq!(actions(&r, "cut") + actions(&r, "push"), 0);
}

#[test]
fn a_prompt_it_cannot_understand_is_bad_input() {
    let r = run(
        "badprompt",
        "single_apple.toml",
        "cut the banana in half",
        "none",
        1,
    );
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("banana"), "{}", r.stderr);
    assert!(r.record.is_empty(), "nothing ran");
}

#[test]
fn a_record_that_cannot_be_written_is_refused_before_the_run() {
    let t0 = std::time::Instant::now();
    let out = std::process::Command::new(BIN)
        .current_dir(repo())
        .args(["run", "--lockstep", "--scene"])
        .arg(scene("single_apple.toml"))
        .args(["--prompt", "cut the apple in half", "--record"])
        .arg(std::env::temp_dir().join("robochop-no-such-folder/deeper/record.jsonl"))
        .output()
        .expect("robochop runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("cannot create the record"), "{stderr}");
    // Refused before the models load and the run starts.
    assert!(t0.elapsed().as_secs_f64() < 10.0, "{:?}", t0.elapsed());
}

/// SIGINT in the middle of a run: the loop stops at the next action, the
/// record written so far stays, and its last event says why.
#[test]
fn an_interrupted_run_keeps_its_record_and_says_why() {
    let dir = std::env::temp_dir().join(format!("robochop-e2e-{}-sigint", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let record = dir.join("record.jsonl");
    let child = std::process::Command::new(BIN)
        .current_dir(repo())
        .args(["run", "--lockstep", "--failures", "none", "--scene"])
        .arg(scene("single_apple.toml"))
        .args(["--prompt", "cut the apple into 4 even slices", "--record"])
        .arg(&record)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("robochop runs");
    // Interrupt once the first action is on record.
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&record).is_ok_and(|t| t.contains(r#""event":"action""#)) {
        assert!(t0.elapsed().as_secs() < 120, "no action recorded in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: kill(2) on our own child's pid with a valid signal number.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let out = child.wait_with_output().expect("robochop ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let events = read_record(&record);
    let _ = std::fs::remove_dir_all(&dir);
    let last = events.last().expect("a record");
    assert_eq!(last["event"], "aborted", "{last}");
    assert!(
        last["error"]
            .as_str()
            .is_some_and(|e| e.contains("interrupted")),
        "{last}"
    );
    assert!(stderr.contains("interrupted"), "{stderr}");
}
