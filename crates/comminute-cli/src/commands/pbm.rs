//! `comminute pbm batch | continuous | circuit`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};
use comminute_io::pbm_config::{read_batch_config, read_continuous_config};
use comminute_sim::pbm::{self as runs, fractions, p80_mm, t_per_h};

use crate::Global;
use crate::common::{json, num, table, write_file};

/// Population-balance commands.
#[derive(Subcommand, Debug)]
pub enum PbmCommand {
    /// Batch grinding (M-17), solved exactly: product size distributions at the config's times.
    Batch(BatchArgs),
    /// A continuous mill at steady state (M-20, M-21, M-24, M-26), or in time with `[dynamic]` (M-25).
    Continuous(BatchArgs),
    /// A closed grinding circuit: mill + classifier (M-25b) with recycle, at steady state.
    Circuit(BatchArgs),
}

/// Form of the CSV size distributions.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum PsdForm {
    /// Cumulative % passing each sieve.
    Passing,
    /// % retained in each class (the sink last).
    Retained,
}

/// Options of `pbm batch`.
#[derive(Args, Debug)]
pub struct BatchArgs {
    /// The TOML configuration (see the examples/ folder).
    pub config: PathBuf,
    /// Write the size distributions as CSV (atomically).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// CSV form.
    #[arg(long, value_enum, default_value_t = PsdForm::Passing)]
    pub form: PsdForm,
}

pub fn run(global: &Global, cmd: &PbmCommand) -> Result<String> {
    match cmd {
        PbmCommand::Batch(a) => batch(global, a),
        PbmCommand::Continuous(a) => continuous(global, a),
        PbmCommand::Circuit(a) => circuit(global, a),
    }
}

impl PbmCommand {
    /// The configuration file of the command.
    pub fn config(&self) -> &std::path::Path {
        match self {
            PbmCommand::Batch(a) | PbmCommand::Continuous(a) | PbmCommand::Circuit(a) => &a.config,
        }
    }
}

/// CSV of size distributions: one row per sieve (passing) or class (retained), one column per
/// labelled distribution.
pub fn psd_csv(sieves: &comminute_core::SieveSeries, columns: &[(String, Vec<f64>)], form: PsdForm) -> String {
    let n = sieves.n_classes();
    let mut out = String::from("size_mm");
    for (label, _) in columns {
        out.push_str(&format!(",{}_pct_{label}", if form == PsdForm::Passing { "passing" } else { "retained" }));
    }
    out.push('\n');
    let cols: Vec<Vec<f64>> = columns
        .iter()
        .map(|(_, w)| match form {
            PsdForm::Passing => {
                let mut p = vec![0.0; n];
                let mut acc = 0.0;
                for i in (0..n).rev() {
                    acc += w[i];
                    p[i] = acc;
                }
                p
            }
            PsdForm::Retained => w.clone(),
        })
        .collect();
    for i in 0..n {
        // Passing is at the sieve (upper size of class i); retained rows are labelled by the
        // same upper sieve, the sink's row by 0.
        let size = if form == PsdForm::Retained && i + 1 == n { 0.0 } else { sieves.upper(i) * 1e3 };
        out.push_str(&format!("{size}"));
        for c in &cols {
            out.push_str(&format!(",{:.10}", 100.0 * c[i]));
        }
        out.push('\n');
    }
    out
}

/// Refuses an `--output` CSV that is the configuration or the materials file (checked before
/// the computing).
fn check_output(global: &Global, a: &BatchArgs) -> Result<()> {
    match &a.output {
        Some(p) => crate::common::check_output_file(global, p, &[Some(a.config.as_path())], "output CSV"),
        None => Ok(()),
    }
}

/// The `--json` text of a run's object with the command's `config` and `output`.
fn with_config(mut v: serde_json::Value, a: &BatchArgs) -> Result<String> {
    v["config"] = serde_json::to_value(&a.config)?;
    v["output"] = serde_json::to_value(&a.output)?;
    json(&v)
}

