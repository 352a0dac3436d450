//! The contact law of one contact or of several at once, composed of its sub-models, each in
//! its own slot as in LAMMPS' GRANULAR package: the normal elastic force and stiffnesses
//! ([`super::normal`]), the damping ([`super::damping`]), the tangential spring with Coulomb
//! friction ([`super::tangential`]) and the rolling friction ([`super::rolling`]).
//!
//! One generic function, [`evaluate`], serves the scalar path ([`super::contact_force_pred`],
//! numbers `f64`) and the lanes ([`crate::lanes::contact_forces`], numbers `F<L>`), so that an
//! edit of a slot changes both; the lanes give the scalar law's bits (see [`super::num`]).

pub(crate) use super::law_data::{LawInput, LawKind, LawOutput, LawParams};
use super::num::{Mask, Real, Vec3};

/// The contact law (M-34 .. M-36) of the contacts `c`, of the kind `kind`, for a step `dt` (s):
/// see [`super::contact_force`] for the equations and [`super::contact_force_pred`] for the
/// powers against the end-of-step velocity.
#[inline(always)]
pub(crate) fn evaluate<R>(c: &LawInput<R>, kind: LawKind, dt: f64) -> LawOutput<R>
where
    R: Real + super::num::Pick<R::Mask>,
    R::Vec: super::num::Pick<R::Mask>,
{
    let n = c.normal;
    let delta = c.overlap;
    let dt = R::splat(dt);

    // Normal and tangential relative velocity, at the half step and predicted at the end.
    let v_sep = c.v_rel.dot(n); // > 0 while separating
    let vn = -v_sep; // approach speed d(delta)/dt
    let v_t = c.v_rel - v_sep.times(n);
    let vp_sep = c.v_pred.dot(n);
    let vp_t = c.v_pred - vp_sep.times(n);

    let e = super::normal::elastic(kind.linear, &c.params, delta, c.r_eff);
    let (gamma_n, gamma_t) = super::damping::coefficients(kind.linear, &c.params, &e, c.m_eff);
    let (f_n, power_normal_w) = super::damping::normal_force(kind.clip, e.fn_el, gamma_n, vn, v_sep, vp_sep);
    let t = super::tangential::force(c.xi, n, v_t, vp_t, e.k_t, gamma_t, c.params.mu_s * f_n.abs(), dt);
    let r = super::rolling::torques(kind.rolling, c, f_n, e.fn_el, e.k_t, dt);

    // Torques: tangential force at the contact point, plus the rolling torques.
    let ft_x_n = t.f_t.cross(n);
    let half = R::splat(0.5);
    let torque_i = (c.radius_i - half * delta).times(ft_x_n) + r.tau_i;
    let torque_j = c.radius_j.is_finite().select(|| (c.radius_j - half * delta).times(ft_x_n) + r.tau_j, || r.tau_j);

    LawOutput {
        force_i: f_n.times(n) + t.f_t,
        torque_i,
        torque_j,
        rolling_torque_i: r.tau_i,
        rolling_torque_j: r.tau_j,
        fn_elastic: e.fn_el,
        fn_total: f_n,
        sliding: t.sliding,
        power_normal_w,
        power_tangential_w: t.power_w,
        power_rolling_w: r.power_w,
        xi: t.xi,
        rolling_torque: r.rolling_torque,
    }
}
