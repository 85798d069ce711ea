//! Finding and loading the ONNX Runtime shared library.
//!
//! `ort` is built with `load-dynamic`: nothing is linked at build time, and
//! the official library from PyPI's `onnxruntime` wheel is opened at run
//! time. Where it is looked for, in order:
//! 1. the path in the configuration ([`RuntimeConfig::library_path`]);
//! 2. the `ORT_DYLIB_PATH` environment variable;
//! 3. the Python package: `.venv/lib/python3*/site-packages/onnxruntime/capi/`
//!    in the repository (searched upwards from the working directory, from
//!    the executable and from this crate's source folder), in `$VIRTUAL_ENV`,
//!    then the system Python's site- and dist-packages folders.
//!
//! An explicit setting (1 or 2) that names a file which does not load is an
//! error naming it, not a reason to fall back: someone chose that library.
//! The library is process-global (ONNX Runtime's API table is), so the first
//! successful load wins and later calls share its [`Environment`].

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::environment::Environment;

use crate::checks;
use crate::error::VisionError;

/// The environment variable `ort` itself reads.
pub const ORT_DYLIB_PATH_VAR: &str = "ORT_DYLIB_PATH";

/// How to find ONNX Runtime and how many threads each model may use.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RuntimeConfig {
    /// An explicit `libonnxruntime.so*`; searched for when `None`.
    pub library_path: Option<PathBuf>,
    /// Intra-op threads per session; 0 lets ONNX Runtime choose (one per
    /// physical core); at most [`available_cores`] ([`RuntimeConfig::validate`]).
    pub intra_threads: usize,
}

impl RuntimeConfig {
    /// Checks the thread count against the cores this process may use
    /// ([`available_cores`]): ONNX Runtime starts every thread it is asked
    /// for, so 100000 grew memory by 60 MB/s before the first frame and
    /// 1000 drove the load average to 325.
    pub fn validate(&self) -> Result<(), VisionError> {
        let cores = available_cores();
        if self.intra_threads > cores {
            return Err(checks::not_allowed(
                "runtime.intra_threads",
                self.intra_threads,
                format!("0 (ONNX Runtime's choice) to {cores}, the cores this machine has"),
            ));
        }
        Ok(())
    }
}

/// The cores this process may run on (its CPU affinity and cgroup quota
/// included); 1 when the system cannot say, so a thread count that cannot
/// be checked is refused rather than trusted.
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// The loaded library and its environment.
struct Loaded {
    path: PathBuf,
    env: Environment,
}

static LOADED: Mutex<Option<Loaded>> = Mutex::new(None);

