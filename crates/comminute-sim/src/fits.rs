//! Fits to laboratory data, as the front ends report them: each function takes the data as
//! `comminute_io::labdata` reads it and returns the library's fit with [`json`](JkResult::json)
//! giving the object of `comminute fit ... --json` (and of the Python package's fits).

use comminute_breakage::fit::beta::{BetaFamilyFit, fit_beta_family};
use comminute_breakage::fit::common::ParamEstimate;
use comminute_breakage::fit::fracture::{FractureFit, fit_fracture_energies};
use comminute_breakage::fit::jk::{JkFit, fit_jk, fit_jk_by_size};
use comminute_breakage::fit::king::{AlphaForm, AlphaModel, AlphaTerm, KingFit, KingTest, fit_alpha_model, fit_king};
use comminute_breakage::fit::klimpel_austin::{KlimpelAustinFit, fit_klimpel_austin};
use comminute_breakage::fit::tavares::{TavaresFit, fit_tavares};
use comminute_core::{SieveSeries, SizeDistribution};
use comminute_io::labdata::{
    AlphaTable, BatchTestData, DisappearanceData, DropWeightData, EnergyUnit, TFamilyData, TnTest,
};
use comminute_pbm::backcalc::{
    AustinBatchFit, AustinFitOptions, BatchData, BreakageSpec, FixedParams, RateFit, first_order_rate, fit_austin_batch,
};
use serde_json::{Value, json};

use crate::error::{Result, SimError};

/// A parameter and its standard error, scaled (to the reported unit).
fn pe_json(p: &ParamEstimate, scale: f64) -> Value {
    json!({"value": p.value * scale, "std_error": p.std_error.map(|s| s * scale)})
}

/// A JK fit (M-1) as JSON: A, b, A*b with their standard errors and the fit's quality.
pub fn jk_json(f: &JkFit) -> Value {
    json!({
        "A_pct": f.a_pct.value, "A_std_error_pct": f.a_pct.std_error,
        "b_t_per_kwh": f.b_t_per_kwh.value, "b_std_error_t_per_kwh": f.b_t_per_kwh.std_error,
        "Axb": f.axb, "Axb_std_error": f.axb_std_error,
        "r2": f.r2, "rmse_pct": f.rmse_pct, "n": f.n, "A_at_bound": f.at_bound,
    })
}

/// The JK drop-weight fit (M-1): pooled over all tests and, when the data has feed sizes, per
/// size.
#[derive(Debug, Clone)]
pub struct JkResult {
    /// The fit to all tests.
    pub pooled: JkFit,
    /// One fit per feed size (mm), when the data has a `size_mm` column.
    pub per_size: Option<Vec<(f64, JkFit)>>,
}

impl JkResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let mut v = jk_json(&self.pooled);
        if let Some(ps) = &self.per_size {
            v["per_size"] = ps
                .iter()
                .map(|(s, f)| {
                    let mut o = jk_json(f);
                    o["size_mm"] = json!(s);
                    o
                })
                .collect();
        }
        v
    }
}

/// JK A, b (M-1) from drop-weight results, pooled and per feed size.
pub fn jk(d: &DropWeightData) -> Result<JkResult> {
    let pooled = fit_jk(&d.ecs_kwh_t, &d.t10_pct)?;
    let per_size = match &d.size_mm {
        Some(s) => Some(fit_jk_by_size(s, &d.ecs_kwh_t, &d.t10_pct)?),
        None => None,
    };
    Ok(JkResult { pooled, per_size })
}

/// King's fit (M-3): a common alpha and one t10 per test.
#[derive(Debug, Clone)]
pub struct KingResult(pub KingFit);

impl KingResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let f = &self.0;
        let per: Vec<Value> = f
            .per_test
            .iter()
            .map(|t| {
                json!({"test": t.id, "alpha": t.alpha.value, "alpha_std_error": t.alpha.std_error,
                    "t10": t.t10.value, "t10_std_error": t.t10.std_error, "r2": t.r2, "rmse_pct": t.rmse_pct})
            })
            .collect();
        json!({
            "alpha": f.alpha.value, "alpha_std_error": f.alpha.std_error,
            "t10": f.t10.iter().map(|p| p.value).collect::<Vec<_>>(),
            "t10_std_error": f.t10.iter().map(|p| p.std_error).collect::<Vec<_>>(),
            "tests": f.ids, "r2": f.r2, "rmse_pct": f.rmse_pct, "n_points": f.n_points,
            "per_test": per,
        })
    }
}

