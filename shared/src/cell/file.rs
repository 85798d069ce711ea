//! Reading a cell file (`cell.toml`): errors name the file, the line and
//! the field.

use std::format;
use std::path::Path;
use std::string::{String, ToString};

use super::{CellViolation, WorkCell};

/// A cell file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    /// The file could not be read.
    #[error("cannot read cell file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// Malformed TOML, or an unknown or mistyped field (toml's message
    /// names the line and the field).
    #[error("cell file {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What toml said.
        message: String,
    },
    /// A value no real cell can have.
    #[error("cell file {path}{}: {field} = {value} is not allowed (allowed: {allowed})", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Invalid {
        /// The file.
        path: String,
        /// The line the field is on, when it is written in the file.
        line: Option<usize>,
        /// Dotted path of the field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

impl WorkCell {
    /// Reads and checks a cell file.
    pub fn from_file(path: &Path) -> Result<WorkCell, CellError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| CellError::Read {
            path: p.clone(),
            source,
        })?;
        WorkCell::from_toml_str(&text, &p)
    }

    /// The cell in `path`, or the default cell when there is none.
    pub fn from_optional_file(path: Option<&Path>) -> Result<WorkCell, CellError> {
        path.map_or(Ok(WorkCell::default()), WorkCell::from_file)
    }

    /// Parses and checks cell TOML; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<WorkCell, CellError> {
        let cell: WorkCell = toml::from_str(text).map_err(|e| CellError::Parse {
            path: origin.into(),
            message: crate::toml_text::parse_error(text, &e),
        })?;
        match cell.violation() {
            None => Ok(cell),
            Some(CellViolation {
                field,
                value,
                allowed,
            }) => Err(CellError::Invalid {
                path: origin.into(),
                line: crate::toml_text::line_of(text, field),
                field,
                value,
                allowed,
            }),
        }
    }

    /// The cell as TOML (what `deploy/cell.toml` holds for the defaults).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_round_trip_through_toml() {
        let cell = WorkCell::default();
        let back = WorkCell::from_toml_str(&cell.to_toml(), "cell.toml").expect("parses");
        assert_eq!(back, cell);
    }

    #[test]
    fn a_bad_value_names_file_line_and_field() {
        let text = "[board]\ninner_length_x_m = 0.35\nwall_height_m = -0.04\n";
        let e = WorkCell::from_toml_str(text, "lab/cell.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("lab/cell.toml"), "{msg}");
        assert!(msg.contains("line 3"), "{msg}");
        assert!(msg.contains("board.wall_height_m = -0.04"), "{msg}");
        let text = "[camera.intrinsics]\nwidth = 640\nheight = 480\nfx = nan\nfy = 615.0\ncx = 320.0\ncy = 240.0\n";
        let msg = WorkCell::from_toml_str(text, "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("line 4") && msg.contains("camera.intrinsics.fx"),
            "{msg}"
        );
    }

    #[test]
    fn an_unknown_field_names_its_line() {
        let e = WorkCell::from_toml_str("[blade]\nlenght_m = 0.2\n", "c.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("lenght_m") && msg.contains("line 2"), "{msg}");
    }

    /// `deploy/cell.toml` is the default cell written out, for a lab to
    /// copy and measure: it must stay exactly the built-in one.
    #[test]
    fn the_shipped_cell_file_is_the_default_cell() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/cell.toml");
        let cell = WorkCell::from_file(Path::new(path)).expect("deploy/cell.toml loads");
        assert_eq!(cell, WorkCell::default());
    }

    #[test]
    fn a_missing_file_says_which() {
        let e = WorkCell::from_file(Path::new("/nonexistent/cell.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/cell.toml"));
    }
}
