//! TOML configurations of the population-balance commands (`comminute pbm ...`), in the
//! field's units (mm, min, 1/min, t/h, kWh/t), converted to SI on reading. Every table rejects
//! unknown keys, and every invalid value is reported with its dotted key.
//!
//! The batch configuration (`comminute pbm batch`), as in `examples/batch-austin.toml`:
//!
//! ```toml
//! version = 1
//! [sieves]                 # or: sizes_mm = [4.75, 3.35, ...] (upper sizes, strictly decreasing)
//! top_mm = 4.75
//! ratio = 1.4142135623730951
//! classes = 13             # 13 sieves -> 12 classes between them + the sink
//! [feed]                   # or: retained = [...] (one fraction per class, sink last, sum 1)
//! monosize_class = 1
//! [selection.austin]       # or power_law, herbst, table, ag_sag
//! S1_per_min = 0.5
//! a = 1.0
//! mu_mm = 3.0
//! Lambda = 2.5
//! [breakage.austin]        # or material, matrix
//! phi = 0.6
//! gamma = 1.0
//! beta = 4.0
//! [output]
//! times_min = [0.5, 1, 2, 4, 8, 16]
//! ```

use std::path::Path;

use comminute_breakage::energy::body_breakage_matrix;
use comminute_breakage::matrix::{BreakageMatrix, KlimpelAustin, NormalisedBreakage};
use comminute_breakage::tfamily::{IncompleteBetaFamily, KingFamily};
use comminute_core::SieveSeries;
use comminute_pbm::selection::{AgSag, Austin, HerbstSpecific, PowerLaw, Selection, Table};
use serde::Deserialize;

use crate::error::IoError;
use crate::materials::MaterialLibrary;
use crate::toml_util::{bounded_count, check_finite, check_positive, check_version, key_err, parse_toml, read_text};

/// Tolerance on fractions that must sum to one.
pub const SUM_TOLERANCE: f64 = 1e-6;

/// `[sieves]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SievesToml {
    /// Top sieve (mm).
    pub top_mm: Option<f64>,
    /// Ratio between consecutive sieves (> 1).
    pub ratio: Option<f64>,
    /// Number of sieves = number of classes (the last is the sink).
    pub classes: Option<usize>,
    /// Explicit sieve sizes (mm), coarsest first.
    pub sizes_mm: Option<Vec<f64>>,
}

/// `[feed]`: a monosize class or retained fractions.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedToml {
    /// 1-based class holding all the feed.
    pub monosize_class: Option<usize>,
    /// Retained mass fraction per class (sink last), summing to 1.
    pub retained: Option<Vec<f64>>,
    /// Feed rate (t/h), for continuous mills and circuits.
    pub rate_t_per_h: Option<f64>,
}

/// `[selection.*]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
#[allow(non_snake_case)]
pub enum SelectionToml {
    /// Austin M-18.
    Austin {
        /// S1 (1/min).
        S1_per_min: f64,
        /// Exponent a.
        a: f64,
        /// mu (mm).
        mu_mm: f64,
        /// Lambda (> 0).
        Lambda: f64,
    },
    /// Power law S1 (d / 1 mm)^a.
    PowerLaw {
        /// S1 (1/min).
        S1_per_min: f64,
        /// Exponent a.
        a: f64,
    },
    /// Herbst-Fuerstenau specific selection function M-25.
    Herbst {
        /// Specific selection function at 1 mm (t/kWh).
        SE1_t_per_kwh: f64,
        /// Exponent a.
        a: f64,
        /// mu (mm).
        mu_mm: f64,
        /// Lambda (> 0).
        Lambda: f64,
        /// Specific power P/H (kW per tonne of powder hold-up).
        specific_power_kw_t: f64,
    },
    /// Table, log-linear interpolation.
    Table {
        /// Sizes (mm).
        size_mm: Vec<f64>,
        /// Rates (1/min).
        rate_per_min: Vec<f64>,
    },
    /// AG/SAG shape M-25a.
    AgSag {
        /// S1 of the nipping branch (1/min).
        S1_per_min: f64,
        /// Exponent a.
        a: f64,
        /// mu (mm).
        mu_mm: f64,
        /// Lambda (> 0).
        Lambda: f64,
        /// Coarse-branch coefficient at 1 mm (1/min).
        k_sb_per_min: f64,
        /// Coarse-branch exponent (> 0).
        q: f64,
    },
}

