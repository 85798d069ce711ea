//! Skill requests (planner to controller) and their status (controller to planner).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{
    MessageError, Validate, check_finite64, check_flag, check_known, check_non_negative32,
    check_range32, flag, wire_enum,
};

wire_enum! {
    /// What a [`SkillRequest`] asks for.
    pub enum SkillKind {
        /// Move the camera over the board and hold still for fresh detections.
        Observe = 0,
        /// Cut down through `target_board_m` with the blade along `angle_rad`,
        /// pressing with at most `force_n`, until the board is reached; then
        /// slide the blade by the offset `push_to_board_m` (zero: no slide)
        /// to part the pieces.
        Cut = 1,
        /// Push the piece at `target_board_m` to `push_to_board_m`, with at
        /// most `force_n` of contact force.
        Push = 2,
        /// Nudge the pile at `target_board_m` in direction `angle_rad` with at
        /// most `force_n`, to separate touching pieces.
        Disturb = 3,
        /// Return to the home posture.
        Home = 4,
    }
}

impl SkillKind {
    /// Whether this kind reads (target, angle, push_to, force).
    const fn uses(self) -> (bool, bool, bool, bool) {
        match self {
            SkillKind::Observe | SkillKind::Home => (false, false, false, false),
            SkillKind::Cut => (true, true, true, true),
            SkillKind::Disturb => (true, true, false, true),
            SkillKind::Push => (true, false, true, true),
        }
    }
}

wire_enum! {
    /// Where a skill is in its life.
    pub enum SkillState {
        /// No skill running.
        Idle = 0,
        /// Executing.
        Running = 1,
        /// Finished as asked.
        Done = 2,
        /// Stopped because of a [`SkillFailure`].
        Failed = 3,
        /// Stopped on request or by a newer request.
        Cancelled = 4,
    }
}

wire_enum! {
    /// Why a skill failed; `None` unless the state is [`SkillState::Failed`].
    pub enum SkillFailure {
        /// No failure.
        None = 0,
        /// The robot stopped with a safety reflex.
        Reflex = 1,
        /// Moved the whole allowed depth or path without the expected contact.
        ContactNotReached = 2,
        /// The motion would leave the allowed workspace.
        WorkspaceViolation = 3,
        /// The skill did not finish in its time budget.
        Timeout = 4,
        /// Robot or inter-process communication failed.
        Communication = 5,
        /// Detections were too old to act on.
        StaleDetections = 6,
    }
}

/// A request to run one skill; a newer `id` replaces a running one.
///
/// Parameters a kind does not use (see [`SkillKind`]) must be zero, so a
/// mix-up between kinds is caught by validation. 64 bytes
/// ([`SkillRequest::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::SkillRequest")]
pub struct SkillRequest {
    /// Unique, increasing request id; [`SkillStatus::request_id`] echoes it.
    pub id: u64,
    /// [`SkillKind`] value; read with [`SkillRequest::kind`].
    pub kind: u8,
    /// Where on the board to act: x, y in m, board frame.
    pub target_board_m: [f64; 2],
    /// Blade or nudge direction in the board frame, rad.
    pub angle_rad: f64,
    /// Push: where the push ends, x, y in m, board frame. Cut: the slide
    /// after the board is reached, an offset from `target_board_m` in m
    /// (zero: none; at most [`SkillRequest::MAX_CUT_SWEEP_M`] long).
    pub push_to_board_m: [f64; 2],
    /// Contact force limit, N (>= 0).
    pub force_n: f64,
}

impl SkillRequest {
    /// `size_of::<SkillRequest>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 64;

    /// Longest slide a cut may ask for after reaching the board, m: it parts
    /// the pieces, it is not a push.
    pub const MAX_CUT_SWEEP_M: f64 = 0.05;

    const fn bare(id: u64, kind: SkillKind) -> Self {
        Self {
            id,
            kind: kind.to_u8(),
            target_board_m: [0.0; 2],
            angle_rad: 0.0,
            push_to_board_m: [0.0; 2],
            force_n: 0.0,
        }
    }

