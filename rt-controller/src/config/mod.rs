//! The controller's configuration file (TOML): gains, limits, poses,
//! real-time settings and the robot backend.

use std::path::Path;

use robochop_shared::cell::WorkCell;
use robochop_shared::limits::Q_HOME_RAD;
use robochop_shared::model::PandaModel;
use serde::{Deserialize, Serialize};

use crate::control_core::CoreConfig;
use crate::planner::loop_config::LoopConfig;
use crate::rt::realtime_config::RealtimeConfig;
use crate::skills::{SkillConfig, SkillContext};
use crate::task::io_config::IceoryxIoConfig;

pub mod checks;

/// Which robot to talk to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "kebab-case")]
pub enum BackendConfig {
    /// The plant in-process, simulated time.
    Lockstep,
    /// `plant-sim` (or a robot bridge) over iceoryx2, wall clock.
    PlantSim {
        /// iceoryx2 instance name.
        instance: String,
    },
    /// A Franka Panda or FR3 over FCI (or `plant-sim --fci`), wall clock.
    Franka {
        /// The robot's address: an IP address (port 1337) or `IP:port`.
        address: String,
        /// The FCI protocol version the robot speaks: 5 for a Panda
        /// (system 4.2.1 on, libfranka 0.9), 6 to 8 for an FR3.
        #[serde(default = "default_protocol_version")]
        protocol_version: u16,
        /// iceoryx2 instance of the controller's other services (skills,
        /// health, camera and detections).
        #[serde(default = "default_instance")]
        instance: String,
        /// Wait for the robot's states by spinning instead of sleeping in
        /// the kernel: no wake-up latency, one core kept busy (for a
        /// control thread pinned to an isolated core; `robochop bench fci`
        /// shows the difference).
        #[serde(default)]
        busy_poll: bool,
    },
}

fn default_protocol_version() -> u16 {
    robochop_fci::ProtocolVersion::default().number()
}

fn default_instance() -> String {
    robochop_shared::services::DEFAULT_INSTANCE.into()
}

impl BackendConfig {
    /// The iceoryx2 instance of the controller's services (none in
    /// lockstep, where everything is in-process).
    pub fn instance(&self) -> Option<&str> {
        match self {
            BackendConfig::Lockstep => None,
            BackendConfig::PlantSim { instance } | BackendConfig::Franka { instance, .. } => {
                Some(instance)
            }
        }
    }
}

impl Default for BackendConfig {
    fn default() -> Self {
        BackendConfig::PlantSim {
            instance: robochop_shared::services::DEFAULT_INSTANCE.into(),
        }
    }
}

/// Everything the controller is configured with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Real-time thread settings.
    pub realtime: RealtimeConfig,
    /// Gains, torque limits and guards.
    pub control: CoreConfig,
    /// Skill heights, forces, limits and the observe pose.
    pub skills: SkillConfig,
    /// The work cell: board and walls, camera, observe pose and the blade
    /// (its mass goes into the model). It comes from the cell file every
    /// process shares (`--cell`), not from this file.
    #[serde(skip)]
    pub cell: WorkCell,
    /// Null-space posture, radians (default: home).
    pub nullspace_posture_rad: Option<[f64; 7]>,
    /// Robot backend.
    pub backend: BackendConfig,
    /// Clear the robot's errors at start (libfranka's automatic error
    /// recovery) instead of refusing to start. Off by default: on a real
    /// arm a person should see why it stopped first (`--recover` does it
    /// once).
    pub recover_on_start: bool,
    /// Cycles without robot state after which the controller stops the arm
    /// (default 20, the robot's own rule for missed commands).
    pub state_timeout_cycles: u64,
    /// The chop loop's settings (`rt-controller --task`).
    pub chop_loop: LoopConfig,
    /// How the chop loop observes and runs skills over iceoryx2.
    pub chop_loop_io: IceoryxIoConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            realtime: RealtimeConfig::default(),
            control: CoreConfig::default(),
            skills: SkillConfig::default(),
            cell: WorkCell::default(),
            nullspace_posture_rad: None,
            backend: BackendConfig::default(),
            recover_on_start: false,
            state_timeout_cycles: crate::backend::iceoryx::STATE_TIMEOUT_CYCLES,
            chop_loop: LoopConfig::default(),
            chop_loop_io: IceoryxIoConfig::default(),
        }
    }
}

