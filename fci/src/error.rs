//! What can go wrong turning bytes into messages and back.
//!
//! Every decoder in this crate returns one of these for malformed input
//! instead of panicking: the bytes come from a network peer, and the client
//! runs inside a 1 kHz control loop that must keep running (and stop the arm
//! cleanly) whatever arrives.

use crate::header::Command;

/// An error encoding or decoding an FCI message.
///
/// Each variant carries enough to say what was wrong without the bytes
/// themselves: the message or field by name, and the numbers involved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The bytes given to a decoder are not the size of that message; a
    /// datagram or TCP message is always exactly its size, so a shorter one
    /// was truncated and a longer one is some other message.
    #[error("{message}: expected {expected} bytes, got {actual}")]
    WrongLength {
        /// The message being decoded.
        message: &'static str,
        /// Its size in this protocol version.
        expected: usize,
        /// The number of bytes given.
        actual: usize,
    },
    /// The output buffer given to an encoder is too small for the message.
    #[error("{message}: needs a {needed}-byte buffer, got {available}")]
    BufferTooSmall {
        /// The message being encoded.
        message: &'static str,
        /// Its size in this protocol version.
        needed: usize,
        /// The size of the buffer given.
        available: usize,
    },
    /// A TCP header's `size` field disagrees with the message it heads.
    #[error("{message}: header size field says {declared} bytes, the message is {expected}")]
    SizeFieldMismatch {
        /// The message being decoded (or "command header").
        message: &'static str,
        /// The size the message has in this protocol version (for a bare
        /// header, the 12-byte minimum).
        expected: usize,
        /// The `size` field as received.
        declared: u32,
    },
    /// A TCP header's command code names no command of this protocol
    /// version.
    #[error("unknown command code {code} in protocol version {version}")]
    UnknownCommand {
        /// The code as received.
        code: u32,
        /// The protocol version it was read in.
        version: u16,
    },
    /// A TCP header names a command other than the one the message
    /// belongs to (a reply to another request, or a stream out of frame).
    #[error("{message} cannot carry command {actual}")]
    UnexpectedCommand {
        /// The message being decoded or encoded.
        message: &'static str,
        /// The command named in its header.
        actual: Command,
    },
    /// An enum field (status, mode) holds a value with no meaning in this
    /// protocol version.
    #[error("{field}: unknown value {value} in protocol version {version}")]
    UnknownValue {
        /// The field, by its libfranka name.
        field: &'static str,
        /// The value as received.
        value: u32,
        /// The protocol version it was read in.
        version: u16,
    },
    /// A `bool` byte is neither 0 nor 1. The robot and libfranka only ever
    /// send 0 or 1, so anything else means a corrupt or misframed message.
    #[error("{field}: byte {value} at offset {offset} is not a bool (0 or 1)")]
    BadBool {
        /// The field, by its libfranka name.
        field: &'static str,
        /// Offset of the byte in the message.
        offset: usize,
        /// The byte as received.
        value: u8,
    },
    /// Something asked to be encoded does not exist in the chosen protocol
    /// version (a command, status, mode or flag added or removed later).
    #[error("{item} does not exist in protocol version {version}")]
    NotInVersion {
        /// What was asked for.
        item: &'static str,
        /// The protocol version it was asked of.
        version: u16,
    },
    /// The peer speaks another protocol version than this side. Both are
    /// named so that the operator can tell which side to upgrade.
    #[error("protocol version mismatch: this side speaks version {local}, the peer {remote}")]
    VersionMismatch {
        /// The version this side was set up for.
        local: u16,
        /// The version the peer sent.
        remote: u16,
    },
    /// A version number this crate has no layouts for.
    #[error("unsupported protocol version {version} (supported: 5, 6, 7, 8)")]
    UnsupportedVersion {
        /// The version number given.
        version: u16,
    },
}