/// `[breakage.*]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum BreakageToml {
    /// Klimpel-Austin M-7.
    Austin {
        /// phi (0 < phi <= 1).
        phi: f64,
        /// gamma (> 0).
        gamma: f64,
        /// beta (> 0).
        beta: f64,
        /// delta (size dependence of phi), default 0.
        #[serde(default)]
        delta: f64,
    },
    /// A material's t-family at one t10 or one specific energy (M-2 -> M-4 -> M-6).
    Material {
        /// Material name (built-in or from `--materials`).
        name: String,
        /// One t10 (%) for all parents.
        t10_pct: Option<f64>,
        /// Mass-specific impact energy (J/kg).
        energy_j_kg: Option<f64>,
        /// Specific energy (kWh/t).
        ecs_kwh_t: Option<f64>,
        /// `beta` (default) or `king`.
        family: Option<String>,
        /// King's alpha (family king).
        alpha: Option<f64>,
    },
    /// An explicit density matrix `b[i][j]` (row = progeny class, column = parent), which may
    /// keep a fraction `b_jj` in the parent class.
    Matrix {
        /// Rows of the matrix.
        b: Vec<Vec<f64>>,
    },
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputToml {
    /// Grinding times (min).
    pub times_min: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchToml {
    version: u32,
    sieves: SievesToml,
    feed: FeedToml,
    selection: SelectionToml,
    breakage: BreakageToml,
    output: OutputToml,
}

/// A validated batch-grinding problem in SI units.
#[derive(Debug, Clone)]
pub struct BatchConfig {
    /// The sieve series.
    pub sieves: SieveSeries,
    /// Feed mass fractions per class (sink last).
    pub feed: Vec<f64>,
    /// The selection function.
    pub selection: Selection,
    /// The breakage matrix in the no-self-appearance form and the rate factors.
    pub breakage: NormalisedBreakage,
    /// A description of the breakage function for reports.
    pub breakage_label: String,
    /// Output times (s).
    pub times_s: Vec<f64>,
}

impl SievesToml {
    /// The sieve series, validated.
    pub fn build(&self, path: &Path, key: &str) -> Result<SieveSeries, IoError> {
        match (&self.sizes_mm, self.top_mm, self.ratio, self.classes) {
            (Some(list), None, None, None) => {
                bounded_count(path, &format!("{key}.sizes_mm"), list.len(), comminute_core::limits::MAX_CLASSES)?;
                for (k, &x) in list.iter().enumerate() {
                    check_positive(path, &format!("{key}.sizes_mm[{k}]"), x)?;
                }
                SieveSeries::explicit(list.iter().map(|x| x * 1e-3).collect())
                    .map_err(|e| key_err(path, &format!("{key}.sizes_mm"), e.to_string()))
            }
            (None, Some(top), Some(ratio), Some(classes)) => {
                check_positive(path, &format!("{key}.top_mm"), top)?;
                if !(ratio.is_finite() && ratio > 1.0) {
                    return Err(key_err(path, &format!("{key}.ratio"), format!("must exceed 1, got {ratio}")));
                }
                if classes < 2 {
                    return Err(key_err(path, &format!("{key}.classes"), "must be at least 2"));
                }
                bounded_count(path, &format!("{key}.classes"), classes, comminute_core::limits::MAX_CLASSES)?;
                SieveSeries::geometric(top * 1e-3, ratio, classes).map_err(|e| key_err(path, key, e.to_string()))
            }
            _ => Err(key_err(path, key, "give either sizes_mm, or top_mm, ratio and classes")),
        }
    }
}

impl FeedToml {
    /// The feed mass fractions per class.
    pub fn fractions(&self, path: &Path, key: &str, n: usize) -> Result<Vec<f64>, IoError> {
        match (self.monosize_class, &self.retained) {
            (Some(c), None) => {
                if c == 0 || c >= n {
                    return Err(key_err(
                        path,
                        &format!("{key}.monosize_class"),
                        format!("must be a class from 1 to {} (class {n} is the sink), got {c}", n - 1),
                    ));
                }
                let mut w = vec![0.0; n];
                w[c - 1] = 1.0;
                Ok(w)
            }
            (None, Some(r)) => {
                let k = format!("{key}.retained");
                if r.len() != n {
                    return Err(key_err(
                        path,
                        &k,
                        format!("needs {n} values (one per class, sink last), got {}", r.len()),
                    ));
                }
                for (i, &v) in r.iter().enumerate() {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(key_err(
                            path,
                            &format!("{k}[{i}]"),
                            format!("must be a non-negative fraction, got {v}"),
                        ));
                    }
                }
                let sum: f64 = r.iter().sum();
                if (sum - 1.0).abs() > SUM_TOLERANCE {
                    return Err(key_err(
                        path,
                        &k,
                        format!("fractions must sum to 1 within {SUM_TOLERANCE}, got {sum}"),
                    ));
                }
                Ok(r.clone())
            }
            _ => Err(key_err(path, key, "give either monosize_class or retained")),
        }
    }
}

