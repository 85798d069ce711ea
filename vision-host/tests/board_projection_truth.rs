//! Pixel -> board projection against the plant's ground truth: random
//! scenes rendered by `robochop_hil` from the observe pose; each piece's
//! true instance mask gives a centroid pixel (as the vision would compute
//! it from a perfect mask), which is projected onto the plane at the
//! piece's half height and compared with the piece's true footprint
//! centroid on the board.
//!
//! The vision side only uses what it would have on the robot: the
//! intrinsics, the hand-eye transform, the board placement (configuration)
//! and the EE pose from the frame header. The truth is only compared with.

use nalgebra::Point3;
use robochop_hil::camera::{RenderPiece, RenderScene, Renderer, Variation};
use robochop_hil::scene::{RandomSceneConfig, SceneSpec};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::{
    PinholeIntrinsics, WristCamera, default_observe_flange_pose_base, project_board_point,
};
use robochop_shared::messages::{FrameHeader, PixelFormat};
use robochop_shared::model::{BladeDimensions, Tool};
use robochop_vision::board_projection::{
    BoardProjector, nominal_half_height_m, pose_from_column_major,
};
use robochop_vision::mask_geometry::{BinaryMask, GeometryConfig, MaskGeometry};

struct Errors {
    /// The true centroid (footprint centroid at half height) projected into
    /// the image by the plant's own camera model, then back by the vision.
    round_trip_mm: Vec<f64>,
    /// Same, back onto the nominal half height of the food.
    round_trip_nominal_mm: Vec<f64>,
    /// Silhouette centroid of the true mask, back onto the true half height.
    true_height_mm: Vec<f64>,
    nominal_height_mm: Vec<f64>,
    board_plane_mm: Vec<f64>,
}

