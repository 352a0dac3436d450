//! The configuration of `comminute dwt simulate`: a simulated JK drop-weight test series (every
//! particle size at every specific comminution energy, each repeated) run in the DEM
//! ([`comminute_dem::dwt`]), to which the JK model M-1 is fitted. Units are in the key names and
//! converted to SI on reading; every table rejects unknown keys; every invalid value is reported
//! with its dotted key. [`DEFAULT_DWT_TOML`] is the embedded default.
//!
//! ```toml
//! version = 1
//!
//! [ore]
//! material = "copper_ore"        # its name: built-in, in `material_file`, or in --materials
//! # material_file = "my-ore.toml" # a material TOML file (relative to this file) defining it
//! jk = { A_pct = 60.0, b_t_per_kwh = 1.2 }  # M-1 of the progeny; default: the material's `jk`
//! king_alpha = 0.8               # M-3; default: the material's `king_alpha`
//! young_gpa = 60.0               # default 60 GPa
//! poisson = 0.25                 # default 0.25
//! density_kg_m3 = 2800.0         # default: the material's density
//! restitution = 0.3              # ore-steel, in (0, 1]; default 0.3
//! mu_s = 0.5                     # ore-steel friction; default 0.5
//! criterion = "fracture_energy"  # (default) the material's fracture energies M-9 .. M-12, or
//! # criterion = "specific_energy" # a fixed threshold, JK style, with
//! # threshold_j_kg = 100.0
//!
//! [weight]                       # a steel sphere of this mass and diameter (its density follows)
//! mass_kg = 20.0                 # default 20 kg
//! diameter_mm = 100.0            # default 100 mm
//!
//! [steel]                        # weight and anvil; optional
//! young_gpa = 210.0              # default 210 GPa
//! poisson = 0.3                  # default 0.3
//! density_kg_m3 = 7800.0         # default 7800 kg/m3 (the anvil's; the weight's follows from [weight])
//!
//! [test]
//! sizes_mm = [8.0, 12.0]         # particle diameters
//! ecs_kwh_t = [0.25, 1.0, 2.5]   # nominal Ecs; every size at every energy
//! repeats = 4                    # tests per condition (default 1), seeds seed, seed + 1, ...
//! seed = 1                       # default 1
//! cutoff_ratio = 25.0            # progeny finer than size / cutoff_ratio are tallied as fines (default 40)
//! classes_per_octave = 4         # progeny size classes (default 4)
//! placement_tries = 20           # default 20
//! dt_fraction = 0.2              # of the particle's Rayleigh time (default 0.2)
//! t10_at_nominal_energy = true   # (default) t10 of the progeny at the nominal Ecs, or at the received energy
//! ```
//!
//! A material without JK A, b or King's alpha needs `ore.jk` or `ore.king_alpha` here (none of
//! the built-in materials has them). The fit needs at least two distinct energies and three
//! tests in all.

use std::path::{Path, PathBuf};

use comminute_breakage::t10::JkT10;
use comminute_core::Material;
use comminute_dem::breakage::{BreakageCriterion, OreSpec, T10Model};
use comminute_dem::contact::ElasticMaterial;
use comminute_dem::dwt::DropWeightOptions;
use serde::Deserialize;

use crate::error::IoError;
use crate::materials::MaterialLibrary;
use crate::toml_util::{check_version, key_err, parse_toml, read_text};

/// The embedded default of `comminute dwt simulate` (24 tests, a few seconds in release).
pub const DEFAULT_DWT_TOML: &str = r#"# comminute dwt simulate: embedded default.
# A simulated JK drop-weight series of the built-in copper ore: 8 and 12 mm particles at 0.25,
# 1 and 2.5 kWh/t, 4 tests each, under a 20 kg weight; the progeny follow JK A = 60 %,
# b = 1.2 t/kWh (M-1) and King's alpha = 0.8 (M-3), and the fit of M-1 to the 24 tests should
# give them back.
version = 1

[ore]
material = "copper_ore"
jk = { A_pct = 60.0, b_t_per_kwh = 1.2 }
king_alpha = 0.8
young_gpa = 60.0
poisson = 0.25
density_kg_m3 = 2800.0
restitution = 0.3
mu_s = 0.5
criterion = "fracture_energy"

