//! A frame's [`SceneResult`] as the [`Detections`] message the planner
//! reads: pixels measured by the pipeline, board-frame geometry through the
//! calibration and the end-effector pose at capture.
//!
//! Each piece is projected onto the plane at its food's nominal half height
//! (see [`crate::board_projection`] for why not the board surface).

use nalgebra::{Isometry3, Point3};
use robochop_shared::messages::{DetectedObject, Detections, FrameHeader, MAX_CONTOUR_POINTS};

use crate::board_projection::{BoardProjector, nominal_half_height_m, pose_from_column_major};
use crate::error::VisionError;
use crate::pipeline::{SceneObject, SceneResult};

/// Area of a closed polygon, in its units squared.
fn polygon_area(points: &[[f64; 2]]) -> f64 {
    robochop_shared::polygon::signed_area(points).abs()
}

/// Builds the message for `result`, a frame with `header`, processed in
/// `processing_time_s`. Objects whose class is not a known food, with an
/// empty mask, or that do not project onto the board are left out
/// ([`Detections::objects_left_out`]); beyond
/// [`MAX_OBJECTS`](robochop_shared::messages::MAX_OBJECTS) the least
/// confident are dropped ([`Detections::objects_dropped_over_capacity`]).
/// Also returns the two counts' sum.
pub fn to_detections(
    result: &SceneResult,
    header: &FrameHeader,
    projector: &BoardProjector,
    processing_time_s: f64,
) -> Result<(Detections, usize), VisionError> {
    // The pose came with the frame, not from the user: a bad one is a bad
    // frame, not bad input.
    let o_t_ee = pose_from_column_major(&header.o_t_ee_at_capture).map_err(|e| {
        let why = e.into_message();
        VisionError::InvalidImage(format!(
            "frame {}: o_t_ee_at_capture: {why}",
            header.sequence
        ))
    })?;
    let mut out = Detections::new(header.sequence, header.capture_time_s);
    out.processing_time_s = processing_time_s.max(0.0) as f32;
    // The detector returns objects best first, so truncation drops the least confident.
    for obj in &result.objects {
        let Some(o) = board_object(obj, projector, &o_t_ee) else {
            out.objects_left_out = out.objects_left_out.saturating_add(1);
            continue;
        };
        if out.push(o).is_err() {
            out.objects_dropped_over_capacity = out.objects_dropped_over_capacity.saturating_add(1);
        }
    }
    let left_out = out.objects_left_out as usize + out.objects_dropped_over_capacity as usize;
    Ok((out, left_out))
}

