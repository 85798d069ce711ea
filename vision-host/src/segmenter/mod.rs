//! The promptable segmenter behind SAM's ONNX interface.
//!
//! Two models, as segment-anything's export script and samexporter write
//! them (SAM, MobileSAM, and the project's own small model; EfficientSAM's
//! official single-model export is another interface, not read here):
//! - the **encoder**: one input (`input_image` in samexporter, any name
//!   accepted) `[1, 3, S, S]`, the image prepared as in [`preprocess`];
//!   output `image_embeddings` `[1, C, h, w]`;
//! - the **decoder**, in one of two layouts told apart by its input and
//!   output names ([`DecoderLayout`]):
//!   - SAM: inputs `image_embeddings`, `point_coords` `[1, N, 2]` (in the
//!     resized frame), `point_labels` `[1, N]`, `mask_input`,
//!     `has_mask_input`, `orig_im_size`; outputs `masks` (logits at the
//!     original size), `iou_predictions`, `low_res_masks`;
//!   - EdgeSAM: inputs `image_embeddings`, `point_coords`, `point_labels`;
//!     outputs `scores` and low-resolution `masks`, upsampled here as SAM's
//!     postprocessing does ([`postprocess`]).
//!
//! Sizes (S, C, h, w, the mask-input size) are read from the models, never
//! assumed to be SAM's 1024 / 256 / 64.

pub mod postprocess;
pub mod preprocess;

use std::path::{Path, PathBuf};

use image::RgbImage;
use ort::session::Session;
use ort::value::TensorRef;

use crate::error::VisionError;
use crate::mask_geometry::BinaryMask;
use crate::runtime::{self, RuntimeConfig};
use preprocess::SamTransform;

/// Segmenter settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SegmenterConfig {
    /// Where ONNX Runtime is and how many threads each model may use.
    pub runtime: RuntimeConfig,
}

/// Which decoder interface a model has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecoderLayout {
    /// segment-anything's export (also samexporter's for SAM and
    /// MobileSAM): six inputs, masks at the original size.
    Sam,
    /// EdgeSAM's decoder: three inputs, `scores` and low-resolution `masks`.
    EdgeSam,
}

impl DecoderLayout {
    /// Tells the layout from the model's input and output names.
    pub fn detect(inputs: &[String], outputs: &[String]) -> Option<DecoderLayout> {
        let has = |names: &[String], n: &str| names.iter().any(|x| x == n);
        let prompts = has(inputs, "image_embeddings")
            && has(inputs, "point_coords")
            && has(inputs, "point_labels");
        if !prompts {
            return None;
        }
        let sam_inputs = ["mask_input", "has_mask_input", "orig_im_size"]
            .iter()
            .all(|n| has(inputs, n));
        if sam_inputs && has(outputs, "masks") && has(outputs, "iou_predictions") {
            Some(DecoderLayout::Sam)
        } else if inputs.len() == 3 && has(outputs, "scores") && has(outputs, "masks") {
            Some(DecoderLayout::EdgeSam)
        } else {
            None
        }
    }

    /// Lower-case name for logs and reports.
    pub const fn name(self) -> &'static str {
        match self {
            DecoderLayout::Sam => "sam",
            DecoderLayout::EdgeSam => "edgesam",
        }
    }
}

/// What a prompt point means (SAM's `point_labels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointLabel {
    /// Part of the object (1).
    Foreground,
    /// Not part of the object (0).
    Background,
    /// Top-left box corner (2).
    BoxTopLeft,
    /// Bottom-right box corner (3).
    BoxBottomRight,
}

impl PointLabel {
    const fn value(self) -> f32 {
        match self {
            PointLabel::Foreground => 1.0,
            PointLabel::Background => 0.0,
            PointLabel::BoxTopLeft => 2.0,
            PointLabel::BoxBottomRight => 3.0,
        }
    }
}

