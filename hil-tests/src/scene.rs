//! Scene files: which pieces of produce lie where on the board.
//!
//! A scene is a TOML file that people write and the random generator saves:
//!
//! ```toml
//! [[object]]
//! food = "apple"        # apple | cucumber | carrot
//! fraction = 1.0        # 1.0, 0.5, 0.25 or 0.125 of a whole
//! x_m = 0.05            # board frame: centre of the piece's footprint
//! y_m = -0.08
//! yaw_deg = 30.0        # rotation of the whole's long axis from board x
//! # optional: length_m, thickness_m (defaults: nominal size of the food)
//! ```
//!
//! `x_m`, `y_m` place the area centroid of the piece's footprint (what a
//! person pointing at the piece means), not the origin of the whole it was
//! cut from. Errors name the line, the object and the field, because a scene
//! file is edited by hand and "invalid type" alone does not say where.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use crate::board_world::geometry::{convex_polygons_separated, rotate, transform_polygon};
use crate::produce::{FoodDimensions, PieceShape, fraction_piece, polygon_centroid};
use robochop_shared::cell::BoardGeometry;

/// The fractions of a whole a scene may hold (the paper's sizes).
pub const FRACTIONS: [f64; 4] = [1.0, 0.5, 0.25, 0.125];

/// Sizes outside this range (metres) are typing mistakes, not produce.
const SIZE_RANGE_M: (f64, f64) = (0.005, 0.35);

/// A scene: the objects on the board at the start of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// The objects, in file order (`[[object]]` tables).
    #[serde(rename = "object", default)]
    pub objects: Vec<ObjectSpec>,
}

/// One object of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Which food it is (lower-case name in the file).
    #[serde(with = "food_name")]
    pub food: FoodClass,
    /// Fraction of a whole: 1, 1/2, 1/4 or 1/8 (see [`fraction_piece`]).
    pub fraction: f64,
    /// Board-frame x of the footprint centroid, metres.
    pub x_m: f64,
    /// Board-frame y of the footprint centroid, metres.
    pub y_m: f64,
    /// Yaw of the whole's local x axis (long axis) from board x, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Overall length of the whole (diameter for an apple), metres; nominal if absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_m: Option<f64>,
    /// Largest thickness of the whole, metres; nominal if absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thickness_m: Option<f64>,
}

/// Why a scene could not be read, checked or written.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read scene file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents were wrong; wraps the error with the file's path.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What was wrong inside it.
        #[source]
        source: Box<SceneError>,
    },
    /// The text is not valid TOML, or not the shape of a scene.
    #[error("line {line}, column {column}{}: {message}", describe_place(*object, field.as_deref()))]
    Parse {
        /// 1-based line of the offending text.
        line: usize,
        /// 1-based column (in characters) of the offending text.
        column: usize,
        /// 0-based index of the `[[object]]` the line belongs to, if any.
        object: Option<usize>,
        /// The key on that line, if the line is a `key = value` line.
        field: Option<String>,
        /// The parser's description.
        message: String,
    },
    /// The file parsed but a value makes no sense for a scene.
    #[error("{}object[{object}] field `{field}`: {message}", describe_line(*line))]
    Invalid {
        /// 0-based object index.
        object: usize,
        /// The field at fault.
        field: &'static str,
        /// 1-based line of the field in the text, when the scene came from text and the field is written there.
        line: Option<usize>,
        /// What is wrong with it.
        message: String,
    },
    /// The scene could not be written as TOML.
    #[error("cannot write scene as TOML: {0}")]
    Serialize(String),
}

fn describe_place(object: Option<usize>, field: Option<&str>) -> String {
    match (object, field) {
        (Some(i), Some(f)) => format!(" (object[{i}] field `{f}`)"),
        (Some(i), None) => format!(" (object[{i}])"),
        (None, Some(f)) => format!(" (field `{f}`)"),
        (None, None) => String::new(),
    }
}

fn describe_line(line: Option<usize>) -> String {
    line.map(|l| format!("line {l}: ")).unwrap_or_default()
}

/// Foods as their lower-case names in files; unknown names are a parse error
/// that lists the known ones.
mod food_name {
    use robochop_shared::food::FoodClass;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(food: &FoodClass, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(food.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<FoodClass, D::Error> {
        let name = String::deserialize(d)?;
        FoodClass::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown food `{name}`, expected apple, cucumber or carrot"
            ))
        })
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = src.get(..offset).unwrap_or(src);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = src
        .get(line_start..offset)
        .map_or(1, |s| s.chars().count() + 1);
    (line, column)
}

