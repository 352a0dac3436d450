//! Breakage rates from the mechanistic model: first-order rates `k_i` from simulated
//! disappearance plots (M-19) of narrow-size feeds, as the published study did per class, the
//! Austin selection function (M-18) fitted to them, and the effective breakage function, so
//! that the rates feed the population-balance mills (`comminute pbm continuous | circuit`).

use comminute_breakage::fit::common::{
    ParamEstimate, estimates, exp_pos, least_squares_multistart, logistic, logit, physical_stats, r_squared,
};
use comminute_core::CoreError;
use comminute_pbm::backcalc::{M19_MAX_TIME_S, M19_MIN_REMAINING, first_order_rate};
use comminute_pbm::selection::Austin;
use serde::Serialize;

use crate::error::{MechError, Result};
use crate::model::{MechanisticModel, SolverStats};

/// How the disappearance plot of each class is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateOptions {
    /// Number of sampled times after `t = 0`.
    pub points: usize,
    /// Latest time (s); M-19's 30 min by default. Sampling stops at `3 / k0` (5 % left at the
    /// initial rate `k0`) when that comes first; the interval between samples is the power of
    /// two seconds at or below `t_end / points`.
    pub max_time_s: f64,
}

impl Default for RateOptions {
    fn default() -> Self {
        Self { points: 15, max_time_s: M19_MAX_TIME_S }
    }
}

/// The first-order rate of one class from a simulated narrow-size batch test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassRate {
    /// Class number (1 = coarsest).
    pub class: usize,
    /// Upper and lower sieve of the class (m).
    pub upper_m: f64,
    /// Lower sieve (m).
    pub lower_m: f64,
    /// Representative size (m).
    pub size_m: f64,
    /// Rate from the disappearance plot, M-19 (1/s).
    pub rate_per_s: f64,
    /// Its standard error (1/s).
    pub std_error_per_s: Option<f64>,
    /// R^2 of the disappearance plot.
    pub r2: f64,
    /// Points used in the fit (M-19 stops at 10 % left or 30 min).
    pub points_used: usize,
    /// Disappearance rate of virgin particles at `t = 0` (1/s).
    pub initial_rate_per_s: f64,
    /// Sampled times (s) of the disappearance plot, starting at 0.
    pub times_s: Vec<f64>,
    /// Fraction of the feed class left at each time, `w_i(t) / w_i(0)`.
    pub remaining: Vec<f64>,
    /// Effective breakage function at `t = 0` in the no-self-appearance form: the fraction of
    /// the mass leaving this class that lands in each class (all classes, sink last; zero down
    /// to and including this class).
    pub breakage_function: Vec<f64>,
    /// Integration statistics of this class's simulation.
    pub stats: SolverStats,
}

/// Rates of the breakable classes `classes` (0-based indices; all classes but the sink when
/// `None`), one narrow-size batch simulation each.
pub fn class_rates(model: &MechanisticModel, classes: Option<&[usize]>, opts: &RateOptions) -> Result<Vec<ClassRate>> {
    let n = model.sieves().n_classes();
    let all: Vec<usize> = (0..n - 1).collect();
    let list = classes.unwrap_or(&all);
    list.iter().map(|&i| class_rate(model, i, opts)).collect()
}

