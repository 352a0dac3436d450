//! `comminute validate ct13 --out DIR`: the studies of de Carvalho & Tavares (2013) run with our
//! DEM and mechanistic model, and a report that puts ours beside the paper, figure by figure,
//! with a verdict column (`index.html`, `verdicts.csv`, `validation.json`, one CSV of the rates of
//! every run).
//!
//! The mills: the lab mill (0.30 x 0.30 m, closed, 8 square bars 10 x 10 mm) as `simulate` runs
//! it; larger mills as periodic slices (no end plates; 0.15 m long, 0.11 m at 0.9 m, 0.075 m at
//! 1.8 m) with the bars scaled with the diameter (20 mm at 0.6 m), as a `sweep` scales them. The
//! DEM runs are cached (`OUT/dem-cache`, or `--cache`) by their mill, so a rerun runs no DEM.
//! The windows are `simulate`'s (2 revolutions of warm-up, 3 measured) except for the 0.9 and
//! 1.8 m mills and balls below 20 mm (1 and 2), which hold thousands of balls.
//! `--quick` runs a subset with short windows and thin slices (Figs. 3, 7, 8-9 at three speeds
//! and 16 in the lab mill): a check that the chain works, not the validation.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use comminute_io::simulate_config::{DEFAULT_SIMULATE_TOML, LinerKind, MillToml, parse_simulate_config};
use comminute_pbm::scaleup::{HfFilling, ScaleUp, ScaleUpModel};
use comminute_report::{
    Block, Chart, HtmlTable, Report, Section, Series, fmt_num, fmt_sig, render_html, render_png, render_svg,
};
use rayon::prelude::*;
use serde_json::json;

use crate::Global;
use crate::common::{json, progress_bar, progress_update, table, write_file};
use comminute_sim::mechanistic::{
    Mechanistic, austin_s1, k_at_1mm, material, max_rate_position, mechanistic_of_dem, size_of_max_rate,
};
use comminute_sim::record::{DemRecord, dem_median_energy_j};
use comminute_sim::sweep::{conditions, dem_cost};

/// `validate` subcommands.
#[derive(Subcommand, Debug)]
pub enum ValidateCommand {
    /// The studies of de Carvalho & Tavares (2013), figure by figure, against the paper.
    Ct13(Ct13Args),
}

/// Options of `validate ct13`.
#[derive(Args, Debug)]
pub struct Ct13Args {
    /// Output folder.
    #[arg(long, default_value = "validate-ct13")]
    pub out: PathBuf,
    /// A subset with short DEM windows and thin slices (a few minutes): a check of the chain.
    #[arg(long)]
    pub quick: bool,
    /// Folder of cached DEM runs (default `OUT/dem-cache`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The options of a run under `mpirun` (the DEM mills are spread over the ranks; the model
    /// runs and the figures follow on rank 0).
    #[cfg(feature = "mpi")]
    #[command(flatten)]
    pub mpi: crate::commands::mpi_args::MpiArgs,
}

pub fn run(global: &Global, cmd: &ValidateCommand) -> Result<String> {
    match cmd {
        ValidateCommand::Ct13(a) => ct13(global, a),
    }
}

/// The six materials of the paper's Table 2.
const MATERIALS: [&str; 6] = ["copper_ore", "granulite", "limestone_1", "limestone_2", "iron_ore_1", "iron_ore_2"];

/// One run of the mechanistic model: a mill and a material.
#[derive(Debug, Clone, PartialEq)]
struct Case {
    mill: MillToml,
    material: String,
}

/// What the mechanistic model gave for a case (`None`: the mill had no collision above the
/// cut-off, a result of zero rates).
struct Outcome {
    mech: Option<Mechanistic>,
    holdup_kg: f64,
    power_w: f64,
}

/// The mills of the studies.
struct Mills {
    base: MillToml,
    quick: bool,
}

impl Mills {
    fn lab(&self, liner: LinerKind, ball_mm: f64) -> MillToml {
        let mut m = MillToml { liner, ball_mm, ..self.base.clone() };
        // Small balls: thousands of them at a shorter time step; a shorter window.
        if self.quick || ball_mm < 20.0 {
            m.warmup_revolutions = 1.0;
            m.measure_revolutions = 2.0;
        }
        m
    }

    /// A periodic slice of a mill of diameter `d_m`, the bars scaled with the diameter.
    fn slice(&self, d_m: f64, speed: f64, filling: f64, liner: LinerKind) -> MillToml {
        let scale = d_m / self.base.diameter_m;
        let length_m = if self.quick || d_m >= 1.5 {
            0.075
        } else if d_m >= 0.85 {
            // Four layers of the insertion lattice (1.05 ball diameters each): 0.10 m holds three,
            // too few sites for J = 0.5.
            0.11
        } else {
            0.15
        };
        let mut m = MillToml {
            diameter_m: d_m,
            length_m,
            periodic: true,
            speed_fraction: speed,
            ball_filling: filling,
            liner,
            lifter_height_mm: self.base.lifter_height_mm * scale,
            lifter_width_mm: self.base.lifter_width_mm * scale,
            ..self.base.clone()
        };
        // The 0.9 and 1.8 m mills (thousands of balls, slow revolutions): a shorter window.
        if self.quick || d_m >= 0.85 {
            m.warmup_revolutions = 1.0;
            m.measure_revolutions = 2.0;
        }
        m
    }
}

/// The paper's reference conditions and the runs of each study.
struct Plan {
    fig3: [MillToml; 3], // smooth, square, low bars (0.6 m, 68 %)
    fig7: MillToml,
    fig7_materials: Vec<&'static str>,
    speeds: Vec<(f64, MillToml)>,
    speed_materials: Vec<&'static str>,
    fillings: Vec<(f64, MillToml)>,
    filling_materials: Vec<&'static str>,
    diameters: Vec<(f64, MillToml)>,
    diameter_materials: Vec<&'static str>,
    balls: Vec<(f64, MillToml)>,
    ball_materials: Vec<&'static str>,
    liners: Vec<(String, MillToml)>,
    liner_materials: Vec<&'static str>,
}