/// Points and an optional box, in pixels of the embedded image.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Prompt {
    /// Points with their labels.
    pub points: Vec<([f64; 2], PointLabel)>,
}

impl Prompt {
    /// A box prompt `[x0, y0, x1, y1]`.
    pub fn from_box(bbox_px: [f64; 4]) -> Prompt {
        Prompt {
            points: vec![
                ([bbox_px[0], bbox_px[1]], PointLabel::BoxTopLeft),
                ([bbox_px[2], bbox_px[3]], PointLabel::BoxBottomRight),
            ],
        }
    }

    /// A single foreground point.
    pub fn from_point(xy_px: [f64; 2]) -> Prompt {
        Prompt {
            points: vec![(xy_px, PointLabel::Foreground)],
        }
    }

    /// Adds a point.
    pub fn with_point(mut self, xy_px: [f64; 2], label: PointLabel) -> Prompt {
        self.points.push((xy_px, label));
        self
    }

    fn has_box(&self) -> bool {
        self.points
            .iter()
            .any(|(_, l)| matches!(l, PointLabel::BoxTopLeft | PointLabel::BoxBottomRight))
    }
}

/// An encoded image, ready for any number of prompts.
#[derive(Debug, Clone)]
pub struct ImageEmbedding {
    data: Vec<f32>,
    shape: [usize; 4],
    transform: SamTransform,
}

impl ImageEmbedding {
    /// `[1, C, h, w]`.
    pub fn shape(&self) -> [usize; 4] {
        self.shape
    }

    /// The mapping from the embedded image into the encoder frame.
    pub fn transform(&self) -> &SamTransform {
        &self.transform
    }
}

/// One mask the decoder proposed.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskPrediction {
    /// Logits at the embedded image's size, row-major; the mask is `> 0`.
    pub logits: Vec<f32>,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The decoder's own estimate of the mask's IoU.
    pub predicted_iou: f32,
}

impl MaskPrediction {
    /// The mask at logit threshold 0 (SAM's `mask_threshold`).
    pub fn to_mask(&self) -> BinaryMask {
        let data = self.logits.iter().map(|&l| l > 0.0).collect();
        BinaryMask::from_vec(self.width, self.height, data)
            .unwrap_or_else(|| BinaryMask::new(self.width, self.height))
    }

    /// SAM's stability score at threshold 0 and `offset`.
    pub fn stability_score(&self, offset: f32) -> f32 {
        postprocess::stability_score(&self.logits, 0.0, offset)
    }
}

/// Encoder and decoder sessions.
pub struct Segmenter {
    encoder: Session,
    decoder: Session,
    encoder_path: PathBuf,
    decoder_path: PathBuf,
    encoder_input: String,
    encoder_output: String,
    encoder_size: u32,
    layout: DecoderLayout,
    /// `[h, w]` of the SAM decoder's `mask_input`, when fixed in the model.
    mask_input_size: Option<[usize; 2]>,
    input: Vec<f32>,
}

impl std::fmt::Debug for Segmenter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Segmenter")
            .field("encoder", &self.encoder_path)
            .field("decoder", &self.decoder_path)
            .field("encoder_size", &self.encoder_size)
            .field("layout", &self.layout)
            .finish_non_exhaustive()
    }
}

/// A float output of a run by name, with errors naming the model file.
fn output<'a>(
    outputs: &'a ort::session::SessionOutputs<'_>,
    name: &str,
    path: &Path,
) -> Result<(&'a ort::value::Shape, &'a [f32]), VisionError> {
    let err = |message: String| VisionError::Inference {
        path: path.to_path_buf(),
        message,
    };
    outputs
        .get(name)
        .ok_or_else(|| err(format!("no output `{name}`")))?
        .try_extract_tensor::<f32>()
        .map_err(|e| err(format!("output `{name}`: {e}")))
}

fn names(list: impl Iterator<Item = String>) -> Vec<String> {
    list.collect()
}

