//! User header of a camera frame published as an iceoryx2 `[u8]` slice.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{
    IDENTITY_POSE, MessageError, Validate, check_finite64, check_known, check_pose, wire_enum,
};

wire_enum! {
    /// Pixel layout of a frame's payload.
    pub enum PixelFormat {
        /// 8-bit red, green, blue.
        Rgb8 = 0,
        /// 8-bit blue, green, red (OpenCV's order).
        Bgr8 = 1,
        /// 8-bit grey.
        Mono8 = 2,
        /// Little-endian `u16` depth in millimetres; 0 means no reading.
        Depth16Mm = 3,
    }
}

impl PixelFormat {
    /// Bytes one pixel occupies.
    pub const fn bytes_per_pixel(self) -> u32 {
        match self {
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => 3,
            PixelFormat::Mono8 => 1,
            PixelFormat::Depth16Mm => 2,
        }
    }
}

/// Describes the pixel payload that follows it; rows are `stride_bytes`
/// apart and the payload holds `height` full strides.
///
/// 168 bytes ([`FrameHeader::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::FrameHeader")]
pub struct FrameHeader {
    /// Pixels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Bytes from one row's start to the next (>= width * bytes per pixel).
    pub stride_bytes: u32,
    /// [`PixelFormat`] value; read with [`FrameHeader::pixel_format`].
    pub pixel_format: u8,
    /// When the exposure happened, on the controller's clock, s.
    pub capture_time_s: f64,
    /// End-effector (camera mount) pose in the base frame at capture,
    /// column-major 4x4; lets vision place detections without asking the arm.
    pub o_t_ee_at_capture: [f64; 16],
    /// Which calibrated intrinsics apply (cameras may switch resolution).
    pub intrinsics_id: u32,
    /// Increments per frame; detections name the frame they came from.
    pub sequence: u64,
}

impl FrameHeader {
    /// `size_of::<FrameHeader>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 168;

    /// A header for tightly packed rows (stride = width * bytes per pixel,
    /// saturating), captured at time 0 at the identity pose.
    pub const fn new(width: u32, height: u32, pixel_format: PixelFormat) -> Self {
        Self {
            width,
            height,
            stride_bytes: width.saturating_mul(pixel_format.bytes_per_pixel()),
            pixel_format: pixel_format.to_u8(),
            capture_time_s: 0.0,
            o_t_ee_at_capture: IDENTITY_POSE,
            intrinsics_id: 0,
            sequence: 0,
        }
    }

    /// The pixel format, or `None` for a value no variant has.
    pub const fn pixel_format(&self) -> Option<PixelFormat> {
        PixelFormat::from_u8(self.pixel_format)
    }

    /// Stores `format`.
    pub fn set_pixel_format(&mut self, format: PixelFormat) {
        self.pixel_format = format.to_u8();
    }

    /// Bytes of pixels in one row, if the pixel format is known. `u64`
    /// because `u32 * u32` cannot overflow it.
    pub const fn row_bytes(&self) -> Option<u64> {
        match self.pixel_format() {
            Some(f) => Some(self.width as u64 * f.bytes_per_pixel() as u64),
            None => None,
        }
    }

    /// Payload bytes the header describes: `stride_bytes * height`.
    pub const fn expected_len(&self) -> u64 {
        self.stride_bytes as u64 * self.height as u64
    }

    /// Validates the header and checks that a payload of `payload_len` bytes
    /// holds the frame. A longer payload is accepted (pixels are read from
    /// its first [`expected_len`](Self::expected_len) bytes).
    ///
    /// Named `validate_payload` rather than `validate` so it does not shadow
    /// [`Validate::validate`].
    pub fn validate_payload(&self, payload_len: usize) -> Result<(), MessageError> {
        self.validate()?;
        let expected = self.expected_len();
        // usize -> u64 never truncates on supported targets (<= 64-bit).
        let len = payload_len as u64;
        if len < expected {
            Err(MessageError::PayloadTooShort { len, expected })
        } else {
            Ok(())
        }
    }
}

const _: () = assert!(core::mem::size_of::<FrameHeader>() == FrameHeader::SIZE_BYTES);

/// A 0x0 frame: invalid until sizes are filled in, on purpose.
impl Default for FrameHeader {
    fn default() -> Self {
        Self::new(0, 0, PixelFormat::Rgb8)
    }
}