fn plan(base: &MillToml, quick: bool) -> Plan {
    let mills = Mills { base: base.clone(), quick };
    let sq = LinerKind::Square;
    let sm = LinerKind::Smooth;
    // "Nearly smooth" (the paper's words for its Fig. 2 liner): 8 bars 5 mm high, 20 mm wide.
    let low = MillToml { lifter_height_mm: 5.0, ..mills.slice(0.6, 0.68, 0.30, sq) };
    let fig3 = [mills.slice(0.6, 0.68, 0.30, sm), mills.slice(0.6, 0.68, 0.30, sq), low];
    let lab = mills.lab(sq, base.ball_mm);
    let speed_list: &[f64] = if quick { &[0.50, 0.68, 0.80] } else { &[0.40, 0.50, 0.60, 0.68, 0.80, 0.90] };
    let speeds = speed_list.iter().map(|&s| (s, mills.slice(0.6, s, 0.30, sq))).collect();
    let (fillings, diameters, balls) = if quick {
        (Vec::new(), Vec::new(), Vec::new())
    } else {
        (
            [0.10, 0.20, 0.30, 0.40, 0.50].iter().map(|&j| (j, mills.slice(0.9, 0.68, j, sq))).collect(),
            [0.3, 0.6, 0.9, 1.8].iter().map(|&d| (d, mills.slice(d, 0.68, 0.30, sq))).collect(),
            [15.0, 25.0, 40.0, 60.0].iter().map(|&b| (b, mills.lab(sq, b))).collect(),
        )
    };
    // Square bars against the smooth shell and against low bars (half the bar height of the
    // 0.6 m mill's "nearly smooth" 5 mm, scaled: 2.5 mm in the lab mill), in groups of three.
    let lab_low = MillToml { lifter_height_mm: 2.5, ..lab.clone() };
    let mut liners = vec![
        ("square, 0.3 m".to_string(), lab.clone()),
        ("smooth, 0.3 m".to_string(), mills.lab(sm, base.ball_mm)),
        ("low bars, 0.3 m".to_string(), lab_low),
    ];
    if !quick {
        liners.push(("square, 0.6 m".into(), fig3[1].clone()));
        liners.push(("smooth, 0.6 m".into(), fig3[0].clone()));
        liners.push(("low bars, 0.6 m".into(), fig3[2].clone()));
    }
    Plan {
        fig3,
        fig7: lab,
        fig7_materials: MATERIALS.to_vec(),
        speeds,
        speed_materials: if quick { vec!["copper_ore"] } else { vec!["copper_ore", "limestone_2"] },
        fillings,
        filling_materials: vec!["copper_ore", "granulite"],
        diameters,
        diameter_materials: vec!["copper_ore", "limestone_2"],
        balls,
        ball_materials: vec!["copper_ore", "limestone_2"],
        liners,
        liner_materials: if quick { vec!["copper_ore"] } else { vec!["copper_ore", "granulite"] },
    }
}

impl Plan {
    fn cases(&self) -> Vec<Case> {
        let mut out: Vec<Case> = Vec::new();
        let mut add = |mill: &MillToml, mats: &[&str]| {
            for m in mats {
                let c = Case { mill: mill.clone(), material: m.to_string() };
                if !out.contains(&c) {
                    out.push(c);
                }
            }
        };
        add(&self.fig7, &self.fig7_materials);
        for (_, m) in &self.speeds {
            add(m, &self.speed_materials);
        }
        for (_, m) in &self.fillings {
            add(m, &self.filling_materials);
        }
        for (_, m) in &self.diameters {
            add(m, &self.diameter_materials);
        }
        for (_, m) in &self.balls {
            add(m, &self.ball_materials);
        }
        for (_, m) in &self.liners {
            add(m, &self.liner_materials);
        }
        out
    }

    fn mills(&self) -> Vec<MillToml> {
        let mut all: Vec<MillToml> = self.fig3.to_vec();
        for c in self.cases() {
            if !all.contains(&c.mill) {
                all.push(c.mill);
            }
        }
        all
    }
}

/// Mass of the balls of a DEM run (kg).
fn ball_mass_kg(dem: &DemRecord) -> f64 {
    let spec = dem.mill.spec();
    dem.n_balls as f64 * spec.ball.density_kg_m3 * std::f64::consts::PI / 6.0 * spec.ball_diameter_m.powi(3)
}

/// S1 for the ratios: the Austin fit's S1 when the fit is not at a bound, else the rate at 1 mm.
fn s1_of(mech: &Mechanistic) -> Option<f64> {
    austin_s1(&mech.austin).ok().or_else(|| k_at_1mm(&mech.rates))
}

/// Whether the size of the largest rate never moves finer along a study and ends coarser than
/// it began.
fn moves_coarser(at: &[f64]) -> bool {
    at.windows(2).all(|w| w[1] >= w[0]) && at.last() > at.first()
}

/// Sizes (m) as a list in mm.
fn sizes_mm(at: &[f64]) -> String {
    at.iter().map(|d| fmt_sig(d * 1e3, 3)).collect::<Vec<_>>().join(", ") + " mm"
}

/// The table rows, chart series and JSON of a scale study.
type ScaleRows = (Vec<Vec<String>>, Vec<Series>, Vec<serde_json::Value>);

/// One line of the verdict table.
struct Verdict {
    figure: &'static str,
    quantity: String,
    ours: String,
    paper: String,
    verdict: String,
}

fn verdict(
    figure: &'static str,
    quantity: impl Into<String>,
    ours: String,
    paper: impl Into<String>,
    v: String,
) -> Verdict {
    Verdict { figure, quantity: quantity.into(), ours, paper: paper.into(), verdict: v }
}

fn yes_no(ok: bool, yes: &str, no: &str) -> String {
    if ok { yes.to_string() } else { no.to_string() }
}

struct Results<'a> {
    dems: &'a [(MillToml, DemRecord, bool)],
    cases: &'a [Case],
    outcomes: &'a [Outcome],
}

