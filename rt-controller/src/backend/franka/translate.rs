//! The robot's FCI state in the controller's terms, and back.
//!
//! The controller works on [`robochop_shared::messages::RobotState`], a
//! subset of libfranka's state with eight of its 41 error flags and six
//! robot modes. This module is the one place that maps between the two:
//! the Franka backend reads the robot through [`shared_state`], and the
//! plant's fake FCI robot writes its state through [`fci_state`], so the
//! mapping is tested once, in both directions.

use robochop_fci as fci;
use robochop_fci::{ErrorFlag, ErrorFlags};
use robochop_shared::messages::{RobotMode, RobotState, robot_errors};

/// Each error bit the controller knows, with the robot's flag for it.
/// The robot's 33 other flags read as [`robot_errors::OTHER`].
pub const ERROR_FLAGS: [(u32, ErrorFlag); 8] = [
    (
        robot_errors::JOINT_LIMIT,
        ErrorFlag::JointPositionLimitsViolation,
    ),
    (
        robot_errors::JOINT_VELOCITY_LIMIT,
        ErrorFlag::JointVelocityViolation,
    ),
    (robot_errors::TORQUE_LIMIT, ErrorFlag::TauJRangeViolation),
    (
        robot_errors::COMMUNICATION,
        ErrorFlag::CommunicationConstraintsViolation,
    ),
    (robot_errors::JOINT_REFLEX, ErrorFlag::JointReflex),
    (robot_errors::CARTESIAN_REFLEX, ErrorFlag::CartesianReflex),
    (
        robot_errors::SELF_COLLISION,
        ErrorFlag::SelfcollisionAvoidanceViolation,
    ),
    (robot_errors::POWER_LIMIT, ErrorFlag::PowerLimitViolation),
];

/// The controller's error bits for the robot's flags.
pub fn shared_error_flags(flags: &ErrorFlags) -> u32 {
    let mut bits = 0;
    let mut known = 0;
    for (bit, flag) in ERROR_FLAGS {
        if flags.is_set(flag) {
            bits |= bit;
            known += 1;
        }
    }
    if flags.count() > known {
        bits |= robot_errors::OTHER;
    }
    bits
}

/// The robot's flags for the controller's error bits
/// ([`robot_errors::OTHER`] has no one flag and sets none).
pub fn fci_error_flags(bits: u32) -> ErrorFlags {
    let mut flags = ErrorFlags::NONE;
    for (bit, flag) in ERROR_FLAGS {
        flags.set(flag, bits & bit != 0);
    }
    flags
}

/// The controller's robot mode for the robot's, given the error bits in
/// force: a reflex for lost commands or a joint limit has its own mode.
///
/// A robot not ready for FCI (`Other`: brakes closed, Desk holding it) or
/// guided by hand reads as [`RobotMode::UserStopped`]: in both the arm is
/// not the controller's to move. A recovery in progress reads as the
/// reflex it is clearing.
pub fn shared_robot_mode(mode: fci::RobotMode, error_bits: u32) -> RobotMode {
    match mode {
        fci::RobotMode::Idle => RobotMode::Idle,
        fci::RobotMode::Move => RobotMode::Move,
        fci::RobotMode::Reflex | fci::RobotMode::AutomaticErrorRecovery => {
            if error_bits & robot_errors::COMMUNICATION != 0 {
                RobotMode::CommunicationError
            } else if error_bits & robot_errors::JOINT_LIMIT != 0 {
                RobotMode::JointLimitError
            } else {
                RobotMode::Reflex
            }
        }
        fci::RobotMode::UserStopped | fci::RobotMode::Other | fci::RobotMode::Guiding => {
            RobotMode::UserStopped
        }
    }
}

/// The robot's mode for the controller's: every error mode is a reflex on
/// a Franka (its flags say which).
pub fn fci_robot_mode(mode: RobotMode) -> fci::RobotMode {
    match mode {
        RobotMode::Idle => fci::RobotMode::Idle,
        RobotMode::Move => fci::RobotMode::Move,
        RobotMode::Reflex | RobotMode::CommunicationError | RobotMode::JointLimitError => {
            fci::RobotMode::Reflex
        }
        RobotMode::UserStopped => fci::RobotMode::UserStopped,
    }
}

/// The controller's state for a robot state datagram.
///
/// The message id counts the robot's milliseconds, so it is both the
/// sequence a command echoes and the robot's clock. In a reflex the
/// errors that ended the motion (`reflex_reason`) count as active, as
/// libfranka reports them.
pub fn shared_state(s: &fci::RobotState) -> RobotState {
    let mut error_flags = shared_error_flags(&s.errors);
    if s.robot_mode == fci::RobotMode::Reflex {
        error_flags |= shared_error_flags(&s.reflex_reason);
    }
    let mut state = RobotState {
        q_rad: s.q,
        dq_rad_s: s.dq,
        tau_j_nm: s.tau_j,
        tau_j_d_nm: s.tau_j_d,
        o_t_ee: s.o_t_ee,
        o_f_ext_hat_k: s.o_f_ext_hat_k,
        time_s: s.message_id as f64 * robochop_shared::limits::CONTROL_PERIOD_S,
        sequence: s.message_id,
        error_flags,
        control_command_success_rate: s.control_command_success_rate.clamp(0.0, 1.0) as f32,
        ..RobotState::default()
    };
    state.set_robot_mode(shared_robot_mode(s.robot_mode, error_flags));
    state
}

