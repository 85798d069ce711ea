//! Helpers shared by the renderer's test binaries (camera, randomisation).

use nalgebra::Isometry3;
use robochop_hil::camera::RenderPiece;
use robochop_hil::produce::{FoodDimensions, fraction_piece};
use robochop_shared::cell::{
    BoardGeometry, PinholeIntrinsics, WristCamera, default_observe_flange_pose_base,
};
use robochop_shared::food::FoodClass;

/// The default board, the camera at the observe pose, and the 640x480 stream.
pub fn observe_camera() -> (BoardGeometry, Isometry3<f64>, PinholeIntrinsics) {
    let geometry = BoardGeometry::default();
    let board_t_camera =
        WristCamera::default().board_t_camera(&geometry, &default_observe_flange_pose_base());
    (geometry, board_t_camera, PinholeIntrinsics::d415_640x480())
}

/// A nominal `food` cut to `fraction` (1, 1/2, 1/4, 1/8), at `pose_board`.
pub fn piece(id: u32, food: FoodClass, fraction: f64, pose_board: [f64; 3]) -> RenderPiece {
    let shape = fraction_piece(food, FoodDimensions::nominal_shape(food), fraction)
        .expect("a supported fraction");
    RenderPiece {
        id,
        shape,
        pose_board,
    }
}
