//! The receiving end of `robochop bench ipc`: it opens every receiving
//! end, starts the sender, asks it for one phase after the other and
//! records each message's one-way latency.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::UdpSocket;
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use hdrhistogram::Histogram;
use robochop_rt::rt::monotonic_ns;
use robochop_shared::codec;
use robochop_shared::ipc::{self, MAX_FRAME_BYTES, Service};
use robochop_shared::messages::{Detections, FrameHeader};

use super::os::{Pinning, is_timeout, set_socket_buffer};
use super::report::{self, IpcReport, Measured, Measurements, SizeStats, Stats};
use super::{
    CHUNK_HEADER_BYTES, DETECTIONS_RATE_HZ, FRAME_RATE_HZ, FRAME_SIZES, Phase, PhaseLength,
    SOCKET_BUFFER_BYTES, Transport, UDP_CHUNK_BYTES, iox, new_histogram, wakeup_service,
};
use crate::plots::Panel;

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
        let got = match (phase.transport, phase.is_frame()) {
            (Transport::IoxPoll, false) => self.poll_detections(&mut h, &mut end, peer)?,
            (Transport::IoxPoll, true) => self.poll_frames(&mut h, &mut end, peer)?,
            (Transport::IoxEvent, frame) => self.wait_for_events(frame, &mut h, &mut end, peer)?,
            (Transport::Udp, false) => self.udp_detections(&mut h, &mut end, peer)?,
            (Transport::Udp, true) => self.udp_frames(&mut h, &mut end, peer)?,
            (Transport::Uds, frame) => self.uds_messages(phase, frame, &mut h)?,
        };
        // The sender's "done" (unless the loop above already saw it).
        if end.done_at.is_none() {
            let l = peer.line(Duration::from_secs(10))?;
            if !l.starts_with("done") {
                bail!("sending process: {l}");
            }
        }
        Ok((h, phase.count.saturating_sub(got)))
    }

    /// iceoryx2 detections, polled.
    fn poll_detections(
        &self,
        h: &mut Histogram<u64>,
        end: &mut Ending,
        peer: &Peer,
    ) -> Result<u64> {
        let sub = &self.det_sub;
        poll_until_done(h, end, peer, || {
            Ok(iox(sub.receive(), "receive detections")?.map(|s| {
                (
                    s.payload().frame_sequence,
                    s.payload().capture_time_s != 0.0,
                )
            }))
        })
    }

    /// iceoryx2 frames, polled.
    fn poll_frames(&self, h: &mut Histogram<u64>, end: &mut Ending, peer: &Peer) -> Result<u64> {
        let sub = &self.frame_sub;
        poll_until_done(h, end, peer, || {
            Ok(iox(sub.receive(), "receive frame")?.map(|s| {
                let hdr = s.user_header();
                (hdr.sequence, hdr.intrinsics_id != 0)
            }))
        })
    }

    /// Everything the iceoryx2 subscriber of frames (or of detections)
    /// holds now; returns the samples recorded.
    fn take_iox(&self, frame: bool, h: &mut Histogram<u64>) -> Result<u64> {
        let mut got = 0u64;
        if frame {
            while let Some(s) = iox(self.frame_sub.receive(), "receive frame")? {
                let hdr = s.user_header();
                let (sent, warm) = (hdr.sequence, hdr.intrinsics_id != 0);
                let now = monotonic_ns();
                if !warm {
                    record(h, sent, now);
                    got += 1;
                }
            }
        } else {
            while let Some(s) = iox(self.det_sub.receive(), "receive detections")? {
                let sent = s.payload().frame_sequence;
                let warm = s.payload().capture_time_s != 0.0;
                let now = monotonic_ns();
                if !warm {
                    record(h, sent, now);
                    got += 1;
                }
            }
        }
        Ok(got)
    }

    /// iceoryx2, event-driven: sleep in the listener until woken, then take
    /// what arrived.
    fn wait_for_events(
        &self,
        frame: bool,
        h: &mut Histogram<u64>,
        end: &mut Ending,
        peer: &Peer,
    ) -> Result<u64> {
        let mut got = 0u64;
        loop {
            iox(
                self.listener.timed_wait(|_| {}, Duration::from_millis(20)),
                "wait for an event",
            )?;
            got += self.take_iox(frame, h)?;
            if end.check(got, &peer.lines)? {
                return Ok(got);
            }
        }
    }

    /// Detections over UDP, one datagram each.
    fn udp_detections(
        &mut self,
        h: &mut Histogram<u64>,
        end: &mut Ending,
        peer: &Peer,
    ) -> Result<u64> {
        let mut got = 0u64;
        loop {
            match self.udp.recv(&mut self.buf) {
                Ok(n) => {
                    let d: Detections = codec::decode(&self.buf[..n])
                        .map_err(|e| anyhow!("UDP detections: {e}"))?;
                    let now = monotonic_ns();
                    if d.capture_time_s == 0.0 {
                        record(h, d.frame_sequence, now);
                        got += 1;
                    }
                }
                Err(e) if is_timeout(&e) => {}
                Err(e) => return Err(e).context("UDP receive"),
            }
            if end.check(got, &peer.lines)? {
                return Ok(got);
            }
        }
    }

    /// Frames over UDP, reassembled from their numbered datagrams.
    fn udp_frames(&mut self, h: &mut Histogram<u64>, end: &mut Ending, peer: &Peer) -> Result<u64> {
        let mut frames = UdpFrames::new();
        let mut got = 0u64;
        loop {
            match self.udp.recv(&mut frames.chunk) {
                Ok(n) if n >= CHUNK_HEADER_BYTES => {
                    if frames.take_chunk(n, h)? {
                        got += 1;
                    }
                }
                Ok(_) => bail!("UDP: short datagram"),
                Err(e) if is_timeout(&e) => {}
                Err(e) => return Err(e).context("UDP receive"),
            }
            if end.check(got, &peer.lines)? {
                return Ok(got);
            }
        }
    }

    /// Detections or frames over the Unix socket: a stream never loses
    /// anything, so read exactly what was sent.
    fn uds_messages(&mut self, phase: &Phase, frame: bool, h: &mut Histogram<u64>) -> Result<u64> {
        let mut got = 0u64;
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
                record(h, sent, now);
                got += 1;
            }
        }
        Ok(got)
    }
}

