//! Upper limits of the counts a user gives (in a configuration file or on the command line),
//! checked with [`crate::error::bounded_count`] before anything is allocated or looped over.
//!
//! The limits are generous for real work: each is at least ten times what a published study
//! uses, and at the limit the memory and time stay those of a desktop run. They exist so that a
//! mistyped or absurd number (`classes = 4294967296`) is refused with the key, the value and the
//! limit instead of aborting on memory, overflowing a capacity or running without end.

/// Sieves (= size classes, the sink included) of a sieve series. A sqrt(2) series of 1,000
/// sieves spans 150 decades of size; the breakage matrix at the limit is 8 MB.
pub const MAX_CLASSES: usize = 1_000;

/// Mixers of a residence-time model (tanks in series, small mixers of Austin's model).
pub const MAX_MIXERS: usize = 10_000;

/// Time points of one output (report times, feed steps, samples).
pub const MAX_TIME_POINTS: usize = 100_000;

/// Repeats of one drop-weight condition (each is a DEM run).
pub const MAX_REPEATS: usize = 10_000;

/// Placement tries per particle when a bed or charge is placed at random.
pub const MAX_PLACEMENT_TRIES: usize = 100_000;

/// Progeny size classes per octave of size.
pub const MAX_CLASSES_PER_OCTAVE: usize = 100;

/// Iterations of an iterative solver or fit.
pub const MAX_ITERATIONS: usize = 10_000_000;

/// Threads of one run.
pub const MAX_THREADS: usize = 1_024;

/// Bins per decade of an energy spectrum.
pub const MAX_BINS_PER_DECADE: usize = 1_000;

/// Lifter bars of a mill liner.
pub const MAX_LIFTERS: usize = 1_000;
