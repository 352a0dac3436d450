//! `comminute dwt simulate [CONFIG.toml] --out DIR`: a whole JK drop-weight test series
//! simulated in the DEM (every particle size at every energy, each repeated; the progeny follow
//! M-1 and M-3 with the configured A, b and alpha), and the fit of M-1 to its (Ecs, t10): a
//! closed loop that must give A and b back within their standard errors.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use comminute_breakage::fit::common::ParamEstimate;
use comminute_breakage::t10::JkT10;
use comminute_dem::breakage::BreakageCriterion;
use comminute_dem::dwt::{DropWeightResult, DropWeightSeries, drop_weight_series};
use comminute_io::dwt_config::{DEFAULT_DWT_TOML, DwtConfig, parse_dwt_config, read_dwt_config};
use comminute_report::{Chart, Series, render_png, render_svg};
use comminute_sim::fits::jk_json;
use serde_json::{Value, json};

use crate::Global;
use crate::common::{json, num, spinner, write_file};

/// Drop-weight test commands.
#[derive(Subcommand, Debug)]
pub enum DwtCommand {
    /// Simulate a JK drop-weight series in the DEM and fit A, b (M-1) to it: summary.json,
    /// tests.csv and t10-ecs.svg (and .png) in --out.
    Simulate(SimulateArgs),
}

/// Options of `dwt simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Configuration (TOML, see examples/dwt-series.toml); without it the embedded default runs
    /// (24 tests of copper ore, 8 and 12 mm). `--print-config` shows it.
    pub config: Option<PathBuf>,
    /// Output folder (summary.json, tests.csv, t10-ecs.svg and .png, config.toml).
    #[arg(long, default_value = "dwt-out")]
    pub out: PathBuf,
    /// Print the embedded default configuration and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Threads of the series (default: all cores; the results do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress indicator and no summary text (files are still written; --json still prints).
    #[arg(long)]
    pub quiet: bool,
}

/// Entry point.
pub fn run(global: &Global, cmd: &DwtCommand) -> Result<String> {
    match cmd {
        DwtCommand::Simulate(a) => simulate(global, a),
    }
}

fn simulate(global: &Global, a: &SimulateArgs) -> Result<String> {
    if a.print_config {
        return Ok(DEFAULT_DWT_TOML.to_string());
    }
    let t0 = Instant::now();
    let lib = global.library()?;
    let cfg = match &a.config {
        Some(p) => read_dwt_config(p, lib)?,
        None => parse_dwt_config(Path::new("<default>"), DEFAULT_DWT_TOML, lib)?,
    };
    let threads = match a.threads {
        Some(0) => bail!("--threads must be at least 1"),
        Some(n) => n,
        None => rayon::current_num_threads(),
    };
    let od = crate::common::begin_output(global, &a.out, &[a.config.as_deref()], &[])?;
    let bar =
        spinner(&format!("drop-weight series: {} tests on {threads} threads", cfg.n_tests()), a.quiet || global.json);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("thread pool")?;
    let series = pool
        .install(|| drop_weight_series(&cfg.options, &cfg.conditions, cfg.repeats, cfg.seed))
        .context("drop-weight series")?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let summary = summary_json(&cfg, &series, threads, wall_s);
    write_file(&od.path().join("tests.csv"), &tests_csv(&series.tests))?;
    let c = chart(&cfg, &series);
    write_file(&od.path().join("t10-ecs.svg"), &render_svg(&c, 900, 560)?)?;
    comminute_io::atomic::write_atomic(&od.path().join("t10-ecs.png"), &render_png(&c, 900, 560)?)?;
    write_file(&od.path().join("config.toml"), &cfg.text)?;
    write_file(&od.path().join("summary.json"), &(serde_json::to_string_pretty(&summary)? + "\n"))?;
    od.finish("dwt simulate")?;
    if global.json {
        return json(&summary);
    }
    if a.quiet {
        return Ok(String::new());
    }
    Ok(paragraph(&cfg, &series, &summary, &a.out))
}

/// Whether `fitted` lies within two standard errors of `input` (`None` without a standard error).
fn within_2se(p: &ParamEstimate, input: f64) -> Option<bool> {
    p.std_error.map(|s| (p.value - input).abs() <= 2.0 * s)
}

