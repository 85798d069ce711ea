//! A Franka Panda (or FR3) over the Franka Control Interface: the real-arm
//! backend, written in the project from the public protocol headers (the
//! wire format is the `robochop-fci` crate).
//!
//! - [`session`]: the TCP command connection (handshake, collision
//!   thresholds, load, the torque-control motion, error recovery).
//! - [`udp`]: the 1 kHz state and command datagrams.
//! - [`translate`]: the robot's state in the controller's terms and back.
//! - [`rate_limit`]: libfranka's torque rate limit, applied before sending.
//!
//! The robot sets the pace: [`RobotBackend::wait_next_cycle`] blocks until
//! its next state, [`RobotBackend::write_command`] answers that state's
//! message id. Exiting ends the motion through the control loop's last
//! command (`motion_finished`); dropping the backend only closes the
//! sockets, so a controller that dies mid-motion leaves the robot in its
//! communication reflex, as libfranka's does.

pub mod rate_limit;
pub mod session;
pub mod translate;
pub mod udp;

use std::net::{IpAddr, SocketAddr};
use std::time::{Duration, Instant};

use robochop_fci as fci;
use robochop_fci::{ProtocolVersion, RobotCommand, SetCollisionBehaviorRequest, SetLoadRequest};
use robochop_shared::messages::{RobotState, TorqueCommand};
use robochop_shared::model::Tool;

use self::session::{Session, SessionError, SessionSetup};
use self::udp::{Received, StateLink};
use super::{BackendError, RobotBackend};
use crate::control::GuardConfig;
use crate::rt::CycleTiming;

/// How long the command connection and its handshake may take before "no
/// robot answers".
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// How long the first state may take once connected (the robot streams
/// from the moment it answers the handshake).
const FIRST_STATE_TIMEOUT: Duration = Duration::from_secs(1);

/// How long one wait for a state blocks: two periods, so a late state is
/// still taken and a stalled robot costs a cycle every 2 ms, not a hang.
const RECEIVE_TIMEOUT: Duration = Duration::from_millis(2);

/// Where the robot is and how to set it up.
#[derive(Debug, Clone, PartialEq)]
pub struct FrankaSettings {
    /// The robot's command address (port 1337 on a real arm).
    pub address: SocketAddr,
    /// The protocol version the robot speaks.
    pub version: ProtocolVersion,
    /// Milliseconds without a state after which reading fails with
    /// [`BackendError::StateTimeout`].
    pub state_timeout_cycles: u64,
    /// The collision thresholds and the load set on connecting.
    pub setup: SessionSetup,
    /// Wait for states by spinning on the socket instead of sleeping in
    /// the kernel: saves the wake-up latency of a kernel without
    /// PREEMPT_RT, at the cost of one core kept busy (pin the control
    /// thread to an isolated core).
    pub busy_poll: bool,
}

impl FrankaSettings {
    /// Settings for the robot at `address` with the controller's guards
    /// and the tool on the flange.
    pub fn new(
        address: SocketAddr,
        version: ProtocolVersion,
        state_timeout_cycles: u64,
        guards: &GuardConfig,
        tool: &Tool,
    ) -> Self {
        Self {
            address,
            version,
            state_timeout_cycles,
            setup: SessionSetup {
                collision: collision_behavior(guards),
                load: load(tool),
            },
            busy_poll: false,
        }
    }
}

/// The robot's address: an IP address (port 1337) or `IP:port`.
pub fn parse_address(text: &str) -> Option<SocketAddr> {
    text.parse::<SocketAddr>().ok().or_else(|| {
        text.parse::<IpAddr>()
            .ok()
            .map(|ip| SocketAddr::new(ip, fci::COMMAND_PORT))
    })
}

/// Joint contact thresholds, Nm (libfranka's examples' values): contact is
/// reported above these.
const JOINT_CONTACT_NM: [f64; 7] = [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0];
/// How far above its guard the robot's own reflex sits: the controller's
/// guard stops the arm first, the robot's reflex is the backstop.
const REFLEX_MARGIN: f64 = 1.5;
/// Contact and collision thresholds for the Cartesian moments, Nm.
const MOMENT_CONTACT_NM: f64 = 20.0;
const MOMENT_COLLISION_NM: f64 = 40.0;

