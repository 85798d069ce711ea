//! The TCP command session with the robot (port 1337): the Connect
//! handshake, the settings, starting a torque-control motion and error
//! recovery. Each request waits for its reply; none of this runs in the
//! 1 kHz path (connecting happens before the loop, recovery while the arm
//! is braked in a reflex).
//!
//! A Move is answered twice: `MotionStarted` at once, and a final status
//! when the motion ends (finished, preempted, aborted by a reflex). The
//! final reply arrives whenever the robot ends the motion; it is read when
//! the session next waits for a reply, so it is never mistaken for
//! another request's answer.

use std::io;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use robochop_fci as fci;
use robochop_fci::stream::{MessageReader, StreamError, write_message};
use robochop_fci::{
    AutomaticErrorRecoveryReply, AutomaticErrorRecoveryRequest, AutomaticErrorRecoveryStatus,
    Command, CommandHeader, ConnectReply, ConnectRequest, ConnectStatus, MoveReply, MoveRequest,
    MoveStatus, ProtocolVersion, SetCollisionBehaviorRequest, SetLoadRequest, SetterReply,
    SetterStatus, WireMessage,
};

/// Why a session request failed.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// Nothing answered at the address in time.
    #[error(
        "no robot answers at {address} within {timeout_s} s ({source}); check the cable, the addresses and that FCI is activated in Desk"
    )]
    NoAnswer {
        /// The robot's address.
        address: SocketAddr,
        /// How long was waited.
        timeout_s: f64,
        /// The socket's error.
        source: io::Error,
    },
    /// The address answered, but nothing listens on the command port.
    #[error(
        "the robot at {address} refused the connection: is FCI activated in Desk (or plant-sim --fci running)?"
    )]
    Refused {
        /// The robot's address.
        address: SocketAddr,
    },
    /// The robot speaks another protocol version.
    #[error(
        "the robot at {address} speaks FCI protocol version {robot}, this controller version {ours}; set backend.protocol_version = {robot} (a Panda speaks 5, an FR3 6 to 8)"
    )]
    VersionMismatch {
        /// The robot's address.
        address: SocketAddr,
        /// The version configured here.
        ours: u16,
        /// The version the robot speaks.
        robot: u16,
    },
    /// Something answered on the command port, but not as a Franka does.
    #[error("the peer at {address} does not answer as an FCI robot does ({detail})")]
    NotFci {
        /// The address.
        address: SocketAddr,
        /// What came back.
        detail: String,
    },
    /// The robot answered a request with a failure.
    #[error("the robot refused {request}: {status}")]
    Rejected {
        /// The request.
        request: &'static str,
        /// The status it answered, as its name.
        status: String,
    },
    /// No reply within the time allowed.
    #[error("no reply to {request} from the robot within {timeout_s} s")]
    ReplyTimeout {
        /// The request.
        request: &'static str,
        /// How long was waited.
        timeout_s: f64,
    },
    /// The connection failed or was closed, or a message was malformed.
    #[error("the command connection to the robot: {0}")]
    Stream(#[from] StreamError),
}

impl From<fci::WireError> for SessionError {
    fn from(e: fci::WireError) -> Self {
        SessionError::Stream(StreamError::Wire(e))
    }
}

/// How long a request waits for its reply (libfranka waits 60 s; a robot
/// that is up answers a setter in milliseconds and a recovery within
/// seconds).
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(10);

/// The collision thresholds and load a session sets up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionSetup {
    /// SetCollisionBehavior's thresholds (the `command_id` is filled in).
    pub collision: SetCollisionBehaviorRequest,
    /// SetLoad's mass, centre of mass and inertia (the `command_id` is
    /// filled in).
    pub load: SetLoadRequest,
}

/// The open command connection.
#[derive(Debug)]
pub struct Session {
    stream: TcpStream,
    reader: MessageReader,
    version: ProtocolVersion,
    address: SocketAddr,
    next_id: u32,
    /// The running Move's `command_id`, until its final reply.
    running_move: Option<u32>,
    /// The final status of the last Move, once it came.
    last_move_end: Option<MoveStatus>,
}

impl Session {
    /// Connects to the robot's command port and shakes hands (this side's
    /// `version` and the UDP port it listens on), both within `timeout`.
    pub fn connect(
        address: SocketAddr,
        version: ProtocolVersion,
        udp_port: u16,
        timeout: Duration,
    ) -> Result<Self, SessionError> {
        let started = Instant::now();
        let stream = TcpStream::connect_timeout(&address, timeout).map_err(|source| {
            if source.kind() == io::ErrorKind::ConnectionRefused {
                SessionError::Refused { address }
            } else {
                SessionError::NoAnswer {
                    address,
                    timeout_s: timeout.as_secs_f64(),
                    source,
                }
            }
        })?;
        // Requests are small and each waits for its reply: no batching.
        stream.set_nodelay(true).map_err(StreamError::Io)?;
        let mut session = Self {
            stream,
            reader: MessageReader::new(),
            version,
            address,
            next_id: 1,
            running_move: None,
            last_move_end: None,
        };
        let id = session.next_id();
        session.send(&ConnectRequest::new(id, version, udp_port))?;
        // The reply's version field is where a mismatch shows; a robot of
        // another version answers in its own header codes, which for
        // Connect (code 0) are the same in every version.
        let left = timeout
            .saturating_sub(started.elapsed())
            .max(Duration::from_millis(100));
        let reply: ConnectReply = session
            .wait_for(Command::Connect, id, "Connect", left)
            .map_err(|e| match e {
                SessionError::Stream(StreamError::Wire(_) | StreamError::TooLong(_))
                | SessionError::Stream(StreamError::Closed) => SessionError::NotFci {
                    address,
                    detail: e.to_string(),
                },
                e => e,
            })?;
        match reply.status {
            ConnectStatus::Success if reply.version == version.number() => Ok(session),
            _ => Err(SessionError::VersionMismatch {
                address,
                ours: version.number(),
                robot: reply.version,
            }),
        }
    }

