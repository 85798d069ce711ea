//! What vision needs to put pixels on the board, taken from the work cell
//! (`robochop_shared::cell`): the camera's intrinsics and hand-eye mount,
//! the tool transform of the frame header's pose (the blade's TCP) and the
//! board's placement and extent. A real cell writes its own in its `cell.toml`.

use robochop_shared::cell::WorkCell;

use crate::board_projection::BoardProjector;

/// The pixel-to-board projector of `cell`.
pub fn projector(cell: &WorkCell) -> BoardProjector {
    BoardProjector::new(
        cell.camera.intrinsics,
        BoardProjector::ee_t_camera_from_flange(
            &cell.tool().flange_t_tcp,
            &cell.camera.flange_t_camera(),
        ),
        cell.board.base_t_board(),
        cell.board.half_extents_m(),
    )
}
