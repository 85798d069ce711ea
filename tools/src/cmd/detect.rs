//! `robochop detect IMAGE`: the whole vision pipeline on one image file.
//!
//! Prints what was found (JSON with `--json`) and, with `--out`, draws an
//! overlay: masks tinted by food, outlines, centroids, the even (white) and
//! long (blue) cut lines.

use std::path::PathBuf;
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
    /// A PNG or JPEG image.
    image: PathBuf,
    /// Segmentation mode (default: the configuration's, else fast).
    #[arg(long)]
    mode: Option<SegmentMode>,
    /// vision-host TOML configuration (models, thresholds, runtime).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write the overlay picture here (PNG).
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

/// Runs `robochop detect`.
pub fn run(args: &DetectArgs) -> Result<ExitCode> {
    let mut config = match &args.config {
        Some(p) => VisionHostConfig::load(p).map_err(|e| BadInput(e.to_string()))?,
        None => VisionHostConfig::default(),
    };
    if let Some(m) = args.mode {
        config.pipeline.mode = m;
    }
    let image = image::open(&args.image)
        .map_err(|e| BadInput(format!("cannot read image {}: {e}", args.image.display())))?
        .to_rgb8();
    let mut pipeline = config.load_pipeline()?;
    let result = pipeline.process(&image)?;
    let doc = to_json(&args.image.display().to_string(), &result);
    if let Some(out) = &args.out {
        overlay::draw_scene(&image, &result)
            .save(out)
            .with_context(|| format!("writing {}", out.display()))?;
        eprintln!("robochop: overlay written to {}", out.display());
    }
    if args.json {
        print_json(&doc)?;
    } else {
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
    }
    Ok(ExitCode::SUCCESS)
}
