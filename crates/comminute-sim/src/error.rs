//! Errors of the pipeline: those of the libraries it calls, and its own.

use std::path::PathBuf;

use comminute_breakage::BreakageError;
use comminute_core::CoreError;
use comminute_dem::DemError;
use comminute_io::IoError;
use comminute_mechanistic::MechError;
use comminute_pbm::PbmError;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// An error of a pipeline run. Its message is the one the CLI prints: the file, line and key
/// the user wrote where the input was at fault.
#[derive(Debug, Error)]
pub enum SimError {
    /// Reading a configuration, a table or a material file.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A value out of range (a material not found, a bad sieve).
    #[error(transparent)]
    Core(#[from] CoreError),
    /// A breakage model or a fit to laboratory data.
    #[error(transparent)]
    Breakage(#[from] BreakageError),
    /// The DEM of a mill.
    #[error("DEM of the mill: {0}")]
    Dem(DemError),
    /// The mechanistic model.
    #[error(transparent)]
    Mechanistic(#[from] MechError),
    /// A population-balance relation (the scale-up, Bond's law).
    #[error(transparent)]
    Pbm(#[from] PbmError),
    /// A file of the pipeline's own (a cached DEM record) could not be read or written.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An input the pipeline cannot use, with what to change.
    #[error("{0}")]
    Input(String),
    /// Conditions of a sweep that failed while the others finished (their DEM records are in
    /// the cache, so a rerun does only the rest).
    #[error("{}", sweep_failures(failures, *conditions))]
    Sweep {
        /// The failed conditions, in the order of the grid.
        failures: Vec<Failure>,
        /// Conditions of the sweep in all.
        conditions: usize,
    },
    /// An error of a library with what the pipeline was doing (`"{context}: {source}"`).
    #[error("{context}: {}", chain(inner))]
    Context {
        /// What was being done: a file, a collision type, a sweep point.
        context: String,
        /// The error (its message and those of its sources are this one's).
        inner: Box<SimError>,
    },
}

impl From<DemError> for SimError {
    fn from(e: DemError) -> Self {
        SimError::Dem(e)
    }
}

/// A condition of a sweep that failed, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The condition in words: the material, then the mill.
    pub condition: String,
    /// The error's message.
    pub error: String,
}

/// The message of [`SimError::Sweep`]: a count, then one line per failed condition.
fn sweep_failures(failures: &[Failure], conditions: usize) -> String {
    let mut s = format!(
        "{} of {conditions} sweep conditions failed (the others finished; their DEM runs are in the cache, so a rerun does only the rest):",
        failures.len()
    );
    for f in failures {
        s.push_str(&format!("\n  {}: {}", f.condition, f.error));
    }
    s
}

/// An error's message followed by those of its sources, `": "` between them.
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut next = e.source();
    while let Some(c) = next {
        s.push_str(": ");
        s.push_str(&c.to_string());
        next = c.source();
    }
    s
}

impl SimError {
    /// This error with `context` in front of its message.
    pub fn context(self, context: impl Into<String>) -> Self {
        SimError::Context { context: context.into(), inner: Box::new(self) }
    }

    /// Whether the run was stopped by its progress observer (Ctrl-C in a front end), not failed.
    pub fn is_stopped(&self) -> bool {
        match self {
            SimError::Dem(DemError::Stopped { .. }) => true,
            SimError::Context { inner, .. } => inner.is_stopped(),
            _ => false,
        }
    }

    /// Whether the error lies in the user's input (a file, a key, a value) rather than in a run
    /// that failed on good input (an unstable DEM, a stopped run): front ends raise the first as
    /// a bad-value error (Python's `ValueError`).
    pub fn is_input(&self) -> bool {
        match self {
            SimError::Io(_) | SimError::Core(_) | SimError::Breakage(_) | SimError::Input(_) | SimError::Pbm(_) => true,
            SimError::Dem(e) => matches!(e, DemError::Invalid(_) | DemError::Checkpoint(_) | DemError::Mesh(_)),
            SimError::Mechanistic(_) | SimError::File { .. } | SimError::Sweep { .. } => false,
            SimError::Context { inner, .. } => inner.is_input(),
        }
    }
}

/// The pipeline's result type.
pub type Result<T> = std::result::Result<T, SimError>;

/// Adds context to the error of a fallible result.
pub trait Context<T> {
    /// The error, if any, with `context` in front of its message.
    fn context(self, context: impl Into<String>) -> Result<T>;
    /// [`Context::context`] with the context computed only on error.
    fn with_context<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: Into<SimError>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }
    fn with_context<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }
}
