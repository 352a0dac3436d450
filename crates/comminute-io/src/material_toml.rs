//! User materials from TOML, in the field's units (converted to SI on reading).
//!
//! ```toml
//! version = 1
//!
//! [[material]]
//! name = "my_ore"
//! source = "drop-weight and fracture tests, lab report 2026-11"
//! e_inf_j_kg = 60.0        # M-10
//! d0_mm = 400.0
//! phi = 0.45
//! sigma_inf = 0.40         # M-12
//! d0_sigma_mm = 1.0
//! theta = 0.0              # 0 = no size effect on sigma
//! # e_max_j_kg = 900.0     # M-9 upper truncation (optional)
//! gamma = 5.0              # M-14 damage
//! density_g_cm3 = 2.93
//! beta_shape = 0.62        # M-11
//! A_pct = 67.7             # M-2
//! b_prime = 0.029
//! jk_ta = 0.45             # JK tumbling test t_a (optional)
//! kappa = 1.2e-5           # M-40a surface breakage per stressing event (optional: see
//! kappa_source = "comminute abrasion simulate --material my_ore"   # `comminute abrasion`)
//! # ta_pct = 6.7           # the `t_a (%)` column of [CT13] Table 2 (optional, not used)
//! dA_mm = 0.25             # M-8
//! k = 0.3
//! # bond_wi_kwh_t = 22.1   # optional
//! # king_alpha = 0.9       # optional, M-3
//! # jk = { A_pct = 60.0, b_t_per_kwh = 0.8 }   # optional, M-1
//!
//! [material.t_family]      # M-4
//! n = [1.2, 1.5, 2, 4, 25, 50, 75]
//! a = [0.51, 1.07, 1.01, 1.08, 1.01, 1.03, 1.03]
//! b = [11.95, 13.87, 8.09, 3.03, 0.53, 0.36, 0.30]
//! ```
//!
//! Unknown keys are errors (a misspelt key must not silently fall back to a default).

use std::path::Path;

use comminute_core::CoreError;
use comminute_core::Material;
use comminute_core::material::TFamilyBetaParams;
use serde::Deserialize;

