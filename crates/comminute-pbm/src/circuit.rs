//! Closed grinding circuits at steady state: a continuous mill (M-20, M-25, M-26) closed by a
//! classifier (M-25b).
//!
//! Two configurations ([`CircuitConfiguration`]):
//!
//! * **Normal**: fresh feed `f` joins the recycle `u` and enters the mill; the mill product goes
//!   to the classifier; the classifier's coarse stream (underflow) is the recycle and its fine
//!   stream (overflow) is the circuit product. Fixed point `u = E M(f + u)`.
//! * **Reverse**: fresh feed goes to the classifier first, together with the mill product; the
//!   underflow is the mill feed and the overflow the product. Fixed point `u = E (f + M(u))`.
//!
//! `E` is the diagonal of class efficiencies (fraction of each class reporting to the coarse
//! stream, e.g. from [`ClassifierCurve::efficiencies`]) and `M` any steady-state mill model
//! implementing [`Mill`]: product flow per class (kg/s) for a feed flow per class (kg/s).
//!
//! ## Solution
//!
//! The tear stream is the recycle `u` (classifier underflow). It is solved by successive
//! substitution `u <- G(u)` accelerated component by component with Wegstein's method
//! (`s = dG_i / du_i` estimated by the secant of the last two iterates,
//! `q = s / (s - 1)` bounded to `[q_min, q_max]` = `[-5, 0]` by default,
//! `u_i <- q u_i + (1 - q) G_i(u)`, clipped at 0). Convergence is declared when the residual
//! `sum_i |G_i(u) - u_i| / max(sum_i G_i(u), sum_i f_i)` (the change of the recycle relative to
//! the recycle, floored by the fresh feed so that a zero recycle does not divide by zero) is at
//! most the tolerance (1e-12 by default).
//!
//! When the mill is linear and says so ([`Mill::transfer_matrix`], e.g. [`LinearMill`]) the
//! fixed point is the solution of a linear system, solved exactly by LU decomposition:
//! `(I - E P) u = E P f` (normal) or `(I - E P) u = E f` (reverse). The result is checked by one
//! evaluation of the mill (the reported residual) and refined by the iteration if it misses the
//! tolerance; if the system is singular (no unique steady state) or its solution is not a
//! non-negative, finite flow, the iteration is run from zero instead and diagnoses the circuit.
//!
//! ## Divergence
//!
//! A circuit has no steady state when material that the mill does not grind (below its
//! discharge, or too coarse to be nipped) is returned by the classifier: the recycle then grows
//! every pass. The iteration stops with [`PbmError::NoConvergence`] (never hangs) when
//! * a flow becomes non-finite;
//! * the circulating load exceeds [`CircuitOptions::max_circulating_load`] (1e6 by default);
//! * the step `sum |G(u) - u|` has not decreased over the last
//!   [`CircuitOptions::stall_window`] iterations (50 by default): a converging iteration shrinks
//!   it geometrically, while a recycle growing by a constant amount per pass keeps it constant;
//! * [`CircuitOptions::max_iterations`] evaluations (10 000 by default) are used up.
//!
//! ## Reported quantities
//!
//! The streams come from the last evaluation of the mill: the mill feed is built from the last
//! iterate `u` and the recycle (underflow) is the new `G(u)`, so the two differ by at most the
//! tolerance. Circulating load = total underflow / total fresh feed (ratio, and in %). Mass
//! balance closure = `|sum fresh - sum product| / sum fresh`; for a mass-conserving mill it is
//! bounded by the tolerance times `max(1, circulating load)`.

use comminute_core::error::{finite, in_range, positive};
use comminute_core::{CoreError, SieveSeries};
use nalgebra034::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::classifier::ClassifierCurve;
use crate::error::{PbmError, Result};

/// A steady-state continuous mill model: the product flow of every class (kg/s) for a given feed
/// flow of every class (kg/s). Any continuous model (perfect mixing M-20, mixers in series M-26,
/// Herbst M-25, ...) can be plugged into a [`ClosedCircuit`] through this trait.
pub trait Mill {
    /// Steady-state product flow per class (kg/s) for the feed flow per class `feed_kg_s`
    /// (kg/s). The result must have one finite value per class.
    fn product(&self, feed_kg_s: &[f64]) -> Result<Vec<f64>>;

    /// For a linear mill, its transfer matrix `P` (`product = P feed`, `n x n`), which lets the
    /// circuit be solved exactly. `None` (the default) for nonlinear or unknown models.
    fn transfer_matrix(&self) -> Option<DMatrix<f64>> {
        None
    }
}

impl<M: Mill + ?Sized> Mill for &M {
    fn product(&self, feed_kg_s: &[f64]) -> Result<Vec<f64>> {
        (**self).product(feed_kg_s)
    }

    fn transfer_matrix(&self) -> Option<DMatrix<f64>> {
        (**self).transfer_matrix()
    }
}

impl<M: Mill + ?Sized> Mill for Box<M> {
    fn product(&self, feed_kg_s: &[f64]) -> Result<Vec<f64>> {
        (**self).product(feed_kg_s)
    }

    fn transfer_matrix(&self) -> Option<DMatrix<f64>> {
        (**self).transfer_matrix()
    }
}