/// The ONNX Runtime environment, loading the library on the first call
/// (see the module docs for where it is found). Returns the environment and
/// the library file it came from.
pub fn environment(config: &RuntimeConfig) -> Result<(Environment, PathBuf), VisionError> {
    // A poisoned lock only means another thread panicked while loading; the
    // state inside is still either loaded or not.
    let mut guard = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(l) = guard.as_ref() {
        return Ok((l.env.clone(), l.path.clone()));
    }
    let path = find_library(config.library_path.as_deref())?;
    let builder = ort::init_from(&path).map_err(|e| VisionError::RuntimeLoad {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let env = builder
        .with_name("robochop-vision")
        .with_telemetry(false)
        .build()
        .map_err(|e| VisionError::RuntimeLoad {
            path: path.clone(),
            message: e.to_string(),
        })?;
    *guard = Some(Loaded {
        path: path.clone(),
        env: env.clone(),
    });
    Ok((env, path))
}

/// Opens an ONNX model with full graph optimisation and the configured
/// intra-op threads. Fails with an error naming the file when it is missing
/// or not a loadable model. Returns the session and the library in use.
pub fn load_session(
    path: &Path,
    config: &RuntimeConfig,
) -> Result<(ort::session::Session, PathBuf), VisionError> {
    use ort::session::Session;
    use ort::session::builder::GraphOptimizationLevel;

    // Checked here too, for configurations built in code.
    config.validate()?;
    if !path.is_file() {
        return Err(VisionError::ModelMissing {
            path: path.to_path_buf(),
        });
    }
    let (env, library) = environment(config)?;
    let mut builder = Session::builder(&env)
        .and_then(|b| {
            b.with_optimization_level(GraphOptimizationLevel::Level3)
                .map_err(ort::Error::from)
        })
        .map_err(|e| VisionError::Runtime(e.to_string()))?;
    if config.intra_threads > 0 {
        builder = builder
            .with_intra_threads(config.intra_threads)
            .map_err(|e| VisionError::Runtime(e.to_string()))?;
    }
    let session = builder
        .commit_from_file(path)
        .map_err(|e| VisionError::ModelInvalid {
            path: path.to_path_buf(),
            message: format!("not a loadable ONNX model: {e}"),
        })?;
    Ok((session, library))
}

/// The library file loaded so far, if any.
pub fn loaded_library() -> Option<PathBuf> {
    let guard = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    guard.as_ref().map(|l| l.path.clone())
}

/// Finds the library file without loading it: the configured path, then
/// `ORT_DYLIB_PATH`, then the Python package (see the module docs).
pub fn find_library(configured: Option<&Path>) -> Result<PathBuf, VisionError> {
    let env_var = std::env::var_os(ORT_DYLIB_PATH_VAR).filter(|v| !v.is_empty());
    find_library_with(
        configured,
        env_var.map(PathBuf::from).as_deref(),
        &search_roots(),
    )
}

/// [`find_library`] with its inputs explicit, for tests.
fn find_library_with(
    configured: Option<&Path>,
    env_var: Option<&Path>,
    roots: &[PathBuf],
) -> Result<PathBuf, VisionError> {
    for (what, explicit) in [
        ("the configured library path", configured),
        (ORT_DYLIB_PATH_VAR, env_var),
    ] {
        if let Some(p) = explicit {
            return if p.is_file() {
                Ok(p.to_path_buf())
            } else {
                Err(VisionError::RuntimeLoad {
                    path: p.to_path_buf(),
                    message: format!("{what} names a file that does not exist"),
                })
            };
        }
    }
    let mut searched = Vec::new();
    for root in roots {
        if let Some(p) = find_in_python_prefix(root) {
            return Ok(p);
        }
        searched.push(root.display().to_string());
    }
    if let Some(p) = system_python_package() {
        return Ok(p);
    }
    searched.push("the system python3's onnxruntime package".to_string());
    Err(VisionError::RuntimeNotFound {
        searched: searched.join(", "),
    })
}

/// Python prefixes to search: `.venv` folders of the repository (found by
/// walking up from the working directory, the executable and this crate's
/// source folder), `$VIRTUAL_ENV`, and the usual system prefixes.
fn search_roots() -> Vec<PathBuf> {
    let mut starts: Vec<PathBuf> = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        starts.push(cwd);
    }
    if let Ok(exe) = std::env::current_exe()
        && let Some(dir) = exe.parent()
    {
        starts.push(dir.to_path_buf());
    }
    // Where this crate was built from: finds the repository's .venv for the
    // tests and `cargo run` wherever they are started.
    starts.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    let mut roots: Vec<PathBuf> = Vec::new();
    let mut push = |p: PathBuf| {
        if !roots.contains(&p) {
            roots.push(p);
        }
    };
    for start in starts {
        for dir in start.ancestors() {
            let venv = dir.join(".venv");
            if venv.is_dir() {
                push(venv);
            }
        }
    }
    if let Some(v) = std::env::var_os("VIRTUAL_ENV").filter(|v| !v.is_empty()) {
        push(PathBuf::from(v));
    }
    if let Some(home) = std::env::var_os("HOME").filter(|v| !v.is_empty()) {
        push(PathBuf::from(home).join(".local"));
    }
    for p in ["/usr/local", "/usr"] {
        push(PathBuf::from(p));
    }
    roots
}

/// `PREFIX/lib/python3*/{site,dist}-packages/onnxruntime/capi/libonnxruntime.so*`,
/// the newest Python first.
fn find_in_python_prefix(prefix: &Path) -> Option<PathBuf> {
    let lib = prefix.join("lib");
    let mut pythons: Vec<PathBuf> = std::fs::read_dir(&lib)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("python3"))
        .map(|e| e.path())
        .collect();
    pythons.sort_by_key(|p| std::cmp::Reverse(version_key(&p.to_string_lossy())));
    pythons.iter().find_map(|py| {
        ["site-packages", "dist-packages"]
            .iter()
            .find_map(|sp| library_in_capi(&py.join(sp).join("onnxruntime").join("capi")))
    })
}

