//! YOLOv8 detector in Ultralytics' ONNX export layout.
//!
//! - [`letterbox`]: resize-and-pad into the model's input, and back;
//! - [`decode`]: the raw `[1, 4 + nc, N]` output to scored boxes;
//! - [`nms`]: per-class non-maximum suppression;
//! - [`names`]: the `names` metadata (a Python dict literal).
//!
//! Any Ultralytics detection export works: the input size comes from the
//! model's input shape (or its `imgsz` metadata when the shape is dynamic),
//! the classes from its `names` metadata, so a user's own fine-tuned model
//! drops in by path.

pub mod decode;
pub mod letterbox;
pub mod names;
pub mod nms;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ort::session::Session;
use ort::value::TensorRef;

use crate::checks;
use crate::error::VisionError;
use crate::runtime::{self, RuntimeConfig};
use decode::OutputLayout;
use letterbox::Letterbox;
use names::ClassNames;
use nms::Candidate;

/// Detector settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    /// Where ONNX Runtime is and how many threads it may use.
    pub runtime: RuntimeConfig,
    /// A box's class score must exceed this (Ultralytics' `conf`, default
    /// 0.25).
    pub conf_threshold: f32,
    /// IoU above which a lower-scored box of the same class is dropped
    /// (default 0.45).
    pub iou_threshold: f32,
    /// Most detections returned per image (default 300).
    pub max_detections: usize,
    /// Most boxes that enter NMS, best first (Ultralytics' `max_nms`,
    /// default 30000).
    pub max_candidates: usize,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            runtime: RuntimeConfig::default(),
            conf_threshold: 0.25,
            iou_threshold: 0.45,
            max_detections: 300,
            max_candidates: 30_000,
        }
    }
}

impl DetectorConfig {
    /// Checks the thresholds and limits (named as in the vision-host TOML's
    /// `[detector]` section) and the runtime settings.
    pub fn validate(&self) -> Result<(), VisionError> {
        self.runtime.validate()?;
        checks::within("detector.conf_threshold", self.conf_threshold, 0.0, 1.0)?;
        checks::within("detector.iou_threshold", self.iou_threshold, 0.0, 1.0)?;
        checks::within(
            "detector.max_detections",
            self.max_detections,
            1,
            usize::MAX,
        )?;
        checks::within(
            "detector.max_candidates",
            self.max_candidates,
            1,
            usize::MAX,
        )
    }
}

/// One detected object.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Class id in the model.
    pub class_id: u32,
    /// Class name from the model's metadata (`class{id}` if it names none).
    pub class_name: String,
    /// Class score in [0, 1].
    pub confidence: f32,
    /// Box in source-image pixels `[x0, y0, x1, y1]`, clipped to the image.
    pub bbox_px: [f32; 4],
}

/// Time spent in each stage of one [`Detector::detect`] call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DetectTimings {
    /// Letterbox and tensor fill.
    pub preprocess: Duration,
    /// ONNX Runtime.
    pub inference: Duration,
    /// Decode and NMS.
    pub postprocess: Duration,
    /// All of it.
    pub total: Duration,
}

/// A loaded YOLOv8 detection model. `detect` takes `&mut self` because an
/// ONNX Runtime session runs one inference at a time; use one detector per
/// thread.
pub struct Detector {
    session: Session,
    path: PathBuf,
    library: PathBuf,
    input_name: String,
    output_name: String,
    /// Model input (width, height).
    input_size: [u32; 2],
    names: ClassNames,
    config: DetectorConfig,
    /// Reused input tensor storage (3 x H x W).
    input: Vec<f32>,
    last_timings: DetectTimings,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("path", &self.path)
            .field("input_size", &self.input_size)
            .field("names", &self.names)
            .finish_non_exhaustive()
    }
}

