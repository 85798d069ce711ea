//! The whole plant in one place: the simulated arm holding the blade, the
//! board world it cuts and pushes in, and the wrist camera that looks at it.
//!
//! Each 1 ms cycle the blade's pose comes from the arm, the board world
//! answers with the force the blade feels, and that force goes back into the
//! arm's dynamics (explicit coupling at the command rate). The same `Plant`
//! runs in-process in lockstep for tests and inside `plant-sim` at wall clock.

use nalgebra::{Isometry3, Vector3};
use robochop_shared::limits::CONTROL_PERIOD_S;
use robochop_shared::messages::{FrameHeader, PixelFormat, RobotState, TorqueCommand};
use serde::{Deserialize, Serialize};

use crate::arm::{ArmConfig, ArmPlant, TcpWrench};
use crate::board_world::{BladeContact, BladeState, BoardWorld, CutEvent, WorldConfig};
use crate::camera::{RenderOutput, RenderScene, Renderer, Variation};
use crate::scene::{SceneError, SceneSpec};
use crate::truth::GroundTruth;
use robochop_shared::cell::WorkCell;

/// Everything that defines a plant apart from the scene on the board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// The simulated arm (how it differs from the nominal model).
    pub arm: ArmConfig,
    /// The work cell: board, walls, camera, observe pose and blade. It comes
    /// from the cell file every process shares (`--cell`), not from the
    /// plant's own file.
    #[serde(skip)]
    pub cell: WorkCell,
    /// Physics of the produce and the failure modes.
    pub world: WorldConfig,
    /// Seed of every random effect (failure modes, lighting, noise).
    pub seed: u64,
}

/// A plant setting out of the range the simulation is meant for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value} is not allowed (allowed: {allowed})")]
pub struct PlantConfigError {
    /// The field, as in the file (`arm.substeps`).
    pub field: String,
    /// Its value.
    pub value: f64,
    /// What is allowed.
    pub allowed: &'static str,
}

impl PlantConfig {
    /// Checks the arm's and the world's numbers: finite and in the range
    /// the simulation is meant for (a NaN gravity or zero substeps used to
    /// run without a word). The failure modes and cutting physics keep
    /// their own types' ranges.
    pub fn validate(&self) -> Result<(), PlantConfigError> {
        let arm = &self.arm;
        let w = &self.world;
        let mut checks: Vec<(String, f64, f64, f64, &'static str)> = vec![
            (
                "arm.unmodelled_tool_mass_kg".into(),
                arm.unmodelled_tool_mass_kg,
                0.0,
                robochop_shared::limits::PAYLOAD_MAX_KG,
                "0 to 3 kg, the Panda's payload",
            ),
            (
                "arm.substeps".into(),
                f64::from(arm.substeps),
                1.0,
                100.0,
                "1 to 100",
            ),
            (
                "arm.wrench_filter_hz".into(),
                arm.wrench_filter_hz,
                1e-3,
                1000.0,
                "above 0, at most 1000 Hz",
            ),
            (
                "arm.missed_commands_limit".into(),
                f64::from(arm.missed_commands_limit),
                1.0,
                1e6,
                "at least 1",
            ),
            (
                "world.friction_mu".into(),
                w.friction_mu,
                0.0,
                2.0,
                "0 to 2",
            ),
            (
                "world.contact_friction".into(),
                w.contact_friction,
                0.0,
                2.0,
                "0 to 2",
            ),
            (
                "world.torsional_radius_fraction".into(),
                w.torsional_radius_fraction,
                0.0,
                1.0,
                "0 to 1",
            ),
            (
                "world.gravity_m_s2".into(),
                w.gravity_m_s2,
                0.1,
                30.0,
                "0.1 to 30 m/s^2",
            ),
        ];
        for i in 0..7 {
            checks.push((
                format!("arm.link_mass_scale[{i}]"),
                arm.link_mass_scale[i],
                0.1,
                10.0,
                "0.1 to 10",
            ));
            checks.push((
                format!("arm.armature_kg_m2[{i}]"),
                arm.armature_kg_m2[i],
                0.0,
                1.0,
                "0 to 1 kg m^2",
            ));
            let (lo, hi) = (
                robochop_shared::limits::Q_MIN_RAD[i],
                robochop_shared::limits::Q_MAX_RAD[i],
            );
            checks.push((
                format!("arm.q_initial_rad[{i}]"),
                arm.q_initial_rad[i],
                lo,
                hi,
                "inside the joint's limits",
            ));
        }
        match checks
            .into_iter()
            .find(|(_, v, lo, hi, _)| !(v.is_finite() && (*lo..=*hi).contains(v)))
        {
            Some((field, value, _, _, allowed)) => Err(PlantConfigError {
                field,
                value,
                allowed,
            }),
            None => Ok(()),
        }
    }
}

/// One camera frame: its header and its pixels (RGB8).
#[derive(Debug, Clone, Copy)]
pub struct CameraFrame<'a> {
    /// The header as it travels over iceoryx2.
    pub header: FrameHeader,
    /// Rendered frame with its ground truth (instance mask, depth).
    pub render: &'a RenderOutput,
}

/// The simulated arm, board and camera.
pub struct Plant {
    config: PlantConfig,
    arm: ArmPlant,
    world: BoardWorld,
    renderer: Renderer,
    last_contact: BladeContact,
    /// Every cut or roll so far, in order.
    events: Vec<CutEvent>,
    /// Sequence number of the last camera frame.
    frame_sequence: u64,
}

