//! The vision-host configuration file (TOML).
//!
//! ```toml
//! [models]
//! detector = "models/detector/yolov8n-food.onnx"
//! encoder = "models/segmenter/encoder.onnx"
//! decoder = "models/segmenter/decoder.onnx"
//!
//! [runtime]
//! intra_threads = 2          # 0: ONNX Runtime's choice; at most the cores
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
//! name the line, so a typo never silently falls back to a default, and
//! every number is checked against its range when the file is loaded
//! (the error names the file, the line, the field, the value and what is
//! allowed), before any model loads.
//! Relative model paths are resolved against the working directory, then
//! against the repository root found above it (so the binaries work from
//! any folder of a checkout).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::board_projection::pose_from_column_major;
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
    /// Intra-op threads per model; 0 lets ONNX Runtime choose. At most the
    /// cores this process may use ([`crate::runtime::available_cores`]).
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
    /// Image files (PNG, JPEG, BMP, WebP, TIFF): one image, or every image of a
    /// folder in name order.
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

impl CameraSection {
    /// Checks the source's settings: `files` needs a path, and a capture
    /// pose, when given, must be a rigid transform.
    pub fn validate(&self) -> Result<(), VisionError> {
        if self.source == SourceKind::Files && self.path.is_none() {
            return Err(VisionError::InvalidConfig(
                "camera.source = \"files\" needs camera.path (an image or a folder)".to_string(),
            ));
        }
        if let Some(pose) = &self.o_t_ee_at_capture {
            pose_from_column_major(pose).map_err(|e| {
                VisionError::InvalidConfig(format!(
                    "camera.o_t_ee_at_capture: {}",
                    e.into_message()
                ))
            })?;
        }
        Ok(())
    }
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
    /// Parses and checks TOML text; `origin` names it in errors, with the
    /// line at fault when there is one.
    pub fn parse(text: &str, origin: &str) -> Result<VisionHostConfig, VisionError> {
        let config: VisionHostConfig =
            toml::from_str(text).map_err(|e| VisionError::ConfigFile {
                path: origin.to_string(),
                line: e
                    .span()
                    .map(|s| robochop_shared::toml_text::line_at(text, s.start)),
                message: e.message().trim().replace('\n', " "),
            })?;
        config.validate().map_err(|e| in_file(e, origin, text))?;
        Ok(config)
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<VisionHostConfig, VisionError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| VisionError::ConfigFile {
            path: origin.clone(),
            line: None,
            message: format!("cannot read it: {e}"),
        })?;
        Self::parse(&text, &origin)
    }

    /// Checks values a type cannot: every number against its range (ONNX
    /// Runtime threads against the machine's cores), and the camera section.
    pub fn validate(&self) -> Result<(), VisionError> {
        self.detector_config().validate()?;
        self.pipeline.validate()?;
        self.camera.validate()
    }

    /// Checks that every model file exists (relative paths resolved as
    /// [`resolve_path`] does), naming the field of the one that does not:
    /// cheap, so a process can refuse a wrong path before it loads ONNX
    /// Runtime or any other model.
    pub fn check_model_files(&self) -> Result<(), VisionError> {
        for (field, path) in [
            ("models.detector", &self.models.detector),
            ("models.encoder", &self.models.encoder),
            ("models.decoder", &self.models.decoder),
        ] {
            let resolved = resolve_path(path);
            if !resolved.is_file() {
                return Err(VisionError::InvalidConfig(format!(
                    "{field}: model file {} does not exist",
                    resolved.display()
                )));
            }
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

/// `error`, found checking the file `origin` holding `text`, as an error
/// naming the file and, for a field written in it, its line.
fn in_file(error: VisionError, origin: &str, text: &str) -> VisionError {
    let line = match &error {
        VisionError::ConfigValue { field, .. } => robochop_shared::toml_text::line_of(text, field),
        _ => None,
    };
    VisionError::ConfigFile {
        path: origin.to_string(),
        line,
        message: error.into_message(),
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

    /// The error text for `text`, which must be refused.
    fn refused(text: &str) -> String {
        VisionHostConfig::parse(text, "v.toml")
            .expect_err("refused")
            .to_string()
    }

    #[test]
    fn thread_counts_above_the_cores_are_refused_naming_the_range() {
        let msg = refused("[runtime]\nintra_threads = 100000\n");
        assert!(
            msg.contains("v.toml, line 2: runtime.intra_threads = 100000 is not allowed"),
            "{msg}"
        );
        let cores = crate::runtime::available_cores();
        assert!(
            msg.contains(&format!("0 (ONNX Runtime's choice) to {cores}")),
            "{msg}"
        );
        let ok = format!("[runtime]\nintra_threads = {cores}\n");
        assert!(VisionHostConfig::parse(&ok, "v.toml").is_ok());
        assert!(VisionHostConfig::parse("[runtime]\nintra_threads = 0\n", "v.toml").is_ok());
    }

    #[test]
    fn every_number_is_checked_naming_field_value_and_range() {
        for (text, expected) in [
            (
                "[detector]\niou_threshold = nan\n",
                "line 2: detector.iou_threshold = NaN is not allowed (allowed: 0 to 1)",
            ),
            (
                "[detector]\nconf_threshold = -0.5\n",
                "detector.conf_threshold = -0.5 is not allowed (allowed: 0 to 1)",
            ),
            (
                "[pipeline]\nduplicate_mask_iou = inf\n",
                "pipeline.duplicate_mask_iou = inf is not allowed",
            ),
            (
                "[pipeline]\nnested_mask_fraction = 0.0\n",
                "pipeline.nested_mask_fraction = 0 is not allowed",
            ),
            (
                "[pipeline]\npoints_per_box = 17\n",
                "pipeline.points_per_box = 17 is not allowed (allowed: 0 to 16)",
            ),
            (
                "[pipeline.merge]\nwhite_border_px = 4000000000\n",
                "line 2: pipeline.merge.white_border_px = 4000000000 is not allowed (allowed: 0 to 256)",
            ),
            (
                "[pipeline.automatic_masks]\npoints_per_side = 0\n",
                "pipeline.automatic_masks.points_per_side = 0 is not allowed (allowed: 1 to 128)",
            ),
            (
                "[pipeline.automatic_masks]\nbox_nms_thresh = 1.5\n",
                "pipeline.automatic_masks.box_nms_thresh = 1.5 is not allowed (allowed: 0 to 1)",
            ),
            (
                "[pipeline.automatic_masks]\nstability_score_offset = -1.0\n",
                "pipeline.automatic_masks.stability_score_offset = -1 is not allowed",
            ),
            (
                "[camera]\no_t_ee_at_capture = [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,2]\n",
                "camera.o_t_ee_at_capture: pose matrix is not homogeneous",
            ),
        ] {
            let msg = refused(text);
            assert!(msg.contains(expected), "{text:?}: {msg}");
            assert!(msg.starts_with("configuration file v.toml"), "{msg}");
            assert!(!msg.contains('\n'), "one line: {msg}");
        }
    }

    #[test]
    fn a_missing_file_is_named_once() {
        let msg = VisionHostConfig::load(Path::new("/no/such/vision.toml"))
            .expect_err("missing")
            .to_string();
        assert!(
            msg.starts_with("configuration file /no/such/vision.toml: cannot read it"),
            "{msg}"
        );
        assert_eq!(msg.matches("vision.toml").count(), 1, "{msg}");
    }

    #[test]
    fn missing_model_files_are_named_by_field() {
        let mut c = VisionHostConfig::default();
        c.models.encoder = PathBuf::from("/no/such/encoder.onnx");
        let msg = c.check_model_files().expect_err("missing").to_string();
        assert!(
            msg.contains("models.encoder: model file /no/such/encoder.onnx"),
            "{msg}"
        );
    }

    #[test]
    fn typos_and_bad_values_are_errors_naming_the_place() {
        let e = VisionHostConfig::parse("[pipeline]\nmdoe = \"fast\"\n", "vision.toml")
            .expect_err("typo");
        let msg = e.to_string();
        assert!(
            msg.contains("vision.toml, line 2") && msg.contains("mdoe"),
            "{msg}"
        );
        assert!(!msg.contains('\n'), "one line: {msg}");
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