fn mean_sd(x: &[f64]) -> (Option<f64>, Option<f64>) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (None, None);
    }
    let m = x.iter().sum::<f64>() / n;
    let sd = (x.len() > 1).then(|| (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    (Some(m), sd)
}

fn summary_json(cfg: &DwtConfig, s: &DropWeightSeries, threads: usize, wall_s: f64) -> Value {
    let o = &cfg.options;
    let input = cfg.jk;
    let fitted = s.fit.model();
    let broken = s.tests.iter().filter(|t| t.broken).count();
    let n = s.tests.len().max(1) as f64;
    let mean_abs_mass_error = s.tests.iter().map(|t| t.mass_error.abs()).sum::<f64>() / n;
    let max_abs_mass_error = s.tests.iter().map(|t| t.mass_error.abs()).fold(0.0, f64::max);
    // The series returns the tests condition by condition, `repeats` each.
    let conditions: Vec<Value> = cfg
        .conditions
        .iter()
        .zip(s.tests.chunks(cfg.repeats))
        .map(|(&(d, e), tests)| {
            let t10: Vec<f64> = tests.iter().map(|t| t.t10_pct).collect();
            let received: Vec<f64> = tests.iter().filter_map(|t| t.received_j_kg).map(|r| r / 3600.0).collect();
            let (m, sd) = mean_sd(&t10);
            json!({
                "size_mm": d * 1e3, "ecs_kwh_t": e, "tests": tests.len(),
                "broken": tests.iter().filter(|t| t.broken).count(),
                "t10_mean_pct": m, "t10_sd_pct": sd,
                "t10_input_pct": input.t10_pct(e), "t10_fitted_pct": fitted.t10_pct(e),
                "received_mean_kwh_t": mean_sd(&received).0,
                "drop_height_m": tests.first().map(|t| t.drop_height_m),
            })
        })
        .collect();
    json!({
        "material": o.ore.material.name,
        "input": {
            "A_pct": input.a_pct, "b_t_per_kwh": input.b_t_per_kwh, "Axb": input.axb(), "king_alpha": o.ore.alpha,
        },
        "fit": jk_json(&s.fit),
        "a_within_2se": within_2se(&s.fit.a_pct, input.a_pct),
        "b_within_2se": within_2se(&s.fit.b_t_per_kwh, input.b_t_per_kwh),
        "tests": s.tests.len(),
        "broken": broken,
        "mean_abs_mass_error": mean_abs_mass_error,
        "max_abs_mass_error": max_abs_mass_error,
        "conditions": conditions,
        "series": {
            "sizes_mm": cfg.sizes_m.iter().map(|d| d * 1e3).collect::<Vec<_>>(),
            "ecs_kwh_t": cfg.ecs_kwh_t, "repeats": cfg.repeats, "seed": cfg.seed,
            "cutoff_ratio": o.cutoff_ratio, "classes_per_octave": o.classes_per_octave,
            "placement_tries": o.placement_tries, "dt_fraction": o.dt_fraction,
            "t10_at_nominal_energy": o.t10_at_nominal_energy,
            "criterion": match o.ore.criterion {
                BreakageCriterion::FractureEnergy => json!("fracture_energy"),
                BreakageCriterion::SpecificEnergy { threshold_j_kg } => json!({"specific_energy_threshold_j_kg": threshold_j_kg}),
            },
            "weight_mass_kg": o.weight_mass_kg, "weight_diameter_mm": o.weight_diameter_m * 1e3,
            "ore_young_gpa": o.ore_elastic.young_pa * 1e-9, "ore_poisson": o.ore_elastic.poisson,
            "ore_density_kg_m3": o.ore_elastic.density_kg_m3, "restitution": o.restitution, "mu_s": o.mu_s,
            "steel_young_gpa": o.steel.young_pa * 1e-9, "steel_poisson": o.steel.poisson,
            "steel_density_kg_m3": o.steel.density_kg_m3,
        },
        "threads": threads,
        "wall_s": wall_s,
    })
}

/// Header of tests.csv.
pub const TESTS_CSV_HEADER: &str = "size_mm,ecs_kwh_t,seed,drop_height_m,broken,received_kwh_t,fracture_energy_j_kg,\
t10_pct,t2_pct,t4_pct,t25_pct,t50_pct,t75_pct,n_progeny,fines_mass_g,mass_error";

/// One row per test; `received_kwh_t` is empty for a particle that did not break, and
/// `fracture_energy_j_kg` where the criterion draws none.
fn tests_csv(tests: &[DropWeightResult]) -> String {
    let mut csv = String::from(TESTS_CSV_HEADER);
    csv.push('\n');
    // `+ 0.0` writes -0 (a survivor's empty product) as 0.
    let opt = |x: Option<f64>| x.filter(|v| v.is_finite()).map_or_else(String::new, |v| format!("{}", v + 0.0));
    for t in tests {
        // t_n at TN_N = [2, 4, 10, 25, 50, 75].
        let tn = |k: usize| opt(t.tn_pct.get(k).copied());
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:e}\n",
            t.size_m * 1e3,
            t.ecs_kwh_t,
            t.seed,
            t.drop_height_m,
            t.broken,
            opt(t.received_j_kg.map(|r| r / 3600.0)),
            opt(Some(t.fracture_energy_j_kg)),
            t.t10_pct + 0.0,
            tn(0),
            tn(1),
            tn(3),
            tn(4),
            tn(5),
            t.n_progeny,
            t.fines_mass_kg * 1e3 + 0.0,
            t.mass_error
        ));
    }
    csv
}