/// King's alpha and one t10 per test (M-3) from t_n data.
pub fn king(tests: &[TnTest]) -> Result<KingResult> {
    let tests: Vec<KingTest> =
        tests.iter().map(|t| KingTest { id: t.id.clone(), n: t.n.clone(), tn_pct: t.tn_pct.clone() }).collect();
    Ok(KingResult(fit_king(&tests)?))
}

/// A term of the linear form of alpha (M-3) by its name (`ecs`, `size`, `wi`, `ln_ecs`,
/// `ln_size`, `ln_wi`); the error's message is what a front end puts after the option's name.
pub fn alpha_term(name: &str) -> std::result::Result<AlphaTerm, String> {
    Ok(match name.trim() {
        "ecs" => AlphaTerm::Ecs,
        "size" => AlphaTerm::Size,
        "wi" => AlphaTerm::Wi,
        "ln_ecs" => AlphaTerm::LnEcs,
        "ln_size" => AlphaTerm::LnSize,
        "ln_wi" => AlphaTerm::LnWi,
        other => return Err(format!("unknown term '{other}' (use ecs, size, wi, ln_ecs, ln_size, ln_wi)")),
    })
}

/// The regression of King's alpha (M-3) and its form.
#[derive(Debug, Clone)]
pub struct AlphaResult {
    /// The fitted model.
    pub model: AlphaModel,
    /// Whether the form was the power law (else linear).
    pub power: bool,
}

impl AlphaResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let m = &self.model;
        let coef: serde_json::Map<String, Value> =
            m.coefficients.iter().map(|c| (c.name.clone(), json!(c.value))).collect();
        let errs: serde_json::Map<String, Value> =
            m.coefficients.iter().map(|c| (c.name.clone(), json!(c.std_error))).collect();
        json!({
            "form": if self.power { "power" } else { "linear" },
            "coefficients": coef, "std_errors": errs, "dropped": m.dropped,
            "r2": m.r2, "r2_ln": m.r2_ln, "rmse": m.rmse, "n": m.n,
        })
    }
}

/// King's alpha as a function of Ecs, feed size and work index (M-3), in `form`.
pub fn alpha(t: &AlphaTable, form: &AlphaForm) -> Result<AlphaResult> {
    let wi = t.wi_kwh_t.clone().unwrap_or_default();
    let model = fit_alpha_model(&t.alpha, &t.ecs_kwh_t, &t.size_mm, &wi, form)?;
    Ok(AlphaResult { model, power: matches!(form, AlphaForm::PowerLaw) })
}

/// The Tavares t10 fit (M-2).
#[derive(Debug, Clone)]
pub struct TavaresResult(pub TavaresFit);

impl TavaresResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let f = &self.0;
        json!({
            "A_pct": f.a_pct.value, "A_std_error_pct": f.a_pct.std_error,
            "b_prime": f.b_prime.value, "b_prime_std_error": f.b_prime.std_error,
            "A_b_prime": f.a_b_prime, "r2": f.r2, "rmse_pct": f.rmse_pct, "n": f.n, "A_at_bound": f.at_bound,
        })
    }
}

/// Tavares t10 model A, b' (M-2) from `(E/E50, t10 %)`.
pub fn tavares(e_over_e50: &[f64], t10_pct: &[f64]) -> Result<TavaresResult> {
    Ok(TavaresResult(fit_tavares(e_over_e50, t10_pct)?))
}

/// The incomplete-beta t-family fit (M-4).
#[derive(Debug, Clone)]
pub struct BetaResult(pub BetaFamilyFit);

impl BetaResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let f = &self.0;
        let per: Vec<Value> = f
            .per_n
            .iter()
            .map(|p| {
                json!({"n": p.n, "a": p.a.value, "a_std_error": p.a.std_error, "b": p.b.value,
                    "b_std_error": p.b.std_error, "r2": p.r2, "rmse_pct": p.rmse_pct, "points": p.points})
            })
            .collect();
        json!({ "t_family": per, "skipped_n10_rows": f.skipped_n10_rows })
    }
}

