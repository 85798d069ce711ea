//! The areas a goal's pieces should have, from its cuts: a mask whose area
//! no single piece explains, but two do, holds two pieces the camera reads
//! as one.
//!
//! Touching pieces of one food read as one mask, whose centroid lies on
//! their joint: a cut planned there goes down between them, splits
//! neither, and parts them in view, so the loop counts a piece that was
//! never made. The count alone cannot say which mask holds two (a seam
//! kept for one merge may split a single piece while another merge goes
//! unseen). The areas can: every piece of the food is either one seen
//! before the goal's first cut or one a counted cut planned, with the area
//! its plan gave it ([`super::cut_plan::CutPlan::pieces`]).
//!
//! The ledger is read, never trusted for the count: it only orders which
//! piece is cut next, so a piece it wrongly takes for two is cut later,
//! not never. Areas drift (a cut fruit's piece falls onto another face,
//! pressed pieces hide part of each other), so the loop asks it only
//! while it holds more pieces than the camera shows masks: the count says
//! that some mask holds two, the areas which.

use robochop_shared::food::FoodClass;
use robochop_shared::messages::Detections;

use super::cut_judgement::WHOLE_AREA_RATIO;

/// Smallest ratio of a mask's area to the sum of the two pieces it holds:
/// pieces pressed together hide up to a third of their outlines under
/// each other in the camera's view.
pub const PRESSED_PAIR_MIN_RATIO: f64 = 0.65;

/// The areas the pieces of one food should have, m^2, in the camera's
/// measure (mask areas on the board plane).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AreaLedger {
    areas_m2: Vec<f64>,
}

impl AreaLedger {
    /// The pieces of `food` as `view` shows them.
    pub fn seen(view: &Detections, food: FoodClass) -> Self {
        Self {
            areas_m2: view
                .objects()
                .iter()
                .filter(|o| o.food_class() == Some(food))
                .map(|o| f64::from(o.area_board_m2))
                .filter(|&a| a > 0.0)
                .collect(),
        }
    }

    /// Pieces in the ledger.
    pub fn len(&self) -> usize {
        self.areas_m2.len()
    }

    /// Whether the ledger holds no piece.
    pub fn is_empty(&self) -> bool {
        self.areas_m2.is_empty()
    }

    /// A counted cut of the piece of `target_m2` (its mask's area when the
    /// cut was planned) into pieces of `pieces_m2`: the entry nearest the
    /// target, by ratio, gives way to the two.
    pub fn cut(&mut self, target_m2: f64, pieces_m2: [f64; 2]) {
        let nearest = self
            .areas_m2
            .iter()
            .enumerate()
            .map(|(i, &a)| (i, ratio(a, target_m2)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i);
        if let Some(i) = nearest {
            self.areas_m2.swap_remove(i);
        }
        self.areas_m2
            .extend(pieces_m2.into_iter().filter(|&a| a > 0.0));
    }

    /// Whether a mask of `area_m2` holds two pieces: no piece has its area
    /// (within [`WHOLE_AREA_RATIO`]), and two together do (the mask at least
    /// [`PRESSED_PAIR_MIN_RATIO`] and at most [`WHOLE_AREA_RATIO`] of their
    /// sum).
    pub fn holds_two(&self, area_m2: f64) -> bool {
        if area_m2 <= 0.0
            || self
                .areas_m2
                .iter()
                .any(|&a| ratio(a, area_m2) <= WHOLE_AREA_RATIO)
        {
            return false;
        }
        let a = &self.areas_m2;
        (0..a.len()).any(|i| {
            (i + 1..a.len()).any(|j| {
                let share = area_m2 / (a[i] + a[j]);
                (PRESSED_PAIR_MIN_RATIO..=WHOLE_AREA_RATIO).contains(&share)
            })
        })
    }
}

/// The larger of `a / b` and `b / a` (infinite when either is not positive).
fn ratio(a: f64, b: f64) -> f64 {
    if a <= 0.0 || b <= 0.0 {
        f64::INFINITY
    } else {
        (a / b).max(b / a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ledger(areas_cm2: &[f64]) -> AreaLedger {
        AreaLedger {
            areas_m2: areas_cm2.iter().map(|a| a * 1e-4).collect(),
        }
    }

    #[test]
    fn a_mask_no_piece_explains_but_two_do_holds_two() {
        // A cucumber's pieces after three cuts (cm^2), from a multi-object
        // trial: two 15 cm^2 halves lying end to end read as one mask.
        let l = ledger(&[13.0, 18.7, 9.8, 9.9, 14.8, 15.1]);
        struct Row {
            mask_cm2: f64,
            two: bool,
            why: &'static str,
        }
        let rows = [
            Row {
                mask_cm2: 29.9,
                two: true,
                why: "the two halves' sum, and no piece is that large",
            },
            Row {
                mask_cm2: 19.2,
                two: false,
                why: "the 18.7 piece, whole",
            },
            Row {
                mask_cm2: 22.0,
                two: false,
                why: "within the ratio of the 18.7 piece",
            },
            Row {
                mask_cm2: 21.0,
                two: false,
                why: "a pressed pair could make it, but one piece does",
            },
            Row {
                mask_cm2: 45.0,
                two: false,
                why: "more than any two: three or more, not two",
            },
            Row {
                mask_cm2: 5.0,
                two: false,
                why: "smaller than any piece",
            },
        ];
        for r in rows {
            assert_eq!(
                l.holds_two(r.mask_cm2 * 1e-4),
                r.two,
                "{} cm^2: {}",
                r.mask_cm2,
                r.why
            );
        }
    }

    #[test]
    fn a_pressed_pair_reads_smaller_than_its_sum() {
        let l = ledger(&[10.0, 10.0]);
        assert!(l.holds_two(14.0e-4), "0.7 of the sum: pressed");
        assert!(!l.holds_two(12.5e-4), "one piece, a little larger in view");
        assert!(
            !l.holds_two(12.0e-4),
            "0.6 of the sum, but within one piece's ratio"
        );
    }

    #[test]
    fn a_cut_replaces_the_piece_nearest_its_target() {
        let mut l = ledger(&[36.8, 31.6, 12.8]);
        l.cut(37.3e-4, [18.7e-4, 18.6e-4]);
        let mut got: Vec<f64> = l
            .areas_m2
            .iter()
            .map(|a| (a * 1e5).round() / 10.0)
            .collect();
        got.sort_by(f64::total_cmp);
        assert_eq!(got, vec![12.8, 18.6, 18.7, 31.6]);
        assert_eq!(l.len(), 4);
    }

    #[test]
    fn an_empty_ledger_sees_no_pair() {
        let mut l = AreaLedger::default();
        assert!(l.is_empty());
        assert!(!l.holds_two(20.0e-4));
        // A cut with nothing in the ledger still records its two pieces.
        l.cut(20.0e-4, [10.0e-4, 10.0e-4]);
        assert_eq!(l.len(), 2);
        assert!(l.holds_two(20.0e-4), "the two halves lying together");
    }
}