use crate::error::IoError;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialFile {
    version: u32,
    #[serde(default)]
    material: Vec<MaterialToml>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct JkToml {
    A_pct: f64,
    b_t_per_kwh: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TFamilyToml {
    n: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct MaterialToml {
    name: String,
    #[serde(default)]
    source: String,
    e_inf_j_kg: f64,
    d0_mm: f64,
    phi: f64,
    sigma_inf: f64,
    d0_sigma_mm: f64,
    theta: f64,
    e_max_j_kg: Option<f64>,
    gamma: f64,
    density_g_cm3: f64,
    beta_shape: f64,
    A_pct: f64,
    b_prime: f64,
    #[serde(default)]
    ta_pct: f64,
    jk_ta: Option<f64>,
    kappa: Option<f64>,
    #[serde(default)]
    kappa_source: String,
    dA_mm: f64,
    k: f64,
    bond_wi_kwh_t: Option<f64>,
    king_alpha: Option<f64>,
    jk: Option<JkToml>,
    #[serde(default)]
    notes: String,
    t_family: TFamilyToml,
}

impl From<MaterialToml> for Material {
    fn from(m: MaterialToml) -> Self {
        Material {
            name: m.name,
            source: m.source,
            e_inf_j_kg: m.e_inf_j_kg,
            d0_m: m.d0_mm * 1e-3,
            phi: m.phi,
            sigma_inf: m.sigma_inf,
            d0_sigma_m: m.d0_sigma_mm * 1e-3,
            theta: m.theta,
            e_max_j_kg: m.e_max_j_kg,
            t_family: TFamilyBetaParams { n: m.t_family.n, a: m.t_family.a, b: m.t_family.b },
            gamma_damage: m.gamma,
            density_kg_m3: m.density_g_cm3 * 1000.0,
            beta_shape: m.beta_shape,
            t10_a_pct: m.A_pct,
            t10_b_prime: m.b_prime,
            ta_pct: m.ta_pct,
            jk_ta: m.jk_ta,
            kappa: m.kappa,
            kappa_source: m.kappa_source,
            abrasion_d_a_m: m.dA_mm * 1e-3,
            abrasion_k: m.k,
            jk_a_b: m.jk.map(|j| (j.A_pct, j.b_t_per_kwh)),
            king_alpha: m.king_alpha,
            bond_wi_kwh_t: m.bond_wi_kwh_t,
            notes: m.notes,
        }
    }
}

/// Parses a material TOML document (see the module doc); `path` is used in messages.
pub fn parse_materials(path: &Path, text: &str) -> Result<Vec<Material>, IoError> {
    let file: MaterialFile = crate::toml_util::parse_toml(path, text)?;
    if file.version != 1 {
        return Err(IoError::Toml {
            path: path.to_path_buf(),
            message: format!("unsupported version {} (this program reads version = 1)", file.version),
        });
    }
    if file.material.is_empty() {
        return Err(IoError::Content { path: path.to_path_buf(), message: "no [[material]] entries".into() });
    }
    let mut out = Vec::with_capacity(file.material.len());
    for (k, m) in file.material.into_iter().enumerate() {
        let name = m.name.clone();
        let mat: Material = m.into();
        mat.validate().map_err(|e| {
            let (key, e) = user_key(e);
            crate::toml_util::key_err(path, &format!("material[{k}].{key}"), format!("(material '{name}') {e}"))
        })?;
        out.push(mat);
    }
    Ok(out)
}

/// The key of the TOML file that a [`Material::validate`] error is about (the library names
/// its SI fields: `d0` is `d0_mm` here, `t10_a_pct` is `A_pct`), with the error restated in that
/// key's units.
fn user_key(e: CoreError) -> (String, CoreError) {
    let what = match &e {
        CoreError::NotFinite { what, .. }
        | CoreError::NotPositive { what, .. }
        | CoreError::OutOfRange { what, .. } => what.clone(),
        _ => return ("t_family".into(), e),
    };
    let (key, factor) = match what.as_str() {
        "d0" => ("d0_mm".to_string(), 1e3),
        "d0_sigma" => ("d0_sigma_mm".into(), 1e3),
        "gamma_damage" => ("gamma".into(), 1.0),
        "density_kg_m3" => ("density_g_cm3".into(), 1e-3),
        "t10_a_pct" => ("A_pct".into(), 1.0),
        "t10_b_prime" => ("b_prime".into(), 1.0),
        "abrasion_d_a" => ("dA_mm".into(), 1e3),
        "abrasion_k" => ("k".into(), 1.0),
        "jk A" => ("jk.A_pct".into(), 1.0),
        "jk b" => ("jk.b_t_per_kwh".into(), 1.0),
        w if w.starts_with("t-family") => ("t_family".into(), 1.0),
        w => (w.to_string(), 1.0),
    };
    if key == "t_family" {
        return (key, e);
    }
    let e = match e {
        CoreError::NotFinite { value, .. } => CoreError::NotFinite { what: key.clone(), value: value * factor },
        CoreError::NotPositive { value, .. } => CoreError::NotPositive { what: key.clone(), value: value * factor },
        CoreError::OutOfRange { value, min, max, .. } => {
            CoreError::OutOfRange { what: key.clone(), value: value * factor, min: min * factor, max: max * factor }
        }
        other => other,
    };
    (key, e)
}

/// Reads the materials of a TOML file.
pub fn read_materials(path: &Path) -> Result<Vec<Material>, IoError> {
    parse_materials(path, &crate::toml_util::read_text(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = r#"
version = 1
[[material]]
name = "my_ore"
e_inf_j_kg = 60.0
d0_mm = 400.0
phi = 0.45
sigma_inf = 0.40
d0_sigma_mm = 1.0
theta = 0.0
gamma = 5.0
density_g_cm3 = 2.93
beta_shape = 0.62
A_pct = 67.7
b_prime = 0.029
ta_pct = 6.7
dA_mm = 0.25
k = 0.3
jk = { A_pct = 60.0, b_t_per_kwh = 0.8 }
[material.t_family]
n = [1.2, 1.5, 2, 4, 25, 50, 75]
a = [0.51, 1.07, 1.01, 1.08, 1.01, 1.03, 1.03]
b = [11.95, 13.87, 8.09, 3.03, 0.53, 0.36, 0.30]
"#;

    #[test]
    fn parses_the_documented_example_to_the_builtin_copper_ore() {
        let m = parse_materials(Path::new("m.toml"), DOC).unwrap();
        let cu = comminute_core::material::builtin_material("copper_ore").unwrap();
        assert_eq!(m[0].t_family, cu.t_family);
        assert_eq!(m[0].d0_m, cu.d0_m);
        assert_eq!(m[0].density_kg_m3, cu.density_kg_m3);
        assert_eq!(m[0].jk_a_b, Some((60.0, 0.8)));
    }

    #[test]
    fn unknown_key_and_bad_value_are_errors() {
        let bad = DOC.replace("beta_shape", "beta_shap");
        let e = parse_materials(Path::new("m.toml"), &bad).unwrap_err().to_string();
        assert!(e.contains("m.toml") && e.contains("beta_shap"), "{e}");
        let bad = DOC.replace("A_pct = 67.7", "A_pct = 167.7");
        let e = parse_materials(Path::new("m.toml"), &bad).unwrap_err().to_string();
        assert!(e.contains("material[0].A_pct") && e.contains("A_pct = 167.7"), "{e}");
        let bad = DOC.replace("version = 1", "version = 2");
        assert!(parse_materials(Path::new("m.toml"), &bad).is_err());
    }
}
