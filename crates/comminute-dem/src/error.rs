//! Errors of the DEM crate.

use comminute_core::CoreError;
use thiserror::Error;

/// Errors from building or running a DEM simulation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DemError {
    /// An input value was invalid.
    #[error(transparent)]
    Invalid(#[from] CoreError),
    /// A checkpoint is damaged, edited, of another version, or inconsistent
    /// ([`crate::checkpoint`]); the message names the field and the index.
    #[error("{0}")]
    Checkpoint(String),
    /// The simulation became unstable (non-finite state or excessive overlap).
    #[error("unstable at t = {time_s} s, particle {particle}: {message}")]
    Unstable {
        /// Simulated time (s).
        time_s: f64,
        /// The particle's id ([`crate::world::World::id`](crate::world::WorldState::id): its index unless the world renumbers
        /// its particles).
        particle: usize,
        /// What happened and what to do.
        message: String,
    },
    /// An observer of the run (e.g. a snapshot writer) failed.
    #[error("output failed: {0}")]
    Observer(String),
    /// The thread pool could not be built.
    #[error("threads: {0}")]
    Threads(String),
    /// Balls could not be inserted.
    #[error("insertion failed: {0}")]
    Insertion(String),
    /// A triangle mesh (STL) could not be read or is unusable.
    #[error("mesh: {0}")]
    Mesh(String),
    /// The run's progress observer stopped it ([`crate::progress::Stoppable`]): no result.
    #[error("stopped at {:.1} % of the run, on request", 100.0 * fraction_done)]
    Stopped {
        /// Fraction of the run's steps done when it stopped.
        fraction_done: f64,
    },
}

/// Shorthand result type.
pub type Result<T> = std::result::Result<T, DemError>;
