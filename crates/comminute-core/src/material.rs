//! Material breakage parameters and the embedded library.
//!
//! The six reference materials are those of Table 2 of de Carvalho & Tavares (2013),
//! "Predicting the effect of operating and design variables on breakage rates using the
//! mechanistic ball mill model", Minerals Engineering 43-44, 91-101 (`[CT13]` in MODELS.md).
//! Values are stored in SI units (sizes in m, energies in J/kg, density in kg/m3).
//!
//! The table does not give the upper truncation `E_max` of the fracture-energy distribution
//! (M-9): the built-in materials use the plain lognormal (`e_max_j_kg = None`).
//! Its `t_a (%)` column is kept as `ta_pct`. It is not the surface-breakage fraction per
//! stressing event `kappa` of the mechanistic model (reading it as `kappa = t_a / 100` was wrong,
//! MODELS.md M-40) and, ranking the materials against their A*b and work index and repeating
//! values, probably not a JK tumbling-test `t_a` either (M-40a). The JK `t_a` the paper's text
//! quotes (copper ore 0.45, limestone #1 3.1) is `jk_ta`, and `kappa` comes from a DEM of the
//! tumbling test (`comminute_dem::abrasion`): see [`Material::kappa`] and [`ct13_kappa`].

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, positive};

/// Incomplete-beta t-family parameters (M-4): `t_n = 100 I(t10/100; a_n, b_n)` at each `n`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TFamilyBetaParams {
    /// The `n` of each t_n (parent size / sieve size), increasing, none equal to 10.
    pub n: Vec<f64>,
    /// First shape parameter per `n`.
    pub a: Vec<f64>,
    /// Second shape parameter per `n`.
    pub b: Vec<f64>,
}

/// The breakage parameters of one material (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Short identifier, e.g. `copper_ore`.
    pub name: String,
    /// Where the numbers come from.
    pub source: String,
    /// Median mass-specific fracture energy of very large particles, `E_inf` (J/kg), M-10.
    pub e_inf_j_kg: f64,
    /// Size-effect reference size `d0` (m), M-10.
    pub d0_m: f64,
    /// Size-effect exponent `phi`, M-10.
    pub phi: f64,
    /// Spread of the fracture-energy distribution of very large particles, `sigma_inf`, M-12.
    pub sigma_inf: f64,
    /// Spread size-effect reference size `d0'` (m), M-12.
    pub d0_sigma_m: f64,
    /// Spread size-effect exponent `theta` (0 = no size effect), M-12.
    pub theta: f64,
    /// Upper truncation of the fracture-energy distribution (J/kg), M-9; `None` = untruncated.
    pub e_max_j_kg: Option<f64>,
    /// Incomplete-beta t-family, M-4.
    pub t_family: TFamilyBetaParams,
    /// Damage parameter `gamma`, M-14.
    pub gamma_damage: f64,
    /// Particle density (kg/m3).
    pub density_kg_m3: f64,
    /// Shape factor `beta` of the mean particle mass `m = rho beta d^3`, M-11.
    pub beta_shape: f64,
    /// Maximum t10 `A` (%) of the Tavares t10 model, M-2.
    pub t10_a_pct: f64,
    /// Rate parameter `b'` of the Tavares t10 model, M-2.
    pub t10_b_prime: f64,
    /// The `t_a (%)` column of the source table, as printed (M-8); not `kappa` (see the module
    /// doc).
    pub ta_pct: f64,
    /// The abrasion parameter `t_a` of the JKMRC tumbling test (t10 / 10, %), when known.
    #[serde(default)]
    pub jk_ta: Option<f64>,
    /// Surface-breakage fraction of a captured, unbroken particle's mass removed per stressing
    /// event, `kappa` (M-40, M-40a), when known: the mechanistic model's default.
    #[serde(default)]
    pub kappa: Option<f64>,
    /// Where `kappa` comes from (the test, its `t_a`, its `N_T`).
    #[serde(default)]
    pub kappa_source: String,
    /// Abrasion product size modulus `d_A` (m), M-8.
    pub abrasion_d_a_m: f64,
    /// Abrasion product distribution exponent `k`, M-8.
    pub abrasion_k: f64,
    /// JK drop-weight parameters `(A %, b t/kWh)`, M-1, when known.
    pub jk_a_b: Option<(f64, f64)>,
    /// King's t-family constant alpha, M-3, when known.
    pub king_alpha: Option<f64>,
    /// Bond ball-mill work index (kWh/t), when known.
    pub bond_wi_kwh_t: Option<f64>,
    /// Free-text notes (e.g. values quoted in the source's text).
    pub notes: String,
}

const CT13: &str = "de Carvalho & Tavares (2013), Minerals Engineering 43-44, 91-101, Table 2";

