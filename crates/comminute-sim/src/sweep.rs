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
use serde::{Deserialize, Serialize};
use serde_json::json;

pub use crate::error::Failure;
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
    cached_dem_on(mill, cache, 1, allow_large, progress)
}

/// [`cached_dem`] with a new run on `threads` threads (the record does not depend on it).
/// The entry is written atomically (a temporary file renamed over it), so that processes on
/// several machines sharing the folder never read a half-written entry; two that run the same
/// mill at once write the same record.
pub fn cached_dem_on(
    mill: &MillToml,
    cache: &Path,
    threads: usize,
    allow_large: bool,
    progress: &mut dyn Progress,
) -> Result<(DemRecord, bool)> {
    let file = cache_file(cache, mill);
    if file.is_file() {
        let text = std::fs::read_to_string(&file)
            .map_err(|e| SimError::File { path: file.clone(), message: format!("reading: {e}") })?;
        if let Some(rec) = record_of(&text, mill) {
            return Ok((rec, true));
        }
    }
    let rec = dem_record(mill, threads, allow_large, progress)?;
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

/// A mill in words, for messages, with the values of the configuration: `D = 0.3 m, speed 0.68
/// of critical, J = 0.3, 25 mm balls, square liner`.
pub fn describe_mill(m: &MillToml) -> String {
    format!(
        "D = {} m, speed {} of critical, J = {}, {} mm balls, {} liner",
        m.diameter_m,
        m.speed_fraction,
        m.ball_filling,
        m.ball_mm,
        format!("{:?}", m.liner).to_lowercase()
    )
}

impl Point {
    /// The condition in words, for messages: the material, then the mill ([`describe_mill`]).
    pub fn describe(&self) -> String {
        format!("{} at {}", self.material, describe_mill(&self.mill))
    }
}

/// The estimated work of a mill's DEM: balls times time steps (large mills are counted, not
/// refused). Sweeps hand out the largest first so that the longest run does not start last.
pub fn dem_cost(m: &MillToml) -> f64 {
    let spec = comminute_dem::mill::MillSpec { allow_large: true, ..m.spec() };
    let p = spec.phases();
    spec.ball_count() as f64 * (p.settle + p.warmup + p.measure) as f64
}

/// The indices of `mills`, the largest DEM first ([`dem_cost`]; ties in the given order).
pub fn largest_first(mills: &[MillToml]) -> Vec<usize> {
    let cost: Vec<f64> = mills.iter().map(dem_cost).collect();
    let mut order: Vec<usize> = (0..mills.len()).collect();
    order.sort_by(|&a, &b| cost[b].total_cmp(&cost[a]));
    order
}

/// The DEM record of `mill` in the cache folder `cache`, if an entry of that mill is there
/// and readable (no run).
pub fn load_cached_dem(mill: &MillToml, cache: &Path) -> Option<DemRecord> {
    record_of(&std::fs::read_to_string(cache_file(cache, mill)).ok()?, mill)
}

/// The DEM record of `mill` in the text of a cache entry (`None`: another mill's, or an entry
/// this version cannot read, which a new run replaces).
fn record_of(text: &str, mill: &MillToml) -> Option<DemRecord> {
    serde_json::from_str::<DemRecord>(text).ok().filter(|rec| rec.mill == *mill)
}

/// A unit of a sweep's model stage.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum ModelTask {
    /// The grid point of this index.
    Point(usize),
    /// The reference condition (`[mill]`) of a material that has no grid point there.
    Reference(String),
}

/// What the mechanistic model gives a sweep for one condition: the numbers of its row, kept
/// exactly (ranks of a distributed sweep send it to the one that writes the outputs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Powder hold-up (kg).
    pub holdup_kg: f64,
    /// Shell power (W), if the DEM measured one.
    pub power_w: Option<f64>,
    /// The model's numbers (`None`: no collision above the cut-off, zero rates).
    pub model: Option<ModelOutcome>,
}

