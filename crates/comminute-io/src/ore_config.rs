//! The `[ore]` section of a `dem run` mill configuration: an ore charge that breaks in the DEM
//! ([`comminute_dem::ore_mill`]), batch-ground for a chosen time. Units in the key names,
//! converted to SI on reading; unknown keys are errors; every invalid value is reported with
//! its dotted key.
//!
//! ```toml
//! [ore]
//! material = "copper_ore"        # fracture energies M-9 .. M-12, damage M-14: built-in, in
//! # material_file = "ore.toml"    # `material_file` (relative to this file), or in --materials
//! t10 = "tavares"                # (default) M-2 with the material's A, b'; or "jk" (M-1) with
//! # jk = { A_pct = 60.0, b_t_per_kwh = 1.2 }   # default: the material's `jk`
//! king_alpha = 0.8               # M-3; default: the material's `king_alpha`
//! fracture_energy_scale = 1.0    # multiplies the material's E_inf (M-10); < 1 a weaker ore
//! # young_gpa = ...               # default: 60/210 of the balls' (a typical ore against steel,
//! poisson = 0.25                 # so softened media soften the ore alike); default 0.25
//! # density_kg_m3 = ...           # default: the material's
//! restitution_ore_ore = 0.3      # defaults 0.3, 0.3, 0.5, 0.1
//! restitution_ore_steel = 0.3
//! mu_s = 0.5
//! mu_r = 0.1
//! criterion = "fracture_energy"  # (default) or "specific_energy" with threshold_j_kg
//! feed_sizes_mm = [6.0]          # feed particle sizes and their mass fractions (sum 1)
//! feed_mass_fractions = [1.0]
//! powder_filling = 0.6           # U: fraction of the ball bed's voids the ore fills
//! cutoff_mm = 1.5                # progeny finer are tallied as fines
//! classes_per_octave = 4         # defaults 4, 10, seed 1
//! placement_tries = 10
//! seed = 1
//! grind_s = 0.5                  # batch grinding time
//! sample_every_s = 0.1           # product sampling interval (default grind_s / 5)
//! # sieves_mm = [1.5, 2, 3, 4, 5] # default: a sqrt(2) series from the feed down to the cut-off
//! dt_fraction = 0.2              # of the Rayleigh time of the cut-off size (default 0.2)
//! ```
//!
//! The DEM time step must resolve the contacts of the finest progeny, so a fine cut-off is
//! costly (the step scales with the cut-off size).

use std::path::{Path, PathBuf};

use comminute_breakage::t10::TavaresT10;
use comminute_dem::breakage::{OreSpec, T10Energy, T10Model};
use comminute_dem::contact::ElasticMaterial;
use comminute_dem::mill::MillSpec;
use comminute_dem::ore_mill::{OreCharge, OreMillSpec};
use serde::Deserialize;

use crate::dwt_config::{CriterionToml, JkToml, criterion, find_material, jk_model, king_alpha, poisson, positive};
use crate::error::IoError;
use crate::materials::MaterialLibrary;
use crate::toml_util::{bounded_count, key_err};
use comminute_core::limits;

/// The t10 model of `[ore] t10`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum T10Toml {
    /// Tavares' M-2 with the material's A, b' (as the mechanistic model uses).
    #[default]
    Tavares,
    /// The JK model M-1 (`jk` or the material's).
    Jk,
}

