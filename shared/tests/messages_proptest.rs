//! Property tests of the message types: postcard round trips, robustness of
//! decoding against arbitrary and damaged bytes, and pinned layouts.

use core::f32::consts::PI;
use core::mem::{align_of, size_of};

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use proptest::prelude::*;
use proptest::sample::{Index, select};
use robochop_shared::codec::{CodecError, decode, decode_message, encode, max_encoded_len};
use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::limits::DOF;
use robochop_shared::messages::*;

// ---------------------------------------------------------------- strategies

/// Any finite f64, including zeros, subnormals and extremes.
fn finite64() -> impl Strategy<Value = f64> {
    use proptest::num::f64::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO
}

/// Any finite f32, including zeros, subnormals and extremes.
fn finite32() -> impl Strategy<Value = f32> {
    use proptest::num::f32::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO
}

fn joints() -> impl Strategy<Value = [f64; DOF]> {
    prop::array::uniform7(finite64())
}

/// Column-major homogeneous transform with arbitrary finite upper rows.
fn pose() -> impl Strategy<Value = [f64; 16]> {
    prop::array::uniform16(finite64()).prop_map(|mut p| {
        p[3] = 0.0;
        p[7] = 0.0;
        p[11] = 0.0;
        p[15] = 1.0;
        p
    })
}

fn robot_mode() -> impl Strategy<Value = RobotMode> {
    select(RobotMode::ALL)
}

fn robot_state() -> impl Strategy<Value = RobotState> {
    (
        (joints(), joints(), joints(), joints()),
        pose(),
        prop::array::uniform6(finite64()),
        (
            finite64(),
            any::<u64>(),
            robot_mode(),
            any::<u32>(),
            0.0f32..=1.0,
        ),
    )
        .prop_map(
            |((q, dq, tau, tau_d), o_t_ee, wrench, (time_s, sequence, mode, flags, rate))| {
                let mut s = RobotState {
                    q_rad: q,
                    dq_rad_s: dq,
                    tau_j_nm: tau,
                    tau_j_d_nm: tau_d,
                    o_t_ee,
                    o_f_ext_hat_k: wrench,
                    time_s,
                    sequence,
                    error_flags: flags & robot_errors::ALL,
                    control_command_success_rate: rate,
                    ..RobotState::default()
                };
                s.set_robot_mode(mode);
                s
            },
        )
}

fn torque_command() -> impl Strategy<Value = TorqueCommand> {
    (joints(), any::<u64>(), any::<bool>()).prop_map(|(tau, seq, finished)| {
        let mut c = TorqueCommand::new(tau, seq);
        c.set_motion_finished(finished);
        c
    })
}

fn frame_header() -> impl Strategy<Value = FrameHeader> {
    (
        select(PixelFormat::ALL),
        1u32..=8192,
        1u32..=8192,
        0u32..=64,
        finite64(),
        pose(),
        any::<u32>(),
        any::<u64>(),
    )
        .prop_map(
            |(format, width, height, pad_px, time, pose, intrinsics_id, sequence)| {
                let mut h = FrameHeader::new(width, height, format);
                h.stride_bytes = (width + pad_px) * format.bytes_per_pixel();
                h.capture_time_s = time;
                h.o_t_ee_at_capture = pose;
                h.intrinsics_id = intrinsics_id;
                h.sequence = sequence;
                h
            },
        )
}

fn contour() -> impl Strategy<Value = FixedVec<[f32; 2], MAX_CONTOUR_POINTS>> {
    prop::collection::vec(prop::array::uniform2(finite32()), 0..=MAX_CONTOUR_POINTS)
        .prop_map(|points| FixedVec::from_slice(&points).expect("strategy stays within capacity"))
}

