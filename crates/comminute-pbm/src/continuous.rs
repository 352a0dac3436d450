//! Steady-state continuous mills, MODELS.md M-20 .. M-24.
//!
//! * [`DischargeClassification`]: the grate's discharge classification function `C_i` of M-20.
//! * [`PerfectMixingMill`]: the JKMRC perfect-mixing mill of M-20, solved top-down for the mill
//!   contents (finite where a class cannot leave, `q_i = 0`), in the no-self-appearance form of
//!   M-6; [`steady_state_with_self_appearance`] is the exact form for an appearance matrix that
//!   keeps its diagonal (MODELS.md section 8, the self-appearance pitfall).
//! * [`LeungHoldUp`]: Leung's hold-up relation M-21, which fixes `q_max` by a root find.
//! * [`morrell_slurry_hold_up`] and [`grate_mean_radial_position`]: the Morrell-Morrison slurry
//!   hold-up of M-22.
//! * [`s20`] and [`jk_energy_levels`]: the JK energy levels of M-23.
//! * [`AustinGrateMill`]: Austin's AG/SAG model with internal grate classification, M-24.
//!
//! Units are SI (sizes m, times s, rates 1/s, masses kg, flows kg/s) except where an empirical
//! correlation was fitted in other units: the functions then take SI and convert internally
//! (M-21 and M-22 use hours, as documented on them).

use comminute_breakage::matrix::BreakageMatrix;
use comminute_core::error::{finite, in_range, positive};
use comminute_core::{CoreError, SieveSeries, SizeDistribution};
use serde::{Deserialize, Serialize};

use crate::batch::{BatchGrinding, COLUMN_SUM_TOLERANCE};
use crate::error::{PbmError, Result};

/// Standard gravity (m/s^2), used by the JK energy levels (M-23).
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// Seconds in an hour: the time unit of the empirical correlations M-21 and M-22.
pub const SECONDS_PER_HOUR: f64 = 3600.0;

/// Largest number of function evaluations of the 1-D root finds (Leung M-21, Austin M-24).
pub const MAX_ROOT_ITERATIONS: usize = 200;

/// How an iterative solution converged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Convergence {
    /// Function evaluations of the root find after the bracket was found (0: the starting point
    /// already satisfied the equation).
    pub iterations: usize,
    /// Absolute residual of the equation solved, at the solution returned.
    pub residual: f64,
}

// ------------------------------------------------------------------------------------------------
// Discharge classification (M-20)
// ------------------------------------------------------------------------------------------------

/// The discharge classification function `C(x)` of a mill (M-20): the probability that a
/// particle of size `x` that reaches the discharge end leaves the mill.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum DischargeClassification {
    /// No classification, `C = 1` for every size: an overflow mill (or a grate too coarse to
    /// retain anything).
    None,
    /// A grate, JK form: `C = 1` for `x <= x_m`, `C = 0` for `x >= x_g` and, between them,
    /// `C(x) = 1 - ln(x / x_m) / ln(x_g / x_m)`, linear in `ln x` (continuous at both ends).
    Grate {
        /// The fine size `x_m` (m) below which everything leaves with the water.
        fine_size_m: f64,
        /// The grate size `x_g` (m), the effective aperture: nothing coarser leaves.
        grate_size_m: f64,
    },
}

impl DischargeClassification {
    /// A validated grate classification, `0 < x_m < x_g` (M-20).
    pub fn grate(fine_size_m: f64, grate_size_m: f64) -> Result<Self> {
        positive("fine size x_m", fine_size_m)?;
        positive("grate size x_g", grate_size_m)?;
        if fine_size_m >= grate_size_m {
            return Err(CoreError::OutOfRange {
                what: "fine size x_m (must be below the grate size x_g)".into(),
                value: fine_size_m,
                min: 0.0,
                max: grate_size_m,
            }
            .into());
        }
        Ok(Self::Grate { fine_size_m, grate_size_m })
    }

    /// `C(x)` at size `size_m` (m), in `[0, 1]` (M-20).
    pub fn value(&self, size_m: f64) -> f64 {
        match *self {
            Self::None => 1.0,
            Self::Grate { fine_size_m, grate_size_m } => {
                if size_m <= fine_size_m {
                    1.0
                } else if size_m >= grate_size_m {
                    0.0
                } else {
                    (1.0 - (size_m / fine_size_m).ln() / (grate_size_m / fine_size_m).ln()).clamp(0.0, 1.0)
                }
            }
        }
    }

    /// `C_i` for every class of `sieves`, evaluated at the class representative sizes (M-20).
    pub fn coefficients(&self, sieves: &SieveSeries) -> Vec<f64> {
        sieves.representative_sizes().iter().map(|&d| self.value(d)).collect()
    }
}

// ------------------------------------------------------------------------------------------------
// Perfect mixing mill (M-20)
// ------------------------------------------------------------------------------------------------

/// The JKMRC perfect-mixing mill at steady state, M-20:
/// `0 = f_i - p_i + sum_{j<i} a_ij r_j s_j - r_i s_i`, `p_i = q_i s_i`, `q_i = q_max C_i`.
///
/// Breakage rates `r_i` (1/s) and the appearance matrix `a[i][j]` are in the no-self-appearance
/// form of M-6 (zero on and above the diagonal, columns summing to 1 for classes that break);
/// use [`PerfectMixingMill::with_self_appearance`] or [`PerfectMixingMill::from_breakage`] for
/// a matrix with a diagonal.
#[derive(Debug, Clone, PartialEq)]
pub struct PerfectMixingMill {
    kinetics: BatchGrinding,
    classification: Vec<f64>,
}

/// The steady state of a [`PerfectMixingMill`] (M-20).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SteadyState {
    /// Mill contents `s_i` (kg) per class.
    pub contents_kg: Vec<f64>,
    /// Product (discharge) `p_i = q_i s_i` (kg/s) per class.
    pub product_kg_s: Vec<f64>,
    /// Discharge rates `q_i = q_max C_i` (1/s) used.
    pub discharge_rates_per_s: Vec<f64>,
    /// Hold-up `W = sum_i s_i` (kg).
    pub hold_up_kg: f64,
    /// Mean residence time `tau = W / F` (s), `F = sum_i f_i`.
    pub residence_time_s: f64,
    /// Mass balance closure `|sum f - sum p| / sum f`.
    pub mass_balance_error: f64,
}

impl PerfectMixingMill {
    /// From breakage rates `r_i` (1/s, >= 0), a no-self-appearance appearance matrix `a[i][j]`
    /// (validated as [`BatchGrinding::new`] does) and the classification `C_i` (each in
    /// `[0, 1]`, one per class), M-20.
    pub fn new(rates_per_s: Vec<f64>, appearance: Vec<Vec<f64>>, classification: Vec<f64>) -> Result<Self> {
        Self::from_kinetics(BatchGrinding::new(rates_per_s, appearance)?, classification)
    }

    /// From validated first-order kinetics (`S'_j` and `b'_ij` of a [`BatchGrinding`]) and the
    /// classification `C_i`.
    pub fn from_kinetics(kinetics: BatchGrinding, classification: Vec<f64>) -> Result<Self> {
        let n = kinetics.n();
        check_len("classification C (one per class)", n, classification.len())?;
        for (i, &c) in classification.iter().enumerate() {
            in_range(&format!("classification C of class {}", i + 1), c, 0.0, 1.0)?;
        }
        Ok(Self { kinetics, classification })
    }

