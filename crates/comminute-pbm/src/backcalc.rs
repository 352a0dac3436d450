//! Back-calculation of breakage parameters from batch-grinding tests (MODELS.md M-17, M-18,
//! M-19).
//!
//! Two tools:
//!
//! * **First-order rates from disappearance plots** (M-19), [`first_order_rate`] and
//!   [`first_order_rates`]: the least-squares slope of `ln(w_1(t) / w_1(0))` against `t`
//!   *through the origin* (the model `ln(w/w0) = -k t` has no intercept). Points are taken in
//!   time order *while* `w/w0 > 0.1` ([`M19_MIN_REMAINING`]) and `t <= 1800 s`
//!   ([`M19_MAX_TIME_S`], 30 min): the first point at or below 10 % remaining, or past 30 min,
//!   ends the plot and every later point is dropped too. The rate is the M-6 rate `S'` (no
//!   self-appearance), which is what the disappearance of a class measures.
//!
//! * **Austin's selection (and Klimpel-Austin breakage) parameters from full size
//!   distributions** ("BallParam" style), [`fit_austin_batch`]: the parameters of M-18,
//!   `S_i = S1 (d_i / 1 mm)^a / (1 + (d_i / mu)^Lambda)`, and optionally those of M-7,
//!   `B_ij = phi_j r^gamma + (1 - phi_j) r^beta` (`phi_j = phi (d_j / 1 mm)^-delta`), are fitted
//!   to product size distributions measured at several grinding times. The model is the exact
//!   batch solution of M-17 ([`BatchGrinding::from_breakage`], Reid's method or the matrix
//!   exponential). The residuals are the differences model minus data of the **cumulative
//!   fractions passing** each sieve below the top one (`x_2 .. x_n`, `n` sieves), at every
//!   time: `(n - 1) x (number of times)` residuals, unweighted. The passing fraction at the
//!   top sieve is 1 by construction and is not a residual.
//!
//! ## Parametrisation and starts
//!
//! The optimiser (Levenberg-Marquardt, `comminute_breakage::fit::common`) works in
//! unconstrained internal variables: `S1 = e^u`, `mu = e^u`, `Lambda = e^u`, `a = u`,
//! `gamma = e^u`, `beta = gamma + e^u` (so `beta > gamma`, which removes the swap symmetry of
//! the two Klimpel-Austin terms), `phi = phi_max logistic(u)` with `phi_max` the largest
//! `phi` that keeps every `phi_j <= 1` (1 when `delta = 0`). When `delta` is fitted too, the
//! internal variables are `phi` at the coarsest and at the finest breaking class (each a
//! logistic in (0, 1)), from which `phi` and `delta` follow, so every `phi_j` stays in (0, 1).
//! Any parameter can be held at a value ([`FixedParams`]); a held `beta` makes `gamma`
//! a logistic in `(0, beta)`, a held `gamma` makes `beta = gamma + e^u`.
//!
//! The problem is ill-conditioned (`S1`, `a`, `mu` and `Lambda` trade off against each other,
//! and `phi`, `gamma`, `beta` against the rates), so the fit is multistart:
//!
//! 1. **Selection grid**: `a` in {0.5, 1, 1.5} x `Lambda` in {1.5, 2.5, 4} x `mu` in
//!    {0.25, 0.6, 2} x `d_c` (27 points; a held parameter keeps its value), where `d_c` is the
//!    representative size of the coarsest class holding feed. At each point `S1` is set so
//!    that the rate of that class equals its M-19 rate from the data (that class receives
//!    nothing from above, so its disappearance is exactly first order whatever the feed).
//! 2. **Breakage starts** (Klimpel-Austin only): the default `phi = 0.5` (times `phi_max`),
//!    `gamma = 1`, `beta = 3.5`, `delta = 0`; Austin's BII estimate of the breakage of that
//!    class from the first product with 10-95 % of it left, fitted with M-7, when that fit
//!    succeeds; and when `delta` is fitted, the default with `delta = -0.2` and `+0.2`.
//! 3. **Screening** (Klimpel-Austin only): for each breakage start, the sum of squares is
//!    evaluated at every grid point and the best 3 go on to a full fit. With a fixed matrix
//!    every grid point is fitted. A user start ([`AustinFitOptions::initial`]) is always
//!    fitted.
//! 4. **Full fits** with an evaluation budget of `300 (p + 1)` residual evaluations each
//!    (`p` free parameters); the best 2 that ran out of budget are continued with 4 times
//!    as much. A start that runs out of budget keeps the best point it evaluated and counts
//!    as not converged. The budget bounds the time spent on ill-posed data, where the optimiser
//!    walks off towards extreme values (e.g. `a`, `Lambda` > 30 when the data do not fix the
//!    shape of the selection function).
//!
//! The full fit with the smallest sum of squares wins; [`AustinBatchFit`] reports the number
//! of screened points, of full fits, of full fits the optimiser reported converged, and of
//! those that reached the best sum of squares (within 0.1 %, or `1e-14` per residual).
//! Rates with `max S_i x (longest time) > 1e6` are rejected during the fit (nothing is left of
//! such a class, and the matrix exponential would overflow and stall).
//!
//! Limitations: `delta` is weakly determined, above all with a monosize feed (it acts only
//! through the breakage of the progeny); local minima with a residual RMSE of ~1e-5 (far below
//! any sieving error) and a wrong `delta` were seen in 1 of 32 synthetic exact cases.
//! Hold `delta` (the default) unless the data hold several feed sizes.
//!
//! ## Statistics
//!
//! Standard errors, covariance and correlation are the linearised ones of
//! `comminute_breakage::fit::common::physical_stats`, in the *physical* free parameters
//! (SI: `S1` in 1/s, `mu` in m), over the free parameters only (listed in
//! [`AustinBatchFit::free_parameters`], the order of the matrices); held parameters get no
//! standard error. They are `None` when the information matrix is numerically singular, e.g.
//! when `phi` reaches its bound (a single power law: `beta` is then not identified) or when
//! `mu` lies far above every class (`Lambda` not identified). `R^2` and RMSE are those of the
//! cumulative passing fractions. The standard errors assume independent residuals of equal
//! variance; errors of cumulative passing fractions are correlated from sieve to sieve (a
//! weighing error on one sieve moves every passing value below it), so with real data the
//! standard errors are optimistic (synthetic tests with noise on the retained fractions put
//! about 90 % of the estimates within 4 standard errors, not 99.99 %).

use std::cell::{Cell, RefCell};

use comminute_breakage::fit::common::{
    LsqSolution, ParamEstimate, ResidualFn, exp_pos, least_squares, ln_pos, logistic, logit, physical_stats, r_squared,
    rmse,
};
use comminute_breakage::matrix::{BreakageMatrix, KlimpelAustin, NormalisedBreakage};
use comminute_core::error::{finite, in_range, positive};
use comminute_core::{CoreError, SieveSeries, SizeDistribution};
use serde::{Deserialize, Serialize};

use crate::batch::BatchGrinding;
use crate::error::{PbmError, Result};
use crate::selection::{Austin, MM, Selection};

/// Latest time (s) used in a disappearance plot, M-19: 30 min.
pub const M19_MAX_TIME_S: f64 = 1800.0;
/// A disappearance plot stops at the first point where the fraction of the feed class left,
/// `w/w0`, is at or below this value (M-19: 10 %).
pub const M19_MIN_REMAINING: f64 = 0.1;

// ---------------------------------------------------------------------------------------
// M-19: first-order rates from disappearance plots.

/// A first-order rate from a disappearance plot (M-19).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RateFit {
    /// The rate `k = S'` (1/s): minus the slope of `ln(w/w0)` against `t` through the origin.
    /// It can come out `<= 0` when the class did not measurably disappear.
    pub rate_per_s: f64,
    /// Standard error of the rate (1/s), `sqrt(s^2 / sum t^2)` with `s^2 = SSR / (n - 1)`;
    /// `None` with a single point.
    pub std_error: Option<f64>,
    /// `R^2 = 1 - SSR / sum y^2` with `y = ln(w/w0)`: the uncentred form that goes with a
    /// regression through the origin (1 for an exact exponential).
    pub r2: f64,
    /// Number of points with `t > 0` used (the reference point at `t = 0` is not counted; it
    /// adds nothing to a line through the origin).
    pub points_used: usize,
}