impl Segmenter {
    /// Loads an encoder and a decoder. Fails with an error naming the file
    /// when one is missing, not an ONNX model, or has neither interface.
    pub fn load(
        encoder_path: impl AsRef<Path>,
        decoder_path: impl AsRef<Path>,
        config: &SegmenterConfig,
    ) -> Result<Segmenter, VisionError> {
        let encoder_path = encoder_path.as_ref().to_path_buf();
        let decoder_path = decoder_path.as_ref().to_path_buf();
        let (encoder, _) = runtime::load_session(&encoder_path, &config.runtime)?;
        let (decoder, _) = runtime::load_session(&decoder_path, &config.runtime)?;
        let enc_invalid = |message: String| VisionError::ModelInvalid {
            path: encoder_path.clone(),
            message,
        };
        let [input] = encoder.inputs() else {
            return Err(enc_invalid(format!(
                "a SAM encoder has one image input, this model has {}",
                encoder.inputs().len()
            )));
        };
        let encoder_input = input.name().to_string();
        let shape: Vec<i64> = input
            .dtype()
            .tensor_shape()
            .map(|s| s.to_vec())
            .ok_or_else(|| enc_invalid(format!("input `{encoder_input}` is not a tensor")))?;
        let encoder_size = match shape.as_slice() {
            [_, 3, h, w] if *h > 0 && h == w => *h as u32,
            _ => {
                return Err(enc_invalid(format!(
                    "input `{encoder_input}` has shape {shape:?}, expected [1, 3, S, S] with a fixed S"
                )));
            }
        };
        let output = encoder
            .outputs()
            .iter()
            .find(|o| o.name() == "image_embeddings")
            .or_else(|| encoder.outputs().first())
            .ok_or_else(|| enc_invalid("the model has no outputs".to_string()))?;
        let encoder_output = output.name().to_string();
        // A detector has the same input as an encoder; its output is 3-D,
        // an embedding 4-D.
        let out_rank = output.dtype().tensor_shape().map_or(0, |s| s.len());
        if out_rank != 4 {
            return Err(enc_invalid(format!(
                "output `{encoder_output}` has {out_rank} dimensions, expected a SAM image \
                 embedding [1, C, H, W]"
            )));
        }

        let inputs = names(decoder.inputs().iter().map(|i| i.name().to_string()));
        let outputs = names(decoder.outputs().iter().map(|o| o.name().to_string()));
        let layout =
            DecoderLayout::detect(&inputs, &outputs).ok_or_else(|| VisionError::ModelInvalid {
                path: decoder_path.clone(),
                message: format!(
                    "not a SAM decoder (inputs {inputs:?}, outputs {outputs:?}); expected SAM's \
                 export (image_embeddings, point_coords, point_labels, mask_input, \
                 has_mask_input, orig_im_size -> masks, iou_predictions, low_res_masks) or \
                 EdgeSAM's (image_embeddings, point_coords, point_labels -> scores, masks)"
                ),
            })?;
        let mask_input_size = decoder
            .inputs()
            .iter()
            .find(|i| i.name() == "mask_input")
            .and_then(|i| i.dtype().tensor_shape().map(|s| s.to_vec()))
            .and_then(|s| match s.as_slice() {
                [_, _, h, w] if *h > 0 && *w > 0 => Some([*h as usize, *w as usize]),
                _ => None,
            });
        Ok(Segmenter {
            encoder,
            decoder,
            encoder_path,
            decoder_path,
            encoder_input,
            encoder_output,
            encoder_size,
            layout,
            mask_input_size,
            input: Vec::new(),
        })
    }

    /// The encoder's square input side S.
    pub fn encoder_size(&self) -> u32 {
        self.encoder_size
    }

    /// The decoder's interface.
    pub fn layout(&self) -> DecoderLayout {
        self.layout
    }

    /// The model files: encoder, decoder.
    pub fn paths(&self) -> (&Path, &Path) {
        (&self.encoder_path, &self.decoder_path)
    }

