//! Wake-up latency and compute-time statistics of the control loop in
//! preallocated HDR histograms.
//!
//! Recording is O(1), lock-free and never allocates: the histograms are
//! created once with fixed bounds (1 ns .. 10 s, 3 significant digits, about
//! 120 KiB each) and out-of-range values are clamped into those bounds
//! (counted separately), so a record can never trigger a resize.
//!
//! # Getting the numbers off the RT thread
//! Percentiles are *not* computed on the RT thread: `value_at_quantile` walks
//! the whole counts array (some 15 000 buckets), tens of microseconds that do
//! not belong in a 1 ms cycle. Two ways out, both lock-free:
//!
//! * At the end of a run the RT thread returns its [`LatencyStats`] (e.g. as
//!   the value of [`crate::rt::spawn_rt_thread`]'s body) and the caller
//!   calls [`LatencyStats::summary`].
//! * During a run, [`latency_intervals`] gives the RT thread an
//!   [`IntervalRecorder`] that, when asked to [`IntervalRecorder::rotate`]
//!   (say once a second), swaps its whole histogram pair for an empty one
//!   through a [`crate::rt::handoff`] mailbox: O(1), nothing copied or
//!   allocated. The non-RT [`IntervalCollector`] merges the intervals into a
//!   running total, summarises them and sends the reset buffers back. If no
//!   empty buffer is back yet, the recorder keeps accumulating, so no sample
//!   is ever lost.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use super::handoff::{MailboxBuffer, MailboxReader, MailboxWriter, mailbox_with};
use super::periodic::CycleTiming;

/// Lowest value the histograms distinguish, in ns.
pub const HISTOGRAM_LOW_NS: u64 = 1;
/// Highest value the histograms track, in ns (10 ms = ten 1 kHz cycles;
/// anything longer is a failure, not a latency).
pub const HISTOGRAM_HIGH_NS: u64 = 10_000_000;
/// Significant decimal digits kept (0.1 % resolution).
pub const HISTOGRAM_SIGFIG: u8 = 3;

/// Percentiles of one histogram, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LatencySummary {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest value recorded (clamped to 10 ms).
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Values recorded.
    pub count: u64,
}

impl LatencySummary {
    /// The summary of a histogram of nanoseconds.
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let us = |ns: u64| ns as f64 / 1_000.0;
        Self {
            p50_us: us(h.value_at_quantile(0.50)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            mean_us: h.mean() / 1_000.0,
            count: h.len(),
        }
    }
}

/// Summary of a [`LatencyStats`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LatencyReport {
    /// Wake-up latency: actual wake time minus deadline.
    pub wakeup: LatencySummary,
    /// Compute time of the loop body.
    pub compute: LatencySummary,
    /// Deadlines missed (skipped) as recorded with [`LatencyStats::record_missed`].
    pub missed_deadlines: u64,
    /// Wake-up values above 10 ms, recorded as 10 ms.
    pub wakeup_saturated: u64,
    /// Compute values above 10 ms, recorded as 10 ms.
    pub compute_saturated: u64,
}

/// Wake-up latency and compute time histograms, owned by the RT thread.
#[derive(Debug, Clone)]
pub struct LatencyStats {
    wakeup: Histogram<u64>,
    compute: Histogram<u64>,
    missed: u64,
    wakeup_saturated: u64,
    compute_saturated: u64,
}

impl Default for LatencyStats {
    fn default() -> Self {
        Self::new()
    }
}

fn new_histogram() -> Histogram<u64> {
    // Constant, valid bounds (low >= 1, high >= 2 * low, sigfig <= 5): this
    // cannot fail, whatever the input.
    let mut h = Histogram::new_with_bounds(HISTOGRAM_LOW_NS, HISTOGRAM_HIGH_NS, HISTOGRAM_SIGFIG)
        .expect("constant histogram bounds are valid");
    // Already off for new_with_bounds; stated because recording relies on it.
    h.auto(false);
    h
}

