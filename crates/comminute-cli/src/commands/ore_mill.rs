//! Batch grinding of an ore charge in the DEM mill (`dem run` with `[mill]` and `[ore]`), and the
//! population-balance prediction of the same grind with the same breakage functions: the
//! mechanistic model (MODELS.md section 6) fed with the media's collision spectrum of the DEM
//! run, the ore's fracture-energy distribution and damage (M-9 .. M-14), t10 from M-2 and King's
//! t-family (M-3) with the ore's alpha, no surface breakage (the DEM has none).

use std::path::Path;

use anyhow::{Context, Result, bail};
use comminute_dem::ore_mill::{OreMillCheckpoint, OreMillSpec, run_ore_mill_from};
use comminute_report::{Chart, Series, render_svg};
use comminute_sim::ore_mill::{PbmPrediction, pbm_prediction};
use serde_json::json;

use crate::commands::dem_files::{breakage_csv, product_csv};
use crate::common::{progress_bar, progress_update, write_file};
use comminute_io::outdir::OutputDir;

/// A VTK snapshot of the world: particles with their id, diameter (mm) and damage `1 - E / E0`
/// (0 for unbreakable media), in the order of their ids (the run renumbers the particles in a
/// spatial order; the fragments of a broken particle get new ids), and the drum.
fn snapshot(dir: &Path, k: usize, w: &comminute_dem::world::World) -> comminute_dem::Result<()> {
    let id = |i: usize| f64::from(w.id(i));
    let d_mm = |i: usize| 2e3 * w.radius[i];
    let damage =
        |i: usize| w.ore_strength(i).map_or(0.0, |s| 1.0 - s.fracture_energy_j_kg / s.initial_fracture_energy_j_kg);
    crate::commands::dem_files::write_snapshot(
        dir,
        k,
        w,
        "drum",
        &[("id", &id), ("diameter_mm", &d_mm), ("damage", &damage)],
    )
}

/// Reads an ore-mill checkpoint written by `--checkpoint`.
fn read_checkpoint(p: &Path) -> Result<OreMillCheckpoint> {
    crate::commands::dem_files::read_checkpoint(
        p,
        comminute_dem::checkpoint::CheckpointKind::OreMill,
        "an ore-mill checkpoint written by `dem run --checkpoint`",
        |cp: &OreMillCheckpoint| &cp.world,
    )
}

