//! What a controller configuration must satisfy before anything moves:
//! every limit finite, ordered, and inside the Panda's physical range
//! (`robochop_shared::limits`, from Franka's published limits), and every
//! guard able to trip.
//!
//! The control thread clamps and compares with these numbers and never
//! checks them again: a NaN would switch a guard off silently, an inverted
//! workspace box would panic `f64::clamp`, an infinite force limit would
//! never trip. So each is checked here, once, at load; `robochop doctor
//! --config` calls the same loader.
//!
//! Where the arm has no published limit (stiffness, a force threshold), the
//! bound is this controller's: the widest range in which the 1 kHz
//! discrete impedance law stays stable and the blade stays safe to stand
//! next to. Each bound says which it is.

use robochop_shared::limits::{
    CART_A_MAX_M_S2, CART_DDW_MAX_RAD_S3, CART_DW_MAX_RAD_S2, CART_J_MAX_M_S3, CART_V_MAX_M_S,
    CART_W_MAX_RAD_S, DTAU_MAX_NM_S, Q_MAX_RAD, Q_MIN_RAD,
};

use super::{BackendConfig, ControllerConfig};
use crate::control::guards::{GuardConfig, WorkspaceBox};
use crate::control::impedance::ImpedanceGains;
use crate::control::torque_limits::TorqueLimitsConfig;
use crate::control_core::PressParams;
use crate::skills::SkillConfig;
use crate::trajectory::CartesianLimits;

/// Largest translational stiffness, N/m (ours). Twice the default: with the
/// lightest Cartesian inertia the arm shows (about 0.5 kg at the wrist),
/// `omega * dt` stays near 0.1, well inside the discrete law's stability.
pub const MAX_TRANSLATIONAL_STIFFNESS_N_M: f64 = 6000.0;
/// Largest rotational stiffness, Nm/rad (ours), by the same argument.
pub const MAX_ROTATIONAL_STIFFNESS_NM_RAD: f64 = 400.0;
/// Largest null-space and joint-limit stiffness, Nm/rad (ours).
pub const MAX_JOINT_STIFFNESS_NM_RAD: f64 = 500.0;
/// Largest force threshold, N (ours): above the original's 75-100 N press
/// with room for bone-hard produce, below what a person at the board should
/// ever meet.
pub const MAX_FORCE_N: f64 = 300.0;
/// Largest press stroke, dwell, ramp or timeout, s (ours).
pub const MAX_PRESS_TIME_S: f64 = 30.0;
/// Largest state timeout, cycles: 1 s. The robot's own rule is 20 missed
/// commands; more than a second without state is a lost robot, not a stall.
pub const MAX_STATE_TIMEOUT_CYCLES: u64 = 1000;
/// How far from the base the blade can be, m: the Panda's reach (0.855 m)
/// plus the blade, rounded up.
pub const REACH_M: f64 = 1.0;
/// The libfranka low-pass filter's largest cut-off, Hz.
pub const MAX_LOWPASS_CUTOFF_HZ: f64 = 1000.0;

/// One field out of its allowed range.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// The field, as in the file: `control.guards.max_tcp_speed_m_s`.
    pub field: String,
    /// What is wrong: the value and what is allowed.
    pub message: String,
}

type Check = Result<(), Invalid>;

fn invalid(field: &str, message: String) -> Invalid {
    Invalid {
        field: field.to_owned(),
        message,
    }
}

/// `value` finite and within `[lo, hi]`, in `unit`.
fn within(field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Check {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("{value} {unit} is outside the allowed {lo} to {hi} {unit}"),
        ))
    }
}

/// `value` finite, above 0 and at most `hi`, in `unit`.
fn positive(field: &str, value: f64, hi: f64, unit: &str) -> Check {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("{value} {unit} must be above 0 and at most {hi} {unit}"),
        ))
    }
}

/// `value` below `bound` (another field, named in `bound_name`).
fn below(field: &str, value: f64, bound_name: &str, bound: f64, unit: &str) -> Check {
    if value < bound {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("{value} {unit} must be below {bound_name} ({bound} {unit})"),
        ))
    }
}

