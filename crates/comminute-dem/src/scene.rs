//! Free-form scenes: listed particles with positions and velocities, planes and triangle
//! meshes (fixed or translating), particle materials and one wall material, run for a given
//! time (verification cases such as a two-ball collision, a ball dropped on a plane or rolling
//! down an STL chute, impact and drop-weight tests).
//!
//! The particles of chosen materials may break ([`SceneBreakage`], the model of
//! [`crate::breakage`]): single-particle impact tests against a plate, particles crushed in a
//! bed by a moving plane, or any other arrangement. Each breakable material takes its contacts'
//! loading work in the share of its compliance against its partner's material (or the walls').
//!
//! ```
//! use comminute_breakage::t10::TavaresT10;
//! use comminute_core::material::builtin_material;
//! use comminute_dem::breakage::{BreakageCriterion, OreSpec, T10Model};
//! use comminute_dem::contact::ElasticMaterial;
//! use comminute_dem::scene::{SceneBreakage, run_scene};
//! use comminute_dem::walls::Plane;
//! use glam::DVec3;
//!
//! // A 10 mm ore particle fired at 20 m/s onto a steel plate.
//! let ore = builtin_material("copper_ore").unwrap();
//! let t10 = T10Model::Tavares(TavaresT10 { a_pct: ore.t10_a_pct, b_prime: ore.t10_b_prime });
//! let mut spec = comminute_dem::scene::SceneSpec::single(0.005, DVec3::new(0.0, 0.0, 0.0055), DVec3::new(0.0, 0.0, -20.0));
//! spec.particle_material = ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 };
//! spec.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
//! spec.breakage = Some(SceneBreakage {
//!     ore: OreSpec { material: ore, t10, alpha: 0.8, criterion: BreakageCriterion::SpecificEnergy { threshold_j_kg: 50.0 } },
//!     materials: vec![0],
//!     cutoff_diameter_m: 1.5e-3,
//!     classes_per_octave: 4,
//!     placement_tries: 10,
//!     seed: 1,
//!     sieves_m: vec![2e-3, 4e-3, 8e-3],
//! });
//! spec.duration_s = 2e-4;
//! let r = run_scene(&spec, &mut |_| {}).unwrap();
//! let b = r.breakage.unwrap();
//! assert_eq!(b.records.len(), 1);
//! assert!(b.product_end.passing[2] > b.product_start.passing[2]);
//! ```

use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use crate::breakage::{BreakageCounts, BreakageRecord, BreakageSpec, OreProduct, OreSpec, T10Energy};
use crate::checkpoint::{bad, validate_world};
use crate::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel, compliance_share, rayleigh_time};
use crate::error::{DemError, Result};
use crate::events::CollisionEvent;
use crate::mesh::{MeshMotion, MeshWall};
use crate::spectrum::{Spectrum, SpectrumOptions};
use crate::walls::Plane;
use crate::world::{TimeStepKey, World};

/// One particle of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParticleSpec {
    /// Centre (m).
    pub position_m: DVec3,
    /// Velocity (m/s).
    pub velocity_m_s: DVec3,
    /// Angular velocity (rad/s).
    pub omega_rad_s: DVec3,
    /// Radius (m).
    pub radius_m: f64,
    /// Material index: 0 = [`SceneSpec::particle_material`], `k >= 1` =
    /// `SceneSpec::other_materials[k - 1]`.
    pub material: u32,
}

/// Contact parameters of one pair of materials that differ from the scene's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairOverride {
    /// First material index.
    pub a: u32,
    /// Second material index, or [`WALL`] for the walls.
    pub b: u32,
    /// Coefficient of restitution.
    pub restitution: f64,
    /// Static friction.
    pub mu_s: f64,
    /// Rolling friction.
    pub mu_r: f64,
}

/// The walls, as the second member of a [`PairOverride`].
pub const WALL: u32 = u32::MAX;

/// The particles of a scene that break (see [`crate::breakage`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneBreakage {
    /// How they break: fracture energies (M-9 .. M-12), damage (M-14), t10 and King's alpha;
    /// the density is each breakable material's own.
    pub ore: OreSpec,
    /// The materials whose particles break (indices as [`ParticleSpec::material`]).
    pub materials: Vec<u32>,
    /// Progeny finer than this are tallied as fines (m).
    pub cutoff_diameter_m: f64,
    /// Progeny size classes per factor of 2.
    pub classes_per_octave: usize,
    /// Placement tries per progeny.
    pub placement_tries: usize,
    /// Seed of the strengths and progeny.
    pub seed: u64,
    /// Sieves of the reported products (m, increasing).
    pub sieves_m: Vec<f64>,
}

