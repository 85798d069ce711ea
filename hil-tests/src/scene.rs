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
//!
//! Every number must be finite and in range: the footprint inside the walls,
//! `yaw_deg` within one turn either way (±360), sizes within the food's
//! plausible range ([`plausible_size_m`]). Objects may touch but not lie on
//! each other: footprints overlapping by more than [`OVERLAP_TOLERANCE_M`]
//! are refused, naming both objects and the overlap.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::food::FoodClass;
use serde::{Deserialize, Serialize};

use crate::board_world::geometry::{
    convex_polygons_separated, extent_along, rotate, transform_polygon,
};
use crate::produce::{FoodDimensions, PieceShape, fraction_piece, polygon_centroid};
use robochop_shared::cell::BoardGeometry;

/// The fractions of a whole a scene may hold (the paper's sizes).
pub const FRACTIONS: [f64; 4] = [1.0, 0.5, 0.25, 0.125];

/// Yaw beyond one turn either way is a typing mistake; far beyond it
/// (1e100) the rotation is numerical noise and the piece lands anywhere.
pub const YAW_LIMIT_DEG: f64 = 360.0;

/// Footprints may overlap this much and still load: touching pieces (halves
/// placed as cut, with coordinates rounded to the millimetre) overlap by a
/// rounding error, and the physics pushes so little apart without a jump.
pub const OVERLAP_TOLERANCE_M: f64 = 0.001;

/// The sizes (metres) a scene may give a whole of a food, for a range of
/// real sizes (`FoodDimensions`): half the smallest to 1.5 times the
/// largest, so a baby carrot or a large apple loads but centimetres typed
/// for metres do not.
pub fn plausible_size_m(real_m: (f64, f64)) -> (f64, f64) {
    (0.5 * real_m.0, 1.5 * real_m.1)
}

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
    /// Two objects' footprints overlap: one lies on the other.
    #[error(
        "{}object[{second}] ({second_food}) overlaps object[{first}] ({first_food}) by {:.1} mm; \
         objects may touch (overlap up to {} mm) but not lie on each other: move one of them",
        describe_line(*line),
        overlap_m * 1000.0,
        short(OVERLAP_TOLERANCE_M * 1000.0)
    )]
    Overlap {
        /// 0-based index of the earlier object.
        first: usize,
        /// Its food.
        first_food: FoodClass,
        /// 0-based index of the later object.
        second: usize,
        /// Its food.
        second_food: FoodClass,
        /// How deep they overlap: the least distance one must move to
        /// clear the other, metres.
        overlap_m: f64,
        /// 1-based line of the later object's `x_m`, when the scene came from text.
        line: Option<usize>,
    },
    /// The scene could not be written as TOML.
    #[error("cannot write scene as TOML: {0}")]
    Serialize(String),
}

