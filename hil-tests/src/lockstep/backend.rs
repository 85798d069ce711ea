//! The plant behind the controller's robot trait, in lockstep: each wait
//! advances the plant 1 ms of simulated time with the command just written.
//!
//! Like a robot link it can lose states ([`LockstepBackend::drop_states`]):
//! the controller then gets the last state again, and after
//! [`STATE_TIMEOUT_CYCLES`] cycles without one, a state timeout, as from
//! `plant-sim` over iceoryx2.

use robochop_rt::backend::iceoryx::STATE_TIMEOUT_CYCLES;
use robochop_rt::backend::{BackendError, RobotBackend};
use robochop_rt::rt::CycleTiming;
use robochop_shared::messages::{RobotState, TorqueCommand};

use crate::plant::Plant;

/// Lockstep backend owning the plant.
pub struct LockstepBackend {
    plant: Plant,
    command: Option<TorqueCommand>,
    /// States still to be lost.
    dropping: u64,
    /// The last state delivered, and cycles since.
    last: Option<RobotState>,
    cycles_without_state: u64,
}

impl LockstepBackend {
    /// Drive `plant`.
    pub fn new(plant: Plant) -> Self {
        Self {
            plant,
            command: None,
            dropping: 0,
            last: None,
            cycles_without_state: 0,
        }
    }

    /// The plant back, when the controller is done with it.
    pub fn into_plant(self) -> Plant {
        self.plant
    }

    /// Lose the next `cycles` states (the plant runs on meanwhile).
    pub fn drop_states(&mut self, cycles: u64) {
        self.dropping = cycles;
    }

    /// The plant (ground truth for tests and scoring, never for control).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, mutable (camera captures, test set-up).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }
}

impl RobotBackend for LockstepBackend {
    fn read_state(&mut self) -> Result<RobotState, BackendError> {
        if self.dropping == 0 {
            let state = self.plant.state();
            self.last = Some(state);
            self.cycles_without_state = 0;
            return Ok(state);
        }
        self.dropping -= 1;
        self.cycles_without_state += 1;
        match self.last {
            Some(s) if self.cycles_without_state < STATE_TIMEOUT_CYCLES => Ok(s),
            _ => Err(BackendError::StateTimeout {
                cycles: self.cycles_without_state,
            }),
        }
    }

    fn write_command(&mut self, command: &TorqueCommand) -> Result<(), BackendError> {
        self.command = Some(*command);
        Ok(())
    }

    fn wait_next_cycle(&mut self) -> Result<(), BackendError> {
        let command = self.command.take();
        self.plant.step(command.as_ref());
        Ok(())
    }

    fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    /// The plant sets the pace: no wall-clock deadline to be late for.
    fn last_timing(&self) -> CycleTiming {
        CycleTiming {
            tick: 0,
            deadline_s: 0.0,
            dt_s: 0.0,
            wakeup_latency_ns: 0,
            missed: 0,
        }
    }

    fn overruns(&self) -> u64 {
        0
    }

    fn recover(&mut self) -> Result<(), BackendError> {
        self.plant.arm_mut().recover();
        Ok(())
    }
}
