//! The configuration of `comminute simulate` and `comminute sweep`: a mill (run by DEM, or
//! collision spectra from files), a material, a feed and the mechanistic model's settings, in
//! the field's units. Every table rejects unknown keys; every invalid value is reported with its
//! dotted key. [`DEFAULT_SIMULATE_TOML`] is the embedded default (the CT13 lab mill grinding a
//! narrow size feed of the built-in copper ore).
//!
//! ```toml
//! version = 1
//! [mill]                       # DEM of the media (defaults: the 0.30 x 0.30 m lab mill)
//! diameter_m = 0.30
//! length_m = 0.30
//! speed_fraction = 0.68        # of critical, M-32
//! ball_filling = 0.30          # J
//! ball_mm = 25.0
//! liner = "square"             # or "smooth", or "trapezoid" (with lifter_face_angle_deg)
//! lifters = 8                  # bars, height and (top) width in mm
//! lifter_height_mm = 10.0
//! lifter_width_mm = 10.0       # or lifter_top_width_mm
//! # lifter_face_angle_deg = 60 # trapezoid bars: side face to shell tangent, (0, 90]
//! # ball_sizes_mm = [40, 30]   # `comminute dem run` only: a ball mix instead of ball_mm,
//! # ball_mass_fractions = [0.6, 0.4]  # by mass, summing to 1
//! # drum_stl = "drum.stl"     # `comminute dem run` only: an STL drum (relative to this file)
//! # periodic = true           # no end plates: a slice of an endless mill (analytic drum only)
//! # stl_scale_m_per_unit = 1.0  # in place of the liner: 1 for an STL in m, 0.001 in mm
//! rolling = "edem"             # edem | liggghts (cdt) | epsd2 | none
//! # dt_s = 7.5e-6             # time step (s); default 20 % of the Rayleigh time (M-37)
//! warmup_revolutions = 2.0
//! measure_revolutions = 3.0
//! # The same keys are the options of `comminute dem mill` (`--speed-fraction`, `--liner`,
//! # `--lifters`, ...), which set them; the values are checked by `MillSpec::check_keys`.
//! # [spectrum]                 # instead of DEM: spectra from another code
//! # ball_ball_csv = "bb.csv"   # columns energy_j,cumulative_fraction
//! # ball_ball_frequency_per_s = 13000
//! # ball_wall_csv = "bw.csv"
//! # ball_wall_frequency_per_s = 5000
//! # power_w = 110              # shell-torque power, for P/M
//! [material]
//! name = "copper_ore"          # built-in, or defined in `file` (or --materials)
//! [sieves]
//! top_mm = 7.9
//! ratio = 1.4308100657886194   # 13 classes, 7.9 mm to 75 um, + the sink
//! classes = 14
//! [feed]
//! monosize_class = 4
//! [holdup]
//! powder_filling = 1.0         # U: powder fills the ball-bed pores; or mass_kg = ...
//! [output]
//! times_min = [0.5, 1, 2, 4, 8, 15, 30]
//! ```

use std::path::{Path, PathBuf};

use comminute_core::SieveSeries;
use comminute_mechanistic::{BedCompression, Discretisation};
use serde::Deserialize;

use crate::error::IoError;
use crate::pbm_config::{FeedToml, SievesToml};
use crate::toml_util::{check_version, key_err, parse_toml, read_text};

/// The embedded default configuration of `comminute simulate`.
pub const DEFAULT_SIMULATE_TOML: &str = r#"# comminute simulate: embedded default.
# The CT13 lab mill (0.30 m x 0.30 m, 25 mm steel balls, J = 0.30, 68 % of critical, 8 square
# lifters 10 x 10 mm) grinding a narrow 2.70-1.89 mm feed of the built-in copper ore.
version = 1

[mill]
diameter_m = 0.30
length_m = 0.30
speed_fraction = 0.68
ball_filling = 0.30
ball_mm = 25.0
liner = "square"
lifters = 8
lifter_height_mm = 10.0
lifter_width_mm = 10.0
rolling = "edem"
warmup_revolutions = 2.0
measure_revolutions = 3.0

[material]
name = "copper_ore"

[sieves]
# 13 classes from 7.9-5.52 mm down to 0.107-0.075 mm, and the sink below 75 um.
top_mm = 7.9
ratio = 1.4308100657886194
classes = 14

[feed]
monosize_class = 4

[holdup]
powder_filling = 1.0

[output]
times_min = [0.5, 1, 2, 4, 8, 15, 30]
"#;

use comminute_dem::contact::RollingModel;
pub use comminute_dem::mill::LinerKind;
use comminute_dem::mill::{InvalidMillKey, Liner, MillSpec};

