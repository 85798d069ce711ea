//! Push planning: moving a neighbour out of the blade's footprint, or the
//! target itself away from a wall, with requests the push skill
//! ([`crate::skills::push`]) executes.
//!
//! The push skill lowers the blade with its edge across the push direction
//! at `target_board_m` and slides the edge's centre to `push_to_board_m`;
//! the object moves once the blade face touches it. So a push plan places
//! the blade's start beside the pushed object, on the side it is pushed
//! from, [`LoopConfig::push_standoff_m`] from its outline (half the gap
//! when the gap to the target or the wall is narrower, e.g. between two
//! halves of the last cut), and the travel is that standoff, half the
//! blade's thickness and the distance the object must move.
//!
//! - Neighbour pushes go from the target's centroid towards the
//!   neighbour's. The distance is the smallest shift along that direction
//!   after which the neighbour's convex hull is separated from the
//!   footprint by [`LoopConfig::push_clearance_m`] on some separating
//!   axis (the edge normals of both; a hull clears whatever it contains,
//!   so this is conservative for non-convex outlines).
//! - Walls: the pushed outline's predicted place and the blade's ends at
//!   the start and the end of the push must all stay
//!   [`LoopConfig::wall_clearance_m`] inside the walls. When the direct
//!   direction fails that, directions turned by
//!   [`LoopConfig::push_direction_step_deg`] either way are tried, up to
//!   [`LoopConfig::push_max_deviation_deg`] (the neighbour still moves away
//!   from the target), nearest the direct one first. When none fits, the
//!   direct push is shortened so the outline stays inside, and the plan
//!   says it does not clear ([`PushPlan::clears`]); the loop re-observes and
//!   gives up after [`LoopConfig::max_clear_rounds`].
//! - A target whose footprint would reach over a wall is pushed straight
//!   away from it by the footprint's overshoot, or turned up to 45 deg,
//!   preferring a direction where it passes clear of every other piece on
//!   its way, then one where it lands clear ([`plan_wall_push`]). A target
//!   shoves whatever lies in its path: when no direction passes clear, the
//!   pieces in the straight push's path (the other half of its last cut,
//!   most often) are pushed on ahead of it first, along the same direction
//!   ([`plan_wall_pushes`], [`plan_room_pushes`]); pressed together, two
//!   pieces read as one. Pieces known glued to the target move with it.
//! - The blade should go down where its edge lands clear of every piece
//!   but the pushed one and the one it is pushed from
//!   ([`LANDING_MARGIN_M`] each side): lowered onto a piece it stops on
//!   it, or slips off its round side and can wedge between pieces,
//!   holding the arm at a high force. Of the directions that keep off the
//!   walls, one whose blade lands clear is taken first, then one whose
//!   piece lands clear of the others. (Refusing every push whose blade
//!   would land on a piece left paths blocked: multi-object 456 -> 452 of
//!   500 on five fresh seeds.)
//! - A neighbour with no room to be pushed clear (against a wall) stays,
//!   and the target is pushed away from it instead, by the least shift
//!   that takes the footprint clear of it ([`plan_target_away_push`]),
//!   with the wall push's rules for where it lands.

use robochop_shared::cell::BoardGeometry;
use robochop_shared::messages::{Detections, SkillRequest};
use serde::{Deserialize, Serialize};

use super::collision::BladeFootprint;
use super::geometry::{
    EPS_M, add_scaled, centroid_xy, convex_hull, dot, edge_normals, object_polygon,
    oriented_rectangle, polygons_intersect, project, sub, unit,
};
use super::loop_config::LoopConfig;

/// Why an object is pushed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PushReason {
    /// A neighbour lies in the blade's footprint.
    Neighbour,
    /// The footprint at the target reaches over a wall.
    Wall,
    /// A neighbour with no room to move lies in the footprint: the target
    /// moves away from it instead.
    AwayFromNeighbour,
    /// A piece lies where the target's wall push would shove it: it is
    /// pushed on ahead first ([`plan_room_pushes`]).
    MakeRoom,
}

impl PushReason {
    /// Whether the target itself is pushed (it moves to the plan's
    /// predicted centroid).
    pub fn moves_target(self) -> bool {
        matches!(self, PushReason::Wall | PushReason::AwayFromNeighbour)
    }
}

/// One planned push, board frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PushPlan {
    /// Why.
    pub reason: PushReason,
    /// Index of the pushed object in the detections planned on.
    pub pushed_index: usize,
    /// The pushed object's centroid before the push, m.
    pub object_centroid_board_m: [f64; 2],
    /// Direction of the push, rad.
    pub direction_rad: f64,
    /// Turn from the direct direction chosen to stay off the walls, rad.
    pub deviation_rad: f64,
    /// Where the blade's edge centre goes down, m.
    pub start_board_m: [f64; 2],
    /// Where it ends, m.
    pub end_board_m: [f64; 2],
    /// Gap between the blade and the object's outline at the start, m.
    pub standoff_m: f64,
    /// How far the object should move, m.
    pub object_shift_m: f64,
    /// True when that move clears the footprint (or the wall) with every
    /// wall clearance kept; false for a shortened best effort.
    pub clears: bool,
}

impl PushPlan {
    /// The push as a skill request.
    pub fn request(&self, id: u64, force_n: f64) -> SkillRequest {
        SkillRequest::push(id, self.start_board_m, self.end_board_m, force_n)
    }

    /// Where the object's centroid should be after the push, m.
    pub fn predicted_centroid_board_m(&self) -> [f64; 2] {
        add_scaled(
            self.object_centroid_board_m,
            unit(self.direction_rad),
            self.object_shift_m,
        )
    }

