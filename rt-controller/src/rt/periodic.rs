//! Cycle clocks for the control loop: a wall-clock [`PeriodicClock`] that
//! sleeps to absolute deadlines, and a [`SimulatedClock`] for lockstep runs.
//!
//! The loop is written against [`CycleClock`], so the same control code runs
//! at 1 kHz on the robot and as fast as possible (deterministically) against
//! the in-process plant.
//!
//! Both clocks are allocation-free, lock-free and make no system call other
//! than `clock_gettime`/`clock_nanosleep`, so `wait_next` is safe to call
//! inside the real-time cycle.

use std::time::Duration;

const NS_PER_S: u64 = 1_000_000_000;

/// What one call to [`CycleClock::wait_next`] observed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleTiming {
    /// Index of the deadline this cycle woke for, counted in periods since the
    /// clock started (the first cycle is 1). Skipped deadlines are counted, so
    /// `tick * period` is the cycle's nominal time.
    pub tick: u64,
    /// The deadline, in seconds since the clock started (`tick * period`).
    pub deadline_s: f64,
    /// Nominal time since the previous cycle: `(1 + missed) * period`, like
    /// libfranka's `period` argument (2 ms after one lost packet). Use it to
    /// integrate; it is free of wake-up jitter.
    pub dt_s: f64,
    /// How late the thread woke: actual wake time minus the deadline, in
    /// nanoseconds (always 0 on the simulated clock).
    pub wakeup_latency_ns: u64,
    /// Deadlines skipped because the previous cycle ran past them (0 normally).
    pub missed: u64,
}

/// A source of control cycles.
pub trait CycleClock {
    /// Waits until the next deadline and reports how the wait went. If the
    /// previous cycle overran one or more deadlines, those are skipped (and
    /// counted), never replayed in a burst.
    fn wait_next(&mut self) -> CycleTiming;
    /// Current time on this clock, in seconds since it started.
    fn now_s(&self) -> f64;
    /// Total deadlines missed (skipped) so far.
    fn overruns(&self) -> u64;
    /// The nominal period, in seconds.
    fn period_s(&self) -> f64;
}

/// Why a clock could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ClockError {
    /// A zero period, or one longer than u64 nanoseconds can hold.
    #[error("cycle period must be between 1 ns and about 584 years, got {0:?}")]
    BadPeriod(Duration),
}

fn period_ns(period: Duration) -> Result<u64, ClockError> {
    match u64::try_from(period.as_nanos()) {
        Ok(ns) if ns > 0 => Ok(ns),
        _ => Err(ClockError::BadPeriod(period)),
    }
}

/// Current `CLOCK_MONOTONIC` time in nanoseconds: the time base of
/// [`PeriodicClock`]. Allocation-free; use it to time the loop body.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always
    // exists on Linux, so the call cannot fail.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    // Monotonic time is non-negative.
    (ts.tv_sec as u64) * NS_PER_S + ts.tv_nsec as u64
}

/// Sleeps until the absolute `CLOCK_MONOTONIC` time `deadline_ns`.
///
/// Absolute deadlines (TIMER_ABSTIME) do not drift: time spent in the body,
/// and wake-up latency, are not added to the period. After a signal (EINTR)
/// the same absolute deadline is simply requested again.
fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec with tv_nsec < 1e9; the remaining
        // time pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // clock_nanosleep returns the error number (it does not set errno).
        if rc != libc::EINTR {
            // 0, or EINVAL/ENOTSUP that a valid timespec on CLOCK_MONOTONIC
            // cannot produce; return rather than spin.
            return;
        }
    }
}

/// A wall-clock cycle source sleeping with `clock_nanosleep(CLOCK_MONOTONIC,
/// TIMER_ABSTIME)` to absolute deadlines `origin + tick * period`.
///
/// The origin is set by the first [`CycleClock::wait_next`] call (so a clock
/// built on another thread, or long before the loop, does not start with a
/// pile of overruns); the first call then sleeps one period.
#[derive(Debug, Clone)]
pub struct PeriodicClock {
    period_ns: u64,
    origin_ns: u64,
    started: bool,
    tick: u64,
    overruns: u64,
}

impl PeriodicClock {
    /// A clock with the given period (1 ms for the 1 kHz loop).
    pub fn new(period: Duration) -> Result<Self, ClockError> {
        Ok(Self {
            period_ns: period_ns(period)?,
            origin_ns: 0,
            started: false,
            tick: 0,
            overruns: 0,
        })
    }

    /// The period in nanoseconds.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Absolute `CLOCK_MONOTONIC` time of the clock's origin (0 before the
    /// first `wait_next`).
    pub fn origin_ns(&self) -> u64 {
        self.origin_ns
    }

