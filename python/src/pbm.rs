//! Population balances, as `comminute pbm batch | continuous | circuit` compute them, from a
//! TOML file or a mapping in the same schema (`comminute_io::pbm_config`); the results are the
//! commands' `--json` objects.

use comminute_core::{SieveSeries, SizeDistribution};
use comminute_io::pbm_config::{
    parse_batch_config, parse_continuous_config, read_batch_config, read_continuous_config,
};
use comminute_pbm::batch::BatchGrinding;
use comminute_pbm::circuit::{ClosedCircuit, Mill};
use comminute_pbm::dynamic::{DynamicMill, FeedStep};
use comminute_pbm::mills::ContinuousMill;
use pyo3::prelude::*;
use serde_json::json;

use crate::convert::{ConfigSource, json_to_py};
use crate::errors::{OrValueError, in_input};
use crate::materials::library;

fn p80_mm(sieves: &SieveSeries, w: &[f64]) -> Option<f64> {
    let total: f64 = w.iter().sum();
    let frac: Vec<f64> = w.iter().map(|v| v / total).collect();
    SizeDistribution::from_retained(sieves.clone(), frac).ok()?.percent_passing_size(80.0).ok().map(|x| x * 1e3)
}

fn fractions(w: &[f64]) -> Vec<f64> {
    let t: f64 = w.iter().sum();
    w.iter().map(|v| if t > 0.0 { v / t } else { 0.0 }).collect()
}

fn t_per_h(kg_s: f64) -> f64 {
    kg_s * 3.6
}

/// Batch grinding (M-17), solved exactly: the retained fractions `w` at each of the
/// configuration's times (`[time][class]`).
#[pyfunction]
#[pyo3(signature = (config, library = None))]
fn pbm_batch<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let src = ConfigSource::from_py(config)?;
    let label = src.label();
    let lib = self::library(library)?;
    let cfg = src.read(&lib, read_batch_config, parse_batch_config)?;
    let (model, method, w) = py
        .detach(|| -> Result<_, comminute_pbm::PbmError> {
            let rates: Vec<f64> =
                cfg.selection.rates(&cfg.sieves).iter().zip(&cfg.breakage.rate_factor).map(|(s, f)| s * f).collect();
            let model = BatchGrinding::new(rates, cfg.breakage.b.clone())?;
            let sol = model.solve(&cfg.feed)?;
            let w: Vec<Vec<f64>> = sol.at_times(&cfg.times_s)?;
            Ok((model, sol.method(), w))
        })
        .in_input(&label)?;
    let times_min: Vec<f64> = cfg.times_s.iter().map(|t| t / 60.0).collect();
    let feed_total: f64 = cfg.feed.iter().sum();
    json_to_py(
        py,
        &json!({
            "config": label,
            "method": method,
            "breakage": cfg.breakage_label,
            "sieves_mm": cfg.sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "rate_per_min": model.rates().iter().map(|s| s * 60.0).collect::<Vec<_>>(),
            "feed_retained": cfg.feed,
            "times_min": times_min,
            "w": w,
            "P80_mm": w.iter().map(|w| p80_mm(&cfg.sieves, w)).collect::<Vec<_>>(),
            "mass_balance_error": w.iter().map(|w| (w.iter().sum::<f64>() - feed_total).abs()).fold(0.0, f64::max),
        }),
    )
}

