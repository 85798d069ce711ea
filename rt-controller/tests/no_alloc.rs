//! Proof that the real-time path does not touch the heap.
//!
//! This test binary installs `assert_no_alloc`'s `AllocDisabler` as its
//! global allocator. Inside `assert_no_alloc(|| ...)` every allocation and
//! deallocation on that thread is a violation. The dev-dependency turns on
//! `warn_debug` + `warn_release`, so a violation is *counted* (and the
//! allocation still served) instead of aborting the process: that lets
//! [`assert_no_alloc_in`] turn violations into an ordinary test failure and
//! lets the negative control below prove the guard really fires. The checks
//! are on in release builds too (`default-features = false` drops
//! `disable_release`), so `cargo test --release` checks the optimised code.
//!
//! # Adding a loop body
//! Build everything the body needs outside the guard (start-up may
//! allocate), then run many cycles inside it:
//!
//! ```ignore
//! let mut state = build_state();            // allocates: fine
//! assert_no_alloc_in(|| {
//!     for _ in 0..10_000 { cycle(&mut state); }
//! });
//! drop(state);                              // frees: outside the guard
//! ```

use std::hint::black_box;
use std::time::Duration;

use assert_no_alloc::{AllocDisabler, assert_no_alloc, violation_count};
use robochop_rt::rt::handoff::{mailbox_with, telemetry_channel};
use robochop_rt::rt::latency::{LatencyStats, latency_intervals};
use robochop_rt::rt::periodic::{CycleClock, PeriodicClock, SimulatedClock, monotonic_ns};

/// The violation counter is global, and the negative controls violate on
/// purpose: tests in this binary take this lock so they never overlap.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

#[global_allocator]
static ALLOCATOR: AllocDisabler = AllocDisabler;

/// Runs `f` with heap (de)allocation forbidden on this thread and panics,
/// after the guarded region has ended, if `f` allocated or freed anything.
///
/// Reusable for any RT body: the panic happens outside the guard, so the
/// panic machinery's own allocations are not counted.
pub fn assert_no_alloc_in<F: FnOnce() -> R, R>(f: F) -> R {
    let before = violation_count();
    let r = assert_no_alloc(f);
    let violations = violation_count() - before;
    assert_eq!(
        violations, 0,
        "{violations} heap (de)allocation(s) inside a no-alloc region"
    );
    r
}

#[test]
fn negative_control_guard_catches_an_allocation() {
    let _serial = serial();
    let before = violation_count();
    let caught = std::panic::catch_unwind(|| {
        assert_no_alloc_in(|| {
            let v: Vec<u8> = Vec::with_capacity(10);
            black_box(&v);
        })
    });
    assert!(caught.is_err(), "the guard missed a Vec::with_capacity(10)");
    // Allocation and deallocation of the Vec: two violations.
    assert_eq!(violation_count() - before, 2);

    // A Box dropped inside the guard (allocated outside) is caught too: the
    // RT thread must not free either.
    let boxed = Box::new([0u8; 64]);
    let before = violation_count();
    let caught = std::panic::catch_unwind(move || assert_no_alloc_in(move || drop(boxed)));
    assert!(caught.is_err(), "the guard missed a deallocation");
    assert_eq!(violation_count() - before, 1);
}

#[test]
fn guard_passes_allocation_free_code() {
    let _serial = serial();
    let x = assert_no_alloc_in(|| (0..1000u64).map(black_box).sum::<u64>());
    assert_eq!(x, 499_500);
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Command {
    seq: u64,
    pose: [f64; 7],
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    tick: u64,
    tau: [f64; 7],
}

#[test]
fn rt_cycle_primitives_do_not_allocate() {
    let _serial = serial();
    const CYCLES: u64 = 5_000;

    // Start-up: everything that allocates.
    let mut stats = LatencyStats::new();
    let (mut recorder, mut collector) = latency_intervals(3);
    let mut clock = SimulatedClock::new(Duration::from_millis(1)).expect("1 ms");
    let (mut cmd_tx, mut cmd_rx) = telemetry_channel::<Command>(64);
    let mut latest = Command {
        seq: 0,
        pose: [0.0; 7],
    };
    let (mut direct_tx, mut direct_rx) = telemetry_channel::<Command>(64);
    // Small capacity so the drop-when-full path runs too.
    let (mut tel_tx, mut tel_rx) = telemetry_channel::<Sample>(8);
    let (mut traj_writer, mut traj_reader) = mailbox_with(3, || Box::new([0.0f64; 10_000]));

    let mut received = 0u64;
    let mut swaps = 0u64;
    for chunk in 0..(CYCLES / 100) {
        // Non-RT side, outside the guard: post commands and a trajectory.
        for i in 0..3 {
            let c = Command {
                seq: chunk * 3 + i,
                pose: [i as f64; 7],
            };
            let _ = cmd_tx.try_send(c);
            let _ = direct_tx.try_send(c);
        }
        if let Some(mut buf) = traj_writer.acquire() {
            buf.fill(chunk as f64);
            traj_writer.publish(buf).expect("own buffer");
        }

        // RT side: 100 cycles per chunk, guarded.
        assert_no_alloc_in(|| {
            for _ in 0..100 {
                let t0 = monotonic_ns();
                let timing = clock.wait_next();
                while let Some(c) = cmd_rx.try_recv() {
                    latest = c;
                }
                while let Some(c) = direct_rx.try_recv() {
                    received += black_box(c).seq.min(1);
                }
                if traj_reader.refresh() {
                    swaps += 1;
                }
                let setpoint = traj_reader
                    .current()
                    .map_or(0.0, |t| t[(timing.tick % 10_000) as usize]);
                let tau = [latest.pose[0] + setpoint; 7];
                tel_tx.try_send(Sample {
                    tick: timing.tick,
                    tau,
                });
                let compute = monotonic_ns() - t0;
                stats.record_cycle(&timing, compute);
                stats.record_wakeup_ns(u64::MAX); // saturating path
                recorder.record_cycle(&timing, compute);
                if timing.tick.is_multiple_of(500) {
                    recorder.rotate();
                }
            }
        });

        // Non-RT side again.
        black_box(tel_rx.drain().count());
        collector.collect();
    }

    assert_eq!(clock.overruns(), 0);
    assert!(received > 0 && swaps > 0);
    assert!(
        tel_tx.dropped() > 0,
        "the drop-when-full path must have run"
    );
    let report = stats.summary();
    assert_eq!(report.wakeup.count, 2 * CYCLES);
    assert_eq!(report.wakeup_saturated, CYCLES);
    let total = collector.finish(recorder);
    assert_eq!(total.compute_summary().count, CYCLES);
}

#[test]
fn periodic_clock_wait_does_not_allocate() {
    let _serial = serial();
    let mut clock = PeriodicClock::new(Duration::from_micros(200)).expect("200 us");
    let mut stats = LatencyStats::new();
    assert_no_alloc_in(|| {
        for _ in 0..50 {
            let t = clock.wait_next();
            stats.record_cycle(&t, 0);
            black_box(clock.now_s());
        }
    });
    assert_eq!(stats.wakeup_summary().count, 50);
}
