//! `robochop detect IMAGE`: the whole vision pipeline on one image file.
//!
//! Prints what was found (JSON with `--json`) and, with `--out`, draws an
//! overlay: masks tinted by food, outlines, centroids, the even (white) and
//! long (blue) cut lines.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use robochop_vision::config::VisionHostConfig;
use robochop_vision::pipeline::SceneResult;
use robochop_vision::{SegmentMode, overlay};
use serde::Serialize;

use crate::output::{BadInput, print_json};

/// Arguments of `robochop detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// An image: PNG, JPEG, BMP, WebP or TIFF (grey, RGB or RGBA, 8 or 16
    /// bits a channel).
    image: PathBuf,
    /// Segmentation mode (default: the configuration's, else fast).
    #[arg(long)]
    mode: Option<SegmentMode>,
    /// vision-host TOML configuration (models, thresholds, runtime).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write the overlay picture here (PNG; a missing folder is created).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print JSON on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// One object of the JSON.
#[derive(Debug, Serialize)]
pub struct ObjectJson {
    /// Food name (the detector's class name).
    pub food: String,
    /// Detector confidence.
    pub confidence: f32,
    /// Box: x0, y0, x1, y1 pixels.
    pub bbox: [f32; 4],
    /// Mask centroid, pixels.
    pub centroid_px: [f64; 2],
    /// Mask area, pixels.
    pub area_px: u64,
    /// Cut angle for even pieces (across the longest diameter), degrees in [0, 180).
    pub angle_even_deg: f64,
    /// Cut angle for long pieces (along it), degrees in [0, 180).
    pub angle_long_deg: f64,
    /// Outline, pixels.
    pub contour_px: Vec<[f64; 2]>,
    /// How label-and-merge decided.
    pub merge: robochop_vision::label_merge::MergeOutcome,
}

/// Stage latencies, ms.
#[derive(Debug, Serialize)]
pub struct LatencyJson {
    /// Detector.
    pub detect: f64,
    /// Encoder and decoder.
    pub segment: f64,
    /// Label-and-merge.
    pub merge: f64,
    /// Mask geometry.
    pub geometry: f64,
    /// Everything.
    pub total: f64,
}

/// The whole JSON document.
#[derive(Debug, Serialize)]
pub struct DetectJson {
    /// The image.
    pub image: String,
    /// Mode used.
    pub mode: &'static str,
    /// Objects, best first.
    pub objects: Vec<ObjectJson>,
    /// Latency per stage.
    pub latency_ms: LatencyJson,
    /// Work done.
    pub counts: robochop_vision::pipeline::StageCounts,
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The JSON document of a result.
pub fn to_json(image: &str, r: &SceneResult) -> DetectJson {
    let objects = r
        .objects
        .iter()
        .filter_map(|o| {
            let g = o.geometry.as_ref()?;
            Some(ObjectJson {
                food: o.detection.class_name.clone(),
                confidence: o.detection.confidence,
                bbox: o.detection.bbox_px,
                centroid_px: g.centroid_px,
                area_px: g.area_px,
                angle_even_deg: g.cut_angle_even_deg,
                angle_long_deg: g.cut_angle_long_deg,
                contour_px: g.contour_px.clone(),
                merge: o.merge,
            })
        })
        .collect();
    DetectJson {
        image: image.to_string(),
        mode: r.mode.name(),
        objects,
        latency_ms: LatencyJson {
            detect: ms(r.timings.detect),
            segment: ms(r.timings.segment),
            merge: ms(r.timings.merge),
            geometry: ms(r.timings.geometry),
            total: ms(r.timings.total),
        },
        counts: r.counts,
    }
}

/// Checks `--out` before any work, so the result is never lost at the end:
/// a `.png` file, not a folder, in a folder that exists (created if missing,
/// as `demo` and `experiments` create theirs) and can be written.
fn check_out(out: &Path) -> Result<(), BadInput> {
    let bad = |why: String| BadInput(format!("--out {}: {why}", out.display()));
    let is_png = out
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(bad("the overlay is a PNG picture: name a .png file".into()));
    }
    if out.is_dir() {
        return Err(bad("is a folder; name a .png file in it".into()));
    }
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)
        .map_err(|e| bad(format!("cannot create the folder {}: {e}", dir.display())))?;
    // Permission bits do not tell (root, read-only mounts, ACLs): try it.
    let probe = dir.join(format!(".robochop-detect-{}.probe", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| bad(format!("cannot write in {}: {e}", dir.display())))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Runs `robochop detect`.
pub fn run(args: &DetectArgs) -> Result<ExitCode> {
    let mut config = match &args.config {
        Some(p) => VisionHostConfig::load(p).map_err(|e| BadInput(e.to_string()))?,
        None => VisionHostConfig::default(),
    };
    if let Some(m) = args.mode {
        config.pipeline.mode = m;
    }
    if let Some(out) = &args.out {
        check_out(out)?;
    }
    let image =
        robochop_vision::image_file::read_rgb(&args.image).map_err(|e| BadInput(e.to_string()))?;
    config
        .check_model_files()
        .map_err(|e| BadInput(e.to_string()))?;
    let mut pipeline = config.load_pipeline()?;
    let result = pipeline.process(&image)?;
    let doc = to_json(&args.image.display().to_string(), &result);
    // The results first: a picture that cannot be written loses nothing else.
    report(&doc, args.json)?;
    if let Some(out) = &args.out {
        overlay::draw_scene(&image, &result)
            .save(out)
            .with_context(|| format!("writing {}", out.display()))?;
        eprintln!("robochop: overlay written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The results: JSON on the last line of stdout, or a summary on stderr.
fn report(doc: &DetectJson, json: bool) -> Result<()> {
    if json {
        return print_json(doc);
    }
    eprintln!(
        "{}: {} objects, {} mode, {:.0} ms (detect {:.0}, segment {:.0}, merge {:.0})",
        doc.image,
        doc.objects.len(),
        doc.mode,
        doc.latency_ms.total,
        doc.latency_ms.detect,
        doc.latency_ms.segment,
        doc.latency_ms.merge
    );
    for o in &doc.objects {
        eprintln!(
            "  {:<9} {:.2}  centroid ({:.0}, {:.0})  area {} px  even {:.0} deg  long {:.0} deg",
            o.food,
            o.confidence,
            o.centroid_px[0],
            o.centroid_px[1],
            o.area_px,
            o.angle_even_deg,
            o.angle_long_deg
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("robochop-detect-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    #[test]
    fn a_missing_folder_is_created_before_the_work() {
        let d = temp_dir("create");
        let out = d.join("new/deeper/overlay.png");
        assert!(check_out(&out).is_ok());
        assert!(out.parent().is_some_and(Path::is_dir));
        // Only the folder: no probe or empty picture is left behind.
        assert_eq!(
            std::fs::read_dir(d.join("new/deeper"))
                .map(|r| r.count())
                .ok(),
            Some(0)
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn unusable_paths_are_bad_input_naming_the_option() {
        let d = temp_dir("bad");
        let file = d.join("a-file");
        std::fs::write(&file, b"x").expect("write");
        let folder = d.join("pic.png");
        std::fs::create_dir_all(&folder).expect("dir");
        for (out, why) in [
            (d.join("result.json"), "name a .png file"),
            (folder, "is a folder"),
            (file.join("overlay.png"), "cannot create the folder"),
        ] {
            let e = check_out(&out).expect_err("refused").to_string();
            assert!(e.starts_with(&format!("--out {}", out.display())), "{e}");
            assert!(e.contains(why), "{e}");
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
