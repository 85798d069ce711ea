//! Renders the example pictures in `hil-tests/docs/` from the default
//! observe pose:
//! - `render_cluttered.png`: whole and cut apples, cucumbers and carrots,
//!   some touching;
//! - `render_cut_pieces.png`: cut pieces seen from the side (the wrist
//!   tilted), their flat faces turned towards the camera;
//! - `render_instance_mask.png`: the instance mask of the cluttered scene;
//! - `render_randomised.jpg`: six training images of the cluttered scene
//!   under the data set's domain randomisation (`DatasetOptions::randomised`,
//!   the paper's augmentations too), as `make_dataset --randomise` writes
//!   them: other boards and benches, light, camera poses, JPEG artefacts,
//!   unlabelled fruit that is not ours.
//!
//! `cargo run -p robochop-hil --example render_examples --release [OUT_DIR]`

use std::path::PathBuf;
use std::process::ExitCode;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use robochop_hil::camera::{RenderPiece, RenderScene, Renderer, Variation};
use robochop_hil::dataset::{DatasetOptions, write_dataset};
use robochop_hil::produce::{FoodDimensions, HalfPlane, PieceShape, fraction_piece};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::{PinholeIntrinsics, WristCamera, default_observe_flange_pose_base};
use robochop_shared::food::FoodClass;

fn piece(id: u32, food: FoodClass, fraction: f64, pose_board: [f64; 3]) -> Option<RenderPiece> {
    let shape = fraction_piece(food, FoodDimensions::nominal_shape(food), fraction)?;
    Some(RenderPiece {
        id,
        shape,
        pose_board,
    })
}

/// A round slice of a capsule between local x = `x0_m` and `x1_m`.
fn slice(id: u32, food: FoodClass, x0_m: f64, x1_m: f64, pose_board: [f64; 3]) -> RenderPiece {
    let mut shape = PieceShape::whole(food, FoodDimensions::nominal_shape(food));
    shape.cuts.push(HalfPlane {
        normal: [-1.0, 0.0],
        offset_m: -x0_m,
    });
    shape.cuts.push(HalfPlane {
        normal: [1.0, 0.0],
        offset_m: x1_m,
    });
    RenderPiece {
        id,
        shape,
        pose_board,
    }
}

/// Yaw that turns a piece's local cut normal `n_local` from board point
/// (x, y) towards the board point `to`.
fn face_towards(n_local: [f64; 2], x: f64, y: f64, to: [f64; 2]) -> f64 {
    let want = (to[1] - y).atan2(to[0] - x);
    want - n_local[1].atan2(n_local[0])
}