/// M-19: the first-order disappearance rate of one feed class.
///
/// `times_s` (s) must start at 0 and increase strictly; `remaining` is the amount of the feed
/// class left at each time, as mass fractions or masses in any unit (only the ratios
/// `w(t)/w(0)` matter; `w(0) > 0`, every value `>= 0`). Points are used in time order while
/// `w/w0 > 0.1` and `t <= 1800 s`; the first point that fails either test ends the plot (see the
/// module documentation). At least one point with `t > 0` must survive the cut.
pub fn first_order_rate(times_s: &[f64], remaining: &[f64]) -> Result<RateFit> {
    let n = times_s.len();
    if remaining.len() != n {
        return Err(CoreError::LengthMismatch {
            what: "amounts remaining in the feed class (one per time)".into(),
            expected: n,
            got: remaining.len(),
        }
        .into());
    }
    if n < 2 {
        return Err(CoreError::InsufficientData(format!(
            "a disappearance plot (M-19) needs the feed at t = 0 and at least one later time, got {n} points"
        ))
        .into());
    }
    for k in 0..n {
        finite(&format!("disappearance plot time [{}]", k + 1), times_s[k])?;
        let w = finite(&format!("amount remaining [{}]", k + 1), remaining[k])?;
        if w < 0.0 {
            return Err(CoreError::OutOfRange {
                what: format!("amount remaining [{}]", k + 1),
                value: w,
                min: 0.0,
                max: f64::MAX,
            }
            .into());
        }
        if k > 0 && times_s[k] <= times_s[k - 1] {
            return Err(CoreError::InsufficientData(format!(
                "disappearance plot times must increase strictly: time [{}] = {} s follows {} s",
                k + 1,
                times_s[k],
                times_s[k - 1]
            ))
            .into());
        }
    }
    if times_s[0] != 0.0 {
        return Err(CoreError::InsufficientData(format!(
            "a disappearance plot (M-19) starts with the feed at t = 0, got t = {} s",
            times_s[0]
        ))
        .into());
    }
    positive("amount of the feed class at t = 0", remaining[0])?;
    let w0 = remaining[0];
    let (mut stt, mut sty, mut syy) = (0.0, 0.0, 0.0);
    let mut pts = Vec::new();
    for k in 1..n {
        let ratio = remaining[k] / w0;
        if times_s[k] > M19_MAX_TIME_S || ratio <= M19_MIN_REMAINING {
            break;
        }
        let (t, y) = (times_s[k], ratio.ln());
        stt += t * t;
        sty += t * y;
        syy += y * y;
        pts.push((t, y));
    }
    if pts.is_empty() {
        return Err(CoreError::InsufficientData(format!(
            "no point of the disappearance plot has t in (0, {M19_MAX_TIME_S}] s with more than \
             {} % of the feed class left (M-19)",
            100.0 * M19_MIN_REMAINING
        ))
        .into());
    }
    let slope = sty / stt;
    let ssr: f64 = pts.iter().map(|&(t, y)| (y - slope * t).powi(2)).sum();
    let m = pts.len();
    let std_error = (m >= 2).then(|| (ssr / (m - 1) as f64 / stt).sqrt());
    let r2 = if syy > 0.0 {
        1.0 - ssr / syy
    } else if ssr <= f64::EPSILON {
        1.0
    } else {
        0.0
    };
    Ok(RateFit { rate_per_s: -slope, std_error, r2, points_used: m })
}

/// M-19 for several classes at once, one monosize test per class: `remaining[c]` is the
/// amount of the feed class of test `c` left at each of the common `times_s` (as in
/// [`first_order_rate`]). The result has one fit per test; the first failure is returned
/// with the test number in its message.
pub fn first_order_rates(times_s: &[f64], remaining: &[Vec<f64>]) -> Result<Vec<RateFit>> {
    remaining
        .iter()
        .enumerate()
        .map(|(c, w)| {
            first_order_rate(times_s, w)
                .map_err(|e| CoreError::InsufficientData(format!("disappearance plot of test {}: {e}", c + 1)).into())
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Batch-grinding data.

/// Size distributions measured in a batch-grinding test: the feed and the products at several
/// times, as retained mass fractions on one sieve series (one value per class, sink last).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchData {
    /// The sieve series (m); the top sieve bounds the feed (nothing is coarser).
    pub sieves: SieveSeries,
    /// Feed retained fractions, one per class, summing to 1 (within 1e-6).
    pub feed: Vec<f64>,
    /// Grinding times (s), positive and strictly increasing.
    pub times_s: Vec<f64>,
    /// Product retained fractions at each time, `products[k][i]` for time `k`, class `i`.
    pub products: Vec<Vec<f64>>,
}

impl BatchData {
    /// Validated constructor (see [`BatchData::validate`]).
    pub fn new(sieves: SieveSeries, feed: Vec<f64>, times_s: Vec<f64>, products: Vec<Vec<f64>>) -> Result<Self> {
        let d = Self { sieves, feed, times_s, products };
        d.validate()?;
        Ok(d)
    }

    /// Checks lengths (one fraction per class, one product per time), that every fraction is
    /// finite and non-negative and that each distribution sums to 1 within
    /// [`comminute_core::psd::SUM_TOLERANCE`] (1e-6), and that the times are positive and
    /// strictly increasing.
    pub fn validate(&self) -> Result<()> {
        let check = |what: String, v: &[f64]| -> Result<()> {
            SizeDistribution::from_retained(self.sieves.clone(), v.to_vec())
                .map(|_| ())
                .map_err(|e| CoreError::InsufficientData(format!("{what}: {e}")).into())
        };
        check("batch feed".into(), &self.feed)?;
        if self.times_s.is_empty() {
            return Err(CoreError::InsufficientData("batch data need at least one product time".into()).into());
        }
        if self.products.len() != self.times_s.len() {
            return Err(CoreError::LengthMismatch {
                what: "batch products (one per time)".into(),
                expected: self.times_s.len(),
                got: self.products.len(),
            }
            .into());
        }
        for (k, &t) in self.times_s.iter().enumerate() {
            positive(&format!("batch grinding time [{}] (s)", k + 1), t)?;
            if k > 0 && t <= self.times_s[k - 1] {
                return Err(CoreError::InsufficientData(format!(
                    "batch grinding times must increase strictly: time [{}] = {t} s follows {} s",
                    k + 1,
                    self.times_s[k - 1]
                ))
                .into());
            }
            check(format!("batch product at t = {t} s"), &self.products[k])?;
        }
        Ok(())
    }

    /// Number of size classes (sink included).
    pub fn n_classes(&self) -> usize {
        self.sieves.n_classes()
    }

    /// Index of the coarsest class holding feed.
    pub fn top_feed_class(&self) -> usize {
        self.feed.iter().position(|&w| w > 0.0).unwrap_or(0)
    }
}

/// Cumulative fractions passing the sieves below the top one, `P(x_i) = sum_{k >= i} w_k` for
/// `i = 2 .. n` (0-based `1 .. n-1`): the quantities the batch fit compares.
fn passing_below_top(w: &[f64]) -> impl Iterator<Item = f64> + '_ {
    let n = w.len();
    let mut acc: f64 = w.iter().sum();
    (0..n - 1).map(move |i| {
        acc -= w[i];
        acc
    })
}

/// Predicted retained fractions (or masses, as the feed) at each of `times_s` for the batch
/// model of M-17 with Austin's selection function and a breakage matrix (self-appearance is
/// removed by [`BatchGrinding::from_breakage`]).
pub fn predict_batch(
    sieves: &SieveSeries,
    feed: &[f64],
    times_s: &[f64],
    selection: &Austin,
    breakage: &BreakageMatrix,
) -> Result<Vec<Vec<f64>>> {
    let rates = Selection::Austin(*selection).rates(sieves);
    let model = BatchGrinding::from_breakage(&rates, breakage)?;
    Ok(model.solve(feed)?.at_times_unchecked(times_s))
}

// ---------------------------------------------------------------------------------------
// The Austin batch fit.

/// The breakage function used by [`fit_austin_batch`].
#[derive(Debug, Clone, PartialEq)]
pub enum BreakageSpec {
    /// Klimpel-Austin (M-7) with `phi`, `gamma`, `beta` fitted (unless held by
    /// [`FixedParams`]); `delta` is fitted when `fit_delta` is set, and otherwise held at
    /// [`FixedParams::delta`] (0 when not given: the normalisable form).
    KlimpelAustin {
        /// Fit the size dependence `delta` of `phi` too.
        fit_delta: bool,
    },
    /// A known breakage matrix, held fixed (only the selection function is fitted). When it
    /// has self-retention (`b_jj > 0`, e.g. from a t-family) the fitted Austin function is the
    /// rate `S` that goes with it; the model uses `S' = S (1 - b_jj)` (M-6). With
    /// Klimpel-Austin (`b_jj = 0`) the two coincide.
    Fixed(BreakageMatrix),
}

/// Parameters held at given values (SI: `s1_per_s` in 1/s, `mu_m` in m); `None` means fitted.
/// The breakage entries apply only with [`BreakageSpec::KlimpelAustin`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FixedParams {
    /// Held `S1` (1/s).
    pub s1_per_s: Option<f64>,
    /// Held `a`.
    pub a: Option<f64>,
    /// Held `mu` (m).
    pub mu_m: Option<f64>,
    /// Held `Lambda`.
    pub lambda: Option<f64>,
    /// Held `phi` (at 1 mm when `delta != 0`).
    pub phi: Option<f64>,
    /// Held `gamma`.
    pub gamma: Option<f64>,
    /// Held `beta`.
    pub beta: Option<f64>,
    /// Held `delta` (also the value used when `delta` is not fitted; default 0).
    pub delta: Option<f64>,
}

