//! Acceptance tests of the board world: cutting, pushing, walls, failure
//! modes, scene files and random scenes. The blade is driven here by small
//! kinematic or compliant drivers, as the arm model would drive it.

use proptest::prelude::*;
use robochop_hil::board_world::geometry::{convex_polygons_separated, transform_polygon};
use robochop_hil::board_world::{
    BladeContact, BladeState, BoardWorld, FailureModes, PieceId, WorldConfig,
};
use robochop_hil::produce::{
    FoodDimensions, PieceShape, fraction_piece, polygon_centroid, signed_area,
};
use robochop_hil::scene::{RandomSceneConfig, SceneError, SceneSpec};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::food::FoodClass;

const DT: f64 = 0.001;
const BLADE_LEN_M: f64 = 0.18;
const BLADE_T_M: f64 = 0.002;

fn blade(x: f64, y: f64, z: f64, yaw: f64, v: [f64; 3]) -> BladeState {
    BladeState {
        edge_centre_board_m: [x, y, z],
        yaw_rad: yaw,
        velocity_board_m_s: v,
        length_m: BLADE_LEN_M,
        thickness_m: BLADE_T_M,
    }
}

fn world(modes: FailureModes, seed: u64) -> BoardWorld {
    BoardWorld::new(
        BoardGeometry::default(),
        WorldConfig {
            failure_modes: modes,
            ..WorldConfig::default()
        },
        seed,
    )
}

fn whole(food: FoodClass) -> PieceShape {
    PieceShape::whole(food, FoodDimensions::nominal_shape(food))
}

fn centroid_of(w: &BoardWorld, id: PieceId) -> [f64; 2] {
    let i = w
        .pieces()
        .iter()
        .position(|p| p.id == id)
        .expect("piece exists");
    polygon_centroid(&w.footprint_board_m(i))
}

/// What a descent saw.
#[derive(Default)]
struct Trace {
    max_fz_n: f64,
    /// Vertical force samples while the edge was in flesh.
    fz_in_produce_n: Vec<f64>,
    events: Vec<robochop_hil::board_world::CutEvent>,
    reached_board: bool,
}

impl Trace {
    fn record(&mut self, c: &BladeContact) {
        self.max_fz_n = self.max_fz_n.max(c.force_on_blade_board_n[2]);
        if c.in_produce {
            self.fz_in_produce_n.push(c.force_on_blade_board_n[2]);
        }
        self.reached_board |= c.touching_board;
        self.events.extend(c.cuts.iter().copied());
    }
}

/// Kinematic descent at `speed` from `z0` down to just below the board
/// surface (a position-controlled arm pressing until the board).
fn descend(w: &mut BoardWorld, x: f64, y: f64, yaw: f64, z0: f64, speed: f64) -> Trace {
    let mut t = Trace::default();
    let mut z = z0;
    let z_end = -0.0002;
    while z > z_end {
        z = (z - speed * DT).max(z_end);
        let c = w.step(DT, Some(&blade(x, y, z, yaw, [0.0, 0.0, -speed])));
        t.record(&c);
    }
    // Hold on the board a moment.
    for _ in 0..20 {
        let c = w.step(DT, Some(&blade(x, y, z_end, yaw, [0.0; 3])));
        t.record(&c);
    }
    t
}

fn lift(w: &mut BoardWorld, x: f64, y: f64, yaw: f64, from_z: f64, to_z: f64) {
    let mut z = from_z;
    while z < to_z {
        z += 0.1 * DT;
        w.step(DT, Some(&blade(x, y, z, yaw, [0.0, 0.0, 0.1])));
    }
}

fn settle(w: &mut BoardWorld, seconds: f64) {
    for _ in 0..(seconds / DT) as usize {
        w.step(DT, None);
    }
}

/// Compliant driver: the blade presses down with `force_n` through a
/// damper (an impedance-controlled arm with a force limit). Returns the
/// trace after `seconds`.
fn press_with_force(
    w: &mut BoardWorld,
    x: f64,
    y: f64,
    z0: f64,
    force_n: f64,
    seconds: f64,
) -> Trace {
    let damping = 800.0; // N s/m: free descent at force/damping
    let mut t = Trace::default();
    let mut z = z0;
    let mut vz = 0.0;
    for _ in 0..(seconds / DT) as usize {
        let c = w.step(DT, Some(&blade(x, y, z, 0.0, [0.0, 0.0, vz])));
        t.record(&c);
        vz = ((c.force_on_blade_board_n[2] - force_n) / damping).clamp(-0.1, 0.1);
        z += vz * DT;
    }
    t
}