/// What the breakage of a scene gave.
#[derive(Debug, Clone, Serialize)]
pub struct SceneBreakageResult {
    /// Every breakage event, in order.
    pub records: Vec<BreakageRecord>,
    /// The model's counters.
    pub counts: BreakageCounts,
    /// Time of `product_start` (s): 0, or the checkpoint's time for a resumed run.
    pub time_start_s: f64,
    /// Size distribution of the breakable particles at the start of the run (a resumed run:
    /// at the checkpoint).
    pub product_start: OreProduct,
    /// The same at the end (the particles and the fines tally).
    pub product_end: OreProduct,
}

/// A free-form scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneSpec {
    /// Particles.
    pub particles: Vec<ParticleSpec>,
    /// Fixed or translating planes.
    pub planes: Vec<Plane>,
    /// Fixed or translating triangle meshes (e.g. read from STL: an anvil, a chute, a die and
    /// its piston). A scene has no drum, so a [`MeshMotion::Rotating`] mesh is refused.
    pub meshes: Vec<MeshWall>,
    /// Particle material.
    pub particle_material: ElasticMaterial,
    /// Wall material.
    pub wall_material: ElasticMaterial,
    /// Further particle materials (indices 1, 2, ...).
    pub other_materials: Vec<ElasticMaterial>,
    /// Pairs whose restitution and friction differ from the defaults below.
    pub pair_overrides: Vec<PairOverride>,
    /// Coefficient of restitution (all pairs).
    pub restitution: f64,
    /// Static friction.
    pub mu_s: f64,
    /// Rolling friction.
    pub mu_r: f64,
    /// Normal contact law.
    pub normal: NormalModel,
    /// Rolling friction model.
    pub rolling: RollingModel,
    /// Clip the normal force at zero (LIGGGHTS' `limitForce`).
    pub clip_normal: bool,
    /// Gravity (m/s2).
    pub gravity: DVec3,
    /// Time step (s); `None` = `dt_fraction` of the Rayleigh time of the smallest particle.
    pub dt_s: Option<f64>,
    /// Fraction of the Rayleigh time when `dt_s` is `None`.
    pub dt_fraction: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Start of the measuring window (s); events ending after it count.
    pub measure_from_s: f64,
    /// Spectrum cut-off (J).
    pub cutoff_j: f64,
    /// Threads of the force computation.
    pub threads: usize,
    /// The largest overlap before a step fails, as a fraction of the smaller radius (see
    /// [`World::max_overlap_fraction`](crate::world::WorldState::max_overlap_fraction)).
    pub max_overlap_fraction: f64,
    /// Particles that break, if any.
    pub breakage: Option<SceneBreakage>,
}

/// What a scene run gives.
#[derive(Debug, Clone, Serialize)]
pub struct SceneResult {
    /// Time step (s).
    pub dt_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Wall-clock time of the run (s).
    pub wall_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// Threads used.
    pub threads: usize,
    /// Kinetic energy at the start and at the end (J).
    pub kinetic_energy_j: [f64; 2],
    /// Potential energy (gravity) at the start and at the end (J).
    pub potential_energy_j: [f64; 2],
    /// Energy dissipated over the whole run: normal, tangential, rolling (J).
    pub dissipated_j: [f64; 3],
    /// Final positions (m).
    pub positions_m: Vec<DVec3>,
    /// Final velocities (m/s).
    pub velocities_m_s: Vec<DVec3>,
    /// Final angular velocities (rad/s).
    pub omega_rad_s: Vec<DVec3>,
    /// Spectrum of the events that ended in the window.
    pub spectrum: Spectrum,
    /// Breakage events and products, for a scene with [`SceneSpec::breakage`].
    pub breakage: Option<SceneBreakageResult>,
    /// All collision events of the run.
    #[serde(skip)]
    pub events: Vec<CollisionEvent>,
    /// The world at the end (a checkpoint to continue from, see [`run_scene_from`]).
    #[serde(skip)]
    pub world: World,
}

