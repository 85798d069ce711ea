//! The shipped segmenter (`models/segmenter/`) through SAM's ONNX
//! interface, and the whole pipeline, on scenes the plant renders.

use std::path::PathBuf;

use image::RgbImage;
use robochop_hil::camera::{Renderer, Variation};
use robochop_hil::observation_render::{ObservationFrame, render_observation};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_vision::automatic_masks::{self, AutoMaskConfig};
use robochop_vision::mask_geometry::BinaryMask;
use robochop_vision::pipeline::PipelineConfig;
use robochop_vision::segmenter::{DecoderLayout, Prompt};
use robochop_vision::{
    Detector, DetectorConfig, SegmentMode, Segmenter, SegmenterConfig, VisionPipeline,
};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn model(name: &str) -> PathBuf {
    repo().join("models").join(name)
}

fn config() -> SegmenterConfig {
    let mut c = SegmenterConfig::default();
    // Tests run in parallel: one thread per session keeps them fair.
    c.runtime.intra_threads = 1;
    c
}

fn segmenter(decoder: &str) -> Segmenter {
    Segmenter::load(
        model("segmenter/encoder.onnx"),
        model(&format!("segmenter/{decoder}")),
        &config(),
    )
    .expect("segmenter loads")
}

fn pipeline(mode: SegmentMode) -> VisionPipeline {
    let det = Detector::load(
        model("detector/yolov8n-food.onnx"),
        &DetectorConfig {
            runtime: config().runtime,
            ..DetectorConfig::default()
        },
    )
    .expect("detector loads");
    VisionPipeline::new(
        det,
        segmenter("decoder.onnx"),
        PipelineConfig {
            mode,
            ..PipelineConfig::default()
        },
    )
    .expect("pipeline")
}

fn scene(seed: u64, objects: (usize, usize)) -> (SceneSpec, ObservationFrame, RgbImage) {
    let spec = SceneSpec::random(
        seed,
        &RandomSceneConfig {
            object_count: objects,
            ..RandomSceneConfig::default()
        },
    );
    let mut renderer = Renderer::new();
    let frame =
        render_observation(&spec, &Variation::default(), seed, &mut renderer).expect("render");
    let img = RgbImage::from_raw(
        frame.output.width,
        frame.output.height,
        frame.output.rgb.clone(),
    )
    .expect("image");
    (spec, frame, img)
}

fn truth_mask(frame: &ObservationFrame, k: usize) -> Option<BinaryMask> {
    let o = &frame.output;
    BinaryMask::from_instance(o.width, o.height, &o.instance, k as u16 + 1)
        .filter(|m| m.area() > 150)
}

fn bbox(m: &BinaryMask) -> [f64; 4] {
    let b = automatic_masks::mask_box(m).expect("non-empty");
    [b[0], b[1], b[2], b[3]].map(f64::from)
}

#[test]
fn shipped_files_have_sams_interfaces() {
    let s = segmenter("decoder.onnx");
    assert_eq!(s.layout(), DecoderLayout::Sam);
    assert!(s.encoder_size() >= 256);
    let e = segmenter("decoder-edgesam.onnx");
    assert_eq!(e.layout(), DecoderLayout::EdgeSam);
}

/// Mask IoU of `s`'s answer to each true piece's box, over two rendered
/// scenes.
fn box_prompt_ious(s: &mut Segmenter) -> Vec<f64> {
    let mut ious = Vec::new();
    for seed in [11u64, 12] {
        let (spec, frame, img) = scene(seed, (4, 8));
        let emb = s.embed(&img).expect("embed");
        for k in 0..spec.objects.len() {
            let Some(truth) = truth_mask(&frame, k) else {
                continue;
            };
            let preds = s
                .decode(&emb, &Prompt::from_box(bbox(&truth)))
                .expect("decode");
            assert_eq!(
                preds.len(),
                1,
                "the shipped decoder gives one mask per prompt"
            );
            let p = &preds[0];
            assert_eq!((p.width, p.height), (640, 480));
            ious.push(p.to_mask().iou(&truth));
        }
    }
    ious
}

