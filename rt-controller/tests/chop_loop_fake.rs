//! The chop loop against a scripted fake board: pieces are polygons; a cut
//! splits every piece the blade's real rectangle crosses (so a neighbour
//! left in the way is cut too), a push moves what the blade face meets,
//! a disturb separates stuck pieces near it. Failure modes are scripted
//! counters: stuck pieces (merged in the fake's detections until a
//! disturb), cuts that do not reach the board, a target that rolls away
//! from the cut, a target that moves when something is pushed, a timed-out
//! observation.
//!
//! The loop sees only the fake's Detections and SkillResults; the
//! assertions use the fake's own piece list (its ground truth).

use std::f64::consts::{FRAC_PI_2, PI};

use robochop_rt::executor::SkillResult;
use robochop_rt::planner::blade_placement::place_blade;
use robochop_rt::planner::chop_loop::{ChopLoop, LoopError, LoopIo, LoopIoError};
use robochop_rt::planner::cut_plan::{CutRefusal, plan_cut};
use robochop_rt::planner::geometry::{
    add_scaled, clip_half_plane, convex_hull, dot, oriented_rectangle, point_in_polygon,
    polygons_intersect, project, signed_area, sub, unit,
};
use robochop_rt::planner::goals::{CutStyle, Goal};
use robochop_rt::planner::loop_config::LoopConfig;
use robochop_rt::planner::loop_report::{GoalOutcome, LoopReport, Unreachable};
use robochop_rt::planner::run_record::{
    Decision, JsonLinesSink, Note, RecordSink, RunEvent, read_record,
};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::messages::{
    DetectedObject, Detections, SkillFailure, SkillKind, SkillRequest, SkillState, fold_axis_angle,
};

const BLADE_HALF_LENGTH_M: f64 = 0.09;
const BLADE_HALF_THICKNESS_M: f64 = 0.001;

#[derive(Debug, Clone)]
struct Piece {
    food: FoodClass,
    /// Counter-clockwise, convex.
    polygon: Vec<[f64; 2]>,
    stuck_group: Option<u32>,
    /// Held to the board: a push does not move it.
    anchored: bool,
}

fn ellipse(food: FoodClass, c: [f64; 2], yaw: f64, a: f64, b: f64, n: usize) -> Piece {
    let (u, v) = (unit(yaw), unit(yaw + FRAC_PI_2));
    let polygon = (0..n)
        .map(|i| {
            let t = i as f64 * 2.0 * PI / n as f64;
            add_scaled(add_scaled(c, u, a * t.cos()), v, b * t.sin())
        })
        .collect();
    Piece {
        food,
        polygon,
        stuck_group: None,
        anchored: false,
    }
}

fn apple(c: [f64; 2]) -> Piece {
    // Slightly long along x, so its longest diameter is along x.
    ellipse(FoodClass::Apple, c, 0.0, 0.042, 0.038, 24)
}

/// A piece of apple that is not round (9 by 6 cm, longest along x): its
/// cut has a direction, so a blocked path is cleared by pushing or by
/// cutting another piece, not by turning the cut.
fn apple_wedge(c: [f64; 2]) -> Piece {
    ellipse(FoodClass::Apple, c, 0.0, 0.045, 0.03, 24)
}

fn cucumber(c: [f64; 2], yaw: f64) -> Piece {
    ellipse(FoodClass::Cucumber, c, yaw, 0.1, 0.02, 24)
}

fn polygon_centroid(p: &[[f64; 2]]) -> [f64; 2] {
    let a = signed_area(p);
    let (mut cx, mut cy) = (0.0, 0.0);
    for (i, q) in p.iter().enumerate() {
        let r = p[(i + 1) % p.len()];
        let k = q[0] * r[1] - r[0] * q[1];
        cx += (q[0] + r[0]) * k;
        cy += (q[1] + r[1]) * k;
    }
    [cx / (6.0 * a), cy / (6.0 * a)]
}

/// The polygon's second moments of area about the origin: the integrals
/// of x^2, y^2 and xy over it (positive whatever the winding).
fn second_moments(p: &[[f64; 2]]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for (i, a) in p.iter().enumerate() {
        let b = p[(i + 1) % p.len()];
        let k = a[0] * b[1] - b[0] * a[1];
        m[0] += k * (a[0] * a[0] + a[0] * b[0] + b[0] * b[0]) / 12.0;
        m[1] += k * (a[1] * a[1] + a[1] * b[1] + b[1] * b[1]) / 12.0;
        m[2] += k * (a[0] * b[1] + 2.0 * a[0] * a[1] + 2.0 * b[0] * b[1] + b[0] * a[1]) / 24.0;
    }
    let sign = signed_area(p).signum();
    m.map(|v| v * sign)
}

fn distance_to_outline(x: [f64; 2], p: &[[f64; 2]]) -> f64 {
    (0..p.len())
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            let ab = sub(b, a);
            let t = (dot(sub(x, a), ab) / dot(ab, ab).max(1e-18)).clamp(0.0, 1.0);
            let q = add_scaled(a, ab, t);
            (x[0] - q[0]).hypot(x[1] - q[1])
        })
        .fold(f64::INFINITY, f64::min)
}

fn translate(p: &mut [[f64; 2]], by: [f64; 2]) {
    for q in p {
        q[0] += by[0];
        q[1] += by[1];
    }
}

/// Scripted failure modes (counters count down as they strike).
#[derive(Debug, Default, Clone)]
struct Script {
    /// Cuts whose pieces stay stuck.
    stuck_cuts: u32,
    /// Cuts that do not reach the board (nothing is cut).
    board_misses: u32,
    /// Cuts the target rolls away from (5 cm across the blade).
    rolls: u32,
    /// How far a roll moves the piece across the blade instead, metres,
    /// along the cut's normal (negative: the other way).
    roll_distance_m: Option<f64>,
    /// Pushes after which the largest piece of this food moves by `drag_m`.
    drag_after_push: Option<(FoodClass, [f64; 2], u32)>,
    /// Observations that time out before a good one.
    observe_timeouts: u32,
}

struct FakeBoard {
    pieces: Vec<Piece>,
    script: Script,
    sequence: u64,
    next_group: u32,
    /// Every request run, in order.
    requests: Vec<SkillRequest>,
    observations: u32,
}

impl FakeBoard {
    fn new(pieces: Vec<Piece>, script: Script) -> Self {
        Self {
            pieces,
            script,
            sequence: 100,
            next_group: 1,
            requests: Vec::new(),
            observations: 0,
        }
    }

    fn true_count(&self, food: FoodClass) -> usize {
        self.pieces.iter().filter(|p| p.food == food).count()
    }

    fn detections(&self) -> Detections {
        let mut d = Detections::new(self.sequence, self.sequence as f64 * 0.1);
        let mut done = vec![false; self.pieces.len()];
        for i in 0..self.pieces.len() {
            if done[i] {
                continue;
            }
            // Stuck pieces are one blob to the camera.
            let members: Vec<usize> = match self.pieces[i].stuck_group {
                Some(g) => (i..self.pieces.len())
                    .filter(|&j| self.pieces[j].stuck_group == Some(g))
                    .collect(),
                None => vec![i],
            };
            for &j in &members {
                done[j] = true;
            }
            let (mut area, mut cx, mut cy) = (0.0, 0.0, 0.0);
            let mut moments = [0.0; 3];
            let mut points = Vec::new();
            for &j in &members {
                let p = &self.pieces[j].polygon;
                let a = signed_area(p).abs();
                let c = polygon_centroid(p);
                area += a;
                cx += a * c[0];
                cy += a * c[1];
                for (m, v) in moments.iter_mut().zip(second_moments(p)) {
                    *m += v;
                }
                points.extend_from_slice(p);
            }
            // The principal axis from the pieces' second moments, as vision
            // takes it from the mask's.
            let (mx, my) = (cx / area, cy / area);
            let mu_xx = moments[0] / area - mx * mx;
            let mu_yy = moments[1] / area - my * my;
            let mu_xy = moments[2] / area - mx * my;
            let axis = 0.5 * (2.0 * mu_xy).atan2(mu_xx - mu_yy);
            let outline = if members.len() == 1 {
                points.clone()
            } else {
                convex_hull(&points)
            };
            let mut ends = [outline[0], outline[0]];
            let mut longest = 0.0;
            for a in &outline {
                for b in &outline {
                    let l = (a[0] - b[0]).hypot(a[1] - b[1]);
                    if l > longest {
                        longest = l;
                        ends = [*a, *b];
                    }
                }
            }
            let f = |p: [f64; 2]| [p[0] as f32, p[1] as f32];
            let contour: Vec<[f32; 2]> = outline.iter().map(|p| f(*p)).collect();
            let mut o = DetectedObject {
                confidence: 0.9,
                centroid_board_m: [(cx / area) as f32, (cy / area) as f32, 0.02],
                mask_area_px: (area * 1e6) as u32,
                area_board_m2: area as f32,
                principal_axis_rad: fold_axis_angle(axis as f32),
                longest_diameter_board_m: [f(ends[0]), f(ends[1])],
                contour_board_m: FixedVec::from_slice(&contour).expect("contour fits"),
                ..DetectedObject::default()
            };
            o.set_food_class(self.pieces[i].food);
            // As vision does: what does not fit is counted, not sent.
            if d.push(o).is_err() {
                d.objects_dropped_over_capacity += 1;
            }
        }
        d
    }

