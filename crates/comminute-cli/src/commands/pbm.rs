//! `comminute pbm batch | continuous | circuit`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};
use comminute_core::SizeDistribution;
use comminute_io::pbm_config::{read_batch_config, read_continuous_config};
use comminute_pbm::batch::BatchGrinding;
use comminute_pbm::circuit::{ClosedCircuit, Mill};
use comminute_pbm::dynamic::{DynamicMill, FeedStep};
use comminute_pbm::mills::ContinuousMill;
use serde_json::json;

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

fn p80_mm(sieves: &comminute_core::SieveSeries, w: &[f64]) -> Option<f64> {
    let total: f64 = w.iter().sum();
    let frac: Vec<f64> = w.iter().map(|v| v / total).collect();
    SizeDistribution::from_retained(sieves.clone(), frac).ok()?.percent_passing_size(80.0).ok().map(|x| x * 1e3)
}

/// Refuses an `--output` CSV that is the configuration or the materials file (checked before
/// the computing).
fn check_output(global: &Global, a: &BatchArgs) -> Result<()> {
    match &a.output {
        Some(p) => crate::common::check_output_file(global, p, &[Some(a.config.as_path())], "output CSV"),
        None => Ok(()),
    }
}

fn batch(global: &Global, a: &BatchArgs) -> Result<String> {
    check_output(global, a)?;
    let cfg = read_batch_config(&a.config, global.library()?)?;
    let rates: Vec<f64> =
        cfg.selection.rates(&cfg.sieves).iter().zip(&cfg.breakage.rate_factor).map(|(s, f)| s * f).collect();
    let model = BatchGrinding::new(rates, cfg.breakage.b.clone())?;
    let sol = model.solve(&cfg.feed)?;
    let w: Vec<Vec<f64>> = sol.at_times(&cfg.times_s)?;
    let times_min: Vec<f64> = cfg.times_s.iter().map(|t| t / 60.0).collect();
    if let Some(path) = &a.output {
        let mut cols = vec![("feed".to_string(), cfg.feed.clone())];
        cols.extend(times_min.iter().zip(&w).map(|(t, w)| (format!("{t}min"), w.clone())));
        write_file(path, &psd_csv(&cfg.sieves, &cols, a.form))?;
    }
    if global.json {
        return json(&json!({
            "config": a.config,
            "method": sol.method(),
            "sieves_mm": cfg.sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "rate_per_min": model.rates().iter().map(|s| s * 60.0).collect::<Vec<_>>(),
            "times_min": times_min,
            "w": w,
            "P80_mm": w.iter().map(|w| p80_mm(&cfg.sieves, w)).collect::<Vec<_>>(),
            "mass_balance_error": w.iter().map(|w| (w.iter().sum::<f64>() - cfg.feed.iter().sum::<f64>()).abs()).fold(0.0, f64::max),
            "output": a.output,
        }));
    }
    let mut out = format!(
        "batch grinding (M-17), {} classes, solved by {:?}\nbreakage: {}\n",
        cfg.sieves.n_classes(),
        sol.method(),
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
    let p80: Vec<String> = w.iter().map(|w| p80_mm(&cfg.sieves, w).map_or_else(|| "n/a".to_string(), num)).collect();
    out.push_str(&format!("P80_mm at each time: {}\n", p80.join(", ")));
    if let Some(p) = &a.output {
        out.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(out)
}

fn fractions(w: &[f64]) -> Vec<f64> {
    let t: f64 = w.iter().sum();
    w.iter().map(|v| if t > 0.0 { v / t } else { 0.0 }).collect()
}

fn t_per_h(kg_s: f64) -> f64 {
    kg_s * 3.6
}

fn continuous(global: &Global, a: &BatchArgs) -> Result<String> {
    check_output(global, a)?;
    let cfg = read_continuous_config(&a.config, global.library()?)?;
    if cfg.circuit.is_some() {
        anyhow::bail!("{}: has a [classifier] table: run it with `comminute pbm circuit`", a.config.display());
    }
    let feed: Vec<f64> = cfg.feed_fractions.iter().map(|w| w * cfg.feed_rate_kg_s).collect();
    let rep = cfg.mill.run(&feed)?;
    let product = fractions(&rep.product_kg_s);
    let dynamic =
        match &cfg.dynamic {
            Some(d) => {
                let ContinuousMill::PerfectMixing { mill, .. } = &cfg.mill else {
                    unreachable!("checked by the config reader")
                };
                let dm = DynamicMill::from_mill(mill, d.q_max_per_s)?;
                let mut schedule = vec![FeedStep { time_s: 0.0, feed_kg_s: feed.clone() }];
                schedule.extend(d.steps.iter().map(|&(t, r)| FeedStep {
                    time_s: t,
                    feed_kg_s: cfg.feed_fractions.iter().map(|w| w * r).collect(),
                }));
                Some(dm.simulate(&vec![0.0; feed.len()], &schedule, &d.times_s)?)
            }
            None => None,
        };
    if let Some(path) = &a.output {
        let mut cols = vec![("feed".to_string(), cfg.feed_fractions.clone()), ("product".to_string(), product.clone())];
        if let Some(c) = &rep.contents_kg {
            cols.push(("contents".to_string(), fractions(c)));
        }
        write_file(path, &psd_csv(&cfg.sieves, &cols, a.form))?;
    }
    let p80_feed = p80_mm(&cfg.sieves, &cfg.feed_fractions);
    let p80_prod = p80_mm(&cfg.sieves, &product);
    if global.json {
        let dyn_json = dynamic.as_ref().map(|d| {
            json!({
                "times_min": d.times_s.iter().map(|t| t / 60.0).collect::<Vec<_>>(),
                "hold_up_t": d.contents_kg.iter().map(|c| c.iter().sum::<f64>() / 1000.0).collect::<Vec<_>>(),
                "product_t_per_h": d.product_kg_s.iter().map(|p| t_per_h(p.iter().sum::<f64>())).collect::<Vec<_>>(),
                "product_P80_mm": d.product_kg_s.iter().map(|p| p80_mm(&cfg.sieves, p)).collect::<Vec<_>>(),
            })
        });
        return json(&json!({
            "config": a.config,
            "mill": cfg.mill.label(),
            "feed_t_per_h": t_per_h(cfg.feed_rate_kg_s),
            "sieves_mm": cfg.sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "feed_retained": cfg.feed_fractions,
            "product_retained": product,
            "product_t_per_h": t_per_h(rep.product_kg_s.iter().sum::<f64>()),
            "feed_P80_mm": p80_feed,
            "product_P80_mm": p80_prod,
            "hold_up_t": rep.hold_up_kg.map(|w| w / 1000.0),
            "residence_time_min": rep.residence_time_s.map(|t| t / 60.0),
            "q_max_per_min": rep.q_max_per_s.map(|q| q * 60.0),
            "recycle_ratio": rep.recycle_ratio,
            "iterations": rep.iterations,
            "mass_balance_error": rep.mass_balance_error,
            "dynamic": dyn_json,
            "output": a.output,
        }));
    }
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
    let feed: Vec<f64> = cfg.feed_fractions.iter().map(|w| w * cfg.feed_rate_kg_s).collect();
    let c = ClosedCircuit::with_classifier(curve, &cfg.sieves, *configuration)?;
    let mill: &dyn Mill = &cfg.mill;
    let sol = c.solve(mill, &feed)?;
    let st = &sol.streams;
    let streams: [(&str, &Vec<f64>); 6] = [
        ("fresh_feed", &st.fresh_feed),
        ("mill_feed", &st.mill_feed),
        ("mill_product", &st.mill_product),
        ("classifier_feed", &st.classifier_feed),
        ("recycle", &st.recycle),
        ("product", &st.product),
    ];
    if let Some(path) = &a.output {
        let cols: Vec<(String, Vec<f64>)> = streams.iter().map(|(n, w)| (n.to_string(), fractions(w))).collect();
        write_file(path, &psd_csv(&cfg.sieves, &cols, a.form))?;
    }
    if global.json {
        let mut s = serde_json::Map::new();
        for (name, w) in &streams {
            s.insert(name.to_string(), json!({"t_per_h": t_per_h(w.iter().sum::<f64>()), "retained": fractions(w), "P80_mm": p80_mm(&cfg.sieves, w)}));
        }
        return json(&json!({
            "config": a.config,
            "mill": cfg.mill.label(),
            "configuration": format!("{configuration:?}").to_lowercase(),
            "sieves_mm": cfg.sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "streams": s,
            "circulating_load_pct": sol.circulating_load_percent,
            "mass_balance_error": sol.mass_balance_closure,
            "convergence": sol.convergence,
            "output": a.output,
        }));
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
