//! `vision-host` binary (placeholder until the vision issue lands).

fn main() -> std::process::ExitCode {
    eprintln!(
        "vision-host {}: the vision host is not built yet; see README.md",
        env!("CARGO_PKG_VERSION")
    );
    std::process::ExitCode::from(1)
}