impl SceneSpec {
    /// The world of the scene at t = 0.
    pub fn build(&self) -> Result<World> {
        if self.particles.is_empty() {
            return Err(DemError::Insertion("a scene needs at least one particle".into()));
        }
        let mats: Vec<ElasticMaterial> =
            std::iter::once(self.particle_material).chain(self.other_materials.iter().copied()).collect();
        let n = mats.len();
        let coeffs = |a: u32, b: u32| {
            self.pair_overrides
                .iter()
                .find(|o| (o.a == a && o.b == b) || (o.a == b && o.b == a))
                .map_or((self.restitution, self.mu_s, self.mu_r), |o| (o.restitution, o.mu_s, o.mu_r))
        };
        let mix = |a: &ElasticMaterial, b: &ElasticMaterial, (e, mu_s, mu_r): (f64, f64, f64)| -> Result<PairParams> {
            let mut p = PairParams::mix(a, b, e, mu_s, mu_r, self.normal, self.rolling)?;
            p.clip_normal = self.clip_normal;
            Ok(p)
        };
        for o in &self.pair_overrides {
            if o.a as usize >= n || (o.b != WALL && o.b as usize >= n) {
                return Err(DemError::Insertion(format!(
                    "a pair override names material {} or {}, beyond the {n} materials",
                    o.a, o.b
                )));
            }
        }
        let bb = mix(&mats[0], &mats[0], coeffs(0, 0))?;
        let bw = mix(&mats[0], &self.wall_material, coeffs(0, WALL))?;
        for (k, p) in self.particles.iter().enumerate() {
            if p.material as usize >= n {
                return Err(DemError::Insertion(format!(
                    "particle {} has material {}, beyond the {n} materials",
                    k + 1,
                    p.material
                )));
            }
        }
        let dt = match self.dt_s {
            Some(dt) => comminute_core::error::positive("time step dt_s", dt)?,
            None => {
                comminute_core::error::positive("dt_fraction", self.dt_fraction)?;
                let t_r = self
                    .particles
                    .iter()
                    .map(|p| rayleigh_time(p.radius_m, &mats[p.material as usize]))
                    .fold(f64::INFINITY, f64::min);
                // Progeny down to the cut-off size are simulated.
                let t_progeny = self.breakage.as_ref().map_or(f64::INFINITY, |b| {
                    b.materials
                        .iter()
                        .filter_map(|&m| mats.get(m as usize))
                        .map(|m| rayleigh_time(0.5 * b.cutoff_diameter_m, m))
                        .fold(f64::INFINITY, f64::min)
                });
                self.dt_fraction * t_r.min(t_progeny)
            }
        };
        let mut w = World::new(dt, bb, bw);
        w.set_threads(self.threads)?;
        comminute_core::error::positive("max_overlap_fraction", self.max_overlap_fraction)?;
        w.max_overlap_fraction = self.max_overlap_fraction;
        if n > 1 || !self.pair_overrides.is_empty() {
            let pair = (0..n)
                .map(|i| {
                    (0..n).map(|j| mix(&mats[i], &mats[j], coeffs(i as u32, j as u32))).collect::<Result<Vec<_>>>()
                })
                .collect::<Result<Vec<_>>>()?;
            let wall = (0..n)
                .map(|i| mix(&mats[i], &self.wall_material, coeffs(i as u32, WALL)))
                .collect::<Result<Vec<_>>>()?;
            w.set_materials(pair, wall)?;
        }
        w.gravity = self.gravity;
        for (k, p) in self.particles.iter().enumerate() {
            if !(p.position_m.is_finite() && p.velocity_m_s.is_finite() && p.omega_rad_s.is_finite()) {
                return Err(DemError::Insertion(format!("particle {}: non-finite position or velocity", k + 1)));
            }
            comminute_core::error::positive(&format!("particle {} radius", k + 1), p.radius_m)?;
            let m = &mats[p.material as usize];
            let i = w.add_sphere(p.position_m, p.velocity_m_s, p.radius_m, m.density_kg_m3, p.material);
            w.omega[i] = p.omega_rad_s;
        }
        w.planes = self.planes.clone();
        let d_max = self.particles.iter().fold(0.0_f64, |m, p| m.max(2.0 * p.radius_m));
        for (k, m) in self.meshes.iter().enumerate() {
            if m.motion == MeshMotion::Rotating {
                return Err(DemError::Insertion(format!(
                    "mesh {}: a scene has no drum to turn a mesh with; make it fixed or translating",
                    k + 1
                )));
            }
            // The search grid of a mill's mesh drum, for the largest particle.
            let mut m = m.clone();
            m.mesh = m.mesh.with_grid(0.4 * d_max, 0.5 * d_max)?;
            w.meshes.push(m);
        }
        // Particles (ids 0, 1, .. in the order of the list) must not start in each other or in
        // the walls, and the time step must resolve the stiffest contact.
        w.check_initial_overlaps()?;
        w.check_time_step_as(match self.dt_s {
            Some(_) => TimeStepKey::Seconds("dt_s"),
            None => TimeStepKey::Fraction("dt_fraction", self.dt_fraction),
        })?;
        if let Some(b) = &self.breakage {
            w.enable_breakage(b.spec(&mats, &self.wall_material)?)?;
        }
        Ok(w)
    }

