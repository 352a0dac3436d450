//! Slot 2 of the contact law, the damping: viscous damping of the normal and tangential springs
//! set by the coefficient of restitution, and the normal force it gives with its dissipation,
//! for one contact or several ([`super::law`]).
//!
//! * Hertz-Mindlin (M-35): `gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*)`,
//!   `gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*)`.
//! * Linear spring-dashpot (M-34): `C_n = -2 beta sqrt(m* K_n)`, `C_t = -2 beta sqrt(m* K_t)`
//!   (M-34 leaves the tangential damping open).
//!
//! `beta = ln e / sqrt(ln^2 e + pi^2)` ([`super::beta_from_restitution`]).

use super::TWO_SQRT_5_6;
use super::law_data::LawParams;
use super::normal::Elastic;
use super::num::{Mask, Pick, Real};

/// The damping coefficients `(gamma_n, gamma_t)` (N s/m) of a contact of effective mass `m`
/// (kg) with the elastic part `e`. For Hertz, `sqrt(S m*)` is computed as
/// `sqrt(S / s) sqrt(s m*)` with `s = sqrt(R* delta)`, the part that changes with the overlap,
/// so that one root per contact serves both.
#[inline(always)]
pub(crate) fn coefficients<R: Real>(linear: bool, p: &LawParams<R>, e: &Elastic<R>, m: R) -> (R, R) {
    if linear {
        let c = R::splat(-2.0) * p.beta * m.sqrt();
        (c * p.kn.sqrt(), c * p.kt.sqrt())
    } else {
        let c = -R::splat(TWO_SQRT_5_6) * p.beta * (e.sqrt_rd * m).sqrt();
        (c * (R::splat(2.0) * p.e_star).sqrt(), c * (R::splat(8.0) * p.g_star).sqrt())
    }
}

/// The total normal force `F_n = F_n,el + gamma_n vn` (N; with `clip`, at least 0) at the
/// approach speed `vn = -v_sep`, and the power of its damping (W, at least 0) against the
/// end-of-step separation speed `vp_sep`: `gamma_n v_sep vp_sep`, or where the clip acts
/// `F_n,el vp_sep`, the power of the force that replaced the damping.
#[inline(always)]
pub(crate) fn normal_force<R>(clip: bool, fn_el: R, gamma_n: R, vn: R, v_sep: R, vp_sep: R) -> (R, R)
where
    R: Real + Pick<R::Mask>,
{
    let zero = R::splat(0.0);
    let f_n0 = fn_el + gamma_n * vn;
    if clip {
        let clipped = f_n0.lt(zero);
        (clipped.select(|| zero, || f_n0), clipped.select(|| fn_el * vp_sep, || gamma_n * v_sep * vp_sep).max(zero))
    } else {
        (f_n0, (gamma_n * v_sep * vp_sep).max(zero))
    }
}