[weight]
mass_kg = 20.0
diameter_mm = 100.0

[steel]
young_gpa = 210.0
poisson = 0.3
density_kg_m3 = 7800.0

[test]
sizes_mm = [8.0, 12.0]
ecs_kwh_t = [0.25, 1.0, 2.5]
repeats = 4
seed = 1
cutoff_ratio = 25.0
classes_per_octave = 4
placement_tries = 20
dt_fraction = 0.2
t10_at_nominal_energy = true
"#;

/// `jk = { A_pct, b_t_per_kwh }`: the JK model M-1.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JkToml {
    /// A (%).
    #[serde(rename = "A_pct")]
    pub a_pct: f64,
    /// b (t/kWh).
    pub b_t_per_kwh: f64,
}

/// The breakage criterion of `[ore] criterion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CriterionToml {
    /// The material's fracture-energy distribution (M-9 .. M-12) with damage (M-14).
    #[default]
    FractureEnergy,
    /// A fixed specific-energy threshold (`threshold_j_kg`).
    SpecificEnergy,
}

/// `[ore]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OreToml {
    /// Material name: built-in, defined in `material_file`, or in the user materials.
    pub material: String,
    /// A material TOML file defining `material` (relative to the config file).
    pub material_file: Option<PathBuf>,
    /// JK A, b of the progeny (default: the material's).
    pub jk: Option<JkToml>,
    /// King's alpha (default: the material's).
    pub king_alpha: Option<f64>,
    /// Young's modulus (GPa), default 60.
    pub young_gpa: Option<f64>,
    /// Poisson ratio, default 0.25.
    pub poisson: Option<f64>,
    /// Density (kg/m3), default the material's.
    pub density_kg_m3: Option<f64>,
    /// Restitution ore-steel, default 0.3.
    pub restitution: Option<f64>,
    /// Friction ore-steel, default 0.5.
    pub mu_s: Option<f64>,
    /// Breakage criterion.
    #[serde(default)]
    pub criterion: CriterionToml,
    /// Threshold (J/kg) of `criterion = "specific_energy"`.
    pub threshold_j_kg: Option<f64>,
}

/// `[weight]`.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightToml {
    /// Mass (kg), default 20.
    pub mass_kg: Option<f64>,
    /// Diameter (mm), default 100.
    pub diameter_mm: Option<f64>,
}

/// `[steel]`.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteelToml {
    /// Young's modulus (GPa), default 210.
    pub young_gpa: Option<f64>,
    /// Poisson ratio, default 0.3.
    pub poisson: Option<f64>,
    /// Density (kg/m3), default 7800.
    pub density_kg_m3: Option<f64>,
}

/// `[test]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestToml {
    /// Particle diameters (mm).
    pub sizes_mm: Vec<f64>,
    /// Nominal specific comminution energies (kWh/t).
    pub ecs_kwh_t: Vec<f64>,
    /// Tests per condition, default 1.
    pub repeats: Option<usize>,
    /// Seed of the first test, default 1.
    pub seed: Option<u64>,
    /// Parent size over the progeny cut-off size, default 40.
    pub cutoff_ratio: Option<f64>,
    /// Progeny size classes per octave, default 4.
    pub classes_per_octave: Option<usize>,
    /// Placement tries per progeny, default 20.
    pub placement_tries: Option<usize>,
    /// Fraction of the Rayleigh time for the time step, default 0.2.
    pub dt_fraction: Option<f64>,
    /// t10 at the nominal Ecs (default) or at the energy received.
    pub t10_at_nominal_energy: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DwtToml {
    version: u32,
    ore: OreToml,
    #[serde(default)]
    weight: WeightToml,
    #[serde(default)]
    steel: SteelToml,
    test: TestToml,
}

