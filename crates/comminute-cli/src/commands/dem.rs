//! `comminute dem mill`: the DEM of a standard tumbling mill (M-34 .. M-39).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use comminute_dem::contact::RollingModel;
use comminute_dem::events::CollisionKind;
use comminute_dem::mill::{Liner, MillResult, MillSpec, run_mill, run_mill_observed};
use comminute_dem::spectrum::liggghts_reference;
use serde_json::json;

use crate::Global;
use crate::common::{json, num, write_file};

/// DEM commands.
#[derive(Subcommand, Debug)]
pub enum DemCommand {
    /// Run a standard mill from its parameters (defaults: the CT13 / LIGGGHTS lab mill).
    Mill(MillArgs),
}

/// Liner profile.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinerChoice {
    /// 8 square bars 10 mm high and 10 mm wide (the reference geometry), first at +x.
    Square,
    /// A smooth shell.
    Smooth,
}

/// Rolling friction model.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum RollingChoice {
    /// EDEM type A: particle radius and its own angular velocity.
    Edem,
    /// LIGGGHTS cdt: effective radius, relative angular velocity, elastic normal force.
    Liggghts,
    /// No rolling friction.
    None,
}

/// Options of `dem mill`.
#[derive(Args, Debug)]
pub struct MillArgs {
    /// Inner diameter (m).
    #[arg(long, default_value_t = 0.30)]
    pub diameter_m: f64,
    /// Length (m).
    #[arg(long, default_value_t = 0.30)]
    pub length_m: f64,
    /// Speed as a fraction of critical.
    #[arg(long, default_value_t = 0.68)]
    pub speed_fraction: f64,
    /// Ball filling J (fraction of the mill volume occupied by the bed at rest, porosity 0.4).
    #[arg(long, default_value_t = 0.30)]
    pub filling: f64,
    /// Ball size (mm).
    #[arg(long, default_value_t = 25.0)]
    pub ball_mm: f64,
    /// Liner profile.
    #[arg(long, value_enum, default_value_t = LinerChoice::Square)]
    pub lifters: LinerChoice,
    /// Rolling friction model.
    #[arg(long, value_enum, default_value_t = RollingChoice::Edem)]
    pub rolling: RollingChoice,
    /// Time step (s); default 20 % of the Rayleigh time (7.5e-6 s for 25 mm steel).
    #[arg(long)]
    pub dt_s: Option<f64>,
    /// Settling time in the still drum (s).
    #[arg(long, default_value_t = 0.6)]
    pub settle_s: f64,
    /// Warm-up at speed (revolutions).
    #[arg(long, default_value_t = 2.0)]
    pub warmup_revs: f64,
    /// Measuring window (revolutions).
    #[arg(long, default_value_t = 3.0)]
    pub measure_revs: f64,
    /// Spectrum cut-off (J).
    #[arg(long, default_value_t = 1e-4)]
    pub cutoff_j: f64,
    /// Threads of the contact loops (results are identical for any number).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Output folder for summary.json, spectrum.csv (and collisions.csv with --collisions).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every collision of the window to collisions.csv.
    #[arg(long)]
    pub collisions: bool,
    /// Write VTK (.vtu) snapshots of the balls and the drum every this many seconds of the
    /// measuring window, to OUT/vtk/ (needs --out).
    #[arg(long)]
    pub vtk_every_s: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(global: &Global, cmd: &DemCommand) -> Result<String> {
    match cmd {
        DemCommand::Mill(a) => mill(global, a),
    }
}

fn summary(r: &MillResult, a: &MillArgs) -> serde_json::Value {
    let s = &r.spectrum;
    json!({
        "n_balls": r.n_balls,
        "steps": r.steps,
        "dt_s": r.dt_s,
        "simulated_s": r.simulated_s,
        "measured_s": r.measured_s,
        "wall_s": r.wall_s,
        "particle_steps_per_s": r.particle_steps_per_s,
        "threads": r.threads,
        "rolling_model": r.rolling_model,
        "rpm": r.rpm,
        "power_torque_w": r.power_torque_w,
        "power_dissipation_w": r.power_dissipation_w,
        "power_dissipation_split_w": {"normal": r.dissipation_split_w[0], "tangential": r.dissipation_split_w[1], "rolling": r.dissipation_split_w[2]},
        "power_relative_difference": r.power_relative_difference,
        "mechanical_energy_rate_w": r.mechanical_energy_rate_w,
        "power_wall_work_w": r.power_wall_work_w,
        "collision_frequency_per_s": s.overall.frequency_per_s,
        "median_energy_j": s.overall.median_energy_j,
        "collision_frequency_ball_ball_per_s": s.ball_ball.frequency_per_s,
        "median_energy_ball_ball_j": s.ball_ball.median_energy_j,
        "collision_frequency_ball_wall_per_s": s.ball_wall.frequency_per_s,
        "median_energy_ball_wall_j": s.ball_wall.median_energy_j,
        "cutoff_j": s.cutoff_j,
        "mean_contacts": {"ball_ball": r.mean_contacts[0], "ball_wall": r.mean_contacts[1]},
        "toe_deg": r.toe_shoulder_deg.map(|t| t.0),
        "shoulder_deg": r.toe_shoulder_deg.map(|t| t.1),
        "mill": {"diameter_m": a.diameter_m, "length_m": a.length_m, "speed_fraction": a.speed_fraction, "filling": a.filling,
                 "ball_mm": a.ball_mm, "lifters": format!("{:?}", a.lifters).to_lowercase()},
    })
}

fn mill(global: &Global, a: &MillArgs) -> Result<String> {
    if a.threads == 0 {
        bail!("--threads must be at least 1");
    }
    let spec = MillSpec {
        diameter_m: a.diameter_m,
        length_m: a.length_m,
        speed_fraction: a.speed_fraction,
        filling: a.filling,
        ball_diameter_m: a.ball_mm * 1e-3,
        liner: match a.lifters {
            LinerChoice::Square => Liner::SquareLifters { count: 8, height_m: 0.010, width_m: 0.010 },
            LinerChoice::Smooth => Liner::Smooth,
        },
        rolling: match a.rolling {
            RollingChoice::Edem => RollingModel::Edem,
            RollingChoice::Liggghts => RollingModel::Liggghts,
            RollingChoice::None => RollingModel::None,
        },
        dt_s: a.dt_s,
        settle_s: a.settle_s,
        warmup_revolutions: a.warmup_revs,
        measure_revolutions: a.measure_revs,
        cutoff_j: a.cutoff_j,
        threads: a.threads,
        ..MillSpec::default()
    };
    for (name, v) in [
        ("--diameter-m", a.diameter_m),
        ("--length-m", a.length_m),
        ("--ball-mm", a.ball_mm),
        ("--measure-revs", a.measure_revs),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} must be positive, got {v}");
        }
    }
    if !(a.filling > 0.0 && a.filling < 0.6) {
        bail!("--filling must lie in (0, 0.6), got {}", a.filling);
    }
    if !(a.speed_fraction > 0.0 && a.speed_fraction < 2.0) {
        bail!("--speed-fraction must lie in (0, 2), got {}", a.speed_fraction);
    }
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    let bar = if a.quiet {
        None
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {percent:>3}% ETA {eta}")
                .expect("valid template"),
        );
        Some(b)
    };
    let mut progress = |f: f64| {
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
        }
    };
    let r = match (a.vtk_every_s, &a.out) {
        (Some(every), Some(out)) => {
            if !(every.is_finite() && every > 0.0) {
                bail!("--vtk-every-s must be positive, got {every}");
            }
            let dir = out.join("vtk");
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let mut k = 0usize;
            let mut snap = |w: &comminute_dem::world::World| -> comminute_dem::Result<()> {
                let pos: Vec<[f64; 3]> = w.pos.iter().map(|p| [p.x, p.y, p.z]).collect();
                let vel: Vec<[f64; 3]> = w.vel.iter().map(|v| [v.x, v.y, v.z]).collect();
                let text = comminute_io::vtk::particles_vtu(&pos, &w.radius, &vel, &w.material);
                let write = |name: String, text: &str| {
                    comminute_io::vtk::write_vtu(&dir.join(name), text)
                        .map_err(|e| comminute_dem::DemError::Observer(e.to_string()))
                };
                write(format!("particles_{k:05}.vtu"), &text)?;
                if let Some(d) = &w.drum {
                    let (v, t) = d.drum.triangulate(d.theta, 96);
                    write(format!("drum_{k:05}.vtu"), &comminute_io::vtk::triangles_vtu(&v, &t))?;
                }
                k += 1;
                Ok(())
            };
            run_mill_observed(&spec, &mut progress, Some((every, &mut snap)))?
        }
        (Some(_), None) => bail!("--vtk-every-s needs --out DIR"),
        (None, _) => run_mill(&spec, &mut progress)?,
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let sum = summary(&r, a);
    if let Some(out) = &a.out {
        write_file(&out.join("spectrum.csv"), &r.spectrum.csv(&r.spectrum.default_grid()))?;
        if a.collisions {
            let mut csv =
                String::from("type,i,j,t_start_s,t_end_s,e_normal_j,e_tangential_j,max_overlap_m,impact_speed_m_s\n");
            for e in &r.events {
                let kind = if e.kind == CollisionKind::BallBall { "ball_ball" } else { "ball_wall" };
                csv.push_str(&format!(
                    "{kind},{},{},{},{},{:e},{:e},{:e},{}\n",
                    e.i,
                    e.j,
                    e.t_start_s,
                    e.t_end_s,
                    e.e_normal_j,
                    e.e_tangential_j,
                    e.max_overlap_m,
                    e.impact_speed_m_s
                ));
            }
            write_file(&out.join("collisions.csv"), &csv)?;
        }
        write_file(&out.join("summary.json"), &serde_json::to_string_pretty(&sum)?)?;
    }
    if global.json {
        return json(&sum);
    }
    let s = &r.spectrum;
    let opt = |x: Option<f64>| x.map_or_else(|| "n/a".to_string(), |v| num(v * 1e3));
    let mut out = format!(
        "DEM mill: {} balls, dt = {} s, {} steps ({} s simulated, {} s measured) in {} s: {} particle-steps/s on {} thread\n",
        r.n_balls,
        num(r.dt_s),
        r.steps,
        num(r.simulated_s),
        num(r.measured_s),
        num(r.wall_s),
        num(r.particle_steps_per_s),
        r.threads
    );
    out.push_str(&format!(
        "power: {} W from the shell torque ({} W as wall work), {} W from dissipation (normal {}, tangential {}, rolling {}); charge energy change {} W\n",
        num(r.power_torque_w),
        num(r.power_wall_work_w),
        num(r.power_dissipation_w),
        num(r.dissipation_split_w[0]),
        num(r.dissipation_split_w[1]),
        num(r.dissipation_split_w[2]),
        num(r.mechanical_energy_rate_w)
    ));
    out.push_str(&format!(
        "collisions >= {} mJ: {} per s (median {} mJ); ball-ball {} per s (median {} mJ); ball-wall {} per s (median {} mJ)\n",
        num(s.cutoff_j * 1e3),
        num(s.overall.frequency_per_s),
        opt(s.overall.median_energy_j),
        num(s.ball_ball.frequency_per_s),
        opt(s.ball_ball.median_energy_j),
        num(s.ball_wall.frequency_per_s),
        opt(s.ball_wall.median_energy_j)
    ));
    if let Some((toe, shoulder)) = r.toe_shoulder_deg {
        out.push_str(&format!(
            "charge toe {} deg, shoulder {} deg (from the bottom, in the direction of rotation)\n",
            num(toe),
            num(shoulder)
        ));
    }
    let is_lab =
        (a.diameter_m - 0.3).abs() < 1e-9 && (a.length_m - 0.3).abs() < 1e-9 && (a.ball_mm - 25.0).abs() < 1e-9;
    if is_lab {
        let reference = liggghts_reference();
        let mill = if a.lifters == LinerChoice::Square { &reference.lifters } else { &reference.smooth };
        out.push_str(
            "\ncomparison with the LIGGGHTS-based reconstruction (impact energies, see the note below the table)\n",
        );
        out.push_str(&format!("{}", s.compare(mill)));
    }
    if let Some(o) = &a.out {
        out.push_str(&format!(
            "wrote {}/summary.json, spectrum.csv{}\n",
            o.display(),
            if a.collisions { ", collisions.csv" } else { "" }
        ));
    }
    Ok(out)
}