#[test]
fn box_prompts_segment_the_true_pieces() {
    let ious = box_prompt_ious(&mut segmenter("decoder.onnx"));
    let mean = ious.iter().sum::<f64>() / ious.len() as f64;
    eprintln!(
        "box-prompt mask IoU over {} pieces: mean {mean:.3}",
        ious.len()
    );
    assert!(ious.len() >= 6);
    assert!(mean > 0.8, "mean IoU {mean:.3}");
}

#[test]
fn the_photos_configuration_loads_the_colour_jitter_segmenter_that_still_reads_renders() {
    // For real cameras (models/segmenter/MODEL.md): trained to find outlines
    // beyond colour, and still a SAM-layout segmenter that reads renders.
    let path = repo().join("models/detector/photos.toml");
    let c = robochop_vision::config::VisionHostConfig::load(&path).expect("parses");
    c.validate().expect("valid");
    c.check_model_files().expect("every model file is there");
    let resolve = robochop_vision::config::resolve_path;
    let mut s = Segmenter::load(
        resolve(&c.models.encoder),
        resolve(&c.models.decoder),
        &config(),
    )
    .expect("segmenter loads");
    assert!(
        c.models
            .encoder
            .ends_with("models/segmenter/encoder-colour-jitter.onnx"),
        "{:?}",
        c.models.encoder
    );
    assert_eq!(s.layout(), DecoderLayout::Sam);
    let ious = box_prompt_ious(&mut s);
    let mean = ious.iter().sum::<f64>() / ious.len() as f64;
    eprintln!("colour-jitter box-prompt mask IoU: mean {mean:.3}");
    assert!(mean > 0.8, "mean IoU {mean:.3}");
}

#[test]
fn edgesam_layout_gives_the_same_masks() {
    let mut sam = segmenter("decoder.onnx");
    let mut edge = segmenter("decoder-edgesam.onnx");
    let (spec, frame, img) = scene(21, (3, 5));
    let emb = sam.embed(&img).expect("embed");
    let mut checked = 0;
    for k in 0..spec.objects.len() {
        let Some(truth) = truth_mask(&frame, k) else {
            continue;
        };
        let prompt = Prompt::from_box(bbox(&truth));
        let a = sam.decode(&emb, &prompt).expect("sam decode");
        let b = edge.decode(&emb, &prompt).expect("edgesam decode");
        let iou = a[0].to_mask().iou(&b[0].to_mask());
        assert!(iou > 0.95, "piece {k}: SAM vs EdgeSAM layout IoU {iou:.3}");
        assert!((a[0].predicted_iou - b[0].predicted_iou).abs() < 1e-3);
        checked += 1;
    }
    assert!(checked >= 2);
}

#[test]
fn point_prompts_and_the_automatic_generator() {
    let mut s = segmenter("decoder.onnx");
    let (spec, frame, img) = scene(31, (1, 1));
    let truth = truth_mask(&frame, 0).expect("visible");
    assert_eq!(spec.objects.len(), 1);
    let b = bbox(&truth);
    // A crop around the piece, as the paper mode takes it.
    let (x0, y0) = ((b[0] - 20.0).max(0.0) as u32, (b[1] - 20.0).max(0.0) as u32);
    let (w, h) = ((b[2] - b[0] + 40.0) as u32, (b[3] - b[1] + 40.0) as u32);
    let crop = image::imageops::crop_imm(&img, x0, y0, w, h).to_image();
    let crop_truth = truth.crop(x0, y0, w, h);
    let emb = s.embed(&crop).expect("embed");
    let centre = [f64::from(w) / 2.0, f64::from(h) / 2.0];
    let p = s.decode(&emb, &Prompt::from_point(centre)).expect("decode");
    let iou = p[0].to_mask().iou(&crop_truth);
    assert!(iou > 0.8, "centre point IoU {iou:.3}");
    let (masks, stats) = automatic_masks::generate(
        &mut s,
        &emb,
        &AutoMaskConfig {
            points_per_side: 8,
            ..AutoMaskConfig::default()
        },
    )
    .expect("generate");
    assert_eq!(stats.prompts, 64);
    let best = masks
        .iter()
        .map(|m| m.mask.iou(&crop_truth))
        .fold(0.0, f64::max);
    eprintln!("generator: {stats:?}, best IoU {best:.3}");
    assert!(best > 0.8, "best generated mask IoU {best:.3}");
}

