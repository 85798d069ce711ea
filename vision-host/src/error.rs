//! The library's error type.

use std::path::PathBuf;

/// Everything the vision library can fail at.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// The ONNX Runtime shared library was not found anywhere it is looked
    /// for; the message says where it looked and what to run.
    #[error(
        "ONNX Runtime library not found (looked in: {searched}); run `tools/scripts/setup-python` \
         from the repository root (installs the official `onnxruntime` wheel into .venv/), \
         or set ORT_DYLIB_PATH to a libonnxruntime.so of version 1.31 or newer"
    )]
    RuntimeNotFound {
        /// The places tried, in order.
        searched: String,
    },
    /// A library file was found but could not be loaded (wrong version,
    /// not a shared library, missing symbols).
    #[error("cannot load the ONNX Runtime library {}: {message}", path.display())]
    RuntimeLoad {
        /// The file.
        path: PathBuf,
        /// What the loader said.
        message: String,
    },
    /// ONNX Runtime itself failed outside of loading a model.
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    /// A model file is missing.
    #[error("model file {} does not exist", path.display())]
    ModelMissing {
        /// The file.
        path: PathBuf,
    },
    /// A model file exists but is not a usable model of the expected kind.
    #[error("model file {}: {message}", path.display())]
    ModelInvalid {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// Running a model failed.
    #[error("inference with {}: {message}", path.display())]
    Inference {
        /// The model file.
        path: PathBuf,
        /// What ONNX Runtime said.
        message: String,
    },
    /// An image whose size or buffer does not fit.
    #[error("invalid image: {0}")]
    InvalidImage(String),
    /// A configuration that cannot be used (a combination of settings, a
    /// camera path that is not there).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A configuration value outside what it may be.
    #[error("{field} = {value} is not allowed (allowed: {allowed})")]
    ConfigValue {
        /// Dotted path of the field in the vision-host TOML.
        field: &'static str,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A configuration file that could not be read, parsed or accepted.
    #[error("configuration file {path}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    ConfigFile {
        /// The file.
        path: String,
        /// The line at fault, when known.
        line: Option<usize>,
        /// What is wrong, on one line.
        message: String,
    },
    /// The `names` metadata of a model could not be parsed.
    #[error("class names: {0}")]
    Names(#[from] crate::detector::names::NamesError),
}

impl VisionError {
    /// The text without the "invalid configuration" prefix, for wrapping
    /// in an error that says what kind it is.
    pub(crate) fn into_message(self) -> String {
        match self {
            VisionError::InvalidConfig(m) => m,
            other => other.to_string(),
        }
    }

    /// True for errors in what the user supplied (a configuration file or
    /// value, a camera path): the binaries exit with code 2 for these.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            VisionError::InvalidConfig(_)
                | VisionError::ConfigValue { .. }
                | VisionError::ConfigFile { .. }
        )
    }
}
