//! Property tests over the public API: decoding arbitrary bytes never
//! panics, a truncated or over-long message is always an error, and every
//! encodable value of every message, in every version, round-trips.

use std::fmt::Debug;

use proptest::prelude::*;
use proptest::sample::select;
use robochop_fci::*;

const BUF: usize = 4096;

fn versions() -> impl Strategy<Value = ProtocolVersion> {
    select(ProtocolVersion::ALL.to_vec())
}

/// Any f64 bit pattern, NaNs and infinities included: the wire carries
/// whatever the peer computed.
fn f64_bits() -> impl Strategy<Value = f64> {
    any::<u64>().prop_map(f64::from_bits)
}

fn f64s<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    proptest::collection::vec(f64_bits(), N).prop_map(|v| {
        let mut a = [0.0; N];
        a.copy_from_slice(&v);
        a
    })
}

/// Tries every decoder on `bytes`; none may panic.
fn decode_everything(v: ProtocolVersion, bytes: &[u8]) {
    let _ = CommandHeader::decode(v, bytes);
    let _ = CommandHeader::peek(v, bytes);
    let _ = frame_len(bytes);
    let _ = RobotState::peek_message_id(bytes);
    let _ = RobotState::decode(v, bytes);
    let _ = RobotCommand::decode(v, bytes);
    let _ = ConnectRequest::decode(v, bytes);
    let _ = ConnectReply::decode(v, bytes);
    let _ = MoveRequest::decode(v, bytes);
    let _ = StopMoveRequest::decode(v, bytes);
    let _ = SetCollisionBehaviorRequest::decode(v, bytes);
    let _ = SetJointImpedanceRequest::decode(v, bytes);
    let _ = SetCartesianImpedanceRequest::decode(v, bytes);
    let _ = SetGuidingModeRequest::decode(v, bytes);
    let _ = SetEeToKRequest::decode(v, bytes);
    let _ = SetNeToEeRequest::decode(v, bytes);
    let _ = SetLoadRequest::decode(v, bytes);
    let _ = SetFiltersRequest::decode(v, bytes);
    let _ = AutomaticErrorRecoveryRequest::decode(v, bytes);
    let _ = MoveReply::decode(v, bytes);
    let _ = StopMoveReply::decode(v, bytes);
    let _ = SetterReply::decode(v, bytes);
    let _ = AutomaticErrorRecoveryReply::decode(v, bytes);
}

/// Encodes `m`, checks the size, decodes it back and checks that the value
/// and the bytes survive, and that every shorter or longer slice of the
/// encoding is refused as the wrong length.
fn check_round_trip<M>(v: ProtocolVersion, m: &M) -> Result<(), TestCaseError>
where
    M: WireMessage + PartialEq + Debug,
{
    let mut first = [0u8; BUF];
    let n = m
        .encode(v, &mut first)
        .map_err(|e| TestCaseError::fail(format!("encode: {e}")))?;
    prop_assert_eq!(n, M::size_bytes(v));
    let back =
        M::decode(v, &first[..n]).map_err(|e| TestCaseError::fail(format!("decode: {e}")))?;
    let mut second = [0u8; BUF];
    let n2 = back
        .encode(v, &mut second)
        .map_err(|e| TestCaseError::fail(format!("re-encode: {e}")))?;
    // Bit for bit, NaN payloads included.
    prop_assert_eq!(&first[..n], &second[..n2]);
    // Equal as values too, unless a NaN makes the value unequal to itself.
    #[allow(clippy::eq_op)]
    let comparable = m == m;
    if comparable {
        prop_assert_eq!(&back, m);
    }
    for len in [0, 1, n / 2, n - 1, n + 1, n + 8] {
        let r = M::decode(v, &first[..len]);
        prop_assert!(
            matches!(r, Err(WireError::WrongLength { expected, actual, .. })
                if expected == n && actual == len),
            "length {} gave {:?}",
            len,
            r
        );
    }
    // A buffer one byte short is refused too, without writing past it.
    let mut short = [0u8; BUF];
    let r = m.encode(v, &mut short[..n - 1]);
    prop_assert!(
        matches!(r, Err(WireError::BufferTooSmall { .. })),
        "short buffer gave {:?}",
        r
    );
    Ok(())
}

/// Random bytes made a valid robot state of version `v`: valid mode codes
/// and 0/1 bools at the documented offsets (rbk_types.h lines 79-83).
fn valid_state_bytes(v: ProtocolVersion) -> impl Strategy<Value = Vec<u8>> {
    let mg_modes: u8 = if v.has_motion_generator_none() { 6 } else { 5 };
    (
        proptest::collection::vec(any::<u8>(), RobotState::SIZE_BYTES),
        0..mg_modes,
        0u8..4,
        0u8..7,
        proptest::collection::vec(any::<bool>(), 82),
    )
        .prop_map(|(mut b, mg, ctrl, robot, flags)| {
            b[2280] = mg;
            b[2281] = ctrl;
            for (i, f) in flags.iter().enumerate() {
                b[2282 + i] = u8::from(*f);
            }
            b[2364] = robot;
            b
        })
}

