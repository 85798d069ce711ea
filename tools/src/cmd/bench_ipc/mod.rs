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
//!
//! The receiving end is [`receiver`], the sending process [`sender`], the
//! figures and charts [`report`]; this module holds what both ends share:
//! the phase protocol and the messages sent.

mod os;
mod receiver;
mod report;
mod sender;

use std::fmt::Debug;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, anyhow};
use clap::Args;
use hdrhistogram::Histogram;
use iceoryx2::prelude::ServiceName;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use robochop_shared::fixed_vec::FixedVec;
use robochop_shared::food::FoodClass;
use robochop_shared::ipc::{MAX_FRAME_BYTES, Service};
use robochop_shared::messages::{
    DetectedObject, Detections, FrameHeader, MAX_CONTOUR_POINTS, MAX_OBJECTS, PixelFormat,
};
use robochop_shared::services;

pub(crate) use os::load_average;
pub use receiver::run;
pub use report::Machine;
pub use sender::peer;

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

#[cfg(test)]
mod tests {
    use super::*;
    use robochop_shared::codec;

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
