//! Wrist-camera renderer and data-set writer: geometry against the pinhole
//! model, appearance, ground truth, determinism, no allocation per frame.

mod render_helpers;
use render_helpers::{observe_camera, piece};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use nalgebra::Point3;
use robochop_hil::camera::{RenderOutput, RenderPiece, RenderScene, Renderer, Variation};
use robochop_hil::dataset::{AugmentOptions, DatasetOptions, write_dataset};
use robochop_hil::produce::{FoodDimensions, signed_area};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::{PinholeIntrinsics, project_board_point};
use robochop_shared::food::FoodClass;

/// Counts heap allocations per thread, so tests running in parallel do not
/// see each other's.
struct CountingAlloc;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: the slot may be gone while the thread is being torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

/// Pixels of instance `k` (scene index), as (index, [r, g, b]).
fn instance_pixels(frame: &RenderOutput, k: usize) -> Vec<(usize, [u8; 3])> {
    frame
        .instance
        .iter()
        .enumerate()
        .filter(|&(_, &id)| id as usize == k + 1)
        .map(|(i, _)| {
            (
                i,
                [frame.rgb[3 * i], frame.rgb[3 * i + 1], frame.rgb[3 * i + 2]],
            )
        })
        .collect()
}

#[test]
fn a_board_point_projects_where_the_pinhole_model_says() {
    let (_, board_t_camera, k) = observe_camera();
    // At the observe pose the camera is 0.58 m above the board centre, image
    // u along board -y and v along board -x.
    let uv =
        project_board_point(&board_t_camera, &k, &Point3::new(0.10, 0.05, 0.0)).expect("in front");
    let expect = [320.0 - 615.0 * 0.05 / 0.58, 240.0 - 615.0 * 0.10 / 0.58];
    assert!(
        (uv[0] - expect[0]).abs() < 1e-6 && (uv[1] - expect[1]).abs() < 1e-6,
        "{uv:?} vs {expect:?}"
    );
    // The raw pinhole: a point 1 m ahead, 0.1 m right, 0.2 m down.
    let uv = k.project(&Point3::new(0.1, 0.2, 1.0)).expect("in front");
    assert_eq!(uv, [320.0 + 61.5, 240.0 + 123.0]);
}

#[test]
fn the_observe_pose_sees_the_whole_walled_board() {
    let (g, board_t_camera, _) = observe_camera();
    for k in [
        PinholeIntrinsics::d415_640x480(),
        PinholeIntrinsics::d415_848x480(),
    ] {
        let centre = project_board_point(&board_t_camera, &k, &Point3::origin()).expect("in front");
        assert!(
            (centre[0] - k.cx).abs() < 5.0 && (centre[1] - k.cy).abs() < 5.0,
            "centre at {centre:?}"
        );
        let [hx, hy] = g.half_extents_m();
        let (ox, oy) = (hx + g.wall_thickness_m, hy + g.wall_thickness_m);
        for (x, y) in [(ox, oy), (ox, -oy), (-ox, oy), (-ox, -oy)] {
            // The outer top corner of the walls: the hardest point to keep in view.
            let uv = project_board_point(&board_t_camera, &k, &Point3::new(x, y, g.wall_height_m))
                .expect("in front");
            assert!(
                k.contains(uv),
                "wall corner ({x}, {y}) at {uv:?} is outside {}x{}",
                k.width,
                k.height
            );
        }
    }
    // The long side of the board runs along the image's long side.
    let k = PinholeIntrinsics::d415_640x480();
    let a =
        project_board_point(&board_t_camera, &k, &Point3::new(0.0, 0.2, 0.0)).expect("in front");
    let b =
        project_board_point(&board_t_camera, &k, &Point3::new(0.0, -0.2, 0.0)).expect("in front");
    assert!((b[0] - a[0]).abs() > 300.0 && (b[1] - a[1]).abs() < 1.0);
}

