//! Sweeps: DEM + the mechanistic model over a grid of mill conditions and materials (the
//! `[sweep]` table of a `simulate` configuration), the mills in parallel, with each DEM record
//! cached by its mill configuration so that a material sweep never reruns the DEM. Each point
//! gets S1, the k_i, P/M, the median collision energy and frequency, and S1 / S1_ref next to
//! the Austin and Herbst-Fuerstenau scale-up predictions (M-27 .. M-31) at the reference
//! condition (the `[mill]` table).

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use comminute_dem::progress::{Progress, Stoppable};
use comminute_io::materials::MaterialLibrary;
use comminute_io::simulate_config::{EnvironmentSource, LinerKind, MillToml, SimulateConfig};
use comminute_pbm::scaleup::{HfFilling, MillConditions, ScaleUp, ScaleUpModel};
use rayon::prelude::*;
use serde_json::json;

use crate::error::{Context, Result, SimError};
use crate::mechanistic::{
    Mechanistic, austin_json, austin_s1, k_at_1mm, material, mechanistic_of_dem, size_of_max_rate,
};
use crate::record::{DemRecord, dem_median_energy_j, dem_record};

/// 64-bit FNV-1a of a string: a stable file name for a cached record.
fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The file of the cache folder `cache` that holds the DEM record of `mill`.
pub fn cache_file(cache: &Path, mill: &MillToml) -> std::path::PathBuf {
    cache.join(format!("dem-{:016x}.json", fnv1a(&mill.cache_key())))
}

/// The DEM record of a mill: from the cache folder `cache` when the same mill was run before
/// (`true`), else a new run on one thread (written to the cache atomically; `false`).
/// `progress` is told the fraction of a new run done and may stop it.
pub fn cached_dem(
    mill: &MillToml,
    cache: &Path,
    allow_large: bool,
    progress: &mut dyn Progress,
) -> Result<(DemRecord, bool)> {
    let file = cache_file(cache, mill);
    if file.is_file() {
        let text = std::fs::read_to_string(&file)
            .map_err(|e| SimError::File { path: file.clone(), message: format!("reading: {e}") })?;
        if let Ok(rec) = serde_json::from_str::<DemRecord>(&text)
            && rec.mill == *mill
        {
            return Ok((rec, true));
        }
    }
    // One thread: the mills of a sweep run side by side, one per core.
    let rec = dem_record(mill, 1, allow_large, progress)?;
    let text = serde_json::to_string(&rec)
        .map_err(|e| SimError::File { path: file.clone(), message: format!("encoding: {e}") })?;
    comminute_io::atomic::write_atomic(&file, text.as_bytes())?;
    Ok((rec, false))
}

/// One grid point: the mill and the material.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The mill.
    pub mill: MillToml,
    /// The material's name.
    pub material: String,
}

/// The grid points of a `[sweep]`, in the order of its tables.
pub fn grid(cfg: &SimulateConfig) -> Result<Vec<Point>> {
    let Some(sw) = &cfg.sweep else { return Err(SimError::Input(format!("{}: no [sweep] table", cfg.path.display()))) };
    let base = &cfg.mill;
    let speeds = sw.speed_fraction.clone().unwrap_or(vec![base.speed_fraction]);
    let fillings = sw.ball_filling.clone().unwrap_or(vec![base.ball_filling]);
    let diameters = sw.diameter_m.clone().unwrap_or(vec![base.diameter_m]);
    let balls = sw.ball_mm.clone().unwrap_or(vec![base.ball_mm]);
    let liners = sw.liner.clone().unwrap_or(vec![base.liner]);
    let materials = sw.material.clone().unwrap_or(vec![cfg.material.clone()]);
    let mut out = Vec::new();
    for &d in &diameters {
        for &b in &balls {
            for &l in &liners {
                for &j in &fillings {
                    for &s in &speeds {
                        // Geometric similarity: length and lifters scale with the diameter.
                        let scale = d / base.diameter_m;
                        let mill = MillToml {
                            diameter_m: d,
                            length_m: base.length_m * scale,
                            lifter_height_mm: base.lifter_height_mm * scale,
                            lifter_width_mm: base.lifter_width_mm * scale,
                            ball_mm: b,
                            liner: l,
                            // Square bars and a smooth shell take no face angle.
                            lifter_face_angle_deg: base.lifter_face_angle_deg.filter(|_| l == LinerKind::Trapezoid),
                            ball_filling: j,
                            speed_fraction: s,
                            ..base.clone()
                        };
                        for m in &materials {
                            out.push(Point { mill: mill.clone(), material: m.clone() });
                        }
                    }
                }
            }
        }
    }
    Ok(out)
}

