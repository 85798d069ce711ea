//! Renders a YOLO-format training or evaluation data set from random plant
//! scenes, until `robochop dataset` is wired to the same library calls.
//!
//! ```text
//! cargo run -p robochop-vision --release --example make_dataset -- \
//!     --out DIR --count N --seed S [--val-fraction F] [--no-augment]
//! ```
//!
//! Scenes: `SceneSpec::random` (1-10 objects by default, every food and
//! fraction), a share of them with no gap between pieces so that touching
//! pieces are in the data. Images: `robochop_hil::dataset::write_dataset`
//! (observe pose with jitter, random lighting, the paper's augmentations
//! unless `--no-augment`). Distinct `--seed`s give independent images, so a
//! held-out set is simply another seed (see `models/*/MODEL.md`).
//!
//! Besides `write_dataset`'s layout it writes `meta/{train,val}/NNNNNN.txt`:
//! one `instance_id class_id fraction` line per scene object (instance ids
//! as in `masks/`), so an evaluation can score whole and cut pieces apart.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_hil::camera::RenderPiece;
use robochop_hil::dataset::{AugmentOptions, DatasetOptions, is_val, write_dataset};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};

/// Command-line options.
#[derive(Debug, Parser)]
#[command(about = "Render a YOLO data set of random RoboChop scenes")]
struct Args {
    /// Output folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Number of images.
    #[arg(long)]
    count: usize,
    /// Seed of the whole set; every image and scene derives from it.
    #[arg(long)]
    seed: u64,
    /// Fraction of the images in the validation split (1.0 for a held-out
    /// evaluation set).
    #[arg(long, default_value_t = 0.1)]
    val_fraction: f64,
    /// Fewest objects a scene tries to place.
    #[arg(long, default_value_t = 1)]
    min_objects: usize,
    /// Most objects a scene tries to place.
    #[arg(long, default_value_t = 10)]
    max_objects: usize,
    /// Share of scenes whose pieces may touch (no gap between footprints).
    #[arg(long, default_value_t = 0.3)]
    touching_fraction: f64,
    /// Render without the training augmentations (flips, saturation, blur,
    /// noise): what an evaluation set should look like.
    #[arg(long)]
    no_augment: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    anyhow::ensure!(
        args.min_objects <= args.max_objects,
        "--min-objects {} is larger than --max-objects {}",
        args.min_objects,
        args.max_objects
    );
    let mut options = DatasetOptions {
        val_fraction: args.val_fraction,
        ..DatasetOptions::default()
    };
    if args.no_augment {
        options.augment = AugmentOptions::none();
    }
    let base = RandomSceneConfig {
        object_count: (args.min_objects, args.max_objects),
        ..RandomSceneConfig::default()
    };
    let touching = args.touching_fraction.clamp(0.0, 1.0);
    for split in ["train", "val"] {
        let dir = args.out.join("meta").join(split);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut meta_error: Option<anyhow::Error> = None;
    let scene_for = |index: usize, image_seed: u64| -> Vec<RenderPiece> {
        // The scene's own stream, separate from the image's (jitter,
        // lighting, augmentations), so neither shifts the other.
        let scene_seed = image_seed ^ 0x5ce4_e5eed_u64;
        let mut rng = ChaCha8Rng::seed_from_u64(scene_seed);
        let config = RandomSceneConfig {
            min_gap_m: if rng.random::<f64>() < touching {
                0.0
            } else {
                base.min_gap_m
            },
            ..base.clone()
        };
        let scene = SceneSpec::random(scene_seed, &config);
        let split = if is_val(index, args.val_fraction) {
            "val"
        } else {
            "train"
        };
        let meta: String = scene
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| format!("{} {} {}\n", i + 1, o.food.id(), o.fraction))
            .collect();
        let path = args
            .out
            .join("meta")
            .join(split)
            .join(format!("{index:06}.txt"));
        if let Err(e) = std::fs::write(&path, meta)
            && meta_error.is_none()
        {
            meta_error = Some(anyhow::Error::new(e).context(format!("writing {}", path.display())));
        }
        scene
            .objects
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                let shape = o.piece_shape().ok()?;
                let pose_board = o.pose_board(&shape);
                Some(RenderPiece {
                    id: i as u32 + 1,
                    shape,
                    pose_board,
                })
            })
            .collect()
    };
    let started = std::time::Instant::now();
    let summary = write_dataset(
        &args.out,
        args.count,
        args.seed,
        &options,
        scene_for,
        |done, total| {
            if done % 100 == 0 || done == total {
                eprintln!(
                    "make_dataset: {done}/{total} images, {:.0} s",
                    started.elapsed().as_secs_f64()
                );
            }
        },
    )
    .with_context(|| format!("writing the data set under {}", args.out.display()))?;
    if let Some(e) = meta_error {
        return Err(e);
    }
    eprintln!(
        "make_dataset: {} train + {} val images, boxes per class (apple, cucumber, carrot) {:?}, {:.0} s",
        summary.train_images,
        summary.val_images,
        summary.boxes_per_class,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
