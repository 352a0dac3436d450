//! The pieces of `comminute simulate` shared with `sweep`, `validate` and the report writer
//! (`simulate_report`): the DEM record of a mill (`dem_record`), the collision environment
//! (`environment`), the mechanistic model's batch grinding and rates (`mechanistic`) and the
//! quantities derived from them. This module uses none of the command modules.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use comminute_core::{Material, SieveSeries, SizeDistribution};
use comminute_dem::events::{CollisionEvent, CollisionKind, merge_chatter};
use comminute_dem::mill::{MillSpec, run_mill};
use comminute_io::simulate_config::{EnvironmentSource, MillToml, SimulateConfig};
use comminute_io::table::Table;
use comminute_mechanistic::spectrum::ContactGeometry;
use comminute_mechanistic::{
    AustinRateFit, BatchResult, ClassRate, CollisionEnvironment, CollisionType, Holdup, MechanisticModel, ModelOptions,
    RateOptions, fit_austin_rates,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::Global;
use crate::common::{num, progress_bar, progress_update};

/// What the DEM run gives the mechanistic model (cached by `sweep`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DemRecord {
    /// The mill configuration that produced it.
    pub mill: MillToml,
    /// Balls.
    pub n_balls: usize,
    /// Mill speed (rpm).
    pub rpm: f64,
    /// Shell-torque power (W).
    pub power_w: f64,
    /// Dissipation-rate power (W).
    pub power_dissipation_w: f64,
    /// Length of the measuring window (s).
    pub measured_s: f64,
    /// Spectrum cut-off (J).
    pub cutoff_j: f64,
    /// Ball-ball collisions per second above the cut-off.
    pub frequency_ball_ball_per_s: f64,
    /// Ball-wall collisions per second above the cut-off.
    pub frequency_ball_wall_per_s: f64,
    /// Ball-ball collision energies (J) above the cut-off.
    pub energies_ball_ball_j: Vec<f64>,
    /// Ball-wall collision energies (J) above the cut-off.
    pub energies_ball_wall_j: Vec<f64>,
    /// Toe and shoulder angles (deg), if found.
    pub toe_shoulder_deg: Option<(f64, f64)>,
    /// Wall-clock time of the DEM (s).
    pub wall_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// The spectrum's statistics with the chatter of each pair merged over 1, 5 and 20 ms (the
    /// readings of one collision compared with `[CT13]` Fig. 3); empty in records of older versions.
    #[serde(default)]
    pub chatter: Vec<ChatterReading>,
}

/// The events of a DEM run above the cut-off with the chatter of each pair merged over a window
/// ([`comminute_dem::events::merge_chatter`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChatterReading {
    /// Merge window (ms).
    pub merge_ms: f64,
    /// Events per second above the cut-off.
    pub frequency_per_s: f64,
    /// Their median energy (J).
    pub median_energy_j: f64,
    /// Their mean energy (J).
    pub mean_energy_j: f64,
}

/// The ball-ball and ball-wall energies (J) above `cutoff_j` of the events that end in
/// `[t0, t1)`, with the chatter of each pair merged over `merge_ms`.
fn merged_energies(events: &[CollisionEvent], merge_ms: f64, cutoff_j: f64, (t0, t1): (f64, f64)) -> [Vec<f64>; 2] {
    let merged = merge_chatter(events, merge_ms * 1e-3);
    let of = |kind| {
        merged
            .iter()
            .filter(|e| e.kind == kind && e.e_normal_j >= cutoff_j && e.t_end_s >= t0 && e.t_end_s < t1)
            .map(|e| e.e_normal_j)
            .collect()
    };
    [of(CollisionKind::BallBall), of(CollisionKind::BallWall)]
}