#[test]
fn a_blade_pressed_to_the_board_splits_an_apple_in_two() {
    let mut w = world(FailureModes::none(), 1);
    let id = w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    let area0 = w.truth().pieces[0].area_m2;
    let t = descend(&mut w, 0.0, 0.0, 0.3, 0.10, 0.05);
    let splits: Vec<_> = t.events.iter().filter(|e| !e.rolled).collect();
    assert_eq!(splits.len(), 1, "one cut: {:?}", t.events);
    assert_eq!(splits[0].parent, id);
    assert_eq!(w.pieces().len(), 2);
    let truth = w.truth();
    let area_sum: f64 = truth.pieces.iter().map(|p| p.area_m2).sum();
    assert!(
        (area_sum - area0).abs() / area0 < 1e-6,
        "{area_sum} vs {area0}"
    );
    let frac: f64 = truth.pieces.iter().map(|p| p.fraction_of_whole).sum();
    assert!((frac - 1.0).abs() < 0.01, "{frac}");
    // The force during the cut is in the tens of newtons: the plateau and the peak.
    let n = t.fz_in_produce_n.len();
    assert!(n > 100, "the blade spent time in the flesh ({n} steps)");
    let mid = t.fz_in_produce_n[n / 2];
    assert!((30.0..90.0).contains(&mid), "mid-cut force {mid} N");
    let peak_in_produce = t.fz_in_produce_n.iter().copied().fold(0.0, f64::max);
    assert!(
        (40.0..100.0).contains(&peak_in_produce),
        "peak {peak_in_produce} N"
    );
    assert!(t.reached_board);
    // After lifting, the halves have slid apart a little and do not overlap.
    lift(&mut w, 0.0, 0.0, 0.3, -0.0002, 0.1);
    settle(&mut w, 0.5);
    let fps: Vec<_> = (0..2).map(|i| w.footprint_board_m(i)).collect();
    assert!(
        convex_polygons_separated(&fps[0], &fps[1], 0.002),
        "a visible gap between the halves"
    );
    assert!(
        w.pieces().iter().all(|p| p.velocity_board == [0.0; 3]),
        "friction stopped them"
    );
}

#[test]
fn pressing_below_the_cutting_force_never_cuts() {
    let mut w = world(FailureModes::none(), 2);
    w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    let fracture = WorldConfig::default().cutting.apple.fracture_force_n;
    let t = press_with_force(&mut w, 0.0, 0.0, 0.09, 0.8 * fracture, 3.0);
    assert!(
        !t.fz_in_produce_n.is_empty(),
        "the blade did press on the apple"
    );
    assert!(t.events.is_empty(), "no cut: {:?}", t.events);
    assert_eq!(w.pieces().len(), 1);
    assert!(t.max_fz_n < fracture, "{} N", t.max_fz_n);
    // The same driver with enough force cuts it: the test can tell the two apart.
    let mut w = world(FailureModes::none(), 2);
    w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    let t = press_with_force(&mut w, 0.0, 0.0, 0.09, 100.0, 3.0);
    assert_eq!(t.events.iter().filter(|e| !e.rolled).count(), 1);
    assert_eq!(w.pieces().len(), 2);
}

/// Slide the blade along +y (its long axis along x) with the edge at `z`,
/// at most `travel` metres, stopping when the sideways force exceeds
/// `force_limit_n` (a compliant arm). Returns the largest sideways force.
fn slide_y(
    w: &mut BoardWorld,
    x: f64,
    y0: f64,
    z: f64,
    travel: f64,
    force_limit_n: f64,
) -> (f64, f64, f64) {
    let speed = 0.05;
    let mut y = y0;
    let mut fy_min: f64 = 0.0;
    let mut last_f = 0.0;
    while y < y0 + travel {
        let c = w.step(DT, Some(&blade(x, y, z, 0.0, [0.0, speed, 0.0])));
        fy_min = fy_min.min(c.force_on_blade_board_n[1]);
        last_f = c.force_on_blade_board_n[0].hypot(c.force_on_blade_board_n[1]);
        if last_f > force_limit_n {
            break;
        }
        y += speed * DT;
    }
    (y, fy_min, last_f)
}