    fn result(kind: SkillKind, board_reached: bool) -> SkillResult {
        let failed = kind == SkillKind::Cut && !board_reached;
        SkillResult {
            kind,
            state: if failed {
                SkillState::Failed
            } else {
                SkillState::Done
            },
            failure: if failed {
                SkillFailure::ContactNotReached
            } else {
                SkillFailure::None
            },
            detail: if failed {
                "the blade did not reach the board".into()
            } else {
                String::new()
            },
            board_reached,
            max_force_n: 40.0,
            min_tcp_z_m: 0.011,
            segments_done: 3,
        }
    }

    fn cut(&mut self, xy: [f64; 2], angle: f64) -> SkillResult {
        if self.script.board_misses > 0 {
            self.script.board_misses -= 1;
            return Self::result(SkillKind::Cut, false);
        }
        let normal = unit(angle + FRAC_PI_2);
        if self.script.rolls > 0 {
            self.script.rolls -= 1;
            // The blade's centre may sit off the piece (it slides along the
            // cut line): the piece rolled is the one under the blade.
            let blade = oriented_rectangle(xy, angle, BLADE_HALF_LENGTH_M, BLADE_HALF_THICKNESS_M);
            if let Some(p) = self
                .pieces
                .iter_mut()
                .find(|p| polygons_intersect(&p.polygon, &blade))
            {
                let d = self.script.roll_distance_m.unwrap_or(0.05);
                translate(&mut p.polygon, [normal[0] * d, normal[1] * d]);
            }
            return Self::result(SkillKind::Cut, true);
        }
        let blade = oriented_rectangle(xy, angle, BLADE_HALF_LENGTH_M, BLADE_HALF_THICKNESS_M);
        let mut out = Vec::new();
        for piece in std::mem::take(&mut self.pieces) {
            if !polygons_intersect(&piece.polygon, &blade) {
                out.push(piece);
                continue;
            }
            let mut a = clip_half_plane(&piece.polygon, xy, normal);
            let mut b = clip_half_plane(&piece.polygon, xy, [-normal[0], -normal[1]]);
            if signed_area(&a).abs() < 1e-7 || signed_area(&b).abs() < 1e-7 {
                out.push(piece);
                continue;
            }
            translate(&mut a, [normal[0] * 0.001, normal[1] * 0.001]);
            translate(&mut b, [-normal[0] * 0.001, -normal[1] * 0.001]);
            let group = if self.script.stuck_cuts > 0 {
                self.script.stuck_cuts -= 1;
                self.next_group += 1;
                Some(self.next_group)
            } else {
                piece.stuck_group
            };
            for polygon in [a, b] {
                out.push(Piece {
                    food: piece.food,
                    polygon,
                    stuck_group: group,
                    anchored: piece.anchored,
                });
            }
        }
        self.pieces = out;
        Self::result(SkillKind::Cut, true)
    }

    fn push(&mut self, start: [f64; 2], end: [f64; 2]) -> SkillResult {
        let len = (end[0] - start[0]).hypot(end[1] - start[1]);
        let d = [(end[0] - start[0]) / len, (end[1] - start[1]) / len];
        let across = [-d[1], d[0]];
        let (s0, s1) = (dot(start, d), dot(end, d));
        let lateral = dot(start, across);
        for i in 0..self.pieces.len() {
            let (lo, _) = project(&self.pieces[i].polygon, d);
            let (alo, ahi) = project(&self.pieces[i].polygon, across);
            let in_span =
                ahi >= lateral - BLADE_HALF_LENGTH_M && alo <= lateral + BLADE_HALF_LENGTH_M;
            if in_span
                && !self.pieces[i].anchored
                && lo >= s0 - 1e-9
                && lo < s1 + BLADE_HALF_THICKNESS_M
            {
                let shift = s1 + BLADE_HALF_THICKNESS_M - lo;
                translate(&mut self.pieces[i].polygon, [d[0] * shift, d[1] * shift]);
            }
        }
        if let Some((food, drag, left)) = &mut self.script.drag_after_push
            && *left > 0
        {
            *left -= 1;
            let food = *food;
            let drag = *drag;
            if let Some(p) = self
                .pieces
                .iter_mut()
                .filter(|p| p.food == food)
                .max_by(|a, b| {
                    signed_area(&a.polygon)
                        .abs()
                        .total_cmp(&signed_area(&b.polygon).abs())
                })
            {
                translate(&mut p.polygon, drag);
            }
        }
        Self::result(SkillKind::Push, false)
    }

    fn disturb(&mut self, xy: [f64; 2]) -> SkillResult {
        // The turning blade reaches pieces within 1 cm of its edge centre.
        let near = |p: &Piece| {
            point_in_polygon(xy, &p.polygon) || distance_to_outline(xy, &p.polygon) < 0.01
        };
        let groups: Vec<u32> = self
            .pieces
            .iter()
            .filter(|p| near(p))
            .filter_map(|p| p.stuck_group)
            .collect();
        for p in &mut self.pieces {
            if p.stuck_group.is_some_and(|g| groups.contains(&g)) {
                p.stuck_group = None;
                // Slide 3 mm away from the cut point.
                let c = polygon_centroid(&p.polygon);
                let v = sub(c, xy);
                let l = v[0].hypot(v[1]).max(1e-9);
                translate(&mut p.polygon, [0.003 * v[0] / l, 0.003 * v[1] / l]);
            }
        }
        Self::result(SkillKind::Disturb, false)
    }
}

impl LoopIo for FakeBoard {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.observations += 1;
        if self.script.observe_timeouts > 0 {
            self.script.observe_timeouts -= 1;
            return Err(LoopIoError::Timeout {
                what: "detections".into(),
            });
        }
        self.sequence += 1;
        Ok(self.detections())
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.requests.push(*request);
        Ok(match request.kind() {
            Some(SkillKind::Cut) => self.cut(request.target_board_m, request.angle_rad),
            Some(SkillKind::Push) => self.push(request.target_board_m, request.push_to_board_m),
            Some(SkillKind::Disturb) => self.disturb(request.target_board_m),
            Some(kind) => Self::result(kind, false),
            None => {
                return Err(LoopIoError::Backend {
                    detail: "unknown skill".into(),
                });
            }
        })
    }
}

fn goal(food: FoodClass, pieces: u32, style: CutStyle) -> Goal {
    Goal {
        food,
        pieces,
        style,
    }
}

fn run_with<I: LoopIo>(
    io: &mut I,
    goals: &[Goal],
    config: LoopConfig,
) -> (Result<LoopReport, LoopError>, Vec<RunEvent>) {
    let chop = ChopLoop::new(config, BoardGeometry::default()).expect("valid config");
    let mut events: Vec<RunEvent> = Vec::new();
    let r = chop.run(goals, io, &mut events);
    (r, events)
}

fn run(board: &mut FakeBoard, goals: &[Goal]) -> (LoopReport, Vec<RunEvent>) {
    let (r, events) = run_with(board, goals, LoopConfig::default());
    (r.expect("the run completes"), events)
}

/// Runs `goal` with no push rounds allowed (a blocked path is cleared by
/// cutting another piece, or not at all).
fn run_without_pushes<I: LoopIo>(io: &mut I, goal: Goal) -> (LoopReport, Vec<RunEvent>) {
    let config = LoopConfig {
        max_clear_rounds: 0,
        ..LoopConfig::default()
    };
    let (r, events) = run_with(io, &[goal], config);
    (r.expect("the run completes"), events)
}

fn requests_of(board: &FakeBoard, kind: SkillKind) -> Vec<SkillRequest> {
    board
        .requests
        .iter()
        .filter(|r| r.kind() == Some(kind))
        .copied()
        .collect()
}

fn notes(events: &[RunEvent]) -> Vec<&Note> {
    events
        .iter()
        .filter_map(|e| match e {
            RunEvent::Note(n) => Some(&n.note),
            _ => None,
        })
        .collect()
}

/// A whole round apple whose planned cut (square to its longest diameter,
/// along y) would also cut a cucumber lying across the line's end: a round
/// fruit has no long axis, so the loop turns the cut to a line whose path
/// is clear instead of pushing the cucumber.
#[test]
fn a_round_apple_is_cut_along_a_clear_line_rather_than_pushing_a_neighbour() {
    let mut board = FakeBoard::new(
        vec![apple([0.0, 0.0]), cucumber([0.0, 0.075], 0.0)],
        Script::default(),
    );
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Apple), 2);
    assert_eq!(
        board.true_count(FoodClass::Cucumber),
        1,
        "the cucumber is not cut"
    );
    assert_eq!(report.actions.push, 0, "{events:#?}");
    let cuts = requests_of(&board, SkillKind::Cut);
    assert_eq!(cuts.len(), 1);
    assert!(
        (cuts[0].angle_rad - FRAC_PI_2).abs() > 0.1,
        "turned off the planned line: {}",
        cuts[0].angle_rad
    );
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::CutTurned { .. })),
        "{events:#?}"
    );
}

