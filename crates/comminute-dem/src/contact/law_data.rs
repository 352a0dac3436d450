//! What the contact law ([`super::law::evaluate`]) takes and gives, for one contact or several:
//! the kind of law the contacts of one call share, the parameters, the contacts and the
//! results.

use super::num::Real;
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