/// The robot's collision behaviour from the controller's guards: contact
/// reported from the free-space force limit, and the collision reflex
/// half again above the contact force limit, where the controller itself
/// has already stopped the arm. Joint thresholds scale the same way.
pub fn collision_behavior(guards: &GuardConfig) -> SetCollisionBehaviorRequest {
    let force_contact = guards.free_space_force_limit_n;
    let force_collision = guards.contact_force_limit_n * REFLEX_MARGIN;
    let forces = |f: f64, m: f64| [f, f, f, m, m, m];
    let joint_collision = JOINT_CONTACT_NM.map(|t| t * 2.0 * REFLEX_MARGIN);
    SetCollisionBehaviorRequest {
        command_id: 0,
        lower_torque_thresholds_acceleration: JOINT_CONTACT_NM,
        upper_torque_thresholds_acceleration: joint_collision,
        lower_torque_thresholds_nominal: JOINT_CONTACT_NM,
        upper_torque_thresholds_nominal: joint_collision,
        lower_force_thresholds_acceleration: forces(force_contact, MOMENT_CONTACT_NM),
        upper_force_thresholds_acceleration: forces(force_collision, MOMENT_COLLISION_NM),
        lower_force_thresholds_nominal: forces(force_contact, MOMENT_CONTACT_NM),
        upper_force_thresholds_nominal: forces(force_collision, MOMENT_COLLISION_NM),
    }
}

/// The tool as the robot's load, so that it compensates its weight.
pub fn load(tool: &Tool) -> SetLoadRequest {
    let c = tool.com_flange_m;
    let mut inertia = [0.0; 9];
    // Column-major, as the robot reads it.
    for col in 0..3 {
        for row in 0..3 {
            inertia[col * 3 + row] = tool.inertia_com_kg_m2[(row, col)];
        }
    }
    SetLoadRequest {
        command_id: 0,
        m_load: tool.mass_kg,
        f_x_cload: [c.x, c.y, c.z],
        i_load: inertia,
    }
}

/// Whether the robot is running the motion this backend started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Motion {
    /// No motion: commands are not sent (the robot would ignore them).
    Stopped,
    /// The robot answered the Move; its states do not show it yet.
    Started,
    /// The states show the motion running.
    Running,
}

/// The robot over FCI.
#[derive(Debug)]
pub struct FrankaBackend {
    session: Session,
    link: StateLink,
    state_timeout: Duration,
    motion: Motion,
    /// The newest state, in the controller's terms.
    last: Option<RobotState>,
    /// The torques the robot says it applied in that state.
    applied_nm: [f64; 7],
    last_state_at: Instant,
    /// The message id last answered (a stale state is not answered twice).
    answered: Option<u64>,
    timing: CycleTiming,
    /// States the robot sent that no command answered.
    skipped: u64,
    /// The robot is in a state that needs error recovery.
    in_error: bool,
    /// Spin for states instead of blocking.
    busy_poll: bool,
    /// The collision thresholds and load, until they are set (after the
    /// recovery of a robot found in a reflex).
    pending_setup: Option<SessionSetup>,
}

impl FrankaBackend {
    /// Connects, sets the collision thresholds and the load, and starts
    /// the torque-control motion, unless the robot is in a reflex (then
    /// [`RobotBackend::recover`] starts it).
    pub fn connect(settings: &FrankaSettings) -> Result<Self, BackendError> {
        Self::open(settings).map_err(|e| BackendError::Transport(e.to_string()))
    }