fn d_diameter() -> f64 {
    0.30
}
fn d_length() -> f64 {
    0.30
}
fn d_speed() -> f64 {
    0.68
}
fn d_filling() -> f64 {
    0.30
}
fn d_ball() -> f64 {
    25.0
}
fn d_liner() -> LinerKind {
    LinerKind::Square
}
fn d_lifters() -> usize {
    8
}
fn d_lifter_mm() -> f64 {
    10.0
}
fn d_rolling() -> RollingModel {
    RollingModel::Edem
}
fn d_warmup() -> f64 {
    2.0
}
fn d_measure() -> f64 {
    3.0
}
fn d_settle() -> f64 {
    0.6
}
fn d_restitution() -> f64 {
    0.35
}
fn d_mu_s() -> f64 {
    0.34
}
fn d_mu_r() -> f64 {
    0.28
}
fn d_cutoff() -> f64 {
    1e-4
}
fn d_stl_scale() -> f64 {
    1.0
}
fn is_unit_scale(s: &f64) -> bool {
    *s == 1.0
}
fn is_zero(s: &f64) -> bool {
    *s == 0.0
}

/// `[mill]`: the DEM mill, in the field's units.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MillToml {
    /// Inner diameter (m).
    #[serde(default = "d_diameter")]
    pub diameter_m: f64,
    /// Length (m).
    #[serde(default = "d_length")]
    pub length_m: f64,
    /// Speed as a fraction of critical (M-32).
    #[serde(default = "d_speed")]
    pub speed_fraction: f64,
    /// Ball filling J.
    #[serde(default = "d_filling")]
    pub ball_filling: f64,
    /// Ball diameter (mm) of a one-size charge.
    #[serde(default = "d_ball")]
    pub ball_mm: f64,
    /// A ball mix instead of `ball_mm` (`comminute dem run` only): the diameters (mm), with
    /// `ball_mass_fractions`; give one or the other, not both.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ball_sizes_mm: Option<Vec<f64>>,
    /// Mass fraction of each of `ball_sizes_mm` (positive, summing to 1 within 1e-9; never
    /// normalised). May be left out for one size.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ball_mass_fractions: Option<Vec<f64>>,
    /// Liner profile.
    #[serde(default = "d_liner")]
    pub liner: LinerKind,
    /// Number of lifter bars (square or trapezoid liner).
    #[serde(default = "d_lifters")]
    pub lifters: usize,
    /// Lifter height (mm).
    #[serde(default = "d_lifter_mm")]
    pub lifter_height_mm: f64,
    /// Lifter width (mm): the width of a square bar, the top width of a trapezoidal one (also
    /// read as `lifter_top_width_mm`).
    #[serde(default = "d_lifter_mm", alias = "lifter_top_width_mm")]
    pub lifter_width_mm: f64,
    /// Face angle of trapezoidal bars (degrees between a side face and the shell tangent, in
    /// (0, 90]; 90 = rectangular): needed with `liner = "trapezoid"`, 90 if given for square bars.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lifter_face_angle_deg: Option<f64>,
    /// Rolling friction model (`edem`, `liggghts`, `epsd2` or `none`).
    #[serde(default = "d_rolling", with = "crate::toml_util::rolling_model")]
    pub rolling: RollingModel,
    /// Time step (s); absent: 20 % of the Rayleigh time of the smallest ball (M-37).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_s: Option<f64>,
    /// Warm-up (revolutions).
    #[serde(default = "d_warmup")]
    pub warmup_revolutions: f64,
    /// Measuring window (revolutions).
    #[serde(default = "d_measure")]
    pub measure_revolutions: f64,
    /// Settling in the still drum (s).
    #[serde(default = "d_settle")]
    pub settle_s: f64,
    /// Coefficient of restitution.
    #[serde(default = "d_restitution")]
    pub restitution: f64,
    /// Static friction.
    #[serde(default = "d_mu_s")]
    pub mu_s: f64,
    /// Rolling friction.
    #[serde(default = "d_mu_r")]
    pub mu_r: f64,
    /// Spectrum cut-off (J).
    #[serde(default = "d_cutoff")]
    pub cutoff_j: f64,
    /// An STL drum (`comminute dem run` only) in place of the analytic shell, end plates and
    /// lifters: an ASCII or binary STL, axis +y through the origin, end plates at `y = 0` and
    /// `y = length_m` (the frame of the LIGGGHTS reference drums). As written, the path is
    /// relative to the config file; [`crate::dem_config::parse_dem_config`] resolves it
    /// against the config file's folder. The liner keys are then left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drum_stl: Option<PathBuf>,
    /// Metres per STL unit of `drum_stl` (1 for an STL in metres, 0.001 for one in mm).
    #[serde(default = "d_stl_scale", skip_serializing_if = "is_unit_scale")]
    pub stl_scale_m_per_unit: f64,
    /// Periodic along the axis: no end plates; the mill is a slice `length_m` long of an endless
    /// mill (no end-wall effects). Analytic drum only; the slice must be longer than about 2.2
    /// ball diameters.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub periodic: bool,
    /// The events of one pair that touch again within this many milliseconds of the end of the
    /// previous one are one event of the spectrum, their energies summed (a reading of what one
    /// collision is, to test against the published spectra; `comminute_dem::events::merge_chatter`).
    /// 0 (the default): every contact from touch to separation is an event (M-39).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub merge_chatter_ms: f64,
}