#[test]
fn fast_pipeline_counts_and_segments_a_scene() {
    let mut p = pipeline(SegmentMode::Fast);
    let (spec, frame, img) = scene(41, (5, 8));
    let r = p.process(&img).expect("process");
    assert_eq!(r.counts.encoder_runs, 1, "one encoder pass per frame");
    let visible: Vec<usize> = (0..spec.objects.len())
        .filter(|&k| truth_mask(&frame, k).is_some())
        .collect();
    assert_eq!(
        r.objects.len(),
        visible.len(),
        "one object per visible piece"
    );
    for &k in &visible {
        let truth = truth_mask(&frame, k).expect("visible");
        let best = r
            .objects
            .iter()
            .filter(|o| o.food == Some(spec.objects[k].food))
            .map(|o| o.mask.iou(&truth))
            .fold(0.0, f64::max);
        assert!(
            best > 0.7,
            "piece {k} ({:?}): best IoU {best:.3}",
            spec.objects[k].food
        );
    }
    for o in &r.objects {
        let g = o.geometry.as_ref().expect("geometry");
        assert!((0.0..180.0).contains(&g.cut_angle_even_deg));
        assert!(((g.cut_angle_even_deg - g.cut_angle_long_deg).abs() - 90.0).abs() < 1e-6);
    }
}

#[test]
fn an_empty_board_gives_no_objects() {
    let mut p = pipeline(SegmentMode::Fast);
    let (_, _, img) = scene(51, (0, 0));
    let r = p.process(&img).expect("process");
    assert!(r.objects.is_empty());
    assert_eq!(r.counts.encoder_runs, 0, "no boxes, no encoder pass");
}

#[test]
fn paper_mode_runs_the_generator_per_box_and_merges() {
    let mut p = pipeline(SegmentMode::Paper);
    let (spec, frame, img) = scene(61, (2, 2));
    let r = p.process(&img).expect("process");
    assert_eq!(r.objects.len(), spec.objects.len());
    // One encoder pass per box (plus any fallback) and the default 32x32 grid.
    assert!(r.counts.encoder_runs >= r.objects.len());
    assert!(r.counts.decoder_runs >= 1024 * r.objects.len());
    for k in 0..spec.objects.len() {
        let truth = truth_mask(&frame, k).expect("visible");
        let best = r
            .objects
            .iter()
            .map(|o| o.mask.iou(&truth))
            .fold(0.0, f64::max);
        assert!(best > 0.7, "piece {k}: best IoU {best:.3}");
    }
}

#[test]
fn a_corrupt_model_file_is_named() {
    let dir = std::env::temp_dir().join(format!("robochop-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let bad = dir.join("encoder.onnx");
    std::fs::write(&bad, b"not an onnx model").expect("write");
    let e = Segmenter::load(&bad, model("segmenter/decoder.onnx"), &config()).expect_err("corrupt");
    assert!(e.to_string().contains(&bad.display().to_string()), "{e}");
    // A detector is not a decoder: the error says which interface was expected.
    let e = Segmenter::load(
        model("segmenter/encoder.onnx"),
        model("detector/yolov8n-food.onnx"),
        &config(),
    )
    .expect_err("wrong model");
    assert!(e.to_string().contains("not a SAM decoder"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
