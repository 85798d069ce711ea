//! `rt-controller` binary (placeholder until the controller issue lands).

fn main() -> std::process::ExitCode {
    eprintln!(
        "rt-controller {}: the real-time controller is not built yet; see README.md",
        env!("CARGO_PKG_VERSION")
    );
    std::process::ExitCode::from(1)
}
