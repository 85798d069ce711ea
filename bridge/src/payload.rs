//! The bytes of a frame or of detections on the link, and their checks.
//!
//! A frame is its [`FrameHeader`] in postcard followed by the pixel bytes
//! exactly as iceoryx2 carried them; detections are the [`Detections`]
//! message in postcard. A receiver publishes nothing into its iceoryx2
//! that fails the message's own checks ([`robochop_shared::messages::Validate`]), so junk on a key
//! never reaches vision-host or the controller.

use robochop_shared::codec::{self, CodecError};
use robochop_shared::ipc::MAX_FRAME_BYTES;
use robochop_shared::messages::{Detections, FrameHeader, MessageError};

/// Why bytes from the link are not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PayloadError {
    /// The postcard part did not decode or failed its checks.
    #[error("{0}")]
    Codec(#[from] CodecError),
    /// The frame header is not valid, or the pixels do not fit it.
    #[error("frame: {0}")]
    Frame(#[from] MessageError),
    /// More pixel bytes than a frame service carries, or than the header says.
    #[error("frame of {len} pixel bytes, expected {expected} (at most {MAX_FRAME_BYTES})")]
    FrameLength {
        /// Bytes received.
        len: usize,
        /// Bytes the header describes.
        expected: u64,
    },
}

/// A frame's bytes on the link: header, then pixels.
pub fn encode_frame(header: &FrameHeader, pixels: &[u8]) -> Result<Vec<u8>, PayloadError> {
    let mut buf = vec![0u8; codec::max_encoded_len::<FrameHeader>() + pixels.len()];
    let head = codec::encode(header, &mut buf)?.len();
    buf.truncate(head);
    buf.extend_from_slice(pixels);
    Ok(buf)
}

/// The header and pixels of a frame from the link, checked: a valid header
/// whose rows the pixels fill exactly, within the frame service's size.
pub fn decode_frame(bytes: &[u8]) -> Result<(FrameHeader, &[u8]), PayloadError> {
    let (header, pixels): (FrameHeader, &[u8]) =
        postcard::take_from_bytes(bytes).map_err(CodecError::from)?;
    header.validate_payload(pixels.len())?;
    let expected = header.expected_len();
    if pixels.len() as u64 != expected || pixels.len() > MAX_FRAME_BYTES {
        return Err(PayloadError::FrameLength {
            len: pixels.len(),
            expected,
        });
    }
    Ok((header, pixels))
}

/// Detections' bytes on the link.
pub fn encode_detections(d: &Detections) -> Result<Vec<u8>, PayloadError> {
    Ok(codec::encode_to_vec(d)?)
}

/// Detections from the link, decoded and validated.
pub fn decode_detections(bytes: &[u8]) -> Result<Detections, PayloadError> {
    Ok(codec::decode_message::<Detections>(bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use robochop_shared::messages::PixelFormat;

    fn frame() -> (FrameHeader, Vec<u8>) {
        let mut h = FrameHeader::new(8, 4, PixelFormat::Rgb8);
        h.sequence = 12;
        h.capture_time_s = 3.5;
        let px = (0..8 * 4 * 3).map(|i| i as u8).collect();
        (h, px)
    }

    #[test]
    fn a_frame_round_trips_exactly() {
        let (h, px) = frame();
        let bytes = encode_frame(&h, &px).expect("encodes");
        let (h2, px2) = decode_frame(&bytes).expect("decodes");
        assert_eq!(h2, h);
        assert_eq!(px2, px.as_slice());
    }

    #[test]
    fn a_frame_with_missing_or_extra_pixels_is_refused() {
        let (h, px) = frame();
        let bytes = encode_frame(&h, &px).expect("encodes");
        assert!(decode_frame(&bytes[..bytes.len() - 1]).is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(
            decode_frame(&longer),
            Err(PayloadError::FrameLength { .. })
        ));
        let mut bad = h;
        bad.width = 0;
        let bytes = encode_frame(&bad, &px).expect("encodes");
        assert!(matches!(decode_frame(&bytes), Err(PayloadError::Frame(_))));
    }

    #[test]
    fn detections_round_trip_and_junk_is_refused() {
        let d = Detections::default();
        let bytes = encode_detections(&d).expect("encodes");
        assert_eq!(decode_detections(&bytes), Ok(d));
        assert!(decode_detections(b"not detections").is_err());
    }

    proptest! {
        #[test]
        fn any_bytes_are_refused_or_decode_without_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let _ = decode_frame(&bytes);
            let _ = decode_detections(&bytes);
        }

        #[test]
        fn a_flipped_byte_never_panics(at in 0usize..400, value in any::<u8>()) {
            let (h, px) = frame();
            let mut bytes = encode_frame(&h, &px).expect("encodes");
            let at = at % bytes.len();
            bytes[at] = value;
            if let Ok((h2, px2)) = decode_frame(&bytes) {
                prop_assert!(h2.validate_payload(px2.len()).is_ok());
            }
        }
    }
}
