//! Real-time runtime for the 1 kHz control thread.
//!
//! The rules (DESIGN.md, "Real-time rules for the control thread"): after
//! start-up the control thread does no heap allocation, takes no locks, makes
//! no blocking system call, does no I/O and formats no log messages. This
//! module provides the pieces that make that possible:
//!
//! * [`realtime_config`]: PREEMPT_RT check, `mlockall`, SCHED_FIFO, affinity,
//!   stack prefaulting, enforce-or-warn like libfranka's `RealtimeConfig`.
//! * [`periodic`]: absolute-deadline cycle clock (and a simulated one for
//!   lockstep) behind the [`CycleClock`] trait, with overrun skipping.
//! * [`latency`]: preallocated HDR histograms of wake-up latency and compute
//!   time, and a lock-free way to get them off the RT thread.
//! * [`handoff`]: typed SPSC rings between RT and non-RT threads, and a
//!   mailbox that moves large preallocated buffers by ownership.
//! * [`load`]: a CPU and memory load generator for latency benchmarks.
//! * [`spawn_rt_thread`]: a thread with a big stack that applies a
//!   [`RealtimeConfig`] before running the loop.
//!
//! The no-allocation rule is checked in `tests/no_alloc.rs` with
//! `assert_no_alloc`'s global allocator; [`no_alloc`] re-exports that crate
//! so the binary can install the same guard in production (where a violation
//! aborts).

pub mod handoff;
pub mod latency;
pub mod load;
pub mod periodic;
pub mod realtime_config;

/// The `assert_no_alloc` crate (built with its checks on in release too):
/// install `no_alloc::AllocDisabler` as the `#[global_allocator]` and wrap
/// the loop body in `no_alloc::assert_no_alloc(|| ...)`.
pub use assert_no_alloc as no_alloc;

pub use handoff::{
    MailboxBuffer, MailboxReader, MailboxWriter, TelemetryReceiver, TelemetrySender, mailbox_with,
    telemetry_channel,
};
pub use latency::{
    IntervalCollector, IntervalRecorder, LatencyReport, LatencyStats, LatencySummary,
    latency_intervals,
};
pub use load::LoadGenerator;
pub use periodic::{
    ClockError, CycleClock, CycleTiming, PeriodicClock, SimulatedClock, monotonic_ns,
};
pub use realtime_config::{
    RealtimeConfig, RealtimeError, RealtimeMode, RealtimeReport, detect_preempt_rt,
};

use std::sync::mpsc;
use std::thread::{self, JoinHandle};

/// Stack size of a real-time thread: large, so the loop never grows into an
/// unmapped page, and all of it locked by `mlockall`.
pub const RT_THREAD_STACK_BYTES: usize = 8 * 1024 * 1024;

/// Stack kept free beyond the prefaulted part (for the set-up code itself).
const STACK_MARGIN_BYTES: usize = 1024 * 1024;

/// Handle of a thread started by [`spawn_rt_thread`].
#[derive(Debug)]
pub struct RtThread<R> {
    // `None` only when the set-up failed, and then no `RtThread` is returned.
    inner: JoinHandle<Option<R>>,
}

impl<R> RtThread<R> {
    /// Waits for the thread and returns its body's value; `Err` carries the
    /// panic payload if the body panicked.
    pub fn join(self) -> thread::Result<R> {
        match self.inner.join()? {
            Some(r) => Ok(r),
            // Not reachable: `spawn_rt_thread` returns an RtThread only after
            // the set-up succeeded, and then the body's value is `Some`.
            None => Err(Box::new("real-time thread set-up failed")),
        }
    }

    /// The underlying thread (name, id, unpark).
    pub fn thread(&self) -> &thread::Thread {
        self.inner.thread()
    }

    /// True once the thread has finished.
    pub fn is_finished(&self) -> bool {
        self.inner.is_finished()
    }
}

/// Spawns a thread named `name` with a large stack, applies `config` inside
/// it (so scheduling and affinity apply to that thread), logs the outcome
/// with `tracing` (start-up, before the body), then runs `body` with the
/// report.
///
/// Waits until the set-up is done: in `Enforce` mode a failed set-up is
/// returned here as the error and `body` never runs. The stack is
/// [`RT_THREAD_STACK_BYTES`], or more if `prefault_stack_bytes` needs it.
pub fn spawn_rt_thread<F, R>(
    name: &str,
    config: &RealtimeConfig,
    body: F,
) -> Result<RtThread<R>, RealtimeError>
where
    F: FnOnce(RealtimeReport) -> R + Send + 'static,
    R: Send + 'static,
{
    config.validate()?;
    let config = config.clone();
    let thread_name = name.to_owned();
    let stack = RT_THREAD_STACK_BYTES.max(config.prefault_stack_bytes + STACK_MARGIN_BYTES);
    let (tx, rx) = mpsc::sync_channel::<Result<(), RealtimeError>>(1);
    let inner = thread::Builder::new()
        .name(thread_name.clone())
        .stack_size(stack)
        .spawn(move || match config.apply_to_current_thread() {
            Ok(report) => {
                report.log(&thread_name);
                // The spawner may have given up only by panicking; ignore.
                let _ = tx.send(Ok(()));
                drop(tx);
                Some(body(report))
            }
            Err(e) => {
                let _ = tx.send(Err(e));
                None
            }
        })
        .map_err(|source| RealtimeError::Spawn {
            name: name.to_owned(),
            source,
        })?;
    match rx.recv() {
        Ok(Ok(())) => Ok(RtThread { inner }),
        Ok(Err(e)) => {
            let _ = inner.join();
            Err(e)
        }
        Err(mpsc::RecvError) => {
            let _ = inner.join();
            Err(RealtimeError::ThreadDied {
                name: name.to_owned(),
            })
        }
    }
}
