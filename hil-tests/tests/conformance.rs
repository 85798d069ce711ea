//! The backend conformance suite (`robochop_rt::backend::conformance`) run
//! against every robot backend the project has: the plant in lockstep,
//! `plant-sim` over iceoryx2 in its own process, and the Franka backend
//! over FCI against `plant-sim --fci` (the plant as a Franka robot on
//! loopback, the robot's bytes on the wire).

mod common;

use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use robochop_fci::ProtocolVersion;
use robochop_hil::lockstep::LockstepBackend;
use robochop_hil::plant::{Plant, PlantConfig};
use robochop_hil::scene::SceneSpec;
use robochop_rt::backend::conformance::{self, RobotUnderTest};
use robochop_rt::backend::franka::{FrankaBackend, FrankaSettings};
use robochop_rt::backend::iceoryx::{IceoryxBackend, STATE_TIMEOUT_CYCLES};
use robochop_rt::backend::{BackendError, RobotBackend};
use robochop_rt::config::ControllerConfig;
use robochop_shared::ipc;
use robochop_shared::messages::{PlantControl, PlantControlKind};

/// The plant in-process: the suite's robot in simulated time.
struct Lockstep {
    plant: Option<Plant>,
}

impl Lockstep {
    fn new() -> Self {
        let plant = Plant::new(PlantConfig::default(), &SceneSpec::default()).expect("plant");
        Self { plant: Some(plant) }
    }
}

impl RobotUnderTest for Lockstep {
    type Backend = LockstepBackend;

    fn connect(&mut self) -> Result<LockstepBackend, BackendError> {
        self.plant
            .take()
            .map(LockstepBackend::new)
            .ok_or(BackendError::NotConnected)
    }

    fn drop_states(&mut self, backend: &mut LockstepBackend, cycles: u64) {
        backend.drop_states(cycles);
    }

    fn disconnect(&mut self, backend: LockstepBackend, cycles: u64) {
        let mut plant = backend.into_plant();
        for _ in 0..cycles {
            plant.step(None);
        }
        self.plant = Some(plant);
    }

    fn patience(&self, cycles: u64) -> u64 {
        cycles
    }

    fn state_timeout_cycles(&self) -> u64 {
        STATE_TIMEOUT_CYCLES
    }
}

#[test]
fn the_lockstep_plant_conforms() {
    conformance::run_all(&mut Lockstep::new());
}

/// Missed commands after which this plant-sim stops: above the robot's 20,
/// since a test process on a loaded machine without real-time scheduling
/// can stall for tens of milliseconds.
const PLANT_SIM_MISSED_COMMANDS: u64 = 100;
/// The controller's state timeout against plant-sim, for the same reason.
const PLANT_SIM_STATE_TIMEOUT: u64 = 100;

/// `plant-sim` in its own process on a fresh iceoryx2 instance.
struct PlantSim {
    child: Child,
    instance: String,
    control: iceoryx2::port::publisher::Publisher<ipc::Service, PlantControl, ()>,
    _node: iceoryx2::prelude::Node<ipc::Service>,
}

