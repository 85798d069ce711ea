//! The figures of `robochop bench ipc`: per-phase latency statistics, the
//! report (`target/bench/ipc.json`) with the goals, and its charts.

use hdrhistogram::Histogram;
use robochop_shared::codec;
use robochop_shared::messages::Detections;
use serde::Serialize;

use super::os::Pinning;
use super::os::load_average;
use super::{DETECTIONS_RATE_HZ, FRAME_RATE_HZ, UDP_CHUNK_BYTES, full_detections, new_histogram};
use crate::plots::{self, Panel, Series};

/// Latency figures of one phase, microseconds.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Stats {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Smallest.
    pub min_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Messages measured.
    pub count: u64,
    /// Messages sent but never (or incompletely) received.
    pub lost: u64,
}

impl Stats {
    /// The figures of a phase's histogram, with `lost` messages.
    pub(super) fn of(h: &Histogram<u64>, lost: u64) -> Self {
        if h.is_empty() {
            return Self {
                lost,
                ..Self::default()
            };
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Self {
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            min_us: us(h.min()),
            mean_us: h.mean() / 1000.0,
            count: h.len(),
            lost,
        }
    }
}

/// One transport's figures.
#[derive(Debug, Clone, Serialize)]
pub struct TransportReport {
    /// How it was measured and where the product uses it.
    pub what: String,
    /// A [`Detections`] message (all 24 objects with full contours).
    pub detections: Stats,
    /// A 640x480 RGB8 frame.
    pub frame: Stats,
}

/// Frame delivery time at one frame size.
#[derive(Debug, Clone, Serialize)]
pub struct SizeStats {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Payload bytes.
    pub bytes: usize,
    /// The figures.
    #[serde(flatten)]
    pub stats: Stats,
}

/// iceoryx2 with a polling subscriber, plus the frame-size sweep.
#[derive(Debug, Clone, Serialize)]
pub struct IceoryxReport {
    /// How it was measured and where the product uses it.
    pub what: String,
    /// Detections, polled.
    pub detections: Stats,
    /// 640x480 frame, polled.
    pub frame: Stats,
    /// Frame delivery at several sizes, polled: zero-copy moves a pointer,
    /// so these should not grow with the size.
    pub frame_sizes: Vec<SizeStats>,
}

/// The goals of the issue, reported (never asserted).
#[derive(Debug, Clone, Serialize)]
pub struct Goals {
    /// Polled iceoryx2 detections p50, us (goal: under 2).
    pub iceoryx2_detections_p50_us: f64,
    /// The goal above is met.
    pub iceoryx2_detections_p50_under_2us: bool,
    /// UDP detections p50 over polled iceoryx2 detections p50 (goal >= 10).
    pub udp_over_iceoryx2_detections_p50: f64,
    /// The goal above is met.
    pub udp_at_least_10x_iceoryx2: bool,
    /// Largest over smallest polled iceoryx2 frame p50 across the sizes
    /// (1.0 = independent of size), while the payload grows by
    /// `frame_bytes_ratio`.
    pub iceoryx2_frame_p50_spread: f64,
    /// Largest over smallest frame payload of the sweep.
    pub frame_bytes_ratio: f64,
}

/// The machine the figures come from.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPUs available to this process.
    pub cpus: usize,
    /// /proc/loadavg's 1, 5 and 15 minute load averages at the end.
    pub load_average: Option<[f64; 3]>,
    /// CPU the receiver was pinned to (`bench ipc` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub receiver_cpu: Option<usize>,
    /// CPU the sender was pinned to (`bench ipc` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sender_cpu: Option<usize>,
}

/// The whole report (`target/bench/ipc.json`).
#[derive(Debug, Clone, Serialize)]
pub struct IpcReport {
    /// "ipc".
    pub bench: &'static str,
    /// iceoryx2 zero-copy, polling subscriber.
    pub iceoryx2: IceoryxReport,
    /// iceoryx2 zero-copy, event-driven wake-up.
    pub iceoryx2_event: TransportReport,
    /// UDP over loopback, postcard.
    pub udp: TransportReport,
    /// Unix domain stream socket, postcard.
    pub unix_socket: TransportReport,
    /// Size of the detections struct in shared memory, bytes.
    pub detections_bytes: usize,
    /// Its postcard encoding on the sockets, bytes.
    pub detections_postcard_bytes: usize,
    /// Detections sent per second.
    pub detections_rate_hz: f64,
    /// Frames sent per second.
    pub frame_rate_hz: f64,
    /// UDP datagram payload for frame chunks, bytes.
    pub udp_chunk_bytes: usize,
    /// Receive buffer the UDP socket got, bytes (the kernel may cap it).
    pub udp_receive_buffer_bytes: usize,
    /// Goals, reported.
    pub goals: Goals,
    /// Where it ran.
    pub machine: Machine,
}

/// One phase measured: its figures and its histogram.
pub(super) type Measured = (Stats, Histogram<u64>);

/// Every phase of a run.
pub(super) struct Measurements {
    pub(super) iox_det: Measured,
    /// The 640x480 phase of the size sweep.
    pub(super) iox_frame: Option<Measured>,
    pub(super) sizes: Vec<SizeStats>,
    pub(super) ev_det: Measured,
    pub(super) ev_frame: Measured,
    pub(super) udp_det: Measured,
    pub(super) udp_frame: Measured,
    pub(super) uds_det: Measured,
    pub(super) uds_frame: Measured,
}

