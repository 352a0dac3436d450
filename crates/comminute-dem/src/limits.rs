//! The limits on the size and length of a DEM run, checked before anything is allocated or
//! stepped: the particles of a run ([`MAX_PARTICLES`], [`check_run_size`]) and its steps
//! ([`MAX_STEPS`], [`step_count`]).

use crate::error::{DemError, Result};

/// `x` for a message: as Rust prints it, or with an exponent when huge or tiny (`{}` of 1e300
/// prints all its 301 digits).
pub(crate) fn short_num(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e6).contains(&x.abs()) { format!("{x:.3e}") } else { format!("{x}") }
}

/// The most time steps one run may take: 10^9 (some hours of a small scene, days of a lab mill).
/// A duration that needs more, e.g. `settle_s = 1e308` or a time step 10^-300 of the Rayleigh
/// time, is refused by [`step_count`] before it starts instead of running without end.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// The whole steps of `dt` that cover `duration_s` (`ceil`, a duration that is a whole number of
/// steps up to rounding giving exactly that number); an error naming `key` when the duration is
/// negative or not finite, or the count is above [`MAX_STEPS`].
pub fn step_count(key: &str, duration_s: f64, dt: f64) -> Result<u64> {
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{key}: the duration must be finite and not negative, got {} s",
            short_num(duration_s)
        ))));
    }
    let n = (duration_s / dt * (1.0 - 1e-12)).ceil();
    if !(n.is_finite() && n <= MAX_STEPS as f64) {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{key}: {} s at the time step of {dt:.3e} s is {n:.3e} steps, more than the limit of {MAX_STEPS}; \
             shorten it or use a longer time step",
            short_num(duration_s)
        ))));
    }
    Ok(n as u64)
}

/// The most particles a mill, ore-mill or drop-weight run builds unless the user asks for a
/// large run (`allow_large`, `--allow-large`): 100,000, about 0.3 GB ([`BYTES_PER_PARTICLE`]).
/// The largest shipped runs stay far below it: the 1.8 m slice of `comminute validate ct13` has
/// about 4,200 balls, the lab mill with 15 mm balls 2,200, the default lab mill 467.
pub const MAX_PARTICLES: usize = 100_000;

/// The memory a particle takes in a run, for the estimates of [`check_run_size`]: its state
/// (about 0.4 kB), its six wall-contact slots (1.1 kB) and its share of the neighbour list (about
/// six pairs of 200 bytes), rounded up.
pub const BYTES_PER_PARTICLE: f64 = 3_000.0;

/// Refuses a run of about `particles` particles (an estimate made before anything is allocated)
/// above [`MAX_PARTICLES`] unless `allow_large`; `what` says what was estimated and `fix` what the
/// user can change. The message gives the estimate, its memory, the limit and the flag.
pub fn check_run_size(what: &str, particles: f64, allow_large: bool, fix: &str) -> Result<()> {
    if !particles.is_finite() || particles > u32::MAX as f64 {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{what}: about {particles:.3e} particles, more than any run can hold (at most {} particles); {fix}",
            u32::MAX
        ))));
    }
    if particles > MAX_PARTICLES as f64 && !allow_large {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{what}: about {:.0} particles, about {:.1} GB of memory, above the {MAX_PARTICLES} particles a run takes \
             unless asked: {fix}, or ask for a large run (allow_large = true, or --allow-large)",
            particles,
            particles * BYTES_PER_PARTICLE * 1e-9
        ))));
    }
    Ok(())
}