impl Default for MillToml {
    fn default() -> Self {
        parse_toml::<MillToml>(Path::new("<default>"), "").expect("all mill keys have defaults")
    }
}

/// The keys of `[mill]` that describe the analytic liner.
pub const LINER_KEYS: [&str; 6] =
    ["liner", "lifters", "lifter_height_mm", "lifter_width_mm", "lifter_top_width_mm", "lifter_face_angle_deg"];

impl MillToml {
    /// A `[mill]` table given as a TOML table rather than a file (the flags of `comminute dem
    /// mill`, each a key of the table): deserialised (absent keys take their defaults), every
    /// value checked ([`MillToml::validate`]) and the keys written checked against each other
    /// ([`MillToml::check_written`]), in the order of a configuration file's; `path` and `key` (e.g. `"mill"`) name it in errors. A relative
    /// `drum_stl` is kept as it is.
    pub fn from_table(path: &Path, key: &str, table: toml::Table) -> Result<MillToml, IoError> {
        let m: MillToml = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| key_err(path, key, e.message().to_string()))?;
        m.validate(path, key)?;
        m.check_written(path, key, &table)?;
        Ok(m)
    }

    /// Checks the keys written in the table (`table`, as the user wrote it: `ball_mm` and the
    /// liner keys have defaults, so whether they were given is read off the table itself):
    /// not both `ball_mm` and `ball_sizes_mm`; no liner key beside `drum_stl`; no bar dimension
    /// for a smooth liner.
    pub fn check_written(&self, path: &Path, key: &str, table: &toml::Table) -> Result<(), IoError> {
        if self.ball_sizes_mm.is_some() && table.contains_key("ball_mm") {
            return Err(key_err(
                path,
                &format!("{key}.ball_mm"),
                "give either ball_mm or ball_sizes_mm (a mix), not both",
            ));
        }
        if self.drum_stl.is_some()
            && let Some(k) = LINER_KEYS.iter().find(|k| table.contains_key(**k))
        {
            return Err(key_err(
                path,
                &format!("{key}.{k}"),
                "an STL drum (drum_stl) has its own shell and lifters: leave out the liner keys",
            ));
        }
        if self.liner == LinerKind::Smooth
            && let Some(k) = LINER_KEYS[1..].iter().find(|k| table.contains_key(**k))
        {
            return Err(key_err(
                path,
                &format!("{key}.{k}"),
                "a smooth liner has no lifter bars: leave out the lifter keys",
            ));
        }
        Ok(())
    }

    /// Checks every value (dotted key `key.<field>` in errors): the values of the mill through
    /// [`MillSpec::check_keys`] (the one check of a mill's values, which every run makes
    /// again), and here what only a table has: the liner's face angle against its kind, the
    /// ball mix's lists, the STL drum's keys and `merge_chatter_ms`.
    pub fn validate(&self, path: &Path, key: &str) -> Result<(), IoError> {
        if !(self.merge_chatter_ms.is_finite() && (0.0..=1000.0).contains(&self.merge_chatter_ms)) {
            return Err(key_err(
                path,
                &format!("{key}.merge_chatter_ms"),
                format!("must lie in [0, 1000] ms, got {}", self.merge_chatter_ms),
            ));
        }
        if !(self.stl_scale_m_per_unit.is_finite() && self.stl_scale_m_per_unit > 0.0) {
            return Err(key_err(
                path,
                &format!("{key}.stl_scale_m_per_unit"),
                format!("must be a positive number, got {}", self.stl_scale_m_per_unit),
            ));
        }
        if self.periodic && self.drum_stl.is_some() {
            return Err(key_err(
                path,
                &format!("{key}.periodic"),
                "a periodic mill runs the analytic drum (an STL drum's open ends are edges, not a continuing shell)",
            ));
        }
        if self.drum_stl.is_none() && self.stl_scale_m_per_unit != 1.0 {
            return Err(key_err(
                path,
                &format!("{key}.stl_scale_m_per_unit"),
                "is the scale of drum_stl, which is not given",
            ));
        }
        let angle_key = format!("{key}.lifter_face_angle_deg");
        match (self.liner, self.lifter_face_angle_deg) {
            (LinerKind::Trapezoid, None) => {
                return Err(key_err(path, &angle_key, "liner = \"trapezoid\" needs the face angle of its bars"));
            }
            (LinerKind::Square, Some(a)) if a != 90.0 => {
                return Err(key_err(
                    path,
                    &angle_key,
                    format!("square bars have 90-degree faces: for {a} degrees set liner = \"trapezoid\""),
                ));
            }
            (LinerKind::Smooth, Some(_)) => {
                return Err(key_err(path, &angle_key, "a smooth liner has no lifter bars"));
            }
            _ => {}
        }
        match (&self.ball_sizes_mm, &self.ball_mass_fractions) {
            (None, None) => {}
            (None, Some(_)) => {
                return Err(key_err(path, &format!("{key}.ball_mass_fractions"), "needs ball_sizes_mm"));
            }
            (Some(sizes), fractions) => {
                if sizes.is_empty() {
                    return Err(key_err(path, &format!("{key}.ball_sizes_mm"), "give at least one ball size"));
                }
                let fractions_key = format!("{key}.ball_mass_fractions");
                match fractions {
                    Some(f) if f.len() != sizes.len() => {
                        return Err(key_err(
                            path,
                            &fractions_key,
                            format!("has {} values for {} ball sizes", f.len(), sizes.len()),
                        ));
                    }
                    None if sizes.len() > 1 => {
                        return Err(key_err(path, &fractions_key, "is needed with several ball sizes"));
                    }
                    _ => {}
                }
            }
        }
        self.spec().check_keys().map_err(|e| mill_key_err(path, key, e))
    }

    /// The ball mix of `ball_sizes_mm` (m, mass fractions); empty for a one-size charge
    /// (`ball_mm`). Call after [`MillToml::validate`].
    pub fn ball_mix(&self) -> Vec<comminute_dem::mill::BallSize> {
        match &self.ball_sizes_mm {
            None => Vec::new(),
            Some(sizes) => {
                let fractions = self.ball_mass_fractions.clone().unwrap_or_else(|| vec![1.0; sizes.len()]);
                sizes
                    .iter()
                    .zip(&fractions)
                    .map(|(&d, &f)| comminute_dem::mill::BallSize { diameter_m: d * 1e-3, mass_fraction: f })
                    .collect()
            }
        }
    }

    /// The DEM mill of this table, in SI (the one place `[mill]` becomes a
    /// [`MillSpec`]; validated by [`MillToml::validate`]). The STL drum is read by the caller
    /// (`drum_mesh`, from `drum_stl` and `stl_scale_m_per_unit`), as are the threads and
    /// `allow_large`, which are not keys of the table.
    pub fn spec(&self) -> MillSpec {
        let (height_m, width_m) = (self.lifter_height_mm * 1e-3, self.lifter_width_mm * 1e-3);
        MillSpec {
            diameter_m: self.diameter_m,
            length_m: self.length_m,
            speed_fraction: self.speed_fraction,
            filling: self.ball_filling,
            ball_diameter_m: self.ball_mm * 1e-3,
            ball_sizes: self.ball_mix(),
            liner: match self.liner {
                LinerKind::Square => Liner::SquareLifters { count: self.lifters, height_m, width_m },
                LinerKind::Trapezoid => Liner::Lifters {
                    count: self.lifters,
                    height_m,
                    top_width_m: width_m,
                    face_angle_deg: self.lifter_face_angle_deg.unwrap_or(90.0),
                },
                LinerKind::Smooth => Liner::Smooth,
            },
            rolling: self.rolling,
            restitution: self.restitution,
            mu_s: self.mu_s,
            mu_r: self.mu_r,
            dt_s: self.dt_s,
            settle_s: self.settle_s,
            warmup_revolutions: self.warmup_revolutions,
            measure_revolutions: self.measure_revolutions,
            cutoff_j: self.cutoff_j,
            periodic: self.periodic,
            ..MillSpec::default()
        }
    }

    /// A stable text key of everything that changes the DEM result (for caching spectra).
    pub fn cache_key(&self) -> String {
        serde_json::to_string(self).expect("serialisable")
    }
}

