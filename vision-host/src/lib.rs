//! RoboChop vision host: finds the produce on the board in camera frames.
//!
//! - [`runtime`]: finding and loading ONNX Runtime (the official library
//!   from PyPI's `onnxruntime` wheel, opened at run time by `ort`);
//! - [`detector`]: the YOLOv8 detector in Ultralytics' ONNX layout;
//! - [`mask_geometry`]: area, centroid, contour, axes and cut angles of a
//!   binary mask;
//! - [`board_projection`]: pixels to the board frame through the camera
//!   intrinsics, the hand-eye transform and the end-effector pose at capture.

#![warn(missing_docs)]

pub mod board_projection;
pub mod detector;
pub mod error;
pub mod mask_geometry;
pub mod runtime;

pub use detector::{DetectTimings, Detection, Detector, DetectorConfig};
pub use error::VisionError;
pub use runtime::RuntimeConfig;
