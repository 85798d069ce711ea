//! The simulated arm obeys the robot's rules and its physics stays sane.

use robochop_hil::arm::{ArmConfig, ArmPlant, TcpWrench};
use robochop_shared::limits::{DTAU_MAX_NM_S, Q_MAX_RAD, Q_MIN_RAD, TAU_MAX_NM};
use robochop_shared::messages::{RobotMode, TorqueCommand, robot_errors};
use robochop_shared::model::BladeDimensions;

fn zero_command(seq: u64) -> TorqueCommand {
    TorqueCommand::new([0.0; 7], seq)
}

fn max_abs_diff(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn zero_torque_leaves_the_arm_still_with_gravity_compensation() {
    let mut arm = ArmPlant::new(ArmConfig::default(), &BladeDimensions::default());
    let q0 = arm.q_rad();
    for k in 0..2000 {
        arm.step(Some(&zero_command(k)), &TcpWrench::default());
    }
    let drift = max_abs_diff(&arm.q_rad(), &q0);
    assert!(drift < 1e-6, "arm drifted {drift} rad in 2 s");
    assert_eq!(arm.mode(), RobotMode::Move);
    assert_eq!(arm.state().error_flags, 0);
}

#[test]
fn without_compensation_the_arm_falls_and_stops_at_its_limits() {
    let config = ArmConfig {
        gravity_compensation: false,
        brake_on_joint_limit: false,
        ..ArmConfig::default()
    };
    let mut arm = ArmPlant::new(config, &BladeDimensions::default());
    let q0 = arm.q_rad();
    let mut max_speed: f64 = 0.0;
    for k in 0..8000 {
        arm.step(Some(&zero_command(k)), &TcpWrench::default());
        let q = arm.q_rad();
        let dq = arm.dq_rad_s();
        assert!(
            q.iter().chain(dq.iter()).all(|v| v.is_finite()),
            "blew up at cycle {k}"
        );
        for i in 0..7 {
            assert!(
                q[i] >= Q_MIN_RAD[i] - 1e-9 && q[i] <= Q_MAX_RAD[i] + 1e-9,
                "joint {i} beyond its stop"
            );
        }
        max_speed = max_speed.max(dq.iter().fold(0.0_f64, |m, v| m.max(v.abs())));
    }
    let q = arm.q_rad();
    assert!(max_abs_diff(&q, &q0) > 0.5, "the arm fell");
    assert!(max_speed < 20.0, "speeds stay physical: {max_speed}");
    let final_speed = arm.dq_rad_s().iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(
        final_speed < 0.05,
        "the arm came to rest: {final_speed} rad/s"
    );
    let at_limit = (0..7)
        .filter(|&i| (q[i] - Q_MIN_RAD[i]).abs() < 1e-6 || (q[i] - Q_MAX_RAD[i]).abs() < 1e-6)
        .count();
    assert!(at_limit >= 1, "resting against a limit: {q:?}");
    assert!(arm.state().has_error(robot_errors::JOINT_LIMIT));
}

#[test]
fn hitting_a_limit_brakes_the_robot_with_a_reflex() {
    let config = ArmConfig {
        gravity_compensation: false,
        ..ArmConfig::default()
    };
    let mut arm = ArmPlant::new(config, &BladeDimensions::default());
    let mut stopped_at = None;
    for k in 0..5000 {
        arm.step(Some(&zero_command(k)), &TcpWrench::default());
        if arm.mode() == RobotMode::JointLimitError {
            stopped_at = Some(arm.q_rad());
            break;
        }
    }
    let q_stop = stopped_at.expect("a joint reached its limit");
    for k in 0..500 {
        arm.step(Some(&zero_command(k)), &TcpWrench::default());
    }
    assert_eq!(arm.q_rad(), q_stop, "brakes hold the arm");
    assert!(arm.dq_rad_s().iter().all(|v| *v == 0.0));
    arm.recover();
    assert_eq!(arm.mode(), RobotMode::Idle);
}

#[test]
fn twenty_missed_commands_stop_the_arm() {
    let mut arm = ArmPlant::new(ArmConfig::default(), &BladeDimensions::default());
    for k in 0..10 {
        arm.step(Some(&zero_command(k)), &TcpWrench::default());
    }
    for _ in 0..19 {
        arm.step(None, &TcpWrench::default());
    }
    assert_eq!(arm.mode(), RobotMode::Move, "19 misses are tolerated");
    arm.step(None, &TcpWrench::default());
    assert_eq!(arm.mode(), RobotMode::CommunicationError);
    assert!(arm.state().has_error(robot_errors::COMMUNICATION));
    assert!(arm.command_success_rate() <= 0.8 + 1e-12);
    // Further commands are ignored until recovery.
    arm.step(
        Some(&TorqueCommand::new([5.0; 7], 99)),
        &TcpWrench::default(),
    );
    assert!(arm.applied_torque_nm().iter().all(|t| *t == 0.0));
}

#[test]
fn torques_are_saturated_and_rate_limited() {
    let mut arm = ArmPlant::new(ArmConfig::default(), &BladeDimensions::default());
    let wild = TorqueCommand::new([500.0, -500.0, 500.0, -500.0, 500.0, -500.0, 500.0], 0);
    let step_nm = DTAU_MAX_NM_S * 0.001;
    let mut prev = [0.0; 7];
    for k in 0..200 {
        arm.step(Some(&wild), &TcpWrench::default());
        let tau = arm.applied_torque_nm();
        for i in 0..7 {
            assert!(tau[i].abs() <= TAU_MAX_NM[i] + 1e-12, "cycle {k} joint {i}");
            assert!(
                (tau[i] - prev[i]).abs() <= step_nm + 1e-12,
                "rate at cycle {k} joint {i}"
            );
        }
        prev = tau;
        if arm.mode() != RobotMode::Move {
            break; // a joint limit reflex may end it; the limits held until then
        }
    }
    assert!(arm.state().has_error(robot_errors::TORQUE_LIMIT));
}

#[test]
fn same_inputs_give_the_same_trajectory() {
    let run = || {
        let mut arm = ArmPlant::new(ArmConfig::perturbed(), &BladeDimensions::default());
        for k in 0..500 {
            let cmd = TorqueCommand::new([0.0, 2.0, 0.0, -1.0, 0.0, 0.5, 0.1], k);
            arm.step(Some(&cmd), &TcpWrench::default());
        }
        arm.state()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_contact_force_pushes_the_tcp() {
    let mut arm = ArmPlant::new(ArmConfig::default(), &BladeDimensions::default());
    let z0 = arm.o_t_ee().translation.vector.z;
    let push_up = TcpWrench {
        force_n: nalgebra::Vector3::new(0.0, 0.0, 20.0),
        ..Default::default()
    };
    for k in 0..100 {
        arm.step(Some(&zero_command(k)), &push_up);
    }
    assert!(
        arm.o_t_ee().translation.vector.z > z0 + 1e-3,
        "an upward force lifts the blade"
    );
    let est = arm.state().o_f_ext_hat_k;
    assert!(
        (est[2] - 20.0).abs() < 1.0,
        "the wrench estimate follows: {est:?}"
    );
}