impl Results<'_> {
    fn dem(&self, m: &MillToml) -> &DemRecord {
        &self.dems.iter().find(|d| &d.0 == m).expect("every mill ran").1
    }

    fn outcome(&self, m: &MillToml, material: &str) -> &Outcome {
        let k = self.cases.iter().position(|c| &c.mill == m && c.material == material).expect("every case ran");
        &self.outcomes[k]
    }

    fn s1(&self, m: &MillToml, material: &str) -> Option<f64> {
        self.outcome(m, material).mech.as_ref().map_or(Some(0.0), s1_of)
    }

    fn rates(&self, m: &MillToml, material: &str) -> Vec<(f64, f64)> {
        self.outcome(m, material).mech.as_ref().map_or(Vec::new(), |mech| {
            mech.rates.iter().filter(|r| r.rate_per_s > 0.0).map(|r| (r.size_m * 1e3, r.rate_per_s * 60.0)).collect()
        })
    }
}

fn rate_chart(title: &str, series: Vec<Series>) -> Chart {
    let mut c = Chart::new(title, "particle size [mm]", "k_i [1/min]").log_x().log_y();
    for s in series {
        c = c.with_series(s);
    }
    c
}

/// Writes a chart as SVG and PNG under `out`, returning the figure block.
fn figure(out: &Path, name: &str, chart: &Chart, caption: String) -> Result<Block> {
    let svg = render_svg(chart, 900, 560)?;
    write_file(&out.join(format!("{name}.svg")), &svg)?;
    comminute_io::atomic::write_atomic(&out.join(format!("{name}.png")), &render_png(chart, 900, 560)?)?;
    Ok(Block::Figure { svg, caption, png_file: Some(format!("{name}.png")) })
}

