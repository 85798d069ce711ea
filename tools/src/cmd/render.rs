//! `robochop render`: the observation view of a scene, with ground truth.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use robochop_hil::board_world::{BoardWorld, WorldConfig};
use robochop_hil::camera::{self, RenderScene, Renderer, Variation};
use robochop_hil::scene::SceneSpec;
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::WristCamera;
use serde::Serialize;

use crate::output::BadInput;

/// Arguments of `robochop render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Scene file (TOML).
    #[arg(long)]
    scene: PathBuf,
    /// Output image (PNG).
    #[arg(long)]
    out: PathBuf,
    /// Also write the ground truth as JSON here.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Seed of the lighting and sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// One visible piece in the truth file.
#[derive(Debug, Serialize)]
struct TruthObject {
    food: String,
    fraction: f64,
    centroid_m: [f64; 2],
    bbox_px: [u32; 4],
    area_px: u64,
}

#[derive(Debug, Serialize)]
struct TruthFile {
    objects: Vec<TruthObject>,
}

/// Render a scene from the observe pose.
pub fn run(args: &RenderArgs) -> Result<ExitCode> {
    if args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.eq_ignore_ascii_case("png"))
        != Some(true)
    {
        return Err(BadInput(format!(
            "--out {}: the image must be a .png file",
            args.out.display()
        ))
        .into());
    }
    let scene = SceneSpec::from_file(&args.scene)?;
    let geometry = BoardGeometry::default();
    let world = BoardWorld::from_scene(&scene, geometry, WorldConfig::default(), args.seed)?;
    let render_scene = RenderScene::of_world(&world);
    let cam = WristCamera::default();
    let board_t_camera = cam.board_t_camera(
        &geometry,
        &robochop_shared::cell::default_observe_flange_pose_base(),
    );
    let variation = if args.seed == 0 {
        Variation::default()
    } else {
        Variation::random(args.seed)
    };
    let mut renderer = Renderer::new();
    let out = renderer.render(&render_scene, &board_t_camera, &cam.intrinsics, &variation);
    camera::save_rgb_png(&args.out, out.width, out.height, &out.rgb)?;
    eprintln!(
        "wrote {} ({}x{}, {} pieces)",
        args.out.display(),
        out.width,
        out.height,
        render_scene.pieces.len()
    );
    if let Some(path) = &args.truth {
        let truth = world.truth();
        let stats = out.instance_stats();
        let objects = stats
            .iter()
            .filter(|s| s.area_px > 0)
            .filter_map(|s| {
                let piece = truth.pieces.get(s.index)?;
                Some(TruthObject {
                    food: piece.food.name().to_string(),
                    fraction: piece.fraction_of_whole,
                    centroid_m: piece.centroid_board_m,
                    bbox_px: s.bbox_px,
                    area_px: s.area_px as u64,
                })
            })
            .collect();
        let text = serde_json::to_string_pretty(&TruthFile { objects })?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
