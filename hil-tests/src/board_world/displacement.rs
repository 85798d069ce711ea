//! Displacement of a piece by the blade instead of a cut: a round piece (or
//! a long one cut lengthwise) rolling out from under the blade, or a piece
//! against a wall slipping along it. Whether it happens is drawn from the
//! world's generator when the blade first presses on the piece; it happens
//! once the blade presses hard enough.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::Vector;

use super::cutting::Displacement;
use super::failure_modes::FailureModes;
use super::friction::slide_speed_m_s;
use super::geometry::{dot, rotate, transform_polygon};
use super::{BladeContact, BoardWorld, CutEvent};
use crate::produce::PieceShape;
use robochop_shared::cell::BoardGeometry;

impl BoardWorld {
    /// Roll a piece out from under the blade (`rolled`), or slip it along a
    /// wall: set it sliding so that floor friction stops it after the distance.
    pub(super) fn displace(
        &mut self,
        index: usize,
        d: Displacement,
        rolled: bool,
        out: &mut BladeContact,
    ) {
        let Some(piece) = self.pieces.get(index) else {
            return;
        };
        let mu = self.config.friction_mu_for(piece.shape.food);
        let v = slide_speed_m_s(mu, self.config.gravity_m_s2, d.distance_m);
        let id = piece.id;
        if let Some(body) = self.physics.bodies.get_mut(self.states[index].body) {
            body.set_linvel(
                Vector::new((d.dir_board[0] * v) as f32, (d.dir_board[1] * v) as f32),
                true,
            );
            body.set_angvel(0.0, true);
        }
        if rolled {
            out.cuts.push(CutEvent {
                parent: id,
                children: [id, id],
                stuck: false,
                rolled: true,
            });
        } else {
            out.slipped.push(id);
        }
    }
}

/// What `plan_displacement` needs to know about the piece under the blade.
pub(super) struct DisplaceContext<'a> {
    pub(super) shape: &'a PieceShape,
    pub(super) pose: [f64; 3],
    pub(super) footprint_local: &'a [[f64; 2]],
    pub(super) centroid_local: [f64; 2],
    pub(super) c_local: [f64; 2],
    pub(super) a_local: f64,
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) half_t: f64,
    pub(super) n_board: [f64; 2],
    pub(super) geometry: &'a BoardGeometry,
}

/// Decide, when the blade first presses on a piece, whether it will roll
/// out from under the blade or slip along a wall instead of being cut.
pub(super) fn plan_displacement(
    ctx: &DisplaceContext<'_>,
    fm: &FailureModes,
    rng: &mut ChaCha8Rng,
) -> (Option<Displacement>, Option<Displacement>) {
    let nrm = [-ctx.a_local.sin(), ctx.a_local.cos()];
    let cen_d = dot(
        [
            ctx.centroid_local[0] - ctx.c_local[0],
            ctx.centroid_local[1] - ctx.c_local[1],
        ],
        nrm,
    );
    let half_w = (0.5 * (ctx.hi - ctx.lo)).max(1e-6);
    // The piece goes towards its bulk, away from where the blade presses its flank.
    let side = |rng: &mut ChaCha8Rng| {
        if cen_d.abs() > 1e-4 {
            cen_d.signum()
        } else if rng.random_bool(0.5) {
            1.0
        } else {
            -1.0
        }
    };
    let p_roll = fm.roll_probability(ctx.shape, ctx.a_local, cen_d.abs() / half_w);
    if p_roll > 0.0 && rng.random::<f64>() < p_roll {
        let s = side(rng);
        let (dlo, dhi) = fm.roll_distance_m;
        let extra = if dhi > dlo {
            rng.random_range(dlo..dhi)
        } else {
            dlo
        };
        let dir_board = rotate(ctx.pose[2], [nrm[0] * s, nrm[1] * s]);
        // A roll always clears the blade: it lands on the board beside the piece.
        let clearance = if s > 0.0 { -ctx.lo } else { ctx.hi } + ctx.half_t + 0.002;
        return (
            Some(Displacement {
                dir_board,
                distance_m: extra.max(clearance),
            }),
            None,
        );
    }
    if !fm.wall_effects || fm.wall_slip_probability <= 0.0 {
        return (None, None);
    }
    let fp = transform_polygon(ctx.footprint_local, ctx.pose);
    let [hx, hy] = ctx.geometry.half_extents_m();
    let d = fm.wall_distance_m;
    let near_x = fp.iter().any(|p| p[0].abs() > hx - d);
    let near_y = fp.iter().any(|p| p[1].abs() > hy - d);
    // The wedge pushes the piece across the blade; against a wall it can
    // only go along the wall, so it slips when that is across the blade.
    let tangent = if near_x && ctx.n_board[1].abs() >= core::f64::consts::FRAC_1_SQRT_2 {
        [0.0, 1.0]
    } else if near_y && ctx.n_board[0].abs() >= core::f64::consts::FRAC_1_SQRT_2 {
        [1.0, 0.0]
    } else {
        return (None, None);
    };
    if rng.random::<f64>() >= fm.wall_slip_probability {
        return (None, None);
    }
    let s = side(rng);
    let tn = dot(tangent, ctx.n_board);
    let sign = tn.signum() * s;
    let dir_board = [tangent[0] * sign, tangent[1] * sign];
    let (dlo, dhi) = fm.wall_slip_distance_m;
    let distance_m = if dhi > dlo {
        rng.random_range(dlo..dhi)
    } else {
        dlo
    };
    (
        None,
        Some(Displacement {
            dir_board,
            distance_m,
        }),
    )
}