/// A closure used as a (possibly nonlinear) [`Mill`]: `FnMill(|feed| Ok(product))`. It reports
/// no transfer matrix, so circuits with it are always solved iteratively.
pub struct FnMill<F>(pub F);

impl<F: Fn(&[f64]) -> Result<Vec<f64>>> Mill for FnMill<F> {
    fn product(&self, feed_kg_s: &[f64]) -> Result<Vec<f64>> {
        (self.0)(feed_kg_s)
    }
}

/// The reference linear mill: a fixed transfer matrix `P`, `product = P feed`
/// (`P[(i, j)]` = fraction of feed class `j` leaving in product class `i`). Every steady-state
/// first-order model (M-20 perfect mixing, M-26 mixers in series) is of this form.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearMill {
    p: DMatrix<f64>,
}

impl LinearMill {
    /// Tolerance on the column sums of `P` (mass conservation).
    pub const COLUMN_SUM_TOLERANCE: f64 = 1e-9;

    /// From a square transfer matrix with finite, non-negative entries whose columns sum to 1
    /// (within [`LinearMill::COLUMN_SUM_TOLERANCE`]: the mill conserves mass).
    pub fn new(p: DMatrix<f64>) -> Result<Self> {
        let n = p.nrows();
        if n == 0 || p.ncols() != n {
            return Err(CoreError::LengthMismatch {
                what: "mill transfer matrix (n x n)".into(),
                expected: n,
                got: p.ncols(),
            }
            .into());
        }
        for j in 0..n {
            let mut sum = 0.0;
            for i in 0..n {
                in_range(&format!("mill transfer matrix P[{}][{}]", i + 1, j + 1), p[(i, j)], 0.0, f64::MAX)?;
                sum += p[(i, j)];
            }
            if (sum - 1.0).abs() > Self::COLUMN_SUM_TOLERANCE {
                return Err(CoreError::BadSum {
                    what: format!("mill transfer matrix column {}", j + 1),
                    sum,
                    tolerance: Self::COLUMN_SUM_TOLERANCE,
                }
                .into());
            }
        }
        Ok(Self { p })
    }

    /// From rows `P[i][j]` (see [`LinearMill::new`]).
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self> {
        let n = rows.len();
        if let Some(r) = rows.iter().find(|r| r.len() != n) {
            return Err(CoreError::LengthMismatch {
                what: "mill transfer matrix row".into(),
                expected: n,
                got: r.len(),
            }
            .into());
        }
        Self::new(DMatrix::from_fn(n, n, |i, j| rows[i][j]))
    }

    /// The transfer matrix of a mill known to be linear, probed with a unit feed (1 kg/s) of
    /// each of the `n_classes` classes in turn. Wrapping a linear model this way lets circuits
    /// with it be solved exactly.
    pub fn from_linear_mill<M: Mill + ?Sized>(mill: &M, n_classes: usize) -> Result<Self> {
        let mut p = DMatrix::zeros(n_classes, n_classes);
        let mut feed = vec![0.0; n_classes];
        for j in 0..n_classes {
            feed[j] = 1.0;
            let out = checked_product(mill, &feed)?;
            feed[j] = 0.0;
            for (i, v) in out.into_iter().enumerate() {
                p[(i, j)] = v;
            }
        }
        Self::new(p)
    }

    /// The transfer matrix.
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// Number of size classes.
    pub fn n_classes(&self) -> usize {
        self.p.nrows()
    }
}

impl Mill for LinearMill {
    fn product(&self, feed_kg_s: &[f64]) -> Result<Vec<f64>> {
        let n = self.n_classes();
        if feed_kg_s.len() != n {
            return Err(
                CoreError::LengthMismatch { what: "mill feed".into(), expected: n, got: feed_kg_s.len() }.into()
            );
        }
        Ok((&self.p * DVector::from_column_slice(feed_kg_s)).as_slice().to_vec())
    }

    fn transfer_matrix(&self) -> Option<DMatrix<f64>> {
        Some(self.p.clone())
    }
}

/// Runs the mill and checks that it returns one finite flow per class.
fn checked_product<M: Mill + ?Sized>(mill: &M, feed: &[f64]) -> Result<Vec<f64>> {
    let out = mill.product(feed)?;
    if out.len() != feed.len() {
        return Err(
            CoreError::LengthMismatch { what: "mill product".into(), expected: feed.len(), got: out.len() }.into()
        );
    }
    for (i, &v) in out.iter().enumerate() {
        finite(&format!("mill product of class {}", i + 1), v)?;
    }
    Ok(out)
}

/// Where the fresh feed enters a closed circuit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CircuitConfiguration {
    /// Normal closed circuit: fresh feed + recycle -> mill -> classifier; underflow recycled,
    /// overflow = product.
    Normal,
    /// Reverse closed circuit: fresh feed + mill product -> classifier; underflow -> mill,
    /// overflow = product.
    Reverse,
}