    /// The blade's edge at the start and at the end of the push (each a
    /// segment across the push direction), m, for drawing.
    pub fn blade_edges_board_m(&self, blade_length_m: f64) -> [[[f64; 2]; 2]; 2] {
        let across = unit(self.direction_rad + std::f64::consts::FRAC_PI_2);
        let h = blade_length_m / 2.0;
        [self.start_board_m, self.end_board_m]
            .map(|c| [add_scaled(c, across, -h), add_scaled(c, across, h)])
    }
}

/// The smallest shift of `moving` (convex) along the unit `direction` after
/// which it is separated from `fixed` (convex) by at least `margin_m` on one
/// of their edge normals; zero when it already is. `None` when no shift
/// along `direction` separates them.
pub fn clearance_shift_m(
    moving: &[[f64; 2]],
    fixed: &[[f64; 2]],
    direction: [f64; 2],
    margin_m: f64,
) -> Option<f64> {
    if separated(moving, fixed, margin_m) {
        return Some(0.0);
    }
    let mut axes = edge_normals(moving);
    axes.extend(edge_normals(fixed));
    let mut best: Option<f64> = None;
    for axis in axes {
        let (mlo, mhi) = project(moving, axis);
        let (flo, fhi) = project(fixed, axis);
        let k = dot(direction, axis);
        let s = if k > EPS_M {
            (fhi + margin_m - mlo) / k
        } else if k < -EPS_M {
            (flo - margin_m - mhi) / k
        } else {
            continue;
        };
        best = Some(best.map_or(s, |b: f64| b.min(s)));
    }
    best
}

/// Whether the convex `a` and `b` are at least `margin_m` apart on one of
/// their edge normals (separating axes).
fn separated(a: &[[f64; 2]], b: &[[f64; 2]], margin_m: f64) -> bool {
    edge_normals(a)
        .into_iter()
        .chain(edge_normals(b))
        .any(|axis| {
            let (alo, ahi) = project(a, axis);
            let (blo, bhi) = project(b, axis);
            alo >= bhi + margin_m || ahi <= blo - margin_m
        })
}

/// Whether `hull` moved by `shift` along `d` stays `margin_m` away from every
/// object but those in `except`: a push that shoves one piece against
/// another makes the camera see one piece where there are two.
fn lands_clear(
    detections: &Detections,
    hull: &[[f64; 2]],
    d: [f64; 2],
    shift: f64,
    except: &[usize],
    margin_m: f64,
) -> bool {
    let moved: Vec<[f64; 2]> = hull.iter().map(|p| add_scaled(*p, d, shift)).collect();
    detections
        .objects()
        .iter()
        .enumerate()
        .filter(|(i, _)| !except.contains(i))
        .all(|(_, o)| separated(&moved, &convex_hull(&object_polygon(o)), margin_m))
}

/// The turns from a push's direct direction tried, rad: none, then
/// [`LoopConfig::push_direction_step_deg`] either way, up to `max_rad`,
/// nearest the direct one first.
fn turns_up_to(config: &LoopConfig, max_rad: f64) -> Vec<f64> {
    let step = config.push_direction_step_deg.to_radians().max(1e-3);
    let mut turns = vec![0.0];
    let mut k = 1.0;
    while k * step <= max_rad + 1e-12 {
        turns.extend([k * step, -k * step]);
        k += 1.0;
    }
    turns
}

/// Inner half extents of the board less the wall clearance, m.
fn limits(board: &BoardGeometry, config: &LoopConfig) -> [f64; 2] {
    let h = board.half_extents_m();
    [
        h[0] - config.wall_clearance_m,
        h[1] - config.wall_clearance_m,
    ]
}

fn inside(p: [f64; 2], lim: [f64; 2]) -> bool {
    p[0].abs() <= lim[0] && p[1].abs() <= lim[1]
}

/// The largest shift along `direction` that keeps every point of `poly`
/// inside `lim` (0 when one is already outside).
fn max_shift_inside(poly: &[[f64; 2]], direction: [f64; 2], lim: [f64; 2]) -> f64 {
    let mut s_max = f64::INFINITY;
    for p in poly {
        for a in 0..2 {
            let d = direction[a];
            if d > EPS_M {
                s_max = s_max.min((lim[a] - p[a]) / d);
            } else if d < -EPS_M {
                s_max = s_max.min((-lim[a] - p[a]) / d);
            }
        }
    }
    s_max.max(0.0)
}

/// The blade's end points with its edge centred at `c`, across `direction`.
fn blade_ends(c: [f64; 2], direction: [f64; 2], blade_length_m: f64) -> [[f64; 2]; 2] {
    let across = [-direction[1], direction[0]];
    let h = blade_length_m / 2.0;
    [add_scaled(c, across, -h), add_scaled(c, across, h)]
}

/// Room left on each side of the blade's edge, m, when it is lowered to
/// start a push: vision's outlines are good to a few millimetres.
pub const LANDING_MARGIN_M: f64 = 0.003;

/// Whether the blade, lowered with its edge centred at `start` across
/// `direction`, comes down clear of every piece but those in `except`
/// (by [`LANDING_MARGIN_M`]). A blade lowered onto a piece stops on it, or
/// slips off its round side and can wedge between pieces, where the arm
/// is held at a high force.
fn blade_lands_clear(
    detections: &Detections,
    start: [f64; 2],
    direction: [f64; 2],
    except: &[usize],
    config: &LoopConfig,
) -> bool {
    let along_rad = direction[1].atan2(direction[0]) + std::f64::consts::FRAC_PI_2;
    let strip = oriented_rectangle(
        start,
        along_rad,
        config.blade_length_m / 2.0,
        config.blade_thickness_m / 2.0 + LANDING_MARGIN_M,
    );
    detections
        .objects()
        .iter()
        .enumerate()
        .filter(|(i, _)| !except.contains(i))
        .all(|(_, o)| !polygons_intersect(&strip, &convex_hull(&object_polygon(o))))
}