fn detected_object() -> impl Strategy<Value = DetectedObject> {
    (
        (select(&FoodClass::ALL[..]), 0.0f32..=1.0),
        (
            prop::array::uniform2(-1e4f32..1e4),
            prop::array::uniform2(0.0f32..1e4),
        ),
        (
            prop::array::uniform2(finite32()),
            prop::array::uniform3(finite32()),
        ),
        (any::<u32>(), 0.0f32..10.0, 0.0f32..PI),
        prop::array::uniform2(prop::array::uniform2(finite32())),
        (contour(), contour()),
    )
        .prop_map(
            |(
                (class, confidence),
                (corner, size),
                (centroid_px, centroid_board_m),
                (mask, area, axis),
                diameter,
                (cb, cp),
            )| {
                let mut o = DetectedObject {
                    confidence,
                    bbox_px: [
                        corner[0],
                        corner[1],
                        corner[0] + size[0],
                        corner[1] + size[1],
                    ],
                    centroid_px,
                    centroid_board_m,
                    mask_area_px: mask,
                    area_board_m2: area,
                    principal_axis_rad: axis,
                    longest_diameter_board_m: diameter,
                    contour_board_m: cb,
                    contour_px: cp,
                    ..DetectedObject::default()
                };
                o.set_food_class(class);
                o
            },
        )
}

fn detections() -> impl Strategy<Value = Detections> {
    (
        (any::<u64>(), finite64(), 0.0f32..1.0),
        (any::<u32>(), any::<u32>()),
        prop::collection::vec(detected_object(), 0..=MAX_OBJECTS),
    )
        .prop_map(
            |(
                (frame_sequence, capture_time_s, processing_time_s),
                (left_out, dropped),
                objects,
            )| {
                let mut d = Detections::new(frame_sequence, capture_time_s);
                d.processing_time_s = processing_time_s;
                d.objects_left_out = left_out;
                // Only a full message can have dropped pieces for capacity.
                if objects.len() == MAX_OBJECTS {
                    d.objects_dropped_over_capacity = dropped;
                }
                for o in objects {
                    d.push(o).expect("strategy stays within capacity");
                }
                d
            },
        )
}

fn point() -> impl Strategy<Value = [f64; 2]> {
    prop::array::uniform2(finite64())
}

fn force() -> impl Strategy<Value = f64> {
    0.0f64..200.0
}

fn skill_request() -> impl Strategy<Value = SkillRequest> {
    prop_oneof![
        any::<u64>().prop_map(SkillRequest::observe),
        (any::<u64>(), point(), finite64(), force())
            .prop_map(|(id, t, a, f)| SkillRequest::cut(id, t, a, f)),
        (any::<u64>(), point(), point(), force())
            .prop_map(|(id, t, to, f)| SkillRequest::push(id, t, to, f)),
        (any::<u64>(), point(), finite64(), force())
            .prop_map(|(id, t, a, f)| SkillRequest::disturb(id, t, a, f)),
        any::<u64>().prop_map(SkillRequest::home),
    ]
}

fn skill_status() -> impl Strategy<Value = SkillStatus> {
    let healthy = select(
        &[
            SkillState::Idle,
            SkillState::Running,
            SkillState::Done,
            SkillState::Cancelled,
        ][..],
    );
    let failure = select(&SkillFailure::ALL[1..]);
    (
        any::<u64>(),
        prop::option::of(failure),
        healthy,
        any::<bool>(),
        0.0f32..=1.0,
        0.0f32..1e4,
    )
        .prop_map(|(id, failure, state, board, progress, force)| {
            let mut s = match failure {
                Some(f) => SkillStatus::failed(id, f),
                None => SkillStatus::new(id, state),
            };
            s.set_board_reached(board);
            s.progress = progress;
            s.max_contact_force_n = force;
            s
        })
}

fn controller_health() -> impl Strategy<Value = ControllerHealth> {
    (
        (
            finite64(),
            any::<u64>().prop_flat_map(|cycles| (Just(cycles), 0..=cycles)),
        ),
        prop::array::uniform4(0.0f32..1e6),
        (select(RtMode::ALL), robot_mode(), 0.0f32..1e5, any::<u32>()),
    )
        .prop_map(
            |((time_s, (cycles, overruns)), t, (rt, mode, age, flags))| {
                let mut h = ControllerHealth {
                    time_s,
                    cycles,
                    overruns,
                    wakeup_latency_p99_us: t[0],
                    wakeup_latency_max_us: t[1],
                    compute_p99_us: t[2],
                    compute_max_us: t[3],
                    detections_age_s: age,
                    flags: flags & health_flags::ALL,
                    ..ControllerHealth::default()
                };
                h.set_rt_mode(rt);
                h.set_robot_mode(mode);
                h
            },
        )
}