    /// One particle of radius `radius_m` (material 0, CT13 steel) at `position_m` moving at
    /// `velocity_m_s`, no walls, gravity -9.81 m/s2 along z, Hertz-Mindlin with the published
    /// steel-ball set's restitution 0.35 and friction 0.34 / 0.28 (EDEM rolling), 20 % of the
    /// Rayleigh time, 1 ms: a starting point to edit.
    pub fn single(radius_m: f64, position_m: DVec3, velocity_m_s: DVec3) -> Self {
        let steel = ElasticMaterial::ct13_steel();
        Self {
            particles: vec![ParticleSpec { position_m, velocity_m_s, omega_rad_s: DVec3::ZERO, radius_m, material: 0 }],
            planes: Vec::new(),
            meshes: Vec::new(),
            particle_material: steel,
            wall_material: steel,
            other_materials: Vec::new(),
            pair_overrides: Vec::new(),
            restitution: 0.35,
            mu_s: 0.34,
            mu_r: 0.28,
            normal: NormalModel::HertzMindlin,
            rolling: RollingModel::Edem,
            clip_normal: false,
            gravity: DVec3::new(0.0, 0.0, -9.81),
            dt_s: None,
            dt_fraction: 0.2,
            duration_s: 1e-3,
            measure_from_s: 0.0,
            cutoff_j: 1e-4,
            threads: 1,
            max_overlap_fraction: crate::world::DEFAULT_MAX_OVERLAP_FRACTION,
            breakage: None,
        }
    }
}

impl SceneBreakage {
    /// The world's breakage settings for the scene materials `mats` (index order) and the wall
    /// material: the breakable materials take `ore` with their own density; each material's
    /// share of a contact's loading work is its compliance share against the partner's
    /// ([`compliance_share`]).
    pub fn spec(&self, mats: &[ElasticMaterial], wall: &ElasticMaterial) -> Result<BreakageSpec> {
        let n = mats.len();
        let bad = |m: String| DemError::Invalid(comminute_core::CoreError::InsufficientData(m));
        if self.materials.is_empty() {
            return Err(bad("scene breakage names no breakable material".into()));
        }
        for (k, &m) in self.materials.iter().enumerate() {
            if m as usize >= n {
                return Err(bad(format!("breakable material {m} is beyond the scene's {n} materials")));
            }
            if self.materials[..k].contains(&m) {
                return Err(bad(format!("breakable material {m} is listed twice")));
            }
        }
        if self.sieves_m.is_empty() || self.sieves_m.windows(2).any(|w| w[0] >= w[1]) {
            return Err(bad("the scene's product sieves must be given in strictly increasing order".into()));
        }
        for &x in &self.sieves_m {
            comminute_core::error::positive("sieve size (m)", x)?;
        }
        let ores = (0..n)
            .map(|m| {
                self.materials.contains(&(m as u32)).then(|| {
                    let mut o = self.ore.clone();
                    o.material.density_kg_m3 = mats[m].density_kg_m3;
                    o
                })
            })
            .collect();
        let mut share = vec![vec![0.5; n]; n];
        for i in 0..n {
            for j in i + 1..n {
                share[i][j] = compliance_share(&mats[i], &mats[j]);
                share[j][i] = 1.0 - share[i][j];
            }
        }
        Ok(BreakageSpec {
            ores,
            share,
            wall_share: mats.iter().map(|m| compliance_share(m, wall)).collect(),
            cutoff_diameter_m: self.cutoff_diameter_m,
            classes_per_octave: self.classes_per_octave,
            placement_tries: self.placement_tries,
            seed: self.seed,
            t10_energy: T10Energy::Received,
        })
    }
}