    /// Look at the board.
    pub const fn observe(id: u64) -> Self {
        Self::bare(id, SkillKind::Observe)
    }

    /// Cut through `target_board_m` with the blade along `angle_rad`.
    pub const fn cut(id: u64, target_board_m: [f64; 2], angle_rad: f64, force_n: f64) -> Self {
        Self {
            target_board_m,
            angle_rad,
            force_n,
            ..Self::bare(id, SkillKind::Cut)
        }
    }

    /// A cut that, once the board is reached, slides the blade by
    /// `sweep_board_m` (an offset, m) to part the two pieces.
    pub const fn cut_and_sweep(
        id: u64,
        target_board_m: [f64; 2],
        angle_rad: f64,
        force_n: f64,
        sweep_board_m: [f64; 2],
    ) -> Self {
        Self {
            target_board_m,
            angle_rad,
            force_n,
            push_to_board_m: sweep_board_m,
            ..Self::bare(id, SkillKind::Cut)
        }
    }

    /// Push the piece at `target_board_m` to `push_to_board_m`.
    pub const fn push(
        id: u64,
        target_board_m: [f64; 2],
        push_to_board_m: [f64; 2],
        force_n: f64,
    ) -> Self {
        Self {
            target_board_m,
            push_to_board_m,
            force_n,
            ..Self::bare(id, SkillKind::Push)
        }
    }

    /// Nudge the pile at `target_board_m` towards `angle_rad`.
    pub const fn disturb(id: u64, target_board_m: [f64; 2], angle_rad: f64, force_n: f64) -> Self {
        Self {
            target_board_m,
            angle_rad,
            force_n,
            ..Self::bare(id, SkillKind::Disturb)
        }
    }

    /// Go home.
    pub const fn home(id: u64) -> Self {
        Self::bare(id, SkillKind::Home)
    }

    /// The skill kind, or `None` for a value no variant has.
    pub const fn kind(&self) -> Option<SkillKind> {
        SkillKind::from_u8(self.kind)
    }
}

const _: () = assert!(core::mem::size_of::<SkillRequest>() == SkillRequest::SIZE_BYTES);

fn check_unused(field: &'static str, used: bool, values: &[f64]) -> Result<(), MessageError> {
    if used || values.iter().all(|v| *v == 0.0) {
        Ok(())
    } else {
        Err(MessageError::Inconsistent {
            field,
            why: "set but unused by this skill kind",
        })
    }
}

impl Validate for SkillRequest {
    fn validate(&self) -> Result<(), MessageError> {
        let Some(kind) = self.kind() else {
            return check_known("kind", self.kind, false);
        };
        check_finite64("target_board_m", &self.target_board_m)?;
        check_finite64("angle_rad", &[self.angle_rad])?;
        check_finite64("push_to_board_m", &self.push_to_board_m)?;
        check_finite64("force_n", &[self.force_n])?;
        if self.force_n < 0.0 {
            return Err(MessageError::OutOfRange { field: "force_n" });
        }
        let (target, angle, push_to, force) = kind.uses();
        check_unused("target_board_m", target, &self.target_board_m)?;
        check_unused("angle_rad", angle, &[self.angle_rad])?;
        check_unused("push_to_board_m", push_to, &self.push_to_board_m)?;
        if kind == SkillKind::Cut {
            let [dx, dy] = self.push_to_board_m;
            if libm::hypot(dx, dy) > Self::MAX_CUT_SWEEP_M {
                return Err(MessageError::OutOfRange {
                    field: "push_to_board_m",
                });
            }
        }
        check_unused("force_n", force, &[self.force_n])
    }
}

/// Progress of the current or last skill, published by the controller.
///
/// 24 bytes ([`SkillStatus::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::SkillStatus")]
pub struct SkillStatus {
    /// [`SkillRequest::id`] this is about (0 before any request).
    pub request_id: u64,
    /// [`SkillState`] value; read with [`SkillStatus::state`].
    pub state: u8,
    /// [`SkillFailure`] value, non-`None` exactly when failed.
    pub failure: u8,
    /// 1 once the blade touched the board: the success signal of a cut.
    pub board_reached: u8,
    /// Fraction done, `[0, 1]`.
    pub progress: f32,
    /// Largest contact force seen during the skill, N.
    pub max_contact_force_n: f32,
}

