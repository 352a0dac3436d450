//! The configuration of `comminute dem run`: either a standard mill (`[mill]`, the table of
//! `comminute simulate`) or a free-form scene of listed particles and planes. Units are in the
//! field names; unknown keys are errors; invalid values are reported with their dotted key.
//!
//! A mill may have trapezoidal lifters and a ball mix (see `examples/dem-mill-mix.toml`):
//!
//! ```toml
//! version = 1
//! [mill]
//! ball_sizes_mm = [40, 30, 20]          # instead of ball_mm
//! ball_mass_fractions = [0.3, 0.4, 0.3] # positive, summing to 1 within 1e-9
//! liner = "trapezoid"                   # square | smooth | trapezoid
//! lifters = 8
//! lifter_height_mm = 10
//! lifter_top_width_mm = 10              # or lifter_width_mm
//! lifter_face_angle_deg = 60            # side face to shell tangent, (0, 90]
//! ```
//!
//! or an STL drum in place of the analytic shell and lifters (`drum_stl`, relative to the config
//! file; axis +y through the origin, end plates at `y = 0` and `y = length_m`; no liner keys;
//! with or without an `[ore]` charge):
//!
//! ```toml
//! version = 1
//! [mill]
//! drum_stl = "meshes/mill_D300_L300_8sq10.stl"
//! stl_scale_m_per_unit = 1.0            # 0.001 for an STL in mm
//! ```
//!
//! `periodic = true` in `[mill]` takes the end plates away and makes the analytic drum a slice
//! `length_m` long of an endless mill, repeated along its axis (no end-wall effects; not with
//! `drum_stl`). With an `[ore]` charge the ore breaks in the slice too: progeny born at one end
//! of the slice meet the particles at the other through the boundary.
//!
//! A mill with an ore charge that breaks in the DEM (batch grinding; the `[ore]` keys are in
//! [`crate::ore_config`], see `examples/dem-ore-mill.toml`):
//!
//! ```toml
//! version = 1
//! [mill]
//! diameter_m = 0.15
//! [ore]
//! material = "copper_ore"
//! king_alpha = 0.8
//! feed_sizes_mm = [6.0]
//! feed_mass_fractions = [1.0]
//! powder_filling = 0.6
//! cutoff_mm = 1.5
//! grind_s = 0.5
//! ```
//!
//! A scene:
//!
//! ```toml
//! version = 1
//! [run]
//! duration_s = 0.002
//! dt_s = 1.5e-6              # or dt_fraction = 0.2 (of the Rayleigh time of the smallest particle)
//! gravity_m_s2 = [0, 0, 0]
//! # max_overlap_fraction = 0.1 # a contact overlapping more (of the smaller radius) stops the run
//! [contact]
//! restitution = 0.35
//! mu_s = 0.0
//! mu_r = 0.0
//! rolling = "none"           # edem | liggghts (cdt) | epsd2 | none
//! [particle_material]
//! shear_modulus_gpa = 10.0   # or young_gpa
//! poisson = 0.3
//! density_kg_m3 = 7800
//! [[particle]]
//! diameter_mm = 25
//! position_m = [-0.013, 0, 0]
//! velocity_m_s = [0.5, 0, 0]
//! [[particle]]
//! diameter_mm = 25
//! position_m = [0.013, 0, 0]
//! velocity_m_s = [-0.5, 0, 0]
//! ```
//!
//! A scene's walls are `[[plane]]` tables (`point_m`, `normal`, `velocity_m_s`: a translating
//! plane passes through `point_m + velocity_m_s t` at time `t`) and `[[mesh]]` tables: a triangle
//! mesh read from STL (`stl`, relative to the config file; `stl_scale_m_per_unit`, 0.001 for an
//! STL in mm), its origin at `offset_m` at time 0 and translating at `velocity_m_s`
//! (`examples/dem-chute.toml`). `[breakage]` lets particles break ([`SceneBreakageToml`]).

use std::path::Path;

use comminute_dem::contact::{ElasticMaterial, NormalModel, RollingModel};
use comminute_dem::mesh::{MeshMotion, MeshWall, TriMesh};
use comminute_dem::scene::{ParticleSpec, SceneBreakage, SceneSpec};
use comminute_dem::walls::Plane;
use glam::DVec3;
use serde::Deserialize;

use crate::error::IoError;
use crate::simulate_config::MillToml;
use crate::toml_util::{check_version, key_err, parse_toml, read_text};

fn d_fraction() -> f64 {
    0.2
}
fn d_cutoff() -> f64 {
    1e-4
}
fn d_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn d_threads() -> usize {
    1
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunToml {
    /// Simulated time (s).
    pub duration_s: f64,
    /// Time step (s).
    pub dt_s: Option<f64>,
    /// Fraction of the Rayleigh time when `dt_s` is absent.
    #[serde(default = "d_fraction")]
    pub dt_fraction: f64,
    /// Start of the measuring window (s).
    #[serde(default)]
    pub measure_from_s: f64,
    /// Spectrum cut-off (J).
    #[serde(default = "d_cutoff")]
    pub cutoff_j: f64,
    /// Gravity (m/s2).
    #[serde(deserialize_with = "crate::toml_util::vec3", default = "d_gravity")]
    pub gravity_m_s2: [f64; 3],
    /// Threads.
    #[serde(default = "d_threads")]
    pub threads: usize,
    /// The largest overlap of a contact before the run stops, as a fraction of the smaller
    /// radius (default 0.1).
    #[serde(default = "d_max_overlap")]
    pub max_overlap_fraction: f64,
}

fn d_max_overlap() -> f64 {
    comminute_dem::world::DEFAULT_MAX_OVERLAP_FRACTION
}

/// Contact law.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModelToml {
    /// Hertz-Mindlin (M-35).
    #[default]
    HertzMindlin,
    /// Linear spring-dashpot (M-34).
    Linear,
}

