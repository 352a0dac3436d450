//! The main job's pipeline as a library, for every front end (the `comminute` CLI, the Python
//! package): the DEM of a mill and its record ([`record`]), the summaries of DEM runs of mills
//! and scenes ([`dem_run`]), the collision environment of the
//! mechanistic model ([`environment`]), the model's batch grinding, rates and derived
//! quantities ([`mechanistic`]), the whole simulation and its summary ([`mod@simulate`]), sweeps
//! over mill conditions and materials with their DEM cache ([`sweep`]), and the
//! population-balance prediction of a DEM grind of ore ([`ore_mill`]). The results and JSON
//! objects of the smaller jobs are here too, written once for both front ends: the fits to
//! laboratory data ([`fits`]), the population-balance runs ([`pbm`]) and a material's JSON
//! ([`materials`]).
//!
//! Nothing here draws a progress bar or prints: long runs take a
//! [`comminute_dem::progress::Progress`] (a closure of the fraction done, or a
//! [`comminute_dem::progress::Stoppable`] one that may stop the run), and the front end
//! writes the files. The one file the pipeline itself reads and writes is a sweep's cache of
//! DEM records.
//!
//! ```no_run
//! use comminute_io::materials::MaterialLibrary;
//! use comminute_io::simulate_config::{DEFAULT_SIMULATE_TOML, parse_simulate_config};
//! use comminute_sim::simulate::{RunOptions, simulate};
//!
//! let cfg = parse_simulate_config(std::path::Path::new("<default>"), DEFAULT_SIMULATE_TOML)?;
//! let sim = simulate(&cfg, &MaterialLibrary::builtin(), &RunOptions::default(), &mut |f: f64| {
//!     eprint!("\rDEM {:.0} %", 100.0 * f)
//! })?;
//! println!("{}", sim.summary(sim.wall_s)["S1_per_min"]);
//! # Ok::<(), comminute_sim::SimError>(())
//! ```

pub mod dem_run;
pub mod environment;
pub mod error;
pub mod fits;
pub mod materials;
pub mod mechanistic;
pub mod ore_mill;
pub mod pbm;
pub mod record;
pub mod simulate;
pub mod sweep;

pub use error::{Context, Result, SimError};
pub use record::DemRecord;
pub use simulate::{RunOptions, Simulation, simulate};