/// 0-based index of the `[[object]]` table that holds 1-based `line`.
fn object_at_line(src: &str, line: usize) -> Option<usize> {
    let headers = src
        .lines()
        .take(line)
        .filter(|l| is_object_header(l))
        .count();
    headers.checked_sub(1)
}

fn is_object_header(l: &str) -> bool {
    let t = l.trim();
    t.starts_with("[[") && t.trim_start_matches('[').trim_start().starts_with("object")
}

/// The key of a `key = value` line.
fn key_of_line(l: &str) -> Option<String> {
    let (k, _) = l.split_once('=')?;
    let k = k.trim().trim_matches('"');
    (!k.is_empty() && !k.starts_with('#') && !k.starts_with('[')).then(|| k.to_string())
}

/// 1-based line where `field` is written inside object `index`.
fn line_of_field(src: &str, index: usize, field: &str) -> Option<usize> {
    let mut current: Option<usize> = None;
    let mut count = 0usize;
    for (n, l) in src.lines().enumerate() {
        if is_object_header(l) {
            current = Some(count);
            count += 1;
            continue;
        }
        if current == Some(index) && key_of_line(l).as_deref() == Some(field) {
            return Some(n + 1);
        }
    }
    None
}

impl SceneSpec {
    /// Parse and check a scene from TOML text. The walls checked are those
    /// of the default board; [`crate::board_world::BoardWorld::from_scene`]
    /// checks again against the board it is given.
    pub fn from_toml_str(src: &str) -> Result<SceneSpec, SceneError> {
        let spec: SceneSpec = toml::from_str(src).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_column(src, s.start));
            let line_text = src.lines().nth(line.saturating_sub(1)).unwrap_or("");
            SceneError::Parse {
                line,
                column,
                object: object_at_line(src, line),
                field: key_of_line(line_text),
                message: e.message().trim().to_string(),
            }
        })?;
        spec.validate_with_source(Some(src))?;
        Ok(spec)
    }

    /// Read and check a scene file.
    pub fn from_file(path: &Path) -> Result<SceneSpec, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        SceneSpec::from_toml_str(&text).map_err(|e| SceneError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// The scene as TOML text that [`SceneSpec::from_toml_str`] reads back to
    /// the same values.
    pub fn to_toml_string(&self) -> Result<String, SceneError> {
        toml::to_string(self).map_err(|e| SceneError::Serialize(e.to_string()))
    }

    /// Check every object against the default board (see [`SceneSpec::validate_on`]).
    pub fn validate(&self) -> Result<(), SceneError> {
        self.validate_on(&BoardGeometry::default())
    }

    /// Check every object: a known fraction, finite numbers, sane sizes and
    /// a footprint inside the walls of `geometry`.
    pub fn validate_on(&self, geometry: &BoardGeometry) -> Result<(), SceneError> {
        self.validate_impl(geometry, None)
    }

    fn validate_with_source(&self, src: Option<&str>) -> Result<(), SceneError> {
        self.validate_impl(&BoardGeometry::default(), src)
    }

    fn validate_impl(&self, geometry: &BoardGeometry, src: Option<&str>) -> Result<(), SceneError> {
        for (i, o) in self.objects.iter().enumerate() {
            o.check(geometry)
                .map_err(|(field, message)| SceneError::Invalid {
                    object: i,
                    field,
                    line: src.and_then(|s| line_of_field(s, i, field)),
                    message,
                })?;
        }
        Ok(())
    }

    /// A random scene like the paper's generator: a count drawn from
    /// `config.object_count`, random foods, fractions, sizes within the
    /// food's range and yaws, placed inside the walls without overlapping
    /// (rejection sampling; an object that finds no room after
    /// `max_tries_per_object` draws is left out, so a full board holds fewer
    /// objects). The same seed and config give the same scene.
    pub fn random(seed: u64, config: &RandomSceneConfig) -> SceneSpec {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let geometry = config.geometry;
        let (lo, hi) = (
            config.object_count.0.min(config.object_count.1),
            config.object_count.0.max(config.object_count.1),
        );
        let count = rng.random_range(lo..=hi);
        let foods: Vec<FoodClass> = if config.foods.is_empty() {
            FoodClass::ALL.to_vec()
        } else {
            config.foods.clone()
        };
        let fractions: Vec<f64> = {
            let f: Vec<f64> = config
                .fractions
                .iter()
                .copied()
                .filter(|f| FRACTIONS.iter().any(|k| (k - f).abs() < 1e-6))
                .collect();
            if f.is_empty() { FRACTIONS.to_vec() } else { f }
        };
        let mut placed: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut objects = Vec::new();
        let [hx, hy] = geometry.half_extents_m();
        for _ in 0..count {
            let food = foods[rng.random_range(0..foods.len())];
            let fraction = fractions[rng.random_range(0..fractions.len())];
            let dims = FoodDimensions::of(food);
            let length_m = rng.random_range(dims.length_m.0..=dims.length_m.1);
            // An apple is as thick as it is long: one draw for both.
            let thickness_m = if food == FoodClass::Apple {
                length_m
            } else {
                rng.random_range(dims.thickness_m.0..=dims.thickness_m.1)
            };
            for _ in 0..config.max_tries_per_object.max(1) {
                let yaw_deg = rng.random_range(-180.0..180.0);
                let x_m = rng.random_range(-hx..hx);
                let y_m = rng.random_range(-hy..hy);
                let obj = ObjectSpec {
                    food,
                    fraction,
                    x_m,
                    y_m,
                    yaw_deg,
                    length_m: Some(length_m),
                    thickness_m: Some(thickness_m),
                };
                let Ok(shape) = obj.piece_shape() else { break };
                let fp = transform_polygon(&shape.footprint_local_m(), obj.pose_board(&shape));
                let inside = fp.iter().all(|p| {
                    p[0].abs() <= hx - config.wall_margin_m
                        && p[1].abs() <= hy - config.wall_margin_m
                });
                if inside
                    && placed
                        .iter()
                        .all(|q| convex_polygons_separated(q, &fp, config.min_gap_m))
                {
                    placed.push(fp);
                    objects.push(obj);
                    break;
                }
            }
        }
        SceneSpec { objects }
    }
}

