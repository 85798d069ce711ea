//! The one interface every message, TCP or UDP, is encoded and decoded by.
//!
//! A trait rather than only inherent methods so that the client, the fake
//! robot and the tests can handle any message generically (send it, frame
//! it, round-trip it). Each fixed-size message also has an inherent
//! `SIZE_BYTES` constant.

use crate::error::WireError;
use crate::version::ProtocolVersion;

/// A message of the FCI protocol, with its packed little-endian layout.
///
/// Encoding and decoding never allocate and never panic: a wrong-sized
/// buffer or a malformed message is a [`WireError`].
pub trait WireMessage: Sized {
    /// The message's name, as errors report it.
    const NAME: &'static str;

    /// The message's size on the wire in `version`.
    fn size_bytes(version: ProtocolVersion) -> usize;

    /// Writes the message into the front of `out`, which must hold at
    /// least [`size_bytes`](Self::size_bytes); returns the bytes written.
    ///
    /// Fails with [`WireError::NotInVersion`] for content that `version`
    /// cannot carry (a command, status or mode it lacks), rather than send
    /// something the peer would read differently.
    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError>;

    /// Reads a message from `bytes`, which must be exactly one message of
    /// this type (a truncated or over-long one is
    /// [`WireError::WrongLength`]).
    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError>;
}
