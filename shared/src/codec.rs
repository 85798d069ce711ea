//! Binary encoding of messages for logs and replay (postcard).
//!
//! Shared memory carries the `#[repr(C)]` structs as they are; this is for
//! bytes at rest or on a wire. Decoding never panics on arbitrary input, and
//! [`decode_message`] also runs the message's [`Validate`] check, because
//! postcard only guarantees the bytes fit the shape, not that the values
//! make sense.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::messages::{MessageError, Validate};

/// Why bytes could not be produced or accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// Postcard failed: buffer too small, input truncated or malformed.
    #[error("postcard: {0}")]
    Postcard(#[from] postcard::Error),
    /// Input continued past the end of the value; a single message was
    /// expected, so the framing is wrong or the input corrupt.
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// Bytes left over.
        count: usize,
    },
    /// The bytes decoded but the message is not valid.
    #[error("invalid message: {0}")]
    Invalid(#[from] MessageError),
}

/// A buffer length that holds the postcard encoding of any message of this
/// crate of type `T`. Postcard never expands a field by more than 2x (varint
/// `u64` is at most 10 bytes, `u32` 5, a sequence length prefix 5 for the
/// 4-byte `len` it replaces) and writes no padding, hence twice the size.
/// Not a bound for types with strings, options or enums.
pub const fn max_encoded_len<T>() -> usize {
    2 * core::mem::size_of::<T>()
}

/// Encodes `value` into `buf`, returning the written prefix.
pub fn encode<'a, T: Serialize>(value: &T, buf: &'a mut [u8]) -> Result<&'a mut [u8], CodecError> {
    Ok(postcard::to_slice(value, buf)?)
}

/// Encodes `value` into a new vector.
#[cfg(feature = "std")]
pub fn encode_to_vec<T: Serialize>(value: &T) -> Result<std::vec::Vec<u8>, CodecError> {
    Ok(postcard::to_stdvec(value)?)
}

/// Decodes exactly one `T` from `bytes` (trailing bytes are an error).
///
/// Checks only the shape; prefer [`decode_message`] for messages.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let (value, rest) = postcard::take_from_bytes(bytes)?;
    if rest.is_empty() {
        Ok(value)
    } else {
        Err(CodecError::TrailingBytes { count: rest.len() })
    }
}

/// Decodes exactly one message from `bytes` and validates it.
pub fn decode_message<T: DeserializeOwned + Validate>(bytes: &[u8]) -> Result<T, CodecError> {
    let value: T = decode(bytes)?;
    value.validate()?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{SkillRequest, TorqueCommand};

    #[test]
    fn round_trip() {
        let r = SkillRequest::cut(3, [0.1, 0.2], 0.5, 20.0);
        let mut buf = [0u8; max_encoded_len::<SkillRequest>()];
        let n = encode(&r, &mut buf).expect("fits").len();
        assert_eq!(decode_message::<SkillRequest>(&buf[..n]), Ok(r));
    }

    #[test]
    fn errors() {
        let r = SkillRequest::home(3);
        let mut buf = [0u8; max_encoded_len::<SkillRequest>()];
        let n = encode(&r, &mut buf).expect("fits").len();
        assert_eq!(
            decode::<SkillRequest>(&buf[..n + 2]),
            Err(CodecError::TrailingBytes { count: 2 })
        );
        assert!(matches!(
            decode::<SkillRequest>(&buf[..n - 1]),
            Err(CodecError::Postcard(_))
        ));
        let mut small = [0u8; 4];
        assert!(matches!(
            encode(&r, &mut small),
            Err(CodecError::Postcard(postcard::Error::SerializeBufferFull))
        ));

        // Shape fine, value not: motion_finished = 2.
        let mut c = TorqueCommand::new([0.0; 7], 1);
        c.motion_finished = 2;
        let n = encode(&c, &mut buf).expect("fits").len();
        assert!(decode::<TorqueCommand>(&buf[..n]).is_ok());
        assert_eq!(
            decode_message::<TorqueCommand>(&buf[..n]),
            Err(CodecError::Invalid(MessageError::InvalidFlag {
                field: "motion_finished",
                value: 2
            }))
        );
    }

    #[cfg(feature = "std")]
    #[test]
    fn vec_matches_slice() {
        let r = SkillRequest::push(4, [0.0, 0.1], [0.2, 0.1], 5.0);
        let mut buf = [0u8; max_encoded_len::<SkillRequest>()];
        let slice = encode(&r, &mut buf).expect("fits").to_vec();
        assert_eq!(encode_to_vec(&r), Ok(slice));
    }
}
