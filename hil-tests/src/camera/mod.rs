//! The wrist camera: a RealSense D415-like pinhole that renders the board,
//! its walls and the produce from any camera pose, with ground truth.
//!
//! - [`render`]: the analytic ray-casting [`Renderer`] and its inputs and
//!   outputs ([`RenderScene`], [`Variation`], [`RenderOutput`]).
//! - [`distractor`]: fruit that is not ours ([`Distractor`]), drawn but never
//!   an instance.
//! - [`image_io`]: PNG writers for colour, instance masks and depth.
//!
//! The camera's intrinsics, its mount and the observe pose are the work
//! cell's ([`robochop_shared::cell`]): the plant renders the cell the
//! controller and the vision host are configured with.
//!
//! Frames: board frame as in [`robochop_shared::cell::board`]; camera frame
//! OpenCV (x right, y down, z along the optical axis). `board_t_camera` is
//! the camera's pose in the board frame.

pub mod distractor;
pub mod image_io;
mod noise;
mod raycast;
pub mod render;
mod shading;

pub use distractor::{Distractor, DistractorKind};
pub use image_io::{
    CameraError, instance_colour, instance_overlay, save_instance_u16_png, save_rgb_png,
};
pub use render::{
    InstanceStats, RenderOutput, RenderPiece, RenderScene, Renderer, Variation, instance_stats,
};
