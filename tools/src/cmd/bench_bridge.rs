//! `robochop bench bridge`: one-way latency of detections and of a
//! 640x480 frame through the two Zenoh bridges on loopback, beside
//! iceoryx2 alone, in one run.
//!
//! Two iceoryx2 instances stand for the two hosts, with a bridge thread on
//! each ([`robochop_bridge::BridgeThread`]). A sender thread stamps each
//! message with the time since the run's origin (in the capture time the
//! message already carries) and the receiver, on this thread, takes the
//! difference on the same monotonic clock, so no clock sync enters the
//! figure. The receiver spins on its subscriber (yielding the CPU between
//! polls), so the figures are the transport's, not a poll period's; the
//! bridges themselves poll their outgoing services every
//! [`robochop_bridge::bridge::POLL`], and that is in the figure. Detections go at 100 Hz and
//! frames at 30 Hz (the camera's rate), after a one-second warm-up that is
//! not counted.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use robochop_bridge::link::DEFAULT_LEASE;
use robochop_bridge::{BridgeConfig, BridgeThread, Endpoint};
use robochop_shared::ipc::{self, MAX_FRAME_BYTES};
use robochop_shared::messages::{BridgeHealth, BridgeSide, Detections, FrameHeader, PixelFormat};
use serde::Serialize;

use super::bench::{finish, yes_no};
use crate::plots::Panel;

/// Width and height of the benchmarked frame.
const FRAME_SIZE: (u32, u32) = (640, 480);
/// Not counted: the link settling.
const WARM_UP: Duration = Duration::from_secs(1);
/// How long the receiver waits for stragglers after the last send.
const DRAIN: Duration = Duration::from_millis(500);

/// One stream's one-way latency.
#[derive(Debug, Clone, Serialize)]
pub struct OneWay {
    /// Median, microseconds.
    pub p50_us: f64,
    /// 99th percentile, microseconds.
    pub p99_us: f64,
    /// Largest, microseconds.
    pub max_us: f64,
    /// Messages sent after the warm-up.
    pub sent: u64,
    /// Of those, how many arrived.
    pub received: u64,
    /// Bytes of one message as published into iceoryx2.
    pub message_bytes: usize,
}

/// Detections and a frame over one path.
#[derive(Debug, Clone, Serialize)]
pub struct PathFigures {
    /// Detections, vision -> robot.
    pub detections: OneWay,
    /// A 640x480 RGB frame, robot -> vision.
    pub frame: OneWay,
}

/// What the two bridges counted over the whole run.
#[derive(Debug, Clone, Serialize)]
pub struct BridgeCounters {
    /// Messages sent onto the link, both bridges.
    pub forwarded_out: u64,
    /// Messages published from the link, both bridges.
    pub forwarded_in: u64,
    /// Sequence numbers that never arrived (shed under congestion).
    pub lost: u64,
    /// Refused arrivals.
    pub invalid: u64,
    /// Duplicates dropped.
    pub duplicates: u64,
}

/// `bridge.json`.
#[derive(Debug, Clone, Serialize)]
pub struct BridgeBenchReport {
    /// Through robot bridge and vision bridge over Zenoh on loopback TCP.
    pub bridge: PathFigures,
    /// One iceoryx2 instance, publisher to subscriber, no bridge running.
    pub iceoryx2: PathFigures,
    /// The bridges' own counters.
    pub counters: BridgeCounters,
    /// Wall-clock seconds each phase measured (after its warm-up).
    pub seconds_per_phase: f64,
    /// Goals from the issue: detections p50 under 1 ms, a frame under 3 ms.
    pub goal_detections_p50_us: f64,
    /// See `goal_detections_p50_us`.
    pub goal_frame_p50_us: f64,
}

/// Which message a phase sends.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Detections,
    Frame,
}

impl Kind {
    fn period(self) -> Duration {
        match self {
            Kind::Detections => Duration::from_millis(10),
            Kind::Frame => Duration::from_micros(33_333),
        }
    }

    fn bytes(self) -> usize {
        match self {
            Kind::Detections => std::mem::size_of::<Detections>(),
            Kind::Frame => (FRAME_SIZE.0 * FRAME_SIZE.1 * 3) as usize,
        }
    }
}

/// The receiving end of a phase.
enum Receiver {
    Detections(Subscriber<ipc::Service, Detections, ()>),
    Frame(Subscriber<ipc::Service, [u8], FrameHeader>),
}

impl Receiver {
    fn open(node: &Node<ipc::Service>, kind: Kind, instance: &str) -> Result<Self> {
        Ok(match kind {
            Kind::Detections => Receiver::Detections(
                ipc::detections(node, instance)?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| anyhow!("detections subscriber: {e:?}"))?,
            ),
            Kind::Frame => Receiver::Frame(
                ipc::camera_frame(node, instance)?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| anyhow!("camera frame subscriber: {e:?}"))?,
            ),
        })
    }

    /// The send stamp (s since the origin) of the next message waiting.
    fn next_stamp_s(&self) -> Result<Option<f64>> {
        Ok(match self {
            Receiver::Detections(s) => s
                .receive()
                .map_err(|e| anyhow!("receive detections: {e:?}"))?
                .map(|d| d.capture_time_s),
            Receiver::Frame(s) => s
                .receive()
                .map_err(|e| anyhow!("receive camera frame: {e:?}"))?
                .map(|f| f.user_header().capture_time_s),
        })
    }
}

