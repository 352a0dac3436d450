//! Residence time distributions of continuous mills with first-order grinding, MODELS.md M-26.
//!
//! A continuous mill without internal classification is a flow system with a residence time
//! distribution (RTD) `E(t)`; with first-order breakage (M-17) the product is the batch
//! solution averaged over the RTD, `p = integral_0^inf E(t) w_batch(t) dt`. The classical
//! arrangements are solved exactly, in mass fractions (or any flow unit: every operator here
//! keeps the total):
//!
//! * **perfect mixer** of mean residence time `tau` ([`perfect_mixer`]): the mass balance of
//!   the mixer, `F f_i - F p_i - W S_i p_i + W sum_{j<i} b_ij S_j p_j = 0` with hold-up
//!   `W = F tau` and contents of the product's composition (perfect mixing, no
//!   classification), divided by `F`, gives
//!   `p_i = (f_i + tau sum_{j<i} b_ij S_j p_j) / (1 + tau S_i)`, solved top-down (M-20 with
//!   `C = 1` and `q = 1 / tau`);
//! * **tanks in series** ([`tanks_in_series`]): `N` equal mixers of `tau / N` each, the product
//!   of one the feed of the next;
//! * **plug flow** ([`plug_flow`]): the batch solution at `t = tau`
//!   ([`BatchGrinding`]);
//! * **plug flow plus mixers** ([`ResidenceTimeModel::PlugFlowAndMixers`]): a plug-flow section,
//!   one large mixer and `N` small equal mixers in series. All these operators are functions of
//!   the same generator matrix, so they commute: the order of the sections does not matter.
//!
//! `b_ij` and `S_j` are in the no-self-appearance form of M-6 (`b_ii = 0`). [`tanks_in_series_rtd`]
//! gives the RTD of `N` equal tanks (the Erlang density) for reporting.

use comminute_core::CoreError;
use comminute_core::error::{in_range, positive};
use serde::{Deserialize, Serialize};

use crate::batch::BatchGrinding;
use crate::error::Result;

/// A residence time model of a continuous mill (M-26).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ResidenceTimeModel {
    /// One perfect mixer of mean residence time `tau_s` (s).
    PerfectMixer {
        /// Mean residence time (s, > 0).
        tau_s: f64,
    },
    /// `n` equal perfect mixers in series, total mean residence time `tau_s` (s).
    TanksInSeries {
        /// Total mean residence time (s, > 0).
        tau_s: f64,
        /// Number of mixers (>= 1).
        n: usize,
    },
    /// Plug flow of residence time `tau_s` (s): the batch solution at `tau_s`.
    PlugFlow {
        /// Residence time (s, >= 0).
        tau_s: f64,
    },
    /// Plug flow, then one large mixer, then `n_small` equal small mixers (any order gives the
    /// same product). Mean residence time `plug_flow_s + large_mixer_s + n_small small_mixer_s`.
    PlugFlowAndMixers {
        /// Plug-flow residence time (s, >= 0).
        plug_flow_s: f64,
        /// Mean residence time of the large mixer (s, >= 0; 0 leaves it out).
        large_mixer_s: f64,
        /// Mean residence time of each small mixer (s, >= 0).
        small_mixer_s: f64,
        /// Number of small mixers.
        n_small: usize,
    },
}

impl ResidenceTimeModel {
    /// The mean residence time (s).
    pub fn mean_residence_time_s(&self) -> f64 {
        match *self {
            Self::PerfectMixer { tau_s } | Self::TanksInSeries { tau_s, .. } | Self::PlugFlow { tau_s } => tau_s,
            Self::PlugFlowAndMixers { plug_flow_s, large_mixer_s, small_mixer_s, n_small } => {
                plug_flow_s + large_mixer_s + n_small as f64 * small_mixer_s
            }
        }
    }