#[test]
fn an_apple_into_four_even_pieces() {
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], Script::default());
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 4, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Apple), 4, "{events:#?}");
    assert_eq!(report.goals[0].cuts_counted, 3);
    let cuts = requests_of(&board, SkillKind::Cut);
    assert_eq!(cuts.len(), 3);
    assert_eq!(report.actions.cut, 3);
    assert_eq!(report.actions.disturb, 0);
    // The first cut goes through the centre, across the longest diameter (x).
    assert!(cuts[0].target_board_m[0].abs() < 1e-6 && cuts[0].target_board_m[1].abs() < 1e-6);
    assert!(
        (cuts[0].angle_rad - FRAC_PI_2).abs() < 1e-3,
        "{}",
        cuts[0].angle_rad
    );
    // The second cuts a half across its flat face's line (along x), which
    // the other half lies on: it is pushed out of the way first.
    assert!(cuts[1].angle_rad.abs() < 1e-3 || (cuts[1].angle_rad - PI).abs() < 1e-3);
    assert!(report.actions.push >= 1);
    // Every cut was made with a clear path: no piece of the fake was
    // crossed by a blade other than the one planned (4 pieces, not more).
    assert_eq!(report.observed_counts[0].count, 4, "{events:#?}");
    // One observation per action round, at least one per skill.
    assert!(report.actions.observe >= report.actions.cut + report.actions.push / 2);
    assert!(matches!(events.last(), Some(RunEvent::Finished { .. })));
}

#[test]
fn a_neighbour_in_the_blade_path_is_pushed_before_the_cut() {
    // The cucumber lies along x just beside the apple piece; the piece's
    // even cut runs along y and would cut it.
    let pieces = vec![apple_wedge([0.0, 0.0]), cucumber([0.0, 0.07], 0.0)];
    let mut board = FakeBoard::new(pieces, Script::default());
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(board.true_count(FoodClass::Apple), 2);
    assert_eq!(
        board.true_count(FoodClass::Cucumber),
        1,
        "the cucumber was cut: the collision check or the push failed"
    );
    let first = events
        .iter()
        .find_map(|e| match e {
            RunEvent::Decision(d) => Some(d),
            _ => None,
        })
        .expect("a decision");
    assert_eq!(first.decision, Decision::Push);
    assert_eq!(first.colliding, vec![1]);
    assert_eq!(first.pushes.len(), 1);
    let p = &first.pushes[0];
    assert!((p.direction_rad - FRAC_PI_2).abs() < 1e-3, "away along +y");
    assert_eq!(first.footprint.corners_board_m.len(), 4);
    // The push request is what was planned, and precedes the cut.
    assert_eq!(board.requests[0].kind(), Some(SkillKind::Push));
    assert_eq!(board.requests[0].target_board_m, p.start_board_m);
    assert_eq!(board.requests[0].push_to_board_m, p.end_board_m);
    assert_eq!(board.requests[1].kind(), Some(SkillKind::Cut));
    // After the push, the last decision was a clean cut.
    let last = events
        .iter()
        .rev()
        .find_map(|e| match e {
            RunEvent::Decision(d) => Some(d),
            _ => None,
        })
        .expect("a decision");
    assert_eq!(last.decision, Decision::Cut);
    assert!(last.colliding.is_empty());
}

/// The piece of apple in the blade's way lies against the +y wall, with no
/// room to be pushed clear: the target is pushed away from it instead,
/// and then cut without cutting it.
#[test]
fn a_target_is_pushed_away_from_a_neighbour_with_no_room_to_move() {
    let against_wall = ellipse(FoodClass::Apple, [0.0, 0.205], 0.0, 0.03, 0.025, 24);
    let pieces = vec![apple_wedge([0.0, 0.14]), against_wall];
    let mut board = FakeBoard::new(pieces, Script::default());
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 3, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Apple), 3, "{events:#?}");
    let away = events
        .iter()
        .find_map(|e| match e {
            RunEvent::Action(a) if a.purpose.contains("away from a neighbour") => Some(a),
            _ => None,
        })
        .expect("the target pushed away");
    // Away from the wall-bound piece: towards -y.
    let push = away.request;
    assert!(push.push_to_board_m[1] < push.target_board_m[1], "{push:?}");
    // The piece at the wall is still whole: three pieces are the target's
    // two halves and it.
    let whole = std::f64::consts::PI * 0.03 * 0.025;
    assert!(
        board
            .pieces
            .iter()
            .any(|p| (signed_area(&p.polygon).abs() - whole).abs() < 0.05 * whole),
        "{:?}",
        board.pieces
    );
}

#[test]
fn a_blocked_largest_piece_gives_way_to_a_clear_one() {
    // The big apple's cut is blocked by the cucumber (as above) and no push
    // round is allowed; a smaller apple lies in the open near the -y wall.
    let small = ellipse(FoodClass::Apple, [0.1, -0.15], 0.0, 0.03, 0.025, 24);
    let pieces = vec![apple_wedge([0.0, 0.0]), cucumber([0.0, 0.07], 0.0), small];
    let mut board = FakeBoard::new(pieces, Script::default());
    let (report, events) =
        run_without_pushes(&mut board, goal(FoodClass::Apple, 3, CutStyle::Even));
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(board.true_count(FoodClass::Apple), 3);
    assert_eq!(
        board.true_count(FoodClass::Cucumber),
        1,
        "the cucumber was cut"
    );
    assert!(notes(&events).iter().any(|n| matches!(
        n,
        Note::CutElsewhere {
            blocked_index: 0,
            instead_index: 2
        }
    )));
    assert!(requests_of(&board, SkillKind::Push).is_empty());
    // The small apple's blade slid along its line off the -y wall, and the
    // cut still went through the apple's centroid.
    let cut = requests_of(&board, SkillKind::Cut)[0];
    assert!(
        cut.target_board_m[1] > -0.15 + 0.005,
        "{:?}",
        cut.target_board_m
    );
    assert!(
        (cut.target_board_m[0] - 0.1).abs() < 1e-3,
        "{:?}",
        cut.target_board_m
    );
}

/// The cucumber in the big apple piece's path is held to the board: one
/// push does not move it, and it is not pushed again. A smaller apple
/// whose own path a push can clear is cut instead.
#[test]
fn a_neighbour_a_push_cannot_move_gives_way_to_another_piece() {
    let mut held = cucumber([0.0, 0.07], 0.0);
    held.anchored = true;
    let small = ellipse(FoodClass::Apple, [0.1, -0.15], 0.0, 0.03, 0.025, 24);
    let in_its_way = cucumber([0.13, -0.085], 0.0);
    let pieces = vec![apple_wedge([0.0, 0.0]), held, small, in_its_way];
    let mut board = FakeBoard::new(pieces, Script::default());
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 3, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Apple), 3);
    assert_eq!(
        board.true_count(FoodClass::Cucumber),
        2,
        "a cucumber was cut"
    );
    let notes = notes(&events);
    assert!(
        notes
            .iter()
            .any(|n| matches!(n, Note::PushDidNotMove { .. })),
        "{notes:#?}"
    );
    assert!(
        notes
            .iter()
            .any(|n| matches!(n, Note::TryAnotherPiece { .. })),
        "{notes:#?}"
    );
    // The held cucumber was pushed once, not once a round.
    let at_held = requests_of(&board, SkillKind::Push)
        .iter()
        .filter(|r| r.target_board_m[1] > 0.03)
        .count();
    assert_eq!(at_held, 1, "{:?}", board.requests);
}

#[test]
fn a_clear_piece_of_similar_size_is_cut_before_any_push() {
    // As above, but the other apple is 70 % of the blocked one's area: it
    // is cut at once, no push is made, and the count goes up all the same.
    let pieces = vec![
        apple_wedge([0.0, 0.0]),
        cucumber([0.0, 0.07], 0.0),
        other_apple(),
    ];
    let mut board = FakeBoard::new(pieces, Script::default());
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 3, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(board.true_count(FoodClass::Apple), 3);
    assert!(requests_of(&board, SkillKind::Push).is_empty());
    assert!(notes(&events).iter().any(|n| matches!(
        n,
        Note::CutElsewhere {
            instead_index: 2,
            ..
        }
    )));
    // Turned off, the loop pushes for the largest as the paper's loop does.
    let pieces = vec![
        apple_wedge([0.0, 0.0]),
        cucumber([0.0, 0.07], 0.0),
        other_apple(),
    ];
    let mut board = FakeBoard::new(pieces, Script::default());
    let config = LoopConfig {
        clear_piece_min_fraction: 2.0,
        ..LoopConfig::default()
    };
    let (report, _) = run_with(
        &mut board,
        &[goal(FoodClass::Apple, 3, CutStyle::Even)],
        config,
    );
    assert_eq!(report.expect("runs").goals[0].outcome, GoalOutcome::Reached);
    assert!(!requests_of(&board, SkillKind::Push).is_empty());
}