    /// From rates `r_j` that go with an appearance matrix that keeps its diagonal (`a_jj`, the
    /// fraction of the broken mass that stays in its class, MODELS.md section 8): converted to
    /// the M-6 form `a'_ij = a_ij / (1 - a_jj)`, `r'_j = r_j (1 - a_jj)` (a class with
    /// `a_jj = 1` does not break). The steady state is the same as the exact form
    /// [`steady_state_with_self_appearance`] (tested).
    pub fn with_self_appearance(
        rates_per_s: &[f64],
        appearance: &[Vec<f64>],
        classification: Vec<f64>,
    ) -> Result<Self> {
        validate_full_appearance(rates_per_s, appearance)?;
        let n = rates_per_s.len();
        let mut rates = vec![0.0; n];
        let mut a = vec![vec![0.0; n]; n];
        for j in 0..n {
            let leave = 1.0 - appearance[j][j];
            if leave > 0.0 {
                rates[j] = rates_per_s[j] * leave;
                for i in j + 1..n {
                    a[i][j] = appearance[i][j] / leave;
                }
            }
        }
        Self::new(rates, a, classification)
    }

    /// From rates `S_j` measured with self-retention and a [`BreakageMatrix`] (M-6 conversion,
    /// as [`BatchGrinding::from_breakage`]).
    pub fn from_breakage(rates_per_s: &[f64], matrix: &BreakageMatrix, classification: Vec<f64>) -> Result<Self> {
        Self::from_kinetics(BatchGrinding::from_breakage(rates_per_s, matrix)?, classification)
    }

    /// Number of classes.
    pub fn n(&self) -> usize {
        self.kinetics.n()
    }

    /// The breakage rates `r_i` (1/s, no-self-appearance form).
    pub fn rates(&self) -> &[f64] {
        self.kinetics.rates()
    }

    /// The appearance matrix `a[i][j]` (no self-appearance).
    pub fn appearance(&self) -> &[Vec<f64>] {
        self.kinetics.breakage()
    }

    /// The classification `C_i`.
    pub fn classification(&self) -> &[f64] {
        &self.classification
    }

    /// The kinetics as a [`BatchGrinding`] (rates and appearance matrix).
    pub fn kinetics(&self) -> &BatchGrinding {
        &self.kinetics
    }

    /// Discharge rates `q_i = q_max C_i` (1/s).
    pub fn discharge_rates(&self, q_max_per_s: f64) -> Vec<f64> {
        self.classification.iter().map(|c| q_max_per_s * c).collect()
    }

    /// The steady state for feed `f_i` (kg/s per class; finite, >= 0, positive total) and
    /// maximum discharge rate `q_max` (1/s, > 0): top-down
    /// `s_i = (f_i + sum_{j<i} a_ij r_j s_j) / (q_i + r_i)`, then `p_i = q_i s_i` (M-20).
    ///
    /// A class with `q_i + r_i = 0` (it can neither leave nor break) and a positive inflow has
    /// no steady state — its content grows without bound — and gives
    /// [`PbmError::NoConvergence`]; with no inflow its content is zero.
    pub fn steady_state(&self, feed_kg_s: &[f64], q_max_per_s: f64) -> Result<SteadyState> {
        positive("maximum discharge rate q_max", q_max_per_s)?;
        let total = check_feed(feed_kg_s, self.n())?;
        let q = self.discharge_rates(q_max_per_s);
        let ones = vec![1.0; self.n()];
        let s = solve_top_down(feed_kg_s, self.rates(), self.appearance(), &ones, &q)?;
        assemble(total, feed_kg_s, s, q)
    }
}

/// The exact steady state of M-20 for an appearance matrix `a[i][j]` that keeps its diagonal
/// (`a_ii` = fraction of the broken mass of class `i` that stays in class `i`; columns sum to 1,
/// diagonal included, for classes with `r_i > 0`), with the rates `r_i` that go with it:
///
/// `s_i = (f_i + sum_{j<i} a_ij r_j s_j) / (q_i + r_i (1 - a_ii))`, `p_i = q_i s_i`,
///
/// i.e. in product form `p_i = [f_i + sum_{j<i} a_ij (r/q)_j p_j] / (1 + (r/q)_i (1 - a_ii))`
/// (MODELS.md section 8). A recursion that sums over `j <= i` while `p_i` (or `s_i`) is still
/// zero silently drops the `a_ii` term and loses mass; this form does not. Classification `C_i`
/// in `[0, 1]`, `q_max > 0` (1/s), feed in kg/s.
pub fn steady_state_with_self_appearance(
    feed_kg_s: &[f64],
    rates_per_s: &[f64],
    appearance: &[Vec<f64>],
    classification: &[f64],
    q_max_per_s: f64,
) -> Result<SteadyState> {
    validate_full_appearance(rates_per_s, appearance)?;
    let n = rates_per_s.len();
    check_len("classification C (one per class)", n, classification.len())?;
    for (i, &c) in classification.iter().enumerate() {
        in_range(&format!("classification C of class {}", i + 1), c, 0.0, 1.0)?;
    }
    positive("maximum discharge rate q_max", q_max_per_s)?;
    let total = check_feed(feed_kg_s, n)?;
    let q: Vec<f64> = classification.iter().map(|c| q_max_per_s * c).collect();
    let leave: Vec<f64> = (0..n).map(|i| 1.0 - appearance[i][i]).collect();
    let s = solve_top_down(feed_kg_s, rates_per_s, appearance, &leave, &q)?;
    assemble(total, feed_kg_s, s, q)
}

/// Mean residence time `tau = W / F` (s) from the hold-up `W` (kg) and the feed rate `F`
/// (kg/s), both positive (M-20, M-24).
pub fn residence_time_s(hold_up_kg: f64, feed_rate_kg_s: f64) -> Result<f64> {
    positive("hold-up W", hold_up_kg)?;
    positive("feed rate F", feed_rate_kg_s)?;
    Ok(hold_up_kg / feed_rate_kg_s)
}

/// `s_i = (f_i + sum_{j<i} a_ij r_j s_j) / (q_i + r_i k_i)`, `k_i` the fraction of the broken
/// mass that leaves class `i` (1 in the no-self-appearance form).
fn solve_top_down(f: &[f64], r: &[f64], a: &[Vec<f64>], leave: &[f64], q: &[f64]) -> Result<Vec<f64>> {
    let n = f.len();
    let mut s = vec![0.0; n];
    for i in 0..n {
        let inflow = f[i] + (0..i).map(|j| a[i][j] * r[j] * s[j]).sum::<f64>();
        let out = q[i] + r[i] * leave[i];
        if out > 0.0 {
            s[i] = inflow / out;
        } else if inflow > 0.0 {
            return Err(PbmError::NoConvergence(format!(
                "no steady state: class {} receives {inflow} kg/s but can neither leave (q = 0) nor break (r = 0), \
                 so its content grows without bound",
                i + 1
            )));
        }
    }
    Ok(s)
}

/// The steady state from the contents `s` and discharge rates `q`, checked: finite contents and
/// a product that carries the feed's mass ([`crate::error::check_mass_balance`]).
fn assemble(total_feed: f64, feed: &[f64], s: Vec<f64>, q: Vec<f64>) -> Result<SteadyState> {
    let p: Vec<f64> = s.iter().zip(&q).map(|(s, q)| s * q).collect();
    let w: f64 = s.iter().sum();
    let sum_p: f64 = p.iter().sum();
    let sum_f: f64 = feed.iter().sum();
    crate::error::check_mass_balance("steady-state mill contents", &s, w, w)?;
    crate::error::check_mass_balance("steady-state mill product", &p, sum_f, sum_f)?;
    Ok(SteadyState {
        contents_kg: s,
        product_kg_s: p,
        discharge_rates_per_s: q,
        hold_up_kg: w,
        residence_time_s: w / total_feed,
        mass_balance_error: (sum_f - sum_p).abs() / sum_f,
    })
}

fn check_len(what: &str, expected: usize, got: usize) -> Result<()> {
    if expected != got {
        return Err(CoreError::LengthMismatch { what: what.into(), expected, got }.into());
    }
    Ok(())
}

/// Feed finite, non-negative, one per class, positive total; returns the total.
fn check_feed(feed: &[f64], n: usize) -> Result<f64> {
    Ok(positive("total feed", crate::batch::check_feed(feed, n)?)?)
}

