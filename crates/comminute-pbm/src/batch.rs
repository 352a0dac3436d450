//! Batch grinding, first-order, MODELS.md M-17: `dw_i/dt = -S_i w_i + sum_{j<i} b_ij S_j w_j`.
//!
//! The system is linear with constant coefficients and is solved exactly:
//!
//! * **Reid's method** (the default): `w_i(t) = sum_{j<=i} a_ij exp(-S_j t)` with
//!   `a_ij = (1 / (S_i - S_j)) sum_{k=j}^{i-1} b_ik S_k a_kj` for `j < i` and
//!   `a_ii = w_i(0) - sum_{j<i} a_ij`. The coefficients are computed once; each time then costs
//!   one pass over them.
//! * **Matrix exponential** `w(t) = exp(A t) w(0)` (nalgebra's scaling-and-squaring Padé), used
//!   when Reid's method is singular or ill-conditioned: two classes with equal (or nearly equal)
//!   rates, e.g. `a = 0` or several zero rates. The switch is made when the relative gap between
//!   two rates is below 1e-6 or when the Reid coefficients grow beyond 1e3 times the feed mass:
//!   the sum of alternating terms then loses about `growth x 1e-16` (measured: growth 4e4 gave
//!   a mass error of 7e-12), and the exponential keeps mass to 1e-12.
//!
//! Mass is conserved: the columns of the breakage matrix sum to 1 (checked on input), so the
//! total is constant; the tests check it to 1e-12.

use comminute_core::CoreError;
use comminute_core::error::finite;
use nalgebra034::{DMatrix, DVector};

use crate::error::{Result, check_mass_balance};

/// Tolerance on breakage-matrix column sums.
pub const COLUMN_SUM_TOLERANCE: f64 = 1e-9;

/// A first-order batch grinding model: rates and a breakage matrix without self-appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchGrinding {
    rates: Vec<f64>,
    b: Vec<Vec<f64>>,
}

/// How a [`BatchSolution`] evaluates times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum BatchMethod {
    /// Reid's analytic solution.
    Reid,
    /// Matrix exponential (confluent or ill-conditioned rates).
    MatrixExponential,
}

/// The solution of a batch problem for one feed, evaluated at any time by [`BatchSolution::at`].
#[derive(Debug, Clone)]
pub struct BatchSolution {
    method: BatchMethod,
    rates: Vec<f64>,
    /// Reid coefficients `a[i][j]`, `j <= i`.
    coeffs: Vec<Vec<f64>>,
    generator: DMatrix<f64>,
    w0: DVector<f64>,
}

impl BatchGrinding {
    /// From rates `S'_i` (1/s, >= 0) and a breakage matrix `b[i][j]` (i > j) with zero diagonal
    /// and nothing above it, whose columns sum to 1 for every class with a positive rate.
    pub fn new(rates_per_s: Vec<f64>, b: Vec<Vec<f64>>) -> Result<Self> {
        let n = rates_per_s.len();
        if b.len() != n || b.iter().any(|r| r.len() != n) {
            return Err(CoreError::LengthMismatch {
                what: "breakage matrix (n x n)".into(),
                expected: n,
                got: b.len(),
            }
            .into());
        }
        for (i, &s) in rates_per_s.iter().enumerate() {
            if !s.is_finite() {
                finite(&format!("breakage rate of class {}", i + 1), s)?;
            }
            if s < 0.0 {
                return Err(CoreError::OutOfRange {
                    what: format!("breakage rate of class {}", i + 1),
                    value: s,
                    min: 0.0,
                    max: f64::MAX,
                }
                .into());
            }
        }
        for j in 0..n {
            let mut sum = 0.0;
            for (i, row) in b.iter().enumerate() {
                let v = row[j];
                if !v.is_finite() {
                    finite(&format!("b[{}][{}]", i + 1, j + 1), v)?;
                }
                if i <= j && v != 0.0 {
                    return Err(CoreError::InsufficientData(format!(
                        "b[{}][{}] = {v}: the matrix must be zero on and above the diagonal (no self-appearance, M-6)",
                        i + 1,
                        j + 1
                    ))
                    .into());
                }
                if v < 0.0 {
                    return Err(CoreError::OutOfRange {
                        what: format!("b[{}][{}]", i + 1, j + 1),
                        value: v,
                        min: 0.0,
                        max: 1.0,
                    }
                    .into());
                }
                sum += v;
            }
            if rates_per_s[j] > 0.0 && (sum - 1.0).abs() > COLUMN_SUM_TOLERANCE {
                return Err(CoreError::BadSum {
                    what: format!("breakage matrix column {}", j + 1),
                    sum,
                    tolerance: COLUMN_SUM_TOLERANCE,
                }
                .into());
            }
        }
        Ok(Self { rates: rates_per_s, b })
    }