/// Where to lower the blade to push `pushed` (its hull and centroid) along
/// `direction` when the space behind it starts at projection `behind`
/// (the target's or the wall's extent along `direction`): the standoff and
/// the start point, on the line through the centroid.
fn start_point(
    pushed_hull: &[[f64; 2]],
    pushed_centroid: [f64; 2],
    direction: [f64; 2],
    behind: f64,
    config: &LoopConfig,
) -> (f64, [f64; 2]) {
    let (lo, _) = project(pushed_hull, direction);
    let gap = lo - behind;
    let standoff = if gap >= 2.0 * config.push_standoff_m {
        config.push_standoff_m
    } else {
        (gap / 2.0).max(0.0)
    };
    let start = add_scaled(
        pushed_centroid,
        direction,
        lo - standoff - dot(pushed_centroid, direction),
    );
    (standoff, start)
}

/// Plans the push of neighbour `neighbour_index` out of `footprint`, from
/// the centroid of target `target_index` towards the neighbour's (see the
/// module documentation for distance and walls).
pub fn plan_neighbour_push(
    detections: &Detections,
    target_index: usize,
    neighbour_index: usize,
    footprint: &BladeFootprint,
    board: &BoardGeometry,
    config: &LoopConfig,
) -> Option<PushPlan> {
    let objects = detections.objects();
    let target = objects.get(target_index)?;
    let neighbour = objects.get(neighbour_index)?;
    let t_c = centroid_xy(target);
    let n_c = centroid_xy(neighbour);
    let t_hull = convex_hull(&object_polygon(target));
    let n_hull = convex_hull(&object_polygon(neighbour));
    let to_neighbour = sub(n_c, t_c);
    let direct_rad = if to_neighbour[0].hypot(to_neighbour[1]) > EPS_M {
        to_neighbour[1].atan2(to_neighbour[0])
    } else {
        // Centroids on top of each other: push across the blade.
        footprint.angle_rad + std::f64::consts::FRAC_PI_2
    };
    let lim = limits(board, config);
    let deviations = turns_up_to(config, config.push_max_deviation_deg.to_radians());
    let plan_along = |dev: f64, shift: f64| {
        let direction_rad = direct_rad + dev;
        let d = unit(direction_rad);
        let (_, t_hi) = project(&t_hull, d);
        let (standoff_m, start) = start_point(&n_hull, n_c, d, t_hi, config);
        let travel = standoff_m + config.blade_thickness_m / 2.0 + shift;
        PushPlan {
            reason: PushReason::Neighbour,
            pushed_index: neighbour_index,
            object_centroid_board_m: n_c,
            direction_rad,
            deviation_rad: dev,
            start_board_m: start,
            end_board_m: add_scaled(start, d, travel),
            standoff_m,
            object_shift_m: shift,
            clears: true,
        }
    };
    // Nearest the direct direction first: a direction that keeps off the
    // walls and lands clear of the other pieces, else one that only keeps
    // off the walls.
    // The blade goes down between these two: the line it lands on lies
    // past the target's far side along the push, so the target's outline
    // meets it only within the landing margin of a narrow gap.
    let pair = [target_index, neighbour_index];
    // Of the directions that keep off the walls, nearest the direct one
    // first: the best by (the blade lands clear, the piece lands clear).
    let mut best: Option<((bool, bool), PushPlan)> = None;
    for dev in deviations {
        let d = unit(direct_rad + dev);
        let Some(shift) = clearance_shift_m(
            &n_hull,
            &footprint.corners_board_m,
            d,
            config.push_clearance_m,
        ) else {
            continue;
        };
        let plan = plan_along(dev, shift);
        let outline_inside = n_hull.iter().all(|p| inside(add_scaled(*p, d, shift), lim));
        let blade_inside = [plan.start_board_m, plan.end_board_m]
            .iter()
            .flat_map(|c| blade_ends(*c, d, config.blade_length_m))
            .all(|p| inside(p, lim));
        if !(outline_inside && blade_inside) {
            continue;
        }
        let rank = (
            blade_lands_clear(detections, plan.start_board_m, d, &pair, config),
            lands_clear(
                detections,
                &n_hull,
                d,
                shift,
                &pair,
                config.push_clearance_m,
            ),
        );
        if rank == (true, true) {
            return Some(plan);
        }
        if best.as_ref().is_none_or(|(r, _)| rank > *r) {
            best = Some((rank, plan));
        }
    }
    if let Some((_, plan)) = best {
        return Some(plan);
    }
    // Best effort: the direct direction, shortened to stay inside.
    let d = unit(direct_rad);
    let needed = clearance_shift_m(
        &n_hull,
        &footprint.corners_board_m,
        d,
        config.push_clearance_m,
    )
    .unwrap_or(0.0);
    let shift = needed.min(max_shift_inside(&n_hull, d, lim));
    Some(PushPlan {
        clears: false,
        ..plan_along(0.0, shift)
    })
}

/// A push planned to move its piece less than this, m, is not run: a best
/// effort with no room left at all moves nothing, and repeating it finds
/// the same. (A push that clears moves its piece at least
/// [`LoopConfig::push_clearance_m`], 1 cm by default; a shorter best effort
/// can still make room for the next round.)
pub const MIN_PUSH_SHIFT_M: f64 = 0.002;

/// Shifts of the target tried when it is pushed away from a neighbour, m:
/// the least that takes the footprint clear is used.
pub const AWAY_SHIFTS_M: [f64; 6] = [0.01, 0.015, 0.02, 0.03, 0.04, 0.05];