// ---------------------------------------------------------------- properties

fn encoded<T: serde::Serialize>(value: &T) -> Vec<u8> {
    let mut buf = vec![0u8; max_encoded_len::<T>()];
    let n = encode(value, &mut buf)
        .expect("max_encoded_len is enough")
        .len();
    buf.truncate(n);
    buf
}

/// Byte edits to apply to a valid encoding: (position, new byte).
fn edits() -> impl Strategy<Value = Vec<(Index, u8)>> {
    prop::collection::vec((any::<Index>(), any::<u8>()), 1..8)
}

macro_rules! message_properties {
    ($module:ident, $ty:ty, $strategy:expr) => {
        mod $module {
            use super::*;

            proptest! {
                #[test]
                fn round_trips(value in $strategy) {
                    prop_assert_eq!(value.validate(), Ok(()), "strategy produced an invalid value");
                    let bytes = encoded(&value);
                    prop_assert!(bytes.len() <= max_encoded_len::<$ty>());
                    prop_assert_eq!(decode_message::<$ty>(&bytes), Ok(value));
                }

                #[test]
                fn truncated_encodings_are_rejected(value in $strategy, cut in any::<Index>()) {
                    let bytes = encoded(&value);
                    // Every message encodes to at least one byte.
                    let k = cut.index(bytes.len());
                    prop_assert!(
                        decode::<$ty>(&bytes[..k]).is_err(),
                        "prefix of {} of {} bytes decoded",
                        k,
                        bytes.len()
                    );
                    prop_assert!(decode::<$ty>(&bytes[..bytes.len() - 1]).is_err());
                }

                #[test]
                fn trailing_bytes_are_rejected(
                    value in $strategy,
                    extra in prop::collection::vec(any::<u8>(), 1..16),
                ) {
                    let mut bytes = encoded(&value);
                    bytes.extend_from_slice(&extra);
                    prop_assert_eq!(
                        decode::<$ty>(&bytes),
                        Err(CodecError::TrailingBytes { count: extra.len() })
                    );
                }

                #[test]
                fn arbitrary_bytes_never_panic(
                    bytes in prop::collection::vec(any::<u8>(), 0..512),
                ) {
                    let _ = decode::<$ty>(&bytes);
                    if let Ok(value) = decode_message::<$ty>(&bytes) {
                        prop_assert_eq!(decode_message::<$ty>(&encoded(&value)), Ok(value));
                    }
                }

                /// Damaged valid encodings reach deep into the decoder; whatever
                /// is accepted must be valid and survive a re-encode.
                #[test]
                fn damaged_encodings_never_panic(value in $strategy, edits in edits()) {
                    let mut bytes = encoded(&value);
                    for (at, byte) in edits {
                        let i = at.index(bytes.len());
                        bytes[i] = byte;
                    }
                    let _ = decode::<$ty>(&bytes);
                    if let Ok(value) = decode_message::<$ty>(&bytes) {
                        prop_assert_eq!(value.validate(), Ok(()));
                        prop_assert_eq!(decode_message::<$ty>(&encoded(&value)), Ok(value));
                    }
                }
            }
        }
    };
}

message_properties!(robot_state_props, RobotState, robot_state());
message_properties!(torque_command_props, TorqueCommand, torque_command());
message_properties!(frame_header_props, FrameHeader, frame_header());
message_properties!(detected_object_props, DetectedObject, detected_object());
message_properties!(detections_props, Detections, detections());
message_properties!(skill_request_props, SkillRequest, skill_request());
message_properties!(skill_status_props, SkillStatus, skill_status());
message_properties!(
    controller_health_props,
    ControllerHealth,
    controller_health()
);