/// Consistency of the header alone; see [`FrameHeader::validate_payload`]
/// for the payload length.
impl Validate for FrameHeader {
    fn validate(&self) -> Result<(), MessageError> {
        let Some(format) = self.pixel_format() else {
            return check_known("pixel_format", self.pixel_format, false);
        };
        if self.width == 0 || self.height == 0 || self.stride_bytes == 0 {
            return Err(MessageError::ZeroFrameSize);
        }
        let bpp = format.bytes_per_pixel();
        let row_bytes = self.width as u64 * bpp as u64;
        if (self.stride_bytes as u64) < row_bytes {
            return Err(MessageError::StrideTooSmall {
                stride_bytes: self.stride_bytes,
                row_bytes,
            });
        }
        if !self.stride_bytes.is_multiple_of(bpp) {
            return Err(MessageError::StrideMisaligned {
                stride_bytes: self.stride_bytes,
                bytes_per_pixel: bpp,
            });
        }
        check_finite64("capture_time_s", &[self.capture_time_s])?;
        check_pose("o_t_ee_at_capture", &self.o_t_ee_at_capture)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> FrameHeader {
        let mut h = FrameHeader::new(640, 480, PixelFormat::Bgr8);
        h.capture_time_s = 3.25;
        h.o_t_ee_at_capture[14] = 0.6; // translation z
        h.intrinsics_id = 2;
        h.sequence = 41;
        h
    }

    #[test]
    fn postcard_round_trip() {
        let h = sample();
        let mut buf = [0u8; 2 * FrameHeader::SIZE_BYTES];
        let bytes = postcard::to_slice(&h, &mut buf).expect("buffer large enough");
        let back: FrameHeader = postcard::from_bytes(bytes).expect("valid encoding");
        assert_eq!(back, h);
        assert_eq!(back.validate(), Ok(()));
    }

    #[test]
    fn sizes() {
        let h = sample();
        assert_eq!(h.pixel_format(), Some(PixelFormat::Bgr8));
        assert_eq!(h.stride_bytes, 1920);
        assert_eq!(h.row_bytes(), Some(1920));
        assert_eq!(h.expected_len(), 640 * 480 * 3);
        assert_eq!(h.validate_payload(640 * 480 * 3), Ok(()));
        assert_eq!(h.validate_payload(640 * 480 * 3 + 10), Ok(()));
        assert_eq!(
            h.validate_payload(640 * 480 * 3 - 1),
            Err(MessageError::PayloadTooShort {
                len: 640 * 480 * 3 - 1,
                expected: 640 * 480 * 3
            })
        );
        let mut d = FrameHeader::new(4, 2, PixelFormat::Depth16Mm);
        d.stride_bytes = 12; // padded rows
        assert_eq!(d.expected_len(), 24);
        assert_eq!(d.validate_payload(24), Ok(()));
        assert_eq!(PixelFormat::Mono8.bytes_per_pixel(), 1);
    }

    #[test]
    fn no_overflow_at_extremes() {
        let h = FrameHeader::new(u32::MAX, u32::MAX, PixelFormat::Rgb8);
        assert_eq!(h.stride_bytes, u32::MAX); // saturated, so too small
        assert!(matches!(
            h.validate(),
            Err(MessageError::StrideTooSmall { .. })
        ));
        let mut m = FrameHeader::new(u32::MAX, u32::MAX, PixelFormat::Mono8);
        m.stride_bytes = u32::MAX;
        assert_eq!(m.expected_len(), u32::MAX as u64 * u32::MAX as u64);
        assert!(matches!(
            m.validate_payload(1),
            Err(MessageError::PayloadTooShort { .. })
        ));
    }

    #[test]
    fn validation_errors() {
        assert_eq!(
            FrameHeader::default().validate(),
            Err(MessageError::ZeroFrameSize)
        );
        let mut h = sample();
        h.stride_bytes = 0;
        assert_eq!(h.validate(), Err(MessageError::ZeroFrameSize));
        let mut h = sample();
        h.stride_bytes = 1919;
        assert_eq!(
            h.validate(),
            Err(MessageError::StrideTooSmall {
                stride_bytes: 1919,
                row_bytes: 1920
            })
        );
        let mut h = sample();
        h.stride_bytes = 1921;
        assert_eq!(
            h.validate(),
            Err(MessageError::StrideMisaligned {
                stride_bytes: 1921,
                bytes_per_pixel: 3
            })
        );
        let mut h = sample();
        h.pixel_format = 9;
        assert_eq!(h.pixel_format(), None);
        assert_eq!(h.row_bytes(), None);
        assert_eq!(
            h.validate(),
            Err(MessageError::UnknownDiscriminant {
                field: "pixel_format",
                value: 9
            })
        );
        let mut h = sample();
        h.capture_time_s = f64::NAN;
        assert_eq!(
            h.validate(),
            Err(MessageError::NonFinite {
                field: "capture_time_s"
            })
        );
        let mut h = sample();
        h.o_t_ee_at_capture[15] = 0.0;
        assert_eq!(
            h.validate_payload(usize::MAX),
            Err(MessageError::NotHomogeneous {
                field: "o_t_ee_at_capture"
            })
        );
    }

    #[test]
    fn layout() {
        assert_eq!(core::mem::offset_of!(FrameHeader, pixel_format), 12);
        assert_eq!(core::mem::offset_of!(FrameHeader, capture_time_s), 16);
        assert_eq!(core::mem::offset_of!(FrameHeader, o_t_ee_at_capture), 24);
        assert_eq!(core::mem::offset_of!(FrameHeader, intrinsics_id), 152);
        assert_eq!(core::mem::offset_of!(FrameHeader, sequence), 160);
    }
}
