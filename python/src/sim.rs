//! The main job and the DEM from Python, over `comminute-sim` as the command line uses it:
//! `simulate` (DEM of the mill -> collision spectra -> the mechanistic model), sweeps with their
//! DEM cache, DEM mills from a configuration or keywords, scenes, and checkpoints to continue
//! them. The summaries are those the command line prints with `--json`; long runs release the
//! interpreter and report progress through [`crate::progress::Progress`] (Ctrl-C stops them
//! with `KeyboardInterrupt`).

use std::path::{Path, PathBuf};

use comminute_dem::checkpoint::{self, CheckpointKind};
use comminute_dem::mill::{MillCheckpoint, run_mill_from};
use comminute_dem::progress::Stoppable;
use comminute_dem::world::World;
use comminute_io::dem_config::{DemConfig, parse_dem_config, read_dem_config};
use comminute_io::simulate_config::{
    DEFAULT_SIMULATE_TOML, SimulateConfig, parse_simulate_config, read_simulate_config,
};
use comminute_sim::dem_run::{mill_spec, mill_summary, scene_summary};
use comminute_sim::simulate::{RunOptions, Simulation, simulate as run_simulation};
use comminute_sim::sweep::SweepPlan;
use comminute_sim::{SimError, dem_run};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::convert::{dict_to_toml, json_to_py, mapping_to_toml_text};
use crate::errors::{io_error, value_error};
use crate::materials::library;
use crate::progress::Progress;

/// A pipeline error as a Python exception: `ValueError` for bad input, `OSError` for a file
/// that cannot be read, `RuntimeError` for a run that failed on good input (an unstable DEM).
fn sim_error(e: SimError) -> PyErr {
    match e {
        SimError::Io(e) => io_error(e),
        e if e.is_input() => value_error(e),
        e => PyRuntimeError::new_err(e.to_string()),
    }
}

/// The result of a run that reported to `progress`: the exception that stopped it (Ctrl-C, or
/// one the callback raised), else the run's value or its error.
fn finish<T>(progress: Progress, r: Result<T, SimError>) -> PyResult<T> {
    let r = progress.finish(r)?;
    r.map_err(sim_error)
}

/// The configuration of `simulate` and `sweep`: a TOML file, a dict in its schema (labelled
/// `<dict>`), or `None` for the embedded default.
fn simulate_config(config: Option<&Bound<'_, PyAny>>) -> PyResult<SimulateConfig> {
    let parse = |label: &str, text: &str| parse_simulate_config(Path::new(label), text).map_err(io_error);
    match config.filter(|c| !c.is_none()) {
        None => parse("<default>", DEFAULT_SIMULATE_TOML),
        Some(c) if c.is_instance_of::<PyString>() || c.hasattr("__fspath__")? => {
            let p: PathBuf = c.extract()?;
            read_simulate_config(&p).map_err(io_error)
        }
        Some(c) => parse("<dict>", &mapping_to_toml_text(c)?),
    }
}

/// The embedded default configuration of `simulate` (TOML text).
#[pyfunction]
fn default_simulate_config() -> &'static str {
    DEFAULT_SIMULATE_TOML
}

/// Arrays of floats as a 2-D array (rows of equal length).
fn rows<'py>(py: Python<'py>, v: &[Vec<f64>]) -> PyResult<Bound<'py, PyAny>> {
    if v.is_empty() {
        return Ok(PyArray2::<f64>::zeros(py, [0, 0], false).into_any());
    }
    Ok(PyArray2::from_vec2(py, v).map_err(value_error)?.into_any())
}