/// The `libonnxruntime.so*` in an `onnxruntime/capi` folder (the wheel ships
/// only the versioned name, e.g. `libonnxruntime.so.1.31.1`); the highest
/// version if several.
fn library_in_capi(capi: &Path) -> Option<PathBuf> {
    let mut libs: Vec<PathBuf> = std::fs::read_dir(capi)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name();
            let n = n.to_string_lossy();
            n.starts_with("libonnxruntime.so") && !n.contains("providers")
        })
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    libs.sort_by_key(|p| version_key(&p.to_string_lossy()));
    libs.pop()
}

/// The numbers in a name, for ordering versions (`python3.12` after
/// `python3.9`, `so.1.31.1` after `so.1.30.0`).
fn version_key(name: &str) -> Vec<u64> {
    name.split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .filter_map(|s| s.parse().ok())
        .collect()
}

/// Asks the system `python3` where its `onnxruntime` package is; the last
/// resort, for installs outside the usual prefixes (pyenv, conda).
fn system_python_package() -> Option<PathBuf> {
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import os, onnxruntime; print(os.path.dirname(onnxruntime.__file__))",
        ])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let dir = String::from_utf8(out.stdout).ok()?;
    library_in_capi(&Path::new(dir.trim()).join("capi"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "robochop-vision-runtime-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    #[test]
    fn explicit_paths_win_and_missing_ones_are_named() {
        let d = temp_dir("explicit");
        let f = d.join("libonnxruntime.so.1.31.1");
        std::fs::write(&f, b"x").expect("write");
        assert_eq!(find_library_with(Some(&f), None, &[]).ok(), Some(f.clone()));
        assert_eq!(find_library_with(None, Some(&f), &[]).ok(), Some(f.clone()));
        let missing = d.join("nope.so");
        let e = find_library_with(Some(&missing), Some(&f), &[]).expect_err("missing");
        assert!(e.to_string().contains("nope.so"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn finds_the_newest_library_in_a_venv() {
        let d = temp_dir("venv");
        let capi = |py: &str| {
            let c = d
                .join("lib")
                .join(py)
                .join("site-packages/onnxruntime/capi");
            std::fs::create_dir_all(&c).expect("dirs");
            c
        };
        let old = capi("python3.9");
        std::fs::write(old.join("libonnxruntime.so.1.31.1"), b"x").expect("write");
        let new = capi("python3.12");
        std::fs::write(new.join("libonnxruntime.so.1.30.0"), b"x").expect("write");
        std::fs::write(new.join("libonnxruntime.so.1.31.1"), b"x").expect("write");
        std::fs::write(new.join("libonnxruntime_providers_shared.so"), b"x").expect("write");
        let found = find_library_with(None, None, std::slice::from_ref(&d)).expect("found");
        assert_eq!(found, new.join("libonnxruntime.so.1.31.1"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn thread_counts_above_the_cores_are_refused() {
        let cores = available_cores();
        let with = |intra_threads| RuntimeConfig {
            intra_threads,
            ..RuntimeConfig::default()
        };
        assert!(with(0).validate().is_ok());
        assert!(with(cores).validate().is_ok());
        let msg = with(cores + 1)
            .validate()
            .expect_err("too many")
            .to_string();
        assert!(msg.contains("runtime.intra_threads"), "{msg}");
        assert!(msg.contains(&format!("= {}", cores + 1)), "{msg}");
        assert!(
            msg.contains(&format!("0 (ONNX Runtime's choice) to {cores}")),
            "{msg}"
        );
        assert!(with(100_000).validate().is_err());
    }

    #[test]
    fn versions_order_numerically() {
        assert!(version_key("python3.12") > version_key("python3.9"));
        assert!(version_key("libonnxruntime.so.1.31.1") > version_key("libonnxruntime.so.1.4.0"));
    }
}