impl Detector {
    /// Loads a detection model. Fails with an error naming the file when it
    /// is missing, is not an ONNX model, or does not look like a YOLOv8
    /// detection export (one `[1, 3, H, W]` float input, a `[1, 4+nc, N]`
    /// output).
    pub fn load(path: impl AsRef<Path>, config: &DetectorConfig) -> Result<Detector, VisionError> {
        let path = path.as_ref().to_path_buf();
        config.validate()?;
        let (session, library) = runtime::load_session(&path, &config.runtime)?;
        let invalid = |message: String| VisionError::ModelInvalid {
            path: path.clone(),
            message,
        };

        let [input] = session.inputs() else {
            return Err(invalid(format!(
                "expected one input (Ultralytics `images`), found {}",
                session.inputs().len()
            )));
        };
        let input_name = input.name().to_string();
        let shape: Vec<i64> = input
            .dtype()
            .tensor_shape()
            .map(|s| s.to_vec())
            .ok_or_else(|| invalid(format!("input `{input_name}` is not a tensor")))?;
        if shape.len() != 4 || !(shape[1] == 3 || shape[1] < 0) {
            return Err(invalid(format!(
                "input `{input_name}` has shape {shape:?}, expected [1, 3, H, W]"
            )));
        }
        let output = session
            .outputs()
            .iter()
            .find(|o| o.name() == "output0")
            .or_else(|| session.outputs().first())
            .ok_or_else(|| invalid("the model has no outputs".to_string()))?;
        let output_name = output.name().to_string();
        // Checked here, not at the first frame: a SAM encoder has the same
        // input as a detector, and only its output tells them apart.
        let out_shape: Vec<i64> = output
            .dtype()
            .tensor_shape()
            .map(|s| s.to_vec())
            .unwrap_or_default();
        if !matches!(out_shape.as_slice(), [_, c, _] if *c < 0 || *c >= 5) {
            return Err(invalid(format!(
                "output `{output_name}` has shape {out_shape:?}, expected [1, 4 + classes, N] \
                 (an Ultralytics YOLOv8 detection export)"
            )));
        }

        let (names_text, imgsz_text) = {
            let meta = session
                .metadata()
                .map_err(|e| invalid(format!("cannot read metadata: {e}")))?;
            (meta.custom("names"), meta.custom("imgsz"))
        };
        let input_size = match (shape[3], shape[2]) {
            (w, h) if w > 0 && h > 0 => [w as u32, h as u32],
            _ => imgsz_text.as_deref().and_then(parse_imgsz).ok_or_else(|| {
                invalid(format!(
                    "input `{input_name}` has dynamic size {shape:?} and no `imgsz` metadata"
                ))
            })?,
        };
        let names = match names_text {
            Some(t) => {
                ClassNames::parse(&t).map_err(|e| invalid(format!("`names` metadata: {e}")))?
            }
            None => ClassNames::default(),
        };
        let plane = input_size[0] as usize * input_size[1] as usize;
        Ok(Detector {
            session,
            path,
            library,
            input_name,
            output_name,
            input_size,
            names,
            config: config.clone(),
            input: vec![0.0; 3 * plane],
            last_timings: DetectTimings::default(),
        })
    }

    /// The model file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The ONNX Runtime library in use.
    pub fn library_path(&self) -> &Path {
        &self.library
    }

    /// Model input size (width, height), pixels.
    pub fn input_size(&self) -> [u32; 2] {
        self.input_size
    }

    /// The model's class names.
    pub fn class_names(&self) -> &ClassNames {
        &self.names
    }

    /// The settings in use.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// Changes the confidence and IoU thresholds (checked).
    pub fn set_thresholds(&mut self, conf: f32, iou: f32) -> Result<(), VisionError> {
        let mut c = self.config.clone();
        c.conf_threshold = conf;
        c.iou_threshold = iou;
        c.validate()?;
        self.config = c;
        Ok(())
    }

    /// Stage timings of the last [`detect`](Self::detect) call.
    pub fn last_timings(&self) -> DetectTimings {
        self.last_timings
    }

    /// Detects objects in an RGB image.
    pub fn detect(&mut self, image: &image::RgbImage) -> Result<Vec<Detection>, VisionError> {
        let (w, h) = image.dimensions();
        self.detect_rgb(image.as_raw(), w, h)
    }

    /// Detects objects in packed 8-bit RGB pixels, `width * 3` bytes a row.
    pub fn detect_rgb(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
    ) -> Result<Vec<Detection>, VisionError> {
        self.detect_rgb_strided(rgb, width, height, width as usize * 3)
    }