/// Settings for [`SceneSpec::random`].
#[derive(Debug, Clone, PartialEq)]
pub struct RandomSceneConfig {
    /// Inclusive range of the number of objects to try to place (paper: 1-10).
    pub object_count: (usize, usize),
    /// Foods to draw from (all if empty).
    pub foods: Vec<FoodClass>,
    /// Fractions to draw from, among [`FRACTIONS`] (all if empty).
    pub fractions: Vec<f64>,
    /// Board whose walls bound the placement.
    pub geometry: BoardGeometry,
    /// Least distance from a footprint to a wall, metres.
    pub wall_margin_m: f64,
    /// Least gap between two footprints, metres.
    pub min_gap_m: f64,
    /// Placement draws per object before giving up on it.
    pub max_tries_per_object: usize,
}

impl Default for RandomSceneConfig {
    fn default() -> Self {
        RandomSceneConfig {
            object_count: (1, 10),
            foods: FoodClass::ALL.to_vec(),
            fractions: FRACTIONS.to_vec(),
            geometry: BoardGeometry::default(),
            wall_margin_m: 0.005,
            // Enough for the camera to see two objects, not one blob.
            min_gap_m: 0.008,
            max_tries_per_object: 300,
        }
    }
}

impl ObjectSpec {
    /// Length and thickness of the whole, defaults filled in.
    pub fn size_m(&self) -> (f64, f64) {
        let d = FoodDimensions::of(self.food);
        let length = self.length_m.unwrap_or(0.5 * (d.length_m.0 + d.length_m.1));
        let thickness = self
            .thickness_m
            .unwrap_or(if self.food == FoodClass::Apple {
                length
            } else {
                0.5 * (d.thickness_m.0 + d.thickness_m.1)
            });
        (length, thickness)
    }

    /// The piece this object describes, in its whole's local frame.
    pub fn piece_shape(&self) -> Result<PieceShape, SceneError> {
        let (length, thickness) = self.size_m();
        let whole = FoodDimensions::shape(self.food, length, thickness);
        fraction_piece(self.food, whole, self.fraction).ok_or_else(|| SceneError::Invalid {
            object: 0,
            field: "fraction",
            line: None,
            message: format!("{} is not one of 1.0, 0.5, 0.25, 0.125", self.fraction),
        })
    }

