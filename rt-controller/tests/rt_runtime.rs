//! Behaviour of the real-time runtime (`robochop_rt::rt`): clocks, latency
//! statistics, real-time set-up in both modes, configuration parsing and the
//! handoff channels.

use std::time::Duration;

use robochop_rt::rt::handoff::{mailbox_with, telemetry_channel};
use robochop_rt::rt::latency::{LatencyStats, latency_intervals};
use robochop_rt::rt::load::LoadGenerator;
use robochop_rt::rt::periodic::{CycleClock, PeriodicClock, SimulatedClock, monotonic_ns};
use robochop_rt::rt::realtime_config::{
    RealtimeConfig, RealtimeError, RealtimeMode, SYS_KERNEL_REALTIME, detect_preempt_rt,
};
use robochop_rt::rt::spawn_rt_thread;

const MS: Duration = Duration::from_millis(1);

/// Ignore-mode config used to run the wall-clock tests: on a machine that
/// allows it the thread gets SCHED_FIFO, which keeps the timing tests stable
/// on a busy 2-core box; elsewhere it runs as a normal thread. No mlockall:
/// it would lock the whole test process.
fn test_rt_config() -> RealtimeConfig {
    RealtimeConfig {
        mode: RealtimeMode::Ignore,
        lock_memory: false,
        ..RealtimeConfig::default()
    }
}

#[test]
fn periodic_clock_runs_at_1khz() {
    let handle = spawn_rt_thread("rt-test-1khz", &test_rt_config(), |_report| {
        let mut clock = PeriodicClock::new(MS).expect("1 ms period");
        let first = clock.wait_next();
        let start = monotonic_ns();
        let mut max_latency = 0;
        for _ in 0..300 {
            let t = clock.wait_next();
            max_latency = max_latency.max(t.wakeup_latency_ns);
        }
        let elapsed = monotonic_ns() - start;
        (first, elapsed, clock.overruns(), max_latency, clock.now_s())
    })
    .expect("ignore mode never fails");
    let (first, elapsed_ns, overruns, max_latency, now_s) = handle.join().expect("no panic");
    assert_eq!(first.tick, 1);
    assert_eq!(first.missed, 0);
    // Absolute deadlines: 300 cycles (plus any skipped deadlines) take
    // exactly that many periods, give or take the last wake-up latency.
    let periods = 300 + overruns;
    let mean_ms = elapsed_ns as f64 / 1e6 / periods as f64;
    assert!(
        (0.97..1.05).contains(&mean_ms),
        "mean period {mean_ms} ms over {periods} periods (overruns {overruns}, max latency {max_latency} ns)"
    );
    // A loaded non-RT machine misses deadlines (166 of 466 with a soak and
    // the test suite beside it); the clock must still run more cycles than
    // it skips. Overrun figures are `robochop bench loop`'s, not a test's.
    assert!(overruns < 300, "overruns {overruns}");
    assert!(now_s >= 0.3, "clock time {now_s}");
}

#[test]
fn periodic_clock_skips_after_an_overrun() {
    let handle = spawn_rt_thread("rt-test-overrun", &test_rt_config(), |_report| {
        let mut clock = PeriodicClock::new(MS).expect("1 ms period");
        let mut slow = None;
        for i in 0..100 {
            let t = clock.wait_next();
            if i == 50 {
                let before = clock.overruns();
                std::thread::sleep(Duration::from_millis(5));
                let body_end = monotonic_ns();
                let after = clock.wait_next();
                slow = Some((t, before, body_end, after, clock.last_deadline_ns()));
            }
        }
        (slow, clock.overruns())
    })
    .expect("ignore mode never fails");
    let (slow, total) = handle.join().expect("no panic");
    let (t, before, body_end, after, deadline_ns) = slow.expect("cycle 50 ran");
    // The 5 ms body passed the 5 deadlines after the one it woke for.
    assert!(after.missed >= 5, "missed {}", after.missed);
    assert_eq!(after.tick, t.tick + after.missed + 1);
    assert!(total >= before + 5);
    // Skip, not burst: the deadline it then slept to lay after the body's end.
    assert!(
        deadline_ns > body_end,
        "next deadline {deadline_ns} not after body end {body_end}"
    );
    assert!((after.dt_s - (after.missed + 1) as f64 * 1e-3).abs() < 1e-12);
}

#[test]
fn simulated_clock_advances_exactly() {
    let mut clock = SimulatedClock::new(MS).expect("1 ms period");
    assert_eq!(clock.now_s(), 0.0);
    let started = std::time::Instant::now();
    for i in 1..=1000u64 {
        let t = clock.wait_next();
        assert_eq!(t.tick, i);
        assert_eq!(t.wakeup_latency_ns, 0);
        assert_eq!(t.missed, 0);
        assert_eq!(t.dt_s, 0.001);
    }
    assert_eq!(clock.now_s(), 1.0);
    assert_eq!(clock.overruns(), 0);
    assert_eq!(clock.period_s(), 0.001);
    // Lockstep: no sleeping.
    assert!(started.elapsed() < Duration::from_millis(100));
}

