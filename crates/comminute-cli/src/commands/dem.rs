//! `comminute dem mill`: the DEM of a standard tumbling mill (M-34 .. M-39), with square,
//! trapezoidal or no lifters (M-38) or an STL drum, one ball size or a mix, and exact
//! checkpoints; `comminute dem run`: the same from a `[mill]` configuration, or a free-form
//! scene.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use comminute_dem::checkpoint;
use comminute_dem::contact::RollingModel;
use comminute_dem::mesh::TriMesh;
use comminute_dem::mill::{BallSize, Liner, MillCheckpoint, MillResult, MillSpec, run_mill_from, validate_ball_sizes};
use comminute_dem::spectrum::liggghts_reference;
use serde_json::json;

use crate::Global;
use crate::commands::dem_files::{
    CheckpointFiles, carry_snapshots, checkpoint_path, collisions_csv, existing_snapshots, name_checkpoint,
    read_checkpoint, write_checkpoint, write_snapshot,
};

use crate::common::{begin_output, json, num, progress_bar, progress_update, user_materials, write_file};

/// DEM commands.
#[derive(Subcommand, Debug)]
// Parsed once per process: the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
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
    /// Threads (a scene's `[run] threads` otherwise; all cores for mills).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the final state to this file (JSON), to continue with --resume.
    #[arg(long, value_name = "FILE.json")]
    pub checkpoint: Option<PathBuf>,
    /// Start from a state written by --checkpoint and run on exactly as an uninterrupted run
    /// would: scenes run `duration_s` more (the config's particles are ignored); mills skip the
    /// settling and warm-up already done and measure `measure_revolutions` more (the [mill] must
    /// be the checkpoint's); ore mills grind `grind_s` more and report the whole grind from the
    /// feed (the `[mill]` and `[ore]` must be the checkpoint's).
    #[arg(long, value_name = "FILE.json")]
    pub resume: Option<PathBuf>,
}

/// Output options of `dem mill` and `dem run`.
#[derive(Args, Debug, Clone)]
pub struct OutputArgs {
    /// Output folder for summary.json, spectrum.csv (and collisions.csv with --collisions).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write every collision (of the measuring window, for mills; of the media, balls and
    /// walls, over the whole grind, for ore mills) to collisions.csv.
    #[arg(long)]
    pub collisions: bool,
    /// Write VTK (.vtu) snapshots of the balls and the drum every this many seconds of the
    /// measuring window, to OUT/vtk/ (needs --out; a scene's from its start, with its meshes in
    /// walls_K.vtu). A continued run (--resume) numbers its snapshots on after those of the runs
    /// before it.
    #[arg(long)]
    pub vtk_every_s: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Run a mill of more than 100,000 balls (refused otherwise, with the estimate, before
    /// anything is allocated).
    #[arg(long)]
    pub allow_large: bool,
}

/// Liner profile.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinerChoice {
    /// Square bars, by default 8 bars 10 mm high and 10 mm wide (the reference geometry), the
    /// first at +x.
    Square,
    /// A smooth shell.
    Smooth,
    /// Trapezoidal bars: the top width, and the face angle between a side and the shell
    /// tangent (--lifter-face-angle-deg, needed).
    Trapezoid,
}

