//! Food pieces vision found in one frame, vision to planner.

use core::f32::consts::PI;

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{
    MessageError, Validate, check_finite32, check_finite64, check_known, check_non_negative32,
    check_range32,
};
use crate::fixed_vec::{CapacityError, FixedVec};
use crate::food::FoodClass;

/// Most objects one [`Detections`] carries; more are dropped by the producer
/// (lowest confidence first) and counted in
/// [`Detections::objects_dropped_over_capacity`]. A board holds far fewer
/// pieces.
pub const MAX_OBJECTS: usize = 24;

/// Most points of a contour polygon; producers simplify outlines to fit.
pub const MAX_CONTOUR_POINTS: usize = 48;

/// Folds an axis direction (a line, so `a` and `a + pi` are the same) into
/// `[0, pi)`. Non-finite input stays non-finite, so validation rejects it.
pub fn fold_axis_angle(rad: f32) -> f32 {
    let a = libm::fmodf(rad, PI);
    let a = if a < 0.0 { a + PI } else { a };
    // `a + PI` can round up to PI for tiny negative `a`.
    if a >= PI { 0.0 } else { a }
}

/// One segmented food piece.
///
/// 848 bytes ([`DetectedObject::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::DetectedObject")]
pub struct DetectedObject {
    /// [`FoodClass`] id; read with [`DetectedObject::food_class`].
    pub food_class: u8,
    /// Detector confidence, `[0, 1]`.
    pub confidence: f32,
    /// Axis-aligned box in pixels: x0, y0, x1, y1 with x0 <= x1, y0 <= y1.
    pub bbox_px: [f32; 4],
    /// Mask centroid in pixels: x, y.
    pub centroid_px: [f32; 2],
    /// Mask centroid in the board frame: x, y, z in m.
    pub centroid_board_m: [f32; 3],
    /// Mask area in pixels.
    pub mask_area_px: u32,
    /// Mask area projected on the board, m^2.
    pub area_board_m2: f32,
    /// Direction of the mask's principal axis in the board frame, rad,
    /// folded to `[0, pi)` (see [`fold_axis_angle`]); the cut is across it.
    pub principal_axis_rad: f32,
    /// End points of the longest diameter in the board frame: `[[x, y]; 2]`, m.
    pub longest_diameter_board_m: [[f32; 2]; 2],
    /// Outline in the board frame, m, for collision-free push and cut planning.
    pub contour_board_m: FixedVec<[f32; 2], MAX_CONTOUR_POINTS>,
    /// Outline in pixels, for overlays without re-projecting (its points
    /// need not match `contour_board_m` one to one).
    pub contour_px: FixedVec<[f32; 2], MAX_CONTOUR_POINTS>,
}

impl DetectedObject {
    /// `size_of::<DetectedObject>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 848;

    /// The food class, or `None` for an id no class has.
    pub const fn food_class(&self) -> Option<FoodClass> {
        FoodClass::from_id(self.food_class)
    }

    /// Stores `class`.
    pub fn set_food_class(&mut self, class: FoodClass) {
        self.food_class = class.id();
    }

    /// Length of the longest diameter, m.
    pub fn longest_diameter_m(&self) -> f32 {
        let [[x0, y0], [x1, y1]] = self.longest_diameter_board_m;
        libm::hypotf(x1 - x0, y1 - y0)
    }
}

const _: () = assert!(core::mem::size_of::<DetectedObject>() == DetectedObject::SIZE_BYTES);

fn check_contour(
    field: &'static str,
    contour: &FixedVec<[f32; 2], MAX_CONTOUR_POINTS>,
) -> Result<(), MessageError> {
    if contour.raw_len() as usize > MAX_CONTOUR_POINTS {
        return Err(MessageError::TooManyItems {
            field,
            len: contour.raw_len(),
            capacity: MAX_CONTOUR_POINTS as u32,
        });
    }
    check_finite32(field, contour.as_slice().as_flattened())
}

impl Validate for DetectedObject {
    fn validate(&self) -> Result<(), MessageError> {
        check_known("food_class", self.food_class, self.food_class().is_some())?;
        check_range32("confidence", self.confidence, 0.0, 1.0)?;
        check_finite32("bbox_px", &self.bbox_px)?;
        let [x0, y0, x1, y1] = self.bbox_px;
        if x0 > x1 || y0 > y1 {
            return Err(MessageError::Inconsistent {
                field: "bbox_px",
                why: "corners out of order",
            });
        }
        check_finite32("centroid_px", &self.centroid_px)?;
        check_finite32("centroid_board_m", &self.centroid_board_m)?;
        check_non_negative32("area_board_m2", self.area_board_m2)?;
        check_finite32("principal_axis_rad", &[self.principal_axis_rad])?;
        if !(0.0..PI).contains(&self.principal_axis_rad) {
            return Err(MessageError::OutOfRange {
                field: "principal_axis_rad",
            });
        }
        check_finite32(
            "longest_diameter_board_m",
            self.longest_diameter_board_m.as_flattened(),
        )?;
        check_contour("contour_board_m", &self.contour_board_m)?;
        check_contour("contour_px", &self.contour_px)
    }
}