/// `value` at most `bound` (another field, named in `bound_name`).
fn at_most(field: &str, value: f64, bound_name: &str, bound: f64, unit: &str) -> Check {
    if value <= bound {
        Ok(())
    } else {
        Err(invalid(
            field,
            format!("{value} {unit} must be at most {bound_name} ({bound} {unit})"),
        ))
    }
}

/// Every check of `config`, first failure first.
pub fn check(config: &ControllerConfig) -> Check {
    gains(&config.control.gains)?;
    torque_limits(&config.control.torque_limits)?;
    guards(&config.control.guards)?;
    skills(&config.skills, &config.control.guards)?;
    loop_forces(config)?;
    board_in_workspace(config)?;
    posture(config)?;
    backend(&config.backend)?;
    let n = config.state_timeout_cycles;
    if !(1..=MAX_STATE_TIMEOUT_CYCLES).contains(&n) {
        return Err(invalid(
            "state_timeout_cycles",
            format!(
                "{n} is outside the allowed 1 to {MAX_STATE_TIMEOUT_CYCLES} cycles (1 ms each)"
            ),
        ));
    }
    Ok(())
}

/// A Franka backend's address is an IP address (a robot PC has static
/// addresses; no name lookup at start) and its version one the client
/// speaks.
fn backend(b: &BackendConfig) -> Check {
    let BackendConfig::Franka {
        address,
        protocol_version,
        ..
    } = b
    else {
        return Ok(());
    };
    if crate::backend::franka::parse_address(address).is_none() {
        return Err(invalid(
            "backend.address",
            format!(
                "{address:?} is not an IP address or IP:port (for example \"172.16.0.2\", port 1337 by default)"
            ),
        ));
    }
    if robochop_fci::ProtocolVersion::from_number(*protocol_version).is_err() {
        return Err(invalid(
            "backend.protocol_version",
            format!("{protocol_version} is not a supported FCI version: 5 (Panda) or 6 to 8 (FR3)"),
        ));
    }
    Ok(())
}

fn gains(g: &ImpedanceGains) -> Check {
    for (i, k) in g.translational_stiffness_n_m.iter().enumerate() {
        within(
            &format!("control.gains.translational_stiffness_n_m[{i}]"),
            *k,
            0.0,
            MAX_TRANSLATIONAL_STIFFNESS_N_M,
            "N/m",
        )?;
    }
    for (i, k) in g.rotational_stiffness_nm_rad.iter().enumerate() {
        within(
            &format!("control.gains.rotational_stiffness_nm_rad[{i}]"),
            *k,
            0.0,
            MAX_ROTATIONAL_STIFFNESS_NM_RAD,
            "Nm/rad",
        )?;
    }
    positive("control.gains.damping_ratio", g.damping_ratio, 2.0, "")?;
    within(
        "control.gains.integral_gain_per_s",
        g.integral_gain_per_s,
        0.0,
        100.0,
        "1/s",
    )?;
    within(
        "control.gains.integral_limit_n",
        g.integral_limit_n,
        0.0,
        MAX_FORCE_N,
        "N",
    )?;
    within(
        "control.gains.nullspace_stiffness_nm_rad",
        g.nullspace_stiffness_nm_rad,
        0.0,
        MAX_JOINT_STIFFNESS_NM_RAD,
        "Nm/rad",
    )
}

fn torque_limits(t: &TorqueLimitsConfig) -> Check {
    positive(
        "control.torque_limits.torque_margin",
        t.torque_margin,
        1.0,
        "",
    )?;
    positive(
        "control.torque_limits.rate_limit_nm_s",
        t.rate_limit_nm_s,
        DTAU_MAX_NM_S,
        "Nm/s",
    )?;
    if let Some(hz) = t.lowpass_cutoff_hz {
        positive(
            "control.torque_limits.lowpass_cutoff_hz",
            hz,
            MAX_LOWPASS_CUTOFF_HZ,
            "Hz",
        )?;
    }
    Ok(())
}

