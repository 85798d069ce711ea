//! The plant as a Franka robot on the network (`plant-sim --fci ADDR`):
//! the FCI command port over TCP and the 1 kHz state and command
//! datagrams over UDP, so the controller's Franka backend runs against the
//! simulated arm with the robot's bytes on the wire.
//!
//! What a Franka does, this does: answers Connect (refusing another
//! version), the setters, Move (torque control only) and StopMove, and
//! automatic error recovery; streams its state every cycle to the client's
//! UDP port; applies a command's torques only while a motion runs; ends the
//! motion on `motion_generation_finished` (Success), on a reflex
//! (ReflexAborted) or when the client goes away (no reply; the arm runs
//! into the communication reflex after its missed-command limit). The
//! collision thresholds set are enforced on the arm's external force
//! estimate (a Cartesian reflex), and the load set is the one the arm
//! compensates the weight of.
//!
//! The state comes from the plant in the controller's terms and goes out
//! through the controller's own mapping
//! (`robochop_rt::backend::franka::translate`), the one the client reads
//! it back with.

pub mod commands;

use std::io;
use std::net::{SocketAddr, UdpSocket};

use nalgebra::{Matrix3, Vector3};
use robochop_fci as fci;
use robochop_fci::{
    ControllerMode, MotionGeneratorMode, MoveStatus, ProtocolVersion, RobotCommand, WireMessage,
};
use robochop_rt::backend::franka::translate;
use robochop_shared::messages::{RobotMode, RobotState, TorqueCommand, robot_errors};

use self::commands::{ArmCondition, CommandPort, Requests};
use crate::arm::ArmPlant;

/// An address for a fake robot that no other process on this machine
/// uses: the FCI command port on a loopback address of this process's own
/// (127.128.0.0/9, from the process id and a counter), for tests and
/// demos that run beside others. Not a free port on 127.0.0.1: a port
/// released for the robot to take may meanwhile be taken by another
/// process's socket, and a client connecting to 127.0.0.1 can meet its own
/// socket (a TCP self-connect) before the robot listens. Here the port lies
/// below the ephemeral range and connections come from 127.0.0.1, so
/// neither can happen. Four distinct addresses a process, then they repeat.
pub fn private_loopback_address() -> SocketAddr {
    use std::sync::atomic::{AtomicU32, Ordering};
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed) & 0b11;
    let id = ((std::process::id() & 0x1f_ffff) << 2) | n;
    let ip = std::net::Ipv4Addr::new(127, 0x80 | (id >> 16) as u8, (id >> 8) as u8, id as u8);
    SocketAddr::from((ip, fci::COMMAND_PORT))
}

/// Counts of what went over the link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// State datagrams sent.
    pub states_sent: u64,
    /// Command datagrams taken (the newest of each cycle).
    pub commands: u64,
    /// Datagrams or TCP messages that did not decode.
    pub malformed: u64,
    /// Clients turned away while one was connected.
    pub refused_clients: u64,
}

/// The fake robot: command port, state socket and the session's load.
#[derive(Debug)]
pub struct FciRobot {
    port: CommandPort,
    udp: UdpSocket,
    version: ProtocolVersion,
    rx: [u8; RobotCommand::MAX_SIZE_BYTES + 1],
    tx: [u8; fci::RobotState::SIZE_BYTES],
    /// The load set by the client (reported in the state).
    load: Option<fci::SetLoadRequest>,
    /// The motion ended this cycle by the command that finished it.
    finishing: bool,
    counts: LinkCounts,
}

impl FciRobot {
    /// Serves FCI protocol `version` on `address` (TCP and UDP).
    pub fn bind(address: SocketAddr, version: ProtocolVersion) -> io::Result<Self> {
        let port = CommandPort::bind(address, version)?;
        let udp = UdpSocket::bind(SocketAddr::new(address.ip(), 0))?;
        udp.set_nonblocking(true)?;
        Ok(Self {
            port,
            udp,
            version,
            rx: [0; RobotCommand::MAX_SIZE_BYTES + 1],
            tx: [0; fci::RobotState::SIZE_BYTES],
            load: None,
            finishing: false,
            counts: LinkCounts::default(),
        })
    }

