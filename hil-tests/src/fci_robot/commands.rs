//! The robot's side of the TCP command connection: one client at a time,
//! polled every cycle without blocking. Each request is answered as a
//! Franka answers it; what a request asks of the arm (recover, end the
//! motion) is handed to the 1 kHz loop as [`Requests`].

use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};

use robochop_fci::stream::{MessageReader, StreamError, write_message};
use robochop_fci::{
    AutomaticErrorRecoveryReply, AutomaticErrorRecoveryRequest, AutomaticErrorRecoveryStatus,
    Command, CommandHeader, ConnectReply, ConnectRequest, ConnectStatus, MoveControllerMode,
    MoveMotionGeneratorMode, MoveReply, MoveRequest, MoveStatus, ProtocolVersion,
    SetCollisionBehaviorRequest, SetLoadRequest, SetterReply, SetterStatus, StopMoveReply,
    StopMoveRequest, StopMoveStatus, WireMessage,
};

/// What the arm is doing, as far as accepting a request goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmCondition {
    /// Ready, no error.
    Ready,
    /// In a reflex (needs recovery).
    Reflex,
    /// The user stop is pressed.
    UserStopped,
}

/// What the requests of one cycle ask of the arm.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Requests {
    /// Clear the arm's errors.
    pub recover: bool,
    /// End the running motion now (StopMove).
    pub stop_motion: bool,
    /// A new load to compensate.
    pub load: Option<SetLoadRequest>,
}

/// A connected client.
#[derive(Debug)]
struct Client {
    stream: TcpStream,
    reader: MessageReader,
    /// Where its UDP states go (set by Connect).
    udp: Option<SocketAddr>,
}

/// The command port and the session on it.
#[derive(Debug)]
pub struct CommandPort {
    listener: TcpListener,
    version: ProtocolVersion,
    client: Option<Client>,
    /// The running Move's `command_id`.
    motion: Option<u32>,
    /// The collision thresholds set, if any.
    collision: Option<SetCollisionBehaviorRequest>,
    /// Messages that were not a request this robot understands.
    pub malformed: u64,
    /// Clients refused because one was connected.
    pub refused_clients: u64,
}