/// The mill conditions of the scale-up relations (M-27 .. M-32).
pub fn conditions(m: &MillToml) -> Result<MillConditions> {
    Ok(MillConditions::new(m.diameter_m, m.ball_filling, m.speed_fraction, m.ball_mm * 1e-3)?)
}

/// A sweep checked and ready to run: its grid points and its distinct mills.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The configuration.
    pub config: SimulateConfig,
    /// The grid points, in the order of the `[sweep]` tables.
    pub points: Vec<Point>,
    /// The distinct mills of the grid, the reference (`[mill]`) first: one DEM each.
    pub mills: Vec<MillToml>,
}

impl SweepPlan {
    /// Checks every grid point of `cfg` (its mill, its scale-up conditions, its material in
    /// `lib`) before any DEM runs.
    pub fn new(cfg: &SimulateConfig, lib: &MaterialLibrary) -> Result<Self> {
        if !matches!(cfg.environment, EnvironmentSource::Dem) {
            return Err(SimError::Input(format!(
                "{}: a sweep runs DEM for each mill; remove the [spectrum] table",
                cfg.path.display()
            )));
        }
        let points = grid(cfg)?;
        for p in &points {
            p.mill.validate(&cfg.path, "sweep point")?;
            conditions(&p.mill).with_context(|| format!("sweep point {:?}", p.mill))?;
            material(lib, cfg, &p.material)?;
        }
        let mut mills: Vec<MillToml> = vec![cfg.mill.clone()];
        for p in &points {
            if !mills.iter().any(|m| m == &p.mill) {
                mills.push(p.mill.clone());
            }
        }
        Ok(Self { config: cfg.clone(), points, mills })
    }