#[test]
fn latency_percentiles_on_known_inputs() {
    let mut stats = LatencyStats::new();
    // 1..=1000 ns: below 2048 the 3-digit histogram is exact.
    for ns in 1..=1000 {
        stats.record_wakeup_ns(ns);
    }
    // 1..=1000 us: 0.1 % resolution.
    for us in 1..=1000u64 {
        stats.record_compute_ns(us * 1000);
    }
    let r = stats.summary();
    assert_eq!(r.wakeup.count, 1000);
    assert_eq!(r.wakeup.p50_us, 0.5);
    assert_eq!(r.wakeup.p99_us, 0.99);
    assert_eq!(r.wakeup.p999_us, 0.999);
    assert_eq!(r.wakeup.max_us, 1.0);
    assert!((r.wakeup.mean_us - 0.5005).abs() < 1e-9);
    let near = |got: f64, want: f64| (got - want).abs() <= want * 1e-3;
    assert_eq!(r.compute.count, 1000);
    assert!(near(r.compute.p50_us, 500.0), "{}", r.compute.p50_us);
    assert!(near(r.compute.p99_us, 990.0), "{}", r.compute.p99_us);
    assert!(near(r.compute.p999_us, 999.0), "{}", r.compute.p999_us);
    assert!(near(r.compute.max_us, 1000.0), "{}", r.compute.max_us);
    // The summary is what benchmarks write out.
    let json = serde_json::to_string(&r).expect("serialises");
    assert!(json.contains("p999_us"));
}

#[test]
fn latency_intervals_reach_the_collector() {
    let (mut recorder, mut collector) = latency_intervals(3);
    for ns in 1..=100 {
        recorder.stats().record_wakeup_ns(ns);
    }
    assert!(recorder.rotate());
    for ns in 1..=50 {
        recorder.stats().record_wakeup_ns(ns * 10);
    }
    assert_eq!(collector.collect(), 1);
    let last = collector.last_interval().expect("one interval");
    assert_eq!(last.wakeup.count, 100);
    assert_eq!(last.wakeup.max_us, 0.1);
    // Pool of 3: current + 2 spare, so two rotations succeed without the
    // collector, the third defers (keeps accumulating, loses nothing).
    assert!(recorder.rotate());
    assert!(recorder.rotate());
    assert!(!recorder.rotate());
    assert_eq!(recorder.deferred_rotations(), 1);
    recorder.stats().record_wakeup_ns(7);
    let total = collector.finish(recorder);
    assert_eq!(total.wakeup_summary().count, 151);
}

#[test]
fn ignore_mode_never_errors_here() {
    let config = RealtimeConfig {
        mode: RealtimeMode::Ignore,
        ..RealtimeConfig::default()
    };
    let handle = spawn_rt_thread("rt-test-ignore", &config, |report| report)
        .expect("ignore mode must not fail");
    let report = handle.join().expect("no panic");
    let kernel = detect_preempt_rt();
    assert_eq!(report.preempt_rt, kernel.preempt_rt);
    if !kernel.preempt_rt {
        assert!(
            report
                .warnings
                .iter()
                .any(|w| w.contains(SYS_KERNEL_REALTIME)),
            "{report:?}"
        );
    }
    // Each step either worked or left a warning.
    if report.fifo_priority.is_none() {
        assert!(report.warnings.iter().any(|w| w.contains("SCHED_FIFO")));
    } else {
        assert_eq!(report.fifo_priority, Some(99));
    }
    if !report.memory_locked {
        assert!(report.warnings.iter().any(|w| w.contains("mlockall")));
    }
    eprintln!("ignore-mode report on this machine: {report:?}");
}

#[test]
fn affinity_is_applied_and_read_back() {
    let config = RealtimeConfig {
        cpu_affinity: vec![0],
        lock_memory: false,
        ..RealtimeConfig::default()
    };
    let report = spawn_rt_thread("rt-test-affinity", &config, |r| r)
        .expect("ignore mode")
        .join()
        .expect("no panic");
    assert!(
        report.affinity == vec![0] || report.warnings.iter().any(|w| w.contains("CPUs [0]")),
        "{report:?}"
    );
}

