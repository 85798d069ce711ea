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