/// Runs the grind (or continues it from the checkpoint `resume` for the grinding time of
/// `spec`), compares with the population balance, writes the outputs into the output folder
/// `od` and finishes it (VTK snapshots at the sampling times into `vtk/` when `vtk`, numbered on
/// from those of the run continued, which are carried over; the media's collision events of the
/// whole grind into `collisions.csv` when `collisions`), writes the checkpoint to `checkpoint`,
/// and returns the summary.
pub fn execute_ore_mill(
    spec: &OreMillSpec,
    od: Option<OutputDir>,
    quiet: bool,
    vtk: bool,
    collisions: bool,
    checkpoint: Option<&Path>,
    resume: Option<&Path>,
) -> Result<serde_json::Value> {
    if collisions && od.is_none() {
        bail!("--collisions needs --out DIR");
    }
    let start = resume.map(read_checkpoint).transpose()?;
    if spec.sieves_m.windows(2).any(|w| w[0] >= w[1]) {
        bail!("[ore] sieves_mm must increase strictly");
    }
    let k0 = start.as_ref().map_or(0, |cp| cp.samples.len());
    let vtk_dir = match (vtk, &od) {
        (true, Some(od)) => {
            let d = od.path().join("vtk");
            std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
            // The snapshots of the runs this one continues come along.
            crate::commands::dem_files::carry_snapshots(od, "drum", k0)?;
            Some(d)
        }
        (true, None) => bail!("VTK snapshots need --out DIR"),
        (false, _) => None,
    };
    let bar = progress_bar("grinding", quiet);
    let mut k = k0;
    let mut observe = |w: &comminute_dem::world::World| -> comminute_dem::Result<()> {
        if let Some(d) = &vtk_dir {
            snapshot(d, k, w)?;
        }
        k += 1;
        Ok(())
    };
    let r = run_ore_mill_from(spec, start, &mut |f| progress_update(&bar, f), &mut observe)
        .map_err(|e| crate::commands::dem_files::name_checkpoint(e, resume))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let pbm = pbm_prediction(spec, &r)?;
    let times: Vec<f64> = r.samples.iter().map(|s| s.time_s).collect();
    let dem: Vec<Vec<f64>> = r.samples.iter().map(|s| s.product.passing.clone()).collect();
    let last = r.samples.last().expect("the feed sample at least");
    let sieves_mm: Vec<f64> = spec.sieves_m.iter().map(|x| x * 1e3).collect();
    let sum = json!({
        "command": "dem run (ore mill)",
        "n_balls": r.n_balls,
        "periodic": spec.mill.periodic,
        "drum_stl_triangles": spec.mill.drum_mesh.as_ref().map(|m| m.len()),
        "n_feed_particles": r.n_feed_particles,
        "ore_mass_kg": r.ore_mass_kg,
        "dt_s": r.dt_s,
        "steps": r.steps,
        "simulated_s": last.time_s,
        "resumed_at_s": r.resumed_at_s,
        "wall_s": r.wall_s,
        "breakage_wall_s": r.breakage_wall_s,
        "breakage_events": r.breakage_events,
        "wall_s_per_breakage_event": if r.breakage_events > 0 { Some(r.breakage_wall_s / r.breakage_events as f64) } else { None },
        "particles_final": last.particles,
        "power_torque_w": r.power_torque_w,
        "media_frequency_per_s": { "ball_ball": pbm.frequency_per_s[0], "ball_wall": pbm.frequency_per_s[1] },
        "sieves_mm": sieves_mm,
        "dem_passing_final": last.product.passing,
        "pbm_passing_final": pbm.passing.last(),
        "pbm_skipped": pbm.skipped,
        "particle_steps_per_s": r.samples.iter().skip(1).map(|s| json!({"time_s": s.time_s, "particles": s.particles, "particle_steps_per_s": s.particle_steps_per_s})).collect::<Vec<_>>(),
    });
    if let Some(od) = &od {
        let out = od.path();
        write_file(&out.join("product.csv"), &product_csv(&spec.sieves_m, &times, &dem))?;
        if !pbm.passing.is_empty() {
            write_file(&out.join("pbm-product.csv"), &product_csv(&spec.sieves_m, &times, &pbm.passing))?;
        }
        write_file(&out.join("breakage.csv"), &breakage_csv(r.world.breakage_records()))?;
        if collisions {
            write_file(&out.join("collisions.csv"), &crate::commands::dem_files::collisions_csv(&r.media_events))?;
        }
        let mut chart = Chart::new(
            "Product size distribution: DEM (markers) and population balance (lines)",
            "size (mm)",
            "cumulative passing (%)",
        );
        chart.x_log = true;
        chart.y_range = Some((0.0, 100.0));
        for (k, t) in times.iter().enumerate() {
            let pts = |p: &[f64]| sieves_mm.iter().zip(p).map(|(&x, &v)| (x, 100.0 * v)).collect::<Vec<_>>();
            chart.series.push(Series::markers(format!("DEM t = {t:.3} s"), pts(&dem[k])));
            if let Some(p) = pbm.passing.get(k) {
                chart.series.push(Series::line(format!("PBM t = {t:.3} s"), pts(p)));
            }
        }
        let svg = render_svg(&chart, 900, 600)?;
        write_file(&out.join("product.svg"), &svg)?;
        write_file(&out.join("index.html"), &html_report(&sum, &sieves_mm, &times, &dem, &pbm, svg))?;
        write_file(&out.join("summary.json"), &serde_json::to_string_pretty(&sum)?)?;
    }
    if let Some(p) = checkpoint {
        crate::commands::dem_files::write_checkpoint(
            p,
            comminute_dem::checkpoint::CheckpointKind::OreMill,
            &r.checkpoint(),
        )?;
    }
    if let Some(od) = od {
        od.finish("dem run (ore mill)")?;
    }
    Ok(sum)
}

