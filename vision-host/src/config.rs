//! The vision-host configuration file (TOML).
//!
//! ```toml
//! [models]
//! detector = "models/detector/yolov8n-food.onnx"
//! encoder = "models/segmenter/encoder.onnx"
//! decoder = "models/segmenter/decoder.onnx"
//!
//! [runtime]
//! intra_threads = 2          # 0: ONNX Runtime's choice
//! # library_path = "/opt/onnxruntime/lib/libonnxruntime.so.1.31.1"
//!
//! [detector]
//! conf_threshold = 0.25
//! iou_threshold = 0.45
//!
//! [pipeline]
//! mode = "fast"              # or "paper"
//!
//! [camera]
//! source = "iceoryx"         # or "files" (path = an image or a folder)
//! ```
//!
//! Every section and field is optional; unknown fields are errors that
//! name the line, so a typo never silently falls back to a default.
//! Relative model paths are resolved against the working directory, then
//! against the repository root found above it (so the binaries work from
//! any folder of a checkout).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::detector::{Detector, DetectorConfig};
use crate::error::VisionError;
use crate::pipeline::{PipelineConfig, VisionPipeline};
use crate::runtime::RuntimeConfig;
use crate::segmenter::{Segmenter, SegmenterConfig};
use robochop_shared::cell::WorkCell;

/// Model files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelPaths {
    /// YOLOv8 detector (Ultralytics ONNX export).
    pub detector: PathBuf,
    /// SAM-interface encoder.
    pub encoder: PathBuf,
    /// SAM- or EdgeSAM-interface decoder.
    pub decoder: PathBuf,
}

impl Default for ModelPaths {
    /// The models the project ships.
    fn default() -> Self {
        Self {
            detector: PathBuf::from("models/detector/yolov8n-food.onnx"),
            encoder: PathBuf::from("models/segmenter/encoder.onnx"),
            decoder: PathBuf::from("models/segmenter/decoder.onnx"),
        }
    }
}

/// ONNX Runtime settings.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeSection {
    /// An explicit `libonnxruntime.so*` (else `ORT_DYLIB_PATH`, then the
    /// Python package).
    pub library_path: Option<PathBuf>,
    /// Intra-op threads per model; 0 lets ONNX Runtime choose.
    pub intra_threads: usize,
}

/// Detector thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorSection {
    /// Class-score threshold.
    pub conf_threshold: f32,
    /// NMS IoU threshold.
    pub iou_threshold: f32,
}

impl Default for DetectorSection {
    fn default() -> Self {
        let d = DetectorConfig::default();
        Self {
            conf_threshold: d.conf_threshold,
            iou_threshold: d.iou_threshold,
        }
    }
}

/// Where frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// Camera frames over iceoryx2 (plant-sim, or a camera driver publishing
    /// the same service).
    #[default]
    Iceoryx,
    /// PNG or JPEG files: one image, or every image of a folder in name order.
    Files,
}

/// Camera source settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSection {
    /// Which source.
    pub source: SourceKind,
    /// `files`: an image or a folder.
    pub path: Option<PathBuf>,
    /// `files`: the end-effector pose the images were taken at, a
    /// column-major 4x4 (image files carry none); required to publish
    /// board-frame detections from files.
    pub o_t_ee_at_capture: Option<[f64; 16]>,
    /// `files`: repeat the images forever.
    pub repeat: bool,
}