/// A UDP frame being reassembled from its datagrams.
struct UdpFrames {
    frame: Vec<u8>,
    /// The datagram last received.
    chunk: Vec<u8>,
    /// The frame in progress: id, chunks seen, chunk count.
    current: Option<(u32, u16, u16)>,
}

impl UdpFrames {
    fn new() -> Self {
        Self {
            frame: vec![0u8; MAX_FRAME_BYTES + 4096],
            chunk: vec![0u8; UDP_CHUNK_BYTES + CHUNK_HEADER_BYTES],
            current: None,
        }
    }

    /// Takes in the `n`-byte datagram in `chunk`; true when it completed a
    /// frame that was recorded (not a warm-up one).
    fn take_chunk(&mut self, n: usize, h: &mut Histogram<u64>) -> Result<bool> {
        let chunk = &self.chunk;
        let id = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
        let idx = u16::from_le_bytes([chunk[4], chunk[5]]);
        let cnt = u16::from_le_bytes([chunk[6], chunk[7]]);
        let total = u32::from_le_bytes([chunk[8], chunk[9], chunk[10], chunk[11]]) as usize;
        let off = idx as usize * UDP_CHUNK_BYTES;
        let data = &chunk[CHUNK_HEADER_BYTES..n];
        if total > self.frame.len() || off + data.len() > total {
            bail!("UDP frame chunk out of bounds");
        }
        let seen = match self.current {
            Some((cur, seen, _)) if cur == id => seen,
            // A new frame began (the last one, if incomplete, is counted as
            // lost at the end).
            _ => 0,
        };
        self.frame[off..off + data.len()].copy_from_slice(data);
        let seen = seen + 1;
        self.current = Some((id, seen, cnt));
        if seen != cnt {
            return Ok(false);
        }
        self.current = None;
        let (hdr, px): (FrameHeader, &[u8]) = postcard::take_from_bytes(&self.frame[..total])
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
            record(h, hdr.sequence, now);
            return Ok(true);
        }
        Ok(false)
    }
}