    /// The command port's address (the port chosen, when bound to port 0).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.port.local_addr()
    }

    /// What went over the link so far.
    pub fn counts(&self) -> LinkCounts {
        LinkCounts {
            malformed: self.counts.malformed + self.port.malformed,
            refused_clients: self.port.refused_clients,
            ..self.counts
        }
    }

    /// A client is connected (past the handshake).
    pub fn connected(&self) -> bool {
        self.port.state_destination().is_some()
    }

    /// Serves the command port for this cycle and applies what the
    /// requests ask of `arm`: recovery, a new load. A StopMove ends the
    /// motion; the command returned by [`command`](Self::command) then
    /// says so to the arm.
    pub fn serve(&mut self, arm: &mut ArmPlant) {
        let condition = match arm.mode() {
            RobotMode::Idle | RobotMode::Move => ArmCondition::Ready,
            RobotMode::UserStopped => ArmCondition::UserStopped,
            _ => ArmCondition::Reflex,
        };
        let Requests {
            recover,
            stop_motion,
            load,
        } = self.port.poll(condition);
        if recover {
            arm.recover();
        }
        if let Some(l) = load {
            arm.set_load(
                l.m_load,
                Vector3::from(l.f_x_cload),
                Matrix3::from_column_slice(&l.i_load),
            );
            self.load = Some(l);
        }
        self.finishing |= stop_motion;
    }

    /// The newest command datagram of this cycle as the arm's command, or
    /// `None` when none came or no motion runs (the robot ignores commands
    /// then). The command that finishes the motion, or a StopMove, ends it.
    pub fn command(&mut self) -> Option<TorqueCommand> {
        let mut newest: Option<RobotCommand> = None;
        while let Some(c) = self.receive() {
            if newest.is_none_or(|old| c.message_id > old.message_id) {
                newest = Some(c);
            }
        }
        if std::mem::take(&mut self.finishing) {
            // StopMove: the robot ends the motion and holds.
            let mut stop = TorqueCommand::new([0.0; 7], 0);
            stop.set_motion_finished(true);
            return Some(stop);
        }
        newest.and_then(|c| self.apply(&c))
    }

    /// The next command datagram, if one is there, raw (for the link
    /// benchmark, which times each as it lands); `apply` it to use it.
    pub fn next_command(&mut self) -> Option<RobotCommand> {
        self.receive()
    }

    /// `command` as the arm's command while a motion runs; the one that
    /// finishes the motion ends it (the Move's final reply, Success).
    pub fn apply(&mut self, c: &RobotCommand) -> Option<TorqueCommand> {
        if !self.port.motion_running() {
            return None;
        }
        self.counts.commands += 1;
        let mut command = TorqueCommand::new(c.control.tau_j_d, c.message_id);
        if c.motion.motion_generation_finished || c.control.torque_command_finished {
            command.set_motion_finished(true);
            self.port.end_motion(MoveStatus::Success);
        }
        Some(command)
    }

    /// One command datagram from the socket, if one is there (malformed
    /// ones are counted and skipped).
    fn receive(&mut self) -> Option<RobotCommand> {
        loop {
            let n = self.udp.recv(&mut self.rx).ok()?;
            match RobotCommand::decode(self.version, &self.rx[..n]) {
                Ok(c) => return Some(c),
                Err(_) => self.counts.malformed += 1,
            }
        }
    }

    /// Sends a malformed state datagram (a fault for tests): the `kind`
    /// picks a truncated one, an over-long one or one whose robot mode
    /// byte no version defines.
    pub fn send_malformed(&mut self, state: &RobotState, kind: u64) {
        let Some(to) = self.port.state_destination() else {
            return;
        };
        let Ok(n) = self.wire_state(state).encode(self.version, &mut self.tx) else {
            return;
        };
        let mut bytes = [0u8; fci::RobotState::SIZE_BYTES + 8];
        bytes[..n].copy_from_slice(&self.tx[..n]);
        let len = match kind % 3 {
            0 => (kind as usize * 37) % n,
            1 => n + 8,
            _ => {
                // robot_mode, offset 2364.
                bytes[2364] = 0xEE;
                n
            }
        };
        let _ = self.udp.send_to(&bytes[..len], to);
    }

    /// After the arm's step: ends the motion on a reflex (enforcing the
    /// collision thresholds first), then sends `state` unless `drop` (a
    /// lost or stalled state, injected by a test).
    pub fn publish(&mut self, arm: &mut ArmPlant, state: &RobotState, drop: bool) {
        self.collision_reflex(arm, state);
        let mode = arm.mode();
        if self.port.motion_running() && mode.is_error() {
            self.port.end_motion(if mode == RobotMode::UserStopped {
                MoveStatus::EmergencyAborted
            } else {
                MoveStatus::ReflexAborted
            });
        }
        let Some(to) = self.port.state_destination() else {
            return;
        };
        if drop {
            return;
        }
        // A reflex just raised shows in this very state.
        let now = arm.state();
        let s = RobotState {
            robot_mode: now.robot_mode,
            error_flags: now.error_flags,
            ..*state
        };
        let wire = self.wire_state(&s);
        if let Ok(n) = wire.encode(self.version, &mut self.tx)
            && self.udp.send_to(&self.tx[..n], to).is_ok()
        {
            self.counts.states_sent += 1;
        }
    }

    /// The Cartesian reflex: an external force beyond the collision
    /// threshold the client set stops the arm (none before it sets one).
    fn collision_reflex(&mut self, arm: &mut ArmPlant, state: &RobotState) {
        let Some(c) = self.port.collision() else {
            return;
        };
        if arm.mode().is_error() || !self.port.motion_running() {
            return;
        }
        let over =
            (0..6).any(|i| state.o_f_ext_hat_k[i].abs() > c.upper_force_thresholds_nominal[i]);
        if over {
            arm.reflex(robot_errors::CARTESIAN_REFLEX);
        }
    }

    /// The datagram for `state`: the shared mapping, plus what only the
    /// robot knows (the running controller, the load).
    fn wire_state(&self, state: &RobotState) -> fci::RobotState {
        let mut s = translate::fci_state(state);
        if self.port.motion_running() {
            s.motion_generator_mode = MotionGeneratorMode::JointVelocity;
            s.controller_mode = ControllerMode::ExternalController;
            if s.robot_mode == fci::RobotMode::Idle {
                // Started, the first command not yet in: the robot is in
                // its motion already.
                s.robot_mode = fci::RobotMode::Move;
            }
        }
        if let Some(l) = &self.load {
            s.m_load = l.m_load;
            s.f_x_cload = l.f_x_cload;
            s.i_load = l.i_load;
        }
        s
    }
}
