//! Domain randomisation: distractors are drawn but never labelled, a
//! randomised look changes colours only, and a randomised data set labels
//! exactly our food.

mod render_helpers;
use render_helpers::{observe_camera, piece};
use std::path::{Path, PathBuf};

use robochop_hil::camera::{
    Distractor, DistractorKind, RenderOutput, RenderScene, Renderer, Variation,
};
use robochop_hil::dataset::{
    AugmentOptions, DatasetOptions, Randomisation, jpeg_round_trip, write_dataset,
};
use robochop_shared::cell::{BoardGeometry, PinholeIntrinsics};
use robochop_shared::food::FoodClass;

fn scene(geometry: BoardGeometry, others: Vec<Distractor>) -> RenderScene {
    RenderScene {
        geometry,
        pieces: vec![
            piece(1, FoodClass::Apple, 1.0, [0.06, 0.10, 0.3]),
            piece(2, FoodClass::Carrot, 1.0, [0.02, -0.12, -0.4]),
        ],
        others,
    }
}

fn orange_at(board_xy_m: [f64; 2]) -> Distractor {
    Distractor {
        kind: DistractorKind::Orange,
        radius_m: 0.037,
        board_xy_m,
        seed: 9,
    }
}

/// Mean colour of the pixels `keep` selects.
fn mean_colour(frame: &RenderOutput, keep: impl Fn(usize) -> bool) -> ([f64; 3], usize) {
    let mut sum = [0.0; 3];
    let mut n = 0;
    for (i, p) in frame.rgb.chunks_exact(3).enumerate() {
        if keep(i) {
            for c in 0..3 {
                sum[c] += p[c] as f64;
            }
            n += 1;
        }
    }
    (sum.map(|s| s / n.max(1) as f64), n)
}

#[test]
fn a_distractor_is_drawn_and_shadows_but_is_never_an_instance() {
    let (geometry, board_t_camera, k) = observe_camera();
    let var = Variation::default();
    let mut r = Renderer::new();
    let bare = r
        .render(&scene(geometry, vec![]), &board_t_camera, &k, &var)
        .clone();
    let with = r
        .render(
            &scene(geometry, vec![orange_at([-0.08, -0.02])]),
            &board_t_camera,
            &k,
            &var,
        )
        .clone();
    assert_eq!(
        with.instance, bare.instance,
        "the orange became an instance"
    );
    assert_eq!(with.classes, bare.classes);
    assert_eq!(with.piece_ids, bare.piece_ids);
    // It is there in depth and colour: nearer than the board, and orange.
    let nearer = |i: usize| with.depth_m[i] < bare.depth_m[i] - 0.005;
    let (colour, px) = mean_colour(&with, nearer);
    assert!(px > 1000, "the orange covers only {px} px");
    assert!(
        colour[0] > 1.3 * colour[1] && colour[1] > 1.3 * colour[2],
        "mean colour {colour:?} is not orange"
    );
    // Its shadow darkens board pixels it does not cover.
    let (mut darker, board_px) = (0, bare.depth_m.len());
    for i in 0..board_px {
        let lum = |f: &RenderOutput| {
            f.rgb[3 * i..3 * i + 3]
                .iter()
                .map(|&c| c as i32)
                .sum::<i32>()
        };
        if !nearer(i) && bare.instance[i] == 0 && lum(&with) + 30 < lum(&bare) {
            darker += 1;
        }
    }
    assert!(darker > 100, "only {darker} px in the orange's shadow");
}

