//! `[chop_loop_io]` of the controller's TOML: how a task observes and
//! runs skills over iceoryx2.

use serde::{Deserialize, Serialize};

/// A setting of [`IceoryxIoConfig`] out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("chop loop I/O config: {field} = {value} is out of range ({why})")]
pub struct IoConfigError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What is allowed.
    pub why: &'static str,
}

/// How the loop observes and runs skills over iceoryx2 (`[chop_loop_io]`
/// in the controller's TOML). Every field has a default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IceoryxIoConfig {
    /// Hold after the observe move before the frame counts, s. Default
    /// 0.2 s: the impedance law's residual swing has died down, as a
    /// camera exposure needs (lockstep uses 0.1 s of simulated time).
    pub settle_s: f64,
    /// Longest wait for detections of a frame captured after the arm
    /// settled, s (wall clock). Default 5 s: vision-host answers a frame in
    /// well under a second, so this is a dead or stalled vision.
    pub detections_timeout_s: f64,
    /// Ask the plant for a frame (PlantControl RequestFrame) after settling,
    /// for a camera that only renders on request (`plant-sim --fps 0`).
    /// Default true; a streaming camera just publishes one frame more.
    pub request_frames: bool,
    /// While waiting, ask for a frame again after this long, s. Default 1 s.
    pub frame_request_interval_s: f64,
    /// Longest a skill may run before it is cancelled and the arm holds,
    /// s (wall clock). Default 60 s.
    pub skill_timeout_s: f64,
}

impl Default for IceoryxIoConfig {
    fn default() -> Self {
        Self {
            settle_s: 0.2,
            detections_timeout_s: 5.0,
            request_frames: true,
            frame_request_interval_s: 1.0,
            skill_timeout_s: 60.0,
        }
    }
}

impl IceoryxIoConfig {
    /// Checks that every duration is finite and in range.
    pub fn validate(&self) -> Result<(), IoConfigError> {
        let check = |field, value: f64, min: f64, why| {
            if value.is_finite() && value >= min && value <= 3600.0 {
                Ok(())
            } else {
                Err(IoConfigError { field, value, why })
            }
        };
        check("settle_s", self.settle_s, 0.0, "0 to 3600 s")?;
        check(
            "detections_timeout_s",
            self.detections_timeout_s,
            0.01,
            "0.01 to 3600 s",
        )?;
        check(
            "frame_request_interval_s",
            self.frame_request_interval_s,
            0.01,
            "0.01 to 3600 s",
        )?;
        check(
            "skill_timeout_s",
            self.skill_timeout_s,
            0.1,
            "0.1 to 3600 s",
        )
    }
}