    /// From rates `S_j` measured with self-retention and a full breakage matrix: applies the M-6
    /// convention `b'_ij = b_ij / (1 - b_jj)`, `S'_j = S_j (1 - b_jj)`.
    pub fn from_breakage(rates_per_s: &[f64], matrix: &comminute_breakage::matrix::BreakageMatrix) -> Result<Self> {
        let nb = matrix.without_self_appearance();
        let rates = rates_per_s.iter().zip(&nb.rate_factor).map(|(s, f)| s * f).collect();
        Self::new(rates, nb.b)
    }

    /// Number of classes.
    pub fn n(&self) -> usize {
        self.rates.len()
    }

    /// Rates `S'` (1/s).
    pub fn rates(&self) -> &[f64] {
        &self.rates
    }

    /// The breakage matrix `b'[i][j]`.
    pub fn breakage(&self) -> &[Vec<f64>] {
        &self.b
    }

    /// `dw/dt` at `w` (for use by ODE integrators).
    pub fn derivative(&self, w: &[f64], dwdt: &mut [f64]) {
        for i in 0..self.n() {
            let gain: f64 = (0..i).map(|j| self.b[i][j] * self.rates[j] * w[j]).sum();
            dwdt[i] = gain - self.rates[i] * w[i];
        }
    }

    /// The generator matrix `A` of `dw/dt = A w`.
    pub fn generator(&self) -> DMatrix<f64> {
        let n = self.n();
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                -self.rates[i]
            } else if j < i {
                self.b[i][j] * self.rates[j]
            } else {
                0.0
            }
        })
    }

    /// Decomposes the problem for feed `w0` (mass fractions or masses, one per class).
    pub fn solve(&self, w0: &[f64]) -> Result<BatchSolution> {
        let n = self.n();
        let total = check_feed(w0, n)?;
        let s = &self.rates;
        let mut confluent = false;
        'outer: for i in 0..n {
            for j in 0..i {
                if (s[i] - s[j]).abs() <= 1e-6 * s[i].max(s[j]) {
                    confluent = true;
                    break 'outer;
                }
            }
        }
        let mut coeffs = vec![Vec::new(); n];
        if !confluent {
            for i in 0..n {
                let mut row = vec![0.0; i + 1];
                for j in 0..i {
                    let mut acc = 0.0;
                    for k in j..i {
                        acc += self.b[i][k] * s[k] * coeffs[k][j];
                    }
                    row[j] = acc / (s[i] - s[j]);
                }
                row[i] = w0[i] - row[..i].iter().sum::<f64>();
                coeffs[i] = row;
            }
            let growth = coeffs.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
            if growth.is_nan() || growth > 1e3 * total.max(f64::MIN_POSITIVE) {
                confluent = true;
            }
        }
        Ok(BatchSolution {
            method: if confluent { BatchMethod::MatrixExponential } else { BatchMethod::Reid },
            rates: s.clone(),
            coeffs,
            generator: self.generator(),
            w0: DVector::from_column_slice(w0),
        })
    }
}

/// Checks a feed (one finite, non-negative value per class) and returns its total.
pub(crate) fn check_feed(feed: &[f64], n: usize) -> Result<f64> {
    if feed.len() != n {
        return Err(CoreError::LengthMismatch {
            what: "feed (one value per class)".into(),
            expected: n,
            got: feed.len(),
        }
        .into());
    }
    for (i, &f) in feed.iter().enumerate() {
        if !(f.is_finite() && f >= 0.0) {
            comminute_core::error::in_range(&format!("feed of class {}", i + 1), f, 0.0, f64::MAX)?;
        }
    }
    Ok(feed.iter().sum())
}

impl BatchSolution {
    /// The method in use.
    pub fn method(&self) -> BatchMethod {
        self.method
    }

    /// The size distribution (same units as the feed) at time `t_s` (s, >= 0). NaN entries mean
    /// rates x time overflowed f64 (no finite answer exists to compute).
    pub fn at(&self, t_s: f64) -> Vec<f64> {
        match self.method {
            BatchMethod::Reid => {
                let e: Vec<f64> = self.rates.iter().map(|s| (-s * t_s).exp()).collect();
                self.coeffs.iter().map(|row| row.iter().zip(&e).map(|(a, x)| a * x).sum::<f64>().max(0.0)).collect()
            }
            BatchMethod::MatrixExponential => {
                let at = &self.generator * t_s;
                // nalgebra's exponential never returns for a matrix with an infinite norm
                // (rates x time overflowing f64): report NaN rather than hang.
                if at.iter().any(|v| !v.is_finite()) {
                    return vec![f64::NAN; self.w0.len()];
                }
                let w = at.exp() * &self.w0;
                w.iter().map(|v| v.max(0.0)).collect()
            }
        }
    }