/// A number with at most four decimals and no trailing zeros, for messages
/// (0.1275, not 0.12749999999999997).
fn short(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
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
    /// of the default board (see [`SceneSpec::from_toml_str_on`]);
    /// [`crate::board_world::BoardWorld::from_scene`] checks again against
    /// the board it is given.
    pub fn from_toml_str(src: &str) -> Result<SceneSpec, SceneError> {
        SceneSpec::from_toml_str_on(src, &BoardGeometry::default())
    }

    /// Parse and check a scene from TOML text against the walls of `board`.
    pub fn from_toml_str_on(src: &str, board: &BoardGeometry) -> Result<SceneSpec, SceneError> {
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
        spec.validate_impl(board, Some(src))?;
        Ok(spec)
    }

    /// Read and check a scene file against the default board (see
    /// [`SceneSpec::from_file_on`]).
    pub fn from_file(path: &Path) -> Result<SceneSpec, SceneError> {
        SceneSpec::from_file_on(path, &BoardGeometry::default())
    }

    /// Read and check a scene file against the walls of `board` (the work
    /// cell's), so a wall error names the file's line.
    pub fn from_file_on(path: &Path, board: &BoardGeometry) -> Result<SceneSpec, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        SceneSpec::from_toml_str_on(&text, board).map_err(|e| SceneError::InFile {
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

    /// Check every object: a known fraction, finite numbers in range, sane
    /// sizes, a footprint inside the walls of `geometry`, and no two
    /// footprints lying on each other.
    pub fn validate_on(&self, geometry: &BoardGeometry) -> Result<(), SceneError> {
        self.validate_impl(geometry, None)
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
        self.check_overlaps(src)
    }

    /// Refuse the first pair of objects (in file order) whose footprints
    /// overlap by more than [`OVERLAP_TOLERANCE_M`]. Runs after the object
    /// checks, so every footprint here is a valid piece.
    fn check_overlaps(&self, src: Option<&str>) -> Result<(), SceneError> {
        let footprints: Vec<Vec<[f64; 2]>> = self
            .objects
            .iter()
            .map(|o| o.footprint_board().unwrap_or_default())
            .collect();
        for (j, b) in footprints.iter().enumerate() {
            for (i, a) in footprints[..j].iter().enumerate() {
                let overlap_m = overlap_depth_m(a, b);
                if overlap_m > OVERLAP_TOLERANCE_M {
                    return Err(SceneError::Overlap {
                        first: i,
                        first_food: self.objects[i].food,
                        second: j,
                        second_food: self.objects[j].food,
                        overlap_m,
                        line: src.and_then(|s| line_of_field(s, j, "x_m")),
                    });
                }
            }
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
            message: format!("{:?} is not one of 1.0, 0.5, 0.25, 0.125", self.fraction),
        })
    }

    /// Pose of the whole's local frame on the board (`[x_m, y_m, yaw_rad]`)
    /// that puts the footprint centroid of `shape` at (`x_m`, `y_m`).
    pub fn pose_board(&self, shape: &PieceShape) -> [f64; 3] {
        let yaw = self.yaw_deg.to_radians();
        let c = rotate(yaw, polygon_centroid(&shape.footprint_local_m()));
        [self.x_m - c[0], self.y_m - c[1], yaw]
    }

    /// The piece's footprint on the board (a convex polygon).
    pub fn footprint_board(&self) -> Result<Vec<[f64; 2]>, SceneError> {
        let shape = self.piece_shape()?;
        Ok(transform_polygon(
            &shape.footprint_local_m(),
            self.pose_board(&shape),
        ))
    }

    /// Semantic checks; `Err((field, message))`. Numbers first, so the
    /// footprint is only computed from values that make sense.
    fn check(&self, geometry: &BoardGeometry) -> Result<(), (&'static str, String)> {
        self.check_fraction()?;
        let [hx, hy] = geometry.half_extents_m();
        check_in("x_m", self.x_m, (-hx, hx), "m", "inside the walls")?;
        check_in("y_m", self.y_m, (-hy, hy), "m", "inside the walls")?;
        let turn = (-YAW_LIMIT_DEG, YAW_LIMIT_DEG);
        check_in("yaw_deg", self.yaw_deg, turn, "degrees", "within one turn")?;
        self.check_sizes()?;
        self.check_walls(hx, hy)
    }

    fn check_fraction(&self) -> Result<(), (&'static str, String)> {
        if FRACTIONS.iter().any(|f| (f - self.fraction).abs() < 1e-6) {
            return Ok(());
        }
        let why = if self.fraction.is_finite() {
            ""
        } else {
            " (not a finite number)"
        };
        Err((
            "fraction",
            format!(
                "{:?}{why} is not one of 1.0, 0.5, 0.25, 0.125",
                self.fraction
            ),
        ))
    }

    fn check_sizes(&self) -> Result<(), (&'static str, String)> {
        let d = FoodDimensions::of(self.food);
        for (field, v, real) in [
            ("length_m", self.length_m, d.length_m),
            ("thickness_m", self.thickness_m, d.thickness_m),
        ] {
            if let Some(v) = v {
                let what = format!("for a whole {}", self.food);
                check_in(field, v, plausible_size_m(real), "m", &what)?;
            }
        }
        Ok(())
    }

    /// The whole footprint inside the walls; the message gives the range of
    /// `x_m` (or `y_m`) that fits this piece, since the centroid alone can
    /// be inside while an end is through the wall.
    fn check_walls(&self, hx: f64, hy: f64) -> Result<(), (&'static str, String)> {
        let fp = self.footprint_board().map_err(|_| {
            let message = format!("{:?} is not a known fraction", self.fraction);
            ("fraction", message)
        })?;
        let axes = [("x_m", "x", 0, self.x_m, hx), ("y_m", "y", 1, self.y_m, hy)];
        for (field, name, axis, v, half) in axes {
            let (lo, hi) = extent(&fp, axis);
            // Rounding in the footprint polygon is not a wall crossing.
            let tol = 1e-4;
            if lo >= -half - tol && hi <= half + tol {
                continue;
            }
            let reach = if hi > half + tol { hi } else { lo };
            let (from, to) = (-half - (lo - v), half - (hi - v));
            let allowed = if from <= to {
                format!("allowed for this piece: {} to {} m", short(from), short(to))
            } else {
                format!(
                    "the piece is {} m across in {name}, wider than the board",
                    short(hi - lo)
                )
            };
            return Err((
                field,
                format!(
                    "{} m puts the footprint at {name} = {} m, beyond the wall at ±{} m; {allowed}",
                    short(v),
                    short(reach),
                    short(half),
                ),
            ));
        }
        Ok(())
    }
}

/// Smallest and largest coordinate `axis` (0: x, 1: y) of a polygon.
fn extent(poly: &[[f64; 2]], axis: usize) -> (f64, f64) {
    poly.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[axis]), hi.max(p[axis]))
        })
}