fn d_e() -> f64 {
    0.35
}
fn d_mu_s() -> f64 {
    0.34
}
fn d_mu_r() -> f64 {
    0.28
}
fn d_rolling() -> RollingModel {
    RollingModel::Edem
}

/// `[contact]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactToml {
    /// Contact law.
    #[serde(default)]
    pub model: ContactModelToml,
    /// Normal stiffness (N/m), linear model.
    pub kn_n_per_m: Option<f64>,
    /// Tangential stiffness (N/m), linear model.
    pub kt_n_per_m: Option<f64>,
    /// Restitution.
    #[serde(default = "d_e")]
    pub restitution: f64,
    /// Static friction.
    #[serde(default = "d_mu_s")]
    pub mu_s: f64,
    /// Rolling friction.
    #[serde(default = "d_mu_r")]
    pub mu_r: f64,
    /// Rolling model (`edem`, `liggghts`, `epsd2` or `none`).
    #[serde(default = "d_rolling", with = "crate::toml_util::rolling_model")]
    pub rolling: RollingModel,
    /// Clip the normal force at zero.
    #[serde(default)]
    pub clip_normal: bool,
}

/// An elastic material.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElasticToml {
    /// Young's modulus (GPa).
    pub young_gpa: Option<f64>,
    /// Shear modulus (GPa).
    pub shear_modulus_gpa: Option<f64>,
    /// Poisson ratio.
    pub poisson: f64,
    /// Density (kg/m3).
    pub density_kg_m3: f64,
}

impl ElasticToml {
    fn build(&self, path: &Path, key: &str) -> Result<ElasticMaterial, IoError> {
        let m = match (self.young_gpa, self.shear_modulus_gpa) {
            (Some(e), None) => {
                ElasticMaterial { young_pa: e * 1e9, poisson: self.poisson, density_kg_m3: self.density_kg_m3 }
            }
            (None, Some(g)) => ElasticMaterial::from_shear_modulus(g * 1e9, self.poisson, self.density_kg_m3),
            _ => return Err(key_err(path, key, "give either young_gpa or shear_modulus_gpa")),
        };
        m.validate().map_err(|e| key_err(path, key, e.to_string()))?;
        Ok(m)
    }
}

/// `[[material]]`: a further particle material, by name.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedMaterialToml {
    /// Name used by `[[particle]] material` and `[[pair]]`.
    pub name: String,
    /// Young's modulus (GPa).
    pub young_gpa: Option<f64>,
    /// Shear modulus (GPa).
    pub shear_modulus_gpa: Option<f64>,
    /// Poisson ratio.
    pub poisson: f64,
    /// Density (kg/m3).
    pub density_kg_m3: f64,
}

/// `[[pair]]`: restitution and friction of one pair of materials (`"particle"` is
/// `[particle_material]`, `"wall"` the walls) that differ from `[contact]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairToml {
    /// First material.
    pub a: String,
    /// Second material (or `"wall"`).
    pub b: String,
    /// Restitution (default: `[contact]`).
    pub restitution: Option<f64>,
    /// Static friction (default: `[contact]`).
    pub mu_s: Option<f64>,
    /// Rolling friction (default: `[contact]`).
    pub mu_r: Option<f64>,
}

/// `[[particle]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleToml {
    /// Material name (default `"particle"`, the `[particle_material]`).
    pub material: Option<String>,
    /// Diameter (mm).
    pub diameter_mm: f64,
    /// Centre (m).
    #[serde(deserialize_with = "crate::toml_util::vec3")]
    pub position_m: [f64; 3],
    /// Velocity (m/s).
    #[serde(deserialize_with = "crate::toml_util::vec3", default)]
    pub velocity_m_s: [f64; 3],
    /// Angular velocity (rad/s).
    #[serde(deserialize_with = "crate::toml_util::vec3", default)]
    pub omega_rad_s: [f64; 3],
}