    /// Runs the encoder on an image.
    pub fn embed(&mut self, image: &RgbImage) -> Result<ImageEmbedding, VisionError> {
        let transform = SamTransform::new(image.width(), image.height(), self.encoder_size)
            .ok_or_else(|| {
                VisionError::InvalidImage(format!(
                    "empty image {}x{}",
                    image.width(),
                    image.height()
                ))
            })?;
        transform.fill_tensor(image, &mut self.input);
        let s = self.encoder_size as usize;
        let err = |message: String| VisionError::Inference {
            path: self.encoder_path.clone(),
            message,
        };
        let tensor = TensorRef::from_array_view(([1usize, 3, s, s], self.input.as_slice()))
            .map_err(|e| err(e.to_string()))?;
        let outputs = self
            .encoder
            .run(ort::inputs![self.encoder_input.as_str() => tensor])
            .map_err(|e| err(e.to_string()))?;
        let value = outputs
            .get(&self.encoder_output)
            .ok_or_else(|| err(format!("no output `{}`", self.encoder_output)))?;
        let (shape, data) = value
            .try_extract_tensor::<f32>()
            .map_err(|e| err(format!("output `{}`: {e}", self.encoder_output)))?;
        let shape = match **shape {
            [1, c, h, w] if c > 0 && h > 0 && w > 0 => [1, c as usize, h as usize, w as usize],
            _ => {
                return Err(err(format!(
                    "embeddings have shape {shape:?}, expected [1, C, h, w]"
                )));
            }
        };
        Ok(ImageEmbedding {
            data: data.to_vec(),
            shape,
            transform,
        })
    }

