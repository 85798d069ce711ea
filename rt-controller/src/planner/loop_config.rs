//! Settings of the chop loop ([`super::chop_loop`]): forces, margins,
//! minimum piece size, retry bounds, roll-away tolerance and action budget.
//!
//! Every field has a default (see [`LoopConfig::default`]); a TOML or JSON
//! file may set any subset, and an unknown key is an error, so a typo
//! cannot silently leave a default in force.

use robochop_shared::messages::SkillRequest;
use robochop_shared::model::BladeDimensions;
use serde::{Deserialize, Serialize};

/// A setting out of its meaningful range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("loop config: {field} = {value} is out of range ({why})")]
pub struct ConfigError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is allowed.
    pub why: &'static str,
}

/// Settings of the chop loop. Defaults are documented per field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Press force of a cut, N. Default 90 N: the controller's press
    /// default, inside the original's 75-100 N.
    pub cut_force_n: f64,
    /// Contact force limit sent with a push, N. Default 15 N.
    pub push_force_n: f64,
    /// Contact force limit sent with a disturb, N. Default 10 N.
    pub disturb_force_n: f64,
    /// Length of the blade's edge, m. Default 0.18 m
    /// ([`BladeDimensions::default`]).
    pub blade_length_m: f64,
    /// Blade thickness, m. Default 0.002 m ([`BladeDimensions::default`]).
    pub blade_thickness_m: f64,
    /// Added on every side of the blade's rectangle for the collision check,
    /// m. Default 0.01 m: twice the 5 mm centroid error vision is held to,
    /// so a neighbour seen a little off still clears the real blade.
    pub footprint_margin_m: f64,
    /// Gap left between a pushed neighbour's outline and the footprint
    /// (which already has [`LoopConfig::footprint_margin_m`]), m. Default
    /// 0.01 m: pushes slip, and the piece rolls on a little.
    pub push_clearance_m: f64,
    /// How far from the pushed object's outline the blade is lowered, m,
    /// when the gap allows (else half the gap). Default 0.012 m.
    pub push_standoff_m: f64,
    /// Least distance between the walls' inner faces and anything the
    /// planner places (pushed outlines, the blade's ends, the cut's
    /// footprint), m. Default 0.015 m.
    pub wall_clearance_m: f64,
    /// Smallest piece a cut may leave, by area on the board, m^2. Default
    /// 3e-4 m^2 (3 cm^2): at the wrist camera's roughly 1 mm per pixel that
    /// is about 300 mask pixels, the size below which the detector misses
    /// or merges pieces, so a smaller piece could not be counted.
    pub min_piece_area_m2: f64,
    /// Smallest piece a cut may leave, by its thickness across the cut
    /// line, m. Default 0.01 m: twice vision's 5 mm centroid error, so a cut
    /// placed that far off still leaves a piece; thinner slices topple and
    /// slip from under the blade.
    pub min_piece_thickness_m: f64,
    /// Disturbs in a row (count stays below the expected one) before the
    /// goal is reported unreachable. Default 3. Every second one is a
    /// separating push instead (see `separate_push_m`).
    pub max_disturbs: u32,
    /// What the loop believes once those attempts are spent and the pieces
    /// of the last cut still read as one. `true` (the default): the robot's
    /// record, since the blade reached the board and the piece still
    /// covers the cut point, so it did not roll away. The cut counts, its
    /// line is kept as a seam that splits the mask for counting and
    /// planning ([`super::seams`]), and the count never falls below the
    /// pieces at the start plus the cuts counted. `false`: the camera; the
    /// goal is reported unreachable as stuck (the paper's behaviour).
    pub trust_cut_record: bool,
    /// How far a separating push moves the pieces on one side of the last
    /// cut away from it, m (0 turns it off: every attempt is a disturb).
    /// Default 0.03 m. Why: right after a clean cut the halves lie a blade's
    /// thickness apart and the camera sees one piece; turning the blade in
    /// the cut (the paper's disturb) frees pieces that stick, but only a
    /// push opens a gap the detector can see.
    pub separate_push_m: f64,
    /// How far the blade slides across the cut line once a cut reaches the
    /// board, towards the board's centre, before it lifts, m (0: no slide).
    /// Default 0.02 m, at most the message's 0.05 m. The blade then stands
    /// between the two pieces, so the slide opens a gap the camera sees
    /// where two halves would otherwise touch and read as one piece.
    pub cut_sweep_m: f64,
    /// When the largest piece's path is blocked, a piece of the same food
    /// with at least this fraction of its area whose path is already clear
    /// is cut instead, before any push (above 1: always push first).
    /// Default 0.5. Why: every push risks shoving pieces together, which
    /// the camera then counts as one; a clear piece of similar size reaches
    /// the same count with no push at all.
    pub clear_piece_min_fraction: f64,
    /// Cuts in a row that do not reach the board before the goal is
    /// reported unreachable. Default 2 (so three attempts).
    pub max_cut_retries: u32,
    /// Push rounds (push, observe, re-plan) to clear one cut's path before
    /// the goal is reported unreachable. Default 5: in clutter a push often
    /// clears one neighbour and meets the next; at 3 rounds, 3 of 30
    /// multi-object scenes gave up with a path that two more rounds clear.
    pub max_clear_rounds: u32,
    /// Times in a row the target may roll away from a cut before the goal
    /// is reported unreachable. Default 6: a roll leaves the piece whole on
    /// the board, so another try costs one cut and harms nothing, and the
    /// paper's carrots rolled from 60 % of lengthwise cuts, so 3 replans
    /// (4 cuts) left 0.6^4 = 13 % of such carrots uncut, and 6 leave 2.8 %.
    pub max_roll_replans: u32,
    /// After a cut that did not raise the count, the target counts as
    /// rolled away when no outline of its food passes within half this
    /// distance of the cut (or of the end of the blade's slide), or no
    /// centroid lies within 2.5 times it, m; after a
    /// push, when no piece's centroid lies within it of where the target
    /// should be. Default 0.012 m: stuck halves keep the cut inside their
    /// outline, or within vision's 5 mm error of it; a rolled piece has
    /// moved at least clear of the blade.
    pub roll_tolerance_m: f64,
    /// Failed observations in a row (timeouts, stale or invalid detections)
    /// before the loop stops with an error. Default 2 retries.
    pub observe_retries: u32,
    /// Most actions (observes and skills) of the whole run. Default 120.
    pub max_actions: u32,
    /// Step between the push directions tried when the direct one would
    /// leave the board, degrees. Default 15.
    pub push_direction_step_deg: f64,
    /// Largest deviation from the direct push direction (target centroid to
    /// neighbour centroid), degrees, below 90 so the neighbour still moves
    /// away from the target. Default 75.
    pub push_max_deviation_deg: f64,
}

