//! Conversions between Python values and the libraries' inputs and outputs: Python mappings
//! into TOML text (read by the same readers as the command line's files), JSON values (the
//! command line's `--json` objects) into Python values, and table data into what the CSV readers
//! read.

use std::path::{Path, PathBuf};

use comminute_io::IoError;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use serde_json::Value;

use crate::errors::{OrIoError, value_error};

/// A Python value as a TOML value (`None`: the key is left out). `key` (dotted) names the value
/// in errors.
pub fn py_to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<Option<toml::Value>> {
    if obj.is_none() {
        return Ok(None);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(obj.extract()?)));
    }
    if obj.is_instance_of::<PyInt>() {
        let v: i64 = obj.extract().map_err(|_| value_error(format!("{key}: {obj} does not fit a 64-bit integer")))?;
        return Ok(Some(toml::Value::Integer(v)));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Some(toml::Value::Float(obj.extract()?)));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Some(toml::Value::String(obj.extract()?)));
    }
    if obj.hasattr("__fspath__")? {
        let os = obj.py().import("os")?;
        let p: String = os.call_method1("fspath", (obj,))?.extract()?;
        return Ok(Some(toml::Value::String(p)));
    }
    // NumPy arrays and scalars: their plain Python form.
    if obj.hasattr("tolist")? && !obj.is_instance_of::<PyList>() {
        return py_to_toml(&obj.call_method0("tolist")?, key);
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return Ok(Some(toml::Value::Table(dict_to_toml(d, key)?)));
    }
    if obj.hasattr("items")? {
        let d = PyDict::new(obj.py());
        d.update(obj.cast()?)?;
        return Ok(Some(toml::Value::Table(dict_to_toml(&d, key)?)));
    }
    if let Ok(iter) = obj.try_iter() {
        let mut out = Vec::new();
        for (k, item) in iter.enumerate() {
            let item = item?;
            match py_to_toml(&item, &format!("{key}[{k}]"))? {
                Some(v) => out.push(v),
                None => return Err(value_error(format!("{key}[{k}]: None is not a value (TOML has no null)"))),
            }
        }
        return Ok(Some(toml::Value::Array(out)));
    }
    Err(PyTypeError::new_err(format!(
        "{key}: a {} is not a configuration value (use numbers, strings, booleans, lists and dicts)",
        obj.get_type().name()?
    )))
}

/// A Python dict as a TOML table (keys must be strings; `None` values are left out).
pub fn dict_to_toml(d: &Bound<'_, PyDict>, key: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let name: String =
            k.extract().map_err(|_| PyTypeError::new_err(format!("{key}: the key {k} is not a string")))?;
        let dotted = if key.is_empty() { name.clone() } else { format!("{key}.{name}") };
        if let Some(v) = py_to_toml(&v, &dotted)? {
            t.insert(name, v);
        }
    }
    Ok(t)
}

/// A Python mapping as the text of a TOML document.
pub fn mapping_to_toml_text(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let table = match py_to_toml(obj, "")? {
        Some(toml::Value::Table(t)) => t,
        _ => return Err(PyTypeError::new_err("a configuration must be a dict (or a path to a TOML file)")),
    };
    toml::to_string(&table).map_err(value_error)
}

/// A JSON value as a Python value: objects as dicts, arrays of numbers as 1-D NumPy `float64`
/// arrays, rectangular arrays of arrays of numbers as 2-D ones, other arrays as lists.
pub fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            if let Some(x) = numbers(a) {
                PyArray1::from_vec(py, x).into_any()
            } else if let Some(rows) = matrix(a) {
                PyArray2::from_vec2(py, &rows).map_err(value_error)?.into_any()
            } else {
                let l = PyList::empty(py);
                for item in a {
                    l.append(json_to_py(py, item)?)?;
                }
                l.into_any()
            }
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, item) in o {
                d.set_item(k, json_to_py(py, item)?)?;
            }
            d.into_any()
        }
    })
}

/// The numbers of an array of numbers only.
fn numbers(a: &[Value]) -> Option<Vec<f64>> {
    a.iter().map(Value::as_f64).collect()
}

/// The rows of a non-empty rectangular array of arrays of numbers.
fn matrix(a: &[Value]) -> Option<Vec<Vec<f64>>> {
    let rows: Vec<Vec<f64>> = a.iter().map(|r| r.as_array().and_then(|r| numbers(r))).collect::<Option<_>>()?;
    let width = rows.first()?.len();
    (width > 0 && rows.iter().all(|r| r.len() == width)).then_some(rows)
}

/// Table data for a CSV reader: a file, or CSV text (a DataFrame or columns written out by the
/// Python layer) with the label that names it in messages.
#[derive(Debug, Clone, FromPyObject)]
pub struct TableSource(
    /// The label of the data in messages (the path of a file).
    pub String,
    /// The file, when the data is one.
    pub Option<PathBuf>,
    /// The CSV text, when the data is not a file.
    pub Option<String>,
);

impl TableSource {
    /// The label of the data in messages.
    pub fn label(&self) -> &str {
        &self.0
    }

    /// The data read by `read` (a file) or `parse` (text).
    pub fn read<T>(
        &self,
        read: fn(&Path) -> Result<T, IoError>,
        parse: fn(&Path, &str) -> Result<T, IoError>,
    ) -> PyResult<T> {
        match (&self.1, &self.2) {
            (Some(p), _) => read(p).or_io_error(),
            (None, Some(t)) => parse(Path::new(&self.0), t).or_io_error(),
            (None, None) => Err(value_error(format!("{}: no data", self.0))),
        }
    }
}

/// A configuration: a TOML file or a Python mapping (as TOML text), with its label.
pub enum ConfigSource {
    /// A TOML file.
    File(PathBuf),
    /// A mapping, as TOML text, labelled in messages.
    Text {
        /// The label of the mapping in messages.
        label: String,
        /// The TOML text.
        text: String,
    },
}

impl ConfigSource {
    /// A path (`str` or `os.PathLike`) or a mapping (labelled `<dict>`).
    pub fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")? {
            return Ok(Self::File(obj.extract()?));
        }
        Ok(Self::Text { label: "<dict>".into(), text: mapping_to_toml_text(obj)? })
    }

    /// The label of the configuration in messages: its path, or `<dict>`.
    pub fn label(&self) -> String {
        match self {
            Self::File(p) => p.display().to_string(),
            Self::Text { label, .. } => label.clone(),
        }
    }

    /// The configuration read by `read` (a file) or `parse` (text).
    pub fn read<T, C: ?Sized>(
        &self,
        ctx: &C,
        read: fn(&Path, &C) -> Result<T, IoError>,
        parse: fn(&Path, &str, &C) -> Result<T, IoError>,
    ) -> PyResult<T> {
        match self {
            Self::File(p) => read(p, ctx).or_io_error(),
            Self::Text { label, text } => parse(Path::new(label), text, ctx).or_io_error(),
        }
    }
}
