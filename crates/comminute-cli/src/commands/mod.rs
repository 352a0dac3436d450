//! One module per top-level command.

pub mod abrasion;
pub mod breakage;
pub mod characterise;
pub mod dem;
pub mod dem_files;
pub mod dwt;
pub mod fit;
pub mod materials;
#[cfg(feature = "mpi")]
pub mod mpi_args;
#[cfg(feature = "mpi")]
pub mod mpi_farm;
pub mod ore_mill;
pub mod pbm;
pub mod power;
pub mod psd;
pub mod scaleup;
pub mod simulate;
pub mod simulate_report;
pub mod sweep;
pub mod validate;
