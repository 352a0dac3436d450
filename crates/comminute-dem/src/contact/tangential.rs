//! Slot 3 of the contact law, the tangential model: a spring with history and Coulomb friction
//! (M-35), for one contact or several ([`super::law`]). The rule, exactly:
//!
//! 1. rotate the history `xi` into the current tangent plane: remove its component along n and
//!    rescale it to its former length;
//! 2. `xi += v_t dt` with `v_t = v_rel - (v_rel . n) n`;
//! 3. trial force `F_t = -S_t xi - gamma_t v_t`;
//! 4. if `|F_t| > mu_s |F_n|` (sliding): `F_t *= mu_s |F_n| / |F_t|` and `xi = -F_t / S_t`
//!    (LIGGGHTS' `shear = -Ft/kt`: the spring alone then holds the capped force, so sticking
//!    resumes smoothly at the cap when the slip stops). So `|F_t| <= mu_s |F_n|` always.

use super::num::{Mask, Pick, Real, Vec3};

/// The tangential force of a contact and its new history.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tangential<R: Real> {
    /// The force on i (N).
    pub(crate) f_t: R::Vec,
    /// The new history (m).
    pub(crate) xi: R::Vec,
    /// Whether the Coulomb cap was reached.
    pub(crate) sliding: R::Mask,
    /// The dissipation rate (W, at least 0) against the end-of-step tangential velocity
    /// `vp_t`: `gamma_t v_t . vp_t` sticking, `max(0, -F_t . v_t) (v_t . vp_t) / |v_t|^2`
    /// sliding.
    pub(crate) power_w: R,
}

/// The tangential force with the history `xi0`, normal `n`, tangential velocities `v_t` (half
/// step) and `vp_t` (end of step), stiffness `k_t`, damping `gamma_t`, the Coulomb cap
/// `cap = mu_s |F_n|` (N) and the step `dt` (s).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn force<R>(
    xi0: R::Vec,
    n: R::Vec,
    v_t: R::Vec,
    vp_t: R::Vec,
    k_t: R,
    gamma_t: R,
    cap: R,
    dt: R,
) -> Tangential<R>
where
    R: Real + Pick<R::Mask>,
    R::Vec: Pick<R::Mask>,
{
    let zero = R::splat(0.0);
    // The history rotated into the tangent plane keeping its length (where it has a normal
    // part), then advanced.
    let xi_n = xi0.dot(n);
    let xi = xi_n.ne(zero).select(
        || {
            let len2 = xi0.length_squared();
            let xi_p = xi0 - xi_n.times(n);
            let len2_t = xi_p.length_squared();
            len2_t.gt(R::splat(1e-24) * len2).select(|| xi_p.scaled((len2 / len2_t).sqrt()), || R::Vec::ZERO)
        },
        || xi0,
    ) + v_t.scaled(dt);

    // Trial force and the Coulomb cap.
    let f_t0 = (-k_t).times(xi) - gamma_t.times(v_t);
    let ft2 = f_t0.length_squared();
    let sliding = ft2.gt(cap * cap);
    let (f_t, xi, power) = sliding.select(
        || {
            let f_t = f_t0.scaled(cap / ft2.sqrt());
            let xi = k_t.gt(zero).select(|| f_t.scaled(R::splat(-1.0) / k_t), || R::Vec::ZERO);
            let at_half = (-f_t.dot(v_t)).max(zero);
            let vt2 = v_t.length_squared();
            (f_t, xi, vt2.gt(R::splat(1e-12)).select(|| at_half * v_t.dot(vp_t) / vt2, || at_half))
        },
        || (f_t0, xi, gamma_t * v_t.dot(vp_t)),
    );
    Tangential { f_t, xi, sliding, power_w: power.max(zero) }
}