/// Runs the DEM of `m` on `threads` threads (the results do not depend on it), with a progress
/// bar unless `quiet`; a mill of more than [`comminute_dem::world::MAX_PARTICLES`] balls only with
/// `allow_large`.
pub fn dem_record(m: &MillToml, quiet: bool, threads: usize, allow_large: bool) -> Result<DemRecord> {
    let spec = MillSpec { threads: threads.max(1), allow_large, ..m.spec() };
    let bar = progress_bar("DEM ", quiet);
    let mut progress = |f: f64| progress_update(&bar, f);
    let r = run_mill(&spec, &mut progress).context("DEM of the mill")?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let s = &r.spectrum;
    let window = (r.simulated_s - r.measured_s, r.simulated_s);
    let chatter = [1.0, 5.0, 20.0]
        .iter()
        .map(|&ms| {
            let mut e = merged_energies(&r.events, ms, s.cutoff_j, window).concat();
            e.sort_by(f64::total_cmp);
            let n = e.len();
            ChatterReading {
                merge_ms: ms,
                frequency_per_s: n as f64 / r.measured_s,
                median_energy_j: if n > 0 { e[n / 2] } else { 0.0 },
                mean_energy_j: if n > 0 { e.iter().sum::<f64>() / n as f64 } else { 0.0 },
            }
        })
        .collect();
    // The spectrum the model takes: every contact its own event, or the pairs' chatter merged.
    let (energies_bb, energies_bw, frequency_bb, frequency_bw) = if m.merge_chatter_ms > 0.0 {
        let [bb, bw] = merged_energies(&r.events, m.merge_chatter_ms, s.cutoff_j, window);
        let (fbb, fbw) = (bb.len() as f64 / r.measured_s, bw.len() as f64 / r.measured_s);
        (bb, bw, fbb, fbw)
    } else {
        (
            s.energies_ball_ball_j.clone(),
            s.energies_ball_wall_j.clone(),
            s.ball_ball.frequency_per_s,
            s.ball_wall.frequency_per_s,
        )
    };
    Ok(DemRecord {
        chatter,
        frequency_ball_ball_per_s: frequency_bb,
        frequency_ball_wall_per_s: frequency_bw,
        energies_ball_ball_j: energies_bb,
        energies_ball_wall_j: energies_bw,
        mill: m.clone(),
        n_balls: r.n_balls,
        rpm: r.rpm,
        power_w: r.power_torque_w,
        power_dissipation_w: r.power_dissipation_w,
        measured_s: r.measured_s,
        cutoff_j: s.cutoff_j,
        toe_shoulder_deg: r.toe_shoulder_deg,
        wall_s: r.wall_s,
        particle_steps_per_s: r.particle_steps_per_s,
    })
}

/// Contact geometries of the mill's media for capture (M-42), with the given elastic properties.
fn geometries(ball_mm: f64, young_pa: f64, poisson: f64) -> Result<(ContactGeometry, ContactGeometry)> {
    let r = 0.5e-3 * ball_mm;
    Ok((
        ContactGeometry::from_bodies(r, r, young_pa, poisson, young_pa, poisson)?,
        ContactGeometry::from_bodies(r, f64::INFINITY, young_pa, poisson, young_pa, poisson)?,
    ))
}

/// The collision environment from a DEM record.
pub fn environment_from_dem(rec: &DemRecord, cfg: &SimulateConfig) -> Result<CollisionEnvironment> {
    let (gbb, gbw) = geometries(rec.mill.ball_mm, cfg.young_pa, cfg.poisson)?;
    let bb = CollisionType::from_samples(
        "ball-ball",
        &rec.energies_ball_ball_j,
        rec.cutoff_j,
        rec.frequency_ball_ball_per_s,
        cfg.bins_per_decade,
        gbb,
    )?;
    let bw = CollisionType::from_samples(
        "ball-wall",
        &rec.energies_ball_wall_j,
        rec.cutoff_j,
        rec.frequency_ball_wall_per_s,
        cfg.bins_per_decade,
        gbw,
    )?;
    Ok(CollisionEnvironment::new(vec![bb, bw])?)
}

fn read_cdf(path: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let t = Table::read(path)?;
    t.require_rows(1, "a collision energy spectrum")?;
    Ok((t.positive("energy_j")?, t.numbers_in("cumulative_fraction", 0.0, 1.0, "a cumulative fraction")?))
}

/// Median collision energy (J) over all collision types: from the DEM's events themselves when
/// the spectrum comes from a DEM run (the exact median of the events above the cut-off), else
/// from the binned spectra of the tables (the bin energy where the cumulative frequency reaches
/// one half). The one definition `simulate` and `sweep` report.
pub fn median_collision_energy_j(dem: Option<&DemRecord>, env: &CollisionEnvironment) -> Option<f64> {
    match dem {
        Some(d) => dem_median_energy_j(d),
        None => env.median_energy_j(),
    }
}

