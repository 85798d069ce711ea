//! What the world derives and tracks per piece besides its public
//! [`Piece`](super::Piece): footprint, size, mass, its rapier body and
//! collider, and how the blade stands to it. Kept apart from the piece so
//! that the public view stays plain data.

use rapier2d::prelude::{
    Collider, ColliderBuilder, ColliderHandle, Group, InteractionGroups, InteractionTestMode,
    RigidBodyHandle, Vector,
};

use super::cutting::Engagement;
use super::{BoardWorld, PieceId, geometry};
use crate::produce::{FoodDimensions, PieceShape, polygon_centroid, signed_area};

/// Collision groups: pieces collide with pieces, walls and (when allowed) the blade.
pub(super) const GROUP_PIECE: Group = Group::GROUP_1;
pub(super) const GROUP_BLADE: Group = Group::GROUP_2;
pub(super) const GROUP_WALL: Group = Group::GROUP_3;

/// The collision groups of a piece, with or without the blade.
pub(super) fn piece_groups(blade_contact: bool) -> InteractionGroups {
    let filter = if blade_contact {
        GROUP_PIECE | GROUP_WALL | GROUP_BLADE
    } else {
        GROUP_PIECE | GROUP_WALL
    };
    InteractionGroups::new(GROUP_PIECE, filter, InteractionTestMode::And)
}

/// How the blade stands to a piece (see the parent module's docs).
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Relation {
    /// Rapier contacts on.
    Clear,
    /// The blade is in or beside it after a cut, roll or slip: contacts off
    /// until the blade no longer overlaps it.
    Passing,
    /// The blade came down into it: contacts off, the cutting law acts.
    Engaged(Engagement),
}

/// Derived data of a piece, parallel to `BoardWorld::pieces`.
#[derive(Debug, Clone)]
pub(super) struct PieceState {
    pub(super) footprint_local_m: Vec<[f64; 2]>,
    pub(super) centroid_local_m: [f64; 2],
    pub(super) radius_m: f64,
    pub(super) area_m2: f64,
    pub(super) volume_m3: f64,
    pub(super) whole_volume_m3: f64,
    pub(super) height_m: f64,
    pub(super) body: RigidBodyHandle,
    pub(super) collider: ColliderHandle,
    pub(super) relation: Relation,
    pub(super) blade_contact: bool,
    pub(super) want_blade_contact: bool,
    pub(super) normal_load_n: f64,
}

impl BoardWorld {
    /// The derived state of a new piece, with its collider attached to `body`.
    pub(super) fn make_state(
        &mut self,
        shape: &PieceShape,
        body: RigidBodyHandle,
        id: PieceId,
        blade_contact: bool,
    ) -> PieceState {
        let footprint = geometry::dedup_polygon(&shape.footprint_local_m(), 1e-7);
        let area_m2 = signed_area(&footprint);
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
