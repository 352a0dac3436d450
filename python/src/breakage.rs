//! Breakage: t_n values of a t-family at one t10 and breakage matrices on any sieve series, as
//! `comminute breakage tn | matrix` compute them.

use comminute_breakage::energy::{beta_family, body_breakage_matrix, king_alpha};
use comminute_breakage::matrix::{BreakageMatrix, KlimpelAustin};
use comminute_breakage::tfamily::{KingFamily, STANDARD_N, TFamily, TFamilyModel, TabulatedFamily};
use comminute_core::sieve::{RATIO_ROOT4_2, RATIO_SQRT2};
use comminute_core::units::kwh_per_t;
use comminute_core::{Material, SieveSeries};
use comminute_io::labdata::{parse_t_family, read_t_family};
use pyo3::prelude::*;
use serde_json::json;

use crate::convert::{TableSource, json_to_py};
use crate::errors::{OrValueError, value_error};
use crate::materials::{library, resolve};

/// The t-family `family` (`beta`, `king`, `tabulated`) of material `m`.
fn family_for(m: &Material, family: &str, alpha: Option<f64>, table: Option<&TableSource>) -> PyResult<TFamilyModel> {
    Ok(match family {
        "tabulated" => {
            let table =
                table.ok_or_else(|| value_error("family 'tabulated' needs table= (columns t10_pct, n, tn_pct)"))?;
            let d = table.read(read_t_family, parse_t_family)?;
            let f = TabulatedFamily::from_rows(&d.t10_pct, &d.n, &d.tn_pct).in_input(table.label())?;
            TFamilyModel::Tabulated(f)
        }
        "beta" => TFamilyModel::IncompleteBeta(beta_family(m).or_value_error()?),
        "king" => {
            let alpha = match alpha {
                Some(a) => a,
                None => king_alpha(m).or_value_error()?,
            };
            TFamilyModel::King(KingFamily::new(alpha).or_value_error()?)
        }
        other => return Err(value_error(format!("family: '{other}' is not beta, king or tabulated"))),
    })
}

/// t_n (%) of a material's t-family at one t10 (`comminute breakage tn`).
#[pyfunction]
#[pyo3(signature = (material, t10_pct, family = "beta", alpha = None, table = None, n = None, library = None))]
#[allow(clippy::too_many_arguments)]
fn tn<'py>(
    py: Python<'py>,
    material: &Bound<'py, PyAny>,
    t10_pct: f64,
    family: &str,
    alpha: Option<f64>,
    table: Option<TableSource>,
    n: Option<Vec<f64>>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    if !(0.0..=100.0).contains(&t10_pct) {
        return Err(value_error(format!("t10_pct must be a percentage between 0 and 100, got {t10_pct}")));
    }
    let lib = self::library(library)?;
    let m = resolve(&lib, material)?;
    let fam = family_for(&m, family, alpha, table.as_ref())?;
    let ns = n.unwrap_or_else(|| STANDARD_N.to_vec());
    if let Some(bad) = ns.iter().find(|&&n| n <= 1.0 || !n.is_finite()) {
        return Err(value_error(format!("n values must exceed 1, got {bad}")));
    }
    let tn = fam.tn_many(t10_pct, &ns);
    json_to_py(py, &json!({ "material": m.name, "family": fam.label(), "t10_pct": t10_pct, "n": ns, "tn_pct": tn }))
}

/// The sieve series of the options: explicit sizes (mm, coarsest first) or a geometric series.
fn sieve_series(
    sieves_mm: Option<Vec<f64>>,
    top_mm: f64,
    ratio: &Bound<'_, PyAny>,
    classes: i64,
) -> PyResult<SieveSeries> {
    if let Some(list) = sieves_mm {
        return SieveSeries::explicit(list.iter().map(|x| x * 1e-3).collect())
            .map_err(|e| value_error(format!("sieves_mm: {e}")));
    }
    let ratio = match ratio.extract::<String>() {
        Ok(s) => match s.as_str() {
            "sqrt2" => RATIO_SQRT2,
            "root4-2" => RATIO_ROOT4_2,
            s => {
                s.parse::<f64>().map_err(|_| value_error(format!("ratio: '{s}' is not sqrt2, root4-2 or a number")))?
            }
        },
        Err(_) => ratio.extract::<f64>().map_err(|_| value_error("ratio: give sqrt2, root4-2 or a number"))?,
    };
    if classes < 2 {
        return Err(value_error("classes must be at least 2"));
    }
    let classes = usize::try_from(classes).or_value_error()?;
    comminute_core::error::bounded_count("classes", classes, comminute_core::limits::MAX_CLASSES).or_value_error()?;
    SieveSeries::geometric(top_mm * 1e-3, ratio, classes).map_err(|e| value_error(format!("sieve series: {e}")))
}