impl PlantSim {
    /// plant-sim publishing the robot over iceoryx2, or as a Franka robot
    /// at `fci`.
    fn start(tag: &str, fci: Option<SocketAddr>) -> Self {
        let instance = format!("t{}-{tag}", std::process::id());
        let fci_args: Vec<String> = fci
            .map(|a| vec!["--fci".into(), a.to_string()])
            .unwrap_or_default();
        let child = Command::new(env!("CARGO_BIN_EXE_plant-sim"))
            .args(["--instance", &instance, "--seconds", "60", "--fps", "0"])
            .args(&fci_args)
            .args([
                "--scene",
                concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/single_apple.toml"),
            ])
            .args([
                "--missed-commands-limit",
                &PLANT_SIM_MISSED_COMMANDS.to_string(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("plant-sim starts");
        let node = ipc::node("conformance-test").expect("node");
        let control = common::plant_control(&node, &instance);
        Self {
            child,
            instance,
            control,
            _node: node,
        }
    }

    fn send(&self, kind: PlantControlKind, count: u64) {
        self.control
            .send_copy(PlantControl::new(kind, count, 0.0))
            .expect("plant control sent");
    }
}

impl Drop for PlantSim {
    /// SIGTERM first, so plant-sim releases its iceoryx2 resources.
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid with a valid signal number.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(2) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl RobotUnderTest for PlantSim {
    type Backend = IceoryxBackend;

    fn connect(&mut self) -> Result<IceoryxBackend, BackendError> {
        IceoryxBackend::connect(&self.instance, PLANT_SIM_STATE_TIMEOUT)
    }

    fn drop_states(&mut self, _backend: &mut IceoryxBackend, cycles: u64) {
        self.send(PlantControlKind::DropStateMessages, cycles);
    }

    fn disconnect(&mut self, backend: IceoryxBackend, cycles: u64) {
        drop(backend);
        std::thread::sleep(Duration::from_millis(cycles));
    }

    fn patience(&self, cycles: u64) -> u64 {
        3 * cycles + 500
    }

    fn state_timeout_cycles(&self) -> u64 {
        PLANT_SIM_STATE_TIMEOUT
    }

    fn missed_commands_limit(&self) -> u64 {
        PLANT_SIM_MISSED_COMMANDS
    }
}

#[test]
fn plant_sim_over_iceoryx2_conforms() {
    conformance::run_all(&mut PlantSim::start("conformance", None));
}

/// The Franka backend against `plant-sim --fci` on loopback.
struct FciPlantSim {
    sim: PlantSim,
    settings: FrankaSettings,
}

impl FciPlantSim {
    fn start() -> Self {
        let address = robochop_hil::fci_robot::private_loopback_address();
        let sim = PlantSim::start("conformance-fci", Some(address));
        let config = ControllerConfig::default();
        let settings = FrankaSettings::new(
            address,
            ProtocolVersion::V5,
            PLANT_SIM_STATE_TIMEOUT,
            &config.control.guards,
            &config.cell.tool(),
        );
        Self { sim, settings }
    }
}

impl RobotUnderTest for FciPlantSim {
    type Backend = FrankaBackend;

    /// Retries while plant-sim is still starting (connection refused).
    fn connect(&mut self) -> Result<FrankaBackend, BackendError> {
        let t = Instant::now();
        loop {
            match FrankaBackend::connect(&self.settings) {
                Ok(b) => return Ok(b),
                Err(e) if t.elapsed() > Duration::from_secs(10) => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    }

    fn drop_states(&mut self, _backend: &mut FrankaBackend, cycles: u64) {
        self.sim.send(PlantControlKind::DropStateMessages, cycles);
    }

    fn disconnect(&mut self, backend: FrankaBackend, cycles: u64) {
        drop(backend);
        std::thread::sleep(Duration::from_millis(cycles));
    }

    fn patience(&self, cycles: u64) -> u64 {
        self.sim.patience(cycles)
    }

    fn state_timeout_cycles(&self) -> u64 {
        PLANT_SIM_STATE_TIMEOUT
    }

    fn missed_commands_limit(&self) -> u64 {
        PLANT_SIM_MISSED_COMMANDS
    }
}

#[test]
fn the_franka_backend_over_fci_conforms() {
    conformance::run_all(&mut FciPlantSim::start());
}

/// Malformed state datagrams from the robot (truncated, over-long, an
/// unknown mode byte) are counted and dropped; the loop runs on, answering
/// the valid states between them.
#[test]
fn malformed_fci_datagrams_are_counted_and_dropped() {
    let mut robot = FciPlantSim::start();
    let mut backend = robot.connect().expect("connects");
    let config = ControllerConfig::default();
    let mut core = robochop_rt::control_core::ControlCore::new(
        config.model(),
        &config.control,
        config.posture(),
    );
    robot.sim.send(PlantControlKind::CorruptStates, 300);
    let mut answered = 0;
    let t = Instant::now();
    while backend.malformed_datagrams() < 300 && t.elapsed() < Duration::from_secs(10) {
        backend.wait_next_cycle().expect("the link stays up");
        let cycle = robochop_rt::control_cycle::control_cycle(&mut backend, &mut core)
            .expect("the cycle runs");
        answered += u64::from(cycle.command.is_some());
    }
    assert_eq!(backend.malformed_datagrams(), 300);
    // About one valid state comes per corrupt one; beside other tests on a
    // small machine some cycles run late and answer a newer state.
    assert!(answered >= 100, "{answered} states answered meanwhile");
    let state = backend.read_state().expect("a state");
    assert_eq!(state.error_flags, 0, "{state:?}");
    assert!(core.stopped().is_none(), "{:?}", core.stopped());
}
