//! `tools/training/finetune_detector.py --merge-only`: a labelled photo set
//! in Roboflow's layout merged for training with the rendered scenes. Runs
//! the script with the test command's `.venv` (tools/scripts/setup-python
//! installs PyYAML there); training itself needs the larger training set-up
//! and is not run here.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robochop-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Writes image `stem` (any bytes: the merge links, it does not decode)
/// with `labels` into `split` of `set`.
fn photo(set: &Path, split: &str, stem: &str, labels: &str) {
    for sub in ["images", "labels"] {
        std::fs::create_dir_all(set.join(split).join(sub)).expect("split folders");
    }
    std::fs::write(
        set.join(split).join("images").join(format!("{stem}.jpg")),
        b"jpeg",
    )
    .expect("image");
    std::fs::write(
        set.join(split).join("labels").join(format!("{stem}.txt")),
        labels,
    )
    .expect("labels");
}

#[test]
fn a_roboflow_photo_set_is_merged_with_our_class_ids_and_other_fruit_as_negatives() {
    let dir = temp_dir("finetune-merge");
    let set = dir.join("Fruits");
    std::fs::create_dir_all(&set).expect("set");
    std::fs::write(
        set.join("data.yaml"),
        "train: ../train/images\nval: ../valid/images\nnc: 3\nnames: ['Orange', 'Apple', 'Carrots']\n",
    )
    .expect("data.yaml");
    // Roboflow names carry spaces and brackets.
    photo(
        &set,
        "train",
        "apple (1)_jpg.rf.a",
        "1 0.5 0.5 0.2 0.2\n0 0.1 0.1 0.1 0.1\n",
    );
    photo(&set, "train", "carrot 2", "2 0.3 0.3 0.1 0.4\n");
    photo(&set, "train", "orange 1", "0 0.5 0.5 0.3 0.3\n");
    photo(&set, "train", "orange 2", "0 0.4 0.4 0.3 0.3\n");
    photo(&set, "train", "orange 3", "0 0.6 0.6 0.3 0.3\n");
    photo(&set, "valid", "apple 9", "1 0.5 0.5 0.2 0.2\n");
    photo(&set, "test", "apple 7", "1 0.5 0.5 0.2 0.2\n");
    let out_dir = dir.join("run");
    let python = root().join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run tools/scripts/setup-python",
        python.display()
    );
    let out = Command::new(&python)
        .arg(root().join("tools/training/finetune_detector.py"))
        .args(["--photos".as_ref(), set.as_os_str()])
        .args(["--out".as_ref(), out_dir.as_os_str()])
        .args(["--negatives-per-positive", "0.5", "--merge-only"])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "exit {:?}\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    let merge: Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("merge.json")).expect("merge.json"),
    )
    .expect("merge.json is JSON");
    assert_eq!(merge["classes"]["Apple"], "apple");
    assert_eq!(merge["classes"]["Carrots"], "carrot");
    assert!(merge["classes"].get("Orange").is_none(), "{merge}");
    // Two photos with our food, one of the three oranges kept (0.5 per
    // positive), the test split never read.
    let train = &merge["splits"]["train"];
    assert_eq!(train["with_food"], 2, "{merge}");
    assert_eq!(train["without_food"], 1, "{merge}");
    assert_eq!(train["boxes"], 2, "{merge}");
    assert_eq!(merge["splits"]["val"]["with_food"], 1, "{merge}");
    assert!(merge["splits"].get("test").is_none(), "{merge}");
    // Labels rewritten to our ids (0 apple, 2 carrot), other classes gone.
    let labels = out_dir.join("data/train/labels");
    let mut all: Vec<String> = std::fs::read_dir(&labels)
        .expect("labels")
        .map(|e| std::fs::read_to_string(e.expect("entry").path()).expect("label"))
        .collect();
    all.sort();
    assert_eq!(
        all,
        vec![
            String::new(),
            "0 0.5 0.5 0.2 0.2\n".to_owned(),
            "2 0.3 0.3 0.1 0.4\n".to_owned()
        ]
    );
    let yaml = std::fs::read_to_string(out_dir.join("data.yaml")).expect("data.yaml");
    assert!(
        yaml.contains("names: {0: apple, 1: cucumber, 2: carrot}"),
        "{yaml}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs the merge on `set` into `out`; the process's output.
fn merge(set: &Path, out: &Path) -> std::process::Output {
    Command::new(root().join(".venv/bin/python"))
        .arg(root().join("tools/training/finetune_detector.py"))
        .args(["--photos".as_ref(), set.as_os_str()])
        .args(["--out".as_ref(), out.as_os_str()])
        .arg("--merge-only")
        .output()
        .expect("python runs")
}

#[test]
fn an_ultralytics_layout_is_merged_and_a_bad_label_row_is_named() {
    let dir = temp_dir("finetune-ultralytics");
    std::fs::write(dir.join("data.yaml"), "names: {0: apple}\n").expect("data.yaml");
    for (split, rows) in [
        ("train", "0 0.5 0.5 0.2 0.2\n"),
        ("val", "0 0.4 0.4 0.2 0.2\n"),
    ] {
        for sub in ["images", "labels"] {
            std::fs::create_dir_all(dir.join(sub).join(split)).expect("folders");
        }
        std::fs::write(dir.join("images").join(split).join("a.png"), b"png").expect("image");
        std::fs::write(dir.join("labels").join(split).join("a.txt"), rows).expect("labels");
    }
    let out = merge(&dir, &dir.join("run"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let merge_json: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("run/merge.json")).expect("merge.json"),
    )
    .expect("JSON");
    assert_eq!(merge_json["splits"]["train"]["boxes"], 1, "{merge_json}");
    assert_eq!(merge_json["splits"]["val"]["boxes"], 1, "{merge_json}");
    std::fs::write(dir.join("labels/train/a.txt"), "0 0.5 0.5 wide 0.2\n").expect("labels");
    let out = merge(&dir, &dir.join("run2"));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("a.txt:1: not a YOLO box"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_photo_set_without_any_of_our_foods_is_refused() {
    let dir = temp_dir("finetune-none");
    std::fs::write(dir.join("data.yaml"), "names: ['Lime', 'Guava']\n").expect("data.yaml");
    photo(&dir, "train", "lime", "0 0.5 0.5 0.2 0.2\n");
    let out = merge(&dir, &dir.join("run"));
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("none of the classes"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
