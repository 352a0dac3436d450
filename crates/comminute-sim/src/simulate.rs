//! The main job: the DEM of the configuration's mill (or the spectra tables of another DEM
//! code) -> the collision environment -> the mechanistic model's batch grinding and rates
//! (M-40 .. M-43), and the summary that `comminute simulate` writes as `summary.json`.

use std::time::Instant;

use comminute_core::Material;
use comminute_dem::progress::Progress;
use comminute_io::materials::MaterialLibrary;
use comminute_io::simulate_config::{EnvironmentSource, SimulateConfig};
use comminute_mechanistic::CollisionEnvironment;
use serde_json::json;

use crate::environment::{environment, median_collision_energy_j};
use crate::error::Result;
use crate::mechanistic::{
    BOND_DRY_FACTOR, Mechanistic, austin_json, austin_s1, bond_p80_m, holdup_kg, k_at_1mm, material, max_rate_position,
    mechanistic, size_of_max_rate, surface_rates_per_s,
};
use crate::record::{DemRecord, dem_record};

/// How a simulation runs (not what it computes: its results do not depend on these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunOptions {
    /// Threads of the DEM (0: all cores).
    pub threads: usize,
    /// Run a DEM mill of more than [`comminute_dem::limits::MAX_PARTICLES`] balls (refused
    /// otherwise, with the estimate, before anything is allocated).
    pub allow_large: bool,
}

impl RunOptions {
    /// The DEM's threads: `threads`, or all cores for 0.
    pub fn dem_threads(&self) -> usize {
        if self.threads > 0 { self.threads } else { std::thread::available_parallelism().map_or(1, |n| n.get()) }
    }
}

/// A finished simulation: the configuration, the material, the DEM record (when the spectra
/// came from DEM), the collision environment, the shell power, the hold-up and the model's
/// results.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The configuration.
    pub config: SimulateConfig,
    /// The material ground.
    pub material: Material,
    /// The DEM record of the mill (`None` when the spectra came from tables).
    pub dem: Option<DemRecord>,
    /// The collision environment the model used.
    pub environment: CollisionEnvironment,
    /// The shell power (W), when known.
    pub power_w: Option<f64>,
    /// The powder hold-up (kg).
    pub holdup_kg: f64,
    /// The mechanistic model's batch grinding, rates and Austin fit.
    pub mechanistic: Mechanistic,
    /// Wall-clock seconds of the whole simulation.
    pub wall_s: f64,
}

/// The material of a configuration, checked before a run: [`material`] of its `[material]`.
pub fn config_material(lib: &MaterialLibrary, cfg: &SimulateConfig) -> Result<Material> {
    material(lib, cfg, &cfg.material)
}