/// The receiving ends, open before the sender starts: the iceoryx2
/// subscribers and listener, the UDP socket and the Unix socket's listener
/// (its file removed however the benchmark ends).
struct ReceivingEnds {
    det_sub: iceoryx2::port::subscriber::Subscriber<Service, Detections, ()>,
    frame_sub: iceoryx2::port::subscriber::Subscriber<Service, [u8], FrameHeader>,
    listener: iceoryx2::port::listener::Listener<Service>,
    udp: UdpSocket,
    /// Receive buffer the UDP socket got, bytes.
    udp_rcvbuf: usize,
    uds_path: PathBuf,
    uds_listener: UnixListener,
}

/// Removes the Unix socket's file when dropped.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

impl ReceivingEnds {
    fn open(node: &iceoryx2::node::Node<Service>, instance: &str, pid: u32) -> Result<Self> {
        let det_sub = iox(
            iox(ipc::detections(node, instance), "detections service")?
                .subscriber_builder()
                .create(),
            "detections subscriber",
        )?;
        let frame_sub = iox(
            iox(ipc::camera_frame(node, instance), "frame service")?
                .subscriber_builder()
                .create(),
            "frame subscriber",
        )?;
        let listener = iox(
            wakeup_service(node, instance)?.listener_builder().create(),
            "event listener",
        )?;
        let udp = UdpSocket::bind("127.0.0.1:0").context("binding a UDP socket on 127.0.0.1")?;
        let udp_rcvbuf = set_socket_buffer(udp.as_raw_fd(), true, SOCKET_BUFFER_BYTES);
        udp.set_read_timeout(Some(Duration::from_millis(20)))?;
        let uds_path = std::env::temp_dir().join(format!("robochop-bench-ipc-{pid}.sock"));
        let _ = std::fs::remove_file(&uds_path);
        let uds_listener = UnixListener::bind(&uds_path)
            .with_context(|| format!("binding the Unix socket {}", uds_path.display()))?;
        Ok(Self {
            det_sub,
            frame_sub,
            listener,
            udp,
            udp_rcvbuf,
            uds_path,
            uds_listener,
        })
    }

    /// Accepts the sender's Unix socket connection: the receivers, ready.
    fn connect(self) -> Result<Receivers> {
        let (uds, _) = self
            .uds_listener
            .accept()
            .context("accepting the Unix socket")?;
        uds.set_read_timeout(Some(Duration::from_secs(10)))?;
        Ok(Receivers {
            det_sub: self.det_sub,
            frame_sub: self.frame_sub,
            listener: self.listener,
            udp: self.udp,
            uds,
            buf: vec![0u8; MAX_FRAME_BYTES + 4096],
        })
    }
}

impl Peer {
    /// Starts the sending process (this executable's hidden
    /// `bench-ipc-peer`) and waits for its `ready`.
    fn start(instance: &str, ends: &ReceivingEnds, cpu: Option<usize>) -> Result<Self> {
        let exe = std::env::current_exe().context("finding the robochop executable")?;
        let udp_port = ends.udp.local_addr()?.port();
        let mut command = Command::new(&exe);
        command.arg("bench-ipc-peer");
        if let Some(c) = cpu {
            command.args(["--cpu", &c.to_string()]);
        }
        let mut child = command
            .args(["--instance", instance])
            .args(["--udp-port", &udp_port.to_string()])
            .arg("--uds-path")
            .arg(&ends.uds_path)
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
        let peer = Peer {
            child,
            stdin,
            lines,
        };
        let ready = peer.line(Duration::from_secs(20))?;
        if ready != "ready" {
            bail!("sending process: {ready}");
        }
        Ok(peer)
    }
}

/// The phases of one run, at the length asked for.
struct Phases {
    det_count: u64,
    frame_count: u64,
}

