//! The blade over the pieces: where its edge lies in each piece's frame,
//! and one step's pass over the pieces.
//!
//! The pass applies the vertical cutting law of [`super::cutting`] and moves
//! each piece's blade relation on (clear, engaged, passing; see the parent
//! module's docs). It changes no body: what must happen to pieces (a split,
//! a roll, a slip, a stuck group freed) it records as an [`Action`], applied
//! after the pass, so every piece is judged as the step found it.

use std::collections::BTreeMap;

use rand_chacha::ChaCha8Rng;

use super::cutting::Engagement;
use super::displacement::{DisplaceContext, plan_displacement};
use super::geometry::{
    self, dot, extent_along, inverse_pose_point, line_chord, segment_polygon_distance,
};
use super::piece_state::{PieceState, Relation};
use super::stuck::StuckGroup;
use super::{Action, BoardWorld, NEAR_MARGIN_M, Piece, WorldConfig};
use crate::produce::PieceShape;
use robochop_shared::cell::BoardGeometry;

/// How long a piece slipping along a wall slides free of the blade's load, seconds.
const SLIP_WINDOW_S: f64 = 0.15;

/// Where the blade is, given each step by the arm model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BladeState {
    /// Centre of the cutting edge, board frame, metres (z = height above the board).
    pub edge_centre_board_m: [f64; 3],
    /// Direction of the blade's long axis in board xy, radians.
    pub yaw_rad: f64,
    /// Velocity of the edge centre, board frame, m/s.
    pub velocity_board_m_s: [f64; 3],
    /// Length of the cutting edge, metres.
    pub length_m: f64,
    /// Thickness of the blade, metres.
    pub thickness_m: f64,
}

impl BladeState {
    pub(super) fn is_valid(&self) -> bool {
        self.edge_centre_board_m
            .iter()
            .chain(self.velocity_board_m_s.iter())
            .all(|v| v.is_finite())
            && self.yaw_rad.is_finite()
            && self.length_m > 0.0
            && self.thickness_m > 0.0
            && self.length_m.is_finite()
            && self.thickness_m.is_finite()
    }
}

/// The blade's edge in a piece's local frame: the line `c_local + s dir`
/// (`s` in +-half the length) and the segment it spans.
struct BladeLine {
    c_local: [f64; 2],
    a_local: f64,
    dir: [f64; 2],
    nrm: [f64; 2],
    seg_a: [f64; 2],
    seg_b: [f64; 2],
}

impl BladeLine {
    /// The edge centred on board point `centre` at board yaw `yaw_rad`, seen
    /// from a piece at `pose`.
    fn in_frame_of(pose: [f64; 3], centre: [f64; 2], yaw_rad: f64, half_len: f64) -> BladeLine {
        let c_local = inverse_pose_point(pose, centre);
        let a_local = yaw_rad - pose[2];
        let dir = [a_local.cos(), a_local.sin()];
        let nrm = [-dir[1], dir[0]];
        let seg_a = [
            c_local[0] - half_len * dir[0],
            c_local[1] - half_len * dir[1],
        ];
        let seg_b = [
            c_local[0] + half_len * dir[0],
            c_local[1] + half_len * dir[1],
        ];
        BladeLine {
            c_local,
            a_local,
            dir,
            nrm,
            seg_a,
            seg_b,
        }
    }
}

/// The blade's chord through a piece: `[s0, s1]` along the blade line, and
/// the part of it the edge spans, if any.
#[derive(Clone, Copy)]
struct Chord {
    full: Option<(f64, f64)>,
    overlap: Option<(f64, f64)>,
}