#[test]
fn an_apple_is_red_and_its_mask_matches_its_footprint() {
    let (geometry, board_t_camera, k) = observe_camera();
    let apple = piece(7, FoodClass::Apple, 1.0, [0.05, 0.08, 0.4]);
    let scene = RenderScene {
        geometry,
        pieces: vec![apple.clone()],
        others: Vec::new(),
    };
    let mut r = Renderer::new();
    let frame = r.render(&scene, &board_t_camera, &k, &Variation::default());
    let px = instance_pixels(frame, 0);
    assert!(!px.is_empty(), "the apple is not in the instance mask");
    let n = px.len() as f64;
    let mean = [0, 1, 2].map(|c| px.iter().map(|(_, p)| p[c] as f64).sum::<f64>() / n);
    assert!(
        mean[0] > 1.6 * mean[1] && mean[0] > 1.6 * mean[2] && mean[0] > 80.0,
        "mean colour {mean:?} is not red"
    );
    // Projected footprint: the outline at the height of the apple's equator,
    // which is where its silhouette comes from.
    let [x, y, yaw] = apple.pose_board;
    let z = apple.shape.whole.axis_height_m();
    let outline: Vec<[f64; 2]> = apple
        .shape
        .footprint_local_m()
        .iter()
        .map(|p| {
            let (s, c) = yaw.sin_cos();
            let pb = Point3::new(x + c * p[0] - s * p[1], y + s * p[0] + c * p[1], z);
            project_board_point(&board_t_camera, &k, &pb).expect("in front")
        })
        .collect();
    let area_px = signed_area(&outline).abs();
    let stats = frame.instance_stats();
    assert_eq!(stats.len(), 1);
    let ratio = stats[0].area_px as f64 / area_px;
    assert!(
        (ratio - 1.0).abs() < 0.15,
        "mask {} px vs projected footprint {area_px:.0} px",
        stats[0].area_px
    );
    assert_eq!(stats[0].area_px as usize, px.len());
    assert_eq!(frame.classes, vec![FoodClass::Apple]);
    assert_eq!(frame.piece_ids, vec![7]);
}

/// Pixels that look like cut apple flesh: cream (red and green close and
/// high, blue a bit lower) rather than red skin or its yellow-green ground.
fn cream_count(frame: &RenderOutput, k: usize) -> usize {
    instance_pixels(frame, k)
        .iter()
        .filter(|(_, [r, g, b])| {
            let (r, g, b) = (*r as f64, *g as f64, *b as f64);
            g > 100.0 && (r - g).abs() < 40.0 && b > 0.6 * g && b < g
        })
        .count()
}

#[test]
fn a_half_apple_turned_to_the_camera_shows_cream_flesh() {
    let (geometry, board_t_camera, k) = observe_camera();
    // The half keeps local y >= 0, its flat face looks along local -y. At
    // board (0.13, 0.17) a yaw that turns local -y towards the board centre
    // shows the face to the camera above the centre.
    let (x, y): (f64, f64) = (0.13, 0.17);
    let toward_centre = (-y).atan2(-x);
    let yaw_facing = toward_centre + core::f64::consts::FRAC_PI_2;
    // Light from the camera's side, so the face is lit as a person would look at it.
    let var = Variation {
        light_azimuth_rad: toward_centre,
        ..Variation::default()
    };
    let mut r = Renderer::new();
    let facing = RenderScene {
        geometry,
        pieces: vec![piece(1, FoodClass::Apple, 0.5, [x, y, yaw_facing])],
        others: Vec::new(),
    };
    let cream_facing = cream_count(r.render(&facing, &board_t_camera, &k, &var), 0);
    let away = RenderScene {
        geometry,
        pieces: vec![piece(
            1,
            FoodClass::Apple,
            0.5,
            [x, y, yaw_facing + core::f64::consts::PI],
        )],
        others: Vec::new(),
    };
    let cream_away = cream_count(r.render(&away, &board_t_camera, &k, &var), 0);
    assert!(
        cream_facing > 150,
        "only {cream_facing} flesh pixels on a face turned to the camera"
    );
    assert!(
        cream_away < cream_facing / 10,
        "{cream_away} flesh pixels with the face turned away"
    );
}

