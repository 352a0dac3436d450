//! `comminute._native`: the Python extension module of comminute, a thin layer over the
//! library crates (the pure-Python package `comminute` wraps it).
//!
//! Every function takes its inputs in the field's units, with the units in the names, as the
//! command line does (`size_mm`, `energy_j_kg`, `t10_pct`), calls the libraries as the command
//! line's commands do, and returns plain Python values: dictionaries whose keys are those of the
//! command line's `--json` output, numbers, and NumPy `float64` arrays for numeric lists. A bad
//! input raises `ValueError` with the message the command line prints (file, line and key
//! included where the libraries name them); a file that cannot be read raises `OSError`.
//!
//! Long computations run with the interpreter released ([`Python::detach`]); a run that reports
//! progress calls back into Python through [`progress::Progress`], which also turns Ctrl-C into
//! a `KeyboardInterrupt`.

use pyo3::prelude::*;

mod breakage;
mod convert;
mod errors;
mod fit;
mod materials;
mod pbm;
pub mod progress;
mod sim;

/// The module: every binding, and `__version__` (the crate's version).
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    materials::register(m)?;
    breakage::register(m)?;
    fit::register(m)?;
    pbm::register(m)?;
    progress::register(m)?;
    sim::register(m)?;
    Ok(())
}
