//! Scoring against the ground truth: the questions an experiment asks of
//! the board during or after a run (how many pieces are still stuck, which
//! true piece a detection shows, which pieces a blade footprint overlaps),
//! answered from the truth alone. They live with the plant because judging
//! against the truth is the plant's business; the controller and the vision
//! never call them.

use robochop_shared::polygon::point_in_polygon;
use std::collections::BTreeSet;

use robochop_shared::food::FoodClass;

use super::{GroundTruth, TruthPiece};
use crate::board_world::PieceId;
use crate::board_world::geometry::convex_polygons_separated;

/// A piece whose footprint is smaller than this is a crumb, m^2 (1 cm^2,
/// about 100 mask pixels from the observe pose): what a blade clips off
/// the corner of a neighbour it only grazes. It counts as a piece, but no
/// goal asks for one, and a third of the smallest piece the loop makes on
/// purpose (its `min_piece_area_m2`, 3 cm^2) is too small for the camera to
/// tell apart from the piece it lies against.
pub const CRUMB_AREA_M2: f64 = 1e-4;

impl GroundTruth {
    /// Pieces of `food` smaller than [`CRUMB_AREA_M2`].
    pub fn crumbs(&self, food: FoodClass) -> u32 {
        self.pieces
            .iter()
            .filter(|p| p.food == food && p.area_m2 < CRUMB_AREA_M2)
            .count() as u32
    }

    /// Pieces of `food` still stuck to another piece.
    pub fn stuck_pieces(&self, food: FoodClass) -> u32 {
        self.pieces
            .iter()
            .filter(|p| {
                p.food == food
                    && p.stuck_group.is_some()
                    && self
                        .pieces
                        .iter()
                        .any(|q| q.id != p.id && q.stuck_group == p.stuck_group)
            })
            .count() as u32
    }

    /// The piece with identity `id`, if it is on the board.
    pub fn piece(&self, id: PieceId) -> Option<&TruthPiece> {
        self.pieces.iter().find(|q| q.id == id)
    }

    /// Whether `xy_m` (board frame) lies inside a true piece of `food`.
    pub fn food_at(&self, food: FoodClass, xy_m: [f64; 2]) -> bool {
        self.pieces
            .iter()
            .any(|p| p.food == food && point_in_polygon(xy_m, &p.polygon_board_m))
    }

    /// Footprint area of the largest piece of `food`, square metres (0 when
    /// there is none).
    pub fn largest_area_m2(&self, food: FoodClass) -> f64 {
        self.pieces
            .iter()
            .filter(|p| p.food == food)
            .map(|p| p.area_m2)
            .fold(0.0f64, f64::max)
    }

    /// The true piece a detection of `food` with its centroid at
    /// `centroid_m` (board frame) shows: a piece of that food whose outline
    /// holds the centroid (the nearest centroid among several), else the
    /// nearest piece of it within `max_distance_m`.
    pub fn piece_seen_at(
        &self,
        food: FoodClass,
        centroid_m: [f64; 2],
        max_distance_m: f64,
    ) -> Option<&TruthPiece> {
        let c = centroid_m;
        let dist =
            |p: &TruthPiece| (p.centroid_board_m[0] - c[0]).hypot(p.centroid_board_m[1] - c[1]);
        let same: Vec<&TruthPiece> = self.pieces.iter().filter(|p| p.food == food).collect();
        let inside = same
            .iter()
            .copied()
            .filter(|p| point_in_polygon(c, &p.polygon_board_m))
            .min_by(|a, b| dist(a).total_cmp(&dist(b)));
        inside.or_else(|| {
            same.into_iter()
                .filter(|p| dist(p) <= max_distance_m)
                .min_by(|a, b| dist(a).total_cmp(&dist(b)))
        })
    }

    /// Identities of the pieces whose outline overlaps `footprint` (board
    /// frame), leaving out `target` and the pieces stuck to it; with no
    /// target, every piece is considered.
    pub fn overlapping(
        &self,
        footprint: &[[f64; 2]],
        target: Option<&TruthPiece>,
    ) -> BTreeSet<u32> {
        self.pieces
            .iter()
            .filter(|p| {
                target.is_none_or(|tp| {
                    p.id != tp.id && (tp.stuck_group.is_none() || p.stuck_group != tp.stuck_group)
                })
            })
            .filter(|p| p.overlaps(footprint))
            .map(|p| p.id.0)
            .collect()
    }
}

impl TruthPiece {
    /// Whether the piece's outline overlaps `footprint` (separating-axis
    /// test: exact for convex outlines, a concave outline counts as its
    /// convex hull).
    pub fn overlaps(&self, footprint: &[[f64; 2]]) -> bool {
        !convex_polygons_separated(footprint, &self.polygon_board_m, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board_world::{BoardWorld, WorldConfig};
    use crate::produce::{FoodDimensions, PieceShape};
    use robochop_shared::cell::BoardGeometry;

    #[test]
    fn a_lone_piece_is_found_where_it_lies_and_is_not_stuck() {
        let mut w = BoardWorld::new(BoardGeometry::default(), WorldConfig::default(), 1);
        let apple = FoodDimensions::nominal_shape(FoodClass::Apple);
        w.add_piece(PieceShape::whole(FoodClass::Apple, apple), [0.0, 0.0, 0.0]);
        let t = w.truth();
        let p = &t.pieces[0];
        assert_eq!(t.stuck_pieces(FoodClass::Apple), 0);
        assert_eq!(t.crumbs(FoodClass::Apple), 0);
        let mut clipped = t.clone();
        clipped.pieces[0].area_m2 = 0.5 * CRUMB_AREA_M2;
        assert_eq!(clipped.crumbs(FoodClass::Apple), 1);
        assert_eq!(clipped.crumbs(FoodClass::Carrot), 0);
        assert!(t.food_at(FoodClass::Apple, p.centroid_board_m));
        assert!(!t.food_at(FoodClass::Carrot, p.centroid_board_m));
        assert_eq!(
            t.piece_seen_at(FoodClass::Apple, p.centroid_board_m, 0.03)
                .map(|q| q.id),
            Some(p.id)
        );
        assert!(
            t.piece_seen_at(FoodClass::Apple, [1.0, 1.0], 0.03)
                .is_none()
        );
        assert_eq!(t.piece(p.id).map(|q| q.id), Some(p.id));
        assert!((t.largest_area_m2(FoodClass::Apple) - p.area_m2).abs() < 1e-15);
        assert!(p.overlaps(&p.polygon_board_m));
        assert!(t.overlapping(&p.polygon_board_m, Some(p)).is_empty());
        assert_eq!(t.overlapping(&p.polygon_board_m, None).len(), 1);
    }
}
