//! The controller against the plant in lockstep: tracking of every skill in
//! free space with a perturbed plant, a real cut, a push and a reflex.

use robochop_hil::arm::ArmConfig;
use robochop_hil::board_world::{FailureModes, WorldConfig};
use robochop_hil::lockstep::{CycleView, LockstepRig};
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::SceneSpec;
use robochop_rt::config::ControllerConfig;
use robochop_rt::skills::{self, SegmentSpec, SkillPlan};
use robochop_shared::food::FoodClass;
use robochop_shared::limits::{DTAU_MAX_NM_S, TAU_MAX_NM};
use robochop_shared::messages::{SkillFailure, SkillKind, SkillState};

fn scene(toml: &str) -> SceneSpec {
    SceneSpec::from_toml_str(toml).expect("test scene parses")
}

/// A perturbed plant (link masses +-10 %, tool 0.1 kg heavier than the
/// controller thinks, friction on) with no failure modes.
fn rig(scene_toml: &str) -> LockstepRig {
    let plant_config = PlantConfig {
        arm: ArmConfig::perturbed(),
        world: WorldConfig {
            failure_modes: FailureModes::none(),
            ..WorldConfig::default()
        },
        ..PlantConfig::default()
    };
    let plant = Plant::new(plant_config, &scene(scene_toml)).expect("plant");
    let mut rig = LockstepRig::new(plant, &ControllerConfig::default());
    rig.settle(0.3);
    rig
}

const EMPTY: &str = "object = []\n";

/// Tracking statistics over the cycles that follow a planned path.
#[derive(Default)]
struct Tracking {
    sum_sq_pos: f64,
    sum_sq_rot: f64,
    n: usize,
    max_tau_ratio: f64,
    max_dtau_nm: f64,
    last_tau: Option<[f64; 7]>,
}

impl Tracking {
    fn observe(&mut self, v: &CycleView<'_>) {
        if !v.pressing {
            self.sum_sq_pos += v.diagnostics.position_error_m.norm_squared();
            self.sum_sq_rot += v.diagnostics.orientation_error_rad.powi(2);
            self.n += 1;
        }
        let tau = v.command.tau_nm;
        for i in 0..7 {
            self.max_tau_ratio = self.max_tau_ratio.max(tau[i].abs() / TAU_MAX_NM[i]);
        }
        if let Some(prev) = self.last_tau {
            for i in 0..7 {
                self.max_dtau_nm = self.max_dtau_nm.max((tau[i] - prev[i]).abs());
            }
        }
        self.last_tau = Some(tau);
    }

    fn rms_pos_mm(&self) -> f64 {
        (self.sum_sq_pos / self.n.max(1) as f64).sqrt() * 1000.0
    }

    fn rms_rot_deg(&self) -> f64 {
        (self.sum_sq_rot / self.n.max(1) as f64).sqrt().to_degrees()
    }

    fn assert_within_robot_limits(&self) {
        assert!(
            self.max_tau_ratio <= 1.0 + 1e-9,
            "torque above tau_max: {:.3} of it",
            self.max_tau_ratio
        );
        assert!(
            self.max_dtau_nm <= DTAU_MAX_NM_S * 0.001 + 1e-9,
            "torque rate {:.3} Nm per cycle",
            self.max_dtau_nm
        );
    }
}

fn run(
    rig: &mut LockstepRig,
    plan: SkillPlan,
    tracking: &mut Tracking,
) -> robochop_rt::executor::SkillResult {
    rig.run(plan, 30.0, |v| tracking.observe(v))
}

