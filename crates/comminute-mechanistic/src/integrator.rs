//! Time integration of the mechanistic model: TR-BDF2, an L-stable, second-order, one-step
//! method (a trapezoidal stage to `t + gamma dt`, then a BDF2 stage, `gamma = 2 - sqrt 2`).
//!
//! Why implicit: each class's survivors are re-sorted at its capture rate `C_i` (up to several
//! per second for coarse classes) while the quantities of interest change at the breakage rate
//! `k_i`, 10-1000 times slower; an explicit method would be limited to steps of about `1 / C_i`.
//!
//! The structure makes the implicit stages cheap. The right-hand side of class `i` is
//! `L_i Phi_i + F_i(0) h_i`, with `L_i` constant (survivors' matrix minus capture) and `h_i` the
//! arrivals, which depend on the coarser classes (already solved in the stage, classes being
//! processed from coarse to fine) and, through the self-appearance `b_ii`, linearly on `Phi_i`
//! (a rank-one term handled by Sherman-Morrison). Both stages of TR-BDF2 use the same matrix
//! `(I - d dt L_i)`, `d = gamma / 2`, whose inverse is computed once per step size and class and
//! cached. The t10 of the breakage functions (which depends on the current distributions through
//! M-13) is taken from the start of each stage (`y_n` for the trapezoidal stage, the stage value
//! for the BDF2 stage): the same columns serve the parent's loss and every class's gain, so mass
//! is conserved exactly.
//!
//! Step sizes: powers of two seconds, `dt = 2^m`; `m` changes by one at a time under control of
//! the embedded third-order error estimate of Hosea & Shampine (1996), filtered by
//! `(I - d dt L_i)^-1` to keep stiff components from inflating it; a step is accepted when the
//! RMS of `err / (atol + rtol |y|)` is at most 1, and the step doubles when it is below 0.1.
//! Output times are reached exactly by the binary expansion of the time left, so every step size
//! is a power of two and the stage matrices are computed once per model and size, then shared
//! by all its simulations.

#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use nalgebra034::DMatrix;

use serde::Serialize;

use crate::error::{MechError, Result};

/// Statistics of one time integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SolverStats {
    /// Right-hand-side evaluations.
    pub evaluations: u64,
    /// Accepted steps.
    pub accepted_steps: u64,
    /// Rejected steps.
    pub rejected_steps: u64,
}

/// The result of a batch simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BatchResult {
    /// Output times (s).
    pub times_s: Vec<f64>,
    /// Mass fraction retained in each class (sink last) at each output time.
    pub retained: Vec<Vec<f64>>,
    /// Integration statistics.
    pub stats: SolverStats,
}

/// The tolerances and the largest step of an integration.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepControl {
    /// Absolute tolerance (mass fractions).
    pub(crate) atol: f64,
    /// Relative tolerance.
    pub(crate) rtol: f64,
    /// Largest time step (s).
    pub(crate) max_step_s: f64,
}

/// `out = A x` for a row-major square matrix `a`.
pub(crate) fn mat_vec(a: &[f64], x: &[f64], out: &mut [f64]) {
    let k = x.len();
    for (o, row) in out.iter_mut().zip(a.chunks_exact(k)) {
        *o = row.iter().zip(x).map(|(p, q)| p * q).sum();
    }
}