#[test]
fn each_distractor_kind_has_its_own_colour() {
    let (geometry, board_t_camera, k) = observe_camera();
    let mut r = Renderer::new();
    let mut colours = Vec::new();
    for kind in DistractorKind::ALL {
        let d = Distractor {
            kind,
            ..orange_at([-0.08, -0.02])
        };
        let bare_depth = r
            .render(
                &scene(geometry, vec![]),
                &board_t_camera,
                &k,
                &Variation::default(),
            )
            .depth_m
            .clone();
        let frame = r.render(
            &scene(geometry, vec![d]),
            &board_t_camera,
            &k,
            &Variation::default(),
        );
        let (c, px) = mean_colour(frame, |i| frame.depth_m[i] < bare_depth[i] - 0.005);
        assert!(px > 1000, "{kind:?}: {px} px");
        colours.push((kind, c));
    }
    for (a, (ka, ca)) in colours.iter().enumerate() {
        for (kb, cb) in &colours[..a] {
            let gap: f64 = (0..3).map(|c| (ca[c] - cb[c]).abs()).sum();
            assert!(gap > 40.0, "{ka:?} {ca:?} looks like {kb:?} {cb:?}");
        }
    }
    // A tomato is red (an apple's confuser), a lime green.
    let of = |kind| {
        colours
            .iter()
            .find(|(k, _)| *k == kind)
            .expect("rendered")
            .1
    };
    let (tomato, lime) = (of(DistractorKind::Tomato), of(DistractorKind::Lime));
    assert!(tomato[0] > 2.0 * tomato[1], "tomato {tomato:?}");
    assert!(
        lime[1] > lime[0] && lime[1] > 1.5 * lime[2],
        "lime {lime:?}"
    );
}