/// A breakage matrix on a sieve series (`comminute breakage matrix`), in the form `form`.
#[pyfunction]
#[pyo3(signature = (
    model = "beta", material = None, *, sieves_mm = None, top_mm = 4.75, ratio = None, classes = 13,
    t10_pct = None, energy_j_kg = None, ecs_kwh_t = None, alpha = None, table = None,
    phi = None, gamma = None, beta = None, delta = 0.0, form = "density", library = None
))]
#[allow(clippy::too_many_arguments)]
fn breakage_matrix<'py>(
    py: Python<'py>,
    model: &str,
    material: Option<&Bound<'py, PyAny>>,
    sieves_mm: Option<Vec<f64>>,
    top_mm: f64,
    ratio: Option<&Bound<'py, PyAny>>,
    classes: i64,
    t10_pct: Option<f64>,
    energy_j_kg: Option<f64>,
    ecs_kwh_t: Option<f64>,
    alpha: Option<f64>,
    table: Option<TableSource>,
    phi: Option<f64>,
    gamma: Option<f64>,
    beta: Option<f64>,
    delta: f64,
    form: &str,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let default_ratio = "sqrt2".into_pyobject(py)?.into_any();
    let sieves = sieve_series(sieves_mm, top_mm, ratio.unwrap_or(&default_ratio), classes)?;
    if [t10_pct.is_some(), energy_j_kg.is_some(), ecs_kwh_t.is_some()].iter().filter(|&&x| x).count() > 1 {
        return Err(value_error("give one of t10_pct, energy_j_kg and ecs_kwh_t"));
    }
    let lib = self::library(library)?;
    let material = || -> PyResult<Material> {
        let m = material.ok_or_else(|| value_error("material is required for this model"))?;
        resolve(&lib, m)
    };
    let energy = energy_j_kg.or(ecs_kwh_t.map(kwh_per_t));
    let (matrix, label, t10): (BreakageMatrix, String, Option<Vec<f64>>) = match model {
        "beta" | "king" | "tabulated" => {
            let m = material()?;
            let fam = family_for(&m, model, alpha, table.as_ref())?;
            let n = sieves.n_classes();
            let t10 = match (t10_pct, energy) {
                (Some(t), _) => vec![t; n],
                (None, Some(e)) => {
                    let (_, out) = body_breakage_matrix(&m, &sieves, e).or_value_error()?;
                    out.iter().map(|o| o.t10_pct).collect()
                }
                (None, None) => return Err(value_error("give t10_pct, energy_j_kg or ecs_kwh_t")),
            };
            let matrix = py.detach(|| BreakageMatrix::from_t_family(sieves, &fam, &t10)).or_value_error()?;
            (matrix, format!("{} body breakage, material {}", fam.label(), m.name), Some(t10))
        }
        "austin" => {
            let (Some(phi), Some(gamma), Some(beta)) = (phi, gamma, beta) else {
                return Err(value_error("the austin model needs phi, gamma and beta"));
            };
            let p = KlimpelAustin { phi, gamma, beta, delta };
            let matrix = BreakageMatrix::klimpel_austin(sieves, p).or_value_error()?;
            let label = format!("Klimpel-Austin (M-7), phi = {phi}, gamma = {gamma}, beta = {beta}, delta = {delta}");
            (matrix, label, None)
        }
        "abrasion" => {
            let m = material()?;
            let matrix = BreakageMatrix::abrasion(sieves, m.abrasion_d_a_m, m.abrasion_k).or_value_error()?;
            let label = format!(
                "abrasion (M-8), material {}, d_A = {} mm, k = {}",
                m.name,
                m.abrasion_d_a_m * 1e3,
                m.abrasion_k
            );
            (matrix, label, None)
        }
        other => {
            return Err(value_error(format!("model: '{other}' is not beta, king, tabulated, austin or abrasion")));
        }
    };
    let values = match form {
        "density" => matrix.density_matrix(),
        "cumulative" => matrix.cumulative_matrix().to_vec(),
        "normalised" => matrix.without_self_appearance().b,
        other => return Err(value_error(format!("form: '{other}' is not density, cumulative or normalised"))),
    };
    let s = matrix.sieves();
    json_to_py(
        py,
        &json!({
            "model": label,
            "form": form,
            "sieves_mm": s.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "size_mm": s.representative_sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "t10_pct": t10,
            "matrix": values,
        }),
    )
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tn, m)?)?;
    m.add_function(wrap_pyfunction!(breakage_matrix, m)?)?;
    Ok(())
}
