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
use crate::common::{json, num, progress_bar, progress_update, write_file};

/// DEM commands.
#[derive(Subcommand, Debug)]
pub enum DemCommand {
    /// Run a standard mill from its parameters (defaults: the CT13 / LIGGGHTS lab mill).
    Mill(MillArgs),
    /// Run a configuration: a `[mill]` table, or a free-form scene of particles and planes.
    Run(RunArgs),
}

/// Options of `dem run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// The configuration (TOML; see examples/dem-*.toml).
    pub config: PathBuf,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Threads (a scene's `[run] threads` otherwise; 1 for mills).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Scenes: write the final state to this file (JSON), to continue with --resume.
    #[arg(long, value_name = "FILE.json")]
    pub checkpoint: Option<PathBuf>,
    /// Scenes: start from a state written by --checkpoint (the config's particles are ignored)
    /// and run `duration_s` more.
    #[arg(long, value_name = "FILE.json")]
    pub resume: Option<PathBuf>,
}

/// Output options of `dem mill` and `dem run`.
#[derive(Args, Debug, Clone)]
pub struct OutputArgs {
    /// Output folder for summary.json, spectrum.csv (and collisions.csv with --collisions).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every collision (of the measuring window, for mills) to collisions.csv.
    #[arg(long)]
    pub collisions: bool,
    /// Write VTK (.vtu) snapshots of the balls and the drum every this many seconds of the
    /// measuring window, to OUT/vtk/ (mills; needs --out).
    #[arg(long)]
    pub vtk_every_s: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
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
    #[command(flatten)]
    pub output: OutputArgs,
}

pub fn run(global: &Global, cmd: &DemCommand) -> Result<String> {
    match cmd {
        DemCommand::Mill(a) => mill(global, a),
        DemCommand::Run(a) => run_config(global, a),
    }
}

fn summary(r: &MillResult, mill: &serde_json::Value) -> serde_json::Value {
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
        "power_torque_no_rolling_reaction_w": r.power_torque_no_rolling_reaction_w,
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
        "mill": mill,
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
    let mill_json = serde_json::json!({"diameter_m": a.diameter_m, "length_m": a.length_m, "speed_fraction": a.speed_fraction,
        "filling": a.filling, "ball_mm": a.ball_mm, "lifters": format!("{:?}", a.lifters).to_lowercase()});
    execute_mill(global, &spec, &a.output, &mill_json)
}

