//! Camera frames and detections between the robot PC and a vision PC.
//!
//! Each host runs its own iceoryx2 (shared memory does not cross
//! machines) and one bridge; the two bridges talk Zenoh over TCP. Only
//! what must cross crosses: camera frames robot -> vision, detections
//! vision -> robot, through the project's own service definitions
//! ([`robochop_shared::ipc`]), so buffer sizes and types match whichever
//! process starts first. Headers, sequence numbers and capture times
//! cross unchanged, so the controller's staleness check works across hosts
//! without synchronised clocks.
//!
//! - [`envelope`]: the attachment every message carries (format version,
//!   sender boot id, per-stream sequence).
//! - [`payload`]: the bytes of a frame or of detections, and their checks.
//! - [`sequence`]: which arrivals are new, which are duplicates or lost.
//! - [`link`]: the Zenoh session (peer mode, static endpoint, short lease).
//! - [`lanes`]: the four one-way lanes and their quality of service.
//! - [`bridge`]: one host's bridge, its steps and its health.
//! - [`bridge_thread`]: a bridge on a thread of its own, for tests and
//!   benchmarks that stand for both hosts in one process.

pub mod bridge;
pub mod bridge_thread;
pub mod envelope;
pub mod lanes;
pub mod link;
pub mod payload;
pub mod sequence;

pub use bridge::{Bridge, BridgeConfig, LinkChange};
pub use bridge_thread::BridgeThread;
pub use link::Endpoint;

/// Why a bridge could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// An iceoryx2 service or port.
    #[error(transparent)]
    Ipc(#[from] robochop_shared::ipc::IpcError),
    /// Another bridge already serves this instance, or the name is bad.
    #[error(transparent)]
    Owner(#[from] robochop_shared::instance_owner::OwnerError),
    /// Zenoh refused.
    #[error("zenoh, {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's message.
        detail: String,
    },
    /// A bridge thread did not open or ended badly.
    #[error("the bridge thread: {0}")]
    Stopped(String),
    /// Not a `tcp/<ip>:<port>` endpoint.
    #[error("endpoint {given:?}: expected tcp/<ip>:<port>, for example tcp/192.168.1.20:7447")]
    Endpoint {
        /// What was given.
        given: String,
    },
}