/// The median of a DEM run's collision energies above its cut-off, both types (J).
pub fn dem_median_energy_j(d: &DemRecord) -> Option<f64> {
    let mut all: Vec<f64> =
        d.energies_ball_ball_j.iter().chain(&d.energies_ball_wall_j).copied().filter(|e| *e >= d.cutoff_j).collect();
    all.sort_by(f64::total_cmp);
    (!all.is_empty()).then(|| all[all.len() / 2])
}

/// The environment and (when known) the shell power: from DEM (run or given) or from tables.
pub fn environment(cfg: &SimulateConfig, dem: Option<&DemRecord>) -> Result<(CollisionEnvironment, Option<f64>)> {
    match (&cfg.environment, dem) {
        (EnvironmentSource::Dem, Some(rec)) => Ok((environment_from_dem(rec, cfg)?, Some(rec.power_w))),
        (EnvironmentSource::Dem, None) => bail!("internal: DEM environment without a DEM record"),
        (EnvironmentSource::Tables { ball_ball, ball_wall, power_w, bins_per_decade }, _) => {
            let (gbb, gbw) = geometries(cfg.mill.ball_mm, cfg.young_pa, cfg.poisson)?;
            let mut types = Vec::new();
            for (name, src, g) in [("ball-ball", ball_ball, gbb), ("ball-wall", ball_wall, gbw)] {
                if let Some((p, f)) = src {
                    let (e, c) = read_cdf(p)?;
                    types.push(
                        CollisionType::from_cdf_refined(name, &e, &c, *f, *bins_per_decade, g)
                            .with_context(|| format!("{}", p.display()))?,
                    );
                }
            }
            Ok((CollisionEnvironment::new(types)?, *power_w))
        }
    }
}

/// The mechanistic model of material `name` in `mill` with the collisions of its DEM record
/// `dem`, with the hold-up (kg) and the shell power (W). A mill whose DEM has no collision
/// above the cut-off is a result, not an error: no model (`None`), zero rates.
pub fn mechanistic_of_dem(
    global: &Global,
    cfg: &SimulateConfig,
    mill: &MillToml,
    name: &str,
    dem: &DemRecord,
) -> Result<(Option<Mechanistic>, f64, Option<f64>)> {
    let mat = material(global, cfg, name)?;
    let c = SimulateConfig { mill: mill.clone(), ..cfg.clone() };
    let h = holdup_kg(&c, mill, &mat)?;
    if dem.energies_ball_ball_j.is_empty() && dem.energies_ball_wall_j.is_empty() {
        return Ok((None, h, Some(dem.power_w)));
    }
    let (env, power) = environment(&c, Some(dem))?;
    Ok((Some(mechanistic(&c, &mat, &env, h)?), h, power))
}

/// The material of a configuration: from its file, `--materials`, or the library.
pub fn material(global: &Global, cfg: &SimulateConfig, name: &str) -> Result<Material> {
    let lib = global.library()?;
    Ok(match &cfg.material_file {
        Some(f) => lib.with_file(f)?.get(name),
        None => lib.get(name),
    }?)
}

/// Powder hold-up (kg) of a configuration for a material in a mill.
pub fn holdup_kg(cfg: &SimulateConfig, mill: &MillToml, m: &Material) -> Result<f64> {
    let h = match (cfg.holdup_kg, cfg.powder_filling) {
        (Some(kg), _) => Holdup::Mass { kg },
        (None, Some(u)) => Holdup::cylinder(mill.diameter_m, mill.length_m, mill.ball_filling, u),
        (None, None) => bail!("no hold-up"),
    };
    Ok(h.mass_kg(m.density_kg_m3)?)
}

/// Everything the mechanistic model computed for one mill and material.
pub struct Mechanistic {
    /// The model.
    pub model: MechanisticModel,
    /// The batch grinding of the configured feed.
    pub batch: BatchResult,
    /// P80 (m) at each output time (`None` below the finest sieve), the feed first.
    pub p80_m: Vec<Option<f64>>,
    /// Rate of every breakable class (narrow-size tests).
    pub rates: Vec<ClassRate>,
    /// Austin's M-18 fitted to the rates, or why it failed.
    pub austin: std::result::Result<AustinRateFit, String>,
    /// Wall-clock seconds of the batch run and of the rates.
    pub wall_s: [f64; 2],
}

