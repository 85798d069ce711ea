//! The renderer: ray casting into a G-buffer, soft shadows on the board,
//! shading, sensor noise.
//!
//! A frame is made in four passes over buffers the [`Renderer`] keeps:
//! 1. background: every pixel's ray against the board slab, walls and bench
//!    (a two-plane test settles most pixels without touching the walls),
//!    with the static shading inputs (wood albedo, shadow-map tap). It
//!    depends on the camera pose only, so it is kept while the pose stays;
//! 2. produce: each piece's ray casts only inside the piece's projected
//!    bounding box, depth-tested against what is there, so the cost scales
//!    with the pixels the produce covers;
//! 3. shadows: a board-plane light-visibility and ambient-occlusion map at
//!    2 mm, from the walls analytically and from each piece by sphere
//!    tracing its signed distance towards the light (soft penumbra), only in
//!    the region that piece can darken;
//! 4. shading: material, Lambert + Blinn-Phong, hemispherical ambient,
//!    shadows (board and piece-on-piece) and occlusion, exposure, white
//!    balance, vignetting, sRGB through a table, Gaussian sensor noise from
//!    a per-pixel hash.
//!
//! Depth is exact (no depth noise): it is ground truth as much as the mask.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use super::noise::{gauss, hash_u32};
use super::raycast::{BOARD_MARGIN_M, Background, BackgroundKind, intersect_piece, piece_sdf};
use super::shading::{self, Material, Palette, Rgb};
use crate::produce::{PieceShape, WholeShape};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::PinholeIntrinsics;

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
        }
    }
}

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

/// Resolution of the board shadow map, metres per cell.
const SHADOW_CELL_M: f64 = 0.002;
/// Resolution of the wood texture, metres per texel.
const WOOD_CELL_M: f64 = 0.00075;
/// Reach of the contact darkening around a piece, metres.
const AO_REACH_M: f64 = 0.02;
/// Entries of the linear-to-sRGB table.
const LUT_SIZE: usize = 4096;

/// Per-frame data about one piece.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    cos: f64,
    sin: f64,
    tx: f64,
    ty: f64,
    /// Camera centre in the piece's local frame.
    o_local: Vector3<f64>,
    /// Pixel rectangle to cast in: u0, v0, u1, v1 (exclusive ends).
    px_rect: [usize; 4],
    /// Board-frame xy rectangle it can shadow or darken: x0, y0, x1, y1.
    shadow_rect: [f64; 4],
    /// Top of the piece's bounding box above the board, metres.
    height_m: f64,
    seed: u32,
}

impl Prepared {
    #[inline]
    fn local_dir(&self, d: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos * d.x + self.sin * d.y,
            -self.sin * d.x + self.cos * d.y,
            d.z,
        )
    }

    #[inline]
    fn local_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (x, y) = (p.x - self.tx, p.y - self.ty);
        Vector3::new(
            self.cos * x + self.sin * y,
            -self.sin * x + self.cos * y,
            p.z,
        )
    }

    #[inline]
    fn board_dir_f32(&self, n: &Vector3<f32>) -> Vector3<f32> {
        let (c, s) = (self.cos as f32, self.sin as f32);
        Vector3::new(c * n.x - s * n.y, s * n.x + c * n.y, n.z)
    }

    #[inline]
    fn in_shadow_rect(&self, x: f64, y: f64) -> bool {
        x >= self.shadow_rect[0]
            && x <= self.shadow_rect[2]
            && y >= self.shadow_rect[1]
            && y <= self.shadow_rect[3]
    }
}

/// The lighting of a frame, in the forms the shading wants.
#[derive(Debug, Clone, Copy)]
struct Lights {
    /// Unit vector towards the main light, board frame.
    l: Vector3<f32>,
    /// The same in double precision, for shadow rays.
    light: Vector3<f64>,
    /// Main light irradiance.
    li: f32,
    /// Ambient irradiance.
    amb: f32,
    /// Angular radius of the main light, radians.
    softness_rad: f64,
}

/// What the background pass depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BackgroundKey {
    board_t_camera: Isometry3<f64>,
    intrinsics: PinholeIntrinsics,
    geometry: BoardGeometry,
}

/// A board-plane grid of light visibility and ambient occlusion, stored
/// y-fastest and interleaved (see [`WoodTexture`] for why y-fastest).
#[derive(Debug, Clone, Default)]
struct ShadowMap {
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    /// [visibility of the main light, ambient left], per cell.
    cells: Vec<[f32; 2]>,
}