/// The rate of one class (0-based index `i`, not the sink).
pub fn class_rate(model: &MechanisticModel, i: usize, opts: &RateOptions) -> Result<ClassRate> {
    let sieves = model.sieves();
    let n = sieves.n_classes();
    if i + 1 >= n {
        return Err(CoreError::OutOfRange {
            what: "class index for a rate (the sink does not break)".into(),
            value: i as f64,
            min: 0.0,
            max: (n - 2) as f64,
        }
        .into());
    }
    if opts.points < 2 {
        return Err(MechError::Integration("a disappearance plot needs at least 2 points".into()));
    }
    let mut feed = vec![0.0; n];
    feed[i] = 1.0;
    let d0 = model.initial_rates(&feed)?;
    let k0 = (-d0[i]).max(0.0);
    let leaving: f64 = d0.iter().skip(i + 1).sum();
    let breakage_function: Vec<f64> =
        (0..n).map(|m| if m > i && leaving > 0.0 { d0[m].max(0.0) / leaving } else { 0.0 }).collect();
    // Sample until about 5 % would be left at the initial rate, within 30 min.
    // The interval between samples is a power of two seconds (so that the integrator's
    // power-of-two steps reach every sample without extra short steps).
    let t_end = if k0 > 0.0 { (3.0 / k0).min(opts.max_time_s) } else { opts.max_time_s };
    let interval = (t_end / opts.points as f64).log2().floor().exp2();
    let times: Vec<f64> = (0..=opts.points).map(|k| interval * k as f64).collect();
    let sim = model.simulate(&feed, &times)?;
    let remaining: Vec<f64> = sim.retained.iter().map(|w| w[i].max(0.0)).collect();
    let fit = first_order_rate(&times, &remaining).map_err(|e| {
        MechError::Integration(format!(
            "class {} (more than {} % must be left at the first sample, {} s): {e}",
            i + 1,
            100.0 * M19_MIN_REMAINING,
            times[1]
        ))
    })?;
    Ok(ClassRate {
        class: i + 1,
        upper_m: sieves.upper(i),
        lower_m: sieves.lower(i).unwrap_or(0.0),
        size_m: sieves.representative_size(i),
        rate_per_s: fit.rate_per_s,
        std_error_per_s: fit.std_error,
        r2: fit.r2,
        points_used: fit.points_used,
        initial_rate_per_s: k0,
        times_s: times,
        remaining,
        breakage_function,
        stats: sim.stats,
    })
}

/// Austin's selection function M-18 fitted to rates `k_i` at sizes `d_i`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AustinRateFit {
    /// `S1` (1/min): the rate at 1 mm without the nipping correction.
    pub s1_per_min: ParamEstimate,
    /// Exponent `a`.
    pub a: ParamEstimate,
    /// `mu` (mm): size where the correction halves the rate.
    pub mu_mm: ParamEstimate,
    /// Exponent `Lambda`.
    pub lambda: ParamEstimate,
    /// R^2 of `ln k`.
    pub r2_ln: f64,
    /// Size of the maximum rate (mm), when `0 < a < Lambda` and it lies within the fitted sizes
    /// (otherwise the rates rise or fall over the whole range and `mu`, `Lambda` only describe
    /// the curvature).
    pub size_of_max_mm: Option<f64>,
    /// Points used (positive rates).
    pub n: usize,
    /// `mu` or `Lambda` ended at a bound of the fit (`mu` in `[d_min / 2, 10 d_max]`, `Lambda`
    /// in `[0.5, 10]`): the rates show no maximum and the nipping term is not identified; the
    /// bounded parameter then has no standard error.
    pub at_bound: bool,
}

impl AustinRateFit {
    /// The fitted selection function (SI).
    pub fn model(&self) -> Result<Austin> {
        Ok(Austin::new(self.s1_per_min.value / 60.0, self.a.value, self.mu_mm.value * 1e-3, self.lambda.value)?)
    }
}