/// Incomplete-beta t-family a_n, b_n (M-4).
pub fn beta(d: &TFamilyData) -> Result<BetaResult> {
    Ok(BetaResult(fit_beta_family(&d.t10_pct, &d.n, &d.tn_pct)?))
}

/// The fracture-energy fit (M-9), with the unit of the data and whether E_max was fitted.
#[derive(Debug, Clone)]
pub struct FractureResult {
    /// The fit.
    pub fit: FractureFit,
    /// The unit of the energies.
    pub unit: EnergyUnit,
    /// Whether the upper truncation E_max was fitted.
    pub e_max: bool,
}

impl FractureResult {
    /// The `--json` object: the energies' keys end in the data's unit (`_j`, `_j_kg`).
    pub fn json(&self) -> Value {
        let f = &self.fit;
        let suffix = match self.unit {
            EnergyUnit::JoulePerParticle => "j",
            EnergyUnit::JoulePerKg => "j_kg",
        };
        let mut o = serde_json::Map::new();
        o.insert(format!("E50_{suffix}"), json!(f.e50));
        o.insert("sigma".into(), json!(f.sigma));
        if self.e_max {
            o.insert(format!("E_max_{suffix}"), json!(f.e_max));
        }
        o.insert("n".into(), json!(f.n));
        o.insert("log_likelihood".into(), json!(f.log_likelihood));
        o.insert("ks_statistic".into(), json!(f.ks_statistic));
        Value::Object(o)
    }
}

/// The fracture-energy distribution (M-9) by maximum likelihood; `e_max` also fits the upper
/// truncation.
pub fn fracture(energies: &[f64], unit: EnergyUnit, e_max: bool) -> Result<FractureResult> {
    Ok(FractureResult { fit: fit_fracture_energies(energies, e_max)?, unit, e_max })
}

/// The Klimpel-Austin breakage function fit (M-7).
#[derive(Debug, Clone)]
pub struct AustinResult(pub KlimpelAustinFit);

impl AustinResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let f = &self.0;
        json!({
            "phi": f.phi.value, "phi_std_error": f.phi.std_error,
            "gamma": f.gamma.value, "gamma_std_error": f.gamma.std_error,
            "beta": f.beta.value, "beta_std_error": f.beta.std_error,
            "r2": f.r2, "rmse": f.rmse, "n": f.n, "phi_at_bound": f.phi_at_bound,
        })
    }
}

/// The Klimpel-Austin breakage function (M-7) from `(size ratio, cumulative %)`.
pub fn austin(size_ratio: &[f64], cumulative_pct: &[f64]) -> Result<AustinResult> {
    Ok(AustinResult(fit_klimpel_austin(size_ratio, cumulative_pct)?))
}

/// The size distributions of batch-grinding tests (the data of [`selection`]).
#[derive(Debug, Clone)]
pub struct SelectionData {
    /// The sieves.
    pub sieves: SieveSeries,
    /// Grinding times (min), the first 0 (the feed).
    pub times_min: Vec<f64>,
    /// Retained fractions at each time, `[time][class]`.
    pub retained: Vec<Vec<f64>>,
}

impl SelectionData {
    /// The distributions of `d`; `source` (the file) names a distribution that is not one.
    pub fn new(d: &BatchTestData, source: &str) -> Result<Self> {
        let sieves = SieveSeries::explicit(d.size_mm.iter().map(|x| x * 1e-3).collect())?;
        let mut retained = Vec::new();
        for (t, p) in d.times_min.iter().zip(&d.passing_pct) {
            let psd = SizeDistribution::from_passing(sieves.clone(), p.iter().map(|v| v / 100.0).collect())
                .map_err(|e| SimError::Input(format!("{source}: distribution at {t} min: {e}")))?;
            retained.push(psd.retained().to_vec());
        }
        Ok(SelectionData { sieves, times_min: d.times_min.clone(), retained })
    }
}

/// The parameters held fixed in [`selection`]: delta at 0 unless `fit_delta`.
pub fn selection_fixed(fit_delta: bool) -> FixedParams {
    FixedParams { delta: if fit_delta { None } else { Some(0.0) }, ..FixedParams::default() }
}

