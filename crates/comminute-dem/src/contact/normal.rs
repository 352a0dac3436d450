//! Slot 1 of the contact law, the normal model: the elastic normal force and the stiffnesses
//! of the spring, for one contact or several ([`super::law`]).
//!
//! * Hertz-Mindlin (M-35): `S_n = 2 E* sqrt(R* delta)`, `S_t = 8 G* sqrt(R* delta)`,
//!   `F_n,el = 4/3 E* sqrt(R*) delta^(3/2) = 2/3 S_n delta`.
//! * Linear spring-dashpot (M-34): `F_n,el = K_n delta`, tangential stiffness `K_t`.

use super::law_data::LawParams;
use super::num::Real;

/// The elastic part of a contact at its overlap.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Elastic<R> {
    /// The elastic normal force (N).
    pub(crate) fn_el: R,
    /// The tangential stiffness S_t or K_t (N/m).
    pub(crate) k_t: R,
    /// `sqrt(R* delta)` (m), the part of the Hertz stiffnesses that changes with the overlap
    /// (the damping takes it up; not set for the linear model).
    pub(crate) sqrt_rd: R,
}

/// The elastic normal force and tangential stiffness at overlap `delta` and effective radius
/// `r_eff`, of the linear model (M-34) or Hertz-Mindlin (M-35).
#[inline(always)]
pub(crate) fn elastic<R: Real>(linear: bool, p: &LawParams<R>, delta: R, r_eff: R) -> Elastic<R> {
    if linear {
        Elastic { fn_el: p.kn * delta, k_t: p.kt, sqrt_rd: R::splat(0.0) }
    } else {
        let sqrt_rd = (r_eff * delta).sqrt();
        let s_n = R::splat(2.0) * p.e_star * sqrt_rd;
        let k_t = R::splat(8.0) * p.g_star * sqrt_rd;
        Elastic { fn_el: R::splat(2.0 / 3.0) * s_n * delta, k_t, sqrt_rd }
    }
}