/// Plans the push of the target `target_index` straight away from the
/// neighbour `neighbour_index` (centroid to centroid) by the least of
/// [`AWAY_SHIFTS_M`] after which `footprint`, moved with the target, no
/// longer meets the neighbour's outline, landing as [`plan_wall_push`]
/// lands a target (clear of the others, inside the walls). `None` when no
/// such shift lands clear.
pub fn plan_target_away_push(
    detections: &Detections,
    target_index: usize,
    neighbour_index: usize,
    footprint: &BladeFootprint,
    board: &BoardGeometry,
    config: &LoopConfig,
) -> Option<PushPlan> {
    let objects = detections.objects();
    let away = sub(
        centroid_xy(objects.get(target_index)?),
        centroid_xy(objects.get(neighbour_index)?),
    );
    let length = away[0].hypot(away[1]);
    if length <= EPS_M {
        return None;
    }
    let away = [away[0] / length, away[1] / length];
    let neighbour = convex_hull(&object_polygon(objects.get(neighbour_index)?));
    AWAY_SHIFTS_M.iter().find_map(|&shift| {
        let moved: Vec<[f64; 2]> = footprint
            .corners_board_m
            .iter()
            .map(|&c| add_scaled(c, away, shift))
            .collect();
        if polygons_intersect(&moved, &neighbour) {
            return None;
        }
        let plan = plan_wall_push(
            detections,
            target_index,
            footprint,
            [away[0] * shift, away[1] * shift],
            board,
            config,
        )?;
        plan.clears.then_some(PushPlan {
            reason: PushReason::AwayFromNeighbour,
            ..plan
        })
    })
}

/// Plans the push of the target `target_index` by `shift_board_m` (from
/// [`super::collision::wall_check`]) so its footprint keeps off the walls,
/// plus up to [`LoopConfig::push_clearance_m`] more where the far side
/// leaves room. Straight off the wall, or turned up to 45 deg (pushed
/// further, so the part away from the wall is the same) when straight would
/// shove the target against another piece: first a direction whose target
/// passes clear of every other piece on its way ([`sweeps_clear`]), then
/// one where it only lands clear; each first with its blade landing clear.
pub fn plan_wall_push(
    detections: &Detections,
    target_index: usize,
    footprint: &BladeFootprint,
    shift_board_m: [f64; 2],
    board: &BoardGeometry,
    config: &LoopConfig,
) -> Option<PushPlan> {
    let w = WallPush::new(
        detections,
        target_index,
        &[],
        footprint,
        shift_board_m,
        board,
        config,
    )?;
    Some(w.plan(w.best_deviation()))
}

/// The wall push of [`plan_wall_push`], and before it the pushes that make
/// room for it ([`plan_room_pushes`]) when no direction passes clear and
/// the straight one can be cleared so; else that push alone. Empty when no
/// push is needed. The pieces in `glued` (known glued to the target) move
/// with it, and are in nobody's way.
pub fn plan_wall_pushes(
    detections: &Detections,
    target_index: usize,
    glued: &[usize],
    footprint: &BladeFootprint,
    shift_board_m: [f64; 2],
    board: &BoardGeometry,
    config: &LoopConfig,
) -> Vec<PushPlan> {
    let Some(w) = WallPush::new(
        detections,
        target_index,
        glued,
        footprint,
        shift_board_m,
        board,
        config,
    ) else {
        return Vec::new();
    };
    let best = w.plan(w.best_deviation());
    if sweeps_clear(detections, &best, &w.moving, config) {
        return vec![best];
    }
    let straight = w.plan(0.0);
    match plan_room_pushes(detections, &straight, &w.moving, board, config) {
        Some(mut pushes) if !pushes.is_empty() => {
            pushes.push(straight);
            pushes
        }
        _ => vec![best],
    }
}

/// The outline `plan`'s piece sweeps from where it lies to where the push
/// should leave it (the convex hull of both).
fn swept_outline(detections: &Detections, plan: &PushPlan) -> Option<Vec<[f64; 2]>> {
    let hull = convex_hull(&object_polygon(
        detections.objects().get(plan.pushed_index)?,
    ));
    let d = unit(plan.direction_rad);
    let landed: Vec<[f64; 2]> = hull
        .iter()
        .map(|p| add_scaled(*p, d, plan.object_shift_m))
        .collect();
    Some(convex_hull(&[hull, landed].concat()))
}

/// The pieces but those in `moving` (the pushed piece and those that move
/// with it) within [`LoopConfig::push_clearance_m`] of what `plan`'s piece
/// sweeps on its way: it shoves each of them along.
fn in_the_sweep(
    detections: &Detections,
    plan: &PushPlan,
    moving: &[usize],
    config: &LoopConfig,
) -> Vec<usize> {
    let Some(swept) = swept_outline(detections, plan) else {
        return Vec::new();
    };
    detections
        .objects()
        .iter()
        .enumerate()
        .filter(|&(i, o)| {
            i != plan.pushed_index
                && !moving.contains(&i)
                && !separated(
                    &swept,
                    &convex_hull(&object_polygon(o)),
                    config.push_clearance_m,
                )
        })
        .map(|(i, _)| i)
        .collect()
}

/// Whether `plan`'s piece passes clear of every other piece but those in
/// `moving` on its way.
pub fn sweeps_clear(
    detections: &Detections,
    plan: &PushPlan,
    moving: &[usize],
    config: &LoopConfig,
) -> bool {
    in_the_sweep(detections, plan, moving, config).is_empty()
}