/// Acceleration of the successive substitution on the recycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Acceleration {
    /// Plain successive substitution `u <- G(u)`.
    None,
    /// Component-wise Wegstein acceleration with `q` bounded to `[q_min, q_max]`
    /// (`q_min <= q_max < 1`; `q < 0` accelerates, `0 < q < 1` damps).
    Wegstein {
        /// Lower bound of `q` (usually -5).
        q_min: f64,
        /// Upper bound of `q` (usually 0).
        q_max: f64,
    },
}

/// Options of the circuit solver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircuitOptions {
    /// Relative tolerance on the recycle (see the module doc); default 1e-12.
    pub tolerance: f64,
    /// Maximum number of evaluations of the circuit (mill + classifier); default 10 000.
    pub max_iterations: usize,
    /// Acceleration; default Wegstein with `q` in `[-5, 0]`.
    pub acceleration: Acceleration,
    /// Solve exactly when the mill reports a transfer matrix; default true.
    pub exact_linear: bool,
    /// Largest circulating load (ratio) accepted before the circuit is declared divergent;
    /// default 1e6.
    pub max_circulating_load: f64,
    /// Iterations over which the step must decrease (divergence / stall detection, >= 2);
    /// default 50.
    pub stall_window: usize,
}

impl Default for CircuitOptions {
    fn default() -> Self {
        Self {
            tolerance: 1e-12,
            max_iterations: 10_000,
            acceleration: Acceleration::Wegstein { q_min: -5.0, q_max: 0.0 },
            exact_linear: true,
            max_circulating_load: 1e6,
            stall_window: 50,
        }
    }
}

impl CircuitOptions {
    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        positive("circuit tolerance", self.tolerance)?;
        positive("maximum circulating load", self.max_circulating_load)?;
        if self.max_iterations == 0 {
            return Err(CoreError::InsufficientData("the circuit solver needs max_iterations >= 1".into()).into());
        }
        if self.stall_window < 2 {
            return Err(CoreError::InsufficientData("the circuit solver needs stall_window >= 2".into()).into());
        }
        if let Acceleration::Wegstein { q_min, q_max } = self.acceleration {
            finite("Wegstein q_min", q_min)?;
            in_range("Wegstein q_max", q_max, q_min, 1.0)?;
            if q_max >= 1.0 {
                return Err(CoreError::OutOfRange {
                    what: "Wegstein q_max (must be < 1)".into(),
                    value: q_max,
                    min: q_min,
                    max: 1.0,
                }
                .into());
            }
        }
        Ok(())
    }
}

/// How the recycle was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolveMethod {
    /// Exact linear solve (LU) of `(I - E P) u = b`, verified (and if needed refined) by
    /// iteration.
    ExactLinear,
    /// Plain successive substitution.
    Substitution,
    /// Successive substitution with Wegstein acceleration.
    Wegstein,
}

/// Convergence report of a circuit solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceReport {
    /// Method used.
    pub method: SolveMethod,
    /// Number of evaluations of the circuit (one mill call each); 1 for a verified exact
    /// linear solve.
    pub iterations: usize,
    /// Final residual `sum |G(u) - u| / max(sum G(u), sum f)`.
    pub residual: f64,
    /// Estimated contraction factor `rho` of the iteration per step (geometric mean of the step
    /// ratios over the last up to 10 iterations); `None` after a single evaluation.
    pub contraction: Option<f64>,
    /// Estimated relative distance to the fixed point, `residual rho / (1 - rho)`: larger than
    /// the residual when the iteration contracts slowly (high circulating loads); `None`
    /// without a contraction estimate or when `rho >= 1`.
    pub error_estimate: Option<f64>,
}

/// The streams of a closed circuit, kg/s per class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CircuitStreams {
    /// Fresh feed to the circuit.
    pub fresh_feed: Vec<f64>,
    /// Mill feed (normal: fresh feed + recycle; reverse: the underflow).
    pub mill_feed: Vec<f64>,
    /// Mill product.
    pub mill_product: Vec<f64>,
    /// Classifier feed (normal: the mill product; reverse: fresh feed + mill product).
    pub classifier_feed: Vec<f64>,
    /// Classifier underflow (coarse stream), which is recycled to the mill.
    pub recycle: Vec<f64>,
    /// Classifier overflow (fine stream): the circuit product.
    pub product: Vec<f64>,
}

/// The steady state of a closed circuit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CircuitSolution {
    /// Configuration solved.
    pub configuration: CircuitConfiguration,
    /// Streams per class (kg/s).
    pub streams: CircuitStreams,
    /// Circulating load: total recycle (underflow) / total fresh feed.
    pub circulating_load: f64,
    /// Circulating load in % (100 times the ratio).
    pub circulating_load_percent: f64,
    /// Mass balance closure `|sum fresh - sum product| / sum fresh`.
    pub mass_balance_closure: f64,
    /// How the recycle converged.
    pub convergence: ConvergenceReport,
}

/// A closed grinding circuit: a classifier (efficiency per class) in a configuration, solved for
/// any [`Mill`] and fresh feed by [`ClosedCircuit::solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedCircuit {
    partition: Vec<f64>,
    configuration: CircuitConfiguration,
    options: CircuitOptions,
}

fn sum(v: &[f64]) -> f64 {
    v.iter().sum()
}

