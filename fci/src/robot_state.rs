//! The UDP robot state, streamed by the robot every millisecond.
//!
//! `rbk_types.h` `RobotState` (e6aa0fc lines 38-85; unchanged through
//! version 8): a `u64` message id, 284 doubles, two one-byte modes, two
//! `bool[41]` flag arrays, a one-byte robot mode and a double; packed, 2373
//! bytes. The robot sends it even when no motion runs; the message id counts
//! milliseconds, and a client answers a state with a
//! [`RobotCommand`](crate::RobotCommand) carrying the same id.
//!
//! Field names are libfranka's in snake case (`O_T_EE` is `o_t_ee`).
//! Poses are column-major 4x4 matrices, inertias column-major 3x3; units are
//! SI (m, rad, N, Nm, kg). Offsets (bytes from the start):
//!
//! | field | offset | field | offset |
//! |---|---|---|---|
//! | `message_id` | 0 | `joint_contact` | 1464 |
//! | `O_T_EE` | 8 | `cartesian_contact` | 1520 |
//! | `O_T_EE_d` | 136 | `joint_collision` | 1568 |
//! | `F_T_EE` | 264 | `cartesian_collision` | 1624 |
//! | `EE_T_K` | 392 | `tau_ext_hat_filtered` | 1672 |
//! | `F_T_NE` | 520 | `O_F_ext_hat_K` | 1728 |
//! | `NE_T_EE` | 648 | `K_F_ext_hat_K` | 1776 |
//! | `m_ee` | 776 | `O_dP_EE_d` | 1824 |
//! | `I_ee` | 784 | `O_ddP_O` | 1872 |
//! | `F_x_Cee` | 856 | `elbow_c` | 1896 |
//! | `m_load` | 880 | `delbow_c` | 1912 |
//! | `I_load` | 888 | `ddelbow_c` | 1928 |
//! | `F_x_Cload` | 960 | `O_T_EE_c` | 1944 |
//! | `elbow` | 984 | `O_dP_EE_c` | 2072 |
//! | `elbow_d` | 1000 | `O_ddP_EE_c` | 2120 |
//! | `tau_J` | 1016 | `theta` | 2168 |
//! | `tau_J_d` | 1072 | `dtheta` | 2224 |
//! | `dtau_J` | 1128 | `motion_generator_mode` | 2280 |
//! | `q` | 1184 | `controller_mode` | 2281 |
//! | `q_d` | 1240 | `errors` | 2282 |
//! | `dq` | 1296 | `reflex_reason` | 2323 |
//! | `dq_d` | 1352 | `robot_mode` | 2364 |
//! | `ddq_d` | 1408 | `control_command_success_rate` | 2365 |

use crate::error::WireError;
use crate::error_flags::{ERROR_FLAG_COUNT, ErrorFlags};
use crate::message::WireMessage;
use crate::modes::{ControllerMode, MotionGeneratorMode, RobotMode};
use crate::version::ProtocolVersion;
use crate::wire::{Reader, Writer};