    /// Checks the parameters (finite times, positive where required, `n >= 1`).
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::PerfectMixer { tau_s } => {
                positive("mean residence time", tau_s)?;
            }
            Self::TanksInSeries { tau_s, n } => {
                positive("mean residence time", tau_s)?;
                check_n(n)?;
            }
            Self::PlugFlow { tau_s } => {
                in_range("plug-flow residence time", tau_s, 0.0, f64::MAX)?;
            }
            Self::PlugFlowAndMixers { plug_flow_s, large_mixer_s, small_mixer_s, n_small } => {
                comminute_core::error::bounded_count(
                    "number of small mixers",
                    n_small,
                    comminute_core::limits::MAX_MIXERS,
                )?;
                in_range("plug-flow residence time", plug_flow_s, 0.0, f64::MAX)?;
                in_range("large-mixer residence time", large_mixer_s, 0.0, f64::MAX)?;
                in_range("small-mixer residence time", small_mixer_s, 0.0, f64::MAX)?;
            }
        }
        Ok(())
    }

    /// The product of a mill with this RTD and first-order kinetics `kinetics` (rates `S'_j`,
    /// `b'_ij` without self-appearance) for feed `feed` (mass fractions or flows per class,
    /// finite, >= 0); the total is conserved.
    pub fn product(&self, kinetics: &BatchGrinding, feed: &[f64]) -> Result<Vec<f64>> {
        self.validate()?;
        match *self {
            Self::PerfectMixer { tau_s } => perfect_mixer(kinetics, feed, tau_s),
            Self::TanksInSeries { tau_s, n } => tanks_in_series(kinetics, feed, tau_s, n),
            Self::PlugFlow { tau_s } => plug_flow(kinetics, feed, tau_s),
            Self::PlugFlowAndMixers { plug_flow_s, large_mixer_s, small_mixer_s, n_small } => {
                let mut p = plug_flow(kinetics, feed, plug_flow_s)?;
                if large_mixer_s > 0.0 {
                    p = mixer_step(kinetics, &p, large_mixer_s);
                }
                if small_mixer_s > 0.0 {
                    for _ in 0..n_small {
                        p = mixer_step(kinetics, &p, small_mixer_s);
                    }
                }
                Ok(p)
            }
        }
    }
}

/// The product of one perfect mixer of mean residence time `tau_s` (s, > 0), M-26:
/// `p_i = (f_i + tau sum_{j<i} b_ij S_j p_j) / (1 + tau S_i)` (module doc for the derivation).
pub fn perfect_mixer(kinetics: &BatchGrinding, feed: &[f64], tau_s: f64) -> Result<Vec<f64>> {
    positive("mean residence time", tau_s)?;
    crate::batch::check_feed(feed, kinetics.n())?;
    Ok(mixer_step(kinetics, feed, tau_s))
}

/// The product of `n` equal perfect mixers in series (total mean residence time `tau_s`, s,
/// > 0; `n >= 1`), each solved as [`perfect_mixer`] with `tau / n`, M-26.
pub fn tanks_in_series(kinetics: &BatchGrinding, feed: &[f64], tau_s: f64, n: usize) -> Result<Vec<f64>> {
    positive("mean residence time", tau_s)?;
    check_n(n)?;
    crate::batch::check_feed(feed, kinetics.n())?;
    let h = tau_s / n as f64;
    let mut p = feed.to_vec();
    for _ in 0..n {
        p = mixer_step(kinetics, &p, h);
    }
    Ok(p)
}

/// The product of plug flow with residence time `tau_s` (s, >= 0): the batch solution of M-17
/// at `t = tau` (Reid's method or the matrix exponential, [`BatchGrinding::solve`]), M-26.
pub fn plug_flow(kinetics: &BatchGrinding, feed: &[f64], tau_s: f64) -> Result<Vec<f64>> {
    in_range("plug-flow residence time", tau_s, 0.0, f64::MAX)?;
    Ok(kinetics.solve(feed)?.at(tau_s))
}

