//! The renderer: ray casting into a G-buffer, soft shadows on the board,
//! shading, sensor noise.
//!
//! A frame is made in four passes over buffers the [`Renderer`] keeps, each
//! in its own module:
//! 1. `background`: every pixel's ray against the board slab, walls and bench
//!    (a two-plane test settles most pixels without touching the walls),
//!    with the static shading inputs (wood albedo, shadow-map tap). It
//!    depends on the camera pose only, so it is kept while the pose stays;
//! 2. `produce`: each piece's ray casts only inside the piece's projected
//!    bounding box, depth-tested against what is there, so the cost scales
//!    with the pixels the produce covers;
//! 3. `shadows`: a board-plane light-visibility and ambient-occlusion map at
//!    2 mm, from the walls analytically and from each piece by sphere
//!    tracing its signed distance towards the light (soft penumbra), only in
//!    the region that piece can darken;
//! 4. `lighting`: material, Lambert + Blinn-Phong, hemispherical ambient,
//!    shadows (board and piece-on-piece) and occlusion; then `sensor`:
//!    exposure, white balance, vignetting, sRGB through a table, Gaussian
//!    sensor noise from a per-pixel hash.
//!
//! Distractors ([`Distractor`]: fruit that is not ours) go through passes 2-4
//! as solids after the pieces, then their pixels are set to "no produce" in
//! the instance image.
//!
//! Depth is exact (no depth noise): it is ground truth as much as the mask.

mod background;
mod lighting;
mod produce;
mod sensor;
mod shadows;

use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use super::distractor::{Distractor, DistractorKind};
use super::raycast::{BOARD_MARGIN_M, Background};
use super::shading::Palette;
use crate::produce::PieceShape;
use background::{BackgroundKey, BgPixel, WoodTexture};
use produce::Prepared;
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::PinholeIntrinsics;
use sensor::Sensor;
use shadows::ShadowMap;

/// Resolution of the board shadow map, metres per cell.
const SHADOW_CELL_M: f64 = 0.002;
/// Reach of the contact darkening around a piece, metres.
const AO_REACH_M: f64 = 0.02;

/// One piece of produce to draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RenderPiece {
    /// The world's id of the piece (seeds its texture, so a piece keeps its
    /// look from frame to frame).
    pub id: u32,
    /// Its solid and cuts, in its local frame.
    pub shape: PieceShape,
    /// Pose of its local frame on the board: [x_m, y_m, yaw_rad].
    pub pose_board: [f64; 3],
}

/// What the camera sees: the board and the produce on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RenderScene {
    /// The board and its walls.
    pub geometry: BoardGeometry,
    /// The produce; instance id `k + 1` in the output is `pieces[k]`.
    pub pieces: Vec<RenderPiece>,
    /// Fruit that is not ours, drawn but never an instance (its pixels read
    /// 0 in the instance image).
    #[serde(default)]
    pub others: Vec<Distractor>,
}

impl RenderScene {
    /// What the camera sees of a board world: its geometry and every piece
    /// as it lies now, in the world's order (instance `k + 1` is piece `k`).
    pub fn of_world(world: &crate::board_world::BoardWorld) -> RenderScene {
        RenderScene {
            geometry: *world.geometry(),
            pieces: world
                .pieces()
                .iter()
                .map(|p| RenderPiece {
                    id: p.id.0,
                    shape: p.shape.clone(),
                    pose_board: p.pose_board,
                })
                .collect(),
            others: Vec::new(),
        }
    }
}

/// Per-frame lighting and sensor variation, so a data set (and the vision
/// tests) do not see one lighting only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Variation {
    /// Seed of the sensor noise (and nothing else: the scene's look is a
    /// function of the fields below).
    pub seed: u64,
    /// Direction the main light comes from, about board z from board +x, radians.
    pub light_azimuth_rad: f64,
    /// Elevation of the main light above the board plane, radians.
    pub light_elevation_rad: f64,
    /// Irradiance of the main light (1 = nominal).
    pub light_intensity: f64,
    /// Irradiance of the diffuse sky/room light (1 = as bright as the main light).
    pub ambient_intensity: f64,
    /// Angular radius of the main light, radians: the width of the penumbra.
    pub light_softness_rad: f64,
    /// Exposure multiplier applied before the sRGB curve.
    pub exposure: f64,
    /// Per-channel gain (white balance), RGB.
    pub white_balance: [f64; 3],
    /// Standard deviation of the sensor noise, 8-bit levels.
    pub noise_sigma_levels: f64,
    /// Relative darkening at the image corners (lens vignetting), 0..1.
    pub vignetting: f64,
    /// Gain on the wooden board's colour, per linear RGB channel (1 = the
    /// palette's wood).
    pub board_tint: [f64; 3],
    /// A board of one colour instead of wood (a plastic board), sRGB 0..1;
    /// the wood's grain shows through it only faintly.
    pub board_plain_srgb: Option<[f64; 3]>,
    /// Colour of the bench around the board, sRGB 0..1.
    pub bench_srgb: [f64; 3],
}

