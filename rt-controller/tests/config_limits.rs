//! The controller configuration as a hostile user would write it: every
//! file the loader accepts must run the control cycle without a panic, and
//! no accepted file may switch a guard off. Files it refuses must name the
//! field.

use proptest::prelude::*;
use robochop_rt::config::ControllerConfig;
use robochop_rt::config::checks::{MAX_FORCE_N, REACH_M};
use robochop_rt::control::{GuardViolation, Guards};
use robochop_rt::control_core::{ControlCore, StopReason};
use robochop_shared::limits::{CART_V_MAX_M_S, DTAU_MAX_NM_S, Q_HOME_RAD, TAU_MAX_NM};
use robochop_shared::messages::RobotState;

/// What a careless or hostile file puts in a field: a scaled default, or
/// NaN, an infinity, zero, a negative or an absurdly large value.
#[derive(Debug, Clone, Copy)]
enum Value {
    Scaled(f64),
    Literal(f64),
}

fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        6 => (0.0..3.0f64).prop_map(Value::Scaled),
        1 => Just(Value::Literal(f64::NAN)),
        1 => Just(Value::Literal(f64::INFINITY)),
        1 => Just(Value::Literal(f64::NEG_INFINITY)),
        1 => Just(Value::Literal(0.0)),
        1 => Just(Value::Scaled(-1.0)),
        1 => Just(Value::Literal(1e12)),
    ]
}

type Field = (
    &'static str,
    fn(&ControllerConfig) -> f64,
    fn(&mut ControllerConfig, f64),
);

/// The limits a file can set, each with its getter and setter.
const FIELDS: &[Field] = &[
    (
        "translational stiffness",
        |c| c.control.gains.translational_stiffness_n_m[0],
        |c, v| c.control.gains.translational_stiffness_n_m[0] = v,
    ),
    (
        "rotational stiffness",
        |c| c.control.gains.rotational_stiffness_nm_rad[2],
        |c, v| c.control.gains.rotational_stiffness_nm_rad[2] = v,
    ),
    (
        "damping ratio",
        |c| c.control.gains.damping_ratio,
        |c, v| c.control.gains.damping_ratio = v,
    ),
    (
        "integral limit",
        |c| c.control.gains.integral_limit_n,
        |c, v| c.control.gains.integral_limit_n = v,
    ),
    (
        "torque margin",
        |c| c.control.torque_limits.torque_margin,
        |c, v| c.control.torque_limits.torque_margin = v,
    ),
    (
        "torque rate",
        |c| c.control.torque_limits.rate_limit_nm_s,
        |c, v| c.control.torque_limits.rate_limit_nm_s = v,
    ),
    (
        "low-pass",
        |_| 100.0,
        |c, v| c.control.torque_limits.lowpass_cutoff_hz = Some(v),
    ),
    (
        "workspace min z",
        |c| c.control.guards.workspace.min_m[2],
        |c, v| c.control.guards.workspace.min_m[2] = v,
    ),
    (
        "workspace max x",
        |c| c.control.guards.workspace.max_m[0],
        |c, v| c.control.guards.workspace.max_m[0] = v,
    ),
    (
        "speed limit",
        |c| c.control.guards.max_tcp_speed_m_s,
        |c, v| c.control.guards.max_tcp_speed_m_s = v,
    ),
    (
        "free-space force",
        |c| c.control.guards.free_space_force_limit_n,
        |c, v| c.control.guards.free_space_force_limit_n = v,
    ),
    (
        "contact force",
        |c| c.control.guards.contact_force_limit_n,
        |c, v| c.control.guards.contact_force_limit_n = v,
    ),
    (
        "workspace tolerance",
        |c| c.control.guards.workspace_tolerance_m,
        |c, v| c.control.guards.workspace_tolerance_m = v,
    ),
    (
        "press force",
        |c| c.skills.press.force_n,
        |c, v| c.skills.press.force_n = v,
    ),
    (
        "press timeout",
        |c| c.skills.press.timeout_s,
        |c, v| c.skills.press.timeout_s = v,
    ),
    (
        "press stiffness",
        |c| c.skills.press.stiffness_z_n_m,
        |c, v| c.skills.press.stiffness_z_n_m = v,
    ),
    (
        "free velocity",
        |c| c.skills.free_limits.velocity_m_s,
        |c, v| c.skills.free_limits.velocity_m_s = v,
    ),
    (
        "contact jerk",
        |c| c.skills.contact_limits.jerk_m_s3,
        |c, v| c.skills.contact_limits.jerk_m_s3 = v,
    ),
    (
        "cut force",
        |c| c.chop_loop.cut_force_n,
        |c, v| c.chop_loop.cut_force_n = v,
    ),
    (
        "state timeout",
        |c| c.state_timeout_cycles as f64,
        |c, v| c.state_timeout_cycles = v.clamp(0.0, 1e15) as u64,
    ),
];

/// The default config with one to three limits changed.
fn config() -> impl Strategy<Value = ControllerConfig> {
    prop::collection::vec((0..FIELDS.len(), value()), 1..=3).prop_map(|changes| {
        let mut c = ControllerConfig::default();
        for (i, v) in changes {
            let (_, get, set) = FIELDS[i];
            let x = match v {
                Value::Scaled(k) => get(&c) * k,
                Value::Literal(x) => x,
            };
            set(&mut c, x);
        }
        c
    })
}