/// The robot state datagram.
///
/// `Default` is the all-zero message (identity matrices are not filled in),
/// which is what a zeroed C++ struct decodes to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Milliseconds since the robot started streaming; strictly increasing,
    /// so a client keeps the newest of several queued states.
    pub message_id: u64,
    /// Measured end-effector pose in the base frame (`O_T_EE`).
    pub o_t_ee: [f64; 16],
    /// Last desired end-effector pose of the motion generator (`O_T_EE_d`).
    pub o_t_ee_d: [f64; 16],
    /// End effector in the flange frame (`F_T_EE`).
    pub f_t_ee: [f64; 16],
    /// Stiffness frame in the end-effector frame (`EE_T_K`).
    pub ee_t_k: [f64; 16],
    /// Nominal end effector in the flange frame (`F_T_NE`).
    pub f_t_ne: [f64; 16],
    /// End effector in the nominal end-effector frame (`NE_T_EE`).
    pub ne_t_ee: [f64; 16],
    /// Configured end-effector mass (`m_ee`).
    pub m_ee: f64,
    /// Configured end-effector inertia about its centre of mass (`I_ee`).
    pub i_ee: [f64; 9],
    /// Configured end-effector centre of mass, flange frame (`F_x_Cee`).
    pub f_x_cee: [f64; 3],
    /// Load mass set by SetLoad (`m_load`).
    pub m_load: f64,
    /// Load inertia about its centre of mass (`I_load`).
    pub i_load: [f64; 9],
    /// Load centre of mass, flange frame (`F_x_Cload`).
    pub f_x_cload: [f64; 3],
    /// Measured elbow: joint 3 position and the sign of joint 4 (`elbow`).
    pub elbow: [f64; 2],
    /// Desired elbow (`elbow_d`).
    pub elbow_d: [f64; 2],
    /// Measured link-side joint torques (`tau_J`).
    pub tau_j: [f64; 7],
    /// Desired torques without gravity, as commanded (`tau_J_d`).
    pub tau_j_d: [f64; 7],
    /// Derivative of the measured torques (`dtau_J`).
    pub dtau_j: [f64; 7],
    /// Measured joint positions (`q`).
    pub q: [f64; 7],
    /// Desired joint positions (`q_d`).
    pub q_d: [f64; 7],
    /// Measured joint velocities (`dq`).
    pub dq: [f64; 7],
    /// Desired joint velocities (`dq_d`).
    pub dq_d: [f64; 7],
    /// Desired joint accelerations (`ddq_d`).
    pub ddq_d: [f64; 7],
    /// Per-joint contact level, 0 or 1 (`joint_contact`).
    pub joint_contact: [f64; 7],
    /// Per-axis Cartesian contact level, 0 or 1 (`cartesian_contact`).
    pub cartesian_contact: [f64; 6],
    /// Per-joint collision level, 0 or 1 (`joint_collision`).
    pub joint_collision: [f64; 7],
    /// Per-axis Cartesian collision level, 0 or 1 (`cartesian_collision`).
    pub cartesian_collision: [f64; 6],
    /// Filtered external torque estimate (`tau_ext_hat_filtered`).
    pub tau_ext_hat_filtered: [f64; 7],
    /// External wrench estimate in the base frame (`O_F_ext_hat_K`).
    pub o_f_ext_hat_k: [f64; 6],
    /// External wrench estimate in the stiffness frame (`K_F_ext_hat_K`).
    pub k_f_ext_hat_k: [f64; 6],
    /// Desired end-effector twist in the base frame (`O_dP_EE_d`).
    pub o_dp_ee_d: [f64; 6],
    /// Linear acceleration of the base (`O_ddP_O`, "base_acceleration").
    pub o_ddp_o: [f64; 3],
    /// Commanded elbow (`elbow_c`).
    pub elbow_c: [f64; 2],
    /// Commanded elbow velocity (`delbow_c`).
    pub delbow_c: [f64; 2],
    /// Commanded elbow acceleration (`ddelbow_c`).
    pub ddelbow_c: [f64; 2],
    /// Commanded end-effector pose (`O_T_EE_c`).
    pub o_t_ee_c: [f64; 16],
    /// Commanded end-effector twist (`O_dP_EE_c`).
    pub o_dp_ee_c: [f64; 6],
    /// Commanded end-effector acceleration (`O_ddP_EE_c`).
    pub o_ddp_ee_c: [f64; 6],
    /// Motor positions (`theta`).
    pub theta: [f64; 7],
    /// Motor velocities (`dtheta`).
    pub dtheta: [f64; 7],
    /// The motion generator running now.
    pub motion_generator_mode: MotionGeneratorMode,
    /// The controller running now.
    pub controller_mode: ControllerMode,
    /// The errors active now.
    pub errors: ErrorFlags,
    /// The errors that ended the last motion (libfranka's
    /// `last_motion_errors`).
    pub reflex_reason: ErrorFlags,
    /// What the robot is doing.
    pub robot_mode: RobotMode,
    /// Share of the last commands that arrived in time, 0 to 1.
    pub control_command_success_rate: f64,
}

impl RobotState {
    /// Size on the wire (the same in versions 5 to 8).
    pub const SIZE_BYTES: usize = 8 + 284 * 8 + 2 + 2 * ERROR_FLAG_COUNT + 1 + 8;

