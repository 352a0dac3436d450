//! The files of `comminute simulate`: summary.json, CSVs, SVG/PNG plots, a population-balance
//! export and the self-contained `index.html` report.

use std::path::Path;

use anyhow::Result;
use comminute_core::Material;
use comminute_io::simulate_config::SimulateConfig;
use comminute_report::{
    Block, Chart, HtmlTable, Report, Section, Series, fmt_num, fmt_sig, render_html, render_png, render_svg,
};

use crate::common::write_file;
use comminute_sim::mechanistic::{Mechanistic, austin_s1, k_at_1mm, max_rate_position, p80_label_um, size_of_max_rate};
use comminute_sim::simulate::Simulation;

const W: u32 = 900;
const H: u32 = 560;

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    comminute_io::atomic::write_atomic(path, bytes)?;
    Ok(())
}

/// Renders a chart to `name.svg` and `name.png` in `out`; returns the SVG text.
fn plot(out: &Path, name: &str, chart: &Chart) -> Result<String> {
    let svg = render_svg(chart, W, H)?;
    write_file(&out.join(format!("{name}.svg")), &svg)?;
    write_bytes(&out.join(format!("{name}.png")), &render_png(chart, W, H)?)?;
    Ok(svg)
}

fn opt(x: Option<f64>, scale: f64) -> String {
    x.map_or_else(|| "n/a".into(), |v| fmt_num(v * scale))
}