impl Default for Variation {
    /// A lab with a ceiling light ahead and to the left of the robot.
    fn default() -> Self {
        Self {
            seed: 0,
            light_azimuth_rad: 2.3,
            light_elevation_rad: 62f64.to_radians(),
            light_intensity: 0.85,
            ambient_intensity: 0.45,
            light_softness_rad: 0.06,
            exposure: 1.0,
            white_balance: [1.0, 1.0, 1.0],
            noise_sigma_levels: 2.0,
            vignetting: 0.12,
            board_tint: [1.0; 3],
            board_plain_srgb: None,
            bench_srgb: BENCH_SRGB,
        }
    }
}

/// The lab bench's colour in the default look, sRGB (a dark grey worktop).
pub const BENCH_SRGB: [f64; 3] = [0.24, 0.25, 0.28];

impl Variation {
    /// A random, plausible lab lighting and sensor setting, reproducible from
    /// the seed.
    pub fn random(seed: u64) -> Variation {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7661_7269_6174_696f);
        Variation {
            seed,
            light_azimuth_rad: rng.random_range(0.0..core::f64::consts::TAU),
            light_elevation_rad: rng.random_range(45f64.to_radians()..82f64.to_radians()),
            light_intensity: rng.random_range(0.75..1.15),
            ambient_intensity: rng.random_range(0.25..0.5),
            light_softness_rad: rng.random_range(0.03..0.12),
            exposure: rng.random_range(0.85..1.15),
            white_balance: [
                rng.random_range(0.93..1.07),
                1.0,
                rng.random_range(0.93..1.07),
            ],
            noise_sigma_levels: rng.random_range(1.0..4.0),
            vignetting: rng.random_range(0.05..0.25),
            ..Variation::default()
        }
    }

    /// A look drawn far wider than [`Variation::random`], for training a
    /// detector that has to hold up off the renders (domain randomisation):
    /// harsher and dimmer light, white balance from tungsten to shade, more
    /// sensor noise, wooden boards of other tones, plastic boards of one
    /// colour, benches from white to black. Reproducible from the seed.
    pub fn randomised(seed: u64) -> Variation {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x646f_6d61_696e_7261);
        // Plastic boards as sold: white, grey, green, blue, black, red.
        const PLAIN_BOARDS: [[f64; 3]; 6] = [
            [0.92, 0.92, 0.90],
            [0.62, 0.63, 0.62],
            [0.30, 0.55, 0.32],
            [0.25, 0.40, 0.65],
            [0.12, 0.12, 0.13],
            [0.70, 0.18, 0.16],
        ];
        let wood_gain = rng.random_range(0.55..1.5);
        let board_tint = [
            wood_gain * rng.random_range(0.85..1.15),
            wood_gain * rng.random_range(0.85..1.15),
            wood_gain * rng.random_range(0.8..1.2),
        ];
        let board_plain_srgb = (rng.random::<f64>() < 0.35)
            .then(|| PLAIN_BOARDS[rng.random_range(0..PLAIN_BOARDS.len())]);
        let bench_grey: f64 = rng.random_range(0.05..0.95);
        let bench_srgb: [f64; 3] =
            std::array::from_fn(|_| (bench_grey * rng.random_range(0.8..1.2)).min(1.0));
        Variation {
            seed,
            light_azimuth_rad: rng.random_range(0.0..core::f64::consts::TAU),
            light_elevation_rad: rng.random_range(30f64.to_radians()..85f64.to_radians()),
            light_intensity: rng.random_range(0.45..1.4),
            ambient_intensity: rng.random_range(0.12..0.7),
            light_softness_rad: rng.random_range(0.02..0.25),
            exposure: rng.random_range(0.7..1.35),
            white_balance: [rng.random_range(0.8..1.2), 1.0, rng.random_range(0.8..1.2)],
            noise_sigma_levels: rng.random_range(1.0..8.0),
            vignetting: rng.random_range(0.0..0.4),
            board_tint,
            board_plain_srgb,
            bench_srgb,
        }
    }

    /// Unit vector towards the main light, board frame.
    pub fn light_direction_board(&self) -> Vector3<f64> {
        let (se, ce) = self
            .light_elevation_rad
            .clamp(0.05, core::f64::consts::FRAC_PI_2)
            .sin_cos();
        let (sa, ca) = self.light_azimuth_rad.sin_cos();
        Vector3::new(ce * ca, ce * sa, se)
    }
}

