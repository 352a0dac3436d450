//! Errors of the population-balance crate.

use comminute_breakage::BreakageError;
use comminute_core::CoreError;
use thiserror::Error;

/// Errors from population-balance models.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PbmError {
    /// An input value or array was invalid.
    #[error(transparent)]
    Invalid(#[from] CoreError),
    /// A breakage model or fit failed.
    #[error(transparent)]
    Breakage(#[from] BreakageError),
    /// An iterative solution did not converge.
    #[error("did not converge: {0}")]
    NoConvergence(String),
    /// A solution came out non-finite or not conserving mass beyond [`MASS_BALANCE_TOLERANCE`]
    /// (rates so large, or rates x times so long, that f64 arithmetic saturates): refused
    /// rather than reported as a wrong table.
    #[error("{0}")]
    Unsolvable(String),
}

/// Relative tolerance of the mass balance of every solution (batch, continuous, circuit,
/// dynamic): a solution whose total mass is off by more, relative to the mass fed, is an
/// [`PbmError::Unsolvable`]. Valid problems close to about 1e-12 (the tests check it).
pub const MASS_BALANCE_TOLERANCE: f64 = 1e-6;

/// Checks that the values of a solution (`what` names it) are finite and that their total is
/// `expected` within [`MASS_BALANCE_TOLERANCE`] of `scale` (the mass fed, or the initial mass).
pub fn check_mass_balance(what: &str, values: &[f64], expected: f64, scale: f64) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(PbmError::Unsolvable(format!(
            "{what}: class {} is not a finite number ({}): the rates are too large for the solver \
             (rates x time overflow); give smaller rates or shorter times",
            i + 1,
            values[i]
        )));
    }
    let total: f64 = values.iter().sum();
    let error = (total - expected).abs() / scale.abs().max(f64::MIN_POSITIVE);
    if error.is_nan() || error > MASS_BALANCE_TOLERANCE {
        return Err(PbmError::Unsolvable(format!(
            "{what}: the mass balance is off by {error:.3e} (relative; tolerance {MASS_BALANCE_TOLERANCE:e}): \
             total {total:e} instead of {expected:e}; the rates are too large (stiff) for the solver, give \
             smaller rates"
        )));
    }
    Ok(())
}

/// Shorthand result type.
pub type Result<T> = std::result::Result<T, PbmError>;
