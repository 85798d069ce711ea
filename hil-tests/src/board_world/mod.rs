//! The board world: pieces of produce lying on the cutting board, seen from
//! above as a 2D world, with the walls and the blade.
//!
//! What it models, and how:
//! - Contacts and sliding between pieces, walls and the blade's sides are
//!   rapier2d's (f32, single-threaded, so bit-identical for the same seed
//!   and inputs). Each piece is a convex polygon collider (its footprint in
//!   the frame of the whole it came from) with mass = density x volume.
//!   There is no rapier gravity (the world is top-down); floor friction is
//!   added here each step as Coulomb friction (mu m g, plus the blade's
//!   downward load on a piece being cut) and a torsional friction, both
//!   clamped so they stop a piece rather than reverse it.
//! - Vertical: the blade edge is a horizontal segment. The board under it is
//!   a stiff spring-damper; produce under it resists with the elastic-plastic
//!   law of [`cutting`], and a piece splits along the blade line when the cut
//!   has started and the edge reaches the board across the piece's full
//!   chord. A blade line that would leave a sliver pushes the piece aside.
//! - Lateral: with its edge below a piece's surface beside it, the blade (a
//!   kinematic thin box) pushes the piece; the contact force comes back in
//!   [`BladeContact::force_on_blade_board_n`]. The blade takes part in
//!   contacts only while its edge is below the top of a piece near it.
//! - Failure modes ([`FailureModes`]): stuck children (one rigid body with
//!   several colliders until a disturb), rolling out from under the blade,
//!   slipping along a wall. All draw from the world's seeded generator.
//!
//! Blade-piece relation per piece: *clear* (rapier contacts on), *engaged*
//! (the blade came down into it; contacts off, the cutting law acts) or
//! *passing* (the blade is in or beside it after a cut, roll or slip;
//! contacts off until the blade no longer overlaps it, so the blade standing
//! in the kerf does not shove the children).

pub mod cutting;
pub mod failure_modes;
pub mod geometry;

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{
    Collider, ColliderBuilder, ColliderHandle, Group, InteractionGroups, InteractionTestMode,
    PhysicsWorld, Pose, RigidBodyBuilder, RigidBodyHandle, SharedShape, Vector,
};
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

pub use cutting::{CuttingConfig, FoodCutting};
pub use failure_modes::FailureModes;

use crate::produce::{FoodDimensions, PieceShape, polygon_area_m2, polygon_centroid};
use crate::scene::{SceneError, SceneSpec};
use cutting::{Displacement, Engagement};
use geometry::{
    extent_along, inverse_pose_point, line_angle_between, line_chord, rotate,
    segment_polygon_distance, transform_polygon, wrap_half_pi,
};
use robochop_shared::cell::BoardGeometry;

/// Settings of the board world (serde: every field optional in a file,
/// defaults as below).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Which failure modes are on, and how often.
    pub failure_modes: FailureModes,
    /// Floor (Coulomb) friction coefficient of produce on the board (apple on
    /// plywood: about 0.5), for every food without an override.
    pub friction_mu: f64,
    /// Per-food overrides of `friction_mu`.
    pub friction_mu_by_food: FoodFriction,
    /// Effective radius of the torsional friction as a fraction of the
    /// radius of a disc with the footprint's area (a uniform disc gives
    /// 2/3; round produce touches the board on a small patch, so less).
    pub torsional_radius_fraction: f64,
    /// Friction coefficient of the side contacts (piece-piece, piece-wall,
    /// piece-blade) that rapier solves.
    pub contact_friction: f64,
    /// Gravity, m/s^2 (floor friction only: the world is top-down).
    pub gravity_m_s2: f64,
    /// Cutting and board contact.
    pub cutting: CuttingConfig,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            failure_modes: FailureModes::default(),
            friction_mu: 0.5,
            // Wet cucumber and carrot skins slide a little more easily.
            friction_mu_by_food: FoodFriction {
                apple: None,
                cucumber: Some(0.4),
                carrot: Some(0.4),
            },
            torsional_radius_fraction: 0.4,
            contact_friction: 0.3,
            gravity_m_s2: 9.81,
            cutting: CuttingConfig::default(),
        }
    }
}

impl WorldConfig {
    /// Floor friction coefficient of a food.
    pub fn friction_mu_for(&self, food: FoodClass) -> f64 {
        let o = &self.friction_mu_by_food;
        match food {
            FoodClass::Apple => o.apple,
            FoodClass::Cucumber => o.cucumber,
            FoodClass::Carrot => o.carrot,
        }
        .unwrap_or(self.friction_mu)
    }
}

/// Per-food floor friction coefficients; `None` uses [`WorldConfig::friction_mu`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FoodFriction {
    /// Apple skin on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub apple: Option<f64>,
    /// Cucumber skin on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cucumber: Option<f64>,
    /// Carrot skin on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub carrot: Option<f64>,
}

/// Identity of a piece; children of a cut get new ids, never reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct PieceId(pub u32);

impl core::fmt::Display for PieceId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "piece {}", self.0)
    }
}

/// A piece on the board, as it is now.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Its identity.
    pub id: PieceId,
    /// Its shape, in the local frame of the whole it came from.
    pub shape: PieceShape,
    /// Pose of that local frame on the board: `[x_m, y_m, yaw_rad]`.
    pub pose_board: [f64; 3],
    /// Velocity of the local frame's origin: `[vx_m_s, vy_m_s, yaw_rate_rad_s]`.
    pub velocity_board: [f64; 3],
    /// The stuck group it belongs to, if it is stuck to other pieces.
    pub stuck_group: Option<u32>,
}

/// Where the blade is, given each step by the arm model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BladeState {
    /// Centre of the cutting edge, board frame, metres (z = height above the board).
    pub edge_centre_board_m: [f64; 3],
    /// Direction of the blade's long axis in board xy, radians.
    pub yaw_rad: f64,
    /// Velocity of the edge centre, board frame, m/s.
    pub velocity_board_m_s: [f64; 3],
    /// Length of the cutting edge, metres.
    pub length_m: f64,
    /// Thickness of the blade, metres.
    pub thickness_m: f64,
}

impl BladeState {
    fn is_valid(&self) -> bool {
        self.edge_centre_board_m
            .iter()
            .chain(self.velocity_board_m_s.iter())
            .all(|v| v.is_finite())
            && self.yaw_rad.is_finite()
            && self.length_m > 0.0
            && self.thickness_m > 0.0
            && self.length_m.is_finite()
            && self.thickness_m.is_finite()
    }
}