/// One phase: `kind` published on `from`, received on `to`.
struct Phase<'a> {
    kind: Kind,
    from: &'a str,
    to: &'a str,
    seconds: f64,
    origin: Instant,
}

impl Phase<'_> {
    /// Sends on a thread of its own for the warm-up and `seconds`, and
    /// receives here; the latencies of what was sent after the warm-up.
    fn run(&self) -> Result<OneWay> {
        let node = ipc::node(&format!("bench-bridge-rx-{}", std::process::id()))?;
        let receiver = Receiver::open(&node, self.kind, self.to)?;
        let count_from_s = self.origin.elapsed().as_secs_f64() + WARM_UP.as_secs_f64();
        let end_s = count_from_s + self.seconds;
        let mut histogram =
            Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).context("histogram")?;
        let mut received = 0;
        let sent = std::thread::scope(|scope| -> Result<u64> {
            let sender = scope.spawn(|| self.send(count_from_s, end_s));
            let mut finished_at = None;
            while finished_at.is_none_or(|t: Instant| t.elapsed() < DRAIN) {
                match receiver.next_stamp_s()? {
                    Some(stamp_s) if stamp_s >= count_from_s => {
                        let latency_s = self.origin.elapsed().as_secs_f64() - stamp_s;
                        histogram.saturating_record((latency_s * 1e9).max(1.0) as u64);
                        received += 1;
                    }
                    Some(_) => {}
                    None => std::thread::yield_now(),
                }
                if finished_at.is_none() && sender.is_finished() {
                    finished_at = Some(Instant::now());
                }
            }
            sender
                .join()
                .map_err(|_| anyhow!("the sender thread panicked"))?
        })?;
        let us = |q: f64| histogram.value_at_quantile(q) as f64 / 1000.0;
        Ok(OneWay {
            p50_us: us(0.5),
            p99_us: us(0.99),
            max_us: histogram.max() as f64 / 1000.0,
            sent,
            received,
            message_bytes: self.kind.bytes(),
        })
    }

    /// Publishes one message a period until `end_s`; how many were sent
    /// from `count_from_s` on.
    fn send(&self, count_from_s: f64, end_s: f64) -> Result<u64> {
        let node = ipc::node(&format!("bench-bridge-tx-{}", std::process::id()))?;
        let pixels = vec![0x5a_u8; Kind::Frame.bytes()];
        let mut counted = 0;
        let mut sequence = 0;
        let publish: Box<dyn Fn(u64, f64) -> Result<()>> = match self.kind {
            Kind::Detections => {
                let p = ipc::detections(&node, self.from)?
                    .publisher_builder()
                    .create()
                    .map_err(|e| anyhow!("detections publisher: {e:?}"))?;
                Box::new(move |seq, stamp_s| {
                    p.send_copy(Detections::new(seq, stamp_s))
                        .map(|_| ())
                        .map_err(|e| anyhow!("send detections: {e:?}"))
                })
            }
            Kind::Frame => {
                let p = ipc::camera_frame(&node, self.from)?
                    .publisher_builder()
                    .initial_max_slice_len(MAX_FRAME_BYTES)
                    .create()
                    .map_err(|e| anyhow!("camera frame publisher: {e:?}"))?;
                Box::new(move |seq, stamp_s| {
                    let mut s = p
                        .loan_slice_uninit(pixels.len())
                        .map_err(|e| anyhow!("loan camera frame: {e:?}"))?;
                    let mut h = FrameHeader::new(FRAME_SIZE.0, FRAME_SIZE.1, PixelFormat::Rgb8);
                    h.sequence = seq;
                    h.capture_time_s = stamp_s;
                    *s.user_header_mut() = h;
                    s.write_from_slice(&pixels)
                        .send()
                        .map(|_| ())
                        .map_err(|e| anyhow!("send camera frame: {e:?}"))
                })
            }
        };
        let mut next = Instant::now();
        loop {
            let stamp_s = self.origin.elapsed().as_secs_f64();
            if stamp_s >= end_s {
                return Ok(counted);
            }
            sequence += 1;
            publish(sequence, stamp_s)?;
            if stamp_s >= count_from_s {
                counted += 1;
            }
            next += self.kind.period();
            if let Some(d) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
    }
}

