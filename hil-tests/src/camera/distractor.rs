//! Things on the board that are not produce of ours: the round fruit a
//! colour-led detector takes for an apple or a carrot (oranges, limes,
//! tomatoes, guavas). They are drawn and cast shadows like produce, but
//! they are never an instance: their pixels read 0 in the instance image,
//! so a data set that shows them teaches the detector what *not* to find.

use rand::Rng;
use robochop_shared::cell::BoardGeometry;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use super::RenderPiece;
use crate::produce::{PieceShape, WholeShape};

/// Which fruit a distractor is; each has its own skin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistractorKind {
    /// Orange: dimpled, orange, a little gloss.
    Orange,
    /// Lime: dimpled, green, glossy.
    Lime,
    /// Tomato: smooth, red, very glossy, a green calyx on top.
    Tomato,
    /// Guava: matt yellow-green with darker speckles.
    Guava,
}

impl DistractorKind {
    /// Every kind, in a fixed order.
    pub const ALL: [DistractorKind; 4] = [
        DistractorKind::Orange,
        DistractorKind::Lime,
        DistractorKind::Tomato,
        DistractorKind::Guava,
    ];

    /// The kind's range of diameters, metres (supermarket sizes).
    pub fn diameter_range_m(self) -> (f64, f64) {
        match self {
            DistractorKind::Orange => (0.065, 0.085),
            DistractorKind::Lime => (0.045, 0.060),
            DistractorKind::Tomato => (0.050, 0.080),
            DistractorKind::Guava => (0.050, 0.075),
        }
    }
}

/// One distractor: a round fruit resting on the board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distractor {
    /// Which fruit.
    pub kind: DistractorKind,
    /// Radius, metres.
    pub radius_m: f64,
    /// Centre of its footprint on the board: [x_m, y_m].
    pub board_xy_m: [f64; 2],
    /// Seeds its skin's texture.
    pub seed: u32,
}

impl Distractor {
    /// The solid the renderer casts rays against: a sphere resting on the
    /// board. (The food class of the shape is only the solid's container; the
    /// renderer gives a distractor its own skin and no instance.)
    pub(crate) fn solid(&self) -> RenderPiece {
        RenderPiece {
            id: self.seed,
            shape: PieceShape::whole(
                FoodClass::Apple,
                WholeShape::Sphere {
                    radius_m: self.radius_m,
                },
            ),
            pose_board: [self.board_xy_m[0], self.board_xy_m[1], 0.0],
        }
    }

    /// Up to `max_count` distractors drawn from `rng`, each inside the board's
    /// walls and clear of every piece and of each other by `gap_m`. A
    /// distractor that finds no free spot in a few tries is left out, so a
    /// crowded board gets fewer.
    pub fn scatter(
        rng: &mut impl Rng,
        geometry: &BoardGeometry,
        pieces: &[RenderPiece],
        max_count: usize,
        gap_m: f64,
    ) -> Vec<Distractor> {
        const TRIES: usize = 20;
        let count = rng.random_range(0..=max_count);
        let [hx, hy] = geometry.half_extents_m();
        // Each piece as a circle about its pose that holds all of it.
        let mut taken: Vec<([f64; 2], f64)> = pieces
            .iter()
            .map(|p| {
                let reach = p.shape.whole.half_length_m() + p.shape.whole.max_radius_m();
                ([p.pose_board[0], p.pose_board[1]], reach)
            })
            .collect();
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            let kind = DistractorKind::ALL[rng.random_range(0..DistractorKind::ALL.len())];
            let (d0, d1) = kind.diameter_range_m();
            let radius_m = 0.5 * rng.random_range(d0..=d1);
            let seed: u32 = rng.random();
            let (mx, my) = (hx - radius_m, hy - radius_m);
            if mx <= 0.0 || my <= 0.0 {
                continue;
            }
            for _ in 0..TRIES {
                let xy = [rng.random_range(-mx..=mx), rng.random_range(-my..=my)];
                let clear = taken
                    .iter()
                    .all(|(c, r)| (xy[0] - c[0]).hypot(xy[1] - c[1]) >= r + radius_m + gap_m);
                if clear {
                    taken.push((xy, radius_m));
                    out.push(Distractor {
                        kind,
                        radius_m,
                        board_xy_m: xy,
                        seed,
                    });
                    break;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn scattered_distractors_stay_on_the_board_and_clear_of_pieces() {
        let geometry = BoardGeometry::default();
        let [hx, hy] = geometry.half_extents_m();
        let apple = RenderPiece {
            id: 1,
            shape: PieceShape::whole(FoodClass::Apple, WholeShape::Sphere { radius_m: 0.04 }),
            pose_board: [0.0, 0.0, 0.0],
        };
        let mut placed = 0;
        for seed in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let ds =
                Distractor::scatter(&mut rng, &geometry, std::slice::from_ref(&apple), 3, 0.01);
            assert!(ds.len() <= 3);
            placed += ds.len();
            for (i, d) in ds.iter().enumerate() {
                let [x, y] = d.board_xy_m;
                assert!(
                    x.abs() + d.radius_m <= hx && y.abs() + d.radius_m <= hy,
                    "{d:?}"
                );
                assert!(
                    x.hypot(y) >= 0.04 + d.radius_m + 0.01,
                    "{d:?} meets the apple"
                );
                for e in &ds[..i] {
                    let gap = (x - e.board_xy_m[0]).hypot(y - e.board_xy_m[1]);
                    assert!(gap >= d.radius_m + e.radius_m + 0.01, "{d:?} meets {e:?}");
                }
            }
        }
        // Up to three each, at random: about 1.5 on average over 50 boards.
        assert!((40..=110).contains(&placed), "{placed} placed");
    }
}