/// `[ore]` of a mill configuration.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OreMillToml {
    /// Material name.
    pub material: String,
    /// A material TOML file defining it (relative to the config file).
    pub material_file: Option<PathBuf>,
    /// t10 model.
    #[serde(default)]
    pub t10: T10Toml,
    /// JK A, b with `t10 = "jk"`.
    pub jk: Option<JkToml>,
    /// King's alpha.
    pub king_alpha: Option<f64>,
    /// Factor on the material's E_inf.
    pub fracture_energy_scale: Option<f64>,
    /// Young's modulus (GPa).
    pub young_gpa: Option<f64>,
    /// Poisson ratio.
    pub poisson: Option<f64>,
    /// Density (kg/m3).
    pub density_kg_m3: Option<f64>,
    /// Restitution ore-ore.
    pub restitution_ore_ore: Option<f64>,
    /// Restitution ore-steel.
    pub restitution_ore_steel: Option<f64>,
    /// Static friction.
    pub mu_s: Option<f64>,
    /// Rolling friction.
    pub mu_r: Option<f64>,
    /// Breakage criterion.
    #[serde(default)]
    pub criterion: CriterionToml,
    /// Threshold of `criterion = "specific_energy"` (J/kg).
    pub threshold_j_kg: Option<f64>,
    /// Feed sizes (mm).
    pub feed_sizes_mm: Vec<f64>,
    /// Feed mass fractions.
    pub feed_mass_fractions: Vec<f64>,
    /// Powder filling U.
    pub powder_filling: f64,
    /// Progeny cut-off (mm).
    pub cutoff_mm: f64,
    /// Progeny classes per octave.
    pub classes_per_octave: Option<usize>,
    /// Placement tries.
    pub placement_tries: Option<usize>,
    /// Seed.
    pub seed: Option<u64>,
    /// Grinding time (s).
    pub grind_s: f64,
    /// Sampling interval (s).
    pub sample_every_s: Option<f64>,
    /// Sieves (mm).
    pub sieves_mm: Option<Vec<f64>>,
    /// Time step fraction of the cut-off size's Rayleigh time.
    pub dt_fraction: Option<f64>,
}

/// The keys of a table (`[ore]` of a mill, `[breakage]` of a scene) that say how particles
/// break.
pub(crate) struct OreModelKeys<'a> {
    pub(crate) material: &'a str,
    pub(crate) material_file: Option<&'a Path>,
    pub(crate) t10: T10Toml,
    pub(crate) jk: Option<JkToml>,
    pub(crate) king_alpha: Option<f64>,
    pub(crate) fracture_energy_scale: Option<f64>,
    pub(crate) criterion: CriterionToml,
    pub(crate) threshold_j_kg: Option<f64>,
}

/// How particles break, from the keys of `table` (named in errors): the material (fracture
/// energies M-9 .. M-12 with E_inf scaled, damage M-14), the t10 model (M-2 with the material's
/// A, b', or M-1), King's alpha (M-3) and the criterion.
pub(crate) fn ore_model(
    path: &Path,
    table: &str,
    o: &OreModelKeys<'_>,
    materials: &MaterialLibrary,
) -> Result<OreSpec, IoError> {
    let mut material = find_material(path, table, o.material, o.material_file, materials)?;
    let scale = positive(path, &format!("{table}.fracture_energy_scale"), o.fracture_energy_scale.unwrap_or(1.0))?;
    material.e_inf_j_kg *= scale;
    let t10 = match o.t10 {
        T10Toml::Tavares => {
            if o.jk.is_some() {
                return Err(key_err(path, &format!("{table}.jk"), "is read only with t10 = \"jk\""));
            }
            T10Model::Tavares(TavaresT10 { a_pct: material.t10_a_pct, b_prime: material.t10_b_prime })
        }
        T10Toml::Jk => T10Model::Jk(jk_model(path, table, o.jk, &material)?),
    };
    let alpha = king_alpha(path, table, o.king_alpha, &material)?;
    let criterion = criterion(path, table, o.criterion, o.threshold_j_kg)?;
    Ok(OreSpec { material, t10, alpha, criterion })
}

/// The sieves of `table.sieves_mm` in m: positive and strictly increasing.
pub(crate) fn sieves_m(path: &Path, table: &str, sieves_mm: &[f64]) -> Result<Vec<f64>, IoError> {
    let v = sieves_mm
        .iter()
        .enumerate()
        .map(|(k, &x)| positive(path, &format!("{table}.sieves_mm[{k}]"), x).map(|x| x * 1e-3))
        .collect::<Result<Vec<_>, _>>()?;
    if v.is_empty() || v.windows(2).any(|w| w[0] >= w[1]) {
        return Err(key_err(path, &format!("{table}.sieves_mm"), "give sieve sizes in strictly increasing order"));
    }
    Ok(v)
}

/// Sieves from just below `top_m` down to the cut-off in steps of sqrt(2), increasing (m).
pub(crate) fn sqrt2_sieves(top_m: f64, cutoff_m: f64) -> Vec<f64> {
    let mut v = vec![top_m / 2f64.powf(0.25)];
    while v.last().expect("non-empty") / 2f64.sqrt() > cutoff_m * 1.0001 {
        let next = v.last().expect("non-empty") / 2f64.sqrt();
        v.push(next);
    }
    v.push(cutoff_m);
    v.reverse();
    v
}