#[allow(clippy::too_many_arguments)]
fn ct13(
    name: &str,
    frac: [f64; 6],
    ab: [f64; 14],
    gamma: f64,
    rho_g_cm3: f64,
    beta_shape: f64,
    t10: [f64; 2],
    abr: [f64; 3],
    bond: Option<f64>,
    notes: &str,
) -> Material {
    Material {
        name: name.to_string(),
        source: CT13.to_string(),
        e_inf_j_kg: frac[0],
        d0_m: frac[1] * 1e-3,
        phi: frac[2],
        sigma_inf: frac[3],
        d0_sigma_m: frac[4] * 1e-3,
        theta: frac[5],
        e_max_j_kg: None,
        t_family: TFamilyBetaParams {
            n: vec![1.2, 1.5, 2.0, 4.0, 25.0, 50.0, 75.0],
            a: (0..7).map(|k| ab[2 * k]).collect(),
            b: (0..7).map(|k| ab[2 * k + 1]).collect(),
        },
        gamma_damage: gamma,
        density_kg_m3: rho_g_cm3 * 1000.0,
        beta_shape,
        t10_a_pct: t10[0],
        t10_b_prime: t10[1],
        ta_pct: abr[0],
        jk_ta: None,
        kappa: None,
        kappa_source: String::new(),
        abrasion_d_a_m: abr[1] * 1e-3,
        abrasion_k: abr[2],
        jk_a_b: None,
        king_alpha: None,
        bond_wi_kwh_t: bond,
        notes: notes.to_string(),
    }
}

/// The six built-in materials of `[CT13]` Table 2, with the JK `t_a` of its text and the
/// surface-breakage fraction of [`ct13_kappa`].
pub fn builtin_materials() -> Vec<Material> {
    let mut all = ct13_table();
    for m in &mut all {
        m.jk_ta = CT13_JK_TA.iter().find(|(n, _)| *n == m.name).map(|x| x.1);
        if let Some((k, source)) = ct13_kappa(&m.name, m.ta_pct) {
            m.kappa = Some(k);
            m.kappa_source = source;
        }
    }
    all
}

fn ct13_table() -> Vec<Material> {
    vec![
        ct13(
            "copper_ore",
            [60.0, 400.0, 0.45, 0.40, 1.0, 0.0],
            [0.51, 11.95, 1.07, 13.87, 1.01, 8.09, 1.08, 3.03, 1.01, 0.53, 1.03, 0.36, 1.03, 0.30],
            5.0,
            2.93,
            0.62,
            [67.7, 0.029],
            [6.7, 0.25, 0.3],
            Some(22.1),
            "text of [CT13]: JK A*b = 32, JK t_a = 0.45, Bond ball-mill work index 22.1 kWh/t",
        ),
        ct13(
            "granulite",
            [130.7, 1.1, 1.99, 0.90, 0.173, 1.65],
            [0.43, 10.26, 0.92, 10.74, 1.31, 9.15, 1.18, 2.97, 0.93, 0.49, 0.92, 0.39, 0.90, 0.31],
            5.4,
            2.79,
            0.64,
            [47.5, 0.027],
            [6.7, 0.25, 0.3],
            None,
            "",
        ),
        ct13(
            "limestone_1",
            [7.0, 100.0, 0.80, 0.39, 10.47, 0.08],
            [0.19, 7.78, 0.56, 7.51, 0.78, 5.55, 1.12, 3.01, 1.17, 0.54, 1.43, 0.40, 1.92, 0.42],
            5.4,
            2.71,
            0.60,
            [53.3, 0.033],
            [1.6, 0.21, 0.3],
            Some(6.2),
            "text of [CT13]: JK A*b printed as 632 (implausibly high; perhaps 63.2), JK t_a = 3.1, Bond ball-mill work index 6.2 kWh/t",
        ),
        ct13(
            "limestone_2",
            [150.0, 0.79, 1.30, 0.30, 1.0, 0.0],
            [0.08, 8.76, 0.56, 7.48, 1.31, 7.57, 1.21, 3.03, 0.98, 0.50, 0.98, 0.31, 0.95, 0.22],
            5.0,
            2.98,
            0.62,
            [63.4, 0.033],
            [5.0, 0.21, 0.3],
            None,
            "",
        ),
        ct13(
            "iron_ore_1",
            [44.9, 4.3, 1.28, 0.46, 1.0, 0.0],
            [0.98, 5.99, 1.01, 5.01, 1.36, 3.80, 1.22, 2.17, 0.95, 0.67, 0.89, 0.48, 0.92, 0.41],
            3.0,
            4.35,
            0.62,
            [60.4, 0.051],
            [1.6, 0.21, 0.3],
            None,
            "published t-family is not monotone below t10 = 1.8 %: repaired before use (M-4)",
        ),
        ct13(
            "iron_ore_2",
            [16.8, 20.1, 0.84, 0.40, 1.0, 0.0],
            [1.78, 22.03, 2.45, 20.67, 1.53, 8.26, 1.50, 3.64, 0.82, 0.42, 0.76, 0.24, 0.70, 0.16],
            5.0,
            2.8,
            0.62,
            [44.2, 0.029],
            [0.2, 0.30, 0.3],
            None,
            "published t-family is not monotone below t10 = 3.7 %: repaired before use (M-4)",
        ),
    ]
}