/// The board's wood albedo, sampled once per board geometry.
///
/// Stored y-fastest as 8-bit linear RGB: at the observe pose consecutive
/// pixels of an image row step along board y, so a row of pixels reads the
/// texture almost sequentially (a 4.8 MB float texture read across its rows
/// missed the cache on every pixel and cost a third of the frame). Sampled
/// nearest: a texel (0.75 mm) is smaller than a pixel's footprint (~0.95 mm).
#[derive(Debug, Clone, Default)]
struct WoodTexture {
    key: Option<[u64; 2]>,
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    albedo: Vec<[u8; 4]>,
}

impl WoodTexture {
    #[inline]
    fn sample(&self, x: f32, y: f32) -> Rgb {
        let inv = (1.0 / WOOD_CELL_M) as f32;
        let gx = ((x - self.x0 as f32) * inv + 0.5).clamp(0.0, (self.nx - 1) as f32) as i32;
        let gy = ((y - self.y0 as f32) * inv + 0.5).clamp(0.0, (self.ny - 1) as f32) as i32;
        let t = self.albedo[gx as usize * self.ny + gy as usize];
        const S: f32 = 1.0 / 255.0;
        [t[0] as f32 * S, t[1] as f32 * S, t[2] as f32 * S]
    }
}

/// The wrist-camera renderer. Keeps every buffer between frames: after the
/// first frame of a given size (and piece count), rendering allocates
/// nothing.
#[derive(Debug, Clone)]
pub struct Renderer {
    out: RenderOutput,
    kind: Vec<u8>,
    face: Vec<u8>,
    normal: Vec<[f32; 3]>,
    point: Vec<[f32; 3]>,
    prepared: Vec<Prepared>,
    bg_key: Option<BackgroundKey>,
    bg_depth: Vec<f32>,
    bg_kind: Vec<u8>,
    bg_face: Vec<u8>,
    bg: Vec<BgPixel>,
    shadow: ShadowMap,
    wood: WoodTexture,
    lut: Vec<u8>,
    noise_sigma_bits: Option<u64>,
    noise_table: Vec<i16>,
    palette: Palette,
}

/// What the background pass leaves per pixel for the shading, besides depth,
/// kind and normal: everything about the board, walls and bench that does
/// not change while the camera stays put.
#[derive(Debug, Clone, Copy, Default)]
struct BgPixel {
    /// Linear albedo x 255, and in `[3]` the surface's own ambient factor x 255
    /// (the foot of a wall sees less of the room).
    albedo: [u8; 4],
    /// First shadow-map cell of the bilinear tap (board top only).
    shadow_cell: u32,
    /// Bilinear weights x 255 along board x and y.
    shadow_w: [u8; 2],
}

