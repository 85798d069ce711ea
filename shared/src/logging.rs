//! The one logging set-up every binary installs: `tracing` to stderr,
//! filtered by `RUST_LOG`, `warn` by default, so the real-time set-up's
//! warnings (no PREEMPT_RT, no rtprio) are seen.

/// Installs the subscriber; a second call does nothing.
pub fn init() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