impl ClosedCircuit {
    /// From the classifier efficiency of each class (fraction to the underflow, in `[0, 1]`),
    /// with default options.
    pub fn new(partition: Vec<f64>, configuration: CircuitConfiguration) -> Result<Self> {
        if partition.is_empty() {
            return Err(CoreError::InsufficientData("a circuit needs at least one size class".into()).into());
        }
        for (i, &e) in partition.iter().enumerate() {
            in_range(&format!("classifier efficiency of class {}", i + 1), e, 0.0, 1.0)?;
        }
        Ok(Self { partition, configuration, options: CircuitOptions::default() })
    }

    /// With a classifier curve (M-25b) evaluated at the representative sizes of `sieves`.
    pub fn with_classifier(
        classifier: &ClassifierCurve,
        sieves: &SieveSeries,
        configuration: CircuitConfiguration,
    ) -> Result<Self> {
        Self::new(classifier.efficiencies(sieves)?, configuration)
    }

    /// Replaces the solver options (validated).
    pub fn with_options(mut self, options: CircuitOptions) -> Result<Self> {
        options.validate()?;
        self.options = options;
        Ok(self)
    }

    /// Classifier efficiency per class.
    pub fn partition(&self) -> &[f64] {
        &self.partition
    }

    /// The configuration.
    pub fn configuration(&self) -> CircuitConfiguration {
        self.configuration
    }

    /// The solver options.
    pub fn options(&self) -> &CircuitOptions {
        &self.options
    }

    /// One pass of the circuit for the recycle `u`: every stream, with `recycle = G(u)`.
    fn evaluate<M: Mill + ?Sized>(&self, mill: &M, fresh: &[f64], u: &[f64]) -> Result<CircuitStreams> {
        let (mill_feed, mill_product, classifier_feed) = match self.configuration {
            CircuitConfiguration::Normal => {
                let mill_feed: Vec<f64> = fresh.iter().zip(u).map(|(f, u)| f + u).collect();
                let p = checked_product(mill, &mill_feed)?;
                (mill_feed, p.clone(), p)
            }
            CircuitConfiguration::Reverse => {
                let p = checked_product(mill, u)?;
                let cf = fresh.iter().zip(&p).map(|(f, p)| f + p).collect();
                (u.to_vec(), p, cf)
            }
        };
        let recycle: Vec<f64> = self.partition.iter().zip(&classifier_feed).map(|(e, c)| e * c).collect();
        let product = classifier_feed.iter().zip(&recycle).map(|(c, r)| c - r).collect();
        Ok(CircuitStreams { fresh_feed: fresh.to_vec(), mill_feed, mill_product, classifier_feed, recycle, product })
    }

    /// Exact recycle for a linear mill, `None` when the system is singular or its solution is
    /// not an admissible flow.
    fn exact_recycle(&self, p: &DMatrix<f64>, fresh: &[f64]) -> Option<Vec<f64>> {
        let n = self.partition.len();
        if p.nrows() != n || p.ncols() != n {
            return None;
        }
        let e = DVector::from_column_slice(&self.partition);
        let f = DVector::from_column_slice(fresh);
        let ep = DMatrix::from_fn(n, n, |i, j| e[i] * p[(i, j)]);
        let a = DMatrix::identity(n, n) - &ep;
        let b = match self.configuration {
            CircuitConfiguration::Normal => &ep * f,
            CircuitConfiguration::Reverse => e.component_mul(&f),
        };
        let u = a.lu().solve(&b)?;
        let f_total = sum(fresh);
        let u_total: f64 = u.iter().sum();
        let admissible = u.iter().all(|v| v.is_finite() && *v >= -1e-9 * f_total.max(u_total.abs()))
            && u_total <= self.options.max_circulating_load * f_total;
        admissible.then(|| u.iter().map(|v| v.max(0.0)).collect())
    }