/// A target pushed off a wall: what every direction tried shares.
struct WallPush<'a> {
    detections: &'a Detections,
    target_index: usize,
    footprint: &'a BladeFootprint,
    config: &'a LoopConfig,
    /// How far the footprint reaches over the wall, m, and the unit
    /// direction straight away from it.
    needed_m: f64,
    away: [f64; 2],
    /// The board's inner half extents, and those less the wall clearance.
    half_extents_m: [f64; 2],
    lim: [f64; 2],
    centroid: [f64; 2],
    hull: Vec<[f64; 2]>,
    /// The target and the pieces that move with it.
    moving: Vec<usize>,
}

impl<'a> WallPush<'a> {
    /// The push of `target_index` off the wall; the pieces in `glued`
    /// move with it.
    fn new(
        detections: &'a Detections,
        target_index: usize,
        glued: &[usize],
        footprint: &'a BladeFootprint,
        shift_board_m: [f64; 2],
        board: &BoardGeometry,
        config: &'a LoopConfig,
    ) -> Option<Self> {
        let target = detections.objects().get(target_index)?;
        let needed_m = shift_board_m[0].hypot(shift_board_m[1]);
        if needed_m <= EPS_M {
            return None;
        }
        Some(Self {
            detections,
            target_index,
            footprint,
            config,
            needed_m,
            away: [shift_board_m[0] / needed_m, shift_board_m[1] / needed_m],
            half_extents_m: board.half_extents_m(),
            lim: limits(board, config),
            centroid: centroid_xy(target),
            hull: convex_hull(&object_polygon(target)),
            moving: [&[target_index], glued].concat(),
        })
    }

    fn direction(&self, dev: f64) -> [f64; 2] {
        unit(self.away[1].atan2(self.away[0]) + dev)
    }

    /// How far the target moves along `d`: far enough that its part away
    /// from the wall is the straight push's, plus the clearance where the
    /// far side leaves room.
    fn shift_along(&self, d: [f64; 2]) -> f64 {
        let need = self.needed_m / dot(d, self.away).max(1e-3);
        let room = max_shift_inside(&self.footprint.corners_board_m, d, self.lim);
        if room > need {
            need + self.config.push_clearance_m.min(room - need)
        } else {
            need
        }
    }

    /// The push turned `dev` from straight off the wall.
    fn plan(&self, dev: f64) -> PushPlan {
        let d = self.direction(dev);
        let shift = self.shift_along(d);
        // The wall behind the target: the board's inner extent against `d`.
        let [hx, hy] = self.half_extents_m;
        let behind = -(hx * d[0].abs() + hy * d[1].abs());
        let (standoff_m, start) = start_point(&self.hull, self.centroid, d, behind, self.config);
        let travel = standoff_m + self.config.blade_thickness_m / 2.0 + shift;
        let end = add_scaled(start, d, travel);
        let clears = [start, end]
            .iter()
            .flat_map(|c| blade_ends(*c, d, self.config.blade_length_m))
            .all(|p| inside(p, self.lim));
        PushPlan {
            reason: PushReason::Wall,
            pushed_index: self.target_index,
            object_centroid_board_m: self.centroid,
            direction_rad: d[1].atan2(d[0]),
            deviation_rad: dev,
            start_board_m: start,
            end_board_m: end,
            standoff_m,
            object_shift_m: shift,
            clears,
        }
    }

    /// Straight, then turned by [`LoopConfig::push_direction_step_deg`]
    /// either way up to 45 deg, nearest straight first.
    fn deviations(&self) -> Vec<f64> {
        turns_up_to(self.config, std::f64::consts::FRAC_PI_4)
    }

    /// Whether the target pushed along `plan` stays inside the walls'
    /// clearance and lands (or, `sweep`, passes) clear of every other
    /// piece; with `blade`, its blade also lands clear.
    fn fits(&self, plan: &PushPlan, sweep: bool, blade: bool) -> bool {
        let d = unit(plan.direction_rad);
        let inside_walls = self
            .hull
            .iter()
            .all(|p| inside(add_scaled(*p, d, plan.object_shift_m), self.lim));
        let clear = if sweep {
            sweeps_clear(self.detections, plan, &self.moving, self.config)
        } else {
            lands_clear(
                self.detections,
                &self.hull,
                d,
                plan.object_shift_m,
                &self.moving,
                self.config.push_clearance_m,
            )
        };
        // The blade stops on any piece it is lowered onto, glued or not.
        inside_walls
            && clear
            && (!blade
                || blade_lands_clear(
                    self.detections,
                    plan.start_board_m,
                    d,
                    &[self.target_index],
                    self.config,
                ))
    }

    /// The first deviation by (passes clear, blade lands clear), (passes
    /// clear), (lands clear, blade lands clear), (lands clear); straight
    /// when none fits.
    fn best_deviation(&self) -> f64 {
        let plans: Vec<PushPlan> = self
            .deviations()
            .into_iter()
            .map(|dev| self.plan(dev))
            .collect();
        [(true, true), (true, false), (false, true), (false, false)]
            .into_iter()
            .find_map(|(sweep, blade)| {
                plans
                    .iter()
                    .find(|p| self.fits(p, sweep, blade))
                    .map(|p| p.deviation_rad)
            })
            .unwrap_or(0.0)
    }
}