/// A configuration file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The TOML is malformed or has unknown or mistyped fields.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// toml's message, with line and column.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}{}: {field}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Invalid {
        /// The file.
        path: String,
        /// The line the field is written on, when it is in the file.
        line: Option<usize>,
        /// The field, as in the file (`control.guards.max_tcp_speed_m_s`).
        field: String,
        /// What is wrong: the value and the allowed range.
        message: String,
    },
}

impl ControllerConfig {
    /// Read and check a configuration file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: p.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &p)
    }

    /// Parse and check TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: ControllerConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.into(),
            message: robochop_shared::toml_text::parse_error(text, &e),
        })?;
        match config.validate(origin) {
            Err(ConfigError::Invalid {
                path,
                field,
                message,
                ..
            }) => Err(ConfigError::Invalid {
                line: robochop_shared::toml_text::line_of(text, &field),
                path,
                field,
                message,
            }),
            other => other.map(|()| config),
        }
    }

    /// Checks every limit against the arm's physical range (see
    /// [`checks`]); run again after a command-line override.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |field: String, message: String| ConfigError::Invalid {
            path: origin.into(),
            line: None,
            field,
            message,
        };
        checks::check(self).map_err(|e| bad(e.field, e.message))?;
        if let Err(e) = self.chop_loop.validate() {
            return Err(bad(
                format!("chop_loop.{}", e.field),
                format!("{} is outside the allowed range: {}", e.value, e.why),
            ));
        }
        if let Err(e) = self.chop_loop_io.validate() {
            return Err(bad(
                format!("chop_loop_io.{}", e.field),
                format!("{} is outside the allowed range: {}", e.value, e.why),
            ));
        }
        Ok(())
    }

    /// The arm model the controller uses: nominal parameters with the
    /// configured blade.
    pub fn model(&self) -> PandaModel {
        PandaModel::with_tool(self.cell.tool())
    }

    /// Null-space posture.
    pub fn posture(&self) -> [f64; 7] {
        self.nullspace_posture_rad.unwrap_or(Q_HOME_RAD)
    }

    /// What skills need.
    pub fn skill_context(&self) -> SkillContext {
        SkillContext {
            board: self.cell.board,
            observe: self.cell.observe,
            config: self.skills,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = ControllerConfig::default();
        let text = toml::to_string(&c).expect("serialises");
        let back = ControllerConfig::from_toml_str(&text, "test").expect("parses");
        assert_eq!(back, c);
    }

    #[test]
    fn bad_files_name_the_problem() {
        let e =
            ControllerConfig::from_toml_str("[control.gains]\ndamping_ratio = -1.0\n", "c.toml")
                .unwrap_err();
        assert!(e.to_string().contains("damping_ratio"), "{e}");
        let e = ControllerConfig::from_toml_str("[control]\nfoo = 1\n", "c.toml").unwrap_err();
        assert!(
            e.to_string().contains("foo") && e.to_string().contains("line"),
            "{e}"
        );
        let e = ControllerConfig::from_toml_str("[skills.press]\nforce_n = 900.0\n", "c.toml")
            .unwrap_err();
        assert!(e.to_string().contains("force_n"), "{e}");
        let e = ControllerConfig::from_toml_str("[chop_loop]\nmax_actions = 0\n", "c.toml")
            .unwrap_err();
        assert!(e.to_string().contains("max_actions"), "{e}");
        let e = ControllerConfig::from_toml_str(
            "[chop_loop_io]\ndetections_timeout_s = -1.0\n",
            "c.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("detections_timeout_s"), "{e}");
        let c = ControllerConfig::from_toml_str(
            "[chop_loop]\nobserve_retries = 20\n[chop_loop_io]\nrequest_frames = false\n",
            "c.toml",
        )
        .expect("parses");
        assert_eq!(c.chop_loop.observe_retries, 20);
        assert!(!c.chop_loop_io.request_frames);
        let e = ControllerConfig::from_toml_str("[backend]\nkind = \"carrier-pigeon\"\n", "c.toml")
            .unwrap_err();
        assert!(
            e.to_string().contains("carrier-pigeon") || e.to_string().contains("variant"),
            "{e}"
        );
    }
}
