//! Where benchmarks put their figures: `target/bench/<name>.json`, next to
//! criterion's own `target/criterion/`. Shared by every crate's benches so
//! they agree on the place and the format.

use std::path::{Path, PathBuf};
use std::string::String;

/// The workspace's target folder: `$CARGO_TARGET_DIR`, else `target/` next
/// to the crate at `manifest_dir` (pass `env!("CARGO_MANIFEST_DIR")`).
pub fn target_dir(manifest_dir: &str) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(manifest_dir).join("..").join("target"))
}

/// The median criterion stored for benchmark `id`, nanoseconds.
pub fn criterion_median_ns(target: &Path, id: &str) -> Option<f64> {
    let path = target
        .join("criterion")
        .join(id)
        .join("new")
        .join("estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["median"]["point_estimate"].as_f64()
}

/// Write `value` to `target/bench/<name>.json` and say where on stderr.
pub fn write(target: &Path, name: &str, value: &serde_json::Value) -> Result<PathBuf, String> {
    let dir = target.join("bench");
    std::fs::create_dir_all(&dir).map_err(|e| std::format!("creating {}: {e}", dir.display()))?;
    let file = dir.join(std::format!("{name}.json"));
    std::fs::write(&file, std::format!("{value:#}\n"))
        .map_err(|e| std::format!("writing {}: {e}", file.display()))?;
    std::eprintln!("wrote {}", file.display());
    Ok(file)
}