/// Least-squares fit of M-18, `k = S1 (d / 1 mm)^a / (1 + (d / mu)^Lambda)`, to `ln k` over
/// the positive rates (`d_m` in m, `rate_per_s` in 1/s), with `mu` kept within
/// `[d_min / 2, 10 d_max]` and `Lambda` within `[0.5, 10]` (see [`AustinRateFit::at_bound`]).
/// Needs at least 5 positive rates; standard errors are the linearised ones of the fit layer.
pub fn fit_austin_rates(d_m: &[f64], rate_per_s: &[f64]) -> Result<AustinRateFit> {
    if d_m.len() != rate_per_s.len() {
        return Err(CoreError::LengthMismatch {
            what: "rates (one per size)".into(),
            expected: d_m.len(),
            got: rate_per_s.len(),
        }
        .into());
    }
    let pts: Vec<(f64, f64)> = d_m
        .iter()
        .zip(rate_per_s)
        .filter(|(d, k)| d.is_finite() && **d > 0.0 && k.is_finite() && **k > 0.0)
        .map(|(&d, &k)| (d / 1e-3, (k * 60.0).ln()))
        .collect();
    if pts.len() < 5 {
        return Err(CoreError::InsufficientData(format!(
            "an Austin fit (M-18) of the rates needs at least 5 positive rates, got {}",
            pts.len()
        ))
        .into());
    }
    let model_ln = |th: &[f64], d: f64| th[0].ln() + th[1] * d.ln() - (1.0 + (d / th[2]).powf(th[3])).ln();
    let d_lo = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let d_hi = pts.iter().map(|p| p.0).fold(0.0, f64::max);
    // Bounded parameters: mu in [d_min / 2, 10 d_max] (outside it the nipping term is not
    // identifiable from the data), Lambda in [0.5, 10].
    let (mu_lo, mu_hi) = (0.5 * d_lo, 10.0 * d_hi);
    let (lam_lo, lam_hi) = (0.5, 10.0);
    let to_phys = |u: &[f64]| {
        vec![
            exp_pos(u[0]),
            u[1],
            mu_lo * (mu_hi / mu_lo).powf(logistic(u[2])),
            lam_lo + (lam_hi - lam_lo) * logistic(u[3]),
        ]
    };
    let resid_u = |u: &[f64]| {
        let th = to_phys(u);
        pts.iter().map(|&(d, y)| model_ln(&th, d) - y).collect::<Vec<f64>>()
    };
    let (kmax_d, kmax_y) =
        pts.iter().copied().fold((1.0, f64::NEG_INFINITY), |acc, p| if p.1 > acc.1 { p } else { acc });
    let mut starts = Vec::new();
    for &a in &[0.5, 1.0, 1.5] {
        for &lam in &[1.5, 2.5, 4.0] {
            for &mu_f in &[1.0, 2.0, 4.0] {
                let mu = (kmax_d * mu_f).clamp(mu_lo * 1.01, mu_hi * 0.99);
                let s1 = kmax_y.exp() * (1.0 + (kmax_d / mu).powf(lam)) / kmax_d.powf(a);
                starts.push(vec![
                    s1.ln(),
                    a,
                    logit((mu / mu_lo).ln() / (mu_hi / mu_lo).ln()),
                    logit((lam - lam_lo) / (lam_hi - lam_lo)),
                ]);
            }
        }
    }
    let sol = least_squares_multistart(&starts, &resid_u, None)?;
    let th = to_phys(&sol.x);
    let at_bound = |v: f64, lo: f64, hi: f64| v <= lo * 1.001 || v >= hi * 0.999;
    let mu_bound = at_bound(th[2], mu_lo, mu_hi);
    let lam_bound = at_bound(th[3], lam_lo, lam_hi);
    let resid_phys = |t: &[f64]| pts.iter().map(|&(d, y)| model_ln(t, d) - y).collect::<Vec<f64>>();
    let stats = physical_stats(&th, &[true, true, !mu_bound, !lam_bound], &resid_phys);
    let est = estimates(&th, &stats);
    let ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
    let austin = Austin::new(th[0] / 60.0, th[1], th[2] * 1e-3, th[3]).map_err(MechError::from)?;
    Ok(AustinRateFit {
        s1_per_min: est[0],
        a: est[1],
        mu_mm: est[2],
        lambda: est[3],
        r2_ln: r_squared(stats.ssr, &ys),
        size_of_max_mm: austin.size_of_maximum().map(|d| d * 1e3).filter(|&d| d >= d_lo && d <= d_hi),
        n: pts.len(),
        at_bound: mu_bound || lam_bound,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn austin_fit_recovers_parameters() {
        let truth = Austin::new(0.8 / 60.0, 0.9, 3.0e-3, 2.6).unwrap();
        let d: Vec<f64> = (0..13).map(|k| 0.09e-3 * 2f64.powf(0.5 * k as f64)).collect();
        let k: Vec<f64> = d.iter().map(|&x| truth.rate(x)).collect();
        let f = fit_austin_rates(&d, &k).unwrap();
        assert!((f.s1_per_min.value - 0.8).abs() < 1e-5, "{f:?}");
        assert!((f.a.value - 0.9).abs() < 1e-6);
        assert!((f.mu_mm.value - 3.0).abs() < 1e-5);
        assert!((f.lambda.value - 2.6).abs() < 1e-5);
        assert!(f.r2_ln > 1.0 - 1e-10);
        let dmax = truth.size_of_maximum().unwrap() * 1e3;
        assert!((f.size_of_max_mm.unwrap() - dmax).abs() < 1e-4);
    }

    #[test]
    fn austin_fit_needs_five_rates() {
        assert!(fit_austin_rates(&[1e-3, 2e-3, 3e-3, 4e-3], &[1.0, 1.0, 1.0, 1.0]).is_err());
        assert!(fit_austin_rates(&[1e-3, 2e-3], &[1.0]).is_err());
    }
}
