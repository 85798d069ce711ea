//! Proof that the controller's real-time body does not touch the heap when
//! it drives the arm: the control thread itself (`control_thread::start`)
//! over the lockstep plant, through a move, a press and a move.
//!
//! This test binary installs `assert_no_alloc`'s `AllocDisabler` as its
//! global allocator; the control thread runs each cycle's body inside
//! `assert_no_alloc`, and the dev-dependency's `warn_*` features count a
//! violation instead of aborting. Only the plant, which stands for the
//! robot's own computer, runs outside the guard (in the backend's wait).

use std::time::{Duration, Instant};

use assert_no_alloc::{AllocDisabler, violation_count};
use robochop_hil::lockstep::LockstepBackend;
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::SceneSpec;
use robochop_rt::config::ControllerConfig;
use robochop_rt::control_core::ControlCore;
use robochop_rt::control_thread;
use robochop_rt::executor::CoreLink;
use robochop_rt::rt::RealtimeConfig;
use robochop_rt::trajectory::{CartesianPlanner, SetpointBuffer};

#[global_allocator]
static ALLOCATOR: AllocDisabler = AllocDisabler;

fn plan(
    planner: &mut CartesianPlanner,
    from: &nalgebra::Isometry3<f64>,
    to: &nalgebra::Isometry3<f64>,
    config: &ControllerConfig,
) -> SetpointBuffer {
    let mut buffer = SetpointBuffer::new();
    planner
        .plan_into(from, to, &config.skills.free_limits, &mut buffer)
        .expect("plans");
    buffer
}

#[test]
fn the_control_thread_body_does_not_allocate() {
    let config = ControllerConfig::default();
    let ctx = config.skill_context();
    let plant = Plant::new(PlantConfig::default(), &SceneSpec::default()).expect("plant");
    let start = plant.arm().o_t_ee();
    let above = ctx.blade_pose([0.05, 0.05], 0.06, 0.5);
    let back = ctx.blade_pose([0.0, 0.0], 0.2, 0.0);
    let mut planner = CartesianPlanner::new();
    let mut steps = vec![
        Step::Follow(plan(&mut planner, &above, &back, &config)),
        Step::Press,
    ];
    let first = plan(&mut planner, &start, &above, &config);
    let core = ControlCore::new(config.model(), &config.control, config.posture());
    let realtime = RealtimeConfig {
        lock_memory: false,
        ..RealtimeConfig::default()
    };
    let before = violation_count();
    let (mut remote, _collector, thread) =
        control_thread::start(move || Ok(LockstepBackend::new(plant)), core, &realtime)
            .expect("the control thread starts");
    assert!(remote.start_follow(first, false).is_ok());
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut cycles = 0;
    while Instant::now() < deadline && (cycles < 6000 || !steps.is_empty()) {
        while let Some(r) = remote.next_report() {
            cycles = r.cycles;
        }
        if remote.idle() {
            match steps.pop() {
                Some(Step::Press) => assert!(remote.start_press(ctx.press())),
                Some(Step::Follow(b)) => assert!(remote.start_follow(b, true).is_ok()),
                None => {}
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    remote.shutdown();
    let summary = thread.join().expect("the control thread ends");
    assert_eq!(summary.error, None);
    assert!(
        steps.is_empty(),
        "the thread ran a move, a press and a move"
    );
    assert!(summary.cycles >= 6000, "{} cycles", summary.cycles);
    assert_eq!(
        violation_count(),
        before,
        "the control thread's cycle allocated"
    );
}

enum Step {
    Follow(SetpointBuffer),
    Press,
}