/// A full appearance matrix: `n x n`, lower triangular with its diagonal, entries in `[0, 1]`,
/// columns summing to 1 for classes with a positive rate; rates finite and `>= 0`.
fn validate_full_appearance(rates: &[f64], a: &[Vec<f64>]) -> Result<()> {
    let n = rates.len();
    if a.len() != n || a.iter().any(|r| r.len() != n) {
        return Err(
            CoreError::LengthMismatch { what: "appearance matrix (n x n)".into(), expected: n, got: a.len() }.into()
        );
    }
    for (j, &r) in rates.iter().enumerate() {
        in_range(&format!("breakage rate of class {}", j + 1), r, 0.0, f64::MAX)?;
        let mut sum = 0.0;
        for (i, row) in a.iter().enumerate() {
            let v = row[j];
            finite(&format!("a[{}][{}]", i + 1, j + 1), v)?;
            if i < j && v != 0.0 {
                return Err(CoreError::InsufficientData(format!(
                    "a[{}][{}] = {v}: the appearance matrix must be zero above the diagonal",
                    i + 1,
                    j + 1
                ))
                .into());
            }
            in_range(&format!("a[{}][{}]", i + 1, j + 1), v, 0.0, 1.0)?;
            sum += v;
        }
        if r > 0.0 && (sum - 1.0).abs() > COLUMN_SUM_TOLERANCE {
            return Err(CoreError::BadSum {
                what: format!("appearance matrix column {}", j + 1),
                sum,
                tolerance: COLUMN_SUM_TOLERANCE,
            }
            .into());
        }
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------------
// 1-D root finding
// ------------------------------------------------------------------------------------------------

/// A sign-changing bracket `[a, b]` with `f(a)`, `f(b)`.
struct Bracket {
    a: f64,
    fa: f64,
    b: f64,
    fb: f64,
}

/// Brent's method (inverse quadratic interpolation, secant and bisection) on a bracket; stops
/// when `|f| <= f_tol` or the bracket is narrower than `x_tol`. Returns `(x, f(x), evaluations)`.
fn brent<F: FnMut(f64) -> Result<f64>>(
    f: &mut F,
    br: Bracket,
    x_tol: f64,
    f_tol: f64,
    what: &str,
) -> Result<(f64, f64, usize)> {
    let Bracket { mut a, mut fa, mut b, mut fb } = br;
    if fa.abs() <= f_tol {
        return Ok((a, fa, 0));
    }
    if fb.abs() <= f_tol {
        return Ok((b, fb, 0));
    }
    let (mut c, mut fc) = (b, fb);
    let mut d = b - a;
    let mut e = d;
    for iter in 1..=MAX_ROOT_ITERATIONS {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * x_tol;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb.abs() <= f_tol {
            return Ok((b, fb, iter - 1));
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            let min1 = 3.0 * xm * q - (tol1 * q).abs();
            let min2 = (e * q).abs();
            if 2.0 * p < min1.min(min2) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = f(b)?;
        if !fb.is_finite() {
            return Err(PbmError::NoConvergence(format!("{what}: the residual became {fb} at {b}")));
        }
    }
    Err(PbmError::NoConvergence(format!(
        "{what}: no root to tolerance after {MAX_ROOT_ITERATIONS} iterations (last residual {fb})"
    )))
}

/// For a function decreasing in `x`: widens `[x0 - step, x0 + step]` by `step` at a time, within
/// `[lo_limit, hi_limit]`, until it brackets a root.
fn bracket_decreasing<F: FnMut(f64) -> Result<f64>>(
    f: &mut F,
    x0: f64,
    step: f64,
    (lo_limit, hi_limit): (f64, f64),
    what: &str,
) -> Result<Bracket> {
    let mut a = x0;
    let mut fa = f(a)?;
    let mut b = x0;
    let mut fb = fa;
    while fa < 0.0 {
        if a <= lo_limit {
            return Err(PbmError::NoConvergence(format!(
                "{what}: no root bracketed (residual {fa} still negative at the lower limit {lo_limit})"
            )));
        }
        b = a;
        fb = fa;
        a = (a - step).max(lo_limit);
        fa = f(a)?;
    }
    while fb > 0.0 {
        if b >= hi_limit {
            return Err(PbmError::NoConvergence(format!(
                "{what}: no root bracketed (residual {fb} still positive at the upper limit {hi_limit})"
            )));
        }
        a = b;
        fa = fb;
        b = (b + step).min(hi_limit);
        fb = f(b)?;
    }
    Ok(Bracket { a, fa, b, fb })
}

// ------------------------------------------------------------------------------------------------
// Leung hold-up (M-21)
// ------------------------------------------------------------------------------------------------

/// Leung's hold-up relation M-21: `V_sub / V_load = m1 (Q_v / V_active)^m2`.
///
/// *Sub-grate material* is the material in the mill finer than the grate size `x_g` (it could
/// pass the grate); `V_load` is the volume of the whole ore content. With one ore density both
/// volumes scale with mass, so the left side is the mass fraction of the contents finer than
/// `x_g` ([`subgrate_fraction`]). `Q_v` is the volumetric feed rate (m^3/s at the interface;
/// whether it includes water is the caller's choice, as in the source) and `V_active` the active
/// mill volume (m^3). The ratio `Q_v / V_active` is a rate, so `m1` carries a time unit: this
/// implementation reads it in 1/h (`time_unit_s = 3600`, the field's unit and the one under
/// which `m1 = 0.37` gives sub-grate fractions of 0.2-0.4 for AG/SAG mills; in 1/s they would be
/// about 0.02).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeungHoldUp {
    /// Coefficient `m1` (0.37).
    pub m1: f64,
    /// Exponent `m2` (0.37).
    pub m2: f64,
    /// The time unit (s) in which `Q_v / V_active` is evaluated (3600: per hour).
    pub time_unit_s: f64,
}

impl Default for LeungHoldUp {
    fn default() -> Self {
        Self { m1: 0.37, m2: 0.37, time_unit_s: SECONDS_PER_HOUR }
    }
}

/// The solution of [`LeungHoldUp::solve`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeungSolution {
    /// The maximum discharge rate `q_max` (1/s) that satisfies M-21.
    pub q_max_per_s: f64,
    /// The M-20 steady state at that `q_max`.
    pub steady_state: SteadyState,
    /// Sub-grate fraction of the contents at the solution.
    pub subgrate_fraction: f64,
    /// The right side `m1 (Q_v / V_active)^m2` of M-21.
    pub target_fraction: f64,
    /// Root-find report; `residual = |subgrate_fraction - target_fraction|`.
    pub convergence: Convergence,
}

impl LeungHoldUp {
    /// The right side of M-21, `m1 (Q_v / V_active)^m2`, with `Q_v` in m^3/s and `V_active` in
    /// m^3 (the ratio converted to 1/[`time_unit_s`](Self::time_unit_s)). Must be below 1.
    pub fn target_fraction(&self, feed_volume_rate_m3_s: f64, active_volume_m3: f64) -> Result<f64> {
        positive("m1", self.m1)?;
        finite("m2", self.m2)?;
        positive("time unit", self.time_unit_s)?;
        positive("feed volume rate", feed_volume_rate_m3_s)?;
        positive("active mill volume", active_volume_m3)?;
        let x = feed_volume_rate_m3_s * self.time_unit_s / active_volume_m3;
        let target = self.m1 * x.powf(self.m2);
        if target >= 1.0 {
            return Err(CoreError::OutOfRange {
                what: "Leung sub-grate fraction m1 (Q/V)^m2".into(),
                value: target,
                min: 0.0,
                max: 1.0,
            }
            .into());
        }
        Ok(target)
    }

    /// Finds the `q_max` at which the M-20 steady state of `mill` for `feed_kg_s` satisfies
    /// M-21 with grate size `grate_size_m` on `sieves`. The sub-grate fraction falls as `q_max`
    /// rises (fines leave faster), so a bracket is widened on `ln q_max` (from 1e-3 1/s by
    /// factors of e^2, within 1e-12 .. 1e6 1/s) and closed by Brent's method to
    /// `|residual| <= 1e-14` or a bracket of 1e-14 in `ln q_max`.
    pub fn solve(
        &self,
        mill: &PerfectMixingMill,
        feed_kg_s: &[f64],
        sieves: &SieveSeries,
        grate_size_m: f64,
        feed_volume_rate_m3_s: f64,
        active_volume_m3: f64,
    ) -> Result<LeungSolution> {
        check_len("sieve series (one class per mill class)", mill.n(), sieves.n_classes())?;
        let target = self.target_fraction(feed_volume_rate_m3_s, active_volume_m3)?;
        let split = subgrate_split(sieves, grate_size_m)?;
        check_feed(feed_kg_s, mill.n())?;
        let mut g = |ln_q: f64| -> Result<f64> {
            let ss = mill.steady_state(feed_kg_s, ln_q.exp())?;
            Ok(split_fraction(&ss.contents_kg, &split) - target)
        };
        let what = "Leung hold-up (M-21) root find on ln q_max";
        let br = bracket_decreasing(&mut g, 1e-3f64.ln(), 2.0, (1e-12f64.ln(), 1e6f64.ln()), what)?;
        let (ln_q, res, iterations) = brent(&mut g, br, 1e-14, 1e-14, what)?;
        let q = ln_q.exp();
        let ss = mill.steady_state(feed_kg_s, q)?;
        let frac = split_fraction(&ss.contents_kg, &split);
        Ok(LeungSolution {
            q_max_per_s: q,
            steady_state: ss,
            subgrate_fraction: frac,
            target_fraction: target,
            convergence: Convergence { iterations, residual: res.abs() },
        })
    }
}

/// The fraction of each class of `sieves` finer than `grate_size_m`: 1 for classes whose upper
/// sieve is at or below `x_g`, 0 for classes whose lower sieve is at or above it, and for the
/// class that straddles `x_g` the share `ln(x_g / lower) / ln(upper / lower)` (mass spread
/// uniformly in `ln x` inside the class). The grate size must not be below the finest sieve
/// (the sink's shape is unknown). Used by M-21.
pub fn subgrate_split(sieves: &SieveSeries, grate_size_m: f64) -> Result<Vec<f64>> {
    positive("grate size x_g", grate_size_m)?;
    let finest = sieves.upper(sieves.sink());
    if grate_size_m < finest {
        return Err(CoreError::OutOfRange {
            what: "grate size x_g (the sieves must resolve it)".into(),
            value: grate_size_m,
            min: finest,
            max: f64::INFINITY,
        }
        .into());
    }
    Ok((0..sieves.n_classes())
        .map(|i| {
            let up = sieves.upper(i);
            match sieves.lower(i) {
                _ if grate_size_m >= up => 1.0,
                None => 1.0,
                Some(lo) if grate_size_m <= lo => 0.0,
                Some(lo) => (grate_size_m / lo).ln() / (up / lo).ln(),
            }
        })
        .collect())
}

/// The mass fraction of `contents` (one value per class of `sieves`, any mass unit) finer than
/// the grate size `grate_size_m` ([`subgrate_split`]), the left side of M-21.
pub fn subgrate_fraction(contents: &[f64], sieves: &SieveSeries, grate_size_m: f64) -> Result<f64> {
    check_len("contents (one per class)", sieves.n_classes(), contents.len())?;
    for (i, &c) in contents.iter().enumerate() {
        in_range(&format!("content of class {}", i + 1), c, 0.0, f64::MAX)?;
    }
    positive("total content", contents.iter().sum())?;
    Ok(split_fraction(contents, &subgrate_split(sieves, grate_size_m)?))
}

fn split_fraction(contents: &[f64], split: &[f64]) -> f64 {
    let total: f64 = contents.iter().sum();
    contents.iter().zip(split).map(|(c, s)| c * s).sum::<f64>() / total
}

// ------------------------------------------------------------------------------------------------
// Morrell-Morrison slurry hold-up (M-22)
// ------------------------------------------------------------------------------------------------

/// Exponent of the slurry flow `Q` in M-22.
pub const SLURRY_EXP_FLOW: f64 = 0.5;
/// Exponent of the mean relative radial position `gamma` of the grate openings in M-22.
pub const SLURRY_EXP_GAMMA: f64 = -1.25;
/// Exponent of the open area `A` in M-22.
pub const SLURRY_EXP_AREA: f64 = -0.5;
/// Exponent of the fraction of critical speed `phi` in M-22.
pub const SLURRY_EXP_SPEED: f64 = 0.67;
/// Exponent of the mill diameter `D` in M-22: 0.25. Our copy of the survey prints "10.25",
/// which is a misprint (a diameter to the power 10 would make the hold-up of a 10 m mill 10^10
/// times that of a 1 m mill); 0.25 is the value of the JKMRC grate-discharge correlation
/// (Morrell & Stephenson 1996, "Slurry discharge capacity of autogenous and semi-autogenous
/// mills and the effect of grate design", Int. J. Miner. Process. 46, 53-72; also in Napier-Munn
/// et al. 1996). The stored public pages searched for this implementation did not show the
/// equation itself, so the exponents follow MODELS.md with the misprint corrected.
pub const SLURRY_EXP_DIAMETER: f64 = 0.25;

/// One grate opening (or a group of them at one radius) for [`grate_mean_radial_position`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GrateOpening {
    /// Radial position `r_i` of the opening from the mill axis (m).
    pub radial_position_m: f64,
    /// Open area `a_i` (m^2).
    pub area_m2: f64,
}

