//! Contact laws for spheres (MODELS.md M-34 .. M-37): Hertz-Mindlin and linear spring-dashpot
//! normal/tangential forces with restitution-based viscous damping and Coulomb friction with
//! tangential history, rolling friction (EDEM type A or LIGGGHTS `cdt`), and the time-step
//! scales (Rayleigh time, Hertz contact duration).
//!
//! Everything here is a small pure function of one contact: [`contact_force`] takes the contact
//! geometry and kinematics ([`ContactGeometry`]), the pre-mixed pair parameters ([`PairParams`],
//! computed once per material pair with [`PairParams::mix`]), the per-contact history
//! ([`ContactHistory`]) and the time step, and returns the forces, torques and dissipation rates
//! ([`ContactForces`]). No allocation, no dynamic dispatch, SI units, `f64` throughout.
//!
//! # Where the law is written
//!
//! Once, generic over the number type, so that the scalar path and the lanes that evaluate
//! several contacts at once (`lanes.rs`) take every edit together: `law.rs` composes four
//! sub-models, each in its own file (the slots of LAMMPS' GRANULAR package):
//!
//! | slot | file | models |
//! |---|---|---|
//! | normal | `normal.rs` | Hertz-Mindlin (M-35), linear spring (M-34) |
//! | damping | `damping.rs` | restitution-based viscous damping, normal force clipping |
//! | tangential | `tangential.rs` | spring with history and Coulomb cap (M-35) |
//! | rolling | `rolling.rs` | none, EDEM type A, LIGGGHTS `cdt` and `epsd2` (M-36) |
//!
//! `num.rs` holds the arithmetic they are written in (`f64` and glam's `DVec3` here; the lane
//! types implement it in `lanes.rs`).
//!
//! # Sign conventions (what the caller must know)
//!
//! * `normal` n is the unit vector **from j to i** (for a wall: from the wall towards the ball
//!   centre). The overlap is `delta = R_i + R_j - |c_i - c_j|` (ball-ball) or
//!   `delta = R_i - distance(c_i, wall surface)` (ball-wall), positive in contact.
//! * `v_rel` is the velocity of i's material point at the contact minus j's, including the
//!   rotation terms: `v_rel = (v_i + omega_i x (-a_i n)) - (v_j + omega_j x (a_j n))` with
//!   `a_i = R_i - delta/2`, `a_j = R_j - delta/2` (for a wall use the wall's surface velocity at
//!   the contact point instead of the second bracket; using `R_i` in place of `a_i` in the
//!   kinematics is an `O(delta/R)` difference and harmless).
//! * The approach speed is `vn = -v_rel . n = d(delta)/dt`, positive while the bodies approach.
//!   The scalar normal force is repulsive-positive; its damping part `gamma_n vn` always opposes
//!   the relative normal motion.
//! * `force_i` acts on i; **the force on j is `-force_i`**.
//! * The contact point is `c_i + contact_point_offset_i(g) = c_i - (R_i - delta/2) n`, which is
//!   also `c_j + (R_j - delta/2) n` for two balls. `torque_i` is about c_i, `torque_j` about c_j.
//!   With these lever arms the pair conserves angular momentum exactly:
//!   `c_i x F_i + torque_i + c_j x (-F_i) + torque_j = 0`.
//! * Walls (`radius_j = f64::INFINITY`): `torque_j` is only the reaction of the rolling torque
//!   (`-rolling_torque_i`). The torque the wall feels about a point `o` (e.g. the mill axis) is
//!   `(p - o) x (-force_i) + torque_j` with `p` the contact point above; this is consistent with
//!   the ball's angular momentum balance (M-36: the shell torque and the dissipation use the same
//!   torques, the rolling reaction included).
//! * Dissipation rates (`power_*_w`, W) are to be multiplied by `dt` and summed over the steps
//!   of a contact by the caller (M-39).

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::error::{DemError, Result};
use comminute_core::CoreError;

mod damping;
pub(crate) mod law;
mod law_data;
mod normal;
pub(crate) mod num;
mod rolling;
mod tangential;

/// `2 sqrt(5/6)`, the prefactor of the Hertz-Mindlin damping coefficients (M-35).
pub(crate) const TWO_SQRT_5_6: f64 = 1.825_741_858_350_553_8;

/// Below this magnitude (rad/s) an angular velocity has no direction and the constant
/// directional rolling torque (M-36) is set to zero, which avoids a division by zero.
pub const ROLLING_OMEGA_EPS_RAD_S: f64 = 1e-12;

/// Constant of the undamped Hertz contact duration (M-37),
/// `t_c = C (m*^2 / (R* E*^2 v))^(1/5)`.
///
/// Derivation (Johnson, *Contact Mechanics*, 1985, section 11.4): with
/// `F = k delta^(3/2)`, `k = 4/3 E* sqrt(R*)`, energy conservation gives the largest overlap
/// `delta_max = (5 m* v^2 / (4 k))^(2/5) = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)` and the
/// duration `t_c = 2 (delta_max / v) int_0^1 (1 - x^(5/2))^(-1/2) dx`. The integral is
/// `sqrt(pi) Gamma(7/5) / Gamma(9/10) = 1.471_637_592`, so
/// `t_c = 2.943_275 delta_max / v` (Johnson's "2.94 delta*/V") and
/// `C = 2 * 1.471_637_592 * (15/16)^(2/5) = 2.868_265_699`, the "2.87" usually quoted.
pub const HERTZ_DURATION_CONSTANT: f64 = 2.868_265_699_195_333;

/// Isotropic elastic material of a ball or a wall (M-35, M-37).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ElasticMaterial {
    /// Young's modulus E (Pa).
    pub young_pa: f64,
    /// Poisson's ratio nu (-).
    pub poisson: f64,
    /// Density rho (kg/m^3).
    pub density_kg_m3: f64,
}

impl ElasticMaterial {
    /// A material from its shear modulus G (Pa), Poisson's ratio `nu` and density (kg/m^3),
    /// with `E = 2 G (1 + nu)`.
    #[must_use]
    pub fn from_shear_modulus(g_pa: f64, nu: f64, rho_kg_m3: f64) -> Self {
        Self { young_pa: 2.0 * g_pa * (1.0 + nu), poisson: nu, density_kg_m3: rho_kg_m3 }
    }

    /// The steel of the balls and the mill wall in `[CT13]` (MODELS.md section 5):
    /// G = 10 GPa, nu = 0.3, rho = 7800 kg/m^3, hence E = 26 GPa.
    #[must_use]
    pub fn ct13_steel() -> Self {
        Self::from_shear_modulus(10.0e9, 0.3, 7800.0)
    }

    /// Shear modulus `G = E / (2 (1 + nu))` (Pa).
    #[inline]
    #[must_use]
    pub fn shear_modulus_pa(&self) -> f64 {
        self.young_pa / (2.0 * (1.0 + self.poisson))
    }

    /// Checks that E > 0, -1 < nu <= 0.5 and rho > 0, all finite.
    pub fn validate(&self) -> Result<()> {
        positive("Young's modulus (Pa)", self.young_pa)?;
        positive("density (kg/m^3)", self.density_kg_m3)?;
        finite("Poisson's ratio", self.poisson)?;
        if !(self.poisson > -1.0 && self.poisson <= 0.5) {
            return Err(out_of_range("Poisson's ratio", self.poisson, -1.0, 0.5));
        }
        Ok(())
    }
}

