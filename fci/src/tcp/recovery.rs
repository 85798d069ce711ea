//! AutomaticErrorRecovery: clearing a reflex so the robot is idle again.
//!
//! After a reflex (a collision, a limit, 20 missed commands) the robot is in
//! [`RobotMode::Reflex`](crate::modes::RobotMode::Reflex) and refuses
//! motions until this request succeeds. It is answered by an
//! [`AutomaticErrorRecoveryReply`](crate::tcp::AutomaticErrorRecoveryReply).
//!
//! Layout: `service_types.h` (e6aa0fc) lines 322-332: no request fields.

use crate::header::Command;

simple_request!(
    /// The AutomaticErrorRecovery request: the header alone (12 bytes).
    AutomaticErrorRecoveryRequest,
    Command::AutomaticErrorRecovery,
    "Automatic Error Recovery request"
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::WireMessage;
    use crate::status::AutomaticErrorRecoveryStatus;
    use crate::tcp::AutomaticErrorRecoveryReply;
    use crate::version::ProtocolVersion;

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