fn austin(path: &Path, key: &str, s1_per_min: f64, a: f64, mu_mm: f64, lambda: f64) -> Result<Austin, IoError> {
    Ok(Austin {
        s1_per_s: check_positive(path, &format!("{key}.S1_per_min"), s1_per_min)? / 60.0,
        a: check_finite(path, &format!("{key}.a"), a)?,
        mu_m: check_positive(path, &format!("{key}.mu_mm"), mu_mm)? * 1e-3,
        lambda: check_positive(path, &format!("{key}.Lambda"), lambda)?,
    })
}

impl SelectionToml {
    /// The selection function in SI units.
    pub fn build(&self, path: &Path, key: &str) -> Result<Selection, IoError> {
        Ok(match self {
            Self::Austin { S1_per_min, a, mu_mm, Lambda } => {
                Selection::Austin(austin(path, &format!("{key}.austin"), *S1_per_min, *a, *mu_mm, *Lambda)?)
            }
            Self::PowerLaw { S1_per_min, a } => Selection::PowerLaw(PowerLaw {
                s1_per_s: check_positive(path, &format!("{key}.power_law.S1_per_min"), *S1_per_min)? / 60.0,
                a: check_finite(path, &format!("{key}.power_law.a"), *a)?,
            }),
            Self::Herbst { SE1_t_per_kwh, a, mu_mm, Lambda, specific_power_kw_t } => {
                let k = format!("{key}.herbst");
                let mut shape = austin(path, &k, 60.0, *a, *mu_mm, *Lambda)?;
                // t/kWh -> kg/J: 1000 kg / 3.6e6 J.
                shape.s1_per_s = check_positive(path, &format!("{k}.SE1_t_per_kwh"), *SE1_t_per_kwh)? / 3600.0;
                Selection::Herbst(HerbstSpecific {
                    specific: shape,
                    // kW/t = W/kg.
                    power_per_holdup_w_kg: check_positive(
                        path,
                        &format!("{k}.specific_power_kw_t"),
                        *specific_power_kw_t,
                    )?,
                })
            }
            Self::Table { size_mm, rate_per_min } => {
                let d: Vec<f64> = size_mm.iter().map(|x| x * 1e-3).collect();
                let r: Vec<f64> = rate_per_min.iter().map(|x| x / 60.0).collect();
                Selection::Table(Table::new(&d, &r).map_err(|e| key_err(path, &format!("{key}.table"), e.to_string()))?)
            }
            Self::AgSag { S1_per_min, a, mu_mm, Lambda, k_sb_per_min, q } => {
                let k = format!("{key}.ag_sag");
                Selection::AgSag(AgSag {
                    nipping: austin(path, &k, *S1_per_min, *a, *mu_mm, *Lambda)?,
                    k_sb_per_s: {
                        let v = *k_sb_per_min;
                        if !(v.is_finite() && v >= 0.0) {
                            return Err(key_err(path, &format!("{k}.k_sb_per_min"), format!("must be >= 0, got {v}")));
                        }
                        v / 60.0
                    },
                    q: check_positive(path, &format!("{k}.q"), *q)?,
                })
            }
        })
    }
}

