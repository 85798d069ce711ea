//! Detections the planner's unit tests build their scenes from.

use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections, fold_axis_angle};

use super::geometry::{oriented_rectangle, unit};

/// A rectangular piece `length` x `width` centred at `c`, its long side
/// (and longest diameter) at `yaw`.
pub fn bar(food: FoodClass, c: [f64; 2], yaw: f64, length: f64, width: f64) -> DetectedObject {
    let corners = oriented_rectangle(c, yaw, length / 2.0, width / 2.0);
    let u = unit(yaw);
    let contour: Vec<[f32; 2]> = corners.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
    let end = |s: f64| {
        [
            (c[0] + s * u[0] * length / 2.0) as f32,
            (c[1] + s * u[1] * length / 2.0) as f32,
        ]
    };
    let mut o = DetectedObject {
        confidence: 0.9,
        centroid_board_m: [c[0] as f32, c[1] as f32, 0.02],
        area_board_m2: (length * width) as f32,
        principal_axis_rad: fold_axis_angle(yaw as f32),
        longest_diameter_board_m: [end(-1.0), end(1.0)],
        contour_board_m: FixedVec::from_slice(&contour).expect("4 corners fit"),
        ..DetectedObject::default()
    };
    o.set_food_class(food);
    o
}

/// A piece of `food` with the outline `outline` (board frame, counter-
/// clockwise): its area, centroid and longest diameter are the outline's.
pub fn outlined(food: FoodClass, outline: &[[f64; 2]]) -> DetectedObject {
    let area_m2 = super::geometry::signed_area(outline).abs();
    super::seams::with_outline(&bar(food, [0.0, 0.0], 0.0, 0.01, 0.01), outline, area_m2)
}

/// The detections of one frame holding `objects`.
pub fn scene(objects: &[DetectedObject]) -> Detections {
    let mut d = Detections::new(1, 0.0);
    for o in objects {
        d.push(*o).expect("fits the message");
    }
    d
}

/// A skill's result with `state` and `failure`, the board not reached.
pub fn skill_result(
    kind: robochop_shared::messages::SkillKind,
    state: robochop_shared::messages::SkillState,
    failure: robochop_shared::messages::SkillFailure,
) -> crate::executor::SkillResult {
    crate::executor::SkillResult {
        kind,
        state,
        failure,
        detail: format!("{failure:?}"),
        board_reached: false,
        max_force_n: 0.0,
        min_tcp_z_m: 0.0,
        segments_done: 0,
    }
}
