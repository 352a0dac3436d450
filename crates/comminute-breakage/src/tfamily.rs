//! t-families: the map from t10 to the other t_n (MODELS.md M-3, M-4, M-5).
//!
//! `t_n` is the cumulative mass fraction (here in %) of the progeny finer than the parent size
//! divided by `n`. Every family yields a full curve `t(n)` for any `n > 1` that does not
//! increase with `n`, which is what the breakage matrix (M-6) reads:
//!
//! * King's family (M-3) is analytic in `n`.
//! * The incomplete-beta (M-4) and tabulated (M-5) families give `t_n` at nodes; the curve
//!   between them is [`TnCurve`]: monotone repair, then PCHIP in `(ln n, t_n)` through the
//!   anchor `(n = 1, t = 100 %)`, and a power-law tail in log-log coordinates beyond the last
//!   node (M-6).

use comminute_core::CoreError;
use comminute_core::material::TFamilyBetaParams;

use crate::error::Result;
use crate::interp::{NaturalSpline, Pchip};
use crate::special::inc_beta;

/// The `n` values reported by `comminute breakage tn`.
pub const STANDARD_N: [f64; 8] = [1.2, 1.5, 2.0, 4.0, 10.0, 25.0, 50.0, 75.0];

/// King's single-parameter t-family, M-3, in fractions: `t_n = 1 - (1 - t10)^((9/(n-1))^alpha)`.
/// `t10` is a fraction in [0, 1]; valid for `n > 1` (returns 1 at `n <= 1`).
pub fn king_tn(t10: f64, n: f64, alpha: f64) -> f64 {
    if n <= 1.0 {
        return 1.0;
    }
    let expo = (9.0 / (n - 1.0)).powf(alpha);
    // 1 - (1 - t10)^expo computed as -expm1(expo ln(1 - t10)) for accuracy at small t10.
    -(expo * (-t10).ln_1p()).exp_m1()
}

/// The family's nodes `(n, t_n)` with `t_10 = t10` added, sorted by `n`, as two columns.
fn with_t10_node(nodes: impl Iterator<Item = (f64, f64)>, t10_pct: f64) -> (Vec<f64>, Vec<f64>) {
    let mut nodes: Vec<(f64, f64)> = nodes.chain(std::iter::once((10.0, t10_pct))).collect();
    nodes.sort_by(|a, b| a.0.total_cmp(&b.0));
    nodes.into_iter().unzip()
}

/// A t-family: `t_n` (%) as a function of `t10` (%) and `n > 1`.
pub trait TFamily {
    /// `t_n` (%) at `t10_pct` for one `n > 1`.
    fn tn_pct(&self, t10_pct: f64, n: f64) -> f64;

    /// `t_n` (%) at `t10_pct` for many `n` (families built on nodes construct their curve once).
    fn tn_many(&self, t10_pct: f64, ns: &[f64]) -> Vec<f64> {
        ns.iter().map(|&n| self.tn_pct(t10_pct, n)).collect()
    }
}

/// The continuous, monotone `t(n)` curve through t-family nodes (M-6 interpolation, M-4 repair).
#[derive(Debug, Clone, PartialEq)]
pub struct TnCurve {
    pchip: Pchip,
    last_ln_n: f64,
    last_t: f64,
    tail_exponent: f64,
}

