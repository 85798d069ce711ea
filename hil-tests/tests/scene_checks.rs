//! Scene checks (issue 14): every number finite and in range, no two
//! objects lying on each other, errors naming the file, the object, the
//! field, the value and the allowed range; and every scene the repository
//! ships or builds still loads.

use std::path::{Path, PathBuf};

use robochop_hil::board_world::{BoardWorld, WorldConfig};
use robochop_hil::scene::{
    OVERLAP_TOLERANCE_M, ObjectSpec, RandomSceneConfig, SceneError, SceneSpec,
};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::food::FoodClass;

/// One `[[object]]` table, seven lines.
fn object(food: &str, fraction: f64, x: f64, y: f64, yaw: f64) -> String {
    let [fraction, x, y, yaw] = [fraction, x, y, yaw].map(toml_float);
    format!(
        "[[object]]\nfood = \"{food}\"\nfraction = {fraction}\nx_m = {x}\ny_m = {y}\nyaw_deg = {yaw}\n\n"
    )
}

/// A float as TOML writes it ("nan", "inf", "1e100", "0.5").
fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else {
        format!("{v:?}")
    }
}

fn refused(src: &str) -> SceneError {
    match SceneSpec::from_toml_str(src) {
        Ok(s) => panic!("accepted {s:?} from\n{src}"),
        Err(e) => e,
    }
}

/// Every `*.toml` under a `scene`/`scenes` folder of the workspace, outside
/// `target/`.
fn repository_scene_files() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = Vec::new();
    let mut dirs = vec![root];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let name = entry.file_name();
            if path.is_dir() {
                if name != "target" && !name.to_string_lossy().starts_with('.') {
                    dirs.push(path);
                }
            } else if path.extension().is_some_and(|e| e == "toml")
                && path.to_string_lossy().contains("scene")
            {
                found.push(path);
            }
        }
    }
    found.sort();
    found
}

#[test]
fn every_scene_in_the_repository_loads() {
    let files = repository_scene_files();
    assert!(files.len() >= 6, "found only {files:?}");
    for path in files {
        let scene =
            SceneSpec::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(!scene.objects.is_empty(), "{}", path.display());
    }
}

#[test]
fn random_scenes_load_on_their_board() {
    for (count, gap) in [((1, 10), 0.008), ((10, 10), 0.0)] {
        let config = RandomSceneConfig {
            object_count: count,
            min_gap_m: gap,
            ..RandomSceneConfig::default()
        };
        for seed in 0..40 {
            let scene = SceneSpec::random(seed, &config);
            scene
                .validate_on(&config.geometry)
                .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            let text = scene.to_toml_string().expect("writes");
            SceneSpec::from_toml_str(&text).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        }
    }
}

#[test]
fn out_of_range_numbers_name_field_value_and_range() {
    let apple = |extra: &str| format!("{}{extra}\n", object("apple", 1.0, 0.0, 0.0, 0.0));
    let cases: [(&str, String, &str, &[&str]); 8] = [
        (
            "huge yaw",
            object("apple", 1.0, 0.0, 0.0, 1e100),
            "yaw_deg",
            &["1e100", "-360 to 360 degrees"],
        ),
        (
            "yaw past a turn",
            object("carrot", 1.0, 0.0, 0.0, -361.0),
            "yaw_deg",
            &["-361", "-360 to 360"],
        ),
        (
            "infinite yaw",
            object("apple", 1.0, 0.0, 0.0, f64::INFINITY),
            "yaw_deg",
            &["finite", "-360 to 360"],
        ),
        (
            "apple in centimetres",
            apple("length_m = 8.0"),
            "length_m",
            &["8", "0.0325 to 0.1275 m", "apple"],
        ),
        (
            "a carrot as thin as a thread",
            format!(
                "{}thickness_m = 0.002\n",
                object("carrot", 1.0, 0.0, 0.0, 0.0)
            ),
            "thickness_m",
            &["0.002", "0.012 to 0.051 m", "carrot"],
        ),
        (
            "off the board",
            object("apple", 1.0, 0.3, 0.0, 0.0),
            "x_m",
            &["0.3", "-0.175 to 0.175 m", "walls"],
        ),
        (
            "through the wall",
            object("cucumber", 1.0, 0.0, 0.2, 90.0),
            "y_m",
            &["0.2", "wall", "allowed for this piece"],
        ),
        (
            "NaN fraction",
            object("apple", f64::NAN, 0.0, 0.0, 0.0),
            "fraction",
            &["NaN", "finite", "1.0, 0.5, 0.25, 0.125"],
        ),
    ];
    for (what, src, field, needles) in cases {
        let e = refused(&src);
        assert!(
            matches!(&e, SceneError::Invalid { object: 0, field: f, line: Some(_), .. } if *f == field),
            "{what}: {e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains(field) && msg.contains("object[0]"),
            "{what}: {msg}"
        );
        for n in needles {
            assert!(msg.contains(n), "{what}: `{msg}` should mention `{n}`");
        }
    }
}

