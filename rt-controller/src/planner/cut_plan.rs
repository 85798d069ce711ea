//! Cut planning: which piece to cut, where and at what angle, and whether
//! the pieces it would leave are big enough.
//!
//! - The target is the piece of the food with the largest mask area on the
//!   board ([`DetectedObject::area_board_m2`]), as in the paper.
//! - An even cut goes through the mask centroid, as in the paper. A long
//!   cut makes strips, and its pieces' size is what the minimums below
//!   bind: it goes, on the line through the centroid across the cut, where
//!   the smaller piece lies furthest above them (in proportion to each),
//!   between the centroid (areas nearly even) and halfway across the width
//!   (thicknesses even). Through the centroid, a half of a tapered
//!   cucumber (a half ellipse from above) splits 42 : 58 across its width,
//!   and a mask widened by parallax more unevenly; small pieces are bound
//!   by area instead, which the centroid shares best. The cut skill
//!   ([`crate::skills::cut`]) lays the blade's edge along `angle_rad` in the
//!   board frame, so for [`CutStyle::Even`] the angle is the longest
//!   diameter's direction plus 90 degrees (the edge across the piece) and
//!   for [`CutStyle::Long`] it is the longest diameter's direction (the
//!   edge along it). The angle is folded to `[0, pi)`: the blade is
//!   symmetric.
//! - The two pieces are predicted by splitting the contour polygon at the
//!   cut line. A cut is refused ([`CutRefusal::PieceTooSmall`]) when either
//!   piece would fall below [`LoopConfig::min_piece_area_m2`] (area on the
//!   board, about 300 mask pixels at the default: below it the detector
//!   misses or merges pieces, so they could not be counted) or
//!   [`LoopConfig::min_piece_thickness_m`] (thickness across the cut,
//!   10 mm at the default: twice the 5 mm centroid error vision is held
//!   to, so an off-centre cut still leaves a piece, and thinner slices
//!   topple and slip out from under the blade).

use robochop_shared::food::FoodClass;
use robochop_shared::messages::{DetectedObject, Detections, SkillRequest, fold_axis_angle};
use serde::{Deserialize, Serialize};

use super::geometry::{
    EPS_M, add_scaled, centroid_xy, clip_half_plane, dot, object_polygon, project, signed_area,
    sub, unit,
};
use super::goals::CutStyle;
use super::loop_config::LoopConfig;

/// Why no cut is planned for a food.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "refusal", rename_all = "snake_case")]
pub enum CutRefusal {
    /// No piece of the food is on the board.
    #[error("no {food} on the board")]
    NoObject {
        /// The food's name.
        food: String,
    },
    /// The cut line through the cut point does not split the outline (a
    /// degenerate or strongly curved outline).
    #[error("the cut line through object {index} does not split it")]
    LineMissesObject {
        /// Index of the target in the detections.
        index: usize,
    },
    /// The cut line crosses more of the piece than the blade can cover in
    /// one press (a long cut of a long carrot): the ends would stay joined.
    #[error(
        "the cut through object {index} is {chord_m:.3} m long, more than the blade's \
         {blade_length_m:.3} m less {margin_m:.3} m at each end can cut in one press"
    )]
    ChordLongerThanBlade {
        /// Index of the target in the detections.
        index: usize,
        /// Length of the cut line inside the outline, m.
        chord_m: f64,
        /// [`LoopConfig::blade_length_m`].
        blade_length_m: f64,
        /// [`CHORD_END_MARGIN_M`].
        margin_m: f64,
    },
    /// A piece would be smaller than the configured minimum.
    #[error(
        "cutting object {index} would leave a piece of {area_m2:.6} m^2 and {thickness_m:.4} m \
         thick, below the minimum {min_area_m2:.6} m^2 / {min_thickness_m:.4} m"
    )]
    PieceTooSmall {
        /// Index of the target in the detections.
        index: usize,
        /// Area of the smaller predicted piece, m^2.
        area_m2: f64,
        /// Thickness across the cut of the thinner predicted piece, m.
        thickness_m: f64,
        /// [`LoopConfig::min_piece_area_m2`].
        min_area_m2: f64,
        /// [`LoopConfig::min_piece_thickness_m`].
        min_thickness_m: f64,
    },
}

/// Blade length a cut's chord must leave free at each end, m: the arm's
/// tracking and vision's outline error, so the edge surely spans the piece.
pub const CHORD_END_MARGIN_M: f64 = 0.003;

