//! AutomaticErrorRecovery: clearing a reflex so the robot is idle again.
//!
//! After a reflex (a collision, a limit, 20 missed commands) the robot is in
//! [`RobotMode::Reflex`](crate::modes::RobotMode::Reflex) and refuses
//! motions until this request succeeds. It is answered by an
//! [`AutomaticErrorRecoveryReply`](crate::tcp::AutomaticErrorRecoveryReply).
//!
//! Layout: `service_types.h` (e6aa0fc) lines 322-332: no request fields.

use crate::error::WireError;
use crate::header::{Command, CommandHeader};
use crate::message::WireMessage;
use crate::tcp::{begin_decode_of, begin_encode};
use crate::version::ProtocolVersion;

/// The AutomaticErrorRecovery request: the header alone (12 bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct AutomaticErrorRecoveryRequest {
    /// The request's number.
    pub command_id: u32,
}

impl AutomaticErrorRecoveryRequest {
    /// Size on the wire.
    pub const SIZE_BYTES: usize = CommandHeader::SIZE_BYTES;
}

impl WireMessage for AutomaticErrorRecoveryRequest {
    const NAME: &'static str = "Automatic Error Recovery request";

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let w = begin_encode(
            version,
            out,
            Self::NAME,
            Command::AutomaticErrorRecovery,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (command_id, _) = begin_decode_of(
            version,
            bytes,
            Self::NAME,
            Command::AutomaticErrorRecovery,
            Self::SIZE_BYTES,
        )?;
        Ok(Self { command_id })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::AutomaticErrorRecoveryStatus;
    use crate::tcp::AutomaticErrorRecoveryReply;

    #[test]
    fn code_is_12_in_version_5_and_10_later() {
        let request = AutomaticErrorRecoveryRequest { command_id: 4 };
        let mut buf = [0u8; 12];
        assert_eq!(request.encode(ProtocolVersion::V5, &mut buf), Ok(12));
        assert_eq!(buf, [12, 0, 0, 0, 4, 0, 0, 0, 12, 0, 0, 0]);
        assert_eq!(request.encode(ProtocolVersion::V6, &mut buf), Ok(12));
        assert_eq!(buf[0], 10);
        assert_eq!(
            AutomaticErrorRecoveryRequest::decode(ProtocolVersion::V6, &buf),
            Ok(request)
        );
    }

    #[test]
    fn reply_round_trips() {
        let reply = AutomaticErrorRecoveryReply {
            command: Command::AutomaticErrorRecovery,
            command_id: 4,
            status: AutomaticErrorRecoveryStatus::ManualErrorRecoveryRequiredRejected,
        };
        let mut buf = [0u8; 13];
        assert_eq!(reply.encode(ProtocolVersion::V5, &mut buf), Ok(13));
        assert_eq!(buf[12], 2);
        assert_eq!(
            AutomaticErrorRecoveryReply::decode(ProtocolVersion::V5, &buf),
            Ok(reply)
        );
    }
}
