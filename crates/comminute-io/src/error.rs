//! Errors of the file layer; each names the file and, where there is one, the line and field.

use std::path::PathBuf;

use thiserror::Error;

/// A file could not be read, parsed or written.
#[derive(Debug, Error)]
pub enum IoError {
    /// Operating-system error on a file. The OS error is part of the message and deliberately
    /// not an error `source`, so that an error chain (`{:#}`) does not print it twice.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// Malformed text (a row with the wrong number of fields, a byte that is not UTF-8).
    #[error("{path}, line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A required column is absent from the header.
    #[error("{path}: missing column '{column}' (the header has: {header})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// The columns present.
        header: String,
    },
    /// A field holds an invalid value.
    #[error("{path}, line {line}, field '{field}': {message}")]
    Field {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// The column name.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The file has no data rows, or too few for the purpose.
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A configuration key holds an invalid value: `FILE: key = value: message` (the value as
    /// the user wrote it, cut when long; left out where the message says it).
    #[error("{path}: {key}{}: {message}", value.as_ref().map(|v| format!(" = {v}")).unwrap_or_default())]
    Key {
        /// The file.
        path: PathBuf,
        /// The dotted key, e.g. `selection.austin.Lambda`.
        key: String,
        /// The value written there, when the message does not show it.
        value: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A TOML document failed to parse or deserialise (the message carries line and column).
    #[error("{path}: {message}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line, column and key.
        message: String,
    },
    /// An output file or folder cannot be written where asked (it is an input of the run, a
    /// folder of other files, or a finished folder's manifest disagrees with its files).
    #[error("{path}: {message}")]
    Output {
        /// The output path.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },
}
