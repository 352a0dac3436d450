//! `comminute sweep CONFIG.toml --out DIR`: DEM + the mechanistic model over a grid of mill
//! conditions and materials (the `[sweep]` table of a `simulate` configuration), in parallel,
//! with each DEM spectrum cached by its mill configuration so that a material sweep never reruns
//! DEM (the pipeline is the library's, `comminute_sim::sweep`; this command writes the files).
//! Results: `sweep.csv` / `sweep.json` with S1, the k_i, P/M, the median collision energy
//! and frequency per condition, and S1 / S1_ref next to the Austin and Herbst-Fuerstenau
//! scale-up predictions (M-27 .. M-31) at the reference condition (the `[mill]` table).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use comminute_io::outdir::OutputDir;
use comminute_io::simulate_config::read_simulate_config;
use comminute_report::{
    Block, Chart, HtmlTable, Report, Section, Series, fmt_num, render_html, render_png, render_svg,
};
use comminute_sim::sweep::{SweepPlan, SweepResult};

use crate::Global;
use crate::common::{json, write_file};

/// Options of `sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// A `simulate` configuration with a `[sweep]` table.
    pub config: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "sweep-out")]
    pub out: PathBuf,
    /// Folder of cached DEM spectra (default `OUT/dem-cache`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Run DEM mills of more than 100,000 balls (refused otherwise, with the estimate, before
    /// anything is allocated).
    #[arg(long)]
    pub allow_large: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The options of a run under `mpirun`.
    #[cfg(feature = "mpi")]
    #[command(flatten)]
    pub mpi: crate::commands::mpi_args::MpiArgs,
}

/// Whether this process was started by an MPI launcher (`mpirun`, `mpiexec`, Slurm's `srun`):
/// the variables that OpenMPI, PMI and PMIx set for each rank.
pub fn launched() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE", "PMI_RANK"].iter().any(|v| std::env::var_os(v).is_some())
}

/// Refuses a study started by an MPI launcher in a build without the `mpi` feature: each rank
/// would run all of it and write the same folder.
pub fn refuse_without_mpi() -> Result<()> {
    if cfg!(not(feature = "mpi")) && launched() {
        anyhow::bail!(
            "this process was started by an MPI launcher, but this comminute was built without MPI (each rank would run the whole study): build it with `cargo build --release --features mpi`"
        );
    }
    Ok(())
}

/// The cache folder of a sweep: `--cache`, else `OUT/dem-cache`.
pub fn cache_dir(a: &SweepArgs) -> PathBuf {
    a.cache.clone().unwrap_or_else(|| a.out.join("dem-cache"))
}

/// The staged output folder of a sweep (the cache kept when it lies inside).
pub fn stage(global: &Global, a: &SweepArgs) -> Result<OutputDir> {
    let keep = crate::common::cache_entry(&a.out, &cache_dir(a));
    crate::common::begin_output(global, &a.out, &[Some(a.config.as_path())], &[keep.as_deref().unwrap_or("")])
}

/// Tells stderr, before the runs, the points that will fail whatever the DEM gives (a material
/// that was not found).
pub fn warn_unrunnable(plan: &SweepPlan) {
    for (p, e) in plan.points.iter().zip(&plan.point_errors) {
        if let Some(e) = e {
            eprintln!("sweep: {} will fail: {e}", p.describe());
        }
    }
}

/// Entry point of a sweep in one process (`main` sends one under an MPI launcher to
/// `mpi_farm::sweep` in builds with the `mpi` feature).
pub fn run(global: &Global, a: &SweepArgs) -> Result<String> {
    refuse_without_mpi()?;
    #[cfg(feature = "mpi")]
    a.mpi.check_alone()?;
    let t0 = Instant::now();
    let cfg = read_simulate_config(&a.config)?;
    let lib = global.library()?;
    // Every grid point is checked before any DEM runs.
    let plan = SweepPlan::new(&cfg, lib)?;
    let cache = cache_dir(a);
    let od = stage(global, a)?;
    let (points, mills) = (&plan.points, &plan.mills);
    if !global.json {
        warn_unrunnable(&plan);
        eprintln!(
            "sweep: {} grid points, {} mills (DEM), {} threads",
            points.len(),
            mills.len(),
            rayon::current_num_threads()
        );
    }
    // The bar follows the DEM runs (the mean of the mills' fractions); the model is quick.
    let bar = crate::common::progress_bar("DEM ", a.quiet || global.json);
    let sweep = plan.run(lib, &cache, a.allow_large, &mut |f: f64| crate::common::progress_update(&bar, f))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    write(global, a, &plan, &sweep, od, t0)
}