fn other_apple() -> Piece {
    ellipse(FoodClass::Apple, [0.1, -0.15], 0.0, 0.036, 0.031, 24)
}

#[test]
fn a_cut_slides_its_blade_towards_the_centre_after_the_board() {
    let mut board = FakeBoard::new(vec![apple([0.05, 0.1])], Script::default());
    let (report, _) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    let cut = requests_of(&board, SkillKind::Cut)[0];
    let sweep = cut.push_to_board_m;
    let length = sweep[0].hypot(sweep[1]);
    assert!((length - LoopConfig::default().cut_sweep_m).abs() < 1e-9);
    // Across the blade, and towards the board's centre.
    assert!(dot(sweep, unit(cut.angle_rad)).abs() < 1e-9);
    assert!(dot(sweep, cut.target_board_m) < 0.0);
}

#[test]
fn stuck_pieces_are_disturbed_apart() {
    let script = Script {
        stuck_cuts: 1,
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.cut, 1, "a stuck cut is not cut again");
    assert_eq!(report.actions.disturb, 1);
    assert_eq!(board.true_count(FoodClass::Apple), 2);
    let disturb = requests_of(&board, SkillKind::Disturb)[0];
    let cut = requests_of(&board, SkillKind::Cut)[0];
    assert_eq!(
        disturb.target_board_m, cut.target_board_m,
        "at the last cut"
    );
    assert_eq!(disturb.angle_rad, cut.angle_rad);
    assert!(notes(&events).iter().any(|n| matches!(
        n,
        Note::Stuck {
            observed: 1,
            expected: 2
        }
    )));
}

/// One apple whose first cut's halves stay glued whatever is tried, cut
/// towards `pieces` with two attempts to part them and `trust_cut_record`.
fn glued_apple(
    pieces: u32,
    trust_cut_record: bool,
) -> (GlueAfterDisturb, LoopReport, Vec<RunEvent>) {
    let script = Script {
        stuck_cuts: 1,
        ..Script::default()
    };
    let mut glued = GlueAfterDisturb {
        board: FakeBoard::new(vec![apple([0.0, 0.0])], script),
    };
    let config = LoopConfig {
        max_disturbs: 2,
        trust_cut_record,
        ..LoopConfig::default()
    };
    let chop = ChopLoop::new(config, BoardGeometry::default()).unwrap();
    let mut events: Vec<RunEvent> = Vec::new();
    let report = chop
        .run(
            &[goal(FoodClass::Apple, pieces, CutStyle::Even)],
            &mut glued,
            &mut events,
        )
        .expect("runs");
    (glued, report, events)
}

#[test]
fn pieces_that_stay_stuck_make_the_goal_unreachable_after_the_bound() {
    let (glued, report, events) = glued_apple(2, false);
    assert_eq!(
        report.goals[0].outcome,
        GoalOutcome::Unreachable {
            reason: Unreachable::StuckAfterDisturbs { disturbs: 2 }
        },
        "{events:#?}"
    );
    // Two attempts: a disturb, then a push that opens the cut.
    assert_eq!(report.actions.disturb, 1);
    assert_eq!(report.actions.push, 1);
    assert_eq!(report.actions.cut, 1, "a stuck pair is never cut again");
    assert_eq!(glued.board.true_count(FoodClass::Apple), 2);
}

#[test]
fn pieces_that_stay_stuck_count_by_the_record_and_the_next_cut_takes_one_of_them() {
    let (glued, report, events) = glued_apple(3, true);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    let from_record: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            RunEvent::Note(n) => match &n.note {
                Note::CountFromRecord {
                    seam_board_xy_m, ..
                } => Some(*seam_board_xy_m),
                _ => None,
            },
            _ => None,
        })
        .collect();
    // This board glues every cut's pieces for good, so both cuts count by
    // the record, each with a seam on the glued mask.
    assert_eq!(from_record.len(), 2, "{events:#?}");
    assert!(
        from_record.iter().all(Option::is_some),
        "the pair's mask carries the seam"
    );
    // The stuck pair is cut once more, in one of its halves: three pieces,
    // not four (a cut through both would overshoot the target).
    assert_eq!(report.actions.cut, 2);
    assert_eq!(glued.board.true_count(FoodClass::Apple), 3, "{events:#?}");
    assert!(
        !notes(&events)
            .iter()
            .any(|n| matches!(n, Note::CutThroughGlued { .. })),
        "{events:#?}"
    );
}

/// The glued halves of one apple, asked for four pieces: the next cut's
/// line crosses the seam, and a push cannot part a glued pair, so the cut
/// goes square across the seam through both halves as one piece (the
/// quarters of an apple), counted as two more pieces. No half is pushed
/// out of the blade's way.
#[test]
fn a_glued_pair_whose_next_cut_crosses_the_seam_is_cut_through_as_one() {
    let (glued, report, events) = glued_apple(4, true);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(glued.board.true_count(FoodClass::Apple), 4, "{events:#?}");
    assert_eq!(report.actions.cut, 2, "{events:#?}");
    let through = notes(&events)
        .into_iter()
        .find_map(|n| match n {
            Note::CutThroughGlued { glued_indices, .. } => Some(glued_indices.clone()),
            _ => None,
        })
        .expect("a cut through the glued half");
    assert_eq!(through.len(), 1);
    let cuts = requests_of(&glued.board, SkillKind::Cut);
    // The first cut runs across the apple's long (x) axis; the second
    // square to it, through the pair's joint centroid (the apple's).
    let turn = (cuts[1].angle_rad - cuts[0].angle_rad).rem_euclid(PI);
    assert!((turn - FRAC_PI_2).abs() < 0.05, "{turn}");
    let line_offset = dot(unit(cuts[1].angle_rad + FRAC_PI_2), cuts[1].target_board_m);
    assert!(line_offset.abs() < 0.003, "{line_offset}");
    assert!(
        !events.iter().any(|e| matches!(
            e,
            RunEvent::Action(a) if a.purpose.contains("out of the blade's way")
        )),
        "{events:#?}"
    );
}

/// A cucumber whose first long cut leaves its halves side by side, glued
/// for good (disturbs part nothing, pushes move nothing), asked for three
/// long pieces. The next cut runs along one half's middle, parallel to the
/// seam: the footprint's margin (1.5 cm here) reaches the other half, but
/// the blade itself passes clear of it, so it is cut, not pushed.
#[test]
fn glued_halves_side_by_side_are_cut_each_along_its_own_middle() {
    // 14 x 4.4 cm, long along x, held to the board.
    let cucumber = Piece {
        food: FoodClass::Cucumber,
        polygon: vec![
            [-0.07, -0.022],
            [0.07, -0.022],
            [0.07, 0.022],
            [-0.07, 0.022],
        ],
        stuck_group: None,
        anchored: true,
    };
    let script = Script {
        stuck_cuts: 1,
        ..Script::default()
    };
    let mut glued = GlueAfterDisturb {
        board: FakeBoard::new(vec![cucumber], script),
    };
    let config = LoopConfig {
        max_disturbs: 2,
        trust_cut_record: true,
        footprint_margin_m: 0.015,
        ..LoopConfig::default()
    };
    let (report, events) = run_with(
        &mut glued,
        &[goal(FoodClass::Cucumber, 3, CutStyle::Long)],
        config,
    );
    let report = report.expect("runs");
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(
        glued.board.true_count(FoodClass::Cucumber),
        3,
        "{events:#?}"
    );
    assert_eq!(report.actions.cut, 2, "{events:#?}");
    assert!(
        !events.iter().any(|e| matches!(
            e,
            RunEvent::Action(a) if a.purpose.contains("out of the blade's way")
        )),
        "{events:#?}"
    );
}

/// A camera that, once a cut has been made, also reports a small phantom
/// piece of apple in the far corner (as vision can read one strip as two).
struct PhantomAfterCut {
    board: FakeBoard,
}

impl LoopIo for PhantomAfterCut {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let mut d = self.board.observe()?;
        if !requests_of(&self.board, SkillKind::Cut).is_empty() {
            let phantom = ellipse(FoodClass::Apple, [-0.14, -0.21], 0.0, 0.012, 0.01, 12);
            let mut extra = FakeBoard::new(vec![phantom], Script::default());
            extra.sequence = d.frame_sequence - 1;
            let o = extra.observe()?.objects()[0];
            d.push(o).expect("room for one more");
        }
        Ok(d)
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.board.run_skill(request)
    }
}