/// Runs a scene; `progress` gets the fraction done.
pub fn run_scene(spec: &SceneSpec, progress: &mut dyn crate::Progress) -> Result<SceneResult> {
    run_scene_from(spec, None, progress)
}

/// Runs a scene for `spec.duration_s` from `start` (a world saved at the end of an earlier run,
/// e.g. [`SceneResult::world`] serialised and read back) or, when `None`, from the scene's
/// initial state. A resumed run continues exactly the trajectory of an uninterrupted one; its
/// measuring window starts at `max(spec.measure_from_s, start time)`.
pub fn run_scene_from(
    spec: &SceneSpec,
    start: Option<World>,
    progress: &mut dyn crate::Progress,
) -> Result<SceneResult> {
    run_scene_observed(spec, start, progress, None)
}

/// [`run_scene_from`] with snapshots: `snapshot = Some((every_s, f))` calls `f` with the world
/// at the start (not for a resumed run: the run before it saw that state) and then after every
/// `every_s` of simulated time (a whole number of steps, at least one); its error stops the run.
pub fn run_scene_observed(
    spec: &SceneSpec,
    start: Option<World>,
    progress: &mut dyn crate::Progress,
    mut snapshot: Option<(f64, crate::mill::Snapshot<'_>)>,
) -> Result<SceneResult> {
    comminute_core::error::positive("duration_s", spec.duration_s)?;
    let resumed = start.is_some();
    let mut w = match start {
        Some(mut w) => {
            check_scene_checkpoint(spec, &w)?;
            w.set_threads(spec.threads)?;
            w
        }
        None => spec.build()?,
    };
    let t_begin = w.time;
    let sieves = spec.breakage.as_ref().map(|b| b.sieves_m.as_slice());
    let product_start = match sieves {
        Some(x) if w.breakage_counts().is_some() => Some(w.ore_product(x)?),
        Some(_) => return Err(DemError::Insertion("the scene breaks, but its checkpoint has no breakage".into())),
        None => None,
    };
    // Whole steps covering the duration (a duration that is a whole number of steps up to
    // rounding gives exactly that number).
    let steps = crate::world::step_count("duration_s", spec.duration_s, w.dt)?;
    let ke0 = w.kinetic_energy();
    let pe0 = w.potential_energy();
    let t0 = Instant::now();
    let mut events = Vec::new();
    let mut done = 0;
    let every = match &snapshot {
        Some((every_s, _)) => {
            comminute_core::error::positive("snapshot interval (s)", *every_s)?;
            Some(((every_s / w.dt).round() as u64).max(1))
        }
        None => None,
    };
    if let Some((_, f)) = snapshot.as_mut()
        && !resumed
    {
        f(&w)?;
    }
    while done < steps {
        let to_snap = every.map_or(256, |e| e - done % e);
        let k = (steps - done).min(256).min(to_snap);
        w.run(k)?;
        done += k;
        events.extend(w.take_events());
        if let (Some(e), Some((_, f))) = (every, snapshot.as_mut())
            && done.is_multiple_of(e)
        {
            f(&w)?;
        }
        crate::progress::report(progress, done as f64 / steps as f64)?;
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let mut opts = SpectrumOptions::new(spec.measure_from_s.max(t_begin), w.time + 0.5 * w.dt);
    opts.cutoff_j = spec.cutoff_j;
    let spectrum = Spectrum::from_events(&events, &opts)?;
    let tot = w.totals;
    let breakage = match (product_start, sieves) {
        (Some(product_start), Some(x)) => Some(SceneBreakageResult {
            records: w.breakage_records().to_vec(),
            counts: w.breakage_counts().unwrap_or_default(),
            time_start_s: t_begin,
            product_start,
            product_end: w.ore_product(x)?,
        }),
        _ => None,
    };
    Ok(SceneResult {
        dt_s: w.dt,
        steps: w.steps,
        simulated_s: w.time,
        wall_s,
        particle_steps_per_s: (w.len() as f64 * steps as f64) / wall_s.max(1e-12),
        threads: w.threads(),
        kinetic_energy_j: [ke0, w.kinetic_energy()],
        potential_energy_j: [pe0, w.potential_energy()],
        dissipated_j: [tot.e_normal, tot.e_tangential, tot.e_rolling],
        positions_m: w.pos.clone(),
        velocities_m_s: w.vel.clone(),
        omega_rad_s: w.omega.clone(),
        spectrum,
        breakage,
        events,
        world: w,
    })
}

/// Checks that a checkpoint of a scene is one of `spec` (as mills check theirs): the same
/// particles (count, radii, masses and materials; a scene whose particles break keeps only its
/// materials and breakage settings), walls (planes, meshes), contact parameters, gravity and
/// time step; the duration, the measuring window, the cut-off and the threads may change.
/// Checks the world first ([`crate::checkpoint::validate_world`]).
pub(crate) fn check_scene_checkpoint(spec: &SceneSpec, w: &World) -> Result<()> {
    validate_world(w)?;
    let fresh = spec.build()?;
    let differs = |what: &str| {
        Err(bad(format!(
            "the checkpoint was written for another scene: its {what} differs from this one's (resume with the same \
             scene; only duration_s, measure_from_s, the cut-off and the threads may change)"
        )))
    };
    if fresh.breakage.is_some() != w.breakage.is_some() {
        return differs("breakage (one breaks, the other does not)");
    }
    match (&fresh.breakage, &w.breakage) {
        (Some(a), Some(b)) if a.spec != b.spec => return differs("breakage settings"),
        (None, None) => {
            let order = w.indices_by_id();
            let by_id = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<f64>>();
            if w.len() != fresh.len() {
                return differs(&format!("number of particles ({} against {})", w.len(), fresh.len()));
            }
            if by_id(&w.radius) != fresh.radius || by_id(&w.mass) != fresh.mass {
                return differs("particles (radii or masses)");
            }
            if order.iter().map(|&i| w.material[i]).ne(fresh.material.iter().copied()) {
                return differs("particle materials");
            }
        }
        _ => {}
    }
    if w.drum.is_some() {
        return differs("drum (a scene has none)");
    }
    if w.planes != fresh.planes {
        return differs("planes");
    }
    if w.meshes != fresh.meshes {
        return differs("meshes");
    }
    if w.ball_ball != fresh.ball_ball || w.ball_wall != fresh.ball_wall || w.materials != fresh.materials {
        return differs("contact parameters (materials, restitution, friction, contact law)");
    }
    if w.gravity != fresh.gravity {
        return differs("gravity");
    }
    if w.dt.to_bits() != fresh.dt.to_bits() {
        return differs(&format!("time step ({} s against {} s)", w.dt, fresh.dt));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::breakage::T10Model;

    fn two_balls(v: f64, e: f64) -> SceneSpec {
        let r = 0.0125;
        SceneSpec {
            particles: vec![
                ParticleSpec {
                    position_m: DVec3::new(-0.013, 0.0, 0.0),
                    velocity_m_s: DVec3::new(v, 0.0, 0.0),
                    omega_rad_s: DVec3::ZERO,
                    radius_m: r,
                    material: 0,
                },
                ParticleSpec {
                    position_m: DVec3::new(0.013, 0.0, 0.0),
                    velocity_m_s: DVec3::new(-v, 0.0, 0.0),
                    omega_rad_s: DVec3::ZERO,
                    radius_m: r,
                    material: 0,
                },
            ],
            planes: Vec::new(),
            meshes: Vec::new(),
            particle_material: ElasticMaterial::ct13_steel(),
            wall_material: ElasticMaterial::ct13_steel(),
            other_materials: Vec::new(),
            pair_overrides: Vec::new(),
            restitution: e,
            mu_s: 0.0,
            mu_r: 0.0,
            normal: NormalModel::HertzMindlin,
            rolling: RollingModel::None,
            clip_normal: false,
            gravity: DVec3::ZERO,
            dt_s: Some(1.5e-6),
            dt_fraction: 0.2,
            duration_s: 2e-3,
            measure_from_s: 0.0,
            cutoff_j: 1e-9,
            threads: 1,
            max_overlap_fraction: crate::world::DEFAULT_MAX_OVERLAP_FRACTION,
            breakage: None,
        }
    }

    #[test]
    fn two_ball_scene_rebounds_with_the_restitution_and_logs_the_loss() {
        let r = run_scene(&two_balls(0.5, 0.35), &mut |_| {}).unwrap();
        let rebound = r.velocities_m_s[1].x - r.velocities_m_s[0].x;
        assert!((rebound / 1.0 / 0.35 - 1.0).abs() < 0.01, "{rebound}");
        assert_eq!(r.events.len(), 1);
        let lost = r.kinetic_energy_j[0] - r.kinetic_energy_j[1];
        assert!((r.events[0].e_normal_j / lost - 1.0).abs() < 0.01);
        assert!((r.dissipated_j[0] / lost - 1.0).abs() < 0.01);
        assert_eq!(r.spectrum.ball_ball.events, 1);
    }

    #[test]
    fn two_materials_with_their_own_pair_restitution() {
        // A steel ball against an ore ball (60 GPa), e = 0.6 for that pair (0.35 otherwise).
        let mut s = two_balls(0.5, 0.35);
        s.other_materials.push(ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2700.0 });
        s.particles[1].material = 1;
        s.pair_overrides.push(PairOverride { a: 1, b: 0, restitution: 0.6, mu_s: 0.0, mu_r: 0.0 });
        let r = run_scene(&s, &mut |_| {}).unwrap();
        let rebound = r.velocities_m_s[1].x - r.velocities_m_s[0].x;
        assert!((rebound / 0.6 - 1.0).abs() < 0.01, "{rebound}");
        // Momentum is conserved with the two densities.
        let (m0, m1) = (7800.0, 2700.0);
        let p = m0 * r.velocities_m_s[0].x + m1 * r.velocities_m_s[1].x;
        assert!((p - (m0 - m1) * 0.5).abs() < 1e-9 * m0, "{p}");
        // A material index beyond the list, or an override naming one, is refused.
        s.particles[1].material = 2;
        assert!(s.build().is_err());
        s.particles[1].material = 1;
        s.pair_overrides.push(PairOverride { a: 3, b: WALL, restitution: 0.5, mu_s: 0.0, mu_r: 0.0 });
        assert!(s.build().is_err());
    }

    /// A 10 mm ore particle (E = 60 GPa) fired head-on at `v` m/s onto a fixed CT13-steel plate,
    /// no gravity, breaking at a specific energy of 40 J/kg.
    fn impact(v: f64) -> SceneSpec {
        use comminute_breakage::t10::TavaresT10;
        use comminute_core::material::builtin_material;
        let ore = builtin_material("copper_ore").unwrap();
        let t10 = T10Model::Tavares(TavaresT10 { a_pct: ore.t10_a_pct, b_prime: ore.t10_b_prime });
        let mut s = SceneSpec::single(0.005, DVec3::new(0.0, 0.0, 0.0052), DVec3::new(0.0, 0.0, -v));
        s.particle_material = ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 };
        s.gravity = DVec3::ZERO;
        s.mu_s = 0.0;
        s.mu_r = 0.0;
        s.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
        s.breakage = Some(SceneBreakage {
            ore: OreSpec {
                material: ore,
                t10,
                alpha: 0.8,
                criterion: crate::breakage::BreakageCriterion::SpecificEnergy { threshold_j_kg: 40.0 },
            },
            materials: vec![0],
            cutoff_diameter_m: 1.5e-3,
            classes_per_octave: 4,
            placement_tries: 10,
            seed: 3,
            sieves_m: vec![2e-3, 4e-3, 8e-3, 10e-3],
        });
        s.duration_s = 3e-4;
        s
    }

    /// Head-on onto a fixed plate, the normal force's work over the loading is all of the
    /// particle's kinetic energy (it stops at the deepest overlap): the particle receives its
    /// compliance share of it, `E_k = C_ore / (C_ore + C_steel) v^2 / 2`. Below the threshold
    /// nothing breaks; above it the one event has that energy and the mass is kept.
    #[test]
    fn an_impact_on_a_plate_breaks_with_the_compliance_share_of_the_kinetic_energy() {
        let share = compliance_share(
            &ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 },
            &ElasticMaterial::ct13_steel(),
        );
        let threshold_v = (2.0 * 40.0 / share).sqrt();
        let slow = run_scene(&impact(0.9 * threshold_v), &mut |_| {}).unwrap();
        let b = slow.breakage.unwrap();
        assert!(b.records.is_empty(), "{:?}", b.records);
        assert_eq!(b.counts.impacts, 1);
        for v in [1.2 * threshold_v, 2.0 * threshold_v] {
            let r = run_scene(&impact(v), &mut |_| {}).unwrap();
            let b = r.breakage.unwrap();
            assert_eq!(b.records.len(), 1, "v = {v}");
            let expected = share * 0.5 * v * v;
            let got = b.records[0].specific_energy_j_kg;
            eprintln!("v = {v:.2} m/s: E_k {got:.3} J/kg, expected {expected:.3}; {} progeny", b.records[0].n_progeny);
            assert!((got / expected - 1.0).abs() < 0.01, "E_k {got} against {expected}");
            let m0 = b.product_start.particle_mass_kg + b.product_start.fines_mass_kg;
            let m1 = b.product_end.particle_mass_kg + b.product_end.fines_mass_kg;
            assert!((m1 / m0 - 1.0).abs() < 1e-12);
            assert!(b.product_end.passing[2] > b.product_start.passing[2]);
            assert_eq!(b.product_start.passing, vec![0.0, 0.0, 0.0, 1.0]);
        }
    }

    /// A steel ball dropped onto a square plate of two triangles bounces as on the plane of the
    /// plate: fixed, and both moving up at 0.2 m/s (a second method for the mesh contacts of a
    /// scene). A rotating mesh is refused (a scene has no drum).
    #[test]
    fn a_drop_on_a_mesh_plate_is_a_drop_on_its_plane() {
        use crate::mesh::TriMesh;
        let plate = || {
            let c = |x: f64, y: f64| DVec3::new(x, y, 0.0);
            TriMesh::from_triangles(&[
                [c(-0.1, -0.1), c(0.1, -0.1), c(0.1, 0.1)],
                [c(-0.1, -0.1), c(0.1, 0.1), c(-0.1, 0.1)],
            ])
            .unwrap()
        };
        for v in [0.0, 0.2] {
            let up = DVec3::new(0.0, 0.0, v);
            let mut s = SceneSpec::single(0.0125, DVec3::new(0.01, -0.02, 0.06), DVec3::new(0.05, 0.0, 0.0));
            s.duration_s = 0.3;
            let mut on_plane = s.clone();
            on_plane.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap().with_velocity(up));
            let mut on_mesh = s.clone();
            on_mesh.meshes.push(MeshWall::translating(plate(), up, 0.0));
            let (a, b) = (run_scene(&on_plane, &mut |_| {}).unwrap(), run_scene(&on_mesh, &mut |_| {}).unwrap());
            let bounces = a.events.len();
            eprintln!(
                "plate at {v} m/s: {bounces} / {} contacts, z {} / {} m, vz {} / {} m/s",
                b.events.len(),
                a.positions_m[0].z,
                b.positions_m[0].z,
                a.velocities_m_s[0].z,
                b.velocities_m_s[0].z
            );
            assert!(bounces >= 3, "{bounces} bounces");
            // The plate has risen 0.3 v: the ball rests on it (less its weight's small overlap).
            let top = 0.3 * v + 0.0125;
            assert!((a.positions_m[0].z - top).abs() < 1e-5, "z {} against {top}", a.positions_m[0].z);
            assert_eq!(bounces, b.events.len());
            assert!(a.positions_m[0].distance(b.positions_m[0]) < 1e-9);
            assert!(a.velocities_m_s[0].distance(b.velocities_m_s[0]) < 1e-7);
            assert!((a.dissipated_j[0] / b.dissipated_j[0] - 1.0).abs() < 1e-9);
        }
        let mut s = SceneSpec::single(0.0125, DVec3::new(0.0, 0.0, 0.06), DVec3::ZERO);
        s.meshes.push(MeshWall::rotating(plate()));
        assert!(s.build().unwrap_err().to_string().contains("no drum"));
    }

    #[test]
    fn scene_breakage_settings_are_checked() {
        let mut s = impact(10.0);
        let b = s.breakage.as_mut().unwrap();
        b.materials = vec![1];
        assert!(s.build().unwrap_err().to_string().contains("beyond"));
        s.breakage.as_mut().unwrap().materials = vec![0, 0];
        assert!(s.build().unwrap_err().to_string().contains("twice"));
        s.breakage.as_mut().unwrap().materials = vec![0];
        s.breakage.as_mut().unwrap().sieves_m = vec![4e-3, 2e-3];
        assert!(s.build().unwrap_err().to_string().contains("increasing"));
    }

    #[test]
    fn overlapping_or_empty_scenes_are_errors() {
        let mut s = two_balls(0.5, 0.35);
        s.particles[1].position_m.x = -0.012;
        assert!(matches!(s.build(), Err(DemError::Insertion(_))));
        s.particles.clear();
        assert!(s.build().is_err());
    }
}