/// A validated drop-weight series configuration (SI inside, except where a name says).
#[derive(Debug, Clone)]
pub struct DwtConfig {
    /// The file (or `<default>`).
    pub path: PathBuf,
    /// Everything the tests share.
    pub options: DropWeightOptions,
    /// The JK A, b given to the progeny (M-1): what the fit should return.
    pub jk: JkT10,
    /// Particle diameters (m), in the file's order.
    pub sizes_m: Vec<f64>,
    /// Nominal energies (kWh/t), in the file's order.
    pub ecs_kwh_t: Vec<f64>,
    /// The conditions `(size m, Ecs kWh/t)`: every size at every energy, size by size.
    pub conditions: Vec<(f64, f64)>,
    /// Tests per condition.
    pub repeats: usize,
    /// Seed of the first test.
    pub seed: u64,
    /// The configuration text.
    pub text: String,
}

impl DwtConfig {
    /// Number of tests of the series.
    pub fn n_tests(&self) -> usize {
        self.conditions.len() * self.repeats
    }
}

/// Reads and validates a drop-weight series configuration; its material is looked up in
/// `materials` (the configuration's own `material_file` searched first).
pub fn read_dwt_config(path: &Path, materials: &MaterialLibrary) -> Result<DwtConfig, IoError> {
    parse_dwt_config(path, &read_text(path)?, materials)
}

pub(crate) fn positive(path: &Path, key: &str, v: f64) -> Result<f64, IoError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(key_err(path, key, format!("must be a positive number, got {v}")))
    }
}

pub(crate) fn poisson(path: &Path, key: &str, v: f64) -> Result<f64, IoError> {
    if v.is_finite() && v > -1.0 && v < 0.5 {
        Ok(v)
    } else {
        Err(key_err(path, key, format!("must lie in (-1, 0.5), got {v}")))
    }
}

/// The material `name` of the table `table`: looked up in `materials` with the configuration's
/// own `material_file` (relative to the config `path`), when given, searched first.
pub(crate) fn find_material(
    path: &Path,
    table: &str,
    name: &str,
    material_file: Option<&Path>,
    materials: &MaterialLibrary,
) -> Result<Material, IoError> {
    let with_file;
    let lib = match material_file {
        Some(f) => {
            with_file = materials.with_file(&crate::toml_util::relative_to(path, f))?;
            &with_file
        }
        None => materials,
    };
    lib.get(name).map_err(|e| key_err(path, &format!("{table}.material"), e.to_string()))
}

/// JK A, b (M-1) of `[ore] jk`, or the material's.
pub(crate) fn jk_model(path: &Path, table: &str, jk: Option<JkToml>, material: &Material) -> Result<JkT10, IoError> {
    let (a_pct, b) = match (jk, material.jk_a_b) {
        (Some(j), _) => (j.a_pct, j.b_t_per_kwh),
        (None, Some(ab)) => ab,
        (None, None) => {
            return Err(key_err(
                path,
                &format!("{table}.jk"),
                format!(
                    "material '{}' has no JK A, b: add {table}.jk = {{ A_pct = ..., b_t_per_kwh = ... }}",
                    material.name
                ),
            ));
        }
    };
    if !(a_pct.is_finite() && a_pct > 0.0 && a_pct <= 100.0) {
        return Err(key_err(path, &format!("{table}.jk.A_pct"), format!("must lie in (0, 100], got {a_pct}")));
    }
    positive(path, &format!("{table}.jk.b_t_per_kwh"), b)?;
    Ok(JkT10 { a_pct, b_t_per_kwh: b })
}

/// King's alpha (M-3) of `[ore] king_alpha`, or the material's.
pub(crate) fn king_alpha(path: &Path, table: &str, alpha: Option<f64>, material: &Material) -> Result<f64, IoError> {
    let alpha = match (alpha, material.king_alpha) {
        (Some(a), _) | (None, Some(a)) => a,
        (None, None) => {
            return Err(key_err(
                path,
                &format!("{table}.king_alpha"),
                format!("material '{}' has no King's alpha (M-3): add {table}.king_alpha = ...", material.name),
            ));
        }
    };
    positive(path, &format!("{table}.king_alpha"), alpha)
}