/// The mean relative radial position of the grate openings, M-22:
/// `gamma = sum(r_i a_i) / (r_m sum a_i)`, `r_m` the mill radius inside the liners (m).
/// Each opening must lie within the mill (`0 <= r_i <= r_m`) and have a non-negative area;
/// the total area must be positive. `0 < gamma <= 1`.
pub fn grate_mean_radial_position(openings: &[GrateOpening], mill_radius_m: f64) -> Result<f64> {
    positive("mill radius", mill_radius_m)?;
    let (mut ra, mut a) = (0.0, 0.0);
    for (i, o) in openings.iter().enumerate() {
        in_range(&format!("radial position of grate opening {}", i + 1), o.radial_position_m, 0.0, mill_radius_m)?;
        in_range(&format!("area of grate opening {}", i + 1), o.area_m2, 0.0, f64::MAX)?;
        ra += o.radial_position_m * o.area_m2;
        a += o.area_m2;
    }
    positive("total grate open area", a)?;
    Ok(positive("mean relative radial position gamma", ra / (mill_radius_m * a))?)
}

/// The Morrell-Morrison (Morrell & Stephenson) slurry hold-up of a grate-discharge mill, M-22:
///
/// `J_p = k Q^0.5 gamma^-1.25 A^-0.5 phi^0.67 D^0.25`
///
/// * `k`: the fitted (dimensional) coefficient, > 0, for `Q` in m^3/h, `A` in m^2 and `D` in m
///   as in the source;
/// * `flow_m3_s`: the slurry flow through the grate `Q` (m^3/s, converted to m^3/h inside);
/// * `gamma`: mean relative radial position of the grate openings, `0 < gamma <= 1`
///   ([`grate_mean_radial_position`]);
/// * `open_area_m2`: total open area of the grate `A` (m^2);
/// * `fraction_critical_speed`: `phi`, `0 < phi <= 1`;
/// * `mill_diameter_m`: `D` inside the liners (m).
///
/// Returns the fractional slurry hold-up `J_p` (volume of slurry per mill volume, as the
/// correlation's `k` was fitted). The exponent of `D` is [`SLURRY_EXP_DIAMETER`] = 0.25 (see
/// there for the 10.25 misprint).
pub fn morrell_slurry_hold_up(
    k: f64,
    flow_m3_s: f64,
    gamma: f64,
    open_area_m2: f64,
    fraction_critical_speed: f64,
    mill_diameter_m: f64,
) -> Result<f64> {
    positive("slurry hold-up coefficient k", k)?;
    in_range("slurry flow Q", flow_m3_s, 0.0, f64::MAX)?;
    positive("gamma", gamma)?;
    in_range("gamma", gamma, 0.0, 1.0)?;
    positive("grate open area A", open_area_m2)?;
    positive("fraction of critical speed", fraction_critical_speed)?;
    in_range("fraction of critical speed", fraction_critical_speed, 0.0, 1.0)?;
    positive("mill diameter D", mill_diameter_m)?;
    let q_m3_h = flow_m3_s * SECONDS_PER_HOUR;
    Ok(k * q_m3_h.powf(SLURRY_EXP_FLOW)
        * gamma.powf(SLURRY_EXP_GAMMA)
        * open_area_m2.powf(SLURRY_EXP_AREA)
        * fraction_critical_speed.powf(SLURRY_EXP_SPEED)
        * mill_diameter_m.powf(SLURRY_EXP_DIAMETER))
}