impl BoardWorld {
    /// The vertical blade model and the blade-piece relations, piece by piece.
    /// Returns the produce's upward force on the blade and whether the edge is in flesh.
    pub(super) fn blade_pass(
        &mut self,
        b: &BladeState,
        dt_s: f64,
        actions: &mut Vec<Action>,
    ) -> (f64, bool) {
        let BoardWorld {
            pieces,
            states,
            rng,
            config,
            groups,
            geometry,
            time_s,
            ..
        } = self;
        let mut pass = BladePass {
            b,
            dt_s,
            z: b.edge_centre_board_m[2],
            vz: b.velocity_board_m_s[2],
            half_len: 0.5 * b.length_m,
            half_t: 0.5 * b.thickness_m,
            centre: [b.edge_centre_board_m[0], b.edge_centre_board_m[1]],
            n_board: [-b.yaw_rad.sin(), b.yaw_rad.cos()],
            config,
            groups,
            geometry,
            time_s: *time_s,
            rng,
            actions,
            fz: 0.0,
            in_produce: false,
        };
        for i in 0..pieces.len() {
            pass.piece(i, &pieces[i], &mut states[i]);
        }
        (pass.fz, pass.in_produce)
    }
}

/// One step's pass of the blade over the pieces: the blade, the parts of
/// the world the pass reads, and what it has summed and recorded so far.
struct BladePass<'w> {
    b: &'w BladeState,
    dt_s: f64,
    /// Height of the edge above the board, metres.
    z: f64,
    /// Vertical speed of the edge, m/s.
    vz: f64,
    half_len: f64,
    half_t: f64,
    /// Edge centre, board xy.
    centre: [f64; 2],
    /// Normal of the blade's plane, board xy.
    n_board: [f64; 2],
    config: &'w WorldConfig,
    groups: &'w BTreeMap<u32, StuckGroup>,
    geometry: &'w BoardGeometry,
    time_s: f64,
    rng: &'w mut ChaCha8Rng,
    actions: &'w mut Vec<Action>,
    /// Upward force of the produce on the blade so far, newtons.
    fz: f64,
    /// The edge is pressing into some piece's flesh.
    in_produce: bool,
}