/// One cut of one apple cannot make three pieces: the loop counts no more
/// than its cuts can have made, so the phantom does not end the goal early.
#[test]
fn a_look_showing_more_pieces_than_the_cuts_can_make_is_held_to_the_cuts() {
    let mut io = PhantomAfterCut {
        board: FakeBoard::new(vec![apple([0.0, 0.0])], Script::default()),
    };
    let config = LoopConfig {
        trust_cut_record: true,
        ..LoopConfig::default()
    };
    let chop = ChopLoop::new(config, BoardGeometry::default()).expect("valid config");
    let mut events: Vec<RunEvent> = Vec::new();
    let report = chop
        .run(
            &[goal(FoodClass::Apple, 3, CutStyle::Even)],
            &mut io,
            &mut events,
        )
        .expect("runs");
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(io.board.true_count(FoodClass::Apple), 3, "{events:#?}");
    assert_eq!(report.actions.cut, 2);
    assert!(
        notes(&events).iter().any(|n| matches!(
            n,
            Note::CountAboveCuts {
                observed: 3,
                bound: 2
            }
        )),
        "{events:#?}"
    );
}

/// `d` without the pieces whose centroid lies within `radius_m` of `at`:
/// what a camera that misses them shows.
fn without_pieces_near(d: &Detections, at: [f64; 2], radius_m: f64) -> Detections {
    let mut seen = Detections::new(d.frame_sequence, d.capture_time_s);
    for o in d.objects() {
        let c = o.centroid_board_m;
        if (f64::from(c[0]) - at[0]).hypot(f64::from(c[1]) - at[1]) > radius_m {
            seen.push(*o).expect("fewer than before");
        }
    }
    seen
}

/// A camera that sees every piece on the first look, then never sees the
/// piece lying at `hidden_at` again (as it merges a whole piece with the
/// one it touches in view).
struct MissesAPieceAfterTheFirstLook {
    board: FakeBoard,
    hidden_at: [f64; 2],
    looks: u32,
}

impl LoopIo for MissesAPieceAfterTheFirstLook {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let d = self.board.observe()?;
        self.looks += 1;
        if self.looks == 1 {
            return Ok(d);
        }
        Ok(without_pieces_near(&d, self.hidden_at, 0.02))
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.board.run_skill(request)
    }
}

/// Two apples seen on the first look, one of them never again while the
/// cucumber's goal runs and after: the apple's goal starts from the two the
/// first look showed (no piece is made or removed before a cut), so "the
/// apple into 3" takes one cut, not two.
#[test]
fn a_goal_starts_from_the_most_pieces_seen_before_its_first_cut() {
    let hidden_at = [0.1, 0.17];
    let mut io = MissesAPieceAfterTheFirstLook {
        board: FakeBoard::new(
            vec![
                cucumber([-0.05, -0.1], 0.0),
                apple([-0.05, 0.08]),
                apple(hidden_at),
            ],
            Script::default(),
        ),
        hidden_at,
        looks: 0,
    };
    let goals = [
        goal(FoodClass::Cucumber, 2, CutStyle::Even),
        goal(FoodClass::Apple, 3, CutStyle::Even),
    ];
    let (r, events) = run_with(&mut io, &goals, LoopConfig::default());
    let report = r.expect("the run completes");
    assert_eq!(report.goals[1].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(report.goals[1].observed_at_start, 2, "{events:#?}");
    assert_eq!(io.board.true_count(FoodClass::Apple), 3, "{events:#?}");
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::StartRaised { from: 1, to: 2 })),
        "{events:#?}"
    );
}

/// A camera that, from its second look on, reads the cucumber pieces
/// lying beyond `merged_beyond_y_m` as one mask (they touch side by side),
/// as the plant's camera reads pressed slices.
struct MergesTwoAfterTheFirstLook {
    board: FakeBoard,
    merged_beyond_y_m: f64,
    looks: u32,
}

impl LoopIo for MergesTwoAfterTheFirstLook {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.looks += 1;
        if self.looks == 2 {
            let beyond = self.merged_beyond_y_m;
            for p in &mut self.board.pieces {
                if p.food == FoodClass::Cucumber && polygon_centroid(&p.polygon)[1] > beyond {
                    p.stuck_group = Some(99);
                }
            }
        }
        self.board.observe()
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.board.run_skill(request)
    }
}

/// An apple into 2, then a long cucumber (`cucumber([0, 0])`) and two
/// cucumber pieces side by side at `side_ys_m` into 4; from the second look
/// on, the camera reads the two side pieces as one mask. Returns the notes,
/// after checking that the goal is reached with exactly 4 pieces on the
/// board.
fn cut_beside_a_merged_pair(side_piece: impl Fn(f64) -> Piece, side_ys_m: [f64; 2]) -> Vec<Note> {
    let mut io = MergesTwoAfterTheFirstLook {
        board: FakeBoard::new(
            vec![
                apple([-0.09, -0.17]),
                cucumber([0.0, 0.0], 0.0),
                side_piece(side_ys_m[0]),
                side_piece(side_ys_m[1]),
            ],
            Script::default(),
        ),
        merged_beyond_y_m: 0.1,
        looks: 0,
    };
    let goals = [
        goal(FoodClass::Apple, 2, CutStyle::Even),
        goal(FoodClass::Cucumber, 4, CutStyle::Even),
    ];
    let (r, events) = run_with(&mut io, &goals, LoopConfig::default());
    let report = r.expect("the run completes");
    assert_eq!(report.goals[1].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(io.board.true_count(FoodClass::Cucumber), 4, "{events:#?}");
    notes(&events).into_iter().cloned().collect()
}

/// Three cucumber pieces seen apart, then two of them (side by side) read
/// as one mask larger than the third: the record counts a piece no mask
/// shows, so the largest mask may hold two, and a cut across it would cut
/// both (one piece more than counted). The cut goes on the single piece,
/// and the goal ends with exactly the pieces asked for.
#[test]
fn with_a_piece_hidden_in_a_merged_mask_a_smaller_single_piece_is_cut() {
    let side_piece = |y: f64| ellipse(FoodClass::Cucumber, [0.0, y], 0.0, 0.07, 0.018, 24);
    let notes = cut_beside_a_merged_pair(side_piece, [0.14, 0.177]);
    assert!(
        notes
            .iter()
            .any(|n| matches!(n, Note::LargestMayHoldTwo { hidden: 1, .. })),
        "{notes:#?}"
    );
}

/// Two small cucumber pieces read as one mask, smaller than a single long
/// piece: the count says a mask holds two, and the largest (the single
/// piece) is the likeliest by size, but the areas say otherwise. No piece
/// has the merged mask's area and the two small ones together do, so the
/// mask is passed over for the single piece; a cut across it would cut
/// both small pieces and leave one more than the goal asks for.
#[test]
fn a_mask_two_pieces_areas_explain_is_passed_over_for_a_single_piece() {
    let small_piece = |y: f64| ellipse(FoodClass::Cucumber, [0.0, y], 0.0, 0.035, 0.0135, 24);
    let notes = cut_beside_a_merged_pair(small_piece, [0.14, 0.167]);
    assert!(
        notes.iter().any(|n| matches!(n, Note::AreaHoldsTwo { .. })),
        "{notes:#?}"
    );
}

/// A board whose disturbs do nothing (the pieces stay glued).
struct GlueAfterDisturb {
    board: FakeBoard,
}

impl LoopIo for GlueAfterDisturb {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.board.observe()
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        if request.kind() == Some(SkillKind::Disturb) {
            self.board.requests.push(*request);
            return Ok(FakeBoard::result(SkillKind::Disturb, false));
        }
        self.board.run_skill(request)
    }
}

/// A board whose disturbs turn the piece nearest the blade by 40 degrees
/// about its centroid (and part nothing), as the plant's turning blade can
/// turn a whole carrot lying beside it.
struct TurnOnDisturb {
    board: FakeBoard,
}

impl LoopIo for TurnOnDisturb {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.board.observe()
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        if request.kind() != Some(SkillKind::Disturb) {
            return self.board.run_skill(request);
        }
        self.board.requests.push(*request);
        let at = request.target_board_m;
        let nearest = self.board.pieces.iter_mut().min_by(|a, b| {
            let d = |p: &Piece| distance_to_outline(at, &p.polygon);
            d(a).total_cmp(&d(b))
        });
        if let Some(piece) = nearest {
            let c = polygon_centroid(&piece.polygon);
            let (sin, cos) = 40f64.to_radians().sin_cos();
            for q in &mut piece.polygon {
                let (x, y) = (q[0] - c[0], q[1] - c[1]);
                *q = [c[0] + cos * x - sin * y, c[1] + sin * x + cos * y];
            }
        }
        Ok(FakeBoard::result(SkillKind::Disturb, false))
    }
}

/// A board whose first cut leaves the half nearer a neighbour resting
/// against it, as the blade's slide can carry it, and the camera reads the
/// two as one mask (a disturb at the cut does not reach them).
struct CarriedAgainstNeighbour {
    board: FakeBoard,
    /// Where the neighbour lies.
    neighbour_xy: [f64; 2],
    carried: bool,
}

