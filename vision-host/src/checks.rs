//! Range checks for configuration values. Each failure names the field (its
//! dotted path in the vision-host TOML), the value and what is allowed, so a
//! bad file is refused before a model loads or a thread starts.

use std::fmt::Display;

use crate::error::VisionError;

/// The error for `field = value`, which must be `allowed`.
pub(crate) fn not_allowed(
    field: &'static str,
    value: impl Display,
    allowed: impl Into<String>,
) -> VisionError {
    VisionError::ConfigValue {
        field,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// `value` in `[lo, hi]` (NaN never is).
pub(crate) fn within<T: PartialOrd + Display>(
    field: &'static str,
    value: T,
    lo: T,
    hi: T,
) -> Result<(), VisionError> {
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(not_allowed(field, value, format!("{lo} to {hi}")))
    }
}

/// `value` finite and above 0; `note` says what large values mean.
pub(crate) fn above_zero(field: &'static str, value: f64, note: &str) -> Result<(), VisionError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(not_allowed(
            field,
            value,
            format!("a finite number above 0{note}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_field_value_and_range() {
        let e = within("detector.iou_threshold", 1.5, 0.0, 1.0).expect_err("out");
        assert_eq!(
            e.to_string(),
            "detector.iou_threshold = 1.5 is not allowed (allowed: 0 to 1)"
        );
        assert!(within("x", f64::NAN, 0.0, 1.0).is_err());
        assert!(within("x", 1.0, 0.0, 1.0).is_ok());
        assert!(above_zero("x", f64::INFINITY, "").is_err());
        assert!(above_zero("x", 0.0, "").is_err());
        assert!(above_zero("x", 2.0, "").is_ok());
    }
}
