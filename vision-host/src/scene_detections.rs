//! A frame's [`SceneResult`] as the [`Detections`] message the planner
//! reads: pixels measured by the pipeline, board-frame geometry through the
//! calibration and the end-effector pose at capture.
//!
//! Each piece is projected onto the plane at its food's nominal half height
//! (see [`crate::board_projection`] for why not the board surface).

use nalgebra::Point3;
use robochop_shared::messages::{DetectedObject, Detections, FrameHeader, MAX_OBJECTS};

use crate::board_projection::{BoardProjector, nominal_half_height_m, pose_from_column_major};
use crate::error::VisionError;
use crate::pipeline::SceneResult;

/// Area of a closed polygon, in its units squared.
fn polygon_area(points: &[[f64; 2]]) -> f64 {
    robochop_shared::polygon::signed_area(points).abs()
}

/// Builds the message for `result`, a frame with `header`, processed in
/// `processing_time_s`. Objects whose class is not a known food, with an
/// empty mask, or that do not project onto the board are left out (their
/// count is returned); beyond [`MAX_OBJECTS`] the least confident are
/// dropped.
pub fn to_detections(
    result: &SceneResult,
    header: &FrameHeader,
    projector: &BoardProjector,
    processing_time_s: f64,
) -> Result<(Detections, usize), VisionError> {
    let o_t_ee = pose_from_column_major(&header.o_t_ee_at_capture)?;
    let mut out = Detections::new(header.sequence, header.capture_time_s);
    out.processing_time_s = processing_time_s.max(0.0) as f32;
    let mut left_out = 0usize;
    // The detector returns objects best first, so truncation drops the least confident.
    for obj in &result.objects {
        let (Some(food), Some(g)) = (obj.food, obj.geometry.as_ref()) else {
            left_out += 1;
            continue;
        };
        let h = nominal_half_height_m(food);
        let to_board =
            |uv: [f64; 2]| -> Option<Point3<f64>> { projector.pixel_to_board(uv, &o_t_ee, h) };
        let Some(centroid) = to_board(g.centroid_px) else {
            left_out += 1;
            continue;
        };
        let contour_board: Vec<[f64; 2]> = g
            .contour_px
            .iter()
            .filter_map(|&p| to_board(p).map(|b| [b.x, b.y]))
            .collect();
        let ends: Vec<[f64; 2]> = g
            .longest_diameter_px
            .iter()
            .filter_map(|&p| to_board(p).map(|b| [b.x, b.y]))
            .collect();
        let axis_deg = projector
            .board_angle_of_image_angle_deg(g.centroid_px, g.principal_axis_deg, &o_t_ee, h)
            .unwrap_or(0.0);
        let mut o = DetectedObject {
            confidence: obj.detection.confidence.clamp(0.0, 1.0),
            bbox_px: obj.detection.bbox_px,
            centroid_px: [g.centroid_px[0] as f32, g.centroid_px[1] as f32],
            centroid_board_m: [centroid.x as f32, centroid.y as f32, centroid.z as f32],
            mask_area_px: u32::try_from(g.area_px).unwrap_or(u32::MAX),
            area_board_m2: polygon_area(&contour_board) as f32,
            principal_axis_rad: robochop_shared::messages::fold_axis_angle(
                axis_deg.to_radians() as f32
            ),
            ..DetectedObject::default()
        };
        o.set_food_class(food);
        if let [a, b] = ends.as_slice() {
            o.longest_diameter_board_m = [[a[0] as f32, a[1] as f32], [b[0] as f32, b[1] as f32]];
        }
        for p in contour_board
            .iter()
            .take(robochop_shared::messages::MAX_CONTOUR_POINTS)
        {
            let _ = o.contour_board_m.push([p[0] as f32, p[1] as f32]);
        }
        for p in g
            .contour_px
            .iter()
            .take(robochop_shared::messages::MAX_CONTOUR_POINTS)
        {
            let _ = o.contour_px.push([p[0] as f32, p[1] as f32]);
        }
        if out.objects().len() >= MAX_OBJECTS {
            left_out += 1;
            continue;
        }
        // Capacity was checked above.
        let _ = out.push(o);
    }
    Ok((out, left_out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shoelace_area() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert!((polygon_area(&square) - 4.0).abs() < 1e-12);
        assert_eq!(polygon_area(&square[..2]), 0.0);
    }
}