impl CarriedAgainstNeighbour {
    /// Moves the half nearest the neighbour along x until it touches it,
    /// and glues the two in the camera's view.
    fn carry(&mut self) {
        let pieces = &mut self.board.pieces;
        let from = |i: usize, xy: [f64; 2]| {
            let c = polygon_centroid(&pieces[i].polygon);
            (c[0] - xy[0]).hypot(c[1] - xy[1])
        };
        let nearest = |skip: Option<usize>, xy: [f64; 2]| {
            (0..pieces.len())
                .filter(|&i| Some(i) != skip)
                .min_by(|&a, &b| from(a, xy).total_cmp(&from(b, xy)))
                .expect("pieces on the board")
        };
        let neighbour = nearest(None, self.neighbour_xy);
        let half = nearest(Some(neighbour), self.neighbour_xy);
        let (n_lo, _) = project(&pieces[neighbour].polygon, [1.0, 0.0]);
        let (_, h_hi) = project(&pieces[half].polygon, [1.0, 0.0]);
        translate(&mut pieces[half].polygon, [n_lo - h_hi, 0.0]);
        pieces[half].stuck_group = Some(99);
        pieces[neighbour].stuck_group = Some(99);
    }
}

impl LoopIo for CarriedAgainstNeighbour {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.board.observe()
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        let result = self.board.run_skill(request)?;
        if request.kind() == Some(SkillKind::Cut) && result.board_reached && !self.carried {
            self.carried = true;
            self.carry();
        }
        Ok(result)
    }
}

/// An apple beside a small piece of apple, asked for four pieces: the
/// first cut's right half comes to rest against the small piece, and the
/// camera shows the left half alone and one mask with the area of the
/// other half and the small piece. The loop splits that mask at its waist
/// (three pieces, as one cut of two should make) instead of disturbing a
/// cut that did split, and its next cut takes one piece, not the two in
/// one mask.
#[test]
fn a_half_carried_against_a_neighbour_is_split_from_it_not_disturbed() {
    let neighbour_xy = [0.06, 0.0];
    let small = ellipse(FoodClass::Apple, neighbour_xy, FRAC_PI_2, 0.02, 0.015, 24);
    let mut io = CarriedAgainstNeighbour {
        board: FakeBoard::new(vec![apple([-0.03, 0.0]), small], Script::default()),
        neighbour_xy,
        carried: false,
    };
    let config = LoopConfig {
        trust_cut_record: true,
        ..LoopConfig::default()
    };
    let (report, events) = run_with(
        &mut io,
        &[goal(FoodClass::Apple, 4, CutStyle::Even)],
        config,
    );
    let report = report.expect("the run completes");
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(io.board.true_count(FoodClass::Apple), 4, "{events:#?}");
    assert_eq!(report.actions.cut, 2, "{events:#?}");
    assert_eq!(report.actions.disturb, 0, "{events:#?}");
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::CutMerged { .. })),
        "{events:#?}"
    );
}

/// A thin carrot (7 cm by 3 cm) for lengthwise cuts: shorter than the blade.
fn thin_carrot() -> Piece {
    ellipse(FoodClass::Carrot, [0.0, 0.0], 0.0, 0.07, 0.015, 24)
}

/// The loop on `io` for one lengthwise carrot goal of 2 pieces, trusting
/// the cut record after `max_disturbs` attempts to part its pieces.
fn halve_carrot_lengthwise(io: &mut dyn LoopIo, max_disturbs: u32) -> (LoopReport, Vec<RunEvent>) {
    let config = LoopConfig {
        max_disturbs,
        trust_cut_record: true,
        ..LoopConfig::default()
    };
    let chop = ChopLoop::new(config, BoardGeometry::default()).unwrap();
    let mut events: Vec<RunEvent> = Vec::new();
    let report = chop
        .run(
            &[goal(FoodClass::Carrot, 2, CutStyle::Long)],
            io,
            &mut events,
        )
        .expect("runs");
    (report, events)
}

fn counted_as_roll(n: &Note) -> bool {
    matches!(n, Note::CutNotCounted { reason } if reason.contains("counted as a roll"))
}

/// A carrot whose halves stay glued through the disturbs still lies across
/// the cut's line: the cut counts by the record, and is not made again.
#[test]
fn glued_carrot_halves_across_the_cut_line_count_by_the_record() {
    let script = Script {
        stuck_cuts: 1,
        ..Script::default()
    };
    let mut glued = GlueAfterDisturb {
        board: FakeBoard::new(vec![thin_carrot()], script),
    };
    let (report, events) = halve_carrot_lengthwise(&mut glued, 2);
    let notes = notes(&events);
    assert!(!notes.iter().any(|n| counted_as_roll(n)), "{events:#?}");
    assert!(
        notes
            .iter()
            .any(|n| matches!(n, Note::CountFromRecord { .. })),
        "{events:#?}"
    );
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.cut, 1);
    assert_eq!(glued.board.true_count(FoodClass::Carrot), 2);
}

/// A carrot that rolled only 2 cm (away from the blade's slide, which this
/// fake does not push with), its outline still by the cut, reads as stuck
/// halves; after the disturbs it lies beside the cut's line, not across it,
/// so the cut is taken for a roll and made again.
#[test]
fn a_carrot_that_rolled_a_little_is_cut_again_after_the_disturbs() {
    let script = Script {
        rolls: 1,
        roll_distance_m: Some(-0.02),
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![thin_carrot()], script);
    let (report, events) = halve_carrot_lengthwise(&mut board, 2);
    let notes = notes(&events);
    assert!(notes.iter().any(|n| counted_as_roll(n)), "{events:#?}");
    assert!(
        !notes
            .iter()
            .any(|n| matches!(n, Note::CountFromRecord { .. })),
        "{events:#?}"
    );
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.cut, 2);
    assert_eq!(board.true_count(FoodClass::Carrot), 2);
}

/// A board whose first cut's halves fall apart, one of them (on the blade
/// slide's side) never seen again: the other lies 1.5 cm off the cut's
/// line, clear of it, as a rolled piece would.
struct HalfUnseenAfterTheCut {
    board: FakeBoard,
    /// The unseen half's centroid, once the cut has split the piece.
    hidden_at: Option<[f64; 2]>,
}

impl LoopIo for HalfUnseenAfterTheCut {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        let d = self.board.observe()?;
        let Some(h) = self.hidden_at else {
            return Ok(d);
        };
        Ok(without_pieces_near(&d, h, 0.01))
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        let result = self.board.run_skill(request)?;
        if request.kind() == Some(SkillKind::Cut)
            && self.hidden_at.is_none()
            && self.board.true_count(FoodClass::Carrot) == 2
        {
            // This fake's blade slides along +normal (see the test of a
            // carrot that rolled a little): the half on that side is the
            // one unseen, the other falls 1.5 cm the other way.
            let normal = unit(request.angle_rad + FRAC_PI_2);
            for piece in &mut self.board.pieces {
                let c = polygon_centroid(&piece.polygon);
                if dot(c, normal) > dot(request.target_board_m, normal) {
                    self.hidden_at = Some(c);
                } else {
                    translate(&mut piece.polygon, [-0.015 * normal[0], -0.015 * normal[1]]);
                }
            }
        }
        Ok(result)
    }
}

/// A carrot halved lengthwise whose halves fall apart, one of them unseen:
/// the piece by the cut is half the carrot's area, not a whole carrot
/// rolled off the blade, so the cut counts (by the record, once the
/// disturbs find nothing to part) and is not made again.
#[test]
fn a_half_by_the_cut_with_the_other_unseen_counts_the_cut() {
    let mut io = HalfUnseenAfterTheCut {
        board: FakeBoard::new(vec![thin_carrot()], Script::default()),
        hidden_at: None,
    };
    let (report, events) = halve_carrot_lengthwise(&mut io, 2);
    let notes = notes(&events);
    assert!(io.hidden_at.is_some(), "the cut split the carrot");
    assert!(
        !notes.iter().any(|n| matches!(n, Note::RolledAway { .. })),
        "{events:#?}"
    );
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.cut, 1);
    assert_eq!(io.board.true_count(FoodClass::Carrot), 2);
}

/// A board whose disturbs part nothing and, once a push has moved the
/// pieces, stop on the reflex: the blade, lowered where the seam was, meets
/// the top of a piece the push moved under it.
struct ReflexAfterPush {
    board: FakeBoard,
    pushed: bool,
}

impl LoopIo for ReflexAfterPush {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.board.observe()
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        match request.kind() {
            Some(SkillKind::Disturb) => {
                self.board.requests.push(*request);
                let mut r = FakeBoard::result(SkillKind::Disturb, false);
                if self.pushed {
                    r.state = SkillState::Failed;
                    r.failure = SkillFailure::Reflex;
                    r.detail = "unexpected contact: 40 N external force".into();
                }
                Ok(r)
            }
            Some(SkillKind::Push) => {
                self.pushed = true;
                self.board.run_skill(request)
            }
            _ => self.board.run_skill(request),
        }
    }
}