#[test]
fn a_sideways_slide_pushes_a_cucumber() {
    let mut w = world(FailureModes::none(), 3);
    let id = w.add_piece(whole(FoodClass::Cucumber), [0.0, 0.0, 0.0]);
    let c0 = centroid_of(&w, id);
    // Blade parallel to the cucumber, 4 cm to its right, edge 1 cm above the board.
    let (_, fy_min, _) = slide_y(&mut w, 0.0, -0.04, 0.01, 0.06, f64::INFINITY);
    lift(&mut w, 0.0, 0.02, 0.0, 0.01, 0.1);
    settle(&mut w, 1.0);
    let c1 = centroid_of(&w, id);
    assert!(c1[1] - c0[1] > 0.03, "pushed {} m", c1[1] - c0[1]);
    assert!(
        (c1[0] - c0[0]).abs() < 0.01,
        "sideways drift {} m",
        c1[0] - c0[0]
    );
    assert!(
        fy_min < -0.1 && fy_min > -20.0,
        "the cucumber pushes back on the blade: {fy_min} N"
    );
    assert_eq!(w.pieces().len(), 1, "pushing does not cut");
    // Friction stopped it and it stays stopped (not pushed back).
    settle(&mut w, 0.3);
    assert_eq!(centroid_of(&w, id), c1);
    assert_eq!(w.pieces()[0].velocity_board, [0.0; 3]);
}

#[test]
fn a_piece_pushed_into_a_wall_stops_at_the_wall() {
    let mut w = world(FailureModes::none(), 4);
    let id = w.add_piece(whole(FoodClass::Cucumber), [0.0, 0.19, 0.0]);
    let hy = BoardGeometry::default().half_extents_m()[1];
    let (y_stop, _, last_f) = slide_y(&mut w, 0.0, 0.15, 0.01, 0.15, 15.0);
    assert!(
        last_f > 15.0,
        "the blade felt the wall through the cucumber ({last_f} N)"
    );
    assert!(
        y_stop < hy - 0.03,
        "the blade stopped short of the wall at y = {y_stop}"
    );
    let i = w
        .pieces()
        .iter()
        .position(|p| p.id == id)
        .expect("still there");
    let max_y = w
        .footprint_board_m(i)
        .iter()
        .map(|p| p[1])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(max_y <= hy + 0.002, "not through the wall: {max_y}");
    assert!(max_y > hy - 0.003, "it reached the wall: {max_y}");
}

#[test]
fn stuck_halves_stay_together_until_the_blade_goes_back_into_the_gap() {
    let mut w = world(FailureModes::stuck_only(1.0), 5);
    w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    let t = descend(&mut w, 0.0, 0.0, 0.0, 0.10, 0.05);
    assert_eq!(t.events.len(), 1);
    assert!(t.events[0].stuck);
    lift(&mut w, 0.0, 0.0, 0.0, -0.0002, 0.1);
    settle(&mut w, 0.5);
    let groups: Vec<_> = w.pieces().iter().map(|p| p.stuck_group).collect();
    assert_eq!(groups.len(), 2);
    assert!(groups[0].is_some() && groups[0] == groups[1], "{groups:?}");
    let fps: Vec<_> = (0..2).map(|i| w.footprint_board_m(i)).collect();
    assert!(
        !convex_polygons_separated(&fps[0], &fps[1], 0.0005),
        "no gap between stuck halves"
    );
    // Disturb: back down into the cut.
    let mut separated = Vec::new();
    let mut z = 0.1;
    while z > 0.02 {
        z -= 0.05 * DT;
        let c = w.step(DT, Some(&blade(0.0, 0.0, z, 0.0, [0.0, 0.0, -0.05])));
        separated.extend(c.separated_groups);
    }
    assert_eq!(separated, vec![groups[0].expect("group")]);
    lift(&mut w, 0.0, 0.0, 0.0, 0.02, 0.1);
    settle(&mut w, 0.5);
    assert!(w.pieces().iter().all(|p| p.stuck_group.is_none()));
    let fps: Vec<_> = (0..2).map(|i| w.footprint_board_m(i)).collect();
    assert!(
        convex_polygons_separated(&fps[0], &fps[1], 0.003),
        "the halves came apart"
    );
    assert_eq!(
        w.truth().count(FoodClass::Apple),
        2,
        "stuck or not, two true pieces"
    );
}

