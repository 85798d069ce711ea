//! Proof that the controller's real-time body does not touch the heap when
//! it drives the arm: the control thread itself (`control_thread::start`)
//! over the lockstep plant, through a move, a press and a move.
//!
//! This test binary installs `assert_no_alloc`'s `AllocDisabler` as its
//! global allocator; the control thread runs each cycle's body inside
//! `assert_no_alloc`, and the dev-dependency's `warn_*` features count a
//! violation instead of aborting. Only the plant, which stands for the
//! robot's own computer, runs outside the guard (in the backend's wait).
//! The same runs over FCI, against the plant as a Franka robot.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use assert_no_alloc::{AllocDisabler, violation_count};
use robochop_fci::ProtocolVersion;
use robochop_hil::lockstep::LockstepBackend;
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::plant_sim::{self, PlantSimOptions};
use robochop_hil::scene::SceneSpec;
use robochop_rt::backend::franka::FrankaSettings;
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

/// Starts the control thread on a robot, given the core and the
/// real-time settings.
type StartThread = Box<dyn FnOnce(ControlCore, &RealtimeConfig) -> control_thread::Started>;

/// Drives the control thread that `start` opens through a move, a press
/// and a move (6000 cycles at least) from `start_pose`, and checks that no
/// cycle allocated.
fn drive_without_allocating(start_pose: nalgebra::Isometry3<f64>, start: StartThread) {
    let config = ControllerConfig::default();
    let ctx = config.skill_context();
    let above = ctx.blade_pose([0.05, 0.05], 0.06, 0.5);
    let back = ctx.blade_pose([0.0, 0.0], 0.2, 0.0);
    let mut planner = CartesianPlanner::new();
    let mut steps = vec![
        Step::Follow(plan(&mut planner, &above, &back, &config)),
        Step::Press,
    ];
    let first = plan(&mut planner, &start_pose, &above, &config);
    let core = ControlCore::new(config.model(), &config.control, config.posture());
    let realtime = RealtimeConfig {
        lock_memory: false,
        ..RealtimeConfig::default()
    };
    let before = violation_count();
    let (mut remote, _collector, thread) = start(core, &realtime);
    // The robot's first state, then the first move.
    let t = Instant::now();
    while remote.last_report().is_none_or(|r| r.robot_time_s <= 0.0) {
        remote.next_report();
        if thread.is_finished() {
            let error = thread.join().map(|s| s.error);
            panic!("the control thread ended before a robot state: {error:?}");
        }
        assert!(t.elapsed() < Duration::from_secs(10), "no robot state");
        std::thread::sleep(Duration::from_millis(1));
    }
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

#[test]
fn the_control_thread_body_does_not_allocate() {
    let plant = Plant::new(PlantConfig::default(), &SceneSpec::default()).expect("plant");
    let start_pose = plant.arm().o_t_ee();
    drive_without_allocating(
        start_pose,
        Box::new(move |core, realtime| {
            control_thread::start(move || Ok(LockstepBackend::new(plant)), core, realtime)
                .expect("the control thread starts")
        }),
    );
}

/// The same over FCI: the Franka backend's receive, translate, rate limit
/// and send, against the plant as a Franka robot (`plant_sim` with its
/// FCI link, on a thread of this process, outside the guard as the robot's
/// own computer is).
#[test]
fn the_control_thread_body_over_fci_does_not_allocate() {
    let mut plant_config = PlantConfig::default();
    // No real-time scheduling here: a stall must not end the motion.
    plant_config.arm.missed_commands_limit = 500;
    let plant = Plant::new(plant_config, &SceneSpec::default()).expect("plant");
    let start_pose = plant.arm().o_t_ee();
    let address = robochop_hil::fci_robot::private_loopback_address();
    let options = PlantSimOptions {
        instance: common::unique_instance("noalloc-fci"),
        duration_s: Some(120.0),
        frame_rate_hz: 0.0,
        fifo_priority: 0,
        fci: Some((address, ProtocolVersion::V5)),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let robot = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || plant_sim::run(plant, &options, &stop))
    };
    let config = ControllerConfig::default();
    let settings = FrankaSettings::new(
        address,
        ProtocolVersion::V5,
        500,
        &config.control.guards,
        &config.cell.tool(),
    );
    drive_without_allocating(
        start_pose,
        Box::new(move |core, realtime| {
            // plant_sim binds its port on its own thread: retry until it listens.
            let t = Instant::now();
            while std::net::TcpStream::connect(address).is_err() {
                assert!(
                    t.elapsed() < Duration::from_secs(10),
                    "the fake robot listens"
                );
                std::thread::sleep(Duration::from_millis(20));
            }
            control_thread::start_franka(settings, core, realtime)
                .expect("the control thread starts")
        }),
    );
    stop.store(true, Ordering::Relaxed);
    let report = robot
        .join()
        .expect("the robot thread")
        .expect("the robot ran");
    // The robot was commanded all along (its own cycle count differs from
    // the controller's by the start and a few late cycles).
    assert!(report.commands_received >= 5000, "{report:?}");
}

enum Step {
    Follow(SetpointBuffer),
    Press,
}