/// Only the first look into the cut, before a separating push moved its
/// pieces off the line, can find it uncut: a disturb stopped by a piece
/// after the push says nothing about the cut, which counts by the record
/// and is not made again.
#[test]
fn a_disturb_stopped_after_a_separating_push_does_not_uncount_the_cut() {
    let script = Script {
        stuck_cuts: 1,
        ..Script::default()
    };
    let mut io = ReflexAfterPush {
        board: FakeBoard::new(vec![thin_carrot()], script),
        pushed: false,
    };
    let (report, events) = halve_carrot_lengthwise(&mut io, 3);
    assert_eq!(
        requests_of(&io.board, SkillKind::Disturb).len(),
        2,
        "{events:#?}"
    );
    let notes = notes(&events);
    assert!(
        !notes
            .iter()
            .any(|n| matches!(n, Note::CutNotCounted { .. })),
        "{events:#?}"
    );
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.cut, 1);
    assert_eq!(io.board.true_count(FoodClass::Carrot), 2);
}

#[test]
fn a_cut_that_misses_the_board_is_retried_not_counted() {
    let script = Script {
        board_misses: 1,
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.cut, 2);
    assert_eq!(report.goals[0].cuts_counted, 1);
    assert_eq!(
        report.actions.disturb, 0,
        "a missed cut is not taken for stuck pieces"
    );
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::CutNotCounted { .. }))
    );
    assert_eq!(board.true_count(FoodClass::Apple), 2);

    // Always missing: given up after the retries.
    let script = Script {
        board_misses: 100,
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], script);
    let (report, _) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(
        report.goals[0].outcome,
        GoalOutcome::Unreachable {
            reason: Unreachable::BoardNotReached { attempts: 3 }
        }
    );
    assert_eq!(report.actions.cut, 3);
}

/// The blade stops above the board on the largest piece (on something
/// under it): the same cut would stop there again, so the next cut is on
/// the other piece.
#[test]
fn a_cut_that_missed_the_board_is_followed_by_one_on_another_piece() {
    let other = ellipse(FoodClass::Apple, [0.1, -0.12], 0.0, 0.03, 0.025, 24);
    let pieces = vec![apple_wedge([-0.05, 0.05]), other];
    let script = Script {
        board_misses: 1,
        ..Script::default()
    };
    let mut board = FakeBoard::new(pieces, script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 3, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Apple), 3);
    let cuts = requests_of(&board, SkillKind::Cut);
    assert_eq!(cuts.len(), 2, "{cuts:?}");
    assert!(
        cuts[0].target_board_m[1] > 0.0,
        "the largest first: {cuts:?}"
    );
    assert!(
        cuts[1].target_board_m[1] < -0.05,
        "then the other: {cuts:?}"
    );
}

/// The blade stops above the board on the largest piece once, and the only
/// other piece is too thin for a long cut: the refusal is no reason to give
/// up, so the missed piece is cut again (its retries allow it).
#[test]
fn a_missed_piece_is_cut_again_when_every_other_piece_is_refused() {
    // 12 mm wide: halves of 6 mm, under the 10 mm minimum.
    let thin = ellipse(FoodClass::Cucumber, [0.08, -0.12], 0.0, 0.05, 0.006, 24);
    let half = ellipse(FoodClass::Cucumber, [-0.05, 0.08], 0.0, 0.06, 0.02, 24);
    let pieces = vec![half, thin];
    let script = Script {
        board_misses: 1,
        ..Script::default()
    };
    let mut board = FakeBoard::new(pieces, script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Cucumber, 3, CutStyle::Long)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Cucumber), 3);
    let cuts = requests_of(&board, SkillKind::Cut);
    assert_eq!(cuts.len(), 2, "{cuts:?}");
    assert!(
        cuts.iter().all(|c| c.target_board_m[1] > 0.0),
        "both on the large piece: {cuts:?}"
    );
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::PieceRefused { .. })),
        "{events:#?}"
    );
}

/// A board where every cut whose blade goes down within 3 cm of `at` stops
/// above the board (something under the piece there holds it up).
struct HeldUpAt {
    board: FakeBoard,
    at: [f64; 2],
}

impl LoopIo for HeldUpAt {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        self.board.observe()
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        let xy = request.target_board_m;
        if request.kind() == Some(SkillKind::Cut)
            && (xy[0] - self.at[0]).hypot(xy[1] - self.at[1]) < 0.03
        {
            self.board.requests.push(*request);
            return Ok(FakeBoard::result(SkillKind::Cut, false));
        }
        self.board.run_skill(request)
    }
}

/// The big apple's path is blocked (by a cucumber, no push allowed), and
/// the larger of two small apples in the open holds the blade up: the
/// next clear piece is cut instead of the one the blade stopped on.
#[test]
fn a_piece_the_blade_stopped_on_is_not_the_clear_one_cut_instead() {
    let held = ellipse(FoodClass::Apple, [0.1, -0.15], 0.0, 0.03, 0.025, 24);
    let other = ellipse(FoodClass::Apple, [-0.1, -0.15], 0.0, 0.025, 0.02, 24);
    let pieces = vec![
        apple_wedge([0.0, 0.0]),
        cucumber([0.0, 0.07], 0.0),
        held,
        other,
    ];
    let mut io = HeldUpAt {
        board: FakeBoard::new(pieces, Script::default()),
        at: [0.1, -0.15],
    };
    let (report, events) = run_without_pushes(&mut io, goal(FoodClass::Apple, 4, CutStyle::Even));
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    let cuts = requests_of(&io.board, SkillKind::Cut);
    let on_held = cuts.iter().filter(|c| c.target_board_m[0] > 0.05).count();
    assert_eq!(on_held, 1, "the held piece is tried once: {cuts:?}");
    assert!(
        cuts.iter().any(|c| c.target_board_m[0] < -0.05),
        "the other small apple is cut: {cuts:?}"
    );
}

#[test]
fn a_target_below_the_board_count_is_an_error_before_acting() {
    let pieces = vec![apple([-0.08, 0.0]), apple([0.08, 0.0]), apple([0.0, 0.12])];
    let mut board = FakeBoard::new(pieces, Script::default());
    let (r, events) = run_with(
        &mut board,
        &[
            goal(FoodClass::Cucumber, 0, CutStyle::Even),
            goal(FoodClass::Apple, 2, CutStyle::Even),
        ],
        LoopConfig::default(),
    );
    match r {
        Err(LoopError::TargetBelowBoard {
            food,
            target,
            observed,
        }) => {
            assert_eq!((food.as_str(), target, observed), ("apple", 2, 3));
        }
        other => panic!("{other:?}"),
    }
    assert!(board.requests.is_empty(), "nothing moved");
    assert_eq!(board.observations, 1);
    assert!(matches!(events.last(), Some(RunEvent::Aborted { .. })));
}

