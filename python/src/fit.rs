//! Fits to laboratory data, as `comminute fit ...` computes them: the data is read by the same
//! readers (from a file, or from CSV text the Python layer writes for a DataFrame or columns)
//! and the result is the command's `--json` object.

use comminute_breakage::fit::beta::fit_beta_family;
use comminute_breakage::fit::common::ParamEstimate;
use comminute_breakage::fit::fracture::fit_fracture_energies;
use comminute_breakage::fit::jk::{JkFit, fit_jk as jk_pooled, fit_jk_by_size};
use comminute_breakage::fit::king::{AlphaForm, AlphaTerm, KingTest, fit_alpha_model, fit_king as king_fit};
use comminute_breakage::fit::klimpel_austin::fit_klimpel_austin;
use comminute_breakage::fit::tavares::fit_tavares as tavares_fit;
use comminute_core::{SieveSeries, SizeDistribution};
use comminute_io::labdata::{self, EnergyUnit};
use comminute_pbm::backcalc::{
    AustinFitOptions, BatchData, BreakageSpec, FixedParams, first_order_rate, fit_austin_batch,
};
use pyo3::prelude::*;
use serde_json::{Value, json};

use crate::convert::{TableSource, json_to_py};
use crate::errors::{OrValueError, in_input, value_error};

fn jk_json(f: &JkFit) -> Value {
    json!({
        "A_pct": f.a_pct.value, "A_std_error_pct": f.a_pct.std_error,
        "b_t_per_kwh": f.b_t_per_kwh.value, "b_std_error_t_per_kwh": f.b_t_per_kwh.std_error,
        "Axb": f.axb, "Axb_std_error": f.axb_std_error,
        "r2": f.r2, "rmse_pct": f.rmse_pct, "n": f.n, "A_at_bound": f.at_bound,
    })
}

/// JK A, b (M-1) from drop-weight results (`ecs_kwh_t,t10_pct[,size_mm]`), pooled and per size.
#[pyfunction]
fn fit_jk<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_drop_weight, labdata::parse_drop_weight)?;
    let (pooled, per_size) = py
        .detach(|| -> Result<_, comminute_breakage::BreakageError> {
            let pooled = jk_pooled(&d.ecs_kwh_t, &d.t10_pct)?;
            let per_size = match &d.size_mm {
                Some(s) => Some(fit_jk_by_size(s, &d.ecs_kwh_t, &d.t10_pct)?),
                None => None,
            };
            Ok((pooled, per_size))
        })
        .in_input(data.label())?;
    let mut v = jk_json(&pooled);
    if let Some(ps) = &per_size {
        v["per_size"] = ps
            .iter()
            .map(|(s, f)| {
                let mut o = jk_json(f);
                o["size_mm"] = json!(s);
                o
            })
            .collect();
    }
    json_to_py(py, &v)
}

/// King's alpha and one t10 per test (M-3) from t_n data (`test,n,tn_pct`).
#[pyfunction]
fn fit_king<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let tests: Vec<KingTest> = data
        .read(labdata::read_tn_tests, labdata::parse_tn_tests)?
        .into_iter()
        .map(|t| KingTest { id: t.id, n: t.n, tn_pct: t.tn_pct })
        .collect();
    let f = py.detach(|| king_fit(&tests)).in_input(data.label())?;
    let per: Vec<Value> = f
        .per_test
        .iter()
        .map(|t| {
            json!({"test": t.id, "alpha": t.alpha.value, "alpha_std_error": t.alpha.std_error,
                "t10": t.t10.value, "t10_std_error": t.t10.std_error, "r2": t.r2, "rmse_pct": t.rmse_pct})
        })
        .collect();
    json_to_py(
        py,
        &json!({
            "alpha": f.alpha.value, "alpha_std_error": f.alpha.std_error,
            "t10": f.t10.iter().map(|p| p.value).collect::<Vec<_>>(),
            "t10_std_error": f.t10.iter().map(|p| p.std_error).collect::<Vec<_>>(),
            "tests": f.ids, "r2": f.r2, "rmse_pct": f.rmse_pct, "n_points": f.n_points,
            "per_test": per,
        }),
    )
}

fn parse_term(s: &str) -> PyResult<AlphaTerm> {
    Ok(match s.trim() {
        "ecs" => AlphaTerm::Ecs,
        "size" => AlphaTerm::Size,
        "wi" => AlphaTerm::Wi,
        "ln_ecs" => AlphaTerm::LnEcs,
        "ln_size" => AlphaTerm::LnSize,
        "ln_wi" => AlphaTerm::LnWi,
        other => {
            return Err(value_error(format!(
                "terms: unknown term '{other}' (use ecs, size, wi, ln_ecs, ln_size, ln_wi)"
            )));
        }
    })
}