/// The RTD of `n` equal perfect mixers in series with total mean residence time `tau_s` (the
/// Erlang density, 1/s) at time `t_s` (s):
/// `E(t) = (n / tau)^n t^(n-1) exp(-n t / tau) / (n - 1)!`, evaluated in logarithms (no overflow
/// for large `n`). `E = 0` for `t < 0`; `n = 1` gives `exp(-t / tau) / tau`. Its integral is 1
/// and its mean `tau` (tested). Returns NaN for invalid `tau_s` or `n = 0`.
pub fn tanks_in_series_rtd(t_s: f64, tau_s: f64, n: usize) -> f64 {
    if n == 0 || !(tau_s.is_finite() && tau_s > 0.0) || t_s.is_nan() {
        return f64::NAN;
    }
    if t_s < 0.0 {
        return 0.0;
    }
    let nf = n as f64;
    let rate = nf / tau_s;
    if t_s == 0.0 {
        return if n == 1 { rate } else { 0.0 };
    }
    let ln_fact: f64 = (2..n).map(|k| (k as f64).ln()).sum();
    (nf * rate.ln() + (nf - 1.0) * t_s.ln() - rate * t_s - ln_fact).exp()
}

/// One mixer, `p_i = (f_i + h sum_{j<i} b_ij S_j p_j) / (1 + h S_i)` (inputs already checked).
fn mixer_step(kinetics: &BatchGrinding, feed: &[f64], h: f64) -> Vec<f64> {
    let s = kinetics.rates();
    let b = kinetics.breakage();
    let n = feed.len();
    let mut p = vec![0.0; n];
    for i in 0..n {
        let gain: f64 = (0..i).map(|j| b[i][j] * s[j] * p[j]).sum();
        p[i] = (feed[i] + h * gain) / (1.0 + h * s[i]);
    }
    p
}

