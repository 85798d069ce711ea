//! The 1 kHz UDP exchange: the robot's state datagrams in, the command
//! datagrams out. The only system calls of the control cycle on a real arm
//! are here: one blocking receive (with a timeout), one non-blocking
//! receive that finds the queue empty (or drains states that queued up
//! while the cycle was late, keeping the newest, as libfranka does) and
//! one send. Buffers are fixed; nothing allocates.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

use robochop_fci as fci;
use robochop_fci::{ProtocolVersion, RobotCommand, WireMessage};

/// The socket and its buffers.
#[derive(Debug)]
pub struct StateLink {
    socket: UdpSocket,
    version: ProtocolVersion,
    /// One byte longer than a state, so an over-long datagram shows as
    /// such instead of being silently cut to size.
    rx: [u8; fci::RobotState::SIZE_BYTES + 1],
    tx: [u8; RobotCommand::MAX_SIZE_BYTES],
    malformed: u64,
}

/// What one wait for the robot brought: the newest state that arrived
/// (older ones queued behind it are dropped, and counted).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// The state.
    pub state: fci::RobotState,
    /// Valid states read and passed over for a newer one.
    pub skipped: u64,
}

impl StateLink {
    /// A socket on an ephemeral port of every interface (the robot sends
    /// to the port the Connect request names).
    pub fn bind(version: ProtocolVersion) -> io::Result<Self> {
        let socket = UdpSocket::bind(("0.0.0.0", 0))?;
        Ok(Self {
            socket,
            version,
            rx: [0; fci::RobotState::SIZE_BYTES + 1],
            tx: [0; RobotCommand::MAX_SIZE_BYTES],
            malformed: 0,
        })
    }

    /// The local port, for the Connect request.
    pub fn port(&self) -> io::Result<u16> {
        Ok(self.socket.local_addr()?.port())
    }

    /// Waits up to `timeout` for the first state from `robot` (the address
    /// the command connection went to), then sends every command to where
    /// it came from (and takes datagrams only from there). Datagrams from
    /// any other address are dropped: a port this socket reuses may still
    /// be the destination of another robot's stream (another controller's,
    /// just ended), and the first sender must not win.
    pub fn first_state(
        &mut self,
        robot: std::net::IpAddr,
        timeout: Duration,
    ) -> io::Result<Option<fci::RobotState>> {
        self.socket.set_read_timeout(Some(timeout))?;
        let deadline = std::time::Instant::now() + timeout;
        while std::time::Instant::now() < deadline {
            let (n, from): (usize, SocketAddr) = match self.socket.recv_from(&mut self.rx) {
                Ok(r) => r,
                Err(e) if is_timeout(&e) => return Ok(None),
                Err(e) => return Err(e),
            };
            if from.ip() != robot {
                continue;
            }
            if let Ok(state) = fci::RobotState::decode(self.version, &self.rx[..n]) {
                self.socket.connect(from)?;
                return Ok(Some(state));
            }
            self.malformed += 1;
        }
        Ok(None)
    }

    /// Sets how long [`receive`](Self::receive) blocks.
    pub fn set_timeout(&self, timeout: Duration) -> io::Result<()> {
        self.socket.set_read_timeout(Some(timeout))
    }

    /// Blocks for the next state, then takes any queued behind it without
    /// waiting; keeps the one with the highest message id (`None` when
    /// nothing came within the timeout). A datagram that does not decode is
    /// counted ([`malformed`](Self::malformed)) and dropped.
    pub fn receive(&mut self) -> io::Result<Option<Received>> {
        self.receive_until(None)
    }

    /// [`receive`](Self::receive), but spinning on non-blocking receives
    /// until `timeout` instead of sleeping in the kernel: no wake-up
    /// latency, one core kept busy.
    pub fn receive_polling(&mut self, timeout: Duration) -> io::Result<Option<Received>> {
        self.receive_until(Some(std::time::Instant::now() + timeout))
    }