impl Default for CameraSection {
    fn default() -> Self {
        Self {
            source: SourceKind::Iceoryx,
            path: None,
            o_t_ee_at_capture: None,
            repeat: false,
        }
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionHostConfig {
    /// Model files.
    pub models: ModelPaths,
    /// ONNX Runtime.
    pub runtime: RuntimeSection,
    /// Detector thresholds.
    pub detector: DetectorSection,
    /// Segmentation mode, generator and merge settings.
    pub pipeline: PipelineConfig,
    /// The work cell (camera, blade, board): from the cell file every
    /// process shares (`--cell`), not from this file.
    #[serde(skip)]
    pub cell: WorkCell,
    /// Frame source.
    pub camera: CameraSection,
}

impl VisionHostConfig {
    /// Parses TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<VisionHostConfig, VisionError> {
        let config: VisionHostConfig = toml::from_str(text)
            .map_err(|e| VisionError::InvalidConfig(format!("{origin}: {e}")))?;
        config
            .validate()
            .map_err(|e| VisionError::InvalidConfig(format!("{origin}: {e}")))?;
        Ok(config)
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<VisionHostConfig, VisionError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            VisionError::InvalidConfig(format!("cannot read {}: {e}", path.display()))
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Checks values a type cannot.
    pub fn validate(&self) -> Result<(), VisionError> {
        self.detector_config().validate()?;
        self.pipeline.validate()?;
        if self.camera.source == SourceKind::Files && self.camera.path.is_none() {
            return Err(VisionError::InvalidConfig(
                "camera.source = \"files\" needs camera.path (an image or a folder)".to_string(),
            ));
        }
        Ok(())
    }

    /// Loads the models this configuration names (relative paths resolved
    /// as [`resolve_path`] does) and builds the pipeline.
    pub fn load_pipeline(&self) -> Result<VisionPipeline, VisionError> {
        let detector =
            Detector::load(resolve_path(&self.models.detector), &self.detector_config())?;
        let segmenter = Segmenter::load(
            resolve_path(&self.models.encoder),
            resolve_path(&self.models.decoder),
            &self.segmenter_config(),
        )?;
        VisionPipeline::new(detector, segmenter, self.pipeline.clone())
    }

    /// The pixel-to-board projector of the configured cell.
    pub fn projector(&self) -> crate::board_projection::BoardProjector {
        crate::calibration::projector(&self.cell)
    }

    /// The runtime settings.
    pub fn runtime_config(&self) -> RuntimeConfig {
        RuntimeConfig {
            library_path: self.runtime.library_path.clone(),
            intra_threads: self.runtime.intra_threads,
        }
    }

    /// The detector settings.
    pub fn detector_config(&self) -> DetectorConfig {
        DetectorConfig {
            runtime: self.runtime_config(),
            conf_threshold: self.detector.conf_threshold,
            iou_threshold: self.detector.iou_threshold,
            ..DetectorConfig::default()
        }
    }

    /// The segmenter settings.
    pub fn segmenter_config(&self) -> SegmenterConfig {
        SegmenterConfig {
            runtime: self.runtime_config(),
        }
    }
}

/// Resolves a relative model path: as given when it exists from the
/// working directory, else against the first folder above the working
/// directory or the executable that holds it; unchanged when found nowhere
/// (the loader then names it in its error).
pub fn resolve_path(path: &Path) -> PathBuf {
    if path.is_absolute() || path.exists() {
        return path.to_path_buf();
    }
    let starts = [
        std::env::current_dir().ok(),
        std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf)),
    ];
    for start in starts.into_iter().flatten() {
        for dir in start.ancestors() {
            let candidate = dir.join(path);
            if candidate.exists() {
                return candidate;
            }
        }
    }
    path.to_path_buf()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_defaults() {
        let c = VisionHostConfig::parse("", "test").expect("parse");
        assert_eq!(c, VisionHostConfig::default());
    }

    #[test]
    fn fields_are_read() {
        let c = VisionHostConfig::parse(
            "[pipeline]\nmode = \"paper\"\n[detector]\nconf_threshold = 0.5\n[runtime]\nintra_threads = 1\n",
            "test",
        )
        .expect("parse");
        assert_eq!(c.pipeline.mode, crate::pipeline::SegmentMode::Paper);
        assert_eq!(c.detector.conf_threshold, 0.5);
        assert_eq!(c.runtime.intra_threads, 1);
    }

    #[test]
    fn typos_and_bad_values_are_errors_naming_the_place() {
        let e = VisionHostConfig::parse("[pipeline]\nmdoe = \"fast\"\n", "vision.toml")
            .expect_err("typo");
        let msg = e.to_string();
        assert!(msg.contains("vision.toml") && msg.contains("mdoe"), "{msg}");
        let e = VisionHostConfig::parse("[detector]\nconf_threshold = 2.0\n", "v.toml")
            .expect_err("range");
        assert!(e.to_string().contains("v.toml"), "{e}");
        let e =
            VisionHostConfig::parse("[camera]\nsource = \"files\"\n", "v.toml").expect_err("path");
        assert!(e.to_string().contains("camera.path"), "{e}");
        let e =
            VisionHostConfig::parse("[pipeline]\nmode = \"slow\"\n", "v.toml").expect_err("mode");
        assert!(e.to_string().contains("slow"), "{e}");
    }
}