/// A user starting point for [`fit_austin_batch`], tried before the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitialGuess {
    /// Selection parameters.
    pub selection: Austin,
    /// Klimpel-Austin parameters (ignored with a fixed matrix; the default breakage start when
    /// `None`).
    pub breakage: Option<KlimpelAustin>,
}

/// Options of [`fit_austin_batch`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AustinFitOptions {
    /// Parameters held at given values.
    pub fixed: FixedParams,
    /// A starting point tried first (held parameters keep their held values).
    pub initial: Option<InitialGuess>,
    /// Run the grid of starts of the module documentation (default `true`); with `false` only
    /// `initial` is used (it must then be given).
    pub multistart: bool,
}

impl Default for AustinFitOptions {
    fn default() -> Self {
        Self { fixed: FixedParams::default(), initial: None, multistart: true }
    }
}

/// Result of [`fit_austin_batch`]. Held parameters are reported with `std_error: None`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AustinBatchFit {
    /// `S1` (1/s), the rate at 1 mm without the nipping correction.
    pub s1_per_s: ParamEstimate,
    /// Exponent `a`.
    pub a: ParamEstimate,
    /// `mu` (m).
    pub mu_m: ParamEstimate,
    /// `Lambda`.
    pub lambda: ParamEstimate,
    /// Klimpel-Austin `phi` (at 1 mm when `delta != 0`); `None` with a fixed matrix.
    pub phi: Option<ParamEstimate>,
    /// Klimpel-Austin `gamma`; `None` with a fixed matrix.
    pub gamma: Option<ParamEstimate>,
    /// Klimpel-Austin `beta`; `None` with a fixed matrix.
    pub beta: Option<ParamEstimate>,
    /// Klimpel-Austin `delta`; `None` with a fixed matrix.
    pub delta: Option<ParamEstimate>,
    /// The fitted selection function.
    pub selection: Austin,
    /// The fitted breakage parameters (`None` with a fixed matrix).
    pub breakage: Option<KlimpelAustin>,
    /// Names of the free parameters, in the order of `covariance` and `correlation`
    /// (`"S1"`, `"a"`, `"mu"`, `"Lambda"`, `"phi"`, `"gamma"`, `"beta"`, `"delta"`).
    pub free_parameters: Vec<String>,
    /// Covariance of the free physical parameters (SI units), when available.
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Correlation matrix of the free parameters, when available.
    pub correlation: Option<Vec<Vec<f64>>>,
    /// `R^2` of the cumulative passing fractions.
    pub r2: f64,
    /// Root-mean-square residual of the cumulative passing fractions.
    pub rmse: f64,
    /// Number of residuals, `(n - 1) x (number of times)`.
    pub n_residuals: usize,
    /// Number of full fits run (starting points fitted with every free parameter).
    pub starts: usize,
    /// Number of grid points screened (sum of squares evaluated, no fit) to choose the full-fit
    /// starts; 0 without screening (fixed matrix, or no multistart).
    pub screening_starts: usize,
    /// Number of full fits the optimiser reported converged (not counting those stopped by
    /// the evaluation budget).
    pub converged_starts: usize,
    /// Number of starts that reached the best sum of squares (within 0.1 %, or 1e-14 per
    /// residual): a measure of how well determined the minimum is.
    pub starts_at_best: usize,
    /// The fitted product retained fractions at the data times, `[time][class]`.
    pub fitted_products: Vec<Vec<f64>>,
}

/// Starting values of `a`.
const A_GRID: [f64; 3] = [0.5, 1.0, 1.5];
/// Starting values of `Lambda`.
const LAMBDA_GRID: [f64; 3] = [1.5, 2.5, 4.0];
/// Starting values of `mu`, in units of the representative size of the coarsest feed class.
const MU_GRID: [f64; 3] = [0.25, 0.6, 2.0];
/// Screening fits kept per breakage start for the full fit.
const SCREEN_KEEP: usize = 3;

/// Largest `S_i t` the model accepts during a fit (beyond it a class is gone within a
/// millionth of the longest time, and the matrix exponential would overflow).
const MAX_RATE_TIME: f64 = 1e6;

/// Residual evaluations allowed per start and per (free parameter + 1); a well-posed fit
/// needs a fraction of this.
const EVALS_PER_PARAMETER: usize = 300;
/// Extra starting values of `delta` when it is fitted (0 is always tried).
const DELTA_STARTS: [f64; 2] = [-0.2, 0.2];
/// How many of the best starts that ran out of evaluations are continued.
const CONTINUED_STARTS: usize = 2;
/// Budget of a continued start, in units of the first budget.
const CONTINUATION_FACTOR: usize = 4;

const NAMES: [&str; 8] = ["S1", "a", "mu", "Lambda", "phi", "gamma", "beta", "delta"];
const S1: usize = 0;
const A: usize = 1;
const MU: usize = 2;
const LAM: usize = 3;
const PHI: usize = 4;
const GAM: usize = 5;
const BET: usize = 6;
const DEL: usize = 7;

/// A value in `(lo, hi)` (either end may be infinite) from an unconstrained `u`.
fn from_interval(lo: f64, hi: f64, u: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => lo + (hi - lo) * logistic(u),
        (true, false) => lo + exp_pos(u),
        (false, true) => hi - exp_pos(u),
        (false, false) => u,
    }
}

/// Inverse of [`from_interval`] (values at or beyond an end are pulled just inside).
fn to_interval(lo: f64, hi: f64, x: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => logit((x - lo) / (hi - lo)),
        (true, false) => ln_pos(x - lo),
        (false, true) => ln_pos(hi - x),
        (false, false) => x,
    }
}

/// The map between internal (unconstrained) and physical parameters, with the held values.
struct Param {
    /// Physical parameters in the model: 4 (fixed matrix) or 8.
    np: usize,
    free: [bool; 8],
    held: [f64; 8],
    /// `ln(d / 1 mm)` of the coarsest and finest breaking classes.
    ln_d_top: f64,
    ln_d_bot: f64,
    /// `ln(d_j / 1 mm)` of every breaking class.
    ln_d: Vec<f64>,
}

impl Param {
    fn n_free(&self) -> usize {
        self.free[..self.np].iter().filter(|&&f| f).count()
    }

    fn free_indices(&self) -> Vec<usize> {
        (0..self.np).filter(|&k| self.free[k]).collect()
    }

    /// Largest `phi` with every `phi (d_j)^-delta <= 1`.
    fn phi_max(&self, delta: f64) -> f64 {
        self.ln_d.iter().map(|&l| (delta * l).exp()).fold(f64::INFINITY, f64::min)
    }

    /// Admissible interval of `delta` for a held `phi`: `delta ln d_j >= ln phi` for every class.
    fn delta_interval(&self, phi: f64) -> (f64, f64) {
        let lp = phi.ln();
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for &l in &self.ln_d {
            if l > 0.0 {
                lo = lo.max(lp / l);
            } else if l < 0.0 {
                hi = hi.min(lp / l);
            }
        }
        (lo, hi)
    }

    fn to_phys(&self, u: &[f64]) -> [f64; 8] {
        let mut t = self.held;
        let mut it = u.iter().copied();
        let mut next = |k: usize| if self.free[k] { it.next() } else { None };
        if let Some(v) = next(S1) {
            t[S1] = exp_pos(v);
        }
        if let Some(v) = next(A) {
            t[A] = v;
        }
        if let Some(v) = next(MU) {
            t[MU] = exp_pos(v);
        }
        if let Some(v) = next(LAM) {
            t[LAM] = exp_pos(v);
        }
        if self.np == 4 {
            return t;
        }
        let (up, ud) = (next(PHI), next(DEL));
        match (up, ud) {
            (Some(a), Some(b)) => {
                let (p_top, p_bot) = (logistic(a), logistic(b));
                let delta = (p_bot.ln() - p_top.ln()) / (self.ln_d_top - self.ln_d_bot);
                t[DEL] = delta;
                t[PHI] = p_top * (delta * self.ln_d_top).exp();
            }
            (Some(a), None) => t[PHI] = self.phi_max(t[DEL]) * logistic(a),
            (None, Some(b)) => {
                let (lo, hi) = self.delta_interval(t[PHI]);
                t[DEL] = from_interval(lo, hi, b);
            }
            (None, None) => {}
        }
        let (ug, ub) = (next(GAM), next(BET));
        match (ug, ub) {
            (Some(g), Some(b)) => {
                t[GAM] = exp_pos(g);
                t[BET] = t[GAM] + exp_pos(b);
            }
            (Some(g), None) => t[GAM] = t[BET] * logistic(g),
            (None, Some(b)) => t[BET] = t[GAM] + exp_pos(b),
            (None, None) => {}
        }
        t
    }