/// Entries of the sensor-noise table (indexed by 10 bits of a hash).
const NOISE_TABLE: usize = 1024;

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl Renderer {
    /// A renderer with empty buffers; the first frame sizes them.
    pub fn new() -> Renderer {
        // Linear light to 8-bit sRGB.
        let lut = (0..LUT_SIZE)
            .map(|i| {
                let c = i as f32 / (LUT_SIZE - 1) as f32;
                let s = if c <= 0.003_130_8 {
                    12.92 * c
                } else {
                    1.055 * c.powf(1.0 / 2.4) - 0.055
                };
                (255.0 * s + 0.5).clamp(0.0, 255.0) as u8
            })
            .collect();
        Renderer {
            out: RenderOutput::default(),
            kind: Vec::new(),
            face: Vec::new(),
            normal: Vec::new(),
            point: Vec::new(),
            prepared: Vec::new(),
            bg_key: None,
            bg_depth: Vec::new(),
            bg_kind: Vec::new(),
            bg_face: Vec::new(),
            bg: Vec::new(),
            shadow: ShadowMap::default(),
            wood: WoodTexture::default(),
            lut,
            noise_sigma_bits: None,
            noise_table: Vec::with_capacity(NOISE_TABLE),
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
        let key = [ex.to_bits(), ey.to_bits()];
        if self.wood.key != Some(key) {
            let nx = (2.0 * ex / WOOD_CELL_M).ceil() as usize + 2;
            let ny = (2.0 * ey / WOOD_CELL_M).ceil() as usize + 2;
            self.wood.x0 = -ex;
            self.wood.y0 = -ey;
            self.wood.nx = nx;
            self.wood.ny = ny;
            self.wood.albedo.clear();
            self.wood.albedo.reserve(nx * ny);
            for ix in 0..nx {
                for iy in 0..ny {
                    let (x, y) = (-ex + ix as f64 * WOOD_CELL_M, -ey + iy as f64 * WOOD_CELL_M);
                    let c = shading::wood_albedo(&self.palette, x as f32, y as f32);
                    let q = |v: f32| (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
                    self.wood.albedo.push([q(c[0]), q(c[1]), q(c[2]), 0]);
                }
            }
            self.wood.key = Some(key);
        }
        let nx = (2.0 * ex / SHADOW_CELL_M).ceil() as usize + 2;
        let ny = (2.0 * ey / SHADOW_CELL_M).ceil() as usize + 2;
        self.shadow.x0 = -ex;
        self.shadow.y0 = -ey;
        self.shadow.nx = nx;
        self.shadow.ny = ny;
        self.shadow.cells.resize(nx * ny, [1.0, 1.0]);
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
        let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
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

        // Pass 1: background. It depends on the camera and the board only, so
        // it is kept from the last frame with the same pose (the usual case:
        // the arm parks at the observe pose for every picture).
        let key = BackgroundKey {
            board_t_camera: *board_t_camera,
            intrinsics: *intrinsics,
            geometry: scene.geometry,
        };
        if self.bg_key != Some(key) {
            self.bg_depth.resize(w * h, 0.0);
            self.bg_kind.resize(w * h, 0);
            self.bg_face.resize(w * h, 0);
            self.bg.resize(w * h, BgPixel::default());
            for v in 0..h {
                for u in 0..w {
                    let i = v * w + u;
                    // Background pixels keep depth, kind, a normal code and
                    // their static shading inputs; no point or float normal.
                    let d = ray(u, v);
                    let (t, kind, code) = match background.hit(&o, &d) {
                        Some((t, kind, n)) => (
                            t as f32,
                            match kind {
                                BackgroundKind::Table => K_TABLE,
                                BackgroundKind::Board if n.z > 0.5 => K_BOARD,
                                BackgroundKind::Board => K_BOARD_SIDE,
                                BackgroundKind::Wall => K_WALL,
                            },
                            normal_code(&n),
                        ),
                        None => (f32::INFINITY, K_SKY, 4),
                    };
                    self.bg_depth[i] = t;
                    self.bg_kind[i] = kind;
                    self.bg_face[i] = code;
                    let p = o + d * t as f64;
                    self.bg[i] = self.background_pixel(kind, code, &p);
                }
            }
            self.bg_key = Some(key);
        }
        self.out.depth_m.copy_from_slice(&self.bg_depth);
        self.kind.copy_from_slice(&self.bg_kind);
        self.face.copy_from_slice(&self.bg_face);
        self.out.instance.fill(0);

        // Pass 2: produce, inside each piece's projected box.
        let light = variation.light_direction_board();
        let camera_t_board = board_t_camera.inverse();
        self.prepared.clear();
        self.out.classes.clear();
        self.out.piece_ids.clear();
        for piece in &scene.pieces {
            let p = prepare(
                piece,
                &camera_t_board,
                &o,
                intrinsics,
                &light,
                variation.light_softness_rad,
            );
            self.prepared.push(p);
            self.out.classes.push(piece.shape.food);
            self.out.piece_ids.push(piece.id);
        }
        for (k, (piece, prep)) in scene.pieces.iter().zip(&self.prepared).enumerate() {
            let [u0, v0, u1, v1] = prep.px_rect;
            for v in v0..v1 {
                for u in u0..u1 {
                    let i = v * w + u;
                    let d = prep.local_dir(&ray(u, v));
                    let t_max = self.out.depth_m[i] as f64;
                    if let Some(hit) = intersect_piece(&piece.shape, &prep.o_local, &d, t_max) {
                        self.out.depth_m[i] = hit.t as f32;
                        self.out.instance[i] = (k + 1).min(u16::MAX as usize) as u16;
                        self.kind[i] = K_PIECE;
                        self.face[i] = hit.face;
                        let (n, p) = (hit.n_local, hit.p_local);
                        self.normal[i] = [n.x as f32, n.y as f32, n.z as f32];
                        self.point[i] = [p.x as f32, p.y as f32, p.z as f32];
                    }
                }
            }
        }

        // Pass 3: the board's shadow and occlusion map.
        self.shadow_pass(scene, &background, &light, variation.light_softness_rad);

        // Pass 4: shading.
        self.shade_pass(scene, &ray, &light, intrinsics, variation);
        &self.out
    }

    fn shadow_pass(
        &mut self,
        scene: &RenderScene,
        bg: &Background,
        light: &Vector3<f64>,
        softness_rad: f64,
    ) {
        let sm = &mut self.shadow;
        // Walls: their shadow reaches at most wall height / tan(elevation)
        // plus the penumbra into the board, and the corner darkening a few
        // centimetres; cells farther in are simply lit.
        let reach_m = bg.wall_height_m() / light.z.max(0.05) * (1.0 + softness_rad) + 0.06;
        for ix in 0..sm.nx {
            let x = sm.x0 + ix as f64 * SHADOW_CELL_M;
            for iy in 0..sm.ny {
                let y = sm.y0 + iy as f64 * SHADOW_CELL_M;
                let dw = bg.distance_to_wall_m(x, y);
                sm.cells[ix * sm.ny + iy] = if dw > reach_m {
                    [1.0, 1.0]
                } else {
                    let vis = bg.wall_light_visibility(x, y, light, softness_rad) as f32;
                    // The corner between board and wall sees less of the room.
                    let ao = if dw >= 0.0 {
                        1.0 - 0.35 * (-dw / 0.012).exp() as f32
                    } else {
                        1.0
                    };
                    [vis, ao]
                };
            }
        }
        for (piece, prep) in scene.pieces.iter().zip(&self.prepared) {
            let ix0 = (((prep.shadow_rect[0] - sm.x0) / SHADOW_CELL_M)
                .floor()
                .max(0.0) as usize)
                .min(sm.nx);
            let iy0 = (((prep.shadow_rect[1] - sm.y0) / SHADOW_CELL_M)
                .floor()
                .max(0.0) as usize)
                .min(sm.ny);
            let ix1 = (((prep.shadow_rect[2] - sm.x0) / SHADOW_CELL_M)
                .ceil()
                .max(0.0) as usize
                + 1)
            .min(sm.nx);
            let iy1 = (((prep.shadow_rect[3] - sm.y0) / SHADOW_CELL_M)
                .ceil()
                .max(0.0) as usize
                + 1)
            .min(sm.ny);
            let l_local = prep.local_dir(light);
            let s_max = (prep.height_m + 0.005) / light.z.max(0.05);
            for ix in ix0..ix1 {
                let x = sm.x0 + ix as f64 * SHADOW_CELL_M;
                for iy in iy0..iy1 {
                    let y = sm.y0 + iy as f64 * SHADOW_CELL_M;
                    let cell = &mut sm.cells[ix * sm.ny + iy];
                    let p = prep.local_point(&Vector3::new(x, y, 0.0));
                    let d0 = piece_sdf(&piece.shape, &p);
                    if d0 < s_max {
                        cell[0] *=
                            soft_shadow(&piece.shape, &p, &l_local, s_max, softness_rad) as f32;
                    }
                    if d0 < AO_REACH_M {
                        cell[1] *= ambient_occlusion(&piece.shape, &p) as f32;
                    }
                }
            }
        }
    }

    /// The static shading inputs of a background pixel (see [`BgPixel`]).
    fn background_pixel(&self, kind: u8, code: u8, p: &Vector3<f64>) -> BgPixel {
        let q = |v: f32| (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
        let pf = Vector3::new(p.x as f32, p.y as f32, p.z as f32);
        let n = code_normal(code);
        let pal = &self.palette;
        let (albedo, ao) = match kind {
            K_BOARD => (self.wood.sample(pf.x, pf.y), 1.0),
            K_BOARD_SIDE => (shading::wood_edge(pal, &pf), 1.0),
            // Wall faces are darker near the board they stand on.
            K_WALL => (
                shading::wall_material(pal, &pf, &n).albedo,
                if n.z < 0.5 {
                    1.0 - 0.3 * (-(pf.z / 0.01)).exp()
                } else {
                    1.0
                },
            ),
            K_TABLE => (shading::table_albedo(pal, &pf), 1.0),
            _ => ([0.0; 3], 1.0),
        };
        let mut px = BgPixel {
            albedo: [q(albedo[0]), q(albedo[1]), q(albedo[2]), q(ao)],
            ..BgPixel::default()
        };
        if kind == K_BOARD {
            let sm = &self.shadow;
            let gx = ((p.x - sm.x0) * (1.0 / SHADOW_CELL_M)).clamp(0.0, (sm.nx - 2) as f64);
            let gy = ((p.y - sm.y0) * (1.0 / SHADOW_CELL_M)).clamp(0.0, (sm.ny - 2) as f64);
            let (ix, iy) = (gx as usize, gy as usize);
            px.shadow_cell = (ix * sm.ny + iy) as u32;
            px.shadow_w = [q((gx - ix as f64) as f32), q((gy - iy as f64) as f32)];
        }
        px
    }

    /// Shades every pixel into `out.rgb`. Background pixels (most of the
    /// image) read their static inputs from the background pass and only
    /// add this frame's light and shadows; produce is shaded in full.
    fn shade_pass(
        &mut self,
        scene: &RenderScene,
        ray: &impl Fn(usize, usize) -> Vector3<f64>,
        light: &Vector3<f64>,
        k: &PinholeIntrinsics,
        var: &Variation,
    ) {
        let (w, h) = (k.width as usize, k.height as usize);
        let lights = Lights {
            l: Vector3::new(light.x as f32, light.y as f32, light.z as f32),
            light: *light,
            li: var.light_intensity as f32,
            amb: var.ambient_intensity as f32,
            softness_rad: var.light_softness_rad,
        };
        let gain = [
            (var.exposure * var.white_balance[0]) as f32,
            (var.exposure * var.white_balance[1]) as f32,
            (var.exposure * var.white_balance[2]) as f32,
        ];
        // Sensor noise: a table of Gaussian levels for this sigma, indexed by
        // a per-pixel hash (3 x 10 bits: one hash serves the three channels).
        let sigma_bits = var.noise_sigma_levels.to_bits();
        if self.noise_sigma_bits != Some(sigma_bits) {
            self.noise_table.clear();
            let sigma = var.noise_sigma_levels.clamp(0.0, 1000.0) as f32;
            self.noise_table.extend(
                (0..NOISE_TABLE as u32)
                    .map(|j| (sigma * gauss(hash_u32(j ^ 0x6e6f_6973))).round() as i16),
            );
            self.noise_sigma_bits = Some(sigma_bits);
        }
        let vig = var.vignetting as f32;
        let (inv_fx, inv_fy) = (1.0 / k.fx as f32, 1.0 / k.fy as f32);
        let inv_r2 = 1.0 / ((k.cx / k.fx).powi(2) + (k.cy / k.fy).powi(2)) as f32;
        let frame_seed = hash_u32((var.seed as u32) ^ hash_u32((var.seed >> 32) as u32 ^ 0x5eed));
        let lut_scale = (LUT_SIZE - 1) as f32;
        // The board top faces +z: its Lambert term is the same for every pixel.
        let board_direct = lights.li * lights.l.z.max(0.0);
        const S: f32 = 1.0 / 255.0;
        for v in 0..h {
            let b = (v as f32 - k.cy as f32) * inv_fy;
            for u in 0..w {
                let i = v * w + u;
                let kind = self.kind[i];
                let (albedo, diffuse, spec, edge) = if kind == K_BOARD {
                    let bg = self.bg[i];
                    let c = &self.shadow.cells;
                    let j = bg.shadow_cell as usize;
                    let ny = self.shadow.ny;
                    let (p00, p01, p10, p11) = (c[j], c[j + 1], c[j + ny], c[j + ny + 1]);
                    let (fx, fy) = (bg.shadow_w[0] as f32 * S, bg.shadow_w[1] as f32 * S);
                    let bil = |q: usize| {
                        let near = p00[q] + (p01[q] - p00[q]) * fy;
                        let far = p10[q] + (p11[q] - p10[q]) * fy;
                        near + (far - near) * fx
                    };
                    let albedo = [
                        bg.albedo[0] as f32 * S,
                        bg.albedo[1] as f32 * S,
                        bg.albedo[2] as f32 * S,
                    ];
                    (
                        albedo,
                        lights.amb * bil(1) + board_direct * bil(0),
                        0.0,
                        1.0,
                    )
                } else if kind == K_PIECE {
                    self.shade_piece(scene, i, &ray(u, v), &lights)
                } else if kind == K_SKY {
                    ([0.0; 3], 0.0, 0.0, 1.0)
                } else {
                    self.shade_background(i, kind, &ray(u, v), &lights)
                };
                // Vignetting: a quadratic falloff set by the corner loss.
                let a = (u as f32 - k.cx as f32) * inv_fx;
                let vign = 1.0 - vig * (a * a + b * b) * inv_r2;
                let hsh = hash_u32(i as u32 ^ frame_seed);
                let rgb = &mut self.out.rgb[3 * i..3 * i + 3];
                let scale = edge * vign;
                for c in 0..3 {
                    let lin = (albedo[c] * diffuse + spec) * scale * gain[c];
                    // Clamped first, so the i32 cast is exact and cheap.
                    let idx = (lin * lut_scale).clamp(0.0, lut_scale) as i32 as usize;
                    let noise = self.noise_table[((hsh >> (10 * c)) as usize) & (NOISE_TABLE - 1)];
                    rgb[c] =
                        (self.lut[idx.min(LUT_SIZE - 1)] as i32 + noise as i32).clamp(0, 255) as u8;
                }
            }
        }
        for (d, &kind) in self.out.depth_m.iter_mut().zip(&self.kind) {
            if kind == K_SKY {
                *d = 0.0;
            }
        }
    }

    /// Walls, bench and board edge: the static albedo from the background
    /// pass, this frame's light (these are not shadowed by the produce).
    #[inline]
    fn shade_background(
        &self,
        i: usize,
        kind: u8,
        d: &Vector3<f64>,
        lights: &Lights,
    ) -> (Rgb, f32, f32, f32) {
        const S: f32 = 1.0 / 255.0;
        let bg = self.bg[i];
        let albedo = [
            bg.albedo[0] as f32 * S,
            bg.albedo[1] as f32 * S,
            bg.albedo[2] as f32 * S,
        ];
        let n = code_normal(self.face[i]);
        let ndl = n.dot(&lights.l).max(0.0);
        let hemi = 0.75 + 0.25 * n.z;
        let diffuse = lights.amb * hemi * bg.albedo[3] as f32 * S + lights.li * ndl;
        // Only the PLA walls have a sheen worth computing.
        let spec = if kind == K_WALL && ndl > 0.0 {
            let view = -Vector3::new(d.x as f32, d.y as f32, d.z as f32).normalize();
            let half = (lights.l + view).normalize();
            0.12 * lights.li * n.dot(&half).max(0.0).powi(24)
        } else {
            0.0
        };
        (albedo, diffuse, spec, 1.0)
    }

    /// A produce pixel: its material, shadows from the other pieces, Lambert
    /// and Blinn-Phong, and a darkening towards the silhouette. Returns
    /// (albedo, diffuse irradiance, specular radiance, silhouette factor).
    #[inline(never)]
    fn shade_piece(
        &self,
        scene: &RenderScene,
        i: usize,
        d: &Vector3<f64>,
        lights: &Lights,
    ) -> (Rgb, f32, f32, f32) {
        let view = -Vector3::new(d.x as f32, d.y as f32, d.z as f32).normalize();
        let ([px, py, pz], [nx, ny, nz]) = (self.point[i], self.normal[i]);
        let (p, n) = (Vector3::new(px, py, pz), Vector3::new(nx, ny, nz));
        let idx = self.out.instance[i] as usize - 1;
        let piece = &scene.pieces[idx];
        let prep = &self.prepared[idx];
        let m = piece_material(&self.palette, piece, &p, &n, self.face[i], prep.seed);
        // Shadows cast by the other pieces.
        let pb = Vector3::new(
            prep.tx + prep.cos * p.x as f64 - prep.sin * p.y as f64,
            prep.ty + prep.sin * p.x as f64 + prep.cos * p.y as f64,
            p.z as f64,
        );
        let mut vis = 1.0f32;
        for (j, other) in self.prepared.iter().enumerate() {
            if j == idx || pb.z > other.height_m || !other.in_shadow_rect(pb.x, pb.y) {
                continue;
            }
            let q = other.local_point(&pb);
            let s_max = (other.height_m - pb.z + 0.005) / lights.light.z.max(0.05);
            if piece_sdf(&scene.pieces[j].shape, &q) < s_max {
                let lj = other.local_dir(&lights.light);
                vis *=
                    soft_shadow(&scene.pieces[j].shape, &q, &lj, s_max, lights.softness_rad) as f32;
            }
        }
        let nrm = prep.board_dir_f32(&m.normal);
        // Produce darkens towards its silhouette: the rim sees the board and
        // its neighbours more than the room, so touching pieces keep a dark
        // seam between them.
        let ndv = nrm.dot(&view).clamp(0.0, 1.0);
        let edge = 0.45 + 0.55 * ndv.sqrt();
        let ndl = nrm.dot(&lights.l).max(0.0);
        // Hemispherical ambient: the room above is brighter than the board below.
        let hemi = 0.75 + 0.25 * nrm.z;
        let diffuse = lights.amb * hemi + lights.li * ndl * vis;
        let spec = if ndl > 0.0 {
            let half = (lights.l + view).normalize();
            m.ks * lights.li * vis * nrm.dot(&half).max(0.0).powi(m.shininess)
        } else {
            0.0
        };
        (m.albedo, diffuse, spec, edge)
    }
}

/// Packs an axis-aligned unit normal (background surfaces) into a byte.
#[inline]
fn normal_code(n: &Vector3<f64>) -> u8 {
    let axis = if n.x.abs() > 0.5 {
        0
    } else if n.y.abs() > 0.5 {
        1
    } else {
        2
    };
    2 * axis as u8 + u8::from(n[axis] < 0.0)
}

/// The normal a [`normal_code`] stands for.
#[inline]
fn code_normal(code: u8) -> Vector3<f32> {
    let mut n = Vector3::zeros();
    n[(code as usize / 2).min(2)] = if code.is_multiple_of(2) { 1.0 } else { -1.0 };
    n
}

/// Per-frame bookkeeping for a piece: transforms, the pixel box to cast in
/// and the board region it can darken.
fn prepare(
    piece: &RenderPiece,
    camera_t_board: &Isometry3<f64>,
    camera_in_board: &Vector3<f64>,
    k: &PinholeIntrinsics,
    light: &Vector3<f64>,
    softness_rad: f64,
) -> Prepared {
    let [tx, ty, yaw] = piece.pose_board;
    let (sin, cos) = yaw.sin_cos();
    let mut prep = Prepared {
        cos,
        sin,
        tx,
        ty,
        o_local: Vector3::zeros(),
        px_rect: [0; 4],
        shadow_rect: [0.0; 4],
        height_m: piece.shape.whole.height_m(),
        seed: shading::piece_seed(piece.id),
    };
    prep.o_local = prep.local_point(camera_in_board);
    let (lo, hi) = local_bounds(&piece.shape);
    let corners_xy = [
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [hi[0], hi[1]],
        [lo[0], hi[1]],
    ];
    let (mut umin, mut vmin, mut umax, mut vmax) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    let (mut bx0, mut by0, mut bx1, mut by1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    let mut behind = false;
    for [x, y] in corners_xy {
        let (bx, by) = (tx + cos * x - sin * y, ty + sin * x + cos * y);
        (bx0, by0, bx1, by1) = (bx0.min(bx), by0.min(by), bx1.max(bx), by1.max(by));
        for z in [0.0, prep.height_m] {
            let pc = camera_t_board * Point3::new(bx, by, z);
            match k.project(&pc) {
                Some([u, v]) if pc.z > 1e-3 => {
                    (umin, vmin, umax, vmax) = (umin.min(u), vmin.min(v), umax.max(u), vmax.max(v));
                }
                _ => behind = true,
            }
        }
    }
    let (w, h) = (k.width as f64, k.height as f64);
    prep.px_rect = if behind {
        [0, 0, k.width as usize, k.height as usize]
    } else {
        let clamp_w = |x: f64| x.clamp(0.0, w) as usize;
        let clamp_h = |x: f64| x.clamp(0.0, h) as usize;
        [
            clamp_w(umin.floor() - 1.0),
            clamp_h(vmin.floor() - 1.0),
            clamp_w(umax.ceil() + 2.0),
            clamp_h(vmax.ceil() + 2.0),
        ]
    };
    // Shadow region: the footprint box swept away from the light down to the
    // board, grown by the penumbra and the contact-darkening reach.
    let lz = light.z.max(0.05);
    let (sx, sy) = (-light.x / lz * prep.height_m, -light.y / lz * prep.height_m);
    let grow = AO_REACH_M + prep.height_m / lz * softness_rad + SHADOW_CELL_M;
    prep.shadow_rect = [
        bx0.min(bx0 + sx) - grow,
        by0.min(by0 + sy) - grow,
        bx1.max(bx1 + sx) + grow,
        by1.max(by1 + sy) + grow,
    ];
    prep
}

/// Local-frame xy bounding box of a piece: the whole's box clipped by the
/// cuts (on a fixed-size polygon, so no allocation).
fn local_bounds(shape: &PieceShape) -> ([f64; 2], [f64; 2]) {
    let (x0, x1, r) = match shape.whole {
        WholeShape::Sphere { radius_m } => (-radius_m, radius_m, radius_m),
        WholeShape::Capsule {
            half_length_m,
            radius_neg_m,
            radius_pos_m,
        } => (
            -half_length_m - radius_neg_m,
            half_length_m + radius_pos_m,
            radius_neg_m.max(radius_pos_m),
        ),
    };
    const CAP: usize = 24;
    let mut poly = [[0.0f64; 2]; CAP];
    let mut n = 4;
    poly[..4].copy_from_slice(&[[x0, -r], [x1, -r], [x1, r], [x0, r]]);
    if shape.cuts.len() <= CAP - 4 {
        for cut in &shape.cuts {
            let mut next = [[0.0f64; 2]; CAP];
            let mut m = 0;
            for i in 0..n {
                let (p, q) = (poly[i], poly[(i + 1) % n]);
                let (dp, dq) = (cut.signed_distance_m(p), cut.signed_distance_m(q));
                if dp <= 0.0 && m < CAP {
                    next[m] = p;
                    m += 1;
                }
                if ((dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0)) && m < CAP {
                    let t = dp / (dp - dq);
                    next[m] = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
                    m += 1;
                }
            }
            if m < 3 {
                // Nothing left: an empty box far away.
                return ([0.0, 0.0], [0.0, 0.0]);
            }
            poly = next;
            n = m;
        }
    }
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in &poly[..n] {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    (lo, hi)
}

/// Fraction of the main light that reaches local point `p` past the piece
/// (1 lit .. 0 umbra), by sphere tracing towards the light and keeping the
/// narrowest clearance relative to the distance travelled (a penumbra whose
/// width grows with the distance to the occluder, as for a real lamp).
#[inline]
fn soft_shadow(
    shape: &PieceShape,
    p: &Vector3<f64>,
    l: &Vector3<f64>,
    s_max: f64,
    softness_rad: f64,
) -> f64 {
    let k = softness_rad.max(1e-3);
    let mut res: f64 = 1.0;
    let mut s = 0.0015;
    for _ in 0..40 {
        let h = piece_sdf(shape, &(p + l * s));
        if h < 1e-4 {
            return 0.0;
        }
        res = res.min(h / (k * s));
        s += h.clamp(0.0015, 0.03);
        if s > s_max {
            break;
        }
    }
    let r = res.clamp(0.0, 1.0);
    r * r * (3.0 - 2.0 * r)
}

/// Ambient light left at a board point (local frame) next to a piece: a few
/// distance samples straight up, the way the piece closes off the sky.
#[inline]
fn ambient_occlusion(shape: &PieceShape, p: &Vector3<f64>) -> f64 {
    let mut occ = 0.0;
    for (h, wgt) in [(0.003, 0.45), (0.009, 0.3), (0.02, 0.25)] {
        let d = piece_sdf(shape, &Vector3::new(p.x, p.y, p.z + h));
        occ += wgt * ((h - d) / h).clamp(0.0, 1.0);
    }
    1.0 - 0.75 * occ
}

/// The material of a piece at a local point, by food and face.
fn piece_material(
    pal: &Palette,
    piece: &RenderPiece,
    p: &Vector3<f32>,
    n: &Vector3<f32>,
    face: u8,
    seed: u32,
) -> Material {
    let whole = &piece.shape.whole;
    let flesh = face != 0;
    match (piece.shape.food, flesh) {
        (FoodClass::Apple, false) => {
            shading::apple_skin(pal, p, n, whole.max_radius_m() as f32, seed)
        }
        (FoodClass::Apple, true) => {
            shading::apple_flesh(pal, p, n, whole.max_radius_m() as f32, seed)
        }
        (FoodClass::Cucumber, false) => shading::cucumber_skin(pal, whole, p, n, seed),
        (FoodClass::Cucumber, true) => shading::cucumber_flesh(pal, whole, p, n, seed),
        (FoodClass::Carrot, false) => shading::carrot_skin(pal, whole, p, n, seed),
        (FoodClass::Carrot, true) => shading::carrot_flesh(pal, whole, p, n, seed),
    }
}