/// `[breakage]` of a scene: the particles of the listed materials break (the model of
/// [`comminute_dem::breakage`]; the material keys are those of a mill's `[ore]`,
/// [`crate::ore_config`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneBreakageToml {
    /// The scene materials that break (`"particle"` or `[[material]]` names; default
    /// `["particle"]`).
    pub materials: Option<Vec<String>>,
    /// Breakage material name (fracture energies, damage, t10, alpha).
    pub material: String,
    /// A material TOML file defining it (relative to the config file).
    pub material_file: Option<std::path::PathBuf>,
    /// t10 model.
    #[serde(default)]
    pub t10: crate::ore_config::T10Toml,
    /// JK A, b with `t10 = "jk"`.
    pub jk: Option<crate::dwt_config::JkToml>,
    /// King's alpha.
    pub king_alpha: Option<f64>,
    /// Factor on the material's E_inf.
    pub fracture_energy_scale: Option<f64>,
    /// Breakage criterion.
    #[serde(default)]
    pub criterion: crate::dwt_config::CriterionToml,
    /// Threshold of `criterion = "specific_energy"` (J/kg).
    pub threshold_j_kg: Option<f64>,
    /// Progeny cut-off (mm).
    pub cutoff_mm: f64,
    /// Progeny classes per octave (default 4).
    pub classes_per_octave: Option<usize>,
    /// Placement tries (default 10).
    pub placement_tries: Option<usize>,
    /// Seed (default 1).
    pub seed: Option<u64>,
    /// Sieves of the reported products (mm; default: a sqrt(2) series from the largest
    /// breakable particle down to the cut-off).
    pub sieves_mm: Option<Vec<f64>>,
}

/// A scene's `[breakage]`, its materials resolved to the scene's indices; the breakage material
/// is looked up by [`SceneBreakageConfig::resolve`] (it may come from the command's
/// `--materials`).
#[derive(Debug, Clone)]
pub struct SceneBreakageConfig {
    toml: SceneBreakageToml,
    materials: Vec<u32>,
}

impl SceneBreakageConfig {
    /// The breakage of `scene`; `path` names the config in errors and is the base of a relative
    /// `material_file`; the breakage material is looked up in `materials`.
    pub fn resolve(
        &self,
        path: &Path,
        scene: &SceneSpec,
        materials: &crate::materials::MaterialLibrary,
    ) -> Result<SceneBreakage, IoError> {
        let b = &self.toml;
        let keys = crate::ore_config::OreModelKeys {
            material: &b.material,
            material_file: b.material_file.as_deref(),
            t10: b.t10,
            jk: b.jk,
            king_alpha: b.king_alpha,
            fracture_energy_scale: b.fracture_energy_scale,
            criterion: b.criterion,
            threshold_j_kg: b.threshold_j_kg,
        };
        let ore = crate::ore_config::ore_model(path, "breakage", &keys, materials)?;
        let cutoff_m = 1e-3 * crate::dwt_config::positive(path, "breakage.cutoff_mm", b.cutoff_mm)?;
        let breakable: Vec<f64> =
            scene.particles.iter().filter(|p| self.materials.contains(&p.material)).map(|p| 2.0 * p.radius_m).collect();
        let Some(d_max) = breakable.iter().copied().reduce(f64::max) else {
            return Err(key_err(path, "breakage.materials", "no [[particle]] is of a breakable material"));
        };
        let d_min = breakable.iter().copied().fold(f64::INFINITY, f64::min);
        if cutoff_m >= d_min {
            return Err(key_err(
                path,
                "breakage.cutoff_mm",
                format!("must lie below the smallest breakable particle ({} mm)", d_min * 1e3),
            ));
        }
        let sieves_m = match &b.sieves_mm {
            Some(v) => crate::ore_config::sieves_m(path, "breakage", v)?,
            None => crate::ore_config::sqrt2_sieves(d_max, cutoff_m),
        };
        let classes_per_octave = b.classes_per_octave.unwrap_or(4);
        if classes_per_octave == 0 {
            return Err(key_err(path, "breakage.classes_per_octave", "must be at least 1"));
        }
        Ok(SceneBreakage {
            ore,
            materials: self.materials.clone(),
            cutoff_diameter_m: cutoff_m,
            classes_per_octave,
            placement_tries: b.placement_tries.unwrap_or(10),
            seed: b.seed.unwrap_or(1),
            sieves_m,
        })
    }
}

/// `[[mesh]]` of a scene: a triangle mesh read from STL, fixed or translating.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneMeshToml {
    /// The STL file (ASCII or binary), relative to the config file.
    pub stl: std::path::PathBuf,
    /// Metres per STL unit (0.001 for an STL in mm).
    #[serde(default = "d_one")]
    pub stl_scale_m_per_unit: f64,
    /// Where the mesh's own origin lies at time 0 (m).
    #[serde(deserialize_with = "crate::toml_util::vec3", default)]
    pub offset_m: [f64; 3],
    /// Translation velocity (m/s).
    #[serde(deserialize_with = "crate::toml_util::vec3", default)]
    pub velocity_m_s: [f64; 3],
}

fn d_one() -> f64 {
    1.0
}