/// The arrays of a finished simulation, beside its summary.
fn simulation_py<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
    let cfg = &sim.config;
    let mech = &sim.mechanistic;
    let n = cfg.sieves.n_classes();
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, &sim.summary(sim.wall_s))?)?;
    d.set_item("config_text", &cfg.text)?;
    d.set_item("sieves_mm", PyArray1::from_vec(py, cfg.sieves.sizes().iter().map(|x| x * 1e3).collect()))?;
    d.set_item("times_min", PyArray1::from_vec(py, mech.batch.times_s.iter().map(|t| t / 60.0).collect()))?;
    d.set_item("retained", rows(py, &mech.batch.retained)?)?;
    d.set_item("passing_pct", rows(py, &sim.passing_pct())?)?;
    d.set_item("p80_um", mech.p80_m.iter().map(|p| p.map(|v| v * 1e6)).collect::<Vec<_>>())?;
    let r = &mech.rates;
    d.set_item("rate_size_mm", PyArray1::from_vec(py, r.iter().map(|r| r.size_m * 1e3).collect()))?;
    d.set_item("k_per_min", PyArray1::from_vec(py, r.iter().map(|r| r.rate_per_s * 60.0).collect()))?;
    // Each parent class's breakage function is a column, as in breakage_function.csv.
    let b: Vec<Vec<f64>> = (0..n).map(|i| r.iter().map(|r| r.breakage_function[i]).collect()).collect();
    d.set_item("breakage_function", rows(py, &b)?)?;
    let spectra = PyDict::new(py);
    for t in &sim.environment.types {
        let s = PyDict::new(py);
        s.set_item("energy_j", PyArray1::from_vec(py, t.bins.iter().map(|b| b.energy_j).collect()))?;
        s.set_item("probability", PyArray1::from_vec(py, t.bins.iter().map(|b| b.probability).collect()))?;
        s.set_item("frequency_per_s", t.frequency_per_s)?;
        spectra.set_item(&t.name, s)?;
    }
    d.set_item("spectra", spectra)?;
    match &sim.dem {
        Some(rec) => {
            let dem = PyDict::new(py);
            dem.set_item("energies_ball_ball_j", PyArray1::from_vec(py, rec.energies_ball_ball_j.clone()))?;
            dem.set_item("energies_ball_wall_j", PyArray1::from_vec(py, rec.energies_ball_wall_j.clone()))?;
            dem.set_item("frequency_ball_ball_per_s", rec.frequency_ball_ball_per_s)?;
            dem.set_item("frequency_ball_wall_per_s", rec.frequency_ball_wall_per_s)?;
            dem.set_item("power_w", rec.power_w)?;
            dem.set_item("n_balls", rec.n_balls)?;
            d.set_item("dem", dem)?;
        }
        None => d.set_item("dem", py.None())?,
    }
    Ok(d)
}

/// The main job (`comminute simulate`): the DEM of the configuration's mill (or its spectra
/// tables) -> the mechanistic model's batch grinding and rates. Returns the summary (the
/// command's `summary.json`) and the products, rates, breakage function and spectra as arrays.
#[pyfunction]
#[pyo3(signature = (config = None, *, threads = 0, allow_large = false, progress = None, library = None))]
fn simulate<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    threads: usize,
    allow_large: bool,
    progress: Option<Py<PyAny>>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = simulate_config(config)?;
    let lib = self::library(library)?;
    let mut reporter = Progress::new(progress);
    let opts = RunOptions { threads, allow_large };
    let r = py.detach(|| run_simulation(&cfg, &lib, &opts, &mut Stoppable(|f| reporter.report(f))));
    let sim = finish(reporter, r)?;
    simulation_py(py, &sim)
}

/// A sweep (`comminute sweep`): the DEM of every mill of the `[sweep]` grid (side by side, one
/// thread each; cached in the folder `cache`, or in a temporary folder removed afterwards) and
/// the mechanistic model of every point. Returns the summary (`sweep.json`), the table's
/// columns and its rows (as `sweep.csv` holds them).
#[pyfunction]
#[pyo3(signature = (config, *, cache = None, allow_large = false, progress = None, library = None))]
fn sweep<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    cache: Option<PathBuf>,
    allow_large: bool,
    progress: Option<Py<PyAny>>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = simulate_config(Some(config))?;
    let lib = self::library(library)?;
    let plan = SweepPlan::new(&cfg, &lib).map_err(sim_error)?;
    // Without a cache folder: a temporary one, removed after the run.
    let temp = cache.is_none().then(|| {
        static RUNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let k = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        std::env::temp_dir().join(format!("comminute-sweep-{}-{k}", std::process::id()))
    });
    let folder = cache.as_deref().or(temp.as_deref()).expect("a cache folder or a temporary one");
    let mut reporter = Progress::new(progress);
    let r = py.detach(|| plan.run(&lib, folder, allow_large, &mut Stoppable(|f| reporter.report(f))));
    if let Some(t) = &temp {
        let _ = std::fs::remove_dir_all(t);
    }
    let s = finish(reporter, r)?;
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, &s.summary)?)?;
    d.set_item("header", s.header.clone())?;
    d.set_item("rows", s.rows.clone())?;
    d.set_item("csv", s.csv())?;
    Ok(d)
}

/// A checkpoint to continue from: the text `seal` wrote (it starts with `{`), or its file.
fn checkpoint_text(resume: &str) -> PyResult<(String, String)> {
    if resume.trim_start().starts_with('{') {
        return Ok(("<checkpoint>".into(), resume.to_string()));
    }
    let text = std::fs::read_to_string(resume)
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("reading the checkpoint {resume}: {e}")))?;
    Ok((resume.to_string(), text))
}