impl SkillStatus {
    /// `size_of::<SkillStatus>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 24;

    /// Request `request_id` is in `state`, with no failure, nothing measured yet.
    ///
    /// For [`SkillState::Failed`] use [`SkillStatus::failed`] instead, which
    /// records why.
    pub const fn new(request_id: u64, state: SkillState) -> Self {
        Self {
            request_id,
            state: state.to_u8(),
            failure: SkillFailure::None.to_u8(),
            board_reached: 0,
            progress: 0.0,
            max_contact_force_n: 0.0,
        }
    }

    /// Request `request_id` failed because of `failure`.
    pub const fn failed(request_id: u64, failure: SkillFailure) -> Self {
        Self {
            failure: failure.to_u8(),
            ..Self::new(request_id, SkillState::Failed)
        }
    }

    /// The state, or `None` for a value no variant has.
    pub const fn state(&self) -> Option<SkillState> {
        SkillState::from_u8(self.state)
    }

    /// The failure, or `None` for a value no variant has.
    pub const fn failure(&self) -> Option<SkillFailure> {
        SkillFailure::from_u8(self.failure)
    }

    /// True once the blade touched the board.
    pub const fn board_reached(&self) -> bool {
        flag(self.board_reached)
    }

    /// Records whether the board was reached.
    pub fn set_board_reached(&mut self, reached: bool) {
        self.board_reached = u8::from(reached);
    }
}

const _: () = assert!(core::mem::size_of::<SkillStatus>() == SkillStatus::SIZE_BYTES);

/// Idle, before any request.
impl Default for SkillStatus {
    fn default() -> Self {
        Self::new(0, SkillState::Idle)
    }
}

impl Validate for SkillStatus {
    fn validate(&self) -> Result<(), MessageError> {
        let Some(state) = self.state() else {
            return check_known("state", self.state, false);
        };
        let Some(failure) = self.failure() else {
            return check_known("failure", self.failure, false);
        };
        if (state == SkillState::Failed) != (failure != SkillFailure::None) {
            return Err(MessageError::Inconsistent {
                field: "failure",
                why: "set exactly when the state is Failed",
            });
        }
        check_flag("board_reached", self.board_reached)?;
        check_range32("progress", self.progress, 0.0, 1.0)?;
        check_non_negative32("max_contact_force_n", self.max_contact_force_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<T>(v: &T) -> T
    where
        T: Serialize + serde::de::DeserializeOwned,
    {
        let mut buf = [0u8; 256];
        let bytes = postcard::to_slice(v, &mut buf).expect("buffer large enough");
        postcard::from_bytes(bytes).expect("valid encoding")
    }

    #[test]
    fn requests_round_trip_and_validate() {
        let all = [
            SkillRequest::observe(1),
            SkillRequest::cut(2, [0.1, -0.05], 0.7, 25.0),
            SkillRequest::push(3, [0.1, -0.05], [0.2, 0.1], 8.0),
            SkillRequest::disturb(4, [0.0, 0.02], -2.5, 5.0),
            SkillRequest::home(5),
        ];
        for (r, kind) in all.iter().zip(SkillKind::ALL) {
            assert_eq!(r.kind(), Some(*kind));
            assert_eq!(&round_trip(r), r);
            assert_eq!(r.validate(), Ok(()), "{r:?}");
        }
    }

    #[test]
    fn a_cut_may_slide_a_little_after_the_board() {
        let ok = SkillRequest::cut_and_sweep(1, [0.1, 0.0], 0.3, 90.0, [0.0, -0.02]);
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(round_trip(&ok), ok);
        let far = SkillRequest::cut_and_sweep(1, [0.1, 0.0], 0.3, 90.0, [0.04, -0.04]);
        assert_eq!(
            far.validate(),
            Err(MessageError::OutOfRange {
                field: "push_to_board_m"
            })
        );
    }

    #[test]
    fn request_validation_errors() {
        let mut r = SkillRequest::home(1);
        r.kind = 5;
        assert_eq!(r.kind(), None);
        assert_eq!(
            r.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "kind",
                value: 5
            })
        );
        let mut r = SkillRequest::disturb(1, [0.0, 0.0], 0.0, 10.0);
        r.push_to_board_m = [0.3, 0.0];
        assert!(matches!(
            r.validate(),
            Err(MessageError::Inconsistent {
                field: "push_to_board_m",
                ..
            })
        ));
        let r = SkillRequest::push(1, [0.0, 0.0], [0.1, 0.0], -1.0);
        assert_eq!(
            r.validate(),
            Err(MessageError::OutOfRange { field: "force_n" })
        );
        let r = SkillRequest::cut(1, [f64::NAN, 0.0], 0.0, 10.0);
        assert_eq!(
            r.validate(),
            Err(MessageError::NonFinite {
                field: "target_board_m"
            })
        );
        let mut r = SkillRequest::observe(1);
        r.force_n = 3.0;
        assert!(matches!(
            r.validate(),
            Err(MessageError::Inconsistent {
                field: "force_n",
                ..
            })
        ));
    }

