//! A scene file rendered from the observe pose with its ground truth and the
//! frame header the plant would publish: what vision tests, benchmarks and
//! accuracy reports feed the pipeline without running the arm.

use robochop_shared::food::FoodClass;
use robochop_shared::messages::{FrameHeader, PixelFormat};
use robochop_shared::model::{BladeDimensions, Tool};

use crate::camera::{RenderOutput, RenderPiece, RenderScene, Renderer, Variation};
use crate::scene::{SceneError, SceneSpec};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::{WristCamera, default_observe_flange_pose_base};

/// A rendered observation.
#[derive(Debug, Clone)]
pub struct ObservationFrame {
    /// Colour, instance ids (`k + 1` = `spec.objects[k]`), depth, classes.
    pub output: RenderOutput,
    /// The header: size, RGB8, the TCP pose at capture, the sequence.
    pub header: FrameHeader,
    /// Food of each instance, in scene order.
    pub foods: Vec<FoodClass>,
    /// Fraction of a whole of each instance (1 = whole), in scene order.
    pub fractions: Vec<f64>,
}

/// Renders `spec` from the default observe pose with the default camera,
/// board and blade, under `variation`.
pub fn render_observation(
    spec: &SceneSpec,
    variation: &Variation,
    sequence: u64,
    renderer: &mut Renderer,
) -> Result<ObservationFrame, SceneError> {
    let geometry = BoardGeometry::default();
    let camera = WristCamera::default();
    let base_t_flange = default_observe_flange_pose_base();
    let tool = Tool::blade(&BladeDimensions::default());
    let mut pieces = Vec::with_capacity(spec.objects.len());
    for (i, o) in spec.objects.iter().enumerate() {
        let shape = o.piece_shape()?;
        let pose_board = o.pose_board(&shape);
        pieces.push(RenderPiece {
            id: i as u32 + 1,
            shape,
            pose_board,
        });
    }
    let scene = RenderScene {
        geometry,
        pieces,
        others: Vec::new(),
    };
    let k = camera.intrinsics;
    let board_t_camera = camera.board_t_camera(&geometry, &base_t_flange);
    let output = renderer
        .render(&scene, &board_t_camera, &k, variation)
        .clone();
    let mut header = FrameHeader::new(k.width, k.height, PixelFormat::Rgb8);
    let o_t_ee = base_t_flange * tool.flange_t_tcp;
    header
        .o_t_ee_at_capture
        .copy_from_slice(o_t_ee.to_homogeneous().as_slice());
    header.sequence = sequence;
    Ok(ObservationFrame {
        output,
        header,
        foods: spec.objects.iter().map(|o| o.food).collect(),
        fractions: spec.objects.iter().map(|o| o.fraction).collect(),
    })
}