impl Default for ElasticMaterial {
    /// [`ElasticMaterial::ct13_steel`].
    fn default() -> Self {
        Self::ct13_steel()
    }
}

/// The share of a contact's loading energy taken by body `a` against body `b`: their
/// compliances `(1 - nu^2) / E` in proportion, `c_a / (c_a + c_b)` (Hertz: each body's
/// deformation, and so its stored energy, is proportional to its compliance). A steel ball on
/// ore takes little of it.
pub fn compliance_share(a: &ElasticMaterial, b: &ElasticMaterial) -> f64 {
    let c = |m: &ElasticMaterial| (1.0 - m.poisson * m.poisson) / m.young_pa;
    c(a) / (c(a) + c(b))
}

/// The normal (and matching tangential) contact law.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum NormalModel {
    /// Hertz-Mindlin (no slip) with restitution-based viscous damping (M-35), the form used by
    /// EDEM and LIGGGHTS (`model hertz tangential history`). The default.
    #[default]
    HertzMindlin,
    /// Linear spring-dashpot (M-34) with constant stiffnesses; the normal damping
    /// `C_n = 2 zeta sqrt(m* K_n)` with `zeta = -ln e / sqrt(pi^2 + ln^2 e)` gives the
    /// restitution e exactly; the tangential damping is taken as `C_t = 2 zeta sqrt(m* K_t)`
    /// (M-34 leaves it open).
    LinearSpringDashpot {
        /// Normal stiffness K_n (N/m).
        kn_n_per_m: f64,
        /// Tangential stiffness K_t (N/m).
        kt_n_per_m: f64,
    },
}

/// Rolling friction (M-36): a constant directional torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum RollingModel {
    /// No rolling friction.
    None,
    /// EDEM "type A": `tau_i = -mu_r |F_n| R_i omega_i / |omega_i|` with the **total** normal
    /// force (damping included, after clipping if any), the particle's **own** radius R_i and its
    /// **own** angular velocity `omega_i` (`omega_j` is not used for the torque, for walls and
    /// balls alike). The reaction `-tau_i` acts on j. The default (M-36).
    #[default]
    Edem,
    /// LIGGGHTS `rolling_friction cdt`: `tau_i = -mu_r F_n,el R* w / |w|` with the **elastic**
    /// normal force only, the effective radius `R*` (`r_eff`: R/2 for two equal balls, R_i at a
    /// wall) and `w = omega_i - omega_j` with its component along the normal removed (so
    /// `|tau_i| = mu_r F_n,el R*` whenever `w` has a tangential part). LIGGGHTS uses `omega_i`
    /// itself at a wall: pass `omega_j = 0` for walls to reproduce it, or the wall's angular
    /// velocity to brake the rotation relative to the wall. The reaction `-tau_i` acts on j.
    ///
    /// Note: LIGGGHTS 3.x source (`rolling_model_cdt.h`) normalises the full `w` first and then
    /// removes the normal part of the torque, which gives `mu_r F_n,el R* |w_t| / |w|`; the two
    /// agree when `w` has no twist component along n. This implementation follows M-36.
    Liggghts,
    /// LIGGGHTS `rolling_friction epsd2` (elastic-plastic spring, Iwashita and Oda; not in
    /// MODELS.md, offered for side-by-side runs): a rolling spring torque `M` kept per contact,
    /// `M <- M + k_r w_t dt` with `k_r = k_t R*^2` (`k_t` the tangential stiffness of the
    /// normal model, `R*` as for `Liggghts`) and `w_t` the relative angular velocity without its
    /// component along the normal (at a wall `omega_i` itself, as for `Liggghts`), capped at
    /// `|M| <= mu_r |F_n| R*` with the **total** normal force, as LIGGGHTS' source does; no
    /// rolling damping. `tau_i = -M`, and `M` acts on j (a couple). The spring resets when the
    /// contact ends. Its work is booked as rolling dissipation (the spring's stored energy,
    /// at most `|M|^2 / 2 k_r` per contact, is lost when the contact ends).
    Epsd2,
}

impl RollingModel {
    /// A short name for outputs (M-36: name the rolling model used in every output).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            RollingModel::None => "none",
            RollingModel::Edem => "edem-type-a",
            RollingModel::Liggghts => "liggghts-cdt",
            RollingModel::Epsd2 => "liggghts-epsd2",
        }
    }
}

/// Contact parameters of one material pair, mixed once before the time loop (the "pair table"
/// entry; MODELS.md M-34 .. M-36).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairParams {
    /// Effective Young's modulus E* (Pa): `1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2` (M-35).
    pub e_star: f64,
    /// Effective shear modulus G* (Pa): `1/G* = 2(2-nu1)(1+nu1)/E1 + 2(2-nu2)(1+nu2)/E2` (M-35).
    pub g_star: f64,
    /// Damping parameter `beta = ln e / sqrt(ln^2 e + pi^2)`, in (-1, 0]; 0 for e = 1 (M-35).
    /// For the linear model `zeta = -beta` (M-34).
    pub beta: f64,
    /// Static (Coulomb) friction coefficient mu_s (-).
    pub mu_s: f64,
    /// Rolling friction coefficient mu_r (-) (M-36).
    pub mu_r: f64,
    /// Normal/tangential contact law.
    pub normal: NormalModel,
    /// Rolling friction model.
    pub rolling: RollingModel,
    /// Clip the total normal force at zero (LIGGGHTS `limitForce`). Default `false`: the force
    /// may turn slightly attractive just before separation, and a head-on collision then
    /// rebounds with exactly e (M-35); clipping makes collisions more elastic
    /// (e = 0.35 gives 0.434).
    pub clip_normal: bool,
}

impl PairParams {
    /// Mixes the parameters of a pair of materials (M-35; a wall is a material too, e.g. the
    /// steel shell). `restitution` e in (0, 1], `mu_s >= 0`, `mu_r >= 0`; for the linear model
    /// `K_n > 0`, `K_t >= 0`. `clip_normal` is `false`; set the field to change it.
    pub fn mix(
        a: &ElasticMaterial,
        b: &ElasticMaterial,
        restitution: f64,
        mu_s: f64,
        mu_r: f64,
        normal: NormalModel,
        rolling: RollingModel,
    ) -> Result<Self> {
        a.validate()?;
        b.validate()?;
        finite("coefficient of restitution", restitution)?;
        if !(restitution > 0.0 && restitution <= 1.0) {
            return Err(out_of_range("coefficient of restitution", restitution, 0.0, 1.0));
        }
        non_negative("static friction coefficient", mu_s)?;
        non_negative("rolling friction coefficient", mu_r)?;
        if let NormalModel::LinearSpringDashpot { kn_n_per_m, kt_n_per_m } = normal {
            positive("normal stiffness K_n (N/m)", kn_n_per_m)?;
            non_negative("tangential stiffness K_t (N/m)", kt_n_per_m)?;
        }
        let inv_e = (1.0 - a.poisson * a.poisson) / a.young_pa + (1.0 - b.poisson * b.poisson) / b.young_pa;
        let inv_g = 2.0 * (2.0 - a.poisson) * (1.0 + a.poisson) / a.young_pa
            + 2.0 * (2.0 - b.poisson) * (1.0 + b.poisson) / b.young_pa;
        Ok(Self {
            e_star: 1.0 / inv_e,
            g_star: 1.0 / inv_g,
            beta: beta_from_restitution(restitution),
            mu_s,
            mu_r,
            normal,
            rolling,
            clip_normal: false,
        })
    }