#[test]
fn plausible_sizes_outside_the_generators_range_load() {
    // A large apple and a short carrot: real produce, not typing mistakes.
    let src = format!(
        "{}length_m = 0.11\n\n{}length_m = 0.09\nthickness_m = 0.02\n",
        object("apple", 1.0, 0.08, 0.1, 0.0),
        object("carrot", 1.0, -0.05, -0.1, 0.0)
    );
    SceneSpec::from_toml_str(&src).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn objects_on_each_other_are_refused_naming_both() {
    let src = format!(
        "{}{}{}",
        object("cucumber", 1.0, 0.0, -0.15, 0.0),
        object("apple", 1.0, 0.0, 0.05, 0.0),
        object("carrot", 0.5, 0.01, 0.06, 0.0)
    );
    let e = refused(&src);
    let SceneError::Overlap {
        first,
        first_food,
        second,
        second_food,
        overlap_m,
        line,
    } = e
    else {
        panic!("{e:?}");
    };
    assert_eq!((first, first_food), (1, FoodClass::Apple));
    assert_eq!((second, second_food), (2, FoodClass::Carrot));
    assert!(overlap_m > 0.01, "{overlap_m}");
    assert_eq!(line, Some(18), "the carrot's x_m line");
    let msg = refused(&src).to_string();
    for n in [
        "line 18",
        "object[2] (carrot)",
        "object[1] (apple)",
        " mm",
        "touch",
    ] {
        assert!(msg.contains(n), "`{msg}` should mention `{n}`");
    }
}

/// The two halves of one apple, each placed where the cut left it, with
/// the coordinates rounded to the millimetre as a person writes them;
/// `push_m` moves the second half further into the first.
fn glued_halves(push_m: f64) -> String {
    let a = ObjectSpec {
        food: FoodClass::Apple,
        fraction: 0.5,
        x_m: 0.02,
        y_m: 0.01,
        yaw_deg: 0.0,
        length_m: None,
        thickness_m: None,
    };
    let shape = a.piece_shape().expect("a half apple");
    let [ox, oy, _] = a.pose_board(&shape);
    // Turned half a turn about the whole's centre: the other half.
    let (bx, by) = (2.0 * ox - a.x_m, 2.0 * oy - a.y_m);
    let (dx, dy) = (a.x_m - bx, a.y_m - by);
    let norm = dx.hypot(dy);
    let round = |v: f64| (v * 1000.0).round() / 1000.0;
    let b = (
        round(bx + push_m * dx / norm),
        round(by + push_m * dy / norm),
    );
    format!(
        "{}{}",
        object("apple", 0.5, a.x_m, a.y_m, 0.0),
        object("apple", 0.5, b.0, b.1, 180.0)
    )
}

#[test]
fn touching_halves_load_but_halves_pushed_into_each_other_do_not() {
    let touching = glued_halves(0.0);
    SceneSpec::from_toml_str(&touching).unwrap_or_else(|e| panic!("{e}\n{touching}"));
    let pushed = glued_halves(3.0 * OVERLAP_TOLERANCE_M);
    let e = refused(&pushed);
    assert!(
        matches!(&e, SceneError::Overlap { first: 0, second: 1, overlap_m, .. }
            if *overlap_m > OVERLAP_TOLERANCE_M),
        "{e:?}"
    );
}

#[test]
fn the_board_world_refuses_overlaps_too() {
    let mut scene = SceneSpec::from_toml_str(&object("apple", 1.0, 0.0, 0.0, 0.0)).expect("ok");
    let mut twin = scene.objects[0].clone();
    twin.x_m = 0.03;
    scene.objects.push(twin);
    let result =
        BoardWorld::from_scene(&scene, BoardGeometry::default(), WorldConfig::default(), 1);
    // `BoardWorld` is not `Debug`, so no `expect_err`.
    let Err(e) = result else {
        panic!("two apples on each other accepted");
    };
    assert!(matches!(e, SceneError::Overlap { line: None, .. }), "{e:?}");
}

#[test]
fn a_scene_file_is_checked_against_the_given_board() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cluttered.toml");
    SceneSpec::from_file_on(&path, &BoardGeometry::default()).expect("fits the default board");
    let small = BoardGeometry {
        inner_length_x_m: 0.2,
        inner_width_y_m: 0.2,
        ..BoardGeometry::default()
    };
    let e = SceneSpec::from_file_on(&path, &small).expect_err("off a 20 cm board");
    let msg = e.to_string();
    assert!(msg.contains("cluttered.toml"), "names the file: {msg}");
    assert!(msg.contains("line "), "names the line: {msg}");
    assert!(
        msg.contains("-0.1 to 0.1 m"),
        "the small board's range: {msg}"
    );
}

#[test]
fn a_piece_wider_than_the_board_says_so() {
    let narrow = BoardGeometry {
        inner_length_x_m: 0.2,
        ..BoardGeometry::default()
    };
    let src = format!(
        "{}length_m = 0.28\n",
        object("cucumber", 1.0, 0.0, 0.0, 0.0)
    );
    let e = SceneSpec::from_toml_str_on(&src, &narrow).expect_err("too long for the board");
    let msg = e.to_string();
    assert!(
        msg.contains("x_m") && msg.contains("wider than the board"),
        "{msg}"
    );
}

#[test]
fn a_file_error_names_the_file_once() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join(format!("scene_checks_{}.toml", std::process::id()));
    std::fs::write(&path, object("apple", 1.0, 0.0, 0.0, 1e100)).expect("writes");
    let e = SceneSpec::from_file(&path).expect_err("huge yaw");
    let _ = std::fs::remove_file(&path);
    let msg = robochop_shared::error_text::chain_text(&e);
    let name = path.display().to_string();
    assert_eq!(msg.matches(&name).count(), 1, "{msg}");
    assert!(msg.contains("yaw_deg") && msg.contains("line 6"), "{msg}");
}
