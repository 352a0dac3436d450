//! Dynamic perfect-mixing mill, MODELS.md M-25: the hold-up varies with time,
//!
//! `ds_i/dt = f_i - q_i s_i - r_i s_i + sum_{j<i} a_ij r_j s_j`,  `p_i = q_i s_i`
//!
//! (`s` in kg, `f` and `p` in kg/s, rates in 1/s; `a_ij` and `r_j` in the no-self-appearance
//! form of M-6), so that a mill, or a circuit built of them, responds to disturbances in the
//! feed. With `f`, `q` and `r` constant the system is linear with constant coefficients,
//! `ds/dt = A s + f`, and it is integrated **exactly** between events (feed steps and output
//! times): the augmented state `y = (s, D, 1)`, with `D_i` the mass of class `i` discharged so
//! far (`dD_i/dt = q_i s_i`), obeys `dy/dt = M y` with
//!
//! ```text
//!     | A  0  f |
//! M = | Q  0  0 |     (Q = diag(q))
//!     | 0  0  0 |
//! ```
//!
//! so `y(t + h) = exp(M h) y(t)` (nalgebra's scaling-and-squaring Pade exponential). The affine
//! term needs no inverse of `A`, so classes that neither break nor leave (`q_i + r_i = 0`) are
//! fine: their content grows linearly. Mass balance holds to rounding:
//! `sum s(t) - sum s(0) = fed(t) - sum_i D_i(t)` (tested), and a constant feed drives the
//! contents to the M-20 steady state of [`crate::continuous::PerfectMixingMill`].

use comminute_core::CoreError;
use comminute_core::error::in_range;
use nalgebra034::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::batch::BatchGrinding;
use crate::continuous::PerfectMixingMill;
use crate::error::Result;

/// A feed step of the disturbance schedule: from `time_s` on, the feed is `feed_kg_s` (kg/s per
/// class) until the next step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeedStep {
    /// Time (s, >= 0) at which this feed starts.
    pub time_s: f64,
    /// Feed rate per class (kg/s, finite, >= 0).
    pub feed_kg_s: Vec<f64>,
}

/// A perfect-mixing mill with time-dependent hold-up (M-25).
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicMill {
    kinetics: BatchGrinding,
    discharge: Vec<f64>,
}

/// The trajectory of a [`DynamicMill`] at the requested times (M-25).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicSolution {
    /// The requested times (s).
    pub times_s: Vec<f64>,
    /// Mill contents `s_i(t)` (kg), one vector per time (rounding negatives, below 1e-300 in
    /// practice, reported as 0).
    pub contents_kg: Vec<Vec<f64>>,
    /// Product `p_i(t) = q_i s_i(t)` (kg/s), one vector per time.
    pub product_kg_s: Vec<Vec<f64>>,
    /// Total mass fed since `t = 0` (kg), one value per time.
    pub fed_kg: Vec<f64>,
    /// Mass of each class discharged since `t = 0` (kg), `integral_0^t p_i dt`, one vector per
    /// time.
    pub discharged_kg: Vec<Vec<f64>>,
}

impl DynamicMill {
    /// From first-order kinetics (`r_j` and `a_ij` without self-appearance, as a
    /// [`BatchGrinding`]) and the discharge rates `q_i` (1/s, finite, >= 0, one per class).
    pub fn new(kinetics: BatchGrinding, discharge_rates_per_s: Vec<f64>) -> Result<Self> {
        let n = kinetics.n();
        if discharge_rates_per_s.len() != n {
            return Err(CoreError::LengthMismatch {
                what: "discharge rates (one per class)".into(),
                expected: n,
                got: discharge_rates_per_s.len(),
            }
            .into());
        }
        for (i, &q) in discharge_rates_per_s.iter().enumerate() {
            in_range(&format!("discharge rate of class {}", i + 1), q, 0.0, f64::MAX)?;
        }
        Ok(Self { kinetics, discharge: discharge_rates_per_s })
    }

    /// The dynamic version of a steady-state M-20 mill: `q_i = q_max C_i` (`q_max` in 1/s, >= 0).
    pub fn from_mill(mill: &PerfectMixingMill, q_max_per_s: f64) -> Result<Self> {
        in_range("maximum discharge rate q_max", q_max_per_s, 0.0, f64::MAX)?;
        Self::new(mill.kinetics().clone(), mill.discharge_rates(q_max_per_s))
    }

    /// Number of classes.
    pub fn n(&self) -> usize {
        self.kinetics.n()
    }