    /// Pose of the whole's local frame on the board (`[x_m, y_m, yaw_rad]`)
    /// that puts the footprint centroid of `shape` at (`x_m`, `y_m`).
    pub fn pose_board(&self, shape: &PieceShape) -> [f64; 3] {
        let yaw = self.yaw_deg.to_radians();
        let c = rotate(yaw, polygon_centroid(&shape.footprint_local_m()));
        [self.x_m - c[0], self.y_m - c[1], yaw]
    }

    /// Semantic checks; `Err((field, message))`.
    fn check(&self, geometry: &BoardGeometry) -> Result<(), (&'static str, String)> {
        let finite = |field: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err((field, format!("{v} is not a finite number")))
            }
        };
        finite("fraction", self.fraction)?;
        finite("x_m", self.x_m)?;
        finite("y_m", self.y_m)?;
        finite("yaw_deg", self.yaw_deg)?;
        if !FRACTIONS.iter().any(|f| (f - self.fraction).abs() < 1e-6) {
            return Err((
                "fraction",
                format!("{} is not one of 1.0, 0.5, 0.25, 0.125", self.fraction),
            ));
        }
        for (field, v) in [
            ("length_m", self.length_m),
            ("thickness_m", self.thickness_m),
        ] {
            if let Some(v) = v {
                finite(field, v)?;
                if !(SIZE_RANGE_M.0..=SIZE_RANGE_M.1).contains(&v) {
                    return Err((
                        field,
                        format!("{v} m is outside {}..{} m", SIZE_RANGE_M.0, SIZE_RANGE_M.1),
                    ));
                }
            }
        }
        let [hx, hy] = geometry.half_extents_m();
        if self.x_m.abs() > hx {
            return Err((
                "x_m",
                format!("{} m is outside the walls (|x| <= {hx} m)", self.x_m),
            ));
        }
        if self.y_m.abs() > hy {
            return Err((
                "y_m",
                format!("{} m is outside the walls (|y| <= {hy} m)", self.y_m),
            ));
        }
        let shape = self.piece_shape().map_err(|_| {
            (
                "fraction",
                format!("{} is not a known fraction", self.fraction),
            )
        })?;
        let fp = transform_polygon(&shape.footprint_local_m(), self.pose_board(&shape));
        // A footprint through a wall cannot exist; say which coordinate to fix.
        let tol = 1e-4;
        if let Some(p) = fp.iter().find(|p| p[0].abs() > hx + tol) {
            return Err((
                "x_m",
                format!(
                    "the footprint reaches x = {:.4} m, beyond the wall at ±{hx} m",
                    p[0]
                ),
            ));
        }
        if let Some(p) = fp.iter().find(|p| p[1].abs() > hy + tol) {
            return Err((
                "y_m",
                format!(
                    "the footprint reaches y = {:.4} m, beyond the wall at ±{hy} m",
                    p[1]
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_example() {
        let s = "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.05\ny_m = -0.08\nyaw_deg = 30.0\n";
        let spec = SceneSpec::from_toml_str(s).expect("valid");
        assert_eq!(spec.objects.len(), 1);
        assert_eq!(spec.objects[0].food, FoodClass::Apple);
        let back =
            SceneSpec::from_toml_str(&spec.to_toml_string().expect("writes")).expect("reads back");
        assert_eq!(back, spec);
    }

    #[test]
    fn type_error_names_line_and_field() {
        let s = "[[object]]\nfood = \"apple\"\nfraction = 1.0\nx_m = 0.0\ny_m = 0.0\n\n[[object]]\nfood = \"carrot\"\nfraction = 1.0\nx_m = \"left\"\ny_m = 0.1\n";
        let e = SceneSpec::from_toml_str(s).expect_err("bad type");
        let msg = e.to_string();
        assert!(msg.contains("line 10"), "{msg}");
        assert!(msg.contains("x_m") && msg.contains("object[1]"), "{msg}");
    }

    #[test]
    fn line_column_counts_characters() {
        assert_eq!(line_column("ab\ncdé f", 7), (2, 4));
        assert_eq!(line_column("x", 0), (1, 1));
    }
}
