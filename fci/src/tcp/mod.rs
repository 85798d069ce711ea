//! The TCP command messages (port 1337): requests from the client, replies
//! from the robot.
//!
//! Every message is the 12-byte [`CommandHeader`] followed by a fixed-size
//! payload (`service_types.h`: `CommandMessage<T>` is the header then
//! `sizeof(T)` bytes; a request without fields is the header alone). A
//! reply is the header, with the request's command and `command_id`, then
//! the status byte and any reply fields.
//!
//! Each message struct holds its header's `command_id` as a field, so one
//! value is one whole message; the command code and the size field are
//! implied by the type and checked on decode.
//!
//! The messages of one concept share a file: [`connect`], [`motion`] (Move,
//! StopMove), [`settings`] (the setters), [`recovery`]
//! (AutomaticErrorRecovery), and [`StatusReply`] here, the plain status
//! reply most commands are answered with.

/// A request whose payload is nothing (the header alone) or one array of
/// doubles: the struct, its `SIZE_BYTES` and its [`WireMessage`] impl,
/// written once for the six requests of these two shapes.
macro_rules! simple_request {
    (
        $(#[$doc:meta])*
        $name:ident, $command:expr, $wire_name:literal
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub struct $name {
            /// The request's number.
            pub command_id: u32,
        }

        impl $name {
            /// Size on the wire.
            pub const SIZE_BYTES: usize = $crate::header::CommandHeader::SIZE_BYTES;
        }

        impl $crate::message::WireMessage for $name {
            const NAME: &'static str = $wire_name;

            fn size_bytes(_version: $crate::version::ProtocolVersion) -> usize {
                Self::SIZE_BYTES
            }

            fn encode(
                &self,
                version: $crate::version::ProtocolVersion,
                out: &mut [u8],
            ) -> Result<usize, $crate::error::WireError> {
                let w = $crate::tcp::begin_encode(
                    version,
                    out,
                    Self::NAME,
                    $command,
                    self.command_id,
                    Self::SIZE_BYTES,
                )?;
                Ok(w.finish())
            }

            fn decode(
                version: $crate::version::ProtocolVersion,
                bytes: &[u8],
            ) -> Result<Self, $crate::error::WireError> {
                let (command_id, _) = $crate::tcp::begin_decode_of(
                    version,
                    bytes,
                    Self::NAME,
                    $command,
                    Self::SIZE_BYTES,
                )?;
                Ok(Self { command_id })
            }
        }
    };
    (
        $(#[$doc:meta])*
        $name:ident, $command:expr, $wire_name:literal,
        $(#[$field_doc:meta])* $field:ident: [f64; $n:literal]
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $name {
            /// The request's number.
            pub command_id: u32,
            $(#[$field_doc])*
            pub $field: [f64; $n],
        }

        impl $name {
            /// Size on the wire.
            pub const SIZE_BYTES: usize = $crate::header::CommandHeader::SIZE_BYTES + $n * 8;
        }

        impl $crate::message::WireMessage for $name {
            const NAME: &'static str = $wire_name;

            fn size_bytes(_version: $crate::version::ProtocolVersion) -> usize {
                Self::SIZE_BYTES
            }

            fn encode(
                &self,
                version: $crate::version::ProtocolVersion,
                out: &mut [u8],
            ) -> Result<usize, $crate::error::WireError> {
                let mut w = $crate::tcp::begin_encode(
                    version,
                    out,
                    Self::NAME,
                    $command,
                    self.command_id,
                    Self::SIZE_BYTES,
                )?;
                w.f64s(&self.$field)?;
                Ok(w.finish())
            }

            fn decode(
                version: $crate::version::ProtocolVersion,
                bytes: &[u8],
            ) -> Result<Self, $crate::error::WireError> {
                let (command_id, mut r) = $crate::tcp::begin_decode_of(
                    version,
                    bytes,
                    Self::NAME,
                    $command,
                    Self::SIZE_BYTES,
                )?;
                Ok(Self {
                    command_id,
                    $field: r.f64s()?,
                })
            }
        }
    };
}

pub mod connect;
pub mod motion;
pub mod recovery;
pub mod settings;

use crate::error::WireError;
use crate::header::{Command, CommandHeader};
use crate::message::WireMessage;
use crate::status::{
    AutomaticErrorRecoveryStatus, MoveStatus, ReplyStatus, SetterStatus, StopMoveStatus,
};
use crate::version::ProtocolVersion;
use crate::wire::{Reader, Writer};

/// A header's `size` field for a message of `size` bytes (all are small).
fn size_field(size: usize) -> u32 {
    u32::try_from(size).unwrap_or(u32::MAX)
}

/// Starts encoding a `size`-byte message: checks the buffer and writes the
/// header.
pub(crate) fn begin_encode<'a>(
    version: ProtocolVersion,
    out: &'a mut [u8],
    name: &'static str,
    command: Command,
    command_id: u32,
    size: usize,
) -> Result<Writer<'a>, WireError> {
    let mut w = Writer::new(out, size, name)?;
    let header = CommandHeader {
        command,
        command_id,
        size: size_field(size),
    };
    header.write(version, &mut w)?;
    Ok(w)
}

/// Starts decoding a `size`-byte message: checks the length, reads the
/// header and checks its `size` field; the caller checks the command.
pub(crate) fn begin_decode<'a>(
    version: ProtocolVersion,
    bytes: &'a [u8],
    name: &'static str,
    size: usize,
) -> Result<(CommandHeader, Reader<'a>), WireError> {
    let mut r = Reader::new(bytes, size, name)?;
    let header = CommandHeader::read(version, &mut r)?;
    if header.message_len() != size {
        return Err(WireError::SizeFieldMismatch {
            message: name,
            expected: size,
            declared: header.size,
        });
    }
    Ok((header, r))
}

/// Decodes the header of a message that must be `command`; returns the
/// reader past it and the `command_id`.
pub(crate) fn begin_decode_of<'a>(
    version: ProtocolVersion,
    bytes: &'a [u8],
    name: &'static str,
    command: Command,
    size: usize,
) -> Result<(u32, Reader<'a>), WireError> {
    let (header, r) = begin_decode(version, bytes, name, size)?;
    if header.command != command {
        return Err(WireError::UnexpectedCommand {
            message: name,
            actual: header.command,
        });
    }
    Ok((header.command_id, r))
}