/// What the integrator needs of a model (the mechanistic model implements it): its classes and
/// their state layout, the linear part `L_i` and the virgin CDF `F_i(0)` of each class, the
/// breakage terms and the cache of the stage matrices. The integrator knows the model only
/// through this, so that the model's module depends on this one and not the other way round.
pub(crate) trait StageSystem {
    /// Number of size classes (the sink included).
    fn n(&self) -> usize;
    /// Offset of each breakable class's block in the state vector.
    fn offsets(&self) -> &[usize];
    /// Length of class `i`'s block.
    fn class_len(&self, i: usize) -> usize;
    /// `L_i` of class `i`, row-major.
    fn linear_operator(&self, i: usize) -> &[f64];
    /// Virgin CDF of class `i` on its grid.
    fn virgin_cdf(&self, i: usize) -> &[f64];
    /// Retained mass fractions of the state `y`.
    fn retained(&self, y: &[f64]) -> Vec<f64>;
    /// The t10 interpolation weights of every bin of every class from the state `y`.
    fn t10_columns(&self, y: &[f64], first: usize, cols: &mut [Vec<(usize, f64)>]);
    /// Right-hand side at `y` with given breakage-function columns.
    fn rhs_with(&self, y: &[f64], cols: &[Vec<(usize, f64)>], dy: &mut [f64], h: &mut [f64], first: usize);
    /// Breakage of class `i` added to the arrivals `h`; returns the self-appearance rate.
    fn breakage_of(&self, i: usize, phi: &[f64], cols: &[(usize, f64)], h: &mut [f64]) -> f64;
    /// The vector `s` with `s . phi` = the self-appearance rate of class `i`.
    fn self_appearance_vector(&self, i: usize, cols: &[(usize, f64)], s: &mut [f64]);
    /// Tolerances and largest step.
    fn step_control(&self) -> StepControl;
    /// The stage matrices of each step size, shared by every simulation of the model.
    fn level_cache(&self) -> &LevelCache;
}

const SQRT2: f64 = std::f64::consts::SQRT_2;
/// `d = gamma / 2 = 1 - 1/sqrt 2`.
const D: f64 = 1.0 - 0.5 * SQRT2;
/// Trapezoidal weight of the BDF2 stage, `w = sqrt 2 / 4`.
const W: f64 = 0.25 * SQRT2;
/// Embedded third-order weights (Hosea & Shampine 1996).
const BH: [f64; 3] = [(1.0 - W) / 3.0, (3.0 * W + 1.0) / 3.0, D / 3.0];

/// Per-step-size data: for each breakable class, `P_i = (I - d dt L_i)^-1` and `u_i = P_i F_i(0)`.
#[derive(Debug)]
pub(crate) struct Level {
    p: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
}

fn build_level<S: StageSystem + ?Sized>(model: &S, dt: f64) -> Result<Level> {
    let nb = model.n() - 1;
    let mut p = vec![Vec::new(); nb];
    let mut u = vec![Vec::new(); nb];
    for i in 0..nb {
        let k = model.class_len(i);
        let l = model.linear_operator(i);
        let a = DMatrix::from_fn(k, k, |r, c| if r == c { 1.0 } else { 0.0 } - D * dt * l[r * k + c]);
        let inv =
            a.try_inverse().ok_or_else(|| MechError::Integration(format!("singular stage matrix, class {}", i + 1)))?;
        let mut pi = vec![0.0; k * k];
        for r in 0..k {
            for c in 0..k {
                pi[r * k + c] = inv[(r, c)];
            }
        }
        let mut ui = vec![0.0; k];
        mat_vec(&pi, model.virgin_cdf(i), &mut ui);
        p[i] = pi;
        u[i] = ui;
    }
    Ok(Level { p, u })
}

/// Scratch space of one integration.
struct Work {
    cols: Vec<Vec<(usize, f64)>>,
    h: Vec<f64>,
    a: Vec<f64>,
    s: Vec<f64>,
}

