//! Population balances, as `comminute pbm batch | continuous | circuit` compute them, from a
//! TOML file or a mapping in the same schema (`comminute_io::pbm_config`); the runs and their
//! results, the commands' `--json` objects, are `comminute_sim::pbm`'s.

use std::path::Path;

use comminute_io::IoError;
use comminute_io::materials::MaterialLibrary;
use comminute_io::pbm_config::{
    parse_batch_config, parse_continuous_config, read_batch_config, read_continuous_config,
};
use comminute_sim::pbm::{self as runs, fractions};
use pyo3::prelude::*;
use serde_json::json;

use crate::convert::{ConfigSource, json_to_py};
use crate::errors::{OrValueError, in_input};
use crate::materials::library;

/// The configuration of a call (a path or a mapping, see [`ConfigSource`]) read with the
/// materials of `library`, and its label in messages.
fn read_config<T>(
    config: &Bound<'_, PyAny>,
    library: Option<&Bound<'_, PyAny>>,
    read: fn(&Path, &MaterialLibrary) -> Result<T, IoError>,
    parse: fn(&Path, &str, &MaterialLibrary) -> Result<T, IoError>,
) -> PyResult<(String, T)> {
    let src = ConfigSource::from_py(config)?;
    let label = src.label();
    let lib = self::library(library)?;
    let cfg = src.read(&lib, read, parse)?;
    Ok((label, cfg))
}

/// Batch grinding (M-17), solved exactly: the retained fractions `w` at each of the
/// configuration's times (`[time][class]`).
#[pyfunction]
#[pyo3(signature = (config, library = None))]
fn pbm_batch<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (label, cfg) = read_config(config, library, read_batch_config, parse_batch_config)?;
    let run = py.detach(|| runs::batch(&cfg)).in_input(&label)?;
    let mut v = run.json();
    v["config"] = json!(label);
    v["breakage"] = json!(cfg.breakage_label);
    v["feed_retained"] = json!(cfg.feed);
    json_to_py(py, &v)
}

/// A continuous mill at steady state (M-20, M-21, M-24, M-26), and in time with `[dynamic]`
/// (M-25).
#[pyfunction]
#[pyo3(signature = (config, library = None))]
fn pbm_continuous<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (label, cfg) = read_config(config, library, read_continuous_config, parse_continuous_config)?;
    if cfg.circuit.is_some() {
        return Err(in_input(&label, "has a [classifier] table: run it with pbm_circuit"));
    }
    let run = py.detach(|| runs::continuous(&cfg)).in_input(&label)?;
    let mut v = run.json();
    v["config"] = json!(label);
    v["breakage"] = json!(cfg.breakage_label);
    v["contents_retained"] = json!(run.report.contents_kg.as_ref().map(|c| fractions(c)));
    json_to_py(py, &v)
}

/// A closed grinding circuit (mill + classifier, M-25b) at steady state: the six streams, the
/// circulating load and the convergence of the solution.
#[pyfunction]
#[pyo3(signature = (config, library = None))]
fn pbm_circuit<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (label, cfg) = read_config(config, library, read_continuous_config, parse_continuous_config)?;
    let Some((curve, configuration)) = &cfg.circuit else {
        return Err(in_input(&label, "a circuit needs a [classifier.whiten] or [classifier.plitt] table"));
    };
    let run = py.detach(|| runs::circuit(&cfg, curve, *configuration)).in_input(&label)?;
    let mut v = run.json();
    v["config"] = json!(label);
    v["breakage"] = json!(cfg.breakage_label);
    json_to_py(py, &v)
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(pbm_batch, m)?)?;
    m.add_function(wrap_pyfunction!(pbm_continuous, m)?)?;
    m.add_function(wrap_pyfunction!(pbm_circuit, m)?)?;
    Ok(())
}