// ------------------------------------------------------------------------------------------------
// JK energy levels (M-23)
// ------------------------------------------------------------------------------------------------

/// The percentiles whose sizes make up S20 (M-23): p100, p98, ..., p80 (11 values).
pub const S20_PERCENTILES: [f64; 11] = [100.0, 98.0, 96.0, 94.0, 92.0, 90.0, 88.0, 86.0, 84.0, 82.0, 80.0];

/// S20 of a mill load (m), M-23: the geometric mean of the 11 sizes p100, p98, ..., p80 of the
/// top 20 % of the load, each interpolated by [`SizeDistribution::percent_passing_size`]
/// (linear in ln size between sieves; p100 is the finest sieve that passes everything).
pub fn s20(load: &SizeDistribution) -> Result<f64> {
    let mut ln_sum = 0.0;
    for pct in S20_PERCENTILES {
        ln_sum += load.percent_passing_size(pct)?.ln();
    }
    Ok((ln_sum / S20_PERCENTILES.len() as f64).exp())
}

/// JK energy levels (M-23).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyLevels {
    /// S20 of the load (m).
    pub s20_m: f64,
    /// `E_1` (J): potential energy of an S20 rock falling one mill diameter.
    pub e1_j: f64,
    /// The sizes `x_i` (m) the levels were evaluated at (`x_1` first).
    pub sizes_m: Vec<f64>,
    /// `E_i = E_1 (x_i / x_1)^1.5` (J).
    pub energies_j: Vec<f64>,
}

/// JK energy levels, M-23: `E_1 = (pi / 6) S20^3 rho_ore g D` and `E_i = E_1 (x_i / x_1)^1.5`.
///
/// MODELS.md's source writes `(4/3) pi S20^3`, the volume of a sphere of *radius* S20; S20 is a
/// particle size (a diameter), so the mass of the rock is `(pi / 6) S20^3 rho_ore` and `E_1` (J)
/// is its potential energy over a fall of one mill diameter `D` (m); `g` is
/// [`STANDARD_GRAVITY`]. `sizes_m` are the sizes `x_i` (m, positive), `x_1 = sizes_m[0]` the one
/// at which `E_1` applies (MODELS.md does not fix the list: pass, e.g., the class representative
/// sizes from the coarsest class down). `ore_density_kg_m3` > 0.
pub fn jk_energy_levels(
    load: &SizeDistribution,
    ore_density_kg_m3: f64,
    mill_diameter_m: f64,
    sizes_m: &[f64],
) -> Result<EnergyLevels> {
    positive("ore density", ore_density_kg_m3)?;
    positive("mill diameter", mill_diameter_m)?;
    if sizes_m.is_empty() {
        return Err(CoreError::InsufficientData("energy levels need at least one size".into()).into());
    }
    for (i, &x) in sizes_m.iter().enumerate() {
        positive(&format!("size {}", i + 1), x)?;
    }
    let s = s20(load)?;
    let e1 = std::f64::consts::PI / 6.0 * s.powi(3) * ore_density_kg_m3 * STANDARD_GRAVITY * mill_diameter_m;
    let energies = sizes_m.iter().map(|x| e1 * (x / sizes_m[0]).powf(1.5)).collect();
    Ok(EnergyLevels { s20_m: s, e1_j: e1, sizes_m: sizes_m.to_vec(), energies_j: energies })
}

// ------------------------------------------------------------------------------------------------
// Austin AG/SAG model with grate classification (M-24)
// ------------------------------------------------------------------------------------------------

/// Austin's AG/SAG mill with internal grate classification, M-24: a perfectly mixed mill whose
/// discharge passes a grate that returns the fraction `c_i` of class `i` to the mill, so the
/// internal flow is `F' = F (1 + C')`. In mass fractions (feed `f`, contents `w` = fraction of
/// the hold-up `W`, product `p`) with `tau = W / F`:
///
/// `w_i = (f_i + tau sum_{j<i} b_ij S_j w_j) / ((1 - c_i)(1 + C') + tau S_i)`,
/// `p_i = f_i + tau (sum_{j<i} b_ij S_j w_j - S_i w_i)`.
///
/// Summing the `w_i` equations gives `(1 + C') sum_i w_i (1 - c_i) = sum f = 1` for *any* `C'`
/// (so that relation cannot be iterated on its own, MODELS.md M-24); `C'` is the root of
/// `sum_i w_i(C') = 1` (the contents are fractions of `W`), monotone decreasing in `C'`.
#[derive(Debug, Clone, PartialEq)]
pub struct AustinGrateMill {
    kinetics: BatchGrinding,
    retention: Vec<f64>,
}

/// The solution of [`AustinGrateMill::solve`] (M-24).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AustinSolution {
    /// The internal recycle ratio `C'` (`F' = F (1 + C')`).
    pub recycle_ratio: f64,
    /// Mill contents `w_i` (mass fractions of the hold-up, summing to 1).
    pub contents: Vec<f64>,
    /// Product `p_i` (mass fractions), `p_i = f_i + tau (sum_{j<i} b_ij S_j w_j - S_i w_i)`.
    pub product: Vec<f64>,
    /// `|sum_i p_i - 1|`, the check of M-24.
    pub product_sum_error: f64,
    /// Root-find report; `residual = |sum_i w_i - 1|`.
    pub convergence: Convergence,
}

impl AustinGrateMill {
    /// From first-order kinetics (rates `S_i` in 1/s and `b_ij` without self-appearance, as a
    /// [`BatchGrinding`]) and the grate retention `c_i` (fraction of class `i` retained by the
    /// grate, each in `[0, 1]`, one per class).
    pub fn new(kinetics: BatchGrinding, grate_retention: Vec<f64>) -> Result<Self> {
        check_len("grate retention c (one per class)", kinetics.n(), grate_retention.len())?;
        for (i, &c) in grate_retention.iter().enumerate() {
            in_range(&format!("grate retention c of class {}", i + 1), c, 0.0, 1.0)?;
        }
        Ok(Self { kinetics, retention: grate_retention })
    }

    /// The grate retention `c_i`.
    pub fn grate_retention(&self) -> &[f64] {
        &self.retention
    }

    /// The kinetics (`S_i`, `b_ij`).
    pub fn kinetics(&self) -> &BatchGrinding {
        &self.kinetics
    }

    /// The contents `w_i` for a given `1 + C'` (`u > 0`); `None` where a class can neither leave
    /// nor break but receives material.
    fn contents_at(&self, f: &[f64], tau: f64, u: f64) -> Option<Vec<f64>> {
        let s = self.kinetics.rates();
        let b = self.kinetics.breakage();
        let n = f.len();
        let mut w = vec![0.0; n];
        for i in 0..n {
            let inflow = f[i] + tau * (0..i).map(|j| b[i][j] * s[j] * w[j]).sum::<f64>();
            let den = (1.0 - self.retention[i]) * u + tau * s[i];
            if den > 0.0 {
                w[i] = inflow / den;
            } else if inflow > 0.0 {
                return None;
            }
        }
        Some(w)
    }

