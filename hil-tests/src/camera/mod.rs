//! The wrist camera: a RealSense D415-like pinhole that renders the board,
//! its walls and the produce from any camera pose, with ground truth.
//!
//! - [`intrinsics`]: [`CameraIntrinsics`], the hand-eye mount
//!   ([`WristCamera`]) and the overhead observe pose.
//! - [`render`]: the analytic ray-casting [`Renderer`] and its inputs and
//!   outputs ([`RenderScene`], [`Variation`], [`RenderOutput`]).
//! - [`image_io`]: PNG writers for colour, instance masks and depth.
//!
//! Frames: board frame as in [`crate::board_geometry`]; camera frame
//! OpenCV (x right, y down, z along the optical axis). `board_t_camera` is
//! the camera's pose in the board frame.

pub mod image_io;
pub mod intrinsics;
mod noise;
mod raycast;
pub mod render;
mod shading;

pub use image_io::{
    CameraError, instance_colour, instance_overlay, save_instance_u16_png, save_rgb_png,
};
pub use intrinsics::{
    CameraIntrinsics, WristCamera, default_observe_flange_pose_base, project_board_point,
};
pub use render::{
    InstanceStats, RenderOutput, RenderPiece, RenderScene, Renderer, Variation, instance_stats,
};