#[test]
fn enforce_mode_on_a_non_rt_kernel_names_the_check() {
    let config = RealtimeConfig {
        mode: RealtimeMode::Enforce,
        lock_memory: false,
        ..RealtimeConfig::default()
    };
    let result = spawn_rt_thread("rt-test-enforce", &config, |_r| ());
    if detect_preempt_rt().preempt_rt {
        // On a PREEMPT_RT box the kernel check passes; any error must then
        // come from a later step, not from the kernel check.
        if let Err(e) = result {
            assert!(!matches!(e, RealtimeError::NotPreemptRt { .. }), "{e}");
        }
        return;
    }
    let err = result.expect_err("enforce mode must refuse a non-RT kernel");
    assert!(matches!(err, RealtimeError::NotPreemptRt { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains(SYS_KERNEL_REALTIME), "{msg}");
    assert!(msg.contains("PREEMPT_RT"), "{msg}");
    // Directly on this thread too, without spawning.
    let direct = config.apply_to_current_thread();
    assert!(matches!(direct, Err(RealtimeError::NotPreemptRt { .. })));
}

#[test]
fn config_toml_round_trip_and_validation() {
    let config = RealtimeConfig {
        mode: RealtimeMode::Enforce,
        priority: 80,
        cpu_affinity: vec![2, 3],
        lock_memory: false,
        prefault_stack_bytes: 256 * 1024,
    };
    let text = toml::to_string(&config).expect("serialises");
    assert!(text.contains("mode = \"enforce\""), "{text}");
    let back: RealtimeConfig = toml::from_str(&text).expect("parses");
    assert_eq!(back, config);

    // Missing keys take the defaults.
    let partial: RealtimeConfig = toml::from_str("mode = \"ignore\"").expect("parses");
    assert_eq!(partial, RealtimeConfig::default());

    for bad in ["priority = 0", "priority = 100", "priority = -5"] {
        let err = toml::from_str::<RealtimeConfig>(bad).expect_err(bad);
        assert!(err.to_string().contains("out of range"), "{bad}: {err}");
    }
    let err = toml::from_str::<RealtimeConfig>("priorty = 80").expect_err("typo");
    assert!(err.to_string().contains("priorty"), "{err}");
    assert!(toml::from_str::<RealtimeConfig>("mode = \"strict\"").is_err());
    assert!(toml::from_str::<RealtimeConfig>("cpu_affinity = [5000]").is_err());

    // Invalid values set in code are refused in both modes.
    let bad = RealtimeConfig {
        priority: 0,
        ..RealtimeConfig::default()
    };
    assert!(matches!(
        bad.apply_to_current_thread(),
        Err(RealtimeError::InvalidPriority(0))
    ));
    assert!(spawn_rt_thread("rt-test-bad", &bad, |_r| ()).is_err());
}

#[test]
fn telemetry_drops_and_counts_when_full() {
    let (mut tx, mut rx) = telemetry_channel::<u32>(4);
    let sent = (0..10).filter(|&v| tx.try_send(v)).count();
    assert_eq!(sent, 4);
    assert_eq!(tx.dropped(), 6);
    assert_eq!(rx.dropped(), 6);
    assert_eq!(rx.drain().collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    assert!(tx.try_send(42));
    assert_eq!(rx.latest(), Some(42));
    assert_eq!(rx.try_recv(), None);
}

#[test]
fn mailbox_moves_large_buffers_without_copies() {
    const N: usize = 10_000;
    let (mut writer, mut reader) = mailbox_with(3, || Box::new([0.0f64; N]));
    assert_eq!(writer.buffers(), 3);
    assert!(!reader.refresh());
    assert!(reader.current().is_none());

    let mut buf = writer.acquire().expect("spare");
    let first_ptr = buf.as_ptr();
    buf.fill(1.0);
    writer.publish(buf).expect("own buffer");
    assert!(reader.refresh());
    let current = reader.current().expect("adopted");
    assert_eq!(current[N - 1], 1.0);
    assert_eq!(current.as_ptr(), first_ptr, "moved, not copied");

    // Two newer posts: the reader adopts the newest, returns the rest.
    for v in [2.0, 3.0] {
        let mut b = writer.acquire().expect("spare");
        b.fill(v);
        writer.publish(b).expect("own buffer");
    }
    assert!(writer.acquire().is_none(), "all three in flight");
    assert!(reader.refresh());
    assert_eq!(reader.current().expect("current")[0], 3.0);
    // Both superseded buffers came back to the writer.
    let a = writer.acquire().expect("returned");
    let b = writer.acquire().expect("returned");
    assert!(writer.acquire().is_none());
    assert!(a.as_ptr() == first_ptr || b.as_ptr() == first_ptr);
}

#[test]
fn load_generator_runs_and_stops() {
    let load = LoadGenerator::start(2, 8 * 1024 * 1024).expect("threads start");
    assert_eq!(load.threads(), 2);
    let t0 = std::time::Instant::now();
    while load.work_done() < 10 && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(load.work_done() >= 10, "load did no work");
    let stopping = std::time::Instant::now();
    drop(load);
    assert!(stopping.elapsed() < Duration::from_secs(1));
}