    fn to_internal(&self, t: &[f64; 8]) -> Vec<f64> {
        let mut u = Vec::with_capacity(8);
        let f = &self.free;
        if f[S1] {
            u.push(ln_pos(t[S1]));
        }
        if f[A] {
            u.push(t[A]);
        }
        if f[MU] {
            u.push(ln_pos(t[MU]));
        }
        if f[LAM] {
            u.push(ln_pos(t[LAM]));
        }
        if self.np == 4 {
            return u;
        }
        match (f[PHI], f[DEL]) {
            (true, true) => {
                u.push(logit(t[PHI] * (-t[DEL] * self.ln_d_top).exp()));
                u.push(logit(t[PHI] * (-t[DEL] * self.ln_d_bot).exp()));
            }
            (true, false) => u.push(logit(t[PHI] / self.phi_max(t[DEL]))),
            (false, true) => {
                let (lo, hi) = self.delta_interval(t[PHI]);
                u.push(to_interval(lo, hi, t[DEL]));
            }
            (false, false) => {}
        }
        match (f[GAM], f[BET]) {
            (true, true) => {
                u.push(ln_pos(t[GAM]));
                u.push(ln_pos(t[BET] - t[GAM]));
            }
            (true, false) => u.push(logit(t[GAM] / t[BET])),
            (false, true) => u.push(ln_pos(t[BET] - t[GAM])),
            (false, false) => {}
        }
        u
    }
}

/// The batch model for one parameter vector and the data it is compared with.
struct Model<'a> {
    data: &'a BatchData,
    /// The fixed matrix in no-self-appearance form, or `None` for Klimpel-Austin.
    fixed: Option<NormalisedBreakage>,
    /// Observed cumulative passing fractions, flattened `[time][sieve 2..n]`.
    obs: Vec<f64>,
}

impl Model<'_> {
    fn selection(t: &[f64; 8]) -> Austin {
        Austin { s1_per_s: t[S1], a: t[A], mu_m: t[MU], lambda: t[LAM] }
    }

    fn breakage(t: &[f64; 8]) -> KlimpelAustin {
        KlimpelAustin { phi: t[PHI], gamma: t[GAM], beta: t[BET], delta: t[DEL] }
    }

    fn products(&self, t: &[f64; 8]) -> Result<Vec<Vec<f64>>> {
        let sieves = &self.data.sieves;
        let rates = Selection::Austin(Self::selection(t)).rates(sieves);
        // Rates far beyond anything measurable (the optimiser wandering off) are rejected: the
        // matrix exponential would otherwise meet overflowing powers of the generator.
        let t_max = self.data.times_s.last().copied().unwrap_or(0.0);
        let s_max = rates.iter().copied().fold(0.0, f64::max);
        if s_max * t_max > MAX_RATE_TIME {
            return Err(CoreError::OutOfRange {
                what: "largest rate x longest time".into(),
                value: s_max * t_max,
                min: 0.0,
                max: MAX_RATE_TIME,
            }
            .into());
        }
        let model = match &self.fixed {
            Some(nb) => {
                let r = rates.iter().zip(&nb.rate_factor).map(|(s, f)| s * f).collect();
                BatchGrinding::new(r, nb.b.clone())?
            }
            None => {
                let m = BreakageMatrix::klimpel_austin(sieves.clone(), Self::breakage(t))?;
                BatchGrinding::from_breakage(&rates, &m)?
            }
        };
        Ok(model.solve(&self.data.feed)?.at_times_unchecked(&self.data.times_s))
    }

    fn residuals(&self, t: &[f64; 8]) -> Vec<f64> {
        match self.products(t) {
            Ok(p) => {
                let mut r = Vec::with_capacity(self.obs.len());
                for w in &p {
                    r.extend(passing_below_top(w));
                }
                for (v, o) in r.iter_mut().zip(&self.obs) {
                    *v -= o;
                }
                r
            }
            Err(_) => vec![f64::NAN; self.obs.len()],
        }
    }
}

/// [`least_squares`] with a budget of residual evaluations (Jacobian columns included). The
/// best point evaluated is tracked; once the budget is spent the residual function keeps
/// returning the best residuals, so the optimiser sees a flat function and stops, and the
/// tracked best is returned, marked not converged. An ill-posed problem (the optimiser walking
/// off along a valley towards extreme parameters) thus costs a bounded time.
fn budgeted_least_squares(start: &[f64], f: &ResidualFn<'_>, budget: usize) -> Result<LsqSolution> {
    let count = Cell::new(0usize);
    // (sum of squares, point, residuals) of the best point evaluated.
    type Best = Option<(f64, Vec<f64>, Vec<f64>)>;
    let best: RefCell<Best> = RefCell::new(None);
    let g = |u: &[f64]| -> Vec<f64> {
        count.set(count.get() + 1);
        if count.get() > budget
            && let Some((_, _, r)) = best.borrow().as_ref()
        {
            return r.clone();
        }
        let r = f(u);
        let ssr: f64 = r.iter().map(|v| v * v).sum();
        if ssr.is_finite() && best.borrow().as_ref().is_none_or(|b| ssr < b.0) {
            *best.borrow_mut() = Some((ssr, u.to_vec(), r.clone()));
        }
        r
    };
    let out = least_squares(start, &g, None);
    let over = count.get() > budget;
    match (out, best.into_inner()) {
        (Ok(sol), _) if !over => Ok(sol),
        (_, Some((ssr, x, _))) => Ok(LsqSolution { x, ssr, converged: false }),
        (Err(e), None) => Err(e.into()),
        (Ok(sol), None) => Ok(LsqSolution { converged: false, ..sol }),
    }
}

/// Austin's shape `(d / 1 mm)^a / (1 + (d / mu)^Lambda)` (the rate for `S1 = 1`).
fn austin_shape(d: f64, a: f64, mu: f64, lambda: f64) -> f64 {
    (d / MM).powf(a) / (1.0 + (d / mu).powf(lambda))
}

/// The M-19 rate of the coarsest class holding feed, from the batch data (with a fallback
/// on the first product when the disappearance plot has no usable point).
fn top_class_rate(data: &BatchData) -> f64 {
    let c = data.top_feed_class();
    let mut t = vec![0.0];
    t.extend(&data.times_s);
    let mut w = vec![data.feed[c]];
    w.extend(data.products.iter().map(|p| p[c]));
    match first_order_rate(&t, &w) {
        Ok(f) if f.rate_per_s > 0.0 => f.rate_per_s,
        _ => {
            let ratio = (w[1] / w[0]).clamp(1e-3, 0.999);
            -ratio.ln() / t[1]
        }
    }
}

/// A Klimpel-Austin start from the BII method of Austin and Luckie applied to the coarsest
/// class `c` holding feed: `B_ic = ln[R_i(0) / R_i(t)] / ln[R_(c+1)(0) / R_(c+1)(t)]` with
/// `R_i` the fraction retained above sieve `x_i`, at the first time where between 10 % and
/// 95 % of that class is left (else the time closest to half), then fitted with M-7
/// ([`comminute_breakage::fit::klimpel_austin::fit_klimpel_austin`]). `None` when there are too
/// few sieves or the fit fails.
fn bii_start(data: &BatchData, c: usize) -> Option<KlimpelAustin> {
    let n = data.n_classes();
    if n < c + 5 || data.feed[c] <= 0.0 {
        return None;
    }
    let left: Vec<f64> = data.products.iter().map(|p| p[c] / data.feed[c]).collect();
    let k = left.iter().position(|&v| v > M19_MIN_REMAINING && v < 0.95).or_else(|| {
        (0..left.len())
            .filter(|&k| left[k] > 0.0 && left[k] < 1.0)
            .min_by(|&a, &b| (left[a].ln() - 0.5f64.ln()).abs().total_cmp(&(left[b].ln() - 0.5f64.ln()).abs()))
    })?;
    let den = -left[k].ln();
    let retained_above = |w: &[f64], i: usize| w[..i].iter().sum::<f64>();
    let (mut r, mut b) = (Vec::new(), Vec::new());
    let x_low = data.sieves.upper(c + 1);
    for i in c + 2..n {
        let v = (retained_above(&data.feed, i) / retained_above(&data.products[k], i)).ln() / den;
        if v.is_finite() {
            r.push(data.sieves.upper(i) / x_low);
            b.push(v.clamp(0.0, 1.0));
        }
    }
    let f = comminute_breakage::fit::klimpel_austin::fit_klimpel_austin(&r, &b).ok()?;
    let (phi, gamma) = (f.phi.value, f.gamma.value);
    let beta = if f.phi_at_bound { gamma + 2.5 } else { f.beta.value.min(gamma + 10.0) };
    Some(KlimpelAustin { phi: phi.min(0.95), gamma, beta, delta: 0.0 })
}