fn motion_command() -> impl Strategy<Value = MotionGeneratorCommand> {
    (
        f64s::<7>(),
        f64s::<7>(),
        f64s::<16>(),
        f64s::<6>(),
        f64s::<2>(),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(
            |(q_c, dq_c, o_t_ee_c, o_dp_ee_c, elbow_c, valid_elbow, finished)| {
                MotionGeneratorCommand {
                    q_c,
                    dq_c,
                    o_t_ee_c,
                    o_dp_ee_c,
                    elbow_c,
                    valid_elbow,
                    motion_generation_finished: finished,
                }
            },
        )
}

fn robot_command(v: ProtocolVersion) -> impl Strategy<Value = RobotCommand> {
    let can_finish = v.has_torque_command_finished();
    (any::<u64>(), motion_command(), f64s::<7>(), any::<bool>()).prop_map(
        move |(message_id, motion, tau_j_d, finished)| RobotCommand {
            message_id,
            motion,
            control: ControllerCommand {
                tau_j_d,
                torque_command_finished: finished && can_finish,
            },
        },
    )
}

fn deviation() -> impl Strategy<Value = Deviation> {
    (f64_bits(), f64_bits(), f64_bits()).prop_map(|(translation, rotation, elbow)| Deviation {
        translation,
        rotation,
        elbow,
    })
}

fn move_request(v: ProtocolVersion) -> impl Strategy<Value = MoveRequest> {
    let controllers = vec![
        MoveControllerMode::JointImpedance,
        MoveControllerMode::CartesianImpedance,
        MoveControllerMode::ExternalController,
    ];
    let generators: Vec<_> = [
        MoveMotionGeneratorMode::JointPosition,
        MoveMotionGeneratorMode::JointVelocity,
        MoveMotionGeneratorMode::CartesianPosition,
        MoveMotionGeneratorMode::CartesianVelocity,
        MoveMotionGeneratorMode::None,
    ]
    .into_iter()
    .filter(|m| m.code(v).is_ok())
    .collect();
    (
        any::<u32>(),
        select(controllers),
        select(generators),
        deviation(),
        deviation(),
    )
        .prop_map(|(command_id, c, g, path, goal)| MoveRequest {
            command_id,
            controller_mode: c,
            motion_generator_mode: g,
            maximum_path_deviation: path,
            maximum_goal_pose_deviation: goal,
        })
}

fn collision_behavior() -> impl Strategy<Value = SetCollisionBehaviorRequest> {
    (
        any::<u32>(),
        (f64s::<7>(), f64s::<7>(), f64s::<7>(), f64s::<7>()),
        (f64s::<6>(), f64s::<6>(), f64s::<6>(), f64s::<6>()),
    )
        .prop_map(
            |(command_id, (a, b, c, d), (e, f, g, h))| SetCollisionBehaviorRequest {
                command_id,
                lower_torque_thresholds_acceleration: a,
                upper_torque_thresholds_acceleration: b,
                lower_torque_thresholds_nominal: c,
                upper_torque_thresholds_nominal: d,
                lower_force_thresholds_acceleration: e,
                upper_force_thresholds_acceleration: f,
                lower_force_thresholds_nominal: g,
                upper_force_thresholds_nominal: h,
            },
        )
}

/// A status of type `S` that exists in `v`, with a command it answers.
fn status_reply<S: ReplyStatus + 'static>(
    v: ProtocolVersion,
    commands: &[Command],
) -> impl Strategy<Value = StatusReply<S>> {
    let commands: Vec<Command> = commands
        .iter()
        .copied()
        .filter(|c| v.has_command(*c) && S::answers(*c))
        .collect();
    (select(commands), any::<u32>(), select(S::table(v).to_vec())).prop_map(
        |(command, command_id, status)| StatusReply {
            command,
            command_id,
            status,
        },
    )
}