    #[test]
    fn status_round_trip_and_accessors() {
        let mut s = SkillStatus::new(9, SkillState::Done);
        s.set_board_reached(true);
        s.progress = 1.0;
        s.max_contact_force_n = 17.5;
        assert_eq!(round_trip(&s), s);
        assert_eq!(s.validate(), Ok(()));
        assert!(s.board_reached());
        assert_eq!(s.state(), Some(SkillState::Done));
        assert_eq!(s.failure(), Some(SkillFailure::None));

        let f = SkillStatus::failed(10, SkillFailure::StaleDetections);
        assert_eq!(round_trip(&f), f);
        assert_eq!(f.state(), Some(SkillState::Failed));
        assert_eq!(f.failure(), Some(SkillFailure::StaleDetections));
        assert_eq!(f.validate(), Ok(()));
        assert_eq!(SkillStatus::default().validate(), Ok(()));
    }

    #[test]
    fn status_validation_errors() {
        let mut s = SkillStatus::new(1, SkillState::Failed);
        assert!(matches!(
            s.validate(),
            Err(MessageError::Inconsistent {
                field: "failure",
                ..
            })
        ));
        s = SkillStatus::failed(1, SkillFailure::Timeout);
        s.state = SkillState::Running.to_u8();
        assert!(matches!(
            s.validate(),
            Err(MessageError::Inconsistent {
                field: "failure",
                ..
            })
        ));
        s = SkillStatus::new(1, SkillState::Running);
        s.failure = 7;
        assert_eq!(
            s.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "failure",
                value: 7
            })
        );
        s = SkillStatus::new(1, SkillState::Running);
        s.state = 200;
        assert_eq!(
            s.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "state",
                value: 200
            })
        );
        s = SkillStatus::new(1, SkillState::Running);
        s.board_reached = 3;
        assert_eq!(
            s.validate(),
            Err(MessageError::InvalidFlag {
                field: "board_reached",
                value: 3
            })
        );
        s = SkillStatus::new(1, SkillState::Running);
        s.progress = -0.5;
        assert_eq!(
            s.validate(),
            Err(MessageError::OutOfRange { field: "progress" })
        );
        s = SkillStatus::new(1, SkillState::Running);
        s.max_contact_force_n = f32::NAN;
        assert_eq!(
            s.validate(),
            Err(MessageError::NonFinite {
                field: "max_contact_force_n"
            })
        );
    }

    #[test]
    fn layout() {
        assert_eq!(core::mem::offset_of!(SkillRequest, kind), 8);
        assert_eq!(core::mem::offset_of!(SkillRequest, target_board_m), 16);
        assert_eq!(core::mem::offset_of!(SkillStatus, board_reached), 10);
        assert_eq!(core::mem::offset_of!(SkillStatus, progress), 12);
    }
}
