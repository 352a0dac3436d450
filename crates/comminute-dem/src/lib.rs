//! # comminute-dem
//!
//! Discrete element method for the grinding media of tumbling mills (MODELS.md section 5):
//! spheres with Hertz-Mindlin or linear spring-dashpot contacts (M-34, M-35), Coulomb friction
//! with tangential history, rolling friction (M-36), a rotating cylindrical shell with end plates
//! and lifter bars (M-38) handled in the drum's rotating frame, velocity-Verlet integration with a
//! Rayleigh time step (M-37), and the logging of every collision's dissipated energy (M-39) for
//! the collision energy spectrum and the mill power.
//!
//! SI units throughout (m, kg, s, N, J, W). The mill axis is +y through the origin, gravity is
//! along -z, and the shell rotates at `omega` (rad/s) about +y (the convention of the LIGGGHTS
//! reference in `shared/benchmarks/liggghts`).

#![warn(missing_docs)]

pub mod breakage;
pub mod contact;
pub mod dwt;
pub mod error;
pub mod events;
pub mod mill;
pub mod neighbor;
pub mod ore_mill;
pub mod progeny;
pub mod scene;
pub mod spectrum;
pub mod strength;
pub mod walls;
pub mod world;

pub use error::{DemError, Result};