const SETTERS: [Command; 8] = [
    Command::SetCollisionBehavior,
    Command::SetJointImpedance,
    Command::SetCartesianImpedance,
    Command::SetGuidingMode,
    Command::SetEeToK,
    Command::SetNeToEe,
    Command::SetLoad,
    Command::SetFilters,
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    #[test]
    fn decoding_arbitrary_bytes_never_panics(
        v in versions(),
        bytes in proptest::collection::vec(any::<u8>(), 0..BUF),
    ) {
        decode_everything(v, &bytes);
    }

    #[test]
    fn decoding_arbitrary_headed_bytes_never_panics(
        v in versions(),
        code in 0u32..16,
        id in any::<u32>(),
        body in proptest::collection::vec(any::<u8>(), 0..600),
    ) {
        // Random bytes rarely carry a known command code and a matching
        // size; these do, to reach the payload decoders.
        let size = u32::try_from(12 + body.len()).unwrap_or(u32::MAX);
        let mut bytes = Vec::with_capacity(12 + body.len());
        bytes.extend_from_slice(&code.to_le_bytes());
        bytes.extend_from_slice(&id.to_le_bytes());
        bytes.extend_from_slice(&size.to_le_bytes());
        bytes.extend_from_slice(&body);
        decode_everything(v, &bytes);
        prop_assert_eq!(frame_len(&bytes), Ok(bytes.len()));
    }

    #[test]
    fn robot_state_bytes_round_trip((v, bytes) in versions().prop_flat_map(|v| (Just(v), valid_state_bytes(v)))) {
        let state = RobotState::decode(v, &bytes)
            .map_err(|e| TestCaseError::fail(format!("decode: {e}")))?;
        let mut out = [0u8; RobotState::SIZE_BYTES];
        prop_assert_eq!(state.encode(v, &mut out), Ok(RobotState::SIZE_BYTES));
        prop_assert_eq!(&out[..], &bytes[..]);
        check_round_trip(v, &state)?;
    }

    #[test]
    fn robot_command_round_trips((v, command) in versions().prop_flat_map(|v| (Just(v), robot_command(v)))) {
        check_round_trip(v, &command)?;
    }

    #[test]
    fn connect_round_trips(v in versions(), id in any::<u32>(), version in any::<u16>(), port in any::<u16>(), refused in any::<bool>()) {
        check_round_trip(v, &ConnectRequest { command_id: id, version, udp_port: port })?;
        let status = if refused { ConnectStatus::IncompatibleLibraryVersion } else { ConnectStatus::Success };
        check_round_trip(v, &ConnectReply { command_id: id, status, version })?;
    }

    #[test]
    fn move_round_trips((v, request) in versions().prop_flat_map(|v| (Just(v), move_request(v)))) {
        check_round_trip(v, &request)?;
        check_round_trip(v, &StopMoveRequest { command_id: request.command_id })?;
    }

    #[test]
    fn setters_round_trip(
        v in versions(),
        id in any::<u32>(),
        collision in collision_behavior(),
        k7 in f64s::<7>(),
        k6 in f64s::<6>(),
        m16 in f64s::<16>(),
        load in (f64_bits(), f64s::<3>(), f64s::<9>()),
        filters in f64s::<5>(),
        guiding in (proptest::array::uniform6(any::<bool>()), any::<bool>()),
    ) {
        check_round_trip(v, &collision)?;
        check_round_trip(v, &SetJointImpedanceRequest { command_id: id, k_theta: k7 })?;
        check_round_trip(v, &SetCartesianImpedanceRequest { command_id: id, k_x: k6 })?;
        check_round_trip(v, &SetEeToKRequest { command_id: id, ee_t_k: m16 })?;
        check_round_trip(v, &SetNeToEeRequest { command_id: id, ne_t_ee: m16 })?;
        check_round_trip(v, &SetLoadRequest { command_id: id, m_load: load.0, f_x_cload: load.1, i_load: load.2 })?;
        check_round_trip(v, &SetGuidingModeRequest { command_id: id, guiding_mode: guiding.0, nullspace: guiding.1 })?;
        let filters = SetFiltersRequest {
            command_id: id,
            joint_position_filter_frequency: filters[0],
            joint_velocity_filter_frequency: filters[1],
            cartesian_position_filter_frequency: filters[2],
            cartesian_velocity_filter_frequency: filters[3],
            controller_filter_frequency: filters[4],
        };
        if v.has_command(Command::SetFilters) {
            check_round_trip(v, &filters)?;
        } else {
            let mut buf = [0u8; BUF];
            let r = filters.encode(v, &mut buf);
            prop_assert!(matches!(r, Err(WireError::NotInVersion { .. })), "got {:?}", r);
        }
        check_round_trip(v, &AutomaticErrorRecoveryRequest { command_id: id })?;
    }

    #[test]
    fn status_replies_round_trip(
        (v, m, s, setter, r) in versions().prop_flat_map(|v| (
            Just(v),
            status_reply::<MoveStatus>(v, &[Command::Move]),
            status_reply::<StopMoveStatus>(v, &[Command::StopMove]),
            status_reply::<SetterStatus>(v, &SETTERS),
            status_reply::<AutomaticErrorRecoveryStatus>(v, &[Command::AutomaticErrorRecovery]),
        ))
    ) {
        check_round_trip(v, &m)?;
        check_round_trip(v, &s)?;
        check_round_trip(v, &setter)?;
        check_round_trip(v, &r)?;
    }

    #[test]
    fn a_reply_frames_the_same_in_any_version(
        (v, m) in versions().prop_flat_map(|v| (Just(v), status_reply::<MoveStatus>(v, &[Command::Move]))),
        other in versions(),
    ) {
        // Decoding with the wrong version may fail or give another status
        // (the codes shift), but the stream stays in frame: 13 bytes.
        let mut buf = [0u8; 13];
        prop_assert_eq!(m.encode(v, &mut buf), Ok(13));
        prop_assert_eq!(frame_len(&buf), Ok(13));
        let _ = MoveReply::decode(other, &buf);
    }
}