/// `[[plane]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneToml {
    /// A point of the plane (m).
    #[serde(deserialize_with = "crate::toml_util::vec3")]
    pub point_m: [f64; 3],
    /// Normal, towards the particles.
    #[serde(deserialize_with = "crate::toml_util::vec3")]
    pub normal: [f64; 3],
    /// Translation velocity (m/s).
    #[serde(deserialize_with = "crate::toml_util::vec3", default)]
    pub velocity_m_s: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DemToml {
    version: u32,
    mill: Option<MillToml>,
    ore: Option<crate::ore_config::OreMillToml>,
    run: Option<RunToml>,
    contact: Option<ContactToml>,
    particle_material: Option<ElasticToml>,
    wall_material: Option<ElasticToml>,
    #[serde(default)]
    material: Vec<NamedMaterialToml>,
    #[serde(default)]
    pair: Vec<PairToml>,
    #[serde(default)]
    particle: Vec<ParticleToml>,
    #[serde(default)]
    plane: Vec<PlaneToml>,
    #[serde(default)]
    mesh: Vec<SceneMeshToml>,
    breakage: Option<SceneBreakageToml>,
}

/// A validated `dem run` configuration.
#[derive(Debug, Clone)]
pub enum DemConfig {
    /// A standard mill.
    Mill(MillToml),
    /// A standard mill with an ore charge that breaks (`[mill]` and `[ore]`): batch grinding
    /// (see [`crate::ore_config`]; the ore's spec needs the mill's, so it is built by the caller
    /// with [`crate::ore_config::ore_mill_spec`]).
    OreMill(MillToml, Box<crate::ore_config::OreMillToml>),
    /// A free-form scene, and its `[breakage]` if it has one (its breakage material is looked
    /// up by the caller, [`SceneBreakageConfig::resolve`]).
    Scene(Box<SceneSpec>, Option<Box<SceneBreakageConfig>>),
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::new(a[0], a[1], a[2])
}

/// Reads a `dem run` configuration.
pub fn read_dem_config(path: &Path) -> Result<DemConfig, IoError> {
    parse_dem_config(path, &read_text(path)?)
}

