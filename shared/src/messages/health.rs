//! Real-time controller health, published a few times per second.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{
    MessageError, RobotMode, Validate, check_bits, check_finite64, check_known,
    check_non_negative32, wire_enum,
};

wire_enum! {
    /// Whether the control thread got the real-time setup it asked for.
    pub enum RtMode {
        /// Real-time scheduling and locked memory are in effect.
        Enforced = 0,
        /// Real-time setup was not requested (simulation, CI).
        Ignored = 1,
        /// Requested but (partly) refused; running best effort.
        Degraded = 2,
    }
}

/// Bits of [`ControllerHealth::flags`].
pub mod health_flags {
    /// Detections are older than the planner's limit.
    pub const VISION_STALE: u32 = 1 << 0;
    /// The command watchdog stopped the robot (commands came too late).
    pub const WATCHDOG_TRIPPED: u32 = 1 << 1;
    /// Overruns exceeded their allowed rate in the last window.
    pub const OVERRUN_BUDGET_EXCEEDED: u32 = 1 << 2;
    /// The robot is in an error mode.
    pub const ROBOT_ERROR: u32 = 1 << 3;
    /// A torque command was clamped to the limits in the last window.
    pub const TORQUE_CLAMPED: u32 = 1 << 4;
    /// Every defined bit; others are rejected by validation.
    pub const ALL: u32 =
        VISION_STALE | WATCHDOG_TRIPPED | OVERRUN_BUDGET_EXCEEDED | ROBOT_ERROR | TORQUE_CLAMPED;
}

/// Timing and status counters of the control loop.
///
/// Latencies and compute times are over the last reporting window.
/// 56 bytes ([`ControllerHealth::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::ControllerHealth")]
pub struct ControllerHealth {
    /// Controller time of this report, s.
    pub time_s: f64,
    /// Control cycles since start.
    pub cycles: u64,
    /// Cycles since start that missed their deadline (<= `cycles`).
    pub overruns: u64,
    /// 99th percentile of wake-up latency, us.
    pub wakeup_latency_p99_us: f32,
    /// Largest wake-up latency, us.
    pub wakeup_latency_max_us: f32,
    /// 99th percentile of compute time per cycle, us.
    pub compute_p99_us: f32,
    /// Largest compute time per cycle, us.
    pub compute_max_us: f32,
    /// [`RtMode`] value; read with [`ControllerHealth::rt_mode`].
    pub rt_mode: u8,
    /// [`RobotMode`] value; read with [`ControllerHealth::robot_mode`].
    pub robot_mode: u8,
    /// Age of the newest detections, s (time since start before the first).
    pub detections_age_s: f32,
    /// Bit set of [`health_flags`].
    pub flags: u32,
}

impl ControllerHealth {
    /// `size_of::<ControllerHealth>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 56;

    /// The real-time mode, or `None` for a value no variant has.
    pub const fn rt_mode(&self) -> Option<RtMode> {
        RtMode::from_u8(self.rt_mode)
    }

    /// Stores `mode`.
    pub fn set_rt_mode(&mut self, mode: RtMode) {
        self.rt_mode = mode.to_u8();
    }

    /// The robot mode, or `None` for a value no variant has.
    pub const fn robot_mode(&self) -> Option<RobotMode> {
        RobotMode::from_u8(self.robot_mode)
    }

    /// Stores `mode`.
    pub fn set_robot_mode(&mut self, mode: RobotMode) {
        self.robot_mode = mode.to_u8();
    }

    /// True when every bit of `flags` (from [`health_flags`]) is set.
    pub const fn has_flag(&self, flags: u32) -> bool {
        self.flags & flags == flags
    }

    /// Sets or clears the bits of `flags`.
    pub fn set_flag(&mut self, flags: u32, on: bool) {
        if on {
            self.flags |= flags;
        } else {
            self.flags &= !flags;
        }
    }
}

const _: () = assert!(core::mem::size_of::<ControllerHealth>() == ControllerHealth::SIZE_BYTES);

/// Nothing run yet, real-time not requested, robot idle.
impl Default for ControllerHealth {
    fn default() -> Self {
        Self {
            time_s: 0.0,
            cycles: 0,
            overruns: 0,
            wakeup_latency_p99_us: 0.0,
            wakeup_latency_max_us: 0.0,
            compute_p99_us: 0.0,
            compute_max_us: 0.0,
            rt_mode: RtMode::Ignored.to_u8(),
            robot_mode: RobotMode::Idle.to_u8(),
            detections_age_s: 0.0,
            flags: 0,
        }
    }
}