/// Runs the simulation of `cfg` with the materials of `lib`: the DEM of its mill when its
/// spectra come from DEM (`progress` is told the fraction of the DEM done and may stop it),
/// then the mechanistic model.
pub fn simulate(
    cfg: &SimulateConfig,
    lib: &MaterialLibrary,
    opts: &RunOptions,
    progress: &mut dyn Progress,
) -> Result<Simulation> {
    let t0 = Instant::now();
    let mat = config_material(lib, cfg)?;
    let dem = match cfg.environment {
        EnvironmentSource::Dem => Some(dem_record(&cfg.mill, opts.dem_threads(), opts.allow_large, progress)?),
        EnvironmentSource::Tables { .. } => None,
    };
    let (env, power_w) = environment(cfg, dem.as_ref())?;
    let holdup = holdup_kg(cfg, &cfg.mill, &mat)?;
    let mech = mechanistic(cfg, &mat, &env, holdup)?;
    Ok(Simulation {
        config: cfg.clone(),
        material: mat,
        dem,
        environment: env,
        power_w,
        holdup_kg: holdup,
        mechanistic: mech,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

impl Simulation {
    /// The specific power P/M (kW/t), when the power is known.
    pub fn specific_power_kw_t(&self) -> Option<f64> {
        self.power_w.map(|p| p / self.holdup_kg) // W/kg = kW/t
    }

    /// The product at each output time as cumulative % passing each sieve (`[time][sieve]`,
    /// the sieve the upper size of each class; negative fractions of the integration as 0).
    pub fn passing_pct(&self) -> Vec<Vec<f64>> {
        let n = self.config.sieves.n_classes();
        let passing = |w: &[f64]| -> Vec<f64> {
            (0..n).map(|i| 100.0 * w[i..].iter().map(|v| v.max(0.0)).sum::<f64>().min(1.0)).collect()
        };
        self.mechanistic.batch.retained.iter().map(|w| passing(w)).collect()
    }

    /// The median collision energy (J) ([`median_collision_energy_j`]).
    pub fn median_collision_energy_j(&self) -> Option<f64> {
        median_collision_energy_j(self.dem.as_ref(), &self.environment)
    }

    /// Bond's P80 (m) at each output time ([`bond_p80_m`]), when the material has a work index.
    pub fn bond_p80_m(&self) -> Option<Vec<f64>> {
        let mech = &self.mechanistic;
        bond_p80_m(
            &self.material,
            self.config.mill.diameter_m,
            self.specific_power_kw_t(),
            &mech.batch.times_s,
            mech.p80_m[0],
        )
    }

    /// Where the surface-breakage fraction kappa (M-40a) came from.
    pub fn kappa_source(&self) -> String {
        let (cfg, mat) = (&self.config, &self.material);
        if !cfg.surface_breakage {
            "surface breakage off".into()
        } else if cfg.kappa.is_some() {
            "[model] kappa of the configuration".into()
        } else if mat.kappa_source.is_empty() {
            format!("material {}", mat.name)
        } else {
            mat.kappa_source.clone()
        }
    }

    /// The summary of the simulation (what `comminute simulate` writes as `summary.json`, with
    /// the units in the keys), `wall_s` its total wall-clock seconds.
    pub fn summary(&self, wall_s: f64) -> serde_json::Value {
        let (cfg, mat, mech, env, dem) =
            (&self.config, &self.material, &self.mechanistic, &self.environment, &self.dem);
        let times_min: Vec<f64> = mech.batch.times_s.iter().map(|t| t / 60.0).collect();
        let surface = surface_rates_per_s(mech);
        let bond = self.bond_p80_m();
        json!({
            "material": mat.name,
            "mill": {
                "diameter_m": cfg.mill.diameter_m, "length_m": cfg.mill.length_m, "speed_fraction": cfg.mill.speed_fraction,
                "ball_filling": cfg.mill.ball_filling, "ball_mm": cfg.mill.ball_mm, "liner": cfg.mill.liner,
                "lifters": cfg.mill.lifters, "rolling": cfg.mill.rolling,
            },
            "spectrum_source": if dem.is_some() { "dem" } else { "tables" },
            "dem": dem.as_ref().map(|d| json!({
                "n_balls": d.n_balls, "rpm": d.rpm, "power_torque_w": d.power_w, "power_dissipation_w": d.power_dissipation_w,
                "measured_s": d.measured_s, "cutoff_j": d.cutoff_j, "wall_s": d.wall_s, "particle_steps_per_s": d.particle_steps_per_s,
                "toe_deg": d.toe_shoulder_deg.map(|t| t.0), "shoulder_deg": d.toe_shoulder_deg.map(|t| t.1),
            })),
            "power_w": self.power_w,
            "holdup_kg": self.holdup_kg,
            "specific_power_kw_t": self.specific_power_kw_t(),
            "collision_frequency_per_s": env.frequency_per_s(),
            "median_collision_energy_j": self.median_collision_energy_j(),
            "collision_types": env.types.iter().map(|t| json!({
                "type": t.name, "frequency_per_s": t.frequency_per_s, "median_energy_j": t.median_energy_j(),
                "mean_energy_j": t.mean_energy_j(), "dissipation_w": t.power_w(), "bins": t.bins.len(),
                "k_g_m": t.geometry.k_g_m, "k_e_pa": t.geometry.k_e_pa,
            })).collect::<Vec<_>>(),
            "S1_per_min": k_at_1mm(&mech.rates),
            "austin": austin_json(&mech.austin),
            "size_of_max_rate_mm": size_of_max_rate(&mech.rates).map(|d| d * 1e3),
            "max_rate_position": max_rate_position(&mech.rates),
            "austin_S1_per_min": austin_s1(&mech.austin).ok(),
            "austin_S1_note": austin_s1(&mech.austin).err(),
            "k_per_min": mech.rates.iter().zip(&surface).map(|(r, su)| json!({
                "class": r.class, "upper_mm": r.upper_m * 1e3, "lower_mm": r.lower_m * 1e3, "size_mm": r.size_m * 1e3,
                "k_per_min": r.rate_per_s * 60.0, "std_error_per_min": r.std_error_per_s.map(|s| s * 60.0),
                "surface_rate_per_min": su * 60.0, "surface_share": if r.rate_per_s > 0.0 { Some(su / r.rate_per_s) } else { None },
                "r2": r.r2, "points_used": r.points_used, "initial_k_per_min": r.initial_rate_per_s * 60.0,
            })).collect::<Vec<_>>(),
            "p80_um": times_min.iter().zip(&mech.p80_m).enumerate().map(|(k, (t, p))| json!({
                "time_min": t, "p80_um": p.map(|v| v * 1e6),
                "bond_p80_um": bond.as_ref().map(|b| b[k] * 1e6),
            })).collect::<Vec<_>>(),
            "bond": mat.bond_wi_kwh_t.map(|wi| json!({
                "work_index_kwh_t": wi, "dry_factor": BOND_DRY_FACTOR, "diameter_factor": (2.44 / cfg.mill.diameter_m).powf(0.2),
                "note": "Bond's law at the DEM's specific power P/M, from the feed's P80: a check of the product's fineness",
            })),
            "feed_retained": cfg.feed,
            "classes": mech.model.classes().iter().enumerate().map(|(i, c)| json!({
                "class": i + 1, "size_mm": c.size_m * 1e3, "particle_mass_kg": c.particle_mass_kg, "e50_j_kg": c.e50_j_kg,
                "sigma": c.sigma, "capture_rate_per_s": c.capture_rate_per_s, "mean_n_cap": c.mean_n_cap,
                "mean_specific_energy_j_kg": c.mean_specific_energy_j_kg, "energy_nodes": c.nodes,
            })).collect::<Vec<_>>(),
            "kappa_surface_breakage": mech.model.kappa(),
            "kappa_source": self.kappa_source(),
            "model": {"damage": cfg.damage, "surface_breakage": cfg.surface_breakage, "capture_young_pa": cfg.young_pa,
                      "capture_poisson": cfg.poisson, "bed": cfg.bed, "bins_per_decade": cfg.bins_per_decade,
                      "discretisation": cfg.discretisation},
            "solver": mech.batch.stats,
            "wall_s": {"total": wall_s, "batch": mech.wall_s[0], "rates": mech.wall_s[1]},
        })
    }
}