/// King's alpha as a function of Ecs, feed size and work index (M-3), from
/// `alpha,ecs_kwh_t,size_mm[,wi_kwh_t]`; `form` is `power` or `linear` (with `terms`).
#[pyfunction]
#[pyo3(signature = (data, form = "power", terms = vec!["size".to_string(), "wi".to_string()]))]
fn fit_alpha<'py>(py: Python<'py>, data: TableSource, form: &str, terms: Vec<String>) -> PyResult<Bound<'py, PyAny>> {
    let t = data.read(labdata::read_alpha_table, labdata::parse_alpha_table)?;
    let wi = t.wi_kwh_t.clone().unwrap_or_default();
    let model = match form {
        "power" => AlphaForm::PowerLaw,
        "linear" => AlphaForm::Linear { terms: terms.iter().map(|s| parse_term(s)).collect::<PyResult<_>>()? },
        other => return Err(value_error(format!("form: '{other}' is not power or linear"))),
    };
    let m = py.detach(|| fit_alpha_model(&t.alpha, &t.ecs_kwh_t, &t.size_mm, &wi, &model)).in_input(data.label())?;
    let coef: serde_json::Map<String, Value> =
        m.coefficients.iter().map(|c| (c.name.clone(), json!(c.value))).collect();
    let errs: serde_json::Map<String, Value> =
        m.coefficients.iter().map(|c| (c.name.clone(), json!(c.std_error))).collect();
    json_to_py(
        py,
        &json!({
            "form": form, "coefficients": coef, "std_errors": errs, "dropped": m.dropped,
            "r2": m.r2, "r2_ln": m.r2_ln, "rmse": m.rmse, "n": m.n,
        }),
    )
}

/// Tavares t10 model A, b' (M-2) from `e_over_e50,t10_pct`.
#[pyfunction]
fn fit_tavares<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let (x, y) = data.read(labdata::read_tavares, labdata::parse_tavares)?;
    let f = py.detach(|| tavares_fit(&x, &y)).in_input(data.label())?;
    json_to_py(
        py,
        &json!({
            "A_pct": f.a_pct.value, "A_std_error_pct": f.a_pct.std_error,
            "b_prime": f.b_prime.value, "b_prime_std_error": f.b_prime.std_error,
            "A_b_prime": f.a_b_prime, "r2": f.r2, "rmse_pct": f.rmse_pct, "n": f.n, "A_at_bound": f.at_bound,
        }),
    )
}

/// Incomplete-beta t-family a_n, b_n (M-4) from `t10_pct,n,tn_pct`.
#[pyfunction]
fn fit_beta<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_t_family, labdata::parse_t_family)?;
    let f = py.detach(|| fit_beta_family(&d.t10_pct, &d.n, &d.tn_pct)).in_input(data.label())?;
    let per: Vec<Value> = f
        .per_n
        .iter()
        .map(|p| {
            json!({"n": p.n, "a": p.a.value, "a_std_error": p.a.std_error, "b": p.b.value,
                "b_std_error": p.b.std_error, "r2": p.r2, "rmse_pct": p.rmse_pct, "points": p.points})
        })
        .collect();
    json_to_py(py, &json!({ "t_family": per, "skipped_n10_rows": f.skipped_n10_rows }))
}

/// The fracture-energy distribution (M-9) by maximum likelihood, from `energy_j` or
/// `energy_j_kg`; `e_max` also fits the upper truncation.
#[pyfunction]
#[pyo3(signature = (data, e_max = false))]
fn fit_fracture<'py>(py: Python<'py>, data: TableSource, e_max: bool) -> PyResult<Bound<'py, PyAny>> {
    let (e, unit) = data.read(labdata::read_fracture_energies, labdata::parse_fracture_energies)?;
    let f = py.detach(|| fit_fracture_energies(&e, e_max)).in_input(data.label())?;
    let suffix = match unit {
        EnergyUnit::JoulePerParticle => "j",
        EnergyUnit::JoulePerKg => "j_kg",
    };
    let mut o = serde_json::Map::new();
    o.insert(format!("E50_{suffix}"), json!(f.e50));
    o.insert("sigma".into(), json!(f.sigma));
    if e_max {
        o.insert(format!("E_max_{suffix}"), json!(f.e_max));
    }
    o.insert("n".into(), json!(f.n));
    o.insert("log_likelihood".into(), json!(f.log_likelihood));
    o.insert("ks_statistic".into(), json!(f.ks_statistic));
    json_to_py(py, &Value::Object(o))
}

/// The Klimpel-Austin breakage function (M-7) from `size_ratio,cumulative_pct`.
#[pyfunction]
fn fit_austin<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let (r, b) = data.read(labdata::read_cumulative_breakage, labdata::parse_cumulative_breakage)?;
    let f = py.detach(|| fit_klimpel_austin(&r, &b)).in_input(data.label())?;
    json_to_py(
        py,
        &json!({
            "phi": f.phi.value, "phi_std_error": f.phi.std_error,
            "gamma": f.gamma.value, "gamma_std_error": f.gamma.std_error,
            "beta": f.beta.value, "beta_std_error": f.beta.std_error,
            "r2": f.r2, "rmse": f.rmse, "n": f.n, "phi_at_bound": f.phi_at_bound,
        }),
    )
}

fn pe_json(p: &ParamEstimate, scale: f64) -> Value {
    json!({"value": p.value * scale, "std_error": p.std_error.map(|s| s * scale)})
}