/// Every food piece found in one frame.
///
/// 20384 bytes ([`Detections::SIZE_BYTES`]), with no padding: the two `u32`
/// counts fill the slot between `processing_time_s` and the 4-aligned
/// `objects`, so the size stays a multiple of the 8-byte alignment. Postcard
/// encodes only live objects and contour points, so logs stay small.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::Detections")]
pub struct Detections {
    /// [`super::FrameHeader::sequence`] of the frame these come from.
    pub frame_sequence: u64,
    /// Capture time of that frame, s (the planner checks staleness with it).
    pub capture_time_s: f64,
    /// Time vision spent on the frame, s.
    pub processing_time_s: f32,
    /// Pieces found but not usable, so not in `objects`: a class that is
    /// not a known food, an empty mask, or not on the board.
    pub objects_left_out: u32,
    /// Usable pieces dropped because `objects` was full ([`MAX_OBJECTS`]):
    /// nonzero means the scene holds more than this message says.
    pub objects_dropped_over_capacity: u32,
    /// The pieces, at most [`MAX_OBJECTS`].
    pub objects: FixedVec<DetectedObject, MAX_OBJECTS>,
}

impl Detections {
    /// `size_of::<Detections>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 20384;

    /// No objects yet for frame `frame_sequence` captured at `capture_time_s`.
    pub fn new(frame_sequence: u64, capture_time_s: f64) -> Self {
        Self {
            frame_sequence,
            capture_time_s,
            ..Self::default()
        }
    }

    /// Adds an object, or fails when [`MAX_OBJECTS`] are already there.
    pub fn push(&mut self, object: DetectedObject) -> Result<(), CapacityError> {
        self.objects.push(object)
    }

    /// The live objects.
    pub fn objects(&self) -> &[DetectedObject] {
        self.objects.as_slice()
    }
}

const _: () = assert!(core::mem::size_of::<Detections>() == Detections::SIZE_BYTES);