    /// Solves M-24 for feed mass fractions `f` (finite, >= 0, summing to 1 within 1e-9) and the
    /// mean residence time `tau = W / F` (s, > 0). `C'` is found by widening a bracket on
    /// `ln(1 + C')` from 0 (`C' = 0`) in steps of 1 (within -50 .. 50) and closing it with
    /// Brent's method to `|sum w - 1| <= 1e-14`. With `c_i = 0` for every class the root is
    /// `C' = 0` and the model is the perfect mixer with `q = 1 / tau`.
    pub fn solve(&self, feed_fractions: &[f64], tau_s: f64) -> Result<AustinSolution> {
        let n = self.kinetics.n();
        let total = check_feed(feed_fractions, n)?;
        if (total - 1.0).abs() > 1e-9 {
            return Err(CoreError::BadSum { what: "feed mass fractions".into(), sum: total, tolerance: 1e-9 }.into());
        }
        positive("residence time tau", tau_s)?;
        let what = "Austin grate model (M-24) root find on ln(1 + C')";
        let mut h = |ln_u: f64| -> Result<f64> {
            match self.contents_at(feed_fractions, tau_s, ln_u.exp()) {
                Some(w) => Ok(w.iter().sum::<f64>() - 1.0),
                None => Err(PbmError::NoConvergence(format!(
                    "{what}: a class retained by the grate (c = 1) that does not break (S = 0) accumulates"
                ))),
            }
        };
        let br = bracket_decreasing(&mut h, 0.0, 1.0, (-50.0, 50.0), what).map_err(|e| match e {
            PbmError::NoConvergence(msg) if msg.contains("upper limit") => PbmError::NoConvergence(format!(
                "{msg}: the classes the grate retains completely (c = 1) alone need more than the hold-up \
                 W = F tau, so no C' satisfies sum w = 1 (tau too short for these rates)"
            )),
            other => other,
        })?;
        let (ln_u, res, iterations) = brent(&mut h, br, 1e-15, 1e-14, what)?;
        let u = ln_u.exp();
        let w = self.contents_at(feed_fractions, tau_s, u).expect("checked in the root find");
        let s = self.kinetics.rates();
        let b = self.kinetics.breakage();
        let p: Vec<f64> = (0..n)
            .map(|i| {
                let gain: f64 = (0..i).map(|j| b[i][j] * s[j] * w[j]).sum();
                feed_fractions[i] + tau_s * (gain - s[i] * w[i])
            })
            .collect();
        let sum_p: f64 = p.iter().sum();
        Ok(AustinSolution {
            recycle_ratio: u - 1.0,
            contents: w,
            product: p,
            product_sum_error: (sum_p - 1.0).abs(),
            convergence: Convergence { iterations, residual: res.abs() },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use comminute_breakage::matrix::KlimpelAustin;
    use proptest::prelude::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
    }

    /// Three classes: r = (0.5, 0.2, 0), a21 = 0.6, a31 = 0.4, a32 = 1, f = (1, 0, 0) kg/s.
    fn three_class(c: Vec<f64>) -> PerfectMixingMill {
        let a = vec![vec![0.0; 3], vec![0.6, 0.0, 0.0], vec![0.4, 1.0, 0.0]];
        PerfectMixingMill::new(vec![0.5, 0.2, 0.0], a, c).unwrap()
    }

    #[test]
    fn hand_solved_three_classes_with_coarse_class_retained() {
        // C = (0, 1, 1), q_max = 0.1: s1 = 1/0.5 = 2 (cannot leave, finite); s2 = 0.6*0.5*2/0.3 = 2;
        // s3 = (0.4*0.5*2 + 0.2*2)/0.1 = 8; p = (0, 0.2, 0.8); W = 12 kg, tau = 12 s.
        let m = three_class(vec![0.0, 1.0, 1.0]);
        let ss = m.steady_state(&[1.0, 0.0, 0.0], 0.1).unwrap();
        let s_hand = [2.0, 2.0, 8.0];
        let p_hand = [0.0, 0.2, 0.8];
        for i in 0..3 {
            assert!(rel(ss.contents_kg[i], s_hand[i]) < 1e-14 || (ss.contents_kg[i] - s_hand[i]).abs() < 1e-15);
            assert!((ss.product_kg_s[i] - p_hand[i]).abs() < 1e-15);
        }
        assert!((ss.hold_up_kg - 12.0).abs() < 1e-13);
        assert!((ss.residence_time_s - 12.0).abs() < 1e-13);
        assert!(ss.mass_balance_error < 1e-12);
    }

    #[test]
    fn hand_solved_three_classes_overflow() {
        // C = 1, q = 0.1: s1 = 1/0.6, s2 = 0.3 s1/0.3 = s1, s3 = (0.2 s1 + 0.2 s1)/0.1 = 4 s1.
        let m = three_class(
            DischargeClassification::None.coefficients(&SieveSeries::explicit(vec![4e-3, 2e-3, 1e-3]).unwrap()),
        );
        let ss = m.steady_state(&[1.0, 0.0, 0.0], 0.1).unwrap();
        let s1 = 1.0 / 0.6;
        for (got, want) in ss.contents_kg.iter().zip([s1, s1, 4.0 * s1]) {
            assert!(rel(*got, want) < 1e-14);
        }
        for (got, want) in ss.product_kg_s.iter().zip([s1 / 10.0, s1 / 10.0, 0.4 * s1]) {
            assert!(rel(*got, want) < 1e-14);
        }
        assert!(ss.mass_balance_error < 1e-12);
    }

    #[test]
    fn unbounded_accumulation_is_an_error() {
        // Class 2 does not break (r = 0) and cannot leave (C = 0) but receives fragments.
        let a = vec![vec![0.0; 3], vec![0.6, 0.0, 0.0], vec![0.4, 0.0, 0.0]];
        let m = PerfectMixingMill::new(vec![0.5, 0.0, 0.0], a, vec![0.0, 0.0, 1.0]).unwrap();
        assert!(matches!(m.steady_state(&[1.0, 0.0, 0.0], 0.1), Err(PbmError::NoConvergence(_))));
        // Without inflow to it the steady state exists: feed straight into the sink.
        let ss = m.steady_state(&[0.0, 0.0, 1.0], 0.1).unwrap();
        assert_eq!(ss.contents_kg, vec![0.0, 0.0, 10.0]);
    }

    #[test]
    fn rejects_bad_input() {
        let a = vec![vec![0.0; 3], vec![0.6, 0.0, 0.0], vec![0.4, 1.0, 0.0]];
        assert!(PerfectMixingMill::new(vec![0.5, 0.2, 0.0], a.clone(), vec![1.0, 1.1, 1.0]).is_err());
        assert!(PerfectMixingMill::new(vec![0.5, 0.2, 0.0], a.clone(), vec![1.0, 1.0]).is_err());
        let m = three_class(vec![1.0; 3]);
        assert!(m.steady_state(&[1.0, 0.0], 0.1).is_err());
        assert!(m.steady_state(&[1.0, -0.1, 0.0], 0.1).is_err());
        assert!(m.steady_state(&[0.0, 0.0, 0.0], 0.1).is_err());
        assert!(m.steady_state(&[1.0, 0.0, 0.0], 0.0).is_err());
        assert!(m.steady_state(&[1.0, f64::NAN, 0.0], 0.1).is_err());
        assert!(DischargeClassification::grate(2e-3, 1e-3).is_err());
        assert!(residence_time_s(0.0, 1.0).is_err());
        assert_eq!(residence_time_s(12.0, 3.0).unwrap(), 4.0);
    }

    #[test]
    fn grate_classification_by_hand() {
        let c = DischargeClassification::grate(1e-3, 10e-3).unwrap();
        assert_eq!(c.value(0.5e-3), 1.0);
        assert_eq!(c.value(1e-3), 1.0);
        assert_eq!(c.value(10e-3), 0.0);
        assert_eq!(c.value(50e-3), 0.0);
        assert!((c.value(10f64.sqrt() * 1e-3) - 0.5).abs() < 1e-15);
        assert!((c.value(10f64.powf(0.25) * 1e-3) - 0.75).abs() < 1e-15);
        // On sieves 40, 20, 10, 5, 2.5 mm: representative sizes 28.3, 14.1, 7.07, 3.54, 1.77 mm.
        let s = SieveSeries::geometric(40e-3, 2.0, 5).unwrap();
        let cs = c.coefficients(&s);
        assert_eq!(&cs[..2], &[0.0, 0.0]);
        assert!((cs[2] - (1.0 - (7.0710678118654755f64).ln() / 10f64.ln())).abs() < 1e-12);
        assert!(cs[3] > cs[2] && cs[4] > cs[3] && cs[4] < 1.0);
        assert_eq!(DischargeClassification::None.coefficients(&s), vec![1.0; 5]);
    }

    /// A full appearance matrix with self-appearance a_ii (columns, diagonal included, sum to 1).
    fn full_problem() -> (Vec<f64>, Vec<Vec<f64>>) {
        let a = vec![
            vec![0.3, 0.0, 0.0, 0.0],
            vec![0.4, 0.2, 0.0, 0.0],
            vec![0.2, 0.5, 0.1, 0.0],
            vec![0.1, 0.3, 0.9, 1.0],
        ];
        (vec![0.8, 0.4, 0.1, 0.0], a)
    }

    /// The pitfall of MODELS.md section 8: the recursion over j <= i with s_i still zero.
    fn naive(f: &[f64], r: &[f64], a: &[Vec<f64>], q: &[f64]) -> Vec<f64> {
        let n = f.len();
        let mut s = vec![0.0; n];
        for i in 0..n {
            let inflow = f[i] + (0..=i).map(|j| a[i][j] * r[j] * s[j]).sum::<f64>();
            s[i] = inflow / (q[i] + r[i]);
        }
        s.iter().zip(q).map(|(s, q)| s * q).collect()
    }

    #[test]
    fn self_appearance_exact_form_and_conversion_agree_and_naive_is_wrong() {
        let (r, a) = full_problem();
        let c = vec![0.2, 0.7, 1.0, 1.0];
        let f = [2.0, 0.5, 0.2, 0.1];
        let q_max = 0.05;
        let exact = steady_state_with_self_appearance(&f, &r, &a, &c, q_max).unwrap();
        let conv = PerfectMixingMill::with_self_appearance(&r, &a, c.clone()).unwrap().steady_state(&f, q_max).unwrap();
        assert!(exact.mass_balance_error < 1e-12);
        assert!(conv.mass_balance_error < 1e-12);
        for i in 0..4 {
            assert!(rel(exact.product_kg_s[i], conv.product_kg_s[i]) < 1e-13, "class {}", i + 1);
            assert!(rel(exact.contents_kg[i], conv.contents_kg[i]) < 1e-13);
        }
        // Class 1 by hand: s1 = f1 / (q1 + r1 (1 - a11)) = 2 / (0.01 + 0.8 * 0.7).
        assert!(rel(exact.contents_kg[0], 2.0 / (0.01 + 0.56)) < 1e-14);
        // The naive recursion drops a_ii r_i s_i: wrong product, mass lost.
        let q: Vec<f64> = c.iter().map(|c| c * q_max).collect();
        let p_naive = naive(&f, &r, &a, &q);
        let lost = f.iter().sum::<f64>() - p_naive.iter().sum::<f64>();
        assert!(lost > 0.1, "naive recursion should lose mass, lost {lost}");
        assert!(rel(p_naive[0], exact.product_kg_s[0]) > 0.1);
    }

    #[test]
    fn from_breakage_matrix_matches_manual_conversion() {
        let s = SieveSeries::geometric(8e-3, std::f64::consts::SQRT_2, 8).unwrap();
        let bm =
            BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.6, gamma: 1.0, beta: 4.0, delta: 0.0 })
                .unwrap();
        let rates: Vec<f64> = s.representative_sizes().iter().map(|d| 0.02 * (d / 1e-3)).collect();
        let mut rates_with_sink = rates.clone();
        rates_with_sink[7] = 0.0;
        let c = DischargeClassification::grate(1e-3, 6e-3).unwrap().coefficients(&s);
        let m1 = PerfectMixingMill::from_breakage(&rates_with_sink, &bm, c.clone()).unwrap();
        let exact =
            steady_state_with_self_appearance(&[1.0; 8], &rates_with_sink, &bm.density_matrix(), &c, 0.01).unwrap();
        let ss = m1.steady_state(&[1.0; 8], 0.01).unwrap();
        for i in 0..8 {
            assert!(rel(ss.product_kg_s[i], exact.product_kg_s[i]) < 1e-12 || ss.product_kg_s[i] == 0.0);
        }
        assert!(ss.mass_balance_error < 1e-12);
    }