/// What the blade felt in one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BladeContact {
    /// Force on the blade, board frame, newtons: +z when pushed up by
    /// produce or board; x, y from the pieces it pushes sideways.
    pub force_on_blade_board_n: [f64; 3],
    /// The edge is within the contact tolerance of the board, or below it.
    pub touching_board: bool,
    /// The edge is pressing into the flesh of some piece.
    pub in_produce: bool,
    /// Cuts, rolls and slips that happened in this step. A roll or a slip
    /// along a wall is reported as a `CutEvent` with `rolled = true` whose
    /// `children` are both the piece itself (nothing was cut); use
    /// [`BladeContact::splits`] for the real cuts.
    pub cuts: Vec<CutEvent>,
    /// Stuck groups shaken apart in this step.
    pub separated_groups: Vec<u32>,
    /// Pieces that the blade set slipping along a wall in this step (the
    /// cut goes on where the blade now is on the piece, or misses).
    pub slipped: Vec<PieceId>,
}

impl BladeContact {
    /// The events that split a piece (excludes rolls).
    pub fn splits(&self) -> impl Iterator<Item = &CutEvent> {
        self.cuts.iter().filter(|c| !c.rolled)
    }
}

/// One cut (or roll, see [`BladeContact::cuts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CutEvent {
    /// The piece that was cut (or rolled).
    pub parent: PieceId,
    /// The two pieces it became (the parent twice for a roll).
    pub children: [PieceId; 2],
    /// The children stayed stuck together.
    pub stuck: bool,
    /// The piece rolled or slipped away instead of being cut.
    pub rolled: bool,
}

/// Collision groups: pieces collide with pieces, walls and (when allowed) the blade.
const GROUP_PIECE: Group = Group::GROUP_1;
const GROUP_BLADE: Group = Group::GROUP_2;
const GROUP_WALL: Group = Group::GROUP_3;

fn piece_groups(blade_contact: bool) -> InteractionGroups {
    let filter = if blade_contact {
        GROUP_PIECE | GROUP_WALL | GROUP_BLADE
    } else {
        GROUP_PIECE | GROUP_WALL
    };
    InteractionGroups::new(GROUP_PIECE, filter, InteractionTestMode::And)
}

/// Rapier's tolerances scale with this (metres): pieces are centimetres.
const LENGTH_UNIT_M: f32 = 0.05;
/// Steps to keep simulating after the last motion, so that contacts settle
/// before the world is allowed to skip the rigid-body step.
const SETTLE_STEPS: u32 = 50;
/// The blade counts as near a piece within this of its footprint, metres.
const NEAR_MARGIN_M: f64 = 0.01;
/// A stuck group's cut line counts as "the gap" within this distance, metres, and angle.
const GAP_DISTANCE_M: f64 = 0.003;
const GAP_ANGLE_RAD: f64 = 15.0 * core::f64::consts::PI / 180.0;
/// How long a piece slipping along a wall slides free of the blade's load, seconds.
const SLIP_WINDOW_S: f64 = 0.15;

#[derive(Debug, Clone, PartialEq)]
enum Relation {
    Clear,
    Passing,
    Engaged(Engagement),
}

/// Derived data of a piece, parallel to `BoardWorld::pieces`.
#[derive(Debug, Clone)]
struct PieceState {
    footprint_local_m: Vec<[f64; 2]>,
    centroid_local_m: [f64; 2],
    radius_m: f64,
    area_m2: f64,
    volume_m3: f64,
    whole_volume_m3: f64,
    height_m: f64,
    body: RigidBodyHandle,
    collider: ColliderHandle,
    relation: Relation,
    blade_contact: bool,
    want_blade_contact: bool,
    normal_load_n: f64,
}

/// A group of pieces stuck together: they share one rigid body; the lines
/// where they were cut, in their (common) local frame, mark "the gap".
#[derive(Debug, Clone, Default)]
struct StuckGroup {
    lines_local: Vec<([f64; 2], f64)>,
}

#[derive(Debug, Clone, PartialEq)]
enum Action {
    Split {
        index: usize,
        point_local: [f64; 2],
        angle_local: f64,
    },
    Displace {
        index: usize,
        displacement: Displacement,
    },
    Slip {
        index: usize,
        displacement: Displacement,
    },
    Separate {
        group: u32,
        exclude_touching: bool,
    },
}

/// The board, its pieces, the walls and the blade (see the module docs).
pub struct BoardWorld {
    geometry: BoardGeometry,
    config: WorldConfig,
    rng: ChaCha8Rng,
    time_s: f64,
    physics: PhysicsWorld,
    pieces: Vec<Piece>,
    states: Vec<PieceState>,
    groups: BTreeMap<u32, StuckGroup>,
    next_piece_id: u32,
    next_group_id: u32,
    blade_body: RigidBodyHandle,
    blade_collider: ColliderHandle,
    blade_enabled: bool,
    blade_dims_m: (f64, f64),
    prev_blade_yaw_rad: Option<f64>,
    settle_steps: u32,
    body_scratch: Vec<(RigidBodyHandle, f64, f64, f64)>,
}

impl core::fmt::Debug for BoardWorld {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BoardWorld")
            .field("time_s", &self.time_s)
            .field("pieces", &self.pieces)
            .finish_non_exhaustive()
    }
}