impl CommandPort {
    /// Listens on `address` for clients of protocol `version`.
    pub fn bind(address: SocketAddr, version: ProtocolVersion) -> std::io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        Ok(Self {
            listener,
            version,
            client: None,
            motion: None,
            collision: None,
            malformed: 0,
            refused_clients: 0,
        })
    }

    /// The address listened on.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Where states go: the connected client's UDP port, after Connect.
    pub fn state_destination(&self) -> Option<SocketAddr> {
        self.client.as_ref().and_then(|c| c.udp)
    }

    /// Whether a Move runs.
    pub fn motion_running(&self) -> bool {
        self.motion.is_some()
    }

    /// The collision thresholds the client set.
    pub fn collision(&self) -> Option<&SetCollisionBehaviorRequest> {
        self.collision.as_ref()
    }

    /// Accepts a client, and answers every request that has arrived;
    /// `arm` is the arm's condition this cycle.
    pub fn poll(&mut self, arm: ArmCondition) -> Requests {
        let mut requests = Requests::default();
        // The connected client's requests (and its closing) first, so a
        // client that just left does not turn the next one away.
        self.serve_client(arm, &mut requests);
        let had_client = self.client.is_some();
        self.accept(arm, &mut requests);
        if !had_client {
            self.serve_client(arm, &mut requests);
        }
        requests
    }

    /// Answers every request the client has sent.
    fn serve_client(&mut self, arm: ArmCondition, requests: &mut Requests) {
        while let Some(client) = self.client.as_mut() {
            let mut bytes = [0u8; robochop_fci::stream::MAX_MESSAGE_BYTES];
            let len = match client.reader.next_message(&mut client.stream) {
                Ok(m) => {
                    bytes[..m.len()].copy_from_slice(m);
                    m.len()
                }
                Err(e) if e.is_would_block() => break,
                Err(StreamError::TooLong(_) | StreamError::Wire(_)) => {
                    self.malformed += 1;
                    continue;
                }
                Err(_) => {
                    self.disconnect();
                    break;
                }
            };
            if let Err(e) = self.answer(&bytes[..len], arm, requests) {
                if matches!(e, StreamError::Wire(_)) {
                    self.malformed += 1;
                } else {
                    self.disconnect();
                    break;
                }
            }
        }
    }

    /// Ends the running motion with `status` (the Move's final reply).
    pub fn end_motion(&mut self, status: MoveStatus) {
        if let Some(id) = self.motion.take() {
            let reply = MoveReply {
                command: Command::Move,
                command_id: id,
                status,
            };
            if self.reply(&reply).is_err() {
                self.disconnect();
            }
        }
    }

    /// The client went away: its motion ends without a reply (the arm
    /// runs on without commands, into the communication reflex).
    fn disconnect(&mut self) {
        self.client = None;
        self.motion = None;
    }

    /// Takes the clients waiting to connect: the first while none is
    /// connected, the others turned away.
    fn accept(&mut self, arm: ArmCondition, requests: &mut Requests) {
        loop {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    // The connected client may have left since it was last
                    // served (a connection probe, a controller that just
                    // quit): serve it once more before turning anyone away.
                    self.serve_client(arm, requests);
                    if self.client.is_some() {
                        // One controller at a time; the stream closes.
                        self.refused_clients += 1;
                        continue;
                    }
                    if stream.set_nonblocking(true).is_err() || stream.set_nodelay(true).is_err() {
                        continue;
                    }
                    self.client = Some(Client {
                        stream,
                        reader: MessageReader::new(),
                        udp: None,
                    });
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                Err(_) => return,
            }
        }
    }

    fn reply<M: WireMessage>(&mut self, message: &M) -> Result<(), StreamError> {
        match self.client.as_mut() {
            Some(c) => write_message(&mut c.stream, self.version, message),
            None => Ok(()),
        }
    }

    /// Answers one request.
    fn answer(
        &mut self,
        bytes: &[u8],
        arm: ArmCondition,
        requests: &mut Requests,
    ) -> Result<(), StreamError> {
        let v = self.version;
        let header = CommandHeader::peek(v, bytes)?;
        let connected = self.state_destination().is_some();
        // A Franka answers a recovery once the arm has recovered: a request
        // right behind it, in this same cycle, finds the arm ready.
        let arm = if requests.recover {
            ArmCondition::Ready
        } else {
            arm
        };
        match header.command {
            Command::Connect => self.connect(&ConnectRequest::decode(v, bytes)?),
            // Nothing but Connect before the handshake.
            _ if !connected => Err(StreamError::Closed),
            Command::Move => {
                let request = MoveRequest::decode(v, bytes)?;
                let status = self.start_motion(&request, arm);
                self.reply(&MoveReply::answering(&header, status))
            }
            Command::StopMove => {
                StopMoveRequest::decode(v, bytes)?;
                if self.motion.is_some() {
                    requests.stop_motion = true;
                    self.end_motion(MoveStatus::Preempted);
                }
                self.reply(&StopMoveReply::answering(&header, StopMoveStatus::Success))
            }
            Command::AutomaticErrorRecovery => {
                AutomaticErrorRecoveryRequest::decode(v, bytes)?;
                let status = match (self.motion.is_some(), arm) {
                    (true, _) => AutomaticErrorRecoveryStatus::CommandNotPossibleRejected,
                    (false, ArmCondition::UserStopped) => {
                        AutomaticErrorRecoveryStatus::EmergencyAborted
                    }
                    (false, _) => {
                        requests.recover = true;
                        AutomaticErrorRecoveryStatus::Success
                    }
                };
                self.reply(&AutomaticErrorRecoveryReply::answering(&header, status))
            }
            Command::SetCollisionBehavior => {
                let request = SetCollisionBehaviorRequest::decode(v, bytes)?;
                let status = self.setting(|port| port.collision = Some(request));
                self.reply(&SetterReply::answering(&header, status))
            }
            Command::SetLoad => {
                let request = SetLoadRequest::decode(v, bytes)?;
                let status = self.setting(|_| requests.load = Some(request));
                self.reply(&SetterReply::answering(&header, status))
            }
            Command::SetJointImpedance
            | Command::SetCartesianImpedance
            | Command::SetGuidingMode
            | Command::SetEeToK
            | Command::SetNeToEe
            | Command::SetFilters => {
                // Accepted and not modelled: the plant's arm has no
                // internal controller for them to tune.
                let status = self.setting(|_| {});
                self.reply(&SetterReply::answering(&header, status))
            }
            // Commands this robot does not serve: no reply, as an older
            // firmware would not know them.
            _ => {
                self.malformed += 1;
                Ok(())
            }
        }
    }

    /// The Connect handshake: the version must be this robot's.
    fn connect(&mut self, request: &ConnectRequest) -> Result<(), StreamError> {
        let reply = ConnectReply::answering(request, self.version);
        self.reply(&reply)?;
        if reply.status != ConnectStatus::Success {
            return Err(StreamError::Closed);
        }
        if let Some(client) = self.client.as_mut() {
            let ip = client.stream.peer_addr()?.ip();
            client.udp = Some(SocketAddr::new(ip, request.udp_port));
        }
        Ok(())
    }

    /// A setter is taken only while no motion runs.
    fn setting(&mut self, apply: impl FnOnce(&mut Self)) -> SetterStatus {
        if self.motion.is_some() {
            SetterStatus::CommandNotPossibleRejected
        } else {
            apply(self);
            SetterStatus::Success
        }
    }

    /// A Move for torque control starts if the arm is ready and idle.
    fn start_motion(&mut self, request: &MoveRequest, arm: ArmCondition) -> MoveStatus {
        let torque_control = request.controller_mode == MoveControllerMode::ExternalController
            && matches!(
                request.motion_generator_mode,
                MoveMotionGeneratorMode::JointVelocity | MoveMotionGeneratorMode::None
            );
        if !torque_control {
            // Only torque control is simulated.
            return MoveStatus::InvalidArgumentRejected;
        }
        match arm {
            ArmCondition::Ready if self.motion.is_none() => {
                self.motion = Some(request.command_id);
                MoveStatus::MotionStarted
            }
            ArmCondition::UserStopped => MoveStatus::EmergencyAborted,
            _ => MoveStatus::CommandNotPossibleRejected,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A protocol-5 robot's command port on loopback.
    fn port() -> CommandPort {
        CommandPort::bind(SocketAddr::from(([127, 0, 0, 1], 0)), ProtocolVersion::V5)
            .expect("binds")
    }

    /// A controller that has sent its Connect (states to UDP port 4242).
    fn connecting_controller(port: &CommandPort) -> TcpStream {
        let mut controller =
            TcpStream::connect(port.local_addr().expect("an address")).expect("connects");
        let connect = ConnectRequest {
            command_id: 0,
            version: port.version.number(),
            udp_port: 4242,
        };
        write_message(&mut controller, port.version, &connect).expect("sent");
        controller
    }

    /// A controller that connects right after a client left (a probe that
    /// only checked the port) is served, even when both wait in the
    /// listen queue at the robot's next cycle.
    #[test]
    fn a_client_right_after_one_that_left_is_not_turned_away() {
        let mut port = port();
        let address = port.local_addr().expect("an address");
        drop(TcpStream::connect(address).expect("the probe connects"));
        let _controller = connecting_controller(&port);
        // Let the probe's end and the request arrive before the one poll.
        std::thread::sleep(std::time::Duration::from_millis(50));
        port.poll(ArmCondition::Ready);
        assert_eq!(port.refused_clients, 0);
        assert_eq!(
            port.state_destination(),
            Some(SocketAddr::from(([127, 0, 0, 1], 4242)))
        );
    }

    /// A controller that starts its motion the moment the recovery is
    /// answered may land both requests in one cycle of the robot's, whose
    /// arm was in its reflex when the cycle began: the Move still starts.
    #[test]
    fn a_move_right_behind_a_recovery_in_one_cycle_starts() {
        let mut port = port();
        let v = port.version;
        let mut controller = connecting_controller(&port);
        std::thread::sleep(std::time::Duration::from_millis(50));
        port.poll(ArmCondition::Reflex);
        let mut reader = MessageReader::default();
        reader.next_message(&mut controller).expect("connect reply");
        write_message(
            &mut controller,
            v,
            &AutomaticErrorRecoveryRequest { command_id: 1 },
        )
        .expect("sent");
        write_message(&mut controller, v, &MoveRequest::torque_control(2)).expect("sent");
        std::thread::sleep(std::time::Duration::from_millis(50));
        let requests = port.poll(ArmCondition::Reflex);
        assert!(requests.recover);
        let recovery = AutomaticErrorRecoveryReply::decode(
            v,
            reader
                .next_message(&mut controller)
                .expect("recovery reply"),
        )
        .expect("decodes");
        assert_eq!(recovery.status, AutomaticErrorRecoveryStatus::Success);
        let start = MoveReply::decode(v, reader.next_message(&mut controller).expect("move reply"))
            .expect("decodes");
        assert_eq!(start.status, MoveStatus::MotionStarted);
        assert!(port.motion_running());
    }
}