/// Austin selection (M-18) and breakage (M-7) parameters from batch-grinding size distributions
/// (`time_min,size_mm,passing_pct`, time 0 = the feed); `fix` holds parameters at values
/// (`S1_per_min`, `a`, `mu_mm`, `Lambda`, `phi`, `gamma`, `beta`, `delta`).
#[pyfunction]
#[pyo3(signature = (data, fix = Vec::new(), fit_delta = false))]
fn fit_selection<'py>(
    py: Python<'py>,
    data: TableSource,
    fix: Vec<(String, f64)>,
    fit_delta: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_batch_tests, labdata::parse_batch_tests)?;
    let sieves = SieveSeries::explicit(d.size_mm.iter().map(|x| x * 1e-3).collect()).in_input(data.label())?;
    let mut dists = Vec::new();
    for (t, p) in d.times_min.iter().zip(&d.passing_pct) {
        let psd = SizeDistribution::from_passing(sieves.clone(), p.iter().map(|v| v / 100.0).collect())
            .map_err(|e| in_input(data.label(), format!("distribution at {t} min: {e}")))?;
        dists.push(psd.retained().to_vec());
    }
    let mut fixed = FixedParams { delta: if fit_delta { None } else { Some(0.0) }, ..FixedParams::default() };
    for (k, v) in &fix {
        let v = *v;
        match k.trim() {
            "S1_per_min" => fixed.s1_per_s = Some(v / 60.0),
            "a" => fixed.a = Some(v),
            "mu_mm" => fixed.mu_m = Some(v * 1e-3),
            "Lambda" => fixed.lambda = Some(v),
            "phi" => fixed.phi = Some(v),
            "gamma" => fixed.gamma = Some(v),
            "beta" => fixed.beta = Some(v),
            "delta" => fixed.delta = Some(v),
            other => {
                return Err(value_error(format!(
                    "fix: unknown parameter '{other}' (S1_per_min, a, mu_mm, Lambda, phi, gamma, beta, delta)"
                )));
            }
        }
    }
    let times_s: Vec<f64> = d.times_min[1..].iter().map(|t| t * 60.0).collect();
    let batch = BatchData::new(sieves, dists[0].clone(), times_s, dists[1..].to_vec()).in_input(data.label())?;
    let opts = AustinFitOptions { fixed, ..AustinFitOptions::default() };
    let f = py
        .detach(|| fit_austin_batch(&batch, &BreakageSpec::KlimpelAustin { fit_delta }, &opts))
        .in_input(data.label())?;
    let params: Vec<(&str, Option<&ParamEstimate>, f64)> = vec![
        ("S1_per_min", Some(&f.s1_per_s), 60.0),
        ("a", Some(&f.a), 1.0),
        ("mu_mm", Some(&f.mu_m), 1e3),
        ("Lambda", Some(&f.lambda), 1.0),
        ("phi", f.phi.as_ref(), 1.0),
        ("gamma", f.gamma.as_ref(), 1.0),
        ("beta", f.beta.as_ref(), 1.0),
        ("delta", f.delta.as_ref(), 1.0),
    ];
    let mut o = serde_json::Map::new();
    for (name, p, scale) in &params {
        if let Some(p) = p {
            o.insert(name.to_string(), pe_json(p, *scale));
        }
    }
    json_to_py(
        py,
        &json!({
            "parameters": o,
            "free_parameters": f.free_parameters,
            "correlation": f.correlation,
            "r2": f.r2, "rmse": f.rmse, "n_residuals": f.n_residuals,
            "starts": f.starts, "converged_starts": f.converged_starts, "starts_at_best": f.starts_at_best,
        }),
    )
}

/// First-order breakage rates from disappearance data (M-19): `time_min,remaining_pct[,size_mm]`,
/// one test per `size_mm`.
#[pyfunction]
fn fit_rate<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_disappearance, labdata::parse_disappearance)?;
    let mut fits = Vec::new();
    for (label, t, w) in &d.tests {
        let f = first_order_rate(t, w).map_err(|e| in_input(data.label(), format!("test {label}: {e}")))?;
        fits.push((label.clone(), f));
    }
    let v: Vec<Value> = fits
        .iter()
        .map(|(l, f)| {
            json!({"test": l, "rate_per_min": f.rate_per_s * 60.0, "std_error_per_min": f.std_error.map(|s| s * 60.0),
                "r2": f.r2, "points_used": f.points_used})
        })
        .collect();
    json_to_py(py, &json!({ "rates": v }))
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fit_jk, m)?)?;
    m.add_function(wrap_pyfunction!(fit_king, m)?)?;
    m.add_function(wrap_pyfunction!(fit_alpha, m)?)?;
    m.add_function(wrap_pyfunction!(fit_tavares, m)?)?;
    m.add_function(wrap_pyfunction!(fit_beta, m)?)?;
    m.add_function(wrap_pyfunction!(fit_fracture, m)?)?;
    m.add_function(wrap_pyfunction!(fit_austin, m)?)?;
    m.add_function(wrap_pyfunction!(fit_selection, m)?)?;
    m.add_function(wrap_pyfunction!(fit_rate, m)?)?;
    Ok(())
}
