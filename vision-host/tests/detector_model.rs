//! The detector against real ONNX files: a corrupt model is refused with
//! its path in the error, and each shipped model (the default, trained on
//! renders, and the one trained on photographs too) reproduces
//! Ultralytics' own predictions (letterbox, decode and NMS as Python does
//! them) and finds the pieces of a held-out rendered scene.
//!
//! Needs the ONNX Runtime library (`tools/scripts/setup-python`, which the
//! test command runs); without it, or without the model file, the tests
//! print why and pass without checking.

use std::path::{Path, PathBuf};

use robochop_vision::detector::nms::iou;
use robochop_vision::runtime::find_library;
use robochop_vision::{Detection, Detector, DetectorConfig, VisionError};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

fn ort_present() -> bool {
    match find_library(None) {
        Ok(_) => true,
        Err(e) => {
            eprintln!("SKIPPED: {e}");
            false
        }
    }
}

fn shipped_model(file: &str) -> Option<PathBuf> {
    let p = repo_root().join("models/detector").join(file);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("SKIPPED: {} is not there", p.display());
        None
    }
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

#[test]
fn corrupt_model_is_refused_naming_the_file() {
    if !ort_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("robochop-vision-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("garbage.onnx");
    std::fs::write(&path, b"this is not an onnx model").expect("write");
    let err = Detector::load(&path, &DetectorConfig::default()).expect_err("corrupt");
    assert!(matches!(err, VisionError::ModelInvalid { .. }), "{err:?}");
    assert!(err.to_string().contains("garbage.onnx"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn load_image(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

/// YOLO label lines (`class cx cy w h`, normalised) as pixel boxes.
fn labels(path: &Path, w: f32, h: f32) -> Vec<(u32, [f32; 4])> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter_map(|l| {
            let v: Vec<f32> = l
                .split_whitespace()
                .filter_map(|s| s.parse().ok())
                .collect();
            (v.len() == 5).then(|| {
                let (cx, cy, bw, bh) = (v[1] * w, v[2] * h, v[3] * w, v[4] * h);
                (
                    v[0] as u32,
                    [cx - bw / 2.0, cy - bh / 2.0, cx + bw / 2.0, cy + bh / 2.0],
                )
            })
        })
        .collect()
}

#[test]
fn shipped_model_matches_ultralytics_and_finds_the_pieces() {
    matches_ultralytics_and_finds_the_pieces("yolov8n-food.onnx", "reference_detections.json", 0);
}

#[test]
fn photo_trained_model_matches_ultralytics_and_finds_the_pieces() {
    // The photo model is for real cameras: on this render it misses the
    // smallest carrot piece (37 x 23 px) below the 0.25 score threshold
    // (its render figures, 97 % exact counts, are in models/detector/MODEL.md).
    matches_ultralytics_and_finds_the_pieces(
        "yolov8n-food-photos.onnx",
        "reference_detections_photos.json",
        1,
    );
}

#[test]
fn the_photos_configuration_names_the_photo_trained_model() {
    let path = repo_root().join("models/detector/photos.toml");
    let config = robochop_vision::config::VisionHostConfig::load(&path).expect("parses");
    config.validate().expect("valid");
    config
        .check_model_files()
        .expect("every model file is there");
    assert!(
        config
            .models
            .detector
            .ends_with("models/detector/yolov8n-food-photos.onnx"),
        "{:?}",
        config.models.detector
    );
    // Its operating point was chosen on real photographs (MODEL.md), above
    // the renders' default.
    assert!(
        config.detector.conf_threshold
            > robochop_vision::detector::DetectorConfig::default().conf_threshold,
        "{}",
        config.detector.conf_threshold
    );
}

/// `file` (in `models/detector/`) against Ultralytics' predictions in the
/// fixture `reference`, and against the held-out scene's labels, of which
/// it may miss `missed` pieces.
fn matches_ultralytics_and_finds_the_pieces(file: &str, reference: &str, missed: usize) {
    if !ort_present() {
        return;
    }
    let Some(model) = shipped_model(file) else {
        return;
    };
    let config = DetectorConfig {
        runtime: robochop_vision::RuntimeConfig {
            library_path: None,
            // More threads than cores are refused.
            intra_threads: robochop_vision::runtime::available_cores().min(2),
        },
        ..DetectorConfig::default()
    };
    let mut det = Detector::load(&model, &config).expect("loads");
    let names: Vec<(u32, String)> = det
        .class_names()
        .iter()
        .map(|(i, n)| (i, n.to_string()))
        .collect();
    assert_eq!(
        names,
        vec![
            (0, "apple".to_string()),
            (1, "cucumber".to_string()),
            (2, "carrot".to_string())
        ]
    );
    let img = load_image(&fixture("heldout_s9001_000006.png"));
    let found: Vec<Detection> = det.detect(&img).expect("runs");
    let t = det.last_timings();
    eprintln!(
        "detector {:?} input {:?}: {} objects, pre {:.1} ms, inference {:.1} ms, post {:.2} ms",
        model.file_name(),
        det.input_size(),
        found.len(),
        t.preprocess.as_secs_f64() * 1e3,
        t.inference.as_secs_f64() * 1e3,
        t.postprocess.as_secs_f64() * 1e3
    );

    // Parity with Ultralytics' predictor on the same file.
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture(reference)).expect("reference file"))
            .expect("json");
    let refs = reference["images"]["heldout_s9001_000006.png"]
        .as_array()
        .expect("boxes");
    for r in refs {
        let class = r["class_id"].as_u64().expect("class") as u32;
        let conf = r["confidence"].as_f64().expect("conf") as f32;
        let b: Vec<f32> = r["bbox"]
            .as_array()
            .expect("bbox")
            .iter()
            .filter_map(|v| v.as_f64().map(|x| x as f32))
            .collect();
        let b = [b[0], b[1], b[2], b[3]];
        let best = found
            .iter()
            .filter(|d| d.class_id == class)
            .max_by(|x, y| iou(&x.bbox_px, &b).total_cmp(&iou(&y.bbox_px, &b)));
        let Some(d) = best else {
            panic!("Ultralytics found class {class} at {b:?} ({conf}); we did not: {found:?}");
        };
        assert!(
            iou(&d.bbox_px, &b) > 0.97 && (d.confidence - conf).abs() < 0.02,
            "Ultralytics {class} {conf} {b:?}, ours {d:?}"
        );
    }
    let near_threshold = refs
        .iter()
        .filter(|r| (r["confidence"].as_f64().unwrap_or(0.0) - 0.25).abs() < 0.02)
        .count();
    assert!(
        found.len().abs_diff(refs.len()) <= near_threshold,
        "{} detections, Ultralytics {}",
        found.len(),
        refs.len()
    );

    // Against the truth: every labelled piece found with the right food.
    let truth = labels(
        &fixture("heldout_s9001_000006.txt"),
        img.width() as f32,
        img.height() as f32,
    );
    let hits_at = |min_iou: f32| {
        truth
            .iter()
            .filter(|(c, b)| {
                found
                    .iter()
                    .any(|d| d.class_id == *c && iou(&d.bbox_px, b) >= min_iou)
            })
            .count()
    };
    let (hits, loose) = (hits_at(0.5), hits_at(0.4));
    eprintln!(
        "{hits} of {} labelled pieces found at box IoU 0.5, {loose} at 0.4",
        truth.len()
    );
    // Every piece is found with the right food. Thin carrot boxes (this
    // image has two, 23 and 27 px tall) lose IoU fast with a few pixels of
    // box error, so at IoU 0.5 two may fall just short (the held-out AP50
    // over 300 images in models/detector/MODEL.md is the accuracy figure).
    assert!(
        loose + missed >= truth.len(),
        "{loose} of {} at IoU 0.4",
        truth.len()
    );
    assert!(hits * 10 >= truth.len() * 8, "{hits} of {}", truth.len());
}