/// `value` finite and within `range`, else a message with the value and
/// the allowed range (`what` says where it comes from: "inside the walls").
fn check_in(
    field: &'static str,
    value: f64,
    (lo, hi): (f64, f64),
    unit: &str,
    what: &str,
) -> Result<(), (&'static str, String)> {
    let allowed = format!("allowed {what}: {} to {} {unit}", short(lo), short(hi));
    if !value.is_finite() {
        return Err((
            field,
            format!("{value:?} is not a finite number; {allowed}"),
        ));
    }
    if value < lo || value > hi {
        // `{:?}` writes 1e100 as "1e100", not as 101 digits.
        return Err((
            field,
            format!("{value:?} {unit} is out of range; {allowed}"),
        ));
    }
    Ok(())
}

/// How deep two convex footprints overlap: the least distance one must
/// move to clear the other (separating axes over both polygons' edges),
/// 0 when they are apart or touch.
fn overlap_depth_m(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.len() < 3 || b.len() < 3 {
        return 0.0;
    }
    let mut depth = f64::INFINITY;
    for poly in [a, b] {
        for (i, p) in poly.iter().enumerate() {
            let q = poly[(i + 1) % poly.len()];
            let e = [q[0] - p[0], q[1] - p[1]];
            let len = e[0].hypot(e[1]);
            if len < 1e-12 {
                continue;
            }
            let axis = [e[1] / len, -e[0] / len];
            let (alo, ahi) = extent_along(a, [0.0, 0.0], axis);
            let (blo, bhi) = extent_along(b, [0.0, 0.0], axis);
            // The shorter way out along this axis (one inside the other
            // must still move past the far side).
            let d = (ahi - blo).min(bhi - alo);
            if d <= 0.0 {
                return 0.0;
            }
            depth = depth.min(d);
        }
    }
    if depth.is_finite() { depth } else { 0.0 }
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

    fn square(cx: f64, cy: f64, half: f64) -> Vec<[f64; 2]> {
        vec![
            [cx - half, cy - half],
            [cx + half, cy - half],
            [cx + half, cy + half],
            [cx - half, cy + half],
        ]
    }

    #[test]
    fn overlap_depth_is_the_shorter_way_out() {
        let big = square(0.0, 0.0, 0.05);
        let cases = [
            ("apart", square(0.2, 0.0, 0.05), 0.0),
            ("touching", square(0.1, 0.0, 0.05), 0.0),
            ("2 cm in", square(0.08, 0.0, 0.05), 0.02),
            // A small square at the centre must move 6 cm to clear, not its
            // own 2 cm width.
            ("inside", square(0.0, 0.0, 0.01), 0.06),
        ];
        for (what, other, want) in cases {
            let got = overlap_depth_m(&big, &other);
            assert!((got - want).abs() < 1e-9, "{what}: {got}");
        }
    }

    #[test]
    fn line_column_counts_characters() {
        assert_eq!(line_column("ab\ncdé f", 7), (2, 4));
        assert_eq!(line_column("x", 0), (1, 1));
    }
}
