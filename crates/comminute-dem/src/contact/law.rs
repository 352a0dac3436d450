//! The contact law of one contact or of several at once, composed of its sub-models, each in
//! its own slot as in LAMMPS' GRANULAR package: the normal elastic force and stiffnesses
//! ([`super::normal`]), the damping ([`super::damping`]), the tangential spring with Coulomb
//! friction ([`super::tangential`]) and the rolling friction ([`super::rolling`]).
//!
//! One generic function, [`evaluate`], serves the scalar path ([`super::contact_force_pred`],
//! numbers `f64`) and the lanes ([`crate::lanes::contact_forces`], numbers `F<L>`), so that an
//! edit of a slot changes both; the lanes give the scalar law's bits (see [`super::num`]).

use super::num::{Mask, Real, Vec3};
use super::{NormalModel, PairParams, RollingModel};

/// The kind of law of a [`PairParams`], which the contacts of one call share: the normal model,
/// the rolling model and the clipping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct LawKind {
    /// The linear spring-dashpot model (M-34) instead of Hertz-Mindlin (M-35).
    pub(crate) linear: bool,
    /// The rolling friction model (M-36).
    pub(crate) rolling: RollingModel,
    /// Clip the total normal force at zero.
    pub(crate) clip: bool,
}

impl LawKind {
    /// The kind of `p`.
    #[inline(always)]
    pub(crate) fn of(p: &PairParams) -> Self {
        LawKind {
            linear: matches!(p.normal, NormalModel::LinearSpringDashpot { .. }),
            rolling: p.rolling,
            clip: p.clip_normal,
        }
    }

    /// The kind shared by all of `params`, if they share one.
    pub(crate) fn shared<'a>(mut params: impl Iterator<Item = &'a PairParams>) -> Option<Self> {
        let first = LawKind::of(params.next()?);
        params.all(|p| LawKind::of(p) == first).then_some(first)
    }
}

/// The values of a [`PairParams`] that the law uses (per lane, for several contacts).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LawParams<R> {
    pub(crate) e_star: R,
    pub(crate) g_star: R,
    pub(crate) beta: R,
    pub(crate) mu_s: R,
    pub(crate) mu_r: R,
    /// The linear model's stiffnesses K_n, K_t (N/m; zero for Hertz-Mindlin).
    pub(crate) kn: R,
    pub(crate) kt: R,
}

impl LawParams<f64> {
    /// The values of `p`.
    #[inline(always)]
    pub(crate) fn of(p: &PairParams) -> Self {
        let (kn, kt) = match p.normal {
            NormalModel::LinearSpringDashpot { kn_n_per_m, kt_n_per_m } => (kn_n_per_m, kt_n_per_m),
            NormalModel::HertzMindlin => (0.0, 0.0),
        };
        LawParams { e_star: p.e_star, g_star: p.g_star, beta: p.beta, mu_s: p.mu_s, mu_r: p.mu_r, kn, kt }
    }
}

/// One contact, or several: the [`ContactGeometry`](super::ContactGeometry), the end-of-step
/// velocity `v_pred` (for the dissipation), the history and the parameters.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LawInput<R: Real> {
    pub(crate) overlap: R,
    pub(crate) normal: R::Vec,
    pub(crate) r_eff: R,
    pub(crate) m_eff: R,
    pub(crate) radius_i: R,
    pub(crate) radius_j: R,
    pub(crate) v_rel: R::Vec,
    pub(crate) omega_i: R::Vec,
    pub(crate) omega_j: R::Vec,
    pub(crate) v_pred: R::Vec,
    pub(crate) xi: R::Vec,
    pub(crate) rolling_torque: R::Vec,
    pub(crate) params: LawParams<R>,
}

/// What [`evaluate`] gives: the fields of [`ContactForces`](super::ContactForces) and the
/// updated history.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LawOutput<R: Real> {
    pub(crate) force_i: R::Vec,
    pub(crate) torque_i: R::Vec,
    pub(crate) torque_j: R::Vec,
    pub(crate) rolling_torque_i: R::Vec,
    pub(crate) rolling_torque_j: R::Vec,
    pub(crate) fn_elastic: R,
    pub(crate) fn_total: R,
    pub(crate) sliding: R::Mask,
    pub(crate) power_normal_w: R,
    pub(crate) power_tangential_w: R,
    pub(crate) power_rolling_w: R,
    pub(crate) xi: R::Vec,
    pub(crate) rolling_torque: R::Vec,
}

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