impl BreakageToml {
    /// The breakage matrix on `sieves` in the no-self-appearance form, with a label.
    pub fn build(
        &self,
        path: &Path,
        key: &str,
        sieves: &SieveSeries,
        materials: &MaterialLibrary,
    ) -> Result<(NormalisedBreakage, String), IoError> {
        let n = sieves.n_classes();
        match self {
            Self::Austin { phi, gamma, beta, delta } => {
                let k = format!("{key}.austin");
                let p = KlimpelAustin {
                    phi: *phi,
                    gamma: check_positive(path, &format!("{k}.gamma"), *gamma)?,
                    beta: check_positive(path, &format!("{k}.beta"), *beta)?,
                    delta: check_finite(path, &format!("{k}.delta"), *delta)?,
                };
                if !(phi.is_finite() && *phi > 0.0 && *phi <= 1.0) {
                    return Err(key_err(path, &format!("{k}.phi"), format!("must lie in (0, 1], got {phi}")));
                }
                let m =
                    BreakageMatrix::klimpel_austin(sieves.clone(), p).map_err(|e| key_err(path, &k, e.to_string()))?;
                Ok((
                    m.without_self_appearance(),
                    format!("Klimpel-Austin (M-7): phi = {phi}, gamma = {gamma}, beta = {beta}, delta = {delta}"),
                ))
            }
            Self::Material { name, t10_pct, energy_j_kg, ecs_kwh_t, family, alpha } => {
                let k = format!("{key}.material");
                let mat = materials.get(name).map_err(|e| key_err(path, &format!("{k}.name"), e.to_string()))?;
                let energy = match (energy_j_kg, ecs_kwh_t) {
                    (Some(e), None) => Some(check_positive(path, &format!("{k}.energy_j_kg"), *e)?),
                    (None, Some(e)) => Some(check_positive(path, &format!("{k}.ecs_kwh_t"), *e)? * 3600.0),
                    (None, None) => None,
                    _ => return Err(key_err(path, &k, "give energy_j_kg or ecs_kwh_t, not both")),
                };
                let t10s = match (t10_pct, energy) {
                    (Some(t), None) => {
                        if !(t.is_finite() && (0.0..=100.0).contains(t)) {
                            return Err(key_err(
                                path,
                                &format!("{k}.t10_pct"),
                                format!("must be a percentage, got {t}"),
                            ));
                        }
                        vec![*t; n]
                    }
                    (None, Some(e)) => {
                        let (_, out) =
                            body_breakage_matrix(&mat, sieves, e).map_err(|err| key_err(path, &k, err.to_string()))?;
                        out.iter().map(|o| o.t10_pct).collect()
                    }
                    _ => return Err(key_err(path, &k, "give exactly one of t10_pct, energy_j_kg, ecs_kwh_t")),
                };
                let fam = family.as_deref().unwrap_or("beta");
                let m = match fam {
                    "beta" => {
                        let f = IncompleteBetaFamily::new(mat.t_family.clone())
                            .map_err(|e| key_err(path, &k, e.to_string()))?;
                        BreakageMatrix::from_t_family(sieves.clone(), &f, &t10s)
                    }
                    "king" => {
                        let a = alpha.or(mat.king_alpha).ok_or_else(|| {
                            key_err(path, &format!("{k}.alpha"), "family king needs alpha (the material has none)")
                        })?;
                        let f = KingFamily::new(a).map_err(|e| key_err(path, &format!("{k}.alpha"), e.to_string()))?;
                        BreakageMatrix::from_t_family(sieves.clone(), &f, &t10s)
                    }
                    other => {
                        return Err(key_err(path, &format!("{k}.family"), format!("'{other}' is not beta or king")));
                    }
                }
                .map_err(|e| key_err(path, &k, e.to_string()))?;
                Ok((m.without_self_appearance(), format!("material {} ({fam} t-family, M-6)", mat.name)))
            }
            Self::Matrix { b } => {
                let k = format!("{key}.matrix.b");
                if b.len() != n || b.iter().any(|r| r.len() != n) {
                    return Err(key_err(path, &k, format!("must be {n} rows of {n} values")));
                }
                let mut out = vec![vec![0.0; n]; n];
                let mut factor = vec![0.0; n];
                for j in 0..n {
                    let mut sum = 0.0;
                    for (i, row) in b.iter().enumerate() {
                        let v = row[j];
                        if !(v.is_finite() && v >= 0.0) || (i < j && v != 0.0) {
                            return Err(key_err(
                                path,
                                &format!("{k}[{i}][{j}]"),
                                format!("must be >= 0 on and below the diagonal and 0 above it, got {v}"),
                            ));
                        }
                        sum += v;
                    }
                    if j + 1 < n && (sum - 1.0).abs() > SUM_TOLERANCE {
                        return Err(key_err(path, &k, format!("column {} sums to {sum}, not 1", j + 1)));
                    }
                    let leave = 1.0 - b[j][j];
                    factor[j] = if j + 1 < n { leave } else { 0.0 };
                    if leave > 0.0 && j + 1 < n {
                        for i in j + 1..n {
                            out[i][j] = b[i][j] / leave;
                        }
                    }
                }
                Ok((NormalisedBreakage { b: out, rate_factor: factor }, "explicit matrix".into()))
            }
        }
    }
}

/// Reads and validates a batch configuration.
pub fn read_batch_config(path: &Path, materials: &MaterialLibrary) -> Result<BatchConfig, IoError> {
    let text = read_text(path)?;
    parse_batch_config(path, &text, materials)
}