/// Parses and validates a `dem run` configuration.
pub fn parse_dem_config(path: &Path, text: &str) -> Result<DemConfig, IoError> {
    let raw: DemToml = parse_toml(path, text)?;
    check_version(path, raw.version)?;
    if let Some(m) = raw.mill {
        if raw.run.is_some() || !raw.particle.is_empty() || !raw.plane.is_empty() || !raw.mesh.is_empty() {
            return Err(key_err(
                path,
                "mill",
                "a mill configuration has no [run], [[particle]], [[plane]] or [[mesh]] tables (an STL drum is mill.drum_stl)",
            ));
        }
        if raw.breakage.is_some() {
            return Err(key_err(path, "breakage", "is for scenes: a mill's ore charge is its [ore] table"));
        }
        // `ball_mm` and the liner keys have defaults, so whether they were written is read off
        // the table itself.
        m.validate(path, "mill")?;
        let table: toml::Table = parse_toml(path, text)?;
        if let Some(t) = table.get("mill").and_then(toml::Value::as_table) {
            m.check_written(path, "mill", t)?;
        }
        let mut m = m;
        if let Some(stl) = &m.drum_stl {
            m.drum_stl = Some(crate::toml_util::relative_to(path, stl));
        }
        if let Some(ore) = raw.ore {
            return Ok(DemConfig::OreMill(m, Box::new(ore)));
        }
        return Ok(DemConfig::Mill(m));
    }
    if raw.ore.is_some() {
        return Err(key_err(path, "ore", "an ore charge needs a [mill] (particles of a scene break by [breakage])"));
    }
    let run = raw.run.ok_or_else(|| key_err(path, "run", "a scene needs a [run] table (or give a [mill])"))?;
    if raw.particle.is_empty() {
        return Err(key_err(path, "particle", "a scene needs at least one [[particle]]"));
    }
    let finite3 = |k: &str, a: [f64; 3]| {
        if a.iter().all(|v| v.is_finite()) {
            Ok(v3(a))
        } else {
            Err(key_err(path, k, format!("must be three finite numbers, got {a:?}")))
        }
    };
    let pos = |k: &str, v: f64| {
        if v.is_finite() && v > 0.0 { Ok(v) } else { Err(key_err(path, k, format!("must be positive, got {v}"))) }
    };
    pos("run.duration_s", run.duration_s)?;
    if let Some(dt) = run.dt_s {
        pos("run.dt_s", dt)?;
    }
    pos("run.dt_fraction", run.dt_fraction)?;
    pos("run.cutoff_j", run.cutoff_j)?;
    pos("run.max_overlap_fraction", run.max_overlap_fraction)?;
    if !(run.measure_from_s.is_finite() && run.measure_from_s >= 0.0 && run.measure_from_s < run.duration_s) {
        return Err(key_err(path, "run.measure_from_s", "must lie in [0, duration_s)"));
    }
    if run.threads == 0 {
        return Err(key_err(path, "run.threads", "must be at least 1"));
    }
    crate::toml_util::bounded_count(path, "run.threads", run.threads, comminute_core::limits::MAX_THREADS)?;
    let contact = raw.contact.unwrap_or(ContactToml {
        model: ContactModelToml::HertzMindlin,
        kn_n_per_m: None,
        kt_n_per_m: None,
        restitution: d_e(),
        mu_s: d_mu_s(),
        mu_r: d_mu_r(),
        rolling: d_rolling(),
        clip_normal: false,
    });
    if !(contact.restitution > 0.0 && contact.restitution <= 1.0) {
        return Err(key_err(path, "contact.restitution", format!("must lie in (0, 1], got {}", contact.restitution)));
    }
    for (k, v) in [("contact.mu_s", contact.mu_s), ("contact.mu_r", contact.mu_r)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(key_err(path, k, format!("must be >= 0, got {v}")));
        }
    }
    let normal = match contact.model {
        ContactModelToml::HertzMindlin => NormalModel::HertzMindlin,
        ContactModelToml::Linear => {
            let kn = pos("contact.kn_n_per_m", contact.kn_n_per_m.unwrap_or(f64::NAN))?;
            let kt = contact.kt_n_per_m.unwrap_or(2.0 / 7.0 * kn);
            NormalModel::LinearSpringDashpot { kn_n_per_m: kn, kt_n_per_m: kt }
        }
    };
    let steel = ElasticMaterial::ct13_steel();
    let pm = raw.particle_material.as_ref().map(|m| m.build(path, "particle_material")).transpose()?.unwrap_or(steel);
    let wm = raw.wall_material.as_ref().map(|m| m.build(path, "wall_material")).transpose()?.unwrap_or(steel);
    let mut names = vec!["particle".to_string()];
    let mut others = Vec::new();
    for (k, m) in raw.material.iter().enumerate() {
        if names.contains(&m.name) || m.name == "wall" {
            return Err(key_err(path, &format!("material[{k}].name"), format!("'{}' is already used", m.name)));
        }
        let e = ElasticToml {
            young_gpa: m.young_gpa,
            shear_modulus_gpa: m.shear_modulus_gpa,
            poisson: m.poisson,
            density_kg_m3: m.density_kg_m3,
        };
        others.push(e.build(path, &format!("material[{k}]"))?);
        names.push(m.name.clone());
    }
    let index = |key: &str, name: &str, wall_ok: bool| -> Result<u32, IoError> {
        if wall_ok && name == "wall" {
            return Ok(comminute_dem::scene::WALL);
        }
        names
            .iter()
            .position(|n| n == name)
            .map(|i| i as u32)
            .ok_or_else(|| key_err(path, key, format!("unknown material '{name}' (known: {})", names.join(", "))))
    };
    let mut pair_overrides = Vec::new();
    for (k, p) in raw.pair.iter().enumerate() {
        let o = comminute_dem::scene::PairOverride {
            a: index(&format!("pair[{k}].a"), &p.a, false)?,
            b: index(&format!("pair[{k}].b"), &p.b, true)?,
            restitution: p.restitution.unwrap_or(contact.restitution),
            mu_s: p.mu_s.unwrap_or(contact.mu_s),
            mu_r: p.mu_r.unwrap_or(contact.mu_r),
        };
        if !(o.restitution > 0.0 && o.restitution <= 1.0) {
            return Err(key_err(
                path,
                &format!("pair[{k}].restitution"),
                format!("must lie in (0, 1], got {}", o.restitution),
            ));
        }
        for (kk, v) in [("mu_s", o.mu_s), ("mu_r", o.mu_r)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(key_err(path, &format!("pair[{k}].{kk}"), format!("must be >= 0, got {v}")));
            }
        }
        pair_overrides.push(o);
    }
    let particles = raw
        .particle
        .iter()
        .enumerate()
        .map(|(k, p)| {
            Ok(ParticleSpec {
                material: match &p.material {
                    Some(name) => index(&format!("particle[{k}].material"), name, false)?,
                    None => 0,
                },
                position_m: finite3(&format!("particle[{k}].position_m"), p.position_m)?,
                velocity_m_s: finite3(&format!("particle[{k}].velocity_m_s"), p.velocity_m_s)?,
                omega_rad_s: finite3(&format!("particle[{k}].omega_rad_s"), p.omega_rad_s)?,
                radius_m: 0.5e-3 * pos(&format!("particle[{k}].diameter_mm"), p.diameter_mm)?,
            })
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    let planes = raw
        .plane
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let point = finite3(&format!("plane[{k}].point_m"), p.point_m)?;
            let n = finite3(&format!("plane[{k}].normal"), p.normal)?;
            let vel = finite3(&format!("plane[{k}].velocity_m_s"), p.velocity_m_s)?;
            Ok(Plane::new(point, n)
                .map_err(|e| key_err(path, &format!("plane[{k}].normal"), e.to_string()))?
                .with_velocity(vel))
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    let meshes = raw
        .mesh
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let key = |f: &str| format!("mesh[{k}].{f}");
            let scale = m.stl_scale_m_per_unit;
            if !(scale.is_finite() && scale > 0.0) {
                return Err(key_err(path, &key("stl_scale_m_per_unit"), format!("must be positive, got {scale}")));
            }
            let file = crate::toml_util::relative_to(path, &m.stl);
            let bytes = std::fs::read(&file)
                .map_err(|e| key_err(path, &key("stl"), format!("cannot read {}: {e}", file.display())))?;
            let mesh = TriMesh::from_stl_bytes(&bytes, scale)
                .map_err(|e| key_err(path, &key("stl"), format!("{}: {e}", file.display())))?;
            let velocity = finite3(&key("velocity_m_s"), m.velocity_m_s)?;
            let offset = finite3(&key("offset_m"), m.offset_m)?;
            Ok(MeshWall { mesh, motion: MeshMotion::Translating { velocity_m_s: velocity, offset_m: offset } })
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    let breakage = match raw.breakage {
        Some(b) => {
            let names_of = b.materials.clone().unwrap_or_else(|| vec!["particle".to_string()]);
            if names_of.is_empty() {
                return Err(key_err(path, "breakage.materials", "name at least one material"));
            }
            let mut materials = Vec::new();
            for (k, name) in names_of.iter().enumerate() {
                let m = index(&format!("breakage.materials[{k}]"), name, false)?;
                if materials.contains(&m) {
                    return Err(key_err(
                        path,
                        &format!("breakage.materials[{k}]"),
                        format!("'{name}' is listed twice"),
                    ));
                }
                materials.push(m);
            }
            Some(Box::new(SceneBreakageConfig { toml: b, materials }))
        }
        None => None,
    };
    Ok(DemConfig::Scene(
        Box::new(SceneSpec {
            particles,
            planes,
            meshes,
            particle_material: pm,
            wall_material: wm,
            other_materials: others,
            pair_overrides,
            restitution: contact.restitution,
            mu_s: contact.mu_s,
            mu_r: contact.mu_r,
            normal,
            rolling: contact.rolling,
            clip_normal: contact.clip_normal,
            gravity: finite3("run.gravity_m_s2", run.gravity_m_s2)?,
            dt_s: run.dt_s,
            dt_fraction: run.dt_fraction,
            duration_s: run.duration_s,
            measure_from_s: run.measure_from_s,
            cutoff_j: run.cutoff_j,
            threads: run.threads,
            max_overlap_fraction: run.max_overlap_fraction,
            breakage: None,
        }),
        breakage,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = "version = 1\n[run]\nduration_s = 0.002\ndt_s = 1.5e-6\ngravity_m_s2 = [0, 0, 0]\n\
        [contact]\nrestitution = 0.35\nmu_s = 0\nmu_r = 0\nrolling = \"none\"\n\
        [[particle]]\ndiameter_mm = 25\nposition_m = [-0.013, 0, 0]\nvelocity_m_s = [0.5, 0, 0]\n\
        [[particle]]\ndiameter_mm = 25\nposition_m = [0.013, 0, 0]\nvelocity_m_s = [-0.5, 0, 0]\n";

    #[test]
    fn scene_and_mill_configs_parse() {
        match parse_dem_config(Path::new("two.toml"), TWO).unwrap() {
            DemConfig::Scene(s, _) => {
                assert_eq!(s.particles.len(), 2);
                assert!((s.particles[0].radius_m - 0.0125).abs() < 1e-15);
                assert_eq!(s.rolling, RollingModel::None);
            }
            other => panic!("{other:?}"),
        }
        let m = parse_dem_config(Path::new("m.toml"), "version = 1\n[mill]\nspeed_fraction = 0.75\n").unwrap();
        assert!(matches!(m, DemConfig::Mill(ref x) if x.speed_fraction == 0.75 && x.diameter_m == 0.30));
    }

    #[test]
    fn mill_lifters_and_ball_mixes() {
        let mill = |body: &str| parse_dem_config(Path::new("m.toml"), &format!("version = 1\n[mill]\n{body}"));
        let m = match mill(
            "ball_sizes_mm = [40, 30, 20]\nball_mass_fractions = [0.3, 0.4, 0.3]\nliner = \"trapezoid\"\n\
             lifter_top_width_mm = 12\nlifter_face_angle_deg = 60\n",
        )
        .unwrap()
        {
            DemConfig::Mill(m) => m,
            other => panic!("{other:?}"),
        };
        assert_eq!(m.lifter_width_mm, 12.0);
        assert_eq!(m.lifter_face_angle_deg, Some(60.0));
        let mix = m.ball_mix();
        assert_eq!(mix.len(), 3);
        assert!((mix[2].diameter_m - 0.020).abs() < 1e-15 && mix[2].mass_fraction == 0.3);
        // The cache key of a mill without the new keys is what it was.
        let plain = match mill("").unwrap() {
            DemConfig::Mill(m) => m,
            other => panic!("{other:?}"),
        };
        assert!(!plain.cache_key().contains("face_angle") && !plain.cache_key().contains("ball_sizes"));
        for (body, key, what) in [
            ("ball_sizes_mm = [40, 30]\nball_mass_fractions = [0.5, 0.4]\n", "mill.ball_mass_fractions", "sum to 0.9"),
            ("ball_sizes_mm = [40, 30]\n", "mill.ball_mass_fractions", "several"),
            ("ball_sizes_mm = [40, 30]\nball_mass_fractions = [1]\n", "mill.ball_mass_fractions", "1 values"),
            ("ball_mass_fractions = [1]\n", "mill.ball_mass_fractions", "needs ball_sizes_mm"),
            ("ball_mm = 25\nball_sizes_mm = [25]\n", "mill.ball_mm", "not both"),
            ("ball_sizes_mm = [40, -3]\nball_mass_fractions = [0.5, 0.5]\n", "mill.ball_sizes_mm[1]", "positive"),
            ("liner = \"trapezoid\"\n", "mill.lifter_face_angle_deg", "needs"),
            ("liner = \"trapezoid\"\nlifter_face_angle_deg = 95\n", "mill.lifter_face_angle_deg", "(0, 90]"),
            ("lifter_face_angle_deg = 60\n", "mill.lifter_face_angle_deg", "trapezoid"),
            ("lifter_angle_deg = 60\n", "lifter_angle_deg", "unknown"),
            ("periodic = true\ndrum_stl = \"d.stl\"\n", "mill.periodic", "analytic drum"),
        ] {
            let e = mill(body).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains(what), "{body}: {e}");
        }
        // Periodic: a key of its own, left out of the cache key when false.
        match mill("periodic = true\n").unwrap() {
            DemConfig::Mill(m) => assert!(m.periodic && m.cache_key().contains("periodic")),
            other => panic!("{other:?}"),
        }
        assert!(!plain.periodic && !plain.cache_key().contains("periodic"));
        match mill("rolling = \"epsd2\"\n").unwrap() {
            DemConfig::Mill(m) => assert_eq!(m.rolling, RollingModel::Epsd2),
            other => panic!("{other:?}"),
        }
        // One size in a list needs no fraction.
        assert!(mill("ball_sizes_mm = [25]\n").is_ok());
        // The example.
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/dem-mill-mix.toml");
        match read_dem_config(&example).unwrap() {
            DemConfig::Mill(m) => {
                assert_eq!(m.ball_sizes_mm, Some(vec![40.0, 30.0, 20.0]));
                assert_eq!(m.liner, crate::simulate_config::LinerKind::Trapezoid);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn several_materials_and_pairs() {
        let text = TWO.replace(
            "[[particle]]\ndiameter_mm = 25\nposition_m = [0.013",
            "[[material]]\nname = \"ore\"\nyoung_gpa = 60\npoisson = 0.25\ndensity_kg_m3 = 2700\n\
             [[pair]]\na = \"ore\"\nb = \"particle\"\nrestitution = 0.6\n\
             [[pair]]\na = \"ore\"\nb = \"wall\"\nmu_s = 0.5\n\
             [[particle]]\nmaterial = \"ore\"\ndiameter_mm = 25\nposition_m = [0.013",
        );
        match parse_dem_config(Path::new("m.toml"), &text).unwrap() {
            DemConfig::Scene(s, _) => {
                assert_eq!(s.other_materials.len(), 1);
                assert_eq!(s.particles[1].material, 1);
                assert_eq!(s.pair_overrides[0].restitution, 0.6);
                assert_eq!(s.pair_overrides[1].b, comminute_dem::scene::WALL);
                assert_eq!(s.pair_overrides[1].restitution, 0.35, "the default from [contact]");
            }
            other => panic!("{other:?}"),
        }
        let e = parse_dem_config(Path::new("m.toml"), &text.replace("material = \"ore\"", "material = \"gold\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("particle[1].material") && e.contains("gold"), "{e}");
    }

    /// A scene's `[[mesh]]`: read from STL relative to the config, scaled, placed and moving;
    /// errors name the key.
    #[test]
    fn scene_meshes_are_read_from_stl() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("data")).unwrap();
        let stl = "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 100 0 0\n   vertex 0 100 0\n  \
                   endloop\n endfacet\nendsolid t\n";
        std::fs::write(dir.path().join("data/tri.stl"), stl).unwrap();
        let path = dir.path().join("s.toml");
        let text = format!(
            "{TWO}[[mesh]]\nstl = \"data/tri.stl\"\nstl_scale_m_per_unit = 0.001\noffset_m = [0, 0, -0.1]\nvelocity_m_s = [0, 0, 0.5]\n"
        );
        match parse_dem_config(&path, &text).unwrap() {
            DemConfig::Scene(s, _) => {
                assert_eq!(s.meshes.len(), 1);
                let m = &s.meshes[0];
                assert_eq!(m.mesh.len(), 1);
                assert!((m.mesh.bounds().1.x - 0.1).abs() < 1e-15, "in metres");
                assert!((m.displacement(0.2).z - 0.0).abs() < 1e-15, "offset -0.1 m, then 0.5 m/s");
            }
            other => panic!("{other:?}"),
        }
        for (body, key) in [
            (text.replace("data/tri.stl", "data/none.stl"), "mesh[0].stl"),
            (text.replace("stl_scale_m_per_unit = 0.001", "stl_scale_m_per_unit = 0"), "mesh[0].stl_scale_m_per_unit"),
            (text.replace("velocity_m_s = [0, 0, 0.5]", "velocity_m_s = [0, nan, 0.5]"), "mesh[0].velocity_m_s"),
            (text.replace("offset_m", "offset"), "offset"),
            ("version = 1\n[mill]\n[[mesh]]\nstl = \"data/tri.stl\"\n".to_string(), "drum_stl"),
        ] {
            let e = parse_dem_config(&path, &body).unwrap_err().to_string();
            assert!(e.contains(key), "{body}: {e}");
        }
    }

    /// A scene's `[breakage]`: materials by name, the breakage material looked up (built-in or
    /// the user's), the default sieves, and errors naming the `breakage.*` key.
    #[test]
    fn scene_breakage_parses_and_names_its_keys() {
        let text = TWO.replace(
            "[[particle]]\ndiameter_mm = 25\nposition_m = [0.013",
            "[[material]]\nname = \"ore\"\nyoung_gpa = 60\npoisson = 0.25\ndensity_kg_m3 = 2700\n\
             [breakage]\nmaterials = [\"ore\"]\nmaterial = \"copper_ore\"\nking_alpha = 0.8\ncutoff_mm = 2\n\
             [[particle]]\nmaterial = \"ore\"\ndiameter_mm = 25\nposition_m = [0.013",
        );
        let path = Path::new("b.toml");
        let (scene, b) = match parse_dem_config(path, &text).unwrap() {
            DemConfig::Scene(s, Some(b)) => (s, b),
            other => panic!("{other:?}"),
        };
        let r = b.resolve(path, &scene, &crate::materials::MaterialLibrary::builtin()).unwrap();
        assert_eq!(r.materials, vec![1]);
        assert_eq!(r.ore.material.name, "copper_ore");
        assert_eq!(r.ore.alpha, 0.8);
        assert!((r.cutoff_diameter_m - 2e-3).abs() < 1e-15);
        // sqrt(2) steps from 25 / 2^(1/4) mm down to the 2 mm cut-off.
        assert!(
            (r.sieves_m[0] - 2e-3).abs() < 1e-15
                && (r.sieves_m.last().unwrap() - 0.025 / 2f64.powf(0.25)).abs() < 1e-12
        );
        assert!(r.sieves_m.windows(2).all(|w| w[1] / w[0] <= 2f64.sqrt() * (1.0 + 1e-12)));
        // A user's material of the same name is taken before the built-in one.
        let mut mine = comminute_core::material::builtin_material("copper_ore").unwrap();
        mine.e_inf_j_kg = 1.0;
        assert_eq!(
            b.resolve(
                path,
                &scene,
                &crate::materials::MaterialLibrary::builtin().with_materials(Path::new("mine.toml"), vec![mine])
            )
            .unwrap()
            .ore
            .material
            .e_inf_j_kg,
            1.0
        );
        for (body, key) in [
            (text.replace("materials = [\"ore\"]", "materials = [\"rock\"]"), "breakage.materials[0]"),
            (text.replace("materials = [\"ore\"]", "materials = [\"ore\", \"ore\"]"), "breakage.materials[1]"),
            (text.replace("materials = [\"ore\"]", "materials = []"), "breakage.materials"),
            (text.replace("cutoff_mm = 2", "cutoff_mm = 2\nspeed = 1"), "speed"),
            ("version = 1\n[mill]\n[breakage]\nmaterial = \"copper_ore\"\ncutoff_mm = 2\n".to_string(), "breakage"),
        ] {
            let e = parse_dem_config(path, &body).unwrap_err().to_string();
            assert!(e.contains(key), "{body}: {e}");
        }
        for (body, key) in [
            (text.replace("material = \"copper_ore\"", "material = \"unobtainium\""), "breakage.material"),
            (text.replace("cutoff_mm = 2", "cutoff_mm = 30"), "breakage.cutoff_mm"),
            (text.replace("king_alpha = 0.8", "king_alpha = -1"), "breakage.king_alpha"),
            (text.replace("cutoff_mm = 2", "cutoff_mm = 2\nsieves_mm = [4, 2]"), "breakage.sieves_mm"),
            (text.replace("cutoff_mm = 2", "cutoff_mm = 2\nthreshold_j_kg = 5"), "breakage.threshold_j_kg"),
            (
                text.replace("materials = [\"ore\"]", "materials = [\"particle\"]")
                    .replace("material = \"ore\"\ndiameter", "diameter"),
                "",
            ),
        ] {
            let e = match parse_dem_config(path, &body).unwrap() {
                DemConfig::Scene(s, Some(b)) => {
                    b.resolve(path, &s, &crate::materials::MaterialLibrary::builtin()).map(|_| ())
                }
                other => panic!("{other:?}"),
            };
            if key.is_empty() {
                e.unwrap();
            } else {
                let e = e.unwrap_err().to_string();
                assert!(e.contains(key), "{body}: {e}");
            }
        }
    }

    #[test]
    fn errors_name_the_key() {
        for (text, key) in [
            (
                TWO.replace("diameter_mm = 25\nposition_m = [0.013", "diameter_mm = -25\nposition_m = [0.013"),
                "particle[1].diameter_mm",
            ),
            (TWO.replace("restitution = 0.35", "restitution = 1.5"), "contact.restitution"),
            (TWO.replace("duration_s = 0.002", "duration_s = 0.002\nspeed = 3"), "speed"),
            (TWO.replace("[0.5, 0, 0]", "[0.5, nan, 0]"), "particle[0].velocity_m_s"),
            (
                TWO.replace("duration_s = 0.002", "duration_s = 0.002\nmax_overlap_fraction = 0"),
                "run.max_overlap_fraction",
            ),
        ] {
            let e = parse_dem_config(Path::new("c.toml"), &text).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("c.toml"), "{key}: {e}");
        }
    }
}
