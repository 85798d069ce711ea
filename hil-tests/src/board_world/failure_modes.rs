//! The ways a chop goes wrong on a real board, as the paper reports them:
//! pieces that stay stuck together after a cut, round or long produce that
//! rolls out from under the blade, and pieces near a wall that slip along it.
//!
//! Every mode draws from the world's seeded generator, so a failure seen in
//! a run comes back with the same seed and the same commands.

use serde::{Deserialize, Serialize};

use super::geometry::line_angle_between;
use crate::produce::{PieceShape, WholeShape};

/// Which failure modes are on, and how often they strike.
///
/// The defaults are the realistic setting: about one cut in four leaves its
/// pieces stuck (the paper needed `disturb` regularly), lengthwise cuts of
/// long produce roll it away as often as the paper's single chops failed
/// (thin carrots more than cucumbers; more when the blade is off centre), a
/// whole apple rarely, and a cut within a centimetre of a wall
/// sometimes slips the piece along it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailureModes {
    /// Probability that the two children of a cut stay stuck together.
    pub stuck_probability: f64,
    /// Whether round produce (a whole apple) and long produce cut lengthwise
    /// may roll out from under the blade instead of being cut.
    pub roll_on_long_cut: bool,
    /// Roll probability of a whole apple when the blade line passes through
    /// the footprint centroid.
    pub roll_probability_centred: f64,
    /// Roll probability of long produce cut lengthwise through the
    /// centroid, at the two radii of [`FailureModes::long_roll_radii_m`]
    /// (linear between them, held beyond): thin produce rolls more.
    /// Default (0.6, 0.2), the paper's single-chop failures lengthwise:
    /// 60 % of carrots (about 14 mm radius), 20 % of cucumbers (20.5 mm).
    pub long_roll_probability_centred: (f64, f64),
    /// The radii (the thick end's) those probabilities hold at, metres.
    pub long_roll_radii_m: (f64, f64),
    /// Roll probability when the blade line is at the edge of the footprint;
    /// in between it is interpolated by the offset from the centroid.
    pub roll_probability_off_centre: f64,
    /// A long piece counts as cut lengthwise when the blade is within this
    /// angle of its long axis, degrees (any angle for a whole apple).
    pub roll_max_angle_deg: f64,
    /// Range of the sideways roll, metres; the piece always rolls at least
    /// far enough to clear the blade.
    pub roll_distance_m: (f64, f64),
    /// Fraction of the fracture force at which a planned roll happens (the
    /// produce rolls while the blade is still pressing on its skin).
    pub roll_force_fraction: f64,
    /// Whether pieces near a wall may slip along it when the blade presses
    /// them: the cut then goes on at a shifted place (uneven pieces), or
    /// misses if the piece slid out from under the blade.
    pub wall_effects: bool,
    /// Probability of such a slip.
    pub wall_slip_probability: f64,
    /// Range of the slip along the wall, metres.
    pub wall_slip_distance_m: (f64, f64),
    /// A piece whose footprint comes this close to a wall is "near" it, metres.
    pub wall_distance_m: f64,
    /// Yaw rate of the blade, with its edge down next to or inside a stuck
    /// group, that shakes the group apart, rad/s.
    pub disturb_yaw_rate_rad_s: f64,
    /// How far from a stuck group the turning blade still shakes it, metres.
    pub disturb_reach_m: f64,
    /// Lateral blade force on a stuck group that pushes its pieces apart, newtons.
    pub disturb_push_force_n: f64,
    /// How far each piece of a shaken group slides apart, metres.
    pub disturb_separation_m: f64,
}

impl Default for FailureModes {
    fn default() -> Self {
        FailureModes {
            stuck_probability: 0.25,
            roll_on_long_cut: true,
            roll_probability_centred: 0.05,
            long_roll_probability_centred: (0.6, 0.2),
            long_roll_radii_m: (0.014, 0.0205),
            roll_probability_off_centre: 0.6,
            roll_max_angle_deg: 20.0,
            roll_distance_m: (0.01, 0.03),
            roll_force_fraction: 0.3,
            wall_effects: true,
            wall_slip_probability: 0.3,
            wall_slip_distance_m: (0.005, 0.02),
            wall_distance_m: 0.01,
            disturb_yaw_rate_rad_s: 0.2,
            disturb_reach_m: 0.01,
            disturb_push_force_n: 0.5,
            disturb_separation_m: 0.005,
        }
    }
}