/// Volume of a piece by midpoint quadrature of its vertical thickness over
/// its footprint: the solid spans `axis_height +- (top - axis_height)`.
fn piece_volume_m3(shape: &PieceShape, footprint: &[[f64; 2]]) -> f64 {
    if footprint.len() < 3 {
        return 0.0;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in footprint {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    const N: usize = 48;
    let (dx, dy) = ((x1 - x0) / N as f64, (y1 - y0) / N as f64);
    let zc = shape.whole.axis_height_m();
    let mut sum = 0.0;
    for i in 0..N {
        for j in 0..N {
            let p = [x0 + (i as f64 + 0.5) * dx, y0 + (j as f64 + 0.5) * dy];
            if let Some(top) = shape.top_height_m(p) {
                sum += 2.0 * (top - zc).max(0.0);
            }
        }
    }
    sum * dx * dy
}

/// Speed that a piece sliding on the board with friction `mu` needs to
/// travel `distance_m` before it stops.
fn slide_speed_m_s(mu: f64, g: f64, distance_m: f64) -> f64 {
    (2.0 * mu * g * distance_m.max(0.0)).sqrt()
}

fn to_pose(p: [f64; 3]) -> Pose {
    Pose::new(Vector::new(p[0] as f32, p[1] as f32), p[2] as f32)
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

impl BoardWorld {
    /// An empty board.
    pub fn new(geometry: BoardGeometry, config: WorldConfig, seed: u64) -> Self {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::ZERO;
        {
            let ip = &mut physics.integration_parameters;
            ip.length_unit = LENGTH_UNIT_M;
            ip.dt = 0.001;
            // Recycled contacts may be stale by this much: keep it well under a millimetre.
            ip.normalized_contact_recycle_distance = 0.004;
        }
        let walls = physics.insert_body(RigidBodyBuilder::fixed());
        let [hx, hy] = geometry.half_extents_m();
        let t = geometry.wall_thickness_m.max(0.005);
        let wall_groups = InteractionGroups::new(GROUP_WALL, GROUP_PIECE, InteractionTestMode::And);
        for (cx, cy, ex, ey) in [
            (hx + 0.5 * t, 0.0, 0.5 * t, hy + t),
            (-(hx + 0.5 * t), 0.0, 0.5 * t, hy + t),
            (0.0, hy + 0.5 * t, hx + t, 0.5 * t),
            (0.0, -(hy + 0.5 * t), hx + t, 0.5 * t),
        ] {
            physics.insert_collider(
                ColliderBuilder::cuboid(ex as f32, ey as f32)
                    .translation(Vector::new(cx as f32, cy as f32))
                    .friction(config.contact_friction as f32)
                    .restitution(0.0)
                    .collision_groups(wall_groups),
                Some(walls),
            );
        }
        let blade_dims_m = (0.18, 0.002);
        let blade_body = physics.insert_body(
            RigidBodyBuilder::kinematic_position_based().translation(Vector::new(0.0, 10.0)),
        );
        let blade_collider = physics.insert_collider(
            ColliderBuilder::cuboid((0.5 * blade_dims_m.0) as f32, (0.5 * blade_dims_m.1) as f32)
                .enabled(false)
                .friction(0.2)
                .restitution(0.0)
                .collision_groups(InteractionGroups::new(
                    GROUP_BLADE,
                    GROUP_PIECE,
                    InteractionTestMode::And,
                )),
            Some(blade_body),
        );
        BoardWorld {
            geometry,
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
            time_s: 0.0,
            physics,
            pieces: Vec::new(),
            states: Vec::new(),
            groups: BTreeMap::new(),
            next_piece_id: 0,
            next_group_id: 0,
            blade_body,
            blade_collider,
            blade_enabled: false,
            blade_dims_m,
            prev_blade_yaw_rad: None,
            settle_steps: SETTLE_STEPS,
            body_scratch: Vec::new(),
        }
    }

    /// A board holding the objects of a scene (checked against `geometry`).
    pub fn from_scene(
        scene: &SceneSpec,
        geometry: BoardGeometry,
        config: WorldConfig,
        seed: u64,
    ) -> Result<Self, SceneError> {
        scene.validate_on(&geometry)?;
        let mut world = BoardWorld::new(geometry, config, seed);
        for (i, o) in scene.objects.iter().enumerate() {
            let shape = o.piece_shape().map_err(|e| match e {
                SceneError::Invalid {
                    field,
                    line,
                    message,
                    ..
                } => SceneError::Invalid {
                    object: i,
                    field,
                    line,
                    message,
                },
                other => other,
            })?;
            let pose = o.pose_board(&shape);
            world.add_piece(shape, pose);
        }
        Ok(world)
    }

    /// Put a piece on the board, at rest; returns its id.
    pub fn add_piece(&mut self, shape: PieceShape, pose_board: [f64; 3]) -> PieceId {
        let id = PieceId(self.next_piece_id);
        self.next_piece_id += 1;
        let body = self
            .physics
            .insert_body(RigidBodyBuilder::dynamic().pose(to_pose(pose_board)));
        let state = self.make_state(&shape, body, id, true);
        self.pieces.push(Piece {
            id,
            shape,
            pose_board,
            velocity_board: [0.0; 3],
            stuck_group: None,
        });
        self.states.push(state);
        self.settle_steps = SETTLE_STEPS;
        id
    }

    /// The pieces, in a stable order (a cut replaces its parent by the two children).
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// One piece by id.
    pub fn piece(&self, id: PieceId) -> Option<&Piece> {
        self.pieces.iter().find(|p| p.id == id)
    }

    /// The board.
    pub fn geometry(&self) -> &BoardGeometry {
        &self.geometry
    }

    /// The settings.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Simulated time since the world was made, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Per piece: footprint area (m^2), volume (m^3), the whole's volume
    /// (m^3) and height (m), in `pieces()` order.
    pub(crate) fn piece_metrics(&self) -> impl Iterator<Item = (&Piece, f64, f64, f64, f64)> {
        self.pieces
            .iter()
            .zip(&self.states)
            .map(|(p, s)| (p, s.area_m2, s.volume_m3, s.whole_volume_m3, s.height_m))
    }

    /// Footprint of a piece in the board frame (convex, counter-clockwise).
    pub fn footprint_board_m(&self, index: usize) -> Vec<[f64; 2]> {
        match (self.pieces.get(index), self.states.get(index)) {
            (Some(p), Some(s)) => transform_polygon(&s.footprint_local_m, p.pose_board),
            _ => Vec::new(),
        }
    }

    fn make_state(
        &mut self,
        shape: &PieceShape,
        body: RigidBodyHandle,
        id: PieceId,
        blade_contact: bool,
    ) -> PieceState {
        let footprint = geometry::dedup_polygon(&shape.footprint_local_m(), 1e-7);
        let area_m2 = polygon_area_m2(&footprint);
        let centroid = polygon_centroid(&footprint);
        let radius_m = footprint
            .iter()
            .map(|p| (p[0] - centroid[0]).hypot(p[1] - centroid[1]))
            .fold(0.0, f64::max);
        let volume_m3 = piece_volume_m3(shape, &footprint);
        let whole = PieceShape::whole(shape.food, shape.whole);
        let whole_volume_m3 = piece_volume_m3(&whole, &whole.footprint_local_m());
        let mass_kg = (FoodDimensions::of(shape.food).density_kg_m3 * volume_m3).max(1e-4);
        let collider = self.physics.insert_collider(
            piece_collider(
                &footprint,
                mass_kg,
                id,
                self.config.contact_friction,
                blade_contact,
            ),
            Some(body),
        );
        PieceState {
            footprint_local_m: footprint,
            centroid_local_m: centroid,
            radius_m,
            area_m2,
            volume_m3,
            whole_volume_m3,
            height_m: shape.height_m(),
            body,
            collider,
            relation: Relation::Clear,
            blade_contact,
            want_blade_contact: blade_contact,
            normal_load_n: 0.0,
        }
    }

    /// Advance the world by `dt_s` with the blade where `blade` says (or
    /// away, for `None`); returns what the blade felt. Called at 1 kHz.
    pub fn step(&mut self, dt_s: f64, blade: Option<&BladeState>) -> BladeContact {
        let mut out = BladeContact::default();
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return out;
        }
        let blade = blade.filter(|b| b.is_valid());
        for st in &mut self.states {
            st.normal_load_n = 0.0;
            st.want_blade_contact = st.blade_contact;
        }
        let mut actions: Vec<Action> = Vec::new();
        match blade {
            Some(b) => {
                let yaw_rate = self
                    .prev_blade_yaw_rad
                    .map_or(0.0, |y| wrap_half_pi(b.yaw_rad - y) / dt_s);
                self.prev_blade_yaw_rad = Some(b.yaw_rad);
                if yaw_rate.abs() > self.config.failure_modes.disturb_yaw_rate_rad_s {
                    self.disturb_by_rotation(b, &mut actions);
                }
                let (fz_produce, in_produce) = self.blade_pass(b, dt_s, &mut actions);
                let z = b.edge_centre_board_m[2];
                let fz_board = self
                    .config
                    .cutting
                    .board_force_n(z, b.velocity_board_m_s[2]);
                out.force_on_blade_board_n[2] = fz_produce + fz_board;
                out.touching_board = z <= self.config.cutting.board_contact_tolerance_m;
                out.in_produce = in_produce;
            }
            None => {
                self.prev_blade_yaw_rad = None;
                for st in &mut self.states {
                    st.relation = Relation::Clear;
                }
            }
        }
        self.apply_actions(actions, &mut out);
        self.update_blade_body(blade);
        self.update_contact_groups();
        if self.needs_physics() {
            self.apply_floor_friction(dt_s);
            self.physics.integration_parameters.dt = dt_s as f32;
            self.physics.step();
            self.read_back();
            if self.blade_enabled {
                self.read_blade_contacts(dt_s, &mut out);
            }
        }
        self.time_s += dt_s;
        out
    }

    /// Whether anything can move this step; a world at rest with the blade
    /// away skips the rigid-body step entirely (the common case at 1 kHz).
    fn needs_physics(&mut self) -> bool {
        let moving = self.states.iter().any(|s| {
            self.physics
                .bodies
                .get(s.body)
                .is_some_and(|b| b.linvel() != Vector::ZERO || b.angvel() != 0.0)
        });
        if moving || self.blade_enabled {
            self.settle_steps = SETTLE_STEPS;
            return true;
        }
        if self.settle_steps > 0 {
            self.settle_steps -= 1;
            return true;
        }
        false
    }

    /// The vertical blade model and the blade-piece relations, piece by piece.
    /// Returns the produce's upward force on the blade and whether the edge is in flesh.
    fn blade_pass(&mut self, b: &BladeState, dt_s: f64, actions: &mut Vec<Action>) -> (f64, bool) {
        let BoardWorld {
            pieces,
            states,
            rng,
            config,
            groups,
            geometry,
            time_s,
            ..
        } = self;
        let z = b.edge_centre_board_m[2];
        let vz = b.velocity_board_m_s[2];
        let half_len = 0.5 * b.length_m;
        let half_t = 0.5 * b.thickness_m;
        let centre = [b.edge_centre_board_m[0], b.edge_centre_board_m[1]];
        let n_board = [-b.yaw_rad.sin(), b.yaw_rad.cos()];
        let cut = &config.cutting;
        let fm = &config.failure_modes;
        let (mut fz, mut in_produce) = (0.0, false);
        for i in 0..pieces.len() {
            let piece = &pieces[i];
            let st = &mut states[i];
            if z >= st.height_m {
                // Above the whole piece: no contact of any kind.
                st.relation = Relation::Clear;
                st.want_blade_contact = false;
                continue;
            }
            let pose = piece.pose_board;
            let c_local = inverse_pose_point(pose, centre);
            let a_local = b.yaw_rad - pose[2];
            let dir = [a_local.cos(), a_local.sin()];
            let nrm = [-dir[1], dir[0]];
            let seg_a = [
                c_local[0] - half_len * dir[0],
                c_local[1] - half_len * dir[1],
            ];
            let seg_b = [
                c_local[0] + half_len * dir[0],
                c_local[1] + half_len * dir[1],
            ];
            let near_c = geometry::closest_on_segment(st.centroid_local_m, seg_a, seg_b);
            let d_c =
                (near_c[0] - st.centroid_local_m[0]).hypot(near_c[1] - st.centroid_local_m[1]);
            if d_c > st.radius_m + half_t + NEAR_MARGIN_M {
                st.relation = Relation::Clear;
                st.want_blade_contact = false;
                continue;
            }
            let chord = line_chord(&st.footprint_local_m, c_local, dir);
            let overlap = chord.and_then(|(s0, s1)| {
                let (a, e) = (s0.max(-half_len), s1.min(half_len));
                (e - a > 1e-6).then_some((a, e))
            });
            let relation = core::mem::replace(&mut st.relation, Relation::Clear);
            st.relation = match relation {
                Relation::Engaged(mut e) => {
                    st.want_blade_contact = false;
                    if overlap.is_none() || z > e.front_z_m {
                        // Slid off the piece or lifted out of the kerf.
                        Relation::Passing
                    } else {
                        let food = cut.food(piece.shape.food);
                        let f = e.update(z, vz, food);
                        // The piece may have slid under the blade: coverage is of the chord now.
                        if let Some((s0, s1)) = chord {
                            e.full_coverage = s0 >= -half_len - 1e-3 && s1 <= half_len + 1e-3;
                        }
                        let pressing_hard =
                            e.elastic_force_n(z) >= fm.roll_force_fraction * e.fracture_n;
                        if let Some(d) = e.displacement
                            && pressing_hard
                        {
                            actions.push(Action::Displace {
                                index: i,
                                displacement: d,
                            });
                            Relation::Passing
                        } else {
                            if let Some(d) = e.slip
                                && pressing_hard
                            {
                                actions.push(Action::Slip {
                                    index: i,
                                    displacement: d,
                                });
                                e.slip = None;
                                e.slip_time_s = Some(*time_s);
                            }
                            // While it slides along the wall the blade does not pin it to the board.
                            let sliding =
                                e.slip_time_s.is_some_and(|t0| *time_s - t0 < SLIP_WINDOW_S);
                            fz += f;
                            if !sliding {
                                st.normal_load_n += f;
                            }
                            in_produce |= f > 0.0;
                            if e.started() && z <= cut.through_tolerance_m && e.full_coverage {
                                actions.push(Action::Split {
                                    index: i,
                                    point_local: c_local,
                                    angle_local: a_local,
                                });
                                Relation::Passing
                            } else {
                                Relation::Engaged(e)
                            }
                        }
                    }
                }
                Relation::Passing => {
                    let (dist, _) = segment_polygon_distance(&st.footprint_local_m, seg_a, seg_b);
                    st.want_blade_contact = false;
                    if dist > half_t + 0.5e-3 {
                        Relation::Clear
                    } else {
                        Relation::Passing
                    }
                }
                Relation::Clear => match overlap {
                    Some((sa, sb)) => {
                        let top = chord_top_m(&piece.shape, c_local, dir, sa, sb);
                        let pen = top - z;
                        let v_perp =
                            dot([b.velocity_board_m_s[0], b.velocity_board_m_s[1]], n_board).abs();
                        let v_down = (-vz).max(0.0);
                        let from_above =
                            pen <= cut.engage_depth_m + v_down * dt_s && v_perp <= v_down.max(0.01);
                        let (lo, hi) = extent_along(&st.footprint_local_m, c_local, nrm);
                        let sliver = hi.min(-lo) < cut.min_sliver_width_m;
                        if pen <= 0.0 {
                            // Over the piece but above its surface here.
                            st.want_blade_contact = false;
                            Relation::Clear
                        } else if from_above
                            && let Some(g) = piece.stuck_group
                            && groups.get(&g).is_some_and(|rec| {
                                rec.lines_local.iter().any(|&(p, ang)| {
                                    line_angle_between(ang, a_local) <= GAP_ANGLE_RAD
                                        && dot(
                                            [c_local[0] - p[0], c_local[1] - p[1]],
                                            [-ang.sin(), ang.cos()],
                                        )
                                        .abs()
                                            <= GAP_DISTANCE_M
                                })
                            })
                        {
                            // Back into the gap of a stuck cut: that frees the pieces.
                            actions.push(Action::Separate {
                                group: g,
                                exclude_touching: true,
                            });
                            st.want_blade_contact = false;
                            Relation::Passing
                        } else if !from_above || sliver {
                            // Came in from the side, or only clips an edge: push it.
                            st.want_blade_contact = true;
                            Relation::Clear
                        } else {
                            st.want_blade_contact = false;
                            let food = cut.food(piece.shape.food);
                            let (s0, s1) = chord.unwrap_or((sa, sb));
                            let (wlo, whi) = cut.width_factor_range;
                            let width_factor =
                                ((s1 - s0) / food.reference_width_m.max(1e-6)).clamp(wlo, whi);
                            let full = s0 >= -half_len - 1e-3 && s1 <= half_len + 1e-3;
                            let mut e = Engagement::new(top, food, width_factor, full);
                            let ctx = DisplaceContext {
                                shape: &piece.shape,
                                pose,
                                footprint_local: &st.footprint_local_m,
                                centroid_local: st.centroid_local_m,
                                c_local,
                                a_local,
                                lo,
                                hi,
                                half_t,
                                n_board,
                                geometry,
                            };
                            (e.displacement, e.slip) = plan_displacement(&ctx, fm, rng);
                            let f = e.update(z, vz, food);
                            fz += f;
                            st.normal_load_n += f;
                            in_produce |= f > 0.0;
                            Relation::Engaged(e)
                        }
                    }
                    None => {
                        let (dist, closest) =
                            segment_polygon_distance(&st.footprint_local_m, seg_a, seg_b);
                        let h = local_height_m(&piece.shape, closest, st.centroid_local_m)
                            .unwrap_or(st.height_m);
                        st.want_blade_contact = dist <= half_t + NEAR_MARGIN_M && z < h;
                        Relation::Clear
                    }
                },
            };
        }
        (fz, in_produce)
    }

    /// A blade turning with its edge down in or next to a stuck group shakes it apart.
    fn disturb_by_rotation(&mut self, b: &BladeState, actions: &mut Vec<Action>) {
        let z = b.edge_centre_board_m[2];
        let half_len = 0.5 * b.length_m;
        let reach = 0.5 * b.thickness_m + self.config.failure_modes.disturb_reach_m;
        let (s, c) = b.yaw_rad.sin_cos();
        let seg_a = [
            b.edge_centre_board_m[0] - half_len * c,
            b.edge_centre_board_m[1] - half_len * s,
        ];
        let seg_b = [
            b.edge_centre_board_m[0] + half_len * c,
            b.edge_centre_board_m[1] + half_len * s,
        ];
        for &g in self.groups.keys() {
            let hit = self.pieces.iter().zip(&self.states).any(|(p, st)| {
                p.stuck_group == Some(g) && z < st.height_m && {
                    let fp = transform_polygon(&st.footprint_local_m, p.pose_board);
                    segment_polygon_distance(&fp, seg_a, seg_b).0 <= reach
                }
            });
            if hit {
                actions.push(Action::Separate {
                    group: g,
                    exclude_touching: true,
                });
            }
        }
    }

    fn apply_actions(&mut self, actions: Vec<Action>, out: &mut BladeContact) {
        if actions.is_empty() {
            return;
        }
        self.settle_steps = SETTLE_STEPS;
        let mut separated: Vec<u32> = Vec::new();
        for a in &actions {
            if let Action::Separate {
                group,
                exclude_touching,
            } = *a
                && !separated.contains(&group)
            {
                separated.push(group);
                self.separate_group(group, exclude_touching, out);
            }
        }
        for a in &actions {
            match *a {
                Action::Displace {
                    index,
                    displacement,
                } => self.displace(index, displacement, true, out),
                Action::Slip {
                    index,
                    displacement,
                } => self.displace(index, displacement, false, out),
                _ => {}
            }
        }
        let mut splits: Vec<(usize, [f64; 2], f64)> = actions
            .iter()
            .filter_map(|a| match *a {
                Action::Split {
                    index,
                    point_local,
                    angle_local,
                } => Some((index, point_local, angle_local)),
                _ => None,
            })
            .collect();
        // Highest index first, so that inserting children keeps the lower indices valid.
        splits.sort_by_key(|s| core::cmp::Reverse(s.0));
        let mut events = Vec::new();
        for (index, p, a) in splits {
            if let Some(ev) = self.split(index, p, a) {
                events.push(ev);
            }
        }
        events.reverse();
        out.cuts.extend(events);
    }

    /// Roll a piece out from under the blade (`rolled`), or slip it along a
    /// wall: set it sliding so that floor friction stops it after the distance.
    fn displace(&mut self, index: usize, d: Displacement, rolled: bool, out: &mut BladeContact) {
        let Some(piece) = self.pieces.get(index) else {
            return;
        };
        let mu = self.config.friction_mu_for(piece.shape.food);
        let v = slide_speed_m_s(mu, self.config.gravity_m_s2, d.distance_m);
        let id = piece.id;
        if let Some(body) = self.physics.bodies.get_mut(self.states[index].body) {
            body.set_linvel(
                Vector::new((d.dir_board[0] * v) as f32, (d.dir_board[1] * v) as f32),
                true,
            );
            body.set_angvel(0.0, true);
        }
        if rolled {
            out.cuts.push(CutEvent {
                parent: id,
                children: [id, id],
                stuck: false,
                rolled: true,
            });
        } else {
            out.slipped.push(id);
        }
    }

    /// Cut piece `index` along a local line; returns the event.
    fn split(&mut self, index: usize, point_local: [f64; 2], angle_local: f64) -> Option<CutEvent> {
        let parent = self.pieces.get(index)?.clone();
        let (sa, sb) = parent.shape.split(point_local, angle_local)?;
        let fm = self.config.failure_modes;
        let stuck = fm.stuck_probability > 0.0 && self.rng.random::<f64>() < fm.stuck_probability;
        let pstate = self.states[index].clone();
        let (lin, ang) = self
            .physics
            .bodies
            .get(pstate.body)
            .map_or((Vector::ZERO, 0.0), |b| (b.linvel(), b.angvel()));
        self.physics.remove_collider(pstate.collider);
        let ids = [PieceId(self.next_piece_id), PieceId(self.next_piece_id + 1)];
        self.next_piece_id += 2;
        let normal_local = [-angle_local.sin(), angle_local.cos()];
        let mu = self.config.friction_mu_for(parent.shape.food);
        let speed = slide_speed_m_s(
            mu,
            self.config.gravity_m_s2,
            self.config.cutting.separation_m,
        );
        let pose = parent.pose_board;
        let mut group = None;
        let mut bodies = [pstate.body; 2];
        if stuck {
            let g = parent.stuck_group.unwrap_or_else(|| {
                self.next_group_id += 1;
                self.next_group_id - 1
            });
            self.groups
                .entry(g)
                .or_default()
                .lines_local
                .push((point_local, angle_local));
            group = Some(g);
        } else {
            for (k, shape) in [&sa, &sb].into_iter().enumerate() {
                let c = polygon_centroid(&shape.footprint_local_m());
                let side =
                    if dot([c[0] - point_local[0], c[1] - point_local[1]], normal_local) >= 0.0 {
                        1.0
                    } else {
                        -1.0
                    };
                let d = rotate(pose[2], [normal_local[0] * side, normal_local[1] * side]);
                let v = Vector::new(lin.x + (d[0] * speed) as f32, lin.y + (d[1] * speed) as f32);
                bodies[k] = self.physics.insert_body(
                    RigidBodyBuilder::dynamic()
                        .pose(to_pose(pose))
                        .linvel(v)
                        .angvel(ang),
                );
            }
            let left = self
                .physics
                .bodies
                .get(pstate.body)
                .map_or(0, |b| b.colliders().len());
            if left == 0 {
                self.physics.remove_body(pstate.body);
            } else if let Some(g) = parent.stuck_group {
                // The rest of the group stays stuck only if two or more remain.
                let members: Vec<usize> = (0..self.pieces.len())
                    .filter(|&j| j != index && self.pieces[j].stuck_group == Some(g))
                    .collect();
                if members.len() < 2 {
                    for j in members {
                        self.pieces[j].stuck_group = None;
                    }
                    self.groups.remove(&g);
                }
            }
        }
        let mut children = Vec::with_capacity(2);
        for (k, shape) in [sa, sb].into_iter().enumerate() {
            let mut st = self.make_state(&shape, bodies[k], ids[k], false);
            st.relation = Relation::Passing;
            children.push((
                Piece {
                    id: ids[k],
                    shape,
                    pose_board: pose,
                    velocity_board: parent.velocity_board,
                    stuck_group: group,
                },
                st,
            ));
        }
        let (p1, s1) = children.pop()?;
        let (p0, s0) = children.pop()?;
        self.pieces[index] = p0;
        self.states[index] = s0;
        self.pieces.insert(index + 1, p1);
        self.states.insert(index + 1, s1);
        self.settle_steps = SETTLE_STEPS;
        Some(CutEvent {
            parent: parent.id,
            children: ids,
            stuck,
            rolled: false,
        })
    }

    /// Free the pieces of a stuck group: each gets its own body and slides
    /// a few millimetres away from the group's centre.
    fn separate_group(&mut self, g: u32, exclude_touching: bool, out: &mut BladeContact) {
        let members: Vec<usize> = (0..self.pieces.len())
            .filter(|&i| self.pieces[i].stuck_group == Some(g))
            .collect();
        self.groups.remove(&g);
        let Some(&first) = members.first() else {
            return;
        };
        let old_body = self.states[first].body;
        let pose = self.pieces[first].pose_board;
        let (lin, ang) = self
            .physics
            .bodies
            .get(old_body)
            .map_or((Vector::ZERO, 0.0), |b| (b.linvel(), b.angvel()));
        let total_area: f64 = members.iter().map(|&i| self.states[i].area_m2).sum();
        let mut gc = [0.0, 0.0];
        for &i in &members {
            let (c, a) = (self.states[i].centroid_local_m, self.states[i].area_m2);
            gc[0] += c[0] * a / total_area.max(1e-12);
            gc[1] += c[1] * a / total_area.max(1e-12);
        }
        let fm = self.config.failure_modes;
        for &i in &members {
            let mu = self.config.friction_mu_for(self.pieces[i].shape.food);
            let speed = slide_speed_m_s(mu, self.config.gravity_m_s2, fm.disturb_separation_m);
            let c = self.states[i].centroid_local_m;
            let (dx, dy) = (c[0] - gc[0], c[1] - gc[1]);
            let n = dx.hypot(dy).max(1e-9);
            let d = rotate(pose[2], [dx / n, dy / n]);
            let v = Vector::new(lin.x + (d[0] * speed) as f32, lin.y + (d[1] * speed) as f32);
            let body = self.physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(pose))
                    .linvel(v)
                    .angvel(ang),
            );
            self.physics.colliders.set_parent(
                self.states[i].collider,
                Some(body),
                &mut self.physics.bodies,
            );
            self.states[i].body = body;
            self.pieces[i].stuck_group = None;
            if exclude_touching {
                self.states[i].relation = Relation::Passing;
                self.states[i].want_blade_contact = false;
            }
        }
        self.physics.remove_body(old_body);
        out.separated_groups.push(g);
        self.settle_steps = SETTLE_STEPS;
    }

    /// Place the blade's kinematic body, or take it out of the contacts.
    fn update_blade_body(&mut self, blade: Option<&BladeState>) {
        let want = blade.is_some() && self.states.iter().any(|s| s.want_blade_contact);
        match blade {
            Some(b) if want => {
                let pose = Pose::new(
                    Vector::new(
                        b.edge_centre_board_m[0] as f32,
                        b.edge_centre_board_m[1] as f32,
                    ),
                    b.yaw_rad as f32,
                );
                if let Some(col) = self.physics.colliders.get_mut(self.blade_collider) {
                    if (b.length_m, b.thickness_m) != self.blade_dims_m {
                        col.set_shape(SharedShape::cuboid(
                            (0.5 * b.length_m) as f32,
                            (0.5 * b.thickness_m) as f32,
                        ));
                        self.blade_dims_m = (b.length_m, b.thickness_m);
                    }
                    if !self.blade_enabled {
                        col.set_enabled(true);
                    }
                }
                if let Some(body) = self.physics.bodies.get_mut(self.blade_body) {
                    if !self.blade_enabled {
                        // Appearing: teleport, no sweep from wherever it was.
                        body.set_position(pose, true);
                    }
                    body.set_next_kinematic_position(pose);
                }
                self.blade_enabled = true;
            }
            _ => {
                if self.blade_enabled
                    && let Some(col) = self.physics.colliders.get_mut(self.blade_collider)
                {
                    col.set_enabled(false);
                }
                self.blade_enabled = false;
            }
        }
    }

    fn update_contact_groups(&mut self) {
        for st in &mut self.states {
            if st.want_blade_contact != st.blade_contact {
                if let Some(col) = self.physics.colliders.get_mut(st.collider) {
                    col.set_collision_groups(piece_groups(st.want_blade_contact));
                }
                st.blade_contact = st.want_blade_contact;
            }
        }
    }

    /// Coulomb floor friction and torsional friction, per rigid body, as a
    /// velocity change clamped so that it stops a piece but never reverses it.
    fn apply_floor_friction(&mut self, dt_s: f64) {
        let g = self.config.gravity_m_s2;
        let scratch = &mut self.body_scratch;
        scratch.clear();
        for (p, st) in self.pieces.iter().zip(&self.states) {
            let mu = self.config.friction_mu_for(p.shape.food);
            match scratch.iter_mut().find(|e| e.0 == st.body) {
                Some(e) => {
                    e.1 += st.area_m2;
                    e.2 += st.normal_load_n;
                }
                None => scratch.push((st.body, st.area_m2, st.normal_load_n, mu)),
            }
        }
        for &(h, area, load, mu) in scratch.iter() {
            let Some(body) = self.physics.bodies.get_mut(h) else {
                continue;
            };
            let (v, w) = (body.linvel(), body.angvel());
            if v == Vector::ZERO && w == 0.0 {
                continue;
            }
            let m = f64::from(body.mass()).max(1e-6);
            let normal_n = m * g + load;
            let dv = mu * normal_n / m * dt_s;
            let speed = f64::from(v.length());
            let new_v = if speed <= dv {
                Vector::ZERO
            } else {
                v * ((1.0 - dv / speed) as f32)
            };
            let inv_i = f64::from(body.mass_properties().effective_world_inv_inertia);
            let r_eff =
                self.config.torsional_radius_fraction * (area / core::f64::consts::PI).sqrt();
            let dw = mu * normal_n * r_eff * inv_i * dt_s;
            let wf = f64::from(w);
            let new_w = if wf.abs() <= dw {
                0.0
            } else {
                (wf - dw * wf.signum()) as f32
            };
            body.set_linvel(new_v, false);
            body.set_angvel(new_w, false);
        }
    }

    fn read_back(&mut self) {
        for (p, st) in self.pieces.iter_mut().zip(&self.states) {
            let Some(body) = self.physics.bodies.get(st.body) else {
                continue;
            };
            let t = body.translation();
            let yaw = body.rotation().angle();
            p.pose_board = [f64::from(t.x), f64::from(t.y), f64::from(yaw)];
            let (v, w) = (body.linvel(), body.angvel());
            let com = body.center_of_mass();
            let r = t - com;
            p.velocity_board = [
                f64::from(v.x - w * r.y),
                f64::from(v.y + w * r.x),
                f64::from(w),
            ];
        }
    }

    /// Sideways force of the pieces on the blade, from rapier's contact
    /// impulses of the last step; a push on a stuck group frees it.
    fn read_blade_contacts(&mut self, dt_s: f64, out: &mut BladeContact) {
        let mut fx = 0.0;
        let mut fy = 0.0;
        let mut pushed: Vec<u32> = Vec::new();
        let threshold = self.config.failure_modes.disturb_push_force_n;
        for pair in self
            .physics
            .narrow_phase
            .contact_pairs_with(self.blade_collider)
        {
            let imp = pair.total_impulse();
            // The impulse acts on collider2 along the normal; the blade gets the opposite if it is collider1.
            let (on_blade, other) = if pair.collider1 == self.blade_collider {
                (-imp, pair.collider2)
            } else {
                (imp, pair.collider1)
            };
            let f = [f64::from(on_blade.x) / dt_s, f64::from(on_blade.y) / dt_s];
            fx += f[0];
            fy += f[1];
            if f[0].hypot(f[1]) > threshold
                && let Some(i) = self.states.iter().position(|s| s.collider == other)
                && let Some(g) = self.pieces[i].stuck_group
                && !pushed.contains(&g)
            {
                pushed.push(g);
            }
        }
        out.force_on_blade_board_n[0] += fx;
        out.force_on_blade_board_n[1] += fy;
        for g in pushed {
            self.separate_group(g, false, out);
        }
    }
}

