//! Sending and receiving whole TCP command messages over a byte stream
//! (`std` feature): the framing both the client and the fake robot need.
//!
//! TCP delivers bytes, not messages: a read may return half a message or
//! two. [`MessageReader`] keeps what has arrived in a fixed buffer and hands
//! out one complete message at a time, framed by its header's `size`
//! ([`frame_len`]), so it works on a blocking stream (the client, waiting
//! for a reply) and a non-blocking one (the fake robot, polled every cycle)
//! alike. Nothing allocates.

use std::io::{self, ErrorKind, Read, Write};

use crate::error::WireError;
use crate::header::{CommandHeader, frame_len};
use crate::message::WireMessage;
use crate::version::ProtocolVersion;

/// The longest command message handled: SetCollisionBehavior's 428 bytes
/// with room to spare. Version 8's GetRobotModel reply (a model file) is
/// longer and not supported.
pub const MAX_MESSAGE_BYTES: usize = 1024;

/// Why a message could not be sent or received.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// The socket failed (or timed out: [`io::ErrorKind::WouldBlock`] or
    /// [`io::ErrorKind::TimedOut`]).
    #[error("{0}")]
    Io(#[from] io::Error),
    /// The peer closed the connection.
    #[error("the connection was closed")]
    Closed,
    /// The bytes are not a message this side can read.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// A message longer than [`MAX_MESSAGE_BYTES`] (it is skipped).
    #[error("a {0}-byte message is longer than the {MAX_MESSAGE_BYTES} bytes handled")]
    TooLong(usize),
}

impl StreamError {
    /// True for a read that found no whole message yet on a non-blocking
    /// stream, or that timed out on a blocking one.
    pub fn is_would_block(&self) -> bool {
        matches!(self, StreamError::Io(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut))
    }
}

/// Encodes `message` and writes all of it.
pub fn write_message<M: WireMessage>(
    stream: &mut impl Write,
    version: ProtocolVersion,
    message: &M,
) -> Result<(), StreamError> {
    let mut buf = [0u8; MAX_MESSAGE_BYTES];
    let n = message.encode(version, &mut buf)?;
    stream.write_all(&buf[..n])?;
    stream.flush()?;
    Ok(())
}

/// Collects bytes from a stream and hands out whole messages.
#[derive(Debug, Clone)]
pub struct MessageReader {
    buf: [u8; MAX_MESSAGE_BYTES],
    /// Bytes in `buf`.
    len: usize,
    /// Length of the message handed out last, still at the front of `buf`.
    handed_out: usize,
    /// Bytes of an over-long message still to discard as they arrive.
    skip: usize,
}

impl Default for MessageReader {
    fn default() -> Self {
        Self::new()
    }
}

