//! Materials: the built-in library, TOML files and mappings in the materials file's schema
//! (`comminute_io::material_toml`), and the library of a call (`MaterialLibrary`).

use std::path::{Path, PathBuf};

use comminute_core::Material;
use comminute_io::material_toml::{parse_materials as parse_doc, read_materials as read_file};
use comminute_io::materials::MaterialLibrary;
use comminute_sim::materials::material_entry;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use crate::convert::{json_to_py, mapping_to_toml_text};
use crate::errors::{OrIoError, OrValueError};

fn materials_to_py<'py>(py: Python<'py>, ms: &[Material]) -> PyResult<Bound<'py, PyList>> {
    let l = PyList::empty(py);
    for m in ms {
        l.append(json_to_py(py, &material_entry(m))?)?;
    }
    Ok(l)
}

/// Parses a materials document given as a mapping (`{"version": 1, "material": [...]}`),
/// `label` naming it in messages.
fn parse_mapping(label: &str, doc: &Bound<'_, PyAny>) -> PyResult<Vec<Material>> {
    let text = mapping_to_toml_text(doc)?;
    parse_doc(Path::new(label), &text).or_io_error()
}

/// The library of a call: the built-in materials and, searched first (the last first), the
/// materials of each `(label, [material mapping, ...])` of `spec`.
pub fn library(spec: Option<&Bound<'_, PyAny>>) -> PyResult<MaterialLibrary> {
    let mut lib = MaterialLibrary::builtin();
    let Some(spec) = spec.filter(|s| !s.is_none()) else { return Ok(lib) };
    for entry in spec.try_iter()? {
        let (label, materials): (String, Bound<'_, PyAny>) = entry?.extract()?;
        let doc = PyDict::new(spec.py());
        doc.set_item("version", 1)?;
        doc.set_item("material", materials)?;
        let ms = parse_mapping(&label, doc.as_any())?;
        lib = lib.with_materials(Path::new(&label), ms);
    }
    Ok(lib)
}

/// The material of a call's `material` argument: a name looked up in `lib`, or a mapping in
/// the schema of a `[[material]]` entry.
pub fn resolve(lib: &MaterialLibrary, material: &Bound<'_, PyAny>) -> PyResult<Material> {
    if material.is_instance_of::<PyString>() {
        let name: String = material.extract()?;
        return lib.get(&name).or_value_error();
    }
    let doc = PyDict::new(material.py());
    doc.set_item("version", 1)?;
    doc.set_item("material", vec![material])?;
    let mut ms = parse_mapping("<material>", doc.as_any())?;
    Ok(ms.remove(0))
}

/// The materials of a TOML file, as mappings in the file's schema.
#[pyfunction]
fn read_materials(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyList>> {
    let ms = read_file(&path).or_io_error()?;
    materials_to_py(py, &ms)
}

/// The materials of a document given as a mapping (`version`, `material` list), checked as a
/// file's are; `label` names it in messages.
#[pyfunction]
#[pyo3(signature = (doc, label = "<dict>".to_string()))]
fn parse_materials<'py>(py: Python<'py>, doc: &Bound<'py, PyAny>, label: String) -> PyResult<Bound<'py, PyList>> {
    let ms = parse_mapping(&label, doc)?;
    materials_to_py(py, &ms)
}

/// Every material of the library: the built-in ones, then those of `library` in order.
#[pyfunction]
#[pyo3(signature = (library = None))]
fn library_all<'py>(py: Python<'py>, library: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyList>> {
    let lib = self::library(library)?;
    materials_to_py(py, &lib.all())
}

/// The material `name` of the library (see `MaterialLibrary::get`).
#[pyfunction]
#[pyo3(signature = (name, library = None))]
fn library_get<'py>(py: Python<'py>, name: &str, library: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
    let lib = self::library(library)?;
    let m = lib.get(name).or_value_error()?;
    json_to_py(py, &material_entry(&m))
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_materials, m)?)?;
    m.add_function(wrap_pyfunction!(parse_materials, m)?)?;
    m.add_function(wrap_pyfunction!(library_all, m)?)?;
    m.add_function(wrap_pyfunction!(library_get, m)?)?;
    Ok(())
}