impl TnCurve {
    /// Builds the curve from nodes `(n_k, t_k %)` with `n_k > 1` strictly increasing.
    ///
    /// Repair (M-4): values are clamped to [0, 100] and replaced by their running minimum from
    /// small `n` to large `n` (starting from the anchor `t(1) = 100 %`), so the curve never
    /// increases with `n`. Tail: beyond the last node `t = t_L (n / n_L)^(-s)` with `s` the
    /// log-log slope of the last two nodes (`s >= 0` after repair; zero tail if `t_L = 0`).
    pub fn from_nodes(n: &[f64], t_pct: &[f64]) -> Self {
        let mut ln_n = Vec::with_capacity(n.len() + 1);
        let mut t = Vec::with_capacity(n.len() + 1);
        ln_n.push(0.0);
        t.push(100.0);
        let mut running = 100.0_f64;
        for (&nk, &tk) in n.iter().zip(t_pct) {
            running = running.min(tk.clamp(0.0, 100.0));
            ln_n.push(nk.ln());
            t.push(running);
        }
        let k = t.len() - 1;
        let (last_ln_n, last_t) = (ln_n[k], t[k]);
        let tail_exponent = if last_t > 0.0 && t[k - 1] > 0.0 && k >= 1 {
            ((t[k - 1] / last_t).ln() / (last_ln_n - ln_n[k - 1])).max(0.0)
        } else {
            0.0
        };
        Self { pchip: Pchip::new(ln_n, t), last_ln_n, last_t, tail_exponent }
    }

    /// `t(n)` in %, for `n >= 1` (100 % at `n <= 1`).
    pub fn eval(&self, n: f64) -> f64 {
        if n <= 1.0 {
            return 100.0;
        }
        let ln_n = n.ln();
        if ln_n <= self.last_ln_n {
            self.pchip.eval(ln_n)
        } else if self.last_t == 0.0 {
            0.0
        } else {
            self.last_t * (-(self.tail_exponent) * (ln_n - self.last_ln_n)).exp()
        }
    }
}

/// King's t-family, M-3, with a constant `alpha`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KingFamily {
    /// The material constant alpha (> 0).
    pub alpha: f64,
}

impl KingFamily {
    /// Validated constructor.
    pub fn new(alpha: f64) -> Result<Self> {
        comminute_core::error::positive("King alpha", alpha)?;
        Ok(Self { alpha })
    }
}

impl TFamily for KingFamily {
    fn tn_pct(&self, t10_pct: f64, n: f64) -> f64 {
        100.0 * king_tn(t10_pct / 100.0, n, self.alpha)
    }
}

/// The incomplete-beta t-family of Tavares, M-4: `t_n = 100 I(t10/100; a_n, b_n)` at the
/// parameter nodes (and `t_10 = t10`), joined by [`TnCurve`].
#[derive(Debug, Clone, PartialEq)]
pub struct IncompleteBetaFamily {
    params: TFamilyBetaParams,
}

impl IncompleteBetaFamily {
    /// From validated parameters (`n` strictly increasing, > 1, none equal to 10; a, b > 0).
    pub fn new(params: TFamilyBetaParams) -> Result<Self> {
        let p = &params;
        if p.n.len() != p.a.len() || p.n.len() != p.b.len() || p.n.is_empty() {
            return Err(CoreError::LengthMismatch {
                what: "incomplete-beta t-family a, b (one per n)".into(),
                expected: p.n.len(),
                got: p.a.len().min(p.b.len()),
            }
            .into());
        }
        for k in 0..p.n.len() {
            comminute_core::error::in_range("t-family n", p.n[k], 1.0 + 1e-12, f64::MAX)?;
            comminute_core::error::positive("t-family a", p.a[k])?;
            comminute_core::error::positive("t-family b", p.b[k])?;
            if p.n[k] == 10.0 || (k > 0 && p.n[k] <= p.n[k - 1]) {
                return Err(CoreError::InsufficientData(
                    "t-family n values must increase strictly and must not include 10 (t10 itself)".into(),
                )
                .into());
            }
        }
        Ok(Self { params })
    }

    /// The parameters.
    pub fn params(&self) -> &TFamilyBetaParams {
        &self.params
    }

    /// The node values `(n, t_n %)` as published (before repair), `n = 10` included.
    pub fn raw_nodes(&self, t10_pct: f64) -> (Vec<f64>, Vec<f64>) {
        let x = (t10_pct / 100.0).clamp(0.0, 1.0);
        let nodes = (0..self.params.n.len())
            .map(|k| (self.params.n[k], 100.0 * inc_beta(x, self.params.a[k], self.params.b[k])));
        with_t10_node(nodes, t10_pct)
    }