    /// Detects objects in 8-bit RGB pixels whose rows are `stride` bytes
    /// apart (a camera frame's layout).
    pub fn detect_rgb_strided(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
        stride: usize,
    ) -> Result<Vec<Detection>, VisionError> {
        let t0 = Instant::now();
        if width == 0 || height == 0 {
            return Err(VisionError::InvalidImage(format!(
                "empty image {width}x{height}"
            )));
        }
        let needed = stride
            .checked_mul(height as usize - 1)
            .and_then(|v| v.checked_add(width as usize * 3));
        if stride < width as usize * 3 || needed.is_none_or(|n| rgb.len() < n) {
            return Err(VisionError::InvalidImage(format!(
                "{} bytes cannot hold {width}x{height} RGB with stride {stride}",
                rgb.len()
            )));
        }
        let [iw, ih] = self.input_size;
        let lb = Letterbox::new(width, height, iw, ih).ok_or_else(|| {
            VisionError::InvalidImage(format!("cannot letterbox {width}x{height}"))
        })?;
        if !lb.fill_tensor(rgb, stride, &mut self.input) {
            return Err(VisionError::InvalidImage(format!(
                "{} bytes cannot hold {width}x{height} RGB with stride {stride}",
                rgb.len()
            )));
        }
        let t1 = Instant::now();

        let inference_err = |message: String| VisionError::Inference {
            path: self.path.clone(),
            message,
        };
        let tensor = TensorRef::from_array_view((
            [1usize, 3, ih as usize, iw as usize],
            self.input.as_slice(),
        ))
        .map_err(|e| inference_err(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => tensor])
            .map_err(|e| inference_err(e.to_string()))?;
        let t2 = Instant::now();
        let value = outputs
            .get(&self.output_name)
            .ok_or_else(|| inference_err(format!("no output `{}`", self.output_name)))?;
        let (shape, data) = value
            .try_extract_tensor::<f32>()
            .map_err(|e| inference_err(format!("output `{}`: {e}", self.output_name)))?;
        let expected = (!self.names.is_empty()).then(|| self.names.len());
        let layout = OutputLayout::from_shape(shape, expected).ok_or_else(|| {
            inference_err(format!(
                "output `{}` has shape {shape:?}, expected [1, 4 + nc, N]",
                self.output_name
            ))
        })?;
        let candidates = decode::decode(
            data,
            &layout,
            &lb,
            self.config.conf_threshold,
            self.config.max_candidates,
        );
        drop(outputs);
        let kept = nms::nms_per_class(
            candidates,
            self.config.iou_threshold,
            self.config.max_detections,
        );
        let detections = kept
            .into_iter()
            .map(|c: Candidate| Detection {
                class_id: c.class_id,
                class_name: self.names.name_or_id(c.class_id),
                confidence: c.score,
                bbox_px: decode::clip_to_image(c.bbox, width, height),
            })
            .collect();
        let t3 = Instant::now();
        self.last_timings = DetectTimings {
            preprocess: t1 - t0,
            inference: t2 - t1,
            postprocess: t3 - t2,
            total: t3 - t0,
        };
        Ok(detections)
    }
}

/// Ultralytics' `imgsz` metadata: `[H, W]` or a single size.
fn parse_imgsz(text: &str) -> Option<[u32; 2]> {
    let nums: Vec<u32> = text
        .trim_matches(|c: char| c == '[' || c == ']' || c == '(' || c == ')' || c.is_whitespace())
        .split(',')
        .map(|s| s.trim().parse().ok())
        .collect::<Option<Vec<u32>>>()?;
    match nums.as_slice() {
        [s] if *s > 0 => Some([*s, *s]),
        [h, w] if *h > 0 && *w > 0 => Some([*w, *h]),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imgsz_metadata() {
        assert_eq!(parse_imgsz("[416, 416]"), Some([416, 416]));
        assert_eq!(parse_imgsz("[480, 640]"), Some([640, 480]));
        assert_eq!(parse_imgsz("320"), Some([320, 320]));
        assert_eq!(parse_imgsz("[0, 1]"), None);
        assert_eq!(parse_imgsz("abc"), None);
    }

    #[test]
    fn config_checks() {
        assert!(DetectorConfig::default().validate().is_ok());
        let bad = DetectorConfig {
            conf_threshold: 1.5,
            ..DetectorConfig::default()
        };
        assert!(bad.validate().is_err());
        let bad = DetectorConfig {
            max_detections: 0,
            ..DetectorConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn missing_model_is_named() {
        let e = Detector::load("/nonexistent/model.onnx", &DetectorConfig::default())
            .expect_err("missing");
        assert!(e.to_string().contains("/nonexistent/model.onnx"), "{e}");
    }
}