/// One piece a cut is predicted to leave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PiecePrediction {
    /// Area on the board, m^2 (the mask area shared by the contour's split).
    pub area_m2: f64,
    /// Extent across the cut line, m.
    pub thickness_m: f64,
}

/// A planned cut, in the board frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutPlan {
    /// The food cut.
    #[serde(with = "super::goals::food_name")]
    pub food: FoodClass,
    /// Index of the target in the [`Detections`] it was planned on.
    pub target_index: usize,
    /// The target's mask area, m^2.
    pub target_area_m2: f64,
    /// The target's principal axis when planned, board frame, rad: how far
    /// its pieces turned since shows in their mask's axis
    /// ([`super::seams::turn_rad`]).
    #[serde(default)]
    pub target_axis_rad: f64,
    /// The target's mask centroid when planned, board frame, m: where the
    /// pieces lie if they stay together (the loop judges rolls and moves
    /// from it).
    #[serde(default)]
    pub target_board_xy_m: [f64; 2],
    /// The point the cut goes through, board frame, m: the target's
    /// centroid (even), or halfway across its width (long).
    pub cut_board_xy_m: [f64; 2],
    /// Where the blade's edge centre goes down, m: on the cut line, moved
    /// along it from the cut point as far as keeps the chord on the blade
    /// (see [`super::blade_placement`]), so the blade's length reaches away
    /// from the neighbours.
    pub blade_centre_board_m: [f64; 2],
    /// Direction of the blade's edge in the board frame, rad, `[0, pi)`,
    /// as [`crate::skills::cut`] reads `angle_rad`.
    pub angle_rad: f64,
    /// The style the angle follows.
    pub style: CutStyle,
    /// Where the cut line crosses the target's outline: the chord the
    /// blade cuts, board frame, m (for drawing the planned cut).
    pub chord_board_m: [[f64; 2]; 2],
    /// The two predicted pieces (left then right of the edge direction).
    pub pieces: [PiecePrediction; 2],
    /// The blade's slide across the cut line after it reaches the board, an
    /// offset in m: [`LoopConfig::cut_sweep_m`] along the cut's normal
    /// towards the board's centre (zero: none).
    #[serde(default)]
    pub sweep_board_m: [f64; 2],
}

impl CutPlan {
    /// The cut as a skill request.
    pub fn request(&self, id: u64, force_n: f64) -> SkillRequest {
        SkillRequest::cut_and_sweep(
            id,
            self.blade_centre_board_m,
            self.angle_rad,
            force_n,
            self.sweep_board_m,
        )
    }

    /// Where the seam between the two pieces is after the slide if they
    /// stayed stuck together and moved as one: the cut point plus the slide.
    pub fn swept_board_xy_m(&self) -> [f64; 2] {
        add_scaled(self.cut_board_xy_m, self.sweep_board_m, 1.0)
    }

    /// Where the target's centroid is after the slide if its pieces stayed
    /// stuck together and moved as one.
    pub fn swept_target_board_xy_m(&self) -> [f64; 2] {
        add_scaled(self.target_board_xy_m, self.sweep_board_m, 1.0)
    }
}

/// The slide after a cut at `centre` with edge normal `normal`: `length_m`
/// along the normal, turned to point towards the board's centre (the
/// origin), where the pushed piece has the most room.
fn sweep_towards_centre(centre: [f64; 2], normal: [f64; 2], length_m: f64) -> [f64; 2] {
    let sign = if dot(normal, [-centre[0], -centre[1]]) < 0.0 {
        -1.0
    } else {
        1.0
    };
    [sign * normal[0] * length_m, sign * normal[1] * length_m]
}

/// Where a cut's line crosses its piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CutPoint {
    /// The loop's rule: through the centroid for an even cut; for a long
    /// one, where its smaller piece lies furthest above the minimums (see
    /// the module documentation).
    ByStyle,
    /// Through the mask centroid for either style: the paper's rule, which
    /// the experiments draw their targets by, so that a change to the
    /// loop's rule does not change what they ask for.
    Centroid,
}