    /// The repaired curve at `t10_pct`.
    pub fn curve(&self, t10_pct: f64) -> TnCurve {
        let (n, t) = self.raw_nodes(t10_pct);
        TnCurve::from_nodes(&n, &t)
    }
}

impl TFamily for IncompleteBetaFamily {
    fn tn_pct(&self, t10_pct: f64, n: f64) -> f64 {
        self.curve(t10_pct).eval(n)
    }

    fn tn_many(&self, t10_pct: f64, ns: &[f64]) -> Vec<f64> {
        let c = self.curve(t10_pct);
        ns.iter().map(|&n| c.eval(n)).collect()
    }
}

/// A JKMRC-style tabulated t-family, M-5: `t_n` (%) given at tabulated t10 values for a set of
/// `n`, interpolated by a natural cubic spline in t10 for each `n`.
///
/// Choices: the origin `(t10 = 0, t_n = 0)` is added to every column when the table does not
/// start at 0 (no breakage, no progeny), so small t10 interpolate towards it; beyond the last
/// tabulated t10 the spline continues linearly; values are then clamped to [0, 100] and repaired
/// to be monotone in `n` by [`TnCurve`].
#[derive(Debug, Clone, PartialEq)]
pub struct TabulatedFamily {
    n: Vec<f64>,
    splines: Vec<NaturalSpline>,
}

impl TabulatedFamily {
    /// `t10_pct`: the tabulated t10 values (strictly increasing, in (0, 100]); `n`: the `n` of
    /// each column (strictly increasing, > 1); `tn_pct[k][m]`: t_n for `n[k]` at `t10_pct[m]`.
    /// A column for `n = 10` is not needed (it is t10 itself) and is rejected.
    pub fn new(t10_pct: Vec<f64>, n: Vec<f64>, tn_pct: Vec<Vec<f64>>) -> Result<Self> {
        if t10_pct.len() < 2 {
            return Err(CoreError::InsufficientData("a t-family table needs at least 2 t10 values".into()).into());
        }
        for (m, &t) in t10_pct.iter().enumerate() {
            comminute_core::error::in_range("tabulated t10 (%)", t, 0.0, 100.0)?;
            if m > 0 && t <= t10_pct[m - 1] {
                return Err(CoreError::InsufficientData("tabulated t10 values must increase strictly".into()).into());
            }
        }
        if tn_pct.len() != n.len() {
            return Err(CoreError::LengthMismatch {
                what: "t-family table columns (one per n)".into(),
                expected: n.len(),
                got: tn_pct.len(),
            }
            .into());
        }
        if tn_pct.iter().flatten().all(|&v| v == 0.0) {
            return Err(CoreError::InsufficientData(
                "every t_n of the t-family table is 0: t_n grows with t10 (M-5), so an all-zero table is not a \
                 t-family (check the tn_pct column)"
                    .into(),
            )
            .into());
        }
        let mut splines = Vec::with_capacity(n.len());
        for (k, &nk) in n.iter().enumerate() {
            comminute_core::error::in_range("t-family n", nk, 1.0 + 1e-12, f64::MAX)?;
            if nk == 10.0 || (k > 0 && nk <= n[k - 1]) {
                return Err(CoreError::InsufficientData(
                    "t-family table n values must increase strictly and must not include 10".into(),
                )
                .into());
            }
            if tn_pct[k].len() != t10_pct.len() {
                return Err(CoreError::LengthMismatch {
                    what: format!("t-family table values for n = {nk}"),
                    expected: t10_pct.len(),
                    got: tn_pct[k].len(),
                }
                .into());
            }
            let mut xs = Vec::with_capacity(t10_pct.len() + 1);
            let mut ys = Vec::with_capacity(t10_pct.len() + 1);
            if t10_pct[0] > 0.0 {
                xs.push(0.0);
                ys.push(0.0);
            }
            for (m, &v) in tn_pct[k].iter().enumerate() {
                comminute_core::error::in_range(&format!("tabulated t_{nk} (%)"), v, 0.0, 100.0)?;
                xs.push(t10_pct[m]);
                ys.push(v);
            }
            splines.push(NaturalSpline::new(xs, ys));
        }
        Ok(Self { n, splines })
    }