/// Writes every output file of simulation `sim` and returns its summary (also written as
/// summary.json), `wall_s` the run's wall-clock seconds.
pub fn write_outputs(out: &Path, sim: &Simulation, wall_s: f64) -> Result<serde_json::Value> {
    let (cfg, mat, dem, env, mech) = (&sim.config, &sim.material, sim.dem.as_ref(), &sim.environment, &sim.mechanistic);
    let sieves = &cfg.sieves;
    let n = sieves.n_classes();
    let holdup = mech.model.holdup_kg();
    let times_min: Vec<f64> = mech.batch.times_s.iter().map(|t| t / 60.0).collect();
    let specific_power_kw_t = sim.specific_power_kw_t();
    // S1: the rate at 1 mm (the Austin fit's S1, without the nipping term, is in "austin").
    let s1 = k_at_1mm(&mech.rates);
    let bond = sim.bond_p80_m();

    // ---- summary.json
    let summary = sim.summary(wall_s);
    write_file(&out.join("summary.json"), &serde_json::to_string_pretty(&summary)?)?;
    write_file(&out.join("config.toml"), &cfg.text)?;

    // ---- spectrum.csv: the bins the model used.
    let mut csv = String::from("type,energy_j,probability,cumulative_fraction,frequency_per_s\n");
    for t in &env.types {
        let mut c = 0.0;
        for b in &t.bins {
            c += b.probability;
            csv.push_str(&format!(
                "{},{:e},{:e},{:.9},{}\n",
                t.name,
                b.energy_j,
                b.probability,
                c.min(1.0),
                t.frequency_per_s
            ));
        }
    }
    write_file(&out.join("spectrum.csv"), &csv)?;

    // ---- products.csv: % passing each sieve at each time.
    let mut csv = String::from("sieve_mm");
    for t in &times_min {
        csv.push_str(&format!(",passing_pct_{}min", fmt_sig(*t, 4)));
    }
    csv.push('\n');
    let pass = sim.passing_pct();
    for i in 0..n {
        csv.push_str(&format!("{}", sieves.upper(i) * 1e3));
        for p in &pass {
            csv.push_str(&format!(",{:.6}", p[i]));
        }
        csv.push('\n');
    }
    write_file(&out.join("products.csv"), &csv)?;

    // ---- rates.csv, disappearance.csv, breakage_function.csv
    let fit_model = mech.austin.as_ref().ok().and_then(|f| f.model().ok());
    let mut csv = String::from(
        "class,upper_mm,lower_mm,size_mm,k_per_min,k_std_error_per_min,r2,points_used,initial_k_per_min,austin_fit_k_per_min\n",
    );
    for r in &mech.rates {
        csv.push_str(&format!(
            "{},{},{},{},{:e},{},{},{},{:e},{}\n",
            r.class,
            r.upper_m * 1e3,
            r.lower_m * 1e3,
            r.size_m * 1e3,
            r.rate_per_s * 60.0,
            r.std_error_per_s.map_or(String::new(), |s| format!("{:e}", s * 60.0)),
            r.r2,
            r.points_used,
            r.initial_rate_per_s * 60.0,
            fit_model.map_or(String::new(), |f| format!("{:e}", f.rate(r.size_m) * 60.0)),
        ));
    }
    write_file(&out.join("rates.csv"), &csv)?;
    let mut csv = String::from("class,size_mm,time_min,remaining_fraction\n");
    for r in &mech.rates {
        for (t, w) in r.times_s.iter().zip(&r.remaining) {
            csv.push_str(&format!("{},{},{},{:e}\n", r.class, r.size_m * 1e3, t / 60.0, w));
        }
    }
    write_file(&out.join("disappearance.csv"), &csv)?;
    let mut csv = String::from("progeny_class,upper_mm");
    for r in &mech.rates {
        csv.push_str(&format!(",parent_{}", r.class));
    }
    csv.push('\n');
    for i in 0..n {
        csv.push_str(&format!("{},{}", i + 1, sieves.upper(i) * 1e3));
        for r in &mech.rates {
            csv.push_str(&format!(",{:.8}", r.breakage_function[i]));
        }
        csv.push('\n');
    }
    write_file(&out.join("breakage_function.csv"), &csv)?;

    // ---- pbm-continuous.toml: the mechanistic rates and breakage function for `pbm continuous`.
    write_file(&out.join("pbm-continuous.toml"), &pbm_export(cfg, mat, mech)?)?;

    // ---- plots
    let mut spectrum_chart = Chart::new("Collision energy spectrum", "collision energy [J]", "cumulative fraction [-]")
        .log_x()
        .y_range(0.0, 1.0);
    for t in &env.types {
        let mut c = 0.0;
        let pts: Vec<(f64, f64)> = t
            .bins
            .iter()
            .map(|b| {
                c += b.probability;
                (b.energy_j, c)
            })
            .collect();
        spectrum_chart = spectrum_chart
            .with_series(Series::line_markers(format!("{} ({} /s)", t.name, fmt_num(t.frequency_per_s)), pts));
    }
    let svg_spectrum = plot(out, "spectrum", &spectrum_chart)?;

    let mut psd_chart =
        Chart::new("Product size distributions", "sieve size [mm]", "passing [%]").log_x().y_range(0.0, 100.0);
    for (t, p) in times_min.iter().zip(&pass) {
        let pts: Vec<(f64, f64)> = (0..n).map(|i| (sieves.upper(i) * 1e3, p[i])).collect();
        let label = if *t == 0.0 { "feed".to_string() } else { format!("{} min", fmt_sig(*t, 3)) };
        psd_chart = psd_chart.with_series(Series::line_markers(label, pts));
    }
    let svg_psd = plot(out, "products", &psd_chart)?;

    let mut dis_chart =
        Chart::new("Disappearance plots (narrow-size feeds)", "time [min]", "fraction of the class left [-]").log_y();
    for r in &mech.rates {
        let pts: Vec<(f64, f64)> = r.times_s.iter().zip(&r.remaining).map(|(t, w)| (t / 60.0, *w)).collect();
        dis_chart = dis_chart.with_series(Series::line_markers(format!("{} mm", fmt_sig(r.size_m * 1e3, 3)), pts));
    }
    let svg_dis = plot(out, "disappearance", &dis_chart)?;

    let mut k_chart = Chart::new("Breakage rates", "particle size [mm]", "k [1/min]").log_x().log_y().with_series(
        Series::markers("mechanistic model (M-19)", mech.rates.iter().map(|r| (r.size_m * 1e3, r.rate_per_s * 60.0))),
    );
    if let Some(f) = fit_model {
        let (lo, hi) = (sieves.representative_size(n - 2), sieves.representative_size(0));
        let pts: Vec<(f64, f64)> = (0..=60)
            .map(|k| {
                let d = lo * (hi / lo).powf(k as f64 / 60.0);
                (d * 1e3, f.rate(d) * 60.0)
            })
            .collect();
        k_chart = k_chart.with_series(Series::line("Austin fit (M-18)", pts));
    }
    let svg_k = plot(out, "rates", &k_chart)?;

    // ---- index.html
    let mut inputs = vec![
        ("material".to_string(), format!("{} ({})", mat.name, mat.source)),
        (
            "mill".into(),
            format!(
                "{} x {} m, {} mm balls, J = {}, {} % of critical, liner {:?}, rolling {:?}",
                cfg.mill.diameter_m,
                cfg.mill.length_m,
                cfg.mill.ball_mm,
                cfg.mill.ball_filling,
                100.0 * cfg.mill.speed_fraction,
                cfg.mill.liner,
                cfg.mill.rolling
            ),
        ),
        ("powder hold-up".into(), format!("{} kg", fmt_num(holdup))),
        ("feed".into(), feed_label(cfg)),
        (
            "surface breakage kappa (per stressing event, M-40a)".into(),
            format!("{} ({})", fmt_sig(mech.model.kappa(), 3), sim.kappa_source()),
        ),
        ("capture: media modulus".into(), format!("{} GPa, nu = {}", fmt_num(cfg.young_pa / 1e9), cfg.poisson)),
    ];
    if let Some(d) = dem {
        inputs.push((
            "DEM".into(),
            format!(
                "{} balls, {} rpm, window {} s, {} W (shell torque), {} W (dissipation), {} s wall",
                d.n_balls,
                fmt_num(d.rpm),
                fmt_sig(d.measured_s, 3),
                fmt_num(d.power_w),
                fmt_num(d.power_dissipation_w),
                fmt_sig(d.wall_s, 3)
            ),
        ));
    }
    let headline = format!(
        "{} in the {} m mill: S1 (rate at 1 mm) = {} /min, largest rate {} /min at {} mm{}, P80 after {} min = {} um, P/M = {} kW/t.",
        mat.name,
        cfg.mill.diameter_m,
        opt(s1, 1.0),
        fmt_sig(mech.rates.iter().map(|r| r.rate_per_s * 60.0).fold(0.0, f64::max), 3),
        opt(size_of_max_rate(&mech.rates), 1e3),
        match max_rate_position(&mech.rates) {
            Some("coarsest") => " (the coarsest class: no maximum in the range)",
            Some("finest") => " (the finest class: no maximum in the range)",
            _ => "",
        },
        fmt_sig(*times_min.last().unwrap_or(&0.0), 3),
        p80_label_um(*mech.p80_m.last().unwrap_or(&None), sieves),
        opt(specific_power_kw_t, 1.0),
    );
    let rate_rows: Vec<Vec<String>> = mech
        .rates
        .iter()
        .map(|r| {
            vec![
                r.class.to_string(),
                format!("{}-{}", fmt_sig(r.upper_m * 1e3, 3), fmt_sig(r.lower_m * 1e3, 3)),
                fmt_num(r.rate_per_s * 60.0),
                r.std_error_per_s.map_or("n/a".into(), |s| fmt_sig(s * 60.0, 2)),
                fmt_num(r.initial_rate_per_s * 60.0),
                r.points_used.to_string(),
            ]
        })
        .collect();
    let p80_rows: Vec<Vec<String>> = times_min
        .iter()
        .zip(&mech.p80_m)
        .enumerate()
        .map(|(k, (t, p))| {
            vec![fmt_sig(*t, 3), p80_label_um(*p, sieves), bond.as_ref().map_or("-".into(), |b| fmt_num(b[k] * 1e6))]
        })
        .collect();
    let austin_text = match &mech.austin {
        Ok(f) if f.at_bound => format!(
            "Austin fit (M-18): a = {}, mu = {} mm, Lambda = {}; its S1 is {}.",
            fmt_sig(f.a.value, 3),
            fmt_num(f.mu_mm.value),
            fmt_sig(f.lambda.value, 3),
            austin_s1(&mech.austin).err().unwrap_or_default()
        ),
        Ok(f) => format!(
            "Austin fit (M-18): S1 = {} ± {} /min, a = {} ± {}, mu = {} ± {} mm, Lambda = {} ± {}, R² (ln k) = {}.",
            fmt_num(f.s1_per_min.value),
            opt(f.s1_per_min.std_error, 1.0),
            fmt_sig(f.a.value, 3),
            opt(f.a.std_error, 1.0),
            fmt_num(f.mu_mm.value),
            opt(f.mu_mm.std_error, 1.0),
            fmt_sig(f.lambda.value, 3),
            opt(f.lambda.std_error, 1.0),
            fmt_num(f.r2_ln)
        ),
        Err(e) => format!("The Austin fit failed: {e}"),
    };
    let report = Report {
        title: "comminute simulate: mechanistic ball mill model".into(),
        subtitle: headline.clone(),
        sections: vec![
            Section {
                heading: "Summary".into(),
                paragraphs: vec![headline, austin_text.clone()],
                blocks: vec![Block::KeyValues(inputs)],
            },
            Section {
                heading: "Collision environment".into(),
                paragraphs: vec![format!(
                    "{} collisions per second above the cut-off, median energy {} mJ; the spectra are the bins the model used (M-39).",
                    fmt_num(env.frequency_per_s()),
                    opt(sim.median_collision_energy_j(), 1e3)
                )],
                blocks: vec![Block::Figure { svg: svg_spectrum, caption: "Cumulative distribution of the collision energies per type.".into(), png_file: Some("spectrum.png".into()) }],
            },
            Section {
                heading: "Product size distributions".into(),
                paragraphs: vec![format!("Batch grinding of the configured feed ({}).", feed_label(cfg))],
                blocks: vec![
                    Block::Figure { svg: svg_psd, caption: "Cumulative passing at each grinding time.".into(), png_file: Some("products.png".into()) },
                    Block::Table(HtmlTable { caption: "P80 over time".into(), header: vec!["time [min]".into(), "P80 [um]".into(), "Bond's law [um]".into()], rows: p80_rows }),
                ],
            },
            Section {
                heading: "Breakage rates".into(),
                paragraphs: vec![
                    "Each class's rate comes from a simulated batch test of a narrow feed of that class: the disappearance plot fitted by M-19 up to 30 min or until 10 % is left.".into(),
                    austin_text,
                ],
                blocks: vec![
                    Block::Figure { svg: svg_k, caption: "First-order breakage rates and the Austin fit.".into(), png_file: Some("rates.png".into()) },
                    Block::Table(HtmlTable {
                        caption: "Rates per class".into(),
                        header: vec!["class".into(), "size [mm]".into(), "k [1/min]".into(), "std. error [1/min]".into(), "initial k [1/min]".into(), "points".into()],
                        rows: rate_rows,
                    }),
                    Block::Figure { svg: svg_dis, caption: "Disappearance plots.".into(), png_file: Some("disappearance.png".into()) },
                ],
            },
            Section {
                heading: "Model readings".into(),
                paragraphs: vec![
                    "M-41 in its corrected form: the survivors of an impact of specific energy eps keep E'(1 - D(eps/E')), the damaged distribution is averaged over impacts weighted by the surviving mass; equal energy split among the captured particles (M-43).".into(),
                    "E50 of the broken fraction (M-13) is taken from the current, damaged distribution; capture (M-42) uses real steel for the contact radius and the virgin median fracture energy of the class for the bed compression; surface breakage removes the fraction kappa of a captured, unbroken particle per stressing event (M-40a, kappa from a DEM of the JK tumbling test).".into(),
                    "Files: summary.json, spectrum.csv, products.csv, rates.csv, disappearance.csv, breakage_function.csv, pbm-continuous.toml (the rates and breakage function as a population-balance mill), config.toml, SVG and PNG plots.".into(),
                ],
                blocks: vec![Block::Preformatted(cfg.text.clone())],
            },
        ],
    };
    write_file(&out.join("index.html"), &render_html(&report))?;
    Ok(summary)
}