/// The numbers a sweep takes from the mechanistic model of one condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelOutcome {
    /// S1 (1/min): the rate at 1 mm, log-linear between the k_i.
    pub s1_per_min: Option<f64>,
    /// S1 (1/min) of the Austin fit (M-18), if it converged.
    pub austin_s1_per_min: Option<f64>,
    /// The Austin fit's a, mu (mm) and Lambda, if it converged.
    pub austin_fit: Option<[f64; 3]>,
    /// The Austin fit as `sweep.json` holds it ([`austin_json`]).
    pub austin: serde_json::Value,
    /// The size (mm) of the largest rate.
    pub size_of_max_rate_mm: Option<f64>,
    /// The rate of every breakable class (1/min).
    pub k_per_min: Vec<f64>,
}

impl Outcome {
    /// The numbers of a sweep's row from the mechanistic model (`None`: no collisions), the
    /// hold-up (kg) and the shell power (W).
    pub fn of(mech: Option<&Mechanistic>, holdup_kg: f64, power_w: Option<f64>) -> Self {
        let model = mech.map(|m| ModelOutcome {
            s1_per_min: k_at_1mm(&m.rates),
            austin_s1_per_min: austin_s1(&m.austin).ok(),
            austin_fit: m.austin.as_ref().ok().map(|f| [f.a.value, f.mu_mm.value, f.lambda.value]),
            austin: austin_json(&m.austin),
            size_of_max_rate_mm: size_of_max_rate(&m.rates).map(|d| d * 1e3),
            k_per_min: m.rates.iter().map(|r| r.rate_per_s * 60.0).collect(),
        });
        Self { holdup_kg, power_w, model }
    }

    /// S1 (1/min); 0 without collisions (no Austin fit then).
    pub fn s1_per_min(&self) -> Option<f64> {
        self.model.as_ref().map_or(Some(0.0), |m| m.s1_per_min)
    }

    /// S1 (1/min) of the Austin fit.
    pub fn austin_s1_per_min(&self) -> Option<f64> {
        self.model.as_ref().and_then(|m| m.austin_s1_per_min)
    }
}

/// What a sweep's table takes from a mill's DEM record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MillSummary {
    /// Balls.
    pub n_balls: usize,
    /// Collisions per second above the cut-off, ball-ball and ball-wall.
    pub collision_frequency_per_s: f64,
    /// Median energy (J) of the collisions above the cut-off.
    pub median_collision_energy_j: Option<f64>,
    /// Whether the record came from the cache.
    pub cached: bool,
}

impl MillSummary {
    /// The summary of a DEM record (`cached`: it came from the cache).
    pub fn of(dem: &DemRecord, cached: bool) -> Self {
        Self {
            n_balls: dem.n_balls,
            collision_frequency_per_s: dem.frequency_ball_ball_per_s + dem.frequency_ball_wall_per_s,
            median_collision_energy_j: dem_median_energy_j(dem),
            cached,
        }
    }
}

/// A sweep checked and ready to run: its grid points and its distinct mills.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The configuration.
    pub config: SimulateConfig,
    /// The grid points, in the order of the `[sweep]` tables.
    pub points: Vec<Point>,
    /// Why a point cannot run (its material was not found), for each point; such a point fails
    /// alone while the others run.
    pub point_errors: Vec<Option<String>>,
    /// The distinct mills of the grid, the reference (`[mill]`) first: one DEM each.
    pub mills: Vec<MillToml>,
}

impl SweepPlan {
    /// Checks every grid point of `cfg` (its mill, its scale-up conditions, its material in
    /// `lib`) before any DEM runs. A material that is not found fails its points only (they are
    /// reported at the end while the others run); when no point can run, that is the error.
    pub fn new(cfg: &SimulateConfig, lib: &MaterialLibrary) -> Result<Self> {
        if !matches!(cfg.environment, EnvironmentSource::Dem) {
            return Err(SimError::Input(format!(
                "{}: a sweep runs DEM for each mill; remove the [spectrum] table",
                cfg.path.display()
            )));
        }
        let points = grid(cfg)?;
        let mut point_errors = Vec::with_capacity(points.len());
        let mut first_error = None;
        for p in &points {
            p.mill.validate(&cfg.path, "sweep point")?;
            conditions(&p.mill).with_context(|| format!("sweep point {:?}", p.mill))?;
            match material(lib, cfg, &p.material) {
                Ok(_) => point_errors.push(None),
                Err(e) => {
                    point_errors.push(Some(e.to_string()));
                    first_error.get_or_insert(e);
                }
            }
        }
        if let Some(e) = first_error
            && point_errors.iter().all(Option::is_some)
        {
            return Err(e);
        }
        let mut mills: Vec<MillToml> = vec![cfg.mill.clone()];
        for p in &points {
            if !mills.iter().any(|m| m == &p.mill) {
                mills.push(p.mill.clone());
            }
        }
        Ok(Self { config: cfg.clone(), points, point_errors, mills })
    }