/// Opens a checkpoint of `kind` and checks its world; errors name `label`.
fn open_checkpoint<T: serde::de::DeserializeOwned>(
    py: Python<'_>,
    label: &str,
    text: &str,
    kind: CheckpointKind,
    world: impl Fn(&T) -> &World,
) -> PyResult<T> {
    let opened = checkpoint::open::<T>(kind, text).map_err(|e| value_error(format!("checkpoint {label}: {e}")))?;
    if !opened.verified {
        let msg = std::ffi::CString::new(format!(
            "checkpoint {label}: no checksum (a file of an earlier version): its content is checked, but an edit \
             cannot be detected; the checkpoint of this run has one"
        ))
        .map_err(value_error)?;
        PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyUserWarning>(), &msg, 1)?;
    }
    checkpoint::validate_world(world(&opened.value)).map_err(|e| value_error(format!("checkpoint {label}: {e}")))?;
    Ok(opened.value)
}

/// What a DEM run returns: its summary, the collision energies of each type above the cut-off
/// (J), the particles of its final world in the order of their ids (positions in m, lab frame,
/// velocities in m/s, radii in m) and its checkpoint (text).
fn dem_run_dict<'py>(
    py: Python<'py>,
    summary: &serde_json::Value,
    spectrum: &comminute_dem::spectrum::Spectrum,
    w: &World,
    checkpoint: String,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, summary)?)?;
    d.set_item("energies_ball_ball_j", PyArray1::from_vec(py, spectrum.energies_ball_ball_j.clone()))?;
    d.set_item("energies_ball_wall_j", PyArray1::from_vec(py, spectrum.energies_ball_wall_j.clone()))?;
    let order = w.indices_by_id();
    let v3 = |v: &[glam::DVec3]| order.iter().map(|&i| v[i].to_array().to_vec()).collect::<Vec<_>>();
    d.set_item("positions_m", rows(py, &v3(&w.pos))?)?;
    d.set_item("velocities_m_s", rows(py, &v3(&w.vel))?)?;
    d.set_item("radii_m", PyArray1::from_vec(py, order.iter().map(|&i| w.radius[i]).collect()))?;
    d.set_item("checkpoint", checkpoint)?;
    Ok(d)
}

/// The `[mill]` table of a DEM mill: `config` (a `dem run` TOML file with a `[mill]`, or a dict
/// of `[mill]` keys) with the keywords `keys` over it; the label and the TOML text to parse.
fn mill_config(config: Option<&Bound<'_, PyAny>>, keys: Option<&Bound<'_, PyDict>>) -> PyResult<(String, String)> {
    let (label, mut doc): (String, toml::Table) = match config.filter(|c| !c.is_none()) {
        Some(c) if c.is_instance_of::<PyString>() || c.hasattr("__fspath__")? => {
            let p: PathBuf = c.extract()?;
            let text = std::fs::read_to_string(&p)
                .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("reading {}: {e}", p.display())))?;
            let doc = toml::from_str(&text).map_err(|e| value_error(format!("{}: {e}", p.display())))?;
            (p.display().to_string(), doc)
        }
        Some(c) => {
            let d = c.cast::<PyDict>().map_err(|_| PyTypeError::new_err("config must be a TOML file or a dict"))?;
            let mut doc = toml::Table::new();
            doc.insert("version".into(), toml::Value::Integer(1));
            doc.insert("mill".into(), toml::Value::Table(dict_to_toml(d, "mill")?));
            ("<dict>".into(), doc)
        }
        None => {
            let mut doc = toml::Table::new();
            doc.insert("version".into(), toml::Value::Integer(1));
            doc.insert("mill".into(), toml::Value::Table(toml::Table::new()));
            ("<keywords>".into(), doc)
        }
    };
    if let Some(k) = keys.filter(|k| !k.is_empty()) {
        let over = dict_to_toml(k, "mill")?;
        let mill = doc.entry("mill").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(t) = mill.as_table_mut() else { return Err(value_error(format!("{label}: mill is not a table"))) };
        t.extend(over);
    }
    Ok((label, toml::to_string(&doc).map_err(value_error)?))
}

