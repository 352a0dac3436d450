//! `comminute dem mill`: the DEM of a standard tumbling mill (M-34 .. M-39), with square,
//! trapezoidal or no lifters (M-38) or an STL drum, one ball size or a mix, and exact
//! checkpoints; `comminute dem run`: the same from a `[mill]` configuration, or a free-form
//! scene.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use comminute_dem::checkpoint;
use comminute_dem::contact::RollingModel;
use comminute_dem::mill::{Liner, MillCheckpoint, MillSpec, run_mill_from};
use comminute_dem::reference::liggghts_reference;
use comminute_io::simulate_config::{LinerKind, MillToml};
use comminute_sim::dem_run::{mill_spec, mill_summary};

use crate::Global;
use crate::commands::dem_files::{
    CheckpointFiles, carry_snapshots, checkpoint_path, collisions_csv, existing_snapshots, name_checkpoint,
    read_checkpoint, write_checkpoint, write_snapshot,
};

use crate::common::{begin_output, json, num, progress_bar, progress_update, write_file};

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

/// Options of `dem mill`: each mill option sets the `[mill]` key of the same name (`-` for
/// `_`), whose default it keeps when left out (the CT13 / LIGGGHTS lab mill); the keys, their
/// checks and their meaning are those of a `[mill]` table (`comminute_io::simulate_config`).
#[derive(Args, Debug)]
pub struct MillArgs {
    /// Inner diameter (m) [default: 0.30].
    #[arg(long)]
    pub diameter_m: Option<f64>,
    /// Length (m) [default: 0.30].
    #[arg(long)]
    pub length_m: Option<f64>,
    /// Speed as a fraction of critical [default: 0.68].
    #[arg(long)]
    pub speed_fraction: Option<f64>,
    /// Ball filling J (fraction of the mill volume occupied by the bed at rest, porosity 0.4)
    /// [default: 0.30].
    #[arg(long, alias = "filling")]
    pub ball_filling: Option<f64>,
    /// Ball size (mm) of a one-size charge [default: 25].
    #[arg(long, value_parser = parse_ball_mm, value_name = "MM")]
    pub ball_mm: Option<f64>,
    /// A ball mix instead of --ball-mm: the sizes (mm), separated by commas, with
    /// --ball-mass-fractions.
    #[arg(long, value_delimiter = ',', value_name = "MM[,MM...]")]
    pub ball_sizes_mm: Option<Vec<f64>>,
    /// Mass fraction of each --ball-sizes-mm size, separated by commas (positive, summing to 1
    /// within 1e-9; not normalised).
    #[arg(long, value_delimiter = ',', value_name = "F[,F...]")]
    pub ball_mass_fractions: Option<Vec<f64>>,
    /// Liner profile [default: square].
    #[arg(long, value_enum)]
    pub liner: Option<LinerKind>,
    /// Number of lifter bars (square or trapezoid liner) [default: 8].
    #[arg(long, alias = "lifter-count", value_parser = parse_lifters, value_name = "N")]
    pub lifters: Option<usize>,
    /// Lifter height (mm) [default: 10].
    #[arg(long)]
    pub lifter_height_mm: Option<f64>,
    /// Lifter width (mm): of a square bar, or the top of a trapezoidal one [default: 10].
    #[arg(long, visible_alias = "lifter-top-width-mm")]
    pub lifter_width_mm: Option<f64>,
    /// Face angle of trapezoidal bars (degrees between a side face and the shell tangent, in
    /// (0, 90]; 90 = square): needed with --liner trapezoid.
    #[arg(long)]
    pub lifter_face_angle_deg: Option<f64>,
    /// An STL drum (ASCII or binary) in place of the analytic shell, end plates and lifters:
    /// axis +y through the origin, end plates at y = 0 and y = --length-m (the frame of the
    /// LIGGGHTS reference drums); --diameter-m and --length-m still give the ball count and the
    /// critical speed. No liner options with it.
    #[arg(long, value_name = "FILE.stl")]
    pub drum_stl: Option<PathBuf>,
    /// Metres per unit of the --drum-stl file (1 for an STL in metres, 0.001 for one in mm)
    /// [default: 1].
    #[arg(long, alias = "stl-scale", value_name = "M_PER_UNIT")]
    pub stl_scale_m_per_unit: Option<f64>,
    /// Periodic along the axis: no end plates; the mill is a slice --length-m long of an
    /// endless mill (no end-wall effects). Analytic drum only (not with --drum-stl).
    #[arg(long)]
    pub periodic: bool,
    /// Rolling friction model [default: edem].
    #[arg(long, value_enum)]
    pub rolling: Option<RollingModel>,
    /// Coefficient of restitution, ball-ball and ball-wall [default: 0.35].
    #[arg(long)]
    pub restitution: Option<f64>,
    /// Static friction coefficient [default: 0.34].
    #[arg(long)]
    pub mu_s: Option<f64>,
    /// Rolling friction coefficient [default: 0.28].
    #[arg(long)]
    pub mu_r: Option<f64>,
    /// Time step (s); default 20 % of the Rayleigh time (7.5e-6 s for 25 mm steel).
    #[arg(long)]
    pub dt_s: Option<f64>,
    /// Settling time in the still drum (s) [default: 0.6].
    #[arg(long)]
    pub settle_s: Option<f64>,
    /// Warm-up at speed (revolutions) [default: 2].
    #[arg(long, alias = "warmup-revs")]
    pub warmup_revolutions: Option<f64>,
    /// Measuring window (revolutions) [default: 3].
    #[arg(long, alias = "measure-revs")]
    pub measure_revolutions: Option<f64>,
    /// Spectrum cut-off (J) [default: 1e-4].
    #[arg(long)]
    pub cutoff_j: Option<f64>,
    /// Threads (default: all cores; results are identical for any number). For many runs at
    /// once, give each `--threads 1`.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the state at the end of the run to this file (JSON), to continue with --resume.
    #[arg(long, value_name = "FILE.json")]
    pub checkpoint: Option<PathBuf>,
    /// Continue from a state written by --checkpoint (same mill options): the settling and
    /// warm-up are done, and --measure-revolutions more are measured, on exactly the trajectory
    /// of an uninterrupted run.
    #[arg(long, value_name = "FILE.json")]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `--lifters N`: the number of bars. A liner profile there (the meaning of `--lifters` before
/// it became the `[mill]` key `lifters`) is refused with the option that takes it.
fn parse_lifters(text: &str) -> std::result::Result<usize, String> {
    text.parse::<usize>().map_err(|_| {
        if LinerKind::from_str(text, true).is_ok() {
            format!("--lifters is the number of bars; the liner profile is --liner {text}")
        } else {
            format!("'{text}' is not a number of bars (the liner profile is --liner square|smooth|trapezoid)")
        }
    })
}

/// `--ball-mm MM`: one size. A list there (a mix, before `--ball-sizes-mm`) is refused with the
/// option that takes it.
fn parse_ball_mm(text: &str) -> std::result::Result<f64, String> {
    text.parse::<f64>().map_err(|_| {
        if text.contains(',') {
            format!("--ball-mm is one size; a mix is --ball-sizes-mm {text} with --ball-mass-fractions")
        } else {
            format!("'{text}' is not a ball size in mm")
        }
    })
}

impl MillArgs {
    /// The `[mill]` table of the options given (each option is the key of its name).
    fn table(&self) -> toml::Table {
        let mut t = toml::Table::new();
        let mut put = |k: &str, v: Option<toml::Value>| {
            if let Some(v) = v {
                t.insert(k.to_string(), v);
            }
        };
        let f = |x: Option<f64>| x.map(toml::Value::Float);
        let list = |x: &Option<Vec<f64>>| {
            x.as_ref().map(|v| toml::Value::Array(v.iter().map(|&x| toml::Value::Float(x)).collect()))
        };
        let name = |v: Option<clap::builder::PossibleValue>| v.map(|p| toml::Value::String(p.get_name().to_string()));
        put("diameter_m", f(self.diameter_m));
        put("length_m", f(self.length_m));
        put("speed_fraction", f(self.speed_fraction));
        put("ball_filling", f(self.ball_filling));
        put("ball_mm", f(self.ball_mm));
        put("ball_sizes_mm", list(&self.ball_sizes_mm));
        put("ball_mass_fractions", list(&self.ball_mass_fractions));
        put("liner", name(self.liner.and_then(|l| l.to_possible_value())));
        put("lifters", self.lifters.map(|n| toml::Value::Integer(i64::try_from(n).unwrap_or(i64::MAX))));
        put("lifter_height_mm", f(self.lifter_height_mm));
        put("lifter_width_mm", f(self.lifter_width_mm));
        put("lifter_face_angle_deg", f(self.lifter_face_angle_deg));
        put("drum_stl", self.drum_stl.as_ref().map(|p| toml::Value::String(p.display().to_string())));
        put("stl_scale_m_per_unit", f(self.stl_scale_m_per_unit));
        put("periodic", self.periodic.then_some(toml::Value::Boolean(true)));
        put("rolling", name(self.rolling.and_then(|r| r.to_possible_value())));
        put("restitution", f(self.restitution));
        put("mu_s", f(self.mu_s));
        put("mu_r", f(self.mu_r));
        put("dt_s", f(self.dt_s));
        put("settle_s", f(self.settle_s));
        put("warmup_revolutions", f(self.warmup_revolutions));
        put("measure_revolutions", f(self.measure_revolutions));
        put("cutoff_j", f(self.cutoff_j));
        t
    }