#[test]
fn every_skill_tracks_its_path_in_free_space() {
    let mut rig = rig(EMPTY);
    let ctx = *rig.context();
    let plans = [
        ("observe", skills::observe(&ctx)),
        ("cut approach and lift", {
            // The cut's moves without the press: free space.
            let mut p = skills::cut(&ctx, [0.05, -0.04], 0.6, [0.0, 0.0]);
            p.segments.retain(|s| !matches!(s, SegmentSpec::Press(_)));
            p
        }),
        ("push", skills::push(&ctx, [0.10, 0.10], [0.04, 0.14])),
        ("disturb", skills::disturb(&ctx, [-0.05, 0.0], -0.4)),
        (
            "home",
            skills::home(&ctx, &ControllerConfig::default().model()),
        ),
    ];
    for (name, plan) in plans {
        let mut t = Tracking::default();
        let r = run(&mut rig, plan, &mut t);
        assert_eq!(r.state, SkillState::Done, "{name}: {r:?}");
        eprintln!(
            "{name}: RMS position error {:.3} mm, orientation {:.3} deg over {} cycles",
            t.rms_pos_mm(),
            t.rms_rot_deg(),
            t.n
        );
        assert!(
            t.rms_pos_mm() < 2.0,
            "{name}: RMS position error {:.2} mm",
            t.rms_pos_mm()
        );
        assert!(
            t.rms_rot_deg() < 1.0,
            "{name}: RMS orientation error {:.2} deg",
            t.rms_rot_deg()
        );
        t.assert_within_robot_limits();
    }
}

const APPLE_AT_CENTRE: &str = r#"
[[object]]
food = "apple"
fraction = 1.0
x_m = 0.0
y_m = 0.0
yaw_deg = 0.0
"#;

#[test]
fn a_cut_reaches_the_board_with_the_set_force_and_splits_the_apple() {
    let mut rig = rig(APPLE_AT_CENTRE);
    let ctx = *rig.context();
    let before = rig.plant().truth().count(FoodClass::Apple);
    let mut t = Tracking::default();
    let mut max_press_force: f64 = 0.0;
    let r = rig.run(skills::cut(&ctx, [0.0, 0.0], 0.0, [0.0, 0.0]), 30.0, |v| {
        t.observe(v);
        if v.pressing {
            max_press_force = max_press_force.max(v.state.o_f_ext_hat_k[2]);
        }
    });
    assert_eq!(r.state, SkillState::Done, "{r:?}");
    assert!(r.board_reached, "the blade reached the board");
    let after = rig.plant().truth().count(FoodClass::Apple);
    assert_eq!((before, after), (1, 2), "the plant split the apple");
    let set = ctx.config.press.force_n;
    assert!(
        max_press_force > 0.8 * set && max_press_force < 1.3 * set,
        "pressed with {max_press_force:.0} N (set {set} N)"
    );
    t.assert_within_robot_limits();
}

const CUCUMBER_ACROSS: &str = r#"
[[object]]
food = "cucumber"
fraction = 1.0
x_m = 0.0
y_m = 0.0
yaw_deg = 0.0
"#;

#[test]
fn a_push_moves_the_object_by_the_commanded_distance() {
    let mut rig = rig(CUCUMBER_ACROSS);
    let ctx = *rig.context();
    let y0 = rig.plant().truth().pieces[0].centroid_board_m[1];
    let radius = robochop_hil::produce::FoodDimensions::of(FoodClass::Cucumber)
        .thickness_m
        .0
        / 2.0;
    // Start 1.5 cm beside the cucumber's skin, push 6 cm along +y.
    let start_y = y0 - radius - 0.015;
    let end_y = start_y + 0.06;
    let r = rig.run(
        skills::push(&ctx, [0.0, start_y], [0.0, end_y]),
        30.0,
        |_| {},
    );
    assert_eq!(r.state, SkillState::Done, "{r:?}");
    let y1 = rig.plant().truth().pieces[0].centroid_board_m[1];
    // The blade is in contact for the push minus the gap and half its thickness.
    let expected = 0.06 - 0.015 - 0.001;
    let moved = y1 - y0;
    assert!(
        (moved - expected).abs() < 0.01,
        "moved {:.1} mm, commanded {:.1} mm",
        moved * 1e3,
        expected * 1e3
    );
}

