//! The Franka Control Interface (FCI) wire protocol, both sides of it.
//!
//! FCI is how a Franka Panda or FR3 is driven from outside: a TCP
//! connection to port 1337 for commands (connect, settings, start and stop
//! a motion) and a 1 kHz UDP exchange during a motion, the robot sending
//! its [`RobotState`] every millisecond and the client answering each with
//! a [`RobotCommand`]. This crate is only the bytes: every message's
//! encoder and decoder, for the client (the real-arm backend) and for the
//! robot (the fake robot the plant simulator hosts), so that the two can be
//! tested against each other byte for byte. Sockets, timing, state
//! machines and rate limiting belong to those users.
//!
//! - [`ProtocolVersion`]: 5 (the Panda) by default, 6-8 (FR3) selectable;
//!   every difference between versions lives there.
//! - [`header`]: the [`Command`]s and the 12-byte [`CommandHeader`] every
//!   TCP message starts with; [`frame_len`] for framing a TCP stream.
//! - [`tcp`]: the request and reply of each command; [`status`]: the reply
//!   statuses.
//! - [`robot_state`] and [`robot_command`]: the UDP messages; [`modes`] and
//!   [`error_flags`]: what the state reports.
//! - [`stream`] (`std` feature): whole TCP messages in and out of a byte
//!   stream, for both sides.
//! - [`WireMessage`]: the one `encode`/`decode` interface all messages
//!   share; [`WireError`]: everything that can go wrong.
//!
//! All messages are packed little-endian, written and read field by field:
//! no `unsafe`, no allocation, and no panic on any input (a network peer
//! can send anything). `no_std`; the `std` feature adds
//! `std::error::Error` for [`WireError`] through thiserror's `std`.
//!
//! The layouts are Franka's, from libfranka-common (Apache-2.0; see
//! `NOTICE`); the code is this crate's own.
//!
//! ```
//! use robochop_fci::{ProtocolVersion, RobotCommand, RobotState, WireMessage};
//!
//! let v = ProtocolVersion::default(); // version 5, the Panda
//! let mut datagram = [0u8; RobotState::SIZE_BYTES];
//! let state = RobotState { message_id: 7, ..RobotState::default() };
//! let n = state.encode(v, &mut datagram)?;
//! let received = RobotState::decode(v, &datagram[..n])?;
//!
//! let reply = RobotCommand::torques(received.message_id, [0.0; 7]);
//! let mut out = [0u8; RobotCommand::MAX_SIZE_BYTES];
//! let n = reply.encode(v, &mut out)?;
//! assert_eq!(n, 370);
//! # Ok::<(), robochop_fci::WireError>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(any(test, feature = "std"))]
extern crate std;

pub mod error;
pub mod error_flags;
pub mod header;
pub mod message;
pub mod modes;
pub mod robot_command;
pub mod robot_state;
pub mod status;
#[cfg(feature = "std")]
pub mod stream;
pub mod tcp;
pub mod version;
mod wire;

pub use error::WireError;
pub use error_flags::{ERROR_FLAG_COUNT, ErrorFlag, ErrorFlags};
pub use header::{COMMAND_PORT, Command, CommandHeader, frame_len};
pub use message::WireMessage;
pub use modes::{
    ControllerMode, MotionGeneratorMode, MoveControllerMode, MoveMotionGeneratorMode, RobotMode,
};
pub use robot_command::{ControllerCommand, MotionGeneratorCommand, RobotCommand};
pub use robot_state::RobotState;
pub use status::{
    AutomaticErrorRecoveryStatus, ConnectStatus, MoveStatus, ReplyStatus, SetterStatus,
    StopMoveStatus,
};
pub use tcp::connect::{ConnectReply, ConnectRequest};
pub use tcp::motion::{Deviation, MoveRequest, StopMoveRequest};
pub use tcp::recovery::AutomaticErrorRecoveryRequest;
pub use tcp::settings::{
    SetCartesianImpedanceRequest, SetCollisionBehaviorRequest, SetEeToKRequest, SetFiltersRequest,
    SetGuidingModeRequest, SetJointImpedanceRequest, SetLoadRequest, SetNeToEeRequest,
};
pub use tcp::{AutomaticErrorRecoveryReply, MoveReply, SetterReply, StatusReply, StopMoveReply};
pub use version::ProtocolVersion;
