//! Names of the iceoryx2 services the processes talk over.
//!
//! Every name is `robochop/<instance>/<topic>`. The instance lets several
//! systems (or parallel tests) share one machine without seeing each other;
//! the default deployment uses [`DEFAULT_INSTANCE`].

use core::fmt::Write;

/// Instance name of a normal deployment.
pub const DEFAULT_INSTANCE: &str = "main";

/// Robot state, 1 kHz, plant (or robot bridge) -> controller. Payload `RobotState`.
pub const ROBOT_STATE: &str = "robot_state";
/// Torque commands, 1 kHz, controller -> plant. Payload `TorqueCommand`.
pub const TORQUE_COMMAND: &str = "torque_command";
/// Camera frames, slice of bytes with a `FrameHeader` user header.
pub const CAMERA_FRAME: &str = "camera_frame";
/// Scene detections, vision-host -> controller. Payload `Detections`.
pub const DETECTIONS: &str = "detections";
/// Controller health, controller -> anyone. Payload `ControllerHealth`.
pub const CONTROLLER_HEALTH: &str = "controller_health";
/// Skill requests to the controller. Payload `SkillRequest`.
pub const SKILL_REQUEST: &str = "skill_request";
/// Skill status from the controller. Payload `SkillStatus`.
pub const SKILL_STATUS: &str = "skill_status";
/// Plant control (frame requests, fault injection), test tools -> plant-sim.
pub const PLANT_CONTROL: &str = "plant_control";
/// Health of the Zenoh bridge on this host. Payload `BridgeHealth`.
pub const BRIDGE_HEALTH: &str = "bridge_health";

/// Longest service name this module builds, bytes.
pub const MAX_SERVICE_NAME_LEN: usize = 128;

/// Error for an instance name that cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ServiceNameError {
    /// Empty, too long, or with characters other than `[A-Za-z0-9_-]`.
    #[error("instance names must be 1-64 characters of A-Z, a-z, 0-9, '_' or '-'")]
    BadInstance,
}

/// True for a usable instance name.
pub fn valid_instance(instance: &str) -> bool {
    !instance.is_empty()
        && instance.len() <= 64
        && instance
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// `robochop/<instance>/<topic>`.
pub fn service_name(
    instance: &str,
    topic: &str,
) -> Result<heapless::String<MAX_SERVICE_NAME_LEN>, ServiceNameError> {
    if !valid_instance(instance) {
        return Err(ServiceNameError::BadInstance);
    }
    let mut s = heapless::String::new();
    write!(s, "robochop/{instance}/{topic}").map_err(|_| ServiceNameError::BadInstance)?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_namespaced() {
        assert_eq!(
            service_name("main", ROBOT_STATE).as_deref(),
            Ok("robochop/main/robot_state")
        );
        assert_eq!(
            service_name("", ROBOT_STATE),
            Err(ServiceNameError::BadInstance)
        );
        assert_eq!(
            service_name("a/b", ROBOT_STATE),
            Err(ServiceNameError::BadInstance)
        );
        let long = core::str::from_utf8(&[b'x'; 65]).expect("ascii");
        assert!(service_name(long, ROBOT_STATE).is_err());
        assert!(service_name(&long[..64], ROBOT_STATE).is_ok());
    }
}