/// A mill's invalid value ([`MillSpec::check_keys`]) as the error of the table `key` in the
/// file `path`: `FILE: key.field = value: why`.
pub fn mill_key_err(path: &Path, key: &str, e: InvalidMillKey) -> IoError {
    crate::toml_util::value_err(path, &format!("{key}.{}", e.key), e.value, e.message)
}

/// `[spectrum]`: spectra from files instead of DEM.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpectrumToml {
    /// Ball-ball spectrum CSV (`energy_j,cumulative_fraction`), relative to the config file.
    pub ball_ball_csv: Option<PathBuf>,
    /// Ball-ball collisions per second above the table's first energy.
    pub ball_ball_frequency_per_s: Option<f64>,
    /// Ball-wall spectrum CSV.
    pub ball_wall_csv: Option<PathBuf>,
    /// Ball-wall collisions per second.
    pub ball_wall_frequency_per_s: Option<f64>,
    /// Shell-torque power of the mill (W), for the specific power P/M.
    pub power_w: Option<f64>,
    /// Sub-intervals per decade when refining the tables (0 = use the rows as bins).
    #[serde(default)]
    pub bins_per_decade: usize,
}

/// `[material]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialRefToml {
    /// Material name.
    pub name: String,
    /// A material TOML file defining it (relative to the config file).
    pub file: Option<PathBuf>,
}

