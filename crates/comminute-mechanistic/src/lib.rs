//! The mechanistic ball mill model of Tavares & Carvalho (MODELS.md section 6, M-40 .. M-43).
//!
//! The model decouples the mill from the material. The mill is a [`CollisionEnvironment`]:
//! collision frequencies and energy spectra per collision type (ball-ball, ball-wall), from a DEM
//! run of the media alone (M-39) or from a cumulative table of another DEM code. The material is
//! a [`Material`](comminute_core::Material): fracture-energy distributions per size (M-9 ..
//! M-12), damage (M-14), the energy-dependent breakage function (M-2 -> M-4 -> M-6) and surface
//! breakage (M-8). [`MechanisticModel`] combines them with the capture model (M-42, [`capture`])
//! and the equal energy split (M-43) into product size distributions over time, keeping track of
//! how each class's strength distribution is weakened by damage (M-41); [`rates`] turns
//! simulated narrow-size tests into first-order rates (M-19) and an Austin fit (M-18).
//!
//! Collision energies are in J, material functions mass-specific (J/kg), times in s, rates in
//! 1/s (the CLI reports 1/min).
//!
//! # Example
//!
//! ```
//! use comminute_core::SieveSeries;
//! use comminute_core::material::builtin_material;
//! use comminute_mechanistic::{CollisionEnvironment, CollisionType, ContactGeometry, MechanisticModel, ModelOptions};
//!
//! // A made-up spectrum: 5000 ball-ball collisions per second, energies 0.1 mJ .. 0.1 J.
//! let energies: Vec<f64> = (0..2000).map(|k| 1e-4 * 1000f64.powf(k as f64 / 1999.0)).collect();
//! let bb = CollisionType::from_samples("ball-ball", &energies, 1e-4, 5000.0, 10,
//!     ContactGeometry::steel_ball_ball(0.025)).unwrap();
//! let env = CollisionEnvironment::new(vec![bb]).unwrap();
//! let copper = builtin_material("copper_ore").unwrap();
//! let sieves = SieveSeries::geometric(4.75e-3, 2f64.sqrt(), 8).unwrap();
//! let model = MechanisticModel::new(&copper, sieves, &env, 4.47, &ModelOptions::default()).unwrap();
//! let mut feed = vec![0.0; 8];
//! feed[0] = 1.0;
//! let r = model.simulate(&feed, &[0.0, 60.0, 600.0]).unwrap();
//! let w = &r.retained[2];
//! assert!(w[0] < 1.0);                                    // the top class broke
//! assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-10);   // mass is conserved
//! ```

pub mod capture;
pub mod error;
mod integrator;
pub mod model;
pub mod rates;
pub mod spectrum;

pub use capture::{BedCompression, CaptureOutcome, Holdup};
pub use error::{MechError, Result};
pub use model::{BatchResult, ClassInfo, Discretisation, MechanisticModel, ModelOptions, SolverStats};
pub use rates::{AustinRateFit, ClassRate, RateOptions, class_rates, fit_austin_rates};
pub use spectrum::{CollisionEnvironment, CollisionType, ContactGeometry, EnergyBin};