    /// The indices of [`SweepPlan::mills`], the largest DEM first ([`dem_cost`]; ties in the
    /// plan's order).
    pub fn dem_order(&self) -> Vec<usize> {
        largest_first(&self.mills)
    }

    /// The index in [`SweepPlan::mills`] of a mill of the plan.
    pub fn mill_index(&self, m: &MillToml) -> usize {
        self.mills.iter().position(|x| x == m).expect("a mill of the plan")
    }

    /// The model stage's tasks: every point that can run, in the grid's order, then the
    /// reference condition of each material (sorted) that has no runnable point there.
    pub fn model_tasks(&self) -> Vec<ModelTask> {
        let ok = |i: &usize| self.point_errors[*i].is_none();
        let mut tasks: Vec<ModelTask> = (0..self.points.len()).filter(ok).map(ModelTask::Point).collect();
        let mut materials: Vec<&String> = (0..self.points.len()).filter(ok).map(|i| &self.points[i].material).collect();
        materials.sort();
        materials.dedup();
        for m in materials {
            if self.reference_point(m).is_none() {
                tasks.push(ModelTask::Reference(m.clone()));
            }
        }
        tasks
    }

    /// The runnable grid point at the reference condition of material `m`, if any (the model
    /// is deterministic, so it is the reference's result).
    fn reference_point(&self, m: &str) -> Option<usize> {
        (0..self.points.len()).find(|&i| {
            self.point_errors[i].is_none() && self.points[i].mill == self.config.mill && self.points[i].material == m
        })
    }

    /// The mill (index in [`SweepPlan::mills`]) of a model task.
    pub fn task_mill(&self, t: &ModelTask) -> usize {
        match t {
            ModelTask::Point(i) => self.mill_index(&self.points[*i].mill),
            ModelTask::Reference(_) => 0,
        }
    }

    /// A model task in words.
    pub fn describe_task(&self, t: &ModelTask) -> String {
        match t {
            ModelTask::Point(i) => self.points[*i].describe(),
            ModelTask::Reference(m) => format!("{m} at the reference {}", describe_mill(&self.config.mill)),
        }
    }

    /// The DEM of mill `k` of the plan on `threads` threads: from the cache folder `cache` when
    /// it was run before (`true`), else run and written there atomically ([`cached_dem_on`]).
    pub fn run_dem(
        &self,
        k: usize,
        cache: &Path,
        threads: usize,
        allow_large: bool,
        progress: &mut dyn Progress,
    ) -> Result<(DemRecord, bool)> {
        cached_dem_on(&self.mills[k], cache, threads, allow_large, progress)
    }

    /// The mechanistic model of a task with the DEM record of its mill.
    pub fn solve(&self, lib: &MaterialLibrary, t: &ModelTask, dem: &DemRecord) -> Result<Outcome> {
        let (mill, name) = match t {
            ModelTask::Point(i) => (&self.points[*i].mill, &self.points[*i].material),
            ModelTask::Reference(m) => (&self.config.mill, m),
        };
        let (mech, h, power) = mechanistic_of_dem(lib, &self.config, mill, name, dem)?;
        Ok(Outcome::of(mech.as_ref(), h, power))
    }