impl Validate for ControllerHealth {
    fn validate(&self) -> Result<(), MessageError> {
        check_finite64("time_s", &[self.time_s])?;
        if self.overruns > self.cycles {
            return Err(MessageError::Inconsistent {
                field: "overruns",
                why: "more overruns than cycles",
            });
        }
        check_non_negative32("wakeup_latency_p99_us", self.wakeup_latency_p99_us)?;
        check_non_negative32("wakeup_latency_max_us", self.wakeup_latency_max_us)?;
        check_non_negative32("compute_p99_us", self.compute_p99_us)?;
        check_non_negative32("compute_max_us", self.compute_max_us)?;
        check_known("rt_mode", self.rt_mode, self.rt_mode().is_some())?;
        check_known("robot_mode", self.robot_mode, self.robot_mode().is_some())?;
        check_non_negative32("detections_age_s", self.detections_age_s)?;
        check_bits("flags", self.flags, health_flags::ALL)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ControllerHealth {
        let mut h = ControllerHealth {
            time_s: 60.0,
            cycles: 60_000,
            overruns: 3,
            wakeup_latency_p99_us: 42.0,
            wakeup_latency_max_us: 180.5,
            compute_p99_us: 95.0,
            compute_max_us: 210.0,
            detections_age_s: 0.4,
            ..ControllerHealth::default()
        };
        h.set_rt_mode(RtMode::Degraded);
        h.set_robot_mode(RobotMode::Move);
        h.set_flag(
            health_flags::VISION_STALE | health_flags::TORQUE_CLAMPED,
            true,
        );
        h
    }

    #[test]
    fn postcard_round_trip() {
        let h = sample();
        let mut buf = [0u8; 2 * ControllerHealth::SIZE_BYTES];
        let bytes = postcard::to_slice(&h, &mut buf).expect("buffer large enough");
        let back: ControllerHealth = postcard::from_bytes(bytes).expect("valid encoding");
        assert_eq!(back, h);
        assert_eq!(back.validate(), Ok(()));
    }

    #[test]
    fn accessors() {
        let mut h = sample();
        assert_eq!(h.rt_mode(), Some(RtMode::Degraded));
        assert_eq!(h.robot_mode(), Some(RobotMode::Move));
        assert!(h.has_flag(health_flags::VISION_STALE));
        assert!(!h.has_flag(health_flags::WATCHDOG_TRIPPED));
        h.set_flag(health_flags::VISION_STALE, false);
        assert!(!h.has_flag(health_flags::VISION_STALE));
        assert!(h.has_flag(health_flags::TORQUE_CLAMPED));
        assert_eq!(ControllerHealth::default().validate(), Ok(()));
    }

    #[test]
    fn validation_errors() {
        let mut h = sample();
        h.overruns = h.cycles + 1;
        assert!(matches!(
            h.validate(),
            Err(MessageError::Inconsistent {
                field: "overruns",
                ..
            })
        ));
        let mut h = sample();
        h.rt_mode = 3;
        assert_eq!(
            h.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "rt_mode",
                value: 3
            })
        );
        let mut h = sample();
        h.robot_mode = 99;
        assert_eq!(
            h.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "robot_mode",
                value: 99
            })
        );
        let mut h = sample();
        h.flags = 1 << 20;
        assert_eq!(
            h.validate(),
            Err(MessageError::UnknownFlagBits {
                field: "flags",
                bits: 1 << 20
            })
        );
        let mut h = sample();
        h.compute_max_us = -1.0;
        assert_eq!(
            h.validate(),
            Err(MessageError::OutOfRange {
                field: "compute_max_us"
            })
        );
        let mut h = sample();
        h.detections_age_s = f32::INFINITY;
        assert_eq!(
            h.validate(),
            Err(MessageError::NonFinite {
                field: "detections_age_s"
            })
        );
    }

    #[test]
    fn layout() {
        assert_eq!(core::mem::offset_of!(ControllerHealth, rt_mode), 40);
        assert_eq!(
            core::mem::offset_of!(ControllerHealth, detections_age_s),
            44
        );
        assert_eq!(core::mem::offset_of!(ControllerHealth, flags), 48);
    }
}