/// Rolling friction model.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum RollingChoice {
    /// EDEM type A: particle radius and its own angular velocity.
    Edem,
    /// LIGGGHTS cdt: effective radius, relative angular velocity, elastic normal force.
    Liggghts,
    /// LIGGGHTS epsd2: an elastic-plastic rolling spring (k_r = k_t R*^2) capped at mu_r |F_n| R*.
    Epsd2,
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
    /// Ball size (mm), or several separated by commas (a mix, with --ball-mass-fractions).
    #[arg(long, value_delimiter = ',', default_value = "25", value_name = "MM[,MM...]")]
    pub ball_mm: Vec<f64>,
    /// Mass fraction of each --ball-mm size, separated by commas (positive, summing to 1 within
    /// 1e-9; not normalised).
    #[arg(long, value_delimiter = ',', value_name = "F[,F...]")]
    pub ball_mass_fractions: Option<Vec<f64>>,
    /// Liner profile.
    #[arg(long, value_enum, default_value_t = LinerChoice::Square)]
    pub lifters: LinerChoice,
    /// Number of lifter bars (square or trapezoid; default 8).
    #[arg(long)]
    pub lifter_count: Option<usize>,
    /// Lifter height (mm; default 10).
    #[arg(long)]
    pub lifter_height_mm: Option<f64>,
    /// Lifter (top) width (mm; default 10).
    #[arg(long)]
    pub lifter_top_width_mm: Option<f64>,
    /// Face angle of trapezoidal bars (degrees between a side face and the shell tangent, in
    /// (0, 90]; 90 = square).
    #[arg(long)]
    pub lifter_face_angle_deg: Option<f64>,
    /// An STL drum (ASCII or binary) in place of the analytic shell, end plates and lifters:
    /// axis +y through the origin, end plates at y = 0 and y = --length-m (the frame of the
    /// LIGGGHTS reference drums); --diameter-m and --length-m still give the ball count and the
    /// critical speed. No --lifter-* options with it.
    #[arg(long, value_name = "FILE.stl")]
    pub drum_stl: Option<PathBuf>,
    /// Metres per unit of the --drum-stl file (1 for an STL in metres, 0.001 for one in mm).
    #[arg(long, default_value_t = 1.0, value_name = "M_PER_UNIT")]
    pub stl_scale: f64,
    /// Periodic along the axis: no end plates; the mill is a slice --length-m long of an
    /// endless mill (no end-wall effects). Analytic drum only (not with --drum-stl).
    #[arg(long)]
    pub periodic: bool,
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
    /// Threads (default: all cores; results are identical for any number). For many runs at
    /// once, give each `--threads 1`.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the state at the end of the run to this file (JSON), to continue with --resume.
    #[arg(long, value_name = "FILE.json")]
    pub checkpoint: Option<PathBuf>,
    /// Continue from a state written by --checkpoint (same mill options): the settling and
    /// warm-up are done, and --measure-revs more are measured, on exactly the trajectory of an
    /// uninterrupted run.
    #[arg(long, value_name = "FILE.json")]
    pub resume: Option<PathBuf>,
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
        "ball_sizes": r.ball_sizes.iter().map(|b| json!({"diameter_mm": b.diameter_m * 1e3, "mass_fraction": b.mass_fraction,
            "count": b.count, "actual_mass_fraction": b.actual_mass_fraction})).collect::<Vec<_>>(),
        "resumed_at_s": r.resumed_at_s,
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

/// The liner of `dem mill`'s options.
fn liner(a: &MillArgs) -> Result<Liner> {
    let count = a.lifter_count.unwrap_or(8);
    let height_m = a.lifter_height_mm.unwrap_or(10.0) * 1e-3;
    let width_m = a.lifter_top_width_mm.unwrap_or(10.0) * 1e-3;
    if a.lifters == LinerChoice::Smooth {
        if a.lifter_count.is_some()
            || a.lifter_height_mm.is_some()
            || a.lifter_top_width_mm.is_some()
            || a.lifter_face_angle_deg.is_some()
        {
            bail!("--lifters smooth has no bars: leave out the --lifter-* options");
        }
        return Ok(Liner::Smooth);
    }
    if count == 0 {
        bail!("--lifter-count must be at least 1");
    }
    for (name, v) in [("--lifter-height-mm", height_m), ("--lifter-top-width-mm", width_m)] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} must be positive, got {}", v * 1e3);
        }
    }
    Ok(match (a.lifters, a.lifter_face_angle_deg) {
        (LinerChoice::Square, None | Some(90.0)) => Liner::SquareLifters { count, height_m, width_m },
        (LinerChoice::Square, Some(angle)) => {
            bail!("square lifters have 90-degree faces: for {angle} degrees use --lifters trapezoid")
        }
        (_, None) => bail!("--lifters trapezoid needs --lifter-face-angle-deg (in (0, 90])"),
        (_, Some(angle)) => {
            if !(angle.is_finite() && angle > 0.0 && angle <= 90.0) {
                bail!("--lifter-face-angle-deg must lie in (0, 90], got {angle}");
            }
            Liner::Lifters { count, height_m, top_width_m: width_m, face_angle_deg: angle }
        }
    })
}