#[test]
fn touching_pieces_get_two_instances() {
    let (geometry, board_t_camera, k) = observe_camera();
    let r_m = FoodDimensions::nominal_shape(FoodClass::Apple).max_radius_m();
    let scene = RenderScene {
        geometry,
        pieces: vec![
            piece(1, FoodClass::Apple, 1.0, [0.0, -r_m, 0.0]),
            piece(2, FoodClass::Apple, 1.0, [0.0, r_m, 1.0]),
            // A cucumber lying against the second apple.
            piece(3, FoodClass::Cucumber, 1.0, [-r_m - 0.02, r_m, 0.0]),
        ],
        others: Vec::new(),
    };
    let mut r = Renderer::new();
    let frame = r.render(&scene, &board_t_camera, &k, &Variation::default());
    let stats = frame.instance_stats();
    assert_eq!(
        stats.iter().map(|s| s.index).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
    let (a, b) = (stats[0].area_px as f64, stats[1].area_px as f64);
    assert!(a > 3000.0 && (a / b - 1.0).abs() < 0.1, "areas {a} and {b}");
    // The two apples meet: their masks share a border on the line between them.
    let w = frame.width as usize;
    let touching = (1..frame.instance.len()).any(|i| {
        let (p, q) = (frame.instance[i - 1], frame.instance[i]);
        i % w != 0 && ((p == 1 && q == 2) || (p == 2 && q == 1))
    });
    assert!(touching, "the apples' masks do not touch");
}

#[test]
fn depth_at_the_board_centre_is_the_camera_height() {
    let (geometry, board_t_camera, k) = observe_camera();
    let mut r = Renderer::new();
    let frame = r.render(
        &RenderScene {
            geometry,
            pieces: vec![],
            others: Vec::new(),
        },
        &board_t_camera,
        &k,
        &Variation::default(),
    );
    let centre = project_board_point(&board_t_camera, &k, &Point3::origin()).expect("in front");
    let i = centre[1].round() as usize * frame.width as usize + centre[0].round() as usize;
    let height = board_t_camera.translation.vector.z;
    assert!(
        (frame.depth_m[i] as f64 - height).abs() < 1e-3,
        "depth {} vs height {height}",
        frame.depth_m[i]
    );
    // An apple under it: depth drops by its height.
    let apple = piece(1, FoodClass::Apple, 1.0, [0.0, 0.0, 0.0]);
    let top = apple.shape.height_m();
    let frame = r.render(
        &RenderScene {
            geometry,
            pieces: vec![apple],
            others: Vec::new(),
        },
        &board_t_camera,
        &k,
        &Variation::default(),
    );
    assert!(
        (frame.depth_m[i] as f64 - (height - top)).abs() < 1e-3,
        "depth {} over the apple",
        frame.depth_m[i]
    );
    assert_eq!(frame.instance[i], 1);
}

fn cluttered(geometry: BoardGeometry) -> RenderScene {
    use FoodClass::*;
    RenderScene {
        geometry,
        pieces: vec![
            piece(1, Apple, 1.0, [0.06, 0.10, 0.3]),
            piece(2, Apple, 0.5, [-0.10, -0.12, 2.5]),
            piece(3, Cucumber, 1.0, [-0.08, 0.05, 0.2]),
            piece(4, Carrot, 1.0, [0.02, -0.12, -0.4]),
            piece(5, Cucumber, 0.5, [-0.11, 0.17, 2.9]),
            piece(6, Carrot, 0.25, [0.12, -0.05, 1.6]),
        ],
        others: Vec::new(),
    }
}

#[test]
fn rendering_is_deterministic() {
    let (geometry, board_t_camera, k) = observe_camera();
    let scene = cluttered(geometry);
    let var = Variation::random(42);
    let mut r = Renderer::new();
    let first = r.render(&scene, &board_t_camera, &k, &var).clone();
    let second = r.render(&scene, &board_t_camera, &k, &var).clone();
    assert!(first == second, "two renders of the same inputs differ");
    let fresh = Renderer::new()
        .render(&scene, &board_t_camera, &k, &var)
        .clone();
    assert!(first == fresh, "a fresh renderer renders differently");
    let other = r
        .render(&scene, &board_t_camera, &k, &Variation::random(43))
        .clone();
    assert!(
        first.rgb != other.rgb && first.instance == other.instance,
        "variation should change colour only"
    );
}

#[test]
fn a_second_frame_allocates_nothing() {
    let (geometry, board_t_camera, k) = observe_camera();
    let scene = cluttered(geometry);
    let var = Variation::default();
    let mut r = Renderer::new();
    r.render(&scene, &board_t_camera, &k, &var);
    let moved = RenderScene {
        geometry,
        pieces: scene
            .pieces
            .iter()
            .map(|p| RenderPiece {
                pose_board: [p.pose_board[0] + 0.01, p.pose_board[1], 0.5],
                ..p.clone()
            })
            .collect(),
        others: Vec::new(),
    };
    let var2 = Variation::random(5);
    let before = allocations();
    r.render(&scene, &board_t_camera, &k, &var);
    r.render(&moved, &board_t_camera, &k, &var2);
    let after = allocations();
    assert_eq!(
        after - before,
        0,
        "rendering allocated {} times after the first frame",
        after - before
    );
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "robochop-camera-test-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn small_options(augment: AugmentOptions) -> DatasetOptions {
    let mut options = DatasetOptions {
        augment,
        val_fraction: 0.34,
        ..DatasetOptions::default()
    };
    // Half resolution keeps the test quick; same field of view.
    options.camera.intrinsics = PinholeIntrinsics::d415_320x240();
    options
}

fn labels(dir: &std::path::Path) -> Vec<(String, Vec<Vec<f64>>)> {
    let mut out = Vec::new();
    for split in ["train", "val"] {
        let mut names: Vec<_> = std::fs::read_dir(dir.join("labels").join(split))
            .expect("labels folder")
            .map(|e| e.expect("entry").path())
            .collect();
        names.sort();
        for path in names {
            let text = std::fs::read_to_string(&path).expect("label file");
            let rows = text
                .lines()
                .map(|l| {
                    l.split_whitespace()
                        .map(|v| v.parse::<f64>().expect("a number"))
                        .collect::<Vec<_>>()
                })
                .collect();
            out.push((
                path.file_name()
                    .expect("name")
                    .to_string_lossy()
                    .into_owned(),
                rows,
            ));
        }
    }
    out
}

#[test]
fn the_dataset_is_yolo_shaped_and_flips_move_the_labels() {
    let dir = temp_dir("plain");
    let scenes = |i: usize, _seed: u64| -> Vec<RenderPiece> {
        let mut pieces = cluttered(BoardGeometry::default()).pieces;
        pieces.truncate(3 + i % 3);
        pieces
    };
    let mut calls = Vec::new();
    let summary = write_dataset(
        &dir,
        3,
        11,
        &small_options(AugmentOptions::none()),
        scenes,
        |done, total| calls.push((done, total)),
    )
    .expect("writes");
    assert_eq!(calls, vec![(1, 3), (2, 3), (3, 3)]);
    assert_eq!(summary.train_images + summary.val_images, 3);
    assert!(summary.val_images >= 1 && summary.train_images >= 1);
    let yaml = std::fs::read_to_string(dir.join("data.yaml")).expect("data.yaml");
    assert!(
        yaml.contains("names: {0: apple, 1: cucumber, 2: carrot}"),
        "{yaml}"
    );
    assert!(yaml.contains("train: images/train") && yaml.contains("val: images/val"));
    let plain = labels(&dir);
    assert_eq!(plain.len(), 3);
    for (name, rows) in &plain {
        assert!(rows.len() >= 3, "{name}: {rows:?}");
        for row in rows {
            assert_eq!(row.len(), 5, "{name}: {row:?}");
            assert!(row[0] == 0.0 || row[0] == 1.0 || row[0] == 2.0);
            assert!(
                row[1..].iter().all(|v| (0.0..=1.0).contains(v)),
                "{name}: {row:?}"
            );
        }
        let split = if dir
            .join("images/train")
            .join(name.replace(".txt", ".png"))
            .exists()
        {
            "train"
        } else {
            "val"
        };
        let stem = name.trim_end_matches(".txt");
        assert!(
            dir.join("images")
                .join(split)
                .join(format!("{stem}.png"))
                .exists()
        );
        assert!(
            dir.join("masks")
                .join(split)
                .join(format!("{stem}.png"))
                .exists()
        );
        let mask_txt =
            std::fs::read_to_string(dir.join("masks").join(split).join(format!("{stem}.txt")))
                .expect("mask txt");
        assert_eq!(mask_txt.lines().count(), rows.len());
    }
    // Same seed with every flip: the boxes mirror.
    let flipped_dir = temp_dir("flipped");
    let flips = AugmentOptions {
        flip_horizontal_prob: 1.0,
        flip_vertical_prob: 1.0,
        ..AugmentOptions::none()
    };
    write_dataset(
        &flipped_dir,
        3,
        11,
        &small_options(flips),
        scenes,
        |_, _| {},
    )
    .expect("writes");
    let flipped = labels(&flipped_dir);
    for ((_, a), (_, b)) in plain.iter().zip(&flipped) {
        assert_eq!(a.len(), b.len());
        for (ra, rb) in a.iter().zip(b) {
            assert_eq!(ra[0], rb[0]);
            assert!(
                (ra[1] - (1.0 - rb[1])).abs() < 1e-5 && (ra[2] - (1.0 - rb[2])).abs() < 1e-5,
                "{ra:?} vs {rb:?}"
            );
            assert!((ra[3] - rb[3]).abs() < 1e-5 && (ra[4] - rb[4]).abs() < 1e-5);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&flipped_dir);
}

#[test]
fn augmented_dataset_images_decode() {
    let dir = temp_dir("augmented");
    let scenes = |_: usize, _: u64| cluttered(BoardGeometry::default()).pieces;
    write_dataset(
        &dir,
        2,
        3,
        &small_options(AugmentOptions::default()),
        scenes,
        |_, _| {},
    )
    .expect("writes");
    let img = image::open(dir.join("images/train/000000.png"))
        .expect("decodes")
        .to_rgb8();
    assert_eq!(img.dimensions(), (320, 240));
    let mask = image::open(dir.join("masks/train/000000.png"))
        .expect("decodes")
        .to_luma16();
    let ids: std::collections::BTreeSet<u16> = mask.pixels().map(|p| p.0[0]).collect();
    assert!(ids.contains(&0) && ids.len() >= 5, "mask ids {ids:?}");
    let bad = write_dataset(
        &dir,
        1,
        3,
        &DatasetOptions {
            val_fraction: 2.0,
            ..small_options(AugmentOptions::none())
        },
        scenes,
        |_, _| {},
    );
    assert!(bad.is_err());
    let _ = std::fs::remove_dir_all(&dir);
}
