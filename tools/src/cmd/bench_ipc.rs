//! `robochop bench ipc`: one-way latency between two processes of a
//! detections message and of camera frames, over iceoryx2 (zero-copy,
//! polled and event-driven), UDP on loopback and a Unix domain socket, in
//! one run.
//!
//! # How it measures
//! The command is the receiver. It opens every receiving end (iceoryx2
//! subscribers and an event listener, a UDP socket, a Unix socket), then
//! starts its own executable again as the sender (the hidden
//! `bench-ipc-peer` subcommand, so the two ends are separate processes with
//! separate address spaces, as vision-host and rt-controller are). The two
//! talk over the child's stdin/stdout: the receiver asks for one phase
//! (transport, message, count, rate), the sender sends it at that fixed rate
//! (absolute-deadline clock, so no queue builds up) and answers `done`.
//!
//! The sender writes `CLOCK_MONOTONIC` (`robochop_rt::rt::monotonic_ns`, one
//! clock for the whole machine) into the message as the last thing before
//! handing it to the transport; the receiver reads the clock once the
//! message is usable in its memory and records the difference in an HDR
//! histogram. The stamp travels in a `u64` field of the real message
//! ([`Detections::frame_sequence`], [`FrameHeader::sequence`]): exact
//! nanoseconds, no float rounding. A few warm-up messages at the start of
//! each phase (marked in `capture_time_s` / `intrinsics_id`) fault in pages
//! and connections and are not recorded.
//!
//! What "delivered" means per transport:
//! * iceoryx2: the producer builds the message in the loaned shared-memory
//!   sample (zero-copy: vision writes its detections, the camera its pixels,
//!   straight into it), stamps it, `send()`s; the receiver's `receive()`
//!   hands it the same memory. Polling: the receiver spins on `receive()`
//!   (the control thread calls `receive()` once per 1 ms cycle and never
//!   blocks; the figure is the transport's part, the cycle phase comes on
//!   top). Event: the sender also `notify()`s an iceoryx2 event service and
//!   the receiver sleeps in the listener until woken (the supervisor and
//!   vision-host wait this way).
//! * UDP (the real arm's transport) and the Unix socket: stamp, postcard
//!   encode, send; receive (blocking, woken by the kernel), reassemble,
//!   decode. Frames are postcard(header) followed by the raw pixels; over
//!   UDP they are cut into datagrams of [`UDP_CHUNK_BYTES`] with a small
//!   chunk header, since a datagram holds at most ~64 KB. Nothing is
//!   validated on either side (that cost is the same for every transport).

use std::fmt::Debug;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::UdpSocket;
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, ExitCode, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use hdrhistogram::Histogram;
use iceoryx2::prelude::ServiceName;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use robochop_rt::rt::{CycleClock, PeriodicClock, monotonic_ns};
use robochop_shared::codec;
use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::ipc::{self, MAX_FRAME_BYTES, Service};
use robochop_shared::messages::{
    DetectedObject, Detections, FrameHeader, MAX_CONTOUR_POINTS, MAX_OBJECTS, PixelFormat,
};
use robochop_shared::services;
use serde::Serialize;

use crate::plots::{self, Panel, Series};

/// Data bytes per UDP datagram for frames (plus [`CHUNK_HEADER_BYTES`]);
/// below the 65 507-byte IPv4 datagram limit.
pub const UDP_CHUNK_BYTES: usize = 60_000;
/// Chunk header: frame id (u32), chunk index (u16), chunk count (u16),
/// message length (u32), little-endian.
const CHUNK_HEADER_BYTES: usize = 12;
/// Socket buffers asked for, so a burst of one frame's chunks fits.
const SOCKET_BUFFER_BYTES: usize = 8 * 1024 * 1024;
/// Detections per second.
pub const DETECTIONS_RATE_HZ: f64 = 1000.0;
/// Frames per second: faster than the camera's 30 Hz for more samples in
/// the same time, still far from building a queue (a 848x480 frame takes
/// well under a millisecond on every transport).
pub const FRAME_RATE_HZ: f64 = 200.0;
/// The frame sizes the zero-copy size sweep uses.
pub const FRAME_SIZES: [(u32, u32); 3] = [(320, 240), (640, 480), (848, 480)];
/// The topic of the bench's event service (`robochop/<instance>/...`).
const WAKEUP_TOPIC: &str = "bench_wakeup";