/// Runs the mechanistic model: the batch of the configured feed, and the rate of every class.
pub fn mechanistic(cfg: &SimulateConfig, m: &Material, env: &CollisionEnvironment, holdup: f64) -> Result<Mechanistic> {
    let opts = ModelOptions {
        discretisation: cfg.discretisation,
        bed: cfg.bed,
        damage: cfg.damage,
        surface_breakage: cfg.surface_breakage,
        kappa: cfg.kappa,
        king_alpha: None,
    };
    let model = MechanisticModel::new(m, cfg.sieves.clone(), env, holdup, &opts)?;
    let t0 = Instant::now();
    let mut times = vec![0.0];
    times.extend(&cfg.times_s);
    let batch = model.simulate(&cfg.feed, &times)?;
    let t1 = Instant::now();
    let p80_m = batch
        .retained
        .iter()
        .map(|w| {
            SizeDistribution::from_retained(cfg.sieves.clone(), w.iter().map(|v| v.max(0.0)).collect())
                .ok()
                .and_then(|d| d.percent_passing_size(80.0).ok())
        })
        .collect();
    let n = cfg.sieves.n_classes();
    let rates = (0..n - 1)
        .into_par_iter()
        .map(|i| comminute_mechanistic::rates::class_rate(&model, i, &RateOptions::default()))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let t2 = Instant::now();
    let d: Vec<f64> = rates.iter().map(|r| r.size_m).collect();
    let k: Vec<f64> = rates.iter().map(|r| r.rate_per_s).collect();
    let austin = fit_austin_rates(&d, &k).map_err(|e| e.to_string());
    Ok(Mechanistic { model, batch, p80_m, rates, austin, wall_s: [(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64()] })
}

fn est(p: &comminute_breakage::fit::common::ParamEstimate) -> serde_json::Value {
    json!({"value": p.value, "std_error": p.std_error})
}

/// The Austin fit as JSON (with units in the keys).
pub fn austin_json(a: &std::result::Result<AustinRateFit, String>) -> serde_json::Value {
    match a {
        Ok(f) => json!({
            "S1_per_min": est(&f.s1_per_min), "a": est(&f.a), "mu_mm": est(&f.mu_mm), "Lambda": est(&f.lambda),
            "r2_ln_k": f.r2_ln, "size_of_max_mm": f.size_of_max_mm, "points": f.n, "at_bound": f.at_bound,
        }),
        Err(e) => json!({"error": e}),
    }
}

/// The rate at 1 mm (1/min): log-linear interpolation between the class rates (the textbook
/// `S1`; `None` when 1 mm is outside the classes).
pub fn k_at_1mm(rates: &[ClassRate]) -> Option<f64> {
    let pts: Vec<(f64, f64)> =
        rates.iter().filter(|r| r.rate_per_s > 0.0).map(|r| (r.size_m.ln(), (r.rate_per_s * 60.0).ln())).collect();
    let x = 1e-3f64.ln();
    pts.windows(2).find(|w| (w[0].0 - x) * (w[1].0 - x) <= 0.0).map(|w| {
        let t = (x - w[0].0) / (w[1].0 - w[0].0);
        (w[0].1 + t * (w[1].1 - w[0].1)).exp()
    })
}

/// Size of the largest rate among the classes (m).
pub fn size_of_max_rate(rates: &[ClassRate]) -> Option<f64> {
    rates.iter().filter(|r| r.rate_per_s > 0.0).max_by(|a, b| a.rate_per_s.total_cmp(&b.rate_per_s)).map(|r| r.size_m)
}

/// Where the largest rate lies: `"interior"` (a maximum inside the size range), `"coarsest"` or
/// `"finest"` (at the edge of the classes: the rates rise or fall to the end of the range, and
/// the true maximum, if any, lies outside it); `None` without positive rates.
pub fn max_rate_position(rates: &[ClassRate]) -> Option<&'static str> {
    let pos: Vec<&ClassRate> = rates.iter().filter(|r| r.rate_per_s > 0.0).collect();
    let k = (0..pos.len()).max_by(|&a, &b| pos[a].rate_per_s.total_cmp(&pos[b].rate_per_s))?;
    // Classes run from the coarsest.
    Some(if k == 0 {
        "coarsest"
    } else if k + 1 == pos.len() {
        "finest"
    } else {
        "interior"
    })
}