    fn sag_problem(n: usize) -> (SieveSeries, PerfectMixingMill) {
        let s = SieveSeries::geometric(200e-3, 2.0, n).unwrap();
        let bm =
            BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.5, gamma: 1.1, beta: 3.5, delta: 0.0 })
                .unwrap();
        let rates: Vec<f64> = s
            .representative_sizes()
            .iter()
            .enumerate()
            .map(
                |(i, d)| {
                    if i + 1 == n { 0.0 } else { 2e-3 * (d / 1e-3).powf(0.5) / (1.0 + (d / 20e-3).powi(2)) + 1e-4 }
                },
            )
            .collect();
        let c = DischargeClassification::grate(1e-3, 20e-3).unwrap().coefficients(&s);
        (s, PerfectMixingMill::from_breakage(&rates, &bm, c).unwrap())
    }

    #[test]
    fn leung_converges_and_satisfies_its_relation() {
        let (s, m) = sag_problem(10);
        let mut feed = vec![0.0; 10];
        feed[0] = 40.0;
        feed[1] = 40.0;
        feed[2] = 30.0;
        feed[5] = 20.0;
        feed[9] = 10.0; // 140 kg/s, ~500 t/h
        let leung = LeungHoldUp::default();
        let qv = 140.0 / 2700.0 + 0.05; // solids + water, m3/s
        let v = 300.0;
        let sol = leung.solve(&m, &feed, &s, 20e-3, qv, v).unwrap();
        let target = 0.37 * (qv * 3600.0 / v).powf(0.37);
        assert!((sol.target_fraction - target).abs() < 1e-15);
        let frac = subgrate_fraction(&sol.steady_state.contents_kg, &s, 20e-3).unwrap();
        assert!((frac - target).abs() < 1e-8, "frac {frac} target {target}");
        assert!(sol.convergence.residual < 1e-8);
        assert!(sol.convergence.iterations > 0 && sol.convergence.iterations < 100);
        assert!(sol.q_max_per_s > 0.0);
        assert!(sol.steady_state.mass_balance_error < 1e-12);
    }

    #[test]
    fn subgrate_split_by_hand() {
        let s = SieveSeries::geometric(40e-3, 2.0, 4).unwrap(); // 40, 20, 10, 5 mm + sink
        // x_g = sqrt(20 * 10) mm = 14.1 mm splits the 20-10 mm class in half (in ln x).
        let xg = (20e-3f64 * 10e-3).sqrt();
        let split = subgrate_split(&s, xg).unwrap();
        assert_eq!(split[0], 0.0);
        assert!((split[1] - 0.5).abs() < 1e-15);
        assert_eq!(&split[2..], &[1.0, 1.0]);
        assert!(subgrate_split(&s, 1e-3).is_err());
        let f = subgrate_fraction(&[1.0, 2.0, 3.0, 4.0], &s, xg).unwrap();
        assert!((f - 8.0 / 10.0).abs() < 1e-15);
    }

    #[test]
    fn slurry_hold_up_by_hand() {
        let openings = [
            GrateOpening { radial_position_m: 2.0, area_m2: 1.0 },
            GrateOpening { radial_position_m: 3.0, area_m2: 3.0 },
        ];
        let gamma = grate_mean_radial_position(&openings, 4.0).unwrap();
        assert!((gamma - 11.0 / 16.0).abs() < 1e-15);
        // Q = 0.1 m3/s = 360 m3/h, A = 4 m2, phi = 0.75, D = 8 m, k = 1e-3.
        let jp = morrell_slurry_hold_up(1e-3, 0.1, gamma, 4.0, 0.75, 8.0).unwrap();
        let hand = 1e-3 * 360f64.sqrt() * gamma.powf(-1.25) * 0.5 * 0.75f64.powf(0.67) * 8f64.powf(0.25);
        assert!(rel(jp, hand) < 1e-14);
        // Doubling the diameter raises J_p by 2^0.25 (not 2^10.25).
        let jp2 = morrell_slurry_hold_up(1e-3, 0.1, gamma, 4.0, 0.75, 16.0).unwrap();
        assert!(rel(jp2 / jp, 2f64.powf(0.25)) < 1e-14);
        assert!(morrell_slurry_hold_up(1e-3, 0.1, 1.5, 4.0, 0.75, 8.0).is_err());
        assert!(grate_mean_radial_position(&openings, 2.5).is_err());
    }

    #[test]
    fn energy_levels_by_hand() {
        // Passing 1 at 200 mm and 0.8 at 100 mm: x_p = 0.1 * 2^((p - 80)/20) for p in [80, 100],
        // the mean exponent over p = 80, 82, ..., 100 is 0.5, so S20 = 0.1 sqrt(2) m.
        let s = SieveSeries::explicit(vec![0.2, 0.1, 0.05, 0.025]).unwrap();
        let load = SizeDistribution::from_passing(s.clone(), vec![1.0, 0.8, 0.5, 0.2]).unwrap();
        let s20_m = s20(&load).unwrap();
        assert!(rel(s20_m, 0.1 * 2f64.sqrt()) < 1e-14);
        let sizes = s.representative_sizes();
        let lv = jk_energy_levels(&load, 2700.0, 8.0, &sizes).unwrap();
        let e1 = std::f64::consts::PI / 6.0 * s20_m.powi(3) * 2700.0 * 9.80665 * 8.0;
        assert!(rel(lv.e1_j, e1) < 1e-14);
        // A 4.0 kg rock (0.00148 m3 at 2700 kg/m3) falling 8 m: 313.70 J.
        assert!(rel(lv.e1_j, 313.702) < 1e-5, "E1 = {} J", lv.e1_j);
        // Classes a factor 2 apart: E_{i+1} / E_i = 2^-1.5.
        for i in 1..sizes.len() {
            assert!(rel(lv.energies_j[i] / lv.energies_j[i - 1], 2f64.powf(-1.5)) < 1e-13);
        }
        assert_eq!(lv.energies_j[0], lv.e1_j);
    }

    #[test]
    fn austin_two_classes_by_hand() {
        // f = (1, 0), S = (S1, 0), b21 = 1, c = (c1, 0):
        // (1 - c1) u^2 + (tau S1 - 1) u - tau S1 = 0 for u = 1 + C'.
        let k = BatchGrinding::new(vec![0.01, 0.0], vec![vec![0.0, 0.0], vec![1.0, 0.0]]).unwrap();
        let tau = 100.0; // tau S1 = 1
        let m = AustinGrateMill::new(k, vec![0.5, 0.0]).unwrap();
        let sol = m.solve(&[1.0, 0.0], tau).unwrap();
        assert!((sol.recycle_ratio - (2f64.sqrt() - 1.0)).abs() < 1e-13);
        let u = 2f64.sqrt();
        let w1 = 1.0 / (0.5 * u + 1.0);
        assert!(rel(sol.contents[0], w1) < 1e-13);
        assert!(rel(sol.product[0], 0.5 * u * w1) < 1e-13);
        assert!(rel(sol.product[1], w1) < 1e-13);
        assert!(sol.product_sum_error < 1e-13);
        assert!(sol.convergence.residual <= 1e-14);
    }

    #[test]
    fn austin_without_grate_is_the_perfect_mixer() {
        let (_, pm) = sag_problem(9);
        let am = AustinGrateMill::new(pm.kinetics().clone(), vec![0.0; 9]).unwrap();
        let f = [0.3, 0.25, 0.15, 0.1, 0.05, 0.05, 0.04, 0.03, 0.03];
        let tau = 900.0;
        let sol = am.solve(&f, tau).unwrap();
        assert!(sol.recycle_ratio.abs() < 1e-12);
        let mixer = PerfectMixingMill::from_kinetics(pm.kinetics().clone(), vec![1.0; 9])
            .unwrap()
            .steady_state(&f, 1.0 / tau)
            .unwrap();
        for i in 0..9 {
            assert!((sol.product[i] - mixer.product_kg_s[i]).abs() < 1e-12, "class {}", i + 1);
            assert!((sol.contents[i] - mixer.contents_kg[i] / tau).abs() < 1e-12);
        }
        assert!(sol.product_sum_error < 1e-12);
    }

    #[test]
    fn austin_with_grate_recycles_and_closes() {
        let (s, pm) = sag_problem(9);
        // Grate retains coarse classes: c = 1 - C of a 1-20 mm grate.
        let c: Vec<f64> =
            DischargeClassification::grate(1e-3, 20e-3).unwrap().coefficients(&s).iter().map(|c| 1.0 - c).collect();
        let am = AustinGrateMill::new(pm.kinetics().clone(), c.clone()).unwrap();
        let f = [0.3, 0.25, 0.15, 0.1, 0.05, 0.05, 0.04, 0.03, 0.03];
        // With tau = 900 s the rocks the grate retains (c = 1) alone would fill more than W.
        let err = am.solve(&f, 900.0).unwrap_err();
        assert!(matches!(err, PbmError::NoConvergence(ref m) if m.contains("tau too short")), "{err}");
        let sol = am.solve(&f, 5000.0).unwrap();
        assert!(sol.recycle_ratio > 0.0);
        assert!((sol.contents.iter().sum::<f64>() - 1.0).abs() < 1e-13);
        assert!(sol.product_sum_error < 1e-12);
        let u = 1.0 + sol.recycle_ratio;
        for ((p, c), w) in sol.product.iter().zip(&c).zip(&sol.contents) {
            // The grate passes (1 - c_i) of the internal flow: p_i = (1 + C')(1 - c_i) w_i.
            assert!((p - u * (1.0 - c) * w).abs() < 1e-12);
            assert!(*p >= -1e-15);
        }
        assert!(sol.product[0].abs() < 1e-15 && sol.product[1].abs() < 1e-15);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn mass_balance_closes(n in 3usize..25, a in 0.0f64..1.5, q in 1e-4f64..1.0, xg in 1.5f64..30.0) {
            let s = SieveSeries::geometric(50e-3, std::f64::consts::SQRT_2, n).unwrap();
            let bm = BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.5, gamma: 1.2, beta: 3.5, delta: 0.0 }).unwrap();
            let mut rates: Vec<f64> = s.representative_sizes().iter().map(|d| 0.01 * (d / 1e-3).powf(a)).collect();
            rates[n - 1] = 0.0;
            let xm = s.representative_size(n - 1);
            let c = DischargeClassification::grate(xm, xg * xm).unwrap().coefficients(&s);
            let m = PerfectMixingMill::from_breakage(&rates, &bm, c).unwrap();
            let feed: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
            let ss = m.steady_state(&feed, q).unwrap();
            prop_assert!(ss.mass_balance_error < 1e-12);
            prop_assert!(ss.contents_kg.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
    }
}