/// The pushes that make room where the wall push `wall` would shove its
/// target against other pieces (any piece but those in `moving`, which
/// move with it, within
/// [`LoopConfig::push_clearance_m`] of the outline it sweeps from where it
/// lies to where it is predicted): each such piece pushed on ahead along the
/// wall push's direction until that sweep clears it by the same clearance,
/// with the blade lowered between the two. Empty when the target lands clear anyway; `None` when a piece in
/// the way cannot be moved so (its place or the blade's would leave the
/// walls' clearance, the blade would be lowered onto a third piece, or the
/// piece would land on one), and the wall push is then run alone.
pub fn plan_room_pushes(
    detections: &Detections,
    wall: &PushPlan,
    moving: &[usize],
    board: &BoardGeometry,
    config: &LoopConfig,
) -> Option<Vec<PushPlan>> {
    let objects = detections.objects();
    let target = objects.get(wall.pushed_index)?;
    let d = unit(wall.direction_rad);
    let swept = swept_outline(detections, wall)?;
    let (_, t_hi) = project(&convex_hull(&object_polygon(target)), d);
    let lim = limits(board, config);
    let mut pushes = Vec::new();
    for i in in_the_sweep(detections, wall, moving, config) {
        let piece = objects.get(i)?;
        let hull = convex_hull(&object_polygon(piece));
        let shift = clearance_shift_m(&hull, &swept, d, config.push_clearance_m)?;
        let centroid = centroid_xy(piece);
        let (standoff_m, start) = start_point(&hull, centroid, d, t_hi, config);
        let end = add_scaled(
            start,
            d,
            standoff_m + config.blade_thickness_m / 2.0 + shift,
        );
        let fits = hull.iter().all(|p| inside(add_scaled(*p, d, shift), lim))
            && [start, end]
                .iter()
                .flat_map(|c| blade_ends(*c, d, config.blade_length_m))
                .all(|p| inside(p, lim))
            && blade_lands_clear(detections, start, d, &[wall.pushed_index, i], config)
            && lands_clear(
                detections,
                &hull,
                d,
                shift,
                &[wall.pushed_index, i],
                config.push_clearance_m,
            );
        if !fits {
            return None;
        }
        pushes.push(PushPlan {
            reason: PushReason::MakeRoom,
            pushed_index: i,
            object_centroid_board_m: centroid,
            direction_rad: wall.direction_rad,
            deviation_rad: 0.0,
            start_board_m: start,
            end_board_m: end,
            standoff_m,
            object_shift_m: shift,
            clears: true,
        });
    }
    Some(pushes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::collision::{WallCheck, wall_check};
    use crate::planner::geometry::{oriented_rectangle, polygons_intersect};
    use crate::planner::test_support::{bar, scene};
    use robochop_shared::food::FoodClass;
    use robochop_shared::messages::DetectedObject;

    fn square(cx: f64, cy: f64, h: f64) -> DetectedObject {
        bar(FoodClass::Apple, [cx, cy], 0.0, 2.0 * h, 2.0 * h)
    }

    fn moved(o: &DetectedObject, by: [f64; 2]) -> Vec<[f64; 2]> {
        object_polygon(o)
            .iter()
            .map(|p| [p[0] + by[0], p[1] + by[1]])
            .collect()
    }

    #[test]
    fn clearance_shift_is_exact_for_boxes() {
        let fixed = oriented_rectangle([0.0, 0.0], 0.0, 0.1, 0.01);
        let moving = oriented_rectangle([0.08, 0.0], 0.0, 0.02, 0.02);
        // Along +x: from x_lo 0.06 to past 0.1 + margin 0.01.
        let s = clearance_shift_m(&moving, &fixed, [1.0, 0.0], 0.01).unwrap();
        assert!((s - 0.05).abs() < 1e-12, "{s}");
        // Along +y (sideways) it needs only to clear the blade's width.
        let s = clearance_shift_m(&moving, &fixed, [0.0, 1.0], 0.01).unwrap();
        assert!((s - 0.04).abs() < 1e-12, "{s}");
        // Already clear.
        let far = oriented_rectangle([0.3, 0.0], 0.0, 0.02, 0.02);
        assert_eq!(clearance_shift_m(&far, &fixed, [1.0, 0.0], 0.01), Some(0.0));
    }

    #[test]
    fn a_neighbour_push_clears_the_footprint() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default();
        let target = square(0.0, 0.0, 0.03);
        let neighbour = square(0.0, 0.07, 0.02);
        let d = scene(&[target, neighbour]);
        let fp = BladeFootprint::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        let p = plan_neighbour_push(&d, 0, 1, &fp, &board, &c).unwrap();
        assert!(p.clears);
        assert_eq!(p.deviation_rad, 0.0);
        assert!((p.direction_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        // The blade goes down in the 2 cm gap (half of it: 1 cm from each).
        assert!((p.standoff_m - 0.01).abs() < 1e-6, "{}", p.standoff_m);
        assert!(
            (p.start_board_m[1] - 0.04).abs() < 1e-6,
            "{:?}",
            p.start_board_m
        );
        // The neighbour at its predicted place is off the footprint by the clearance.
        let dir = unit(p.direction_rad);
        let after = moved(
            &neighbour,
            [dir[0] * p.object_shift_m, dir[1] * p.object_shift_m],
        );
        assert!(!polygons_intersect(&after, &fp.polygon()));
        let (lo, _) = project(&after, [0.0, 1.0]);
        assert!((lo - (0.1 + c.push_clearance_m)).abs() < 1e-6, "{lo}");
        // Travel = standoff + half the blade + shift.
        let travel = super::super::geometry::distance(p.start_board_m, p.end_board_m);
        assert!((travel - (p.standoff_m + 0.001 + p.object_shift_m)).abs() < 1e-9);
        let r = p.request(3, 15.0);
        assert_eq!(r.target_board_m, p.start_board_m);
        assert_eq!(r.push_to_board_m, p.end_board_m);
    }

    #[test]
    fn a_push_turns_rather_than_shove_the_neighbour_onto_another_piece() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default();
        let target = square(0.0, 0.0, 0.03);
        let neighbour = square(0.0, 0.07, 0.02);
        // Straight behind the neighbour: the direct push would leave 5 mm
        // between the two, under the clearance.
        let behind = square(0.0, 0.17, 0.015);
        let d = scene(&[target, neighbour, behind]);
        let fp = BladeFootprint::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        let p = plan_neighbour_push(&d, 0, 1, &fp, &board, &c).unwrap();
        assert!(p.clears);
        assert!(p.deviation_rad.abs() > 1e-6, "the push should turn");
        let dir = unit(p.direction_rad);
        let after = moved(
            &neighbour,
            [dir[0] * p.object_shift_m, dir[1] * p.object_shift_m],
        );
        assert!(!polygons_intersect(&after, &fp.polygon()));
        assert!(separated(
            &after,
            &convex_hull(&object_polygon(&behind)),
            c.push_clearance_m
        ));
        // Without the third piece the same push goes straight.
        let d = scene(&[target, neighbour]);
        let p = plan_neighbour_push(&d, 0, 1, &fp, &board, &c).unwrap();
        assert_eq!(p.deviation_rad, 0.0);
    }

    #[test]
    fn the_blade_is_not_lowered_onto_another_piece() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default();
        let target = square(0.0, 0.0, 0.03);
        let neighbour = square(0.0, 0.07, 0.02);
        // Where the direct push lowers the blade (its edge along x at
        // y = 0.04, 18 cm long), a third piece lies under its end.
        let under_the_blade = square(0.07, 0.04, 0.015);
        let fp = BladeFootprint::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        let lands_on_it = |p: &PushPlan| {
            let strip = oriented_rectangle(
                p.start_board_m,
                p.direction_rad + std::f64::consts::FRAC_PI_2,
                c.blade_length_m / 2.0,
                c.blade_thickness_m / 2.0,
            );
            polygons_intersect(&strip, &convex_hull(&object_polygon(&under_the_blade)))
        };
        let alone = scene(&[target, neighbour]);
        let direct = plan_neighbour_push(&alone, 0, 1, &fp, &board, &c).unwrap();
        assert_eq!(direct.deviation_rad, 0.0);
        assert!(lands_on_it(&direct), "the direct push would land on it");
        let d = scene(&[target, neighbour, under_the_blade]);
        let p = plan_neighbour_push(&d, 0, 1, &fp, &board, &c).unwrap();
        assert!(p.deviation_rad.abs() > 1e-6, "the push turns: {p:?}");
        assert!(!lands_on_it(&p), "{p:?}");
    }

    #[test]
    fn a_wall_push_turns_rather_than_shove_the_target_onto_another_piece() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default();
        // Blade along y at y = 0.2 reaches over the +y wall; straight off
        // the wall (-y) lands the target on a piece just below it.
        let target = square(0.0, 0.2, 0.02);
        let below = square(0.0, 0.13, 0.02);
        let d = scene(&[target, below]);
        let fp = BladeFootprint::new([0.0, 0.2], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        let WallCheck::Shift { shift_board_m } = wall_check(&fp, &board, c.wall_clearance_m) else {
            panic!("the footprint should reach over the wall");
        };
        let p = plan_wall_push(&d, 0, &fp, shift_board_m, &board, &c).unwrap();
        assert!(p.deviation_rad.abs() > 1e-6, "the push should turn");
        let dir = unit(p.direction_rad);
        // Still as far off the wall as needed.
        let away = shift_board_m[0].hypot(shift_board_m[1]);
        assert!(dir[1] * p.object_shift_m <= -away + 1e-9);
    }

    #[test]
    fn a_piece_in_the_wall_push_path_is_pushed_on_ahead_first() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default(); // |y| <= 0.25 inside
        // Two halves of a cut, 5 mm apart across y, the target against the
        // +y wall: its blade along y reaches over the wall, and every push
        // off it (straight, or turned up to 45 deg) sweeps the other half.
        let target = square(0.0, 0.2, 0.02);
        let half = square(0.0, 0.155, 0.02);
        let fp = BladeFootprint::new([0.0, 0.2], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        let WallCheck::Shift { shift_board_m } = wall_check(&fp, &board, c.wall_clearance_m) else {
            panic!("the footprint should reach over the wall");
        };
        let d = scene(&[target, half]);
        // Alone, the wall push turns to land beside the half, but still
        // shoves it on its way.
        let turned = plan_wall_push(&d, 0, &fp, shift_board_m, &board, &c).unwrap();
        assert!(turned.deviation_rad.abs() > 1e-6, "{turned:?}");
        assert!(!sweeps_clear(&d, &turned, &[0], &c));
        let pushes = plan_wall_pushes(&d, 0, &[], &fp, shift_board_m, &board, &c);
        assert_eq!(pushes.len(), 2, "{pushes:?}");
        let (room, wall) = (pushes[0], pushes[1]);
        assert_eq!((room.reason, room.pushed_index), (PushReason::MakeRoom, 1));
        assert!(!room.reason.moves_target());
        assert_eq!((wall.reason, wall.deviation_rad), (PushReason::Wall, 0.0));
        assert_eq!(room.direction_rad, wall.direction_rad);
        // The blade goes down in the 5 mm gap, half way.
        assert!((room.standoff_m - 0.0025).abs() < 1e-6, "{room:?}");
        // The half ends clear of all the target sweeps on its way.
        let dir = unit(wall.direction_rad);
        let from = convex_hull(&object_polygon(&target));
        let to = moved(
            &target,
            [dir[0] * wall.object_shift_m, dir[1] * wall.object_shift_m],
        );
        let swept = convex_hull(&[from, to].concat());
        let after = moved(
            &half,
            [dir[0] * room.object_shift_m, dir[1] * room.object_shift_m],
        );
        assert!(separated(&after, &swept, c.push_clearance_m - 1e-9));
        let lim = [0.175 - c.wall_clearance_m, 0.25 - c.wall_clearance_m];
        assert!(after.iter().all(|q| inside(*q, lim)), "{after:?}");

        // Known glued to the target, the half moves with it: no room to make.
        let pushes = plan_wall_pushes(&d, 0, &[1], &fp, shift_board_m, &board, &c);
        assert_eq!(pushes.len(), 1, "{pushes:?}");
        assert_eq!(pushes[0].reason, PushReason::Wall);

        // Alone on the board: the wall push, nothing else.
        let alone = scene(&[target]);
        let pushes = plan_wall_pushes(&alone, 0, &[], &fp, shift_board_m, &board, &c);
        assert_eq!(pushes.len(), 1);
        assert_eq!(pushes[0].reason, PushReason::Wall);

        // A third piece where the half would go: no room can be made, and
        // the turned wall push runs alone, as before.
        let beyond = square(0.0, 0.04, 0.02);
        let crowded = scene(&[target, half, beyond]);
        let pushes = plan_wall_pushes(&crowded, 0, &[], &fp, shift_board_m, &board, &c);
        assert_eq!(pushes.len(), 1, "{pushes:?}");
        assert_eq!(pushes[0].reason, PushReason::Wall);
        assert!(pushes[0].deviation_rad.abs() > 1e-6);
    }

    #[test]
    fn a_push_towards_a_wall_turns_away_from_it() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default(); // |x| <= 0.175, |y| <= 0.25 inside
        // Blade along y; a big neighbour on the line would be pushed 7 cm
        // straight into the +y wall.
        let target = square(0.0, 0.05, 0.03);
        let neighbour = square(0.0, 0.13, 0.04);
        let d = scene(&[target, neighbour]);
        let fp = BladeFootprint::new([0.0, 0.05], std::f64::consts::FRAC_PI_2, 0.18, 0.002, 0.01);
        let direct = unit(std::f64::consts::FRAC_PI_2);
        let hull = convex_hull(&object_polygon(&neighbour));
        let s = clearance_shift_m(&hull, &fp.corners_board_m, direct, c.push_clearance_m).unwrap();
        let lim = [0.175 - c.wall_clearance_m, 0.25 - c.wall_clearance_m];
        assert!(0.17 + s > lim[1], "the direct push would reach the wall");

        let p = plan_neighbour_push(&d, 0, 1, &fp, &board, &c).unwrap();
        assert!(p.clears, "{p:?}");
        assert!(
            (p.deviation_rad.abs() - 45f64.to_radians()).abs() < 1e-9,
            "turned 45 degrees (15 and 30 are not enough): {}",
            p.deviation_rad.to_degrees()
        );
        let dir = unit(p.direction_rad);
        let after = moved(
            &neighbour,
            [dir[0] * p.object_shift_m, dir[1] * p.object_shift_m],
        );
        assert!(after.iter().all(|q| inside(*q, lim)), "{after:?}");
        assert!(!polygons_intersect(&after, &fp.polygon()));
        for edge in p.blade_edges_board_m(c.blade_length_m) {
            assert!(edge.iter().all(|q| inside(*q, lim)), "{edge:?}");
        }
        // Still away from the target.
        assert!(dot(dir, direct) > 0.0);
    }

    #[test]
    fn with_no_direction_inside_the_push_is_shortened_and_flagged() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default();
        // A neighbour near the +x wall beyond the blade's end: every push
        // that clears it either reaches the wall or lays the blade over it.
        let target = square(0.03, 0.0, 0.03);
        let neighbour = square(0.12, 0.0, 0.02);
        let d = scene(&[target, neighbour]);
        let fp = BladeFootprint::new([0.03, 0.0], 0.0, 0.18, 0.002, 0.01);
        let p = plan_neighbour_push(&d, 0, 1, &fp, &board, &c).unwrap();
        assert!(!p.clears);
        assert_eq!(p.deviation_rad, 0.0);
        let lim = [0.175 - c.wall_clearance_m, 0.25 - c.wall_clearance_m];
        let after = moved(&neighbour, [p.object_shift_m, 0.0]);
        assert!(after.iter().all(|q| inside(*q, lim)), "{after:?}");
        assert!((after.iter().map(|q| q[0]).fold(0.0, f64::max) - lim[0]).abs() < 1e-6);
    }

    #[test]
    fn a_target_at_a_wall_is_pushed_off_it() {
        let c = LoopConfig::default();
        let board = BoardGeometry::default();
        let target = square(0.09, 0.0, 0.03);
        let d = scene(&[target]);
        let fp = BladeFootprint::new([0.09, 0.0], 0.0, 0.18, 0.002, 0.01);
        let WallCheck::Shift { shift_board_m } = wall_check(&fp, &board, c.wall_clearance_m) else {
            panic!("expected a shift");
        };
        let p = plan_wall_push(&d, 0, &fp, shift_board_m, &board, &c).unwrap();
        assert_eq!(p.reason, PushReason::Wall);
        assert!((p.direction_rad.abs() - std::f64::consts::PI).abs() < 1e-9);
        assert!(p.object_shift_m >= -shift_board_m[0]);
        // After the push the footprint at the predicted centroid is clear.
        let fp2 = BladeFootprint::new(p.predicted_centroid_board_m(), 0.0, 0.18, 0.002, 0.01);
        assert_eq!(
            wall_check(&fp2, &board, c.wall_clearance_m),
            WallCheck::Clear
        );
        // The blade starts between the target and the +x wall.
        assert!(p.start_board_m[0] > 0.12 && p.start_board_m[0] < 0.175);
    }
}