impl LatencyStats {
    /// Allocates both histograms (start-up only).
    pub fn new() -> Self {
        Self {
            wakeup: new_histogram(),
            compute: new_histogram(),
            missed: 0,
            wakeup_saturated: 0,
            compute_saturated: 0,
        }
    }

    /// Records a wake-up latency. O(1), never allocates; values above 10 ms
    /// are recorded as 10 ms and counted as saturated.
    pub fn record_wakeup_ns(&mut self, ns: u64) {
        if ns > HISTOGRAM_HIGH_NS {
            self.wakeup_saturated += 1;
        }
        self.wakeup.saturating_record(ns);
    }

    /// Records a compute time. O(1), never allocates; saturates like
    /// [`Self::record_wakeup_ns`].
    pub fn record_compute_ns(&mut self, ns: u64) {
        if ns > HISTOGRAM_HIGH_NS {
            self.compute_saturated += 1;
        }
        self.compute.saturating_record(ns);
    }

    /// Adds missed deadlines to the count.
    pub fn record_missed(&mut self, deadlines: u64) {
        self.missed = self.missed.saturating_add(deadlines);
    }

    /// Records one cycle: its wake-up latency and missed deadlines from
    /// `timing`, and the body's compute time.
    pub fn record_cycle(&mut self, timing: &CycleTiming, compute_ns: u64) {
        self.record_wakeup_ns(timing.wakeup_latency_ns);
        self.record_compute_ns(compute_ns);
        self.record_missed(timing.missed);
    }

    /// Wake-up latency percentiles. Walks the histogram: not on the RT path.
    pub fn wakeup_summary(&self) -> LatencySummary {
        LatencySummary::of(&self.wakeup)
    }

    /// Compute-time percentiles. Walks the histogram: not on the RT path.
    pub fn compute_summary(&self) -> LatencySummary {
        LatencySummary::of(&self.compute)
    }

    /// Both summaries and the counters. Not on the RT path.
    pub fn summary(&self) -> LatencyReport {
        LatencyReport {
            wakeup: self.wakeup_summary(),
            compute: self.compute_summary(),
            missed_deadlines: self.missed,
            wakeup_saturated: self.wakeup_saturated,
            compute_saturated: self.compute_saturated,
        }
    }

    /// Adds `other`'s counts to these. Not on the RT path.
    pub fn merge(&mut self, other: &LatencyStats) {
        // Both sides have the same fixed bounds and hold only clamped values,
        // so `add` cannot run out of range.
        let w = self.wakeup.add(&other.wakeup);
        let c = self.compute.add(&other.compute);
        debug_assert!(w.is_ok() && c.is_ok(), "same-bounds histogram add failed");
        self.missed = self.missed.saturating_add(other.missed);
        self.wakeup_saturated += other.wakeup_saturated;
        self.compute_saturated += other.compute_saturated;
    }

    /// Clears all counts. Allocation-free but O(buckets) (a ~240 KiB memset):
    /// do it off the RT thread, as [`IntervalCollector`] does.
    pub fn reset(&mut self) {
        self.wakeup.reset();
        self.compute.reset();
        self.missed = 0;
        self.wakeup_saturated = 0;
        self.compute_saturated = 0;
    }

    /// The wake-up histogram, for detailed analysis or plots.
    pub fn wakeup_histogram(&self) -> &Histogram<u64> {
        &self.wakeup
    }

    /// The compute-time histogram.
    pub fn compute_histogram(&self) -> &Histogram<u64> {
        &self.compute
    }
}

/// Creates the RT recorder and non-RT collector of interval statistics with
/// `buffers` preallocated [`LatencyStats`] (at least 2: one being recorded,
/// one in flight; 3 is comfortable).
pub fn latency_intervals(buffers: usize) -> (IntervalRecorder, IntervalCollector) {
    let (mut writer, reader) = mailbox_with(buffers.max(2), || Box::new(LatencyStats::new()));
    let current = match writer.acquire() {
        Some(b) => b,
        None => unreachable!("a fresh mailbox holds at least two buffers"),
    };
    (
        IntervalRecorder {
            current,
            writer,
            deferred: 0,
        },
        IntervalCollector {
            reader,
            total: LatencyStats::new(),
            last: None,
            intervals: 0,
        },
    )
}

