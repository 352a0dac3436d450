//! Capture of particles between colliding bodies (M-42), the equal energy split (M-43), and the
//! powder hold-up of the mill.
//!
//! Reading of M-42 used here (MODELS.md flags the published formula as garbled):
//! `N_cap = 1/4 + 3/4 (2 r_c / d)^2` when `r_c >= d / 2`, else `N_cap = 1` (a monolayer of
//! particles of size `d` in hexagonal packing under a contact disc of radius `r_c`), continuous at
//! `r_c = d / 2`. `r_c = r_e + r_g`, with the Hertz contact radius of the two bodies at the
//! collision energy, `r_e = (15 E / (8 K_e))^(1/5) K_g^(2/5)`, and the bed-deformation radius
//! `r_g = sqrt(K_g^2 - (K_g - s)^2)`, `s = d (Delta / h)` the bed compression,
//! `Delta / h = a_c [1 - exp(-b_c (E / E50b)^c)]`, `E50b` the median fracture energy per particle
//! (J) of the *virgin* class. When the compression exceeds the radius of curvature (`s > K_g`,
//! only for particles much coarser than the balls are meant to grind) the disc radius is
//! capped at `K_g`.

use comminute_core::CoreError;
use comminute_core::error::{in_range, positive};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::spectrum::ContactGeometry;

/// Parameters of the bed compression `Delta / h = a_c [1 - exp(-b_c (E / E50b)^c)]` (M-42).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BedCompression {
    /// Asymptotic relative compression `a_c`.
    pub a_c: f64,
    /// Rate `b_c`.
    pub b_c: f64,
    /// Exponent `c`.
    pub c: f64,
}

impl Default for BedCompression {
    /// The published values: `a_c = 0.3621`, `b_c = 0.1517`, `c = 0.4125`.
    fn default() -> Self {
        Self { a_c: 0.3621, b_c: 0.1517, c: 0.4125 }
    }
}

impl BedCompression {
    /// Relative compression `Delta / h` at collision energy `e_j` (J) for particles whose median
    /// fracture energy is `e50_particle_j` (J).
    pub fn relative(&self, e_j: f64, e50_particle_j: f64) -> f64 {
        self.a_c * (1.0 - (-self.b_c * (e_j / e50_particle_j).powf(self.c)).exp())
    }
}

/// Hertz contact radius (m) of the two bodies at collision energy `e_j` (J): `r_e =
/// (15 E / (8 K_e))^(1/5) K_g^(2/5)` (M-42).
pub fn hertz_contact_radius(e_j: f64, g: &ContactGeometry) -> f64 {
    (15.0 * e_j / (8.0 * g.k_e_pa)).powf(0.2) * g.k_g_m.powf(0.4)
}

/// Radius (m) of the disc of bed compressed by `s_m` (m) under a body of radius of curvature
/// `k_g_m`: `sqrt(K_g^2 - (K_g - s)^2)`, capped at `K_g` when `s >= K_g`.
pub fn bed_radius(s_m: f64, k_g_m: f64) -> f64 {
    if s_m >= k_g_m { k_g_m } else { (s_m * (2.0 * k_g_m - s_m)).max(0.0).sqrt() }
}

/// Number of particles of size `d_m` captured under a contact disc of radius `r_c_m` (M-42).
pub fn n_captured(r_c_m: f64, d_m: f64) -> f64 {
    if r_c_m >= 0.5 * d_m {
        let q = 2.0 * r_c_m / d_m;
        0.25 + 0.75 * q * q
    } else {
        1.0
    }
}

/// Capture of one collision (M-42) and the energy each captured particle receives (M-43).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CaptureOutcome {
    /// Hertz contact radius `r_e` (m).
    pub r_e_m: f64,
    /// Bed-deformation radius `r_g` (m).
    pub r_g_m: f64,
    /// Number of particles captured.
    pub n_cap: f64,
    /// Mass captured `m = N_cap m_p` (kg).
    pub mass_kg: f64,
    /// Energy received by each captured particle, `E / N_cap` (J), M-43.
    pub energy_per_particle_j: f64,
}

/// Capture of particles of size `d_m` (m), mean mass `m_p_kg` and median fracture energy per
/// particle `e50_particle_j` (J) by a collision of energy `e_j` (J) of geometry `g`.
pub fn capture(
    e_j: f64,
    g: &ContactGeometry,
    d_m: f64,
    m_p_kg: f64,
    e50_particle_j: f64,
    bed: &BedCompression,
) -> CaptureOutcome {
    let r_e = hertz_contact_radius(e_j, g);
    let s = d_m * bed.relative(e_j, e50_particle_j);
    let r_g = bed_radius(s, g.k_g_m);
    let n_cap = n_captured(r_e + r_g, d_m);
    CaptureOutcome { r_e_m: r_e, r_g_m: r_g, n_cap, mass_kg: n_cap * m_p_kg, energy_per_particle_j: e_j / n_cap }
}