    /// Runs the sweep in this process: the DEM of every mill not in the cache folder `cache`
    /// (side by side on rayon's pool, one thread each, the largest first), then the mechanistic
    /// model of every point. `progress` is told the fraction of the DEM runs done (the mean of
    /// the mills' fractions; cached mills count as done) from whichever thread runs a mill, and
    /// may stop them all. A failing condition (a DEM that fails, a material not found) does not
    /// stop the others: the run ends with [`SimError::Sweep`] listing what failed, after the
    /// others finished and their DEM records are in the cache.
    pub fn run(
        &self,
        lib: &MaterialLibrary,
        cache: &Path,
        allow_large: bool,
        progress: &mut (dyn Progress + Send),
    ) -> Result<SweepResult> {
        let t0 = Instant::now();
        std::fs::create_dir_all(cache)
            .map_err(|e| SimError::File { path: cache.to_path_buf(), message: format!("creating: {e}") })?;
        let n = self.mills.len();
        // The mean of the mills' fractions, reported from the thread of each mill.
        let shared = Mutex::new((vec![0.0_f64; n], progress));
        let order = self.dem_order();
        let ran: Vec<(usize, Result<(DemRecord, bool)>)> = order
            .par_iter()
            .map(|&k| {
                let mut tell = |f: f64| {
                    let mut g = shared.lock().unwrap_or_else(|p| p.into_inner());
                    g.0[k] = f;
                    let mean = g.0.iter().sum::<f64>() / g.0.len() as f64;
                    g.1.report(mean)
                };
                let r = self.run_dem(k, cache, 1, allow_large, &mut Stoppable(&mut tell));
                if r.is_ok() && tell(1.0).is_break() {
                    return (k, Err(SimError::Dem(comminute_dem::DemError::Stopped { fraction_done: 1.0 })));
                }
                (k, r)
            })
            .collect();
        let mut dems: Vec<Option<DemRecord>> = vec![None; n];
        let mut summaries: Vec<std::result::Result<MillSummary, String>> = vec![Err(String::new()); n];
        for (k, r) in ran {
            match r {
                Ok((rec, cached)) => {
                    summaries[k] = Ok(MillSummary::of(&rec, cached));
                    dems[k] = Some(rec);
                }
                // A stopped run stops the sweep: not a failed condition.
                Err(e) if e.is_stopped() => return Err(e),
                Err(e) => summaries[k] = Err(e.to_string()),
            }
        }
        let tasks = self.model_tasks();
        let outcomes: Vec<(ModelTask, std::result::Result<Outcome, String>)> = tasks
            .into_par_iter()
            .map(|t| {
                let r = match &dems[self.task_mill(&t)] {
                    Some(dem) => self.solve(lib, &t, dem).map_err(|e| e.to_string()),
                    None => Err("the DEM of its mill failed".to_string()),
                };
                (t, r)
            })
            .collect();
        self.assemble(&summaries, &outcomes, t0.elapsed().as_secs_f64())
    }

