//! The conformance suite: what every [`RobotBackend`] must do, whatever sits
//! behind it (the lockstep plant, `plant-sim` over iceoryx2, a real arm over
//! FCI). One set of checks, run by each backend's tests through a
//! [`RobotUnderTest`] (as iceoryx2 runs one suite against every service
//! implementation).
//!
//! Each check drives the backend with the one [`control_cycle`] the control
//! thread runs, and panics with what went wrong: call them from `#[test]`
//! functions. [`run_all`] runs them in order.

use robochop_shared::messages::{RobotMode, RobotState, Validate, robot_errors};

use super::{BackendError, RobotBackend};
use crate::config::ControllerConfig;
use crate::control_core::{ControlCore, CycleEvent, StopReason};
use crate::control_cycle::control_cycle;
use crate::trajectory::{CartesianPlanner, SetpointBuffer};

/// A robot the suite can connect to, with the few handles on the robot's
/// side that the checks need.
pub trait RobotUnderTest {
    /// The backend under test.
    type Backend: RobotBackend;
    /// Open a fresh link to the robot.
    fn connect(&mut self) -> Result<Self::Backend, BackendError>;
    /// The robot publishes no state for the next `cycles` cycles (a stalled
    /// robot, or its packets lost), while it keeps running.
    fn drop_states(&mut self, backend: &mut Self::Backend, cycles: u64);
    /// Close the link, and let the robot run on its own for `cycles`
    /// cycles without a controller.
    fn disconnect(&mut self, backend: Self::Backend, cycles: u64);
    /// How many cycles to allow for something the protocol says takes
    /// `cycles` (a wall-clock robot needs slack for scheduling).
    fn patience(&self, cycles: u64) -> u64;
    /// Cycles without a state after which the backend reports
    /// [`BackendError::StateTimeout`].
    fn state_timeout_cycles(&self) -> u64;
    /// Cycles without a command after which the robot stops itself (20 on
    /// a Franka).
    fn missed_commands_limit(&self) -> u64 {
        robochop_shared::limits::MAX_MISSED_COMMANDS as u64
    }
}

/// Runs every check, in order.
pub fn run_all<R: RobotUnderTest>(robot: &mut R) {
    state_arrives(robot);
    commands_are_answered(robot);
    missed_commands_stop_the_robot(robot);
    stale_states_hold_the_setpoint(robot);
    shutdown_leaves_the_robot_safe(robot);
    a_finished_motion_leaves_the_robot_ready(robot);
}

fn controller() -> (ControllerConfig, ControlCore) {
    let config = ControllerConfig::default();
    let core = ControlCore::new(config.model(), &config.control, config.posture());
    (config, core)
}

fn recover<B: RobotBackend>(backend: &mut B) {
    if let Err(e) = backend.recover() {
        panic!("asking the robot to recover: {e}");
    }
}

fn connect<R: RobotUnderTest>(robot: &mut R) -> R::Backend {
    match robot.connect() {
        Ok(b) => b,
        Err(e) => panic!("connecting to the robot: {e}"),
    }
}

/// A link to a robot out of any error an earlier check left: connects,
/// waits for a state and recovers the robot.
fn fresh<R: RobotUnderTest>(robot: &mut R) -> R::Backend {
    let mut backend = connect(robot);
    first_state(robot, &mut backend);
    recover(&mut backend);
    for _ in 0..robot.patience(20) {
        let _ = backend.wait_next_cycle();
        if let Ok(s) = backend.read_state()
            && s.robot_mode().is_some_and(|m| !m.is_error())
        {
            return backend;
        }
    }
    panic!("the robot did not recover from its error");
}

/// Waits until the backend has a state; returns it.
fn first_state<R: RobotUnderTest>(robot: &R, backend: &mut R::Backend) -> RobotState {
    for _ in 0..robot.patience(200) {
        let _ = backend.wait_next_cycle();
        if let Ok(state) = backend.read_state() {
            return state;
        }
    }
    panic!("no robot state within {} cycles", robot.patience(200));
}