/// A P80 (m) as micrometres for tables and reports: the value, or `"< X"` with X the finest
/// sieve (um) when the P80 lies below it (`None`).
pub fn p80_label_um(p80_m: Option<f64>, sieves: &SieveSeries) -> String {
    match p80_m {
        Some(v) => num(v * 1e6),
        None => format!("< {}", num(sieves.sizes().last().copied().unwrap_or(0.0) * 1e6)),
    }
}

/// Bond's dry-grinding factor (Rowland's EF1).
pub const BOND_DRY_FACTOR: f64 = 1.3;

/// Bond's law at the mill's specific energy, for the P80 over time (a check of the product's
/// fineness, not a model of it): the work index of the material times Bond's dry-grinding factor
/// 1.3 and the diameter factor `(2.44 / D)^0.2`, the feed's P80, and `E = P/M t` (kWh/t) at
/// each output time; `None` without a work index, a power or a feed P80.
pub fn bond_p80_m(
    mat: &Material,
    diameter_m: f64,
    specific_power_kw_t: Option<f64>,
    times_s: &[f64],
    feed_p80_m: Option<f64>,
) -> Option<Vec<f64>> {
    let wi = mat.bond_wi_kwh_t? * BOND_DRY_FACTOR * (2.44 / diameter_m).powf(0.2);
    let (pm, f80) = (specific_power_kw_t?, feed_p80_m?);
    times_s
        .iter()
        .map(|t| {
            let e = pm * t / 3600.0;
            if e <= 0.0 { Some(f80) } else { comminute_pbm::power::bond_product_p80_m(wi, f80, e).ok() }
        })
        .collect()
}

/// The rate (1/s) at which surface breakage removes mass from each class at the start of a
/// narrow-size test, `kappa` times the class's capture rate (M-40 `D_s`, the unbroken share
/// taken as 1), for the share of surface breakage in `k_i`.
pub fn surface_rates_per_s(mech: &Mechanistic) -> Vec<f64> {
    let kappa = mech.model.kappa();
    mech.rates.iter().map(|r| kappa * mech.model.classes()[r.class - 1].capture_rate_per_s).collect()
}

/// The Austin fit's S1 (1/min) when the fit is usable, or why it is not: its `mu` or `Lambda`
/// at a bound (no maximum in the size range: S1 is then an extrapolation of the fitted curve,
/// not a property of the rates), or the fit failed.
pub fn austin_s1(austin: &std::result::Result<AustinRateFit, String>) -> std::result::Result<f64, String> {
    match austin {
        Ok(f) if f.at_bound => Err(format!(
            "not reported: the Austin fit sits at a bound (mu = {} mm, Lambda = {}), the rates have no maximum in the size range",
            num(f.mu_mm.value),
            num(f.lambda.value)
        )),
        Ok(f) => Ok(f.s1_per_min.value),
        Err(e) => Err(format!("the Austin fit failed: {e}")),
    }
}

#[cfg(test)]
mod median_tests {
    use super::*;

    #[test]
    fn the_dem_median_is_the_median_of_the_events_above_the_cut_off_of_both_types() {
        let rec = DemRecord {
            mill: MillToml::default(),
            n_balls: 1,
            rpm: 1.0,
            power_w: 1.0,
            power_dissipation_w: 1.0,
            measured_s: 1.0,
            cutoff_j: 1e-4,
            frequency_ball_ball_per_s: 3.0,
            frequency_ball_wall_per_s: 2.0,
            energies_ball_ball_j: vec![5e-3, 1e-5, 2e-3, 4e-3],
            energies_ball_wall_j: vec![1e-3, 3e-3],
            toe_shoulder_deg: None,
            wall_s: 0.0,
            particle_steps_per_s: 0.0,
            chatter: Vec::new(),
        };
        // Above 1e-4 J: 1, 2, 3, 4, 5 mJ -> 3 mJ.
        assert_eq!(dem_median_energy_j(&rec), Some(3e-3));
        let empty = DemRecord { energies_ball_ball_j: vec![1e-5], energies_ball_wall_j: Vec::new(), ..rec };
        assert_eq!(dem_median_energy_j(&empty), None);
    }
}