#[test]
fn turning_the_blade_beside_a_stuck_group_shakes_it_apart() {
    let mut w = world(FailureModes::stuck_only(1.0), 6);
    w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    descend(&mut w, 0.0, 0.0, 0.0, 0.10, 0.05);
    lift(&mut w, 0.0, 0.0, 0.0, -0.0002, 0.1);
    assert!(w.pieces().iter().all(|p| p.stuck_group.is_some()));
    let r = 0.5
        * (FoodDimensions::of(FoodClass::Apple).length_m.0
            + FoodDimensions::of(FoodClass::Apple).length_m.1)
        / 2.0;
    let y = r + 0.006;
    // Lower beside the group (no overlap), hold still: nothing happens.
    let mut z = 0.1;
    while z > 0.02 {
        z -= 0.05 * DT;
        let c = w.step(DT, Some(&blade(0.0, y, z, 0.0, [0.0, 0.0, -0.05])));
        assert!(c.separated_groups.is_empty());
    }
    for _ in 0..200 {
        w.step(DT, Some(&blade(0.0, y, z, 0.0, [0.0; 3])));
    }
    assert!(
        w.pieces().iter().all(|p| p.stuck_group.is_some()),
        "a still blade does not disturb"
    );
    // Now wiggle: +20 degrees at 1 rad/s.
    let mut yaw = 0.0;
    let mut separated = false;
    while yaw < 20f64.to_radians() {
        yaw += 1.0 * DT;
        separated |= !w
            .step(DT, Some(&blade(0.0, y, z, yaw, [0.0; 3])))
            .separated_groups
            .is_empty();
    }
    assert!(separated);
    assert!(w.pieces().iter().all(|p| p.stuck_group.is_none()));
}

#[test]
fn pushing_a_stuck_group_sideways_frees_its_pieces() {
    let mut w = world(FailureModes::stuck_only(1.0), 12);
    w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    descend(&mut w, 0.0, 0.0, 0.0, 0.10, 0.05);
    lift(&mut w, 0.0, 0.0, 0.0, -0.0002, 0.1);
    assert!(w.pieces().iter().all(|p| p.stuck_group.is_some()));
    // Blade along x, lowered 6 cm to the right, slid left into the -y half.
    let mut separated = Vec::new();
    let mut y = -0.06;
    while y < -0.02 {
        let c = w.step(DT, Some(&blade(0.0, y, 0.01, 0.0, [0.0, 0.05, 0.0])));
        separated.extend(c.separated_groups);
        y += 0.05 * DT;
    }
    assert_eq!(separated.len(), 1, "the push freed the group");
    assert!(w.pieces().iter().all(|p| p.stuck_group.is_none()));
}

#[test]
fn a_lengthwise_cut_can_roll_a_cucumber_away_instead() {
    let mut w = world(FailureModes::roll_only(1.0), 7);
    let id = w.add_piece(whole(FoodClass::Cucumber), [0.0, 0.0, 0.0]);
    let c0 = centroid_of(&w, id);
    let t = descend(&mut w, 0.0, 0.003, 0.05, 0.06, 0.05);
    assert!(t.reached_board, "the blade reached the board");
    assert_eq!(w.pieces().len(), 1, "the piece count did not go up");
    assert_eq!(t.events.len(), 1, "{:?}", t.events);
    assert!(t.events[0].rolled && t.events[0].parent == id && t.events[0].children == [id, id]);
    lift(&mut w, 0.0, 0.003, 0.05, -0.0002, 0.1);
    settle(&mut w, 1.0);
    let c1 = centroid_of(&w, id);
    let d = [c1[0] - c0[0], c1[1] - c0[1]];
    assert!(
        d[1].abs() > 0.01 && d[1].abs() < 0.05,
        "rolled sideways: {d:?}"
    );
    assert!(
        d[1] < 0.0,
        "away from the blade, towards its bulk (blade at +3 mm): {d:?}"
    );
    assert!(d[0].abs() < 0.005, "{d:?}");
    // Without the roll mode the same cut splits it lengthwise.
    let mut w = world(FailureModes::none(), 7);
    w.add_piece(whole(FoodClass::Cucumber), [0.0, 0.0, 0.0]);
    let t = descend(&mut w, 0.0, 0.003, 0.05, 0.06, 0.05);
    assert_eq!(t.events.iter().filter(|e| !e.rolled).count(), 1);
    assert_eq!(w.pieces().len(), 2);
}

