//! The sending process of `robochop bench ipc` (the hidden
//! `bench-ipc-peer`): it opens every sending end, then sends each phase the
//! receiver asks for at its fixed rate, stamping each message last.

use std::io::{BufRead, Write};
use std::net::UdpSocket;
use std::os::fd::AsRawFd;
use std::os::unix::net::UnixStream;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use robochop_rt::rt::{CycleClock, PeriodicClock, monotonic_ns};
use robochop_shared::codec;
use robochop_shared::ipc::{self, MAX_FRAME_BYTES, Service};
use robochop_shared::messages::{Detections, FrameHeader};

use super::os::{pin_to, set_socket_buffer};
use super::{
    CHUNK_HEADER_BYTES, PeerArgs, Phase, SOCKET_BUFFER_BYTES, Transport, UDP_CHUNK_BYTES,
    frame_header, full_detections, iox, pixels, wakeup_service,
};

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