/// `[holdup]`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldupToml {
    /// Powder filling U (fraction of the ball-bed pores filled).
    pub powder_filling: Option<f64>,
    /// Powder mass (kg).
    pub mass_kg: Option<f64>,
}

fn d_young() -> f64 {
    210.0
}
fn d_poisson() -> f64 {
    0.3
}

/// `[capture]`: elastic properties of the grinding media for the capture model (M-42).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureToml {
    /// Young's modulus (GPa) of balls and liner (real steel: 210).
    #[serde(default = "d_young")]
    pub young_gpa: f64,
    /// Poisson ratio (0.3).
    #[serde(default = "d_poisson")]
    pub poisson: f64,
}

impl Default for CaptureToml {
    fn default() -> Self {
        Self { young_gpa: d_young(), poisson: d_poisson() }
    }
}

fn d_true() -> bool {
    true
}

/// `[model]`: switches of the mechanistic model.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelToml {
    /// Damage of survivors (M-14, M-41).
    #[serde(default = "d_true")]
    pub damage: bool,
    /// Surface breakage (M-8).
    #[serde(default = "d_true")]
    pub surface_breakage: bool,
    /// Surface-breakage fraction per stressing event (M-40a); default: the material's `kappa`.
    pub kappa: Option<f64>,
}

impl Default for ModelToml {
    fn default() -> Self {
        Self { damage: true, surface_breakage: true, kappa: None }
    }
}

fn d_bins() -> usize {
    10
}

/// `[numerics]`: the discretisation (absent keys keep the defaults of
/// [`Discretisation`]).
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsToml {
    /// Spectrum bins per decade of collision energy (DEM spectra); default 10.
    pub bins_per_decade: Option<usize>,
    /// Energy-grid nodes per sigma.
    pub nodes_per_sigma: Option<f64>,
    /// Grid span below the median (sigmas).
    pub sigmas_below: Option<f64>,
    /// Grid span above the median (sigmas).
    pub sigmas_above: Option<f64>,
    /// t10 nodes of the breakage-function table.
    pub t10_nodes: Option<usize>,
    /// Relative tolerance of the time integration.
    pub rtol: Option<f64>,
    /// Absolute tolerance (mass fractions).
    pub atol: Option<f64>,
    /// Largest time step (s).
    pub max_step_s: Option<f64>,
}