/// Cut a cucumber lying along the +x wall crosswise, 3 cm off its centre;
/// returns the smaller child's area, what slipped and the centroid shift.
fn cut_beside_the_wall(modes: FailureModes) -> (f64, Vec<PieceId>, [f64; 2], f64) {
    let hx = BoardGeometry::default().half_extents_m()[0];
    let r = FoodDimensions::nominal_shape(FoodClass::Cucumber).max_radius_m();
    let x = hx - r - 0.004;
    let mut w = world(modes, 10);
    let id = w.add_piece(
        whole(FoodClass::Cucumber),
        [x, 0.0, core::f64::consts::FRAC_PI_2],
    );
    let c0 = centroid_of(&w, id);
    let mut slipped = Vec::new();
    let mut max_x = f64::NEG_INFINITY;
    let mut z = 0.05;
    while z > -0.0002 {
        z -= 0.05 * DT;
        let c = w.step(DT, Some(&blade(x, 0.03, z, 0.0, [0.0, 0.0, -0.05])));
        slipped.extend(c.slipped);
        for i in 0..w.pieces().len() {
            max_x = w
                .footprint_board_m(i)
                .iter()
                .map(|p| p[0])
                .fold(max_x, f64::max);
        }
    }
    let truth = w.truth();
    assert_eq!(truth.pieces.len(), 2, "the cut still happens");
    let small = truth
        .pieces
        .iter()
        .map(|p| p.area_m2)
        .fold(f64::INFINITY, f64::min);
    let total: f64 = truth.pieces.iter().map(|p| p.area_m2).sum();
    let c1 = [
        truth
            .pieces
            .iter()
            .map(|p| p.centroid_board_m[0] * p.area_m2)
            .sum::<f64>()
            / total,
        truth
            .pieces
            .iter()
            .map(|p| p.centroid_board_m[1] * p.area_m2)
            .sum::<f64>()
            / total,
    ];
    assert!(max_x <= hx + 0.001, "never through the wall: {max_x}");
    (small, slipped, [c1[0] - c0[0], c1[1] - c0[1]], max_x)
}

#[test]
fn a_cut_beside_a_wall_can_slip_the_piece_along_it() {
    let (small_ref, slipped_ref, shift_ref, _) = cut_beside_the_wall(FailureModes::none());
    assert!(slipped_ref.is_empty());
    assert!(shift_ref[1].abs() < 0.004, "{shift_ref:?}");
    let (small, slipped, shift, _) = cut_beside_the_wall(FailureModes::wall_slip_only(1.0));
    assert_eq!(slipped.len(), 1);
    // It slid along the wall towards its bulk (-y), so the blade cut nearer its +y end.
    assert!(shift[1] < -0.004 && shift[1] > -0.025, "slip {shift:?}");
    assert!(
        shift[0].abs() < 0.003,
        "along the wall, not away from it: {shift:?}"
    );
    let width = 2.0 * FoodDimensions::nominal_shape(FoodClass::Cucumber).max_radius_m();
    assert!(
        small < small_ref - 0.003 * width,
        "uneven cut: {small} vs {small_ref}"
    );
}

#[test]
fn a_blade_that_only_clips_an_edge_pushes_instead_of_cutting() {
    let mut w = world(FailureModes::none(), 8);
    let id = w.add_piece(whole(FoodClass::Apple), [0.0, 0.0, 0.0]);
    let r = FoodDimensions::nominal_shape(FoodClass::Apple).max_radius_m();
    let t = descend(&mut w, 0.0, r - 0.003, 0.0, 0.06, 0.05);
    assert!(t.events.is_empty(), "{:?}", t.events);
    assert_eq!(w.pieces().len(), 1);
    settle(&mut w, 0.5);
    assert!(
        centroid_of(&w, id)[1] < -0.0005,
        "pushed away from the blade"
    );
}