fn feed_label(cfg: &SimulateConfig) -> String {
    let nz: Vec<usize> = (0..cfg.feed.len()).filter(|&i| cfg.feed[i] > 0.0).collect();
    if nz.len() == 1 {
        let i = nz[0];
        format!(
            "narrow size feed, class {} ({}-{} mm)",
            i + 1,
            fmt_sig(cfg.sieves.upper(i) * 1e3, 3),
            cfg.sieves.lower(i).map_or("0".into(), |l| fmt_sig(l * 1e3, 3))
        )
    } else {
        format!("size distribution over {} classes", nz.len())
    }
}

/// A `comminute pbm continuous` configuration with the mechanistic rates (table) and
/// breakage function (matrix, no self-appearance) on the simulation's sieves.
pub fn pbm_export(cfg: &SimulateConfig, mat: &Material, mech: &Mechanistic) -> Result<String> {
    let n = cfg.sieves.n_classes();
    let mut s = String::new();
    s.push_str(&format!(
        "# Mechanistic rates and breakage function of {} from `comminute simulate` (mill {} x {} m, {} mm balls,\n\
         # J = {}, {} % of critical). Run: comminute pbm continuous pbm-continuous.toml\n\
         # Rates hold for this mill; scale them to another with `comminute scaleup` (M-27 .. M-31).\n\
         # The feed rate and discharge rate below are placeholders: set them for your mill.\nversion = 1\n\n",
        mat.name,
        cfg.mill.diameter_m,
        cfg.mill.length_m,
        cfg.mill.ball_mm,
        cfg.mill.ball_filling,
        100.0 * cfg.mill.speed_fraction
    ));
    let sizes: Vec<String> = cfg.sieves.sizes().iter().map(|x| format!("{}", x * 1e3)).collect();
    s.push_str(&format!("[sieves]\nsizes_mm = [{}]\n\n", sizes.join(", ")));
    let feed: Vec<String> = cfg.feed.iter().map(|x| format!("{x}")).collect();
    s.push_str(&format!("[feed]\nrate_t_per_h = 100.0\nretained = [{}]\n\n", feed.join(", ")));
    let pos: Vec<&comminute_mechanistic::ClassRate> = mech.rates.iter().filter(|r| r.rate_per_s > 0.0).collect();
    if pos.len() < 2 {
        anyhow::bail!("fewer than two classes break: no selection table to export");
    }
    let d: Vec<String> = pos.iter().map(|r| format!("{}", r.size_m * 1e3)).collect();
    let k: Vec<String> = pos.iter().map(|r| format!("{:e}", r.rate_per_s * 60.0)).collect();
    s.push_str(&format!(
        "[selection.table]          # k_i from simulated narrow-size tests (M-19)\nsize_mm = [{}]\nrate_per_min = [{}]\n\n",
        d.join(", "),
        k.join(", ")
    ));
    s.push_str(
        "[breakage.matrix]           # b[i][j]: fraction of parent j's broken mass landing in class i (t = 0)\nb = [\n",
    );
    for i in 0..n {
        let row: Vec<String> = (0..n)
            .map(|j| {
                let col = mech.rates.get(j).map(|r| &r.breakage_function);
                let broken = col.is_some_and(|c| c.iter().sum::<f64>() > 0.5);
                match col {
                    Some(c) if broken => format!("{:.10}", c[i]),
                    // The sink, or a class that does not break: everything stays in it.
                    _ => {
                        if i == j {
                            "1".into()
                        } else {
                            "0".into()
                        }
                    }
                }
            })
            .collect();
        s.push_str(&format!("  [{}],\n", row.join(", ")));
    }
    s.push_str("]\n\n[mill.perfect_mixing]\nq_max_per_min = 0.2\n");
    Ok(s)
}