impl NumericsToml {
    fn discretisation(&self) -> Discretisation {
        let d = Discretisation::default();
        Discretisation {
            nodes_per_sigma: self.nodes_per_sigma.unwrap_or(d.nodes_per_sigma),
            sigmas_below: self.sigmas_below.unwrap_or(d.sigmas_below),
            sigmas_above: self.sigmas_above.unwrap_or(d.sigmas_above),
            t10_nodes: self.t10_nodes.unwrap_or(d.t10_nodes),
            rtol: self.rtol.unwrap_or(d.rtol),
            atol: self.atol.unwrap_or(d.atol),
            max_step_s: self.max_step_s.unwrap_or(d.max_step_s),
        }
    }
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimOutputToml {
    /// Grinding times for the product size distributions (min).
    pub times_min: Vec<f64>,
}

/// `[sweep]`: a grid of mill conditions and materials (Cartesian product). An absent list
/// keeps the `[mill]` / `[material]` value.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepToml {
    /// Speeds (fractions of critical).
    pub speed_fraction: Option<Vec<f64>>,
    /// Ball fillings J.
    pub ball_filling: Option<Vec<f64>>,
    /// Mill diameters (m); the length scales with the diameter.
    pub diameter_m: Option<Vec<f64>>,
    /// Ball sizes (mm).
    pub ball_mm: Option<Vec<f64>>,
    /// Liner profiles.
    pub liner: Option<Vec<LinerKind>>,
    /// Materials (names).
    pub material: Option<Vec<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SimulateToml {
    version: u32,
    #[serde(default)]
    mill: Option<MillToml>,
    spectrum: Option<SpectrumToml>,
    material: MaterialRefToml,
    sieves: SievesToml,
    feed: FeedToml,
    holdup: HoldupToml,
    #[serde(default)]
    capture: CaptureToml,
    #[serde(default)]
    bed: Option<BedCompression>,
    #[serde(default)]
    model: ModelToml,
    #[serde(default)]
    numerics: NumericsToml,
    output: SimOutputToml,
    sweep: Option<SweepToml>,
}

/// Where the collision environment comes from.
#[derive(Debug, Clone)]
pub enum EnvironmentSource {
    /// DEM of this mill.
    Dem,
    /// Tables from files (paths resolved against the config file's folder).
    Tables {
        /// `(csv, frequency)` of ball-ball collisions.
        ball_ball: Option<(PathBuf, f64)>,
        /// `(csv, frequency)` of ball-wall collisions.
        ball_wall: Option<(PathBuf, f64)>,
        /// Shell power (W), if known.
        power_w: Option<f64>,
        /// Refinement (sub-intervals per decade).
        bins_per_decade: usize,
    },
}

/// A validated `simulate` configuration (SI inside, except where a field's name says).
#[derive(Debug, Clone)]
pub struct SimulateConfig {
    /// The file (or `<default>`).
    pub path: PathBuf,
    /// The mill.
    pub mill: MillToml,
    /// The source of the spectra.
    pub environment: EnvironmentSource,
    /// Material name.
    pub material: String,
    /// Material file, resolved.
    pub material_file: Option<PathBuf>,
    /// Sieve series.
    pub sieves: SieveSeries,
    /// Feed retained fractions (sink last).
    pub feed: Vec<f64>,
    /// Powder filling U, when the hold-up comes from the fillings.
    pub powder_filling: Option<f64>,
    /// Powder mass (kg), when given.
    pub holdup_kg: Option<f64>,
    /// Media elastic properties (Pa, -) for capture.
    pub young_pa: f64,
    /// Poisson ratio for capture.
    pub poisson: f64,
    /// Bed compression parameters (M-42).
    pub bed: BedCompression,
    /// Damage switch.
    pub damage: bool,
    /// Surface breakage switch.
    pub surface_breakage: bool,
    /// Surface-breakage fraction per stressing event (`None`: the material's `kappa`, M-40a).
    pub kappa: Option<f64>,
    /// Spectrum bins per decade.
    pub bins_per_decade: usize,
    /// Discretisation.
    pub discretisation: Discretisation,
    /// Output times (s).
    pub times_s: Vec<f64>,
    /// The sweep grid, if any.
    pub sweep: Option<SweepToml>,
    /// The configuration text (for reports).
    pub text: String,
}

/// Reads and validates a `simulate` configuration file.
pub fn read_simulate_config(path: &Path) -> Result<SimulateConfig, IoError> {
    let text = read_text(path)?;
    parse_simulate_config(path, &text)
}

/// Parses and validates a `simulate` configuration; relative file names are resolved against
/// the folder of `path`.
pub fn parse_simulate_config(path: &Path, text: &str) -> Result<SimulateConfig, IoError> {
    let raw: SimulateToml = parse_toml(path, text)?;
    check_version(path, raw.version)?;
    let resolve = |p: &PathBuf| crate::toml_util::relative_to(path, p);
    let mill = raw.mill.clone().unwrap_or_default();
    mill.validate(path, "mill")?;
    let table: toml::Table = parse_toml(path, text)?;
    if let Some(t) = table.get("mill").and_then(toml::Value::as_table) {
        mill.check_written(path, "mill", t)?;
    }
    if mill.ball_sizes_mm.is_some() {
        return Err(key_err(
            path,
            "mill.ball_sizes_mm",
            "the mechanistic model takes one ball size (ball_mm) in this version; run ball mixes with `comminute dem run`",
        ));
    }
    if mill.drum_stl.is_some() {
        return Err(key_err(
            path,
            "mill.drum_stl",
            "the mechanistic model runs the analytic drum in this version; run STL drums with `comminute dem run`",
        ));
    }
    let environment = match &raw.spectrum {
        None => EnvironmentSource::Dem,
        Some(s) => {
            let pair = |csv: &Option<PathBuf>, f: Option<f64>, k: &str| -> Result<Option<(PathBuf, f64)>, IoError> {
                match (csv, f) {
                    (None, None) => Ok(None),
                    (Some(c), Some(f)) if f.is_finite() && f >= 0.0 => Ok(Some((resolve(c), f))),
                    (Some(_), Some(f)) => Err(key_err(
                        path,
                        &format!("spectrum.{k}_frequency_per_s"),
                        format!("must be a frequency >= 0, got {f}"),
                    )),
                    (Some(_), None) => {
                        Err(key_err(path, &format!("spectrum.{k}_frequency_per_s"), "is needed with the table"))
                    }
                    (None, Some(_)) => Err(key_err(path, &format!("spectrum.{k}_csv"), "is needed with the frequency")),
                }
            };
            let ball_ball = pair(&s.ball_ball_csv, s.ball_ball_frequency_per_s, "ball_ball")?;
            let ball_wall = pair(&s.ball_wall_csv, s.ball_wall_frequency_per_s, "ball_wall")?;
            if ball_ball.is_none() && ball_wall.is_none() {
                return Err(key_err(
                    path,
                    "spectrum",
                    "give ball_ball_csv and/or ball_wall_csv with their frequencies",
                ));
            }
            if let Some(p) = s.power_w
                && !(p.is_finite() && p > 0.0)
            {
                return Err(key_err(path, "spectrum.power_w", format!("must be positive, got {p}")));
            }
            crate::toml_util::bounded_count(
                path,
                "spectrum.bins_per_decade",
                s.bins_per_decade,
                comminute_core::limits::MAX_BINS_PER_DECADE,
            )?;
            EnvironmentSource::Tables { ball_ball, ball_wall, power_w: s.power_w, bins_per_decade: s.bins_per_decade }
        }
    };
    let sieves = raw.sieves.build(path, "sieves")?;
    let feed = raw.feed.fractions(path, "feed", sieves.n_classes())?;
    let (powder_filling, holdup_kg) = match (raw.holdup.powder_filling, raw.holdup.mass_kg) {
        (Some(u), None) if u.is_finite() && u > 0.0 && u <= 3.0 => (Some(u), None),
        (Some(u), None) => return Err(key_err(path, "holdup.powder_filling", format!("must lie in (0, 3], got {u}"))),
        (None, Some(m)) if m.is_finite() && m > 0.0 => (None, Some(m)),
        (None, Some(m)) => return Err(key_err(path, "holdup.mass_kg", format!("must be positive, got {m}"))),
        _ => return Err(key_err(path, "holdup", "give either powder_filling or mass_kg")),
    };
    if !(raw.capture.young_gpa.is_finite() && raw.capture.young_gpa > 0.0) {
        return Err(key_err(path, "capture.young_gpa", format!("must be positive, got {}", raw.capture.young_gpa)));
    }
    if !(raw.capture.poisson > -1.0 && raw.capture.poisson < 0.5) {
        return Err(key_err(path, "capture.poisson", format!("must lie in (-1, 0.5), got {}", raw.capture.poisson)));
    }
    let bed = raw.bed.unwrap_or_default();
    for (k, v) in [("bed.a_c", bed.a_c), ("bed.b_c", bed.b_c), ("bed.c", bed.c)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(key_err(path, k, format!("must be positive, got {v}")));
        }
    }
    let d = raw.numerics.discretisation();
    for (k, v) in [
        ("numerics.nodes_per_sigma", d.nodes_per_sigma),
        ("numerics.sigmas_below", d.sigmas_below),
        ("numerics.sigmas_above", d.sigmas_above),
        ("numerics.rtol", d.rtol),
        ("numerics.atol", d.atol),
        ("numerics.max_step_s", d.max_step_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(key_err(path, k, format!("must be positive, got {v}")));
        }
    }
    if d.t10_nodes < 4 {
        return Err(key_err(path, "numerics.t10_nodes", "must be at least 4"));
    }
    let bins_per_decade = raw.numerics.bins_per_decade.unwrap_or(d_bins());
    if bins_per_decade == 0 {
        return Err(key_err(path, "numerics.bins_per_decade", "must be at least 1"));
    }
    crate::toml_util::bounded_count(
        path,
        "numerics.bins_per_decade",
        bins_per_decade,
        comminute_core::limits::MAX_BINS_PER_DECADE,
    )?;
    crate::toml_util::bounded_count(
        path,
        "output.times_min",
        raw.output.times_min.len(),
        comminute_core::limits::MAX_TIME_POINTS,
    )?;
    if raw.output.times_min.is_empty() {
        return Err(key_err(path, "output.times_min", "give at least one time"));
    }
    for (k, &t) in raw.output.times_min.iter().enumerate() {
        if !(t.is_finite() && t > 0.0) || (k > 0 && t <= raw.output.times_min[k - 1]) {
            return Err(key_err(
                path,
                &format!("output.times_min[{k}]"),
                format!("times must be positive and increasing, got {t}"),
            ));
        }
    }
    if let Some(k) = raw.model.kappa
        && !(k.is_finite() && (0.0..=1.0).contains(&k))
    {
        return Err(key_err(path, "model.kappa", format!("must lie in [0, 1], got {k}")));
    }
    if let Some(sw) = &raw.sweep {
        validate_sweep(path, sw, &mill)?;
    }
    Ok(SimulateConfig {
        path: path.to_path_buf(),
        mill,
        environment,
        material: raw.material.name.clone(),
        material_file: raw.material.file.as_ref().map(resolve),
        sieves,
        feed,
        powder_filling,
        holdup_kg,
        young_pa: raw.capture.young_gpa * 1e9,
        poisson: raw.capture.poisson,
        bed,
        damage: raw.model.damage,
        surface_breakage: raw.model.surface_breakage,
        kappa: raw.model.kappa,
        bins_per_decade,
        discretisation: d,
        times_s: raw.output.times_min.iter().map(|t| t * 60.0).collect(),
        sweep: raw.sweep,
        text: text.to_string(),
    })
}