/// Waits (up to 10 s) until the robot side's bridge reports its link up.
fn wait_for_link(instance: &str) -> Result<()> {
    let node = ipc::node(&format!("bench-bridge-health-{}", std::process::id()))?;
    let health: Subscriber<ipc::Service, BridgeHealth, ()> = ipc::bridge_health(&node, instance)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow!("bridge health subscriber: {e:?}"))?;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(10) {
        while let Ok(Some(h)) = health.receive() {
            if h.link_up() {
                return Ok(());
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Err(anyhow!("the two bridges did not connect within 10 s"))
}

/// Runs the four phases of `seconds` each and writes `bridge.json` and
/// `bridge.png` under the bench folder.
pub fn run(seconds: f64, json: bool) -> Result<ExitCode> {
    let origin = Instant::now();
    let robot = format!("bench-bridge-{}-robot", std::process::id());
    let vision = format!("bench-bridge-{}-vision", std::process::id());
    let endpoint = Endpoint::free_loopback().context("a free loopback port")?;
    eprintln!(
        "bench bridge: four phases of {seconds} s (+{} s warm-up): detections at 100 Hz and 640x480 frames at 30 Hz, through two bridges on {endpoint} and through iceoryx2 alone",
        WARM_UP.as_secs()
    );
    let bridge = |side, instance: &str| {
        BridgeThread::start(BridgeConfig {
            side,
            instance: instance.to_string(),
            endpoint,
            lease: DEFAULT_LEASE,
        })
        .with_context(|| format!("starting the {side:?} bridge"))
    };
    let robot_bridge = bridge(BridgeSide::Robot, &robot)?;
    let vision_bridge = bridge(BridgeSide::Vision, &vision)?;
    wait_for_link(&robot)?;
    let phase = |name: &str, kind, from: &str, to: &str| {
        eprintln!("  phase {name} ...");
        Phase {
            kind,
            from,
            to,
            seconds,
            origin,
        }
        .run()
        .with_context(|| format!("phase {name}"))
    };
    let report_bridge = PathFigures {
        detections: phase("bridge detections", Kind::Detections, &vision, &robot)?,
        frame: phase("bridge frame", Kind::Frame, &robot, &vision)?,
    };
    let (r, v) = (robot_bridge.stop()?, vision_bridge.stop()?);
    // An instance no bridge serves, so nothing else moves while iceoryx2
    // alone is timed.
    let local = format!("bench-bridge-{}-local", std::process::id());
    let iceoryx2 = PathFigures {
        detections: phase("iceoryx2 detections", Kind::Detections, &local, &local)?,
        frame: phase("iceoryx2 frame", Kind::Frame, &local, &local)?,
    };
    let report = BridgeBenchReport {
        bridge: report_bridge,
        iceoryx2,
        counters: BridgeCounters {
            forwarded_out: r.forwarded_out + v.forwarded_out,
            forwarded_in: r.forwarded_in + v.forwarded_in,
            lost: r.lost + v.lost,
            invalid: r.invalid + v.invalid,
            duplicates: r.duplicates + v.duplicates,
        },
        seconds_per_phase: seconds,
        goal_detections_p50_us: 1000.0,
        goal_frame_p50_us: 3000.0,
    };
    for (path, f) in [("bridge", &report.bridge), ("iceoryx2", &report.iceoryx2)] {
        for (what, w) in [("detections", &f.detections), ("frame", &f.frame)] {
            eprintln!(
                "{path:<9} {what:<10} one way p50/p99/max {:.1}/{:.1}/{:.1} us  {} of {} arrived",
                w.p50_us, w.p99_us, w.max_us, w.received, w.sent
            );
        }
    }
    eprintln!(
        "goals (reported, not asserted): bridged detections p50 under 1 ms: {}; a bridged frame p50 under 3 ms: {}",
        yes_no(report.bridge.detections.p50_us < report.goal_detections_p50_us),
        yes_no(report.bridge.frame.p50_us < report.goal_frame_p50_us)
    );
    finish(
        "bridge",
        &format!(
            "One-way latency through the Zenoh bridge on loopback beside iceoryx2, {seconds} s per phase"
        ),
        &report,
        &panels(&report),
        json,
    )
}

fn panels(r: &BridgeBenchReport) -> Vec<Panel> {
    let p = |x: &OneWay| vec![x.p50_us, x.p99_us, x.max_us];
    let categories = vec!["p50".to_string(), "p99".to_string(), "max".to_string()];
    vec![
        Panel::Bars {
            title: "Detections, published to received".into(),
            y_label: "microseconds (log scale)".into(),
            categories: categories.clone(),
            series: vec![
                ("bridge".into(), p(&r.bridge.detections)),
                ("iceoryx2".into(), p(&r.iceoryx2.detections)),
            ],
        },
        Panel::Bars {
            title: "A 640x480 RGB frame, published to received".into(),
            y_label: "microseconds (log scale)".into(),
            categories,
            series: vec![
                ("bridge".into(), p(&r.bridge.frame)),
                ("iceoryx2".into(), p(&r.iceoryx2.frame)),
            ],
        },
    ]
}