/// Solves the implicit stage `z = r + d dt f(z)` class by class (coarse to fine), with the
/// breakage columns in `w.cols`; writes `z` and `f(z)`.
#[allow(clippy::too_many_arguments)]
fn stage<S: StageSystem + ?Sized>(
    model: &S,
    lvl: &Level,
    dt: f64,
    first: usize,
    r: &[f64],
    z: &mut [f64],
    f: &mut [f64],
    w: &mut Work,
) {
    let n = model.n();
    let cdt = D * dt;
    w.h.fill(0.0);
    let offs = model.offsets();
    for i in first..n - 1 {
        let k = model.class_len(i);
        let off = offs[i];
        let (p, u) = (&lvl.p[i], &lvl.u[i]);
        let a = &mut w.a[..k];
        mat_vec(p, &r[off..off + k], a);
        let hx = w.h[i];
        for (ag, ug) in a.iter_mut().zip(u) {
            *ag += cdt * hx * ug;
        }
        let s = &mut w.s[..k];
        model.self_appearance_vector(i, &w.cols[i], s);
        let sa: f64 = s.iter().zip(a.iter()).map(|(x, y)| x * y).sum();
        let su: f64 = s.iter().zip(u).map(|(x, y)| x * y).sum();
        let sz = sa / (1.0 - cdt * su);
        let zi = &mut z[off..off + k];
        for g in 0..k {
            zi[g] = a[g] + cdt * sz * u[g];
        }
        // Arrivals in the finer classes from this class's breakage, and its own total.
        let own = model.breakage_of(i, zi, &w.cols[i], &mut w.h);
        let hi = hx + own;
        let fi = &mut f[off..off + k];
        mat_vec(model.linear_operator(i), zi, fi);
        for (fg, f0) in fi.iter_mut().zip(model.virgin_cdf(i)) {
            *fg += hi * f0;
        }
    }
    let last = z.len() - 1;
    z[last] = r[last] + cdt * w.h[n - 1];
    f[last] = w.h[n - 1];
}

/// The step-size level cache of a model: `P_i` and `u_i` for `dt = 2^m` s, built on first use
/// and shared by every simulation of the model (and every thread).
#[derive(Debug, Default)]
pub(crate) struct LevelCache {
    levels: Mutex<HashMap<i32, Arc<Level>>>,
}

impl LevelCache {
    fn get<S: StageSystem + ?Sized>(&self, model: &S, m: i32) -> Result<Arc<Level>> {
        if let Some(l) = self.levels.lock().map_err(|_| poisoned())?.get(&m) {
            return Ok(l.clone());
        }
        let l = Arc::new(build_level(model, (m as f64).exp2())?);
        self.levels.lock().map_err(|_| poisoned())?.insert(m, l.clone());
        Ok(l)
    }
}

fn poisoned() -> MechError {
    MechError::Integration("the step-size cache was poisoned by a panic in another thread".into())
}

/// Smallest and largest step exponents: `dt` from 2^-24 s (60 ns) to 2^12 s.
const M_MIN: i32 = -24;
const M_MAX: i32 = 12;

/// The most steps an integration may take at its largest step size to reach the last output
/// time (about 37 days of grinding at the default largest step of 32 s; a step takes some 0.1 ms).
pub(crate) const MAX_STEPS: u64 = 100_000;