    fn write(&self, version: ProtocolVersion, w: &mut Writer<'_>) -> Result<(), WireError> {
        w.u64(self.message_id)?;
        w.f64s(&self.o_t_ee)?;
        w.f64s(&self.o_t_ee_d)?;
        w.f64s(&self.f_t_ee)?;
        w.f64s(&self.ee_t_k)?;
        w.f64s(&self.f_t_ne)?;
        w.f64s(&self.ne_t_ee)?;
        w.f64(self.m_ee)?;
        w.f64s(&self.i_ee)?;
        w.f64s(&self.f_x_cee)?;
        w.f64(self.m_load)?;
        w.f64s(&self.i_load)?;
        w.f64s(&self.f_x_cload)?;
        w.f64s(&self.elbow)?;
        w.f64s(&self.elbow_d)?;
        w.f64s(&self.tau_j)?;
        w.f64s(&self.tau_j_d)?;
        w.f64s(&self.dtau_j)?;
        w.f64s(&self.q)?;
        w.f64s(&self.q_d)?;
        w.f64s(&self.dq)?;
        w.f64s(&self.dq_d)?;
        w.f64s(&self.ddq_d)?;
        w.f64s(&self.joint_contact)?;
        w.f64s(&self.cartesian_contact)?;
        w.f64s(&self.joint_collision)?;
        w.f64s(&self.cartesian_collision)?;
        w.f64s(&self.tau_ext_hat_filtered)?;
        w.f64s(&self.o_f_ext_hat_k)?;
        w.f64s(&self.k_f_ext_hat_k)?;
        w.f64s(&self.o_dp_ee_d)?;
        w.f64s(&self.o_ddp_o)?;
        w.f64s(&self.elbow_c)?;
        w.f64s(&self.delbow_c)?;
        w.f64s(&self.ddelbow_c)?;
        w.f64s(&self.o_t_ee_c)?;
        w.f64s(&self.o_dp_ee_c)?;
        w.f64s(&self.o_ddp_ee_c)?;
        w.f64s(&self.theta)?;
        w.f64s(&self.dtheta)?;
        w.u8(self.motion_generator_mode.code(version)?)?;
        w.u8(self.controller_mode.code())?;
        w.bools(&self.errors.0)?;
        w.bools(&self.reflex_reason.0)?;
        w.u8(self.robot_mode.code())?;
        w.f64(self.control_command_success_rate)
    }

    fn read(version: ProtocolVersion, r: &mut Reader<'_>) -> Result<Self, WireError> {
        Ok(Self {
            message_id: r.u64()?,
            o_t_ee: r.f64s()?,
            o_t_ee_d: r.f64s()?,
            f_t_ee: r.f64s()?,
            ee_t_k: r.f64s()?,
            f_t_ne: r.f64s()?,
            ne_t_ee: r.f64s()?,
            m_ee: r.f64()?,
            i_ee: r.f64s()?,
            f_x_cee: r.f64s()?,
            m_load: r.f64()?,
            i_load: r.f64s()?,
            f_x_cload: r.f64s()?,
            elbow: r.f64s()?,
            elbow_d: r.f64s()?,
            tau_j: r.f64s()?,
            tau_j_d: r.f64s()?,
            dtau_j: r.f64s()?,
            q: r.f64s()?,
            q_d: r.f64s()?,
            dq: r.f64s()?,
            dq_d: r.f64s()?,
            ddq_d: r.f64s()?,
            joint_contact: r.f64s()?,
            cartesian_contact: r.f64s()?,
            joint_collision: r.f64s()?,
            cartesian_collision: r.f64s()?,
            tau_ext_hat_filtered: r.f64s()?,
            o_f_ext_hat_k: r.f64s()?,
            k_f_ext_hat_k: r.f64s()?,
            o_dp_ee_d: r.f64s()?,
            o_ddp_o: r.f64s()?,
            elbow_c: r.f64s()?,
            delbow_c: r.f64s()?,
            ddelbow_c: r.f64s()?,
            o_t_ee_c: r.f64s()?,
            o_dp_ee_c: r.f64s()?,
            o_ddp_ee_c: r.f64s()?,
            theta: r.f64s()?,
            dtheta: r.f64s()?,
            motion_generator_mode: MotionGeneratorMode::from_code(version, r.u8()?)?,
            controller_mode: ControllerMode::from_code(version, r.u8()?)?,
            errors: ErrorFlags(r.bools("errors")?),
            reflex_reason: ErrorFlags(r.bools("reflex_reason")?),
            robot_mode: RobotMode::from_code(version, r.u8()?)?,
            control_command_success_rate: r.f64()?,
        })
    }

    /// The message id alone, from the first 8 bytes of a datagram, so that
    /// a client draining a socket can skip stale states without decoding
    /// them whole. `None` if shorter than 8 bytes.
    pub fn peek_message_id(bytes: &[u8]) -> Option<u64> {
        bytes
            .get(..8)
            .and_then(|b| <[u8; 8]>::try_from(b).ok())
            .map(u64::from_le_bytes)
    }
}