    /// The `[CT13]` parameters for 25 mm steel balls against steel (balls or wall): e = 0.35,
    /// mu_s = 0.34, mu_r = 0.28, Hertz-Mindlin, unclipped, with the given rolling model.
    #[must_use]
    pub fn ct13_steel(rolling: RollingModel) -> Self {
        let s = ElasticMaterial::ct13_steel();
        Self::mix(&s, &s, 0.35, 0.34, 0.28, NormalModel::HertzMindlin, rolling).expect("the CT13 parameters are valid")
    }

    /// The coefficient of restitution e this `beta` stands for (inverse of
    /// [`beta_from_restitution`]).
    #[inline]
    #[must_use]
    pub fn restitution(&self) -> f64 {
        restitution_from_beta(self.beta)
    }

    /// The elastic normal force (N) at overlap `delta` (m) and effective radius `r_eff` (m):
    /// `4/3 E* sqrt(R*) delta^(3/2)` (M-35) or `K_n delta` (M-34); 0 for `delta <= 0`.
    #[inline]
    #[must_use]
    pub fn elastic_normal_force(&self, delta: f64, r_eff: f64) -> f64 {
        if delta <= 0.0 {
            return 0.0;
        }
        match self.normal {
            NormalModel::HertzMindlin => 4.0 / 3.0 * self.e_star * (r_eff * delta).sqrt() * delta,
            NormalModel::LinearSpringDashpot { kn_n_per_m, .. } => kn_n_per_m * delta,
        }
    }

    /// The elastic energy (J) stored in the normal spring at overlap `delta`:
    /// `8/15 E* sqrt(R*) delta^(5/2)` (M-35) or `K_n delta^2 / 2` (M-34); 0 for `delta <= 0`.
    #[inline]
    #[must_use]
    pub fn normal_elastic_energy(&self, delta: f64, r_eff: f64) -> f64 {
        if delta <= 0.0 {
            return 0.0;
        }
        match self.normal {
            NormalModel::HertzMindlin => 8.0 / 15.0 * self.e_star * (r_eff * delta).sqrt() * delta * delta,
            NormalModel::LinearSpringDashpot { kn_n_per_m, .. } => 0.5 * kn_n_per_m * delta * delta,
        }
    }
}

/// `beta = ln e / sqrt(ln^2 e + pi^2)` (M-35); 0 for e = 1, -> -1 as e -> 0.
#[inline]
#[must_use]
pub fn beta_from_restitution(e: f64) -> f64 {
    let l = e.ln();
    l / (l * l + PI * PI).sqrt()
}

/// Inverse of [`beta_from_restitution`]: `e = exp(pi beta / sqrt(1 - beta^2))`.
#[inline]
#[must_use]
pub fn restitution_from_beta(beta: f64) -> f64 {
    (PI * beta / (1.0 - beta * beta).sqrt()).exp()
}

/// Per-contact state, kept from first touch to separation (create it with `Default` at first
/// touch and drop it when the contact ends).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    /// Accumulated tangential displacement xi (m) of i relative to j (the integral of the
    /// tangential relative velocity, rotated into the current tangent plane and rescaled on
    /// sliding, M-35). The spring force on i is `-S_t xi`.
    pub xi: DVec3,
    /// The rolling spring torque `M` of [`RollingModel::Epsd2`] (N m; on j, `-M` on i); zero
    /// for the other models.
    #[serde(default)]
    pub rolling_torque: DVec3,
}

/// Geometry and kinematics of one contact, as the caller computes them (see the module docs
/// for the conventions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry {
    /// Overlap delta (m), > 0 in contact.
    pub overlap: f64,
    /// Unit contact normal, pointing from j to i (from the wall to the ball).
    pub normal: DVec3,
    /// Effective radius R* = R_i R_j / (R_i + R_j) (m); a wall: R_i.
    pub r_eff: f64,
    /// Effective mass m* = m_i m_j / (m_i + m_j) (kg); a wall: m_i.
    pub m_eff: f64,
    /// Radius of i (m).
    pub radius_i: f64,
    /// Radius of j (m); `f64::INFINITY` for a wall.
    pub radius_j: f64,
    /// Velocity of i's contact point minus j's (m/s), omega x r terms included; for a wall, the
    /// wall's surface velocity at the contact point is j's.
    pub v_rel: DVec3,
    /// Angular velocity of i (rad/s).
    pub omega_i: DVec3,
    /// Angular velocity of j (rad/s); for a wall, the wall's angular velocity in the caller's
    /// frame (zero for a static wall). EDEM rolling never uses it for the torque (own omega_i);
    /// LIGGGHTS rolling uses `omega_i - omega_j` (LIGGGHTS itself takes `omega_i` at a wall,
    /// i.e. `omega_j = 0`); `power_rolling_w` always uses it. For a rotating shell, the mill
    /// power cross-check (M-39) closes only if `omega_j` is the shell's true angular velocity,
    /// because the shell receives the rolling reaction `-tau_i`.
    pub omega_j: DVec3,
}

/// What one contact exerts on its two bodies, and what it dissipates.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactForces {
    /// Force on i (N), normal plus tangential; the force on j is `-force_i`.
    pub force_i: DVec3,
    /// Torque on i about its centre (N m): `(-(R_i - delta/2) n) x F_t` plus the rolling torque.
    pub torque_i: DVec3,
    /// Torque on j about its centre (N m): `((R_j - delta/2) n) x (-F_t)` minus the rolling
    /// torque. For a wall only `-rolling_torque_i`: apply `-force_i` at the contact point
    /// `c_i + contact_point_offset_i(g)` for the wall's torque about its axis.
    pub torque_j: DVec3,
    /// The rolling friction torque on i (N m), already included in `torque_i`.
    pub rolling_torque_i: DVec3,
    /// The rolling friction torque on j (N m), already included in `torque_j`: LIGGGHTS' couple
    /// `-rolling_torque_i`; EDEM's own torque of j against its own spin (zero for a wall: EDEM
    /// puts no rolling reaction on the wall).
    pub rolling_torque_j: DVec3,
    /// Elastic part of the normal force (N), >= 0.
    pub fn_elastic: f64,
    /// Total normal force along n (N), elastic plus damping, after clipping if enabled; may be
    /// slightly negative just before separation when unclipped.
    pub fn_total: f64,
    /// Whether the Coulomb cap was reached this step (sliding).
    pub sliding: bool,
    /// Dissipation rate of the normal damping (W), >= 0: `gamma_n vn^2` unclipped (exactly the
    /// damping power); with clipping active `-(F_n,el) vn`, the power of the force that
    /// replaced the damping.
    pub power_normal_w: f64,
    /// Dissipation rate of the tangential force (W), >= 0: `gamma_t |v_t|^2` when sticking
    /// (exactly the damping power), `max(0, -F_t . v_t)` (the friction work rate) when sliding.
    pub power_tangential_w: f64,
    /// Mechanical power removed by the rolling torques (W), >= 0:
    /// `-(tau_i . omega_i + tau_j . omega_j)`; for LIGGGHTS' couple `-tau_i . (omega_i - omega_j)`.
    pub power_rolling_w: f64,
}

