//! Little-endian field-by-field reading and writing over byte slices.
//!
//! The FCI structs are `#pragma pack(1)` and little-endian (every robot and
//! client is x86-64 or ARM64 little-endian), so a message is its fields'
//! bytes back to back. Writing them one by one, rather than transmuting a
//! `#[repr(C, packed)]` struct, needs no `unsafe` and works on any host.
//!
//! Both cursors check their bounds on every access and return an error
//! rather than panic; the callers check the whole length first, so those
//! errors are unreachable in practice but keep "never panics" local.

use crate::error::WireError;

/// Writes fields in order into an output buffer.
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
    message: &'static str,
    size: usize,
}

impl<'a> Writer<'a> {
    /// A writer for a `size`-byte `message`; fails if `out` is smaller.
    pub(crate) fn new(
        out: &'a mut [u8],
        size: usize,
        message: &'static str,
    ) -> Result<Self, WireError> {
        if out.len() < size {
            return Err(WireError::BufferTooSmall {
                message,
                needed: size,
                available: out.len(),
            });
        }
        Ok(Self {
            buf: out,
            pos: 0,
            message,
            size,
        })
    }

    fn bytes<const N: usize>(&mut self, bytes: [u8; N]) -> Result<(), WireError> {
        let end = self.pos + N;
        // Never write past the message even if the buffer is larger.
        let slot = if end <= self.size {
            self.buf.get_mut(self.pos..end)
        } else {
            None
        };
        match slot {
            Some(slot) => {
                slot.copy_from_slice(&bytes);
                self.pos = end;
                Ok(())
            }
            None => Err(WireError::BufferTooSmall {
                message: self.message,
                needed: end,
                available: self.size.min(self.buf.len()),
            }),
        }
    }

    pub(crate) fn u8(&mut self, v: u8) -> Result<(), WireError> {
        self.bytes(v.to_le_bytes())
    }

    pub(crate) fn u16(&mut self, v: u16) -> Result<(), WireError> {
        self.bytes(v.to_le_bytes())
    }

    pub(crate) fn u32(&mut self, v: u32) -> Result<(), WireError> {
        self.bytes(v.to_le_bytes())
    }

    pub(crate) fn u64(&mut self, v: u64) -> Result<(), WireError> {
        self.bytes(v.to_le_bytes())
    }

    pub(crate) fn f64(&mut self, v: f64) -> Result<(), WireError> {
        // to_le_bytes keeps every bit, NaN payloads included.
        self.bytes(v.to_le_bytes())
    }

    pub(crate) fn bool(&mut self, v: bool) -> Result<(), WireError> {
        self.u8(u8::from(v))
    }

    pub(crate) fn f64s(&mut self, values: &[f64]) -> Result<(), WireError> {
        values.iter().try_for_each(|&v| self.f64(v))
    }

    pub(crate) fn bools(&mut self, values: &[bool]) -> Result<(), WireError> {
        values.iter().try_for_each(|&v| self.bool(v))
    }

    /// The number of bytes written; the message size once all fields are.
    pub(crate) fn finish(self) -> usize {
        debug_assert_eq!(self.pos, self.size, "{} wrote a wrong size", self.message);
        self.pos
    }
}

/// Reads fields in order from a message that must be exactly its size.
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    message: &'static str,
}

impl<'a> Reader<'a> {
    /// A reader for a `size`-byte `message`; fails unless `bytes` is
    /// exactly that long (a truncated or over-long message is an error).
    pub(crate) fn new(
        bytes: &'a [u8],
        size: usize,
        message: &'static str,
    ) -> Result<Self, WireError> {
        if bytes.len() != size {
            return Err(WireError::WrongLength {
                message,
                expected: size,
                actual: bytes.len(),
            });
        }
        Ok(Self {
            buf: bytes,
            pos: 0,
            message,
        })
    }

    /// Offset of the next field, for error reports.
    pub(crate) fn offset(&self) -> usize {
        self.pos
    }

    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], WireError> {
        let end = self.pos + N;
        let chunk = self
            .buf
            .get(self.pos..end)
            .and_then(|s| <[u8; N]>::try_from(s).ok());
        match chunk {
            Some(chunk) => {
                self.pos = end;
                Ok(chunk)
            }
            None => Err(WireError::WrongLength {
                message: self.message,
                expected: end,
                actual: self.buf.len(),
            }),
        }
    }

    pub(crate) fn u8(&mut self) -> Result<u8, WireError> {
        self.bytes::<1>().map(u8::from_le_bytes)
    }

    pub(crate) fn u16(&mut self) -> Result<u16, WireError> {
        self.bytes::<2>().map(u16::from_le_bytes)
    }

    pub(crate) fn u32(&mut self) -> Result<u32, WireError> {
        self.bytes::<4>().map(u32::from_le_bytes)
    }

    pub(crate) fn u64(&mut self) -> Result<u64, WireError> {
        self.bytes::<8>().map(u64::from_le_bytes)
    }

    pub(crate) fn f64(&mut self) -> Result<f64, WireError> {
        self.bytes::<8>().map(f64::from_le_bytes)
    }

    /// A `bool` byte: 0 or 1, anything else is [`WireError::BadBool`].
    pub(crate) fn bool(&mut self, field: &'static str) -> Result<bool, WireError> {
        let offset = self.pos;
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(WireError::BadBool {
                field,
                offset,
                value,
            }),
        }
    }

    pub(crate) fn f64s<const N: usize>(&mut self) -> Result<[f64; N], WireError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }

    pub(crate) fn bools<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[bool; N], WireError> {
        let mut out = [false; N];
        for v in &mut out {
            *v = self.bool(field)?;
        }
        Ok(out)
    }
}

/// The wire code of `value`: its position in a version's `table`.
///
/// The FCI enums are plain C++ enums numbered from 0, so a version's list of
/// variants in header order is its code table.
pub(crate) fn code_in<T: Copy + PartialEq>(table: &[T], value: T) -> Option<usize> {
    table.iter().position(|&t| t == value)
}

/// The variant with wire code `code` in a version's `table`.
pub(crate) fn value_in<T: Copy>(table: &[T], code: u32) -> Option<T> {
    usize::try_from(code)
        .ok()
        .and_then(|i| table.get(i))
        .copied()
}