/// RT side: records into the current interval and hands full intervals over.
#[derive(Debug)]
pub struct IntervalRecorder {
    current: MailboxBuffer<LatencyStats>,
    writer: MailboxWriter<LatencyStats>,
    deferred: u64,
}

impl IntervalRecorder {
    /// The statistics being recorded now (record through this).
    pub fn stats(&mut self) -> &mut LatencyStats {
        &mut self.current
    }

    /// Records one cycle into the current interval.
    pub fn record_cycle(&mut self, timing: &CycleTiming, compute_ns: u64) {
        self.current.record_cycle(timing, compute_ns);
    }

    /// Hands the current interval to the collector and starts an empty one.
    /// O(1), never blocks or allocates. False when no empty buffer has come
    /// back yet: the interval keeps accumulating and goes with the next
    /// rotation.
    pub fn rotate(&mut self) -> bool {
        let Some(fresh) = self.writer.acquire() else {
            self.deferred += 1;
            return false;
        };
        let full = std::mem::replace(&mut self.current, fresh);
        match self.writer.publish(full) {
            Ok(()) => true,
            Err(full) => {
                // Unreachable: the buffer is this mailbox's own and the ring
                // is sized to the pool. Keep the data, and leak the spare
                // rather than free it on the RT thread.
                let fresh = std::mem::replace(&mut self.current, full);
                std::mem::forget(fresh);
                false
            }
        }
    }

    /// Rotations that found no empty buffer.
    pub fn deferred_rotations(&self) -> u64 {
        self.deferred
    }
}

/// Non-RT side: merges intervals into a running total.
#[derive(Debug)]
pub struct IntervalCollector {
    reader: MailboxReader<LatencyStats>,
    total: LatencyStats,
    last: Option<LatencyReport>,
    intervals: u64,
}

impl IntervalCollector {
    /// Takes every interval posted so far: merges it into the total, keeps
    /// its summary as the last interval, resets it and sends it back.
    /// Returns how many intervals were collected.
    pub fn collect(&mut self) -> usize {
        let mut n = 0;
        while let Some(mut interval) = self.reader.take() {
            self.total.merge(&interval);
            self.last = Some(interval.summary());
            interval.reset();
            // Own buffer: cannot be refused. Dropping here (non-RT) would be
            // harmless anyway.
            let _ = self.reader.release(interval);
            n += 1;
        }
        self.intervals += n as u64;
        n
    }

    /// Everything collected so far.
    pub fn total(&self) -> &LatencyStats {
        &self.total
    }

    /// Summary of the most recently collected interval.
    pub fn last_interval(&self) -> Option<&LatencyReport> {
        self.last.as_ref()
    }

    /// Intervals collected so far.
    pub fn intervals(&self) -> u64 {
        self.intervals
    }

    /// At the end of a run: collects what is posted, adds the recorder's
    /// unfinished interval (move the recorder out of the RT thread first) and
    /// returns the total.
    pub fn finish(mut self, recorder: IntervalRecorder) -> LatencyStats {
        self.collect();
        self.total.merge(&recorder.current);
        self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_summary_is_zero() {
        let s = LatencyStats::new().summary();
        assert_eq!(s.wakeup.count, 0);
        assert_eq!(s.compute.p99_us, 0.0);
    }

    #[test]
    fn saturation_is_counted() {
        let mut s = LatencyStats::new();
        s.record_wakeup_ns(0);
        s.record_wakeup_ns(u64::MAX);
        s.record_compute_ns(HISTOGRAM_HIGH_NS + 1);
        let r = s.summary();
        assert_eq!(r.wakeup.count, 2);
        assert_eq!(r.wakeup_saturated, 1);
        assert_eq!(r.compute_saturated, 1);
        assert!(r.wakeup.max_us <= HISTOGRAM_HIGH_NS as f64 / 1000.0 * 1.001);
    }
}