    /// Absolute `CLOCK_MONOTONIC` time of the last deadline waited for.
    pub fn last_deadline_ns(&self) -> u64 {
        self.origin_ns + self.tick * self.period_ns
    }
}

impl CycleClock for PeriodicClock {
    fn wait_next(&mut self) -> CycleTiming {
        let now = monotonic_ns();
        if !self.started {
            self.started = true;
            self.origin_ns = now;
            self.tick = 0;
        }
        let previous = self.tick;
        let mut tick = previous + 1;
        let mut missed = 0;
        let elapsed = now - self.origin_ns;
        if elapsed >= tick * self.period_ns {
            // The body ran past the next deadline (and maybe more). Skip to
            // the first deadline still in the future instead of returning
            // immediately for each missed one: a burst of late cycles would
            // only make the controller later still.
            let passed = elapsed / self.period_ns; // deadlines at or before now
            missed = passed - previous;
            tick = passed + 1;
        }
        self.overruns += missed;
        self.tick = tick;
        let deadline = self.origin_ns + tick * self.period_ns;
        sleep_until_ns(deadline);
        let woke = monotonic_ns();
        CycleTiming {
            tick,
            deadline_s: (tick * self.period_ns) as f64 / NS_PER_S as f64,
            dt_s: ((tick - previous) * self.period_ns) as f64 / NS_PER_S as f64,
            wakeup_latency_ns: woke.saturating_sub(deadline),
            missed,
        }
    }

    fn now_s(&self) -> f64 {
        if !self.started {
            return 0.0;
        }
        (monotonic_ns() - self.origin_ns) as f64 / NS_PER_S as f64
    }

    fn overruns(&self) -> u64 {
        self.overruns
    }

    fn period_s(&self) -> f64 {
        self.period_ns as f64 / NS_PER_S as f64
    }
}

/// A simulated cycle source for lockstep runs: each `wait_next` advances
/// simulated time by exactly one period, without sleeping.
///
/// Time is kept as an integer tick count, so `now_s` after `n` cycles is
/// exactly `n * period` (no floating-point drift).
#[derive(Debug, Clone)]
pub struct SimulatedClock {
    period_ns: u64,
    tick: u64,
    overruns: u64,
    pending_miss: u64,
}

impl SimulatedClock {
    /// A simulated clock with the given period, at time 0.
    pub fn new(period: Duration) -> Result<Self, ClockError> {
        Ok(Self {
            period_ns: period_ns(period)?,
            tick: 0,
            overruns: 0,
            pending_miss: 0,
        })
    }

    /// Makes the next `wait_next` report `deadlines` missed deadlines (and
    /// skip them), as the wall clock would after a long cycle: lets lockstep
    /// tests exercise the controller's overrun handling deterministically.
    pub fn miss_next(&mut self, deadlines: u64) {
        self.pending_miss = self.pending_miss.saturating_add(deadlines);
    }

    /// Cycles (deadlines, skipped ones included) since the start.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Current simulated time in nanoseconds.
    pub fn now_ns(&self) -> u64 {
        self.tick * self.period_ns
    }
}

impl CycleClock for SimulatedClock {
    fn wait_next(&mut self) -> CycleTiming {
        let missed = std::mem::take(&mut self.pending_miss);
        let previous = self.tick;
        self.tick = previous + 1 + missed;
        self.overruns += missed;
        CycleTiming {
            tick: self.tick,
            deadline_s: self.now_s(),
            dt_s: ((1 + missed) * self.period_ns) as f64 / NS_PER_S as f64,
            wakeup_latency_ns: 0,
            missed,
        }
    }

    fn now_s(&self) -> f64 {
        self.now_ns() as f64 / NS_PER_S as f64
    }

    fn overruns(&self) -> u64 {
        self.overruns
    }

    fn period_s(&self) -> f64 {
        self.period_ns as f64 / NS_PER_S as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_period_is_rejected() {
        assert!(PeriodicClock::new(Duration::ZERO).is_err());
        assert!(SimulatedClock::new(Duration::ZERO).is_err());
    }

    #[test]
    fn monotonic_advances() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a);
    }

    #[test]
    fn simulated_miss_skips() {
        let mut c = SimulatedClock::new(Duration::from_millis(1)).expect("1 ms is valid");
        c.wait_next();
        c.miss_next(3);
        let t = c.wait_next();
        assert_eq!(t.missed, 3);
        assert_eq!(t.tick, 5);
        assert_eq!(c.overruns(), 3);
        assert_eq!(t.dt_s, 0.004);
    }
}