fn check_held(
    what: &str,
    v: Option<f64>,
    check: impl Fn(&str, f64) -> std::result::Result<f64, CoreError>,
) -> Result<()> {
    if let Some(x) = v {
        check(&format!("held {what}"), x)?;
    }
    Ok(())
}

/// Fits Austin's selection function M-18, and with [`BreakageSpec::KlimpelAustin`] the
/// Klimpel-Austin breakage function M-7, to batch-grinding size distributions (see the module
/// documentation for the model, the residuals, the parametrisation and the starts).
///
/// Needs at least 3 classes and more residuals than free parameters. Fails when the data are
/// invalid, a held value is inadmissible, or every start fails.
pub fn fit_austin_batch(data: &BatchData, breakage: &BreakageSpec, opts: &AustinFitOptions) -> Result<AustinBatchFit> {
    data.validate()?;
    let sieves = &data.sieves;
    let n = sieves.n_classes();
    if n < 3 {
        return Err(CoreError::InsufficientData(format!(
            "the batch fit needs at least 3 size classes (sink included), got {n}"
        ))
        .into());
    }
    if data.feed[..n - 1].iter().all(|&w| w == 0.0) {
        return Err(CoreError::InsufficientData(
            "the batch fit needs feed above the finest sieve (a feed all in the sink does not break)".into(),
        )
        .into());
    }
    let fx = &opts.fixed;
    check_held("S1", fx.s1_per_s, positive)?;
    check_held("a", fx.a, finite)?;
    check_held("mu", fx.mu_m, positive)?;
    check_held("Lambda", fx.lambda, positive)?;
    let (np, fixed, fit_delta) = match breakage {
        BreakageSpec::Fixed(m) => {
            if m.n() != n || m.sieves() != sieves {
                return Err(CoreError::InsufficientData(
                    "the fixed breakage matrix must be built on the sieve series of the data".into(),
                )
                .into());
            }
            if [fx.phi, fx.gamma, fx.beta, fx.delta].iter().any(Option::is_some) {
                return Err(CoreError::InsufficientData(
                    "held Klimpel-Austin parameters (phi, gamma, beta, delta) need BreakageSpec::KlimpelAustin".into(),
                )
                .into());
            }
            (4, Some(m.without_self_appearance()), false)
        }
        BreakageSpec::KlimpelAustin { fit_delta } => {
            check_held("phi", fx.phi, |w, v| in_range(w, v, f64::MIN_POSITIVE, f64::MAX))?;
            check_held("gamma", fx.gamma, positive)?;
            check_held("beta", fx.beta, positive)?;
            check_held("delta", fx.delta, finite)?;
            if let (Some(g), Some(b)) = (fx.gamma, fx.beta)
                && b <= g
            {
                return Err(CoreError::InsufficientData(format!(
                    "held beta ({b}) must exceed held gamma ({g}) (Klimpel-Austin, M-7)"
                ))
                .into());
            }
            (8, None, *fit_delta && fx.delta.is_none())
        }
    };
    let ln_d: Vec<f64> = (0..n - 1).map(|j| (sieves.representative_size(j) / MM).ln()).collect();
    let held_opt = [fx.s1_per_s, fx.a, fx.mu_m, fx.lambda, fx.phi, fx.gamma, fx.beta, fx.delta];
    let mut free = [false; 8];
    let mut held = [0.0; 8];
    for k in 0..np {
        free[k] = held_opt[k].is_none();
        held[k] = held_opt[k].unwrap_or(0.0);
    }
    if np == 8 {
        free[DEL] = fit_delta;
        held[DEL] = fx.delta.unwrap_or(0.0);
    }
    let par = Param { np, free, held, ln_d_top: ln_d[0], ln_d_bot: ln_d[n - 2], ln_d };
    if np == 8 && fit_delta && n < 4 {
        return Err(CoreError::InsufficientData(
            "fitting delta needs at least 2 breaking classes of different sizes (4 classes with the sink)".into(),
        )
        .into());
    }
    if np == 8 && !free[PHI] && free[DEL] {
        let (lo, hi) = par.delta_interval(held[PHI]);
        if lo >= hi {
            return Err(CoreError::InsufficientData(format!(
                "no delta keeps every phi_j = {} (d_j / 1 mm)^-delta <= 1 on these sieves",
                held[PHI]
            ))
            .into());
        }
    }
    if np == 8 && !free[PHI] && !free[DEL] {
        // Both held: every phi_j must be admissible.
        let k = KlimpelAustin { phi: held[PHI], gamma: 1.0, beta: 2.0, delta: held[DEL] };
        BreakageMatrix::klimpel_austin(sieves.clone(), k)?;
    }
    let p = par.n_free();
    let mut obs = Vec::with_capacity((n - 1) * data.times_s.len());
    for w in &data.products {
        obs.extend(passing_below_top(w));
    }
    let m = obs.len();
    if p == 0 {
        return Err(CoreError::InsufficientData("every parameter is held: nothing to fit".into()).into());
    }
    if m <= p {
        return Err(CoreError::InsufficientData(format!(
            "the batch fit has {p} free parameters but only {m} residuals ((n - 1) x times)"
        ))
        .into());
    }
    let model = Model { data, fixed, obs };

    // Starting points (physical), each mapped to internal variables.
    let c = data.top_feed_class().min(n - 2);
    let d_c = sieves.representative_size(c);
    let k_c = top_class_rate(data);
    let factor = match &model.fixed {
        Some(nb) if nb.rate_factor[c] > 0.0 => nb.rate_factor[c],
        _ => 1.0,
    };
    let breakage_start = |t: &mut [f64; 8], ka: Option<KlimpelAustin>| {
        if np == 4 {
            return;
        }
        let ka = ka.unwrap_or(KlimpelAustin { phi: f64::NAN, gamma: 1.0, beta: 3.5, delta: 0.0 });
        if free[DEL] {
            t[DEL] = ka.delta;
        }
        if free[GAM] {
            t[GAM] = if free[BET] { ka.gamma } else { ka.gamma.min(0.5 * t[BET]) };
        }
        if free[BET] {
            t[BET] = ka.beta.max(t[GAM] + 0.5);
        }
        if free[PHI] {
            let pm = par.phi_max(t[DEL]);
            t[PHI] = if ka.phi.is_finite() { ka.phi.min(0.999 * pm) } else { 0.5 * pm.min(1.0) };
        }
        if !free[PHI] && free[DEL] {
            let (lo, hi) = par.delta_interval(t[PHI]);
            if !(t[DEL] > lo && t[DEL] < hi) {
                t[DEL] = match (lo.is_finite(), hi.is_finite()) {
                    (true, true) => 0.5 * (lo + hi),
                    (true, false) => lo + 0.5,
                    (false, true) => hi - 0.5,
                    (false, false) => 0.0,
                };
            }
        }
    };
    // Breakage starts: the default, and the BII estimate when it is plausible.
    let mut ka_starts: Vec<Option<KlimpelAustin>> = vec![None];
    if np == 8 && (free[PHI] || free[GAM] || free[BET]) {
        ka_starts.extend(bii_start(data, c).map(Some));
    }
    if np == 8 && free[DEL] {
        // delta is weakly determined: start it on both sides of 0 too.
        for delta in DELTA_STARTS {
            ka_starts.push(Some(KlimpelAustin { phi: f64::NAN, gamma: 1.0, beta: 3.5, delta }));
        }
    }
    let mut full: Vec<[f64; 8]> = Vec::new();
    if let Some(g) = &opts.initial {
        let mut t = held;
        let s = [g.selection.s1_per_s, g.selection.a, g.selection.mu_m, g.selection.lambda];
        for k in 0..4 {
            if free[k] {
                t[k] = s[k];
            }
        }
        Austin::new(t[S1], t[A], t[MU], t[LAM])?;
        breakage_start(&mut t, g.breakage);
        full.push(t);
    }
    let mut screening_starts = 0;
    let mut last_err: Option<PbmError> = None;
    if opts.multistart {
        let grid = |k: usize, vals: &[f64]| if free[k] { vals.to_vec() } else { vec![held[k]] };
        let mut sel_grid = Vec::new();
        for &a in &grid(A, &A_GRID) {
            for &lambda in &grid(LAM, &LAMBDA_GRID) {
                for &mu in &grid(MU, &MU_GRID.map(|f| f * d_c)) {
                    let mut t = held;
                    t[A] = a;
                    t[LAM] = lambda;
                    t[MU] = mu;
                    t[S1] = if free[S1] { k_c / factor / austin_shape(d_c, a, mu, lambda) } else { held[S1] };
                    sel_grid.push(t);
                }
            }
        }
        let screen = np == 8 && free[..4].iter().any(|&f| f) && sel_grid.len() > SCREEN_KEEP;
        for ka in &ka_starts {
            let mut tb = held;
            breakage_start(&mut tb, *ka);
            if !screen {
                for t in &sel_grid {
                    let mut t = *t;
                    t[PHI..].copy_from_slice(&tb[PHI..]);
                    full.push(t);
                }
                continue;
            }
            // Screening: the sum of squares at every grid point with this breakage start; the
            // best few go on to the full fit.
            let mut scored: Vec<(f64, [f64; 8])> = sel_grid
                .iter()
                .map(|t| {
                    let mut t = *t;
                    t[PHI..].copy_from_slice(&tb[PHI..]);
                    let ssr: f64 = model.residuals(&t).iter().map(|r| r * r).sum();
                    (if ssr.is_finite() { ssr } else { f64::INFINITY }, t)
                })
                .collect();
            screening_starts += scored.len();
            scored.sort_by(|a, b| a.0.total_cmp(&b.0));
            let kept: Vec<[f64; 8]> = scored.into_iter().take(SCREEN_KEEP).map(|(_, t)| t).collect();
            full.extend(kept);
        }
    }
    if full.is_empty() {
        return Err(last_err.unwrap_or_else(|| {
            CoreError::InsufficientData("no starting point: give AustinFitOptions::initial or enable multistart".into())
                .into()
        }));
    }

    let res_u = |u: &[f64]| -> Vec<f64> { model.residuals(&par.to_phys(u)) };
    let budget = EVALS_PER_PARAMETER * (p + 1);
    let mut sols = Vec::with_capacity(full.len());
    for t in &full {
        match budgeted_least_squares(&par.to_internal(t), &res_u, budget) {
            Ok(sol) => sols.push(sol),
            Err(e) => last_err = Some(e),
        }
    }
    // The best starts that ran out of evaluations go on, from their best point, with a larger
    // budget (slow valleys need many Levenberg-Marquardt steps; unpromising starts do not get
    // them).
    sols.sort_by(|a, b| a.ssr.total_cmp(&b.ssr));
    for sol in sols.iter_mut().take(CONTINUED_STARTS) {
        if !sol.converged
            && let Ok(more) = budgeted_least_squares(&sol.x, &res_u, CONTINUATION_FACTOR * budget)
            && more.ssr <= sol.ssr
        {
            *sol = more;
        }
    }
    let converged_starts = sols.iter().filter(|s| s.converged).count();
    let Some(best) = sols.iter().min_by(|a, b| a.ssr.total_cmp(&b.ssr)) else {
        return Err(last_err.unwrap_or_else(|| PbmError::NoConvergence("the batch fit failed from every start".into())));
    };
    let threshold = best.ssr * 1.001 + 1e-14 * m as f64;
    let starts_at_best = sols.iter().filter(|s| s.ssr <= threshold).count();
    let theta = par.to_phys(&best.x);
    let fitted_products = model.products(&theta)?;

    // Statistics in the free physical parameters.
    let idx = par.free_indices();
    let theta_free: Vec<f64> = idx.iter().map(|&k| theta[k]).collect();
    let res_phys = |tf: &[f64]| -> Vec<f64> {
        let mut t = theta;
        for (&k, &v) in idx.iter().zip(tf) {
            t[k] = v;
        }
        model.residuals(&t)
    };
    let stats = physical_stats(&theta_free, &vec![true; p], &res_phys);
    let mut se = [None; 8];
    for (c, &k) in idx.iter().enumerate() {
        se[k] = stats.std_errors[c];
    }
    let est = |k: usize| ParamEstimate { value: theta[k], std_error: se[k] };
    let ka = (np == 8).then(|| Model::breakage(&theta));
    Ok(AustinBatchFit {
        s1_per_s: est(S1),
        a: est(A),
        mu_m: est(MU),
        lambda: est(LAM),
        phi: ka.map(|_| est(PHI)),
        gamma: ka.map(|_| est(GAM)),
        beta: ka.map(|_| est(BET)),
        delta: ka.map(|_| est(DEL)),
        selection: Model::selection(&theta),
        breakage: ka,
        free_parameters: idx.iter().map(|&k| NAMES[k].to_string()).collect(),
        covariance: stats.covariance,
        correlation: stats.correlation,
        r2: r_squared(best.ssr, &model.obs),
        rmse: rmse(best.ssr, m),
        n_residuals: m,
        starts: full.len(),
        screening_starts,
        converged_starts,
        starts_at_best,
        fitted_products,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use comminute_core::sieve::RATIO_SQRT2;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use rand_xoshiro::Xoshiro256PlusPlus;

    const TIMES_MIN: [f64; 6] = [0.5, 1.0, 2.0, 4.0, 8.0, 16.0];

    fn sieves() -> SieveSeries {
        SieveSeries::geometric(4.75e-3, RATIO_SQRT2, 13).unwrap()
    }

    fn true_selection() -> Austin {
        Austin::new(0.5 / 60.0, 1.0, 3e-3, 2.5).unwrap()
    }

    fn true_ka() -> KlimpelAustin {
        KlimpelAustin { phi: 0.6, gamma: 1.0, beta: 4.0, delta: 0.0 }
    }

    fn monosize_feed() -> Vec<f64> {
        let mut f = vec![0.0; 13];
        f[0] = 1.0;
        f
    }

    fn spread_feed() -> Vec<f64> {
        let mut f = vec![0.0; 13];
        for (i, w) in [0.3, 0.25, 0.2, 0.15, 0.1].iter().enumerate() {
            f[i] = *w;
        }
        f
    }

    fn synthetic(feed: Vec<f64>, sel: &Austin, b: &BreakageMatrix) -> BatchData {
        let s = sieves();
        let times: Vec<f64> = TIMES_MIN.iter().map(|t| t * 60.0).collect();
        let p = predict_batch(&s, &feed, &times, sel, b).unwrap();
        BatchData::new(s, feed, times, p).unwrap()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn m19_exact_exponential_and_the_cut() {
        let k = 0.5 / 60.0;
        // 0.5 .. 16 min, then 40 min: ln(10) / k = 276 s, so the 10 % cut falls between
        // 4 min (13.5 % left) and 8 min (1.8 %).
        let t_min = [0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 40.0];
        let t: Vec<f64> = t_min.iter().map(|m| m * 60.0).collect();
        let w: Vec<f64> = t.iter().map(|t| 2.5 * (-k * t).exp()).collect();
        let f = first_order_rate(&t, &w).unwrap();
        assert!((f.rate_per_s - k).abs() < 1e-12 * k, "{f:?}");
        assert_eq!(f.points_used, 4);
        assert!(f.std_error.unwrap() < 1e-15);
        assert!((f.r2 - 1.0).abs() < 1e-12);
        // A later point that climbs back above 10 % is still dropped (the plot has ended).
        let mut w2 = w.clone();
        w2[6] = 0.5 * w[0];
        assert_eq!(first_order_rate(&t, &w2).unwrap().points_used, 4);
        // The 30 min cut: a slow class keeps everything up to 16 min, drops 40 min, even if
        // 40 min were badly off the line.
        let ks = 1e-5;
        let mut ws: Vec<f64> = t.iter().map(|t| (-ks * t).exp()).collect();
        ws[7] = 0.5;
        let f = first_order_rate(&t, &ws).unwrap();
        assert_eq!(f.points_used, 6);
        assert!((f.rate_per_s - ks).abs() < 1e-12 * ks);
        // Several classes at once.
        let fs = first_order_rates(&t, &[w, ws]).unwrap();
        assert_eq!(fs.len(), 2);
        assert!((fs[0].rate_per_s - k).abs() < 1e-12 * k && (fs[1].rate_per_s - ks).abs() < 1e-12 * ks);
    }

    #[test]
    fn m19_noisy_slope_through_the_origin() {
        // Hand check: y = ln(w/w0) at t = 1, 2, 3 = -0.1, -0.22, -0.29;
        // k = -sum(t y) / sum(t^2) = (0.1 + 0.44 + 0.87) / 14.
        let t = [0.0, 1.0, 2.0, 3.0];
        let w = [1.0, (-0.1f64).exp(), (-0.22f64).exp(), (-0.29f64).exp()];
        let f = first_order_rate(&t, &w).unwrap();
        let k = 1.41 / 14.0;
        assert!((f.rate_per_s - k).abs() < 1e-14);
        let ssr: f64 = [(1.0, -0.1), (2.0, -0.22), (3.0, -0.29)].iter().map(|&(t, y)| (y + k * t).powi(2)).sum();
        assert!((f.std_error.unwrap() - (ssr / 2.0 / 14.0).sqrt()).abs() < 1e-14);
        assert!((f.r2 - (1.0 - ssr / (0.01 + 0.0484 + 0.0841))).abs() < 1e-12);
    }

    #[test]
    fn m19_rejects_bad_data() {
        let t = [0.0, 60.0, 120.0];
        assert!(first_order_rate(&t, &[1.0, 0.5]).is_err());
        assert!(first_order_rate(&[0.0], &[1.0]).is_err());
        assert!(first_order_rate(&[10.0, 60.0, 120.0], &[1.0, 0.8, 0.6]).is_err());
        assert!(first_order_rate(&[0.0, 120.0, 60.0], &[1.0, 0.8, 0.6]).is_err());
        assert!(first_order_rate(&t, &[0.0, 0.8, 0.6]).is_err());
        assert!(first_order_rate(&t, &[1.0, -0.1, 0.6]).is_err());
        assert!(first_order_rate(&t, &[1.0, f64::NAN, 0.6]).is_err());
        // Nothing left above 10 % at the first time, or the first time past 30 min.
        assert!(first_order_rate(&t, &[1.0, 0.05, 0.01]).is_err());
        assert!(first_order_rate(&[0.0, 2000.0], &[1.0, 0.5]).is_err());
        let msg = first_order_rates(&t, &[vec![1.0, 0.8, 0.6], vec![1.0, 0.05, 0.01]]).unwrap_err().to_string();
        assert!(msg.contains("test 2"), "{msg}");
    }

    #[test]
    fn batch_data_validation() {
        let b = BreakageMatrix::klimpel_austin(sieves(), true_ka()).unwrap();
        let d = synthetic(monosize_feed(), &true_selection(), &b);
        let mut bad = d.clone();
        bad.feed[1] = 0.01;
        assert!(bad.validate().is_err());
        let mut bad = d.clone();
        bad.products[2].pop();
        assert!(bad.validate().is_err());
        let mut bad = d.clone();
        bad.times_s.pop();
        assert!(bad.validate().is_err());
        let mut bad = d.clone();
        bad.times_s.swap(1, 2);
        assert!(bad.validate().is_err());
        let mut bad = d.clone();
        bad.times_s[0] = 0.0;
        assert!(bad.validate().is_err());
        let mut bad = d.clone();
        bad.products[0][0] -= 1e-3;
        bad.products[0][12] += 1e-3 - 2e-3;
        assert!(bad.validate().is_err());
        let mut bad = d.clone();
        bad.products[1][3] = f64::NAN;
        assert!(
            fit_austin_batch(&bad, &BreakageSpec::KlimpelAustin { fit_delta: false }, &Default::default()).is_err()
        );
        // Held values must be admissible.
        let spec = BreakageSpec::KlimpelAustin { fit_delta: false };
        let opts = |fixed: FixedParams| AustinFitOptions { fixed, ..Default::default() };
        assert!(fit_austin_batch(&d, &spec, &opts(FixedParams { mu_m: Some(-1.0), ..Default::default() })).is_err());
        assert!(
            fit_austin_batch(&d, &spec, &opts(FixedParams { gamma: Some(2.0), beta: Some(1.5), ..Default::default() }))
                .is_err()
        );
        assert!(fit_austin_batch(&d, &spec, &opts(FixedParams { phi: Some(1.5), ..Default::default() })).is_err());
        let fixed_b = BreakageSpec::Fixed(b);
        assert!(fit_austin_batch(&d, &fixed_b, &opts(FixedParams { phi: Some(0.5), ..Default::default() })).is_err());
        let mut sink_only = d.clone();
        sink_only.feed = vec![0.0; 13];
        sink_only.feed[12] = 1.0;
        sink_only.products.iter_mut().for_each(|p| p.clone_from(&sink_only.feed));
        let msg = fit_austin_batch(&sink_only, &spec, &Default::default()).unwrap_err().to_string();
        assert!(msg.contains("sink"), "{msg}");
        let no_start = AustinFitOptions { multistart: false, ..Default::default() };
        assert!(fit_austin_batch(&d, &fixed_b, &no_start).is_err());
    }

    #[test]
    fn exact_data_recover_selection_and_breakage() {
        let b = BreakageMatrix::klimpel_austin(sieves(), true_ka()).unwrap();
        let sel = true_selection();
        let d = synthetic(monosize_feed(), &sel, &b);
        let t0 = std::time::Instant::now();
        let f = fit_austin_batch(&d, &BreakageSpec::KlimpelAustin { fit_delta: false }, &Default::default()).unwrap();
        eprintln!(
            "7-parameter exact fit: {:.3} s, {} starts, {} converged, {} at best, rmse {:e}",
            t0.elapsed().as_secs_f64(),
            f.starts,
            f.converged_starts,
            f.starts_at_best,
            f.rmse
        );
        let ka = true_ka();
        for (name, got, want) in [
            ("S1", f.s1_per_s.value, sel.s1_per_s),
            ("a", f.a.value, sel.a),
            ("mu", f.mu_m.value, sel.mu_m),
            ("Lambda", f.lambda.value, sel.lambda),
            ("phi", f.phi.unwrap().value, ka.phi),
            ("gamma", f.gamma.unwrap().value, ka.gamma),
            ("beta", f.beta.unwrap().value, ka.beta),
        ] {
            eprintln!("  {name}: {got:.9e} (true {want:e}, rel {:.1e})", rel(got, want));
            assert!(rel(got, want) < 1e-5, "{name}: {got} vs {want}");
        }
        assert_eq!(f.delta.unwrap(), ParamEstimate::exact(0.0));
        assert_eq!(f.free_parameters.len(), 7);
        assert!(f.r2 > 1.0 - 1e-12 && f.rmse < 1e-8, "{} {}", f.r2, f.rmse);
        assert_eq!(f.n_residuals, 12 * 6);
        assert_eq!((f.screening_starts, f.starts), (54, 6));
        assert!(f.converged_starts >= 1 && f.starts_at_best >= 1);
        let corr = f.correlation.as_ref().unwrap();
        assert_eq!(corr.len(), 7);
        for (i, row) in corr.iter().enumerate() {
            assert!((row[i] - 1.0).abs() < 1e-12);
        }
        for (k, p) in f.fitted_products.iter().enumerate() {
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            for (got, want) in p.iter().zip(&d.products[k]) {
                assert!((got - want).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn spread_feed_with_a_fixed_matrix() {
        // A matrix with self-retention (from a t-family): the fit works with S, not S'.
        let s = sieves();
        let fam = comminute_breakage::tfamily::KingFamily::new(1.0).unwrap();
        let b = BreakageMatrix::from_t_family(s.clone(), &fam, &[25.0; 13]).unwrap();
        let sel = Austin::new(0.8 / 60.0, 0.8, 2.5e-3, 3.0).unwrap();
        let d = synthetic(spread_feed(), &sel, &b);
        let f = fit_austin_batch(&d, &BreakageSpec::Fixed(b), &Default::default()).unwrap();
        for (got, want) in [
            (f.s1_per_s.value, sel.s1_per_s),
            (f.a.value, sel.a),
            (f.mu_m.value, sel.mu_m),
            (f.lambda.value, sel.lambda),
        ] {
            assert!(rel(got, want) < 1e-5, "{got} vs {want}: {f:?}");
        }
        assert!(f.phi.is_none() && f.breakage.is_none());
        assert_eq!(f.free_parameters, ["S1", "a", "mu", "Lambda"]);
    }

    #[test]
    fn noisy_data_within_a_few_standard_errors() {
        let b = BreakageMatrix::klimpel_austin(sieves(), true_ka()).unwrap();
        let sel = true_selection();
        let mut d = synthetic(monosize_feed(), &sel, &b);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
        let noise = Normal::new(0.0, 0.003).unwrap();
        for p in &mut d.products {
            for v in p.iter_mut() {
                *v = (*v + noise.sample(&mut rng)).max(0.0);
            }
            let s: f64 = p.iter().sum();
            p.iter_mut().for_each(|v| *v /= s);
        }
        d.validate().unwrap();
        let t0 = std::time::Instant::now();
        let f = fit_austin_batch(&d, &BreakageSpec::KlimpelAustin { fit_delta: false }, &Default::default()).unwrap();
        eprintln!("7-parameter noisy fit: {:.3} s", t0.elapsed().as_secs_f64());
        let ka = true_ka();
        for (name, e, want) in [
            ("S1", f.s1_per_s, sel.s1_per_s),
            ("a", f.a, sel.a),
            ("mu", f.mu_m, sel.mu_m),
            ("Lambda", f.lambda, sel.lambda),
            ("phi", f.phi.unwrap(), ka.phi),
            ("gamma", f.gamma.unwrap(), ka.gamma),
            ("beta", f.beta.unwrap(), ka.beta),
        ] {
            let se = e.std_error.unwrap();
            eprintln!("  {name}: {:.5e} +- {se:.2e} (true {want:e}, {:.2} se)", e.value, (e.value - want) / se);
            assert!((e.value - want).abs() < 4.0 * se, "{name}: {} +- {se} vs {want}", e.value);
        }
        assert!(f.r2 > 0.999, "{}", f.r2);
        eprintln!(
            "  r2 {:.6}, rmse {:.2e}, starts {} / converged {} / at best {}",
            f.r2, f.rmse, f.starts, f.converged_starts, f.starts_at_best
        );
    }

    #[test]
    fn held_parameters_stay_put() {
        let b = BreakageMatrix::klimpel_austin(sieves(), true_ka()).unwrap();
        let sel = true_selection();
        let d = synthetic(monosize_feed(), &sel, &b);
        let opts = AustinFitOptions {
            fixed: FixedParams { a: Some(1.0), beta: Some(4.0), ..Default::default() },
            ..Default::default()
        };
        let f = fit_austin_batch(&d, &BreakageSpec::KlimpelAustin { fit_delta: false }, &opts).unwrap();
        assert_eq!(f.a, ParamEstimate::exact(1.0));
        assert_eq!(f.beta.unwrap(), ParamEstimate::exact(4.0));
        assert_eq!((f.screening_starts, f.starts), (18, 6));
        assert_eq!(f.free_parameters, ["S1", "mu", "Lambda", "phi", "gamma"]);
        assert!(rel(f.s1_per_s.value, sel.s1_per_s) < 1e-5 && rel(f.gamma.unwrap().value, 1.0) < 1e-5, "{f:?}");
        assert_eq!(f.correlation.as_ref().unwrap().len(), 5);
    }

    #[test]
    fn size_dependent_phi_with_delta() {
        // delta fitted: 8 parameters (the largest fit) to 6 distributions. Timed, not asserted.
        let ka = KlimpelAustin { phi: 0.5, gamma: 0.9, beta: 3.5, delta: 0.15 };
        let b = BreakageMatrix::klimpel_austin(sieves(), ka).unwrap();
        let sel = true_selection();
        let d = synthetic(spread_feed(), &sel, &b);
        let t0 = std::time::Instant::now();
        let f = fit_austin_batch(&d, &BreakageSpec::KlimpelAustin { fit_delta: true }, &Default::default()).unwrap();
        eprintln!(
            "8-parameter exact fit (delta free): {:.3} s, {} starts, {} converged, {} at best",
            t0.elapsed().as_secs_f64(),
            f.starts,
            f.converged_starts,
            f.starts_at_best
        );
        for (name, got, want) in [
            ("S1", f.s1_per_s.value, sel.s1_per_s),
            ("a", f.a.value, sel.a),
            ("mu", f.mu_m.value, sel.mu_m),
            ("Lambda", f.lambda.value, sel.lambda),
            ("phi", f.phi.unwrap().value, ka.phi),
            ("gamma", f.gamma.unwrap().value, ka.gamma),
            ("beta", f.beta.unwrap().value, ka.beta),
            ("delta", f.delta.unwrap().value, ka.delta),
        ] {
            eprintln!("  {name}: {got:.9e} (true {want:e}, rel {:.1e})", rel(got, want));
            assert!(rel(got, want) < 1e-4, "{name}: {got} vs {want}");
        }
    }

    #[test]
    fn m19_on_the_top_class_of_a_batch_test_is_exact() {
        // The coarsest class receives nothing from above: its disappearance is exactly first
        // order at the M-6 rate S' (here with self-retention, S' = S (1 - b_11)).
        let s = sieves();
        let fam = comminute_breakage::tfamily::KingFamily::new(1.0).unwrap();
        let b = BreakageMatrix::from_t_family(s.clone(), &fam, &[25.0; 13]).unwrap();
        let sel = true_selection();
        let d = synthetic(spread_feed(), &sel, &b);
        let mut t = vec![0.0];
        t.extend(&d.times_s);
        let mut w = vec![d.feed[0]];
        w.extend(d.products.iter().map(|p| p[0]));
        let f = first_order_rate(&t, &w).unwrap();
        let want = sel.rate(s.representative_size(0)) * (1.0 - b.density(0, 0));
        assert!((f.rate_per_s - want).abs() < 1e-12 * want, "{} vs {want}", f.rate_per_s);
    }

    #[test]
    fn a_single_user_start() {
        let b = BreakageMatrix::klimpel_austin(sieves(), true_ka()).unwrap();
        let sel = true_selection();
        let d = synthetic(spread_feed(), &sel, &b);
        let start = Austin::new(1.3 * sel.s1_per_s, 0.8, 4e-3, 2.0).unwrap();
        let opts = AustinFitOptions {
            initial: Some(InitialGuess { selection: start, breakage: None }),
            multistart: false,
            ..Default::default()
        };
        let f = fit_austin_batch(&d, &BreakageSpec::KlimpelAustin { fit_delta: false }, &opts).unwrap();
        assert_eq!((f.screening_starts, f.starts), (0, 1));
        assert!(rel(f.mu_m.value, sel.mu_m) < 1e-5 && rel(f.beta.unwrap().value, 4.0) < 1e-5, "{f:?}");
    }

    #[test]
    fn the_evaluation_budget_stops_a_slow_valley() {
        // Rosenbrock from (-1.2, 1): Levenberg-Marquardt needs far more than 30 evaluations.
        let f = |u: &[f64]| vec![10.0 * (u[1] - u[0] * u[0]), 1.0 - u[0]];
        let start = [-1.2, 1.0];
        let ssr0: f64 = f(&start).iter().map(|v| v * v).sum();
        let sol = budgeted_least_squares(&start, &f, 30).unwrap();
        assert!(!sol.converged);
        let ssr: f64 = f(&sol.x).iter().map(|v| v * v).sum();
        assert!(ssr <= ssr0 && (ssr - sol.ssr).abs() <= 1e-12 * ssr.max(1e-300), "{ssr} vs {}", sol.ssr);
        // With room to finish it converges to (1, 1).
        let sol = budgeted_least_squares(&start, &f, 100_000).unwrap();
        assert!(sol.converged && (sol.x[0] - 1.0).abs() < 1e-6 && (sol.x[1] - 1.0).abs() < 1e-6, "{sol:?}");
    }

    /// Robustness survey (slow: ~5 s): 40 random exact cases with typical parameters
    /// (S1 0.1-2 /min, a 0.5-1.5, mu 0.5-8 mm, Lambda 1.5-5, phi 0.2-0.9, gamma 0.5-1.5,
    /// beta - gamma 1.5-4), monosize or spread feed, delta held at 0.
    #[test]
    #[ignore]
    fn random_exact_cases_are_recovered() {
        use rand::RngExt;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(99);
        let lu = |r: &mut Xoshiro256PlusPlus, lo: f64, hi: f64| (lo.ln() + (hi / lo).ln() * r.random::<f64>()).exp();
        let (mut failed, mut slowest) = (Vec::new(), 0.0f64);
        for case in 0..40 {
            let sel = Austin::new(
                lu(&mut rng, 0.1, 2.0) / 60.0,
                0.5 + rng.random::<f64>(),
                lu(&mut rng, 0.5e-3, 8e-3),
                1.5 + 3.5 * rng.random::<f64>(),
            )
            .unwrap();
            let gamma = 0.5 + rng.random::<f64>();
            let ka = KlimpelAustin {
                phi: 0.2 + 0.7 * rng.random::<f64>(),
                gamma,
                beta: gamma + 1.5 + 2.5 * rng.random::<f64>(),
                delta: 0.0,
            };
            let feed = if rng.random::<f64>() < 0.5 { monosize_feed() } else { spread_feed() };
            let d = synthetic(feed, &sel, &BreakageMatrix::klimpel_austin(sieves(), ka).unwrap());
            let t0 = std::time::Instant::now();
            let f =
                fit_austin_batch(&d, &BreakageSpec::KlimpelAustin { fit_delta: false }, &Default::default()).unwrap();
            slowest = slowest.max(t0.elapsed().as_secs_f64());
            let worst = [
                rel(f.s1_per_s.value, sel.s1_per_s),
                rel(f.a.value, sel.a),
                rel(f.mu_m.value, sel.mu_m),
                rel(f.lambda.value, sel.lambda),
                rel(f.phi.unwrap().value, ka.phi),
                rel(f.gamma.unwrap().value, ka.gamma),
                rel(f.beta.unwrap().value, ka.beta),
            ]
            .into_iter()
            .fold(0.0, f64::max);
            if worst > 1e-5 {
                failed.push((case, worst));
            }
        }
        eprintln!("random exact cases: {} failed {failed:?}, slowest fit {slowest:.3} s", failed.len());
        assert!(failed.is_empty(), "{failed:?}");
    }
}