/// A reply that is only a status: the header and one status byte, 13 bytes
/// (`CommandMessage<ResponseBase<T>>`; `ResponseBase` is the `status`).
///
/// `S` says which commands it can answer: [`MoveStatus`] for Move,
/// [`StopMoveStatus`] for StopMove, [`SetterStatus`] for the setters,
/// [`AutomaticErrorRecoveryStatus`] for AutomaticErrorRecovery.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StatusReply<S> {
    /// The command answered (the request's header command).
    pub command: Command,
    /// The request's `command_id`.
    pub command_id: u32,
    /// The outcome.
    pub status: S,
}

/// The reply to a Move: `MotionStarted`, then a final status.
pub type MoveReply = StatusReply<MoveStatus>;
/// The reply to a StopMove.
pub type StopMoveReply = StatusReply<StopMoveStatus>;
/// The reply to any setter (SetCollisionBehavior, SetLoad, ...).
pub type SetterReply = StatusReply<SetterStatus>;
/// The reply to an AutomaticErrorRecovery.
pub type AutomaticErrorRecoveryReply = StatusReply<AutomaticErrorRecoveryStatus>;

impl<S: ReplyStatus> StatusReply<S> {
    /// Size on the wire: 12-byte header + 1 status byte.
    pub const SIZE_BYTES: usize = CommandHeader::SIZE_BYTES + 1;

    /// The reply to the request with header `request`, with `status`.
    pub fn answering(request: &CommandHeader, status: S) -> Self {
        Self {
            command: request.command,
            command_id: request.command_id,
            status,
        }
    }
}

impl<S: ReplyStatus> WireMessage for StatusReply<S> {
    const NAME: &'static str = S::REPLY_NAME;