/// A camera pose (OpenCV axes) at `eye` looking at `target`, image up
/// roughly along `up`.
fn look_at(eye: Point3<f64>, target: Point3<f64>, up: Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(&up).normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn cluttered() -> Vec<RenderPiece> {
    use FoodClass::*;
    let mut v: Vec<RenderPiece> = [
        piece(1, Apple, 1.0, [0.06, 0.10, 0.3]),
        piece(2, Apple, 1.0, [0.06, 0.178, 1.0]),
        piece(3, Cucumber, 1.0, [-0.08, 0.05, 0.2]),
        piece(4, Carrot, 1.0, [0.02, -0.12, -0.4]),
        piece(5, Apple, 0.5, [-0.10, -0.12, 2.5]),
        piece(6, Apple, 0.25, [0.11, -0.03, 0.9]),
        piece(7, Cucumber, 0.5, [-0.11, 0.17, 2.9]),
        piece(8, Carrot, 0.5, [0.13, -0.17, 1.3]),
    ]
    .into_iter()
    .flatten()
    .collect();
    v.push(slice(9, Cucumber, 0.0, 0.012, [0.03, 0.0, 0.1]));
    v.push(slice(10, Carrot, 0.01, 0.022, [-0.02, -0.03, -0.7]));
    v
}

/// Where the cut-pieces picture is taken from: the wrist tilted to look
/// across the board from the robot's side, so the vertical cut faces show.
const SIDE_EYE_M: [f64; 3] = [-0.34, 0.0, 0.26];

fn cut_pieces() -> Vec<RenderPiece> {
    use FoodClass::*;
    let eye = [SIDE_EYE_M[0], SIDE_EYE_M[1]];
    let mut v = Vec::new();
    // Apple pieces: the half keeps local y >= 0 (face along local -y).
    let (x, y) = (0.08, 0.12);
    v.extend(piece(
        1,
        Apple,
        0.5,
        [x, y, face_towards([0.0, -1.0], x, y, eye)],
    ));
    let (x, y) = (0.09, 0.0);
    v.extend(piece(
        2,
        Apple,
        0.25,
        [x, y, face_towards([-0.7, -0.7], x, y, eye)],
    ));
    let (x, y) = (0.10, -0.12);
    v.extend(piece(
        3,
        Apple,
        0.125,
        [x, y, face_towards([-0.38, -0.92], x, y, eye)],
    ));
    // Cucumber and carrot halves keep the -x end (face along local +x).
    let (x, y) = (-0.03, 0.10);
    v.extend(piece(
        4,
        Cucumber,
        0.5,
        [x, y, face_towards([1.0, 0.0], x, y, eye)],
    ));
    let (x, y) = (-0.03, -0.10);
    v.extend(piece(
        5,
        Carrot,
        0.5,
        [x, y, face_towards([1.0, 0.0], x, y, eye)],
    ));
    // A cucumber halved lengthwise: the seed band shows along the face.
    let mut long = PieceShape::whole(Cucumber, FoodDimensions::nominal_shape(Cucumber));
    long.cuts.push(HalfPlane {
        normal: [0.0, -1.0],
        offset_m: 0.0,
    });
    let (x, y) = (-0.04, 0.0);
    v.push(RenderPiece {
        id: 6,
        shape: long,
        pose_board: [x, y, face_towards([0.0, -1.0], x, y, eye)],
    });
    // Rounds standing on their edge.
    v.push(slice(
        7,
        Cucumber,
        -0.006,
        0.006,
        [-0.11, 0.05, face_towards([1.0, 0.0], -0.11, 0.05, eye)],
    ));
    v.push(slice(
        8,
        Carrot,
        0.0,
        0.01,
        [-0.11, -0.05, face_towards([1.0, 0.0], -0.11, -0.05, eye)],
    ));
    v
}

fn main() -> ExitCode {
    let out_dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/docs")));
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        eprintln!("cannot create {}: {e}", out_dir.display());
        return ExitCode::FAILURE;
    }
    let geometry = BoardGeometry::default();
    let camera = WristCamera::default();
    let board_t_camera = camera.board_t_camera(&geometry, &default_observe_flange_pose_base());
    let k = PinholeIntrinsics::d415_640x480();
    // Sensor noise off: it is incompressible and would push each PNG past 400 KB.
    let variation = Variation {
        noise_sigma_levels: 0.0,
        ..Variation::default()
    };
    let mut renderer = Renderer::new();
    let side = look_at(
        Point3::from(SIDE_EYE_M),
        Point3::new(0.02, 0.0, 0.0),
        Vector3::z(),
    );
    let scenes = [
        ("render_cluttered.png", cluttered(), board_t_camera),
        ("render_cut_pieces.png", cut_pieces(), side),
    ];
    for (name, pieces, pose) in scenes {
        let scene = RenderScene {
            geometry,
            pieces,
            others: Vec::new(),
        };
        let frame = renderer.render(&scene, &pose, &k, &variation);
        let path = out_dir.join(name);
        if let Err(e) = frame.save_rgb_png(&path) {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
        eprintln!("wrote {}", path.display());
        if name == "render_cluttered.png" {
            let path = out_dir.join("render_instance_mask.png");
            if let Err(e) = frame.save_instance_png(&path, true) {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
            eprintln!("wrote {}", path.display());
        }
    }
    match randomised_sheet(&out_dir) {
        Ok(path) => eprintln!("wrote {}", path.display()),
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

/// Six images of the cluttered scene as the randomised data set writes them
/// (half resolution), tiled 3 x 2 into one JPEG.
fn randomised_sheet(out_dir: &std::path::Path) -> Result<PathBuf, String> {
    const COLS: u32 = 3;
    const ROWS: u32 = 2;
    let tmp = std::env::temp_dir().join(format!("robochop-randomised-{}", std::process::id()));
    let mut options = DatasetOptions {
        val_fraction: 0.0,
        ..DatasetOptions::randomised()
    };
    options.camera.intrinsics = PinholeIntrinsics::d415_320x240();
    let count = (COLS * ROWS) as usize;
    write_dataset(&tmp, count, 7, &options, |_, _| cluttered(), |_, _| {})
        .map_err(|e| e.to_string())?;
    let (w, h) = (
        options.camera.intrinsics.width,
        options.camera.intrinsics.height,
    );
    let mut sheet = image::RgbImage::new(COLS * w, ROWS * h);
    for i in 0..count as u32 {
        let path = tmp.join(format!("images/train/{i:06}.png"));
        let tile = image::open(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .to_rgb8();
        image::imageops::replace(
            &mut sheet,
            &tile,
            ((i % COLS) * w).into(),
            ((i / COLS) * h).into(),
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let path = out_dir.join("render_randomised.jpg");
    let file = std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    image::codecs::jpeg::JpegEncoder::new_with_quality(std::io::BufWriter::new(file), 88)
        .encode_image(&sheet)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}