    /// The robot's address.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Sets the collision thresholds and the load.
    pub fn set_up(&mut self, setup: &SessionSetup) -> Result<(), SessionError> {
        let id = self.next_id();
        self.send(&SetCollisionBehaviorRequest {
            command_id: id,
            ..setup.collision
        })?;
        self.setter_reply(Command::SetCollisionBehavior, id, "SetCollisionBehavior")?;
        let id = self.next_id();
        self.send(&SetLoadRequest {
            command_id: id,
            ..setup.load
        })?;
        self.setter_reply(Command::SetLoad, id, "SetLoad")
    }

    /// Starts a torque-control motion (external controller, joint-velocity
    /// motion generator, as libfranka's `control` with a torque callback)
    /// and waits until the robot says it started.
    pub fn start_motion(&mut self) -> Result<(), SessionError> {
        let id = self.next_id();
        self.send(&MoveRequest::torque_control(id))?;
        let reply: MoveReply = self.wait_for(Command::Move, id, "Move", REPLY_TIMEOUT)?;
        match reply.status {
            MoveStatus::MotionStarted => {
                self.running_move = Some(id);
                self.last_move_end = None;
                Ok(())
            }
            status => Err(SessionError::Rejected {
                request: "the torque-control motion (Move)",
                status: format!("{status:?}"),
            }),
        }
    }

    /// Clears the robot's errors (libfranka's automatic error recovery).
    pub fn recover(&mut self) -> Result<(), SessionError> {
        let id = self.next_id();
        self.send(&AutomaticErrorRecoveryRequest { command_id: id })?;
        let reply: AutomaticErrorRecoveryReply = self.wait_for(
            Command::AutomaticErrorRecovery,
            id,
            "AutomaticErrorRecovery",
            REPLY_TIMEOUT,
        )?;
        match reply.status {
            AutomaticErrorRecoveryStatus::Success => Ok(()),
            status => Err(SessionError::Rejected {
                request: "automatic error recovery",
                status: format!("{status:?}"),
            }),
        }
    }

    /// Whether a Move runs as far as the replies read so far say.
    pub fn motion_running(&self) -> bool {
        self.running_move.is_some()
    }

    /// How the last motion ended, once its final reply was read.
    pub fn last_motion_end(&self) -> Option<MoveStatus> {
        self.last_move_end
    }

    /// Reads the replies that have arrived without waiting (a Move's final
    /// reply after a reflex or a finished motion).
    pub fn poll(&mut self) -> Result<(), SessionError> {
        self.stream.set_nonblocking(true).map_err(StreamError::Io)?;
        let result = loop {
            match self.reader.next_message(&mut self.stream) {
                Ok(bytes) => {
                    let bytes_len = bytes.len();
                    let mut copy = [0u8; robochop_fci::stream::MAX_MESSAGE_BYTES];
                    copy[..bytes_len].copy_from_slice(bytes);
                    self.note_unasked(&copy[..bytes_len]);
                }
                Err(e) if e.is_would_block() => break Ok(()),
                Err(e) => break Err(e.into()),
            }
        };
        self.stream
            .set_nonblocking(false)
            .map_err(StreamError::Io)?;
        result
    }

    fn next_id(&mut self) -> u32 {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        id
    }

    fn send<M: WireMessage>(&mut self, message: &M) -> Result<(), SessionError> {
        write_message(&mut self.stream, self.version, message)?;
        Ok(())
    }

    fn setter_reply(
        &mut self,
        command: Command,
        id: u32,
        request: &'static str,
    ) -> Result<(), SessionError> {
        let reply: SetterReply = self.wait_for(command, id, request, REPLY_TIMEOUT)?;
        match reply.status {
            SetterStatus::Success => Ok(()),
            status => Err(SessionError::Rejected {
                request,
                status: format!("{status:?}"),
            }),
        }
    }

    /// Reads messages until the reply to request `id` of `command` comes;
    /// a running Move's final reply on the way is noted.
    fn wait_for<R: WireMessage>(
        &mut self,
        command: Command,
        id: u32,
        request: &'static str,
        timeout: Duration,
    ) -> Result<R, SessionError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(SessionError::ReplyTimeout {
                    request,
                    timeout_s: timeout.as_secs_f64(),
                });
            }
            self.stream
                .set_read_timeout(Some(left))
                .map_err(StreamError::Io)?;
            let bytes = match self.reader.next_message(&mut self.stream) {
                Ok(b) => b,
                Err(e) if e.is_would_block() => continue,
                Err(e) => return Err(e.into()),
            };
            let header = CommandHeader::peek(self.version, bytes)?;
            if header.command == command && header.command_id == id {
                return Ok(R::decode(self.version, bytes)?);
            }
            let len = bytes.len();
            let mut copy = [0u8; robochop_fci::stream::MAX_MESSAGE_BYTES];
            copy[..len].copy_from_slice(bytes);
            self.note_unasked(&copy[..len]);
        }
    }

    /// A message that is not the reply being waited for: the running
    /// Move's final reply is kept, anything else is dropped.
    fn note_unasked(&mut self, bytes: &[u8]) {
        let Some(running) = self.running_move else {
            return;
        };
        if let Ok(reply) = MoveReply::decode(self.version, bytes)
            && reply.command_id == running
            && reply.status != MoveStatus::MotionStarted
        {
            self.running_move = None;
            self.last_move_end = Some(reply.status);
        }
    }
}
