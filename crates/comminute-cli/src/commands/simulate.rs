//! `comminute simulate [CONFIG.toml] --out DIR`: DEM of the mill -> collision spectra ->
//! mechanistic batch grinding of the material (M-40 .. M-43) -> rates, fits and a report.
//!
//! The pipeline is the library's (`comminute_sim::simulate`); this command reads the
//! configuration, draws the progress bar, writes the files (`simulate_report`) and the table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use comminute_io::simulate_config::{
    DEFAULT_SIMULATE_TOML, EnvironmentSource, parse_simulate_config, read_simulate_config,
};

use comminute_sim::mechanistic::{austin_s1, k_at_1mm, max_rate_position, p80_label_um, size_of_max_rate};
use comminute_sim::simulate::{RunOptions, config_material, simulate};

use crate::Global;
use crate::common::{begin_output, json, num, progress_bar, progress_update};

/// Options of `simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Configuration (TOML); without it the embedded default runs (the CT13 lab mill grinding a
    /// narrow feed of copper ore). `--print-config` shows it.
    pub config: Option<PathBuf>,
    /// Output folder (summary.json, CSVs, SVG/PNG plots, index.html).
    #[arg(long, default_value = "simulate-out")]
    pub out: PathBuf,
    /// Print the embedded default configuration and exit.
    #[arg(long)]
    pub print_config: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Run a DEM mill of more than 100,000 balls (refused otherwise, with the estimate, before
    /// anything is allocated).
    #[arg(long)]
    pub allow_large: bool,
}

/// Entry point.
pub fn run(global: &Global, a: &SimulateArgs) -> Result<String> {
    if a.print_config {
        return Ok(DEFAULT_SIMULATE_TOML.to_string());
    }
    let t_start = Instant::now();
    let cfg = match &a.config {
        Some(p) => read_simulate_config(p)?,
        None => parse_simulate_config(Path::new("<default>"), DEFAULT_SIMULATE_TOML)?,
    };
    let lib = global.library()?;
    config_material(lib, &cfg)?;
    // The output folder is staged before the computing starts (an unwritable --out fails now).
    let spectra = match &cfg.environment {
        EnvironmentSource::Tables { ball_ball, ball_wall, .. } => {
            [ball_ball.as_ref().map(|t| t.0.as_path()), ball_wall.as_ref().map(|t| t.0.as_path())]
        }
        EnvironmentSource::Dem => [None, None],
    };
    let od = begin_output(global, &a.out, &[a.config.as_deref(), spectra[0], spectra[1]], &[])?;
    let is_dem = matches!(cfg.environment, EnvironmentSource::Dem);
    let bar = progress_bar("DEM ", a.quiet || global.json || !is_dem);
    // One mill: all cores (a sweep runs its mills one per core instead).
    let opts = RunOptions { threads: 0, allow_large: a.allow_large };
    let sim = simulate(&cfg, lib, &opts, &mut |f: f64| progress_update(&bar, f))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let summary = crate::commands::simulate_report::write_outputs(od.path(), &sim, t_start.elapsed().as_secs_f64())?;
    let (mat, dem, env, power_w, holdup, mech) =
        (&sim.material, &sim.dem, &sim.environment, sim.power_w, sim.holdup_kg, &sim.mechanistic);
    od.finish("simulate")?;
    if global.json {
        return json(&summary);
    }
    let mut s = String::new();
    s.push_str(&format!(
        "Mechanistic ball mill model: {} in the {} x {} m mill ({} balls of {} mm, J = {}, {} % of critical)\n",
        mat.name,
        cfg.mill.diameter_m,
        cfg.mill.length_m,
        dem.as_ref().map_or("?".into(), |d| d.n_balls.to_string()),
        cfg.mill.ball_mm,
        cfg.mill.ball_filling,
        100.0 * cfg.mill.speed_fraction
    ));
    s.push_str(&format!(
        "collisions {} /s (median {} mJ), power {} W, hold-up {} kg, P/M {} kW/t\n",
        num(env.frequency_per_s()),
        sim.median_collision_energy_j().map_or("n/a".into(), |e| num(e * 1e3)),
        power_w.map_or("n/a".into(), num),
        num(holdup),
        power_w.map_or("n/a".into(), |p| num(p / holdup))
    ));
    for (t, p) in std::iter::once(0.0).chain(cfg.times_s.iter().copied()).zip(&mech.p80_m) {
        s.push_str(&format!("  t = {:>5} min  P80 = {} um\n", num(t / 60.0), p80_label_um(*p, &cfg.sieves)));
    }
    s.push_str("class  size_mm  k_per_min\n");
    for r in &mech.rates {
        s.push_str(&format!("{:>5}  {:>7}  {}\n", r.class, num(r.size_m * 1e3), num(r.rate_per_s * 60.0)));
    }
    if let Some(d) = size_of_max_rate(&mech.rates) {
        s.push_str(&format!(
            "largest rate at {} mm ({})\n",
            num(d * 1e3),
            match max_rate_position(&mech.rates) {
                Some("interior") => "a maximum inside the size range",
                Some("coarsest") => "the coarsest class: the rates rise to the top of the range",
                _ => "the finest class: the rates fall with size over the whole range",
            }
        ));
    }
    let s1 = k_at_1mm(&mech.rates).map_or("not available (1 mm outside the classes)".into(), num);
    match &mech.austin {
        Ok(f) if !f.at_bound => s.push_str(&format!(
            "S1 (rate at 1 mm) = {s1} /min; Austin fit: S1 = {} /min, a = {}, mu = {} mm, Lambda = {}\n",
            num(f.s1_per_min.value),
            num(f.a.value),
            num(f.mu_mm.value),
            num(f.lambda.value),
        )),
        _ => s.push_str(&format!(
            "S1 (rate at 1 mm) = {s1} /min; Austin fit's S1 {}\n",
            austin_s1(&mech.austin).err().unwrap_or_default()
        )),
    }
    s.push_str(&format!("report: {}\n", a.out.join("index.html").display()));
    Ok(s)
}