/// A projector built from the plant's own camera, tool and board.
fn plant_projector() -> BoardProjector {
    let geometry = BoardGeometry::default();
    let camera = WristCamera::default();
    let tool = Tool::blade(&BladeDimensions::default());
    let k = camera.intrinsics;
    BoardProjector::new(
        PinholeIntrinsics {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
        },
        BoardProjector::ee_t_camera_from_flange(&tool.flange_t_tcp, &camera.flange_t_camera()),
        BoardProjector::base_t_board_from(geometry.origin_in_base_m, geometry.yaw_in_base_deg),
        geometry.half_extents_m(),
    )
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn run(seeds: std::ops::Range<u64>) -> Errors {
    let geometry = BoardGeometry::default();
    let camera = WristCamera::default();
    let base_t_flange = default_observe_flange_pose_base();
    let tool = Tool::blade(&BladeDimensions::default());
    // What the plant puts in the frame header: the TCP pose.
    let o_t_ee = base_t_flange * tool.flange_t_tcp;
    let mut header = FrameHeader::new(640, 480, PixelFormat::Rgb8);
    header
        .o_t_ee_at_capture
        .copy_from_slice(o_t_ee.to_homogeneous().as_slice());

    // The vision's configuration.
    let k = camera.intrinsics;
    let projector = plant_projector();
    let pose = pose_from_column_major(&header.o_t_ee_at_capture).expect("rigid pose");

    let board_t_camera = camera.board_t_camera(&geometry, &base_t_flange);
    let mut renderer = Renderer::new();
    let mut errors = Errors {
        round_trip_mm: Vec::new(),
        round_trip_nominal_mm: Vec::new(),
        true_height_mm: Vec::new(),
        nominal_height_mm: Vec::new(),
        board_plane_mm: Vec::new(),
    };
    for seed in seeds {
        let spec = SceneSpec::random(seed, &RandomSceneConfig::default());
        let pieces: Vec<(RenderPiece, [f64; 2], f64)> = spec
            .objects
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                let shape = o.piece_shape().ok()?;
                let pose_board = o.pose_board(&shape);
                let h = shape.height_m();
                Some((
                    RenderPiece {
                        id: i as u32 + 1,
                        shape,
                        pose_board,
                    },
                    [o.x_m, o.y_m],
                    h,
                ))
            })
            .collect();
        let scene = RenderScene {
            geometry,
            pieces: pieces.iter().map(|p| p.0.clone()).collect(),
            others: Vec::new(),
        };
        let frame = renderer.render(&scene, &board_t_camera, &k, &Variation::default());
        for (index, (piece, truth_xy, height_m)) in pieces.iter().enumerate() {
            let id = (index + 1) as u16;
            let mask = BinaryMask::from_instance(k.width, k.height, &frame.instance, id)
                .expect("mask size");
            let touches_border = (0..k.width as i64)
                .any(|u| mask.get(u, 0) || mask.get(u, k.height as i64 - 1))
                || (0..k.height as i64).any(|v| mask.get(0, v) || mask.get(k.width as i64 - 1, v));
            let Some(g) = MaskGeometry::compute(&mask, &GeometryConfig::default()) else {
                continue;
            };
            // Cut-off silhouettes (image edge) have no meaningful centroid.
            if touches_border || g.area_px < 200 {
                continue;
            }
            let half = 0.5 * height_m;
            let truth_px = project_board_point(
                &board_t_camera,
                &k,
                &Point3::new(truth_xy[0], truth_xy[1], half),
            )
            .expect("in front of the camera");
            for (h, out) in [
                (half, &mut errors.round_trip_mm),
                (
                    nominal_half_height_m(piece.shape.food),
                    &mut errors.round_trip_nominal_mm,
                ),
            ] {
                let p = projector
                    .pixel_to_board(truth_px, &pose, h)
                    .expect("ray hits the plane");
                out.push(1000.0 * (p.x - truth_xy[0]).hypot(p.y - truth_xy[1]));
            }
            let err = |h: f64| -> f64 {
                let p: Point3<f64> = projector
                    .pixel_to_board(g.centroid_px, &pose, h)
                    .expect("ray hits the plane");
                1000.0 * (p.x - truth_xy[0]).hypot(p.y - truth_xy[1])
            };
            errors.true_height_mm.push(err(0.5 * height_m));
            errors
                .nominal_height_mm
                .push(err(nominal_half_height_m(piece.shape.food)));
            errors.board_plane_mm.push(err(0.0));
        }
    }
    errors
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn true_centroids_project_back_within_5_mm() {
    let e = run(0..12);
    let n = e.round_trip_mm.len();
    assert!(n > 30, "too few pieces: {n}");
    eprintln!(
        "board projection over {n} pieces: true centroid pixel back onto its half height: \
         max {:.4} mm; onto the nominal half height of its food: mean {:.2} max {:.2} mm",
        max(&e.round_trip_mm),
        mean(&e.round_trip_nominal_mm),
        max(&e.round_trip_nominal_mm),
    );
    // The chain (intrinsics, hand-eye, tool, EE pose from the header,
    // board placement) is exact.
    assert!(
        max(&e.round_trip_mm) < 0.01,
        "{:.4} mm",
        max(&e.round_trip_mm)
    );
    // Guessing the height from the food costs a few millimetres at most.
    assert!(
        max(&e.round_trip_nominal_mm) < 5.0,
        "{:.2} mm",
        max(&e.round_trip_nominal_mm)
    );
}

#[test]
fn silhouette_centroids_land_near_the_true_centroids() {
    let e = run(0..12);
    eprintln!(
        "silhouette centroid over {} pieces, onto the true half height: mean {:.2} p95 {:.2} max {:.2} mm; \
         nominal half height: mean {:.2} p95 {:.2} max {:.2} mm; board plane: mean {:.2} max {:.2} mm",
        e.true_height_mm.len(),
        mean(&e.true_height_mm),
        percentile(&e.true_height_mm, 0.95),
        max(&e.true_height_mm),
        mean(&e.nominal_height_mm),
        percentile(&e.nominal_height_mm, 0.95),
        max(&e.nominal_height_mm),
        mean(&e.board_plane_mm),
        max(&e.board_plane_mm),
    );
    // Whole pieces and most cut ones are within 5 mm. Tall cut apple
    // pieces far off axis are not: their vertical cut faces show in the
    // silhouette on one side only (up to ~7 mm seen); depth removes that.
    assert!(percentile(&e.true_height_mm, 0.95) < 5.0);
    assert!(percentile(&e.nominal_height_mm, 0.95) < 6.0);
    assert!(max(&e.true_height_mm) < 10.0);
    // The board plane itself is clearly worse: why the half height.
    assert!(mean(&e.board_plane_mm) > 2.0 * mean(&e.true_height_mm));
}