impl FailureModes {
    /// Every failure mode off: cuts always succeed and separate.
    pub fn none() -> FailureModes {
        FailureModes {
            stuck_probability: 0.0,
            roll_on_long_cut: false,
            roll_probability_centred: 0.0,
            long_roll_probability_centred: (0.0, 0.0),
            roll_probability_off_centre: 0.0,
            wall_effects: false,
            wall_slip_probability: 0.0,
            ..FailureModes::default()
        }
    }

    /// Only the stuck mode, at probability `p` (for tests and experiments).
    pub fn stuck_only(p: f64) -> FailureModes {
        FailureModes {
            stuck_probability: p,
            ..FailureModes::none()
        }
    }

    /// Only the wall slip, at probability `p`.
    pub fn wall_slip_only(p: f64) -> FailureModes {
        FailureModes {
            wall_effects: true,
            wall_slip_probability: p,
            ..FailureModes::none()
        }
    }

    /// Only the roll mode, at probability `p` wherever the blade is.
    pub fn roll_only(p: f64) -> FailureModes {
        FailureModes {
            roll_on_long_cut: true,
            roll_probability_centred: p,
            long_roll_probability_centred: (p, p),
            roll_probability_off_centre: p,
            ..FailureModes::none()
        }
    }

    /// Probability that a cut of `shape` along a local line at angle
    /// `blade_angle_local_rad` rolls the piece away; `offset_ratio` is the
    /// distance of the blade line from the footprint centroid over the
    /// footprint's half width across the blade (0 centred, 1 at the edge).
    pub fn roll_probability(
        &self,
        shape: &PieceShape,
        blade_angle_local_rad: f64,
        offset_ratio: f64,
    ) -> f64 {
        if !self.roll_on_long_cut
            || !rolls_under(
                shape,
                blade_angle_local_rad,
                self.roll_max_angle_deg.to_radians(),
            )
        {
            return 0.0;
        }
        let centred = match shape.whole {
            WholeShape::Sphere { .. } => self.roll_probability_centred,
            WholeShape::Capsule {
                radius_neg_m,
                radius_pos_m,
                ..
            } => {
                let (r0, r1) = self.long_roll_radii_m;
                let (p0, p1) = self.long_roll_probability_centred;
                let k = if r1 > r0 {
                    ((radius_neg_m.max(radius_pos_m) - r0) / (r1 - r0)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                p0 + (p1 - p0) * k
            }
        };
        let t = offset_ratio.clamp(0.0, 1.0);
        (centred + (self.roll_probability_off_centre - centred).max(0.0) * t).clamp(0.0, 1.0)
    }
}

/// Whether a piece can roll from under a blade along `blade_angle_local_rad`:
/// a whole sphere always; a capsule piece that keeps its round cross
/// section (cut only across its axis) when the blade runs along the axis.
pub fn rolls_under(shape: &PieceShape, blade_angle_local_rad: f64, max_angle_rad: f64) -> bool {
    match shape.whole {
        WholeShape::Sphere { .. } => shape.cuts.is_empty(),
        WholeShape::Capsule { .. } => {
            let crosswise_only = shape
                .cuts
                .iter()
                .all(|c| c.normal[0].abs() >= max_angle_rad.cos());
            crosswise_only && line_angle_between(blade_angle_local_rad, 0.0) <= max_angle_rad
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::produce::{FoodDimensions, fraction_piece};
    use robochop_shared::food::FoodClass;

    #[test]
    fn only_lengthwise_cuts_of_round_pieces_roll() {
        let cuc = PieceShape::whole(
            FoodClass::Cucumber,
            FoodDimensions::nominal_shape(FoodClass::Cucumber),
        );
        let modes = FailureModes::roll_only(1.0);
        assert_eq!(modes.roll_probability(&cuc, 0.1, 0.0), 1.0);
        assert_eq!(
            modes.roll_probability(&cuc, 1.2, 0.0),
            0.0,
            "a crosswise cut does not roll"
        );
        let round = fraction_piece(
            FoodClass::Cucumber,
            FoodDimensions::nominal_shape(FoodClass::Cucumber),
            0.5,
        )
        .expect("half");
        assert_eq!(
            modes.roll_probability(&round, 0.0, 0.5),
            1.0,
            "a round keeps its round section"
        );
        let half_apple = fraction_piece(
            FoodClass::Apple,
            FoodDimensions::nominal_shape(FoodClass::Apple),
            0.5,
        )
        .expect("half");
        assert_eq!(
            modes.roll_probability(&half_apple, 0.0, 0.0),
            0.0,
            "a half apple lies on its face"
        );
        assert_eq!(FailureModes::none().roll_probability(&cuc, 0.0, 1.0), 0.0);
        let d = FailureModes::default();
        assert!(d.roll_probability(&cuc, 0.0, 1.0) > d.roll_probability(&cuc, 0.0, 0.0));
    }
}
