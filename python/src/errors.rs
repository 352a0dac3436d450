//! Library errors as Python exceptions, with the command line's message text.

use std::fmt::Display;

use comminute_io::IoError;
use pyo3::PyErr;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};

/// A `ValueError` with `message`.
pub fn value_error(message: impl Display) -> PyErr {
    PyValueError::new_err(message.to_string())
}

/// An error of the file layer: `FileNotFoundError` or `OSError` for a file that cannot be read,
/// `ValueError` for its content (the message names file, line and key as the command line's).
pub fn io_error(e: IoError) -> PyErr {
    match &e {
        IoError::Io { error, .. } if error.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        IoError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => value_error(e),
    }
}

/// An error raised by a library from what the input `label` (a file, or a label such as
/// `<dict>`) set, named as the command line names it: `label: message`, unless the message
/// already names it.
pub fn in_input(label: &str, message: impl Display) -> PyErr {
    let message = message.to_string();
    if message.contains(label) { value_error(message) } else { value_error(format!("{label}: {message}")) }
}

/// `Result` into `PyResult` with a `ValueError` of the error's message.
pub trait OrValueError<T> {
    /// The value, or a `ValueError` with the error's text.
    fn or_value_error(self) -> Result<T, PyErr>;
    /// The value, or a `ValueError` with `label: ` before the error's text (see [`in_input`]).
    fn in_input(self, label: &str) -> Result<T, PyErr>;
}

impl<T, E: Display> OrValueError<T> for Result<T, E> {
    fn or_value_error(self) -> Result<T, PyErr> {
        self.map_err(value_error)
    }

    fn in_input(self, label: &str) -> Result<T, PyErr> {
        self.map_err(|e| in_input(label, e))
    }
}

/// `Result<_, IoError>` into `PyResult` through [`io_error`].
pub trait OrIoError<T> {
    /// The value, or the Python exception of the file error.
    fn or_io_error(self) -> Result<T, PyErr>;
}

impl<T> OrIoError<T> for Result<T, IoError> {
    fn or_io_error(self) -> Result<T, PyErr> {
        self.map_err(io_error)
    }
}