/// A state near home, moving a little, with `force_n` pushing up on the blade.
fn state(sequence: u64, wiggle_rad: f64, force_n: f64) -> RobotState {
    let mut q = Q_HOME_RAD;
    q[0] += wiggle_rad;
    q[3] += 0.5 * wiggle_rad;
    RobotState {
        q_rad: q,
        dq_rad_s: [0.1 * wiggle_rad; 7],
        tau_j_nm: [0.0; 7],
        tau_j_d_nm: [0.0; 7],
        o_t_ee: [0.0; 16],
        o_f_ext_hat_k: [0.0, 0.0, force_n, 0.0, 0.0, 0.0],
        time_s: sequence as f64 * 1e-3,
        sequence,
        robot_mode: 0,
        error_flags: 0,
        control_command_success_rate: 1.0,
    }
}

/// Runs `cycles` cycles (holding, then pressing) and checks every command
/// is finite, saturated and rate limited.
fn run_core(config: &ControllerConfig, cycles: u64) -> ControlCore {
    let mut core = ControlCore::new(config.model(), &config.control, config.posture());
    let mut last = [0.0f64; 7];
    for k in 1..=cycles {
        if k == cycles / 2 {
            core.start_press(config.skills.press);
        }
        let wiggle = 0.02 * ((k as f64) * 0.05).sin();
        let (command, _) = core.cycle(&state(k, wiggle, 5.0));
        for i in 0..7 {
            let tau = command.tau_nm[i];
            assert!(tau.is_finite(), "cycle {k}: joint {i} torque {tau}");
            assert!(
                tau.abs() <= TAU_MAX_NM[i] + 1e-9,
                "cycle {k}: joint {i} torque {tau} above the robot's limit"
            );
            assert!(
                (tau - last[i]).abs() <= DTAU_MAX_NM_S * 1e-3 + 1e-9,
                "cycle {k}: joint {i} torque step {} above the rate limit",
                tau - last[i]
            );
        }
        last = command.tau_nm;
    }
    core
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn an_accepted_config_runs_without_a_panic_and_keeps_every_guard(c in config()) {
        let Ok(()) = c.validate("proptest") else {
            return Ok(());
        };
        run_core(&c, 200);

        // The guards trip on what the arm physically cannot do safely.
        let g = Guards::new(c.control.guards);
        let here = nalgebra::Vector3::new(0.5, 0.0, 0.2);
        let still = nalgebra::Vector3::zeros();
        let too_fast = nalgebra::Vector3::new(CART_V_MAX_M_S + 0.01, 0.0, 0.0);
        let speed = g.check(&here, &too_fast, &still, true);
        prop_assert!(matches!(speed, Some(GuardViolation::Speed { .. })), "{:?}", speed);
        let too_far = nalgebra::Vector3::new(REACH_M + 0.5, 0.0, 0.2);
        prop_assert_eq!(g.check(&too_far, &still, &still, true), Some(GuardViolation::Workspace));
        let too_hard = nalgebra::Vector3::new(0.0, 0.0, MAX_FORCE_N + 1.0);
        let force = g.check(&here, &still, &too_hard, true);
        prop_assert!(matches!(force, Some(GuardViolation::ForceReflex { .. })), "{:?}", force);

        // And the control core stops on that force.
        let mut core = ControlCore::new(c.model(), &c.control, c.posture());
        core.cycle(&state(1, 0.0, 0.0));
        core.cycle(&state(2, 0.0, MAX_FORCE_N + 1.0));
        let stopped = core.stopped();
        prop_assert!(
            matches!(stopped, Some(StopReason::Guard(GuardViolation::ForceReflex { .. }))),
            "{:?}",
            stopped
        );
    }
}

/// The tester's files, each refused naming its field.
#[test]
fn the_reported_configs_are_refused_naming_the_field() {
    let cases = [
        (
            "[control.guards.workspace]\nmin_m = [0.8, -0.3, 0.0]\nmax_m = [0.2, 0.3, 0.8]\n",
            "workspace.min_m[0]",
        ),
        (
            "[control.guards.workspace]\nmin_m = [nan, -0.3, 0.0]\nmax_m = [0.8, 0.3, 0.8]\n",
            "workspace.min_m[0]",
        ),
        (
            "[control.torque_limits]\nrate_limit_nm_s = -5.0\n",
            "rate_limit_nm_s",
        ),
        (
            "[control.guards]\ncontact_force_limit_n = nan\n",
            "contact_force_limit_n",
        ),
        (
            "[control.guards]\nfree_space_force_limit_n = inf\n",
            "free_space_force_limit_n",
        ),
        (
            "[control.guards]\nmax_tcp_speed_m_s = nan\n",
            "max_tcp_speed_m_s",
        ),
        (
            "[control.guards]\nmax_tcp_speed_m_s = 50.0\n",
            "max_tcp_speed_m_s",
        ),
        (
            "[control.guards]\nmax_tcp_speed_m_s = 0.0\n",
            "max_tcp_speed_m_s",
        ),
        (
            "[control.gains]\ntranslational_stiffness_n_m = [1e12, 3000.0, 3000.0]\n",
            "translational_stiffness_n_m[0]",
        ),
        ("state_timeout_cycles = 100000000\n", "state_timeout_cycles"),
        (
            "[chop_loop]\ncut_force_n = 1000.0\n",
            "chop_loop.cut_force_n",
        ),
        (
            "[control.guards]\nmax_tcp_speed_m_s = 0.2\n",
            "skills.free_limits.velocity_m_s",
        ),
    ];
    for (text, field) in cases {
        let e = match ControllerConfig::from_toml_str(text, "c.toml") {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(field), "{text}\n-> {e}");
        assert!(
            e.starts_with("c.toml, line ") || e.starts_with("c.toml: "),
            "{e}"
        );
    }
}

#[test]
fn the_default_config_is_accepted() {
    let c = ControllerConfig::default();
    assert_eq!(c.validate("defaults").map_err(|e| e.to_string()), Ok(()));
    run_core(&c, 400);
}
