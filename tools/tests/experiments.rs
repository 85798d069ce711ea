//! `robochop experiments --suite single-chop` and `--suite single-piece`,
//! kept small (one food, a trial or two): the JSON's shape, the files it
//! writes, that every cell's success counts follow from its trials'
//! ground-truth fields, and that every failed trial has a class.

use std::path::PathBuf;

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_robochop");

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `suite` on apples with `trials` and `seed`, writing to `out`, with
/// `extra` arguments; the printed JSON, and stdout and stderr.
fn experiments(
    suite: &str,
    trials: u32,
    out: &std::path::Path,
    seed: u64,
    extra: &[&str],
) -> (Value, String, String) {
    let o = std::process::Command::new(BIN)
        .current_dir(repo())
        .args([
            "experiments",
            "--suite",
            suite,
            "--trials",
            &trials.to_string(),
            "--foods",
            "apple",
            "--json",
            "--seed",
            &seed.to_string(),
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .expect("robochop runs");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "exit {:?}: {stderr}", o.status.code());
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let last = stdout.lines().last().expect("a JSON line");
    let json = serde_json::from_str(last).expect("the last line is JSON");
    (json, stdout, stderr)
}

fn run(out: &std::path::Path, seed: u64) -> Value {
    let (json, stdout, stderr) = experiments("single-chop", 1, out, seed, &[]);
    assert!(
        stderr.contains("single-chop apple"),
        "per-trial lines on stderr: {stderr}"
    );
    assert!(
        stdout.contains("| apple | even |"),
        "markdown table: {stdout}"
    );
    json
}

/// Every failed trial has a class, every success none, and the tally adds
/// them up.
fn check_failure_classes(j: &Value, stdout: &str) {
    let trials = j["trials"].as_array().expect("trials");
    let mut failed = 0;
    for t in trials {
        if t["success"] == true {
            assert!(t["failure"].is_null(), "{t}");
        } else {
            failed += 1;
            assert!(t["failure"].is_string(), "{t}");
        }
    }
    let tally = &j["failure_classes"];
    assert_eq!(u(&tally["trials"]), trials.len() as u64);
    let classed: u64 = tally["by_class"]
        .as_object()
        .expect("by class")
        .values()
        .map(u)
        .sum();
    assert_eq!(classed, failed);
    assert!(stdout.contains("### Failures by class"), "{stdout}");
}

fn u(v: &Value) -> u64 {
    v.as_u64().expect("a count")
}

#[test]
fn single_chop_json_matches_its_trials() {
    let out = std::env::temp_dir().join(format!("robochop-experiments-{}", std::process::id()));
    let j = run(&out, 3);
    let stdout = std::fs::read_to_string(out.join("single-chop.md")).expect("markdown file");
    check_failure_classes(&j, &stdout);
    assert_eq!(j["suite"], "single-chop");
    assert_eq!(j["seed"], 3);
    assert_eq!(j["failures"], "all");
    assert!(j["failure_modes"]["stuck_probability"].is_number());
    assert_eq!(j["trials_per_cell"], 1);
    assert!(j["pieces_redrawn"].is_u64());
    let cells = j["cells"].as_array().expect("cells");
    let trials = j["trials"].as_array().expect("trials");
    assert_eq!(cells.len(), 2, "apple x {{even, long}}");
    assert_eq!(trials.len(), 2);
    for c in cells {
        assert_eq!(c["food"], "apple");
        assert!(c["paper_rate"].is_number());
        let mine: Vec<&Value> = trials
            .iter()
            .filter(|t| t["food"] == c["food"] && t["style"] == c["style"])
            .collect();
        assert_eq!(u(&c["ours"]["judged"]), mine.len() as u64);
        let ok = mine.iter().filter(|t| t["success"] == true).count() as u64;
        assert_eq!(u(&c["ours"]["succeeded"]), ok, "{c}");
        let strict = mine.iter().filter(|t| t["strict_success"] == true).count() as u64;
        assert_eq!(u(&c["ours_strict"]["succeeded"]), strict, "{c}");
    }
    for t in trials {
        // Success is the ground truth's count, nothing else.
        let truth_ok = u(&t["true_count"]) == u(&t["target"]) && t["error"].is_null();
        assert_eq!(t["success"].as_bool(), Some(truth_ok), "{t}");
        let strict = truth_ok && u(&t["stuck_pieces"]) == 0 && t["loop_reached"] == true;
        assert_eq!(t["strict_success"].as_bool(), Some(strict), "{t}");
        assert_eq!(t["target"], 2);
        // The paper's sizes: a whole piece down to an eighth.
        let fraction = t["object"]["fraction"].as_f64().expect("fraction");
        assert!((0.125..=1.0).contains(&fraction), "{t}");
        assert!(u(&t["actions"]["observe"]) >= 1);
    }
    for ext in ["json", "md", "png"] {
        let f = out.join(format!("single-chop.{ext}"));
        assert!(f.exists(), "{} written", f.display());
    }
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("single-chop.json")).expect("json file"),
    )
    .expect("valid JSON");
    assert_eq!(
        file["cells"], j["cells"],
        "the file holds the printed result"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn single_piece_draws_a_target_of_two_to_four_and_classes_its_failures() {
    let out =
        std::env::temp_dir().join(format!("robochop-experiments-piece-{}", std::process::id()));
    let (j, stdout, stderr) = experiments("single-piece", 2, &out, 5, &["--records"]);
    assert!(stderr.contains("single-piece #1"), "{stderr}");
    assert_eq!(j["suite"], "single-piece");
    assert!((j["goal_rate"].as_f64().expect("goal") - 0.98).abs() < 1e-12);
    let trials = j["trials"].as_array().expect("trials");
    assert_eq!(trials.len(), 2);
    for t in trials {
        assert_eq!(t["food"], "apple");
        assert!((2..=4).contains(&u(&t["target"])), "{t}");
        let truth_ok = u(&t["true_count"]) == u(&t["target"]) && t["error"].is_null();
        assert_eq!(t["success"].as_bool(), Some(truth_ok), "{t}");
    }
    let ok = trials.iter().filter(|t| t["success"] == true).count() as u64;
    assert_eq!(u(&j["ours"]["succeeded"]), ok);
    check_failure_classes(&j, &stdout);
    for ext in ["json", "md", "png"] {
        assert!(out.join(format!("single-piece.{ext}")).exists());
    }
    for t in 1..=2 {
        check_trial_record(&out.join(format!("single-piece-records/trial-{t:02}")));
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `--records`: a trial's run record reads back, and the truth has one
/// line per observation in it, numbered from 1, with the plant's counts.
fn check_trial_record(dir: &std::path::Path) {
    use robochop_rt::planner::run_record::{RunEvent, read_record};
    let file = std::fs::File::open(dir.join("run_record.jsonl")).expect("a run record");
    let events = read_record(std::io::BufReader::new(file)).expect("the record reads back");
    assert!(
        matches!(events.first(), Some(RunEvent::Started { .. })),
        "{events:?}"
    );
    let looks = events
        .iter()
        .filter(|e| matches!(e, RunEvent::Observation(_)))
        .count();
    let truth = std::fs::read_to_string(dir.join("truth.jsonl")).expect("a truth file");
    let lines: Vec<Value> = truth
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert!(looks > 0);
    assert_eq!(lines.len(), looks, "one truth per observation");
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(u(&l["observation"]), k as u64 + 1, "{l}");
        assert!(l["truth"]["counts"].is_object(), "{l}");
    }
}