fn validate_sweep(path: &Path, sw: &SweepToml, mill: &MillToml) -> Result<(), IoError> {
    // The speeds and fillings by the mill's own check, each in the reference mill.
    type Set = fn(&mut MillSpec, f64);
    let lists: [(&str, &Option<Vec<f64>>, Set); 2] = [
        ("speed_fraction", &sw.speed_fraction, |m, v| m.speed_fraction = v),
        ("ball_filling", &sw.ball_filling, |m, v| m.filling = v),
    ];
    for (k, list, set) in lists {
        for (i, &x) in list.iter().flatten().enumerate() {
            let mut spec = mill.spec();
            set(&mut spec, x);
            if let Err(e) = spec.check_keys() {
                return Err(crate::toml_util::value_err(path, &format!("sweep.{k}[{i}]"), e.value, e.message));
            }
        }
    }
    let check = |k: &str, v: &Option<Vec<f64>>, lo: f64, hi: f64| -> Result<(), IoError> {
        if let Some(list) = v {
            if list.is_empty() {
                return Err(key_err(path, &format!("sweep.{k}"), "must not be empty"));
            }
            for (i, &x) in list.iter().enumerate() {
                if !(x.is_finite() && x > lo && x < hi) {
                    return Err(key_err(
                        path,
                        &format!("sweep.{k}[{i}]"),
                        format!("must lie in ({lo}, {hi}), got {x}"),
                    ));
                }
            }
        }
        Ok(())
    };
    check("speed_fraction", &sw.speed_fraction, f64::NEG_INFINITY, f64::INFINITY)?;
    check("ball_filling", &sw.ball_filling, f64::NEG_INFINITY, f64::INFINITY)?;
    check("diameter_m", &sw.diameter_m, 0.0, 20.0)?;
    check("ball_mm", &sw.ball_mm, 0.0, 200.0)?;
    if sw.liner.as_ref().is_some_and(|l| l.is_empty()) {
        return Err(key_err(path, "sweep.liner", "must not be empty"));
    }
    if sw.material.as_ref().is_some_and(|l| l.is_empty()) {
        return Err(key_err(path, "sweep.material", "must not be empty"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_parses() {
        let c = parse_simulate_config(Path::new("<default>"), DEFAULT_SIMULATE_TOML).unwrap();
        assert_eq!(c.sieves.n_classes(), 14);
        assert!((c.sieves.sizes()[13] - 75e-6).abs() < 1e-9, "{:?}", c.sieves.sizes());
        assert_eq!(c.feed[3], 1.0);
        assert_eq!(c.times_s.len(), 7);
        assert!(matches!(c.environment, EnvironmentSource::Dem));
        assert_eq!(c.mill, MillToml::default());
        assert_eq!(c.powder_filling, Some(1.0));
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            (DEFAULT_SIMULATE_TOML.replace("speed_fraction = 0.68", "speed_fraction = -0.68"), "mill.speed_fraction"),
            (DEFAULT_SIMULATE_TOML.replace("powder_filling = 1.0", "powder_filling = 0"), "holdup.powder_filling"),
            (DEFAULT_SIMULATE_TOML.replace("monosize_class = 4", "monosize_class = 14"), "feed.monosize_class"),
            (DEFAULT_SIMULATE_TOML.replace("times_min = [0.5, 1,", "times_min = [1, 0.5,"), "output.times_min[1]"),
            (DEFAULT_SIMULATE_TOML.replace("ball_mm = 25.0", "ball_mm = 25.0\nballs_mm = 3"), "balls_mm"),
            (DEFAULT_SIMULATE_TOML.replace("[output]", "[numerics]\nrtol = -1\n[output]"), "numerics.rtol"),
            // Ball mixes are for `dem run` (the mechanistic model takes one ball size).
            (DEFAULT_SIMULATE_TOML.replace("ball_mm = 25.0", "ball_sizes_mm = [25]"), "mill.ball_sizes_mm"),
            (
                DEFAULT_SIMULATE_TOML.replace("liner = \"square\"", "liner = \"trapezoid\""),
                "mill.lifter_face_angle_deg",
            ),
        ];
        for (text, key) in cases {
            let e = parse_simulate_config(Path::new("c.toml"), &text).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("c.toml"), "{key}: {e}");
        }
    }

    #[test]
    fn spectrum_tables_resolve_relative_to_the_file() {
        let text = DEFAULT_SIMULATE_TOML.replace(
            "[material]",
            "[spectrum]\nball_ball_csv = \"bb.csv\"\nball_ball_frequency_per_s = 100\n\n[material]",
        );
        let c = parse_simulate_config(Path::new("/data/run/c.toml"), &text).unwrap();
        match c.environment {
            EnvironmentSource::Tables { ball_ball: Some((p, f)), ball_wall: None, .. } => {
                assert_eq!(p, Path::new("/data/run/bb.csv"));
                assert_eq!(f, 100.0);
            }
            other => panic!("{other:?}"),
        }
        let bad = text.replace("ball_ball_frequency_per_s = 100\n", "");
        let e = parse_simulate_config(Path::new("c.toml"), &bad).unwrap_err().to_string();
        assert!(e.contains("spectrum.ball_ball_frequency_per_s"), "{e}");
    }
}