/// Writes a sweep's outputs into the staged folder `od` and finishes it: `sweep.csv`,
/// `sweep.json` (with the command's wall time from `t0`), the S1 chart and `index.html`.
/// Returns the text to print (the summary with `--json`).
pub fn write(
    global: &Global,
    a: &SweepArgs,
    plan: &SweepPlan,
    sweep: &SweepResult,
    od: OutputDir,
    t0: Instant,
) -> Result<String> {
    let (cfg, points, mills) = (&plan.config, &plan.points, &plan.mills);
    let (header, rows, summary, dems) = (&sweep.header, &sweep.rows, &sweep.summary, &sweep.mills);
    let materials = &sweep.materials;
    let csv = sweep.csv();
    write_file(&od.path().join("sweep.csv"), &csv)?;
    // The command's wall-clock time, from reading the configuration.
    let mut summary = summary.clone();
    summary["wall_s"] = serde_json::json!(t0.elapsed().as_secs_f64());
    write_file(&od.path().join("sweep.json"), &serde_json::to_string_pretty(&summary)?)?;
    // S1 against the specific power, per material.
    let mut chart = Chart::new("S1 against the specific power", "P/M [kW/t]", "S1 [1/min]");
    for m in materials {
        let pts: Vec<(f64, f64)> = sweep.specific_power_s1.iter().filter(|p| &p.0 == m).map(|p| (p.1, p.2)).collect();
        chart = chart.with_series(Series::markers(m.clone(), pts));
    }
    let svg = match render_svg(&chart, 900, 560) {
        Ok(svg) => {
            write_file(&od.path().join("s1_vs_specific_power.svg"), &svg)?;
            comminute_io::atomic::write_atomic(
                &od.path().join("s1_vs_specific_power.png"),
                &render_png(&chart, 900, 560)?,
            )?;
            Some(svg)
        }
        Err(_) => None,
    };
    let show = [
        "material",
        "diameter_m",
        "speed_fraction",
        "ball_filling",
        "ball_mm",
        "liner",
        "specific_power_kw_t",
        "S1_per_min",
        "S1_ratio",
        "austin_ratio",
        "hf_ratio_constant_holdup",
        "hf_ratio_interstitial_holdup",
    ];
    let idx: Vec<usize> = show.iter().map(|s| header.iter().position(|h| h == s).expect("column")).collect();
    // The shown columns in the one number format of tables, for the HTML report and the
    // terminal alike (the CSV keeps full precision).
    let table_rows: Vec<Vec<String>> =
        rows.iter().map(|r| idx.iter().map(|&i| r[i].parse::<f64>().map_or(r[i].clone(), fmt_num)).collect()).collect();
    let mut blocks = vec![Block::Table(HtmlTable {
        caption: "S1 and its ratio to the reference, with the scale-up predictions".into(),
        header: show.iter().map(|s| s.to_string()).collect(),
        rows: table_rows.clone(),
    })];
    if let Some(svg) = svg {
        blocks.push(Block::Figure {
            svg,
            caption: "S1 against P/M.".into(),
            png_file: Some("s1_vs_specific_power.png".into()),
        });
    }
    blocks.push(Block::Preformatted(cfg.text.clone()));
    let report = Report {
        title: "comminute sweep".into(),
        subtitle: format!("{} grid points, {} DEM runs", points.len(), mills.len()),
        sections: vec![Section {
            heading: "Results".into(),
            paragraphs: vec![
                "S1 is the rate at 1 mm (log-linear between the mechanistic k_i; the Austin fit's S1 is beside it); ratios to the reference condition ([mill]) next to Austin's (M-27, M-29, M-31 with s = 0.5) and Herbst-Fuerstenau's (M-28, M-30 both readings, M-31 with s = 0.3) predictions.".into(),
            ],
            blocks,
        }],
    };
    write_file(&od.path().join("index.html"), &render_html(&report))?;
    od.finish("sweep")?;
    if global.json {
        return json(&summary);
    }
    let mut s = format!(
        "{} points, {} DEM runs ({} from the cache), {:.1} s\n",
        points.len(),
        mills.len(),
        dems.iter().filter(|d| d.cached).count(),
        t0.elapsed().as_secs_f64()
    );
    s.push_str(&crate::common::table(&show.iter().map(|s| s.to_string()).collect::<Vec<_>>(), &table_rows));
    s.push_str(&format!("results: {}\n", a.out.join("sweep.csv").display()));
    Ok(s)
}