impl Validate for Detections {
    fn validate(&self) -> Result<(), MessageError> {
        check_finite64("capture_time_s", &[self.capture_time_s])?;
        check_non_negative32("processing_time_s", self.processing_time_s)?;
        if self.objects.raw_len() as usize > MAX_OBJECTS {
            return Err(MessageError::TooManyItems {
                field: "objects",
                len: self.objects.raw_len(),
                capacity: MAX_OBJECTS as u32,
            });
        }
        // Pieces are only dropped for capacity once every slot is taken.
        if self.objects_dropped_over_capacity > 0 && self.objects.len() < MAX_OBJECTS {
            return Err(MessageError::Inconsistent {
                field: "objects_dropped_over_capacity",
                why: "pieces dropped for capacity while `objects` has room",
            });
        }
        self.objects.iter().try_for_each(Validate::validate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn object(class: FoodClass) -> DetectedObject {
        let mut o = DetectedObject {
            confidence: 0.875,
            bbox_px: [10.0, 20.0, 110.0, 60.0],
            centroid_px: [60.0, 40.0],
            centroid_board_m: [0.12, -0.03, 0.015],
            mask_area_px: 3200,
            area_board_m2: 0.0021,
            principal_axis_rad: fold_axis_angle(-0.5),
            longest_diameter_board_m: [[0.07, -0.03], [0.17, -0.03]],
            contour_board_m: FixedVec::from_slice(&[
                [0.07, -0.04],
                [0.17, -0.04],
                [0.17, -0.02],
                [0.07, -0.02],
            ])
            .expect("fits"),
            contour_px: FixedVec::from_slice(&[[10.0, 20.0], [110.0, 20.0], [110.0, 60.0]])
                .expect("fits"),
            ..DetectedObject::default()
        };
        o.set_food_class(class);
        o
    }

    fn sample() -> Detections {
        let mut d = Detections::new(41, 3.25);
        d.processing_time_s = 0.018;
        d.objects_left_out = 2;
        d.push(object(FoodClass::Cucumber)).expect("room");
        d.push(object(FoodClass::Carrot)).expect("room");
        d
    }

    #[test]
    fn postcard_round_trip() {
        extern crate std;
        let d = sample();
        let mut buf = std::vec![0u8; 2 * Detections::SIZE_BYTES];
        let bytes = postcard::to_slice(&d, &mut buf).expect("buffer large enough");
        // Only live items are written: two objects of a few hundred bytes.
        assert!(bytes.len() < 400, "{} bytes", bytes.len());
        let back: Detections = postcard::from_bytes(bytes).expect("valid encoding");
        assert_eq!(back, d);
        assert_eq!(back.validate(), Ok(()));
    }

    #[test]
    fn accessors() {
        let d = sample();
        assert_eq!(d.objects().len(), 2);
        assert_eq!(d.objects()[1].food_class(), Some(FoodClass::Carrot));
        assert!((d.objects()[0].longest_diameter_m() - 0.1).abs() < 1e-6);
        let mut full = Detections::new(0, 0.0);
        for _ in 0..MAX_OBJECTS {
            full.push(object(FoodClass::Apple)).expect("room");
        }
        assert!(full.push(object(FoodClass::Apple)).is_err());
        assert_eq!(full.validate(), Ok(()));
    }

    #[test]
    fn fold_axis() {
        assert_eq!(fold_axis_angle(0.0), 0.0);
        assert!((fold_axis_angle(-0.5) - (PI - 0.5)).abs() < 1e-6);
        assert!((fold_axis_angle(PI + 0.25) - 0.25).abs() < 1e-6);
        assert!((fold_axis_angle(-3.0 * PI + 1.0) - 1.0).abs() < 1e-5);
        assert_eq!(fold_axis_angle(-1e-9), 0.0);
        assert_eq!(fold_axis_angle(PI), 0.0);
        assert!(fold_axis_angle(f32::NAN).is_nan());
        for i in -100..100 {
            let a = fold_axis_angle(i as f32 * 0.37);
            assert!((0.0..PI).contains(&a), "{a}");
        }
    }

    #[test]
    fn validation_errors() {
        let bad = |f: fn(&mut DetectedObject)| {
            let mut d = sample();
            f(&mut d.objects.as_mut_slice()[1]);
            d.validate()
        };
        assert_eq!(
            bad(|o| o.food_class = 3),
            Err(MessageError::UnknownDiscriminant {
                field: "food_class",
                value: 3
            })
        );
        assert_eq!(
            bad(|o| o.confidence = f32::NAN),
            Err(MessageError::NonFinite {
                field: "confidence"
            })
        );
        assert_eq!(
            bad(|o| o.confidence = 1.5),
            Err(MessageError::OutOfRange {
                field: "confidence"
            })
        );
        assert!(matches!(
            bad(|o| o.bbox_px[0] = 200.0),
            Err(MessageError::Inconsistent {
                field: "bbox_px",
                ..
            })
        ));
        assert_eq!(
            bad(|o| o.principal_axis_rad = PI),
            Err(MessageError::OutOfRange {
                field: "principal_axis_rad"
            })
        );
        assert_eq!(
            bad(|o| o.area_board_m2 = -1.0),
            Err(MessageError::OutOfRange {
                field: "area_board_m2"
            })
        );
        assert_eq!(
            bad(|o| o.contour_px.as_mut_slice()[2][1] = f32::INFINITY),
            Err(MessageError::NonFinite {
                field: "contour_px"
            })
        );

        let mut d = sample();
        d.processing_time_s = -0.001;
        assert_eq!(
            d.validate(),
            Err(MessageError::OutOfRange {
                field: "processing_time_s"
            })
        );
    }

    #[test]
    fn pieces_dropped_for_capacity_need_a_full_message() {
        let mut d = sample();
        d.objects_dropped_over_capacity = 1;
        assert!(matches!(
            d.validate(),
            Err(MessageError::Inconsistent {
                field: "objects_dropped_over_capacity",
                ..
            })
        ));
        let mut full = Detections::new(0, 0.0);
        for _ in 0..MAX_OBJECTS {
            full.push(object(FoodClass::Apple)).expect("room");
        }
        full.objects_dropped_over_capacity = 7;
        full.objects_left_out = 3;
        assert_eq!(full.validate(), Ok(()));
        // Pieces left out as unusable say nothing about capacity.
        let mut d = sample();
        d.objects_left_out = 5;
        assert_eq!(d.validate(), Ok(()));
    }

    #[test]
    fn corrupt_lengths_are_rejected() {
        // Write a bogus length field through the raw layout, as a misbehaving
        // peer in shared memory could.
        let mut d = sample();
        let len_offset = core::mem::offset_of!(Detections, objects);
        // SAFETY: `len_offset` is the offset of the `u32` length field at the
        // start of the `#[repr(C)]` FixedVec, inside `d`; any u32 is a valid value.
        unsafe {
            let p = (&mut d as *mut Detections as *mut u8).add(len_offset) as *mut u32;
            p.write(MAX_OBJECTS as u32 + 1);
        }
        assert_eq!(d.objects().len(), MAX_OBJECTS); // clamped, no out-of-bounds read
        assert_eq!(
            d.validate(),
            Err(MessageError::TooManyItems {
                field: "objects",
                len: 25,
                capacity: 24
            })
        );
    }

    #[test]
    fn layout() {
        assert_eq!(core::mem::offset_of!(DetectedObject, confidence), 4);
        assert_eq!(core::mem::offset_of!(DetectedObject, contour_board_m), 72);
        assert_eq!(
            core::mem::offset_of!(DetectedObject, contour_px),
            72 + 4 + 8 * MAX_CONTOUR_POINTS
        );
        assert_eq!(core::mem::offset_of!(Detections, objects_left_out), 20);
        assert_eq!(
            core::mem::offset_of!(Detections, objects_dropped_over_capacity),
            24
        );
        assert_eq!(core::mem::offset_of!(Detections, objects), 28);
        // No padding: the fields' sizes add up to the whole.
        let objects = 4 + MAX_OBJECTS * DetectedObject::SIZE_BYTES;
        assert_eq!(8 + 8 + 4 + 4 + 4 + objects, Detections::SIZE_BYTES);
        const { assert!(Detections::SIZE_BYTES < 32 * 1024) };
    }
}