/// The JK tumbling-test `t_a` the text of `[CT13]` quotes (copper ore 0.45, limestone #1 3.1).
pub const CT13_JK_TA: [(&str, f64); 2] = [("copper_ore", 0.45), ("limestone_1", 3.1)];

/// Stressing events per rock `N_T` in the simulated JK tumbling test of each built-in material
/// (MODELS.md M-40a), at the mill spectrum's 0.1 mJ cut-off: the mean over the rocks of the
/// collision events each takes part in over the test's 10 minutes, from
/// `comminute abrasion simulate --material NAME --window-s 600` (the whole test simulated:
/// 305 x 305 mm steel drum, four 6 x 6 mm bars, 53.6 rpm, 3 kg of 45.7 mm spheres of the
/// material's density; rocks of 50 GPa, nu 0.25, restitution 0.5, friction 0.5, EDEM rolling
/// friction 0.1), measured 2026-12-22 on an AMD EPYC host. The standard errors of the batch
/// means are 90-140 events; `comminute-dem`'s `tests/abrasion.rs` checks these against a
/// shorter run of today's DEM.
pub const CT13_TUMBLING_N_T: [(&str, f64); 6] = [
    ("copper_ore", 32651.0),
    ("granulite", 33676.0),
    ("limestone_1", 34513.0),
    ("limestone_2", 32585.0),
    ("iron_ore_1", 26805.0),
    ("iron_ore_2", 33527.0),
];

/// `kappa = -ln(1 - t_a / 10) / N_T` (M-40a).
pub fn kappa_from_tumbling(ta: f64, n_t: f64) -> f64 {
    -(1.0 - ta / 10.0).ln() / n_t
}

/// The surface-breakage fraction per stressing event of a built-in material, with where it
/// comes from: `kappa = -ln(1 - t_a / 10) / N_T` with [`CT13_TUMBLING_N_T`] and, for copper ore
/// and limestone #1, the JK `t_a` of the paper's text ([`CT13_JK_TA`]). The other four have no
/// JK `t_a` in the paper: their Table 2 "ta (%)" column is taken as one, an assumption (it ranks
/// the materials against their A*b and work index and repeats values, and for the two materials
/// with a JK value it differs from it by 0.5 and 15 times), stated in the source.
pub fn ct13_kappa(name: &str, table_ta_pct: f64) -> Option<(f64, String)> {
    let n_t = CT13_TUMBLING_N_T.iter().find(|(n, _)| *n == name)?.1;
    let (ta, which) = match CT13_JK_TA.iter().find(|(n, _)| *n == name) {
        Some((_, ta)) => (*ta, "JK t_a of the text of [CT13]"),
        None => {
            (table_ta_pct, "assumed: the 'ta (%)' column of [CT13] Table 2 read as a JK t_a (no JK value published)")
        }
    };
    Some((
        kappa_from_tumbling(ta, n_t),
        format!(
            "M-40a: -ln(1 - t_a/10) / N_T with t_a = {ta} ({which}) and N_T = {n_t:.0} stressing events per rock in a DEM of the JK tumbling test (0.1 mJ cut-off)"
        ),
    ))
}

/// Looks a built-in material up by name (case-insensitive; `-`, ` ` and `#` are read as `_`,
/// so `"Iron ore #1"` finds `iron_ore_1`).
pub fn builtin_material(name: &str) -> Result<Material, CoreError> {
    let key: String = name
        .trim()
        .to_ascii_lowercase()
        .chars()
        .filter(|&c| c != '#')
        .map(|c| if c == '-' || c == ' ' { '_' } else { c })
        .collect();
    let key = key.replace("__", "_");
    builtin_materials().into_iter().find(|m| m.name == key).ok_or_else(|| {
        let names: Vec<String> = builtin_materials().into_iter().map(|m| m.name).collect();
        CoreError::NotFound(format!("no material named '{name}'; built-in materials: {}", names.join(", ")))
    })
}

