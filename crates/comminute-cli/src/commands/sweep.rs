//! `comminute sweep CONFIG.toml --out DIR`: DEM + the mechanistic model over a grid of mill
//! conditions and materials (the `[sweep]` table of a `simulate` configuration), in parallel,
//! with each DEM spectrum cached by its mill configuration so that a material sweep never reruns
//! DEM. Results: `sweep.csv` / `sweep.json` with S1, the k_i, P/M, the median collision energy
//! and frequency per condition, and S1 / S1_ref next to the Austin and Herbst-Fuerstenau
//! scale-up predictions (M-27 .. M-31) at the reference condition (the `[mill]` table).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use comminute_io::simulate_config::{EnvironmentSource, LinerKind, MillToml, SimulateConfig, read_simulate_config};
use comminute_pbm::scaleup::{HfFilling, MillConditions, ScaleUp, ScaleUpModel};
use comminute_report::{
    Block, Chart, HtmlTable, Report, Section, Series, fmt_num, render_html, render_png, render_svg,
};
use rayon::prelude::*;
use serde_json::json;

use super::simulate_core::{DemRecord, Mechanistic, dem_record, material, mechanistic_of_dem};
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
}

/// 64-bit FNV-1a of a string: a stable file name for a cached spectrum.
fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The DEM record of a mill: from the cache when the same mill was run before, else a new run
/// (written to the cache atomically).
pub fn cached_dem(mill: &MillToml, cache: &Path, allow_large: bool) -> Result<(DemRecord, bool)> {
    let key = mill.cache_key();
    let file = cache.join(format!("dem-{:016x}.json", fnv1a(&key)));
    if file.is_file() {
        let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
        if let Ok(rec) = serde_json::from_str::<DemRecord>(&text)
            && rec.mill == *mill
        {
            return Ok((rec, true));
        }
    }
    // One thread: the mills of a sweep run side by side, one per core.
    let rec = dem_record(mill, true, 1, allow_large)?;
    write_file(&file, &serde_json::to_string(&rec)?)?;
    Ok((rec, false))
}

/// One grid point: the mill and the material.
#[derive(Debug, Clone)]
pub(crate) struct Point {
    /// The mill.
    pub(crate) mill: MillToml,
    /// The material's name.
    pub(crate) material: String,
}

