//! Errors of the mechanistic model.

use comminute_breakage::BreakageError;
use comminute_core::CoreError;
use comminute_pbm::PbmError;
use thiserror::Error;

/// Errors from the mechanistic ball mill model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MechError {
    /// An input value or array was invalid.
    #[error(transparent)]
    Invalid(#[from] CoreError),
    /// A breakage model (fracture energies, t-family, matrix) failed.
    #[error(transparent)]
    Breakage(#[from] BreakageError),
    /// A population-balance helper (M-19 fit, selection function) failed.
    #[error(transparent)]
    Pbm(#[from] PbmError),
    /// A collision spectrum could not be used.
    #[error("collision spectrum: {0}")]
    Spectrum(String),
    /// The time integration failed.
    #[error("time integration failed: {0}")]
    Integration(String),
}

/// Shorthand result type.
pub type Result<T> = std::result::Result<T, MechError>;