impl WireMessage for RobotState {
    const NAME: &'static str = "robot state";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = Writer::new(out, Self::SIZE_BYTES, Self::NAME)?;
        self.write(version, &mut w)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::new(bytes, Self::SIZE_BYTES, Self::NAME)?;
        let state = Self::read(version, &mut r)?;
        debug_assert_eq!(r.offset(), Self::SIZE_BYTES);
        Ok(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error_flags::ErrorFlag;

    /// Fills every double with a distinct value in header order (the field
    /// list of rbk_types.h e6aa0fc lines 40-78), so that the bytes at each
    /// documented offset identify the field written there.
    fn numbered_state() -> RobotState {
        let mut n = 0.0;
        let mut next = || {
            n += 1.0;
            n
        };
        let mut arr = |len: usize| {
            let mut a = [0.0; 16];
            for v in a.iter_mut().take(len) {
                *v = next();
            }
            a
        };
        fn take<const N: usize>(a: [f64; 16]) -> [f64; N] {
            let mut out = [0.0; N];
            out.copy_from_slice(&a[..N]);
            out
        }
        RobotState {
            message_id: 0x0102_0304_0506_0708,
            o_t_ee: take(arr(16)),
            o_t_ee_d: take(arr(16)),
            f_t_ee: take(arr(16)),
            ee_t_k: take(arr(16)),
            f_t_ne: take(arr(16)),
            ne_t_ee: take(arr(16)),
            m_ee: arr(1)[0],
            i_ee: take(arr(9)),
            f_x_cee: take(arr(3)),
            m_load: arr(1)[0],
            i_load: take(arr(9)),
            f_x_cload: take(arr(3)),
            elbow: take(arr(2)),
            elbow_d: take(arr(2)),
            tau_j: take(arr(7)),
            tau_j_d: take(arr(7)),
            dtau_j: take(arr(7)),
            q: take(arr(7)),
            q_d: take(arr(7)),
            dq: take(arr(7)),
            dq_d: take(arr(7)),
            ddq_d: take(arr(7)),
            joint_contact: take(arr(7)),
            cartesian_contact: take(arr(6)),
            joint_collision: take(arr(7)),
            cartesian_collision: take(arr(6)),
            tau_ext_hat_filtered: take(arr(7)),
            o_f_ext_hat_k: take(arr(6)),
            k_f_ext_hat_k: take(arr(6)),
            o_dp_ee_d: take(arr(6)),
            o_ddp_o: take(arr(3)),
            elbow_c: take(arr(2)),
            delbow_c: take(arr(2)),
            ddelbow_c: take(arr(2)),
            o_t_ee_c: take(arr(16)),
            o_dp_ee_c: take(arr(6)),
            o_ddp_ee_c: take(arr(6)),
            theta: take(arr(7)),
            dtheta: take(arr(7)),
            motion_generator_mode: MotionGeneratorMode::CartesianVelocity,
            controller_mode: ControllerMode::ExternalController,
            errors: ErrorFlags::NONE
                .with(ErrorFlag::JointPositionLimitsViolation)
                .with(ErrorFlag::CommunicationConstraintsViolation),
            reflex_reason: ErrorFlags::NONE.with(ErrorFlag::BaseAccelerationInvalidReading),
            robot_mode: RobotMode::AutomaticErrorRecovery,
            control_command_success_rate: 0.25,
        }
    }

    fn f64_at(buf: &[u8], offset: usize) -> f64 {
        let mut b = [0u8; 8];
        b.copy_from_slice(&buf[offset..offset + 8]);
        f64::from_le_bytes(b)
    }

    #[test]
    fn size_is_2373() {
        // rbk_types.h (e6aa0fc) lines 38-85: 8 + 284 * 8 + 1 + 1 + 41 + 41 + 1 + 8.
        assert_eq!(RobotState::SIZE_BYTES, 2373);
    }

    #[test]
    fn every_field_is_at_its_documented_offset() {
        let state = numbered_state();
        let mut buf = [0u8; RobotState::SIZE_BYTES];
        assert_eq!(state.encode(ProtocolVersion::V5, &mut buf), Ok(2373));
        // The doubles are numbered 1..=284 in header order, so double k
        // (1-based) must sit at 8 + 8 (k - 1).
        for k in 1..=284usize {
            assert_eq!(f64_at(&buf, 8 + 8 * (k - 1)), k as f64, "double {k}");
        }
        // Named spot checks against the module's offset table (the table
        // itself follows from rbk_types.h lines 39-84).
        assert_eq!(&buf[0..8], &0x0102_0304_0506_0708u64.to_le_bytes());
        assert_eq!(f64_at(&buf, 8), state.o_t_ee[0]);
        assert_eq!(f64_at(&buf, 776), state.m_ee);
        assert_eq!(f64_at(&buf, 880), state.m_load);
        assert_eq!(f64_at(&buf, 1016), state.tau_j[0]);
        assert_eq!(f64_at(&buf, 1184), state.q[0]);
        assert_eq!(f64_at(&buf, 1296), state.dq[0]);
        assert_eq!(f64_at(&buf, 1872), state.o_ddp_o[0]);
        assert_eq!(f64_at(&buf, 1944), state.o_t_ee_c[0]);
        assert_eq!(f64_at(&buf, 2224), state.dtheta[0]);
        assert_eq!(f64_at(&buf, 2272), state.dtheta[6]);
        // Line 79: motion_generator_mode at 2280 (kCartesianVelocity = 4).
        assert_eq!(buf[2280], 4);
        // Line 80: controller_mode at 2281 (kExternalController = 2).
        assert_eq!(buf[2281], 2);
        // Line 81: errors[41] at 2282; index 0 and index 25 set.
        assert_eq!(buf[2282], 1);
        assert_eq!(buf[2282 + 25], 1);
        assert_eq!(buf[2282..2323].iter().filter(|&&b| b == 1).count(), 2);
        // Line 82: reflex_reason[41] at 2323; index 40 set.
        assert_eq!(buf[2323 + 40], 1);
        assert_eq!(buf[2323..2364].iter().filter(|&&b| b == 1).count(), 1);
        // Line 83: robot_mode at 2364 (kAutomaticErrorRecovery = 6).
        assert_eq!(buf[2364], 6);
        // Line 84: control_command_success_rate at 2365, the last 8 bytes.
        assert_eq!(f64_at(&buf, 2365), 0.25);
        assert_eq!(RobotState::decode(ProtocolVersion::V5, &buf), Ok(state));
        assert_eq!(RobotState::peek_message_id(&buf), Some(state.message_id));
    }

    #[test]
    fn zero_bytes_are_the_default_state() {
        let buf = [0u8; RobotState::SIZE_BYTES];
        assert_eq!(
            RobotState::decode(ProtocolVersion::V5, &buf),
            Ok(RobotState::default())
        );
    }

    #[test]
    fn mode_codes_match_rbk_types_h() {
        let v = ProtocolVersion::V5;
        // Lines 13-19 (kIdle = 0 ... kCartesianVelocity = 4).
        assert_eq!(MotionGeneratorMode::Idle.code(v), Ok(0));
        assert_eq!(MotionGeneratorMode::JointVelocity.code(v), Ok(2));
        assert_eq!(MotionGeneratorMode::CartesianVelocity.code(v), Ok(4));
        assert!(MotionGeneratorMode::None.code(v).is_err());
        // kNone = 5 from version 7 (dd768c8 rbk_types.h line 19).
        assert_eq!(MotionGeneratorMode::None.code(ProtocolVersion::V7), Ok(5));
        // Lines 21-26 and 28-36.
        assert_eq!(ControllerMode::Other.code(), 3);
        assert_eq!(RobotMode::Reflex.code(), 4);
        assert_eq!(RobotMode::AutomaticErrorRecovery.code(), 6);
        assert!(RobotMode::from_code(v, 7).is_err());
        assert!(ControllerMode::from_code(v, 4).is_err());
    }

    #[test]
    fn bad_bytes_are_named() {
        let mut buf = [0u8; RobotState::SIZE_BYTES];
        buf[2280] = 5;
        assert_eq!(
            RobotState::decode(ProtocolVersion::V5, &buf),
            Err(WireError::UnknownValue {
                field: "motion_generator_mode",
                value: 5,
                version: 5
            })
        );
        assert_eq!(
            RobotState::decode(ProtocolVersion::V7, &buf).map(|s| s.motion_generator_mode),
            Ok(MotionGeneratorMode::None)
        );
        buf[2280] = 0;
        buf[2330] = 7;
        assert_eq!(
            RobotState::decode(ProtocolVersion::V5, &buf),
            Err(WireError::BadBool {
                field: "reflex_reason",
                offset: 2330,
                value: 7
            })
        );
    }

    #[test]
    fn truncated_and_over_long_datagrams_are_refused() {
        let buf = [0u8; RobotState::SIZE_BYTES + 1];
        for len in [0, 8, 2372, 2374] {
            assert_eq!(
                RobotState::decode(ProtocolVersion::V5, &buf[..len]),
                Err(WireError::WrongLength {
                    message: "robot state",
                    expected: 2373,
                    actual: len
                })
            );
        }
        let mut small = [0u8; 100];
        assert!(matches!(
            RobotState::default().encode(ProtocolVersion::V5, &mut small),
            Err(WireError::BufferTooSmall { needed: 2373, .. })
        ));
    }
}