    /// The sweep's table and summary from what its runs gave, wherever they ran: the summary of
    /// each mill's DEM ([`SweepPlan::mills`]' order) or its error, and the outcome of each task
    /// of [`SweepPlan::model_tasks`] or its error. `wall_s` goes into the summary. Any failed
    /// condition (its material, its mill's DEM, its model, or the reference its ratios need)
    /// makes the result [`SimError::Sweep`].
    pub fn assemble(
        &self,
        mills: &[std::result::Result<MillSummary, String>],
        outcomes: &[(ModelTask, std::result::Result<Outcome, String>)],
        wall_s: f64,
    ) -> Result<SweepResult> {
        let cfg = &self.config;
        let points = &self.points;
        let outcome_of = |t: &ModelTask| {
            outcomes.iter().find(|o| &o.0 == t).map_or(Err("not run"), |o| o.1.as_ref().map_err(String::as_str))
        };
        let mut materials: Vec<String> = points.iter().map(|p| p.material.clone()).collect();
        materials.sort();
        materials.dedup();
        // The reference of each material: the grid point there, else the task of its own.
        let reference = |m: &str| match self.reference_point(m) {
            Some(i) => outcome_of(&ModelTask::Point(i)),
            None => outcome_of(&ModelTask::Reference(m.to_string())),
        };
        let mut failures = Vec::new();
        let mut ok: Vec<(&Point, &MillSummary, &Outcome, &Outcome)> = Vec::new();
        for (i, p) in points.iter().enumerate() {
            let fail = |error: String| Failure { condition: p.describe(), error };
            if let Some(e) = &self.point_errors[i] {
                failures.push(fail(e.clone()));
                continue;
            }
            let mill = match &mills[self.mill_index(&p.mill)] {
                Ok(m) => m,
                Err(e) => {
                    failures.push(fail(e.clone()));
                    continue;
                }
            };
            match (outcome_of(&ModelTask::Point(i)), reference(&p.material)) {
                (Ok(o), Ok(r)) => ok.push((p, mill, o, r)),
                (Err(e), _) => failures.push(fail(e.to_string())),
                (_, Err(e)) => failures.push(fail(format!("its reference condition ([mill]) failed: {e}"))),
            }
        }
        if !failures.is_empty() {
            return Err(SimError::Sweep { failures, conditions: points.len() });
        }
        let ref_cond = conditions(&cfg.mill)?;
        let n_rates = cfg.sieves.n_classes() - 1;
        let mut header: Vec<String> = COLUMNS.iter().map(|s| s.to_string()).collect();
        for i in 0..n_rates {
            header.push(format!("k{}_per_min", i + 1));
        }
        let mut rows = Vec::new();
        let mut json_rows = Vec::new();
        let mut specific_power_s1 = Vec::new();
        for &(p, dem, o, reference) in &ok {
            let target = conditions(&p.mill)?;
            let ratio = |model| ScaleUp::new(ref_cond, target, model).map(|s| (s.ratio(), s.in_validity_range()));
            let (austin_r, austin_ok) = ratio(ScaleUpModel::Austin)?;
            let (hf_c, _) = ratio(ScaleUpModel::HerbstFuerstenau(HfFilling::ConstantHoldup))?;
            let (hf_i, _) = ratio(ScaleUpModel::HerbstFuerstenau(HfFilling::InterstitialHoldup))?;
            let h = o.holdup_kg;
            let pm = o.power_w.map(|w| w / h);
            let fit = o.model.as_ref().and_then(|m| m.austin_fit);
            let s1_ratio = o.s1_per_min().zip(reference.s1_per_min()).filter(|(_, b)| *b > 0.0).map(|(a, b)| a / b);
            let austin_ratio_fit = o.austin_s1_per_min().zip(reference.austin_s1_per_min()).map(|(a, b)| a / b);
            let f = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
            let mut row = vec![
                p.material.clone(),
                format!("{}", p.mill.diameter_m),
                format!("{}", p.mill.speed_fraction),
                format!("{}", p.mill.ball_filling),
                format!("{}", p.mill.ball_mm),
                format!("{:?}", p.mill.liner).to_lowercase(),
                dem.n_balls.to_string(),
                f(o.power_w),
                format!("{h:.6e}"),
                f(pm),
                format!("{:.6e}", dem.collision_frequency_per_s),
                f(dem.median_collision_energy_j),
                f(o.s1_per_min()),
                f(o.austin_s1_per_min()),
                f(fit.map(|x| x[0])),
                f(fit.map(|x| x[1])),
                f(fit.map(|x| x[2])),
                f(o.model.as_ref().and_then(|m| m.size_of_max_rate_mm)),
                f(s1_ratio),
                f(austin_ratio_fit),
                format!("{austin_r:.6e}"),
                format!("{hf_c:.6e}"),
                format!("{hf_i:.6e}"),
                austin_ok.to_string(),
                dem.cached.to_string(),
                o.model.is_none().to_string(),
            ];
            let k_per_min: Vec<f64> = o.model.as_ref().map_or(vec![0.0; n_rates], |m| m.k_per_min.clone());
            for k in &k_per_min {
                row.push(format!("{k:.6e}"));
            }
            json_rows.push(json!({
                "material": p.material, "mill": p.mill, "n_balls": dem.n_balls, "power_w": o.power_w, "holdup_kg": h,
                "specific_power_kw_t": pm, "collision_frequency_per_s": dem.collision_frequency_per_s,
                "median_collision_energy_j": dem.median_collision_energy_j,
                "S1_per_min": o.s1_per_min(),
                "austin": o.model.as_ref().map_or(json!({"error": "no collisions above the cut-off"}), |m| m.austin.clone()),
                "k_per_min": k_per_min, "no_collisions": o.model.is_none(),
                "S1_ratio": s1_ratio, "austin_S1_ratio": austin_ratio_fit,
                "scaleup_ratio": {"austin": austin_r, "austin_in_range": austin_ok, "hf_constant_holdup": hf_c, "hf_interstitial_holdup": hf_i},
                "dem_cached": dem.cached,
            }));
            if let (Some(pm), Some(s)) = (pm, o.s1_per_min()) {
                specific_power_s1.push((p.material.clone(), pm, s));
            }
            rows.push(row);
        }
        let references: Vec<serde_json::Value> = materials
            .iter()
            .map(|m| {
                let r = reference(m).expect("every point's reference succeeded");
                json!({"material": m, "S1_per_min": r.s1_per_min(), "austin_S1_per_min": r.austin_s1_per_min()})
            })
            .collect();
        let mills: Vec<MillSummary> = mills.iter().map(|m| m.clone().expect("every mill succeeded")).collect();
        let summary = json!({
            "reference": {"mill": cfg.mill, "S1_per_min": references},
            "points": json_rows,
            "dem_runs": mills.iter().filter(|d| !d.cached).count(),
            "dem_cached": mills.iter().filter(|d| d.cached).count(),
            "wall_s": wall_s,
        });
        Ok(SweepResult {
            results: ok.iter().map(|x| x.2.clone()).collect(),
            mills,
            materials,
            header,
            rows,
            summary,
            specific_power_s1,
        })
    }
}

