//! `vision-host`: the vision process.
//!
//! For now it runs the detector on image files (`vision-host detect`); the
//! iceoryx2 frame subscriber and detections publisher arrive with the rest
//! of the vision issue.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use robochop_vision::{Detector, DetectorConfig, RuntimeConfig};

/// Command-line interface.
#[derive(Debug, Parser)]
#[command(name = "vision-host", version, about = "RoboChop vision host")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Detect produce in PNG images and print the boxes.
    Detect {
        /// The YOLOv8 ONNX model (Ultralytics export).
        #[arg(long, default_value = "models/detector/yolov8n-food.onnx")]
        model: PathBuf,
        /// ONNX Runtime library (default: ORT_DYLIB_PATH, then .venv's onnxruntime).
        #[arg(long)]
        ort_library: Option<PathBuf>,
        /// Intra-op threads (0: ONNX Runtime's choice).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Confidence threshold.
        #[arg(long, default_value_t = 0.25)]
        conf: f32,
        /// NMS IoU threshold.
        #[arg(long, default_value_t = 0.45)]
        iou: f32,
        /// Print one JSON document per image instead of text.
        #[arg(long)]
        json: bool,
        /// Images.
        #[arg(required = true)]
        images: Vec<PathBuf>,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vision-host: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Detect {
            model,
            ort_library,
            threads,
            conf,
            iou,
            json,
            images,
        } => {
            let config = DetectorConfig {
                runtime: RuntimeConfig {
                    library_path: ort_library,
                    intra_threads: threads,
                },
                conf_threshold: conf,
                iou_threshold: iou,
                ..DetectorConfig::default()
            };
            let mut detector = Detector::load(&model, &config)?;
            eprintln!(
                "vision-host: {} ({}x{} input, classes {:?}) on {}",
                model.display(),
                detector.input_size()[0],
                detector.input_size()[1],
                detector.class_names().iter().collect::<Vec<_>>(),
                detector.library_path().display()
            );
            for path in images {
                let img = image::open(&path)
                    .with_context(|| format!("reading {}", path.display()))?
                    .to_rgb8();
                let dets = detector.detect(&img)?;
                let t = detector.last_timings();
                if json {
                    let objects: Vec<String> = dets
                        .iter()
                        .map(|d| {
                            format!(
                                "{{\"class_id\":{},\"class\":{:?},\"confidence\":{:.4},\"bbox\":[{:.1},{:.1},{:.1},{:.1}]}}",
                                d.class_id,
                                d.class_name,
                                d.confidence,
                                d.bbox_px[0],
                                d.bbox_px[1],
                                d.bbox_px[2],
                                d.bbox_px[3]
                            )
                        })
                        .collect();
                    println!(
                        "{{\"image\":{:?},\"objects\":[{}],\"latency_ms\":{{\"preprocess\":{:.2},\"inference\":{:.2},\"postprocess\":{:.2},\"total\":{:.2}}}}}",
                        path.display().to_string(),
                        objects.join(","),
                        t.preprocess.as_secs_f64() * 1e3,
                        t.inference.as_secs_f64() * 1e3,
                        t.postprocess.as_secs_f64() * 1e3,
                        t.total.as_secs_f64() * 1e3
                    );
                } else {
                    println!(
                        "{}: {} objects in {:.1} ms (pre {:.1}, infer {:.1}, post {:.1})",
                        path.display(),
                        dets.len(),
                        t.total.as_secs_f64() * 1e3,
                        t.preprocess.as_secs_f64() * 1e3,
                        t.inference.as_secs_f64() * 1e3,
                        t.postprocess.as_secs_f64() * 1e3
                    );
                    for d in &dets {
                        println!(
                            "  {:<10} {:.3} [{:.1}, {:.1}, {:.1}, {:.1}]",
                            d.class_name,
                            d.confidence,
                            d.bbox_px[0],
                            d.bbox_px[1],
                            d.bbox_px[2],
                            d.bbox_px[3]
                        );
                    }
                }
            }
            Ok(())
        }
    }
}
