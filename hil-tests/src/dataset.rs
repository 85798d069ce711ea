//! Synthetic training data for the detector: rendered boards in YOLO format,
//! with instance masks, and the augmentations the RoboChop paper used
//! (Roboflow: horizontal/vertical flips, saturation +-25 %, blur up to
//! 2.5 px, noise on up to 5 % of pixels).
//!
//! Layout under the output folder:
//! ```text
//! data.yaml                      ultralytics data file (path, train, val, names)
//! images/{train,val}/NNNNNN.png  colour frames
//! labels/{train,val}/NNNNNN.txt  one `class cx cy w h` line per visible piece, normalised
//! masks/{train,val}/NNNNNN.png   16-bit instance ids (0 = background), flipped like the image
//! masks/{train,val}/NNNNNN.txt   one `instance_id class_id area_px` line per visible piece
//! ```
//! The label lines and the mask lines list the same pieces in the same
//! order. [`Randomisation`] (off by default) adds what the plant's own look
//! lacks for a detector meant for real cameras: other boards and benches,
//! harsher light, a wandering camera, JPEG artefacts and unlabelled fruit
//! that is not ours. Scenes come from the caller (the scene generator lives elsewhere),
//! so this module only renders, augments and writes.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use crate::camera::{
    CameraError, Distractor, RenderPiece, RenderScene, Renderer, Variation, instance_stats,
    save_instance_u16_png, save_rgb_png,
};
use robochop_shared::cell::BoardGeometry;
use robochop_shared::cell::{WristCamera, default_observe_flange_pose_base};

/// The paper's augmentations, each drawn per image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentOptions {
    /// Probability of a left-right flip.
    pub flip_horizontal_prob: f64,
    /// Probability of an up-down flip.
    pub flip_vertical_prob: f64,
    /// Largest relative saturation change (0.25 = +-25 %).
    pub saturation_max: f64,
    /// Largest Gaussian blur, standard deviation in pixels.
    pub blur_max_sigma_px: f64,
    /// Largest fraction of pixels replaced by random colours.
    pub noise_max_fraction: f64,
}

impl Default for AugmentOptions {
    /// The paper's settings.
    fn default() -> Self {
        Self {
            flip_horizontal_prob: 0.5,
            flip_vertical_prob: 0.5,
            saturation_max: 0.25,
            blur_max_sigma_px: 2.5,
            noise_max_fraction: 0.05,
        }
    }
}

impl AugmentOptions {
    /// No augmentation at all.
    pub fn none() -> Self {
        Self {
            flip_horizontal_prob: 0.0,
            flip_vertical_prob: 0.0,
            saturation_max: 0.0,
            blur_max_sigma_px: 0.0,
            noise_max_fraction: 0.0,
        }
    }
}

/// Domain randomisation: what a data set varies beyond the plant's own
/// look, so that a detector trained on it meets real boards, benches,
/// light and cameras less surprised. Drawn from a stream of its own, so a
/// data set without it is the same image for image whatever it holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomisation {
    /// Each image's look from [`Variation::randomised`] (boards of other
    /// woods and plastic, benches from white to black, harsher light, white
    /// balance, more sensor noise) instead of [`Variation::random`].
    pub look: bool,
    /// Up to this many fruit that are not ours on the board
    /// ([`Distractor`]), never labelled.
    pub max_distractors: usize,
    /// Least gap between a distractor and anything else on the board, metres.
    pub distractor_gap_m: f64,
    /// Probability that an image goes through JPEG compression (a phone's
    /// or a webcam's blocks and ringing), after the other augmentations.
    pub jpeg_prob: f64,
    /// Range of the JPEG quality, 1-100.
    pub jpeg_quality: (u8, u8),
}

impl Default for Randomisation {
    /// None: the plant's look only.
    fn default() -> Self {
        Self {
            look: false,
            max_distractors: 0,
            distractor_gap_m: 0.01,
            jpeg_prob: 0.0,
            jpeg_quality: (30, 95),
        }
    }
}

impl Randomisation {
    /// Everything on: randomised looks, up to three distractors, JPEG on
    /// half the images at quality 30-95.
    pub fn full() -> Self {
        Self {
            look: true,
            max_distractors: 3,
            jpeg_prob: 0.5,
            ..Self::default()
        }
    }
}

