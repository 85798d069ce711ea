//! The TCP commands and the 12-byte header every TCP message starts with.
//!
//! `service_types.h` `CommandHeader`: `command u32, command_id u32, size
//! u32`, where `size` counts the whole message, header included. The client
//! numbers its requests; the robot's replies carry the request's
//! `command_id`, which is how a client matches a reply (a Move is answered
//! twice, with other replies possibly between).

use core::fmt;

use crate::error::WireError;
use crate::version::ProtocolVersion;
use crate::wire::{Reader, Writer};

/// The TCP port the robot listens on for commands (`kCommandPort`).
pub const COMMAND_PORT: u16 = 1337;

/// A TCP command, independent of the protocol version.
///
/// The wire codes differ between versions (commands were removed in version
/// 6 and the later codes shifted down); [`ProtocolVersion::command_code`]
/// maps between the two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    /// Open the session: version handshake and the client's UDP port.
    Connect,
    /// Start a motion (controller and motion generator).
    Move,
    /// Stop the running motion.
    StopMove,
    /// Read a Cartesian virtual wall (version 5 only).
    GetCartesianLimit,
    /// Set the contact and collision thresholds.
    SetCollisionBehavior,
    /// Set the joint impedance of the robot's own controller.
    SetJointImpedance,
    /// Set the Cartesian impedance of the robot's own controller.
    SetCartesianImpedance,
    /// Choose the axes free in guiding mode.
    SetGuidingMode,
    /// Set the stiffness frame K relative to the end effector.
    SetEeToK,
    /// Set the end effector relative to the nominal end effector (flange
    /// plus the configured hand).
    SetNeToEe,
    /// Set the payload.
    SetLoad,
    /// Set the robot's command filters (version 5 only).
    SetFilters,
    /// Clear a reflex and return to idle.
    AutomaticErrorRecovery,
    /// Download Franka's model library (not used by this project).
    LoadModelLibrary,
    /// Read the robot's URDF (version 8 on; variable-length reply).
    GetRobotModel,
}

impl Command {
    /// The command's name as Franka's `service_traits.h` gives it (and
    /// libfranka prints it), for messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Connect => "Connect",
            Self::Move => "Move",
            Self::StopMove => "Stop Move",
            Self::GetCartesianLimit => "Get Cartesian Limit",
            Self::SetCollisionBehavior => "Set Collision Behavior",
            Self::SetJointImpedance => "Set Joint Impedance",
            Self::SetCartesianImpedance => "Set Cartesian Impedance",
            Self::SetGuidingMode => "Set Guiding Mode",
            Self::SetEeToK => "Set EE to K",
            Self::SetNeToEe => "Set NE to EE",
            Self::SetLoad => "Set Load",
            Self::SetFilters => "Set Filters",
            Self::AutomaticErrorRecovery => "Automatic Error Recovery",
            Self::LoadModelLibrary => "Load Model Library",
            Self::GetRobotModel => "Get Robot Model",
        }
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The header of every TCP message, request or reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CommandHeader {
    /// Which command the message is, or answers.
    pub command: Command,
    /// The request's number, chosen by the client; a reply repeats it.
    pub command_id: u32,
    /// The whole message's size in bytes, this header included.
    pub size: u32,
}

impl CommandHeader {
    /// Size of the header on the wire.
    pub const SIZE_BYTES: usize = 12;

    /// Writes the header into the first 12 bytes of `out`; returns 12.
    pub fn encode(&self, version: ProtocolVersion, out: &mut [u8]) -> Result<usize, WireError> {
        let mut w = Writer::new(out, Self::SIZE_BYTES, "command header")?;
        self.write(version, &mut w)?;
        Ok(w.finish())
    }

    /// Reads a header that is exactly 12 bytes.
    ///
    /// The `size` field must be at least 12 (it counts the header itself);
    /// the rest of the message is not checked here.
    pub fn decode(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::new(bytes, Self::SIZE_BYTES, "command header")?;
        Self::read(version, &mut r)
    }

    /// Reads the header at the start of a longer buffer (a whole message or
    /// the front of a TCP stream), so that the receiver can tell which
    /// message follows before decoding it.
    pub fn peek(version: ProtocolVersion, bytes: &[u8]) -> Result<Self, WireError> {
        let head = bytes.get(..Self::SIZE_BYTES).unwrap_or(bytes);
        Self::decode(version, head)
    }

    /// The message size in bytes, as `usize`.
    pub fn message_len(&self) -> usize {
        // u32 always fits a usize on the 32- and 64-bit hosts FCI runs on;
        // saturate rather than panic elsewhere.
        usize::try_from(self.size).unwrap_or(usize::MAX)
    }

    pub(crate) fn write(
        &self,
        version: ProtocolVersion,
        w: &mut Writer<'_>,
    ) -> Result<(), WireError> {
        w.u32(version.command_code(self.command)?)?;
        w.u32(self.command_id)?;
        w.u32(self.size)
    }

    pub(crate) fn read(version: ProtocolVersion, r: &mut Reader<'_>) -> Result<Self, WireError> {
        let command = version.command_from_code(r.u32()?)?;
        let command_id = r.u32()?;
        let size = r.u32()?;
        if usize::try_from(size).unwrap_or(usize::MAX) < Self::SIZE_BYTES {
            return Err(WireError::SizeFieldMismatch {
                message: "command header",
                expected: Self::SIZE_BYTES,
                declared: size,
            });
        }
        Ok(Self {
            command,
            command_id,
            size,
        })
    }
}

/// The total length of the TCP message at the front of `bytes`, from its
/// header's `size` field, without decoding the command.
///
/// For framing a TCP stream: the receiver reads 12 bytes, asks this how many
/// make the message, reads the rest, and then decodes it. It works for
/// messages of any version and any command, so that a stream stays in frame
/// even past a message this side does not understand.
pub fn frame_len(bytes: &[u8]) -> Result<usize, WireError> {
    let head = bytes.get(..CommandHeader::SIZE_BYTES).unwrap_or(bytes);
    let mut r = Reader::new(head, CommandHeader::SIZE_BYTES, "command header")?;
    let _command = r.u32()?;
    let _command_id = r.u32()?;
    let size = r.u32()?;
    let len = usize::try_from(size).unwrap_or(usize::MAX);
    if len < CommandHeader::SIZE_BYTES {
        return Err(WireError::SizeFieldMismatch {
            message: "command header",
            expected: CommandHeader::SIZE_BYTES,
            declared: size,
        });
    }
    Ok(len)
}
