//! The blade's footprint at a planned cut, and what it would hit: other
//! pieces (by their contour polygons, not their boxes) and the walls.
//!
//! The footprint is the rectangle the blade's edge covers on the board,
//! centred at the cut point with its long side along the cut line: the
//! blade's length by its thickness, grown on every side by
//! [`LoopConfig::footprint_margin_m`]. The test against a neighbour is exact
//! for any simple polygon (convex or not): edge-against-edge crossings plus
//! containment ([`geometry::polygons_intersect`]), so a piece lying in the
//! notch of a curved neighbour is not taken for a collision.

use robochop_shared::cell::BoardGeometry;
use robochop_shared::messages::Detections;
use serde::{Deserialize, Serialize};

use super::cut_plan::CutPlan;
use super::geometry::{self, object_polygon, oriented_rectangle, project};
use super::loop_config::LoopConfig;

/// The rectangle the blade covers on the board, board frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BladeFootprint {
    /// Centre (the cut point), m.
    pub centre_board_m: [f64; 2],
    /// Direction of the blade's edge, rad.
    pub angle_rad: f64,
    /// Half the rectangle's length along the edge, margin included, m.
    pub half_length_m: f64,
    /// Half the rectangle's width across the edge, margin included, m.
    pub half_width_m: f64,
    /// The corners, counter-clockwise, m.
    pub corners_board_m: [[f64; 2]; 4],
}

impl BladeFootprint {
    /// A blade `length_m` x `thickness_m` grown by `margin_m` on every side,
    /// centred at `centre_board_m` with its edge along `angle_rad`.
    pub fn new(
        centre_board_m: [f64; 2],
        angle_rad: f64,
        length_m: f64,
        thickness_m: f64,
        margin_m: f64,
    ) -> Self {
        let half_length_m = length_m / 2.0 + margin_m;
        let half_width_m = thickness_m / 2.0 + margin_m;
        Self {
            centre_board_m,
            angle_rad,
            half_length_m,
            half_width_m,
            corners_board_m: oriented_rectangle(
                centre_board_m,
                angle_rad,
                half_length_m,
                half_width_m,
            ),
        }
    }

    /// The footprint of `plan` with the configured blade and margin.
    pub fn for_cut(plan: &CutPlan, config: &LoopConfig) -> Self {
        Self::new(
            plan.blade_centre_board_m,
            plan.angle_rad,
            config.blade_length_m,
            config.blade_thickness_m,
            config.footprint_margin_m,
        )
    }

    /// The corners as a polygon.
    pub fn polygon(&self) -> Vec<[f64; 2]> {
        self.corners_board_m.to_vec()
    }
}

/// Indices (into `detections`) of the objects other than `target_index`
/// whose contour polygon intersects the footprint, in detection order.
pub fn colliding_objects(
    footprint: &BladeFootprint,
    detections: &Detections,
    target_index: usize,
) -> Vec<usize> {
    let rect = footprint.polygon();
    detections
        .objects()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != target_index)
        .filter(|(_, o)| geometry::polygons_intersect(&object_polygon(o), &rect))
        .map(|(i, _)| i)
        .collect()
}

/// Whether the footprint keeps [`LoopConfig::wall_clearance_m`] from the
/// walls, and if not, how to move it there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "wall", rename_all = "snake_case")]
pub enum WallCheck {
    /// Inside, with the clearance.
    Clear,
    /// The smallest shift of the footprint (board frame, m) that brings it
    /// inside: the target must be moved by it before the cut.
    Shift {
        /// The shift, m.
        shift_board_m: [f64; 2],
    },
    /// The footprint does not fit between the walls at this angle at all.
    TooLarge,
}