/// A DEM mill (`comminute dem mill` / `dem run` of a `[mill]`): settle, spin up, warm up and
/// measure, or continue from a checkpoint (`resume`: its text or file). Returns the summary
/// (the command's `--json`), the collision energies of each type above the cut-off (J), the
/// particles (in the order of their ids) and the checkpoint to continue from (text).
#[pyfunction]
#[pyo3(signature = (config = None, *, threads = 0, allow_large = false, progress = None, resume = None, **keys))]
fn dem_mill<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    threads: usize,
    allow_large: bool,
    progress: Option<Py<PyAny>>,
    resume: Option<String>,
    keys: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (label, text) = mill_config(config, keys)?;
    let m = match parse_dem_config(Path::new(&label), &text).map_err(io_error)? {
        DemConfig::Mill(m) => m,
        _ => return Err(value_error(format!("{label}: not a mill (a [mill] table without [ore]); use dem_scene"))),
    };
    let threads = RunOptions { threads, allow_large }.dem_threads();
    let (spec, mill_json) = mill_spec(&m, threads, allow_large).map_err(sim_error)?;
    let start = match &resume {
        Some(r) => {
            let (l, t) = checkpoint_text(r)?;
            Some(open_checkpoint(py, &l, &t, CheckpointKind::Mill, |cp: &MillCheckpoint| &cp.world)?)
        }
        None => None,
    };
    let mut reporter = Progress::new(progress);
    let r =
        py.detach(|| run_mill_from(&spec, start, &mut Stoppable(|f| reporter.report(f)), None).map_err(SimError::from));
    let r = finish(reporter, r)?;
    let cp = checkpoint::seal(CheckpointKind::Mill, &r.checkpoint).map_err(sim_error_dem)?;
    dem_run_dict(py, &mill_summary(&r, &mill_json), &r.spectrum, &r.checkpoint.world, cp)
}

fn sim_error_dem(e: comminute_dem::DemError) -> PyErr {
    sim_error(SimError::from(e))
}

/// A DEM scene (`comminute dem run` of a configuration with `[run]` and `[[particle]]`, or a
/// dict in that schema), or its continuation from a checkpoint (`resume`). Returns the summary
/// (the command's `--json`), the particles at the end and the checkpoint (text).
#[pyfunction]
#[pyo3(signature = (config, *, threads = None, progress = None, resume = None, library = None))]
fn dem_scene<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
    resume: Option<String>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let lib = self::library(library)?;
    let (path, cfg) = if config.is_instance_of::<PyString>() || config.hasattr("__fspath__")? {
        let p: PathBuf = config.extract()?;
        let c = read_dem_config(&p).map_err(io_error)?;
        (p, c)
    } else {
        let p = PathBuf::from("<dict>");
        let c = parse_dem_config(&p, &mapping_to_toml_text(config)?).map_err(io_error)?;
        (p, c)
    };
    let DemConfig::Scene(mut scene, breakage) = cfg else {
        return Err(value_error(format!("{}: not a scene ([run] and [[particle]]); use dem_mill", path.display())));
    };
    if let Some(t) = threads {
        if t == 0 {
            return Err(value_error("threads must be at least 1"));
        }
        scene.threads = t;
    }
    if let Some(b) = &breakage {
        scene.breakage = Some(b.resolve(&path, &scene, &lib).map_err(io_error)?);
    }
    let start = match &resume {
        Some(r) => {
            let (l, t) = checkpoint_text(r)?;
            Some(open_checkpoint(py, &l, &t, CheckpointKind::Scene, |w: &World| w)?)
        }
        None => None,
    };
    let mut reporter = Progress::new(progress);
    let r = py.detach(|| {
        comminute_dem::scene::run_scene_from(&scene, start, &mut Stoppable(|f| reporter.report(f)))
            .map_err(SimError::from)
    });
    let r = finish(reporter, r)?;
    let cp = checkpoint::seal(CheckpointKind::Scene, &r.world).map_err(sim_error_dem)?;
    dem_run_dict(py, &scene_summary(&r, &scene), &r.spectrum, &r.world, cp)
}

/// Reads an STL drum (`scale_m_per_unit`) and returns its triangle count: the check of a drum
/// file before a long run.
#[pyfunction]
#[pyo3(signature = (path, scale_m_per_unit = 1.0))]
fn drum_stl_triangles(path: PathBuf, scale_m_per_unit: f64) -> PyResult<usize> {
    Ok(dem_run::read_drum_stl(&path, scale_m_per_unit).map_err(sim_error)?.len())
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(default_simulate_config, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(dem_mill, m)?)?;
    m.add_function(wrap_pyfunction!(dem_scene, m)?)?;
    m.add_function(wrap_pyfunction!(drum_stl_triangles, m)?)?;
    Ok(())
}
