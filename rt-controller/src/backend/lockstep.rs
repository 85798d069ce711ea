//! The plant in-process, in lockstep: each cycle the plant advances 1 ms of
//! simulated time with the command just written. Deterministic and faster
//! than real time.

use robochop_hil::plant::Plant;
use robochop_shared::messages::{RobotState, TorqueCommand};

use super::{BackendError, RobotBackend};

/// Lockstep backend owning the plant.
pub struct LockstepBackend {
    plant: Plant,
    command: Option<TorqueCommand>,
}

impl LockstepBackend {
    /// Drive `plant`.
    pub fn new(plant: Plant) -> Self {
        Self {
            plant,
            command: None,
        }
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
        Ok(self.plant.state())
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
}
