//! Sieve series and size classes.
//!
//! A series of `n` sieves `x_1 > x_2 > ... > x_n` (metres) defines `n` size classes:
//! class `i` (0-based index `i-1` in code) lies between `x_i` and `x_{i+1}`, and the last
//! class is the sink, everything finer than `x_n`. Representative sizes are geometric means
//! `d_i = sqrt(x_i x_{i+1})` (MODELS.md conventions); the sink, which has no lower sieve, is
//! given `x_n / sqrt(r)` with `r = x_{n-1} / x_n` the last sieve ratio, i.e. the representative
//! size of the next class the series would have had.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, bounded_count, positive};
use crate::limits::MAX_CLASSES;

/// The ratio of the Tyler / ISO 565 R20/3 "root two" series.
pub const RATIO_SQRT2: f64 = std::f64::consts::SQRT_2;
/// The ratio of the fine "fourth root of two" series.
pub const RATIO_ROOT4_2: f64 = 1.189_207_115_002_721;

/// A strictly decreasing list of sieve apertures in metres, coarsest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SieveSeries {
    sizes_m: Vec<f64>,
}

impl SieveSeries {
    /// An explicit list of sieve sizes (m), coarsest first. At least two sieves and at most
    /// [`MAX_CLASSES`], all positive, finite and strictly decreasing.
    pub fn explicit(sizes_m: Vec<f64>) -> Result<Self, CoreError> {
        bounded_count("number of sieves (classes)", sizes_m.len(), MAX_CLASSES)?;
        if sizes_m.len() < 2 {
            return Err(CoreError::InsufficientData(format!(
                "a sieve series needs at least 2 sieves, got {}",
                sizes_m.len()
            )));
        }
        for (i, &x) in sizes_m.iter().enumerate() {
            positive(&format!("sieve size {}", i + 1), x)?;
            if i > 0 && x >= sizes_m[i - 1] {
                return Err(CoreError::NonMonotoneSieves { index: i, prev: sizes_m[i - 1], next: x });
            }
        }
        Ok(Self { sizes_m })
    }

    /// `count` sieves from `top_m` down, each `ratio` (> 1) times smaller than the one above;
    /// `count` is checked against [`MAX_CLASSES`] before the list is allocated.
    pub fn geometric(top_m: f64, ratio: f64, count: usize) -> Result<Self, CoreError> {
        bounded_count("number of sieves (classes)", count, MAX_CLASSES)?;
        positive("top size", top_m)?;
        positive("sieve ratio", ratio)?;
        if ratio <= 1.0 {
            return Err(CoreError::OutOfRange {
                what: "sieve ratio".into(),
                value: ratio,
                min: 1.0,
                max: f64::INFINITY,
            });
        }
        let sizes = (0..count).map(|k| top_m / ratio.powi(k as i32)).collect();
        Self::explicit(sizes)
    }

    /// The sieve apertures (m), coarsest first.
    pub fn sizes(&self) -> &[f64] {
        &self.sizes_m
    }

    /// Number of sieves, which equals the number of classes including the sink.
    pub fn n_sieves(&self) -> usize {
        self.sizes_m.len()
    }

    /// Number of size classes (the classes between sieves plus the sink).
    pub fn n_classes(&self) -> usize {
        self.sizes_m.len()
    }

    /// Index of the sink class (the last).
    pub fn sink(&self) -> usize {
        self.sizes_m.len() - 1
    }

    /// Upper sieve of class `i` (m).
    pub fn upper(&self, i: usize) -> f64 {
        self.sizes_m[i]
    }

    /// Lower sieve of class `i` (m); `None` for the sink.
    pub fn lower(&self, i: usize) -> Option<f64> {
        self.sizes_m.get(i + 1).copied()
    }

    /// Representative (geometric mean) size of class `i` (m). For the sink see the module doc.
    pub fn representative_size(&self, i: usize) -> f64 {
        match self.lower(i) {
            Some(lo) => (self.sizes_m[i] * lo).sqrt(),
            None => {
                let n = self.sizes_m.len();
                let r = self.sizes_m[n - 2] / self.sizes_m[n - 1];
                self.sizes_m[n - 1] / r.sqrt()
            }
        }
    }

    /// All representative sizes (m), one per class.
    pub fn representative_sizes(&self) -> Vec<f64> {
        (0..self.n_classes()).map(|i| self.representative_size(i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_class_counts_are_refused_before_allocating() {
        // 2^64 - 1 overflowed the capacity and 2^32 allocated 32 GiB before this check.
        for count in [usize::MAX, 1usize << 32, MAX_CLASSES + 1] {
            let e = SieveSeries::geometric(4.75e-3, RATIO_SQRT2, count).unwrap_err();
            assert_eq!(
                e,
                CoreError::TooLarge { what: "number of sieves (classes)".into(), value: count as u64, max: 1000 }
            );
            assert!(e.to_string().contains(&format!("{count} is above the limit of 1000")), "{e}");
        }
        assert_eq!(SieveSeries::geometric(1.0, 1.01, MAX_CLASSES).unwrap().n_classes(), MAX_CLASSES);
        assert!(SieveSeries::explicit((0..=MAX_CLASSES).map(|k| 1.0 / (k + 1) as f64).collect()).is_err());
    }

    #[test]
    fn geometric_series_sizes_and_means() {
        let s = SieveSeries::geometric(4.75e-3, RATIO_SQRT2, 13).unwrap();
        assert_eq!(s.n_classes(), 13);
        assert!((s.upper(12) - 4.75e-3 / 64.0).abs() < 1e-18);
        // Geometric mean of 4.75 and 3.3588 mm.
        let d = s.representative_size(0);
        assert!((d - 4.75e-3 / 2f64.powf(0.25)).abs() < 1e-15);
        // Sink: half a ratio below the last sieve.
        assert!((s.representative_size(12) - 4.75e-3 / 64.0 / 2f64.powf(0.25)).abs() < 1e-15);
        assert!((RATIO_ROOT4_2 - 2f64.powf(0.25)).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_series() {
        assert!(matches!(SieveSeries::explicit(vec![1.0, 2.0]), Err(CoreError::NonMonotoneSieves { index: 1, .. })));
        assert!(SieveSeries::explicit(vec![1.0, -2.0]).is_err());
        assert!(SieveSeries::explicit(vec![1.0, f64::NAN]).is_err());
        assert!(SieveSeries::explicit(vec![1.0]).is_err());
        assert!(SieveSeries::geometric(1.0, 0.5, 4).is_err());
        assert!(SieveSeries::geometric(1.0, 1.0, 4).is_err());
    }
}