/// `n` cycles of the control loop; the last state seen.
fn run_cycles<B: RobotBackend>(
    backend: &mut B,
    core: &mut ControlCore,
    n: u64,
) -> Option<RobotState> {
    let mut last = None;
    for _ in 0..n {
        match control_cycle(backend, core) {
            Ok(cycle) => last = cycle.state.or(last),
            Err(e) => panic!("the control cycle failed: {e}"),
        }
        let _ = backend.wait_next_cycle();
    }
    last
}

/// A valid robot state arrives soon after connecting.
pub fn state_arrives<R: RobotUnderTest>(robot: &mut R) {
    let mut backend = connect(robot);
    let state = first_state(robot, &mut backend);
    assert!(state.validate().is_ok(), "the first state is invalid");
    let mode = state.robot_mode();
    assert!(
        mode.is_some_and(|m| !m.is_error()),
        "the robot starts in error: {mode:?}, flags {:#x}",
        state.error_flags
    );
    robot.disconnect(backend, 0);
}

/// Commands answer each state: the robot's time runs on, it reports no
/// error and the arm holds its pose.
pub fn commands_are_answered<R: RobotUnderTest>(robot: &mut R) {
    let mut backend = fresh(robot);
    let start = first_state(robot, &mut backend);
    let (_, mut core) = controller();
    let end = run_cycles(&mut backend, &mut core, 500).expect("states while commanding");
    let elapsed_s = end.time_s - start.time_s;
    assert!(
        elapsed_s >= 0.4,
        "robot time ran {elapsed_s} s in 500 cycles"
    );
    assert_eq!(
        end.error_flags, 0,
        "errors while commanded: {:#x}",
        end.error_flags
    );
    let moved_m = (0..3)
        .map(|i| (end.o_t_ee[12 + i] - start.o_t_ee[12 + i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(moved_m < 0.005, "holding, the TCP moved {moved_m} m");
    robot.disconnect(backend, 0);
}

/// Cycles without a command (twenty on a Franka) stop the robot with the communication
/// error; recovery clears it and commands are answered again.
pub fn missed_commands_stop_the_robot<R: RobotUnderTest>(robot: &mut R) {
    let mut backend = fresh(robot);
    let (_, mut core) = controller();
    run_cycles(&mut backend, &mut core, 50);
    let mut stopped = None;
    for _ in 0..robot.patience(2 * robot.missed_commands_limit()) {
        let _ = backend.wait_next_cycle();
        if let Ok(s) = backend.read_state()
            && s.error_flags & robot_errors::COMMUNICATION != 0
        {
            stopped = Some(s);
            break;
        }
    }
    let s = stopped.expect("the robot did not stop after missed commands");
    assert_eq!(s.robot_mode(), Some(RobotMode::CommunicationError));
    recover(&mut backend);
    core.reset();
    let s = run_cycles(&mut backend, &mut core, robot.patience(100)).expect("states");
    assert_eq!(
        s.error_flags, 0,
        "recovery left errors {:#x}",
        s.error_flags
    );
    robot.disconnect(backend, 0);
}

/// While states are stale the setpoint holds where it was (trajectories
/// advance in the robot's time); past the backend's timeout the core stops
/// with [`StopReason::StateTimeout`].
pub fn stale_states_hold_the_setpoint<R: RobotUnderTest>(robot: &mut R) {
    let mut backend = fresh(robot);
    let (config, mut core) = controller();
    run_cycles(&mut backend, &mut core, 5);
    start_lift(&config, &mut core, 0.05);
    run_cycles(&mut backend, &mut core, 100);
    let stall = robot.state_timeout_cycles() / 2;
    robot.drop_states(&mut backend, stall);
    let held = hold_over_stale_states(robot, &mut backend, &mut core, stall);
    run_cycles(&mut backend, &mut core, 50);
    assert!(core.stopped().is_none(), "a short stall stopped the core");
    assert_ne!(
        core.last_setpoint().position_m,
        held,
        "the motion did not go on after the stall"
    );
    let timeout = robot.state_timeout_cycles();
    robot.drop_states(&mut backend, timeout * 3);
    let mut timed_out = false;
    for _ in 0..robot.patience(timeout * 2) {
        let event = control_cycle(&mut backend, &mut core).map(|c| c.event);
        let _ = backend.wait_next_cycle();
        if matches!(event, Ok(CycleEvent::Stopped(StopReason::StateTimeout))) {
            timed_out = true;
            break;
        }
    }
    assert!(timed_out, "no state timeout while the robot sent nothing");
    assert_eq!(core.stopped(), Some(StopReason::StateTimeout));
    robot.disconnect(backend, 0);
}

/// Starts a lift of `dz_m` from the pose the core holds.
fn start_lift(config: &ControllerConfig, core: &mut ControlCore, dz_m: f64) {
    let from = core.hold_setpoint().pose();
    let mut to = from;
    to.translation.vector.z += dz_m;
    let mut buffer = SetpointBuffer::new();
    CartesianPlanner::new()
        .plan_into(&from, &to, &config.skills.free_limits, &mut buffer)
        .expect("a short lift plans");
    assert!(
        core.start_follow(buffer, false).is_ok(),
        "the core took the lift"
    );
}

/// Runs the loop while the robot drops states: every cycle that answers
/// the same state again must leave the setpoint where it was. Returns it.
fn hold_over_stale_states<R: RobotUnderTest>(
    robot: &R,
    backend: &mut R::Backend,
    core: &mut ControlCore,
    stall: u64,
) -> [f64; 3] {
    let mut last_sequence = None;
    let mut held: Option<[f64; 3]> = None;
    let mut stale = 0;
    for _ in 0..robot.patience(stall + 5) {
        let cycle = control_cycle(backend, core).expect("the cycle runs");
        let _ = backend.wait_next_cycle();
        let sequence = cycle.state.map(|s| s.sequence);
        if sequence.is_some() && sequence == last_sequence {
            stale += 1;
            let now = core.last_setpoint().position_m;
            match held {
                None => held = Some(now),
                Some(h) => assert_eq!(h, now, "the setpoint ran on over a stale state"),
            }
        } else if stale > 0 {
            break;
        }
        last_sequence = sequence;
    }
    assert!(
        stale >= 2,
        "only {stale} stale states while the robot dropped {stall}"
    );
    held.unwrap_or_default()
}

/// A controller that goes away leaves the robot stopped with the
/// communication error, never running on the last torque; the link opens
/// again and the robot recovers.
pub fn shutdown_leaves_the_robot_safe<R: RobotUnderTest>(robot: &mut R) {
    let mut backend = fresh(robot);
    let (_, mut core) = controller();
    run_cycles(&mut backend, &mut core, 50);
    robot.disconnect(backend, 3 * robot.missed_commands_limit());
    let mut backend = connect(robot);
    let s = first_state(robot, &mut backend);
    assert_eq!(
        s.robot_mode(),
        Some(RobotMode::CommunicationError),
        "after the controller left, the robot is in {:?}",
        s.robot_mode()
    );
    robot.disconnect(backend, 0);
    let mut backend = fresh(robot);
    let (_, mut core) = controller();
    let s = run_cycles(&mut backend, &mut core, robot.patience(100)).expect("states");
    assert_eq!(
        s.error_flags, 0,
        "the robot did not recover: {:#x}",
        s.error_flags
    );
    robot.disconnect(backend, 0);
}

/// A controller that ends its motion (`motion_finished`, as rt-controller
/// does on every exit) leaves the robot idle and free of errors however
/// long no command comes, so the next controller starts without recovery:
/// its first state shows no error, and the robot idle or, where connecting
/// starts the motion (FCI), moving.
pub fn a_finished_motion_leaves_the_robot_ready<R: RobotUnderTest>(robot: &mut R) {
    let mut backend = fresh(robot);
    let (_, mut core) = controller();
    run_cycles(&mut backend, &mut core, 50);
    core.end_robot_motion();
    let last = run_cycles(&mut backend, &mut core, 1).expect("a state");
    assert_eq!(last.error_flags, 0);
    robot.disconnect(backend, 3 * robot.missed_commands_limit());
    let mut backend = connect(robot);
    let s = first_state(robot, &mut backend);
    assert!(
        matches!(s.robot_mode(), Some(RobotMode::Idle | RobotMode::Move)) && s.error_flags == 0,
        "after a finished motion and no commands, the robot is in {:?} with errors {:#x}",
        s.robot_mode(),
        s.error_flags
    );
    robot.disconnect(backend, 0);
}