/// One rendered frame with its ground truth.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RenderOutput {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Colour, RGB8, row-major, stride `3 * width`.
    pub rgb: Vec<u8>,
    /// Instance per pixel: 0 = no produce, `k + 1` = `scene.pieces[k]`.
    pub instance: Vec<u16>,
    /// Depth along the optical axis, metres, aligned to colour; 0 = no return.
    pub depth_m: Vec<f32>,
    /// Class of each instance, in scene order (`classes[k]` for instance `k + 1`).
    pub classes: Vec<FoodClass>,
    /// The world's piece id of each instance, in scene order.
    pub piece_ids: Vec<u32>,
}

/// Visible extent of one instance in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct InstanceStats {
    /// Index into the scene's pieces (instance id minus one).
    pub index: usize,
    /// Visible pixels.
    pub area_px: u32,
    /// Bounding box of the visible pixels: [u_min, v_min, u_max, v_max], inclusive.
    pub bbox_px: [u32; 4],
}

impl RenderOutput {
    /// Visible pixel count and bounding box of every instance that shows at
    /// least one pixel, in scene order.
    pub fn instance_stats(&self) -> Vec<InstanceStats> {
        instance_stats(&self.instance, self.width, self.height, self.classes.len())
    }
}

/// Per-instance visible area and bounding box of an instance image (see
/// [`RenderOutput::instance_stats`]); ids above `count` are ignored.
pub fn instance_stats(
    instance: &[u16],
    width: u32,
    height: u32,
    count: usize,
) -> Vec<InstanceStats> {
    let mut stats: Vec<InstanceStats> = (0..count)
        .map(|index| InstanceStats {
            index,
            area_px: 0,
            bbox_px: [u32::MAX, u32::MAX, 0, 0],
        })
        .collect();
    let w = width as usize;
    for (i, &id) in instance.iter().enumerate().take(w * height as usize) {
        if id == 0 || id as usize > count {
            continue;
        }
        let s = &mut stats[id as usize - 1];
        let (u, v) = ((i % w) as u32, (i / w) as u32);
        s.area_px += 1;
        s.bbox_px = [
            s.bbox_px[0].min(u),
            s.bbox_px[1].min(v),
            s.bbox_px[2].max(u),
            s.bbox_px[3].max(v),
        ];
    }
    stats.retain(|s| s.area_px > 0);
    stats
}

// G-buffer surface kinds.
const K_SKY: u8 = 0;
const K_TABLE: u8 = 1;
const K_BOARD: u8 = 2;
const K_BOARD_SIDE: u8 = 3;
const K_WALL: u8 = 4;
const K_PIECE: u8 = 5;

