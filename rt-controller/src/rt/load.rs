//! CPU and memory load for latency benchmarks: the control loop's wake-up
//! latency only means something when measured next to a busy machine (the
//! vision host runs YOLO/SAM on the same workstation).
//!
//! Each worker thread does floating-point work and streams through its share
//! of a large buffer one cache line at a time, so it both occupies a core and
//! evicts the RT thread's data from the shared caches.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;

/// Bytes between touched words: one 64-byte cache line.
const LINE_WORDS: usize = 64 / std::mem::size_of::<u64>();
/// Cache lines touched between checks of the stop flag (~64 KiB of memory),
/// so stopping is quick without checking the atomic per line.
const LINES_PER_CHECK: usize = 1024;

/// Running load threads; dropping the handle stops and joins them.
#[derive(Debug)]
pub struct LoadGenerator {
    stop: Arc<AtomicBool>,
    work: Arc<AtomicU64>,
    threads: Vec<JoinHandle<()>>,
}

impl LoadGenerator {
    /// Starts `threads` workers sharing `memory_bytes` of buffer (each gets an
    /// equal share, at least one cache line). `threads == 0` starts nothing.
    pub fn start(threads: usize, memory_bytes: usize) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let work = Arc::new(AtomicU64::new(0));
        let words = (memory_bytes / threads.max(1) / std::mem::size_of::<u64>()).max(LINE_WORDS);
        let mut generator = Self {
            stop,
            work,
            threads: Vec::with_capacity(threads),
        };
        for i in 0..threads {
            let stop = Arc::clone(&generator.stop);
            let work = Arc::clone(&generator.work);
            let handle = std::thread::Builder::new()
                .name(format!("rt-load-{i}"))
                // On error `generator` is dropped, which stops the threads
                // already started.
                .spawn(move || worker(i, words, &stop, &work))?;
            generator.threads.push(handle);
        }
        Ok(generator)
    }

    /// Worker threads running.
    pub fn threads(&self) -> usize {
        self.threads.len()
    }

    /// Work units done so far (one unit = `LINES_PER_CHECK` cache lines with
    /// their floating-point work); shows the load is really running.
    pub fn work_done(&self) -> u64 {
        self.work.load(Ordering::Relaxed)
    }

    /// Stops and joins the workers (same as dropping the handle).
    pub fn stop(self) {}
}

impl Drop for LoadGenerator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            // A panicked worker has stopped already; nothing more to do.
            let _ = t.join();
        }
    }
}

fn worker(seed: usize, words: usize, stop: &AtomicBool, work: &AtomicU64) {
    // Written once in full, so every page is really backed by memory.
    let mut buf = vec![seed as u64; words];
    let mut x = 1.0 + seed as f64 * 1e-3;
    let mut line = 0usize;
    while !stop.load(Ordering::Relaxed) {
        for _ in 0..LINES_PER_CHECK {
            let i = line * LINE_WORDS;
            // Floating-point work the compiler cannot fold away ...
            x = (x * 1.000_000_1 + 1e-9).sqrt() + 0.5;
            // ... and a read-modify-write of one cache line.
            buf[i] = buf[i]
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(x.to_bits());
            line += 1;
            if line * LINE_WORDS >= words {
                line = 0;
            }
        }
        std::hint::black_box(&mut buf);
        work.fetch_add(1, Ordering::Relaxed);
    }
    std::hint::black_box(x);
}
