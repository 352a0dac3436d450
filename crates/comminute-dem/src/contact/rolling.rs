//! Slot 4 of the contact law, rolling friction (M-36; the models of [`RollingModel`]), for one
//! contact or several ([`super::law`]).

use super::law_data::LawInput;
use super::num::{Mask, Pick, Real, Vec3};
use super::{ROLLING_OMEGA_EPS_RAD_S, RollingModel};

/// The rolling torques of a contact, their power and the new rolling spring.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rolling<R: Real> {
    /// The torque on i (N m).
    pub(crate) tau_i: R::Vec,
    /// The torque on j (N m): LIGGGHTS' couple `-tau_i`; EDEM's own torque of j against its own
    /// spin (zero for a wall).
    pub(crate) tau_j: R::Vec,
    /// The mechanical power the torques remove (W): `-(tau_i . omega_i + tau_j . omega_j)`, for
    /// a couple `-tau_i . (omega_i - omega_j)`.
    pub(crate) power_w: R,
    /// The rolling spring `M` of [`RollingModel::Epsd2`] after the step (the history's, as it
    /// was, for the other models).
    pub(crate) rolling_torque: R::Vec,
}

/// The rolling torques of the contacts `c` with the total and elastic normal forces `f_n`,
/// `fn_el` (N), the tangential stiffness `k_t` (N/m; the spring of `Epsd2` is `k_t R*^2`) and
/// the step `dt` (s).
#[inline(always)]
pub(crate) fn torques<R: Real>(model: RollingModel, c: &LawInput<R>, f_n: R, fn_el: R, k_t: R, dt: R) -> Rolling<R>
where
    R::Vec: Pick<R::Mask>,
{
    let n = c.normal;
    let eps2 = R::splat(ROLLING_OMEGA_EPS_RAD_S * ROLLING_OMEGA_EPS_RAD_S);
    let zero = R::Vec::ZERO;
    let couple = |tau_i: R::Vec, rolling_torque: R::Vec| Rolling {
        tau_i,
        tau_j: -tau_i,
        power_w: -tau_i.dot(c.omega_i - c.omega_j),
        rolling_torque,
    };
    match model {
        RollingModel::None => Rolling {
            tau_i: zero,
            tau_j: zero,
            power_w: -zero.dot(c.omega_i - c.omega_j),
            rolling_torque: c.rolling_torque,
        },
        // EDEM type A gives each ball of the pair its own torque against its own spin, with no
        // reaction: applying -tau_i to j instead (a reaction) can feed energy into a partner
        // that spins faster in the same sense, which makes dense beds spin up without bound.
        RollingModel::Edem => {
            let own = |w: R::Vec, r: R| {
                let w2 = w.length_squared();
                w2.gt(eps2).select(|| w.scaled(-c.params.mu_r * f_n.abs() * r / w2.sqrt()), || zero)
            };
            let tau_i = own(c.omega_i, c.radius_i);
            let tau_j = c.radius_j.is_finite().select(|| own(c.omega_j, c.radius_j), || zero);
            Rolling {
                tau_i,
                tau_j,
                power_w: -(tau_i.dot(c.omega_i) + tau_j.dot(c.omega_j)),
                rolling_torque: c.rolling_torque,
            }
        }
        // LIGGGHTS' cdt torque is a couple: -tau_i acts on j (or on the wall).
        RollingModel::Liggghts => {
            let w = c.omega_i - c.omega_j;
            let w = w - w.dot(n).times(n);
            let w2 = w.length_squared();
            let tau_i = w2.gt(eps2).select(|| w.scaled(-c.params.mu_r * fn_el * c.r_eff / w2.sqrt()), || zero);
            couple(tau_i, c.rolling_torque)
        }
        RollingModel::Epsd2 => {
            let w = c.omega_i - c.omega_j;
            let w_t = w - w.dot(n).times(n);
            let k_r = k_t * c.r_eff * c.r_eff;
            let m = c.rolling_torque + w_t.scaled(k_r * dt);
            let cap = c.params.mu_r * f_n.abs() * c.r_eff;
            let mag2 = m.length_squared();
            let m = mag2.gt(cap * cap).select(|| m.scaled(cap / mag2.sqrt()), || m);
            couple(-m, m)
        }
    }
}
