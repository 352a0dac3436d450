//! Errors for invalid input to the core types.

use thiserror::Error;

/// Invalid input detected by the core crate. Every variant names the offending quantity.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A value that must be finite was NaN or infinite.
    #[error("{what} must be a finite number, got {value}")]
    NotFinite {
        /// Name of the quantity.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// A value that must be strictly positive was zero or negative.
    #[error("{what} must be positive, got {value}")]
    NotPositive {
        /// Name of the quantity.
        what: String,
        /// The offending value.
        value: f64,
    },
    /// A value fell outside its admissible range.
    #[error("{what} = {value} is outside the admissible range [{min}, {max}]")]
    OutOfRange {
        /// Name of the quantity.
        what: String,
        /// The offending value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A sieve list was not strictly decreasing.
    #[error(
        "sieve sizes must be strictly decreasing: sieve {index} ({next} m) is not smaller than the one before ({prev} m)"
    )]
    NonMonotoneSieves {
        /// Index (0-based) of the offending sieve.
        index: usize,
        /// Size of the sieve before it.
        prev: f64,
        /// Size of the offending sieve.
        next: f64,
    },
    /// Mass fractions that must sum to one did not.
    #[error("{what} must sum to 1 (within {tolerance}), got {sum}")]
    BadSum {
        /// Name of the quantity.
        what: String,
        /// The actual sum.
        sum: f64,
        /// The tolerance allowed.
        tolerance: f64,
    },
    /// Two arrays that must have matching lengths did not.
    #[error("{what}: expected {expected} values, got {got}")]
    LengthMismatch {
        /// Name of the quantity.
        what: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// Not enough data for the requested operation.
    #[error("{0}")]
    InsufficientData(String),
    /// A requested item (material, percentile, ...) does not exist.
    #[error("{0}")]
    NotFound(String),
    /// A count (size classes, repeats, mixers, time points, ...) above its limit, refused before
    /// anything is allocated for it (see [`crate::limits`]).
    #[error("{what} = {value} is above the limit of {max}")]
    TooLarge {
        /// Name of the count.
        what: String,
        /// The count asked for.
        value: u64,
        /// The largest count accepted.
        max: u64,
    },
}

/// Checks that `value` is finite, naming it `what` in the error.
pub fn finite(what: &str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() { Ok(value) } else { Err(CoreError::NotFinite { what: what.to_string(), value }) }
}

/// Checks that `value` is finite and strictly positive.
pub fn positive(what: &str, value: f64) -> Result<f64, CoreError> {
    finite(what, value)?;
    if value > 0.0 { Ok(value) } else { Err(CoreError::NotPositive { what: what.to_string(), value }) }
}

/// Checks a count given by the user (`what` names it) against its limit `max` before anything is
/// sized by it: a count above the limit is [`CoreError::TooLarge`], so that an absurd number
/// (say `2^64 - 1` classes) is an error instead of an allocation of gigabytes or a capacity
/// overflow. The limits of the library are in [`crate::limits`].
pub fn bounded_count(what: &str, value: usize, max: usize) -> Result<usize, CoreError> {
    if value <= max {
        Ok(value)
    } else {
        Err(CoreError::TooLarge { what: what.to_string(), value: value as u64, max: max as u64 })
    }
}

/// Checks that `value` is finite and within `[min, max]`.
pub fn in_range(what: &str, value: f64, min: f64, max: f64) -> Result<f64, CoreError> {
    finite(what, value)?;
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(CoreError::OutOfRange { what: what.to_string(), value, min, max })
    }
}