/// The breakage criterion of `[ore] criterion` and `threshold_j_kg`.
pub(crate) fn criterion(
    path: &Path,
    table: &str,
    c: CriterionToml,
    threshold: Option<f64>,
) -> Result<BreakageCriterion, IoError> {
    match (c, threshold) {
        (CriterionToml::FractureEnergy, None) => Ok(BreakageCriterion::FractureEnergy),
        (CriterionToml::FractureEnergy, Some(_)) => {
            Err(key_err(path, &format!("{table}.threshold_j_kg"), "is read only with criterion = \"specific_energy\""))
        }
        (CriterionToml::SpecificEnergy, Some(t)) => Ok(BreakageCriterion::SpecificEnergy {
            threshold_j_kg: positive(path, &format!("{table}.threshold_j_kg"), t)?,
        }),
        (CriterionToml::SpecificEnergy, None) => Err(key_err(
            path,
            &format!("{table}.threshold_j_kg"),
            "criterion = \"specific_energy\" needs a threshold (J/kg)",
        )),
    }
}

/// Parses and validates a drop-weight series configuration; `path` names the file in errors
/// and is the base of a relative `material_file`, whose materials are searched before those of
/// `materials`.
pub fn parse_dwt_config(path: &Path, text: &str, materials: &MaterialLibrary) -> Result<DwtConfig, IoError> {
    let raw: DwtToml = parse_toml(path, text)?;
    check_version(path, raw.version)?;
    let o = &raw.ore;
    let mut material = find_material(path, "ore", &o.material, o.material_file.as_deref(), materials)?;
    let jk = jk_model(path, "ore", o.jk, &material)?;
    let alpha = king_alpha(path, "ore", o.king_alpha, &material)?;
    let young = positive(path, "ore.young_gpa", o.young_gpa.unwrap_or(60.0))?;
    let nu = poisson(path, "ore.poisson", o.poisson.unwrap_or(0.25))?;
    let rho = positive(path, "ore.density_kg_m3", o.density_kg_m3.unwrap_or(material.density_kg_m3))?;
    material.density_kg_m3 = rho;
    let restitution = o.restitution.unwrap_or(0.3);
    if !(restitution.is_finite() && restitution > 0.0 && restitution <= 1.0) {
        return Err(key_err(path, "ore.restitution", format!("must lie in (0, 1], got {restitution}")));
    }
    let mu_s = o.mu_s.unwrap_or(0.5);
    if !(mu_s.is_finite() && mu_s >= 0.0) {
        return Err(key_err(path, "ore.mu_s", format!("must be >= 0, got {mu_s}")));
    }
    let criterion = criterion(path, "ore", o.criterion, o.threshold_j_kg)?;
    let w = raw.weight;
    let weight_mass_kg = positive(path, "weight.mass_kg", w.mass_kg.unwrap_or(20.0))?;
    let weight_diameter_m = 1e-3 * positive(path, "weight.diameter_mm", w.diameter_mm.unwrap_or(100.0))?;
    let s = raw.steel;
    let steel = ElasticMaterial {
        young_pa: 1e9 * positive(path, "steel.young_gpa", s.young_gpa.unwrap_or(210.0))?,
        poisson: poisson(path, "steel.poisson", s.poisson.unwrap_or(0.3))?,
        density_kg_m3: positive(path, "steel.density_kg_m3", s.density_kg_m3.unwrap_or(7800.0))?,
    };
    let t = &raw.test;
    if t.sizes_mm.is_empty() {
        return Err(key_err(path, "test.sizes_mm", "give at least one particle size"));
    }
    if t.ecs_kwh_t.is_empty() {
        return Err(key_err(path, "test.ecs_kwh_t", "give at least one energy"));
    }
    let sizes_m = t
        .sizes_mm
        .iter()
        .enumerate()
        .map(|(k, &d)| positive(path, &format!("test.sizes_mm[{k}]"), d).map(|d| d * 1e-3))
        .collect::<Result<Vec<_>, _>>()?;
    let ecs = t
        .ecs_kwh_t
        .iter()
        .enumerate()
        .map(|(k, &e)| positive(path, &format!("test.ecs_kwh_t[{k}]"), e))
        .collect::<Result<Vec<_>, _>>()?;
    let repeats = t.repeats.unwrap_or(1);
    if repeats == 0 {
        return Err(key_err(path, "test.repeats", "must be at least 1"));
    }
    crate::toml_util::bounded_count(path, "test.repeats", repeats, comminute_core::limits::MAX_REPEATS)?;
    let mut distinct = ecs.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    if distinct.len() < 2 {
        return Err(key_err(path, "test.ecs_kwh_t", "the fit of A and b needs at least two distinct energies"));
    }
    if sizes_m.len() * ecs.len() * repeats < 3 {
        return Err(key_err(path, "test.repeats", "the fit of A and b needs at least three tests in all"));
    }
    let cutoff_ratio = t.cutoff_ratio.unwrap_or(40.0);
    if !(cutoff_ratio.is_finite() && cutoff_ratio > 1.0) {
        return Err(key_err(path, "test.cutoff_ratio", format!("must exceed 1, got {cutoff_ratio}")));
    }
    let classes_per_octave = t.classes_per_octave.unwrap_or(4);
    if classes_per_octave == 0 {
        return Err(key_err(path, "test.classes_per_octave", "must be at least 1"));
    }
    crate::toml_util::bounded_count(
        path,
        "test.classes_per_octave",
        classes_per_octave,
        comminute_core::limits::MAX_CLASSES_PER_OCTAVE,
    )?;
    let placement_tries = crate::toml_util::bounded_count(
        path,
        "test.placement_tries",
        t.placement_tries.unwrap_or(20),
        comminute_core::limits::MAX_PLACEMENT_TRIES,
    )?;
    let dt_fraction = t.dt_fraction.unwrap_or(0.2);
    if !(dt_fraction.is_finite() && dt_fraction > 0.0 && dt_fraction <= 1.0) {
        return Err(key_err(path, "test.dt_fraction", format!("must lie in (0, 1], got {dt_fraction}")));
    }
    let conditions: Vec<(f64, f64)> = sizes_m.iter().flat_map(|&d| ecs.iter().map(move |&e| (d, e))).collect();
    let options = DropWeightOptions {
        ore: OreSpec { material, t10: T10Model::Jk(jk), alpha, criterion },
        ore_elastic: ElasticMaterial { young_pa: young * 1e9, poisson: nu, density_kg_m3: rho },
        steel,
        restitution,
        mu_s,
        weight_mass_kg,
        weight_diameter_m,
        cutoff_ratio,
        classes_per_octave,
        placement_tries,
        dt_fraction,
        t10_at_nominal_energy: t.t10_at_nominal_energy.unwrap_or(true),
    };
    Ok(DwtConfig {
        path: path.to_path_buf(),
        options,
        jk,
        sizes_m,
        ecs_kwh_t: ecs,
        conditions,
        repeats,
        seed: t.seed.unwrap_or(1),
        text: text.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<DwtConfig, IoError> {
        parse_dwt_config(Path::new("c.toml"), text, &MaterialLibrary::builtin())
    }

    #[test]
    fn default_config_parses() {
        let c = parse(DEFAULT_DWT_TOML).unwrap();
        assert_eq!(c.conditions.len(), 6);
        assert_eq!(c.conditions[0], (0.008, 0.25));
        assert_eq!(c.conditions[5], (0.012, 2.5));
        assert_eq!(c.n_tests(), 24);
        assert_eq!(c.jk, JkT10 { a_pct: 60.0, b_t_per_kwh: 1.2 });
        let o = &c.options;
        assert_eq!(o.ore.alpha, 0.8);
        assert_eq!(o.ore.material.name, "copper_ore");
        assert_eq!(o.ore.material.density_kg_m3, 2800.0);
        assert_eq!(o.ore_elastic, ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 });
        assert_eq!(o.steel, ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 });
        assert_eq!((o.weight_mass_kg, o.weight_diameter_m, o.cutoff_ratio), (20.0, 0.1, 25.0));
        assert_eq!(o.ore.criterion, BreakageCriterion::FractureEnergy);
        assert!(o.t10_at_nominal_energy);
    }

    #[test]
    fn omitted_keys_take_the_documented_defaults() {
        let text = "version = 1\n[ore]\nmaterial = \"copper_ore\"\njk = { A_pct = 55, b_t_per_kwh = 0.9 }\n\
                    king_alpha = 1.0\ncriterion = \"specific_energy\"\nthreshold_j_kg = 150\n\
                    [test]\nsizes_mm = [10]\necs_kwh_t = [0.5, 1, 2]\n";
        let c = parse(text).unwrap();
        let o = &c.options;
        let cu = comminute_core::material::builtin_material("copper_ore").unwrap();
        assert_eq!(o.ore_elastic, ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: cu.density_kg_m3 });
        assert_eq!(o.steel, ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 });
        assert_eq!((o.restitution, o.mu_s, o.weight_mass_kg, o.weight_diameter_m), (0.3, 0.5, 20.0, 0.1));
        assert_eq!((o.cutoff_ratio, o.classes_per_octave, o.placement_tries, o.dt_fraction), (40.0, 4, 20, 0.2));
        assert_eq!((c.repeats, c.seed), (1, 1));
        assert_eq!(o.ore.criterion, BreakageCriterion::SpecificEnergy { threshold_j_kg: 150.0 });
    }

    #[test]
    fn jk_and_alpha_come_from_a_material_file() {
        let dir = tempfile::tempdir().unwrap();
        let ore =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/my-ore.toml")).unwrap();
        std::fs::write(dir.path().join("ore.toml"), ore).unwrap();
        let text = "version = 1\n[ore]\nmaterial = \"my_ore\"\nmaterial_file = \"ore.toml\"\n\
                    [test]\nsizes_mm = [10]\necs_kwh_t = [0.5, 2]\nrepeats = 2\n";
        let c = parse_dwt_config(&dir.path().join("c.toml"), text, &MaterialLibrary::builtin()).unwrap();
        assert_eq!(c.jk, JkT10 { a_pct: 58.0, b_t_per_kwh: 0.9 });
        assert_eq!(c.options.ore.alpha, 0.9);
        assert_eq!(c.options.ore_elastic.density_kg_m3, 2750.0);
        let e = parse_dwt_config(
            &dir.path().join("c.toml"),
            &text.replace("\"my_ore\"", "\"gold\""),
            &MaterialLibrary::builtin(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("ore.material") && e.contains("gold") && e.contains("my_ore"), "{e}");
    }

    #[test]
    fn errors_name_the_key() {
        let d = DEFAULT_DWT_TOML;
        let cases = [
            (d.replace("mu_s = 0.5", "mu_s = 0.5\nmu_r = 0.1"), "mu_r"),
            (d.replace("sizes_mm = [8.0, 12.0]", "sizes_mm = [8.0, -12.0]"), "test.sizes_mm[1]"),
            (d.replace("king_alpha = 0.8\n", ""), "ore.king_alpha"),
            (d.replace("jk = { A_pct = 60.0, b_t_per_kwh = 1.2 }\n", ""), "ore.jk"),
            (d.replace("A_pct = 60.0", "A_pct = 160.0"), "ore.jk.A_pct"),
            (d.replace("restitution = 0.3", "restitution = 1.3"), "ore.restitution"),
            (d.replace("ecs_kwh_t = [0.25, 1.0, 2.5]", "ecs_kwh_t = [0.25, 0.0, 2.5]"), "test.ecs_kwh_t[1]"),
            (d.replace("ecs_kwh_t = [0.25, 1.0, 2.5]", "ecs_kwh_t = [1.0, 1.0]"), "test.ecs_kwh_t"),
            (d.replace("sizes_mm = [8.0, 12.0]", "sizes_mm = []"), "test.sizes_mm"),
            (d.replace("repeats = 4", "repeats = 0"), "test.repeats"),
            (d.replace("mass_kg = 20.0", "mass_kg = -20.0"), "weight.mass_kg"),
            (d.replace("cutoff_ratio = 25.0", "cutoff_ratio = 1.0"), "test.cutoff_ratio"),
            (d.replace("material = \"copper_ore\"", "material = \"unobtainium\""), "ore.material"),
            (d.replace("criterion = \"fracture_energy\"", "criterion = \"specific_energy\""), "ore.threshold_j_kg"),
            (d.replace("version = 1", "version = 2"), "version"),
        ];
        for (text, key) in cases {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("c.toml"), "{key}: {e}");
        }
        let e = parse(&d.replace("king_alpha = 0.8\n", "")).unwrap_err().to_string();
        assert!(e.contains("add ore.king_alpha"), "{e}");
    }
}
