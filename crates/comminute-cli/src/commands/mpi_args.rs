//! The options of a study under `mpirun` (feature `mpi`), shared by `sweep` and `validate`.

use anyhow::{Result, bail};
use clap::Args;

/// The options of a study under `mpirun`.
#[derive(Args, Debug, Clone)]
pub struct MpiArgs {
    /// Threads of each MPI rank for its DEM runs and models (under `mpirun`; the results do
    /// not depend on it). One rank per core by default.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads_per_rank: u32,
    /// Run more threads on a machine than it has cores (under `mpirun`: ranks per machine times
    /// `--threads-per-rank`), refused otherwise.
    #[arg(long)]
    pub oversubscribe: bool,
}

impl MpiArgs {
    /// Refuses these options in a process that no MPI launcher started (they would do nothing).
    pub fn check_alone(&self) -> Result<()> {
        if self.threads_per_rank != 1 || self.oversubscribe {
            bail!(
                "--threads-per-rank and --oversubscribe are options of a run under mpirun (this process was not started by an MPI launcher; alone, the DEM mills run side by side on every core)"
            );
        }
        Ok(())
    }
}