/// The next piece of a distributed sweep's work for a worker, or the end.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Work {
    /// The DEM of this mill of the plan ([`SweepPlan::run_dem`]).
    Dem(usize),
    /// The model task of this index in [`SweepPlan::model_tasks`] ([`SweepPlan::solve`]).
    Model(usize),
    /// No more work.
    Stop,
}

/// The order in which a distributed sweep hands out its work, as workers ask for it: the DEM
/// runs the largest first, then each model task as soon as its mill's DEM is done (so the
/// model stage overlaps the last DEM runs). Pure bookkeeping: the front end moves the work.
#[derive(Debug, Clone)]
pub struct Schedule {
    dem_queue: std::collections::VecDeque<usize>,
    dem_done: Vec<Option<bool>>,
    task_mill: Vec<usize>,
    model_queue: Vec<usize>,
    outstanding: usize,
}

impl Schedule {
    /// The schedule of a plan's work.
    pub fn new(plan: &SweepPlan) -> Self {
        let task_mill = plan.model_tasks().iter().map(|t| plan.task_mill(t)).collect();
        Self::from_parts(plan.dem_order(), plan.mills.len(), task_mill)
    }

    /// The schedule of `mills` DEM runs handed out in `dem_order` (indices below `mills`), and
    /// of model tasks, each needing the mill of its entry in `task_mill`.
    pub fn from_parts(dem_order: Vec<usize>, mills: usize, task_mill: Vec<usize>) -> Self {
        Self {
            dem_queue: dem_order.into(),
            dem_done: vec![None; mills],
            model_queue: (0..task_mill.len()).collect(),
            task_mill,
            outstanding: 0,
        }
    }

    /// The next work to hand out: a DEM, a model task whose mill is done, [`Work::Stop`] when
    /// everything is finished, or `None` when nothing is ready yet (ask again after the next
    /// report).
    pub fn next_work(&mut self) -> Option<Work> {
        if let Some(k) = self.dem_queue.pop_front() {
            self.outstanding += 1;
            return Some(Work::Dem(k));
        }
        if let Some(pos) = self.model_queue.iter().position(|&t| self.dem_done[self.task_mill[t]] == Some(true)) {
            self.outstanding += 1;
            return Some(Work::Model(self.model_queue.remove(pos)));
        }
        (self.outstanding == 0 && self.model_queue.is_empty()).then_some(Work::Stop)
    }

    /// A handed-out DEM finished (`ok`: it succeeded). Returns the model tasks it fails when
    /// it did not (they are never handed out).
    pub fn dem_finished(&mut self, k: usize, ok: bool) -> Vec<usize> {
        self.outstanding -= 1;
        self.dem_done[k] = Some(ok);
        if ok {
            return Vec::new();
        }
        let (failed, keep): (Vec<usize>, Vec<usize>) = self.model_queue.iter().partition(|&&t| self.task_mill[t] == k);
        self.model_queue = keep;
        failed
    }

    /// A handed-out model task finished.
    pub fn model_finished(&mut self) {
        self.outstanding -= 1;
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
    /// The summary of each mill's DEM record (in the plan's order), with whether it came from
    /// the cache.
    pub mills: Vec<MillSummary>,
    /// The model's numbers of each grid point.
    pub results: Vec<Outcome>,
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
