//! The attachment every message carries across the link: which stream it
//! belongs to, who sent it and where in the sender's stream it stands.
//!
//! Fixed 20 bytes, little-endian, written by hand rather than with postcard
//! so that its layout is a contract a reader can check byte by byte:
//!
//! | bytes | field |
//! | --- | --- |
//! | 0-1 | magic `RB` |
//! | 2 | format version ([`FORMAT_VERSION`]) |
//! | 3 | [`Stream`] |
//! | 4-11 | sender's boot id |
//! | 12-19 | sequence in the sender's stream, from 1 |

/// Version of this envelope and of the payload encodings behind it.
pub const FORMAT_VERSION: u8 = 1;

/// Bytes of an encoded envelope.
pub const ENVELOPE_BYTES: usize = 20;

const MAGIC: [u8; 2] = *b"RB";

/// The two streams that cross between the hosts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// Camera frames, robot -> vision.
    Frames,
    /// Detections, vision -> robot.
    Detections,
}

impl Stream {
    /// The Zenoh key the stream crosses on.
    pub const fn key(self) -> &'static str {
        match self {
            Stream::Frames => "robochop/camera_frame",
            Stream::Detections => "robochop/detections",
        }
    }

    const fn to_u8(self) -> u8 {
        match self {
            Stream::Frames => 0,
            Stream::Detections => 1,
        }
    }

    const fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(Stream::Frames),
            1 => Some(Stream::Detections),
            _ => None,
        }
    }
}

/// What an envelope says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Envelope {
    /// The stream the payload belongs to.
    pub stream: Stream,
    /// Random per start of the sending bridge.
    pub boot_id: u64,
    /// Position in the sender's stream; the first message is 1.
    pub sequence: u64,
}

/// Why an attachment is not an envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EnvelopeError {
    /// No attachment at all.
    #[error("no envelope attached")]
    Missing,
    /// Not [`ENVELOPE_BYTES`] long.
    #[error("envelope of {0} bytes, expected {ENVELOPE_BYTES}")]
    Length(usize),
    /// Does not start with the magic bytes.
    #[error("not a robochop bridge envelope")]
    Magic,
    /// Written by a bridge of another format version.
    #[error("envelope format version {found}, this bridge speaks {FORMAT_VERSION}")]
    Version {
        /// The version found.
        found: u8,
    },
    /// A valid envelope of the other stream, on this stream's key.
    #[error("an envelope of the {0:?} stream")]
    OtherStream(Stream),
    /// A stream number no variant has.
    #[error("unknown stream {0}")]
    Stream(u8),
    /// Sequence 0 is never sent.
    #[error("sequence 0")]
    ZeroSequence,
}

impl Envelope {
    /// The 20 bytes of this envelope.
    pub fn encode(&self) -> [u8; ENVELOPE_BYTES] {
        let mut b = [0u8; ENVELOPE_BYTES];
        b[0..2].copy_from_slice(&MAGIC);
        b[2] = FORMAT_VERSION;
        b[3] = self.stream.to_u8();
        b[4..12].copy_from_slice(&self.boot_id.to_le_bytes());
        b[12..20].copy_from_slice(&self.sequence.to_le_bytes());
        b
    }

    /// Reads an envelope; anything else is an error, never a panic.
    pub fn decode(bytes: &[u8]) -> Result<Self, EnvelopeError> {
        let b: &[u8; ENVELOPE_BYTES] = bytes
            .try_into()
            .map_err(|_| EnvelopeError::Length(bytes.len()))?;
        if b[0..2] != MAGIC {
            return Err(EnvelopeError::Magic);
        }
        if b[2] != FORMAT_VERSION {
            return Err(EnvelopeError::Version { found: b[2] });
        }
        let stream = Stream::from_u8(b[3]).ok_or(EnvelopeError::Stream(b[3]))?;
        let word = |at: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&b[at..at + 8]);
            u64::from_le_bytes(w)
        };
        let sequence = word(12);
        if sequence == 0 {
            return Err(EnvelopeError::ZeroSequence);
        }
        Ok(Self {
            stream,
            boot_id: word(4),
            sequence,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn layout_is_the_documented_one() {
        let e = Envelope {
            stream: Stream::Detections,
            boot_id: 0x0102_0304_0506_0708,
            sequence: 9,
        };
        let b = e.encode();
        assert_eq!(&b[..4], &[b'R', b'B', 1, 1]);
        assert_eq!(&b[4..12], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&b[12..20], &[9, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(Envelope::decode(&b), Ok(e));
    }

    #[test]
    fn refusals_name_what_is_wrong() {
        let mut b = Envelope {
            stream: Stream::Frames,
            boot_id: 1,
            sequence: 1,
        }
        .encode();
        assert_eq!(Envelope::decode(&b[..19]), Err(EnvelopeError::Length(19)));
        b[2] = 2;
        assert_eq!(
            Envelope::decode(&b),
            Err(EnvelopeError::Version { found: 2 })
        );
        b[2] = FORMAT_VERSION;
        b[3] = 5;
        assert_eq!(Envelope::decode(&b), Err(EnvelopeError::Stream(5)));
        b[3] = 0;
        b[12] = 0;
        assert_eq!(Envelope::decode(&b), Err(EnvelopeError::ZeroSequence));
        b[0] = b'X';
        assert_eq!(Envelope::decode(&b), Err(EnvelopeError::Magic));
    }

    proptest! {
        #[test]
        fn any_bytes_decode_or_fail_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..40)) {
            if let Ok(e) = Envelope::decode(&bytes) {
                let encoded = e.encode();
                prop_assert_eq!(encoded.as_slice(), bytes.as_slice());
            }
        }
    }
}