/// A continuous mill at steady state (M-20, M-21, M-24, M-26), and in time with `[dynamic]`
/// (M-25).
#[pyfunction]
#[pyo3(signature = (config, library = None))]
fn pbm_continuous<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let src = ConfigSource::from_py(config)?;
    let label = src.label();
    let lib = self::library(library)?;
    let cfg = src.read(&lib, read_continuous_config, parse_continuous_config)?;
    if cfg.circuit.is_some() {
        return Err(in_input(&label, "has a [classifier] table: run it with pbm_circuit"));
    }
    let feed: Vec<f64> = cfg.feed_fractions.iter().map(|w| w * cfg.feed_rate_kg_s).collect();
    let (rep, dynamic) = py
        .detach(|| -> Result<_, comminute_pbm::PbmError> {
            let rep = cfg.mill.run(&feed)?;
            let dynamic = match (&cfg.dynamic, &cfg.mill) {
                (Some(d), ContinuousMill::PerfectMixing { mill, .. }) => {
                    let dm = DynamicMill::from_mill(mill, d.q_max_per_s)?;
                    let mut schedule = vec![FeedStep { time_s: 0.0, feed_kg_s: feed.clone() }];
                    schedule.extend(d.steps.iter().map(|&(t, r)| FeedStep {
                        time_s: t,
                        feed_kg_s: cfg.feed_fractions.iter().map(|w| w * r).collect(),
                    }));
                    Some(dm.simulate(&vec![0.0; feed.len()], &schedule, &d.times_s)?)
                }
                // The reader accepts `[dynamic]` with a perfectly mixed mill only.
                _ => None,
            };
            Ok((rep, dynamic))
        })
        .in_input(&label)?;
    let product = fractions(&rep.product_kg_s);
    let dyn_json = dynamic.as_ref().map(|d| {
        json!({
            "times_min": d.times_s.iter().map(|t| t / 60.0).collect::<Vec<_>>(),
            "hold_up_t": d.contents_kg.iter().map(|c| c.iter().sum::<f64>() / 1000.0).collect::<Vec<_>>(),
            "product_t_per_h": d.product_kg_s.iter().map(|p| t_per_h(p.iter().sum::<f64>())).collect::<Vec<_>>(),
            "product_P80_mm": d.product_kg_s.iter().map(|p| p80_mm(&cfg.sieves, p)).collect::<Vec<_>>(),
        })
    });
    json_to_py(
        py,
        &json!({
            "config": label,
            "mill": cfg.mill.label(),
            "breakage": cfg.breakage_label,
            "feed_t_per_h": t_per_h(cfg.feed_rate_kg_s),
            "sieves_mm": cfg.sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "feed_retained": cfg.feed_fractions,
            "product_retained": product,
            "contents_retained": rep.contents_kg.as_ref().map(|c| fractions(c)),
            "product_t_per_h": t_per_h(rep.product_kg_s.iter().sum::<f64>()),
            "feed_P80_mm": p80_mm(&cfg.sieves, &cfg.feed_fractions),
            "product_P80_mm": p80_mm(&cfg.sieves, &product),
            "hold_up_t": rep.hold_up_kg.map(|w| w / 1000.0),
            "residence_time_min": rep.residence_time_s.map(|t| t / 60.0),
            "q_max_per_min": rep.q_max_per_s.map(|q| q * 60.0),
            "recycle_ratio": rep.recycle_ratio,
            "iterations": rep.iterations,
            "mass_balance_error": rep.mass_balance_error,
            "dynamic": dyn_json,
        }),
    )
}

/// A closed grinding circuit (mill + classifier, M-25b) at steady state: the six streams, the
/// circulating load and the convergence of the solution.
#[pyfunction]
#[pyo3(signature = (config, library = None))]
fn pbm_circuit<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    library: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let src = ConfigSource::from_py(config)?;
    let label = src.label();
    let lib = self::library(library)?;
    let cfg = src.read(&lib, read_continuous_config, parse_continuous_config)?;
    let Some((curve, configuration)) = &cfg.circuit else {
        return Err(in_input(&label, "a circuit needs a [classifier.whiten] or [classifier.plitt] table"));
    };
    let feed: Vec<f64> = cfg.feed_fractions.iter().map(|w| w * cfg.feed_rate_kg_s).collect();
    let c = ClosedCircuit::with_classifier(curve, &cfg.sieves, *configuration).in_input(&label)?;
    let sol = py
        .detach(|| {
            let mill: &dyn Mill = &cfg.mill;
            c.solve(mill, &feed)
        })
        .in_input(&label)?;
    let st = &sol.streams;
    let streams: [(&str, &Vec<f64>); 6] = [
        ("fresh_feed", &st.fresh_feed),
        ("mill_feed", &st.mill_feed),
        ("mill_product", &st.mill_product),
        ("classifier_feed", &st.classifier_feed),
        ("recycle", &st.recycle),
        ("product", &st.product),
    ];
    let mut s = serde_json::Map::new();
    for (name, w) in &streams {
        s.insert(
            name.to_string(),
            json!({"t_per_h": t_per_h(w.iter().sum::<f64>()), "retained": fractions(w), "P80_mm": p80_mm(&cfg.sieves, w)}),
        );
    }
    json_to_py(
        py,
        &json!({
            "config": label,
            "mill": cfg.mill.label(),
            "breakage": cfg.breakage_label,
            "configuration": format!("{configuration:?}").to_lowercase(),
            "sieves_mm": cfg.sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(),
            "streams": s,
            "circulating_load_pct": sol.circulating_load_percent,
            "mass_balance_error": sol.mass_balance_closure,
            "convergence": sol.convergence,
        }),
    )
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(pbm_batch, m)?)?;
    m.add_function(wrap_pyfunction!(pbm_continuous, m)?)?;
    m.add_function(wrap_pyfunction!(pbm_circuit, m)?)?;
    Ok(())
}