proptest! {
    /// `FixedVec` behaves like a `Vec` capped at N.
    #[test]
    fn fixed_vec_matches_vec_model(items in prop::collection::vec(any::<u16>(), 0..12)) {
        let mut v = FixedVec::<u16, 8>::new();
        let mut model = Vec::new();
        for &item in &items {
            let pushed = v.push(item).is_ok();
            prop_assert_eq!(pushed, model.len() < 8);
            if pushed {
                model.push(item);
            }
        }
        prop_assert_eq!(v.as_slice(), &model[..]);
        prop_assert_eq!(v.len(), model.len());
        prop_assert_eq!(v.is_empty(), model.is_empty());
        prop_assert_eq!(v.iter().copied().collect::<Vec<_>>(), model.clone());
        prop_assert_eq!(FixedVec::<u16, 8>::from_slice(&items).is_ok(), items.len() <= 8);
    }

    /// A sequence longer than the capacity is a decoding error, not a panic
    /// or a silent truncation.
    #[test]
    fn fixed_vec_rejects_oversize_sequences(items in prop::collection::vec(any::<u16>(), 0..20)) {
        let mut buf = [0u8; 128];
        let bytes = encode(&items, &mut buf).expect("vec encodes");
        let decoded = decode::<FixedVec<u16, 8>>(bytes);
        if items.len() <= 8 {
            prop_assert_eq!(decoded.map(|v| v.as_slice().to_vec()), Ok(items));
        } else {
            prop_assert!(decoded.is_err());
        }
    }

    /// Known enum values convert both ways; unknown ones are rejected.
    #[test]
    fn wire_enums_round_trip(value in any::<u8>()) {
        fn check<E>(value: u8, all: &[E]) -> bool
        where
            E: Copy + PartialEq + Into<u8> + TryFrom<u8>,
        {
            match E::try_from(value) {
                Ok(e) => all.contains(&e) && e.into() == value,
                Err(_) => all.iter().all(|e| (*e).into() != value),
            }
        }
        prop_assert!(check(value, RobotMode::ALL));
        prop_assert!(check(value, PixelFormat::ALL));
        prop_assert!(check(value, SkillKind::ALL));
        prop_assert!(check(value, SkillState::ALL));
        prop_assert!(check(value, SkillFailure::ALL));
        prop_assert!(check(value, RtMode::ALL));
    }
}

// ---------------------------------------------------------------- fixed facts

/// Sizes and alignments are part of the shared-memory contract with every
/// other process (and language); a change here must be deliberate.
#[test]
fn layouts_are_pinned() {
    let expected: [(&str, usize, usize, usize); 8] = [
        (
            "RobotState",
            size_of::<RobotState>(),
            align_of::<RobotState>(),
            RobotState::SIZE_BYTES,
        ),
        (
            "TorqueCommand",
            size_of::<TorqueCommand>(),
            align_of::<TorqueCommand>(),
            TorqueCommand::SIZE_BYTES,
        ),
        (
            "FrameHeader",
            size_of::<FrameHeader>(),
            align_of::<FrameHeader>(),
            FrameHeader::SIZE_BYTES,
        ),
        (
            "DetectedObject",
            size_of::<DetectedObject>(),
            align_of::<DetectedObject>(),
            DetectedObject::SIZE_BYTES,
        ),
        (
            "Detections",
            size_of::<Detections>(),
            align_of::<Detections>(),
            Detections::SIZE_BYTES,
        ),
        (
            "SkillRequest",
            size_of::<SkillRequest>(),
            align_of::<SkillRequest>(),
            SkillRequest::SIZE_BYTES,
        ),
        (
            "SkillStatus",
            size_of::<SkillStatus>(),
            align_of::<SkillStatus>(),
            SkillStatus::SIZE_BYTES,
        ),
        (
            "ControllerHealth",
            size_of::<ControllerHealth>(),
            align_of::<ControllerHealth>(),
            ControllerHealth::SIZE_BYTES,
        ),
    ];
    let pinned = [
        ("RobotState", 432, 8),
        ("TorqueCommand", 72, 8),
        ("FrameHeader", 168, 8),
        ("DetectedObject", 848, 4),
        ("Detections", 20384, 8),
        ("SkillRequest", 64, 8),
        ("SkillStatus", 24, 8),
        ("ControllerHealth", 56, 8),
    ];
    for ((name, size, align, documented), (pinned_name, pinned_size, pinned_align)) in
        expected.into_iter().zip(pinned)
    {
        assert_eq!(name, pinned_name);
        assert_eq!(size, pinned_size, "size of {name}");
        assert_eq!(documented, pinned_size, "SIZE_BYTES of {name}");
        assert_eq!(align, pinned_align, "alignment of {name}");
    }
    assert!(
        size_of::<Detections>() < 32 * 1024,
        "Detections must stay under 32 KiB"
    );
}