#[test]
fn the_same_seed_and_commands_give_bit_identical_worlds() {
    let run = |seed: u64| {
        let scene = SceneSpec::random(seed, &RandomSceneConfig::default());
        let mut w = BoardWorld::from_scene(
            &scene,
            BoardGeometry::default(),
            WorldConfig::default(),
            seed,
        )
        .expect("valid scene");
        let target = w.truth().pieces[0].centroid_board_m;
        let mut forces = Vec::new();
        let t = descend(&mut w, target[0], target[1], 0.4, 0.1, 0.08);
        forces.push(t.max_fz_n);
        let (_, f, _) = slide_y(
            &mut w,
            target[0] + 0.02,
            target[1] - 0.06,
            0.012,
            0.05,
            30.0,
        );
        forces.push(f);
        settle(&mut w, 0.2);
        (w.pieces().to_vec(), forces, w.truth())
    };
    let a = run(11);
    let b = run(11);
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
}

#[test]
fn scene_errors_name_the_line_and_the_field() {
    let good =
        "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.05\ny_m = -0.08\nyaw_deg = 30.0\n";
    assert!(SceneSpec::from_toml_str(good).is_ok());
    let cases: [(&str, &str, &[&str]); 7] = [
        (
            "wrong type",
            "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = \"near\"\ny_m = 0.0\n",
            &["line 4", "x_m", "object[0]"],
        ),
        (
            "unknown field",
            "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\ny_m = 0.0\ncolour = \"red\"\n",
            &["line 6", "colour"],
        ),
        (
            "unknown food",
            "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\ny_m = 0.0\n\n[[object]]\nfood = \"banana\"\nfraction = 1.0\nx_m = 0.1\ny_m = 0.1\n",
            &["line 8", "food", "banana", "object[1]"],
        ),
        (
            "bad fraction",
            "[[object]]\nfood = \"carrot\"\nfraction = 0.3\nx_m = 0.0\ny_m = 0.0\n",
            &["line 3", "fraction", "object[0]"],
        ),
        (
            "outside the walls",
            "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.3\ny_m = 0.0\n",
            &["line 4", "x_m", "object[0]", "walls"],
        ),
        (
            "NaN",
            "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\ny_m = nan\n",
            &["line 5", "y_m", "finite"],
        ),
        (
            "missing field",
            "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\n",
            &["y_m"],
        ),
    ];
    for (what, src, needles) in cases {
        let err = SceneSpec::from_toml_str(src).expect_err(what);
        let msg = err.to_string();
        for n in needles {
            assert!(msg.contains(n), "{what}: `{msg}` should mention `{n}`");
        }
    }
    let err = SceneSpec::from_toml_str(
        "[[object]]\nfood = \"apple\"\nfraction = 0.3\nx_m = 0.0\ny_m = 0.0\n",
    )
    .expect_err("bad");
    assert!(
        matches!(
            err,
            SceneError::Invalid {
                object: 0,
                field: "fraction",
                line: Some(3),
                ..
            }
        ),
        "{err:?}"
    );
    let missing =
        SceneSpec::from_file(std::path::Path::new("/nonexistent/scene.toml")).expect_err("no file");
    assert!(matches!(missing, SceneError::Io { .. }));
}

#[test]
fn random_scenes_are_deterministic_and_placeable() {
    let cfg = RandomSceneConfig::default();
    let geometry = BoardGeometry::default();
    let [hx, hy] = geometry.half_extents_m();
    let mut differs = false;
    let mut counts = Vec::new();
    for seed in 0..30u64 {
        let a = SceneSpec::random(seed, &cfg);
        assert_eq!(a, SceneSpec::random(seed, &cfg), "seed {seed}");
        differs |= a != SceneSpec::random(seed + 1000, &cfg);
        assert!(!a.objects.is_empty() && a.objects.len() <= 10);
        counts.push(a.objects.len());
        let fps: Vec<Vec<[f64; 2]>> = a
            .objects
            .iter()
            .map(|o| {
                let s = o.piece_shape().expect("valid");
                transform_polygon(&s.footprint_local_m(), o.pose_board(&s))
            })
            .collect();
        for (i, f) in fps.iter().enumerate() {
            assert!(
                f.iter().all(|p| p[0].abs() < hx && p[1].abs() < hy),
                "seed {seed} object {i} inside the walls"
            );
            for g in &fps[..i] {
                assert!(
                    convex_polygons_separated(f, g, 0.0),
                    "seed {seed}: object {i} overlaps"
                );
            }
        }
        let text = a.to_toml_string().expect("writes");
        assert_eq!(
            SceneSpec::from_toml_str(&text).expect("reads back"),
            a,
            "seed {seed} round trip"
        );
        BoardWorld::from_scene(&a, geometry, WorldConfig::default(), seed)
            .expect("the world accepts it");
    }
    assert!(differs);
    assert!(counts.iter().any(|&n| n >= 5), "{counts:?}");
}