/// The wrist-camera renderer. Keeps every buffer between frames: after the
/// first frame of a given size (and piece count), rendering allocates
/// nothing (a frame with distractors copies its pieces into one list with
/// them, which may allocate).
#[derive(Debug, Clone)]
pub struct Renderer {
    out: RenderOutput,
    kind: Vec<u8>,
    face: Vec<u8>,
    normal: Vec<[f32; 3]>,
    point: Vec<[f32; 3]>,
    prepared: Vec<Prepared>,
    /// The frame's solids when it has distractors: its pieces, then the
    /// distractors' spheres (empty otherwise: the pieces are used as they are).
    solids: Vec<RenderPiece>,
    /// The distractors' kinds, in the order their solids follow the pieces.
    others: Vec<DistractorKind>,
    bg_key: Option<BackgroundKey>,
    bg_depth: Vec<f32>,
    bg_kind: Vec<u8>,
    bg_face: Vec<u8>,
    bg: Vec<BgPixel>,
    shadow: ShadowMap,
    wood: WoodTexture,
    sensor: Sensor,
    palette: Palette,
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl Renderer {
    /// A renderer with empty buffers; the first frame sizes them.
    pub fn new() -> Renderer {
        Renderer {
            out: RenderOutput::default(),
            kind: Vec::new(),
            face: Vec::new(),
            normal: Vec::new(),
            point: Vec::new(),
            prepared: Vec::new(),
            solids: Vec::new(),
            others: Vec::new(),
            bg_key: None,
            bg_depth: Vec::new(),
            bg_kind: Vec::new(),
            bg_face: Vec::new(),
            bg: Vec::new(),
            shadow: ShadowMap::default(),
            wood: WoodTexture::default(),
            sensor: Sensor::new(),
            palette: Palette::new(),
        }
    }

    /// A renderer with its buffers sized for `intrinsics` and `geometry`, so
    /// that even the first frame allocates little.
    pub fn with_capacity(
        intrinsics: &PinholeIntrinsics,
        geometry: &BoardGeometry,
        pieces: usize,
    ) -> Renderer {
        let mut r = Renderer::new();
        r.size_for(intrinsics, geometry);
        r.prepared.reserve(pieces);
        r.out.classes.reserve(pieces);
        r.out.piece_ids.reserve(pieces);
        r
    }

    /// The last frame rendered.
    pub fn output(&self) -> &RenderOutput {
        &self.out
    }

    fn size_for(&mut self, k: &PinholeIntrinsics, g: &BoardGeometry) {
        let n = k.pixel_count();
        self.out.width = k.width;
        self.out.height = k.height;
        self.out.rgb.resize(3 * n, 0);
        self.out.instance.resize(n, 0);
        self.out.depth_m.resize(n, 0.0);
        self.kind.resize(n, 0);
        self.face.resize(n, 0);
        self.normal.resize(n, [0.0; 3]);
        self.point.resize(n, [0.0; 3]);
        // The board-plane maps cover the board slab.
        let [hx, hy] = g.half_extents_m();
        let m = g.wall_thickness_m + BOARD_MARGIN_M;
        let (ex, ey) = (hx + m, hy + m);
        self.wood.cover(ex, ey, &self.palette);
        self.shadow.cover(ex, ey);
    }

    /// Renders the scene seen from `board_t_camera` (camera pose in the board
    /// frame, OpenCV axes) and returns the frame. Same inputs, same frame.
    pub fn render(
        &mut self,
        scene: &RenderScene,
        board_t_camera: &Isometry3<f64>,
        intrinsics: &PinholeIntrinsics,
        variation: &Variation,
    ) -> &RenderOutput {
        self.size_for(intrinsics, &scene.geometry);
        let rot = board_t_camera.rotation.to_rotation_matrix();
        let m = rot.matrix();
        let (c0, c1, c2) = (
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
        );
        let o = board_t_camera.translation.vector;
        let (inv_fx, inv_fy) = (1.0 / intrinsics.fx, 1.0 / intrinsics.fy);
        let ray = |u: usize, v: usize| -> Vector3<f64> {
            let a = (u as f64 - intrinsics.cx) * inv_fx;
            let b = (v as f64 - intrinsics.cy) * inv_fy;
            c2 + c0 * a + c1 * b
        };
        let background = Background::new(&scene.geometry);
        // Distractors are cast, shadowed and shaded as solids after the
        // pieces, then taken out of the instance image.
        let mut solids = std::mem::take(&mut self.solids);
        self.others.clear();
        let all: &[RenderPiece] = if scene.others.is_empty() {
            &scene.pieces
        } else {
            solids.clear();
            solids.extend(scene.pieces.iter().cloned());
            solids.extend(scene.others.iter().map(Distractor::solid));
            self.others.extend(scene.others.iter().map(|d| d.kind));
            &solids
        };

        // Pass 1: background. It depends on the camera and the board only, so
        // it is kept from the last frame with the same pose (the usual case:
        // the arm parks at the observe pose for every picture).
        let key = BackgroundKey {
            board_t_camera: *board_t_camera,
            intrinsics: *intrinsics,
            geometry: scene.geometry,
        };
        self.background_pass(key, &background, &o, &ray);

        // Pass 2: produce, inside each piece's projected box.
        let light = variation.light_direction_board();
        self.produce_pass(all, board_t_camera, intrinsics, &light, variation, &ray);

        // Pass 3: the board's shadow and occlusion map.
        self.shadow_pass(all, &background, &light, variation.light_softness_rad);

        // Pass 4: shading.
        self.shade_pass(all, &ray, &light, intrinsics, variation);
        self.drop_distractor_instances(scene.pieces.len());
        self.solids = solids;
        &self.out
    }

    /// After shading, a distractor's pixels read "no produce", and the
    /// output lists the `pieces` produce pieces only.
    fn drop_distractor_instances(&mut self, pieces: usize) {
        if self.others.is_empty() {
            return;
        }
        for id in &mut self.out.instance {
            if *id as usize > pieces {
                *id = 0;
            }
        }
        self.out.classes.truncate(pieces);
        self.out.piece_ids.truncate(pieces);
    }
}
