//! Renders a YOLO-format training or evaluation data set from random plant
//! scenes, until `robochop dataset` is wired to the same library calls.
//!
//! ```text
//! cargo run -p robochop-vision --release --example make_dataset -- \
//!     --out DIR --count N --seed S [--val-fraction F] [--no-augment] [--randomise]
//! ```
//!
//! Scenes: `SceneSpec::random` (1-10 objects by default, every food and
//! fraction), a share of them with no gap between pieces so that touching
//! pieces are in the data. Images: `robochop_hil::dataset::write_dataset`
//! (observe pose with jitter, random lighting, the paper's augmentations
//! unless `--no-augment`; with `--randomise`, the domain randomisation of
//! `DatasetOptions::randomised`: other boards and benches, harsher light,
//! a wandering camera, JPEG artefacts, fruit that is not ours). Distinct `--seed`s give independent images, so a
//! held-out set is simply another seed (see `models/*/MODEL.md`).
//!
//! Besides `write_dataset`'s layout it writes `meta/{train,val}/NNNNNN.txt`
//! (fraction -1: a piece cut by the simulated blade, `--just-cut-fraction`):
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
    /// Share of the scenes in which 1-3 pieces are cut by a simulated blade
    /// first, so sibling pieces lie against each other as they do right
    /// after a cut (random placement never produces that).
    #[arg(long, default_value_t = 0.0)]
    just_cut_fraction: f64,
    /// Domain randomisation (`DatasetOptions::randomised`): boards of other
    /// woods and plastics, benches from white to black, harsher light and
    /// white balance, more sensor noise, a camera 3 cm and 6 degrees off the
    /// observe pose, JPEG artefacts, and up to three unlabelled fruit that
    /// are not ours (oranges, limes, tomatoes, guavas).
    #[arg(long)]
    randomise: bool,
}

/// Cuts up to three random pieces of `scene` in the plant's board world
/// (the blade pressed down through each centroid at a random angle, then
/// lifted), and returns what is on the board afterwards.
fn just_cut(scene: &SceneSpec, rng: &mut ChaCha8Rng, seed: u64) -> Option<Vec<RenderPiece>> {
    use robochop_hil::board_world::{BladeState, BoardWorld, WorldConfig};
    use robochop_hil::camera::RenderScene;
    use robochop_hil::produce::polygon_centroid;
    use robochop_shared::cell::BoardGeometry;
    const DT: f64 = 0.001;
    let mut world = BoardWorld::from_scene(
        scene,
        BoardGeometry::default(),
        WorldConfig::default(),
        seed,
    )
    .ok()?;
    let cuts = rng.random_range(1..=3usize);
    for _ in 0..cuts {
        let n = world.pieces().len();
        if n == 0 {
            break;
        }
        let index = rng.random_range(0..n);
        let [x, y] = polygon_centroid(&world.footprint_board_m(index));
        let yaw = rng.random_range(0.0..std::f64::consts::PI);
        let blade = |z: f64, vz: f64| BladeState {
            edge_centre_board_m: [x, y, z],
            yaw_rad: yaw,
            velocity_board_m_s: [0.0, 0.0, vz],
            length_m: 0.18,
            thickness_m: 0.002,
        };
        let mut z = 0.11;
        while z > -0.0002 {
            z = (z - 0.1 * DT).max(-0.0002);
            world.step(DT, Some(&blade(z, -0.1)));
        }
        while z < 0.12 {
            z += 0.2 * DT;
            world.step(DT, Some(&blade(z, 0.2)));
        }
        for _ in 0..200 {
            world.step(DT, None);
        }
    }
    Some(RenderScene::of_world(&world).pieces)
}

fn main() -> Result<()> {
    let args = Args::parse();
    anyhow::ensure!(
        args.min_objects <= args.max_objects,
        "--min-objects {} is larger than --max-objects {}",
        args.min_objects,
        args.max_objects
    );
    let base_options = if args.randomise {
        DatasetOptions::randomised()
    } else {
        DatasetOptions::default()
    };
    let mut options = DatasetOptions {
        val_fraction: args.val_fraction,
        ..base_options
    };
    if args.no_augment {
        options.augment = AugmentOptions::none();
    }
    let base = RandomSceneConfig {
        object_count: (args.min_objects, args.max_objects),
        ..RandomSceneConfig::default()
    };
    for split in ["train", "val"] {
        let dir = args.out.join("meta").join(split);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut meta_error: Option<anyhow::Error> = None;
    let scene_for = |index: usize, image_seed: u64| -> Vec<RenderPiece> {
        let (pieces, meta) = make_scene(&args, &base, image_seed);
        let split = if is_val(index, args.val_fraction) {
            "val"
        } else {
            "train"
        };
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
        pieces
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
        "make_dataset: {} train + {} val images, boxes per class (apple, cucumber, carrot) {:?}, {} distractors, {:.0} s",
        summary.train_images,
        summary.val_images,
        summary.boxes_per_class,
        summary.distractors,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The scene of the image with seed `image_seed`: the pieces to render and
/// its `meta` lines.
fn make_scene(
    args: &Args,
    base: &RandomSceneConfig,
    image_seed: u64,
) -> (Vec<RenderPiece>, String) {
    // The scene's own stream, separate from the image's (jitter,
    // lighting, augmentations), so neither shifts the other.
    let scene_seed = image_seed ^ 0x5ce4_e5eed_u64;
    let mut rng = ChaCha8Rng::seed_from_u64(scene_seed);
    let touching = args.touching_fraction.clamp(0.0, 1.0);
    let config = RandomSceneConfig {
        min_gap_m: if rng.random::<f64>() < touching {
            0.0
        } else {
            base.min_gap_m
        },
        ..base.clone()
    };
    let scene = SceneSpec::random(scene_seed, &config);
    if rng.random::<f64>() < args.just_cut_fraction.clamp(0.0, 1.0)
        && let Some(pieces) = just_cut(&scene, &mut rng, scene_seed)
    {
        // Pieces the simulated blade cut: the fraction is not tracked (-1).
        let meta = pieces
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let fraction = if p.shape.cuts.is_empty() { 1.0 } else { -1.0 };
                format!("{} {} {}\n", i + 1, p.shape.food.id(), fraction)
            })
            .collect();
        return (pieces, meta);
    }
    let meta = scene
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| format!("{} {} {}\n", i + 1, o.food.id(), o.fraction))
        .collect();
    (scene_pieces(&scene), meta)
}

/// The objects of a scene as render pieces (ids from 1, in scene order).
fn scene_pieces(scene: &SceneSpec) -> Vec<RenderPiece> {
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
}