    /// From long-format rows `(t10 %, n, t_n %)` as a lab sheet lists them: the rows of each
    /// `n` must cover the same set of t10 values (any order). Rows with `n = 10` must carry
    /// `t_n = t10` and are otherwise ignored.
    pub fn from_rows(t10_pct: &[f64], n: &[f64], tn_pct: &[f64]) -> Result<Self> {
        if t10_pct.len() != n.len() || tn_pct.len() != n.len() {
            return Err(CoreError::LengthMismatch {
                what: "t-family table rows".into(),
                expected: n.len(),
                got: t10_pct.len().min(tn_pct.len()),
            }
            .into());
        }
        let mut ns: Vec<f64> = n.iter().copied().filter(|&v| v != 10.0).collect();
        ns.sort_by(f64::total_cmp);
        ns.dedup();
        let mut t10s: Vec<f64> = t10_pct.to_vec();
        t10s.sort_by(f64::total_cmp);
        t10s.dedup();
        let mut table = vec![vec![f64::NAN; t10s.len()]; ns.len()];
        for k in 0..n.len() {
            if n[k] == 10.0 {
                if (tn_pct[k] - t10_pct[k]).abs() > 1e-9 {
                    return Err(CoreError::InsufficientData(format!(
                        "t-family table: the n = 10 row at t10 = {} % gives t_10 = {} %, which must equal t10",
                        t10_pct[k], tn_pct[k]
                    ))
                    .into());
                }
                continue;
            }
            let kn = ns.iter().position(|&v| v == n[k]).unwrap_or_default();
            let kt = t10s.iter().position(|&v| v == t10_pct[k]).unwrap_or_default();
            if !table[kn][kt].is_nan() {
                return Err(CoreError::InsufficientData(format!(
                    "t-family table: two rows for t10 = {} %, n = {}",
                    t10_pct[k], n[k]
                ))
                .into());
            }
            table[kn][kt] = tn_pct[k];
        }
        for (kn, row) in table.iter().enumerate() {
            if let Some(kt) = row.iter().position(|v| v.is_nan()) {
                return Err(CoreError::InsufficientData(format!(
                    "t-family table: no row for t10 = {} %, n = {}",
                    t10s[kt], ns[kn]
                ))
                .into());
            }
        }
        Self::new(t10s, ns, table)
    }

    /// The repaired curve at `t10_pct`.
    pub fn curve(&self, t10_pct: f64) -> TnCurve {
        let (n, t) = with_t10_node(self.n.iter().zip(&self.splines).map(|(&n, s)| (n, s.eval(t10_pct))), t10_pct);
        TnCurve::from_nodes(&n, &t)
    }
}

impl TFamily for TabulatedFamily {
    fn tn_pct(&self, t10_pct: f64, n: f64) -> f64 {
        self.curve(t10_pct).eval(n)
    }

    fn tn_many(&self, t10_pct: f64, ns: &[f64]) -> Vec<f64> {
        let c = self.curve(t10_pct);
        ns.iter().map(|&n| c.eval(n)).collect()
    }
}

/// Any of the t-families, for run-time selection.
#[derive(Debug, Clone, PartialEq)]
pub enum TFamilyModel {
    /// King's family, M-3.
    King(KingFamily),
    /// Incomplete-beta family, M-4.
    IncompleteBeta(IncompleteBetaFamily),
    /// Tabulated family, M-5.
    Tabulated(TabulatedFamily),
}

