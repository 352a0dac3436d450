//! `comminute abrasion simulate`: a DEM of the JKMRC tumbling test, the stressing events per rock
//! `N_T` and the surface-breakage fraction per event `kappa` (MODELS.md M-40a), over the
//! library `comminute_dem::abrasion`.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use comminute_dem::abrasion::{AbrasionResult, AbrasionTestSpec, kappa_from_ta, run_abrasion_test};
use comminute_dem::contact::RollingModel;
use comminute_dem::mill::Liner;
use serde_json::json;

use crate::Global;
use crate::common::{find_material, json, num, progress_bar, progress_update, table};

/// `abrasion` subcommands.
#[derive(Subcommand, Debug)]
pub enum AbrasionCommand {
    /// Simulate the JK tumbling test of a material: N_T per rock at cut-offs of 0.1, 1 and 10 mJ
    /// and kappa = -ln(1 - t_a / 10) / N_T (M-40a).
    Simulate(AbrasionArgs),
}

/// Options of `abrasion simulate`.
#[derive(Args, Debug)]
pub struct AbrasionArgs {
    /// The material (built-in or from `--materials`): its density, and its JK t_a when known.
    #[arg(long)]
    pub material: String,
    /// The JK tumbling test's t_a (t10 / 10, %), when the material has none or to override it.
    #[arg(long)]
    pub ta: Option<f64>,
    /// Simulated measuring window (s), scaled to the test's 10 minutes.
    #[arg(long, default_value_t = 60.0)]
    pub window_s: f64,
    /// Number of lifter bars (0: a smooth drum).
    #[arg(long, default_value_t = 4)]
    pub lifters: usize,
    /// Lifter height and width (mm, square bars).
    #[arg(long, default_value_t = 6.0)]
    pub lifter_mm: f64,
    /// Speed, fraction of the drum's critical speed 42.3 / sqrt(D) rpm.
    #[arg(long, default_value_t = 0.70)]
    pub speed_frac: f64,
    /// Rock Young's modulus (GPa; assumed, the paper gives none).
    #[arg(long, default_value_t = 50.0)]
    pub young_gpa: f64,
    /// Coefficient of restitution rock-rock and rock-wall (assumed).
    #[arg(long, default_value_t = 0.5)]
    pub restitution: f64,
    /// Static friction coefficient (assumed).
    #[arg(long, default_value_t = 0.5)]
    pub mu_s: f64,
    /// Rolling friction coefficient (assumed; EDEM's model).
    #[arg(long, default_value_t = 0.1)]
    pub mu_r: f64,
    /// Threads of the DEM (results are the same for any number).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(global: &Global, cmd: &AbrasionCommand) -> Result<String> {
    match cmd {
        AbrasionCommand::Simulate(a) => simulate(global, a),
    }
}

/// The test of `a` for a material of density `density_kg_m3`.
pub fn spec_of(a: &AbrasionArgs, density_kg_m3: f64) -> Result<AbrasionTestSpec> {
    let mut s = AbrasionTestSpec::standard(density_kg_m3);
    if !(a.young_gpa.is_finite() && a.young_gpa > 0.0) {
        bail!("--young-gpa must be positive, got {}", a.young_gpa);
    }
    if !(a.lifter_mm.is_finite() && a.lifter_mm > 0.0 && a.lifter_mm < 50.0) {
        bail!("--lifter-mm must lie in (0, 50) mm, got {}", a.lifter_mm);
    }
    if a.lifters > 64 {
        bail!("--lifters: at most 64 bars, got {}", a.lifters);
    }
    s.rock.young_pa = a.young_gpa * 1e9;
    s.restitution = a.restitution;
    s.mu_s = a.mu_s;
    s.mu_r = a.mu_r;
    s.rolling = RollingModel::Edem;
    s.speed_fraction = a.speed_frac;
    s.window_s = a.window_s;
    s.threads = a.threads.max(1);
    s.liner = if a.lifters == 0 {
        Liner::Smooth
    } else {
        Liner::SquareLifters { count: a.lifters, height_m: a.lifter_mm * 1e-3, width_m: a.lifter_mm * 1e-3 }
    };
    Ok(s)
}

fn simulate(global: &Global, a: &AbrasionArgs) -> Result<String> {
    let m = find_material(global, &a.material)?;
    let ta = a.ta.or(m.jk_ta);
    if let Some(t) = ta {
        kappa_from_ta(t, 1.0).context("--ta")?;
    }
    let spec = spec_of(a, m.density_kg_m3)?;
    let bar = progress_bar("tumbling test ", a.quiet);
    let r = run_abrasion_test(&spec, &mut |f| progress_update(&bar, f))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    report(global, &m.name, ta, &r)
}