/// How long each phase runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhaseLength {
    /// Wall-clock seconds per phase (detections at 1 kHz, frames at 200 Hz).
    Seconds(f64),
    /// Messages per phase.
    Samples(u64),
}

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
    fn of(h: &Histogram<u64>, lost: u64) -> Self {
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

/// Arguments of the hidden `robochop bench-ipc-peer` (the sending process).
#[derive(Debug, Args)]
pub struct PeerArgs {
    /// iceoryx2 instance of the receiver.
    #[arg(long)]
    instance: String,
    /// The receiver's UDP port on 127.0.0.1.
    #[arg(long)]
    udp_port: u16,
    /// The receiver's Unix socket.
    #[arg(long)]
    uds_path: PathBuf,
    /// CPU to pin the sender to.
    #[arg(long)]
    cpu: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Transport {
    IoxPoll,
    IoxEvent,
    Udp,
    Uds,
}

impl Transport {
    fn word(self) -> &'static str {
        match self {
            Transport::IoxPoll => "iox-poll",
            Transport::IoxEvent => "iox-event",
            Transport::Udp => "udp",
            Transport::Uds => "uds",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        [
            Transport::IoxPoll,
            Transport::IoxEvent,
            Transport::Udp,
            Transport::Uds,
        ]
        .into_iter()
        .find(|t| t.word() == s)
    }
}

/// What one phase sends: detections (width = height = 0) or a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Phase {
    transport: Transport,
    width: u32,
    height: u32,
    warmup: u64,
    count: u64,
    rate_hz: u32,
}

impl Phase {
    fn is_frame(&self) -> bool {
        self.width > 0
    }

    fn frame_bytes(&self) -> usize {
        self.width as usize * self.height as usize * 3
    }

    fn to_line(self) -> String {
        format!(
            "run {} {} {} {} {} {}",
            self.transport.word(),
            self.width,
            self.height,
            self.warmup,
            self.count,
            self.rate_hz
        )
    }

    fn parse(line: &str) -> Result<Self> {
        let w: Vec<&str> = line.split_whitespace().collect();
        let bad = || anyhow!("bad phase line {line:?}");
        if w.len() != 7 || w[0] != "run" {
            return Err(bad());
        }
        let n = |i: usize| w[i].parse::<u64>().map_err(|_| bad());
        let p = Phase {
            transport: Transport::parse(w[1]).ok_or_else(bad)?,
            width: u32::try_from(n(2)?).map_err(|_| bad())?,
            height: u32::try_from(n(3)?).map_err(|_| bad())?,
            warmup: n(4)?,
            count: n(5)?,
            rate_hz: u32::try_from(n(6)?).map_err(|_| bad())?,
        };
        if p.rate_hz == 0 || p.frame_bytes() > MAX_FRAME_BYTES {
            return Err(bad());
        }
        Ok(p)
    }

    fn expected_duration(&self) -> Duration {
        Duration::from_secs_f64((self.warmup + self.count) as f64 / f64::from(self.rate_hz))
    }
}

fn iox<T, E: Debug>(r: Result<T, E>, what: &str) -> Result<T> {
    r.map_err(|e| anyhow!("iceoryx2: {what}: {e:?}"))
}

fn new_histogram() -> Histogram<u64> {
    // Constant, valid bounds: 1 ns .. 10 s at 3 significant digits.
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("constant histogram bounds are valid")
}

fn wakeup_service(
    node: &iceoryx2::node::Node<Service>,
    instance: &str,
) -> Result<EventFactory<Service>> {
    let name = services::service_name(instance, WAKEUP_TOPIC)
        .map_err(|e| anyhow!("event service name: {e}"))?;
    let name = iox(ServiceName::new(name.as_str()), "event service name")?;
    iox(
        node.service_builder(&name).event().open_or_create(),
        "open the wake-up event service",
    )
}

/// A full detections message: every object slot used, every contour at
/// its longest, so the postcard encoding is as large as it gets (~20 KB).
pub fn full_detections() -> Detections {
    let mut d = Detections::new(0, 0.0);
    d.processing_time_s = 0.05;
    let classes = [FoodClass::Apple, FoodClass::Cucumber, FoodClass::Carrot];
    for i in 0..MAX_OBJECTS {
        let f = i as f32;
        let ring: Vec<[f32; 2]> = (0..MAX_CONTOUR_POINTS)
            .map(|k| {
                let a = k as f32 / MAX_CONTOUR_POINTS as f32 * std::f32::consts::TAU;
                [0.01 * f + 0.03 * a.cos(), -0.1 + 0.03 * a.sin()]
            })
            .collect();
        let ring_px: Vec<[f32; 2]> = ring
            .iter()
            .map(|p| [320.0 + 800.0 * p[0], 240.0 + 800.0 * p[1]])
            .collect();
        let mut o = DetectedObject {
            confidence: 0.5 + 0.02 * f,
            bbox_px: [10.0 * f, 20.0, 10.0 * f + 60.0, 80.0],
            centroid_px: [10.0 * f + 30.0, 50.0],
            centroid_board_m: [0.01 * f, -0.1, 0.02],
            mask_area_px: 2800 + i as u32,
            area_board_m2: 0.0028,
            principal_axis_rad: 0.1 * f % std::f32::consts::PI,
            longest_diameter_board_m: [[0.01 * f - 0.03, -0.1], [0.01 * f + 0.03, -0.1]],
            contour_board_m: FixedVec::from_slice(&ring).unwrap_or_default(),
            contour_px: FixedVec::from_slice(&ring_px).unwrap_or_default(),
            ..DetectedObject::default()
        };
        o.set_food_class(classes[i % classes.len()]);
        // Cannot fail: at most MAX_OBJECTS pushes.
        let _ = d.push(o);
    }
    d
}

fn pixels(bytes: usize) -> Vec<u8> {
    (0..bytes).map(|i| (i * 7 + (i >> 9)) as u8).collect()
}

fn frame_header(width: u32, height: u32, warmup: bool) -> FrameHeader {
    let mut h = FrameHeader::new(width, height, PixelFormat::Rgb8);
    h.intrinsics_id = u32::from(warmup);
    h
}

// ---------------------------------------------------------------- receiver

/// The sending child process and the receiver's control channel to it.
struct Peer {
    child: Child,
    stdin: ChildStdin,
    lines: Receiver<String>,
}

impl Peer {
    fn send_line(&mut self, line: &str) -> Result<()> {
        writeln!(self.stdin, "{line}")
            .and_then(|()| self.stdin.flush())
            .context("writing to the sending process")
    }

    /// A line from the peer within `timeout`.
    fn line(&self, timeout: Duration) -> Result<String> {
        match self.lines.recv_timeout(timeout) {
            Ok(l) => Ok(l),
            Err(RecvTimeoutError::Timeout) => {
                bail!("the sending process did not answer within {timeout:?}")
            }
            Err(RecvTimeoutError::Disconnected) => bail!("the sending process exited"),
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        // Normally the child has already exited after "quit"; otherwise (an
        // error on our side) stop the one process we started.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// When a receive loop is finished: all messages in, or the sender said
/// `done` and nothing came for a while (lost messages), or the deadline.
struct Ending {
    want: u64,
    deadline: Instant,
    done_at: Option<Instant>,
}

impl Ending {
    fn new(phase: &Phase) -> Self {
        Self {
            want: phase.count,
            deadline: Instant::now()
                + phase.expected_duration().mul_f64(1.5)
                + Duration::from_secs(5),
            done_at: None,
        }
    }

    /// Checks the control channel; true when the loop should stop.
    fn check(&mut self, got: u64, lines: &Receiver<String>) -> Result<bool> {
        if got >= self.want {
            return Ok(true);
        }
        match lines.try_recv() {
            Ok(l) if l.starts_with("done") => self.done_at = Some(Instant::now()),
            Ok(l) => bail!("sending process: {l}"),
            Err(TryRecvError::Empty) => {}
            Err(TryRecvError::Disconnected) => {
                if self.done_at.is_none() {
                    bail!("the sending process exited in the middle of a phase")
                }
            }
        }
        let now = Instant::now();
        Ok(now > self.deadline
            || self
                .done_at
                .is_some_and(|t| now.duration_since(t) > Duration::from_millis(200)))
    }
}

struct Receivers {
    det_sub: iceoryx2::port::subscriber::Subscriber<Service, Detections, ()>,
    frame_sub: iceoryx2::port::subscriber::Subscriber<Service, [u8], FrameHeader>,
    listener: iceoryx2::port::listener::Listener<Service>,
    udp: UdpSocket,
    uds: UnixStream,
    buf: Vec<u8>,
}

fn record(h: &mut Histogram<u64>, sent_ns: u64, now_ns: u64) {
    h.saturating_record(now_ns.saturating_sub(sent_ns).max(1));
}

/// The polling receiver (what the control thread does): spin on `next`,
/// which yields (send stamp, warm-up) per sample, until the phase ends.
/// Returns the samples recorded.
fn poll_until_done(
    h: &mut Histogram<u64>,
    end: &mut Ending,
    peer: &Peer,
    mut next: impl FnMut() -> Result<Option<(u64, bool)>>,
) -> Result<u64> {
    let mut got = 0u64;
    let mut spins = 0u32;
    loop {
        while let Some((sent, warm)) = next()? {
            let now = monotonic_ns();
            if !warm {
                record(h, sent, now);
                got += 1;
            }
        }
        spins = spins.wrapping_add(1);
        if (got >= end.want || spins.is_multiple_of(1024)) && end.check(got, &peer.lines)? {
            return Ok(got);
        }
        std::hint::spin_loop();
    }
}

impl Receivers {
    /// Receives one phase; returns the histogram and the lost count.
    fn run(&mut self, phase: &Phase, peer: &Peer) -> Result<(Histogram<u64>, u64)> {
        let mut h = new_histogram();
        let mut end = Ending::new(phase);
        let mut got = 0u64;
        match (phase.transport, phase.is_frame()) {
            (Transport::IoxPoll, false) => {
                let sub = &self.det_sub;
                got = poll_until_done(&mut h, &mut end, peer, || {
                    Ok(iox(sub.receive(), "receive detections")?.map(|s| {
                        (
                            s.payload().frame_sequence,
                            s.payload().capture_time_s != 0.0,
                        )
                    }))
                })?;
            }
            (Transport::IoxPoll, true) => {
                let sub = &self.frame_sub;
                got = poll_until_done(&mut h, &mut end, peer, || {
                    Ok(iox(sub.receive(), "receive frame")?.map(|s| {
                        let hdr = s.user_header();
                        (hdr.sequence, hdr.intrinsics_id != 0)
                    }))
                })?;
            }
            (Transport::IoxEvent, frame) => loop {
                iox(
                    self.listener.timed_wait(|_| {}, Duration::from_millis(20)),
                    "wait for an event",
                )?;
                if frame {
                    while let Some(s) = iox(self.frame_sub.receive(), "receive frame")? {
                        let hdr = s.user_header();
                        let (sent, warm) = (hdr.sequence, hdr.intrinsics_id != 0);
                        let now = monotonic_ns();
                        if !warm {
                            record(&mut h, sent, now);
                            got += 1;
                        }
                    }
                } else {
                    while let Some(s) = iox(self.det_sub.receive(), "receive detections")? {
                        let sent = s.payload().frame_sequence;
                        let warm = s.payload().capture_time_s != 0.0;
                        let now = monotonic_ns();
                        if !warm {
                            record(&mut h, sent, now);
                            got += 1;
                        }
                    }
                }
                if end.check(got, &peer.lines)? {
                    break;
                }
            },
            (Transport::Udp, false) => loop {
                match self.udp.recv(&mut self.buf) {
                    Ok(n) => {
                        let d: Detections = codec::decode(&self.buf[..n])
                            .map_err(|e| anyhow!("UDP detections: {e}"))?;
                        let now = monotonic_ns();
                        if d.capture_time_s == 0.0 {
                            record(&mut h, d.frame_sequence, now);
                            got += 1;
                        }
                    }
                    Err(e) if is_timeout(&e) => {}
                    Err(e) => return Err(e).context("UDP receive"),
                }
                if end.check(got, &peer.lines)? {
                    break;
                }
            },
            (Transport::Udp, true) => {
                let mut frame = vec![0u8; MAX_FRAME_BYTES + 4096];
                let mut chunk = vec![0u8; UDP_CHUNK_BYTES + CHUNK_HEADER_BYTES];
                let mut current: Option<(u32, u16, u16)> = None; // id, chunks seen, chunk count
                loop {
                    match self.udp.recv(&mut chunk) {
                        Ok(n) if n >= CHUNK_HEADER_BYTES => {
                            let id = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
                            let idx = u16::from_le_bytes([chunk[4], chunk[5]]);
                            let cnt = u16::from_le_bytes([chunk[6], chunk[7]]);
                            let total =
                                u32::from_le_bytes([chunk[8], chunk[9], chunk[10], chunk[11]])
                                    as usize;
                            let off = idx as usize * UDP_CHUNK_BYTES;
                            let data = &chunk[CHUNK_HEADER_BYTES..n];
                            if total > frame.len() || off + data.len() > total {
                                bail!("UDP frame chunk out of bounds");
                            }
                            let seen = match current {
                                Some((cur, seen, _)) if cur == id => seen,
                                // A new frame began (the last one, if
                                // incomplete, is counted as lost at the end).
                                _ => 0,
                            };
                            frame[off..off + data.len()].copy_from_slice(data);
                            let seen = seen + 1;
                            current = Some((id, seen, cnt));
                            if seen == cnt {
                                current = None;
                                let (hdr, px): (FrameHeader, &[u8]) =
                                    postcard::take_from_bytes(&frame[..total])
                                        .map_err(|e| anyhow!("UDP frame header: {e}"))?;
                                if px.len() as u64 != hdr.expected_len() {
                                    bail!(
                                        "UDP frame: {} pixel bytes, header says {}",
                                        px.len(),
                                        hdr.expected_len()
                                    );
                                }
                                let now = monotonic_ns();
                                if hdr.intrinsics_id == 0 {
                                    record(&mut h, hdr.sequence, now);
                                    got += 1;
                                }
                            }
                        }
                        Ok(_) => bail!("UDP: short datagram"),
                        Err(e) if is_timeout(&e) => {}
                        Err(e) => return Err(e).context("UDP receive"),
                    }
                    if end.check(got, &peer.lines)? {
                        break;
                    }
                }
            }
            (Transport::Uds, frame) => {
                // A stream never loses anything: read exactly what was sent.
                for _ in 0..phase.warmup + phase.count {
                    let mut len = [0u8; 4];
                    self.uds
                        .read_exact(&mut len)
                        .context("Unix socket receive")?;
                    let len = u32::from_le_bytes(len) as usize;
                    if len > self.buf.len() {
                        bail!("Unix socket: message of {len} bytes is too large");
                    }
                    self.uds
                        .read_exact(&mut self.buf[..len])
                        .context("Unix socket receive")?;
                    let (sent, warm) = if frame {
                        let (hdr, px): (FrameHeader, &[u8]) =
                            postcard::take_from_bytes(&self.buf[..len])
                                .map_err(|e| anyhow!("Unix socket frame header: {e}"))?;
                        if px.len() as u64 != hdr.expected_len() {
                            bail!(
                                "Unix socket frame: {} pixel bytes, header says {}",
                                px.len(),
                                hdr.expected_len()
                            );
                        }
                        (hdr.sequence, hdr.intrinsics_id != 0)
                    } else {
                        let d: Detections = codec::decode(&self.buf[..len])
                            .map_err(|e| anyhow!("Unix socket detections: {e}"))?;
                        (d.frame_sequence, d.capture_time_s != 0.0)
                    };
                    let now = monotonic_ns();
                    if !warm {
                        record(&mut h, sent, now);
                        got += 1;
                    }
                }
            }
        }
        // The sender's "done" (unless the loop above already saw it).
        if end.done_at.is_none() {
            let l = peer.line(Duration::from_secs(10))?;
            if !l.starts_with("done") {
                bail!("sending process: {l}");
            }
        }
        Ok((h, phase.count.saturating_sub(got)))
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

/// Asks for `bytes` of socket buffer (`SO_RCVBUFFORCE`/`SO_SNDBUFFORCE` as
/// root, else the capped `SO_RCVBUF`/`SO_SNDBUF`); returns what the kernel
/// reports it gave.
fn set_socket_buffer(fd: i32, receive: bool, bytes: usize) -> usize {
    let (force, plain) = if receive {
        (libc::SO_RCVBUFFORCE, libc::SO_RCVBUF)
    } else {
        (libc::SO_SNDBUFFORCE, libc::SO_SNDBUF)
    };
    let v = bytes.min(i32::MAX as usize) as libc::c_int;
    let size = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: `fd` is an open socket owned by the caller; `v` lives across
    // the calls and `size` is its size.
    unsafe {
        let p = (&v as *const libc::c_int).cast();
        if libc::setsockopt(fd, libc::SOL_SOCKET, force, p, size) != 0 {
            let _ = libc::setsockopt(fd, libc::SOL_SOCKET, plain, p, size);
        }
        let mut got: libc::c_int = 0;
        let mut len = size;
        if libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            plain,
            (&mut got as *mut libc::c_int).cast(),
            &mut len,
        ) == 0
        {
            got.max(0) as usize
        } else {
            0
        }
    }
}

/// /proc/loadavg's three load averages, if readable.
pub(crate) fn load_average() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut it = s.split_whitespace().map(|w| w.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

/// The CPUs this process may run on.
fn allowed_cpus() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data (all-zero is the empty set);
    // sched_getaffinity only writes into it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let size = std::mem::size_of::<libc::cpu_set_t>();
    if unsafe { libc::sched_getaffinity(0, size, &mut set) } != 0 {
        return Vec::new();
    }
    (0..libc::CPU_SETSIZE as usize)
        // SAFETY: the index is below CPU_SETSIZE.
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect()
}

/// Pins the calling thread to `cpu`; false if the kernel refused.
fn pin_to(cpu: usize) -> bool {
    if cpu >= libc::CPU_SETSIZE as usize {
        return false;
    }
    // SAFETY: as above; CPU_SET with an index below CPU_SETSIZE, and
    // sched_setaffinity only reads the set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

/// Runs the whole benchmark. Human progress goes to stderr.
pub fn run(length: PhaseLength) -> Result<(IpcReport, Vec<Panel>)> {
    let count_for = |rate: f64| -> u64 {
        match length {
            PhaseLength::Seconds(s) => ((s * rate).round() as u64).max(1),
            PhaseLength::Samples(n) => n.max(1),
        }
    };
    let det_count = count_for(DETECTIONS_RATE_HZ);
    let frame_count = count_for(FRAME_RATE_HZ);
    let det = |transport| Phase {
        transport,
        width: 0,
        height: 0,
        warmup: 50,
        count: det_count,
        rate_hz: DETECTIONS_RATE_HZ as u32,
    };
    let frame = |transport, (width, height): (u32, u32)| Phase {
        transport,
        width,
        height,
        warmup: 10,
        count: frame_count,
        rate_hz: FRAME_RATE_HZ as u32,
    };

    let pid = std::process::id();
    let instance = format!("bench{pid}");
    let node = iox(ipc::node("robochop-bench-ipc"), "create node")
        .map_err(|e| anyhow!("{e} (is /dev/shm writable?)"))?;
    let det_sub = iox(
        iox(ipc::detections(&node, &instance), "detections service")?
            .subscriber_builder()
            .create(),
        "detections subscriber",
    )?;
    let frame_sub = iox(
        iox(ipc::camera_frame(&node, &instance), "frame service")?
            .subscriber_builder()
            .create(),
        "frame subscriber",
    )?;
    let listener = iox(
        wakeup_service(&node, &instance)?
            .listener_builder()
            .create(),
        "event listener",
    )?;
    let udp = UdpSocket::bind("127.0.0.1:0").context("binding a UDP socket on 127.0.0.1")?;
    let udp_rcvbuf = set_socket_buffer(udp.as_raw_fd(), true, SOCKET_BUFFER_BYTES);
    udp.set_read_timeout(Some(Duration::from_millis(20)))?;
    let udp_port = udp.local_addr()?.port();
    let uds_path = std::env::temp_dir().join(format!("robochop-bench-ipc-{pid}.sock"));
    let _ = std::fs::remove_file(&uds_path);
    let uds_listener = UnixListener::bind(&uds_path)
        .with_context(|| format!("binding the Unix socket {}", uds_path.display()))?;
    // Remove the socket file however this function ends.
    struct RemoveOnDrop(PathBuf);
    impl Drop for RemoveOnDrop {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
    let _remove = RemoveOnDrop(uds_path.clone());

    // Sender and receiver on two different CPUs, as the processes of the
    // product are: otherwise, whenever the sender's timer fires on the
    // receiver's CPU, the "latency" is a context switch back and forth.
    let cpus = allowed_cpus();
    let (receiver_cpu, sender_cpu) = match cpus.as_slice() {
        [.., a, b] if pin_to(*b) => (Some(*b), Some(*a)),
        _ => (None, None),
    };
    let exe = std::env::current_exe().context("finding the robochop executable")?;
    let mut command = Command::new(&exe);
    command.arg("bench-ipc-peer");
    if let Some(c) = sender_cpu {
        command.args(["--cpu", &c.to_string()]);
    }
    let mut child = command
        .args(["--instance", &instance])
        .args(["--udp-port", &udp_port.to_string()])
        .arg("--uds-path")
        .arg(&uds_path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| format!("starting the sending process {}", exe.display()))?;
    let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
        bail!("the sending process has no stdin/stdout pipes");
    };
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut peer = Peer {
        child,
        stdin,
        lines,
    };
    let ready = peer.line(Duration::from_secs(20))?;
    if ready != "ready" {
        bail!("sending process: {ready}");
    }
    let (uds, _) = uds_listener.accept().context("accepting the Unix socket")?;
    uds.set_read_timeout(Some(Duration::from_secs(10)))?;
    let mut rx = Receivers {
        det_sub,
        frame_sub,
        listener,
        udp,
        uds,
        buf: vec![0u8; MAX_FRAME_BYTES + 4096],
    };

    let mut run_phase = |phase: Phase, label: &str| -> Result<(Stats, Histogram<u64>)> {
        eprint!("bench ipc: {label:<34} ");
        peer.send_line(&phase.to_line())?;
        let (h, lost) = rx.run(&phase, &peer)?;
        let s = Stats::of(&h, lost);
        eprintln!(
            "p50 {:>8.2}  p99 {:>8.2}  p99.9 {:>8.2}  max {:>9.2} us  ({} msgs{})",
            s.p50_us,
            s.p99_us,
            s.p999_us,
            s.max_us,
            s.count,
            if lost > 0 {
                format!(", {lost} lost")
            } else {
                String::new()
            }
        );
        Ok((s, h))
    };

    let (iox_det, h_iox_det) = run_phase(det(Transport::IoxPoll), "iceoryx2 polled, detections")?;
    let mut sizes = Vec::new();
    let mut h_iox_frame = None;
    let mut iox_frame = Stats::default();
    for size in FRAME_SIZES {
        let label = format!("iceoryx2 polled, frame {}x{}", size.0, size.1);
        let (s, h) = run_phase(frame(Transport::IoxPoll, size), &label)?;
        if size == (640, 480) {
            iox_frame = s;
            h_iox_frame = Some(h);
        }
        sizes.push(SizeStats {
            width: size.0,
            height: size.1,
            bytes: size.0 as usize * size.1 as usize * 3,
            stats: s,
        });
    }
    let vga = (640, 480);
    let (ev_det, h_ev_det) = run_phase(det(Transport::IoxEvent), "iceoryx2 event, detections")?;
    let (ev_frame, h_ev_frame) = run_phase(
        frame(Transport::IoxEvent, vga),
        "iceoryx2 event, frame 640x480",
    )?;
    let (udp_det, h_udp_det) = run_phase(det(Transport::Udp), "UDP loopback, detections")?;
    let (udp_frame, h_udp_frame) =
        run_phase(frame(Transport::Udp, vga), "UDP loopback, frame 640x480")?;
    let (uds_det, h_uds_det) = run_phase(det(Transport::Uds), "Unix socket, detections")?;
    let (uds_frame, h_uds_frame) =
        run_phase(frame(Transport::Uds, vga), "Unix socket, frame 640x480")?;
    peer.send_line("quit")?;
    drop(peer);

    let p50s: Vec<f64> = sizes.iter().map(|s| s.stats.p50_us).collect();
    let spread = p50s.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        / p50s.iter().copied().fold(f64::INFINITY, f64::min);
    let bytes: Vec<f64> = sizes.iter().map(|s| s.bytes as f64).collect();
    let bytes_ratio = bytes.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        / bytes.iter().copied().fold(f64::INFINITY, f64::min);
    let ratio = udp_det.p50_us / iox_det.p50_us;
    let det_msg = full_detections();
    let report = IpcReport {
        bench: "ipc",
        iceoryx2: IceoryxReport {
            what: "iceoryx2 zero-copy, subscriber polling receive() in a loop: what the 1 kHz control thread does once per cycle (never blocks; the cycle phase adds up to 1 ms on top in the product)".into(),
            detections: iox_det,
            frame: iox_frame,
            frame_sizes: sizes,
        },
        iceoryx2_event: TransportReport {
            what: "iceoryx2 zero-copy, sender notify()s an event service, receiver sleeps in the listener until woken: how the supervisor and vision-host wait for detections and frames".into(),
            detections: ev_det,
            frame: ev_frame,
        },
        udp: TransportReport {
            what: "UDP over loopback, postcard-encoded, blocking receive; frames in 60 000-byte datagrams reassembled: the transport the real arm speaks".into(),
            detections: udp_det,
            frame: udp_frame,
        },
        unix_socket: TransportReport {
            what: "Unix domain stream socket, length-prefixed postcard, blocking receive".into(),
            detections: uds_det,
            frame: uds_frame,
        },
        detections_bytes: std::mem::size_of::<Detections>(),
        detections_postcard_bytes: codec::encode_to_vec(&det_msg).map(|v| v.len()).unwrap_or(0),
        detections_rate_hz: DETECTIONS_RATE_HZ,
        frame_rate_hz: FRAME_RATE_HZ,
        udp_chunk_bytes: UDP_CHUNK_BYTES,
        udp_receive_buffer_bytes: udp_rcvbuf,
        goals: Goals {
            iceoryx2_detections_p50_us: iox_det.p50_us,
            iceoryx2_detections_p50_under_2us: iox_det.p50_us < 2.0,
            udp_over_iceoryx2_detections_p50: ratio,
            udp_at_least_10x_iceoryx2: ratio >= 10.0,
            iceoryx2_frame_p50_spread: spread,
            frame_bytes_ratio: bytes_ratio,
        },
        machine: Machine {
            // Counted before the pinning above narrowed this thread's set.
            cpus: cpus.len().max(1),
            load_average: load_average(),
            receiver_cpu,
            sender_cpu,
        },
    };

    let dist = |name: &str, h: &Histogram<u64>| Series {
        name: name.to_string(),
        points: plots::latency_distribution(h, 12),
    };
    let h_iox_frame = h_iox_frame.unwrap_or_else(new_histogram);
    let panels = vec![
        Panel::Lines {
            title: format!(
                "Detections ({} B struct, {} B postcard) at 1 kHz: one-way latency",
                report.detections_bytes, report.detections_postcard_bytes
            ),
            x_label: "latency (us, log scale)".into(),
            y_label: "share of messages (%)".into(),
            log_x: true,
            series: vec![
                dist("iceoryx2 polled", &h_iox_det),
                dist("iceoryx2 event", &h_ev_det),
                dist("UDP loopback", &h_udp_det),
                dist("Unix socket", &h_uds_det),
            ],
        },
        Panel::Lines {
            title: "640x480 RGB frame (921 600 B) at 200 Hz: one-way latency".into(),
            x_label: "latency (us, log scale)".into(),
            y_label: "share of frames (%)".into(),
            log_x: true,
            series: vec![
                dist("iceoryx2 polled", &h_iox_frame),
                dist("iceoryx2 event", &h_ev_frame),
                dist("UDP loopback", &h_udp_frame),
                dist("Unix socket", &h_uds_frame),
            ],
        },
        Panel::Bars {
            title: "iceoryx2 polled frame delivery by frame size (zero-copy: flat)".into(),
            y_label: "latency (us, log scale)".into(),
            categories: report
                .iceoryx2
                .frame_sizes
                .iter()
                .map(|s| format!("{}x{} ({} KB)", s.width, s.height, s.bytes / 1000))
                .collect(),
            series: vec![
                (
                    "p50".into(),
                    report
                        .iceoryx2
                        .frame_sizes
                        .iter()
                        .map(|s| s.stats.p50_us)
                        .collect(),
                ),
                (
                    "p99".into(),
                    report
                        .iceoryx2
                        .frame_sizes
                        .iter()
                        .map(|s| s.stats.p99_us)
                        .collect(),
                ),
                (
                    "max".into(),
                    report
                        .iceoryx2
                        .frame_sizes
                        .iter()
                        .map(|s| s.stats.max_us)
                        .collect(),
                ),
            ],
        },
    ];
    Ok((report, panels))
}

// ------------------------------------------------------------------ sender

/// The hidden `bench-ipc-peer` subcommand: the sending process. Talks to
/// the receiver over stdin (phase requests) and stdout (`ready`, `done N`,
/// `error ...`); human messages go to stderr. Exits at `quit` or when stdin
/// closes (the receiver is gone).
pub fn peer(args: &PeerArgs) -> Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    match peer_inner(args, &mut out) {
        Ok(()) => Ok(ExitCode::SUCCESS),
        Err(e) => {
            // Tell the receiver (it may be waiting for a line), then fail.
            let _ = writeln!(out, "error {e:#}");
            let _ = out.flush();
            Err(e)
        }
    }
}

struct Senders {
    det_pub: iceoryx2::port::publisher::Publisher<Service, Detections, ()>,
    frame_pub: iceoryx2::port::publisher::Publisher<Service, [u8], FrameHeader>,
    notifier: iceoryx2::port::notifier::Notifier<Service>,
    udp: UdpSocket,
    uds: UnixStream,
    detections: Detections,
    encoded: Vec<u8>,
    datagram: Vec<u8>,
}

fn peer_inner(args: &PeerArgs, out: &mut impl Write) -> Result<()> {
    if let Some(c) = args.cpu
        && !pin_to(c)
    {
        eprintln!("bench ipc: could not pin the sender to CPU {c}; it runs unpinned");
    }
    let node = iox(ipc::node("robochop-bench-ipc-peer"), "create node")?;
    let det_pub = iox(
        iox(ipc::detections(&node, &args.instance), "detections service")?
            .publisher_builder()
            .create(),
        "detections publisher",
    )?;
    let frame_pub = iox(
        iox(ipc::camera_frame(&node, &args.instance), "frame service")?
            .publisher_builder()
            .initial_max_slice_len(MAX_FRAME_BYTES)
            .create(),
        "frame publisher",
    )?;
    let notifier = iox(
        wakeup_service(&node, &args.instance)?
            .notifier_builder()
            .create(),
        "event notifier",
    )?;
    let udp = UdpSocket::bind("127.0.0.1:0").context("binding a UDP socket")?;
    set_socket_buffer(udp.as_raw_fd(), false, SOCKET_BUFFER_BYTES);
    udp.connect(("127.0.0.1", args.udp_port))
        .context("connecting the UDP socket")?;
    let uds = UnixStream::connect(&args.uds_path)
        .with_context(|| format!("connecting to {}", args.uds_path.display()))?;
    let mut s = Senders {
        det_pub,
        frame_pub,
        notifier,
        udp,
        uds,
        detections: full_detections(),
        encoded: vec![0u8; codec::max_encoded_len::<Detections>() + MAX_FRAME_BYTES + 4096],
        datagram: vec![0u8; UDP_CHUNK_BYTES + CHUNK_HEADER_BYTES],
    };
    writeln!(out, "ready")?;
    out.flush()?;
    let mut frames: Vec<((u32, u32), Vec<u8>)> = Vec::new();
    for line in std::io::stdin().lock().lines() {
        let line = line.context("reading the receiver's request")?;
        if line == "quit" {
            break;
        }
        let phase = Phase::parse(&line)?;
        let px = if phase.is_frame() {
            let key = (phase.width, phase.height);
            if !frames.iter().any(|(k, _)| *k == key) {
                frames.push((key, pixels(phase.frame_bytes())));
            }
            frames
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| v.as_slice())
        } else {
            None
        };
        let sent = s.send_phase(&phase, px)?;
        writeln!(out, "done {sent}")?;
        out.flush()?;
    }
    Ok(())
}

impl Senders {
    fn send_phase(&mut self, phase: &Phase, px: Option<&[u8]>) -> Result<u64> {
        let mut clock = PeriodicClock::new(Duration::from_secs_f64(1.0 / f64::from(phase.rate_hz)))
            .map_err(|e| anyhow!("sender clock: {e}"))?;
        let mut sent = 0;
        for i in 0..phase.warmup + phase.count {
            let _ = clock.wait_next();
            let warm = i < phase.warmup;
            match (phase.transport, px) {
                (Transport::IoxPoll | Transport::IoxEvent, None) => {
                    let sample = iox(self.det_pub.loan_uninit(), "loan")?;
                    // The producer fills the sample in shared memory...
                    let mut sample = sample.write_payload(self.detections);
                    sample.payload_mut().capture_time_s = if warm { 1.0 } else { 0.0 };
                    // ...and the clock starts when it hands it over.
                    sample.payload_mut().frame_sequence = monotonic_ns();
                    iox(sample.send(), "send detections")?;
                    if phase.transport == Transport::IoxEvent {
                        iox(self.notifier.notify(), "notify")?;
                    }
                }
                (Transport::IoxPoll | Transport::IoxEvent, Some(px)) => {
                    let sample = iox(self.frame_pub.loan_slice_uninit(px.len()), "loan frame")?;
                    let mut sample = sample.write_from_slice(px);
                    let mut hdr = frame_header(phase.width, phase.height, warm);
                    hdr.sequence = monotonic_ns();
                    *sample.user_header_mut() = hdr;
                    iox(sample.send(), "send frame")?;
                    if phase.transport == Transport::IoxEvent {
                        iox(self.notifier.notify(), "notify")?;
                    }
                }
                (Transport::Udp, None) => {
                    self.detections.capture_time_s = if warm { 1.0 } else { 0.0 };
                    self.detections.frame_sequence = monotonic_ns();
                    let n = codec::encode(&self.detections, &mut self.encoded)
                        .map_err(|e| anyhow!("encode: {e}"))?
                        .len();
                    // A lost datagram is a figure (counted by the receiver), not an error.
                    let _ = self.udp.send(&self.encoded[..n]);
                }
                (Transport::Udp, Some(px)) => {
                    let mut hdr = frame_header(phase.width, phase.height, warm);
                    hdr.sequence = monotonic_ns();
                    let head = postcard::to_slice(&hdr, &mut self.encoded)
                        .map_err(|e| anyhow!("encode: {e}"))?
                        .len();
                    self.send_udp_frame(i as u32, head, px);
                }
                (Transport::Uds, None) => {
                    self.detections.capture_time_s = if warm { 1.0 } else { 0.0 };
                    self.detections.frame_sequence = monotonic_ns();
                    let n = codec::encode(&self.detections, &mut self.encoded[4..])
                        .map_err(|e| anyhow!("encode: {e}"))?
                        .len();
                    self.encoded[..4].copy_from_slice(&(n as u32).to_le_bytes());
                    self.uds
                        .write_all(&self.encoded[..4 + n])
                        .context("Unix socket send")?;
                }
                (Transport::Uds, Some(px)) => {
                    let mut hdr = frame_header(phase.width, phase.height, warm);
                    hdr.sequence = monotonic_ns();
                    let head = postcard::to_slice(&hdr, &mut self.encoded[4..])
                        .map_err(|e| anyhow!("encode: {e}"))?
                        .len();
                    let total = (head + px.len()) as u32;
                    self.encoded[..4].copy_from_slice(&total.to_le_bytes());
                    self.uds
                        .write_all(&self.encoded[..4 + head])
                        .and_then(|()| self.uds.write_all(px))
                        .context("Unix socket send")?;
                }
            }
            sent += 1;
        }
        Ok(sent)
    }

    /// Sends postcard(header) (`self.encoded[..head]`) followed by `px` as
    /// numbered datagrams.
    fn send_udp_frame(&mut self, id: u32, head: usize, px: &[u8]) {
        let total = head + px.len();
        let count = total.div_ceil(UDP_CHUNK_BYTES);
        for idx in 0..count {
            let off = idx * UDP_CHUNK_BYTES;
            let end = (off + UDP_CHUNK_BYTES).min(total);
            let d = &mut self.datagram;
            d[0..4].copy_from_slice(&id.to_le_bytes());
            d[4..6].copy_from_slice(&(idx as u16).to_le_bytes());
            d[6..8].copy_from_slice(&(count as u16).to_le_bytes());
            d[8..12].copy_from_slice(&(total as u32).to_le_bytes());
            // The message is header bytes then pixels; copy this chunk's
            // part of each.
            let mut w = CHUNK_HEADER_BYTES;
            if off < head {
                let h_end = end.min(head);
                d[w..w + h_end - off].copy_from_slice(&self.encoded[off..h_end]);
                w += h_end - off;
            }
            let p_start = off.max(head) - head;
            let p_end = end - head;
            if p_end > p_start {
                d[w..w + p_end - p_start].copy_from_slice(&px[p_start..p_end]);
                w += p_end - p_start;
            }
            let _ = self.udp.send(&d[..w]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_lines_round_trip() {
        let p = Phase {
            transport: Transport::Udp,
            width: 640,
            height: 480,
            warmup: 3,
            count: 10,
            rate_hz: 200,
        };
        assert_eq!(Phase::parse(&p.to_line()).ok(), Some(p));
        assert!(Phase::parse("run udp 640 480 3 10").is_err());
        assert!(Phase::parse("run tcp 0 0 3 10 1000").is_err());
        assert!(Phase::parse("run udp 4000 4000 3 10 1000").is_err());
        assert!(Phase::parse("run udp 0 0 3 10 0").is_err());
    }

    #[test]
    fn full_detections_is_about_20_kb_on_the_wire_and_decodes() {
        let d = full_detections();
        assert_eq!(d.objects().len(), MAX_OBJECTS);
        let bytes = codec::encode_to_vec(&d).expect("encodes");
        assert!(
            (15_000..=Detections::SIZE_BYTES * 2).contains(&bytes.len()),
            "{}",
            bytes.len()
        );
        assert!(bytes.len() < 65_507, "fits one UDP datagram");
        let back: Detections = codec::decode_message(&bytes).expect("valid message");
        assert_eq!(back, d);
    }
}
