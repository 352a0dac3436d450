//! # comminute-core
//!
//! The vocabulary shared by every comminute crate: unit conversions at the user boundary,
//! sieve series and size classes, particle size distributions with their standard summaries
//! and fits, the embedded material library, and the error type for invalid input.
//!
//! Conventions follow `MODELS.md`: size classes are numbered from the coarsest; class `i`
//! holds particles between sieve `x_i` (upper) and `x_{i+1}` (lower); its representative
//! size is the geometric mean `sqrt(x_i x_{i+1})`; the last class is a sink holding
//! everything finer than the last sieve. Every quantity is SI inside (metres, J/kg, kg/m3).
//!
//! ```
//! use comminute_core::{SieveSeries, SizeDistribution, units};
//!
//! // A sqrt(2) series from 4.75 mm, 13 sieves -> 13 classes (12 + the sink).
//! let sieves = SieveSeries::geometric(units::mm(4.75), std::f64::consts::SQRT_2, 13).unwrap();
//! assert_eq!(sieves.n_classes(), 13);
//! let d1 = sieves.representative_size(0);
//! assert!((d1 - (4.75e-3_f64 * 4.75e-3 / 2f64.sqrt()).sqrt()).abs() < 1e-15);
//!
//! // A product with 20 % in each of the top four classes and 20 % in the sink.
//! let mut retained = vec![0.0; 13];
//! for r in retained.iter_mut().take(4) { *r = 0.2; }
//! retained[12] = 0.2;
//! let psd = SizeDistribution::from_retained(sieves, retained).unwrap();
//! // 80 % passes the second sieve exactly, so P80 is that sieve.
//! let p80 = psd.percent_passing_size(80.0).unwrap();
//! assert!((p80 - 4.75e-3 / std::f64::consts::SQRT_2).abs() < 1e-15);
//! ```

#![warn(missing_docs)]

pub mod error;
pub mod limits;
pub mod material;
pub mod psd;
pub mod regression;
pub mod sieve;
pub mod units;

pub use error::CoreError;
pub use material::{Material, TFamilyBetaParams};
pub use psd::{GgsFit, RosinRammlerFit, SizeDistribution};
pub use sieve::SieveSeries;