/// The self-contained HTML report: the run, the product over time from the DEM and from the
/// population balance, the chart.
fn html_report(
    sum: &serde_json::Value,
    sieves_mm: &[f64],
    times: &[f64],
    dem: &[Vec<f64>],
    pbm: &PbmPrediction,
    svg: String,
) -> String {
    use comminute_report::{Block, HtmlTable, Report, Section, fmt_sig};
    let kv = |k: &str| (k.to_string(), sum[k].to_string());
    let mut header = vec!["time (s)".to_string(), "source".to_string()];
    header.extend(sieves_mm.iter().map(|x| format!("passing {} mm (%)", fmt_sig(*x, 3))));
    let mut rows = Vec::new();
    for (k, t) in times.iter().enumerate() {
        let row = |src: &str, p: &[f64]| {
            let mut r = vec![fmt_sig(*t, 3), src.to_string()];
            r.extend(p.iter().map(|v| fmt_sig(100.0 * v, 3)));
            r
        };
        rows.push(row("DEM", &dem[k]));
        if let Some(p) = pbm.passing.get(k) {
            rows.push(row("population balance", p));
        }
    }
    let mut paragraphs = vec![
        "The ore breaks in the DEM when the work its contacts' normal forces do over a loading episode, \
         split between the bodies by their compliances, reaches its fracture energy (M-9 .. M-12, lowered \
         by damage M-14); the progeny follow King's t_n (M-3) with t10 from the configured model. The \
         population balance is the mechanistic model fed with the collision spectrum of the media of \
         this run, the same fracture energies, damage, t10 and t-family, and no surface breakage."
            .to_string(),
    ];
    if let Some(why) = &pbm.skipped {
        paragraphs.push(format!("The population balance was not computed: {why}."));
    }
    let report = Report {
        title: "DEM batch grinding with breakage".into(),
        subtitle: format!("{} s of grinding", sum["simulated_s"]),
        sections: vec![
            Section {
                heading: "Product size distribution".into(),
                paragraphs,
                blocks: vec![
                    Block::Figure { svg, caption: "Cumulative passing over time".into(), png_file: None },
                    Block::Table(HtmlTable { caption: String::new(), header, rows }),
                ],
            },
            Section {
                heading: "Run".into(),
                paragraphs: Vec::new(),
                blocks: vec![Block::KeyValues(
                    [
                        "n_balls",
                        "n_feed_particles",
                        "ore_mass_kg",
                        "dt_s",
                        "steps",
                        "wall_s",
                        "breakage_events",
                        "wall_s_per_breakage_event",
                        "particles_final",
                        "power_torque_w",
                    ]
                    .iter()
                    .map(|k| kv(k))
                    .collect(),
                )],
            },
        ],
    };
    comminute_report::render_html(&report)
}

/// A few lines for the terminal from the summary of [`execute_ore_mill`].
pub fn human_summary(sum: &serde_json::Value) -> String {
    let f = |k: &str| sum[k].as_f64().unwrap_or(f64::NAN);
    let u = |k: &str| sum[k].as_u64().unwrap_or(0);
    let mut s = format!(
        "DEM ore mill: {} balls, {} feed particles ({} kg of ore), dt = {} s, {} steps ({} s ground) in {} s\n",
        u("n_balls"),
        u("n_feed_particles"),
        crate::common::num(f("ore_mass_kg")),
        crate::common::num(f("dt_s")),
        u("steps"),
        crate::common::num(f("simulated_s")),
        crate::common::num(f("wall_s")),
    );
    if let Some(t) = sum["resumed_at_s"].as_f64() {
        s.push_str(&format!("continued from the checkpoint at {} s\n", crate::common::num(t)));
    }
    s.push_str(&format!(
        "breakage events: {} ({} s in replacements), particles at the end: {}; shell power {} W\n",
        u("breakage_events"),
        crate::common::num(f("breakage_wall_s")),
        u("particles_final"),
        crate::common::num(f("power_torque_w")),
    ));
    let sieves: Vec<f64> =
        sum["sieves_mm"].as_array().map_or(Vec::new(), |a| a.iter().filter_map(|v| v.as_f64()).collect());
    let col = |k: &str| -> Vec<f64> {
        sum[k].as_array().map_or(Vec::new(), |a| a.iter().filter_map(|v| v.as_f64()).collect())
    };
    let (dem, pbm) = (col("dem_passing_final"), col("pbm_passing_final"));
    s.push_str("size_mm  DEM_passing_%  PBM_passing_%\n");
    for (k, x) in sieves.iter().enumerate() {
        let p = pbm.get(k).map_or_else(|| "n/a".to_string(), |v| format!("{:.2}", 100.0 * v));
        s.push_str(&format!(
            "{:>7}  {:>13.2}  {:>13}\n",
            crate::common::num(*x),
            100.0 * dem.get(k).copied().unwrap_or(f64::NAN),
            p
        ));
    }
    if let Some(why) = sum["pbm_skipped"].as_str() {
        s.push_str(&format!("population balance not computed: {why}\n"));
    }
    s
}