    /// Decodes one prompt (pixel coordinates of the embedded image) into the
    /// masks the model proposes (one, or several for multi-mask exports).
    pub fn decode(
        &mut self,
        embedding: &ImageEmbedding,
        prompt: &Prompt,
    ) -> Result<Vec<MaskPrediction>, VisionError> {
        if prompt.points.is_empty() {
            return Err(VisionError::InvalidConfig(
                "a prompt needs at least one point or a box".to_string(),
            ));
        }
        let t = embedding.transform;
        let mut coords: Vec<f32> = Vec::with_capacity(2 * (prompt.points.len() + 1));
        let mut labels: Vec<f32> = Vec::with_capacity(prompt.points.len() + 1);
        for (xy, label) in &prompt.points {
            let r = t.to_resized(*xy);
            coords.extend([r[0] as f32, r[1] as f32]);
            labels.push(label.value());
        }
        if !prompt.has_box() {
            // SAM's ONNX usage: without a box, a padding point labelled -1.
            coords.extend([0.0, 0.0]);
            labels.push(-1.0);
        }
        let n = labels.len();
        let err = |message: String| VisionError::Inference {
            path: self.decoder_path.clone(),
            message,
        };
        let emb = TensorRef::from_array_view((embedding.shape, embedding.data.as_slice()))
            .map_err(|e| err(e.to_string()))?;
        let coords_t = TensorRef::from_array_view(([1usize, n, 2], coords.as_slice()))
            .map_err(|e| err(e.to_string()))?;
        let labels_t = TensorRef::from_array_view(([1usize, n], labels.as_slice()))
            .map_err(|e| err(e.to_string()))?;
        let [w, h] = t.original_size;
        match self.layout {
            DecoderLayout::Sam => {
                let [_, _, eh, ew] = embedding.shape;
                let [mh, mw] = self.mask_input_size.unwrap_or([4 * eh, 4 * ew]);
                let mask_input = vec![0.0f32; mh * mw];
                let has_mask = [0.0f32];
                let orig = [h as f32, w as f32];
                let outputs = self
                    .decoder
                    .run(ort::inputs![
                        "image_embeddings" => emb,
                        "point_coords" => coords_t,
                        "point_labels" => labels_t,
                        "mask_input" => TensorRef::from_array_view(([1usize, 1, mh, mw], mask_input.as_slice())).map_err(|e| err(e.to_string()))?,
                        "has_mask_input" => TensorRef::from_array_view(([1usize], has_mask.as_slice())).map_err(|e| err(e.to_string()))?,
                        "orig_im_size" => TensorRef::from_array_view(([2usize], orig.as_slice())).map_err(|e| err(e.to_string()))?,
                    ])
                    .map_err(|e| err(e.to_string()))?;
                let (mshape, masks) = output(&outputs, "masks", &self.decoder_path)?;
                let (_, ious) = output(&outputs, "iou_predictions", &self.decoder_path)?;
                let m = match **mshape {
                    [1, m, mh, mw] if mh == i64::from(h) && mw == i64::from(w) => m as usize,
                    _ => {
                        return Err(err(format!(
                            "masks have shape {mshape:?}, expected [1, M, {h}, {w}]"
                        )));
                    }
                };
                if ious.len() < m {
                    return Err(err(format!("{} IoU predictions for {m} masks", ious.len())));
                }
                let plane = (w * h) as usize;
                Ok((0..m)
                    .map(|k| MaskPrediction {
                        logits: masks[k * plane..(k + 1) * plane].to_vec(),
                        width: w,
                        height: h,
                        predicted_iou: ious[k],
                    })
                    .collect())
            }
            DecoderLayout::EdgeSam => {
                let outputs = self
                    .decoder
                    .run(ort::inputs![
                        "image_embeddings" => emb,
                        "point_coords" => coords_t,
                        "point_labels" => labels_t,
                    ])
                    .map_err(|e| err(e.to_string()))?;
                let (mshape, masks) = output(&outputs, "masks", &self.decoder_path)?;
                let (_, scores) = output(&outputs, "scores", &self.decoder_path)?;
                let (m, lh, lw) = match **mshape {
                    [1, m, lh, lw] if m > 0 && lh > 0 && lw > 0 => {
                        (m as usize, lh as usize, lw as usize)
                    }
                    _ => {
                        return Err(err(format!(
                            "masks have shape {mshape:?}, expected [1, M, h, w]"
                        )));
                    }
                };
                if scores.len() < m {
                    return Err(err(format!("{} scores for {m} masks", scores.len())));
                }
                let plane = lh * lw;
                Ok((0..m)
                    .map(|k| MaskPrediction {
                        logits: postprocess::upsample_to_original(
                            &masks[k * plane..(k + 1) * plane],
                            lw,
                            lh,
                            &t,
                        ),
                        width: w,
                        height: h,
                        predicted_iou: scores[k],
                    })
                    .collect())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn layouts_are_told_apart_by_names() {
        let sam_in = s(&[
            "image_embeddings",
            "point_coords",
            "point_labels",
            "mask_input",
            "has_mask_input",
            "orig_im_size",
        ]);
        let sam_out = s(&["masks", "iou_predictions", "low_res_masks"]);
        assert_eq!(
            DecoderLayout::detect(&sam_in, &sam_out),
            Some(DecoderLayout::Sam)
        );
        let edge_in = s(&["image_embeddings", "point_coords", "point_labels"]);
        assert_eq!(
            DecoderLayout::detect(&edge_in, &s(&["scores", "masks"])),
            Some(DecoderLayout::EdgeSam)
        );
        assert_eq!(DecoderLayout::detect(&edge_in, &sam_out), None);
        assert_eq!(
            DecoderLayout::detect(&s(&["images"]), &s(&["output0"])),
            None
        );
    }

    #[test]
    fn missing_models_are_named() {
        let e = Segmenter::load(
            "/nonexistent/encoder.onnx",
            "/nonexistent/decoder.onnx",
            &SegmenterConfig::default(),
        )
        .expect_err("missing");
        assert!(e.to_string().contains("/nonexistent/encoder.onnx"), "{e}");
    }
}