    /// The discharge rates `q_i` (1/s).
    pub fn discharge_rates(&self) -> &[f64] {
        &self.discharge
    }

    /// The kinetics (`r_j`, `a_ij`).
    pub fn kinetics(&self) -> &BatchGrinding {
        &self.kinetics
    }

    /// The matrix `A` of `ds/dt = A s + f`: `A_ii = -(q_i + r_i)`, `A_ij = a_ij r_j` (`j < i`).
    pub fn generator(&self) -> DMatrix<f64> {
        let mut a = self.kinetics.generator();
        for (i, q) in self.discharge.iter().enumerate() {
            a[(i, i)] -= q;
        }
        a
    }

    /// `ds/dt` at contents `s` (kg) and feed `f` (kg/s), M-25 (for use by other integrators).
    pub fn derivative(&self, s: &[f64], f: &[f64], dsdt: &mut [f64]) {
        let r = self.kinetics.rates();
        let a = self.kinetics.breakage();
        for i in 0..self.n() {
            let gain: f64 = (0..i).map(|j| a[i][j] * r[j] * s[j]).sum();
            dsdt[i] = f[i] - (self.discharge[i] + r[i]) * s[i] + gain;
        }
    }

    /// Integrates M-25 exactly from `t = 0` with contents `initial_kg` (kg, finite, >= 0) under
    /// the feed `schedule` (steps with strictly increasing times >= 0; the feed is zero before
    /// the first step) and reports the state at `times_s` (finite, >= 0, non-decreasing). A feed
    /// step at exactly an output time acts after it (the contents are continuous; the product
    /// `q_i s_i` does not depend on the feed).
    pub fn simulate(&self, initial_kg: &[f64], schedule: &[FeedStep], times_s: &[f64]) -> Result<DynamicSolution> {
        let n = self.n();
        check_vector("initial contents", initial_kg, n)?;
        for (k, step) in schedule.iter().enumerate() {
            in_range(&format!("time of feed step {}", k + 1), step.time_s, 0.0, f64::MAX)?;
            if k > 0 && step.time_s <= schedule[k - 1].time_s {
                return Err(CoreError::InsufficientData(format!(
                    "feed step times must increase: step {} at {} s follows {} s",
                    k + 1,
                    step.time_s,
                    schedule[k - 1].time_s
                ))
                .into());
            }
            check_vector(&format!("feed of step {}", k + 1), &step.feed_kg_s, n)?;
        }
        for (k, &t) in times_s.iter().enumerate() {
            in_range(&format!("output time {}", k + 1), t, 0.0, f64::MAX)?;
            if k > 0 && t < times_s[k - 1] {
                return Err(CoreError::InsufficientData(format!(
                    "output times must not decrease: time {} is {t} s after {} s",
                    k + 1,
                    times_s[k - 1]
                ))
                .into());
            }
        }

        let a = self.generator();
        let m = 2 * n + 1;
        let zero_feed = vec![0.0; n];
        // Augmented matrix for one feed.
        let augmented = |f: &[f64]| -> DMatrix<f64> {
            let mut mm = DMatrix::zeros(m, m);
            mm.view_mut((0, 0), (n, n)).copy_from(&a);
            for i in 0..n {
                mm[(i, 2 * n)] = f[i];
                mm[(n + i, i)] = self.discharge[i];
            }
            mm
        };
        let mut y = DVector::zeros(m);
        y.rows_mut(0, n).copy_from_slice(initial_kg);
        y[2 * n] = 1.0;
        let initial: f64 = initial_kg.iter().sum();
        let mut fed = 0.0;
        let mut t = 0.0;
        // Index of the next step to apply; the segment in force is `seg` (None: zero feed).
        let mut next = 0;
        let mut seg: Option<usize> = None;
        let mut gen_m = augmented(&zero_feed);
        let mut cache: Option<(u64, Option<usize>, DMatrix<f64>)> = None;

        let mut out = DynamicSolution {
            times_s: times_s.to_vec(),
            contents_kg: Vec::with_capacity(times_s.len()),
            product_kg_s: Vec::with_capacity(times_s.len()),
            fed_kg: Vec::with_capacity(times_s.len()),
            discharged_kg: Vec::with_capacity(times_s.len()),
        };
        let mut advance = |y: &mut DVector<f64>, fed: &mut f64, h: f64, seg: Option<usize>, gen_m: &DMatrix<f64>| {
            if h <= 0.0 {
                return;
            }
            let key = h.to_bits();
            let hit = matches!(&cache, Some((k, s, _)) if *k == key && *s == seg);
            if !hit {
                cache = Some((key, seg, (gen_m * h).exp()));
            }
            let e = &cache.as_ref().expect("just filled").2;
            *y = e * &*y;
            let feed = seg.map_or(&zero_feed[..], |k| &schedule[k].feed_kg_s[..]);
            *fed += feed.iter().sum::<f64>() * h;
        };
        for &t_out in times_s {
            while next < schedule.len() && schedule[next].time_s < t_out {
                advance(&mut y, &mut fed, schedule[next].time_s - t, seg, &gen_m);
                t = schedule[next].time_s;
                seg = Some(next);
                gen_m = augmented(&schedule[next].feed_kg_s);
                next += 1;
            }
            advance(&mut y, &mut fed, t_out - t, seg, &gen_m);
            t = t_out;
            // Mass balance: contents + discharged = initial + fed. A generator so stiff (rates
            // x step beyond what the exponential resolves) that it is broken is refused here.
            let state: Vec<f64> = (0..2 * n).map(|i| y[i]).collect();
            crate::error::check_mass_balance(
                &format!("dynamic mill at t = {t_out} s (contents and discharge)"),
                &state,
                initial + fed,
                initial + fed,
            )?;
            let s: Vec<f64> = (0..n).map(|i| y[i].max(0.0)).collect();
            out.product_kg_s.push(s.iter().zip(&self.discharge).map(|(s, q)| s * q).collect());
            out.contents_kg.push(s);
            out.fed_kg.push(fed);
            out.discharged_kg.push((0..n).map(|i| y[n + i]).collect());
        }
        Ok(out)
    }
}