#[test]
fn shipped_scenes_load() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let single = SceneSpec::from_file(&dir.join("single_apple.toml")).expect("single_apple.toml");
    assert_eq!(single.objects.len(), 1);
    let cluttered = SceneSpec::from_file(&dir.join("cluttered.toml")).expect("cluttered.toml");
    let foods: Vec<_> = cluttered
        .objects
        .iter()
        .map(|o| (o.food, o.fraction))
        .collect();
    assert_eq!(
        foods,
        vec![
            (FoodClass::Apple, 1.0),
            (FoodClass::Cucumber, 1.0),
            (FoodClass::Cucumber, 1.0),
            (FoodClass::Carrot, 1.0),
            (FoodClass::Apple, 0.5)
        ]
    );
    let mut w = BoardWorld::from_scene(
        &cluttered,
        BoardGeometry::default(),
        WorldConfig::default(),
        0,
    )
    .expect("loads");
    let before: Vec<_> = w
        .truth()
        .pieces
        .iter()
        .map(|p| p.centroid_board_m)
        .collect();
    let n = w.pieces().len();
    for i in 0..n {
        for j in 0..i {
            assert!(
                convex_polygons_separated(&w.footprint_board_m(i), &w.footprint_board_m(j), 0.003),
                "{i} and {j} overlap"
            );
        }
    }
    settle(&mut w, 0.2);
    let after: Vec<_> = w
        .truth()
        .pieces
        .iter()
        .map(|p| p.centroid_board_m)
        .collect();
    assert_eq!(before.len(), after.len());
    for (a, b) in before.iter().zip(&after) {
        assert!(
            (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6,
            "nothing moves by itself"
        );
    }
}

fn food_strategy() -> impl Strategy<Value = FoodClass> {
    prop_oneof![
        Just(FoodClass::Apple),
        Just(FoodClass::Cucumber),
        Just(FoodClass::Carrot)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_split_preserves_area_and_children_do_not_overlap(
        food in food_strategy(),
        fi in 0usize..4,
        u in 0.0f64..1.0,
        v in 0.0f64..1.0,
        angle in -3.2f64..3.2,
    ) {
        let fraction = [1.0, 0.5, 0.25, 0.125][fi];
        let piece = fraction_piece(food, FoodDimensions::nominal_shape(food), fraction).expect("valid fraction");
        let fp = piece.footprint_local_m();
        let (x0, x1) = fp.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[0]), b.max(p[0])));
        let (y0, y1) = fp.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p[1]), b.max(p[1])));
        let point = [x0 + u * (x1 - x0), y0 + v * (y1 - y0)];
        if let Some((a, b)) = piece.split(point, angle) {
            let (aa, ab, ap) = (a.footprint_area_m2(), b.footprint_area_m2(), piece.footprint_area_m2());
            prop_assert!((aa + ab - ap).abs() <= 1e-9 * ap, "{aa} + {ab} != {ap}");
            prop_assert!(convex_polygons_separated(&a.footprint_local_m(), &b.footprint_local_m(), -1e-9));
            prop_assert!(signed_area(&a.footprint_local_m()) > 0.0);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Cuts made by the world itself (not just `PieceShape::split`) keep the
    /// area and leave children that do not overlap, wherever the blade lands.
    #[test]
    fn world_cuts_preserve_area(offset in -0.012f64..0.012, yaw in -1.5f64..1.5, food in food_strategy()) {
        let mut w = world(FailureModes::none(), 9);
        w.add_piece(whole(food), [0.0, 0.0, 0.0]);
        let a0 = w.truth().pieces[0].area_m2;
        let (x, y) = (-offset * yaw.sin(), offset * yaw.cos());
        descend(&mut w, x, y, yaw, 0.06, 0.08);
        lift(&mut w, x, y, yaw, -0.0002, 0.06);
        let truth = w.truth();
        let sum: f64 = truth.pieces.iter().map(|p| p.area_m2).sum();
        prop_assert!((sum - a0).abs() <= 1e-6 * a0);
        for i in 0..truth.pieces.len() {
            for j in 0..i {
                prop_assert!(convex_polygons_separated(&truth.pieces[i].polygon_board_m, &truth.pieces[j].polygon_board_m, -1e-6));
            }
        }
    }
}