/// Compile-time check that every payload can go into iceoryx2 shared memory,
/// plus the stable names iceoryx2 matches services by.
#[test]
fn payloads_are_zero_copy_send() {
    fn name<T: ZeroCopySend + Copy>() -> &'static str {
        // SAFETY: `type_name` has no preconditions.
        unsafe { <T as ZeroCopySend>::type_name() }
    }
    assert_eq!(name::<RobotState>(), "robochop::RobotState");
    assert_eq!(name::<TorqueCommand>(), "robochop::TorqueCommand");
    assert_eq!(name::<FrameHeader>(), "robochop::FrameHeader");
    assert_eq!(name::<DetectedObject>(), "robochop::DetectedObject");
    assert_eq!(name::<Detections>(), "robochop::Detections");
    assert_eq!(name::<SkillRequest>(), "robochop::SkillRequest");
    assert_eq!(name::<SkillStatus>(), "robochop::SkillStatus");
    assert_eq!(name::<ControllerHealth>(), "robochop::ControllerHealth");
    let _ = name::<FixedVec<[f32; 2], MAX_CONTOUR_POINTS>>();
}

/// The largest possible values of every field still fit `max_encoded_len`.
#[test]
fn worst_case_encodings_fit() {
    let mut object = DetectedObject {
        mask_area_px: u32::MAX,
        contour_board_m: FixedVec::from_slice(&[[f32::MAX; 2]; MAX_CONTOUR_POINTS]).expect("fits"),
        contour_px: FixedVec::from_slice(&[[f32::MAX; 2]; MAX_CONTOUR_POINTS]).expect("fits"),
        ..DetectedObject::default()
    };
    object.set_food_class(FoodClass::Carrot);
    let mut d = Detections::new(u64::MAX, f64::MAX);
    d.objects_left_out = u32::MAX;
    d.objects_dropped_over_capacity = u32::MAX;
    for _ in 0..MAX_OBJECTS {
        d.push(object).expect("room");
    }
    let bytes = encoded(&d);
    assert_eq!(decode_message::<Detections>(&bytes), Ok(d));

    let s = RobotState {
        sequence: u64::MAX,
        error_flags: robot_errors::ALL,
        ..RobotState::default()
    };
    assert_eq!(decode_message::<RobotState>(&encoded(&s)), Ok(s));
    let h = ControllerHealth {
        cycles: u64::MAX,
        overruns: u64::MAX,
        flags: health_flags::ALL,
        ..Default::default()
    };
    assert_eq!(decode_message::<ControllerHealth>(&encoded(&h)), Ok(h));
    let mut f = FrameHeader::new(u32::MAX / 3, u32::MAX, PixelFormat::Rgb8);
    f.intrinsics_id = u32::MAX;
    f.sequence = u64::MAX;
    assert_eq!(decode_message::<FrameHeader>(&encoded(&f)), Ok(f));
}

/// Exhaustive truncation of one populated message of each small kind
/// (the property tests sample one cut per case).
#[test]
fn every_prefix_of_small_messages_is_rejected() {
    fn all_prefixes<T: serde::Serialize + serde::de::DeserializeOwned + core::fmt::Debug>(
        value: &T,
    ) {
        let bytes = encoded(value);
        for k in 0..bytes.len() {
            assert!(
                decode::<T>(&bytes[..k]).is_err(),
                "{k}-byte prefix of {value:?} decoded"
            );
        }
    }
    all_prefixes(&RobotState {
        sequence: 1 << 40,
        ..RobotState::default()
    });
    all_prefixes(&TorqueCommand::new([1.0; DOF], 300));
    all_prefixes(&FrameHeader::new(640, 480, PixelFormat::Depth16Mm));
    all_prefixes(&SkillRequest::push(7, [0.1, 0.2], [0.3, 0.4], 9.0));
    all_prefixes(&SkillStatus::failed(8, SkillFailure::Reflex));
    all_prefixes(&ControllerHealth {
        cycles: 1000,
        overruns: 2,
        ..Default::default()
    });
}