impl Plant {
    /// A plant with the arm at its initial pose and `scene` on the board.
    pub fn new(config: PlantConfig, scene: &SceneSpec) -> Result<Plant, SceneError> {
        let world =
            BoardWorld::from_scene(scene, config.cell.board, config.world.clone(), config.seed)?;
        Ok(Plant {
            arm: ArmPlant::new(config.arm.clone(), &config.cell.blade),
            world,
            renderer: Renderer::new(),
            last_contact: BladeContact::default(),
            events: Vec::new(),
            frame_sequence: 0,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The arm.
    pub fn arm(&self) -> &ArmPlant {
        &self.arm
    }

    /// The arm, for test set-up (moving it, recovering errors).
    pub fn arm_mut(&mut self) -> &mut ArmPlant {
        &mut self.arm
    }

    /// The board world.
    pub fn world(&self) -> &BoardWorld {
        &self.world
    }

    /// The board world, for test set-up (adding pieces).
    pub fn world_mut(&mut self) -> &mut BoardWorld {
        &mut self.world
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.arm.time_s()
    }

    /// What the blade felt in the last cycle.
    pub fn last_contact(&self) -> &BladeContact {
        &self.last_contact
    }

    /// Every cut or roll so far.
    pub fn events(&self) -> &[CutEvent] {
        &self.events
    }

    /// The plant's ground truth (for scoring and tests, never for steering).
    pub fn truth(&self) -> GroundTruth {
        self.world.truth()
    }

    /// The robot state message of the current cycle.
    pub fn state(&self) -> RobotState {
        self.arm.state()
    }

    /// The blade as the board world sees it: edge centre, direction and
    /// velocity in the board frame.
    pub fn blade_state(&self) -> BladeState {
        let base_t_board = self.config.cell.board.base_t_board();
        let board_t_base = base_t_board.inverse();
        let o_t_ee = self.arm.o_t_ee();
        let board_t_tcp = board_t_base * o_t_ee;
        let edge = board_t_tcp.translation.vector;
        // The blade's edge runs along the TCP x axis.
        let x_axis = board_t_tcp.rotation * Vector3::x();
        let twist = self.arm.tcp_twist();
        let v_board = board_t_base.rotation * Vector3::new(twist[0], twist[1], twist[2]);
        let blade = self.config.cell.blade;
        BladeState {
            edge_centre_board_m: [edge.x, edge.y, edge.z],
            yaw_rad: x_axis.y.atan2(x_axis.x),
            velocity_board_m_s: [v_board.x, v_board.y, v_board.z],
            length_m: blade.length_m,
            thickness_m: blade.thickness_m,
        }
    }

    /// Advance one 1 ms cycle with `command` (`None`: none arrived).
    pub fn step(&mut self, command: Option<&TorqueCommand>) -> RobotState {
        let blade = self.blade_state();
        let contact = self.world.step(CONTROL_PERIOD_S, Some(&blade));
        let base_r_board = self.config.cell.board.base_t_board().rotation;
        let f = contact.force_on_blade_board_n;
        let wrench = TcpWrench {
            force_n: base_r_board * Vector3::new(f[0], f[1], f[2]),
            moment_nm: Vector3::zeros(),
        };
        self.arm.step(command, &wrench);
        self.events.extend(contact.cuts.iter().copied());
        self.last_contact = contact;
        self.arm.state()
    }

    /// Pose of the flange in the base frame (true kinematics).
    pub fn base_t_flange(&self) -> Isometry3<f64> {
        self.arm.o_t_flange()
    }

    /// The scene as the camera would draw it now.
    pub fn render_scene(&self) -> RenderScene {
        RenderScene::of_world(&self.world)
    }

    /// Everything a renderer needs to take a picture from where the arm is
    /// now (so the picture can be rendered on another thread).
    pub fn frame_request(&mut self) -> FrameRequest {
        let base_t_flange = self.base_t_flange();
        self.frame_sequence += 1;
        let state = self.arm.state();
        let k = self.config.cell.camera.intrinsics;
        let mut header = FrameHeader::new(k.width, k.height, PixelFormat::Rgb8);
        header.capture_time_s = state.time_s;
        header.o_t_ee_at_capture = state.o_t_ee;
        header.sequence = self.frame_sequence;
        FrameRequest {
            scene: self.render_scene(),
            board_t_camera: self
                .config
                .cell
                .camera
                .board_t_camera(&self.config.cell.board, &base_t_flange),
            variation: Variation {
                seed: self.config.seed ^ self.frame_sequence,
                ..Variation::default()
            },
            header,
        }
    }

    /// Take a picture with the wrist camera from where the arm is now.
    pub fn capture(&mut self) -> CameraFrame<'_> {
        let request = self.frame_request();
        let k = self.config.cell.camera.intrinsics;
        let render = self.renderer.render(
            &request.scene,
            &request.board_t_camera,
            &k,
            &request.variation,
        );
        CameraFrame {
            header: request.header,
            render,
        }
    }
}

/// A picture to be taken: the scene, the camera pose and the header.
#[derive(Debug, Clone)]
pub struct FrameRequest {
    /// What is on the board.
    pub scene: RenderScene,
    /// Camera pose in the board frame at capture.
    pub board_t_camera: Isometry3<f64>,
    /// Lighting and noise of this frame.
    pub variation: Variation,
    /// The header the frame will travel with.
    pub header: FrameHeader,
}
