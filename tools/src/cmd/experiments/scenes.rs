//! The suites' scenes: random cluttered scenes drawn from a seed, and the
//! detections a perfect camera would report on them (what the cut rules
//! are asked about when a target or a piece is drawn).

use anyhow::Result;
use robochop_hil::board_world::{BoardWorld, WorldConfig};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_rt::planner::cut_plan::CutPoint;
use robochop_rt::planner::geometry::signed_area;
use robochop_rt::planner::goals::CutStyle;
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::seams::reachable_pieces;
use robochop_rt::planner::seams::with_outline;
use robochop_shared::cell::BoardGeometry;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections};

use super::derive_seed;

/// A random scene of `foods` like the paper's, drawn again (up to 16 times,
/// from seeds derived from `seed`) while it holds no food: such a scene
/// would have no goal.
pub(super) fn random_scene_with_food(seed: u64, foods: &[FoodClass]) -> SceneSpec {
    let config = RandomSceneConfig {
        foods: foods.to_vec(),
        ..RandomSceneConfig::default()
    };
    let mut scene = SceneSpec::default();
    for k in 0..16u64 {
        scene = SceneSpec::random(derive_seed(seed, &[k]), &config);
        if !scene.objects.is_empty() {
            break;
        }
    }
    scene
}

/// A scene of one piece of `food` (the paper's sizes, whole to 1/8, a
/// random pose inside the walls) that the cut rules can make at least
/// `pieces` pieces of in `style` with perfect cuts through each piece's
/// centroid (the paper's rule, so the draws do not follow the loop's own
/// cut point). A piece below the minimum size, or longer than the blade
/// along the cut, is drawn again, up to 32 draws; how many draws were
/// refused comes with it.
pub(super) fn one_piece_scene(
    seed: u64,
    food: FoodClass,
    style: CutStyle,
    pieces: u32,
    loop_config: &LoopConfig,
) -> Result<(SceneSpec, u32)> {
    let mut scene = SceneSpec::default();
    let mut redrawn = 0;
    for k in 0..32u64 {
        let draw_seed = if k == 0 {
            seed
        } else {
            derive_seed(seed, &[0x51CE, k])
        };
        scene = SceneSpec::random(
            draw_seed,
            &RandomSceneConfig {
                object_count: (1, 1),
                foods: vec![food],
                ..RandomSceneConfig::default()
            },
        );
        let ideal = ideal_detections(&scene, draw_seed)?;
        if reachable_pieces(&ideal, food, style, CutPoint::Centroid, loop_config, pieces) >= pieces
        {
            break;
        }
        redrawn += 1;
    }
    Ok((scene, redrawn))
}

/// The scene's pieces as a perfect camera would report them: the true
/// outlines, areas and centroids, before anything moves.
pub(super) fn ideal_detections(scene: &SceneSpec, seed: u64) -> Result<Detections> {
    let world = BoardWorld::from_scene(
        scene,
        BoardGeometry::default(),
        WorldConfig::default(),
        seed,
    )?;
    let mut d = Detections::new(0, 0.0);
    for piece in world.truth().pieces {
        let mut template = DetectedObject {
            confidence: 1.0,
            centroid_board_m: [0.0, 0.0, (0.5 * piece.height_m) as f32],
            ..DetectedObject::default()
        };
        template.set_food_class(piece.food);
        let area = signed_area(&piece.polygon_board_m).abs();
        let object = with_outline(&template, &piece.polygon_board_m, area);
        d.push(object).map_err(|_| {
            anyhow::anyhow!("the scene has more pieces than a detections message holds")
        })?;
    }
    Ok(d)
}