/// Checks the footprint against the walls of `board`, kept `clearance_m`
/// from their inner faces. Per board axis, the footprint's extent must fit
/// inside; the shift moves it just inside on each axis.
pub fn wall_check(
    footprint: &BladeFootprint,
    board: &BoardGeometry,
    clearance_m: f64,
) -> WallCheck {
    let half = board.half_extents_m();
    let mut shift = [0.0; 2];
    for axis in 0..2 {
        let mut dir = [0.0; 2];
        dir[axis] = 1.0;
        let (lo, hi) = project(&footprint.corners_board_m, dir);
        let limit = half[axis] - clearance_m;
        if hi - lo > 2.0 * limit {
            return WallCheck::TooLarge;
        }
        if hi > limit {
            shift[axis] = limit - hi;
        } else if lo < -limit {
            shift[axis] = -limit - lo;
        }
    }
    if shift == [0.0; 2] {
        WallCheck::Clear
    } else {
        WallCheck::Shift {
            shift_board_m: shift,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robochop_shared::fixed_vec::FixedVec;
    use robochop_shared::food::FoodClass;
    use robochop_shared::messages::DetectedObject;

    fn object(contour: &[[f32; 2]]) -> DetectedObject {
        let n = contour.len() as f32;
        let cx = contour.iter().map(|p| p[0]).sum::<f32>() / n;
        let cy = contour.iter().map(|p| p[1]).sum::<f32>() / n;
        let mut o = DetectedObject {
            centroid_board_m: [cx, cy, 0.02],
            area_board_m2: 0.001,
            contour_board_m: FixedVec::from_slice(contour).unwrap(),
            ..DetectedObject::default()
        };
        o.set_food_class(FoodClass::Apple);
        o
    }

    fn square(cx: f32, cy: f32, h: f32) -> DetectedObject {
        object(&[
            [cx - h, cy - h],
            [cx + h, cy - h],
            [cx + h, cy + h],
            [cx - h, cy + h],
        ])
    }

    #[test]
    fn footprint_size_and_orientation() {
        let f = BladeFootprint::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        assert!((f.half_length_m - 0.1).abs() < 1e-12);
        assert!((f.half_width_m - 0.011).abs() < 1e-12);
        // The edge runs along board y.
        let (lo, hi) = project(&f.corners_board_m, [0.0, 1.0]);
        assert!((lo + 0.1).abs() < 1e-12 && (hi - 0.1).abs() < 1e-12);
        let (lo, hi) = project(&f.corners_board_m, [1.0, 0.0]);
        assert!((lo + 0.011).abs() < 1e-12 && (hi - 0.011).abs() < 1e-12);
    }

    #[test]
    fn finds_the_neighbours_on_the_blade_line_only() {
        let mut d = Detections::new(1, 0.0);
        d.push(square(0.0, 0.0, 0.03)).unwrap(); // the target
        d.push(square(0.08, 0.0, 0.02)).unwrap(); // on the line, within 9 cm + margin
        d.push(square(0.0, 0.06, 0.02)).unwrap(); // beside the line, 4 cm off
        d.push(square(0.15, 0.0, 0.02)).unwrap(); // beyond the blade's end
        let f = BladeFootprint::new([0.0, 0.0], 0.0, 0.18, 0.002, 0.01);
        assert_eq!(colliding_objects(&f, &d, 0), vec![1]);
        // Turned across, the blade now reaches the neighbour beside it.
        let f = BladeFootprint::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        assert_eq!(colliding_objects(&f, &d, 0), vec![2]);
    }

    #[test]
    fn a_concave_neighbour_around_the_blade_is_not_hit() {
        // A C-shaped outline whose opening holds the blade's end: its box
        // overlaps the footprint, the outline does not.
        let c = object(&[
            [0.10, -0.05],
            [0.16, -0.05],
            [0.16, 0.05],
            [0.10, 0.05],
            [0.10, 0.02],
            [0.13, 0.02],
            [0.13, -0.02],
            [0.10, -0.02],
        ]);
        let mut d = Detections::new(1, 0.0);
        d.push(square(0.0, 0.0, 0.03)).unwrap();
        d.push(c).unwrap();
        // Reaches x = 0.12, inside the opening (0.10..0.13).
        let f = BladeFootprint::new([0.0, 0.0], 0.0, 0.22, 0.002, 0.01);
        assert!(colliding_objects(&f, &d, 0).is_empty());
        // Longer (to x = 0.14), the blade reaches the C's back.
        let f = BladeFootprint::new([0.0, 0.0], 0.0, 0.26, 0.002, 0.01);
        assert_eq!(colliding_objects(&f, &d, 0), vec![1]);
    }

    #[test]
    fn walls() {
        let board = BoardGeometry::default(); // 0.35 x 0.50 inside
        let centre = BladeFootprint::new([0.0, 0.0], 0.0, 0.18, 0.002, 0.01);
        assert_eq!(wall_check(&centre, &board, 0.015), WallCheck::Clear);
        // Along x at x = 0.1: reaches 0.2, the limit is 0.16.
        let near = BladeFootprint::new([0.1, 0.0], 0.0, 0.18, 0.002, 0.01);
        match wall_check(&near, &board, 0.015) {
            WallCheck::Shift { shift_board_m } => {
                assert!((shift_board_m[0] + 0.04).abs() < 1e-9, "{shift_board_m:?}");
                assert_eq!(shift_board_m[1], 0.0);
            }
            other => panic!("{other:?}"),
        }
        let huge = BladeFootprint::new([0.0, 0.0], 0.0, 0.40, 0.002, 0.01);
        assert_eq!(wall_check(&huge, &board, 0.015), WallCheck::TooLarge);
    }
}
