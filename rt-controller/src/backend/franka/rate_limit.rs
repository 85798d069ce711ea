//! The torque rate limit libfranka applies before every command it sends
//! (`rate_limiting.h`, `limitRate` with `kMaxTorqueRate`): each joint's
//! torque may change by at most 1000 Nm/s times one millisecond from the
//! torque the robot last applied (the state's `tau_J_d`). A Franka treats a
//! faster change as a discontinuity and stops with a reflex, so the client
//! smooths instead.
//!
//! The control core has its own rate limiter (against its own last
//! command); this one is against what the robot reports it applied, which
//! differs after a lost packet.

use robochop_shared::limits::{CONTROL_PERIOD_S, DOF, DTAU_MAX_NM_S};

/// `tau_nm` limited to within [`DTAU_MAX_NM_S`] × 1 ms of `applied_nm`
/// (the robot's `tau_J_d`). A non-finite torque becomes the applied one;
/// a non-finite applied torque passes `tau_nm` through unlimited, since
/// there is nothing to limit against (the robot rejects it anyway).
pub fn limit_torque_rate(tau_nm: &[f64; DOF], applied_nm: &[f64; DOF]) -> [f64; DOF] {
    let step = DTAU_MAX_NM_S * CONTROL_PERIOD_S;
    let mut out = *tau_nm;
    for (t, &last) in out.iter_mut().zip(applied_nm) {
        if !last.is_finite() {
            continue;
        }
        *t = if t.is_finite() {
            t.max(last - step).min(last + step)
        } else {
            last
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_jump_is_cut_to_one_newton_metre_per_millisecond() {
        let out = limit_torque_rate(&[10.0, -10.0, 0.5, 0.0, 0.0, 0.0, 0.0], &[0.0; DOF]);
        assert_eq!(out, [1.0, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
    }

    proptest! {
        #[test]
        fn the_change_never_exceeds_the_rate(
            tau in prop::array::uniform7(prop_oneof![-200.0f64..200.0, Just(f64::NAN), Just(f64::INFINITY)]),
            applied in prop::array::uniform7(-87.0f64..87.0),
        ) {
            let out = limit_torque_rate(&tau, &applied);
            for i in 0..DOF {
                prop_assert!(out[i].is_finite());
                prop_assert!((out[i] - applied[i]).abs() <= 1.0 + 1e-12);
                if tau[i].is_finite() && (tau[i] - applied[i]).abs() <= 1.0 {
                    prop_assert_eq!(out[i], tau[i]);
                }
            }
        }
    }
}