#[test]
fn an_unexpected_obstacle_stops_the_arm_quickly_below_the_force_cap() {
    let mut rig = rig(APPLE_AT_CENTRE);
    let ctx = *rig.context();
    // A free-space move (no contact planned) straight down into the apple.
    let plan = SkillPlan {
        kind: SkillKind::Home,
        segments: vec![
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose([0.0, 0.0], 0.15, 0.0),
                limits: ctx.config.free_limits,
                contact: false,
            },
            SegmentSpec::MoveTo {
                pose: ctx.blade_pose([0.0, 0.0], 0.01, 0.0),
                limits: ctx.config.free_limits,
                contact: false,
            },
        ],
    };
    let mut first_contact_s = None;
    let mut stopped_s = None;
    let mut max_force: f64 = 0.0;
    let mut max_speed_late: f64 = 0.0;
    let mut watch = |v: &CycleView<'_>| {
        let f = v.state.o_f_ext_hat_k[2].abs();
        max_force = max_force.max(f);
        let speed = v.diagnostics.tcp_velocity_m_s.norm();
        if first_contact_s.is_none() && f > 5.0 {
            first_contact_s = Some(v.state.time_s);
        }
        if let Some(t0) = first_contact_s {
            // Stopped: the blade no longer advances into the obstacle.
            if stopped_s.is_none() && v.diagnostics.tcp_velocity_m_s.z > -0.001 {
                stopped_s = Some(v.state.time_s);
            }
            if v.state.time_s > t0 + 0.5 {
                max_speed_late = max_speed_late.max(speed);
            }
        }
    };
    let r = rig.run(plan, 20.0, &mut watch);
    assert_eq!(r.state, SkillState::Failed, "{r:?}");
    assert_eq!(r.failure, SkillFailure::Reflex, "{r:?}");
    // Keep holding for a while: the arm stays stopped.
    for _ in 0..500 {
        rig.cycle(&mut watch);
    }
    let contact = first_contact_s.expect("the blade touched the apple");
    let stop = stopped_s.expect("the arm stopped");
    assert!(
        stop - contact < 0.05,
        "stopped {:.0} ms after contact",
        (stop - contact) * 1e3
    );
    assert!(max_force < 60.0, "peak force {max_force:.0} N");
    assert!(max_speed_late < 0.01, "holds still: {max_speed_late} m/s");
    assert_eq!(
        rig.plant().truth().count(FoodClass::Apple),
        1,
        "nothing was cut"
    );
}

/// The fastest the TCP moved (ground truth) while `plan` ran with a stall of
/// `stall_cycles` every `every` cycles, on the controller's side or the
/// robot's; and the skill's result.
fn run_with_stalls(
    rig: &mut LockstepRig,
    plan: SkillPlan,
    every: u32,
    stall_cycles: u32,
    plant_stalls: bool,
) -> (f64, Option<robochop_rt::executor::SkillResult>) {
    let tcp_speed = |rig: &LockstepRig| rig.plant().arm().tcp_twist().fixed_rows::<3>(0).norm();
    let mut max_speed_m_s: f64 = 0.0;
    let t_end = rig.time_s() + 20.0;
    rig.start(plan);
    let mut n = 0;
    while rig.time_s() < t_end {
        if let Some(r) = rig.cycle(|_| {}) {
            return (max_speed_m_s, Some(r));
        }
        n += 1;
        if n % every == 0 {
            if plant_stalls {
                if let Some(r) = rig.stall_plant(stall_cycles) {
                    return (max_speed_m_s, Some(r));
                }
            } else {
                for _ in 0..stall_cycles {
                    rig.stall_controller(1);
                    max_speed_m_s = max_speed_m_s.max(tcp_speed(rig));
                }
            }
        }
        max_speed_m_s = max_speed_m_s.max(tcp_speed(rig));
    }
    (max_speed_m_s, None)
}