/// The powder hold-up of a mill.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Holdup {
    /// A mass of powder (kg).
    Mass {
        /// Powder mass (kg).
        kg: f64,
    },
    /// From the fillings (MODELS.md section 6): the ball bed occupies `ball_filling` of the mill
    /// volume with porosity `bed_porosity`; the powder fills `powder_filling` (U) of those
    /// pores with its own porosity `powder_porosity`. `M = U J V eps_bed (1 - eps_powder) rho`.
    Filling {
        /// Mill volume (m3).
        mill_volume_m3: f64,
        /// Ball filling J.
        ball_filling: f64,
        /// Powder filling U (1 = interstices filled).
        powder_filling: f64,
        /// Ball bed porosity (0.4).
        bed_porosity: f64,
        /// Powder bed porosity (0.4).
        powder_porosity: f64,
    },
}

impl Holdup {
    /// Filling hold-up of a cylindrical mill of diameter and length (m), ball filling `j` and
    /// powder filling `u`, both porosities 0.4.
    pub fn cylinder(diameter_m: f64, length_m: f64, j: f64, u: f64) -> Self {
        let v = std::f64::consts::PI * 0.25 * diameter_m * diameter_m * length_m;
        Self::Filling { mill_volume_m3: v, ball_filling: j, powder_filling: u, bed_porosity: 0.4, powder_porosity: 0.4 }
    }

    /// The powder mass (kg) for a solid density `density_kg_m3`.
    pub fn mass_kg(&self, density_kg_m3: f64) -> Result<f64> {
        match *self {
            Holdup::Mass { kg } => Ok(positive("powder hold-up (kg)", kg)?),
            Holdup::Filling { mill_volume_m3, ball_filling, powder_filling, bed_porosity, powder_porosity } => {
                positive("mill volume (m3)", mill_volume_m3)?;
                in_range("ball filling J", ball_filling, 1e-6, 1.0)?;
                in_range("powder filling U", powder_filling, 1e-6, 10.0)?;
                in_range("ball bed porosity", bed_porosity, 1e-6, 1.0 - 1e-6)?;
                in_range("powder porosity", powder_porosity, 0.0, 1.0 - 1e-6)?;
                positive("solid density (kg/m3)", density_kg_m3)?;
                let m = powder_filling
                    * ball_filling
                    * mill_volume_m3
                    * bed_porosity
                    * (1.0 - powder_porosity)
                    * density_kg_m3;
                if !m.is_finite() {
                    return Err(CoreError::NotFinite { what: "powder hold-up".into(), value: m }.into());
                }
                Ok(m)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand calculation (MODELS.md M-42), a 10 mJ ball-ball collision of 25 mm real-steel balls
    /// on 1 mm copper ore: K_g = 6.25 mm, K_e = 115.385 GPa; r_e = (15 0.01 / (8 K_e))^0.2
    /// K_g^0.4 = 0.363515 mm; m_p = 2930 0.62 (1e-3)^3 = 1.8166e-6 kg; E50 = 60 (1 + 400^0.45) =
    /// 949.361 J/kg, so E50b = 1.72461e-3 J, E/E50b = 5.79841, Delta/h = 0.3621 (1 - exp(-0.1517
    /// 5.79841^0.4125)) = 0.0973729, s = 97.3729 um, r_g = sqrt(s (2 K_g - s)) = 1.098945 mm,
    /// r_c = 1.462460 mm, N_cap = 1/4 + 3/4 (2.924920)^2 = 6.66637.
    #[test]
    fn hand_computed_capture() {
        let g = ContactGeometry::steel_ball_ball(0.025);
        let m_p = 2930.0 * 0.62 * 1e-9;
        let e50 = 60.0 * (1.0 + 400f64.powf(0.45));
        let c = capture(0.01, &g, 1e-3, m_p, e50 * m_p, &BedCompression::default());
        assert!((c.r_e_m - 0.363515e-3).abs() < 1e-9, "{c:?}");
        assert!((c.r_g_m - 1.098945e-3).abs() < 1e-9, "{c:?}");
        assert!((c.n_cap - 6.66637).abs() < 1e-5, "{c:?}");
        assert!((c.energy_per_particle_j * c.n_cap - 0.01).abs() < 1e-16);
        assert!((c.mass_kg - c.n_cap * m_p).abs() < 1e-20);
    }

    #[test]
    fn n_cap_is_continuous_and_one_for_small_discs() {
        assert_eq!(n_captured(0.1e-3, 1e-3), 1.0);
        assert!((n_captured(0.5e-3, 1e-3) - 1.0).abs() < 1e-15);
        assert!((n_captured(0.5e-3 * (1.0 + 1e-9), 1e-3) - 1.0).abs() < 1e-8);
        assert_eq!(bed_radius(2.0, 1.0), 1.0);
        assert!((bed_radius(1.0, 1.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn holdup_of_the_lab_mill() {
        // 0.3 x 0.3 m, J = 0.3, U = 1, copper ore 2930 kg/m3: 0.0212058 * 0.3 * 0.4 * 0.6 * 2930.
        let m = Holdup::cylinder(0.3, 0.3, 0.3, 1.0).mass_kg(2930.0).unwrap();
        let v = std::f64::consts::PI * 0.15 * 0.15 * 0.3;
        assert!((m - v * 0.3 * 0.4 * 0.6 * 2930.0).abs() < 1e-12);
        assert!((m - 4.4734).abs() < 1e-3);
        assert!(Holdup::Mass { kg: -1.0 }.mass_kg(2930.0).is_err());
        assert!(Holdup::cylinder(0.3, 0.3, 1.3, 1.0).mass_kg(2930.0).is_err());
    }
}
