//! Output conventions shared by the subcommands.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Bad input (a file, an option): exit code 2.
pub use robochop_shared::error_text::BadInput;

/// The exit code for an error: 2 for bad input (a scene, cell, controller
/// or vision file, an option), 1 otherwise.
pub fn exit_code_for(e: &anyhow::Error) -> u8 {
    robochop_shared::error_text::exit_code(e.as_ref(), |c| {
        c.is::<robochop_hil::scene::SceneError>()
            || c.is::<robochop_shared::cell::CellError>()
            || c.is::<robochop_rt::config::ConfigError>()
            || c.downcast_ref::<robochop_vision::error::VisionError>()
                .is_some_and(|v| v.is_bad_input())
    })
}

/// Print `value` as one JSON document on the last line of stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

/// Where benchmark figures go: `target/bench/` of the workspace (or
/// `$CARGO_TARGET_DIR/bench`), created if needed.
pub fn bench_dir() -> anyhow::Result<PathBuf> {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target"));
    let dir = target.join("bench");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// Write `value` as pretty JSON to `path`.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// A progress bar for `len` steps labelled `what` (stderr).
pub fn progress_bar(len: usize, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>14} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(what.to_string());
    bar
}