    fn open(settings: &FrankaSettings) -> Result<Self, FrankaError> {
        let mut link = StateLink::bind(settings.version).map_err(FrankaError::Udp)?;
        let port = link.port().map_err(FrankaError::Udp)?;
        let mut session =
            Session::connect(settings.address, settings.version, port, CONNECT_TIMEOUT)?;
        let first = link
            .first_state(settings.address.ip(), FIRST_STATE_TIMEOUT)
            .map_err(FrankaError::Udp)?
            .ok_or(FrankaError::NoState(settings.address))?;
        let readiness = Readiness::of(&first);
        if let Readiness::NotReady(mode) = readiness {
            return Err(FrankaError::NotReady {
                address: settings.address,
                mode,
            });
        }
        // A robot in a reflex is set up after its recovery: a Franka may
        // refuse settings until then, and refusing here would leave no way
        // to start the controller that recovers it.
        let motion = if readiness == Readiness::Ready {
            session.set_up(&settings.setup)?;
            session.start_motion()?;
            Motion::Started
        } else {
            Motion::Stopped
        };
        link.set_timeout(RECEIVE_TIMEOUT)
            .map_err(FrankaError::Udp)?;
        let state = translate::shared_state(&first);
        Ok(Self {
            session,
            link,
            state_timeout: Duration::from_millis(settings.state_timeout_cycles.max(1)),
            motion,
            applied_nm: first.tau_j_d,
            last: Some(state),
            last_state_at: Instant::now(),
            answered: None,
            timing: CycleTiming {
                tick: first.message_id,
                deadline_s: state.time_s,
                dt_s: 0.0,
                wakeup_latency_ns: 0,
                missed: 0,
            },
            skipped: 0,
            in_error: readiness == Readiness::InReflex,
            busy_poll: settings.busy_poll,
            pending_setup: (readiness == Readiness::InReflex).then_some(settings.setup),
        })
    }

    /// Datagrams that were not a valid state, counted and dropped.
    pub fn malformed_datagrams(&self) -> u64 {
        self.link.malformed()
    }

    /// How the last motion ended, as the robot answered it (read when the
    /// session last waited for a reply).
    pub fn last_motion_end(&self) -> Option<fci::MoveStatus> {
        self.session.last_motion_end()
    }

    /// Takes a new state from the robot: timing, motion, error.
    fn take(&mut self, state: fci::RobotState, skipped: u64) {
        let previous = self.timing.tick;
        let gap = state.message_id.saturating_sub(previous).max(1);
        self.timing = CycleTiming {
            tick: state.message_id,
            deadline_s: state.message_id as f64 * robochop_shared::limits::CONTROL_PERIOD_S,
            dt_s: gap as f64 * robochop_shared::limits::CONTROL_PERIOD_S,
            wakeup_latency_ns: 0,
            missed: gap - 1,
        };
        self.skipped += skipped;
        self.motion = match (self.motion, state.robot_mode) {
            (Motion::Stopped, _) => Motion::Stopped,
            (_, fci::RobotMode::Move) => Motion::Running,
            // A state the robot sent before it took the Move.
            (Motion::Started, fci::RobotMode::Idle) => Motion::Started,
            // Finished, aborted by a reflex or stopped.
            _ => Motion::Stopped,
        };
        self.in_error = !matches!(
            state.robot_mode,
            fci::RobotMode::Idle | fci::RobotMode::Move
        );
        self.applied_nm = state.tau_j_d;
        self.last = Some(translate::shared_state(&state));
        self.last_state_at = Instant::now();
    }
}

/// What the first state says about starting a motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Readiness {
    /// Idle: the motion can start.
    Ready,
    /// In a reflex: recovery first.
    InReflex,
    /// Not available to a controller (user stop, brakes, guiding, or
    /// another client's motion).
    NotReady(fci::RobotMode),
}

impl Readiness {
    fn of(state: &fci::RobotState) -> Self {
        match state.robot_mode {
            fci::RobotMode::Idle => Readiness::Ready,
            fci::RobotMode::Reflex => Readiness::InReflex,
            mode => Readiness::NotReady(mode),
        }
    }
}

/// Why connecting to the robot failed.
#[derive(Debug, thiserror::Error)]
enum FrankaError {
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error("the state socket: {0}")]
    Udp(std::io::Error),
    #[error(
        "the robot at {0} took the connection but sent no state within {timeout_s} s (a firewall on UDP?)",
        timeout_s = FIRST_STATE_TIMEOUT.as_secs_f64()
    )]
    NoState(SocketAddr),
    #[error(
        "the robot at {address} is not ready for a controller (mode {mode:?}): release the user stop, open the brakes and activate FCI in Desk, and make sure no other controller runs"
    )]
    NotReady {
        address: SocketAddr,
        mode: fci::RobotMode,
    },
}