/// Offset (m) from i's centre to the contact point: `-(R_i - delta/2) n`. The same point is
/// `c_j + (R_j - delta/2) n` for a ball j. The lever arms of [`contact_force`] use it.
#[inline]
#[must_use]
pub fn contact_point_offset_i(g: &ContactGeometry) -> DVec3 {
    -(g.radius_i - 0.5 * g.overlap) * g.normal
}

/// Forces, torques and dissipation rates of one contact (M-34 .. M-36), updating its
/// tangential history `h` for a step `dt` (s). Call it only while `g.overlap > 0`.
///
/// Normal force (scalar, repulsive positive), with `vn = -v_rel . n`:
/// * Hertz-Mindlin (M-35): `S_n = 2 E* sqrt(R* delta)`, `S_t = 8 G* sqrt(R* delta)`,
///   `gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*)`, `gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*)`,
///   `F_n = 4/3 E* sqrt(R*) delta^(3/2) + gamma_n vn`.
/// * Linear spring-dashpot (M-34): `F_n = K_n delta + C_n vn`, `C_n = -2 beta sqrt(m* K_n)`,
///   tangential stiffness K_t and `C_t = -2 beta sqrt(m* K_t)`.
/// * With `clip_normal`, `F_n = max(F_n, 0)`.
///
/// Tangential force (M-35, the exact rule used here):
/// 1. rotate `xi` into the current tangent plane: remove its component along n and rescale it
///    to its former length;
/// 2. `xi += v_t dt` with `v_t = v_rel - (v_rel . n) n`;
/// 3. trial force `F_t = -S_t xi - gamma_t v_t`;
/// 4. if `|F_t| > mu_s |F_n|` (sliding): `F_t *= mu_s |F_n| / |F_t|` and
///    `xi = -F_t / S_t` (LIGGGHTS' `shear = -Ft/kt`: the spring alone then holds the capped force,
///    so sticking resumes smoothly at the cap when the slip stops). So `|F_t| <= mu_s |F_n|`
///    always.
///
/// Rolling torque: see [`RollingModel`]; `tau` on i, `-tau` on j.
#[inline]
#[must_use]
pub fn contact_force(g: &ContactGeometry, p: &PairParams, h: &mut ContactHistory, dt: f64) -> ContactForces {
    contact_force_pred(g, p, h, dt, g.v_rel)
}

/// [`contact_force`] with the damping and friction powers taken against `v_pred`, the
/// relative contact velocity predicted at the end of the step, instead of `g.v_rel` (the
/// half-step velocity the forces use). The work a force evaluated at the half step does over the
/// two half kicks it acts in is its dot product with the end-of-step velocity; with the half-step
/// velocity the normal damping overstates the dissipation by a few % at dt ~ t_c / 25. So:
/// normal `gamma_n (v_rel . n) (v_pred . n)` (clipped: `F_n,el (v_pred . n)`), sticking
/// `gamma_t v_t . v_t,pred`, sliding `max(0, -F_t . v_t) (v_t . v_t,pred) / |v_t|^2`, each
/// at least 0. With `v_pred = g.v_rel` these are the powers of [`contact_force`].
#[inline(always)]
#[must_use]
pub(crate) fn contact_force_pred(
    g: &ContactGeometry,
    p: &PairParams,
    h: &mut ContactHistory,
    dt: f64,
    v_pred: DVec3,
) -> ContactForces {
    let c = law::LawInput {
        overlap: g.overlap,
        normal: g.normal,
        r_eff: g.r_eff,
        m_eff: g.m_eff,
        radius_i: g.radius_i,
        radius_j: g.radius_j,
        v_rel: g.v_rel,
        omega_i: g.omega_i,
        omega_j: g.omega_j,
        v_pred,
        xi: h.xi,
        rolling_torque: h.rolling_torque,
        params: law::LawParams::of(p),
    };
    let o = law::evaluate(&c, law::LawKind::of(p), dt);
    h.xi = o.xi;
    h.rolling_torque = o.rolling_torque;
    ContactForces {
        force_i: o.force_i,
        torque_i: o.torque_i,
        torque_j: o.torque_j,
        rolling_torque_i: o.rolling_torque_i,
        rolling_torque_j: o.rolling_torque_j,
        fn_elastic: o.fn_elastic,
        fn_total: o.fn_total,
        sliding: o.sliding,
        power_normal_w: o.power_normal_w,
        power_tangential_w: o.power_tangential_w,
        power_rolling_w: o.power_rolling_w,
    }
}

/// Rayleigh time (s) of a sphere of radius `radius_m` (M-37):
/// `T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)`. Take a fraction (0.1 .. 0.3) of the
/// smallest particle's as the time step.
#[inline]
#[must_use]
pub fn rayleigh_time(radius_m: f64, material: &ElasticMaterial) -> f64 {
    PI * radius_m * (material.density_kg_m3 / material.shear_modulus_pa()).sqrt() / (0.1631 * material.poisson + 0.8766)
}

/// Duration (s) of an undamped (e = 1) head-on Hertz impact (M-37) at approach speed
/// `v_impact` (m/s): `t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5)`, see [`HERTZ_DURATION_CONSTANT`]
/// for the derivation, with E* as in [`PairParams::e_star`] (force `4/3 E* sqrt(R*) delta^1.5`).
/// Damped contacts last longer (about 1.16 t_c at e = 0.35, unclipped).
#[inline]
#[must_use]
pub fn hertz_contact_duration(r_eff: f64, m_eff: f64, e_star: f64, v_impact: f64) -> f64 {
    HERTZ_DURATION_CONSTANT * (m_eff * m_eff / (r_eff * e_star * e_star * v_impact)).powf(0.2)
}

/// Duration (s) of a linear spring-dashpot contact (M-34), `pi / omega_d` with
/// `omega_d = sqrt(K_n / m*) sqrt(1 - zeta^2)`, `zeta = -beta`; independent of the impact
/// speed (unclipped: the contact ends when the overlap returns to zero).
#[inline]
#[must_use]
pub fn linear_contact_duration(kn_n_per_m: f64, m_eff: f64, beta: f64) -> f64 {
    PI * (m_eff / kn_n_per_m).sqrt() / (1.0 - beta * beta).sqrt()
}

fn finite(what: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DemError::Invalid(CoreError::NotFinite { what: what.to_string(), value }))
    }
}

fn positive(what: &str, value: f64) -> Result<()> {
    finite(what, value)?;
    if value > 0.0 { Ok(()) } else { Err(DemError::Invalid(CoreError::NotPositive { what: what.to_string(), value })) }
}

fn non_negative(what: &str, value: f64) -> Result<()> {
    finite(what, value)?;
    if value >= 0.0 { Ok(()) } else { Err(out_of_range(what, value, 0.0, f64::INFINITY)) }
}