impl MessageReader {
    /// An empty reader.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_MESSAGE_BYTES],
            len: 0,
            handed_out: 0,
            skip: 0,
        }
    }

    /// The next whole message from `stream`, reading as needed. On a
    /// non-blocking stream a message not yet all there is
    /// [`StreamError::is_would_block`]: call again later, what arrived is
    /// kept. The bytes stay valid until the next call. A message longer
    /// than [`MAX_MESSAGE_BYTES`] is [`StreamError::TooLong`] once and then
    /// skipped, so the stream stays in frame.
    pub fn next_message(&mut self, stream: &mut impl Read) -> Result<&[u8], StreamError> {
        if self.handed_out > 0 {
            self.buf.copy_within(self.handed_out..self.len, 0);
            self.len -= self.handed_out;
            self.handed_out = 0;
        }
        loop {
            if self.skip == 0 && self.len >= CommandHeader::SIZE_BYTES {
                let n = frame_len(&self.buf[..self.len])?;
                if n > MAX_MESSAGE_BYTES {
                    let held = self.len.min(n);
                    self.buf.copy_within(held..self.len, 0);
                    self.len -= held;
                    self.skip = n - held;
                    return Err(StreamError::TooLong(n));
                }
                if self.len >= n {
                    self.handed_out = n;
                    return Ok(&self.buf[..n]);
                }
            }
            self.fill(stream)?;
        }
    }

    /// Forgets everything read so far.
    pub fn clear(&mut self) {
        self.len = 0;
        self.handed_out = 0;
        self.skip = 0;
    }

    /// One read into the free part of the buffer; the bytes of an
    /// over-long message are dropped as they arrive.
    fn fill(&mut self, stream: &mut impl Read) -> Result<(), StreamError> {
        let n = stream.read(&mut self.buf[self.len..])?;
        if n == 0 {
            return Err(StreamError::Closed);
        }
        let dropped = n.min(self.skip);
        self.skip -= dropped;
        self.buf
            .copy_within(self.len + dropped..self.len + n, self.len);
        self.len += n - dropped;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tcp::motion::StopMoveRequest;
    use crate::tcp::settings::SetLoadRequest;

    /// A stream that returns its bytes `chunk` at a time, then would block.
    struct Trickle<'a> {
        bytes: &'a [u8],
        chunk: usize,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
            if self.bytes.is_empty() {
                return Err(io::Error::from(ErrorKind::WouldBlock));
            }
            let n = self.chunk.min(self.bytes.len()).min(out.len());
            out[..n].copy_from_slice(&self.bytes[..n]);
            self.bytes = &self.bytes[n..];
            Ok(n)
        }
    }

    fn encoded<M: WireMessage>(m: &M) -> std::vec::Vec<u8> {
        let mut out = std::vec::Vec::new();
        write_message(&mut out, ProtocolVersion::V5, m).expect("encodes");
        out
    }

    #[test]
    fn messages_split_and_joined_arbitrarily_come_out_whole() {
        let load = SetLoadRequest {
            command_id: 3,
            m_load: 0.25,
            f_x_cload: [0.0, 0.0, 0.05],
            i_load: [0.0; 9],
        };
        let stop = StopMoveRequest { command_id: 4 };
        let mut bytes = encoded(&load);
        bytes.extend(encoded(&stop));
        for chunk in [1, 5, 12, 13, 116, 500] {
            let mut stream = Trickle {
                bytes: &bytes,
                chunk,
            };
            let mut reader = MessageReader::new();
            let first = loop {
                match reader.next_message(&mut stream) {
                    Ok(m) => break SetLoadRequest::decode(ProtocolVersion::V5, m),
                    Err(e) => assert!(e.is_would_block(), "{e}"),
                }
            };
            assert_eq!(first, Ok(load), "chunk {chunk}");
            let second = reader.next_message(&mut stream).expect("second");
            assert_eq!(
                StopMoveRequest::decode(ProtocolVersion::V5, second),
                Ok(stop)
            );
            assert!(
                reader
                    .next_message(&mut stream)
                    .is_err_and(|e| e.is_would_block())
            );
        }
    }

    #[test]
    fn an_over_long_message_is_reported_once_and_skipped() {
        let mut bytes = std::vec::Vec::new();
        // A header declaring 3000 bytes, and its body.
        bytes.extend(1u32.to_le_bytes());
        bytes.extend(9u32.to_le_bytes());
        bytes.extend(3000u32.to_le_bytes());
        bytes.resize(3000, 0xAB);
        let stop = StopMoveRequest { command_id: 8 };
        bytes.extend(encoded(&stop));
        let mut stream = Trickle {
            bytes: &bytes,
            chunk: 700,
        };
        let mut reader = MessageReader::new();
        let mut too_long = 0;
        let message = loop {
            match reader.next_message(&mut stream) {
                Ok(m) => break StopMoveRequest::decode(ProtocolVersion::V5, m),
                Err(StreamError::TooLong(3000)) => too_long += 1,
                Err(e) => panic!("{e}"),
            }
        };
        assert_eq!(too_long, 1);
        assert_eq!(message, Ok(stop));
    }

    #[test]
    fn a_closed_stream_is_closed() {
        let mut reader = MessageReader::new();
        let mut empty: &[u8] = &[];
        assert!(matches!(
            reader.next_message(&mut empty),
            Err(StreamError::Closed)
        ));
    }
}
