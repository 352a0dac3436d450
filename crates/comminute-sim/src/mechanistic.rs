//! The mechanistic ball mill model of a configuration (M-40 .. M-43): the batch grinding of its
//! feed, the rate of every class and Austin's M-18 fitted to them, and the quantities the
//! outputs derive from them (S1, the position of the largest rate, Bond's check, the share of
//! surface breakage).

use std::time::Instant;

use comminute_core::{Material, SieveSeries, SizeDistribution};
use comminute_io::materials::MaterialLibrary;
use comminute_io::simulate_config::{MillToml, SimulateConfig};
use comminute_mechanistic::{
    AustinRateFit, BatchResult, ClassRate, CollisionEnvironment, Holdup, MechanisticModel, ModelOptions, RateOptions,
    fit_austin_rates,
};
use comminute_report::fmt_num;
use rayon::prelude::*;
use serde_json::json;

use crate::environment::environment;
use crate::error::{Result, SimError};
use crate::record::DemRecord;

/// Everything the mechanistic model computed for one mill and material.
#[derive(Debug, Clone)]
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

/// The material `name` of a configuration: from its material file (`[material] file`) over
/// `lib`, or from `lib`.
pub fn material(lib: &MaterialLibrary, cfg: &SimulateConfig, name: &str) -> Result<Material> {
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
        (None, None) => return Err(SimError::Input(format!("{}: no hold-up", cfg.path.display()))),
    };
    Ok(h.mass_kg(m.density_kg_m3)?)
}

/// Runs the mechanistic model: the batch of the configured feed, and the rate of every class
/// (in parallel on rayon's pool).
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

/// The mechanistic model of material `name` in `mill` with the collisions of its DEM record
/// `dem`, with the hold-up (kg) and the shell power (W). A mill whose DEM has no collision
/// above the cut-off is a result, not an error: no model (`None`), zero rates.
pub fn mechanistic_of_dem(
    lib: &MaterialLibrary,
    cfg: &SimulateConfig,
    mill: &MillToml,
    name: &str,
    dem: &DemRecord,
) -> Result<(Option<Mechanistic>, f64, Option<f64>)> {
    let mat = material(lib, cfg, name)?;
    let c = SimulateConfig { mill: mill.clone(), ..cfg.clone() };
    let h = holdup_kg(&c, mill, &mat)?;
    if dem.energies_ball_ball_j.is_empty() && dem.energies_ball_wall_j.is_empty() {
        return Ok((None, h, Some(dem.power_w)));
    }
    let (env, power) = environment(&c, Some(dem))?;
    Ok((Some(mechanistic(&c, &mat, &env, h)?), h, power))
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
        Some(v) => fmt_num(v * 1e6),
        None => format!("< {}", fmt_num(sieves.sizes().last().copied().unwrap_or(0.0) * 1e6)),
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
            fmt_num(f.mu_mm.value),
            fmt_num(f.lambda.value)
        )),
        Ok(f) => Ok(f.s1_per_min.value),
        Err(e) => Err(format!("the Austin fit failed: {e}")),
    }
}
