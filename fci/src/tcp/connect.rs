//! Connect: the first request of a session, the version handshake.
//!
//! The client binds its UDP socket first and sends that port, so the robot
//! knows where to stream the state. The robot answers with its own version
//! and refuses a client of another version
//! (`IncompatibleLibraryVersion`). Connect is code 0 in every version, so
//! either side can decode it before the versions are known to agree.
//!
//! Layouts: `service_types.h` (e6aa0fc) lines 106-121.

use crate::error::WireError;
use crate::header::{Command, CommandHeader};
use crate::message::WireMessage;
use crate::status::ConnectStatus;
use crate::tcp::{begin_decode_of, begin_encode};
use crate::version::ProtocolVersion;

/// The client's Connect request: header, `version u16`, `udp_port u16`
/// (16 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ConnectRequest {
    /// The request's number (libfranka starts at 0).
    pub command_id: u32,
    /// The client's protocol version number, kept raw so that a robot can
    /// read a client of any version and answer it with a mismatch.
    pub version: u16,
    /// The client's UDP port for the robot state.
    pub udp_port: u16,
}

impl ConnectRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = CommandHeader::SIZE_BYTES + 4;

    /// A request from a client speaking `version`.
    pub fn new(command_id: u32, version: ProtocolVersion, udp_port: u16) -> Self {
        Self {
            command_id,
            version: version.number(),
            udp_port,
        }
    }
}

impl WireMessage for ConnectRequest {
    const NAME: &'static str = "Connect request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::Connect,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.u16(self.version)?;
        w.u16(self.udp_port)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::Connect,
            Self::SIZE_BYTES,
        )?;
        Ok(Self {
            command_id,
            version: r.u16()?,
            udp_port: r.u16()?,
        })
    }
}

/// The robot's Connect reply: header, `status u8`, `version u16` (15
/// bytes). The version is the robot's, whatever the status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ConnectReply {
    /// The request's `command_id`.
    pub command_id: u32,
    /// Whether the robot accepted the client.
    pub status: ConnectStatus,
    /// The robot's protocol version number (raw, like the request's).
    pub version: u16,
}

impl ConnectReply {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = CommandHeader::SIZE_BYTES + 3;

    /// The reply of a robot speaking `robot` to `request`: success if the
    /// versions agree, else `IncompatibleLibraryVersion`.
    pub fn answering(request: &ConnectRequest, robot: ProtocolVersion) -> Self {
        let status = if request.version == robot.number() {
            ConnectStatus::Success
        } else {
            ConnectStatus::IncompatibleLibraryVersion
        };
        Self {
            command_id: request.command_id,
            status,
            version: robot.number(),
        }
    }

    /// For the client speaking `local`: `Ok` if the robot accepted it, else
    /// [`WireError::VersionMismatch`] naming both versions.
    pub fn check(&self, local: ProtocolVersion) -> Result<(), WireError> {
        // A success naming another version would be a robot bug: refuse it
        // too rather than run with layouts the robot does not use.
        if self.status == ConnectStatus::Success && self.version == local.number() {
            Ok(())
        } else {
            Err(WireError::VersionMismatch {
                local: local.number(),
                remote: self.version,
            })
        }
    }
}

impl WireMessage for ConnectReply {
    const NAME: &'static str = "Connect reply";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::Connect,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.u8(self.status.code())?;
        w.u16(self.version)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, mut r) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::Connect,
            Self::SIZE_BYTES,
        )?;
        Ok(Self {
            command_id,
            status: ConnectStatus::from_code(version, r.u8()?)?,
            version: r.u16()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_is_16_bytes_in_header_order() {
        // service_types.h (e6aa0fc) lines 109-114: version u16, udp_port u16.
        let request = ConnectRequest::new(3, ProtocolVersion::V5, 0xBEEF);
        let mut buf = [0u8; 16];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(16));
        assert_eq!(buf, [0, 0, 0, 0, 3, 0, 0, 0, 16, 0, 0, 0, 5, 0, 0xEF, 0xBE]);
        assert_eq!(
            ConnectRequest::decode(ProtocolVersion::V5, &buf),
            Ok(request)
        );
    }

    #[test]
    fn reply_is_15_bytes_in_header_order() {
        // service_types.h (e6aa0fc) lines 116-120: status u8, then version u16.
        let request = ConnectRequest::new(3, ProtocolVersion::V7, 40000);
        let reply = ConnectReply::answering(&request, ProtocolVersion::V5);
        assert_eq!(reply.status, ConnectStatus::IncompatibleLibraryVersion);
        let mut buf = [0u8; 15];
        assert_eq!(reply.encode(ProtocolVersion::V5, &mut buf), Ok(15));
        assert_eq!(buf, [0, 0, 0, 0, 3, 0, 0, 0, 15, 0, 0, 0, 1, 5, 0]);
        let back = ConnectReply::decode(ProtocolVersion::V7, &buf);
        assert_eq!(back, Ok(reply));
        assert_eq!(
            reply.check(ProtocolVersion::V7),
            Err(WireError::VersionMismatch {
                local: 7,
                remote: 5
            })
        );
    }

    #[test]
    fn matching_versions_connect() {
        for v in ProtocolVersion::ALL {
            let request = ConnectRequest::new(0, v, 1);
            let reply = ConnectReply::answering(&request, v);
            assert_eq!(reply.status, ConnectStatus::Success);
            assert_eq!(reply.check(v), Ok(()));
        }
    }
}