fn curve(m: JkT10, x_max: f64) -> Vec<(f64, f64)> {
    (0..=100).map(|k| x_max * k as f64 / 100.0).map(|x| (x, m.t10_pct(x))).collect()
}

fn chart(cfg: &DwtConfig, s: &DropWeightSeries) -> Chart {
    let e_max = cfg.ecs_kwh_t.iter().copied().fold(0.0, f64::max) * 1.1;
    let mut c = Chart::new(
        format!("Simulated JK drop-weight series: {}", cfg.options.ore.material.name),
        "Ecs [kWh/t]",
        "t10 [%]",
    )
    .x_range(0.0, e_max)
    // The full scale leaves the top right, where the legend goes, to the curves' plateau.
    .y_range(0.0, 100.0);
    for &d in &cfg.sizes_m {
        let pts: Vec<(f64, f64)> = s.tests.iter().filter(|t| t.size_m == d).map(|t| (t.ecs_kwh_t, t.t10_pct)).collect();
        c = c.with_series(Series::markers(format!("tests, {} mm", num(d * 1e3)), pts));
    }
    let f = s.fit.model();
    c.with_series(Series::line(
        format!("input M-1: A = {} %, b = {} t/kWh", num(cfg.jk.a_pct), num(cfg.jk.b_t_per_kwh)),
        curve(cfg.jk, e_max),
    ))
    .with_series(Series::dashed(
        format!("fitted: A = {} %, b = {} t/kWh", num(f.a_pct), num(f.b_t_per_kwh)),
        curve(f, e_max),
    ))
}

fn pm(p: &ParamEstimate) -> String {
    match p.std_error {
        Some(s) => format!("{} +/- {}", num(p.value), num(s)),
        None => format!("{} (no standard error)", num(p.value)),
    }
}

fn yes_no(v: &Value) -> &'static str {
    match v.as_bool() {
        Some(true) => "yes",
        Some(false) => "NO",
        None => "n/a",
    }
}

fn paragraph(cfg: &DwtConfig, s: &DropWeightSeries, v: &Value, out: &Path) -> String {
    let f = &s.fit;
    let sizes: Vec<String> = cfg.sizes_m.iter().map(|d| num(d * 1e3)).collect();
    let ecs: Vec<String> = cfg.ecs_kwh_t.iter().map(|e| num(*e)).collect();
    format!(
        "Simulated JK drop-weight series of {}: {} tests ({} mm x {} kWh/t x {} repeats), {} broke. \
         Input A = {} %, b = {} t/kWh (A*b = {}), alpha = {}; fitted A = {} %, b = {} t/kWh \
         (A*b = {}), R^2 = {}, RMSE = {} % t10{}. Within 2 standard errors of the input: A {}, b {}. \
         Mean |mass error| {:.1e}; {} s on {} threads. Files in {}: summary.json, tests.csv, t10-ecs.svg.\n",
        cfg.options.ore.material.name,
        s.tests.len(),
        sizes.join(", "),
        ecs.join(", "),
        cfg.repeats,
        v["broken"],
        num(cfg.jk.a_pct),
        num(cfg.jk.b_t_per_kwh),
        num(cfg.jk.axb()),
        num(cfg.options.ore.alpha),
        pm(&f.a_pct),
        pm(&f.b_t_per_kwh),
        num(f.axb),
        num(f.r2),
        num(f.rmse_pct),
        if f.at_bound { " (A at its bound of 100 %)" } else { "" },
        yes_no(&v["a_within_2se"]),
        yes_no(&v["b_within_2se"]),
        v["mean_abs_mass_error"].as_f64().unwrap_or(f64::NAN),
        num(v["wall_s"].as_f64().unwrap_or(f64::NAN)),
        v["threads"],
        out.display()
    )
}