    /// The `[mill]` of the options, checked as a configuration's (the errors name the option).
    pub fn mill(&self) -> Result<MillToml> {
        MillToml::from_table(Path::new("dem mill"), "mill", self.table()).map_err(|e| match e {
            comminute_io::IoError::Key { key, value, message, .. } => {
                let key = key.strip_prefix("mill.").unwrap_or(&key).to_string();
                let flag = format!("--{}", key.split('[').next().unwrap_or(&key).replace('_', "-"));
                let value = value.map(|v| format!(" = {v}")).unwrap_or_default();
                anyhow!("{key} ({flag}){value}: {message}")
            }
            other => other.into(),
        })
    }
}

pub fn run(global: &Global, cmd: &DemCommand) -> Result<String> {
    match cmd {
        DemCommand::Mill(a) => mill(global, a),
        DemCommand::Run(a) => run_config(global, a),
    }
}

/// The threads of a mill: `--threads`, or all cores.
fn mill_threads(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn mill(global: &Global, a: &MillArgs) -> Result<String> {
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let m = a.mill()?;
    let (spec, mill_json) = mill_spec(&m, mill_threads(a.threads), a.output.allow_large)?;
    let files = CheckpointFiles { resume: a.resume.as_deref(), checkpoint: a.checkpoint.as_deref() };
    execute_mill(global, &spec, &a.output, &mill_json, files, &[m.drum_stl.as_deref()])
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
    let sum = mill_summary(&r, mill_json);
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
            // The STL drum's path was resolved against the config file's folder by the parser.
            let (spec, mill_json) = mill_spec(&m, mill_threads(a.threads), a.output.allow_large)?;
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
            let mut spec = m.spec();
            spec.threads = mill_threads(a.threads);
            spec.allow_large = a.output.allow_large;
            if let Some(p) = &m.drum_stl {
                // Resolved against the config file's folder by the parser.
                spec.drum_mesh = Some(comminute_sim::dem_run::read_drum_stl(p, m.stl_scale_m_per_unit)?);
            }
            let ore_spec = comminute_io::ore_config::ore_mill_spec(&a.config, &ore, spec, global.library()?)?;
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
                scene.breakage = Some(b.resolve(&a.config, &scene, global.library()?)?);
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
            let sum = comminute_sim::dem_run::scene_summary(&r, &scene);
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
