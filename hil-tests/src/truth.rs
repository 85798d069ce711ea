//! Ground truth of the board world, for scoring, training data and test
//! assertions only: the controller and the vision never see it (a test that
//! passes because the system peeked at the truth is a defect).

use std::collections::BTreeMap;

use robochop_shared::food::FoodClass;
use serde::Serialize;

use crate::board_world::{BoardWorld, PieceId};
use crate::produce::polygon_centroid;

pub mod scoring;

/// One true piece on the board.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthPiece {
    /// Its identity in the world.
    pub id: PieceId,
    /// Its food.
    pub food: FoodClass,
    /// Footprint area, square metres.
    pub area_m2: f64,
    /// Footprint outline in the board frame, counter-clockwise, metres.
    pub polygon_board_m: Vec<[f64; 2]>,
    /// Area centroid of the footprint, board frame, metres.
    pub centroid_board_m: [f64; 2],
    /// Volume of the piece over the volume of its whole (1, 0.5, ...).
    pub fraction_of_whole: f64,
    /// Height of its highest point above the board, metres.
    pub height_m: f64,
    /// Pose of the whole's local frame: `[x_m, y_m, yaw_rad]`.
    pub pose_board: [f64; 3],
    /// The stuck group it belongs to, if any (stuck pieces still count as separate pieces).
    pub stuck_group: Option<u32>,
}

/// The true state of the board at one instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundTruth {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Every piece.
    pub pieces: Vec<TruthPiece>,
    /// Number of pieces per food; every class is present, zero if none.
    pub counts: BTreeMap<FoodClass, usize>,
}

impl GroundTruth {
    /// The number of pieces of a food.
    pub fn count(&self, food: FoodClass) -> usize {
        self.counts.get(&food).copied().unwrap_or(0)
    }

    /// The truth as one line of JSON.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(self)
    }
}

impl BoardWorld {
    /// The ground truth now.
    pub fn truth(&self) -> GroundTruth {
        let mut counts: BTreeMap<FoodClass, usize> =
            FoodClass::ALL.iter().map(|&f| (f, 0)).collect();
        let pieces = self
            .piece_metrics()
            .enumerate()
            .map(|(i, (p, area_m2, volume_m3, whole_volume_m3, height_m))| {
                *counts.entry(p.shape.food).or_insert(0) += 1;
                let polygon_board_m = self.footprint_board_m(i);
                TruthPiece {
                    id: p.id,
                    food: p.shape.food,
                    area_m2,
                    centroid_board_m: polygon_centroid(&polygon_board_m),
                    polygon_board_m,
                    fraction_of_whole: if whole_volume_m3 > 0.0 {
                        volume_m3 / whole_volume_m3
                    } else {
                        0.0
                    },
                    height_m,
                    pose_board: p.pose_board,
                    stuck_group: p.stuck_group,
                }
            })
            .collect();
        GroundTruth {
            time_s: self.time_s(),
            pieces,
            counts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board_world::WorldConfig;
    use crate::produce::{FoodDimensions, PieceShape, fraction_piece};
    use robochop_shared::cell::BoardGeometry;

    #[test]
    fn counts_and_fractions() {
        let mut w = BoardWorld::new(BoardGeometry::default(), WorldConfig::default(), 1);
        let apple = FoodDimensions::nominal_shape(FoodClass::Apple);
        w.add_piece(PieceShape::whole(FoodClass::Apple, apple), [0.0, 0.0, 0.0]);
        w.add_piece(
            fraction_piece(FoodClass::Apple, apple, 0.5).expect("half"),
            [0.1, 0.1, 0.0],
        );
        let t = w.truth();
        assert_eq!(t.count(FoodClass::Apple), 2);
        assert_eq!(t.count(FoodClass::Carrot), 0);
        assert!((t.pieces[0].fraction_of_whole - 1.0).abs() < 1e-9);
        assert!(
            (t.pieces[1].fraction_of_whole - 0.5).abs() < 0.01,
            "{}",
            t.pieces[1].fraction_of_whole
        );
        let json = t.to_json().expect("serialises");
        assert!(json.contains("\"counts\"") && json.contains("Apple"));
    }
}