fn batch(global: &Global, a: &BatchArgs) -> Result<String> {
    check_output(global, a)?;
    let cfg = read_batch_config(&a.config, global.library()?)?;
    let run = runs::batch(&cfg)?;
    let (model, w, times_min) = (&run.model, &run.w, &run.times_min);
    if let Some(path) = &a.output {
        let mut cols = vec![("feed".to_string(), cfg.feed.clone())];
        cols.extend(times_min.iter().zip(w).map(|(t, w)| (format!("{t}min"), w.clone())));
        write_file(path, &psd_csv(&cfg.sieves, &cols, a.form))?;
    }
    if global.json {
        return with_config(run.json(), a);
    }
    let mut out = format!(
        "batch grinding (M-17), {} classes, solved by {:?}\nbreakage: {}\n",
        cfg.sieves.n_classes(),
        run.method,
        cfg.breakage_label
    );
    let mut head =
        vec!["class".to_string(), "upper_mm".to_string(), "rate_per_min".to_string(), "feed_pct".to_string()];
    head.extend(times_min.iter().map(|t| format!("{t}min_pct")));
    let rows: Vec<Vec<String>> = (0..cfg.sieves.n_classes())
        .map(|i| {
            let mut r = vec![
                format!("{}", i + 1),
                num(cfg.sieves.upper(i) * 1e3),
                num(model.rates()[i] * 60.0),
                num(100.0 * cfg.feed[i]),
            ];
            r.extend(w.iter().map(|w| num(100.0 * w[i])));
            r
        })
        .collect();
    out.push_str("retained mass (%) per class\n");
    out.push_str(&table(&head, &rows));
    let p80: Vec<String> = run.p80_mm().into_iter().map(|p| p.map_or_else(|| "n/a".to_string(), num)).collect();
    out.push_str(&format!("P80_mm at each time: {}\n", p80.join(", ")));
    if let Some(p) = &a.output {
        out.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(out)
}

fn continuous(global: &Global, a: &BatchArgs) -> Result<String> {
    check_output(global, a)?;
    let cfg = read_continuous_config(&a.config, global.library()?)?;
    if cfg.circuit.is_some() {
        anyhow::bail!("{}: has a [classifier] table: run it with `comminute pbm circuit`", a.config.display());
    }
    let run = runs::continuous(&cfg)?;
    let (rep, product, dynamic) = (&run.report, &run.product, &run.dynamic);
    if let Some(path) = &a.output {
        let mut cols =
            vec![("feed".to_string(), cfg.feed_fractions.clone()), ("product".to_string(), product.to_vec())];
        if let Some(c) = &rep.contents_kg {
            cols.push(("contents".to_string(), fractions(c)));
        }
        write_file(path, &psd_csv(&cfg.sieves, &cols, a.form))?;
    }
    if global.json {
        return with_config(run.json(), a);
    }
    let p80_feed = p80_mm(&cfg.sieves, &cfg.feed_fractions);
    let p80_prod = p80_mm(&cfg.sieves, product);
    let mut out = format!(
        "{}\nbreakage: {}\nfeed {} t/h\n",
        cfg.mill.label(),
        cfg.breakage_label,
        num(t_per_h(cfg.feed_rate_kg_s))
    );
    let mut head = vec!["class".to_string(), "upper_mm".to_string(), "feed_pct".to_string(), "product_pct".to_string()];
    if rep.contents_kg.is_some() {
        head.push("contents_pct".into());
    }
    let contents = rep.contents_kg.as_ref().map(|c| fractions(c));
    let rows: Vec<Vec<String>> = (0..cfg.sieves.n_classes())
        .map(|i| {
            let mut r = vec![
                format!("{}", i + 1),
                num(cfg.sieves.upper(i) * 1e3),
                num(100.0 * cfg.feed_fractions[i]),
                num(100.0 * product[i]),
            ];
            if let Some(c) = &contents {
                r.push(num(100.0 * c[i]));
            }
            r
        })
        .collect();
    out.push_str(&table(&head, &rows));
    let opt = |x: Option<f64>| x.map_or_else(|| "n/a".to_string(), num);
    out.push_str(&format!("P80: feed {} mm, product {} mm\n", opt(p80_feed), opt(p80_prod)));
    if let Some(w) = rep.hold_up_kg {
        out.push_str(&format!(
            "hold-up {} t, mean residence time {} min\n",
            num(w / 1000.0),
            opt(rep.residence_time_s.map(|t| t / 60.0))
        ));
    }
    if let Some(q) = rep.q_max_per_s {
        out.push_str(&format!("q_max = {} 1/min\n", num(q * 60.0)));
    }
    if let Some(c) = rep.recycle_ratio {
        out.push_str(&format!("internal recycle C' = {} ({} iterations)\n", num(c), rep.iterations.unwrap_or(0)));
    }
    out.push_str(&format!("mass balance closure {:.2e}\n", rep.mass_balance_error));
    if let Some(d) = &dynamic {
        out.push_str("\ndynamic run from an empty mill (M-25)\n");
        let rows: Vec<Vec<String>> = (0..d.times_s.len())
            .map(|k| {
                vec![
                    num(d.times_s[k] / 60.0),
                    num(d.contents_kg[k].iter().sum::<f64>() / 1000.0),
                    num(t_per_h(d.product_kg_s[k].iter().sum::<f64>())),
                    opt(p80_mm(&cfg.sieves, &d.product_kg_s[k])),
                ]
            })
            .collect();
        out.push_str(&table(&["time_min", "hold_up_t", "product_t_per_h", "product_P80_mm"].map(String::from), &rows));
    }
    if let Some(p) = &a.output {
        out.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(out)
}

fn circuit(global: &Global, a: &BatchArgs) -> Result<String> {
    check_output(global, a)?;
    let cfg = read_continuous_config(&a.config, global.library()?)?;
    let Some((curve, configuration)) = &cfg.circuit else {
        anyhow::bail!("{}: a circuit needs a [classifier.whiten] or [classifier.plitt] table", a.config.display());
    };
    let run = runs::circuit(&cfg, curve, *configuration)?;
    let sol = &run.solution;
    let streams = run.streams();
    if let Some(path) = &a.output {
        let cols: Vec<(String, Vec<f64>)> = streams.iter().map(|(n, w)| (n.to_string(), fractions(w))).collect();
        write_file(path, &psd_csv(&cfg.sieves, &cols, a.form))?;
    }
    if global.json {
        return with_config(run.json(), a);
    }
    let mut out = format!(
        "closed circuit ({configuration:?}): {} + classifier\nbreakage: {}\n",
        cfg.mill.label(),
        cfg.breakage_label
    );
    let rows: Vec<Vec<String>> = streams
        .iter()
        .map(|(n, w)| {
            vec![
                n.to_string(),
                num(t_per_h(w.iter().sum::<f64>())),
                p80_mm(&cfg.sieves, w).map_or_else(|| "n/a".into(), num),
            ]
        })
        .collect();
    out.push_str(&table(&["stream", "t_per_h", "P80_mm"].map(String::from), &rows));
    out.push_str(&format!(
        "circulating load {} %, mass balance closure {:.2e}, {:?} in {} iterations (residual {:.2e})\n",
        num(sol.circulating_load_percent),
        sol.mass_balance_closure,
        sol.convergence.method,
        sol.convergence.iterations,
        sol.convergence.residual
    ));
    if let Some(p) = &a.output {
        out.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(out)
}