fn check_n(n: usize) -> Result<()> {
    if n == 0 {
        return Err(CoreError::InsufficientData("tanks in series need at least one mixer".into()).into());
    }
    comminute_core::error::bounded_count("number of mixers in series", n, comminute_core::limits::MAX_MIXERS)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuous::PerfectMixingMill;
    use comminute_breakage::matrix::{BreakageMatrix, KlimpelAustin};
    use comminute_core::SieveSeries;
    use proptest::prelude::*;

    fn problem(n: usize) -> BatchGrinding {
        let s = SieveSeries::geometric(4.75e-3, std::f64::consts::SQRT_2, n).unwrap();
        let b =
            BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.6, gamma: 1.0, beta: 4.0, delta: 0.0 })
                .unwrap();
        let sel = crate::selection::Austin::new(0.5 / 60.0, 1.0, 3e-3, 2.5).unwrap();
        let rates = crate::selection::Selection::Austin(sel).rates(&s);
        BatchGrinding::from_breakage(&rates, &b).unwrap()
    }

    fn feed(n: usize) -> Vec<f64> {
        let mut f = vec![0.0; n];
        f[0] = 0.5;
        f[1] = 0.3;
        f[3] = 0.2;
        f
    }

    #[test]
    fn one_mixer_by_hand() {
        // Two classes: p1 = 1 / (1 + tau S1), p2 = tau S1 p1.
        let k = BatchGrinding::new(vec![0.02, 0.0], vec![vec![0.0, 0.0], vec![1.0, 0.0]]).unwrap();
        let p = perfect_mixer(&k, &[1.0, 0.0], 150.0).unwrap();
        assert!((p[0] - 0.25).abs() < 1e-15);
        assert!((p[1] - 0.75).abs() < 1e-15);
        // Two tanks of 75 s: p1 = 1 / (1 + 1.5)^2 = 0.16.
        let p2 = tanks_in_series(&k, &[1.0, 0.0], 150.0, 2).unwrap();
        assert!((p2[0] - 0.16).abs() < 1e-15);
        assert!((p2[1] - 0.84).abs() < 1e-15);
    }

    #[test]
    fn one_tank_is_the_perfect_mixing_mill() {
        let k = problem(12);
        let f = feed(12);
        let tau = 4.0 * 60.0;
        let p = tanks_in_series(&k, &f, tau, 1).unwrap();
        let mill = PerfectMixingMill::from_kinetics(k.clone(), vec![1.0; 12]).unwrap();
        let ss = mill.steady_state(&f, 1.0 / tau).unwrap();
        for (i, (a, b)) in p.iter().zip(&ss.product_kg_s).enumerate() {
            assert!((a - b).abs() < 1e-14, "class {}", i + 1);
        }
        assert!((ss.residence_time_s - tau).abs() < 1e-10);
    }

    #[test]
    fn many_tanks_approach_plug_flow() {
        let k = problem(12);
        let f = feed(12);
        let tau = 6.0 * 60.0;
        let plug = plug_flow(&k, &f, tau).unwrap();
        let dist = |p: &[f64]| p.iter().zip(&plug).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let d1 = dist(&tanks_in_series(&k, &f, tau, 1).unwrap());
        let d10 = dist(&tanks_in_series(&k, &f, tau, 10).unwrap());
        let d200 = dist(&tanks_in_series(&k, &f, tau, 200).unwrap());
        assert!(d200 < 1e-2 && d200 < d10 && d10 < d1, "d1 {d1}, d10 {d10}, d200 {d200}");
        // The gap closes like 1/N (variance tau^2/N of the Erlang RTD).
        assert!(d200 < 0.1 * d10);
    }

    #[test]
    fn mixer_product_is_the_batch_solution_averaged_over_the_rtd() {
        let k = problem(6);
        let f = feed(6);
        let tau = 120.0;
        let n = 3;
        let p = tanks_in_series(&k, &f, tau, n).unwrap();
        let sol = k.solve(&f).unwrap();
        // Simpson on [0, 30 tau], E(30 tau) for n = 3 ~ e^-90.
        let m = 6000;
        let t_end = 30.0 * tau;
        let h = t_end / m as f64;
        let mut acc = [0.0; 6];
        for k_ in 0..=m {
            let t = k_ as f64 * h;
            let wgt = if k_ == 0 || k_ == m {
                1.0
            } else if k_ % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let e = tanks_in_series_rtd(t, tau, n);
            for (a, w) in acc.iter_mut().zip(sol.at(t)) {
                *a += wgt * e * w;
            }
        }
        for i in 0..6 {
            let q = acc[i] * h / 3.0;
            assert!((q - p[i]).abs() < 1e-8, "class {}: {q} vs {}", i + 1, p[i]);
        }
    }

    #[test]
    fn erlang_rtd_integrates_to_one_with_mean_tau() {
        let tau = 300.0;
        for n in [1usize, 2, 5, 20, 200] {
            let t_end = tau * (1.0 + 60.0 / (n as f64).sqrt());
            let m = 20_000;
            let h = t_end / m as f64;
            let (mut i0, mut i1) = (0.0, 0.0);
            for k in 0..=m {
                let t = k as f64 * h;
                let wgt = if k == 0 || k == m {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let e = tanks_in_series_rtd(t, tau, n);
                i0 += wgt * e;
                i1 += wgt * e * t;
            }
            i0 *= h / 3.0;
            i1 *= h / 3.0;
            assert!((i0 - 1.0).abs() < 1e-9, "n = {n}: integral {i0}");
            assert!((i1 / tau - 1.0).abs() < 1e-9, "n = {n}: mean {i1}");
        }
        assert_eq!(tanks_in_series_rtd(-1.0, tau, 3), 0.0);
        assert_eq!(tanks_in_series_rtd(0.0, tau, 1), 1.0 / tau);
        assert!(tanks_in_series_rtd(1.0, tau, 0).is_nan());
    }

    #[test]
    fn plug_flow_and_mixers_compose_in_any_order() {
        let k = problem(10);
        let f = feed(10);
        let model = ResidenceTimeModel::PlugFlowAndMixers {
            plug_flow_s: 60.0,
            large_mixer_s: 200.0,
            small_mixer_s: 20.0,
            n_small: 2,
        };
        assert_eq!(model.mean_residence_time_s(), 300.0);
        let p = model.product(&k, &f).unwrap();
        // Mixers first, then plug flow.
        let mut q = perfect_mixer(&k, &f, 20.0).unwrap();
        q = perfect_mixer(&k, &q, 20.0).unwrap();
        q = perfect_mixer(&k, &q, 200.0).unwrap();
        q = plug_flow(&k, &q, 60.0).unwrap();
        for i in 0..10 {
            assert!((p[i] - q[i]).abs() < 1e-13, "class {}", i + 1);
        }
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // The degenerate cases.
        let pm = ResidenceTimeModel::PerfectMixer { tau_s: 300.0 }.product(&k, &f).unwrap();
        let pm2 = ResidenceTimeModel::PlugFlowAndMixers {
            plug_flow_s: 0.0,
            large_mixer_s: 300.0,
            small_mixer_s: 0.0,
            n_small: 0,
        }
        .product(&k, &f)
        .unwrap();
        for i in 0..10 {
            assert!((pm[i] - pm2[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn rejects_bad_input() {
        let k = problem(5);
        assert!(tanks_in_series(&k, &feed(5), 10.0, 0).is_err());
        assert!(tanks_in_series(&k, &feed(5), 0.0, 2).is_err());
        assert!(perfect_mixer(&k, &[1.0, 0.0], 10.0).is_err());
        assert!(perfect_mixer(&k, &[1.0, -1.0, 0.0, 0.0, 0.0], 10.0).is_err());
        assert!(plug_flow(&k, &feed(5), -1.0).is_err());
        assert!(ResidenceTimeModel::TanksInSeries { tau_s: 1.0, n: 0 }.product(&k, &feed(5)).is_err());
        // Absurd mixer counts are refused with the limit, not looped over for hours.
        for n in [usize::MAX, 1 << 32] {
            let e = ResidenceTimeModel::TanksInSeries { tau_s: 1.0, n }.product(&k, &feed(5)).unwrap_err().to_string();
            assert!(e.contains(&format!("number of mixers in series = {n} is above the limit of 10000")), "{e}");
            let m = ResidenceTimeModel::PlugFlowAndMixers {
                plug_flow_s: 0.0,
                large_mixer_s: 1.0,
                small_mixer_s: 1.0,
                n_small: n,
            };
            assert!(m.product(&k, &feed(5)).unwrap_err().to_string().contains("number of small mixers"));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn mass_is_conserved(n in 3usize..25, tanks in 1usize..60, tau_min in 0.1f64..30.0, plug in 0.0f64..0.9) {
            let k = problem(n);
            let mut f = vec![0.0; n];
            f[0] = 0.6;
            f[n / 2] = 0.4;
            let tau = tau_min * 60.0;
            for model in [
                ResidenceTimeModel::PerfectMixer { tau_s: tau },
                ResidenceTimeModel::TanksInSeries { tau_s: tau, n: tanks },
                ResidenceTimeModel::PlugFlow { tau_s: tau },
                ResidenceTimeModel::PlugFlowAndMixers {
                    plug_flow_s: plug * tau,
                    large_mixer_s: 0.7 * (1.0 - plug) * tau,
                    small_mixer_s: 0.3 * (1.0 - plug) * tau / tanks as f64,
                    n_small: tanks,
                },
            ] {
                let p = model.product(&k, &f).unwrap();
                prop_assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                prop_assert!(p.iter().all(|&v| v >= 0.0));
                prop_assert!((model.mean_residence_time_s() - tau).abs() < 1e-9 * tau);
            }
        }
    }
}
