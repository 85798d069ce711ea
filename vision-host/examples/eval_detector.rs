//! Scores the Rust detector path end to end on a rendered data set: per
//! food precision and recall at IoU 0.5 at the configured thresholds, the
//! share of images whose piece count per food is exactly right, and the
//! latency per stage.
//!
//! ```text
//! cargo run -p robochop-vision --release --example eval_detector -- \
//!     --model models/detector/yolov8n-food.onnx --data data/heldout_s9001 [--split val]
//! ```
//!
//! (AP50 per food, whole and cut, comes from `tools/training/eval_detector.py`;
//! this checks that the Rust side delivers it at the operating point.)

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use robochop_vision::detector::nms::iou;
use robochop_vision::{Detection, Detector, DetectorConfig, RuntimeConfig};

/// Command-line options.
#[derive(Debug, Parser)]
struct Args {
    /// The ONNX detector.
    #[arg(long)]
    model: PathBuf,
    /// A `make_dataset` folder.
    #[arg(long)]
    data: PathBuf,
    /// Which split.
    #[arg(long, default_value = "val")]
    split: String,
    /// Confidence threshold.
    #[arg(long, default_value_t = 0.25)]
    conf: f32,
    /// NMS IoU threshold.
    #[arg(long, default_value_t = 0.45)]
    iou: f32,
    /// Intra-op threads.
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

/// A ground-truth box: class id and `[x0, y0, x1, y1]` in pixels.
type TruthBox = (usize, [f32; 4]);

fn main() -> Result<()> {
    let args = Args::parse();
    let config = DetectorConfig {
        runtime: RuntimeConfig {
            library_path: None,
            intra_threads: args.threads,
        },
        conf_threshold: args.conf,
        iou_threshold: args.iou,
        ..DetectorConfig::default()
    };
    let mut det = Detector::load(&args.model, &config)?;
    let nc = det.class_names().len().max(1);
    let dir = args.data.join("images").join(&args.split);
    let images = list_images(&dir)?;
    let mut scores = Scores::new(nc);
    for path in &images {
        let img = robochop_vision::image_file::read_rgb(path)?;
        let (w, h) = (img.width() as f32, img.height() as f32);
        let found = det.detect(&img)?;
        let t = det.last_timings();
        scores.totals.push(t.total);
        scores.inference.push(t.inference);
        let truth = read_truth(&args, path, w, h, nc)?;
        scores.add_image(&found, &truth);
    }
    scores.print(&args, &det, &dir, images.len());
    Ok(())
}

/// The PNG images of a split folder, sorted by name.
fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut images: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| robochop_vision::image_file::has_image_extension(p))
        .collect();
    images.sort();
    anyhow::ensure!(!images.is_empty(), "no images in {}", dir.display());
    Ok(images)
}

/// The labelled boxes of an image (`w` x `h` pixels) of `nc` classes, from
/// its YOLO label file.
fn read_truth(args: &Args, path: &Path, w: f32, h: f32, nc: usize) -> Result<Vec<TruthBox>> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let label_path = args
        .data
        .join("labels")
        .join(&args.split)
        .join(format!("{stem}.txt"));
    let text = std::fs::read_to_string(&label_path)
        .with_context(|| format!("reading {}", label_path.display()))?;
    Ok(text
        .lines()
        .filter_map(|l| {
            let v: Vec<f32> = l
                .split_whitespace()
                .filter_map(|s| s.parse().ok())
                .collect();
            (v.len() == 5 && (v[0] as usize) < nc).then(|| {
                let (cx, cy, bw, bh) = (v[1] * w, v[2] * h, v[3] * w, v[4] * h);
                (
                    v[0] as usize,
                    [cx - bw / 2.0, cy - bh / 2.0, cx + bw / 2.0, cy + bh / 2.0],
                )
            })
        })
        .collect())
}

/// The counts over the images so far, per class, and the latencies.
struct Scores {
    nc: usize,
    tp: Vec<usize>,
    fp: Vec<usize>,
    fn_: Vec<usize>,
    /// Images whose piece count per food was exactly right.
    counts_right: usize,
    totals: Vec<Duration>,
    inference: Vec<Duration>,
}

impl Scores {
    fn new(nc: usize) -> Self {
        Self {
            nc,
            tp: vec![0; nc],
            fp: vec![0; nc],
            fn_: vec![0; nc],
            counts_right: 0,
            totals: Vec::new(),
            inference: Vec::new(),
        }
    }

    /// Matches one image's detections to its truth (greedy, by confidence,
    /// IoU at least 0.5) and counts.
    fn add_image(&mut self, found: &[Detection], truth: &[TruthBox]) {
        let nc = self.nc;
        let mut used = vec![false; truth.len()];
        let mut found_per = vec![0usize; nc];
        let mut truth_per = vec![0usize; nc];
        for (c, _) in truth {
            truth_per[*c] += 1;
        }
        // Detections come sorted by confidence: greedy matching.
        for d in found {
            let c = d.class_id as usize;
            if c >= nc {
                continue;
            }
            found_per[c] += 1;
            let best = truth
                .iter()
                .enumerate()
                .filter(|(j, (tc, _))| !used[*j] && *tc == c)
                .map(|(j, (_, b))| (j, iou(&d.bbox_px, b)))
                .filter(|(_, v)| *v >= 0.5)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((j, _)) => {
                    used[j] = true;
                    self.tp[c] += 1;
                }
                None => self.fp[c] += 1,
            }
        }
        for (j, (c, _)) in truth.iter().enumerate() {
            if !used[j] {
                self.fn_[*c] += 1;
            }
        }
        if found_per == truth_per {
            self.counts_right += 1;
        }
    }

    /// Prints precision and recall per food, the count score and the latencies.
    fn print(mut self, args: &Args, det: &Detector, dir: &Path, n_images: usize) {
        let (tp, fp, fn_) = (&self.tp, &self.fp, &self.fn_);
        self.totals.sort();
        self.inference.sort();
        let (totals, inference) = (&self.totals, &self.inference);
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        println!(
            "{} images from {} with {} (conf {}, iou {}), ONNX Runtime {}",
            n_images,
            dir.display(),
            args.model.display(),
            args.conf,
            args.iou,
            det.library_path().display()
        );
        for c in 0..self.nc {
            let p = tp[c] as f64 / (tp[c] + fp[c]).max(1) as f64;
            let r = tp[c] as f64 / (tp[c] + fn_[c]).max(1) as f64;
            println!(
                "  {:<10} precision {p:.3} recall {r:.3} (tp {} fp {} fn {})",
                det.class_names().name_or_id(c as u32),
                tp[c],
                fp[c],
                fn_[c]
            );
        }
        println!(
            "  piece count per food exactly right in {}/{} images ({:.1} %)",
            self.counts_right,
            n_images,
            100.0 * self.counts_right as f64 / n_images as f64
        );
        println!(
            "  latency: total median {:.1} ms (p90 {:.1}), inference median {:.1} ms",
            ms(totals[totals.len() / 2]),
            ms(totals[totals.len() * 9 / 10]),
            ms(inference[inference.len() / 2])
        );
    }
}