fn out_of_range(what: &str, value: f64, min: f64, max: f64) -> DemError {
    DemError::Invalid(CoreError::OutOfRange { what: what.to_string(), value, min, max })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const R_BALL: f64 = 0.0125;

    fn ball_mass(r: f64) -> f64 {
        ElasticMaterial::ct13_steel().density_kg_m3 * 4.0 / 3.0 * PI * r * r * r
    }

    fn hertz(e: f64, clip: bool) -> PairParams {
        let s = ElasticMaterial::ct13_steel();
        let mut p = PairParams::mix(&s, &s, e, 0.34, 0.28, NormalModel::HertzMindlin, RollingModel::None).unwrap();
        p.clip_normal = clip;
        p
    }

    /// Which velocity the velocity-dependent contact force sees in the test integrator.
    #[derive(Clone, Copy, Debug, PartialEq)]
    enum ForceVelocity {
        /// v(n+1/2), as LIGGGHTS' `nve/sphere` does.
        HalfStep,
        /// v(n+1/2) + a(n) dt/2, a prediction of v(n+1).
        Predicted,
    }

    #[derive(Debug)]
    struct Outcome {
        restitution: f64,
        dissipated_normal: f64,
        ke_lost: f64,
        duration: f64,
    }

    /// Head-on collision along x integrated with velocity Verlet (kick-drift-kick). Ball i
    /// (radius `r_i`, mass `m_i`) moves at `-v0` towards ball j (`Some((r_j, m_j))`, at rest)
    /// or towards a fixed wall at x = 0 (`None`).
    fn collide(
        p: &PairParams,
        r_i: f64,
        m_i: f64,
        other: Option<(f64, f64)>,
        v0: f64,
        dt: f64,
        mode: ForceVelocity,
    ) -> Outcome {
        let (r_j, m_j) = other.unwrap_or((f64::INFINITY, f64::INFINITY));
        let wall = other.is_none();
        let (r_eff, m_eff) = if wall { (r_i, m_i) } else { (r_i * r_j / (r_i + r_j), m_i * m_j / (m_i + m_j)) };
        let reach = if wall { r_i } else { r_i + r_j };
        let overlap = |xi: f64, xj: f64| reach - (xi - xj);
        let (mut x_i, mut x_j) = (reach + 0.37 * v0 * dt, 0.0);
        let (mut v_i, mut v_j) = (-v0, 0.0);
        let (mut a_i, mut a_j) = (0.0, 0.0);
        let mut h = ContactHistory::default();
        let (mut t, mut t_in, mut t_out) = (0.0, None, None);
        let mut prev = overlap(x_i, x_j);
        let mut diss = 0.0;
        for _ in 0..100_000 {
            let (vh_i, vh_j) = (v_i + 0.5 * dt * a_i, v_j + 0.5 * dt * a_j);
            x_i += vh_i * dt;
            x_j += vh_j * dt;
            t += dt;
            let (vf_i, vf_j) = match mode {
                ForceVelocity::HalfStep => (vh_i, vh_j),
                ForceVelocity::Predicted => (vh_i + 0.5 * dt * a_i, vh_j + 0.5 * dt * a_j),
            };
            let d = overlap(x_i, x_j);
            let crossing = t - dt * d / (d - prev);
            let f = if d > 0.0 {
                if t_in.is_none() {
                    t_in = Some(crossing);
                }
                let g = ContactGeometry {
                    overlap: d,
                    normal: DVec3::X,
                    r_eff,
                    m_eff,
                    radius_i: r_i,
                    radius_j: r_j,
                    v_rel: DVec3::new(vf_i - vf_j, 0.0, 0.0),
                    omega_i: DVec3::ZERO,
                    omega_j: DVec3::ZERO,
                };
                let c = contact_force(&g, p, &mut h, dt);
                diss += c.power_normal_w * dt;
                c.force_i.x
            } else {
                if t_in.is_some() && t_out.is_none() {
                    t_out = Some(crossing);
                }
                h = ContactHistory::default();
                0.0
            };
            prev = d;
            a_i = f / m_i;
            a_j = if wall { 0.0 } else { -f / m_j };
            v_i = vh_i + 0.5 * dt * a_i;
            v_j = vh_j + 0.5 * dt * a_j;
            if t_out.is_some() {
                break;
            }
        }
        let ke0 = 0.5 * m_i * v0 * v0;
        let ke1 = 0.5 * m_i * v_i * v_i + if wall { 0.0 } else { 0.5 * m_j * v_j * v_j };
        Outcome {
            restitution: (v_i - v_j) / v0,
            dissipated_normal: diss,
            ke_lost: ke0 - ke1,
            duration: t_out.unwrap() - t_in.unwrap(),
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a / b - 1.0).abs()
    }

    #[test]
    fn ct13_material_and_mixing() {
        let s = ElasticMaterial::ct13_steel();
        assert!(rel(s.young_pa, 26.0e9) < 1e-15);
        assert!(rel(s.shear_modulus_pa(), 10.0e9) < 1e-15);
        let p = PairParams::ct13_steel(RollingModel::Liggghts);
        // E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu)) for identical materials.
        assert!(rel(p.e_star, 26.0e9 / (2.0 * 0.91)) < 1e-14);
        assert!(rel(p.g_star, 10.0e9 / 3.4) < 1e-14);
        assert!(rel(p.beta, -0.316_940_798_359_599_15) < 1e-12);
        assert!(rel(p.restitution(), 0.35) < 1e-14);
        assert_eq!(beta_from_restitution(1.0), 0.0);
        assert!(PairParams::mix(&s, &s, 0.0, 0.3, 0.1, NormalModel::HertzMindlin, RollingModel::Edem).is_err());
        assert!(PairParams::mix(&s, &s, 0.5, -0.3, 0.1, NormalModel::HertzMindlin, RollingModel::Edem).is_err());
        let bad = ElasticMaterial { poisson: 0.7, ..s };
        assert!(PairParams::mix(&s, &bad, 0.5, 0.3, 0.1, NormalModel::HertzMindlin, RollingModel::Edem).is_err());
        assert_eq!(RollingModel::Liggghts.name(), "liggghts-cdt");
    }

    #[test]
    fn hertz_restitution_energy_and_duration() {
        let m = ball_mass(R_BALL);
        let v0 = 1.0;
        for &(other, label) in &[(Some((R_BALL, m)), "ball-ball"), (None, "ball-wall")] {
            let (r_eff, m_eff) = match other {
                Some(_) => (R_BALL / 2.0, m / 2.0),
                None => (R_BALL, m),
            };
            for &e in &[0.35, 0.8] {
                let p = hertz(e, false);
                let tc = hertz_contact_duration(r_eff, m_eff, p.e_star, v0);
                for mode in [ForceVelocity::Predicted, ForceVelocity::HalfStep] {
                    let o = collide(&p, R_BALL, m, other, v0, 0.01 * tc, mode);
                    let de = rel(o.restitution, e);
                    let dw = rel(o.dissipated_normal, o.ke_lost);
                    println!(
                        "{label} e={e} {mode:?}: e_out={:.5} ({:.3}%), sum P_n dt / dKE - 1 = {:+.3}%, \
                         duration/t_c = {:.4}",
                        o.restitution,
                        100.0 * de,
                        100.0 * (o.dissipated_normal / o.ke_lost - 1.0),
                        o.duration / tc
                    );
                    assert!(de < 0.01, "{label} e={e} {mode:?}: {o:?}");
                    assert!(dw < 0.01, "{label} e={e} {mode:?}: {o:?}");
                }
            }
            // e = 1 (beta = 0): the contact lasts the Hertz duration.
            let p = hertz(1.0, false);
            assert_eq!(p.beta, 0.0);
            let tc = hertz_contact_duration(r_eff, m_eff, p.e_star, v0);
            let o = collide(&p, R_BALL, m, other, v0, 0.01 * tc, ForceVelocity::Predicted);
            println!(
                "{label} e=1: t_c = {tc:.4e} s, simulated/t_c = {:.5}, e_out = {:.6}",
                o.duration / tc,
                o.restitution
            );
            assert!(rel(o.duration, tc) < 0.02, "{o:?}");
            assert!(rel(o.restitution, 1.0) < 1e-3, "{o:?}");
            assert!(o.dissipated_normal == 0.0);
            // Clipped (LIGGGHTS limitForce): more elastic, 0.434 at e = 0.35 (M-35).
            let p = hertz(0.35, true);
            let tc = hertz_contact_duration(r_eff, m_eff, p.e_star, v0);
            let o = collide(&p, R_BALL, m, other, v0, 0.01 * tc, ForceVelocity::Predicted);
            println!(
                "{label} clipped e=0.35: e_out = {:.4}, sum P_n dt / dKE - 1 = {:+.3}%",
                o.restitution,
                100.0 * (o.dissipated_normal / o.ke_lost - 1.0)
            );
            assert!(rel(o.restitution, 0.434) < 0.03, "{o:?}");
            assert!(rel(o.dissipated_normal, o.ke_lost) < 0.01, "{o:?}");
        }
    }

    #[test]
    fn restitution_independent_of_speed_and_size() {
        // Hertz with this damping: e does not depend on the impact speed (M-35).
        let p = hertz(0.35, false);
        for &(r, v0) in &[(0.005, 0.1), (0.02, 5.0)] {
            let m = ball_mass(r);
            let tc = hertz_contact_duration(r / 2.0, m / 2.0, p.e_star, v0);
            let o = collide(&p, r, m, Some((r, m)), v0, 0.005 * tc, ForceVelocity::Predicted);
            assert!(rel(o.restitution, 0.35) < 0.005, "{o:?}");
        }
    }

    #[test]
    fn linear_spring_dashpot_restitution_is_exact() {
        let s = ElasticMaterial::ct13_steel();
        let m = ball_mass(R_BALL);
        for &e in &[0.35, 0.8] {
            let normal = NormalModel::LinearSpringDashpot { kn_n_per_m: 1.0e6, kt_n_per_m: 2.0e5 };
            let p = PairParams::mix(&s, &s, e, 0.34, 0.0, normal, RollingModel::None).unwrap();
            for (other, m_eff) in [(Some((R_BALL, m)), m / 2.0), (None, m)] {
                let tc = linear_contact_duration(1.0e6, m_eff, p.beta);
                let o = collide(&p, R_BALL, m, other, 0.7, 0.001 * tc, ForceVelocity::Predicted);
                println!("linear e={e}: e_out = {:.6}, duration/t_c = {:.5}", o.restitution, o.duration / tc);
                assert!(rel(o.restitution, e) < 1e-3, "{o:?}");
                assert!(rel(o.duration, tc) < 2e-3, "{o:?}");
                assert!(rel(o.dissipated_normal, o.ke_lost) < 1e-3, "{o:?}");
                let o = collide(&p, R_BALL, m, other, 0.7, 0.01 * tc, ForceVelocity::HalfStep);
                assert!(rel(o.restitution, e) < 0.01, "{o:?}");
            }
        }
    }

    fn static_geometry(overlap: f64) -> ContactGeometry {
        ContactGeometry {
            overlap,
            normal: DVec3::Z,
            r_eff: R_BALL / 2.0,
            m_eff: ball_mass(R_BALL) / 2.0,
            radius_i: R_BALL,
            radius_j: R_BALL,
            v_rel: DVec3::ZERO,
            omega_i: DVec3::ZERO,
            omega_j: DVec3::ZERO,
        }
    }

    #[test]
    fn sticking_is_an_elastic_spring_and_sliding_is_capped() {
        let p = hertz(0.35, false);
        let g = static_geometry(1.0e-5);
        let s_t = 8.0 * p.g_star * (g.r_eff * g.overlap).sqrt();
        let fn_el = p.elastic_normal_force(g.overlap, g.r_eff);
        let cap = p.mu_s * fn_el;
        let dt = 1.0e-6;

        // Sticking, no motion: F_t = -S_t xi exactly, nothing dissipated.
        let xi0 = DVec3::new(0.1 * cap / s_t, 0.0, 0.0);
        let mut h = ContactHistory { xi: xi0, ..ContactHistory::default() };
        let c = contact_force(&g, &p, &mut h, dt);
        assert!(!c.sliding);
        assert!((c.force_i - (fn_el * DVec3::Z - s_t * xi0)).length() < 1e-12 * fn_el);
        assert_eq!(c.power_tangential_w, 0.0);
        assert_eq!(h.xi, xi0);

        // Sticking with a small slip velocity: spring plus damping, damping power.
        let v_t = DVec3::new(0.0, 1.0e-4, 0.0);
        let g2 = ContactGeometry { v_rel: v_t, ..g };
        let mut h = ContactHistory { xi: xi0, ..ContactHistory::default() };
        let c = contact_force(&g2, &p, &mut h, dt);
        let gamma_t = -TWO_SQRT_5_6 * p.beta * (s_t * g.m_eff).sqrt();
        let expect = -s_t * (xi0 + v_t * dt) - gamma_t * v_t;
        assert!(!c.sliding);
        assert!((c.force_i - fn_el * DVec3::Z - expect).length() < 1e-12 * fn_el);
        assert!(rel(c.power_tangential_w, gamma_t * v_t.length_squared()) < 1e-12);

        // A history with a normal component is rotated into the tangent plane, length kept.
        let mut h = ContactHistory { xi: DVec3::new(3.0e-8, 0.0, 4.0e-8), ..ContactHistory::default() };
        let _ = contact_force(&g, &p, &mut h, dt);
        assert!(h.xi.z.abs() < 1e-20 && rel(h.xi.x, 5.0e-8) < 1e-12);

        // Beyond the cap: |F_t| = mu_s |F_n|, xi rescaled to -F_t / S_t.
        let mut h =
            ContactHistory { xi: DVec3::new(5.0 * cap / s_t, -2.0 * cap / s_t, 0.0), ..ContactHistory::default() };
        let g3 = ContactGeometry { v_rel: DVec3::new(0.3, -0.1, 0.0), ..g };
        let c = contact_force(&g3, &p, &mut h, dt);
        let f_t = c.force_i - c.fn_total * DVec3::Z;
        assert!(c.sliding);
        assert!(rel(f_t.length(), p.mu_s * c.fn_total.abs()) < 1e-12);
        assert!((h.xi + f_t / s_t).length() < 1e-12 * h.xi.length());
        assert!(rel(c.power_tangential_w, -f_t.dot(g3.v_rel)) < 1e-12);
        // The slip stops: the spring alone holds the capped force, sticking at the cap.
        let c2 = contact_force(&g, &p, &mut h, dt);
        let f_t2 = c2.force_i - c2.fn_total * DVec3::Z;
        assert!(rel(f_t2.length(), cap) < 1e-9);
        assert!((f_t2 - f_t).length() < 1e-9 * cap);
    }

    #[test]
    fn rolling_torque_magnitudes() {
        let p_edem = hertz(0.35, false);
        let p_edem = PairParams { rolling: RollingModel::Edem, ..p_edem };
        let p_lig = PairParams { rolling: RollingModel::Liggghts, ..p_edem };
        // Two equal balls rolling on each other (omega perpendicular to n), no relative slip.
        let w = DVec3::new(0.0, 7.0, 0.0);
        let g = ContactGeometry { omega_i: w, ..static_geometry(2.0e-5) };
        let fn_el = p_edem.elastic_normal_force(g.overlap, g.r_eff);
        let ce = contact_force(&g, &p_edem, &mut ContactHistory::default(), 1e-6);
        let cl = contact_force(&g, &p_lig, &mut ContactHistory::default(), 1e-6);
        assert!(rel(ce.rolling_torque_i.length(), 0.28 * fn_el * R_BALL) < 1e-12);
        assert!(rel(cl.rolling_torque_i.length(), 0.28 * fn_el * R_BALL / 2.0) < 1e-12);
        assert!(rel(cl.rolling_torque_i.length() / ce.rolling_torque_i.length(), 0.5) < 1e-12);
        assert!(ce.rolling_torque_i.dot(w) < 0.0 && cl.rolling_torque_i.dot(w) < 0.0);
        // EDEM: j does not spin, so it gets no torque of its own (and no reaction of i's).
        assert!(ce.rolling_torque_j.length() < 1e-15 && ce.torque_j.length() < 1e-15);
        assert!((cl.rolling_torque_j + cl.rolling_torque_i).length() < 1e-15);
        assert!(rel(ce.power_rolling_w, 0.28 * fn_el * R_BALL * 7.0) < 1e-12);
        // EDEM uses |F_n| total (damping included), LIGGGHTS the elastic force only.
        let g_app = ContactGeometry { v_rel: DVec3::new(0.0, 0.0, -0.5), ..g };
        let ce = contact_force(&g_app, &p_edem, &mut ContactHistory::default(), 1e-6);
        let cl = contact_force(&g_app, &p_lig, &mut ContactHistory::default(), 1e-6);
        assert!(ce.fn_total > fn_el);
        assert!(rel(ce.rolling_torque_i.length(), 0.28 * ce.fn_total * R_BALL) < 1e-12);
        assert!(rel(cl.rolling_torque_i.length(), 0.28 * fn_el * R_BALL / 2.0) < 1e-12);
        // LIGGGHTS: relative omega, normal (twist) part removed.
        let g_same = ContactGeometry { omega_j: w, ..g };
        let c = contact_force(&g_same, &p_lig, &mut ContactHistory::default(), 1e-6);
        assert_eq!(c.rolling_torque_i, DVec3::ZERO);
        let g_twist = ContactGeometry { omega_i: DVec3::new(0.0, 3.0, 40.0), ..g };
        let c = contact_force(&g_twist, &p_lig, &mut ContactHistory::default(), 1e-6);
        assert!(rel(c.rolling_torque_i.length(), 0.28 * fn_el * R_BALL / 2.0) < 1e-12);
        assert!(c.rolling_torque_i.z.abs() < 1e-15 && c.rolling_torque_i.y < 0.0);
        // At a wall (R* = R_i) both models give mu_r F R_i for a rolling ball.
        let g_wall = ContactGeometry { r_eff: R_BALL, m_eff: ball_mass(R_BALL), radius_j: f64::INFINITY, ..g };
        let fw = p_edem.elastic_normal_force(g_wall.overlap, g_wall.r_eff);
        let ce = contact_force(&g_wall, &p_edem, &mut ContactHistory::default(), 1e-6);
        let cl = contact_force(&g_wall, &p_lig, &mut ContactHistory::default(), 1e-6);
        assert!(rel(ce.rolling_torque_i.length(), 0.28 * fw * R_BALL) < 1e-12);
        assert!(rel(cl.rolling_torque_i.length(), 0.28 * fw * R_BALL) < 1e-12);
        assert_eq!(ce.torque_j, DVec3::ZERO);
        assert_eq!(cl.torque_j, -cl.rolling_torque_i);
        // A ball co-rotating with a rotating wall: no LIGGGHTS torque; EDEM (own omega, no
        // reaction on the wall) still brakes it and dissipates |tau| |omega|.
        let g_co = ContactGeometry { omega_j: w, ..g_wall };
        let cl = contact_force(&g_co, &p_lig, &mut ContactHistory::default(), 1e-6);
        let ce = contact_force(&g_co, &p_edem, &mut ContactHistory::default(), 1e-6);
        assert_eq!(cl.rolling_torque_i, DVec3::ZERO);
        assert!(rel(ce.rolling_torque_i.length(), 0.28 * fw * R_BALL) < 1e-12);
        assert!(rel(ce.power_rolling_w, 0.28 * fw * R_BALL * 7.0) < 1e-12);
        // No angular velocity: no torque, no NaN.
        let c = contact_force(&static_geometry(1e-5), &p_edem, &mut ContactHistory::default(), 1e-6);
        assert_eq!(c.rolling_torque_i, DVec3::ZERO);
    }

    #[test]
    fn epsd2_rolling_spring_is_elastic_below_its_cap_and_plastic_at_it() {
        let p = PairParams::ct13_steel(RollingModel::Epsd2);
        let delta = 1e-5;
        let dt = 1e-6;
        let mut g = static_geometry(delta);
        let s_t = 8.0 * p.g_star * (g.r_eff * delta).sqrt();
        let k_r = s_t * g.r_eff * g.r_eff;
        // A small relative spin about an axis in the tangent plane (the normal is +z here).
        assert!(g.normal.z.abs() > 0.99);
        let w = DVec3::new(0.0, 1e-3, 0.0);
        g.omega_i = w;
        let mut h = ContactHistory::default();
        let c1 = contact_force(&g, &p, &mut h, dt);
        let c2 = contact_force(&g, &p, &mut h, dt);
        // Elastic: M = k_r w dt per step, -M on i, +M on j.
        assert!((c1.rolling_torque_j - w * (k_r * dt)).length() < 1e-12 * (k_r * dt * 1e-3));
        assert!((c2.rolling_torque_j - w * (2.0 * k_r * dt)).length() < 1e-12 * (2.0 * k_r * dt * 1e-3));
        assert_eq!(c2.rolling_torque_i, -c2.rolling_torque_j);
        // No spin: the spring holds its torque (cdt would give none).
        g.omega_i = DVec3::ZERO;
        let c3 = contact_force(&g, &p, &mut h, dt);
        assert_eq!(c3.rolling_torque_j, c2.rolling_torque_j);
        // Spinning back unloads it elastically.
        g.omega_i = -w;
        let c4 = contact_force(&g, &p, &mut h, dt);
        assert!((c4.rolling_torque_j - w * (k_r * dt)).length() < 1e-9 * (k_r * dt * 1e-3));
        // A fast spin saturates it at mu_r |F_n| R*.
        g.omega_i = DVec3::new(0.0, 50.0, 0.0);
        let mut c5 = contact_force(&g, &p, &mut h, dt);
        for _ in 0..20 {
            c5 = contact_force(&g, &p, &mut h, dt);
        }
        let cap = p.mu_r * c5.fn_total.abs() * g.r_eff;
        assert!((c5.rolling_torque_j.length() / cap - 1.0).abs() < 1e-12);
        assert!(c5.rolling_torque_j.y > 0.0);
        assert_eq!(RollingModel::Epsd2.name(), "liggghts-epsd2");
    }

    #[test]
    fn rayleigh_time_ct13() {
        let s = ElasticMaterial::ct13_steel();
        let t_r = rayleigh_time(R_BALL, &s);
        let dt = 0.2 * t_r;
        let m = ball_mass(R_BALL);
        let p = PairParams::ct13_steel(RollingModel::Edem);
        let tc_bb = hertz_contact_duration(R_BALL / 2.0, m / 2.0, p.e_star, 1.0);
        let tc_bw = hertz_contact_duration(R_BALL, m, p.e_star, 1.0);
        println!(
            "25 mm steel: T_R = {t_r:.4e} s, 0.2 T_R = {dt:.4e} s; Hertz t_c at 1 m/s: \
             ball-ball {tc_bb:.4e} s, ball-wall {tc_bw:.4e} s"
        );
        assert!(rel(t_r, 3.747_284_671e-5) < 1e-9);
        // The LIGGGHTS reference runs at 7.5e-6 s, "20 % of the Rayleigh time (3.75e-5 s)".
        assert!(rel(dt, 7.5e-6) < 0.002);
    }

    fn unit(theta: f64, phi: f64) -> DVec3 {
        DVec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos())
    }

    fn vec3(a: (f64, f64, f64)) -> DVec3 {
        DVec3::new(a.0, a.1, a.2)
    }

    fn params(normal: usize, rolling: usize, clip: bool) -> PairParams {
        let s = ElasticMaterial::ct13_steel();
        let normal = if normal == 0 {
            NormalModel::HertzMindlin
        } else {
            NormalModel::LinearSpringDashpot { kn_n_per_m: 3.0e6, kt_n_per_m: 1.0e6 }
        };
        let rolling = [RollingModel::None, RollingModel::Edem, RollingModel::Liggghts, RollingModel::Epsd2][rolling];
        let mut p = PairParams::mix(&s, &s, 0.35, 0.34, 0.28, normal, rolling).unwrap();
        p.clip_normal = clip;
        p
    }

    fn v3() -> impl Strategy<Value = (f64, f64, f64)> {
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn pair_invariants(
            (theta, phi) in (0.0..PI, 0.0..2.0 * PI),
            overlap in 1e-8..2e-4f64,
            r_i in 5e-3..5e-2f64,
            r_j in 5e-3..5e-2f64,
            wall in any::<bool>(),
            v in v3(), wi in v3(), wj in v3(), c_j in v3(), xi in v3(),
            xi_scale in 0.0..1e-5f64,
            dt in 1e-7..1e-5f64,
            normal in 0usize..2, rolling in 0usize..4, clip in any::<bool>(), m0 in v3(),
        ) {
            let p = params(normal, rolling, clip);
            let n = unit(theta, phi);
            let (m_i, m_j) = (ball_mass(r_i), ball_mass(r_j));
            let g = ContactGeometry {
                overlap,
                normal: n,
                r_eff: if wall { r_i } else { r_i * r_j / (r_i + r_j) },
                m_eff: if wall { m_i } else { m_i * m_j / (m_i + m_j) },
                radius_i: r_i,
                radius_j: if wall { f64::INFINITY } else { r_j },
                v_rel: vec3(v),
                omega_i: 100.0 * vec3(wi),
                omega_j: if wall && (rolling == 1 || rolling == 3) { DVec3::ZERO } else { 100.0 * vec3(wj) },
            };
            // An EPSD2 spring torque from earlier steps, within its cap (up to ~0.3 N m).
            let m0 = if rolling == 3 { 0.01 * vec3(m0) } else { DVec3::ZERO };
            let h0 = ContactHistory { xi: xi_scale * vec3(xi), rolling_torque: m0 };
            let mut h = h0;
            let c = contact_force(&g, &p, &mut h, dt);
            let f = c.force_i;
            let scale = f.length() * (1.0 + vec3(c_j).length() + r_i + r_j) + c.torque_i.length();

            // Angular momentum about the origin is conserved by the pair (force on j = -F_i).
            let c_j = vec3(c_j);
            let l_rate = if wall {
                let c_i = c_j;
                let p_c = c_i + contact_point_offset_i(&g);
                c_i.cross(f) + c.torque_i + p_c.cross(-f) + c.torque_j
            } else {
                let c_i = c_j + (r_i + r_j - overlap) * n;
                prop_assert!(((c_i + contact_point_offset_i(&g))
                    - (c_j + (r_j - 0.5 * overlap) * n)).length() < 1e-12);
                c_i.cross(f) + c.torque_i + c_j.cross(-f) + c.torque_j
            };
            // EDEM's rolling torques are each ball's own (no couple): leave them out.
            let l_rate = if rolling == 1 { l_rate - c.rolling_torque_i - c.rolling_torque_j } else { l_rate };
            prop_assert!(l_rate.length() <= 1e-12 * scale.max(1e-300), "{l_rate:?} vs {scale}");

            // Dissipation is non-negative; rolling power is the exact power of the torques.
            prop_assert!(c.power_normal_w >= 0.0);
            prop_assert!(c.power_tangential_w >= 0.0);
            let pr = -(c.rolling_torque_i.dot(g.omega_i) + c.rolling_torque_j.dot(g.omega_j));
            prop_assert!((c.power_rolling_w - pr).abs() <= 1e-12 * pr.abs().max(1e-300));
            // (An EPSD2 spring may give back stored energy.)
            prop_assert!(rolling == 3 || c.power_rolling_w >= -1e-12 * pr.abs().max(1e-300));
            if rolling == 3 {
                // The spring is capped at mu_r |F_n| R* and acts as a couple.
                let cap = p.mu_r * c.fn_total.abs() * g.r_eff;
                prop_assert!(h.rolling_torque.length() <= cap * (1.0 + 1e-12) + 1e-300);
                prop_assert_eq!(c.rolling_torque_j, -c.rolling_torque_i);
                prop_assert_eq!(h.rolling_torque, c.rolling_torque_j);
            }
            if clip {
                prop_assert!(c.fn_total >= 0.0);
            }

            // Coulomb cap and tangency.
            let f_t = f - c.fn_total * n;
            prop_assert!(f_t.length() <= p.mu_s * c.fn_total.abs() * (1.0 + 1e-12) + 1e-300);
            prop_assert!(h.xi.dot(n).abs() <= 1e-9 * h.xi.length() + 1e-300);
            if rolling == 2 {
                prop_assert!(c.rolling_torque_i.dot(n).abs() <= 1e-12 * c.rolling_torque_i.length() + 1e-300);
            }

            // Newton's third law by relabelling: swapping i and j negates the force.
            if !wall && rolling != 1 {
                let gs = ContactGeometry {
                    normal: -n,
                    radius_i: r_j,
                    radius_j: r_i,
                    v_rel: -g.v_rel,
                    omega_i: g.omega_j,
                    omega_j: g.omega_i,
                    ..g
                };
                let mut hs = ContactHistory { xi: -h0.xi, rolling_torque: -h0.rolling_torque };
                let cs = contact_force(&gs, &p, &mut hs, dt);
                let tol = 1e-12 * (f.length() + c.torque_i.length() + c.torque_j.length()) + 1e-300;
                prop_assert!((cs.force_i + f).length() <= tol);
                prop_assert!((cs.torque_i - c.torque_j).length() <= tol);
                prop_assert!((cs.torque_j - c.torque_i).length() <= tol);
                prop_assert!((hs.xi + h.xi).length() <= 1e-12 * h.xi.length() + 1e-300);
                prop_assert_eq!(cs.power_normal_w, c.power_normal_w);
            }
        }
    }
}