impl RobotBackend for FrankaBackend {
    fn read_state(&mut self) -> Result<RobotState, BackendError> {
        match self.last {
            Some(s) if self.last_state_at.elapsed() < self.state_timeout => Ok(s),
            Some(_) => Err(BackendError::StateTimeout {
                cycles: self.last_state_at.elapsed().as_millis() as u64,
            }),
            None => Err(BackendError::NotConnected),
        }
    }

    fn write_command(&mut self, command: &TorqueCommand) -> Result<(), BackendError> {
        if self.motion == Motion::Stopped || self.answered >= Some(command.sequence) {
            return Ok(());
        }
        let tau = rate_limit::limit_torque_rate(&command.tau_nm, &self.applied_nm);
        let mut out = RobotCommand::torques(command.sequence, tau);
        if command.motion_finished() {
            out.motion.motion_generation_finished = true;
            self.motion = Motion::Stopped;
        }
        self.answered = Some(command.sequence);
        self.link
            .send(&out)
            .map_err(|e| BackendError::Transport(format!("sending the command: {e}")))
    }

    fn wait_next_cycle(&mut self) -> Result<(), BackendError> {
        let received = if self.busy_poll {
            self.link.receive_polling(RECEIVE_TIMEOUT)
        } else {
            self.link.receive()
        };
        match received {
            Ok(Some(Received { state, skipped })) => {
                self.take(state, skipped);
                Ok(())
            }
            Ok(None) => Ok(()),
            Err(e) => Err(BackendError::Transport(format!("receiving the state: {e}"))),
        }
    }

    fn time_s(&self) -> f64 {
        self.last.map_or(0.0, |s| s.time_s)
    }

    fn last_timing(&self) -> CycleTiming {
        self.timing
    }

    fn overruns(&self) -> u64 {
        self.skipped
    }

    fn recover(&mut self) -> Result<(), BackendError> {
        let fail = |e: SessionError| BackendError::Transport(e.to_string());
        self.session.poll().map_err(fail)?;
        if !self.in_error && self.motion != Motion::Stopped {
            return Ok(());
        }
        if self.in_error {
            self.session.recover().map_err(fail)?;
        }
        if let Some(setup) = self.pending_setup {
            self.session.set_up(&setup).map_err(fail)?;
            self.pending_setup = None;
        }
        if !self.session.motion_running() {
            self.session.start_motion().map_err(fail)?;
        }
        self.motion = Motion::Started;
        self.in_error = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_address_without_a_port_is_on_the_command_port() {
        assert_eq!(
            parse_address("172.16.0.2"),
            Some("172.16.0.2:1337".parse().expect("address"))
        );
        assert_eq!(
            parse_address("127.0.0.2:4000"),
            Some("127.0.0.2:4000".parse().expect("address"))
        );
        assert_eq!(parse_address("robot.local"), None);
    }

    #[test]
    fn the_robots_reflex_sits_above_the_controllers_guard() {
        let guards = GuardConfig::default();
        let c = collision_behavior(&guards);
        for axis in 0..3 {
            assert!(c.upper_force_thresholds_nominal[axis] > guards.contact_force_limit_n);
            assert_eq!(
                c.lower_force_thresholds_nominal[axis],
                guards.free_space_force_limit_n
            );
        }
    }

    #[test]
    fn the_load_is_the_tool() {
        let tool = Tool::blade(&robochop_shared::model::BladeDimensions::default());
        let l = load(&tool);
        assert_eq!(l.m_load, tool.mass_kg);
        assert_eq!(l.f_x_cload[2], tool.com_flange_m.z);
        assert_eq!(l.i_load[0], tool.inertia_com_kg_m2[(0, 0)]);
        assert_eq!(l.i_load[4], tool.inertia_com_kg_m2[(1, 1)]);
    }
}