/// Moves are planned at 0.25 m/s of TCP speed; the guard stops the arm at
/// 0.6. A machine that stalls either process for 10 ms in every 20 must not
/// make the arm go faster than planned: trajectories advance in the robot's
/// time, so a stalled robot does not fall behind a setpoint it then races to
/// catch (the soak's speed-guard trips before this was so).
#[test]
fn stalls_on_either_side_do_not_speed_the_arm_up() {
    for plant_stalls in [false, true] {
        let side = if plant_stalls { "robot" } else { "controller" };
        let mut free = rig(EMPTY);
        let ctx = *free.context();
        let push = skills::push(&ctx, [0.10, 0.10], [0.04, 0.14]);
        let (speed, r) = run_with_stalls(&mut free, push, 20, 10, plant_stalls);
        let r = r.expect("the push finishes");
        assert_eq!(r.state, SkillState::Done, "{side} stalls: {r:?}");
        eprintln!("push, {side} stalls: max TCP speed {speed:.3} m/s");
        assert!(speed < 0.3, "{side} stalls: TCP at {speed:.3} m/s");

        let mut board = rig(APPLE_AT_CENTRE);
        let ctx = *board.context();
        let cut = skills::cut(&ctx, [0.0, 0.0], 0.0, [0.0, 0.0]);
        let (speed, r) = run_with_stalls(&mut board, cut, 20, 10, plant_stalls);
        let r = r.expect("the cut finishes");
        assert_eq!(r.state, SkillState::Done, "{side} stalls: {r:?}");
        assert!(r.board_reached, "{side} stalls: {r:?}");
        eprintln!("cut, {side} stalls: max TCP speed {speed:.3} m/s");
        assert!(speed < 0.3, "{side} stalls: TCP at {speed:.3} m/s");
    }
}

/// The session policy over the lockstep rig, as the chop loop runs it.
struct Session<'r> {
    rig: &'r mut LockstepRig,
    settles: bool,
}

impl skills::session::SkillRunner for Session<'_> {
    type End = robochop_rt::executor::SkillResult;

    fn run_plan(&mut self, plan: SkillPlan) -> Self::End {
        self.rig.run(plan, 20.0, |_| {})
    }

    fn result(end: &Self::End) -> Option<&robochop_rt::executor::SkillResult> {
        Some(end)
    }

    fn stopped(&self) -> bool {
        self.rig.core().stopped().is_some()
    }

    fn reset(&mut self) {
        self.rig.core_mut().reset();
    }

    fn settle(&mut self) {
        if self.settles {
            self.rig.settle_to_rest(
                skills::session::REST_SPEED_M_S,
                skills::session::SETTLE_TIMEOUT_S,
            );
        }
    }

    fn hold_pose(&mut self) -> Option<nalgebra::Isometry3<f64>> {
        use robochop_rt::executor::CoreLink;
        Some(CoreLink::hold_setpoint(self.rig.core()).pose())
    }
}

/// A move stopped by the speed guard leaves the arm still moving for a
/// moment. The session lets it come to rest before its lift and the next
/// skill; started at once, each would trip the guard again within a cycle
/// (a push stopped at the speed limit once failed its lift, every later
/// skill and the next look so).
#[test]
fn after_a_speed_stop_the_arm_comes_to_rest_before_the_next_move() {
    let moves_on = |settles: bool| {
        let mut config = ControllerConfig::default();
        // Below the free moves' 0.25 m/s, above the contact moves' 0.08.
        config.control.guards.max_tcp_speed_m_s = 0.2;
        let plant = Plant::new(PlantConfig::default(), &scene(EMPTY)).expect("plant");
        let mut rig = LockstepRig::new(plant, &config);
        rig.settle(0.3);
        let ctx = *rig.context();
        let low = SkillPlan {
            kind: SkillKind::Home,
            segments: vec![SegmentSpec::MoveTo {
                pose: ctx.blade_pose([0.0, 0.0], 0.05, 0.0),
                limits: ctx.config.free_limits,
                contact: false,
            }],
        };
        let mut session = Session {
            rig: &mut rig,
            settles,
        };
        let first = skills::session::run_skill(&mut session, &ctx, low);
        assert_eq!(first.failure, SkillFailure::Reflex, "{first:?}");
        let next = SkillPlan {
            kind: SkillKind::Home,
            segments: vec![SegmentSpec::MoveTo {
                pose: ctx.blade_pose([0.02, 0.0], ctx.config.lift_height_m, 0.0),
                limits: ctx.config.contact_limits,
                contact: false,
            }],
        };
        skills::session::run_skill(&mut session, &ctx, next).state
    };
    assert_eq!(moves_on(true), SkillState::Done);
    assert_eq!(
        moves_on(false),
        SkillState::Failed,
        "without settling the next move trips the guard (else this test shows nothing)"
    );
}