/// How to render and split the data set.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetOptions {
    /// The camera and its mount.
    pub camera: WristCamera,
    /// Where the flange is when the pictures are taken (robot base frame).
    pub observe_flange_pose_base: Isometry3<f64>,
    /// The board.
    pub geometry: BoardGeometry,
    /// Fraction of images that go to the validation split.
    pub val_fraction: f64,
    /// Largest flange-pose translation jitter per axis, metres.
    pub jitter_translation_m: f64,
    /// Largest flange-pose rotation jitter, radians.
    pub jitter_rotation_rad: f64,
    /// Pieces showing fewer pixels get no label (a sliver at an image edge
    /// or behind a neighbour is not a detection target).
    pub min_visible_px: u32,
    /// Augmentations.
    pub augment: AugmentOptions,
    /// Domain randomisation (none by default).
    pub randomisation: Randomisation,
}

impl Default for DatasetOptions {
    /// D415 640x480 at the default observe pose, 20 % validation, 3 mm and
    /// 1 deg jitter, 30 px minimum, the paper's augmentations.
    fn default() -> Self {
        Self {
            camera: WristCamera::default(),
            observe_flange_pose_base: default_observe_flange_pose_base(),
            geometry: BoardGeometry::default(),
            val_fraction: 0.2,
            jitter_translation_m: 0.003,
            jitter_rotation_rad: 1f64.to_radians(),
            min_visible_px: 30,
            augment: AugmentOptions::default(),
            randomisation: Randomisation::default(),
        }
    }
}