/// Two cucumbers, the larger longer (20 cm) than the blade can cut
/// lengthwise in one press, asked for three long pieces: the larger one's
/// cut is refused, and the loop cuts the shorter one instead of giving up.
#[test]
fn a_piece_whose_cut_is_refused_gives_way_to_one_that_can_be_cut() {
    let long = cucumber([0.0, 0.07], 0.0);
    let short = ellipse(FoodClass::Cucumber, [0.0, -0.07], 0.0, 0.06, 0.02, 24);
    let mut board = FakeBoard::new(vec![long, short], Script::default());
    let (report, events) = run(&mut board, &[goal(FoodClass::Cucumber, 3, CutStyle::Long)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached, "{events:#?}");
    assert_eq!(board.true_count(FoodClass::Cucumber), 3);
    assert_eq!(report.actions.cut, 1);
    let cut = requests_of(&board, SkillKind::Cut)[0];
    assert!(cut.target_board_m[1] < 0.0, "the short one is cut: {cut:?}");
    assert!(
        notes(&events).iter().any(|n| matches!(
            n,
            Note::PieceRefused {
                refusal: CutRefusal::ChordLongerThanBlade { .. },
                ..
            }
        )),
        "{events:#?}"
    );
}

#[test]
fn a_cut_below_the_minimum_piece_size_is_refused_per_goal() {
    // A 1.6 cm thick carrot stick cut lengthwise would leave 8 mm strips;
    // the apple goal after it is still worked on.
    let carrot = ellipse(FoodClass::Carrot, [0.0, 0.12], 0.0, 0.07, 0.008, 24);
    let mut board = FakeBoard::new(vec![carrot, apple([0.0, -0.05])], Script::default());
    let (report, _) = run(
        &mut board,
        &[
            goal(FoodClass::Carrot, 2, CutStyle::Long),
            goal(FoodClass::Apple, 2, CutStyle::Even),
        ],
    );
    match &report.goals[0].outcome {
        GoalOutcome::Unreachable {
            reason:
                Unreachable::CutRefused {
                    refusal:
                        CutRefusal::PieceTooSmall {
                            thickness_m,
                            min_thickness_m,
                            ..
                        },
                },
        } => assert!(thickness_m < min_thickness_m, "{thickness_m}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(board.true_count(FoodClass::Carrot), 1, "not attempted");
    assert_eq!(report.goals[1].outcome, GoalOutcome::Reached);
    assert_eq!(board.true_count(FoodClass::Apple), 2);
    assert!(!report.all_reached());
}

#[test]
fn a_target_that_rolls_away_from_the_cut_is_re_planned_not_disturbed() {
    let script = Script {
        rolls: 1,
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert_eq!(report.actions.disturb, 0);
    assert_eq!(report.actions.cut, 2);
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::RolledAway { .. }))
    );
    let cuts = requests_of(&board, SkillKind::Cut);
    // The second cut follows the apple 5 cm across the first cut's line.
    assert!((cuts[1].target_board_m[0] - cuts[0].target_board_m[0]).abs() > 0.04);
    assert_eq!(board.true_count(FoodClass::Apple), 2);
}

#[test]
fn a_target_dragged_by_a_push_is_cut_where_it_now_is() {
    let pieces = vec![apple_wedge([0.0, 0.0]), cucumber([0.0, 0.07], 0.0)];
    let script = Script {
        drag_after_push: Some((FoodClass::Apple, [-0.03, -0.02], 1)),
        ..Script::default()
    };
    let mut board = FakeBoard::new(pieces, script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert!(
        notes(&events)
            .iter()
            .any(|n| matches!(n, Note::TargetMoved { .. }))
    );
    let cut = requests_of(&board, SkillKind::Cut)[0];
    assert!(
        (cut.target_board_m[0] + 0.03).abs() < 2e-3 && (cut.target_board_m[1] + 0.02).abs() < 2e-3,
        "cut at the moved apple: {:?}",
        cut.target_board_m
    );
    assert_eq!(report.actions.cut, 1);
    assert_eq!(board.true_count(FoodClass::Cucumber), 1);
}

/// A board whose observe moves after the first stop as `failure` does:
/// the arm is stopped on its way to the observing pose.
struct ObserveMoveStops {
    board: FakeBoard,
    failure: SkillFailure,
}

impl LoopIo for ObserveMoveStops {
    fn observe(&mut self) -> Result<Detections, LoopIoError> {
        if self.board.observations == 0 {
            return self.board.observe();
        }
        self.board.observations += 1;
        Err(LoopIoError::ObserveMoveStopped {
            failure: self.failure,
            detail: "unexpected contact: 60 N external force".into(),
        })
    }

    fn run_skill(&mut self, request: &SkillRequest) -> Result<SkillResult, LoopIoError> {
        self.board.run_skill(request)
    }
}

/// An observe move stopped on contact ends the run at once: the same move
/// would press into the same thing. One that ran out of time is retried.
#[test]
fn an_observe_move_stopped_on_contact_stops_the_run_without_retrying() {
    let goals = [goal(FoodClass::Apple, 2, CutStyle::Even)];
    let mut io = ObserveMoveStops {
        board: FakeBoard::new(vec![apple([0.0, 0.0])], Script::default()),
        failure: SkillFailure::Reflex,
    };
    let (r, _) = run_with(&mut io, &goals, LoopConfig::default());
    assert!(
        matches!(r, Err(LoopError::Observe { attempts: 1, .. })),
        "{r:?}"
    );
    assert_eq!(io.board.observations, 2);

    io = ObserveMoveStops {
        board: FakeBoard::new(vec![apple([0.0, 0.0])], Script::default()),
        failure: SkillFailure::Timeout,
    };
    let (r, _) = run_with(&mut io, &goals, LoopConfig::default());
    assert!(
        matches!(r, Err(LoopError::Observe { attempts: 3, .. })),
        "{r:?}"
    );
}

#[test]
fn a_timed_out_observation_is_retried_and_the_budget_bounds_the_run() {
    let script = Script {
        observe_timeouts: 1,
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], script);
    let (report, events) = run(&mut board, &[goal(FoodClass::Apple, 2, CutStyle::Even)]);
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, RunEvent::ObserveFailed { attempt: 1, .. }))
    );
    assert_eq!(report.actions.observe, 3, "failed + first + after the cut");

    // Timeouts beyond the retries stop the run with an error.
    let script = Script {
        observe_timeouts: 10,
        ..Script::default()
    };
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], script);
    let (r, _) = run_with(
        &mut board,
        &[goal(FoodClass::Apple, 2, CutStyle::Even)],
        LoopConfig::default(),
    );
    assert!(matches!(r, Err(LoopError::Observe { attempts: 3, .. })));

    // A budget of 4 actions allows observe + cut + observe, not the next cut.
    let mut board = FakeBoard::new(vec![apple([0.0, 0.0])], Script::default());
    let config = LoopConfig {
        max_actions: 4,
        ..LoopConfig::default()
    };
    let (r, _) = run_with(
        &mut board,
        &[goal(FoodClass::Apple, 4, CutStyle::Even)],
        config,
    );
    let report = r.expect("runs");
    assert_eq!(report.goals[0].outcome, GoalOutcome::BudgetExhausted);
    assert!(report.actions.total() <= 4);
    assert_eq!(report.actions.cut, 1);
}

#[test]
fn the_record_replays_the_same_plans() {
    let pieces = vec![apple_wedge([0.0, 0.0]), cucumber([0.0, 0.07], 0.0)];
    let mut board = FakeBoard::new(pieces, Script::default());
    let chop = ChopLoop::new(LoopConfig::default(), BoardGeometry::default()).unwrap();
    let mut sink = JsonLinesSink::new(Vec::new());
    let goals = [goal(FoodClass::Apple, 4, CutStyle::Even)];
    let report = chop.run(&goals, &mut board, &mut sink).expect("runs");
    assert_eq!(report.goals[0].outcome, GoalOutcome::Reached);
    let bytes = sink.into_inner();
    let events = read_record(bytes.as_slice()).expect("the record reads back");
    assert!(matches!(events.first(), Some(RunEvent::Started { .. })));
    match events.last() {
        Some(RunEvent::Finished { report: r }) => assert_eq!(r, &report),
        other => panic!("{other:?}"),
    }
    // Re-plan every decision from the observation before it.
    let mut last_seen: Option<&Detections> = None;
    let mut decisions = 0;
    for e in &events {
        match e {
            RunEvent::Observation(o) => last_seen = Some(&o.detections),
            RunEvent::Decision(d) => {
                let seen = last_seen.expect("observed before deciding");
                let again = plan_cut(seen, FoodClass::Apple, CutStyle::Even, chop.config())
                    .map(|p| place_blade(&p, seen, &BoardGeometry::default(), chop.config()))
                    .expect("plans again");
                assert_eq!(again, d.cut);
                decisions += 1;
            }
            _ => {}
        }
    }
    assert!(decisions >= 3);
    // Writing the events read back gives the same bytes.
    let mut again = JsonLinesSink::new(Vec::new());
    for e in &events {
        again.record(e).unwrap();
    }
    assert_eq!(again.into_inner(), bytes);
}

/// The same small roll, with disturbs that turn the whole carrot across the
/// cut's line: where it lay is judged on the first look after the cut, so
/// the cut is still taken for a roll.
#[test]
fn a_carrot_that_rolled_a_little_and_was_turned_by_the_disturbs_is_cut_again() {
    let script = Script {
        rolls: 1,
        roll_distance_m: Some(-0.02),
        ..Script::default()
    };
    let mut turning = TurnOnDisturb {
        board: FakeBoard::new(vec![thin_carrot()], script),
    };
    let (report, events) = halve_carrot_lengthwise(&mut turning, 2);
    assert!(
        notes(&events).iter().any(|n| counted_as_roll(n)),
        "{events:#?}"
    );
    assert_eq!(report.actions.cut, 2, "{events:#?}");
    assert_eq!(turning.board.true_count(FoodClass::Carrot), 2);
}

/// A square crumb of `food`, 6 mm a side, centred at `c`.
fn crumb(food: FoodClass, c: [f64; 2]) -> Piece {
    let h = 0.003;
    Piece {
        food,
        polygon: vec![
            [c[0] - h, c[1] - h],
            [c[0] + h, c[1] - h],
            [c[0] + h, c[1] + h],
            [c[0] - h, c[1] + h],
        ],
        stuck_group: None,
        anchored: false,
    }
}

#[test]
fn a_scene_fuller_than_the_message_is_reported_as_possibly_miscounted() {
    let mut pieces = vec![apple([-0.05, 0.0])];
    pieces.extend((0..23).map(|i| {
        crumb(
            FoodClass::Carrot,
            [
                0.13 + f64::from(i % 2) * 0.02,
                -0.22 + f64::from(i / 2) * 0.04,
            ],
        )
    }));
    let mut board = FakeBoard::new(pieces, Script::default());
    let (result, events) = run_with(
        &mut board,
        &[goal(FoodClass::Apple, 2, CutStyle::Even)],
        LoopConfig::default(),
    );
    let report = result.expect("the run completes");
    assert!(report.truncated_observations >= 1, "{events:#?}");
    assert!(
        report
            .shortfalls()
            .iter()
            .any(|l| l.contains("counts may be low")),
        "{:?}",
        report.shortfalls()
    );
    // The record carries the flag with every truncated observation.
    assert!(events.iter().any(|e| matches!(
        e,
        RunEvent::Observation(o) if o.detections.objects_dropped_over_capacity > 0
    )));
}