/// Parses and validates a batch configuration (`path` is used in messages).
pub fn parse_batch_config(path: &Path, text: &str, materials: &MaterialLibrary) -> Result<BatchConfig, IoError> {
    let raw: BatchToml = parse_toml(path, text)?;
    check_version(path, raw.version)?;
    let sieves = raw.sieves.build(path, "sieves")?;
    let feed = raw.feed.fractions(path, "feed", sieves.n_classes())?;
    let selection = raw.selection.build(path, "selection")?;
    let (breakage, breakage_label) = raw.breakage.build(path, "breakage", &sieves, materials)?;
    if raw.output.times_min.is_empty() {
        return Err(key_err(path, "output.times_min", "give at least one time"));
    }
    bounded_count(path, "output.times_min", raw.output.times_min.len(), comminute_core::limits::MAX_TIME_POINTS)?;
    for (k, &t) in raw.output.times_min.iter().enumerate() {
        if !(t.is_finite() && t >= 0.0) {
            return Err(key_err(path, &format!("output.times_min[{k}]"), format!("must be a time >= 0, got {t}")));
        }
    }
    Ok(BatchConfig {
        sieves,
        feed,
        selection,
        breakage,
        breakage_label,
        times_s: raw.output.times_min.iter().map(|t| t * 60.0).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = r#"
version = 1
[sieves]
top_mm = 4.75
ratio = 1.4142135623730951
classes = 13
[feed]
monosize_class = 1
[selection.austin]
S1_per_min = 0.5
a = 1.0
mu_mm = 3.0
Lambda = 2.5
[breakage.austin]
phi = 0.6
gamma = 1.0
beta = 4.0
[output]
times_min = [0.5, 1, 2, 4, 8, 16]
"#;

    fn lookup() -> MaterialLibrary {
        MaterialLibrary::builtin()
    }

    #[test]
    fn the_issue_example_parses() {
        let c = parse_batch_config(Path::new("b.toml"), EXAMPLE, &lookup()).unwrap();
        assert_eq!(c.sieves.n_classes(), 13);
        assert_eq!(c.feed[0], 1.0);
        assert_eq!(c.times_s, vec![30.0, 60.0, 120.0, 240.0, 480.0, 960.0]);
        match c.selection {
            Selection::Austin(a) => assert!((a.s1_per_s - 0.5 / 60.0).abs() < 1e-15 && a.mu_m == 3e-3),
            _ => panic!(),
        }
        assert_eq!(c.breakage.b[0][0], 0.0);
    }

    #[test]
    fn errors_name_the_key() {
        let p = Path::new("b.toml");
        let cases = [
            (EXAMPLE.replace("Lambda = 2.5", "Lambda = 0"), "selection.austin.Lambda"),
            (EXAMPLE.replace("S1_per_min = 0.5", "S1_per_min = -0.5"), "selection.austin.S1_per_min"),
            (
                EXAMPLE.replace("monosize_class = 1", "retained = [0.5, 0.4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]"),
                "feed.retained",
            ),
            (EXAMPLE.replace("monosize_class = 1", "monosize_class = 13"), "feed.monosize_class"),
            (EXAMPLE.replace("phi = 0.6", "phi = 1.6"), "breakage.austin.phi"),
            (
                EXAMPLE
                    .replace("top_mm = 4.75\nratio = 1.4142135623730951\nclasses = 13", "sizes_mm = [4.75, 5.0, 1.0]"),
                "sieves.sizes_mm",
            ),
            (EXAMPLE.replace("mu_mm", "mu_m"), "mu_m"),
            (EXAMPLE.replace("[output]", "[output]\nformat = 1"), "format"),
        ];
        for (text, key) in cases {
            let e = parse_batch_config(p, &text, &lookup()).unwrap_err().to_string();
            assert!(e.contains("b.toml") && e.contains(key), "expected {key} in: {e}");
        }
    }

    #[test]
    fn material_and_matrix_breakage() {
        let text = EXAMPLE.replace(
            "[breakage.austin]\nphi = 0.6\ngamma = 1.0\nbeta = 4.0",
            "[breakage.material]\nname = \"copper_ore\"\nt10_pct = 20",
        );
        let c = parse_batch_config(Path::new("b.toml"), &text, &lookup()).unwrap();
        assert!(c.breakage.rate_factor[0] < 1.0 && c.breakage.rate_factor[0] > 0.9);
        let text = EXAMPLE.replace("classes = 13", "classes = 3").replace(
            "[breakage.austin]\nphi = 0.6\ngamma = 1.0\nbeta = 4.0",
            "[breakage.matrix]\nb = [[0.2, 0, 0], [0.5, 0, 0], [0.3, 1, 1]]",
        );
        let c = parse_batch_config(Path::new("b.toml"), &text, &lookup()).unwrap();
        assert!((c.breakage.b[1][0] - 0.625).abs() < 1e-15);
        assert!((c.breakage.rate_factor[0] - 0.8).abs() < 1e-15);
    }
}

// ---------------------------------------------------------------------------------------
// Continuous mills and circuits.

/// `grate = { fine_mm, grate_mm }`: the discharge classification of M-20.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrateToml {
    /// Size below which everything discharges freely (mm).
    pub fine_mm: f64,
    /// Grate aperture, above which nothing discharges (mm).
    pub grate_mm: f64,
}

/// `leung = { feed_m3_h, mill_volume_m3 }`: M-21 sets q_max.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeungToml {
    /// Feed volume rate (m3/h).
    pub feed_m3_h: f64,
    /// Active mill volume (m3).
    pub mill_volume_m3: f64,
}