/// The grid points of a `[sweep]`, in the order of its tables.
pub(crate) fn grid(cfg: &SimulateConfig) -> Result<Vec<Point>> {
    let Some(sw) = &cfg.sweep else { bail!("{}: no [sweep] table", cfg.path.display()) };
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

fn k_at_1mm(mech: &Mechanistic) -> Option<f64> {
    super::simulate_core::k_at_1mm(&mech.rates)
}

/// Entry point.
pub fn run(global: &Global, a: &SweepArgs) -> Result<String> {
    let t0 = Instant::now();
    let cfg = read_simulate_config(&a.config)?;
    if !matches!(cfg.environment, EnvironmentSource::Dem) {
        bail!("{}: a sweep runs DEM for each mill; remove the [spectrum] table", cfg.path.display());
    }
    let points = grid(&cfg)?;
    // Validate every grid point before any DEM runs.
    for p in &points {
        p.mill.validate(&cfg.path, "sweep point")?;
        conditions(&p.mill).with_context(|| format!("sweep point {:?}", p.mill))?;
        material(global, &cfg, &p.material)?;
    }
    let cache = a.cache.clone().unwrap_or_else(|| a.out.join("dem-cache"));
    let keep = crate::common::cache_entry(&a.out, &cache);
    let od =
        crate::common::begin_output(global, &a.out, &[Some(a.config.as_path())], &[keep.as_deref().unwrap_or("")])?;
    std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;
    // Unique mills, the reference first.
    let mut mills: Vec<MillToml> = vec![cfg.mill.clone()];
    for p in &points {
        if !mills.iter().any(|m| m == &p.mill) {
            mills.push(p.mill.clone());
        }
    }
    if !global.json {
        eprintln!(
            "sweep: {} grid points, {} mills (DEM), {} threads",
            points.len(),
            mills.len(),
            rayon::current_num_threads()
        );
    }
    let dems: Vec<(DemRecord, bool)> =
        mills.par_iter().map(|m| cached_dem(m, &cache, a.allow_large)).collect::<Result<_>>()?;
    let mill_index = |m: &MillToml| mills.iter().position(|x| x == m).expect("every mill was run");
    let dem_of = |m: &MillToml| &dems[mill_index(m)].0;
    // Median collision energy of each mill's events above the cut-off (once per mill, not per
    // material), as `simulate` reports it.
    let medians: Vec<Option<f64>> =
        dems.iter().map(|(dem, _)| crate::commands::simulate_core::dem_median_energy_j(dem)).collect();
    // Reference rates per material.
    let mut materials: Vec<String> = points.iter().map(|p| p.material.clone()).collect();
    materials.sort();
    materials.dedup();
    // A mill whose DEM has no collision above the cut-off is a result: zero rates (`None`),
    // flagged in the outputs (`no_collisions`), not an error that ends the study.
    let solve = |mill: &MillToml, name: &str| mechanistic_of_dem(global, &cfg, mill, name, dem_of(mill));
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
    let s1 = |m: &Option<Mechanistic>| m.as_ref().map_or(Some(0.0), k_at_1mm);
    let austin_s1 = |m: &Option<Mechanistic>| m.as_ref().and_then(|m| super::simulate_core::austin_s1(&m.austin).ok());

    // Table.
    let n_rates = cfg.sieves.n_classes() - 1;
    let mut header: Vec<String> = [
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
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for i in 0..n_rates {
        header.push(format!("k{}_per_min", i + 1));
    }
    let mut rows = Vec::new();
    let mut json_rows = Vec::new();
    let mut plot_pts: Vec<(String, f64, f64)> = Vec::new();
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
        let austin_ratio_fit = austin_s1(mech).zip(austin_s1(reference)).map(|(a, b)| a / b);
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
            f(austin_s1(mech)),
            f(fit.map(|x| x.a.value)),
            f(fit.map(|x| x.mu_mm.value)),
            f(fit.map(|x| x.lambda.value)),
            f(mech.as_ref().and_then(|m| super::simulate_core::size_of_max_rate(&m.rates)).map(|d| d * 1e3)),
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
            "austin": mech.as_ref().map_or(json!({"error": "no collisions above the cut-off"}), |m| super::simulate_core::austin_json(&m.austin)),
            "k_per_min": k_per_min, "no_collisions": mech.is_none(),
            "S1_ratio": s1_ratio, "austin_S1_ratio": austin_ratio_fit,
            "scaleup_ratio": {"austin": austin_r, "austin_in_range": austin_ok, "hf_constant_holdup": hf_c, "hf_interstitial_holdup": hf_i},
            "dem_cached": cached,
        }));
        if let (Some(pm), Some(s)) = (pm, s1(mech)) {
            plot_pts.push((p.material.clone(), pm, s));
        }
        rows.push(row);
    }
    let mut csv = header.join(",") + "\n";
    for r in &rows {
        csv.push_str(&r.join(","));
        csv.push('\n');
    }
    write_file(&od.path().join("sweep.csv"), &csv)?;
    let summary = json!({
        "reference": {"mill": cfg.mill, "S1_per_min": refs.iter().map(|(m, r)| json!({"material": m, "S1_per_min": s1(r), "austin_S1_per_min": austin_s1(r)})).collect::<Vec<_>>()},
        "points": json_rows,
        "dem_runs": dems.iter().filter(|d| !d.1).count(),
        "dem_cached": dems.iter().filter(|d| d.1).count(),
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    write_file(&od.path().join("sweep.json"), &serde_json::to_string_pretty(&summary)?)?;
    // S1 against the specific power, per material.
    let mut chart = Chart::new("S1 against the specific power", "P/M [kW/t]", "S1 [1/min]");
    for m in &materials {
        let pts: Vec<(f64, f64)> = plot_pts.iter().filter(|p| &p.0 == m).map(|p| (p.1, p.2)).collect();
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
        dems.iter().filter(|d| d.1).count(),
        t0.elapsed().as_secs_f64()
    );
    s.push_str(&crate::common::table(&show.iter().map(|s| s.to_string()).collect::<Vec<_>>(), &table_rows));
    s.push_str(&format!("results: {}\n", a.out.join("sweep.csv").display()));
    Ok(s)
}