impl BladePass<'_> {
    /// The blade against piece `i`: its relation moves on.
    fn piece(&mut self, i: usize, piece: &Piece, st: &mut PieceState) {
        if self.z >= st.height_m {
            // Above the whole piece: no contact of any kind.
            st.relation = Relation::Clear;
            st.want_blade_contact = false;
            return;
        }
        let line =
            BladeLine::in_frame_of(piece.pose_board, self.centre, self.b.yaw_rad, self.half_len);
        let near_c = geometry::closest_on_segment(st.centroid_local_m, line.seg_a, line.seg_b);
        let d_c = (near_c[0] - st.centroid_local_m[0]).hypot(near_c[1] - st.centroid_local_m[1]);
        if d_c > st.radius_m + self.half_t + NEAR_MARGIN_M {
            st.relation = Relation::Clear;
            st.want_blade_contact = false;
            return;
        }
        let full = line_chord(&st.footprint_local_m, line.c_local, line.dir);
        let half_len = self.half_len;
        let overlap = full.and_then(|(s0, s1)| {
            let (a, e) = (s0.max(-half_len), s1.min(half_len));
            (e - a > 1e-6).then_some((a, e))
        });
        let chord = Chord { full, overlap };
        let relation = core::mem::replace(&mut st.relation, Relation::Clear);
        st.relation = match relation {
            Relation::Engaged(e) => self.engaged(i, piece, st, &line, chord, e),
            Relation::Passing => self.passing(st, &line),
            Relation::Clear => match overlap {
                Some((sa, sb)) => self.over(piece, st, &line, chord, sa, sb),
                None => self.beside(piece, st, &line),
            },
        };
    }

    /// Whether the chord `[s0, s1]` lies within the edge (1 mm to spare).
    fn covers(&self, s0: f64, s1: f64) -> bool {
        s0 >= -self.half_len - 1e-3 && s1 <= self.half_len + 1e-3
    }

    /// Adds the produce's force `f` on the blade; `pins` when it also
    /// presses the piece onto the board (floor friction).
    fn feel(&mut self, st: &mut PieceState, f: f64, pins: bool) {
        self.fz += f;
        if pins {
            st.normal_load_n += f;
        }
        self.in_produce |= f > 0.0;
    }

    /// The blade is in the piece: the cut goes on, or the piece rolls or
    /// slips away, or splits once the edge reaches the board.
    fn engaged(
        &mut self,
        i: usize,
        piece: &Piece,
        st: &mut PieceState,
        line: &BladeLine,
        chord: Chord,
        mut e: Engagement,
    ) -> Relation {
        let config = self.config;
        let (z, cut, fm) = (self.z, &config.cutting, &config.failure_modes);
        st.want_blade_contact = false;
        if chord.overlap.is_none() || z > e.front_z_m {
            // Slid off the piece or lifted out of the kerf.
            return Relation::Passing;
        }
        let food = cut.food(piece.shape.food);
        let f = e.update(z, self.vz, food);
        // The piece may have slid under the blade: coverage is of the chord now.
        if let Some((s0, s1)) = chord.full {
            e.full_coverage = self.covers(s0, s1);
        }
        let pressing_hard = e.elastic_force_n(z) >= fm.roll_force_fraction * e.fracture_n;
        if let Some(d) = e.displacement
            && pressing_hard
        {
            self.actions.push(Action::Displace {
                index: i,
                displacement: d,
            });
            return Relation::Passing;
        }
        if let Some(d) = e.slip
            && pressing_hard
        {
            self.actions.push(Action::Slip {
                index: i,
                displacement: d,
            });
            e.slip = None;
            e.slip_time_s = Some(self.time_s);
        }
        // While it slides along the wall the blade does not pin it to the board.
        let sliding = e
            .slip_time_s
            .is_some_and(|t0| self.time_s - t0 < SLIP_WINDOW_S);
        self.feel(st, f, !sliding);
        if e.started() && z <= cut.through_tolerance_m && e.full_coverage {
            self.actions.push(Action::Split {
                index: i,
                point_local: line.c_local,
                angle_local: line.a_local,
            });
            Relation::Passing
        } else {
            Relation::Engaged(e)
        }
    }

    /// The blade is leaving a piece it cut, rolled or slipped: clear once it
    /// no longer overlaps it.
    fn passing(&mut self, st: &mut PieceState, line: &BladeLine) -> Relation {
        let (dist, _) = segment_polygon_distance(&st.footprint_local_m, line.seg_a, line.seg_b);
        st.want_blade_contact = false;
        if dist > self.half_t + 0.5e-3 {
            Relation::Clear
        } else {
            Relation::Passing
        }
    }

    /// A clear piece with the edge over `[sa, sb]` of it: coming down from
    /// above it engages (or frees a stuck group at its gap); from the side,
    /// or on a sliver, it pushes.
    #[allow(clippy::too_many_arguments)]
    fn over(
        &mut self,
        piece: &Piece,
        st: &mut PieceState,
        line: &BladeLine,
        chord: Chord,
        sa: f64,
        sb: f64,
    ) -> Relation {
        let (b, config) = (self.b, self.config);
        let (z, vz, cut) = (self.z, self.vz, &config.cutting);
        let top = chord_top_m(&piece.shape, line.c_local, line.dir, sa, sb);
        let pen = top - z;
        let v_perp = dot(
            [b.velocity_board_m_s[0], b.velocity_board_m_s[1]],
            self.n_board,
        )
        .abs();
        let v_down = (-vz).max(0.0);
        let from_above =
            pen <= cut.engage_depth_m + v_down * self.dt_s && v_perp <= v_down.max(0.01);
        let (lo, hi) = extent_along(&st.footprint_local_m, line.c_local, line.nrm);
        let sliver = hi.min(-lo) < cut.min_sliver_width_m;
        if pen <= 0.0 {
            // Over the piece but above its surface here.
            st.want_blade_contact = false;
            Relation::Clear
        } else if from_above
            && let Some(g) = piece.stuck_group
            && self
                .groups
                .get(&g)
                .is_some_and(|rec| rec.has_gap_at(line.c_local, line.a_local))
        {
            // Back into the gap of a stuck cut: that frees the pieces.
            self.actions.push(Action::Separate {
                group: g,
                exclude_touching: true,
            });
            st.want_blade_contact = false;
            Relation::Passing
        } else if !from_above || sliver {
            // Came in from the side, or only clips an edge: push it.
            st.want_blade_contact = true;
            Relation::Clear
        } else {
            st.want_blade_contact = false;
            let e = self.engage(piece, st, line, chord.full.unwrap_or((sa, sb)), top, lo, hi);
            Relation::Engaged(e)
        }
    }

    /// The edge comes down into a piece whose surface under it is at `top`:
    /// a new cut, with the roll or slip it may end in drawn now.
    #[allow(clippy::too_many_arguments)]
    fn engage(
        &mut self,
        piece: &Piece,
        st: &mut PieceState,
        line: &BladeLine,
        (s0, s1): (f64, f64),
        top: f64,
        lo: f64,
        hi: f64,
    ) -> Engagement {
        let config = self.config;
        let cut = &config.cutting;
        let food = cut.food(piece.shape.food);
        let (wlo, whi) = cut.width_factor_range;
        let width_factor = ((s1 - s0) / food.reference_width_m.max(1e-6)).clamp(wlo, whi);
        let full = self.covers(s0, s1);
        let mut e = Engagement::new(top, food, width_factor, full);
        let ctx = DisplaceContext {
            shape: &piece.shape,
            pose: piece.pose_board,
            footprint_local: &st.footprint_local_m,
            centroid_local: st.centroid_local_m,
            c_local: line.c_local,
            a_local: line.a_local,
            lo,
            hi,
            half_t: self.half_t,
            n_board: self.n_board,
            geometry: self.geometry,
        };
        (e.displacement, e.slip) = plan_displacement(&ctx, &config.failure_modes, self.rng);
        let f = e.update(self.z, self.vz, food);
        self.feel(st, f, true);
        e
    }

    /// A clear piece the edge does not span: the blade takes part in its
    /// contacts when it is beside it and below the top of its side.
    fn beside(&mut self, piece: &Piece, st: &mut PieceState, line: &BladeLine) -> Relation {
        let (dist, closest) =
            segment_polygon_distance(&st.footprint_local_m, line.seg_a, line.seg_b);
        let h = local_height_m(&piece.shape, closest, st.centroid_local_m).unwrap_or(st.height_m);
        st.want_blade_contact = dist <= self.half_t + NEAR_MARGIN_M && self.z < h;
        Relation::Clear
    }
}

/// Highest surface point of a piece along the blade chord `[sa, sb]` of the
/// local line `c + s dir`.
fn chord_top_m(shape: &PieceShape, c: [f64; 2], dir: [f64; 2], sa: f64, sb: f64) -> f64 {
    const N: usize = 13;
    let inset = 1e-5;
    let (a, e) = (sa + inset, sb - inset);
    (0..N)
        .filter_map(|k| {
            let s = if e > a {
                a + (e - a) * k as f64 / (N - 1) as f64
            } else {
                0.5 * (sa + sb)
            };
            shape.top_height_m([c[0] + s * dir[0], c[1] + s * dir[1]])
        })
        .fold(0.0, f64::max)
}

/// Surface height of a piece just inside its footprint at `boundary`
/// (1 mm towards the centroid): the height of its side there.
fn local_height_m(shape: &PieceShape, boundary: [f64; 2], centroid: [f64; 2]) -> Option<f64> {
    let (dx, dy) = (centroid[0] - boundary[0], centroid[1] - boundary[1]);
    let d = dx.hypot(dy);
    let t = if d > 1e-9 { (1e-3 / d).min(1.0) } else { 0.0 };
    shape.top_height_m([boundary[0] + t * dx, boundary[1] + t * dy])
}