/// `[mill.*]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum MillToml {
    /// JKMRC perfect mixing, M-20.
    PerfectMixing {
        /// Maximum discharge rate (1/min); omit when `leung` is given.
        q_max_per_min: Option<f64>,
        /// Discharge classification (omit for none: an overflow mill).
        grate: Option<GrateToml>,
        /// Leung's hold-up relation to set q_max (needs `grate`).
        leung: Option<LeungToml>,
    },
    /// One perfect mixer of mean residence time `tau_min` (M-26).
    PerfectMixer {
        /// Mean residence time (min).
        tau_min: f64,
    },
    /// `n` equal mixers in series (M-26).
    TanksInSeries {
        /// Total mean residence time (min).
        tau_min: f64,
        /// Number of mixers.
        n: usize,
    },
    /// Plug flow (M-26).
    PlugFlow {
        /// Residence time (min).
        tau_min: f64,
    },
    /// Plug flow plus one large and `n_small` small mixers (M-26).
    PlugFlowAndMixers {
        /// Plug-flow residence time (min).
        plug_flow_min: f64,
        /// Large mixer (min).
        large_mixer_min: f64,
        /// Each small mixer (min).
        small_mixer_min: f64,
        /// Number of small mixers.
        n_small: usize,
    },
    /// Austin's AG/SAG grate model, M-24.
    AustinGrate {
        /// Mean residence time W / F (min).
        tau_min: f64,
        /// The grate (retention c_i = 1 - C_i).
        grate: GrateToml,
    },
}

/// One feed change of a dynamic run.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedStepToml {
    /// Time of the change (min).
    pub time_min: f64,
    /// New feed rate (t/h), same size distribution.
    pub rate_t_per_h: f64,
}

/// `[dynamic]`: a time-dependent run of a perfect-mixing mill from empty (M-25).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicToml {
    /// Report times (min).
    pub times_min: Vec<f64>,
    /// Feed changes after t = 0.
    #[serde(default)]
    pub steps: Vec<FeedStepToml>,
}

/// `[classifier.*]` (M-25b).
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ClassifierToml {
    /// Whiten's efficiency curve.
    Whiten {
        /// Corrected cut size (mm).
        d50c_mm: f64,
        /// Sharpness.
        alpha: f64,
        /// Bypass (water split) fraction to the underflow.
        bypass: f64,
    },
    /// Plitt / Rosin-Rammler form.
    Plitt {
        /// Corrected cut size (mm).
        d50c_mm: f64,
        /// Sharpness exponent.
        m: f64,
        /// Bypass fraction.
        bypass: f64,
    },
}

/// `[circuit]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircuitToml {
    /// `normal` (fresh feed to the mill) or `reverse` (fresh feed to the classifier).
    pub configuration: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContinuousToml {
    version: u32,
    sieves: SievesToml,
    feed: FeedToml,
    selection: SelectionToml,
    breakage: BreakageToml,
    mill: MillToml,
    dynamic: Option<DynamicToml>,
    classifier: Option<ClassifierToml>,
    circuit: Option<CircuitToml>,
}

/// A dynamic run, SI.
#[derive(Debug, Clone)]
pub struct DynamicSpec {
    /// Report times (s).
    pub times_s: Vec<f64>,
    /// Feed changes: (time s, feed rate kg/s).
    pub steps: Vec<(f64, f64)>,
    /// q_max (1/s) of the mill.
    pub q_max_per_s: f64,
}

/// A validated continuous-mill or circuit problem in SI units.
#[derive(Debug, Clone)]
pub struct ContinuousConfig {
    /// Sieve series.
    pub sieves: SieveSeries,
    /// Feed size distribution (mass fractions).
    pub feed_fractions: Vec<f64>,
    /// Feed rate (kg/s).
    pub feed_rate_kg_s: f64,
    /// The mill.
    pub mill: comminute_pbm::mills::ContinuousMill,
    /// Breakage description.
    pub breakage_label: String,
    /// Optional dynamic run.
    pub dynamic: Option<DynamicSpec>,
    /// Optional classifier and configuration (circuits).
    pub circuit: Option<(comminute_pbm::classifier::ClassifierCurve, comminute_pbm::circuit::CircuitConfiguration)>,
}

fn minutes(path: &Path, key: &str, v: f64, allow_zero: bool) -> Result<f64, IoError> {
    if v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) {
        Ok(v * 60.0)
    } else {
        Err(key_err(path, key, format!("must be a time {} 0 (min), got {v}", if allow_zero { ">=" } else { ">" })))
    }
}