impl Material {
    /// Checks every parameter for physical admissibility; returns the first problem found.
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("e_inf_j_kg", self.e_inf_j_kg)?;
        positive("d0", self.d0_m)?;
        crate::error::finite("phi", self.phi)?;
        positive("sigma_inf", self.sigma_inf)?;
        positive("d0_sigma", self.d0_sigma_m)?;
        crate::error::in_range("theta", self.theta, 0.0, f64::MAX)?;
        if let Some(e) = self.e_max_j_kg {
            positive("e_max_j_kg", e)?;
        }
        let tf = &self.t_family;
        if tf.a.len() != tf.n.len() || tf.b.len() != tf.n.len() {
            return Err(CoreError::LengthMismatch {
                what: "t-family a and b (one per n)".into(),
                expected: tf.n.len(),
                got: tf.a.len().min(tf.b.len()),
            });
        }
        for (k, &n) in tf.n.iter().enumerate() {
            crate::error::in_range(&format!("t-family n[{k}]"), n, 1.0 + 1e-9, f64::MAX)?;
            if n == 10.0 {
                return Err(CoreError::InsufficientData(
                    "t-family: n = 10 is t10 itself and takes no parameters".into(),
                ));
            }
            if k > 0 && n <= tf.n[k - 1] {
                return Err(CoreError::InsufficientData("t-family: n values must be strictly increasing".into()));
            }
            positive(&format!("t-family a at n = {n}"), tf.a[k])?;
            positive(&format!("t-family b at n = {n}"), tf.b[k])?;
        }
        positive("gamma_damage", self.gamma_damage)?;
        positive("density_kg_m3", self.density_kg_m3)?;
        positive("beta_shape", self.beta_shape)?;
        crate::error::in_range("t10_a_pct", self.t10_a_pct, f64::MIN_POSITIVE, 100.0)?;
        positive("t10_b_prime", self.t10_b_prime)?;
        crate::error::in_range("ta_pct", self.ta_pct, 0.0, 100.0)?;
        if let Some(ta) = self.jk_ta {
            crate::error::in_range("jk_ta", ta, 0.0, 10.0 - 1e-9)?;
        }
        if let Some(k) = self.kappa {
            crate::error::in_range("kappa", k, 0.0, 1.0 - 1e-12)?;
        }
        positive("abrasion_d_a", self.abrasion_d_a_m)?;
        positive("abrasion_k", self.abrasion_k)?;
        if let Some((a, b)) = self.jk_a_b {
            crate::error::in_range("jk A", a, f64::MIN_POSITIVE, 100.0)?;
            positive("jk b", b)?;
        }
        if let Some(alpha) = self.king_alpha {
            positive("king_alpha", alpha)?;
        }
        if let Some(wi) = self.bond_wi_kwh_t {
            positive("bond_wi_kwh_t", wi)?;
        }
        Ok(())
    }

    /// Surface-breakage fraction per stressing event `kappa` (M-40a), when the material has one.
    pub fn kappa(&self) -> Option<f64> {
        self.kappa
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_valid_materials() {
        let all = builtin_materials();
        assert_eq!(all.len(), 6);
        for m in &all {
            m.validate().unwrap();
        }
        let cu = builtin_material("Copper ore").unwrap();
        assert_eq!(cu.e_inf_j_kg, 60.0);
        assert_eq!(cu.d0_m, 0.4);
        assert_eq!(cu.t_family.b[0], 11.95);
        assert_eq!(cu.density_kg_m3, 2930.0);
        assert_eq!(builtin_material("Iron ore #2").unwrap().t_family.a[6], 0.70);
        assert!(builtin_material("unobtainium").is_err());
    }

    #[test]
    fn kappa_from_the_tumbling_test() {
        // Copper ore: t_a = 0.45 (the text), 4.5 % lost over N_T events.
        let cu = builtin_material("copper_ore").unwrap();
        assert_eq!(cu.jk_ta, Some(0.45));
        let n_t = CT13_TUMBLING_N_T[0].1;
        let k = cu.kappa().unwrap();
        assert!(((1.0 - k).powf(n_t) - 0.955).abs() < 1e-6, "{k}");
        assert!((1e-7..1e-5).contains(&k), "{k}");
        assert!(cu.kappa_source.contains("t_a = 0.45") && cu.kappa_source.contains("JK t_a of the text"));
        // Limestone #1: t_a = 3.1 from the text, not Table 2's 1.6.
        let ls = builtin_material("limestone_1").unwrap();
        assert!((ls.kappa().unwrap() - kappa_from_tumbling(3.1, CT13_TUMBLING_N_T[2].1)).abs() < 1e-18);
        // The others: Table 2's column, said to be an assumption.
        let gr = builtin_material("granulite").unwrap();
        assert_eq!(gr.jk_ta, None);
        assert!((gr.kappa().unwrap() - kappa_from_tumbling(6.7, CT13_TUMBLING_N_T[1].1)).abs() < 1e-18);
        assert!(gr.kappa_source.contains("assumed"));
        for m in builtin_materials() {
            let k = m.kappa().unwrap();
            assert!(k > 0.0 && k < 1e-4, "{}: {k}", m.name);
        }
    }
}
