//! Fits to laboratory data, as `comminute fit ...` computes them: the data is read by the same
//! readers (from a file, or from CSV text the Python layer writes for a DataFrame or columns)
//! and the fit and its result, the command's `--json` object, are `comminute_sim::fits`'.

use comminute_breakage::fit::king::AlphaForm;
use comminute_io::labdata;
use comminute_sim::fits;
use pyo3::prelude::*;

use crate::convert::{TableSource, json_to_py};
use crate::errors::{OrValueError, value_error};

/// JK A, b (M-1) from drop-weight results (`ecs_kwh_t,t10_pct[,size_mm]`), pooled and per size.
#[pyfunction]
fn fit_jk<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_drop_weight, labdata::parse_drop_weight)?;
    let r = py.detach(|| fits::jk(&d)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// King's alpha and one t10 per test (M-3) from t_n data (`test,n,tn_pct`).
#[pyfunction]
fn fit_king<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let tests = data.read(labdata::read_tn_tests, labdata::parse_tn_tests)?;
    let r = py.detach(|| fits::king(&tests)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// King's alpha as a function of Ecs, feed size and work index (M-3), from
/// `alpha,ecs_kwh_t,size_mm[,wi_kwh_t]`; `form` is `power` or `linear` (with `terms`).
#[pyfunction]
#[pyo3(signature = (data, form = "power", terms = vec!["size".to_string(), "wi".to_string()]))]
fn fit_alpha<'py>(py: Python<'py>, data: TableSource, form: &str, terms: Vec<String>) -> PyResult<Bound<'py, PyAny>> {
    let t = data.read(labdata::read_alpha_table, labdata::parse_alpha_table)?;
    let model = match form {
        "power" => AlphaForm::PowerLaw,
        "linear" => AlphaForm::Linear {
            terms: terms
                .iter()
                .map(|s| fits::alpha_term(s).map_err(|e| value_error(format!("terms: {e}"))))
                .collect::<PyResult<_>>()?,
        },
        other => return Err(value_error(format!("form: '{other}' is not power or linear"))),
    };
    let r = py.detach(|| fits::alpha(&t, &model)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// Tavares t10 model A, b' (M-2) from `e_over_e50,t10_pct`.
#[pyfunction]
fn fit_tavares<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let (x, y) = data.read(labdata::read_tavares, labdata::parse_tavares)?;
    let r = py.detach(|| fits::tavares(&x, &y)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// Incomplete-beta t-family a_n, b_n (M-4) from `t10_pct,n,tn_pct`.
#[pyfunction]
fn fit_beta<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_t_family, labdata::parse_t_family)?;
    let r = py.detach(|| fits::beta(&d)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// The fracture-energy distribution (M-9) by maximum likelihood, from `energy_j` or
/// `energy_j_kg`; `e_max` also fits the upper truncation.
#[pyfunction]
#[pyo3(signature = (data, e_max = false))]
fn fit_fracture<'py>(py: Python<'py>, data: TableSource, e_max: bool) -> PyResult<Bound<'py, PyAny>> {
    let (e, unit) = data.read(labdata::read_fracture_energies, labdata::parse_fracture_energies)?;
    let r = py.detach(|| fits::fracture(&e, unit, e_max)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// The Klimpel-Austin breakage function (M-7) from `size_ratio,cumulative_pct`.
#[pyfunction]
fn fit_austin<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let (r, b) = data.read(labdata::read_cumulative_breakage, labdata::parse_cumulative_breakage)?;
    let fit = py.detach(|| fits::austin(&r, &b)).in_input(data.label())?;
    json_to_py(py, &fit.json())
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
    let dists = fits::SelectionData::new(&d, data.label()).in_input(data.label())?;
    let mut fixed = fits::selection_fixed(fit_delta);
    for (k, v) in &fix {
        fits::fix_selection_parameter(&mut fixed, k, *v).map_err(|e| value_error(format!("fix: {e}")))?;
    }
    let r = py.detach(|| fits::selection(dists, fixed, fit_delta)).in_input(data.label())?;
    json_to_py(py, &r.json())
}

/// First-order breakage rates from disappearance data (M-19): `time_min,remaining_pct[,size_mm]`,
/// one test per `size_mm`.
#[pyfunction]
fn fit_rate<'py>(py: Python<'py>, data: TableSource) -> PyResult<Bound<'py, PyAny>> {
    let d = data.read(labdata::read_disappearance, labdata::parse_disappearance)?;
    let r = fits::rate(&d, data.label()).in_input(data.label())?;
    json_to_py(py, &r.json())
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