    /// Runs the sweep: the DEM of every mill not in the cache folder `cache` (side by side on
    /// rayon's pool, one thread each), then the mechanistic model of every point. `progress` is
    /// told the fraction of the DEM runs done (the mean of the mills' fractions; cached mills
    /// count as done) from whichever thread runs a mill, and may stop them all.
    pub fn run(
        &self,
        lib: &MaterialLibrary,
        cache: &Path,
        allow_large: bool,
        progress: &mut (dyn Progress + Send),
    ) -> Result<SweepResult> {
        let t0 = Instant::now();
        let cfg = &self.config;
        let points = &self.points;
        let mills = &self.mills;
        std::fs::create_dir_all(cache)
            .map_err(|e| SimError::File { path: cache.to_path_buf(), message: format!("creating: {e}") })?;
        // The mean of the mills' fractions, reported from the thread of each mill.
        let shared = Mutex::new((vec![0.0_f64; mills.len()], progress));
        let dems: Vec<(DemRecord, bool)> = mills
            .par_iter()
            .enumerate()
            .map(|(k, m)| {
                let mut tell = |f: f64| {
                    let mut g = shared.lock().unwrap_or_else(|p| p.into_inner());
                    g.0[k] = f;
                    let mean = g.0.iter().sum::<f64>() / g.0.len() as f64;
                    g.1.report(mean)
                };
                let r = cached_dem(m, cache, allow_large, &mut Stoppable(&mut tell))?;
                if tell(1.0).is_break() {
                    return Err(SimError::Dem(comminute_dem::DemError::Stopped { fraction_done: 1.0 }));
                }
                Ok(r)
            })
            .collect::<Result<_>>()?;
        let mill_index = |m: &MillToml| mills.iter().position(|x| x == m).expect("every mill was run");
        let dem_of = |m: &MillToml| &dems[mill_index(m)].0;
        // Median collision energy of each mill's events above the cut-off (once per mill, not
        // per material), as `simulate` reports it.
        let medians: Vec<Option<f64>> = dems.iter().map(|(dem, _)| dem_median_energy_j(dem)).collect();
        let mut materials: Vec<String> = points.iter().map(|p| p.material.clone()).collect();
        materials.sort();
        materials.dedup();
        // A mill whose DEM has no collision above the cut-off is a result: zero rates (`None`),
        // flagged in the outputs (`no_collisions`), not an error that ends the study.
        let solve = |mill: &MillToml, name: &str| mechanistic_of_dem(lib, cfg, mill, name, dem_of(mill));
        let results: Vec<(Option<Mechanistic>, f64, Option<f64>)> =
            points.par_iter().map(|p| solve(&p.mill, &p.material)).collect::<Result<_>>()?;
        // The reference condition of each material: a grid point when the grid holds it (the
        // model is deterministic, so that is the same result), else solved here.
        let at_reference = |m: &str| points.iter().position(|p| p.mill == cfg.mill && p.material == m);
        let extra_refs: Vec<(String, Option<Mechanistic>)> = materials
            .par_iter()
            .filter(|m| at_reference(m).is_none())
            .map(|m| solve(&cfg.mill, m).map(|r| (m.clone(), r.0)))
            .collect::<Result<_>>()?;
        let refs: Vec<(String, &Option<Mechanistic>)> = materials
            .iter()
            .map(|m| match at_reference(m) {
                Some(i) => (m.clone(), &results[i].0),
                None => (m.clone(), &extra_refs.iter().find(|r| &r.0 == m).expect("solved above").1),
            })
            .collect();
        let ref_cond = conditions(&cfg.mill)?;
        // No collisions: S1 = 0 (no Austin fit).
        let s1 = |m: &Option<Mechanistic>| m.as_ref().map_or(Some(0.0), |m| k_at_1mm(&m.rates));
        let austin_s1_of = |m: &Option<Mechanistic>| m.as_ref().and_then(|m| austin_s1(&m.austin).ok());

        let n_rates = cfg.sieves.n_classes() - 1;
        let mut header: Vec<String> = COLUMNS.iter().map(|s| s.to_string()).collect();
        for i in 0..n_rates {
            header.push(format!("k{}_per_min", i + 1));
        }
        let mut rows = Vec::new();
        let mut json_rows = Vec::new();
        let mut specific_power_s1 = Vec::new();
        for (p, (mech, h, power)) in points.iter().zip(&results) {
            let k = mill_index(&p.mill);
            let (dem, cached) = (&dems[k].0, dems[k].1);
            let reference = refs.iter().find(|r| r.0 == p.material).expect("reference run").1;
            let target = conditions(&p.mill)?;
            let ratio = |model| ScaleUp::new(ref_cond, target, model).map(|s| (s.ratio(), s.in_validity_range()));
            let (austin_r, austin_ok) = ratio(ScaleUpModel::Austin)?;
            let (hf_c, _) = ratio(ScaleUpModel::HerbstFuerstenau(HfFilling::ConstantHoldup))?;
            let (hf_i, _) = ratio(ScaleUpModel::HerbstFuerstenau(HfFilling::InterstitialHoldup))?;
            let pm = power.map(|w| w / h);
            let env_freq = dem.frequency_ball_ball_per_s + dem.frequency_ball_wall_per_s;
            let median = medians[k];
            let fit = mech.as_ref().and_then(|m| m.austin.as_ref().ok());
            let s1_ratio = s1(mech).zip(s1(reference)).filter(|(_, b)| *b > 0.0).map(|(a, b)| a / b);
            let austin_ratio_fit = austin_s1_of(mech).zip(austin_s1_of(reference)).map(|(a, b)| a / b);
            let f = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
            let mut row = vec![
                p.material.clone(),
                format!("{}", p.mill.diameter_m),
                format!("{}", p.mill.speed_fraction),
                format!("{}", p.mill.ball_filling),
                format!("{}", p.mill.ball_mm),
                format!("{:?}", p.mill.liner).to_lowercase(),
                dem.n_balls.to_string(),
                f(*power),
                format!("{h:.6e}"),
                f(pm),
                format!("{env_freq:.6e}"),
                f(median),
                f(s1(mech)),
                f(austin_s1_of(mech)),
                f(fit.map(|x| x.a.value)),
                f(fit.map(|x| x.mu_mm.value)),
                f(fit.map(|x| x.lambda.value)),
                f(mech.as_ref().and_then(|m| size_of_max_rate(&m.rates)).map(|d| d * 1e3)),
                f(s1_ratio),
                f(austin_ratio_fit),
                format!("{austin_r:.6e}"),
                format!("{hf_c:.6e}"),
                format!("{hf_i:.6e}"),
                austin_ok.to_string(),
                cached.to_string(),
                mech.is_none().to_string(),
            ];
            let k_per_min: Vec<f64> =
                mech.as_ref().map_or(vec![0.0; n_rates], |m| m.rates.iter().map(|r| r.rate_per_s * 60.0).collect());
            for k in &k_per_min {
                row.push(format!("{k:.6e}"));
            }
            json_rows.push(json!({
                "material": p.material, "mill": p.mill, "n_balls": dem.n_balls, "power_w": power, "holdup_kg": h,
                "specific_power_kw_t": pm, "collision_frequency_per_s": env_freq, "median_collision_energy_j": median,
                "S1_per_min": s1(mech),
                "austin": mech.as_ref().map_or(json!({"error": "no collisions above the cut-off"}), |m| austin_json(&m.austin)),
                "k_per_min": k_per_min, "no_collisions": mech.is_none(),
                "S1_ratio": s1_ratio, "austin_S1_ratio": austin_ratio_fit,
                "scaleup_ratio": {"austin": austin_r, "austin_in_range": austin_ok, "hf_constant_holdup": hf_c, "hf_interstitial_holdup": hf_i},
                "dem_cached": cached,
            }));
            if let (Some(pm), Some(s)) = (pm, s1(mech)) {
                specific_power_s1.push((p.material.clone(), pm, s));
            }
            rows.push(row);
        }
        let summary = json!({
            "reference": {"mill": cfg.mill, "S1_per_min": refs.iter().map(|(m, r)| json!({"material": m, "S1_per_min": s1(r), "austin_S1_per_min": austin_s1_of(r)})).collect::<Vec<_>>()},
            "points": json_rows,
            "dem_runs": dems.iter().filter(|d| !d.1).count(),
            "dem_cached": dems.iter().filter(|d| d.1).count(),
            "wall_s": t0.elapsed().as_secs_f64(),
        });
        Ok(SweepResult {
            dems,
            results: results.into_iter().map(|r| r.0).collect(),
            materials,
            header,
            rows,
            summary,
            specific_power_s1,
        })
    }
}

