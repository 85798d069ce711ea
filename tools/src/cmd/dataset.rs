//! `robochop dataset`: a YOLO-format detection data set (images, labels,
//! data.yaml) plus instance masks, from seeded random scenes rendered by the
//! plant's camera, with the paper's augmentations (and, with `--randomise`,
//! the data set's domain randomisation).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use robochop_hil::board_world::{BoardWorld, WorldConfig};
use robochop_hil::camera::RenderScene;
use robochop_hil::dataset::{DatasetOptions, write_dataset};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};

use crate::output::BadInput;

/// Arguments of `robochop dataset`.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// Output folder (created; existing files are overwritten).
    #[arg(long)]
    out: PathBuf,
    /// Number of images.
    #[arg(long)]
    count: usize,
    /// Seed of the scenes, lighting and augmentations.
    #[arg(long)]
    seed: u64,
    /// Share of the images kept for validation.
    #[arg(long, default_value_t = 0.1)]
    val_fraction: f64,
    /// Domain randomisation: boards of other woods and plastics, benches
    /// from white to black, harsher light, a camera 3 cm and 6 degrees off
    /// the observe pose, JPEG artefacts, and unlabelled fruit that is not
    /// ours (oranges, limes, tomatoes, guavas).
    #[arg(long)]
    randomise: bool,
}

/// Write the data set.
pub fn run(args: &DatasetArgs) -> Result<ExitCode> {
    if args.count == 0 {
        return Err(BadInput("--count must be at least 1".into()).into());
    }
    if !(0.0..=1.0).contains(&args.val_fraction) {
        return Err(BadInput(format!(
            "--val-fraction {} must be within [0, 1]",
            args.val_fraction
        ))
        .into());
    }
    let options = DatasetOptions {
        val_fraction: args.val_fraction,
        ..if args.randomise {
            DatasetOptions::randomised()
        } else {
            DatasetOptions::default()
        }
    };
    let scene_config = RandomSceneConfig::default();
    let bar = ProgressBar::new(args.count as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} images, {elapsed} elapsed, {eta} left",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message("rendering");
    let geometry = options.geometry;
    let summary = write_dataset(
        &args.out,
        args.count,
        args.seed,
        &options,
        |_, image_seed| {
            let scene = SceneSpec::random(image_seed, &scene_config);
            // Settle the scene in the world first, as the board would hold it.
            match BoardWorld::from_scene(&scene, geometry, WorldConfig::default(), image_seed) {
                Ok(world) => RenderScene::of_world(&world).pieces,
                Err(_) => Vec::new(),
            }
        },
        |done, _| bar.set_position(done as u64),
    )?;
    bar.finish_with_message("done");
    eprintln!(
        "wrote {}: {} train + {} val images; boxes apple {}, cucumber {}, carrot {}; {} distractors",
        summary.out_dir.display(),
        summary.train_images,
        summary.val_images,
        summary.boxes_per_class[0],
        summary.boxes_per_class[1],
        summary.boxes_per_class[2],
        summary.distractors
    );
    Ok(ExitCode::SUCCESS)
}
