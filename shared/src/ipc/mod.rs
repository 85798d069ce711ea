//! The iceoryx2 services every process opens, defined once so that their
//! quality-of-service settings match (iceoryx2 refuses to open a service
//! whose settings differ from the creator's).
//!
//! Behind the `ipc` feature (which needs `std`), so the message types stay
//! usable without iceoryx2.

use std::string::{String, ToString};
use std::time::Duration;

use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::{Node, NodeName, ServiceName, SignalHandlingMode};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::ipc;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::messages::{
    BridgeHealth, ControllerHealth, Detections, FrameHeader, PlantControl, RobotState,
    SkillRequest, SkillStatus, TorqueCommand,
};
use crate::services;

pub mod abandoned;

/// The iceoryx2 service flavour used between processes.
pub type Service = ipc::Service;
/// A publish-subscribe port factory of payload `P` and user header `H`.
pub type Topic<P, H = ()> = PortFactory<Service, P, H>;

/// Largest camera frame a frame service carries: 848 x 480 RGB8.
pub const MAX_FRAME_BYTES: usize = 848 * 480 * 3;

/// An iceoryx2 failure, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("{what}: {detail}")]
pub struct IpcError {
    /// What failed (e.g. "open service robochop/main/robot_state").
    pub what: String,
    /// iceoryx2's own description.
    pub detail: String,
}

impl IpcError {
    fn new(what: impl Into<String>, detail: impl core::fmt::Debug) -> Self {
        Self {
            what: what.into(),
            detail: std::format!("{detail:?}"),
        }
    }
}

/// A node named `name`. Signals are left to the process (the binaries
/// install their own SIGINT/SIGTERM handling), and dead nodes of earlier
/// crashed processes are cleaned up so their services can be reused.
pub fn node(name: &str) -> Result<Node<Service>, IpcError> {
    // iceoryx2 warns on stderr that no config file was found; the defaults
    // are what the project uses, so only errors are worth printing.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let node_name =
        NodeName::new(name).map_err(|e| IpcError::new(std::format!("node name {name:?}"), e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|e| IpcError::new(std::format!("create node {name}"), e))?;
    let _ = node.blocking_cleanup_dead_nodes(Duration::from_millis(100));
    Ok(node)
}

fn name(instance: &str, topic: &str) -> Result<ServiceName, IpcError> {
    let s =
        services::service_name(instance, topic).map_err(|e| IpcError::new("service name", e))?;
    ServiceName::new(s.as_str()).map_err(|e| IpcError::new(std::format!("service name {s}"), e))
}

macro_rules! topic_fn {
    ($(#[$m:meta])* $fn_name:ident, $payload:ty, $topic:expr, buffer = $buf:expr, subscribers = $subs:expr, publishers = $pubs:expr) => {
        $(#[$m])*
        pub fn $fn_name(node: &Node<Service>, instance: &str) -> Result<Topic<$payload>, IpcError> {
            let n = name(instance, $topic)?;
            open_or_repair(node, &n, || {
                node.service_builder(&n)
                    .publish_subscribe::<$payload>()
                    .subscriber_max_buffer_size($buf)
                    .history_size(0)
                    .max_subscribers($subs)
                    .max_publishers($pubs)
                    .enable_safe_overflow(true)
                    .open_or_create()
            })
        }
    };
}

topic_fn!(
    /// Robot state, 1 kHz. Subscribers poll and keep the newest.
    robot_state, RobotState, services::ROBOT_STATE, buffer = 4, subscribers = 8, publishers = 2
);
topic_fn!(
    /// Torque commands, 1 kHz.
    torque_command, TorqueCommand, services::TORQUE_COMMAND, buffer = 4, subscribers = 4, publishers = 2
);
topic_fn!(
    /// Scene detections from the vision host.
    detections, Detections, services::DETECTIONS, buffer = 4, subscribers = 8, publishers = 2
);
topic_fn!(
    /// Controller health, a few times a second.
    controller_health, ControllerHealth, services::CONTROLLER_HEALTH, buffer = 8, subscribers = 8, publishers = 2
);
topic_fn!(
    /// Skill requests to the controller.
    skill_request, SkillRequest, services::SKILL_REQUEST, buffer = 16, subscribers = 4, publishers = 4
);
topic_fn!(
    /// Skill status from the controller.
    skill_status, SkillStatus, services::SKILL_STATUS, buffer = 16, subscribers = 8, publishers = 2
);
topic_fn!(
    /// Health of the Zenoh bridge on this host, a few times a second.
    bridge_health, BridgeHealth, services::BRIDGE_HEALTH, buffer = 8, subscribers = 8, publishers = 2
);
topic_fn!(
    /// Plant control: frame requests and fault injection.
    plant_control, PlantControl, services::PLANT_CONTROL, buffer = 32, subscribers = 4, publishers = 8
);

/// Camera frames: a byte slice with a [`FrameHeader`] user header.
pub fn camera_frame(
    node: &Node<Service>,
    instance: &str,
) -> Result<Topic<[u8], FrameHeader>, IpcError> {
    let n = name(instance, services::CAMERA_FRAME)?;
    open_or_repair(node, &n, || {
        node.service_builder(&n)
            .publish_subscribe::<[u8]>()
            .user_header::<FrameHeader>()
            .subscriber_max_buffer_size(2)
            .history_size(0)
            .max_subscribers(4)
            .max_publishers(2)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// Opens (or creates) a service; one a killed process left half-created
/// ([`abandoned`]) is removed and created afresh, once.
fn open_or_repair<T>(
    node: &Node<Service>,
    name: &ServiceName,
    open: impl Fn() -> Result<T, PublishSubscribeOpenOrCreateError>,
) -> Result<T, IpcError> {
    let what = || std::format!("open service {}", name.as_str());
    let hung = PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
        PublishSubscribeOpenError::HangsInCreation,
    );
    match open() {
        Err(e) if e == hung => {
            // The creator's tag goes with its node's cleanup; only then
            // does its file count as abandoned.
            let _ = node.blocking_cleanup_dead_nodes(Duration::from_millis(100));
            let layout = abandoned::Layout::global();
            match abandoned::remove_service(&layout, name.as_str()) {
                Ok(true) => open().map_err(|e| IpcError::new(what(), e)),
                Ok(false) => Err(IpcError {
                    what: what(),
                    detail: std::format!(
                        "{e:?}: a process still holds it half-created (see `robochop doctor`)"
                    ),
                }),
                Err(io) => Err(IpcError {
                    what: what(),
                    detail: std::format!(
                        "{e:?}, and its half-created files in {} could not be removed: {io}",
                        layout.services_dir.display()
                    ),
                }),
            }
        }
        result => result.map_err(|e| IpcError::new(what(), e)),
    }
}

/// Human-readable list of the services of an instance (for error messages).
pub fn describe(instance: &str) -> String {
    [
        services::ROBOT_STATE,
        services::TORQUE_COMMAND,
        services::CAMERA_FRAME,
        services::DETECTIONS,
        services::PLANT_CONTROL,
    ]
    .iter()
    .map(|t| {
        services::service_name(instance, t)
            .map(|s| s.as_str().to_string())
            .unwrap_or_default()
    })
    .collect::<std::vec::Vec<_>>()
    .join(", ")
}
