//! `plant-sim` (or any process publishing robot state) over iceoryx2, at
//! wall clock. The control thread polls the state subscriber every cycle
//! (no blocking wait), keeps the newest sample, and publishes its command.

use robochop_shared::ipc::{self, Service};
use robochop_shared::messages::{
    PlantControl, PlantControlKind, RobotState, TorqueCommand, Validate,
};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;

use super::{BackendError, RobotBackend};
use crate::rt::periodic::{CycleClock, CycleTiming, PeriodicClock};

/// Default number of cycles without a new state that count as the link
/// being down: the robot itself stops after 20 missed commands, so waiting
/// longer is moot on a real arm.
pub const STATE_TIMEOUT_CYCLES: u64 = 20;

/// iceoryx2 backend.
pub struct IceoryxBackend {
    _node: Node<Service>,
    state_sub: Subscriber<Service, RobotState, ()>,
    command_pub: Publisher<Service, TorqueCommand, ()>,
    /// Error recovery goes to plant-sim as a plant-control request, where
    /// a real arm's link would send its recovery command.
    recovery_pub: Publisher<Service, PlantControl, ()>,
    clock: PeriodicClock,
    timing: CycleTiming,
    last: Option<RobotState>,
    cycles_without_state: u64,
    state_timeout_cycles: u64,
    invalid: u64,
}

impl IceoryxBackend {
    /// Connect to the robot services of `instance`.
    pub fn connect(instance: &str, state_timeout_cycles: u64) -> Result<Self, BackendError> {
        let clock = PeriodicClock::new(std::time::Duration::from_millis(1))
            .map_err(|e| BackendError::Transport(format!("clock: {e}")))?;
        let t = |e: ipc::IpcError| BackendError::Transport(e.to_string());
        let node = ipc::node("rt-controller").map_err(t)?;
        let state_sub = ipc::robot_state(&node, instance)
            .map_err(t)?
            .subscriber_builder()
            .create()
            .map_err(|e| BackendError::Transport(format!("robot state subscriber: {e:?}")))?;
        let command_pub = ipc::torque_command(&node, instance)
            .map_err(t)?
            .publisher_builder()
            .create()
            .map_err(|e| BackendError::Transport(format!("torque command publisher: {e:?}")))?;
        let recovery_pub = ipc::plant_control(&node, instance)
            .map_err(t)?
            .publisher_builder()
            .create()
            .map_err(|e| BackendError::Transport(format!("plant control publisher: {e:?}")))?;
        Ok(Self {
            _node: node,
            state_sub,
            command_pub,
            recovery_pub,
            clock,
            timing: CycleTiming {
                tick: 0,
                deadline_s: 0.0,
                dt_s: 0.0,
                wakeup_latency_ns: 0,
                missed: 0,
            },
            last: None,
            cycles_without_state: 0,
            state_timeout_cycles: state_timeout_cycles.max(1),
            invalid: 0,
        })
    }

    /// Messages that failed validation and were dropped.
    pub fn invalid_messages(&self) -> u64 {
        self.invalid
    }

    /// The periodic clock (overruns, latencies).
    pub fn clock(&self) -> &PeriodicClock {
        &self.clock
    }
}

impl RobotBackend for IceoryxBackend {
    fn read_state(&mut self) -> Result<RobotState, BackendError> {
        let mut fresh = false;
        while let Ok(Some(sample)) = self.state_sub.receive() {
            let s = *sample;
            if s.validate().is_ok() {
                self.last = Some(s);
                fresh = true;
            } else {
                self.invalid += 1;
            }
        }
        if fresh {
            self.cycles_without_state = 0;
        } else {
            self.cycles_without_state += 1;
        }
        match self.last {
            Some(s) if self.cycles_without_state < self.state_timeout_cycles => Ok(s),
            _ => Err(BackendError::StateTimeout {
                cycles: self.cycles_without_state,
            }),
        }
    }

    fn write_command(&mut self, command: &TorqueCommand) -> Result<(), BackendError> {
        self.command_pub
            .send_copy(*command)
            .map(|_| ())
            .map_err(|e| BackendError::Transport(format!("{e:?}")))
    }

    fn wait_next_cycle(&mut self) -> Result<(), BackendError> {
        self.timing = self.clock.wait_next();
        Ok(())
    }

    fn time_s(&self) -> f64 {
        self.last.map(|s| s.time_s).unwrap_or(0.0)
    }

    fn last_timing(&self) -> CycleTiming {
        self.timing
    }

    fn overruns(&self) -> u64 {
        self.clock.overruns()
    }

    fn recover(&mut self) -> Result<(), BackendError> {
        self.recovery_pub
            .send_copy(PlantControl::new(PlantControlKind::Recover, 0, 0.0))
            .map(|_| ())
            .map_err(|e| BackendError::Transport(format!("error recovery: {e:?}")))
    }
}
