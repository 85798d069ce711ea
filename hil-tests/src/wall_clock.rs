//! A periodic wall-clock timer for `plant-sim`: sleeps to absolute deadlines
//! on `CLOCK_MONOTONIC`, so the period does not drift with the work done in
//! each cycle, and skips missed cycles instead of bursting to catch up.
//!
//! libc is called directly because std's `thread::sleep` takes a relative
//! duration and would accumulate the cycle's compute time as drift.

use std::time::Duration;

/// Nanoseconds in a second.
const NS_PER_S: i64 = 1_000_000_000;

fn now() -> libc::timespec {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts
}

fn to_ns(ts: &libc::timespec) -> i64 {
    ts.tv_sec * NS_PER_S + ts.tv_nsec
}

fn from_ns(ns: i64) -> libc::timespec {
    libc::timespec {
        tv_sec: ns / NS_PER_S,
        tv_nsec: ns % NS_PER_S,
    }
}

/// Monotonic time in nanoseconds.
pub fn monotonic_ns() -> i64 {
    to_ns(&now())
}

/// Ask for SCHED_FIFO at `priority` for the calling thread, as the real
/// robot's own controller runs hard real time. Returns why not, if refused
/// (no privileges, no RT kernel support); the plant then runs as a normal
/// thread, which is fine on an idle machine.
pub fn try_fifo_priority(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// A fixed-period timer.
#[derive(Debug)]
pub struct PeriodicTimer {
    period_ns: i64,
    next_ns: i64,
    overruns: u64,
}

impl PeriodicTimer {
    /// A timer whose first deadline is one period from now.
    pub fn new(period: Duration) -> Self {
        let period_ns = i64::try_from(period.as_nanos()).unwrap_or(i64::MAX).max(1);
        Self {
            period_ns,
            next_ns: monotonic_ns() + period_ns,
            overruns: 0,
        }
    }

    /// The next deadline, in [`monotonic_ns`] nanoseconds.
    pub fn next_deadline_ns(&self) -> i64 {
        self.next_ns
    }

    /// Cycles whose deadline had already passed when the timer was waited on.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Sleep until the next deadline. If one or more deadlines have already
    /// passed, count them as overruns and move to the next future deadline.
    /// Returns the wake-up latency (how late the thread woke), nanoseconds.
    pub fn wait(&mut self) -> i64 {
        let now_ns = monotonic_ns();
        if now_ns > self.next_ns {
            let missed = (now_ns - self.next_ns) / self.period_ns + 1;
            self.overruns += missed as u64;
            self.next_ns += missed * self.period_ns;
        }
        let deadline = from_ns(self.next_ns);
        loop {
            // SAFETY: `deadline` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &deadline,
                    std::ptr::null_mut(),
                )
            };
            if rc != libc::EINTR {
                break;
            }
        }
        let late = monotonic_ns() - self.next_ns;
        self.next_ns += self.period_ns;
        late
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_at_the_period_on_average() {
        let mut t = PeriodicTimer::new(Duration::from_millis(2));
        let start = monotonic_ns();
        for _ in 0..20 {
            t.wait();
        }
        let elapsed_ms = (monotonic_ns() - start) as f64 / 1e6;
        // 20 periods of 2 ms: at least 38 ms (first deadline is one period out).
        assert!(elapsed_ms >= 38.0, "{elapsed_ms} ms");
    }

    #[test]
    fn missed_deadlines_are_skipped_not_burst() {
        let mut t = PeriodicTimer::new(Duration::from_millis(1));
        std::thread::sleep(Duration::from_millis(10));
        t.wait();
        assert!(t.overruns() >= 5, "{}", t.overruns());
        // The next deadline lies in the future: no burst of catch-up cycles.
        assert!(t.next_ns > monotonic_ns() - t.period_ns);
    }
}