/// Holds the parameter `name` (`S1_per_min`, `a`, `mu_mm`, `Lambda`, `phi`, `gamma`, `beta`,
/// `delta`, in those units) at `value`; the error's message is what a front end puts after the
/// option's name.
pub fn fix_selection_parameter(fixed: &mut FixedParams, name: &str, value: f64) -> std::result::Result<(), String> {
    let v = value;
    match name.trim() {
        "S1_per_min" => fixed.s1_per_s = Some(v / 60.0),
        "a" => fixed.a = Some(v),
        "mu_mm" => fixed.mu_m = Some(v * 1e-3),
        "Lambda" => fixed.lambda = Some(v),
        "phi" => fixed.phi = Some(v),
        "gamma" => fixed.gamma = Some(v),
        "beta" => fixed.beta = Some(v),
        "delta" => fixed.delta = Some(v),
        other => {
            return Err(format!("unknown parameter '{other}' (S1_per_min, a, mu_mm, Lambda, phi, gamma, beta, delta)"));
        }
    }
    Ok(())
}

/// The Austin selection (M-18) and breakage (M-7) fit to batch-grinding tests.
#[derive(Debug, Clone)]
pub struct SelectionResult(pub AustinBatchFit);

impl SelectionResult {
    /// The parameters in the reported units: name, estimate (absent when not in the model),
    /// scale from the fit's SI value.
    pub fn parameters(&self) -> Vec<(&'static str, Option<&ParamEstimate>, f64)> {
        let f = &self.0;
        vec![
            ("S1_per_min", Some(&f.s1_per_s), 60.0),
            ("a", Some(&f.a), 1.0),
            ("mu_mm", Some(&f.mu_m), 1e3),
            ("Lambda", Some(&f.lambda), 1.0),
            ("phi", f.phi.as_ref(), 1.0),
            ("gamma", f.gamma.as_ref(), 1.0),
            ("beta", f.beta.as_ref(), 1.0),
            ("delta", f.delta.as_ref(), 1.0),
        ]
    }

    /// The `--json` object.
    pub fn json(&self) -> Value {
        let f = &self.0;
        let mut o = serde_json::Map::new();
        for (name, p, scale) in &self.parameters() {
            if let Some(p) = p {
                o.insert(name.to_string(), pe_json(p, *scale));
            }
        }
        json!({
            "parameters": o,
            "free_parameters": f.free_parameters,
            "correlation": f.correlation,
            "r2": f.r2, "rmse": f.rmse, "n_residuals": f.n_residuals,
            "starts": f.starts, "converged_starts": f.converged_starts, "starts_at_best": f.starts_at_best,
        })
    }
}

/// Austin selection (M-18) and Klimpel-Austin breakage (M-7) parameters from the
/// distributions at several times (the first the feed), `fixed` held (see [`selection_fixed`]).
pub fn selection(data: SelectionData, fixed: FixedParams, fit_delta: bool) -> Result<SelectionResult> {
    let times_s: Vec<f64> = data.times_min[1..].iter().map(|t| t * 60.0).collect();
    let batch = BatchData::new(data.sieves, data.retained[0].clone(), times_s, data.retained[1..].to_vec())?;
    let opts = AustinFitOptions { fixed, ..AustinFitOptions::default() };
    Ok(SelectionResult(fit_austin_batch(&batch, &BreakageSpec::KlimpelAustin { fit_delta }, &opts)?))
}

/// First-order disappearance rates (M-19), one per test.
#[derive(Debug, Clone)]
pub struct RateResult {
    /// The test's label and its fit.
    pub fits: Vec<(String, RateFit)>,
}

impl RateResult {
    /// The `--json` object.
    pub fn json(&self) -> Value {
        let v: Vec<Value> = self
            .fits
            .iter()
            .map(|(l, f)| {
                json!({"test": l, "rate_per_min": f.rate_per_s * 60.0, "std_error_per_min": f.std_error.map(|s| s * 60.0),
                    "r2": f.r2, "points_used": f.points_used})
            })
            .collect();
        json!({ "rates": v })
    }
}

/// The first-order breakage rate of each test of disappearance data (M-19); `source` (the
/// file) names a test that fails.
pub fn rate(d: &DisappearanceData, source: &str) -> Result<RateResult> {
    let mut fits = Vec::new();
    for (label, t, w) in &d.tests {
        let f = first_order_rate(t, w).map_err(|e| SimError::Input(format!("{source}: test {label}: {e}")))?;
        fits.push((label.clone(), f));
    }
    Ok(RateResult { fits })
}