/// The point a cut of `polygon` (centroid `centroid`, mask area
/// `mask_area_m2`) with edge normal `normal` goes through in `style` by
/// `rule`.
fn cut_point(
    polygon: &[[f64; 2]],
    centroid: [f64; 2],
    normal: [f64; 2],
    mask_area_m2: f64,
    (style, rule): (CutStyle, CutPoint),
    config: &LoopConfig,
) -> [f64; 2] {
    match (rule, style) {
        (CutPoint::Centroid, _) | (CutPoint::ByStyle, CutStyle::Even) => centroid,
        (CutPoint::ByStyle, CutStyle::Long) => {
            let (lo, hi) = project(polygon, normal);
            if lo > hi {
                return centroid;
            }
            let to_mid = 0.5 * (lo + hi) - dot(normal, centroid);
            let margin = |p: &[PiecePrediction; 2]| {
                let area = p[0].area_m2.min(p[1].area_m2) / config.min_piece_area_m2;
                let thick = p[0].thickness_m.min(p[1].thickness_m) / config.min_piece_thickness_m;
                area.min(thick)
            };
            (0..=LONG_CUT_STEPS)
                .map(|k| {
                    add_scaled(
                        centroid,
                        normal,
                        to_mid * f64::from(k) / f64::from(LONG_CUT_STEPS),
                    )
                })
                .filter_map(|xy| {
                    predicted_pieces(polygon, xy, normal, mask_area_m2).map(|p| (margin(&p), xy))
                })
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .map_or(centroid, |(_, xy)| xy)
        }
    }
}

/// Points tried for a long cut from the centroid to halfway across.
const LONG_CUT_STEPS: u32 = 10;

/// The two pieces a cut through `cut_xy` with edge normal `normal` leaves
/// of `polygon` (left then right of the edge direction), the mask's area
/// `mask_area_m2` shared in the proportion the contour splits (it is a
/// simplified outline); `None` when the line does not split it.
fn predicted_pieces(
    polygon: &[[f64; 2]],
    cut_xy: [f64; 2],
    normal: [f64; 2],
    mask_area_m2: f64,
) -> Option<[PiecePrediction; 2]> {
    let halves = [
        clip_half_plane(polygon, cut_xy, normal),
        clip_half_plane(polygon, cut_xy, [-normal[0], -normal[1]]),
    ];
    let areas = halves.each_ref().map(|h| signed_area(h).abs());
    let total = areas[0] + areas[1];
    if areas[0] <= EPS_M * EPS_M || areas[1] <= EPS_M * EPS_M || total <= 0.0 {
        return None;
    }
    let scale = if mask_area_m2 > 0.0 {
        mask_area_m2 / total
    } else {
        1.0
    };
    Some([0, 1].map(|i| {
        PiecePrediction {
            area_m2: areas[i] * scale,
            thickness_m: halves[i]
                .iter()
                .map(|p| dot(normal, sub(*p, cut_xy)).abs())
                .fold(0.0, f64::max),
        }
    }))
}

/// Index and object of the food's piece with the largest mask area.
pub fn largest_of(detections: &Detections, food: FoodClass) -> Option<(usize, &DetectedObject)> {
    detections
        .objects()
        .iter()
        .enumerate()
        .filter(|(_, o)| o.food_class() == Some(food))
        .max_by(|(_, a), (_, b)| a.area_board_m2.total_cmp(&b.area_board_m2))
}