#[test]
fn a_randomised_look_changes_colours_only_and_varies_widely() {
    let (geometry, board_t_camera, k) = observe_camera();
    let scene = scene(geometry, vec![]);
    let mut r = Renderer::new();
    let plant = r
        .render(&scene, &board_t_camera, &k, &Variation::default())
        .clone();
    // The board's middle, away from the pieces: its mean brightness.
    let centre = |f: &RenderOutput| {
        let (w, h) = (f.width as usize, f.height as usize);
        let mut sum = 0.0;
        for v in h / 2 - 10..h / 2 + 10 {
            for u in w / 2 - 10..w / 2 + 10 {
                let i = v * w + u;
                sum += f.rgb[3 * i..3 * i + 3]
                    .iter()
                    .map(|&c| c as f64)
                    .sum::<f64>()
                    / 3.0;
            }
        }
        sum / 400.0
    };
    let mut brightness = Vec::new();
    let mut plain_boards = 0;
    for seed in 0..12 {
        let var = Variation::randomised(seed);
        plain_boards += var.board_plain_srgb.is_some() as usize;
        let frame = r.render(&scene, &board_t_camera, &k, &var);
        assert_eq!(frame.instance, plant.instance, "seed {seed}");
        assert_eq!(frame.depth_m, plant.depth_m, "seed {seed}");
        brightness.push(centre(frame));
    }
    let (lo, hi) = brightness
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &b| (lo.min(b), hi.max(b)));
    assert!(
        hi - lo > 80.0,
        "board brightness only {lo:.0}-{hi:.0}: {brightness:?}"
    );
    assert!(
        (1..12).contains(&plain_boards),
        "{plain_boards} of 12 boards plain"
    );
    // The plant's own looks keep the plant's board and bench.
    for seed in 0..5 {
        let v = Variation::random(seed);
        let d = Variation::default();
        assert_eq!(
            (v.board_tint, v.board_plain_srgb, v.bench_srgb),
            (d.board_tint, d.board_plain_srgb, d.bench_srgb)
        );
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "robochop-randomisation-test-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Half resolution keeps the tests quick; same field of view.
fn small(options: DatasetOptions) -> DatasetOptions {
    let mut options = DatasetOptions {
        val_fraction: 0.0,
        augment: AugmentOptions::none(),
        ..options
    };
    options.camera.intrinsics = PinholeIntrinsics::d415_320x240();
    options
}

fn read(dir: &Path, kind: &str, stem: &str) -> String {
    std::fs::read_to_string(dir.join(kind).join("train").join(stem)).expect("written")
}

#[test]
fn a_randomised_dataset_labels_our_food_and_nothing_else() {
    let dir = temp_dir("full");
    let pieces = |_: usize, _: u64| scene(BoardGeometry::default(), vec![]).pieces;
    let summary = write_dataset(
        &dir,
        6,
        21,
        &small(DatasetOptions::randomised()),
        pieces,
        |_, _| {},
    )
    .expect("writes");
    assert!(summary.distractors > 0, "{summary:?}");
    for i in 0..6 {
        let mask = image::open(dir.join(format!("masks/train/{i:06}.png")))
            .expect("decodes")
            .to_luma16();
        let ids: std::collections::BTreeSet<u16> = mask.pixels().map(|p| p.0[0]).collect();
        assert!(ids.iter().all(|&id| id <= 2), "image {i}: mask ids {ids:?}");
        let boxes = read(&dir, "labels", &format!("{i:06}.txt"));
        let classes: Vec<&str> = boxes.lines().filter_map(|l| l.split(' ').next()).collect();
        // The camera wanders: a piece may leave the picture, nothing is added.
        assert!(
            classes.len() <= 2 && classes.iter().all(|c| *c == "0" || *c == "2"),
            "image {i}: {boxes}"
        );
        assert_eq!(
            read(&dir, "masks", &format!("{i:06}.txt")).lines().count(),
            classes.len()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn jpeg_artefacts_change_pixels_and_no_label() {
    let (plain_dir, jpeg_dir) = (temp_dir("no-jpeg"), temp_dir("jpeg"));
    let pieces = |_: usize, _: u64| scene(BoardGeometry::default(), vec![]).pieces;
    let with_jpeg = DatasetOptions {
        randomisation: Randomisation {
            jpeg_prob: 1.0,
            jpeg_quality: (20, 20),
            ..Randomisation::default()
        },
        ..DatasetOptions::default()
    };
    write_dataset(
        &plain_dir,
        2,
        5,
        &small(DatasetOptions::default()),
        pieces,
        |_, _| {},
    )
    .expect("writes");
    write_dataset(&jpeg_dir, 2, 5, &small(with_jpeg), pieces, |_, _| {}).expect("writes");
    for stem in ["000000", "000001"] {
        let txt = format!("{stem}.txt");
        assert_eq!(
            read(&plain_dir, "labels", &txt),
            read(&jpeg_dir, "labels", &txt)
        );
        let png = format!("images/train/{stem}.png");
        let a = image::open(plain_dir.join(&png))
            .expect("decodes")
            .to_rgb8();
        let b = image::open(jpeg_dir.join(&png)).expect("decodes").to_rgb8();
        let diff: f64 = a
            .as_raw()
            .iter()
            .zip(b.as_raw())
            .map(|(&x, &y)| (x as f64 - y as f64).abs())
            .sum::<f64>()
            / a.as_raw().len() as f64;
        // Blocks and ringing, not a different picture.
        assert!(
            diff > 0.5 && diff < 8.0,
            "{stem}: mean difference {diff:.2}"
        );
    }
    // Quality orders the loss.
    let img = image::open(plain_dir.join("images/train/000000.png"))
        .expect("decodes")
        .to_rgb8();
    let loss = |q: u8| -> f64 {
        let out = jpeg_round_trip(img.as_raw(), img.width(), img.height(), q).expect("round trip");
        out.iter()
            .zip(img.as_raw())
            .map(|(&x, &y)| (x as f64 - y as f64).abs())
            .sum::<f64>()
    };
    assert!(loss(10) > loss(50) && loss(50) > loss(95));
    // Out-of-range options are refused before anything is written.
    let bad = DatasetOptions {
        randomisation: Randomisation {
            jpeg_quality: (0, 50),
            ..Randomisation::default()
        },
        ..DatasetOptions::default()
    };
    let refused = write_dataset(&temp_dir("bad"), 1, 5, &small(bad), pieces, |_, _| {});
    assert!(refused.is_err());
    let _ = std::fs::remove_dir_all(&plain_dir);
    let _ = std::fs::remove_dir_all(&jpeg_dir);
}