fn guards(g: &GuardConfig) -> Check {
    workspace(&g.workspace)?;
    within(
        "control.guards.workspace_tolerance_m",
        g.workspace_tolerance_m,
        0.0,
        0.1,
        "m",
    )?;
    positive(
        "control.guards.max_tcp_speed_m_s",
        g.max_tcp_speed_m_s,
        CART_V_MAX_M_S,
        "m/s",
    )?;
    positive(
        "control.guards.contact_force_limit_n",
        g.contact_force_limit_n,
        MAX_FORCE_N,
        "N",
    )?;
    positive(
        "control.guards.free_space_force_limit_n",
        g.free_space_force_limit_n,
        MAX_FORCE_N,
        "N",
    )?;
    at_most(
        "control.guards.free_space_force_limit_n",
        g.free_space_force_limit_n,
        "control.guards.contact_force_limit_n",
        g.contact_force_limit_n,
        "N",
    )?;
    positive(
        "control.guards.joint_limit_zone_rad",
        g.joint_limit_zone_rad,
        0.5,
        "rad",
    )?;
    within(
        "control.guards.joint_limit_stiffness_nm_rad",
        g.joint_limit_stiffness_nm_rad,
        0.0,
        MAX_JOINT_STIFFNESS_NM_RAD,
        "Nm/rad",
    )
}

fn workspace(b: &WorkspaceBox) -> Check {
    for (i, axis) in ["x", "y", "z"].into_iter().enumerate() {
        let (lo, hi) = (b.min_m[i], b.max_m[i]);
        within(
            &format!("control.guards.workspace.min_m[{i}]"),
            lo,
            -REACH_M,
            REACH_M + 0.333,
            "m",
        )?;
        within(
            &format!("control.guards.workspace.max_m[{i}]"),
            hi,
            -REACH_M,
            REACH_M + 0.333,
            "m",
        )?;
        if lo >= hi {
            return Err(invalid(
                &format!("control.guards.workspace.min_m[{i}]"),
                format!("{lo} m must be below max_m[{i}] ({hi} m): the box is empty along {axis}"),
            ));
        }
    }
    Ok(())
}

fn skills(s: &SkillConfig, g: &GuardConfig) -> Check {
    positive("skills.approach_height_m", s.approach_height_m, 0.5, "m")?;
    positive("skills.lift_height_m", s.lift_height_m, 0.5, "m")?;
    within("skills.push_height_m", s.push_height_m, 0.0, 0.05, "m")?;
    within(
        "skills.disturb_height_m",
        s.disturb_height_m,
        0.0,
        0.05,
        "m",
    )?;
    for (i, a) in s.disturb_turns_deg.iter().enumerate() {
        within(
            &format!("skills.disturb_turns_deg[{i}]"),
            *a,
            -90.0,
            90.0,
            "degrees",
        )?;
    }
    press(&s.press, g)?;
    cartesian("skills.free_limits", &s.free_limits, g)?;
    cartesian("skills.contact_limits", &s.contact_limits, g)
}

fn press(p: &PressParams, g: &GuardConfig) -> Check {
    positive("skills.press.force_n", p.force_n, MAX_FORCE_N, "N")?;
    below(
        "skills.press.force_n",
        p.force_n,
        "control.guards.contact_force_limit_n",
        g.contact_force_limit_n,
        "N",
    )?;
    positive("skills.press.max_travel_m", p.max_travel_m, 0.3, "m")?;
    within(
        "skills.press.board_z_m",
        p.board_z_m,
        -REACH_M,
        REACH_M,
        "m",
    )?;
    positive("skills.press.down_speed_m_s", p.down_speed_m_s, 0.2, "m/s")?;
    within("skills.press.ramp_s", p.ramp_s, 0.0, MAX_PRESS_TIME_S, "s")?;
    within(
        "skills.press.dwell_s",
        p.dwell_s,
        0.0,
        MAX_PRESS_TIME_S,
        "s",
    )?;
    positive("skills.press.timeout_s", p.timeout_s, MAX_PRESS_TIME_S, "s")?;
    within(
        "skills.press.stiffness_z_n_m",
        p.stiffness_z_n_m,
        0.0,
        MAX_TRANSLATIONAL_STIFFNESS_N_M,
        "N/m",
    )?;
    positive(
        "skills.press.board_tolerance_m",
        p.board_tolerance_m,
        0.02,
        "m",
    )?;
    positive(
        "skills.press.max_descent_m_s",
        p.max_descent_m_s,
        CART_V_MAX_M_S,
        "m/s",
    )?;
    below(
        "skills.press.max_descent_m_s",
        p.max_descent_m_s,
        "control.guards.max_tcp_speed_m_s",
        g.max_tcp_speed_m_s,
        "m/s",
    )?;
    within(
        "skills.press.brake_damping_n_s_m",
        p.brake_damping_n_s_m,
        0.0,
        20_000.0,
        "N s/m",
    )
}