/// How many pieces of `food` the detections hold.
pub fn count_of(detections: &Detections, food: FoodClass) -> u32 {
    let n = detections
        .objects()
        .iter()
        .filter(|o| o.food_class() == Some(food))
        .count();
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The blade edge's direction (board frame, rad, `[0, pi)`) for cutting
/// `object` in `style`: across its longest diameter (even) or along it
/// (long). An object without a usable longest diameter falls back to its
/// principal axis.
pub fn cut_angle_rad(object: &DetectedObject, style: CutStyle) -> f64 {
    let [[x0, y0], [x1, y1]] = object.longest_diameter_board_m;
    let (dx, dy) = (f64::from(x1 - x0), f64::from(y1 - y0));
    let diameter_rad = if dx.hypot(dy) > EPS_M {
        dy.atan2(dx)
    } else {
        f64::from(object.principal_axis_rad)
    };
    let angle = match style {
        CutStyle::Even => diameter_rad + std::f64::consts::FRAC_PI_2,
        CutStyle::Long => diameter_rad,
    };
    f64::from(fold_axis_angle(angle as f32))
}

/// Plans the cut of `food` in `style` on the largest piece of it, refusing
/// it when a piece would fall below the configured minimum (see the module
/// documentation).
pub fn plan_cut(
    detections: &Detections,
    food: FoodClass,
    style: CutStyle,
    config: &LoopConfig,
) -> Result<CutPlan, CutRefusal> {
    plan_largest(detections, food, style, CutPoint::ByStyle, config)
}

/// [`plan_cut`] with the cut point placed by `rule`.
pub fn plan_largest(
    detections: &Detections,
    food: FoodClass,
    style: CutStyle,
    rule: CutPoint,
    config: &LoopConfig,
) -> Result<CutPlan, CutRefusal> {
    let (index, object) = largest_of(detections, food).ok_or_else(|| CutRefusal::NoObject {
        food: food.name().to_owned(),
    })?;
    let angle_rad = cut_angle_rad(object, style);
    plan_cut_through(detections, index, style, angle_rad, rule, config)
}

/// The pieces of `food`, largest mask first: the order the loop tries them
/// in when the largest cannot be cut.
pub fn pieces_by_area(detections: &Detections, food: FoodClass) -> Vec<usize> {
    let mut v: Vec<(usize, f32)> = detections
        .objects()
        .iter()
        .enumerate()
        .filter(|(_, o)| o.food_class() == Some(food))
        .map(|(i, o)| (i, o.area_board_m2))
        .collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v.into_iter().map(|(i, _)| i).collect()
}

/// Plans the cut of object `index` (any piece, not only the largest), with
/// the same rules as [`plan_cut`].
pub fn plan_cut_on(
    detections: &Detections,
    index: usize,
    style: CutStyle,
    config: &LoopConfig,
) -> Result<CutPlan, CutRefusal> {
    let object = detections
        .objects()
        .get(index)
        .ok_or(CutRefusal::LineMissesObject { index })?;
    plan_cut_at(
        detections,
        index,
        style,
        cut_angle_rad(object, style),
        config,
    )
}

/// Plans the cut of object `index` along `angle_rad` (board frame), with
/// the same rules as [`plan_cut`] but the direction given rather than
/// taken from the style (which still places the cut point).
pub fn plan_cut_at(
    detections: &Detections,
    index: usize,
    style: CutStyle,
    angle_rad: f64,
    config: &LoopConfig,
) -> Result<CutPlan, CutRefusal> {
    plan_cut_through(
        detections,
        index,
        style,
        angle_rad,
        CutPoint::ByStyle,
        config,
    )
}

/// [`plan_cut_at`] with the cut point placed by `rule`.
fn plan_cut_through(
    detections: &Detections,
    index: usize,
    style: CutStyle,
    angle_rad: f64,
    rule: CutPoint,
    config: &LoopConfig,
) -> Result<CutPlan, CutRefusal> {
    let object = detections
        .objects()
        .get(index)
        .ok_or(CutRefusal::LineMissesObject { index })?;
    let food = object
        .food_class()
        .ok_or(CutRefusal::LineMissesObject { index })?;
    let target_xy = centroid_xy(object);
    let angle_rad = f64::from(fold_axis_angle(angle_rad as f32));
    let along = unit(angle_rad);
    let normal = [-along[1], along[0]];
    let polygon = object_polygon(object);
    let mask_area = f64::from(object.area_board_m2).max(0.0);
    let cut_xy = cut_point(
        &polygon,
        target_xy,
        normal,
        mask_area,
        (style, rule),
        config,
    );
    let pieces = predicted_pieces(&polygon, cut_xy, normal, mask_area)
        .ok_or(CutRefusal::LineMissesObject { index })?;
    let area_m2 = pieces[0].area_m2.min(pieces[1].area_m2);
    let thickness_m = pieces[0].thickness_m.min(pieces[1].thickness_m);
    if area_m2 < config.min_piece_area_m2 || thickness_m < config.min_piece_thickness_m {
        return Err(CutRefusal::PieceTooSmall {
            index,
            area_m2,
            thickness_m,
            min_area_m2: config.min_piece_area_m2,
            min_thickness_m: config.min_piece_thickness_m,
        });
    }
    // The chord: the extent of the clipped vertices lying on the line.
    let on_line = |p: &[f64; 2]| dot(normal, sub(*p, cut_xy)).abs() < 1e-7;
    let (lo, hi) = clip_half_plane(&polygon, cut_xy, normal)
        .iter()
        .filter(|p| on_line(p))
        .map(|p| dot(along, sub(*p, cut_xy)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
            (lo.min(t), hi.max(t))
        });
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 0.0) };
    if hi - lo > config.blade_length_m - 2.0 * CHORD_END_MARGIN_M {
        return Err(CutRefusal::ChordLongerThanBlade {
            index,
            chord_m: hi - lo,
            blade_length_m: config.blade_length_m,
            margin_m: CHORD_END_MARGIN_M,
        });
    }
    let at = |t: f64| [cut_xy[0] + t * along[0], cut_xy[1] + t * along[1]];
    Ok(CutPlan {
        food,
        target_index: index,
        target_area_m2: mask_area,
        target_axis_rad: f64::from(object.principal_axis_rad),
        target_board_xy_m: target_xy,
        cut_board_xy_m: cut_xy,
        blade_centre_board_m: cut_xy,
        angle_rad,
        style,
        chord_board_m: [at(lo), at(hi)],
        pieces,
        sweep_board_m: sweep_towards_centre(cut_xy, normal, config.cut_sweep_m),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::test_support::{bar, outlined, scene};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn angle_close(a: f64, b: f64) -> bool {
        let d = (a - b).rem_euclid(PI);
        d < 1e-5 || PI - d < 1e-5
    }

    /// A cucumber half seen from above: half an ellipse, 15 cm along its
    /// flat (cut) edge on the x axis and 2.2 cm across.
    fn half_ellipse() -> DetectedObject {
        half_ellipse_of(0.075, 0.022)
    }

    /// Half an ellipse with semi-axes `a` along its flat edge (the x axis)
    /// and `b` across.
    fn half_ellipse_of(a: f64, b: f64) -> DetectedObject {
        let outline: Vec<[f64; 2]> = (0..=48)
            .map(|k| f64::from(k) * PI / 48.0)
            .map(|t| [a * t.cos(), b * t.sin()])
            .collect();
        outlined(FoodClass::Cucumber, &outline)
    }

    #[test]
    fn a_small_piece_s_long_cut_keeps_both_minimums() {
        // 4 x 2.4 cm, 7.5 cm^2: through the centroid (10.2 mm from the flat
        // edge) the flat strip is just 10 mm thick, halfway across (12 mm)
        // the round one falls below 3 cm^2; between them both clear.
        let d = scene(&[half_ellipse_of(0.02, 0.024)]);
        let config = LoopConfig::default();
        let long = plan_cut(&d, FoodClass::Cucumber, CutStyle::Long, &config).expect("plans");
        let y = long.cut_board_xy_m[1];
        assert!(
            y > long.target_board_xy_m[1] + 0.0005 && y < 0.0115,
            "{long:?}"
        );
        for p in long.pieces {
            assert!(p.area_m2 > 1.05 * config.min_piece_area_m2, "{p:?}");
            assert!(p.thickness_m > 1.05 * config.min_piece_thickness_m, "{p:?}");
        }
    }

    #[test]
    fn a_long_cut_splits_the_width_not_the_area() {
        let d = scene(&[half_ellipse()]);
        let plan = |style| plan_cut(&d, FoodClass::Cucumber, style, &LoopConfig::default());
        let long = plan(CutStyle::Long).expect("two 11 mm strips are allowed");
        // Halfway across, not through the centroid 9.3 mm from the flat
        // edge (which would leave a 9.3 mm strip, below the minimum).
        assert!((long.cut_board_xy_m[1] - 0.011).abs() < 1e-4, "{long:?}");
        for p in long.pieces {
            assert!((p.thickness_m - 0.011).abs() < 1e-4, "{p:?}");
        }
        let centroid_y = long.target_board_xy_m[1];
        assert!((centroid_y - 0.0093).abs() < 1e-4, "{long:?}");
        // An even cut still goes through the centroid.
        let even = plan(CutStyle::Even).expect("plans");
        assert_eq!(even.cut_board_xy_m, even.target_board_xy_m);
    }

    #[test]
    fn a_chord_longer_than_the_blade_is_refused() {
        let config = LoopConfig::default();
        // A 19 cm carrot cut lengthwise: the chord is its length.
        let d = scene(&[bar(FoodClass::Carrot, [0.0, 0.0], 0.0, 0.19, 0.025)]);
        let r = plan_cut(&d, FoodClass::Carrot, CutStyle::Long, &config);
        assert!(
            matches!(r, Err(CutRefusal::ChordLongerThanBlade { chord_m, .. }) if chord_m > 0.18),
            "{r:?}"
        );
        // Across, or a 15 cm one lengthwise, fits.
        assert!(plan_cut(&d, FoodClass::Carrot, CutStyle::Even, &config).is_ok());
        let d = scene(&[bar(FoodClass::Carrot, [0.0, 0.0], 0.0, 0.15, 0.025)]);
        assert!(plan_cut(&d, FoodClass::Carrot, CutStyle::Long, &config).is_ok());
    }

    #[test]
    fn picks_the_largest_piece_of_the_food() {
        let d = scene(&[
            bar(FoodClass::Cucumber, [0.0, 0.1], 0.0, 0.2, 0.04),
            bar(FoodClass::Apple, [0.05, 0.0], 0.0, 0.06, 0.05),
            bar(FoodClass::Apple, [-0.05, 0.0], 0.0, 0.08, 0.06),
        ]);
        let plan = plan_cut(&d, FoodClass::Apple, CutStyle::Even, &LoopConfig::default()).unwrap();
        assert_eq!(plan.target_index, 2);
        assert_eq!(plan.cut_board_xy_m, [-0.05f32 as f64, 0.0]);
        assert_eq!(count_of(&d, FoodClass::Apple), 2);
        assert_eq!(
            plan_cut(
                &d,
                FoodClass::Carrot,
                CutStyle::Even,
                &LoopConfig::default()
            ),
            Err(CutRefusal::NoObject {
                food: "carrot".into()
            })
        );
    }

    #[test]
    fn even_cuts_across_and_long_cuts_along_the_longest_diameter() {
        let yaw = 0.4;
        // 16 cm long: a lengthwise chord the 18 cm blade covers.
        let d = scene(&[bar(FoodClass::Cucumber, [0.02, -0.03], yaw, 0.16, 0.04)]);
        let c = LoopConfig::default();
        let even = plan_cut(&d, FoodClass::Cucumber, CutStyle::Even, &c).unwrap();
        assert!(
            angle_close(even.angle_rad, yaw + FRAC_PI_2),
            "{}",
            even.angle_rad
        );
        assert!((0.0..PI).contains(&even.angle_rad));
        // Across a 4 cm wide bar: the chord is its width, the halves 8 cm long.
        let chord = super::super::geometry::distance(even.chord_board_m[0], even.chord_board_m[1]);
        assert!((chord - 0.04).abs() < 1e-6, "{chord}");
        for p in even.pieces {
            assert!((p.area_m2 - 0.0032).abs() < 1e-6);
            assert!((p.thickness_m - 0.08).abs() < 1e-6);
        }
        let long = plan_cut(&d, FoodClass::Cucumber, CutStyle::Long, &c).unwrap();
        assert!(angle_close(long.angle_rad, yaw), "{}", long.angle_rad);
        for p in long.pieces {
            assert!((p.thickness_m - 0.02).abs() < 1e-6);
        }
        // The request carries the plan as the cut skill reads it.
        let r = long.request(7, 80.0);
        assert_eq!(r.target_board_m, long.blade_centre_board_m);
        assert_eq!(r.angle_rad, long.angle_rad);
        assert_eq!(r.force_n, 80.0);
        // The slide after the cut: across the line, towards the board's centre.
        assert_eq!(r.push_to_board_m, long.sweep_board_m);
        let sweep = long.sweep_board_m;
        assert!((sweep[0].hypot(sweep[1]) - c.cut_sweep_m).abs() < 1e-12);
        assert!(super::super::geometry::dot(sweep, unit(long.angle_rad)).abs() < 1e-12);
        assert!(super::super::geometry::dot(sweep, long.cut_board_xy_m) <= 0.0);
    }

    #[test]
    fn refuses_a_cut_that_leaves_too_thin_a_piece() {
        // A 1.6 cm wide carrot stick cut lengthwise leaves 8 mm halves.
        let d = scene(&[bar(FoodClass::Carrot, [0.0, 0.0], 1.0, 0.12, 0.016)]);
        let c = LoopConfig::default();
        match plan_cut(&d, FoodClass::Carrot, CutStyle::Long, &c) {
            Err(CutRefusal::PieceTooSmall { thickness_m, .. }) => {
                assert!((thickness_m - 0.008).abs() < 1e-6)
            }
            other => panic!("{other:?}"),
        }
        // Across, the halves are 6 cm long but only 9.6 cm^2 / 2 each: fine.
        assert!(plan_cut(&d, FoodClass::Carrot, CutStyle::Even, &c).is_ok());
        // With a larger area minimum the same cut is refused.
        let strict = LoopConfig {
            min_piece_area_m2: 1e-3,
            ..c
        };
        assert!(matches!(
            plan_cut(&d, FoodClass::Carrot, CutStyle::Even, &strict),
            Err(CutRefusal::PieceTooSmall { .. })
        ));
    }
}