fn report(global: &Global, material: &str, ta: Option<f64>, r: &AbrasionResult) -> Result<String> {
    let kappa = |n: f64| ta.map(|t| kappa_from_ta(t, n)).transpose();
    let kappa_rev = kappa(r.test_revolutions)?;
    let s = &r.spec;
    let liner = match s.liner {
        Liner::Smooth => "smooth".to_string(),
        Liner::SquareLifters { count, height_m, width_m } => {
            format!("{count} bars {} x {} mm", height_m * 1e3, width_m * 1e3)
        }
        Liner::Lifters { count, height_m, .. } => format!("{count} bars {} mm", height_m * 1e3),
    };
    if global.json {
        let mut rows = Vec::new();
        for e in &r.events {
            rows.push(json!({
                "cutoff_j": e.cutoff_j,
                "n_t": e.n_t,
                "n_t_std_error": e.n_t_std_error,
                "n_t_rock_min": e.n_t_rock_range.0,
                "n_t_rock_max": e.n_t_rock_range.1,
                "wall_share": e.wall_share,
                "median_energy_j": e.median_energy_j,
                "kappa": kappa(e.n_t)?,
            }));
        }
        return json(&json!({
            "material": material,
            "jk_ta": ta,
            "drum_diameter_m": s.drum_diameter_m,
            "drum_length_m": s.drum_length_m,
            "liner": liner,
            "rpm": r.rpm,
            "test_s": s.test_duration_s,
            "test_revolutions": r.test_revolutions,
            "window_s": s.window_s,
            "n_rocks": r.n_rocks,
            "rock_diameter_m": r.rock_diameter_m,
            "rock_mass_kg": r.rock_mass_kg,
            "charge_kg": r.n_rocks as f64 * r.rock_mass_kg,
            "rock_young_pa": s.rock.young_pa,
            "rock_poisson": s.rock.poisson,
            "restitution": s.restitution,
            "mu_s": s.mu_s,
            "mu_r": s.mu_r,
            "rolling": "edem",
            "dt_s": r.dt_s,
            "power_w": r.power_w,
            "toe_shoulder_deg": r.mill.toe_shoulder_deg,
            "stressing_events": rows,
            "kappa_from_revolutions": kappa_rev,
        }));
    }
    let mut out = format!(
        "JK tumbling test of {material}: {} rocks of {:.1} mm ({:.0} g, {:.2} kg), {:.0} x {:.0} mm drum, {liner}, {:.1} rpm\n\
         {} s simulated of the {:.0} s test ({:.0} revolutions); rocks E = {} GPa, e = {}, mu_s = {}, mu_r = {}; power {:.1} W\n",
        r.n_rocks,
        r.rock_diameter_m * 1e3,
        r.rock_mass_kg * 1e3,
        r.n_rocks as f64 * r.rock_mass_kg,
        s.drum_diameter_m * 1e3,
        s.drum_length_m * 1e3,
        r.rpm,
        s.window_s,
        s.test_duration_s,
        r.test_revolutions,
        s.rock.young_pa * 1e-9,
        s.restitution,
        s.mu_s,
        s.mu_r,
        r.power_w,
    );
    let mut rows = Vec::new();
    for e in &r.events {
        rows.push(vec![
            num(e.cutoff_j * 1e3),
            format!("{:.0}", e.n_t),
            format!("{:.0}", e.n_t_std_error),
            format!("{:.0}-{:.0}", e.n_t_rock_range.0, e.n_t_rock_range.1),
            format!("{:.0}", 100.0 * e.wall_share),
            num(e.median_energy_j * 1e3),
            kappa(e.n_t)?.map_or("-".into(), num),
        ]);
    }
    out += &table(&["cutoff_mJ", "N_T", "N_T_se", "per_rock", "wall_%", "median_mJ", "kappa"].map(String::from), &rows);
    match (ta, kappa_rev) {
        (Some(t), Some(k)) => {
            out += &format!(
                "kappa = -ln(1 - t_a/10) / N_T with t_a = {t}; with N_T = the drum's {:.0} revolutions: {k:.3e}\n",
                r.test_revolutions
            )
        }
        _ => out += "no JK t_a for this material: give --ta to get kappa\n",
    }
    Ok(out)
}
