//! Simulated drop-weight tests (JK drop-weight test, MODELS.md M-1 and section 7): a steel weight
//! falls onto one ore particle resting on a steel anvil; the particle breaks in the DEM and its
//! progeny give the product size distribution, t10 and the t_n.
//!
//! The weight is a steel sphere of the given mass and diameter (its density follows), released
//! just above the particle at the speed of a fall from the height `h = Ecs m_p / (m_w g)`, so
//! that the nominal specific comminution energy is `Ecs` (kWh/t, `1 kWh/t = 3600 J/kg`). The
//! test ends at the first breakage event (the product is read right after it) or, for a
//! particle that survives, when the weight has rebounded; re-breakage of the progeny under the
//! weight is not simulated (see [`DropWeightOptions::t10_at_nominal_energy`]).

use comminute_breakage::fit::jk::{JkFit, fit_jk};
use glam::DVec3;
use serde::Serialize;

use crate::breakage::{BreakageSpec, OreSpec, T10Energy};
use crate::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel, compliance_share, rayleigh_time};
use crate::error::{DemError, Result};
use crate::walls::Plane;
use crate::world::{TimeStepKey, World};

/// The t_n reported by each test (n = parent size / sieve size).
pub const TN_N: [f64; 6] = [2.0, 4.0, 10.0, 25.0, 50.0, 75.0];

/// Settings shared by the tests of a series.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DropWeightOptions {
    /// The ore's breakage (fracture energies, t10 model, alpha, criterion).
    pub ore: OreSpec,
    /// The ore's elastic properties and density.
    pub ore_elastic: ElasticMaterial,
    /// The weight's and anvil's steel.
    pub steel: ElasticMaterial,
    /// Coefficient of restitution ore-steel.
    pub restitution: f64,
    /// Friction ore-steel.
    pub mu_s: f64,
    /// Mass of the weight (kg).
    pub weight_mass_kg: f64,
    /// Diameter of the weight (m).
    pub weight_diameter_m: f64,
    /// Progeny finer than `parent diameter / cutoff_ratio` are tallied as fines.
    pub cutoff_ratio: f64,
    /// Progeny size classes per octave.
    pub classes_per_octave: usize,
    /// Placement tries per progeny.
    pub placement_tries: usize,
    /// Fraction of the Rayleigh time of the particle for the time step.
    pub dt_fraction: f64,
    /// Evaluate t10 at the test's nominal `Ecs` (a check of the progeny generation: the product
    /// must then follow M-1 and M-3 exactly, up to the sampling of the progeny) rather than at the
    /// energy the particle received.
    pub t10_at_nominal_energy: bool,
}

/// One test's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DropWeightResult {
    /// Particle diameter (m).
    pub size_m: f64,
    /// Nominal specific comminution energy (kWh/t).
    pub ecs_kwh_t: f64,
    /// Seed of this test.
    pub seed: u64,
    /// Drop height above the particle (m).
    pub drop_height_m: f64,
    /// Whether the particle broke.
    pub broken: bool,
    /// Specific energy the particle received in the breaking (or last) impact (J/kg); `None`
    /// when the particle survived.
    pub received_j_kg: Option<f64>,
    /// The particle's fracture energy before the test (J/kg).
    pub fracture_energy_j_kg: f64,
    /// t10 of the product (%), from the progeny and fines.
    pub t10_pct: f64,
    /// t_n (%) at [`TN_N`].
    pub tn_pct: Vec<f64>,
    /// Progeny spheres.
    pub n_progeny: usize,
    /// Fines mass (kg).
    pub fines_mass_kg: f64,
    /// Product mass (progeny + fines) minus the particle's mass, relative (exactly conserved:
    /// ~1e-16).
    pub mass_error: f64,
    /// Time steps simulated.
    pub steps: u64,
}

/// A whole series and its JK fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DropWeightSeries {
    /// Every test.
    pub tests: Vec<DropWeightResult>,
    /// Fit of M-1 to (Ecs, t10) of the tests.
    pub fit: JkFit,
}

