//! A bridge on a thread of its own, for the tests and benchmarks that
//! stand for both hosts in one process (iceoryx2 ports stay on the thread
//! that made them, so the bridge is opened on its thread).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use robochop_shared::messages::BridgeHealth;

use crate::{Bridge, BridgeConfig, BridgeError};

/// How long [`BridgeThread::start`] waits for the bridge to open.
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// A running bridge on its own thread; stopped and joined when dropped.
pub struct BridgeThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<BridgeHealth, BridgeError>>>,
}

impl BridgeThread {
    /// Opens a bridge of `config` on a new thread and returns once it is
    /// open (or failed to open, within [`OPEN_TIMEOUT`]).
    pub fn start(config: BridgeConfig) -> Result<Self, BridgeError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (opened_tx, opened_rx) = mpsc::channel();
        let flag = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name(format!("bridge-{:?}", config.side).to_lowercase())
            .spawn(move || {
                let mut bridge = match Bridge::open(&config) {
                    Ok(b) => {
                        let _ = opened_tx.send(Ok(()));
                        b
                    }
                    Err(e) => {
                        let _ = opened_tx.send(Err(e));
                        return Err(BridgeError::Stopped("it did not open".into()));
                    }
                };
                bridge.run(&flag, Duration::MAX, |_, _| {}, |_| {})?;
                Ok(bridge.health())
            })
            .map_err(|e| BridgeError::Stopped(format!("its thread did not start: {e}")))?;
        let thread = Self {
            stop,
            handle: Some(handle),
        };
        match opened_rx.recv_timeout(OPEN_TIMEOUT) {
            Ok(Ok(())) => Ok(thread),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(BridgeError::Stopped(format!(
                "it did not open within {} s",
                OPEN_TIMEOUT.as_secs()
            ))),
        }
    }

    /// Stops the bridge; its final counters.
    pub fn stop(mut self) -> Result<BridgeHealth, BridgeError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.handle.take() {
            Some(h) => h
                .join()
                .map_err(|_| BridgeError::Stopped("its thread panicked".into()))?,
            None => Err(BridgeError::Stopped("already stopped".into())),
        }
    }
}

impl Drop for BridgeThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