/// One object in the board frame, or `None` when its class is not a known
/// food, its mask is empty or its centroid does not project onto the
/// board's walled area ([`BoardProjector::is_on_board`]).
fn board_object(
    obj: &SceneObject,
    projector: &BoardProjector,
    o_t_ee: &Isometry3<f64>,
) -> Option<DetectedObject> {
    let (Some(food), Some(g)) = (obj.food, obj.geometry.as_ref()) else {
        return None;
    };
    let h = nominal_half_height_m(food);
    let to_board =
        |uv: [f64; 2]| -> Option<Point3<f64>> { projector.pixel_to_board(uv, o_t_ee, h) };
    let centroid = to_board(g.centroid_px).filter(|c| projector.is_on_board(c))?;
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
        .board_angle_of_image_angle_deg(g.centroid_px, g.principal_axis_deg, o_t_ee, h)
        .unwrap_or(0.0);
    let mut o = DetectedObject {
        confidence: obj.detection.confidence.clamp(0.0, 1.0),
        bbox_px: obj.detection.bbox_px,
        centroid_px: [g.centroid_px[0] as f32, g.centroid_px[1] as f32],
        centroid_board_m: [centroid.x as f32, centroid.y as f32, centroid.z as f32],
        mask_area_px: u32::try_from(g.area_px).unwrap_or(u32::MAX),
        area_board_m2: polygon_area(&contour_board) as f32,
        principal_axis_rad: robochop_shared::messages::fold_axis_angle(axis_deg.to_radians() as f32),
        ..DetectedObject::default()
    };
    o.set_food_class(food);
    if let [a, b] = ends.as_slice() {
        o.longest_diameter_board_m = [[a[0] as f32, a[1] as f32], [b[0] as f32, b[1] as f32]];
    }
    // The pipeline simplifies outlines to MAX_CONTOUR_POINTS already; `take`
    // only keeps a push from failing.
    for p in contour_board.iter().take(MAX_CONTOUR_POINTS) {
        let _ = o.contour_board_m.push([p[0] as f32, p[1] as f32]);
    }
    for p in g.contour_px.iter().take(MAX_CONTOUR_POINTS) {
        let _ = o.contour_px.push([p[0] as f32, p[1] as f32]);
    }
    Some(o)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::Detection;
    use crate::label_merge::MergeOutcome;
    use crate::mask_geometry::{BinaryMask, GeometryConfig, MaskGeometry};
    use crate::pipeline::{SegmentMode, StageCounts, StageTimings};
    use robochop_shared::cell::{WorkCell, default_observe_flange_pose_base};
    use robochop_shared::food::FoodClass;
    use robochop_shared::messages::{MAX_OBJECTS, PixelFormat, Validate};

    /// A 20 px square piece at the image centre, which the observe pose
    /// sees on the board; `food: None` makes it unusable.
    fn piece(food: Option<FoodClass>) -> SceneObject {
        piece_at(food, [310, 230])
    }

    /// A 20 px square piece from pixel `corner`.
    fn piece_at(food: Option<FoodClass>, corner: [u32; 2]) -> SceneObject {
        let [u0, v0] = corner;
        let mask = BinaryMask::from_fn(640, 480, |u, v| {
            (u0..u0 + 20).contains(&u) && (v0..v0 + 20).contains(&v)
        });
        SceneObject {
            detection: Detection {
                class_id: 0,
                class_name: "apple".to_string(),
                confidence: 0.9,
                bbox_px: [310.0, 230.0, 330.0, 250.0],
            },
            food,
            geometry: MaskGeometry::compute(&mask, &GeometryConfig::default()),
            mask,
            merge: MergeOutcome::Single,
            fallback: false,
        }
    }

    fn observe_header(cell: &WorkCell) -> FrameHeader {
        let mut header = FrameHeader::new(640, 480, PixelFormat::Rgb8);
        let o_t_ee = default_observe_flange_pose_base() * cell.tool().flange_t_tcp;
        header
            .o_t_ee_at_capture
            .copy_from_slice(o_t_ee.to_homogeneous().as_slice());
        header
    }

    #[test]
    fn pieces_over_capacity_are_counted_apart_from_unusable_ones() {
        let cell = WorkCell::default();
        let mut objects: Vec<SceneObject> = (0..MAX_OBJECTS + 6)
            .map(|_| piece(Some(FoodClass::Apple)))
            .collect();
        objects.insert(3, piece(None));
        objects.push(piece(None));
        let result = SceneResult {
            size: [640, 480],
            objects,
            timings: StageTimings::default(),
            counts: StageCounts::default(),
            mode: SegmentMode::Fast,
        };
        let projector = crate::calibration::projector(&cell);
        let (d, left_out) =
            to_detections(&result, &observe_header(&cell), &projector, 0.01).expect("message");
        assert_eq!(d.objects().len(), MAX_OBJECTS);
        assert_eq!(d.objects_dropped_over_capacity, 6);
        assert_eq!(d.objects_left_out, 2);
        assert_eq!(left_out, 8);
        assert_eq!(d.validate(), Ok(()));
    }

    #[test]
    fn a_message_with_room_drops_nothing() {
        let cell = WorkCell::default();
        let result = SceneResult {
            size: [640, 480],
            objects: vec![piece(Some(FoodClass::Apple)), piece(None)],
            timings: StageTimings::default(),
            counts: StageCounts::default(),
            mode: SegmentMode::Fast,
        };
        let projector = crate::calibration::projector(&cell);
        let (d, _) =
            to_detections(&result, &observe_header(&cell), &projector, 0.01).expect("message");
        assert_eq!(d.objects().len(), 1);
        assert_eq!(d.objects_dropped_over_capacity, 0);
        assert_eq!(d.objects_left_out, 1);
    }

    #[test]
    fn a_piece_beside_the_board_is_left_out() {
        let cell = WorkCell::default();
        let header = observe_header(&cell);
        let projector = crate::calibration::projector(&cell);
        // The observe view reaches past the walls at its top corners.
        let o_t_ee = pose_from_column_major(&header.o_t_ee_at_capture).expect("a pose");
        let h = nominal_half_height_m(FoodClass::Apple);
        let corner = projector
            .pixel_to_board([10.0, 10.0], &o_t_ee, h)
            .expect("hits the plane");
        let [hx, hy] = cell.board.half_extents_m();
        assert!(
            corner.x.abs() > hx + 0.02 || corner.y.abs() > hy + 0.02,
            "{corner}"
        );
        let result = SceneResult {
            size: [640, 480],
            objects: vec![
                piece_at(Some(FoodClass::Apple), [0, 0]),
                piece(Some(FoodClass::Apple)),
            ],
            timings: StageTimings::default(),
            counts: StageCounts::default(),
            mode: SegmentMode::Fast,
        };
        let (d, left_out) = to_detections(&result, &header, &projector, 0.01).expect("message");
        assert_eq!(d.objects().len(), 1);
        assert_eq!(d.objects()[0].centroid_px, [319.5, 239.5]);
        assert_eq!((d.objects_left_out, left_out), (1, 1));
    }

    #[test]
    fn shoelace_area() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert!((polygon_area(&square) - 4.0).abs() < 1e-12);
        assert_eq!(polygon_area(&square[..2]), 0.0);
    }
}