/// Largest over smallest of `values`.
fn spread(values: impl Iterator<Item = f64> + Clone) -> f64 {
    values.clone().fold(f64::NEG_INFINITY, f64::max) / values.fold(f64::INFINITY, f64::min)
}

/// The goals of the issue, from the figures.
fn goals(m: &Measurements) -> Goals {
    let iox_det = m.iox_det.0;
    let ratio = m.udp_det.0.p50_us / iox_det.p50_us;
    Goals {
        iceoryx2_detections_p50_us: iox_det.p50_us,
        iceoryx2_detections_p50_under_2us: iox_det.p50_us < 2.0,
        udp_over_iceoryx2_detections_p50: ratio,
        udp_at_least_10x_iceoryx2: ratio >= 10.0,
        iceoryx2_frame_p50_spread: spread(m.sizes.iter().map(|s| s.stats.p50_us)),
        frame_bytes_ratio: spread(m.sizes.iter().map(|s| s.bytes as f64)),
    }
}

/// The report of a run.
pub(super) fn report(m: &Measurements, udp_rcvbuf: usize, pinning: &Pinning) -> IpcReport {
    let det_msg = full_detections();
    IpcReport {
        bench: "ipc",
        iceoryx2: IceoryxReport {
            what: "iceoryx2 zero-copy, subscriber polling receive() in a loop: what the 1 kHz control thread does once per cycle (never blocks; the cycle phase adds up to 1 ms on top in the product)".into(),
            detections: m.iox_det.0,
            frame: m.iox_frame.as_ref().map_or_else(Stats::default, |f| f.0),
            frame_sizes: m.sizes.clone(),
        },
        iceoryx2_event: TransportReport {
            what: "iceoryx2 zero-copy, sender notify()s an event service, receiver sleeps in the listener until woken: how the supervisor and vision-host wait for detections and frames".into(),
            detections: m.ev_det.0,
            frame: m.ev_frame.0,
        },
        udp: TransportReport {
            what: "UDP over loopback, postcard-encoded, blocking receive; frames in 60 000-byte datagrams reassembled: the transport the real arm speaks".into(),
            detections: m.udp_det.0,
            frame: m.udp_frame.0,
        },
        unix_socket: TransportReport {
            what: "Unix domain stream socket, length-prefixed postcard, blocking receive".into(),
            detections: m.uds_det.0,
            frame: m.uds_frame.0,
        },
        detections_bytes: std::mem::size_of::<Detections>(),
        detections_postcard_bytes: codec::encode_to_vec(&det_msg).map(|v| v.len()).unwrap_or(0),
        detections_rate_hz: DETECTIONS_RATE_HZ,
        frame_rate_hz: FRAME_RATE_HZ,
        udp_chunk_bytes: UDP_CHUNK_BYTES,
        udp_receive_buffer_bytes: udp_rcvbuf,
        goals: goals(m),
        machine: Machine {
            // Counted before the pinning narrowed this thread's set.
            cpus: pinning.cpus,
            load_average: load_average(),
            receiver_cpu: pinning.receiver_cpu,
            sender_cpu: pinning.sender_cpu,
        },
    }
}

/// The frame-size sweep's chart: p50, p99 and max per size.
fn size_panel(report: &IpcReport) -> Panel {
    let sizes = &report.iceoryx2.frame_sizes;
    let series =
        |name: &str, f: fn(&SizeStats) -> f64| (name.into(), sizes.iter().map(f).collect());
    Panel::Bars {
        title: "iceoryx2 polled frame delivery by frame size (zero-copy: flat)".into(),
        y_label: "latency (us, log scale)".into(),
        categories: sizes
            .iter()
            .map(|s| format!("{}x{} ({} KB)", s.width, s.height, s.bytes / 1000))
            .collect(),
        series: vec![
            series("p50", |s| s.stats.p50_us),
            series("p99", |s| s.stats.p99_us),
            series("max", |s| s.stats.max_us),
        ],
    }
}

/// The charts: latency distributions of detections and of frames per
/// transport, and the frame-size sweep.
pub(super) fn panels(report: &IpcReport, m: Measurements) -> Vec<Panel> {
    let dist = |name: &str, h: &Histogram<u64>| Series {
        name: name.to_string(),
        points: plots::latency_distribution(h, 12),
    };
    let h_iox_frame = m.iox_frame.map_or_else(new_histogram, |f| f.1);
    vec![
        Panel::Lines {
            title: format!(
                "Detections ({} B struct, {} B postcard) at 1 kHz: one-way latency",
                report.detections_bytes, report.detections_postcard_bytes
            ),
            x_label: "latency (us, log scale)".into(),
            y_label: "share of messages (%)".into(),
            log_x: true,
            series: vec![
                dist("iceoryx2 polled", &m.iox_det.1),
                dist("iceoryx2 event", &m.ev_det.1),
                dist("UDP loopback", &m.udp_det.1),
                dist("Unix socket", &m.uds_det.1),
            ],
        },
        Panel::Lines {
            title: "640x480 RGB frame (921 600 B) at 200 Hz: one-way latency".into(),
            x_label: "latency (us, log scale)".into(),
            y_label: "share of frames (%)".into(),
            log_x: true,
            series: vec![
                dist("iceoryx2 polled", &h_iox_frame),
                dist("iceoryx2 event", &m.ev_frame.1),
                dist("UDP loopback", &m.udp_frame.1),
                dist("Unix socket", &m.uds_frame.1),
            ],
        },
        size_panel(report),
    ]
}