    /// Blocks (`spin_until` `None`) or spins until the first valid state,
    /// then drains the queue.
    fn receive_until(
        &mut self,
        spin_until: Option<std::time::Instant>,
    ) -> io::Result<Option<Received>> {
        let mut newest: Option<fci::RobotState> = None;
        let mut skipped = 0;
        let mut blocking = true;
        loop {
            let n = if blocking && spin_until.is_none() {
                match self.socket.recv(&mut self.rx) {
                    Ok(n) => n,
                    Err(e) if is_timeout(&e) => break,
                    Err(e) => return Err(e),
                }
            } else if let (true, Some(until)) = (blocking, spin_until) {
                match recv_dontwait(&self.socket, &mut self.rx) {
                    Ok(n) => n,
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                        if std::time::Instant::now() >= until {
                            break;
                        }
                        std::hint::spin_loop();
                        continue;
                    }
                    Err(e) => return Err(e),
                }
            } else {
                match recv_dontwait(&self.socket, &mut self.rx) {
                    Ok(n) => n,
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                    Err(e) => return Err(e),
                }
            };
            match fci::RobotState::decode(self.version, &self.rx[..n]) {
                Ok(state) => {
                    // After one valid state, only drain what is queued.
                    blocking = false;
                    match newest {
                        Some(old) if old.message_id >= state.message_id => skipped += 1,
                        Some(_) => {
                            skipped += 1;
                            newest = Some(state);
                        }
                        None => newest = Some(state),
                    }
                }
                Err(_) => self.malformed += 1,
            }
        }
        Ok(newest.map(|state| Received { state, skipped }))
    }

    /// Encodes and sends `command`.
    pub fn send(&mut self, command: &RobotCommand) -> io::Result<()> {
        let n = command
            .encode(self.version, &mut self.tx)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        self.socket.send(&self.tx[..n]).map(|_| ())
    }

    /// Datagrams that were not a state of this protocol version.
    pub fn malformed(&self) -> u64 {
        self.malformed
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
    )
}

/// One receive that returns `WouldBlock` at once when nothing is queued
/// (`MSG_DONTWAIT`): std has no per-call flag, and switching the socket to
/// non-blocking and back would cost two more system calls per cycle.
fn recv_dontwait(socket: &UdpSocket, buf: &mut [u8]) -> io::Result<usize> {
    // SAFETY: `buf` is a valid writable region of `buf.len()` bytes for the
    // whole call, and the descriptor belongs to `socket`, open while it is
    // borrowed.
    let n = unsafe {
        libc::recv(
            socket.as_raw_fd(),
            buf.as_mut_ptr().cast(),
            buf.len(),
            libc::MSG_DONTWAIT,
        )
    };
    if n < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(n as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sender of states on `ip`.
    struct Sender(UdpSocket);

    impl Sender {
        fn on(ip: [u8; 4]) -> Self {
            Self(UdpSocket::bind((std::net::Ipv4Addr::from(ip), 0)).expect("a socket"))
        }

        fn send(&self, to_port: u16, message_id: u64) {
            let state = fci::RobotState {
                message_id,
                ..fci::RobotState::default()
            };
            let mut bytes = [0u8; fci::RobotState::SIZE_BYTES];
            let n = state
                .encode(ProtocolVersion::V5, &mut bytes)
                .expect("encodes");
            self.0
                .send_to(&bytes[..n], ("127.0.0.1", to_port))
                .expect("sent");
        }
    }

    #[test]
    fn the_first_state_is_the_robots_not_a_strangers() {
        let mut link = StateLink::bind(ProtocolVersion::V5).expect("binds");
        let port = link.port().expect("a port");
        let (stranger, robot) = (Sender::on([127, 0, 0, 1]), Sender::on([127, 0, 0, 9]));
        // A stream still aimed at this port from another robot comes first.
        stranger.send(port, 1);
        robot.send(port, 2);
        let first = link
            .first_state([127, 0, 0, 9].into(), Duration::from_secs(2))
            .expect("receives")
            .expect("a state");
        assert_eq!(first.message_id, 2);
        // And from then on nothing else is taken.
        stranger.send(port, 3);
        robot.send(port, 4);
        link.set_timeout(Duration::from_secs(2)).expect("a timeout");
        let next = link.receive().expect("receives").expect("a state");
        assert_eq!(next.state.message_id, 4);
        assert_eq!(next.skipped, 0);
    }
}