    /// The size distribution at each time of `times_s` as [`BatchSolution::at`] gives it (NaN
    /// where rates x time overflow): for fits, whose trial parameters may be absurd and whose
    /// objective handles a NaN.
    pub(crate) fn at_times_unchecked(&self, times_s: &[f64]) -> Vec<Vec<f64>> {
        times_s.iter().map(|&t| self.at(t)).collect()
    }

    /// The size distribution at each time of `times_s`, each checked: finite and conserving the
    /// feed's mass within [`crate::error::MASS_BALANCE_TOLERANCE`]. Rates x times that overflow
    /// f64 give [`crate::PbmError::Unsolvable`] instead of NaN.
    pub fn at_times(&self, times_s: &[f64]) -> Result<Vec<Vec<f64>>> {
        let total: f64 = self.w0.iter().sum();
        times_s
            .iter()
            .map(|&t| {
                let w = self.at(t);
                check_mass_balance(&format!("batch grinding at t = {t} s"), &w, total, total)?;
                Ok(w)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use comminute_breakage::matrix::{BreakageMatrix, KlimpelAustin};
    use comminute_core::SieveSeries;
    use proptest::prelude::*;

    /// Three classes solved by hand: w1 = e^{-S1 t},
    /// w2 = b21 S1 / (S2 - S1) (e^{-S1 t} - e^{-S2 t}), w3 = 1 - w1 - w2 (sink, S3 = 0).
    #[test]
    fn three_classes_by_hand() {
        let (s1, s2) = (0.5, 0.2);
        let b21 = 0.6;
        let b = vec![vec![0.0; 3], vec![b21, 0.0, 0.0], vec![1.0 - b21, 1.0, 0.0]];
        let m = BatchGrinding::new(vec![s1, s2, 0.0], b).unwrap();
        let sol = m.solve(&[1.0, 0.0, 0.0]).unwrap();
        assert_eq!(sol.method(), BatchMethod::Reid);
        for t in [0.0, 0.3, 1.0, 4.0, 20.0] {
            let w = sol.at(t);
            let w1 = (-s1 * t).exp();
            let w2 = b21 * s1 / (s2 - s1) * ((-s1 * t).exp() - (-s2 * t).exp());
            assert!((w[0] - w1).abs() < 1e-15);
            assert!((w[1] - w2).abs() < 1e-15);
            assert!((w[2] - (1.0 - w1 - w2)).abs() < 1e-14);
        }
    }

    #[test]
    fn equal_rates_use_the_matrix_exponential() {
        // S1 = S2 = k: w2 = b21 k t e^{-k t} (the confluent limit).
        let k = 0.3;
        let b = vec![vec![0.0; 3], vec![0.7, 0.0, 0.0], vec![0.3, 1.0, 0.0]];
        let m = BatchGrinding::new(vec![k, k, 0.0], b).unwrap();
        let sol = m.solve(&[1.0, 0.0, 0.0]).unwrap();
        assert_eq!(sol.method(), BatchMethod::MatrixExponential);
        for t in [0.5, 2.0, 10.0] {
            let w = sol.at(t);
            assert!((w[0] - (-k * t).exp()).abs() < 1e-13);
            assert!((w[1] - 0.7 * k * t * (-k * t).exp()).abs() < 1e-13);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    fn austin_problem(n: usize) -> BatchGrinding {
        let s = SieveSeries::geometric(4.75e-3, std::f64::consts::SQRT_2, n).unwrap();
        let b =
            BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.6, gamma: 1.0, beta: 4.0, delta: 0.0 })
                .unwrap();
        let sel = crate::selection::Austin::new(0.5 / 60.0, 1.0, 3e-3, 2.5).unwrap();
        let rates = crate::selection::Selection::Austin(sel).rates(&s);
        BatchGrinding::from_breakage(&rates, &b).unwrap()
    }

    #[test]
    fn reid_matches_the_matrix_exponential() {
        let m = austin_problem(13);
        let mut w0 = vec![0.0; 13];
        w0[0] = 0.7;
        w0[3] = 0.3;
        let sol = m.solve(&w0).unwrap();
        assert_eq!(sol.method(), BatchMethod::Reid);
        let a = m.generator();
        for t_min in [0.5, 1.0, 2.0, 4.0, 8.0, 16.0] {
            let t = t_min * 60.0;
            let reid = sol.at(t);
            let expm = (&a * t).exp() * DVector::from_column_slice(&w0);
            for i in 0..13 {
                assert!(
                    (reid[i] - expm[i]).abs() < 1e-12,
                    "t = {t_min} min, class {}: {} vs {}",
                    i + 1,
                    reid[i],
                    expm[i]
                );
            }
            assert!((reid.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn huge_rates_conserve_mass_or_are_refused() {
        // S1 = 1e20 and 1e100 per minute: everything is in the sink after any time > 0.
        let s = SieveSeries::geometric(4.75e-3, 2f64.sqrt(), 13).unwrap();
        let bm =
            BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.6, gamma: 1.0, beta: 4.0, delta: 0.0 })
                .unwrap();
        for s1 in [1e20 / 60.0, 1e100 / 60.0] {
            let rates: Vec<f64> = (0..13).map(|i| if i < 12 { s1 / (1.0 + i as f64) } else { 0.0 }).collect();
            let m = BatchGrinding::from_breakage(&rates, &bm).unwrap();
            let mut feed = vec![0.0; 13];
            feed[0] = 1.0;
            let w = m.solve(&feed).unwrap().at_times(&[0.0, 30.0, 960.0]).unwrap();
            assert_eq!(w[0], feed);
            for wt in &w[1..] {
                assert!((wt[12] - 1.0).abs() < 1e-12 && wt[..12].iter().all(|&v| v < 1e-12), "{wt:?}");
            }
        }
        // Equal rates of 1e300 (the matrix exponential): all zeros at 1 s (mass lost) and NaN
        // at 1e10 s (rates x time overflow) are errors, not tables.
        let b = vec![vec![0.0; 3], vec![0.7, 0.0, 0.0], vec![0.3, 1.0, 0.0]];
        let sol = BatchGrinding::new(vec![1e300, 1e300, 0.0], b).unwrap().solve(&[1.0, 0.0, 0.0]).unwrap();
        for (t, what) in [(1.0, "mass balance is off by 1.000e0"), (1e10, "not a finite number")] {
            let e = sol.at_times(&[0.0, t]).unwrap_err();
            assert!(matches!(e, crate::PbmError::Unsolvable(_)) && e.to_string().contains(what), "{e}");
        }
    }

    #[test]
    fn overflowing_rate_times_time_gives_nan_not_a_hang() {
        let b = vec![vec![0.0; 3], vec![0.7, 0.0, 0.0], vec![0.3, 1.0, 0.0]];
        let m = BatchGrinding::new(vec![1e300, 1e300, 0.0], b).unwrap();
        let sol = m.solve(&[1.0, 0.0, 0.0]).unwrap();
        assert_eq!(sol.method(), BatchMethod::MatrixExponential);
        assert!(sol.at(1e10).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn rejects_bad_matrices() {
        assert!(BatchGrinding::new(vec![0.1, 0.0], vec![vec![0.0, 0.0], vec![0.9, 0.0]]).is_err());
        assert!(BatchGrinding::new(vec![0.1, 0.0], vec![vec![0.1, 0.0], vec![0.9, 0.0]]).is_err());
        assert!(BatchGrinding::new(vec![-0.1, 0.0], vec![vec![0.0, 0.0], vec![1.0, 0.0]]).is_err());
        let m = BatchGrinding::new(vec![0.1, 0.0], vec![vec![0.0, 0.0], vec![1.0, 0.0]]).unwrap();
        assert!(m.solve(&[1.0]).is_err());
        assert!(m.solve(&[1.0, f64::NAN]).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn mass_is_conserved(n in 3usize..31, feed in 0usize..3, a in 0.0f64..2.0, t in 0.0f64..3600.0) {
            let s = SieveSeries::geometric(10e-3, std::f64::consts::SQRT_2, n).unwrap();
            let b = BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.5, gamma: 1.2, beta: 3.5, delta: 0.0 }).unwrap();
            let sel = crate::selection::Selection::PowerLaw(crate::selection::PowerLaw { s1_per_s: 0.01, a });
            let m = BatchGrinding::from_breakage(&sel.rates(&s), &b).unwrap();
            let mut w0 = vec![0.0; n];
            w0[feed.min(n - 2)] = 1.0;
            let sol = m.solve(&w0).unwrap();
            let w = sol.at(t);
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            prop_assert!(w.iter().all(|&v| v >= 0.0));
        }
    }
}