    /// Solves the steady state for `mill` and the fresh feed (kg/s per class, finite, `>= 0`,
    /// positive in total).
    pub fn solve<M: Mill + ?Sized>(&self, mill: &M, fresh_feed_kg_s: &[f64]) -> Result<CircuitSolution> {
        let n = self.partition.len();
        if fresh_feed_kg_s.len() != n {
            return Err(CoreError::LengthMismatch {
                what: "fresh feed".into(),
                expected: n,
                got: fresh_feed_kg_s.len(),
            }
            .into());
        }
        for (i, &f) in fresh_feed_kg_s.iter().enumerate() {
            in_range(&format!("fresh feed of class {}", i + 1), f, 0.0, f64::MAX)?;
        }
        let f_total = positive("total fresh feed", sum(fresh_feed_kg_s))?;
        let opts = &self.options;
        opts.validate()?;

        let iterative = match opts.acceleration {
            Acceleration::None => SolveMethod::Substitution,
            Acceleration::Wegstein { .. } => SolveMethod::Wegstein,
        };
        let exact = if opts.exact_linear {
            mill.transfer_matrix().and_then(|p| self.exact_recycle(&p, fresh_feed_kg_s))
        } else {
            None
        };
        let (method, mut x) = match exact {
            Some(u) => (SolveMethod::ExactLinear, u),
            None => (iterative, vec![0.0; n]),
        };

        let w = opts.stall_window;
        let mut steps: Vec<f64> = Vec::new();
        let mut totals: Vec<f64> = Vec::new();
        let mut prev: Option<(Vec<f64>, Vec<f64>)> = None;
        let mut residual = f64::INFINITY;
        for k in 1..=opts.max_iterations {
            let streams = self.evaluate(mill, fresh_feed_kg_s, &x)?;
            let g = &streams.recycle;
            let g_total = sum(g);
            let step: f64 = g.iter().zip(&x).map(|(g, x)| (g - x).abs()).sum();
            residual = step / g_total.max(f_total);
            if !residual.is_finite() {
                return Err(PbmError::NoConvergence(format!(
                    "closed circuit: the recycle became non-finite after {k} iterations"
                )));
            }
            if residual <= opts.tolerance {
                // Steps of the previous iterations are in `steps`; `step` is the current one.
                let l = steps.len();
                let m = l.min(10);
                let contraction = (m >= 1 && steps[l - m] > 0.0).then(|| (step / steps[l - m]).powf(1.0 / m as f64));
                let error_estimate = contraction.filter(|&r| r < 1.0).map(|r| residual * r / (1.0 - r));
                let product_total = sum(&streams.product);
                crate::error::check_mass_balance("closed-circuit product", &streams.product, f_total, f_total)?;
                let circulating_load = g_total / f_total;
                return Ok(CircuitSolution {
                    configuration: self.configuration,
                    circulating_load,
                    circulating_load_percent: 100.0 * circulating_load,
                    mass_balance_closure: (f_total - product_total).abs() / f_total,
                    convergence: ConvergenceReport { method, iterations: k, residual, contraction, error_estimate },
                    streams,
                });
            }
            if g_total > opts.max_circulating_load * f_total {
                return Err(PbmError::NoConvergence(format!(
                    "closed circuit: the circulating load reached {:.3e} (limit {:.3e}) after {k} iterations \
                     (residual {residual:.3e}): the recycle grows without bound, material that the mill does not \
                     grind is returned by the classifier",
                    g_total / f_total,
                    opts.max_circulating_load
                )));
            }
            steps.push(step);
            totals.push(g_total);
            if k > w && step >= steps[k - 1 - w] {
                let growing = g_total > totals[k - 1 - w];
                return Err(PbmError::NoConvergence(if growing {
                    format!(
                        "closed circuit: the recycle grows without bound (circulating load {:.3e} and rising, step \
                         not decreasing over {w} iterations, residual {residual:.3e} after {k} iterations): material \
                         that the mill does not grind is returned by the classifier",
                        g_total / f_total
                    )
                } else {
                    format!(
                        "closed circuit: the iteration stalled (step not decreasing over {w} iterations, residual \
                         {residual:.3e} after {k} iterations, tolerance {:.1e})",
                        opts.tolerance
                    )
                }));
            }
            let next: Vec<f64> = match (opts.acceleration, &prev) {
                (Acceleration::Wegstein { q_min, q_max }, Some((xp, gp))) => (0..n)
                    .map(|i| {
                        let dx = x[i] - xp[i];
                        let q = if dx != 0.0 {
                            let s = (g[i] - gp[i]) / dx;
                            let q = s / (s - 1.0);
                            if q.is_nan() { 0.0 } else { q.clamp(q_min, q_max) }
                        } else {
                            0.0
                        };
                        (q * x[i] + (1.0 - q) * g[i]).max(0.0)
                    })
                    .collect(),
                _ => g.clone(),
            };
            prev = Some((std::mem::replace(&mut x, next), streams.recycle));
        }
        Err(PbmError::NoConvergence(format!(
            "closed circuit: no convergence in {} iterations (residual {residual:.3e}, tolerance {:.1e})",
            opts.max_iterations, opts.tolerance
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A perfect-mixing mill (M-20 with a plain discharge, in residence-time form):
    /// `p_i = (f_i + tau sum_{j<i} b_ij S_j p_j) / (1 + tau S_i)`, as a closure and as its
    /// transfer matrix. `b` distributes half of the broken mass to the next class, a quarter
    /// to the one after, ..., the remainder to the sink.
    fn perfect_mixing(rates: Vec<f64>, tau: f64) -> impl Fn(&[f64]) -> Result<Vec<f64>> {
        let n = rates.len();
        let mut b = vec![vec![0.0; n]; n];
        for j in 0..n - 1 {
            let mut left = 1.0;
            for (i, row) in b.iter_mut().enumerate().skip(j + 1) {
                let v = if i == n - 1 { left } else { 0.5 * left };
                row[j] = v;
                left -= v;
            }
        }
        move |f: &[f64]| {
            let mut p = vec![0.0; n];
            for i in 0..n {
                let mut src = f[i];
                for j in 0..i {
                    src += tau * b[i][j] * rates[j] * p[j];
                }
                p[i] = src / (1.0 + tau * rates[i]);
            }
            Ok(p)
        }
    }

    fn rates(n: usize) -> Vec<f64> {
        (0..n).map(|i| if i == n - 1 { 0.0 } else { 0.02 * 0.7f64.powi(i as i32) }).collect()
    }

    fn feed(n: usize) -> Vec<f64> {
        (0..n).map(|i| if i < 4 { 10.0 / (i + 1) as f64 } else { 0.1 }).collect()
    }

    fn sieves(n: usize) -> SieveSeries {
        SieveSeries::geometric(4e-3, 2f64.sqrt(), n).unwrap()
    }

    fn reference_recycle(p: &DMatrix<f64>, e: &[f64], f: &[f64], config: CircuitConfiguration) -> DVector<f64> {
        let n = e.len();
        let ep = DMatrix::from_fn(n, n, |i, j| e[i] * p[(i, j)]);
        let f = DVector::from_column_slice(f);
        let b = match config {
            CircuitConfiguration::Normal => &ep * &f,
            CircuitConfiguration::Reverse => DVector::from_fn(n, |i, _| e[i] * f[i]),
        };
        (DMatrix::identity(n, n) - ep).lu().solve(&b).unwrap()
    }

    fn close(a: &[f64], b: &[f64], tol: f64) {
        let scale = a.iter().map(|v| v.abs()).sum::<f64>().max(1e-300);
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= tol * scale, "{x} vs {y}");
        }
    }

    #[test]
    fn linear_mill_matches_the_linear_system() {
        let n = 16;
        let mill_fn = perfect_mixing(rates(n), 60.0);
        let linear = LinearMill::from_linear_mill(&FnMill(&mill_fn), n).unwrap();
        let classifier = ClassifierCurve::whiten(300e-6, 3.0, 0.25).unwrap();
        let f = feed(n);
        for config in [CircuitConfiguration::Normal, CircuitConfiguration::Reverse] {
            let circuit = ClosedCircuit::with_classifier(&classifier, &sieves(n), config).unwrap();
            let reference = reference_recycle(linear.matrix(), circuit.partition(), &f, config);
            // Exact path.
            let exact = circuit.solve(&linear, &f).unwrap();
            assert_eq!(exact.convergence.method, SolveMethod::ExactLinear);
            assert_eq!(exact.convergence.iterations, 1);
            assert_eq!(exact.convergence.contraction, None);
            assert!(exact.convergence.residual <= 1e-12);
            close(&exact.streams.recycle, reference.as_slice(), 1e-12);
            // Iterative paths on the nonlinear interface (closure) give the same fixed point.
            for accel in [Acceleration::Wegstein { q_min: -5.0, q_max: 0.0 }, Acceleration::None] {
                let opts = CircuitOptions { acceleration: accel, ..Default::default() };
                let c = circuit.clone().with_options(opts).unwrap();
                let s = c.solve(&FnMill(&mill_fn), &f).unwrap();
                assert!(s.convergence.residual <= 1e-12);
                close(&s.streams.recycle, reference.as_slice(), 1e-10);
                assert!(s.mass_balance_closure <= 1e-10, "{}", s.mass_balance_closure);
                assert!((s.circulating_load / exact.circulating_load - 1.0).abs() < 1e-10);
                println!(
                    "{config:?} {accel:?}: {} iterations, CL {:.4} %",
                    s.convergence.iterations, s.circulating_load_percent
                );
            }
            println!("{config:?}: CL {:.6} %", exact.circulating_load_percent);
        }
    }

    #[test]
    fn wegstein_is_faster_at_high_circulating_load() {
        let n = 16;
        let mill_fn = perfect_mixing(rates(n), 20.0);
        let classifier = ClassifierCurve::whiten(150e-6, 4.0, 0.3).unwrap();
        let f = feed(n);
        let circuit = ClosedCircuit::with_classifier(&classifier, &sieves(n), CircuitConfiguration::Normal).unwrap();
        let plain = circuit
            .clone()
            .with_options(CircuitOptions { acceleration: Acceleration::None, ..Default::default() })
            .unwrap()
            .solve(&FnMill(&mill_fn), &f)
            .unwrap();
        let fast = circuit.solve(&FnMill(&mill_fn), &f).unwrap();
        println!(
            "CL {:.1} %: substitution {} iterations (rho {:?}, error {:?}), Wegstein {} (rho {:?}, error {:?})",
            fast.circulating_load_percent,
            plain.convergence.iterations,
            plain.convergence.contraction,
            plain.convergence.error_estimate,
            fast.convergence.iterations,
            fast.convergence.contraction,
            fast.convergence.error_estimate
        );
        let rho = plain.convergence.contraction.unwrap();
        assert!(rho > 0.9 && rho < 1.0);
        assert!(plain.convergence.error_estimate.unwrap() > plain.convergence.residual);
        assert!(fast.circulating_load > 2.0);
        assert!(fast.convergence.iterations < plain.convergence.iterations);
        close(&fast.streams.recycle, &plain.streams.recycle, 1e-10);
        assert!(fast.mass_balance_closure <= 1e-10 && plain.mass_balance_closure <= 1e-10);
    }

    #[test]
    fn streams_are_consistent() {
        let n = 12;
        let mill_fn = perfect_mixing(rates(n), 40.0);
        let classifier = ClassifierCurve::plitt(200e-6, 2.0, 0.2).unwrap();
        let f = feed(n);
        for config in [CircuitConfiguration::Normal, CircuitConfiguration::Reverse] {
            let c = ClosedCircuit::with_classifier(&classifier, &sieves(n), config).unwrap();
            let s = c.solve(&FnMill(&mill_fn), &f).unwrap();
            let st = &s.streams;
            assert_eq!(st.fresh_feed, f);
            close(&st.mill_product, &mill_fn(&st.mill_feed).unwrap(), 1e-15);
            for i in 0..n {
                assert!((st.recycle[i] + st.product[i] - st.classifier_feed[i]).abs() <= 1e-15 * st.classifier_feed[i]);
                let mix = match config {
                    CircuitConfiguration::Normal => (st.mill_feed[i], f[i] + st.recycle[i]),
                    CircuitConfiguration::Reverse => (st.classifier_feed[i], f[i] + st.mill_product[i]),
                };
                assert!((mix.0 - mix.1).abs() <= 1e-11 * sum(&f), "{config:?} class {i}");
            }
            let total_product = sum(&st.product);
            assert!((total_product - sum(&f)).abs() <= 1e-10 * sum(&f));
            assert!(s.mass_balance_closure <= 1e-10);
            assert!((s.circulating_load - sum(&st.recycle) / sum(&f)).abs() < 1e-15 * s.circulating_load.max(1.0));
            assert!(
                (s.circulating_load_percent - 100.0 * s.circulating_load).abs() < 1e-12 * s.circulating_load_percent
            );
        }
    }

    /// Two classes, coarse and sink; the mill breaks a fraction k = 0.4 of the coarse feed into
    /// the sink; the classifier sends e = (0.8, 0.1) to the underflow; fresh feed 1 kg/s coarse.
    /// Normal: u0 = e0 (1 - k) f0 / (1 - e0 (1 - k)) = 0.48 / 0.52,
    /// u1 = e1 k (f0 + u0) / (1 - e1) = 0.04 / (0.52 * 0.9). Reverse: u0 = e0 f0 / 0.52,
    /// u1 = e1 k u0 / (1 - e1).
    #[test]
    fn two_class_circulating_load_by_hand() {
        let mill = LinearMill::from_rows(&[vec![0.6, 0.0], vec![0.4, 1.0]]).unwrap();
        let f = [1.0, 0.0];
        let normal = ClosedCircuit::new(vec![0.8, 0.1], CircuitConfiguration::Normal).unwrap();
        let reverse = ClosedCircuit::new(vec![0.8, 0.1], CircuitConfiguration::Reverse).unwrap();
        let cl_normal = 0.48 / 0.52 + 0.04 / (0.52 * 0.9);
        let cl_reverse = 0.8 / 0.52 + 0.1 * 0.4 * (0.8 / 0.52) / 0.9;
        // python3: 1.0085470085470085 and 1.606837606837607.
        assert!((cl_normal - 1.0085470085470085f64).abs() < 1e-15);
        assert!((cl_reverse - 1.606837606837607f64).abs() < 1e-15);
        for accel in [Acceleration::Wegstein { q_min: -5.0, q_max: 0.0 }, Acceleration::None] {
            for exact_linear in [true, false] {
                let opts = CircuitOptions { acceleration: accel, exact_linear, ..Default::default() };
                let s = normal.clone().with_options(opts).unwrap().solve(&mill, &f).unwrap();
                assert!((s.circulating_load - cl_normal).abs() < 1e-11, "{}", s.circulating_load);
                assert!((s.circulating_load_percent - 100.0 * cl_normal).abs() < 1e-9);
                assert!((s.streams.recycle[0] - 0.48 / 0.52).abs() < 1e-11);
                assert!(s.mass_balance_closure < 1e-10);
                let r = reverse.clone().with_options(opts).unwrap().solve(&mill, &f).unwrap();
                assert!((r.circulating_load - cl_reverse).abs() < 1e-11, "{}", r.circulating_load);
                assert!((r.streams.recycle[0] - 0.8 / 0.52).abs() < 1e-11);
                assert!(r.mass_balance_closure < 1e-10);
                // Product = fresh feed in total, all of it fines (the sink) or coarse overflow.
                let p0 = (1.0 - 0.8) * 1.0 / 0.52; // overflow of the coarse class: (1 - e0) (f0 + u0)
                assert!((s.streams.product[0] - p0 * 0.6).abs() < 1e-11);
            }
        }
    }

    #[test]
    fn non_grinding_mill_with_perfect_classifier_does_not_converge() {
        // The mill grinds nothing in the coarsest class; the classifier returns all of it.
        let n = 6;
        let mut r = rates(n);
        r[0] = 0.0;
        let mill_fn = perfect_mixing(r, 30.0);
        let linear = LinearMill::from_linear_mill(&FnMill(&mill_fn), n).unwrap();
        let mut partition = vec![0.0; n];
        partition[0] = 1.0;
        partition[1] = 0.5;
        let f = feed(n);
        for config in [CircuitConfiguration::Normal, CircuitConfiguration::Reverse] {
            let circuit = ClosedCircuit::new(partition.clone(), config).unwrap();
            for accel in [Acceleration::Wegstein { q_min: -5.0, q_max: 0.0 }, Acceleration::None] {
                let opts = CircuitOptions { acceleration: accel, ..Default::default() };
                let c = circuit.clone().with_options(opts).unwrap();
                for err in [c.solve(&linear, &f).unwrap_err(), c.solve(&FnMill(&mill_fn), &f).unwrap_err()] {
                    match err {
                        PbmError::NoConvergence(msg) => {
                            assert!(msg.contains("grows without bound"), "{msg}");
                            println!("{config:?} {accel:?}: {msg}");
                        }
                        e => panic!("unexpected {e:?}"),
                    }
                }
            }
            // Also caught by the iteration limit alone.
            let opts = CircuitOptions { stall_window: 100_000, max_iterations: 300, ..Default::default() };
            let c = circuit.clone().with_options(opts).unwrap();
            assert!(matches!(c.solve(&FnMill(&mill_fn), &f), Err(PbmError::NoConvergence(_))));
        }
        // Without coarse material in the fresh feed the same circuit has a steady state (the
        // linear system is singular, the iteration solves it).
        let mut fine_feed = f.clone();
        fine_feed[0] = 0.0;
        let s =
            ClosedCircuit::new(partition, CircuitConfiguration::Normal).unwrap().solve(&linear, &fine_feed).unwrap();
        assert_eq!(s.convergence.method, SolveMethod::Wegstein);
        assert_eq!(s.streams.recycle[0], 0.0);
        assert!(s.mass_balance_closure < 1e-10);
    }

    #[test]
    fn nonlinear_mill_converges() {
        // Breakage slows down as the mill is loaded (rates divided by 1 + total feed / 500 kg/s).
        let n = 14;
        let base = rates(n);
        let mill = FnMill(move |f: &[f64]| {
            let load = 1.0 + f.iter().sum::<f64>() / 500.0;
            perfect_mixing(base.iter().map(|r| r / load).collect(), 60.0)(f)
        });
        let classifier = ClassifierCurve::whiten_fish_hook(250e-6, 3.5, 0.4, 0.2).unwrap();
        let f = feed(n);
        for config in [CircuitConfiguration::Normal, CircuitConfiguration::Reverse] {
            let c = ClosedCircuit::with_classifier(&classifier, &sieves(n), config).unwrap();
            let s = c.solve(&mill, &f).unwrap();
            assert!(s.convergence.residual <= 1e-12);
            assert!(s.mass_balance_closure <= 1e-10);
            // The fixed point: one more pass changes nothing.
            let again = c.evaluate(&mill, &f, &s.streams.recycle).unwrap();
            close(&again.recycle, &s.streams.recycle, 1e-11);
            println!(
                "nonlinear {config:?}: {} iterations, CL {:.3} %",
                s.convergence.iterations, s.circulating_load_percent
            );
        }
    }

    #[test]
    fn validation() {
        assert!(ClosedCircuit::new(vec![], CircuitConfiguration::Normal).is_err());
        assert!(ClosedCircuit::new(vec![0.5, 1.2], CircuitConfiguration::Normal).is_err());
        let c = ClosedCircuit::new(vec![0.5, 0.1], CircuitConfiguration::Normal).unwrap();
        let mill = LinearMill::from_rows(&[vec![0.6, 0.0], vec![0.4, 1.0]]).unwrap();
        assert!(c.solve(&mill, &[1.0]).is_err());
        assert!(c.solve(&mill, &[0.0, 0.0]).is_err());
        assert!(c.solve(&mill, &[-1.0, 2.0]).is_err());
        assert!(c.solve(&mill, &[f64::NAN, 2.0]).is_err());
        let bad = |o: CircuitOptions| c.clone().with_options(o).is_err();
        assert!(bad(CircuitOptions { tolerance: 0.0, ..Default::default() }));
        assert!(bad(CircuitOptions { max_iterations: 0, ..Default::default() }));
        assert!(bad(CircuitOptions { stall_window: 1, ..Default::default() }));
        assert!(bad(CircuitOptions {
            acceleration: Acceleration::Wegstein { q_min: -5.0, q_max: 1.0 },
            ..Default::default()
        }));
        assert!(bad(CircuitOptions {
            acceleration: Acceleration::Wegstein { q_min: 0.5, q_max: 0.0 },
            ..Default::default()
        }));
        // Transfer matrices must conserve mass, be square and non-negative.
        assert!(LinearMill::from_rows(&[vec![0.6, 0.0], vec![0.3, 1.0]]).is_err());
        assert!(LinearMill::from_rows(&[vec![1.2, 0.0], vec![-0.2, 1.0]]).is_err());
        assert!(LinearMill::from_rows(&[vec![1.0, 0.0], vec![0.0]]).is_err());
        // A mill returning the wrong number of classes or a NaN is an input error.
        let short = FnMill(|_: &[f64]| Ok(vec![1.0]));
        assert!(matches!(c.solve(&short, &[1.0, 0.0]), Err(PbmError::Invalid(_))));
        let nan = FnMill(|_: &[f64]| Ok(vec![f64::NAN, 1.0]));
        assert!(matches!(c.solve(&nan, &[1.0, 0.0]), Err(PbmError::Invalid(_))));
        // Trait objects work.
        let boxed: Box<dyn Mill> = Box::new(mill);
        assert!(c.solve(&boxed, &[1.0, 0.0]).is_ok());
    }
}