/// Motion limits inside the Panda's Cartesian limits, and moves slower
/// than the speed guard (else every move stops the arm).
fn cartesian(section: &str, c: &CartesianLimits, g: &GuardConfig) -> Check {
    let f = |name: &str| format!("{section}.{name}");
    positive(&f("velocity_m_s"), c.velocity_m_s, CART_V_MAX_M_S, "m/s")?;
    below(
        &f("velocity_m_s"),
        c.velocity_m_s,
        "control.guards.max_tcp_speed_m_s",
        g.max_tcp_speed_m_s,
        "m/s",
    )?;
    positive(
        &f("acceleration_m_s2"),
        c.acceleration_m_s2,
        CART_A_MAX_M_S2,
        "m/s^2",
    )?;
    positive(&f("jerk_m_s3"), c.jerk_m_s3, CART_J_MAX_M_S3, "m/s^3")?;
    positive(
        &f("angular_velocity_rad_s"),
        c.angular_velocity_rad_s,
        CART_W_MAX_RAD_S,
        "rad/s",
    )?;
    positive(
        &f("angular_acceleration_rad_s2"),
        c.angular_acceleration_rad_s2,
        CART_DW_MAX_RAD_S2,
        "rad/s^2",
    )?;
    positive(
        &f("angular_jerk_rad_s3"),
        c.angular_jerk_rad_s3,
        CART_DDW_MAX_RAD_S3,
        "rad/s^3",
    )
}

/// The chop loop's forces go to the same guards as the skills': a cut
/// pressing harder than the contact reflex stops the arm mid-cut.
fn loop_forces(config: &ControllerConfig) -> Check {
    let limit = config.control.guards.contact_force_limit_n;
    let l = &config.chop_loop;
    for (field, value) in [
        ("chop_loop.cut_force_n", l.cut_force_n),
        ("chop_loop.push_force_n", l.push_force_n),
        ("chop_loop.disturb_force_n", l.disturb_force_n),
    ] {
        below(
            field,
            value,
            "control.guards.contact_force_limit_n",
            limit,
            "N",
        )?;
    }
    Ok(())
}

/// The blade must be able to reach every point of the board surface
/// without leaving the workspace box.
fn board_in_workspace(config: &ControllerConfig) -> Check {
    let board = &config.cell.board;
    let b = &config.control.guards.workspace;
    let [hx, hy] = board.half_extents_m();
    for corner in [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]] {
        let p = board.board_to_base(nalgebra::Point3::new(corner[0], corner[1], 0.0));
        let inside = (0..3).all(|i| p[i] >= b.min_m[i] && p[i] <= b.max_m[i]);
        if !inside {
            return Err(invalid(
                "control.guards.workspace",
                format!(
                    "the board corner at base ({:.3}, {:.3}, {:.3}) m is outside the box {:?} to {:?} m: the blade could not reach it",
                    p[0], p[1], p[2], b.min_m, b.max_m
                ),
            ));
        }
    }
    Ok(())
}

fn posture(config: &ControllerConfig) -> Check {
    let Some(q) = &config.nullspace_posture_rad else {
        return Ok(());
    };
    for (i, v) in q.iter().enumerate() {
        within(
            &format!("nullspace_posture_rad[{i}]"),
            *v,
            Q_MIN_RAD[i],
            Q_MAX_RAD[i],
            "rad",
        )?;
    }
    Ok(())
}