/// Integrates from the initial state `y0` to each output time; returns the retained fractions.
///
/// Steps are powers of two seconds, so that the stage matrices are shared by all simulations;
/// the last steps before an output time are the binary expansion of what is left (down to
/// 2^-24 s; a remainder below that is skipped).
pub(crate) fn integrate<S: StageSystem + ?Sized>(
    model: &S,
    y0: Vec<f64>,
    first: usize,
    times_s: &[f64],
) -> Result<BatchResult> {
    let n = model.n();
    let len = y0.len();
    let disc = model.step_control();
    let cache = model.level_cache();
    let mut w = Work { cols: vec![Vec::new(); n - 1], h: vec![0.0; n], a: vec![0.0; len], s: vec![0.0; len] };
    let mut stats = SolverStats::default();
    let mut y = y0;
    let (mut f1, mut f2, mut f3) = (vec![0.0; len], vec![0.0; len], vec![0.0; len]);
    let (mut r, mut z2, mut z3, mut err) = (vec![0.0; len], vec![0.0; len], vec![0.0; len], vec![0.0; len]);
    let mut retained = Vec::with_capacity(times_s.len());
    let m_cap = (disc.max_step_s.log2().floor() as i32).clamp(M_MIN, M_MAX);
    // Even at the largest step the last output time must be reached in a bounded number of
    // steps (an output time of 2^32 min would otherwise run for days).
    let t_last = times_s.last().copied().unwrap_or(0.0);
    let least_steps = t_last / f64::from(m_cap).exp2();
    if least_steps > MAX_STEPS as f64 {
        return Err(MechError::Integration(format!(
            "the last output time, {t_last:.6e} s ({:.4e} min), needs at least {least_steps:.3e} steps of the largest \
             step ({} s, from max_step_s = {} s), more than the limit of {MAX_STEPS}: shorten the grind (a batch grind \
             within {:.0} days) or raise max_step_s",
            t_last / 60.0,
            f64::from(m_cap).exp2(),
            disc.max_step_s,
            MAX_STEPS as f64 * f64::from(m_cap).exp2() / 86400.0
        )));
    }
    // Initial step: a small fraction of the fastest disappearance time of the feed.
    let mut m = {
        let mut h = vec![0.0; n];
        model.t10_columns(&y, first, &mut w.cols);
        model.rhs_with(&y, &w.cols, &mut f1, &mut h, first);
        let wr = model.retained(&y);
        let dr = model.retained(&f1);
        let kmax = wr.iter().zip(&dr).filter(|(w, _)| **w > 1e-12).map(|(w, d)| (-d / w).max(0.0)).fold(0.0, f64::max);
        let dt0 = if kmax > 0.0 { 0.02 / kmax } else { disc.max_step_s };
        (dt0.log2().floor() as i32).clamp(M_MIN, m_cap)
    };
    let mut t = 0.0f64;
    for &t_out in times_s {
        loop {
            let left = t_out - t;
            if left <= (M_MIN as f64).exp2() {
                break;
            }
            // The step: the controlled size, or the largest power of two that fits.
            let m_fit = (left.log2().floor() as i32).min(M_MAX);
            let ms = m.min(m_fit).min(m_cap);
            let dt = (ms as f64).exp2();
            let lvl = cache.get(model, ms)?;
            // Stage 1: f(y_n), columns from y_n.
            model.t10_columns(&y, first, &mut w.cols);
            model.rhs_with(&y, &w.cols, &mut f1, &mut w.h, first);
            // Stage 2 (trapezoidal): z2 = y + d dt f1 + d dt f(z2).
            for q in 0..len {
                r[q] = y[q] + D * dt * f1[q];
            }
            stage(model, &lvl, dt, first, &r, &mut z2, &mut f2, &mut w);
            // Stage 3 (BDF2): z3 = y + w dt (f1 + f2) + d dt f(z3), columns from z2.
            model.t10_columns(&z2, first, &mut w.cols);
            for q in 0..len {
                r[q] = y[q] + W * dt * (f1[q] + f2[q]);
            }
            stage(model, &lvl, dt, first, &r, &mut z3, &mut f3, &mut w);
            stats.evaluations += 3;
            // Error estimate, filtered class by class.
            for q in 0..len {
                r[q] = dt * ((W - BH[0]) * f1[q] + (W - BH[1]) * f2[q] + (D - BH[2]) * f3[q]);
            }
            let offs = model.offsets();
            for i in first..n - 1 {
                let k = model.class_len(i);
                let off = offs[i];
                mat_vec(&lvl.p[i], &r[off..off + k], &mut err[off..off + k]);
            }
            err[len - 1] = r[len - 1];
            let start = offs[first];
            let mut e2 = 0.0;
            for q in start..len {
                let sc = disc.atol + disc.rtol * y[q].abs().max(z3[q].abs());
                e2 += (err[q] / sc).powi(2);
            }
            let e = (e2 / (len - start) as f64).sqrt();
            if !e.is_finite() {
                return Err(MechError::Integration(format!("non-finite error estimate at t = {t} s")));
            }
            if e > 1.0 && ms > M_MIN {
                stats.rejected_steps += 1;
                m = ms - 1;
                continue;
            }
            stats.accepted_steps += 1;
            std::mem::swap(&mut y, &mut z3);
            t += dt;
            // Grow only from the controlled size (not from a forced short step before an output).
            if ms == m && e < 0.1 && m < m_cap {
                m += 1;
            }
            if stats.accepted_steps > 10_000_000 {
                return Err(MechError::Integration("more than 1e7 steps".into()));
            }
        }
        t = t.max(t_out);
        retained.push(model.retained(&y));
    }
    Ok(BatchResult { times_s: times_s.to_vec(), retained, stats })
}