/// The robot state datagram for a state of the controller's kind: the
/// measured fields, the mode and the errors (active, and as the reason of
/// a reflex). The robot side fills in what only it knows: the running
/// controller and motion generator, the configured load and frames.
pub fn fci_state(s: &RobotState) -> fci::RobotState {
    let mode = s.robot_mode().map_or(fci::RobotMode::Other, fci_robot_mode);
    let errors = fci_error_flags(s.error_flags);
    fci::RobotState {
        message_id: s.sequence,
        o_t_ee: s.o_t_ee,
        o_t_ee_d: s.o_t_ee,
        tau_j: s.tau_j_nm,
        tau_j_d: s.tau_j_d_nm,
        q: s.q_rad,
        q_d: s.q_rad,
        dq: s.dq_rad_s,
        o_f_ext_hat_k: s.o_f_ext_hat_k,
        errors,
        reflex_reason: if mode == fci::RobotMode::Reflex {
            errors
        } else {
            ErrorFlags::NONE
        },
        robot_mode: mode,
        control_command_success_rate: f64::from(s.control_command_success_rate),
        ..fci::RobotState::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use robochop_shared::messages::Validate;

    #[test]
    fn every_known_bit_has_its_own_flag() {
        for (bit, flag) in ERROR_FLAGS {
            let flags = fci_error_flags(bit);
            assert_eq!(flags.count(), 1);
            assert!(flags.is_set(flag));
            assert_eq!(shared_error_flags(&flags), bit);
        }
    }

    #[test]
    fn an_unmapped_robot_error_is_still_an_error() {
        let flags = ErrorFlags::NONE.with(ErrorFlag::CartesianPositionLimitsViolation);
        assert_eq!(shared_error_flags(&flags), robot_errors::OTHER);
        let mut s = fci::RobotState {
            robot_mode: fci::RobotMode::Reflex,
            reflex_reason: flags,
            ..fci::RobotState::default()
        };
        s.o_t_ee[0] = 1.0;
        let shared = shared_state(&s);
        assert_eq!(shared.robot_mode(), Some(RobotMode::Reflex));
        assert!(shared.has_error(robot_errors::OTHER));
    }

    #[test]
    fn lost_commands_and_joint_limits_have_their_modes() {
        let comm = robot_errors::COMMUNICATION;
        assert_eq!(
            shared_robot_mode(fci::RobotMode::Reflex, comm),
            RobotMode::CommunicationError
        );
        assert_eq!(
            shared_robot_mode(fci::RobotMode::Reflex, robot_errors::JOINT_LIMIT),
            RobotMode::JointLimitError
        );
        assert_eq!(
            shared_robot_mode(fci::RobotMode::Other, 0),
            RobotMode::UserStopped
        );
    }

    fn arb_mode() -> impl Strategy<Value = RobotMode> {
        prop_oneof![
            Just(RobotMode::Idle),
            Just(RobotMode::Move),
            Just(RobotMode::Reflex),
            Just(RobotMode::CommunicationError),
            Just(RobotMode::JointLimitError),
            Just(RobotMode::UserStopped),
        ]
    }

    proptest! {
        /// A state through the wire format and back is the state, but for
        /// the clock (which the robot counts in whole milliseconds).
        #[test]
        fn a_state_survives_the_round_trip(
            q in prop::array::uniform7(-2.8f64..2.8),
            dq in prop::array::uniform7(-2.0f64..2.0),
            tau in prop::array::uniform7(-80.0f64..80.0),
            wrench in prop::array::uniform6(-100.0f64..100.0),
            sequence in 0u64..1u64 << 40,
            mode in arb_mode(),
            bits in 0u32..(1 << 8),
            rate in 0.0f32..=1.0,
        ) {
            // A reflex mode comes with the flag that selects it.
            let bits = match mode {
                RobotMode::CommunicationError => robot_errors::COMMUNICATION,
                RobotMode::JointLimitError => robot_errors::JOINT_LIMIT,
                RobotMode::Reflex => bits & !(robot_errors::COMMUNICATION | robot_errors::JOINT_LIMIT),
                _ => bits,
            };
            let mut s = RobotState {
                q_rad: q,
                dq_rad_s: dq,
                tau_j_nm: tau,
                tau_j_d_nm: tau,
                o_f_ext_hat_k: wrench,
                sequence,
                time_s: sequence as f64 * 1e-3,
                error_flags: bits,
                control_command_success_rate: rate,
                ..RobotState::default()
            };
            s.set_robot_mode(mode);
            prop_assert!(s.validate().is_ok());
            let v = fci::ProtocolVersion::V5;
            let mut buf = [0u8; fci::RobotState::SIZE_BYTES];
            let n = fci::WireMessage::encode(&fci_state(&s), v, &mut buf).expect("encodes");
            let wire = <fci::RobotState as fci::WireMessage>::decode(v, &buf[..n]).expect("decodes");
            let back = shared_state(&wire);
            prop_assert_eq!(back, s);
        }
    }
}