/// Reads an STL drum (`scale` m per unit) for [`MillSpec::drum_mesh`].
fn read_drum_stl(path: &Path, scale: f64) -> Result<TriMesh> {
    let bytes = std::fs::read(path).with_context(|| format!("reading the drum STL {}", path.display()))?;
    TriMesh::from_stl_bytes(&bytes, scale).with_context(|| format!("{}: not a valid STL drum", path.display()))
}

/// Records an STL drum in a summary's mill table: the path, the scale and the triangle count, in
/// place of the liner's keys.
fn record_drum_stl(mill_json: &mut serde_json::Value, path: &Path, scale: f64, mesh: &TriMesh) {
    if let Some(t) = mill_json.as_object_mut() {
        for k in [
            "liner",
            "lifters",
            "lifter_count",
            "lifter_height_mm",
            "lifter_width_mm",
            "lifter_top_width_mm",
            "lifter_face_angle_deg",
        ] {
            t.remove(k);
        }
        t.insert("drum_stl".into(), json!(path.display().to_string()));
        t.insert("stl_scale_m_per_unit".into(), json!(scale));
        t.insert("drum_stl_triangles".into(), json!(mesh.len()));
    }
}

/// The ball charge of `dem mill`'s options: one size (today's `--ball-mm 25`) or a mix.
fn ball_sizes(a: &MillArgs) -> Result<Vec<BallSize>> {
    for &d in &a.ball_mm {
        if !(d.is_finite() && d > 0.0) {
            bail!("--ball-mm must be positive, got {d}");
        }
    }
    let n = a.ball_mm.len();
    let fractions = match &a.ball_mass_fractions {
        None if n == 1 => return Ok(Vec::new()),
        None => bail!("--ball-mm with {n} sizes needs --ball-mass-fractions (one per size, summing to 1)"),
        Some(f) if f.len() != n => bail!("--ball-mass-fractions has {} values for {n} ball sizes", f.len()),
        Some(f) => f,
    };
    let sizes: Vec<BallSize> =
        a.ball_mm.iter().zip(fractions).map(|(&d, &f)| BallSize { diameter_m: d * 1e-3, mass_fraction: f }).collect();
    validate_ball_sizes(&sizes).map_err(|e| anyhow!("--ball-mm / --ball-mass-fractions: {e}"))?;
    Ok(sizes)
}