fn grate(path: &Path, key: &str, g: &GrateToml) -> Result<comminute_pbm::continuous::DischargeClassification, IoError> {
    let fine = check_positive(path, &format!("{key}.fine_mm"), g.fine_mm)?;
    let gr = check_positive(path, &format!("{key}.grate_mm"), g.grate_mm)?;
    comminute_pbm::continuous::DischargeClassification::grate(fine * 1e-3, gr * 1e-3)
        .map_err(|e| key_err(path, key, e.to_string()))
}

/// Reads and validates a continuous-mill (or circuit) configuration.
pub fn read_continuous_config(path: &Path, materials: &MaterialLibrary) -> Result<ContinuousConfig, IoError> {
    let text = read_text(path)?;
    parse_continuous_config(path, &text, materials)
}

/// Parses and validates a continuous-mill (or circuit) configuration.
pub fn parse_continuous_config(
    path: &Path,
    text: &str,
    materials: &MaterialLibrary,
) -> Result<ContinuousConfig, IoError> {
    use comminute_pbm::batch::BatchGrinding;
    use comminute_pbm::continuous::{AustinGrateMill, DischargeClassification, LeungHoldUp, PerfectMixingMill};
    use comminute_pbm::mills::{ContinuousMill, DischargeRate};
    use comminute_pbm::rtd::ResidenceTimeModel;

    let raw: ContinuousToml = parse_toml(path, text)?;
    check_version(path, raw.version)?;
    let sieves = raw.sieves.build(path, "sieves")?;
    let n = sieves.n_classes();
    let feed_fractions = raw.feed.fractions(path, "feed", n)?;
    let rate = raw
        .feed
        .rate_t_per_h
        .ok_or_else(|| key_err(path, "feed.rate_t_per_h", "a continuous mill needs its feed rate (t/h)"))?;
    let feed_rate_kg_s = check_positive(path, "feed.rate_t_per_h", rate)? / 3.6;
    let selection = raw.selection.build(path, "selection")?;
    let (nb, breakage_label) = raw.breakage.build(path, "breakage", &sieves, materials)?;
    let rates: Vec<f64> = selection.rates(&sieves).iter().zip(&nb.rate_factor).map(|(s, f)| s * f).collect();
    let kinetics = BatchGrinding::new(rates, nb.b).map_err(|e| key_err(path, "breakage", e.to_string()))?;
    let mut dynamic_q = None;
    let mill = match &raw.mill {
        MillToml::PerfectMixing { q_max_per_min, grate: g, leung } => {
            let c = match g {
                Some(g) => grate(path, "mill.perfect_mixing.grate", g)?,
                None => DischargeClassification::None,
            };
            let mill = PerfectMixingMill::from_kinetics(kinetics, c.coefficients(&sieves))
                .map_err(|e| key_err(path, "mill.perfect_mixing", e.to_string()))?;
            let discharge = match (q_max_per_min, leung) {
                (Some(q), None) => {
                    let q = check_positive(path, "mill.perfect_mixing.q_max_per_min", *q)? / 60.0;
                    dynamic_q = Some(q);
                    DischargeRate::Fixed(q)
                }
                (None, Some(l)) => {
                    let g = g.as_ref().ok_or_else(|| {
                        key_err(
                            path,
                            "mill.perfect_mixing.leung",
                            "Leung's relation needs the grate (grate = { fine_mm, grate_mm })",
                        )
                    })?;
                    DischargeRate::Leung {
                        relation: LeungHoldUp::default(),
                        sieves: sieves.clone(),
                        grate_size_m: g.grate_mm * 1e-3,
                        feed_volume_m3_s: check_positive(path, "mill.perfect_mixing.leung.feed_m3_h", l.feed_m3_h)?
                            / 3600.0,
                        mill_volume_m3: check_positive(
                            path,
                            "mill.perfect_mixing.leung.mill_volume_m3",
                            l.mill_volume_m3,
                        )?,
                    }
                }
                _ => return Err(key_err(path, "mill.perfect_mixing", "give either q_max_per_min or leung")),
            };
            ContinuousMill::PerfectMixing { mill, discharge }
        }
        MillToml::PerfectMixer { tau_min } => ContinuousMill::ResidenceTime {
            kinetics,
            model: ResidenceTimeModel::PerfectMixer {
                tau_s: minutes(path, "mill.perfect_mixer.tau_min", *tau_min, false)?,
            },
        },
        MillToml::TanksInSeries { tau_min, n } => {
            if *n == 0 {
                return Err(key_err(path, "mill.tanks_in_series.n", "must be at least 1"));
            }
            bounded_count(path, "mill.tanks_in_series.n", *n, comminute_core::limits::MAX_MIXERS)?;
            ContinuousMill::ResidenceTime {
                kinetics,
                model: ResidenceTimeModel::TanksInSeries {
                    tau_s: minutes(path, "mill.tanks_in_series.tau_min", *tau_min, false)?,
                    n: *n,
                },
            }
        }
        MillToml::PlugFlow { tau_min } => ContinuousMill::ResidenceTime {
            kinetics,
            model: ResidenceTimeModel::PlugFlow { tau_s: minutes(path, "mill.plug_flow.tau_min", *tau_min, true)? },
        },
        MillToml::PlugFlowAndMixers { plug_flow_min, large_mixer_min, small_mixer_min, n_small } => {
            let k = "mill.plug_flow_and_mixers";
            bounded_count(path, &format!("{k}.n_small"), *n_small, comminute_core::limits::MAX_MIXERS)?;
            let model = ResidenceTimeModel::PlugFlowAndMixers {
                plug_flow_s: minutes(path, &format!("{k}.plug_flow_min"), *plug_flow_min, true)?,
                large_mixer_s: minutes(path, &format!("{k}.large_mixer_min"), *large_mixer_min, true)?,
                small_mixer_s: minutes(path, &format!("{k}.small_mixer_min"), *small_mixer_min, true)?,
                n_small: *n_small,
            };
            model.validate().map_err(|e| key_err(path, k, e.to_string()))?;
            ContinuousMill::ResidenceTime { kinetics, model }
        }
        MillToml::AustinGrate { tau_min, grate: g } => {
            let c = grate(path, "mill.austin_grate.grate", g)?.coefficients(&sieves);
            let retention: Vec<f64> = c.iter().map(|v| 1.0 - v).collect();
            ContinuousMill::AustinGrate {
                mill: AustinGrateMill::new(kinetics, retention)
                    .map_err(|e| key_err(path, "mill.austin_grate", e.to_string()))?,
                tau_s: minutes(path, "mill.austin_grate.tau_min", *tau_min, false)?,
            }
        }
    };
    let dynamic = match raw.dynamic {
        None => None,
        Some(d) => {
            let q = dynamic_q.ok_or_else(|| {
                key_err(path, "dynamic", "a dynamic run needs [mill.perfect_mixing] with q_max_per_min")
            })?;
            if d.times_min.is_empty() {
                return Err(key_err(path, "dynamic.times_min", "give at least one time"));
            }
            bounded_count(path, "dynamic.times_min", d.times_min.len(), comminute_core::limits::MAX_TIME_POINTS)?;
            bounded_count(path, "dynamic.steps", d.steps.len(), comminute_core::limits::MAX_TIME_POINTS)?;
            let times_s = d
                .times_min
                .iter()
                .enumerate()
                .map(|(k, &t)| minutes(path, &format!("dynamic.times_min[{k}]"), t, true))
                .collect::<Result<Vec<_>, _>>()?;
            let mut steps = Vec::new();
            for (k, s) in d.steps.iter().enumerate() {
                let t = minutes(path, &format!("dynamic.steps[{k}].time_min"), s.time_min, true)?;
                let r = s.rate_t_per_h;
                if !(r.is_finite() && r >= 0.0) {
                    return Err(key_err(
                        path,
                        &format!("dynamic.steps[{k}].rate_t_per_h"),
                        format!("must be >= 0, got {r}"),
                    ));
                }
                steps.push((t, r / 3.6));
            }
            Some(DynamicSpec { times_s, steps, q_max_per_s: q })
        }
    };
    let circuit = match (raw.classifier, raw.circuit) {
        (None, None) => None,
        (Some(c), cfg) => {
            use comminute_pbm::circuit::CircuitConfiguration;
            use comminute_pbm::classifier::ClassifierCurve;
            let curve = match c {
                ClassifierToml::Whiten { d50c_mm, alpha, bypass } => ClassifierCurve::whiten(
                    check_positive(path, "classifier.whiten.d50c_mm", d50c_mm)? * 1e-3,
                    alpha,
                    bypass,
                ),
                ClassifierToml::Plitt { d50c_mm, m, bypass } => {
                    ClassifierCurve::plitt(check_positive(path, "classifier.plitt.d50c_mm", d50c_mm)? * 1e-3, m, bypass)
                }
            }
            .map_err(|e| key_err(path, "classifier", e.to_string()))?;
            let conf = match cfg.as_ref().map(|c| c.configuration.as_str()).unwrap_or("normal") {
                "normal" => CircuitConfiguration::Normal,
                "reverse" => CircuitConfiguration::Reverse,
                other => {
                    return Err(key_err(path, "circuit.configuration", format!("'{other}' is not normal or reverse")));
                }
            };
            Some((curve, conf))
        }
        (None, Some(_)) => {
            return Err(key_err(path, "circuit", "a circuit needs a [classifier.whiten] or [classifier.plitt] table"));
        }
    };
    Ok(ContinuousConfig { sieves, feed_fractions, feed_rate_kg_s, mill, breakage_label, dynamic, circuit })
}
