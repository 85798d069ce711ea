//! RoboChop vision host: finds the produce on the board in camera frames.
//!
//! - [`runtime`]: finding and loading ONNX Runtime (the official library
//!   from PyPI's `onnxruntime` wheel, opened at run time by `ort`);
//! - [`detector`]: the YOLOv8 detector in Ultralytics' ONNX layout;
//! - [`segmenter`]: SAM's ONNX interface (encoder + decoder, SAM and
//!   EdgeSAM layouts);
//! - [`automatic_masks`]: SAM's automatic mask generator (the paper mode);
//! - [`label_merge`]: RoboChop's label-and-merge of candidate masks;
//! - [`pipeline`]: one frame through detect, segment, merge, geometry;
//! - [`calibration`], [`config`]: the process's TOML configuration;
//! - [`camera_source`]: frames from iceoryx2 or image files;
//! - [`host`]: the process loop; [`scene_detections`]: results as messages;
//! - [`overlay`]: pictures of the results;
//! - [`mask_geometry`]: area, centroid, contour, axes and cut angles of a
//!   binary mask;
//! - [`board_projection`]: pixels to the board frame through the camera
//!   intrinsics, the hand-eye transform and the end-effector pose at capture.

#![warn(missing_docs)]

pub mod automatic_masks;
pub mod board_projection;
pub mod calibration;
pub mod camera_source;
mod checks;
pub mod config;
pub mod detector;
pub mod error;
pub mod host;
pub mod image_file;
pub mod label_merge;
pub mod mask_geometry;
pub mod mask_nms;
pub mod overlay;
pub mod pipeline;
pub mod runtime;
pub mod scene_detections;
pub mod segmenter;

pub use detector::{DetectTimings, Detection, Detector, DetectorConfig};
pub use error::VisionError;
pub use pipeline::{PipelineConfig, SceneResult, SegmentMode, VisionPipeline};
pub use runtime::RuntimeConfig;
pub use segmenter::{Segmenter, SegmenterConfig};