fn ct13(global: &Global, a: &Ct13Args) -> Result<String> {
    let t0 = Instant::now();
    let cfg = parse_simulate_config(Path::new("<default>"), DEFAULT_SIMULATE_TOML)?;
    let plan = plan(&cfg.mill, a.quick);
    let cases = plan.cases();
    for c in &cases {
        material(global.library()?, &cfg, &c.material)?;
    }
    let mut mills = plan.mills();
    mills.sort_by(|x, y| dem_cost(y).total_cmp(&dem_cost(x)));
    let cache = a.cache.clone().unwrap_or_else(|| a.out.join("dem-cache"));
    let stage = || {
        let keep = crate::common::cache_entry(&a.out, &cache);
        crate::common::begin_output(global, &a.out, &[], &[keep.as_deref().unwrap_or("")])
    };
    let quiet = a.quiet || global.json;
    crate::commands::sweep::refuse_without_mpi()?;
    // Under mpirun the DEM mills are spread over the ranks (into the shared cache), and rank 0
    // goes on alone; the other ranks are done.
    #[cfg(feature = "mpi")]
    let over_ranks = if crate::commands::sweep::launched() {
        let name = format!(
            "validate ct13{} (then {} model runs on rank 0)",
            if a.quick { " --quick" } else { "" },
            cases.len()
        );
        match crate::commands::mpi_farm::dem_runs(&a.mpi, &mills, &cache, (!quiet).then_some(name.as_str()), stage)? {
            Some(done) => Some(done),
            None => return Ok(String::new()),
        }
    } else {
        a.mpi.check_alone()?;
        None
    };
    #[cfg(not(feature = "mpi"))]
    let over_ranks: Option<(comminute_io::outdir::OutputDir, Vec<(DemRecord, bool)>)> = None;
    let (od, dems): (_, Vec<(MillToml, DemRecord, bool)>) = match over_ranks {
        Some((od, done)) => (od, mills.iter().cloned().zip(done).map(|(m, (rec, cached))| (m, rec, cached)).collect()),
        None => {
            let od = stage()?;
            std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;
            if !quiet {
                eprintln!(
                    "validate ct13{}: {} DEM mills, {} model runs, {} threads",
                    if a.quick { " --quick" } else { "" },
                    mills.len(),
                    cases.len(),
                    rayon::current_num_threads()
                );
            }
            let total_cost: f64 = mills.iter().map(dem_cost).sum();
            let bar = progress_bar("DEM ", quiet);
            let done = Mutex::new(0.0f64);
            let dems = mills
                .par_iter()
                .map(|m| {
                    let (rec, cached) = comminute_sim::sweep::cached_dem(m, &cache, false, &mut |_| {})?;
                    let mut d = done.lock().expect("progress lock");
                    *d += dem_cost(m);
                    progress_update(&bar, *d / total_cost);
                    Ok((m.clone(), rec, cached))
                })
                .collect::<Result<_>>()?;
            if let Some(b) = &bar {
                b.finish_and_clear();
            }
            (od, dems)
        }
    };
    let dem_wall_s = t0.elapsed().as_secs_f64();
    let outcomes: Vec<Outcome> = cases
        .par_iter()
        .map(|c| -> Result<Outcome> {
            let dem = &dems.iter().find(|d| d.0 == c.mill).expect("every mill ran").1;
            let (mech, holdup_kg, _) = mechanistic_of_dem(global.library()?, &cfg, &c.mill, &c.material, dem)
                .with_context(|| format!("{} in {:?}", c.material, c.mill))?;
            Ok(Outcome { mech, holdup_kg, power_w: dem.power_w })
        })
        .collect::<Result<_>>()?;
    let res = Results { dems: &dems, cases: &cases, outcomes: &outcomes };
    let out = od.path();
    let mut verdicts: Vec<Verdict> = Vec::new();
    let mut sections: Vec<Section> = Vec::new();
    let mut figures_json = serde_json::Map::new();

    // ---- Fig. 3: spectra of the 0.6 m mill, smooth and square.
    {
        let paper = [("smooth", 0.62e-3, 479.957), ("square", 1.10e-3, 340.249), ("low bars", 0.62e-3, 479.957)];
        let mut readings = Vec::new();
        let mut rows = Vec::new();
        let mut chart = Chart::new(
            "Fig. 3: normal collision energy spectra, 0.6 m mill",
            "collision energy [mJ]",
            "cumulative fraction",
        )
        .log_x();
        let mut js = Vec::new();
        let mut medians = [0.0; 3];
        let mut freqs = [0.0; 3];
        for (k, m) in plan.fig3.iter().enumerate() {
            let d = res.dem(m);
            let mut all: Vec<f64> = d.energies_ball_ball_j.iter().chain(&d.energies_ball_wall_j).copied().collect();
            all.sort_by(f64::total_cmp);
            let n = all.len().max(1) as f64;
            let pts: Vec<(f64, f64)> = all
                .iter()
                .enumerate()
                .step_by((all.len() / 200).max(1))
                .map(|(i, e)| (e * 1e3, (i + 1) as f64 / n))
                .collect();
            chart = chart.with_series(Series::line(format!("ours, {}", paper[k].0), pts));
            let median = dem_median_energy_j(d).unwrap_or(0.0);
            let freq = d.frequency_ball_ball_per_s + d.frequency_ball_wall_per_s;
            let mb = ball_mass_kg(d);
            let mean = if all.is_empty() { 0.0 } else { all.iter().sum::<f64>() / n };
            medians[k] = median;
            freqs[k] = freq;
            rows.push(vec![
                paper[k].0.to_string(),
                fmt_sig(median * 1e3, 3),
                fmt_sig(paper[k].1 * 1e3, 3),
                fmt_num(freq),
                fmt_num(freq / mb),
                fmt_num(paper[k].2),
                fmt_sig(mean * freq / mb, 3),
                fmt_sig(d.power_w / mb, 3),
            ]);
            for c in &d.chatter {
                readings.push(vec![
                    paper[k].0.to_string(),
                    fmt_sig(c.merge_ms, 2),
                    fmt_sig(c.median_energy_j * 1e3, 3),
                    fmt_num(c.frequency_per_s / mb),
                    fmt_sig(c.mean_energy_j * c.frequency_per_s / mb, 3),
                ]);
            }
            js.push(json!({
                "chatter_readings": d.chatter,
                "liner": paper[k].0, "mill": m, "median_energy_j": median, "paper_median_energy_j": paper[k].1,
                "frequency_per_s": freq, "frequency_per_s_per_kg_balls": freq / mb, "paper_frequency_per_s": paper[k].2,
                "ball_mass_kg": mb, "mean_energy_j": mean, "power_w": d.power_w,
                "normal_collision_power_share": mean * freq / d.power_w.max(1e-300),
            }));
        }
        for (k, (name, med, _)) in paper.iter().enumerate().take(2) {
            let r = medians[k] / med;
            verdicts.push(verdict(
                "3",
                format!("median collision energy, {name} liner (mJ)"),
                fmt_sig(medians[k] * 1e3, 3),
                fmt_sig(med * 1e3, 3),
                yes_no(
                    (r - 1.0).abs() <= 0.25,
                    "matches (within 25 %)",
                    &format!("differs: {} x the paper", fmt_sig(r, 2)),
                ),
            ));
        }
        verdicts.push(verdict(
            "3",
            "frequency ordering: smooth above square",
            format!("{} vs {} /s", fmt_num(freqs[0]), fmt_num(freqs[1])),
            "480 vs 340 /s",
            yes_no(freqs[0] > freqs[1], "matches", "differs: the smooth liner has fewer collisions"),
        ));
        verdicts.push(verdict(
            "3",
            "median ordering: square above smooth",
            format!("{} vs {} mJ", fmt_sig(medians[1] * 1e3, 3), fmt_sig(medians[0] * 1e3, 3)),
            "1.10 vs 0.62 mJ",
            yes_no(medians[1] > medians[0], "matches", "differs"),
        ));
        let block = figure(out, "fig03-spectra", &chart, "Ours: the cumulative distributions of the normal damping loss of the events above 0.1 mJ (M-39). The paper's medians are 0.62 mJ (smooth) and 1.10 mJ (square).".into())?;
        sections.push(Section {
            heading: "Fig. 3: collision energy spectra of the 0.6 m mill".into(),
            paragraphs: vec![format!(
                "0.6 m mill at 68 % of critical, J = 0.30, 25 mm balls, a periodic slice {} m long; smooth shell, 8 square bars {} mm, and 8 low bars 5 mm high (the paper calls its liner nearly smooth). The paper does not say whether its frequencies are per mill or per kilogram of balls: both of ours are given. The last two columns are the normal collision loss and the shaft power per kilogram of balls (the paper calibrated its DEM so that the two agree).",
                plan.fig3[1].length_m,
                fmt_sig(plan.fig3[1].lifter_height_mm, 3)
            )],
            blocks: vec![
                Block::Table(HtmlTable {
                    caption: "Readings of one collision: the events of one pair that touch again within the window merged into one (energies summed; not what the model uses unless [mill] merge_chatter_ms says so), against the paper's 0.62 mJ / 480 (nearly smooth) and 1.10 mJ / 340 (square)".into(),
                    header: ["liner", "merge window [ms]", "median [mJ]", "events per kg balls [1/(s kg)]", "normal loss [W/kg]"].map(String::from).to_vec(),
                    rows: readings,
                }),
                Block::Table(HtmlTable {
                    caption: "Medians and frequencies".into(),
                    header: ["liner", "median [mJ]", "paper [mJ]", "events [1/s]", "per kg balls [1/(s kg)]", "paper [1/s]", "normal loss [W/kg]", "shaft power [W/kg]"].map(String::from).to_vec(),
                    rows,
                }),
                block,
            ],
        });
        figures_json.insert("fig3".into(), json!(js));
    }

    // ---- Fig. 7: k_i against size, six materials, lab mill.
    {
        let mut series = Vec::new();
        let mut rows = Vec::new();
        let mut js = Vec::new();
        for m in &plan.fig7_materials {
            let pts = res.rates(&plan.fig7, m);
            series.push(Series::line_markers(m.to_string(), pts.clone()));
            let o = res.outcome(&plan.fig7, m);
            let (pos, at) =
                o.mech.as_ref().map_or((None, None), |x| (max_rate_position(&x.rates), size_of_max_rate(&x.rates)));
            let at_mm = at.map(|d| d * 1e3);
            let ok = pos == Some("interior") && at_mm.is_some_and(|d| (1.0..=4.0).contains(&d));
            let kmax = pts.iter().map(|p| p.1).fold(0.0, f64::max);
            rows.push(vec![
                m.to_string(),
                at_mm.map_or("-".into(), |d| fmt_sig(d, 3)),
                pos.unwrap_or("-").to_string(),
                fmt_sig(kmax, 3),
                o.mech.as_ref().and_then(|x| austin_s1(&x.austin).ok()).map_or("-".into(), |s| fmt_sig(s, 3)),
                o.mech.as_ref().and_then(|x| k_at_1mm(&x.rates)).map_or("-".into(), |s| fmt_sig(s, 3)),
            ]);
            verdicts.push(verdict(
                "7",
                format!("{m}: maximum of k_i (mm)"),
                format!("{} ({})", at_mm.map_or("-".into(), |d| fmt_sig(d, 3)), pos.unwrap_or("-")),
                "interior, 1-4 mm",
                if ok {
                    "matches".into()
                } else if pos == Some("interior") {
                    "close: an interior maximum, outside 1-4 mm".into()
                } else {
                    "differs: no maximum in the size range".into()
                },
            ));
            js.push(json!({"material": m, "size_of_max_mm": at_mm, "max_position": pos, "k_per_min": pts}));
        }
        let block = figure(out, "fig07-rates", &rate_chart("Fig. 7: k_i against size, lab mill", series), "Ours, six materials, 0.3 m mill at 68 % of critical, J = 0.30, 25 mm balls. The paper: a maximum at about 1-4 mm for all six.".into())?;
        sections.push(Section {
            heading: "Fig. 7: breakage rates against size (0.3 m mill)".into(),
            paragraphs: vec!["The paper's Fig. 7 shows k_i rising to a maximum at about 1-4 mm and falling beyond for all six materials.".into()],
            blocks: vec![
                Block::Table(HtmlTable {
                    caption: "Where the rates peak".into(),
                    header: ["material", "largest k at [mm]", "position", "largest k [1/min]", "Austin S1 [1/min]", "k at 1 mm [1/min]"].map(String::from).to_vec(),
                    rows,
                }),
                block,
            ],
        });
        figures_json.insert("fig7".into(), json!(js));
    }

    // ---- Figs. 8-9: mill speed in the 0.6 m mill.
    let scale_rows = |label: &str,
                      refm: &MillToml,
                      list: &[(f64, MillToml)],
                      mats: &[&str],
                      x_of: &dyn Fn(f64) -> f64|
     -> Result<ScaleRows> {
        let mut rows = Vec::new();
        let mut series = Vec::new();
        let mut js = Vec::new();
        let rc = conditions(refm)?;
        let mut austin_line = Vec::new();
        let mut hf_line = Vec::new();
        for (x, m) in list {
            let tc = conditions(m)?;
            austin_line.push((x_of(*x), ScaleUp::new(rc, tc, ScaleUpModel::Austin)?.ratio()));
            hf_line.push((
                x_of(*x),
                ScaleUp::new(rc, tc, ScaleUpModel::HerbstFuerstenau(HfFilling::InterstitialHoldup))?.ratio(),
            ));
        }
        for mat in mats {
            let s_ref = res.s1(refm, mat);
            let mut pts = Vec::new();
            for (k, (x, m)) in list.iter().enumerate() {
                let s = res.s1(m, mat);
                let ratio = s.zip(s_ref).filter(|(_, r)| *r > 0.0).map(|(a, b)| a / b);
                let o = res.outcome(m, mat);
                let d = res.dem(m);
                if let Some(r) = ratio {
                    pts.push((x_of(*x), r));
                }
                rows.push(vec![
                    mat.to_string(),
                    fmt_sig(x_of(*x), 3),
                    s.map_or("-".into(), |v| fmt_sig(v, 3)),
                    ratio.map_or("-".into(), |v| fmt_sig(v, 3)),
                    fmt_sig(austin_line[k].1, 3),
                    fmt_sig(hf_line[k].1, 3),
                    fmt_sig(o.power_w / o.holdup_kg, 3),
                    dem_median_energy_j(d).map_or("-".into(), |e| fmt_sig(e * 1e3, 3)),
                    fmt_num((d.frequency_ball_ball_per_s + d.frequency_ball_wall_per_s) / ball_mass_kg(d)),
                    o.mech
                        .as_ref()
                        .and_then(|x| size_of_max_rate(&x.rates))
                        .map_or("-".into(), |v| fmt_sig(v * 1e3, 3)),
                ]);
                js.push(json!({
                    "material": mat, label: x_of(*x), "mill": m, "S1_per_min": s, "S1_ratio": ratio,
                    "austin_ratio": austin_line[k].1, "hf_ratio": hf_line[k].1,
                    "specific_power_kw_t": o.power_w / o.holdup_kg,
                    "median_energy_j": dem_median_energy_j(d),
                    "frequency_per_s_per_kg_balls": (d.frequency_ball_ball_per_s + d.frequency_ball_wall_per_s) / ball_mass_kg(d),
                    "k_per_min": res.rates(m, mat),
                }));
            }
            series.push(Series::line_markers(format!("ours, {mat}"), pts));
        }
        series.push(Series::dashed("Austin (M-27, M-29, M-31)", austin_line));
        series.push(Series::dashed("Herbst-Fuerstenau (M-28, M-30, M-31)", hf_line));
        Ok((rows, series, js))
    };
    let ratio_header = |x: &str| -> Vec<String> {
        [
            "material",
            x,
            "S1 [1/min]",
            "S1/S1_ref",
            "Austin",
            "Herbst-Fuerstenau",
            "P/M [kW/t]",
            "median [mJ]",
            "events [1/(s kg)]",
            "largest k at [mm]",
        ]
        .map(String::from)
        .to_vec()
    };
    {
        let refm = plan.speeds.iter().find(|s| s.0 == 0.68).expect("68 % in the speeds").1.clone();
        let (rows, series, js) = scale_rows("speed_pct", &refm, &plan.speeds, &plan.speed_materials, &|x| 100.0 * x)?;
        for mat in &plan.speed_materials {
            let s_ref = res.s1(&refm, mat).unwrap_or(0.0);
            for (pct, lo, hi) in [(0.50, 0.70, 0.75), (0.80, 1.10, 1.14)] {
                if let Some((_, m)) = plan.speeds.iter().find(|s| s.0 == pct) {
                    let r = res.s1(m, mat).unwrap_or(0.0) / s_ref;
                    verdicts.push(verdict(
                        "9",
                        format!("{mat}: S1({:.0} %)/S1(68 %)", 100.0 * pct),
                        fmt_sig(r, 3),
                        format!("{lo}-{hi}"),
                        yes_no(
                            r >= lo - 0.1 && r <= hi + 0.1,
                            "matches (within 0.1 of the band)",
                            &format!("differs by {}", fmt_sig(if r < lo { lo - r } else { r - hi }, 2)),
                        ),
                    ));
                }
            }
        }
        let mut chart =
            Chart::new("Fig. 9: S1 / S1(68 %) against mill speed, 0.6 m mill", "% of critical speed", "S1 / S1_ref");
        for s in series {
            chart = chart.with_series(s);
        }
        let mut rate_series = Vec::new();
        for (s, m) in &plan.speeds {
            rate_series.push(Series::line_markers(format!("{:.0} %", 100.0 * s), res.rates(m, "copper_ore")));
        }
        let b1 = figure(
            out,
            "fig08-speed-rates",
            &rate_chart("Fig. 8: k_i of copper ore against size at several speeds, 0.6 m mill", rate_series),
            "Ours, copper ore, 0.6 m mill (periodic slice), J = 0.30, 25 mm balls.".into(),
        )?;
        let b2 = figure(out, "fig09-speed-s1", &chart, "Ours (S1: the Austin fit's, or the rate at 1 mm where the fit sits at a bound) beside the scale-up relations. The paper's S1 ratio of copper ore reads about 0.70-0.75 at 50 % and 1.10-1.14 at 80 %.".into())?;
        sections.push(Section {
            heading: "Figs. 8-9: mill speed (0.6 m mill)".into(),
            paragraphs: vec!["The paper: S1 rises with speed up to about critical; at 50 % its copper ore S1 ratio reads 0.70-0.75, at 80 % 1.10-1.14, within the range of the Austin and Herbst-Fuerstenau relations.".into()],
            blocks: vec![Block::Table(HtmlTable { caption: "S1 against speed".into(), header: ratio_header("% critical"), rows }), b1, b2],
        });
        figures_json.insert("fig8_9".into(), json!(js));
    }

    // ---- Figs. 10-11: filling in the 0.9 m mill.
    if !plan.fillings.is_empty() {
        let refm = plan.fillings.iter().find(|s| s.0 == 0.30).expect("J = 0.30").1.clone();
        let (rows, series, js) =
            scale_rows("filling_pct", &refm, &plan.fillings, &plan.filling_materials, &|x| 100.0 * x)?;
        for mat in &plan.filling_materials {
            let s_ref = res.s1(&refm, mat).unwrap_or(0.0);
            // The paper states a trend ("a very limited effect") and plots the scale-up relations
            // beside its points: ours against the range the two relations span, within 0.1.
            let rc = conditions(&refm)?;
            let mut worst: f64 = 0.0;
            let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
            for (_, m) in &plan.fillings {
                let r = res.s1(m, mat).unwrap_or(0.0) / s_ref;
                let tc = conditions(m)?;
                let a = ScaleUp::new(rc, tc, ScaleUpModel::Austin)?.ratio();
                let h = ScaleUp::new(rc, tc, ScaleUpModel::HerbstFuerstenau(HfFilling::InterstitialHoldup))?.ratio();
                worst = worst.max((a.min(h) - r).max(r - a.max(h)).max(0.0));
                lo = lo.min(r);
                hi = hi.max(r);
            }
            verdicts.push(verdict(
                "11",
                format!("{mat}: S1/S1(30 %) over J = 10-50 %, against Austin and Herbst-Fuerstenau"),
                format!("{}-{}", fmt_sig(lo, 3), fmt_sig(hi, 3)),
                "a very limited effect (plotted with both relations)",
                if worst <= 0.1 {
                    "close: within 0.1 of the range of the two relations at every filling (the paper's points are not given as numbers)".to_string()
                } else {
                    format!("differs: {} outside the range of the two relations", fmt_sig(worst, 2))
                },
            ));
        }
        let mut chart =
            Chart::new("Fig. 11: S1 / S1(30 %) against ball filling, 0.9 m mill", "ball filling [%]", "S1 / S1_ref");
        for s in series {
            chart = chart.with_series(s);
        }
        let b = figure(out, "fig11-filling-s1", &chart, "Ours beside the scale-up relations.".into())?;
        sections.push(Section {
            heading: "Figs. 10-11: ball filling (0.9 m mill)".into(),
            paragraphs: vec!["The paper: filling has a very limited effect on the rates; collision energies fall as the load rises, the specific frequency first rises and then drops above 20 %.".into()],
            blocks: vec![Block::Table(HtmlTable { caption: "S1 against filling".into(), header: ratio_header("J [%]"), rows }), b],
        });
        figures_json.insert("fig10_11".into(), json!(js));
    }

    // ---- Figs. 12-13: diameter.
    if !plan.diameters.is_empty() {
        let refm = plan.diameters[0].1.clone();
        let (rows, series, js) = scale_rows("diameter_m", &refm, &plan.diameters, &plan.diameter_materials, &|x| x)?;
        for mat in &plan.diameter_materials {
            let s_ref = res.s1(&refm, mat).unwrap_or(0.0);
            let mut at_sizes = Vec::new();
            for (d, m) in &plan.diameters {
                let at = res.outcome(m, mat).mech.as_ref().and_then(|x| size_of_max_rate(&x.rates)).unwrap_or(0.0);
                at_sizes.push(at);
                if *d > 0.3 {
                    let r = res.s1(m, mat).unwrap_or(0.0) / s_ref;
                    let sqrt = (d / 0.3).sqrt();
                    verdicts.push(verdict(
                        "13",
                        format!("{mat}: S1({d} m)/S1(0.3 m) against (D/0.3)^0.5"),
                        fmt_sig(r, 3),
                        format!("above {}", fmt_sig(sqrt, 3)),
                        yes_no(r > sqrt, "matches", "differs: slower than D^0.5"),
                    ));
                }
            }
            let coarser = moves_coarser(&at_sizes);
            verdicts.push(verdict(
                "12",
                format!("{mat}: the maximum moves coarser with D"),
                sizes_mm(&at_sizes),
                "yes",
                yes_no(coarser, "matches", "differs"),
            ));
        }
        let mut chart = Chart::new("Fig. 13: S1 / S1(0.3 m) against mill diameter", "mill diameter [m]", "S1 / S1_ref");
        for s in series {
            chart = chart.with_series(s);
        }
        let rate_series = plan
            .diameters
            .iter()
            .map(|(d, m)| Series::line_markers(format!("{d} m"), res.rates(m, "copper_ore")))
            .collect();
        let b1 = figure(
            out,
            "fig12-diameter-rates",
            &rate_chart("Fig. 12: k_i of copper ore against size by mill diameter", rate_series),
            "Ours, periodic slices, 68 %, J = 0.30, 25 mm balls.".into(),
        )?;
        let b2 = figure(out, "fig13-diameter-s1", &chart, "Ours beside the scale-up relations. The paper ties part of its rise to its DEM power being about 3 times Rowland-Kjos at 1.8 m with fixed contact parameters: a check of reproduction, not of physics.".into())?;
        sections.push(Section {
            heading: "Figs. 12-13: mill diameter".into(),
            paragraphs: vec![
                "The paper: the rates rise with diameter faster than D^0.5 and the maximum moves to coarser sizes."
                    .into(),
            ],
            blocks: vec![
                Block::Table(HtmlTable { caption: "S1 against diameter".into(), header: ratio_header("D [m]"), rows }),
                b1,
                b2,
            ],
        });
        figures_json.insert("fig12_13".into(), json!(js));
    }

    // ---- Figs. 14-15: ball size in the lab mill.
    if !plan.balls.is_empty() {
        let mut rows = Vec::new();
        let mut js = Vec::new();
        let mut series = Vec::new();
        for mat in &plan.ball_materials {
            let mut at_sizes = Vec::new();
            for (b, m) in &plan.balls {
                let at = res.outcome(m, mat).mech.as_ref().and_then(|x| size_of_max_rate(&x.rates)).unwrap_or(0.0);
                at_sizes.push(at);
                if *mat == "copper_ore" {
                    series.push(Series::line_markers(format!("{b} mm balls"), res.rates(m, mat)));
                }
            }
            let coarser = moves_coarser(&at_sizes);
            verdicts.push(verdict(
                "14",
                format!("{mat}: the maximum moves coarser with ball size"),
                sizes_mm(&at_sizes),
                "yes",
                yes_no(coarser, "matches", "differs"),
            ));
        }
        let mut med_prev = 0.0;
        let mut freq_prev = f64::INFINITY;
        let mut monotone = true;
        for (b, m) in &plan.balls {
            let d = res.dem(m);
            let med = dem_median_energy_j(d).unwrap_or(0.0);
            let f = d.frequency_ball_ball_per_s + d.frequency_ball_wall_per_s;
            monotone &= med >= med_prev && f <= freq_prev;
            med_prev = med;
            freq_prev = f;
            rows.push(vec![fmt_sig(*b, 3), d.n_balls.to_string(), fmt_sig(med * 1e3, 3), fmt_num(f)]);
            js.push(json!({"ball_mm": b, "n_balls": d.n_balls, "median_energy_j": med, "frequency_per_s": f, "k_per_min": res.rates(m, "copper_ore")}));
        }
        verdicts.push(verdict(
            "15",
            "smaller balls: lower median energy, higher frequency",
            yes_no(monotone, "yes", "no"),
            "yes",
            yes_no(monotone, "matches", "differs"),
        ));
        let b = figure(
            out,
            "fig14-ball-rates",
            &rate_chart("Fig. 14: k_i of copper ore against size by ball size, 0.3 m mill", series),
            "Ours, the lab mill at 68 %, J = 0.30.".into(),
        )?;
        sections.push(Section {
            heading: "Figs. 14-15: ball size (0.3 m mill)".into(),
            paragraphs: vec!["The paper: the maximum moves with ball size; smaller balls give less energetic and more frequent collisions.".into()],
            blocks: vec![Block::Table(HtmlTable { caption: "Fig. 15: median energy and frequency".into(), header: ["ball [mm]", "balls", "median [mJ]", "events [1/s]"].map(String::from).to_vec(), rows }), b],
        });
        figures_json.insert("fig14_15".into(), json!(js));
    }

    // ---- Fig. 16: liners.
    {
        let mut series = Vec::new();
        let mut js = Vec::new();
        for mat in &plan.liner_materials {
            for (label, m) in &plan.liners {
                series.push(Series::line_markers(format!("{mat}, {label}"), res.rates(m, mat)));
                js.push(json!({"material": mat, "liner": label, "mill": m, "k_per_min": res.rates(m, mat), "no_collisions": res.outcome(m, mat).mech.is_none()}));
            }
            for (sq, sm) in plan.liners.chunks(3).flat_map(|g| [(&g[0], &g[1]), (&g[0], &g[2])]) {
                let ks = res.rates(&sq.1, mat);
                let km = res.rates(&sm.1, mat);
                let above = !ks.is_empty()
                    && ks.iter().all(|(d, k)| km.iter().find(|p| (p.0 - d).abs() < 1e-9).is_none_or(|p| *k > p.1));
                let worst = ks
                    .iter()
                    .filter_map(|(d, k)| km.iter().find(|p| (p.0 - d).abs() < 1e-9).map(|p| k / p.1))
                    .fold(f64::INFINITY, f64::min);
                verdicts.push(verdict(
                    "16",
                    format!("{mat}: {} above {} at every size", sq.0, sm.0),
                    if km.is_empty() {
                        format!("{}: no collisions above the cut-off", sm.0)
                    } else {
                        format!("smallest ratio {}", fmt_sig(worst, 3))
                    },
                    "square above smooth",
                    yes_no(above, "matches", "differs"),
                ));
            }
        }
        let b = figure(
            out,
            "fig16-liners",
            &rate_chart("Fig. 16: k_i by liner", series),
            "Ours: square bars against a smooth shell and against low bars (the paper's liner is nearly smooth)."
                .into(),
        )?;
        sections.push(Section {
            heading: "Fig. 16: liner profile".into(),
            paragraphs: vec!["The paper: the taller, more aggressive liner gives higher rates at every size than the nearly smooth one. A mill whose DEM has no collision above the cut-off is a result: zero rates.".into()],
            blocks: vec![b],
        });
        figures_json.insert("fig16".into(), json!(js));
    }

    // ---- Fig. 17: S1 against P/M.
    {
        let mut chart = Chart::new("Fig. 17: S1 against the specific power", "P/M [kW/t]", "S1 [1/min]");
        let mut rows = Vec::new();
        let mut js = Vec::new();
        for mat in MATERIALS {
            let pts: Vec<(f64, f64)> = cases
                .iter()
                .zip(&outcomes)
                .filter(|(c, o)| c.material == mat && o.mech.is_some())
                .filter_map(|(_, o)| o.mech.as_ref().and_then(s1_of).map(|s| (o.power_w / o.holdup_kg, s)))
                .collect();
            if pts.len() < 3 {
                continue;
            }
            let n = pts.len() as f64;
            let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
            let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
            let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
            let r2 = if sxx > 0.0 && syy > 0.0 { sxy * sxy / (sxx * syy) } else { 0.0 };
            let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
            rows.push(vec![mat.to_string(), pts.len().to_string(), fmt_sig(slope, 3), fmt_sig(r2, 3)]);
            verdicts.push(verdict(
                "17",
                format!("{mat}: S1 linear in P/M (R² of a line)"),
                fmt_sig(r2, 3),
                "about linear",
                yes_no(r2 >= 0.8, "matches (R² >= 0.8)", "differs"),
            ));
            js.push(json!({"material": mat, "points": pts, "slope_per_min_per_kw_t": slope, "r2": r2}));
            chart = chart.with_series(Series::markers(mat, pts));
        }
        let b = figure(out, "fig17-s1-power", &chart, "Ours: every run of the studies above.".into())?;
        sections.push(Section {
            heading: "Fig. 17: S1 against the specific power".into(),
            paragraphs: vec!["The paper: S1 is about linear in the specific power P/M for each material (the Herbst-Fuerstenau scale-up premise).".into()],
            blocks: vec![Block::Table(HtmlTable { caption: "Linear fits".into(), header: ["material", "runs", "slope [1/min per kW/t]", "R²"].map(String::from).to_vec(), rows }), b],
        });
        figures_json.insert("fig17".into(), json!(js));
    }

    // ---- Outputs.
    let vheader: Vec<String> = ["figure", "quantity", "ours", "paper", "verdict"].map(String::from).to_vec();
    let vrows: Vec<Vec<String>> = verdicts
        .iter()
        .map(|v| vec![v.figure.to_string(), v.quantity.clone(), v.ours.clone(), v.paper.clone(), v.verdict.clone()])
        .collect();
    let csv_cell = |s: &str| {
        if s.contains(',') || s.contains('"') { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
    };
    let mut csv = vheader.join(",") + "\n";
    for r in &vrows {
        csv += &(r.iter().map(|c| csv_cell(c)).collect::<Vec<_>>().join(",") + "\n");
    }
    write_file(&out.join("verdicts.csv"), &csv)?;
    let mut rates_csv = String::from(
        "material,diameter_m,length_m,speed_fraction,ball_filling,ball_mm,liner,class,size_mm,k_per_min\n",
    );
    for (c, o) in cases.iter().zip(&outcomes) {
        if let Some(m) = &o.mech {
            for r in &m.rates {
                rates_csv += &format!(
                    "{},{},{},{},{},{},{:?},{},{:.6e},{:.6e}\n",
                    c.material,
                    c.mill.diameter_m,
                    c.mill.length_m,
                    c.mill.speed_fraction,
                    c.mill.ball_filling,
                    c.mill.ball_mm,
                    c.mill.liner,
                    r.class,
                    r.size_m * 1e3,
                    r.rate_per_s * 60.0
                )
                .to_lowercase();
            }
        }
    }
    write_file(&out.join("rates.csv"), &rates_csv)?;
    let matches = verdicts.iter().filter(|v| v.verdict.starts_with("matches")).count();
    let wall_s = t0.elapsed().as_secs_f64();
    let summary = json!({
        "quick": a.quick,
        "verdicts": verdicts.iter().map(|v| json!({"figure": v.figure, "quantity": v.quantity, "ours": v.ours, "paper": v.paper, "verdict": v.verdict})).collect::<Vec<_>>(),
        "matches": matches,
        "checks": verdicts.len(),
        "figures": figures_json,
        "dem_runs": dems.iter().filter(|d| !d.2).count(),
        "dem_cached": dems.iter().filter(|d| d.2).count(),
        "model_runs": cases.len(),
        "dem_wall_s": dem_wall_s,
        "wall_s": wall_s,
        "threads": rayon::current_num_threads(),
    });
    write_file(&out.join("validation.json"), &serde_json::to_string_pretty(&summary)?)?;
    let headline = format!(
        "{matches} of {} checks match the paper{}; {} DEM mills ({} from the cache), {} model runs, {} s.",
        verdicts.len(),
        if a.quick { " (--quick: short windows, thin slices; not the validation)" } else { "" },
        dems.len(),
        dems.iter().filter(|d| d.2).count(),
        cases.len(),
        fmt_sig(wall_s, 3)
    );
    let mut all_sections = vec![Section {
        heading: "Verdicts".into(),
        paragraphs: vec![
            headline.clone(),
            "Ours against de Carvalho & Tavares (2013), Minerals Engineering 43-44, 91-101, figure by figure. The paper's numbers are read from its text and captions; where it states a trend only, the check is the trend.".into(),
        ],
        blocks: vec![Block::Table(HtmlTable { caption: "What matches, what does not".into(), header: vheader.clone(), rows: vrows.clone() })],
    }];
    all_sections.extend(sections);
    let report = Report { title: "comminute validate ct13".into(), subtitle: headline.clone(), sections: all_sections };
    write_file(&out.join("index.html"), &render_html(&report))?;
    let out = od.finish("validate ct13")?;
    if global.json {
        return json(&summary);
    }
    let mut s = headline + "\n";
    s += &table(&vheader, &vrows);
    s += &format!("report: {}\n", out.join("index.html").display());
    Ok(s)
}