fn check_vector(what: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(
            CoreError::LengthMismatch { what: format!("{what} (one per class)"), expected: n, got: v.len() }.into()
        );
    }
    for (i, &x) in v.iter().enumerate() {
        in_range(&format!("{what}, class {}", i + 1), x, 0.0, f64::MAX)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuous::DischargeClassification;
    use comminute_breakage::matrix::{BreakageMatrix, KlimpelAustin};
    use comminute_core::SieveSeries;

    fn sag(n: usize) -> PerfectMixingMill {
        let s = SieveSeries::geometric(100e-3, 2.0, n).unwrap();
        let bm =
            BreakageMatrix::klimpel_austin(s.clone(), KlimpelAustin { phi: 0.5, gamma: 1.1, beta: 3.5, delta: 0.0 })
                .unwrap();
        let rates: Vec<f64> = s
            .representative_sizes()
            .iter()
            .enumerate()
            .map(
                |(i, d)| {
                    if i + 1 == n { 0.0 } else { 5e-3 * (d / 1e-3).powf(0.5) / (1.0 + (d / 20e-3).powi(2)) + 1e-3 }
                },
            )
            .collect();
        let c = DischargeClassification::grate(1e-3, 20e-3).unwrap().coefficients(&s);
        PerfectMixingMill::from_breakage(&rates, &bm, c).unwrap()
    }

    fn feed(n: usize) -> Vec<f64> {
        (0..n).map(|i| if i < 3 { 30.0 } else { 2.0 }).collect()
    }

    /// The mill of `sag(n)` with every rate multiplied by `scale` (S1 = 1e20 or 1e100 per
    /// minute in a configuration).
    fn stiff(n: usize, scale: f64) -> PerfectMixingMill {
        let m = sag(n);
        let rates: Vec<f64> = m.rates().iter().map(|r| r * scale).collect();
        let k = BatchGrinding::new(rates, m.kinetics().breakage().to_vec()).unwrap();
        PerfectMixingMill::from_kinetics(k, m.classification().to_vec()).unwrap()
    }

    #[test]
    fn saturating_rates_are_solved_or_refused_never_reported_wrong() {
        // Before the mass-balance check, rates x 1e20 gave a hold-up equal to everything fed
        // (nothing discharged) and x 1e100 all zeros, printed as results.
        let n = 6;
        let q_max = 0.01;
        let f = feed(n);
        let fed_per_s: f64 = f.iter().sum();
        for scale in [1e20, 1e100] {
            let mill = stiff(n, scale);
            let dm = DynamicMill::from_mill(&mill, q_max).unwrap();
            let t = 60.0;
            match dm.simulate(&vec![0.0; n], &[FeedStep { time_s: 0.0, feed_kg_s: f.clone() }], &[t]) {
                Ok(sol) => {
                    // Everything breaks at once to the sink, which discharges at q_max C_sink.
                    let q = dm.discharge_rates()[n - 1];
                    let want = fed_per_s / q * (1.0 - (-q * t).exp());
                    let got: f64 = sol.contents_kg[0].iter().sum();
                    assert!((got - want).abs() < 1e-6 * want, "x {scale}: hold-up {got} vs {want}");
                }
                Err(e) => assert!(matches!(e, crate::PbmError::Unsolvable(_)), "x {scale}: {e}"),
            }
        }
    }

    #[test]
    fn constant_feed_from_empty_reaches_the_steady_state() {
        let n = 8;
        let mill = sag(n);
        let q_max = 0.01;
        let f = feed(n);
        let ss = mill.steady_state(&f, q_max).unwrap();
        let dm = DynamicMill::from_mill(&mill, q_max).unwrap();
        // Slowest mode min(q_i + r_i): after 50 tau it has decayed by e^-(50 tau min) (checked).
        let slowest = (0..n).map(|i| dm.discharge_rates()[i] + mill.rates()[i]).fold(f64::INFINITY, f64::min);
        let t_end = 50.0 * ss.residence_time_s;
        assert!(slowest * t_end > 30.0, "slowest mode {slowest}, 50 tau = {t_end}");
        let sol = dm.simulate(&vec![0.0; n], &[FeedStep { time_s: 0.0, feed_kg_s: f.clone() }], &[0.0, t_end]).unwrap();
        assert_eq!(sol.contents_kg[0], vec![0.0; n]);
        for i in 0..n {
            let (got, want) = (sol.contents_kg[1][i], ss.contents_kg[i]);
            assert!((got - want).abs() <= 1e-9 * want, "class {}: {got} vs {want}", i + 1);
            let (got, want) = (sol.product_kg_s[1][i], ss.product_kg_s[i]);
            assert!((got - want).abs() <= 1e-9 * want.max(1e-300) || want == 0.0 && got == 0.0);
        }
    }

    #[test]
    fn mass_balance_integral_and_derivative() {
        let n = 8;
        let mill = sag(n);
        let dm = DynamicMill::from_mill(&mill, 0.01).unwrap();
        let f1 = feed(n);
        let f2: Vec<f64> = f1.iter().map(|x| 1.5 * x).collect();
        let schedule = [
            FeedStep { time_s: 0.0, feed_kg_s: f1.clone() },
            FeedStep { time_s: 500.0, feed_kg_s: f2.clone() },
            FeedStep { time_s: 1500.0, feed_kg_s: vec![0.0; n] },
        ];
        assert_eq!(f1.iter().sum::<f64>(), 100.0);
        let s0: Vec<f64> = (0..n).map(|i| 100.0 / (1.0 + i as f64)).collect();
        let times: Vec<f64> = (0..=40).map(|k| 50.0 * k as f64).collect();
        let sol = dm.simulate(&s0, &schedule, &times).unwrap();
        let w0: f64 = s0.iter().sum();
        for (k, &t) in times.iter().enumerate() {
            let w: f64 = sol.contents_kg[k].iter().sum();
            let out: f64 = sol.discharged_kg[k].iter().sum();
            let fed_hand = 100.0 * t.min(500.0) + 150.0 * (t.min(1500.0) - 500.0).max(0.0);
            assert!((sol.fed_kg[k] - fed_hand).abs() < 1e-9 * fed_hand.max(1.0));
            assert!((w - w0 - (sol.fed_kg[k] - out)).abs() < 1e-12 * (w0 + sol.fed_kg[k]), "t = {t}");
        }
        // d(sum s)/dt = sum f - sum p by a central difference at t = 800 s (feed f2).
        let h = 0.05;
        let fd = dm.simulate(&s0, &schedule, &[800.0 - h, 800.0, 800.0 + h]).unwrap();
        let sum = |v: &[f64]| v.iter().sum::<f64>();
        let dwdt = (sum(&fd.contents_kg[2]) - sum(&fd.contents_kg[0])) / (2.0 * h);
        let rhs = sum(&f2) - sum(&fd.product_kg_s[1]);
        assert!((dwdt - rhs).abs() < 1e-6 * rhs.abs().max(1.0), "{dwdt} vs {rhs}");
        // The derivative function agrees too.
        let mut d = vec![0.0; n];
        dm.derivative(&fd.contents_kg[1], &f2, &mut d);
        assert!((sum(&d) - rhs).abs() < 1e-9 * rhs.abs().max(1.0));
    }

    /// Two classes from empty under feed `f` into class 1: with k1 = q1 + r1,
    /// s1 = f/k1 (1 - e^{-k1 t}), s2 = r1 f/k1 [(1 - e^{-q2 t})/q2 - (e^{-k1 t} - e^{-q2 t})/(q2 - k1)].
    fn hand(t: f64, f: f64, q1: f64, r1: f64, q2: f64) -> [f64; 2] {
        if t <= 0.0 {
            return [0.0, 0.0];
        }
        let k1 = q1 + r1;
        let s1 = f / k1 * (1.0 - (-k1 * t).exp());
        let s2 = r1 * f / k1 * ((1.0 - (-q2 * t).exp()) / q2 - ((-k1 * t).exp() - (-q2 * t).exp()) / (q2 - k1));
        [s1, s2]
    }

    #[test]
    fn feed_step_response_by_hand() {
        let (q1, r1, q2) = (0.02, 0.05, 0.01);
        let k = BatchGrinding::new(vec![r1, 0.0], vec![vec![0.0, 0.0], vec![1.0, 0.0]]).unwrap();
        let dm = DynamicMill::new(k, vec![q1, q2]).unwrap();
        // Feed 1 kg/s from t = 10 s, doubled at t = 100 s: by linearity the response is the sum of
        // two responses to 1 kg/s started at 10 s and 100 s.
        let schedule = [
            FeedStep { time_s: 10.0, feed_kg_s: vec![1.0, 0.0] },
            FeedStep { time_s: 100.0, feed_kg_s: vec![2.0, 0.0] },
        ];
        let times: Vec<f64> = (0..=60).map(|k| 5.0 * k as f64).collect();
        let sol = dm.simulate(&[0.0, 0.0], &schedule, &times).unwrap();
        for (k, &t) in times.iter().enumerate() {
            let a = hand(t - 10.0, 1.0, q1, r1, q2);
            let b = hand(t - 100.0, 1.0, q1, r1, q2);
            for i in 0..2 {
                let want = a[i] + b[i];
                assert!((sol.contents_kg[k][i] - want).abs() < 1e-12 * want.max(1.0), "t = {t}, class {}", i + 1);
            }
            assert!((sol.product_kg_s[k][0] - q1 * (a[0] + b[0])).abs() < 1e-13);
        }
        // Before the first step nothing happens.
        assert_eq!(sol.contents_kg[1], vec![0.0, 0.0]);
    }

    #[test]
    fn a_class_that_cannot_leave_or_break_fills_linearly() {
        // Class 1 does not break and cannot leave: s1 = f t exactly (the augmented exponential
        // needs no inverse of A).
        let k = BatchGrinding::new(vec![0.0, 0.0], vec![vec![0.0, 0.0], vec![0.0, 0.0]]).unwrap();
        let dm = DynamicMill::new(k, vec![0.0, 0.1]).unwrap();
        let sol = dm.simulate(&[0.0, 0.0], &[FeedStep { time_s: 0.0, feed_kg_s: vec![2.0, 0.0] }], &[30.0]).unwrap();
        assert!((sol.contents_kg[0][0] - 60.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_input() {
        let k = BatchGrinding::new(vec![0.1, 0.0], vec![vec![0.0, 0.0], vec![1.0, 0.0]]).unwrap();
        assert!(DynamicMill::new(k.clone(), vec![0.1]).is_err());
        assert!(DynamicMill::new(k.clone(), vec![0.1, -0.1]).is_err());
        let dm = DynamicMill::new(k, vec![0.0, 0.1]).unwrap();
        let step = |t: f64| FeedStep { time_s: t, feed_kg_s: vec![1.0, 0.0] };
        assert!(dm.simulate(&[0.0], &[step(0.0)], &[1.0]).is_err());
        assert!(dm.simulate(&[0.0, 0.0], &[step(5.0), step(5.0)], &[1.0]).is_err());
        assert!(dm.simulate(&[0.0, 0.0], &[step(-1.0)], &[1.0]).is_err());
        assert!(dm.simulate(&[0.0, 0.0], &[step(0.0)], &[2.0, 1.0]).is_err());
        assert!(dm.simulate(&[0.0, 0.0], &[FeedStep { time_s: 0.0, feed_kg_s: vec![f64::NAN, 0.0] }], &[1.0]).is_err());
    }
}