impl Default for LoopConfig {
    fn default() -> Self {
        let blade = BladeDimensions::default();
        Self {
            cut_force_n: 90.0,
            push_force_n: 15.0,
            disturb_force_n: 10.0,
            blade_length_m: blade.length_m,
            blade_thickness_m: blade.thickness_m,
            footprint_margin_m: 0.01,
            push_clearance_m: 0.01,
            push_standoff_m: 0.012,
            wall_clearance_m: 0.015,
            min_piece_area_m2: 3e-4,
            min_piece_thickness_m: 0.01,
            max_disturbs: 3,
            trust_cut_record: true,
            separate_push_m: 0.03,
            cut_sweep_m: 0.02,
            clear_piece_min_fraction: 0.5,
            max_cut_retries: 2,
            max_clear_rounds: 5,
            max_roll_replans: 6,
            roll_tolerance_m: 0.012,
            observe_retries: 2,
            max_actions: 120,
            push_direction_step_deg: 15.0,
            push_max_deviation_deg: 75.0,
        }
    }
}

impl LoopConfig {
    /// Checks that every length and force is finite and in range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let non_negative = [
            ("cut_force_n", self.cut_force_n),
            ("push_force_n", self.push_force_n),
            ("disturb_force_n", self.disturb_force_n),
            ("footprint_margin_m", self.footprint_margin_m),
            ("push_clearance_m", self.push_clearance_m),
            ("push_standoff_m", self.push_standoff_m),
            ("wall_clearance_m", self.wall_clearance_m),
            ("min_piece_area_m2", self.min_piece_area_m2),
            ("min_piece_thickness_m", self.min_piece_thickness_m),
            ("roll_tolerance_m", self.roll_tolerance_m),
            ("separate_push_m", self.separate_push_m),
            ("cut_sweep_m", self.cut_sweep_m),
            ("clear_piece_min_fraction", self.clear_piece_min_fraction),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError {
                    field,
                    value,
                    why: "finite and >= 0",
                });
            }
        }
        if self.cut_sweep_m > SkillRequest::MAX_CUT_SWEEP_M {
            return Err(ConfigError {
                field: "cut_sweep_m",
                value: self.cut_sweep_m,
                why: "at most 0.05 (a slide that parts the pieces, not a push)",
            });
        }
        let positive = [
            ("blade_length_m", self.blade_length_m),
            ("blade_thickness_m", self.blade_thickness_m),
            ("cut_force_n", self.cut_force_n),
            ("push_direction_step_deg", self.push_direction_step_deg),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError {
                    field,
                    value,
                    why: "finite and > 0",
                });
            }
        }
        let dev = self.push_max_deviation_deg;
        if !(dev.is_finite() && (0.0..90.0).contains(&dev)) {
            return Err(ConfigError {
                field: "push_max_deviation_deg",
                value: dev,
                why: "0 <= deviation < 90 degrees",
            });
        }
        if self.max_actions == 0 {
            return Err(ConfigError {
                field: "max_actions",
                value: 0.0,
                why: "at least 1",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_partial_files_keep_them() {
        assert_eq!(LoopConfig::default().validate(), Ok(()));
        let c: LoopConfig = toml::from_str("max_disturbs = 5\nroll_tolerance_m = 0.02").unwrap();
        assert_eq!(c.max_disturbs, 5);
        assert_eq!(c.roll_tolerance_m, 0.02);
        assert_eq!(c.cut_force_n, LoopConfig::default().cut_force_n);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        assert!(toml::from_str::<LoopConfig>("max_disturb = 5").is_err());
        let c = LoopConfig {
            footprint_margin_m: -0.01,
            ..LoopConfig::default()
        };
        assert_eq!(c.validate().map_err(|e| e.field), Err("footprint_margin_m"));
        let c = LoopConfig {
            push_max_deviation_deg: 90.0,
            ..LoopConfig::default()
        };
        assert!(c.validate().is_err());
        let c = LoopConfig {
            blade_length_m: f64::NAN,
            ..LoopConfig::default()
        };
        assert!(c.validate().is_err());
    }
}
