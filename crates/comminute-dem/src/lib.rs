//! # comminute-dem
//!
//! Discrete element method for the grinding media of tumbling mills (MODELS.md section 5):
//! spheres with Hertz-Mindlin or linear spring-dashpot contacts (M-34, M-35), Coulomb friction
//! with tangential history, rolling friction (M-36), a rotating cylindrical shell with end plates
//! and lifter bars (M-38) handled in the drum's rotating frame, triangle-mesh walls from STL files
//! (fixed, translating, or turning with the drum: [`mesh`]), velocity-Verlet integration with a
//! Rayleigh time step (M-37), and the logging of every collision's dissipated energy (M-39) for
//! the collision energy spectrum and the mill power.
//!
//! Ore particles can break in the simulation (MODELS.md section 7, [`breakage`]): each gets a
//! fracture energy (M-9 .. M-12), is weakened by damage (M-14), and when the work of its
//! contacts' normal forces over a loading episode reaches it, is replaced by progeny following
//! King's t_n (M-3, [`progeny`]) with exact mass conservation; [`dwt`] simulates JK drop-weight
//! tests with it and [`ore_mill`] batch grinding of an ore charge in a ball mill.
//!
//! SI units throughout (m, kg, s, N, J, W). The mill axis is +y through the origin, gravity is
//! along -z, and the shell rotates at `omega` (rad/s) about +y (the convention of the LIGGGHTS
//! reference in `shared/benchmarks/liggghts`).
//!
//! ```
//! use comminute_dem::contact::{PairParams, RollingModel};
//! use comminute_dem::walls::Plane;
//! use comminute_dem::world::World;
//! use glam::DVec3;
//!
//! // A 25 mm steel ball (the CT13 contact set) dropped from 10 mm onto a steel plane.
//! let p = PairParams::ct13_steel(RollingModel::None);
//! let mut w = World::new(5e-6, p, p);
//! w.add_sphere(DVec3::new(0.0, 0.0, 0.0225), DVec3::ZERO, 0.0125, 7800.0, 0);
//! w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
//! w.run(20_000).unwrap(); // 0.1 s: it has bounced and is settling
//! let events = w.take_events();
//! assert!(!events.is_empty());
//! // The energy the contacts dissipated is what the ball lost (it started at rest).
//! let lost = -w.mechanical_energy() + 7800.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.0125f64.powi(3) * 9.81 * 0.0225;
//! let t = w.totals;
//! assert!(((t.e_normal + t.e_tangential + t.e_rolling) / lost - 1.0).abs() < 0.02);
//! ```

#![warn(missing_docs)]

pub mod abrasion;
pub mod breakage;
pub mod checkpoint;
pub mod contact;
pub mod dwt;
pub mod error;
pub mod events;
mod lanes;
pub mod limits;
pub mod mesh;
pub mod mill;
pub mod neighbor;
pub mod ore_mill;
pub mod progeny;
pub mod progress;
pub mod reference;
pub mod scene;
pub mod spectrum;
pub mod state;
mod step;
pub mod strength;
mod team;
pub mod walls;
pub mod world;

pub use error::{DemError, Result};
pub use progress::{Progress, Stoppable};