/// The columns of a sweep's table before the rates `k1_per_min`, `k2_per_min`, ...
pub const COLUMNS: [&str; 26] = [
    "material",
    "diameter_m",
    "speed_fraction",
    "ball_filling",
    "ball_mm",
    "liner",
    "n_balls",
    "power_w",
    "holdup_kg",
    "specific_power_kw_t",
    "collision_frequency_per_s",
    "median_collision_energy_j",
    "S1_per_min",
    "austin_S1_per_min",
    "a",
    "mu_mm",
    "Lambda",
    "size_of_max_rate_mm",
    "S1_ratio",
    "austin_S1_ratio",
    "austin_ratio",
    "hf_ratio_constant_holdup",
    "hf_ratio_interstitial_holdup",
    "austin_in_range",
    "dem_cached",
    "no_collisions",
];

/// What a sweep computed.
#[derive(Debug, Clone)]
pub struct SweepResult {
    /// The DEM record of each mill of the plan (in its order) and whether it came from the cache.
    pub dems: Vec<(DemRecord, bool)>,
    /// The mechanistic model of each grid point (`None`: no collision above the cut-off).
    pub results: Vec<Option<Mechanistic>>,
    /// The materials of the grid, sorted.
    pub materials: Vec<String>,
    /// The table's columns ([`COLUMNS`] and the rates).
    pub header: Vec<String>,
    /// One row per grid point, full precision (what `sweep.csv` holds).
    pub rows: Vec<Vec<String>>,
    /// The summary (what `sweep.json` holds).
    pub summary: serde_json::Value,
    /// (material, P/M in kW/t, S1 in 1/min) of every point with a power and an S1.
    pub specific_power_s1: Vec<(String, f64, f64)>,
}

impl SweepResult {
    /// The table as CSV text.
    pub fn csv(&self) -> String {
        let mut csv = self.header.join(",") + "\n";
        for r in &self.rows {
            csv.push_str(&r.join(","));
            csv.push('\n');
        }
        csv
    }
}