/// The batch grind of `ore` in `mill`; `path` names the config in errors and is the base of a
/// relative `material_file`.
pub fn ore_mill_spec(
    path: &Path,
    ore: &OreMillToml,
    mill: MillSpec,
    materials: &MaterialLibrary,
) -> Result<OreMillSpec, IoError> {
    let o = ore;
    let model = OreModelKeys {
        material: &o.material,
        material_file: o.material_file.as_deref(),
        t10: o.t10,
        jk: o.jk,
        king_alpha: o.king_alpha,
        fracture_energy_scale: o.fracture_energy_scale,
        criterion: o.criterion,
        threshold_j_kg: o.threshold_j_kg,
    };
    let OreSpec { mut material, t10, alpha, criterion } = ore_model(path, "ore", &model, materials)?;
    let young = match o.young_gpa {
        Some(e) => 1e9 * positive(path, "ore.young_gpa", e)?,
        None => mill.ball.young_pa * 60.0 / 210.0,
    };
    let nu = poisson(path, "ore.poisson", o.poisson.unwrap_or(0.25))?;
    let rho = positive(path, "ore.density_kg_m3", o.density_kg_m3.unwrap_or(material.density_kg_m3))?;
    material.density_kg_m3 = rho;
    let restitution = |key: &str, v: Option<f64>| -> Result<f64, IoError> {
        let e = v.unwrap_or(0.3);
        if e.is_finite() && e > 0.0 && e <= 1.0 {
            Ok(e)
        } else {
            Err(key_err(path, key, format!("must lie in (0, 1], got {e}")))
        }
    };
    let non_negative = |key: &str, v: f64| -> Result<f64, IoError> {
        if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(key_err(path, key, format!("must be >= 0, got {v}"))) }
    };
    if o.feed_sizes_mm.is_empty() || o.feed_sizes_mm.len() != o.feed_mass_fractions.len() {
        return Err(key_err(path, "ore.feed_mass_fractions", "give one mass fraction per feed size (at least one)"));
    }
    let feed_sizes_m = o
        .feed_sizes_mm
        .iter()
        .enumerate()
        .map(|(k, &d)| positive(path, &format!("ore.feed_sizes_mm[{k}]"), d).map(|d| d * 1e-3))
        .collect::<Result<Vec<_>, _>>()?;
    for (k, &f) in o.feed_mass_fractions.iter().enumerate() {
        non_negative(&format!("ore.feed_mass_fractions[{k}]"), f)?;
    }
    let sum: f64 = o.feed_mass_fractions.iter().sum();
    if (sum - 1.0).abs() > 1e-6 {
        return Err(key_err(path, "ore.feed_mass_fractions", format!("must sum to 1, not {sum}")));
    }
    let cutoff_m = 1e-3 * positive(path, "ore.cutoff_mm", o.cutoff_mm)?;
    let d_min = feed_sizes_m.iter().fold(f64::INFINITY, |a, &d| a.min(d));
    if cutoff_m >= d_min {
        return Err(key_err(path, "ore.cutoff_mm", "must lie below the finest feed size"));
    }
    let grind_s = positive(path, "ore.grind_s", o.grind_s)?;
    let sample_every_s = positive(path, "ore.sample_every_s", o.sample_every_s.unwrap_or(grind_s / 5.0))?;
    let sieves_m = match &o.sieves_mm {
        Some(s) => sieves_m(path, "ore", s)?,
        None => {
            // sqrt(2) steps from just below the finest feed size down to the cut-off.
            sqrt2_sieves(d_min, cutoff_m)
        }
    };
    let classes_per_octave = o.classes_per_octave.unwrap_or(4);
    if classes_per_octave == 0 {
        return Err(key_err(path, "ore.classes_per_octave", "must be at least 1"));
    }
    bounded_count(path, "ore.classes_per_octave", classes_per_octave, limits::MAX_CLASSES_PER_OCTAVE)?;
    let placement_tries =
        bounded_count(path, "ore.placement_tries", o.placement_tries.unwrap_or(10), limits::MAX_PLACEMENT_TRIES)?;
    if let Some(s) = &o.sieves_mm {
        bounded_count(path, "ore.sieves_mm", s.len(), limits::MAX_CLASSES)?;
    }
    let dt_fraction = o.dt_fraction.unwrap_or(0.2);
    if !(dt_fraction.is_finite() && dt_fraction > 0.0 && dt_fraction <= 1.0) {
        return Err(key_err(path, "ore.dt_fraction", format!("must lie in (0, 1], got {dt_fraction}")));
    }
    let powder_filling = positive(path, "ore.powder_filling", o.powder_filling)?;
    let spec = OreMillSpec {
        mill,
        charge: OreCharge {
            ore: OreSpec { material, t10, alpha, criterion },
            elastic: ElasticMaterial { young_pa: young, poisson: nu, density_kg_m3: rho },
            restitution_ore_ore: restitution("ore.restitution_ore_ore", o.restitution_ore_ore)?,
            restitution_ore_steel: restitution("ore.restitution_ore_steel", o.restitution_ore_steel)?,
            mu_s: non_negative("ore.mu_s", o.mu_s.unwrap_or(0.5))?,
            mu_r: non_negative("ore.mu_r", o.mu_r.unwrap_or(0.1))?,
            feed_sizes_m,
            feed_mass_fractions: o.feed_mass_fractions.clone(),
            powder_filling,
            cutoff_diameter_m: cutoff_m,
            classes_per_octave,
            placement_tries,
            seed: o.seed.unwrap_or(1),
            t10_energy: T10Energy::Received,
        },
        grind_s,
        sample_every_s,
        sieves_m,
        dt_fraction,
    };
    // What the library's own validation finds after the keys were read comes back naming the
    // file and the table.
    spec.validate().map_err(|e| key_err(path, "ore", e.to_string()))?;
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(extra: &str) -> Result<OreMillSpec, IoError> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Doc {
            ore: OreMillToml,
        }
        let text = format!(
            "[ore]\nmaterial = \"copper_ore\"\nking_alpha = 0.8\nfeed_sizes_mm = [6.0]\nfeed_mass_fractions = [1.0]\n\
             powder_filling = 0.6\ncutoff_mm = 1.5\ngrind_s = 0.5\n{extra}"
        );
        let path = Path::new("mill.toml");
        let doc: Doc = crate::toml_util::parse_toml(path, &text)?;
        ore_mill_spec(path, &doc.ore, MillSpec::default(), &MaterialLibrary::builtin())
    }

    #[test]
    fn defaults_and_units() {
        let s = parse("").unwrap();
        let c = &s.charge;
        assert_eq!(c.feed_sizes_m, vec![6e-3]);
        assert_eq!(c.cutoff_diameter_m, 1.5e-3);
        assert!(matches!(c.ore.t10, T10Model::Tavares(_)));
        assert!((c.elastic.young_pa / MillSpec::default().ball.young_pa - 60.0 / 210.0).abs() < 1e-12);
        assert!((s.sample_every_s - 0.1).abs() < 1e-15);
        // Default sieves: increasing, from the cut-off to below the feed.
        assert_eq!(s.sieves_m[0], 1.5e-3);
        assert!(s.sieves_m.windows(2).all(|w| w[0] < w[1]));
        assert!(*s.sieves_m.last().unwrap() < 6e-3);
    }

    #[test]
    fn bad_values_name_their_key() {
        for (extra, key) in [
            ("unknown = 1", "unknown"),
            ("jk = { A_pct = 50.0, b_t_per_kwh = 1.0 }", "ore.jk"),
            ("sieves_mm = [3.0, 2.0]", "ore.sieves_mm"),
            ("restitution_ore_ore = 1.5", "ore.restitution_ore_ore"),
            ("fracture_energy_scale = -1", "ore.fracture_energy_scale"),
        ] {
            let e = parse(extra).unwrap_err().to_string();
            assert!(e.contains(key), "{extra}: {e}");
        }
        let text = "[ore]\nmaterial = \"copper_ore\"\nking_alpha = 0.8\nfeed_sizes_mm = [6.0, 4.0]\n\
                    feed_mass_fractions = [0.5, 0.4]\npowder_filling = 0.6\ncutoff_mm = 1.5\ngrind_s = 0.5\n";
        #[derive(Deserialize)]
        struct Doc {
            ore: OreMillToml,
        }
        let doc: Doc = crate::toml_util::parse_toml(Path::new("m.toml"), text).unwrap();
        let e = ore_mill_spec(Path::new("m.toml"), &doc.ore, MillSpec::default(), &MaterialLibrary::builtin())
            .unwrap_err()
            .to_string();
        assert!(e.contains("sum to 1"), "{e}");
    }
}