/// Runs a mill and writes/prints its results (shared by `dem mill` and `dem run`); `mill_json`
/// describes the mill in the summary.
pub fn execute_mill(global: &Global, spec: &MillSpec, o: &OutputArgs, mill_json: &serde_json::Value) -> Result<String> {
    if let Some(out) = &o.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    }
    let bar = progress_bar("", o.quiet);
    let mut progress = |f: f64| progress_update(&bar, f);
    let r = match (o.vtk_every_s, &o.out) {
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
            run_mill_observed(spec, &mut progress, Some((every, &mut snap)))?
        }
        (Some(_), None) => bail!("--vtk-every-s needs --out DIR"),
        (None, _) => run_mill(spec, &mut progress)?,
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let sum = summary(&r, mill_json);
    if let Some(out) = &o.out {
        write_file(&out.join("spectrum.csv"), &r.spectrum.csv(&r.spectrum.default_grid()))?;
        if o.collisions {
            write_file(&out.join("collisions.csv"), &collisions_csv(&r.events))?;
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
    let is_lab = (spec.diameter_m - 0.3).abs() < 1e-9
        && (spec.length_m - 0.3).abs() < 1e-9
        && (spec.ball_diameter_m - 0.025).abs() < 1e-12
        && (spec.liner == MillSpec::default().liner || spec.liner == Liner::Smooth);
    if is_lab {
        let reference = liggghts_reference();
        let mill = if spec.liner == Liner::Smooth { &reference.smooth } else { &reference.lifters };
        out.push_str(
            "\ncomparison with the LIGGGHTS-based reconstruction (impact energies, see the note below the table)\n",
        );
        out.push_str(&format!("{}", s.compare(mill)));
    }
    if let Some(dir) = &o.out {
        out.push_str(&format!(
            "wrote {}/summary.json, spectrum.csv{}\n",
            dir.display(),
            if o.collisions { ", collisions.csv" } else { "" }
        ));
    }
    Ok(out)
}

fn collisions_csv(events: &[comminute_dem::events::CollisionEvent]) -> String {
    let mut csv = String::from(
        "type,i,j,t_start_s,t_end_s,e_normal_j,e_tangential_j,max_overlap_m,impact_speed_m_s,e_loading_j\n",
    );
    for e in events {
        let kind = if e.kind == CollisionKind::BallBall { "ball_ball" } else { "ball_wall" };
        csv.push_str(&format!(
            "{kind},{},{},{},{},{:e},{:e},{:e},{},{:e}\n",
            e.i,
            e.j,
            e.t_start_s,
            e.t_end_s,
            e.e_normal_j,
            e.e_tangential_j,
            e.max_overlap_m,
            e.impact_speed_m_s,
            e.e_loading_j
        ));
    }
    csv
}

fn run_config(global: &Global, a: &RunArgs) -> Result<String> {
    use comminute_io::dem_config::{DemConfig, read_dem_config};
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    match read_dem_config(&a.config)? {
        DemConfig::Mill(m) => {
            if a.checkpoint.is_some() || a.resume.is_some() {
                bail!("--checkpoint and --resume are for scenes in this version (not mills)");
            }
            let mut spec = crate::commands::simulate::mill_spec(&m);
            spec.threads = a.threads.unwrap_or(1);
            execute_mill(global, &spec, &a.output, &serde_json::to_value(&m)?)
        }
        DemConfig::Scene(mut scene) => {
            if let Some(t) = a.threads {
                scene.threads = t;
            }
            if a.output.vtk_every_s.is_some() {
                bail!("--vtk-every-s is for mills in this version");
            }
            let start = match &a.resume {
                Some(p) => {
                    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
                    let w: comminute_dem::world::World = serde_json::from_str(&text).with_context(|| {
                        format!("{}: not a checkpoint written by `dem run --checkpoint`", p.display())
                    })?;
                    Some(w)
                }
                None => None,
            };
            let r = comminute_dem::scene::run_scene_from(&scene, start, &mut |_| {})?;
            if let Some(p) = &a.checkpoint {
                write_file(p, &serde_json::to_string(&r.world)?)?;
            }
            let s = &r.spectrum;
            let v3 = |v: &glam::DVec3| [v.x, v.y, v.z];
            let sum = json!({
                "scene": true,
                "n_balls": r.positions_m.len(),
                "steps": r.steps,
                "dt_s": r.dt_s,
                "simulated_s": r.simulated_s,
                "wall_s": r.wall_s,
                "particle_steps_per_s": r.particle_steps_per_s,
                "threads": r.threads,
                "rolling_model": format!("{:?}", scene.rolling).to_lowercase(),
                "power_torque_w": null,
                "power_dissipation_w": (r.dissipated_j.iter().sum::<f64>()) / r.simulated_s,
                "dissipated_j": {"normal": r.dissipated_j[0], "tangential": r.dissipated_j[1], "rolling": r.dissipated_j[2]},
                "kinetic_energy_j": {"initial": r.kinetic_energy_j[0], "final": r.kinetic_energy_j[1]},
                "potential_energy_j": {"initial": r.potential_energy_j[0], "final": r.potential_energy_j[1]},
                "collision_frequency_per_s": s.overall.frequency_per_s,
                "median_energy_j": s.overall.median_energy_j,
                "collision_frequency_ball_ball_per_s": s.ball_ball.frequency_per_s,
                "median_energy_ball_ball_j": s.ball_ball.median_energy_j,
                "collision_frequency_ball_wall_per_s": s.ball_wall.frequency_per_s,
                "median_energy_ball_wall_j": s.ball_wall.median_energy_j,
                "cutoff_j": s.cutoff_j,
                "events": r.events.len(),
                "particles": r.positions_m.iter().zip(&r.velocities_m_s).zip(&r.omega_rad_s).map(|((p, v), w)| json!({
                    "position_m": v3(p), "velocity_m_s": v3(v), "omega_rad_s": v3(w)})).collect::<Vec<_>>(),
            });
            if let Some(out) = &a.output.out {
                std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
                write_file(&out.join("spectrum.csv"), &s.csv(&s.default_grid()))?;
                if a.output.collisions {
                    write_file(&out.join("collisions.csv"), &collisions_csv(&r.events))?;
                }
                write_file(&out.join("summary.json"), &serde_json::to_string_pretty(&sum)?)?;
            }
            if global.json {
                return json(&sum);
            }
            let mut t = format!(
                "DEM scene: {} particles, dt = {} s, {} steps ({} s) in {} s; {} collision events\n",
                r.positions_m.len(),
                num(r.dt_s),
                r.steps,
                num(r.simulated_s),
                num(r.wall_s),
                r.events.len()
            );
            t.push_str(&format!(
                "kinetic energy {} J -> {} J; dissipated: normal {} J, tangential {} J, rolling {} J\n",
                num(r.kinetic_energy_j[0]),
                num(r.kinetic_energy_j[1]),
                num(r.dissipated_j[0]),
                num(r.dissipated_j[1]),
                num(r.dissipated_j[2])
            ));
            for (k, e) in r.events.iter().enumerate().take(20) {
                t.push_str(&format!(
                    "  event {}: {:?} {}-{} from {} s to {} s, impact {} m/s, normal {} J, tangential {} J\n",
                    k + 1,
                    e.kind,
                    e.i,
                    e.j,
                    num(e.t_start_s),
                    num(e.t_end_s),
                    num(e.impact_speed_m_s),
                    num(e.e_normal_j),
                    num(e.e_tangential_j)
                ));
            }
            Ok(t)
        }
    }
}
