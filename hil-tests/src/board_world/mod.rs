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

//!
//! The modules, one concept each: [`cutting`] (the vertical cutting law),
//! [`failure_modes`] (how often a chop goes wrong), [`geometry`] (planar
//! helpers); and inside the world: `blade` (the blade's edge over the
//! pieces, one step's pass), `blade_body` (the blade in rapier's side
//! contacts), `actions` (what a pass decided, applied after it), `split`
//! (a piece cut in two), `stuck` (stuck groups and what frees them),
//! `displacement` (rolls and wall slips), `friction` (the floor) and
//! `piece_state` (what the world tracks per piece).

mod actions;
mod blade;
mod blade_body;
pub mod cutting;
mod displacement;
pub mod failure_modes;
mod friction;
pub mod geometry;
mod piece_state;
mod split;
mod stuck;

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{
    ColliderBuilder, ColliderHandle, InteractionGroups, InteractionTestMode, PhysicsWorld, Pose,
    RigidBodyBuilder, RigidBodyHandle, Vector,
};
use serde::{Deserialize, Serialize};

pub use blade::BladeState;
pub use cutting::{CuttingConfig, FoodCutting};
pub use failure_modes::FailureModes;
pub use friction::FoodFriction;

use crate::produce::PieceShape;
use crate::scene::{SceneError, SceneSpec};
use actions::Action;
use geometry::{transform_polygon, wrap_half_pi};
use piece_state::{GROUP_BLADE, GROUP_PIECE, GROUP_WALL, PieceState, Relation};
use robochop_shared::cell::BoardGeometry;
use stuck::StuckGroup;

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

/// Rapier's tolerances scale with this (metres): pieces are centimetres.
const LENGTH_UNIT_M: f32 = 0.05;
/// Steps to keep simulating after the last motion, so that contacts settle
/// before the world is allowed to skip the rigid-body step.
const SETTLE_STEPS: u32 = 50;
/// The blade counts as near a piece within this of its footprint, metres.
const NEAR_MARGIN_M: f64 = 0.01;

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

/// A board pose `[x, y, yaw]` as rapier's.
fn to_pose(p: [f64; 3]) -> Pose {
    Pose::new(Vector::new(p[0] as f32, p[1] as f32), p[2] as f32)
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

    /// Poses and velocities of the pieces from their bodies after a step.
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
}

#[cfg(test)]
mod tests {
    use robochop_shared::food::FoodClass;

    use super::*;
    use crate::produce::FoodDimensions;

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