/// The threads of a mill: `--threads`, or all cores.
fn mill_threads(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn mill(global: &Global, a: &MillArgs) -> Result<String> {
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let ball_sizes = ball_sizes(a)?;
    let liner = liner(a)?;
    if a.periodic && a.drum_stl.is_some() {
        bail!(
            "--periodic runs the analytic drum (an STL drum's open ends are edges, not a continuing shell): leave out --drum-stl"
        );
    }
    let drum_mesh = match &a.drum_stl {
        None if a.stl_scale != 1.0 => bail!("--stl-scale is the scale of --drum-stl, which is not given"),
        None => None,
        Some(p) => {
            if a.lifter_count.is_some()
                || a.lifter_height_mm.is_some()
                || a.lifter_top_width_mm.is_some()
                || a.lifter_face_angle_deg.is_some()
            {
                bail!("--drum-stl has its own shell and lifters: leave out the --lifter-* options");
            }
            if !(a.stl_scale.is_finite() && a.stl_scale > 0.0) {
                bail!("--stl-scale must be positive, got {}", a.stl_scale);
            }
            Some(read_drum_stl(p, a.stl_scale)?)
        }
    };
    let spec = MillSpec {
        diameter_m: a.diameter_m,
        length_m: a.length_m,
        speed_fraction: a.speed_fraction,
        filling: a.filling,
        ball_diameter_m: a.ball_mm.iter().fold(0.0, |m: f64, &d| m.max(d)) * 1e-3,
        ball_sizes,
        liner,
        drum_mesh,
        periodic: a.periodic,
        rolling: match a.rolling {
            RollingChoice::Edem => RollingModel::Edem,
            RollingChoice::Liggghts => RollingModel::Liggghts,
            RollingChoice::Epsd2 => RollingModel::Epsd2,
            RollingChoice::None => RollingModel::None,
        },
        dt_s: a.dt_s,
        settle_s: a.settle_s,
        warmup_revolutions: a.warmup_revs,
        measure_revolutions: a.measure_revs,
        cutoff_j: a.cutoff_j,
        threads: mill_threads(a.threads),
        allow_large: a.output.allow_large,
        ..MillSpec::default()
    };
    for (name, v) in [("--diameter-m", a.diameter_m), ("--length-m", a.length_m), ("--measure-revs", a.measure_revs)] {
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
    let ball_mm = if a.ball_mm.len() == 1 { json!(a.ball_mm[0]) } else { json!(a.ball_mm) };
    let mut mill_json = json!({"diameter_m": a.diameter_m, "length_m": a.length_m, "speed_fraction": a.speed_fraction,
        "filling": a.filling, "ball_mm": ball_mm, "lifters": format!("{:?}", a.lifters).to_lowercase()});
    if let Some(f) = &a.ball_mass_fractions {
        mill_json["ball_mass_fractions"] = json!(f);
    }
    if a.periodic {
        mill_json["periodic"] = json!(true);
    }
    if let Some((count, bar)) = spec.liner.bars() {
        mill_json["lifter_count"] = json!(count);
        mill_json["lifter_height_mm"] = json!(bar.height_m * 1e3);
        mill_json["lifter_top_width_mm"] = json!(bar.top_width_m * 1e3);
        mill_json["lifter_face_angle_deg"] = json!(bar.face_angle_deg);
    }
    if let (Some(p), Some(mesh)) = (&a.drum_stl, &spec.drum_mesh) {
        record_drum_stl(&mut mill_json, p, a.stl_scale, mesh);
    }
    let files = CheckpointFiles { resume: a.resume.as_deref(), checkpoint: a.checkpoint.as_deref() };
    execute_mill(global, &spec, &a.output, &mill_json, files, &[a.drum_stl.as_deref()])
}

/// Reads a mill checkpoint written by `--checkpoint`.
fn read_mill_checkpoint(p: &Path) -> Result<MillCheckpoint> {
    read_checkpoint(
        p,
        checkpoint::CheckpointKind::Mill,
        "a mill checkpoint written by `dem mill --checkpoint` (or `dem run` of a [mill])",
        |cp: &MillCheckpoint| &cp.world,
    )
}

/// Runs a mill and writes/prints its results (shared by `dem mill` and `dem run`); `mill_json`
/// describes the mill in the summary; `files` the checkpoint to continue from and to write;
/// `inputs` the run's other input files (none may lie in the output folder).
pub fn execute_mill(
    global: &Global,
    spec: &MillSpec,
    o: &OutputArgs,
    mill_json: &serde_json::Value,
    files: CheckpointFiles<'_>,
    inputs: &[Option<&Path>],
) -> Result<String> {
    let start = files.resume.map(read_mill_checkpoint).transpose()?;
    let mut all_inputs = inputs.to_vec();
    all_inputs.push(files.resume);
    let od = o.out.as_deref().map(|out| begin_output(global, out, &all_inputs, &[])).transpose()?;
    let checkpoint = checkpoint_path(global, files, &all_inputs, od.as_ref())?;
    let bar = progress_bar("", o.quiet);
    let mut progress = |f: f64| progress_update(&bar, f);
    let r = match (o.vtk_every_s, &od) {
        (Some(every), Some(od)) => {
            if !(every.is_finite() && every > 0.0) {
                bail!("--vtk-every-s must be positive, got {every}");
            }
            let dir = od.path().join("vtk");
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            // A continued run numbers its snapshots on after those of the runs before it (as its
            // checkpoint counts them; a checkpoint of an older version: after those in the
            // folder), and carries those over into its folder.
            let k = match &start {
                None => 0,
                Some(cp) => cp.snapshots.map_or_else(|| existing_snapshots(&od.target().join("vtk")), |n| n as usize),
            };
            carry_snapshots(od, "drum", k)?;
            let mut k = k;
            let mut snap = |w: &comminute_dem::world::World| -> comminute_dem::Result<()> {
                write_snapshot(&dir, k, w, "drum", &[])?;
                k += 1;
                Ok(())
            };
            run_mill_from(spec, start, &mut progress, Some((every, &mut snap)))
                .map_err(|e| name_checkpoint(e, files.resume))?
        }
        (Some(_), None) => bail!("--vtk-every-s needs --out DIR"),
        (None, _) => run_mill_from(spec, start, &mut progress, None).map_err(|e| name_checkpoint(e, files.resume))?,
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(p) = &checkpoint {
        write_checkpoint(p, checkpoint::CheckpointKind::Mill, &r.checkpoint)?;
    }
    let sum = summary(&r, mill_json);
    if let Some(od) = od {
        let out = od.path();
        write_file(&out.join("spectrum.csv"), &r.spectrum.csv(&r.spectrum.default_grid()))?;
        if o.collisions {
            write_file(&out.join("collisions.csv"), &collisions_csv(&r.events))?;
        }
        write_file(&out.join("summary.json"), &serde_json::to_string_pretty(&sum)?)?;
        od.finish("dem")?;
    }
    if global.json {
        return json(&sum);
    }
    let s = &r.spectrum;
    let opt = |x: Option<f64>| x.map_or_else(|| "n/a".to_string(), |v| num(v * 1e3));
    let sizes = if r.ball_sizes.len() > 1 {
        let list: Vec<String> =
            r.ball_sizes.iter().map(|b| format!("{} of {} mm", b.count, num(b.diameter_m * 1e3))).collect();
        format!(" ({})", list.join(", "))
    } else {
        String::new()
    };
    let mut out = match r.resumed_at_s {
        Some(t) => format!("continued from the checkpoint at {} s\n", num(t)),
        None => String::new(),
    };
    out.push_str(&format!(
        "DEM mill: {} balls{sizes}, dt = {} s, {} steps ({} s simulated, {} s measured) in {} s: {} particle-steps/s on {} thread\n",
        r.n_balls,
        num(r.dt_s),
        r.steps,
        num(r.simulated_s),
        num(r.measured_s),
        num(r.wall_s),
        num(r.particle_steps_per_s),
        r.threads
    ));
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
    let is_lab = spec.drum_mesh.is_none()
        && (spec.diameter_m - 0.3).abs() < 1e-9
        && (spec.length_m - 0.3).abs() < 1e-9
        && r.ball_sizes.len() == 1
        && (r.ball_sizes[0].diameter_m - 0.025).abs() < 1e-12
        && (spec.liner.bars() == MillSpec::default().liner.bars() || spec.liner == Liner::Smooth);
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
    if let Some(p) = files.checkpoint {
        out.push_str(&format!("wrote the checkpoint {} (continue with --resume)\n", p.display()));
    }
    Ok(out)
}

fn run_config(global: &Global, a: &RunArgs) -> Result<String> {
    use comminute_io::dem_config::{DemConfig, read_dem_config};
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    match read_dem_config(&a.config)? {
        DemConfig::Mill(m) => {
            let mut spec = crate::commands::simulate_core::mill_spec(&m);
            spec.threads = mill_threads(a.threads);
            spec.allow_large = a.output.allow_large;
            let mut mill_json = serde_json::to_value(&m)?;
            if m.ball_sizes_mm.is_some()
                && let Some(t) = mill_json.as_object_mut()
            {
                // `ball_mm` keeps its default beside a mix: leave it out of the summary.
                t.remove("ball_mm");
            }
            if let Some(p) = &m.drum_stl {
                // Resolved against the config file's folder by the parser.
                let mesh = read_drum_stl(p, m.stl_scale_m_per_unit)?;
                record_drum_stl(&mut mill_json, p, m.stl_scale_m_per_unit, &mesh);
                spec.drum_mesh = Some(mesh);
            }
            let files = CheckpointFiles { resume: a.resume.as_deref(), checkpoint: a.checkpoint.as_deref() };
            execute_mill(
                global,
                &spec,
                &a.output,
                &mill_json,
                files,
                &[Some(a.config.as_path()), m.drum_stl.as_deref()],
            )
        }
        DemConfig::OreMill(m, ore) => {
            let mut spec = crate::commands::simulate_core::mill_spec(&m);
            spec.threads = mill_threads(a.threads);
            spec.allow_large = a.output.allow_large;
            if let Some(p) = &m.drum_stl {
                // Resolved against the config file's folder by the parser.
                spec.drum_mesh = Some(read_drum_stl(p, m.stl_scale_m_per_unit)?);
            }
            let user = user_materials(global)?;
            let ore_spec = comminute_io::ore_config::ore_mill_spec(&a.config, &ore, spec, &user)?;
            let vtk = a.output.vtk_every_s.is_some();
            let files = CheckpointFiles { resume: a.resume.as_deref(), checkpoint: a.checkpoint.as_deref() };
            let inputs = [Some(a.config.as_path()), m.drum_stl.as_deref(), a.resume.as_deref()];
            let od = a.output.out.as_deref().map(|out| begin_output(global, out, &inputs, &[])).transpose()?;
            let checkpoint = checkpoint_path(global, files, &inputs, od.as_ref())?;
            let sum = crate::commands::ore_mill::execute_ore_mill(
                &ore_spec,
                od,
                a.output.quiet,
                vtk,
                a.output.collisions,
                checkpoint.as_deref(),
                files.resume,
            )?;
            if global.json {
                return json(&sum);
            }
            Ok(crate::commands::ore_mill::human_summary(&sum))
        }
        DemConfig::Scene(mut scene, breakage) => {
            if let Some(t) = a.threads {
                scene.threads = t;
            }
            if let Some(b) = &breakage {
                scene.breakage = Some(b.resolve(&a.config, &scene, &user_materials(global)?)?);
            }
            let start = match &a.resume {
                Some(p) => Some(read_checkpoint(
                    p,
                    checkpoint::CheckpointKind::Scene,
                    "a scene checkpoint written by `dem run --checkpoint`",
                    |w: &comminute_dem::world::World| w,
                )?),
                None => None,
            };
            let inputs = [Some(a.config.as_path()), a.resume.as_deref()];
            let od = a.output.out.as_deref().map(|out| begin_output(global, out, &inputs, &[])).transpose()?;
            let files = CheckpointFiles { resume: a.resume.as_deref(), checkpoint: a.checkpoint.as_deref() };
            let checkpoint = checkpoint_path(global, files, &inputs, od.as_ref())?;
            let bar = progress_bar("", a.output.quiet);
            let mut progress = |f: f64| progress_update(&bar, f);
            let r = match (a.output.vtk_every_s, &od) {
                (Some(every), Some(od)) => {
                    if !(every.is_finite() && every > 0.0) {
                        bail!("--vtk-every-s must be positive, got {every}");
                    }
                    let dir = od.path().join("vtk");
                    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
                    // A continued run numbers its snapshots on after those in the folder, and
                    // carries those over into its folder.
                    let k = if start.is_some() { existing_snapshots(&od.target().join("vtk")) } else { 0 };
                    carry_snapshots(od, "walls", k)?;
                    let mut k = k;
                    let mut snap = |w: &comminute_dem::world::World| -> comminute_dem::Result<()> {
                        write_snapshot(&dir, k, w, "walls", &[])?;
                        k += 1;
                        Ok(())
                    };
                    comminute_dem::scene::run_scene_observed(&scene, start, &mut progress, Some((every, &mut snap)))
                        .map_err(|e| name_checkpoint(e, a.resume.as_deref()))?
                }
                (Some(_), None) => bail!("--vtk-every-s needs --out DIR"),
                (None, _) => comminute_dem::scene::run_scene_from(&scene, start, &mut progress)
                    .map_err(|e| name_checkpoint(e, a.resume.as_deref()))?,
            };
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            if let Some(p) = &checkpoint {
                write_checkpoint(p, checkpoint::CheckpointKind::Scene, &r.world)?;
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
                "mesh_triangles": scene.meshes.iter().map(|m| m.mesh.len()).collect::<Vec<_>>(),
                "particles": r.positions_m.iter().zip(&r.velocities_m_s).zip(&r.omega_rad_s).map(|((p, v), w)| json!({
                    "position_m": v3(p), "velocity_m_s": v3(v), "omega_rad_s": v3(w)})).collect::<Vec<_>>(),
                "breakage": r.breakage.as_ref().map(|b| json!({
                    "events": b.records.len(),
                    "impacts": b.counts.impacts,
                    "progeny": b.counts.progeny,
                    "particles_final": b.product_end.particles,
                    "fines_mass_kg": b.product_end.fines_mass_kg,
                    "breakable_mass_kg": b.product_end.particle_mass_kg + b.product_end.fines_mass_kg,
                    "specific_energies_j_kg": b.records.iter().map(|x| x.specific_energy_j_kg).collect::<Vec<_>>(),
                    "sieves_mm": scene.breakage.as_ref().map(|s| s.sieves_m.iter().map(|x| x * 1e3).collect::<Vec<_>>()),
                    "passing_start": b.product_start.passing,
                    "passing_end": b.product_end.passing,
                })),
            });
            if let Some(od) = od {
                let out = od.path();
                write_file(&out.join("spectrum.csv"), &s.csv(&s.default_grid()))?;
                if let (Some(b), Some(sb)) = (&r.breakage, &scene.breakage) {
                    use crate::commands::dem_files::{breakage_csv, product_csv};
                    write_file(&out.join("breakage.csv"), &breakage_csv(&b.records))?;
                    let times = [b.time_start_s, r.simulated_s];
                    let passing = [b.product_start.passing.clone(), b.product_end.passing.clone()];
                    write_file(&out.join("product.csv"), &product_csv(&sb.sieves_m, &times, &passing))?;
                }
                if a.output.collisions {
                    write_file(&out.join("collisions.csv"), &collisions_csv(&r.events))?;
                }
                write_file(&out.join("summary.json"), &serde_json::to_string_pretty(&sum)?)?;
                od.finish("dem run")?;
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
            if let Some(b) = &r.breakage {
                t.push_str(&format!(
                    "breakage: {} events ({} impacts), {} breakable particles at the end, fines {} g\n",
                    b.records.len(),
                    b.counts.impacts,
                    b.product_end.particles,
                    num(b.product_end.fines_mass_kg * 1e3)
                ));
            }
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