/// A piece's collider: its footprint as a convex polygon, with its mass.
fn piece_collider(
    footprint: &[[f64; 2]],
    mass_kg: f64,
    id: PieceId,
    friction: f64,
    blade_contact: bool,
) -> Collider {
    let pts: Vec<Vector> = footprint
        .iter()
        .map(|p| Vector::new(p[0] as f32, p[1] as f32))
        .collect();
    let builder = ColliderBuilder::convex_polyline(pts.clone())
        .or_else(|| ColliderBuilder::convex_hull(&pts))
        .unwrap_or_else(|| ColliderBuilder::ball(0.001));
    builder
        .mass(mass_kg as f32)
        .friction(friction as f32)
        .restitution(0.0)
        .user_data(u128::from(id.0))
        .collision_groups(piece_groups(blade_contact))
        .build()
}

/// Highest surface point of a piece along the blade chord `[sa, sb]` of the
/// local line `c + s dir`.
fn chord_top_m(shape: &PieceShape, c: [f64; 2], dir: [f64; 2], sa: f64, sb: f64) -> f64 {
    const N: usize = 13;
    let inset = 1e-5;
    let (a, e) = (sa + inset, sb - inset);
    (0..N)
        .filter_map(|k| {
            let s = if e > a {
                a + (e - a) * k as f64 / (N - 1) as f64
            } else {
                0.5 * (sa + sb)
            };
            shape.top_height_m([c[0] + s * dir[0], c[1] + s * dir[1]])
        })
        .fold(0.0, f64::max)
}