/// Runs one drop-weight test of a particle of diameter `size_m` (m) at `ecs_kwh_t` (kWh/t).
pub fn drop_weight_test(opts: &DropWeightOptions, size_m: f64, ecs_kwh_t: f64, seed: u64) -> Result<DropWeightResult> {
    use comminute_core::error::positive;
    positive("particle size (m)", size_m)?;
    positive("specific comminution energy Ecs (kWh/t)", ecs_kwh_t)?;
    positive("weight mass (kg)", opts.weight_mass_kg)?;
    positive("weight diameter (m)", opts.weight_diameter_m)?;
    positive("dt_fraction", opts.dt_fraction)?;
    if opts.cutoff_ratio <= 1.0 {
        return Err(DemError::Invalid(comminute_core::CoreError::OutOfRange {
            what: "progeny cut-off ratio (parent size / cut-off size)".into(),
            value: opts.cutoff_ratio,
            min: 1.0,
            max: f64::INFINITY,
        }));
    }
    let r_p = 0.5 * size_m;
    let r_w = 0.5 * opts.weight_diameter_m;
    let m_p = opts.ore_elastic.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * r_p.powi(3);
    let g = 9.81;
    let h = ecs_kwh_t * 3600.0 * m_p / (opts.weight_mass_kg * g);
    let mut weight = opts.steel;
    weight.density_kg_m3 = opts.weight_mass_kg / (4.0 / 3.0 * std::f64::consts::PI * r_w.powi(3));
    let mix = |a: &ElasticMaterial, b: &ElasticMaterial, e: f64, mu: f64| {
        PairParams::mix(a, b, e, mu, 0.0, NormalModel::HertzMindlin, RollingModel::None)
    };
    let ore_ore = mix(&opts.ore_elastic, &opts.ore_elastic, opts.restitution, opts.mu_s)?;
    let ore_steel = mix(&opts.ore_elastic, &weight, opts.restitution, opts.mu_s)?;
    let steel_steel = mix(&weight, &weight, opts.restitution, opts.mu_s)?;
    let ore_anvil = mix(&opts.ore_elastic, &opts.steel, opts.restitution, opts.mu_s)?;
    let weight_anvil = mix(&weight, &opts.steel, opts.restitution, opts.mu_s)?;
    let dt = opts.dt_fraction * rayleigh_time(r_p, &opts.ore_elastic);
    let mut w = World::new(dt, ore_ore, ore_anvil);
    w.gravity = DVec3::new(0.0, 0.0, -g);
    let p = w.add_sphere(DVec3::new(0.0, 0.0, r_p), DVec3::ZERO, r_p, opts.ore_elastic.density_kg_m3, 0);
    let v0 = (2.0 * g * h).sqrt();
    let wi = w.add_sphere(
        DVec3::new(0.0, 0.0, 2.0 * r_p + r_w + 1e-9),
        DVec3::new(0.0, 0.0, -v0),
        r_w,
        weight.density_kg_m3,
        1,
    );
    w.set_materials(vec![vec![ore_ore, ore_steel], vec![ore_steel, steel_steel]], vec![ore_anvil, weight_anvil])?;
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z)?);
    let share = compliance_share(&opts.ore_elastic, &weight);
    let mut ore = opts.ore.clone();
    ore.material.density_kg_m3 = opts.ore_elastic.density_kg_m3;
    w.enable_breakage(BreakageSpec {
        ores: vec![Some(ore), None],
        share: vec![vec![0.5, share], vec![1.0 - share, 0.5]],
        wall_share: vec![compliance_share(&opts.ore_elastic, &opts.steel), compliance_share(&weight, &opts.steel)],
        cutoff_diameter_m: size_m / opts.cutoff_ratio,
        classes_per_octave: opts.classes_per_octave,
        placement_tries: opts.placement_tries,
        seed,
        t10_energy: if opts.t10_at_nominal_energy { T10Energy::Nominal { ecs_kwh_t } } else { T10Energy::Received },
    })?;
    w.check_initial_overlaps()?;
    w.check_time_step_as(TimeStepKey::Fraction("dt_fraction", opts.dt_fraction))?;
    let e_f = w.ore_strength(p).map_or(f64::NAN, |s| s.fracture_energy_j_kg);
    // Contact time of the weight on the particle (Hertz, rough): a few of them bound the test.
    let max_steps = crate::world::step_count("dt_fraction", (0.02 * size_m / v0.max(1e-3)).max(2e-4), dt)? * 20;
    let mut steps = 0;
    let mut touched = false;
    while steps < max_steps {
        w.run(1)?;
        steps += 1;
        if !w.breakage_records().is_empty() {
            break;
        }
        let wz = w.pos[wi].z;
        touched |= wz < 2.0 * r_p + r_w;
        if touched && w.vel[wi].z > 0.0 && wz > 2.0 * w.radius[p] + r_w + 1e-6 {
            break;
        }
    }
    let sieves: Vec<f64> = TN_N.iter().map(|n| size_m / n).collect();
    let product = w.ore_product(&sieves)?;
    let rec = w.breakage_records().first().copied();
    let total = product.particle_mass_kg + product.fines_mass_kg;
    let tn_pct: Vec<f64> = product.passing.iter().map(|p| 100.0 * p).collect();
    Ok(DropWeightResult {
        size_m,
        ecs_kwh_t,
        seed,
        drop_height_m: h,
        broken: rec.is_some(),
        received_j_kg: rec.map(|r| r.specific_energy_j_kg),
        fracture_energy_j_kg: e_f,
        t10_pct: tn_pct[2],
        n_progeny: rec.map_or(0, |r| r.n_progeny as usize),
        fines_mass_kg: product.fines_mass_kg,
        mass_error: (total - m_p) / m_p,
        tn_pct,
        steps,
    })
}

/// Runs `repeats` tests at every (size m, Ecs kWh/t) condition, seeds `seed, seed + 1, ...`,
/// in parallel when rayon has threads (the results do not depend on it), and fits M-1 to all
/// of them.
pub fn drop_weight_series(
    opts: &DropWeightOptions,
    conditions: &[(f64, f64)],
    repeats: usize,
    seed: u64,
) -> Result<DropWeightSeries> {
    use rayon::prelude::*;
    if conditions.is_empty() || repeats == 0 {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(
            "a drop-weight series needs at least one condition and one repeat".into(),
        )));
    }
    let jobs: Vec<(f64, f64, u64)> = conditions
        .iter()
        .enumerate()
        .flat_map(|(c, &(d, e))| (0..repeats).map(move |k| (d, e, seed + (c * repeats + k) as u64)))
        .collect();
    let tests = jobs.par_iter().map(|&(d, e, s)| drop_weight_test(opts, d, e, s)).collect::<Result<Vec<_>>>()?;
    let ecs: Vec<f64> = tests.iter().map(|t| t.ecs_kwh_t).collect();
    let t10: Vec<f64> = tests.iter().map(|t| t.t10_pct).collect();
    let fit = fit_jk(&ecs, &t10)
        .map_err(|e| DemError::Invalid(comminute_core::CoreError::InsufficientData(format!("JK fit: {e}"))))?;
    Ok(DropWeightSeries { tests, fit })
}