    fn size_bytes(_version: ProtocolVersion) -> usize {
        Self::SIZE_BYTES
    }

    fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        if !S::answers(self.command) {
            return Err(WireError::UnexpectedCommand {
                message: Self::NAME,
                actual: self.command,
            });
        }
        let mut w = begin_encode(
            version,
            out,
            Self::NAME,
            self.command,
            self.command_id,
            Self::SIZE_BYTES,
        )?;
        w.u8(self.status.code(version)?)?;
        Ok(w.finish())
    }

    fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let (header, mut r) = begin_decode(version, bytes, Self::NAME, Self::SIZE_BYTES)?;
        if !S::answers(header.command) {
            return Err(WireError::UnexpectedCommand {
                message: Self::NAME,
                actual: header.command,
            });
        }
        let status = S::from_code(version, r.u8()?)?;
        Ok(Self {
            command: header.command,
            command_id: header.command_id,
            status,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_reply_layout() {
        // service_types.h (e6aa0fc) lines 37-45 and 51-61: header, then the
        // uint8_t status; pack(1) so 13 bytes.
        let reply = SetterReply {
            command: Command::SetLoad,
            command_id: 0x0102_0304,
            status: SetterStatus::InvalidArgumentRejected,
        };
        let mut buf = [0u8; 13];
        assert_eq!(reply.encode(ProtocolVersion::V5, &mut buf), Ok(13));
        assert_eq!(
            buf,
            [10, 0, 0, 0, 4, 3, 2, 1, 13, 0, 0, 0, 2],
            "code 10 (kSetLoad), id, size 13, status 2"
        );
        assert_eq!(SetterReply::decode(ProtocolVersion::V5, &buf), Ok(reply));
        // The same reply in version 6: kSetLoad is 9 there.
        assert_eq!(reply.encode(ProtocolVersion::V6, &mut buf), Ok(13));
        assert_eq!(buf[0], 9);
    }

    #[test]
    fn status_reply_refuses_a_command_it_does_not_answer() {
        let reply = MoveReply {
            command: Command::SetLoad,
            command_id: 1,
            status: MoveStatus::Success,
        };
        let mut buf = [0u8; 13];
        assert!(matches!(
            reply.encode(ProtocolVersion::V5, &mut buf),
            Err(WireError::UnexpectedCommand { .. })
        ));
        let setter = SetterReply {
            command: Command::SetLoad,
            command_id: 1,
            status: SetterStatus::Success,
        };
        assert_eq!(setter.encode(ProtocolVersion::V5, &mut buf), Ok(13));
        assert_eq!(
            MoveReply::decode(ProtocolVersion::V5, &buf),
            Err(WireError::UnexpectedCommand {
                message: "Move reply",
                actual: Command::SetLoad
            })
        );
    }

    #[test]
    fn a_size_field_that_disagrees_is_refused() {
        let reply = MoveReply {
            command: Command::Move,
            command_id: 7,
            status: MoveStatus::MotionStarted,
        };
        let mut buf = [0u8; 13];
        assert_eq!(reply.encode(ProtocolVersion::V5, &mut buf), Ok(13));
        buf[8] = 14;
        assert_eq!(
            MoveReply::decode(ProtocolVersion::V5, &buf),
            Err(WireError::SizeFieldMismatch {
                message: "Move reply",
                expected: 13,
                declared: 14
            })
        );
    }

    #[test]
    fn a_safety_status_cannot_be_sent_in_version_5() {
        let reply = StopMoveReply {
            command: Command::StopMove,
            command_id: 7,
            status: StopMoveStatus::CommandRejectedDueToActivatedSafetyFunctions,
        };
        let mut buf = [0u8; 13];
        assert!(matches!(
            reply.encode(ProtocolVersion::V5, &mut buf),
            Err(WireError::NotInVersion { version: 5, .. })
        ));
        assert_eq!(reply.encode(ProtocolVersion::V6, &mut buf), Ok(13));
        assert_eq!(buf[12], 2);
    }
}