impl DatasetOptions {
    /// The defaults with full domain randomisation ([`Randomisation::full`])
    /// and a camera that wanders: 3 cm per axis (its height too) and up to
    /// 6 degrees of tilt about the observe pose.
    pub fn randomised() -> Self {
        Self {
            jitter_translation_m: 0.03,
            jitter_rotation_rad: 6f64.to_radians(),
            randomisation: Randomisation::full(),
            ..Self::default()
        }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DatasetSummary {
    /// The output folder.
    pub out_dir: PathBuf,
    /// Images in the training split.
    pub train_images: usize,
    /// Images in the validation split.
    pub val_images: usize,
    /// Labelled boxes per class id.
    pub boxes_per_class: [usize; 3],
    /// Distractors drawn (fruit that is not ours, never labelled).
    pub distractors: usize,
}

/// What can go wrong writing a data set.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// Options that cannot make a data set.
    #[error("invalid data-set options: {0}")]
    InvalidOptions(String),
    /// A file or folder could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An image could not be written.
    #[error(transparent)]
    Image(#[from] CameraError),
    /// The JPEG round trip of the randomisation failed.
    #[error("JPEG compression: {0}")]
    Jpeg(String),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Seed of image `index` of a data set: independent per image, so any one
/// image can be remade without the ones before it.
pub fn image_seed(seed: u64, index: usize) -> u64 {
    // splitmix64 of the pair.
    let mut z = seed
        ^ (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// True when image `index` of `count` goes to the validation split: spread
/// evenly, so a short run still gets both splits.
pub fn is_val(index: usize, val_fraction: f64) -> bool {
    let f = val_fraction.clamp(0.0, 1.0);
    ((index + 1) as f64 * f).floor() > (index as f64 * f).floor()
}

/// Renders `count` images and writes them as a YOLO data set under
/// `out_dir` (see the module docs for the layout).
///
/// `scene_for(index, image_seed)` gives the pieces of image `index`
/// (`image_seed` is [`image_seed`]`(seed, index)`, for the caller's scene
/// generator). `progress(done, count)` is called after each image. Returns
/// what was written.
pub fn write_dataset<S, P>(
    out_dir: &Path,
    count: usize,
    seed: u64,
    options: &DatasetOptions,
    mut scene_for: S,
    mut progress: P,
) -> Result<DatasetSummary, DatasetError>
where
    S: FnMut(usize, u64) -> Vec<RenderPiece>,
    P: FnMut(usize, usize),
{
    validate(options)?;
    let abs = create_layout(out_dir, seed)?;
    let mut renderer = Renderer::new();
    let mut summary = DatasetSummary {
        out_dir: abs,
        train_images: 0,
        val_images: 0,
        boxes_per_class: [0; FoodClass::ALL.len()],
        distractors: 0,
    };
    for index in 0..count {
        let iseed = image_seed(seed, index);
        let mut rng = ChaCha8Rng::seed_from_u64(iseed);
        let mut dr_rng = ChaCha8Rng::seed_from_u64(iseed ^ RANDOMISATION_STREAM);
        let dr = &options.randomisation;
        let pieces = scene_for(index, iseed);
        let others = if dr.max_distractors > 0 {
            let (max, gap) = (dr.max_distractors, dr.distractor_gap_m);
            Distractor::scatter(&mut dr_rng, &options.geometry, &pieces, max, gap)
        } else {
            Vec::new()
        };
        summary.distractors += others.len();
        let scene = RenderScene {
            geometry: options.geometry,
            pieces,
            others,
        };
        let mut image = render_image(&mut renderer, &scene, options, &mut rng);
        image.augment(&options.augment, &mut rng);
        image.compress(dr, &mut dr_rng)?;
        let split = if is_val(index, options.val_fraction) {
            "val"
        } else {
            "train"
        };
        let labels = image.labels(options.min_visible_px, &mut summary.boxes_per_class);
        image.write(out_dir, split, &format!("{index:06}"), &labels)?;
        if split == "val" {
            summary.val_images += 1;
        } else {
            summary.train_images += 1;
        }
        progress(index + 1, count);
    }
    Ok(summary)
}

/// Options that cannot make a data set are an error before anything is written.
fn validate(options: &DatasetOptions) -> Result<(), DatasetError> {
    if !(0.0..=1.0).contains(&options.val_fraction) {
        return Err(DatasetError::InvalidOptions(format!(
            "val_fraction {} is not in [0, 1]",
            options.val_fraction
        )));
    }
    let r = &options.randomisation;
    let (q0, q1) = r.jpeg_quality;
    if !(0.0..=1.0).contains(&r.jpeg_prob)
        || q0 == 0
        || q1 > 100
        || q0 > q1
        || !(0.0..=0.5).contains(&r.distractor_gap_m)
    {
        return Err(DatasetError::InvalidOptions(format!(
            "randomisation out of range (jpeg_prob 0-1, jpeg_quality 1-100 low to high, distractor_gap_m 0-0.5): {r:?}"
        )));
    }
    let a = &options.augment;
    if !(0.0..=1.0).contains(&a.flip_horizontal_prob)
        || !(0.0..=1.0).contains(&a.flip_vertical_prob)
        || !(0.0..1.0).contains(&a.saturation_max)
        || !(0.0..=1.0).contains(&a.noise_max_fraction)
        || !(0.0..=20.0).contains(&a.blur_max_sigma_px)
    {
        return Err(DatasetError::InvalidOptions(format!(
            "augmentation out of range: {a:?}"
        )));
    }
    Ok(())
}

/// Makes the split folders and writes `data.yaml`; returns the absolute
/// output folder.
fn create_layout(out_dir: &Path, seed: u64) -> Result<PathBuf, DatasetError> {
    for split in ["train", "val"] {
        for kind in ["images", "labels", "masks"] {
            let dir = out_dir.join(kind).join(split);
            fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        }
    }
    let abs = fs::canonicalize(out_dir).map_err(io_err(out_dir))?;
    let mut yaml = String::new();
    // `path` absolute: ultralytics resolves a relative one against its own
    // datasets folder, not against this file.
    let _ = writeln!(
        yaml,
        "# RoboChop synthetic detection data set (robochop-hil dataset.rs), seed {seed}"
    );
    let _ = writeln!(yaml, "path: {}", abs.display());
    let _ = writeln!(yaml, "train: images/train");
    let _ = writeln!(yaml, "val: images/val");
    let _ = writeln!(yaml, "nc: {}", FoodClass::ALL.len());
    let names: Vec<String> = FoodClass::ALL
        .iter()
        .map(|c| format!("{}: {}", c.id(), c.name()))
        .collect();
    let _ = writeln!(yaml, "names: {{{}}}", names.join(", "));
    let yaml_path = out_dir.join("data.yaml");
    fs::write(&yaml_path, yaml).map_err(io_err(&yaml_path))?;
    Ok(abs)
}

/// One image of the data set on its way to the files.
struct Image {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
    instance: Vec<u16>,
    classes: Vec<FoodClass>,
}

/// Label and mask lines of an image, the same pieces in the same order.
struct Labels {
    /// `class cx cy w h` per visible piece.
    boxes: String,
    /// `instance_id class_id area_px` per visible piece.
    masks: String,
}

/// Seed offset of the domain randomisation's own stream.
const RANDOMISATION_STREAM: u64 = 0x6472_5f73_7472_6561;

/// Renders `scene` from the observe pose with a jitter and a lighting drawn
/// from `rng` (in that order).
fn render_image(
    renderer: &mut Renderer,
    scene: &RenderScene,
    options: &DatasetOptions,
    rng: &mut ChaCha8Rng,
) -> Image {
    let k = options.camera.intrinsics;
    let base_t_flange = options.observe_flange_pose_base * random_jitter(rng, options);
    let board_t_camera = options
        .camera
        .board_t_camera(&options.geometry, &base_t_flange);
    let look_seed = rng.random();
    let variation = if options.randomisation.look {
        Variation::randomised(look_seed)
    } else {
        Variation::random(look_seed)
    };
    let frame = renderer.render(scene, &board_t_camera, &k, &variation);
    Image {
        width: k.width,
        height: k.height,
        rgb: frame.rgb.clone(),
        instance: frame.instance.clone(),
        classes: frame.classes.clone(),
    }
}

impl Image {
    /// Applies the augmentations, drawn from `rng`. Every augmentation's
    /// numbers are drawn whatever the options, so that changing one option
    /// leaves the others' draws (and the scene) alone.
    fn augment(&mut self, a: &AugmentOptions, rng: &mut ChaCha8Rng) {
        let (w, h) = (self.width as usize, self.height as usize);
        let (rgb, instance) = (&mut self.rgb, &mut self.instance);
        let (flip_h, flip_v) = (rng.random::<f64>(), rng.random::<f64>());
        let (sat, blur, noise) = (
            rng.random_range(-1.0..=1.0),
            rng.random::<f64>(),
            rng.random::<f64>(),
        );
        if flip_h < a.flip_horizontal_prob {
            flip_horizontal(rgb, 3, w, h);
            flip_horizontal(instance, 1, w, h);
        }
        if flip_v < a.flip_vertical_prob {
            flip_vertical(rgb, 3, w, h);
            flip_vertical(instance, 1, w, h);
        }
        if a.saturation_max > 0.0 {
            adjust_saturation(rgb, 1.0 + sat * a.saturation_max);
        }
        if a.blur_max_sigma_px > 0.0 {
            gaussian_blur(rgb, w, h, blur * a.blur_max_sigma_px);
        }
        if a.noise_max_fraction > 0.0 {
            salt_noise(rgb, noise * a.noise_max_fraction, rng);
        }
    }

    /// Puts the image through JPEG compression with the randomisation's
    /// probability and quality (drawn from `rng` whatever the options).
    fn compress(&mut self, dr: &Randomisation, rng: &mut ChaCha8Rng) -> Result<(), DatasetError> {
        let (roll, q) = (rng.random::<f64>(), rng.random::<f64>());
        if roll >= dr.jpeg_prob {
            return Ok(());
        }
        let (q0, q1) = dr.jpeg_quality;
        let quality = (q0 as f64 + q * (q1 - q0) as f64).round() as u8;
        self.rgb = jpeg_round_trip(&self.rgb, self.width, self.height, quality)?;
        Ok(())
    }

    /// The label and mask lines of every piece showing at least
    /// `min_visible_px`, counted into `boxes_per_class`.
    fn labels(&self, min_visible_px: u32, boxes_per_class: &mut [usize]) -> Labels {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut labels = String::new();
        let mut mask_lines = String::new();
        for s in instance_stats(&self.instance, self.width, self.height, self.classes.len()) {
            if s.area_px < min_visible_px {
                continue;
            }
            let class = self.classes[s.index];
            let [u0, v0, u1, v1] = s.bbox_px;
            let (bw, bh) = (
                (u1 - u0 + 1) as f64 / w as f64,
                (v1 - v0 + 1) as f64 / h as f64,
            );
            let (cx, cy) = (
                (u0 + u1 + 1) as f64 / (2.0 * w as f64),
                (v0 + v1 + 1) as f64 / (2.0 * h as f64),
            );
            let _ = writeln!(
                labels,
                "{} {:.6} {:.6} {:.6} {:.6}",
                class.id(),
                cx.clamp(0.0, 1.0),
                cy.clamp(0.0, 1.0),
                bw.clamp(0.0, 1.0),
                bh.clamp(0.0, 1.0)
            );
            let _ = writeln!(mask_lines, "{} {} {}", s.index + 1, class.id(), s.area_px);
            boxes_per_class[class.id() as usize] += 1;
        }
        Labels {
            boxes: labels,
            masks: mask_lines,
        }
    }

    /// Writes the image, its labels, its mask and its mask lines as `stem`
    /// in `split`.
    fn write(
        &self,
        out_dir: &Path,
        split: &str,
        stem: &str,
        labels: &Labels,
    ) -> Result<(), DatasetError> {
        let (width, height) = (self.width, self.height);
        let image_path = out_dir
            .join("images")
            .join(split)
            .join(format!("{stem}.png"));
        save_rgb_png(&image_path, width, height, &self.rgb)?;
        let label_path = out_dir
            .join("labels")
            .join(split)
            .join(format!("{stem}.txt"));
        fs::write(&label_path, &labels.boxes).map_err(io_err(&label_path))?;
        let mask_path = out_dir
            .join("masks")
            .join(split)
            .join(format!("{stem}.png"));
        save_instance_u16_png(&mask_path, width, height, &self.instance)?;
        let mask_txt = out_dir
            .join("masks")
            .join(split)
            .join(format!("{stem}.txt"));
        fs::write(&mask_txt, &labels.masks).map_err(io_err(&mask_txt))?;
        Ok(())
    }
}

/// A small random flange-frame perturbation: each translation axis uniform
/// in +-`jitter_translation_m`, a rotation of up to `jitter_rotation_rad`
/// about a random axis.
fn random_jitter(rng: &mut ChaCha8Rng, o: &DatasetOptions) -> Isometry3<f64> {
    let t = o.jitter_translation_m.abs();
    let tr = if t > 0.0 {
        Translation3::new(
            rng.random_range(-t..=t),
            rng.random_range(-t..=t),
            rng.random_range(-t..=t),
        )
    } else {
        Translation3::identity()
    };
    let axis = loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n: f64 = v.norm();
        if n > 0.1 && n <= 1.0 {
            break v / n;
        }
    };
    let r = o.jitter_rotation_rad.abs();
    let angle = if r > 0.0 {
        rng.random_range(0.0..=r)
    } else {
        0.0
    };
    Isometry3::from_parts(tr, UnitQuaternion::from_scaled_axis(axis * angle))
}

/// An RGB8 image after JPEG compression at `quality` (1-100) and back.
pub fn jpeg_round_trip(
    rgb: &[u8],
    width: u32,
    height: u32,
    quality: u8,
) -> Result<Vec<u8>, DatasetError> {
    use image::codecs::jpeg::JpegEncoder;
    let fail = |e: image::ImageError| DatasetError::Jpeg(e.to_string());
    let mut bytes = Vec::new();
    JpegEncoder::new_with_quality(&mut bytes, quality.clamp(1, 100))
        .encode(rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(fail)?;
    let decoded =
        image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg).map_err(fail)?;
    Ok(decoded.to_rgb8().into_raw())
}

/// Mirrors an image left-right in place (`channels` values per pixel).
pub fn flip_horizontal<T: Copy>(data: &mut [T], channels: usize, width: usize, height: usize) {
    for row in data.chunks_exact_mut(channels * width).take(height) {
        for u in 0..width / 2 {
            let (a, b) = (u * channels, (width - 1 - u) * channels);
            for c in 0..channels {
                row.swap(a + c, b + c);
            }
        }
    }
}

/// Mirrors an image up-down in place (`channels` values per pixel).
pub fn flip_vertical<T: Copy>(data: &mut [T], channels: usize, width: usize, height: usize) {
    let stride = channels * width;
    for v in 0..height / 2 {
        let (top, bottom) = data.split_at_mut((height - 1 - v) * stride);
        top[v * stride..(v + 1) * stride].swap_with_slice(&mut bottom[..stride]);
    }
}

/// Scales colourfulness about each pixel's luma by `factor` (1 = unchanged).
pub fn adjust_saturation(rgb: &mut [u8], factor: f64) {
    let f = factor as f32;
    for p in rgb.chunks_exact_mut(3) {
        let (r, g, b) = (p[0] as f32, p[1] as f32, p[2] as f32);
        let y = 0.299 * r + 0.587 * g + 0.114 * b;
        for (c, x) in p.iter_mut().zip([r, g, b]) {
            *c = (y + f * (x - y) + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
}

/// Separable Gaussian blur of an RGB8 image, standard deviation `sigma_px`
/// (nothing below 0.3 px, where the kernel is a single tap anyway).
pub fn gaussian_blur(rgb: &mut [u8], width: usize, height: usize, sigma_px: f64) {
    if sigma_px < 0.3 || rgb.len() != 3 * width * height || width == 0 || height == 0 {
        return;
    }
    let radius = (3.0 * sigma_px).ceil() as isize;
    let kernel: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma_px * sigma_px)).exp() as f32)
        .collect();
    let sum: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / sum).collect();
    let mut tmp = vec![0f32; rgb.len()];
    let (w, h) = (width as isize, height as isize);
    // Rows, clamping at the borders.
    for v in 0..h {
        for u in 0..w {
            let mut acc = [0f32; 3];
            for (ki, k) in kernel.iter().enumerate() {
                let x = (u + ki as isize - radius).clamp(0, w - 1);
                let j = 3 * (v * w + x) as usize;
                for c in 0..3 {
                    acc[c] += k * rgb[j + c] as f32;
                }
            }
            tmp[3 * (v * w + u) as usize..][..3].copy_from_slice(&acc);
        }
    }
    // Columns.
    for v in 0..h {
        for u in 0..w {
            let mut acc = [0f32; 3];
            for (ki, k) in kernel.iter().enumerate() {
                let y = (v + ki as isize - radius).clamp(0, h - 1);
                let j = 3 * (y * w + u) as usize;
                for c in 0..3 {
                    acc[c] += k * tmp[j + c];
                }
            }
            let i = 3 * (v * w + u) as usize;
            for c in 0..3 {
                rgb[i + c] = (acc[c] + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// Replaces a `fraction` of the pixels, chosen at random, with random colours.
pub fn salt_noise(rgb: &mut [u8], fraction: f64, rng: &mut impl Rng) {
    let n = rgb.len() / 3;
    if n == 0 {
        return;
    }
    let count = (fraction.clamp(0.0, 1.0) * n as f64).round() as usize;
    for _ in 0..count {
        let i = rng.random_range(0..n);
        let c: [u8; 3] = rng.random();
        rgb[3 * i..3 * i + 3].copy_from_slice(&c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flips_are_involutions() {
        let (w, h) = (5, 3);
        let orig: Vec<u16> = (0..(w * h) as u16).collect();
        let mut x = orig.clone();
        flip_horizontal(&mut x, 1, w, h);
        assert_eq!(x[0], 4);
        flip_horizontal(&mut x, 1, w, h);
        assert_eq!(x, orig);
        flip_vertical(&mut x, 1, w, h);
        assert_eq!(x[0], 10);
        flip_vertical(&mut x, 1, w, h);
        assert_eq!(x, orig);
    }

    #[test]
    fn split_is_spread_evenly() {
        let val = (0..100).filter(|&i| is_val(i, 0.2)).count();
        assert_eq!(val, 20);
        assert!(!is_val(0, 0.2) && is_val(4, 0.2));
    }

    #[test]
    fn saturation_zero_is_grey() {
        let mut p = vec![200, 50, 10];
        adjust_saturation(&mut p, 0.0);
        assert!(p[0] == p[1] && p[1] == p[2]);
    }

    #[test]
    fn blur_keeps_a_flat_image_flat() {
        let mut img = vec![128u8; 3 * 20 * 10];
        gaussian_blur(&mut img, 20, 10, 2.0);
        assert!(img.iter().all(|&v| v == 128));
    }
}