/// Surface height of a piece just inside its footprint at `boundary`
/// (1 mm towards the centroid): the height of its side there.
fn local_height_m(shape: &PieceShape, boundary: [f64; 2], centroid: [f64; 2]) -> Option<f64> {
    let (dx, dy) = (centroid[0] - boundary[0], centroid[1] - boundary[1]);
    let d = dx.hypot(dy);
    let t = if d > 1e-9 { (1e-3 / d).min(1.0) } else { 0.0 };
    shape.top_height_m([boundary[0] + t * dx, boundary[1] + t * dy])
}

/// What `plan_displacement` needs to know about the piece under the blade.
struct DisplaceContext<'a> {
    shape: &'a PieceShape,
    pose: [f64; 3],
    footprint_local: &'a [[f64; 2]],
    centroid_local: [f64; 2],
    c_local: [f64; 2],
    a_local: f64,
    lo: f64,
    hi: f64,
    half_t: f64,
    n_board: [f64; 2],
    geometry: &'a BoardGeometry,
}

/// Decide, when the blade first presses on a piece, whether it will roll
/// out from under the blade or slip along a wall instead of being cut.
fn plan_displacement(
    ctx: &DisplaceContext<'_>,
    fm: &FailureModes,
    rng: &mut ChaCha8Rng,
) -> (Option<Displacement>, Option<Displacement>) {
    let nrm = [-ctx.a_local.sin(), ctx.a_local.cos()];
    let cen_d = dot(
        [
            ctx.centroid_local[0] - ctx.c_local[0],
            ctx.centroid_local[1] - ctx.c_local[1],
        ],
        nrm,
    );
    let half_w = (0.5 * (ctx.hi - ctx.lo)).max(1e-6);
    // The piece goes towards its bulk, away from where the blade presses its flank.
    let side = |rng: &mut ChaCha8Rng| {
        if cen_d.abs() > 1e-4 {
            cen_d.signum()
        } else if rng.random_bool(0.5) {
            1.0
        } else {
            -1.0
        }
    };
    let p_roll = fm.roll_probability(ctx.shape, ctx.a_local, cen_d.abs() / half_w);
    if p_roll > 0.0 && rng.random::<f64>() < p_roll {
        let s = side(rng);
        let (dlo, dhi) = fm.roll_distance_m;
        let extra = if dhi > dlo {
            rng.random_range(dlo..dhi)
        } else {
            dlo
        };
        let dir_board = rotate(ctx.pose[2], [nrm[0] * s, nrm[1] * s]);
        // A roll always clears the blade: it lands on the board beside the piece.
        let clearance = if s > 0.0 { -ctx.lo } else { ctx.hi } + ctx.half_t + 0.002;
        return (
            Some(Displacement {
                dir_board,
                distance_m: extra.max(clearance),
            }),
            None,
        );
    }
    if !fm.wall_effects || fm.wall_slip_probability <= 0.0 {
        return (None, None);
    }
    let fp = transform_polygon(ctx.footprint_local, ctx.pose);
    let [hx, hy] = ctx.geometry.half_extents_m();
    let d = fm.wall_distance_m;
    let near_x = fp.iter().any(|p| p[0].abs() > hx - d);
    let near_y = fp.iter().any(|p| p[1].abs() > hy - d);
    // The wedge pushes the piece across the blade; against a wall it can
    // only go along the wall, so it slips when that is across the blade.
    let tangent = if near_x && ctx.n_board[1].abs() >= core::f64::consts::FRAC_1_SQRT_2 {
        [0.0, 1.0]
    } else if near_y && ctx.n_board[0].abs() >= core::f64::consts::FRAC_1_SQRT_2 {
        [1.0, 0.0]
    } else {
        return (None, None);
    };
    if rng.random::<f64>() >= fm.wall_slip_probability {
        return (None, None);
    }
    let s = side(rng);
    let tn = dot(tangent, ctx.n_board);
    let sign = tn.signum() * s;
    let dir_board = [tangent[0] * sign, tangent[1] * sign];
    let (dlo, dhi) = fm.wall_slip_distance_m;
    let distance_m = if dhi > dlo {
        rng.random_range(dlo..dhi)
    } else {
        dlo
    };
    (
        None,
        Some(Displacement {
            dir_board,
            distance_m,
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_round_trips_through_toml_and_partial_files_fill_defaults() {
        let cfg = WorldConfig::default();
        let text = toml::to_string(&cfg).expect("writes");
        let back: WorldConfig = toml::from_str(&text).expect("reads");
        assert_eq!(back, cfg);
        let partial: WorldConfig =
            toml::from_str("friction_mu = 0.6\n[failure_modes]\nstuck_probability = 1.0\n")
                .expect("partial");
        assert_eq!(partial.failure_modes.stuck_probability, 1.0);
        assert_eq!(partial.friction_mu_for(FoodClass::Apple), 0.6);
        assert_eq!(partial.friction_mu_for(FoodClass::Carrot), 0.4);
        assert!(
            toml::from_str::<WorldConfig>("frictoin_mu = 0.6\n").is_err(),
            "typos are errors"
        );
    }

    #[test]
    fn a_resting_world_skips_the_rigid_body_step() {
        let mut w = BoardWorld::new(BoardGeometry::default(), WorldConfig::default(), 0);
        w.add_piece(
            PieceShape::whole(
                FoodClass::Apple,
                FoodDimensions::nominal_shape(FoodClass::Apple),
            ),
            [0.0, 0.0, 0.0],
        );
        for _ in 0..2 * SETTLE_STEPS {
            w.step(0.001, None);
        }
        assert!(!w.needs_physics(), "nothing moves, nothing to simulate");
        assert_eq!(w.pieces()[0].velocity_board, [0.0; 3]);
    }
}