impl TFamilyModel {
    /// A short label for reports.
    pub fn label(&self) -> String {
        match self {
            Self::King(k) => format!("King (M-3), alpha = {}", k.alpha),
            Self::IncompleteBeta(_) => "incomplete beta (M-4)".to_string(),
            Self::Tabulated(_) => "tabulated (M-5)".to_string(),
        }
    }
}

impl TFamily for TFamilyModel {
    fn tn_pct(&self, t10_pct: f64, n: f64) -> f64 {
        match self {
            Self::King(f) => f.tn_pct(t10_pct, n),
            Self::IncompleteBeta(f) => f.tn_pct(t10_pct, n),
            Self::Tabulated(f) => f.tn_pct(t10_pct, n),
        }
    }

    fn tn_many(&self, t10_pct: f64, ns: &[f64]) -> Vec<f64> {
        match self {
            Self::King(f) => f.tn_many(t10_pct, ns),
            Self::IncompleteBeta(f) => f.tn_many(t10_pct, ns),
            Self::Tabulated(f) => f.tn_many(t10_pct, ns),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use comminute_core::material::builtin_material;
    use proptest::prelude::*;

    #[test]
    fn king_by_hand() {
        // t10 = 0.2, alpha = 0.8, n = 2: 1 - 0.8^(9^0.8) = 0.787_966_...
        let want = 1.0 - 0.8f64.powf(9f64.powf(0.8));
        assert!((king_tn(0.2, 2.0, 0.8) - want).abs() < 1e-15);
        // n = 10 gives t10 back exactly; n = 4: exponent (9/3)^alpha.
        assert!((king_tn(0.35, 10.0, 1.3) - 0.35).abs() < 1e-15);
        assert!((king_tn(0.1, 4.0, 1.0) - (1.0 - 0.9f64.powi(3))).abs() < 1e-15);
        // n = 75, alpha = 1: exponent 9/74.
        assert!((king_tn(0.5, 75.0, 1.0) - (1.0 - 0.5f64.powf(9.0 / 74.0))).abs() < 1e-15);
        assert_eq!(king_tn(0.3, 1.0, 1.0), 1.0);
        let k = KingFamily::new(0.8).unwrap();
        assert!((k.tn_pct(20.0, 2.0) - 100.0 * want).abs() < 1e-12);
        assert!(KingFamily::new(-1.0).is_err());
    }

    fn beta(name: &str) -> IncompleteBetaFamily {
        IncompleteBetaFamily::new(builtin_material(name).unwrap().t_family).unwrap()
    }

    #[test]
    fn beta_nodes_match_incomplete_beta() {
        let f = beta("copper_ore");
        // t_2 at t10 = 20 %: 100 I(0.2; 1.01, 8.09).
        let want = 100.0 * inc_beta(0.2, 1.01, 8.09);
        assert!((f.tn_pct(20.0, 2.0) - want).abs() < 1e-12);
        assert!((f.tn_pct(20.0, 10.0) - 20.0).abs() < 1e-12);
        assert_eq!(f.tn_pct(20.0, 1.0), 100.0);
    }

    #[test]
    fn iron_ore_2_is_repaired_at_small_t10() {
        let f = beta("iron_ore_2");
        // As published, t_1.5 < t_2 and t_4 < t_10 below t10 = 3.7 %.
        let (n, raw) = f.raw_nodes(2.0);
        let i15 = n.iter().position(|&v| v == 1.5).unwrap();
        let i4 = n.iter().position(|&v| v == 4.0).unwrap();
        assert!(raw[i15] < raw[i15 + 1], "published family should be non-monotone here: {raw:?}");
        assert!(raw[i4] < raw[i4 + 1]);
        // After repair the curve never increases with n.
        let c = f.curve(2.0);
        let mut prev = 100.0;
        for k in 0..2000 {
            let v = c.eval(1.0 + k as f64 * 0.05);
            assert!(v <= prev + 1e-12);
            prev = v;
        }
    }

    #[test]
    fn tabulated_reproduces_table_and_origin() {
        let t10 = vec![10.0, 20.0, 30.0, 40.0, 50.0];
        let n = vec![2.0, 4.0, 25.0, 50.0, 75.0];
        let table = vec![
            vec![50.0, 80.0, 92.0, 97.0, 99.0],
            vec![22.0, 43.0, 60.0, 73.0, 84.0],
            vec![4.0, 8.5, 13.0, 17.5, 22.0],
            vec![2.5, 5.0, 7.5, 10.0, 12.5],
            vec![2.0, 4.0, 6.0, 8.0, 10.0],
        ];
        let f = TabulatedFamily::new(t10.clone(), n.clone(), table.clone()).unwrap();
        for (k, &nk) in n.iter().enumerate() {
            for (m, &t) in t10.iter().enumerate() {
                assert!((f.tn_pct(t, nk) - table[k][m]).abs() < 1e-9, "n {nk} t10 {t}");
            }
        }
        // t_75 is linear in t10 through the origin, so the spline returns it exactly.
        assert!((f.tn_pct(15.0, 75.0) - 3.0).abs() < 1e-9);
        assert!(TabulatedFamily::new(vec![10.0, 5.0], vec![2.0], vec![vec![1.0, 2.0]]).is_err());
        // An all-zero table interpolated to t_n = 0 for every t10: a silently wrong family.
        let e = TabulatedFamily::new(vec![10.0, 20.0], vec![2.0, 4.0], vec![vec![0.0; 2]; 2]).unwrap_err();
        assert!(e.to_string().contains("every t_n of the t-family table is 0"), "{e}");
        // The same table from long-format rows, shuffled, with consistent n = 10 rows.
        let (mut rt, mut rn, mut rv) = (vec![], vec![], vec![]);
        for (m, &t) in t10.iter().enumerate().rev() {
            for (k, &nk) in n.iter().enumerate() {
                rt.push(t);
                rn.push(nk);
                rv.push(table[k][m]);
            }
            rt.push(t);
            rn.push(10.0);
            rv.push(t);
        }
        assert_eq!(TabulatedFamily::from_rows(&rt, &rn, &rv).unwrap(), f);
        rt.pop();
        rn.pop();
        rv.pop();
        assert!(TabulatedFamily::from_rows(&rt[1..], &rn[1..], &rv[1..]).is_err(), "a missing cell is an error");
        assert!(TabulatedFamily::new(vec![10.0, 20.0], vec![10.0], vec![vec![1.0, 2.0]]).is_err());
    }

    #[test]
    fn tail_is_power_law() {
        let c = TnCurve::from_nodes(&[2.0, 10.0, 50.0, 75.0], &[60.0, 20.0, 6.0, 4.0]);
        let s = (6.0f64 / 4.0).ln() / (75.0f64 / 50.0).ln();
        assert!((c.eval(750.0) - 4.0 * 10f64.powf(-s)).abs() < 1e-12);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn every_builtin_family_is_monotone(t10 in 0.05f64..60.0, which in 0usize..6) {
            let m = &comminute_core::material::builtin_materials()[which];
            let f = IncompleteBetaFamily::new(m.t_family.clone()).unwrap();
            let c = f.curve(t10);
            let mut prev = 100.0;
            for k in 0..300 {
                let n = (1.0f64 + 1e-6) * 1.05f64.powi(k);
                let v = c.eval(n);
                prop_assert!(v <= prev + 1e-12 && v >= 0.0);
                prev = v;
            }
        }

        #[test]
        fn king_is_monotone(t10 in 0.001f64..0.99, alpha in 0.2f64..3.0) {
            let mut prev = 1.0;
            for k in 0..200 {
                let n = 1.0 + 0.01 * 1.08f64.powi(k);
                let v = king_tn(t10, n, alpha);
                prop_assert!(v <= prev + 1e-15 && v >= 0.0);
                prev = v;
            }
        }
    }
}