impl Phases {
    fn new(length: PhaseLength) -> Self {
        let count_for = |rate: f64| -> u64 {
            match length {
                PhaseLength::Seconds(s) => ((s * rate).round() as u64).max(1),
                PhaseLength::Samples(n) => n.max(1),
            }
        };
        Self {
            det_count: count_for(DETECTIONS_RATE_HZ),
            frame_count: count_for(FRAME_RATE_HZ),
        }
    }

    fn detections(&self, transport: Transport) -> Phase {
        Phase {
            transport,
            width: 0,
            height: 0,
            warmup: 50,
            count: self.det_count,
            rate_hz: DETECTIONS_RATE_HZ as u32,
        }
    }

    fn frame(&self, transport: Transport, (width, height): (u32, u32)) -> Phase {
        Phase {
            transport,
            width,
            height,
            warmup: 10,
            count: self.frame_count,
            rate_hz: FRAME_RATE_HZ as u32,
        }
    }
}

/// The receiver and the sender, connected: runs the phases one by one.
struct Bench {
    peer: Peer,
    rx: Receivers,
}

impl Bench {
    /// Asks the sender for `phase`, receives it and prints its figures.
    fn phase(&mut self, phase: Phase, label: &str) -> Result<Measured> {
        eprint!("bench ipc: {label:<34} ");
        self.peer.send_line(&phase.to_line())?;
        let (h, lost) = self.rx.run(&phase, &self.peer)?;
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
    }

    /// Every phase, in the report's order; then tells the sender to quit.
    fn measure(mut self, phases: &Phases) -> Result<Measurements> {
        let iox_det = self.phase(
            phases.detections(Transport::IoxPoll),
            "iceoryx2 polled, detections",
        )?;
        let mut sizes = Vec::new();
        let mut iox_frame = None;
        for size in FRAME_SIZES {
            let label = format!("iceoryx2 polled, frame {}x{}", size.0, size.1);
            let (s, h) = self.phase(phases.frame(Transport::IoxPoll, size), &label)?;
            if size == (640, 480) {
                iox_frame = Some((s, h));
            }
            sizes.push(SizeStats {
                width: size.0,
                height: size.1,
                bytes: size.0 as usize * size.1 as usize * 3,
                stats: s,
            });
        }
        let vga = (640, 480);
        let m = Measurements {
            iox_det,
            iox_frame,
            sizes,
            ev_det: self.phase(
                phases.detections(Transport::IoxEvent),
                "iceoryx2 event, detections",
            )?,
            ev_frame: self.phase(
                phases.frame(Transport::IoxEvent, vga),
                "iceoryx2 event, frame 640x480",
            )?,
            udp_det: self.phase(
                phases.detections(Transport::Udp),
                "UDP loopback, detections",
            )?,
            udp_frame: self.phase(
                phases.frame(Transport::Udp, vga),
                "UDP loopback, frame 640x480",
            )?,
            uds_det: self.phase(phases.detections(Transport::Uds), "Unix socket, detections")?,
            uds_frame: self.phase(
                phases.frame(Transport::Uds, vga),
                "Unix socket, frame 640x480",
            )?,
        };
        self.peer.send_line("quit")?;
        Ok(m)
    }
}

/// Runs the whole benchmark. Human progress goes to stderr.
pub fn run(length: PhaseLength) -> Result<(IpcReport, Vec<Panel>)> {
    let phases = Phases::new(length);
    let pid = std::process::id();
    let instance = format!("bench{pid}");
    let node = iox(ipc::node("robochop-bench-ipc"), "create node")
        .map_err(|e| anyhow!("{e} (is /dev/shm writable?)"))?;
    let ends = ReceivingEnds::open(&node, &instance, pid)?;
    let udp_rcvbuf = ends.udp_rcvbuf;
    // Remove the socket file however this function ends.
    let _remove = RemoveOnDrop(ends.uds_path.clone());
    let pinning = Pinning::choose();
    let peer = Peer::start(&instance, &ends, pinning.sender_cpu)?;
    let rx = ends.connect()?;
    let m = Bench { peer, rx }.measure(&phases)?;
    let report = report::report(&m, udp_rcvbuf, &pinning);
    let panels = report::panels(&report, m);
    Ok((report, panels))
}
