//! Population balances, as the front ends run them from a configuration read by
//! `comminute_io::pbm_config`: batch grinding (M-17), a continuous mill (M-20, M-21, M-24,
//! M-26, in time with `[dynamic]`, M-25) and a closed circuit (M-25b). Each run's `json` is the
//! object both front ends report; each adds `config` (the command line also `output`, the
//! Python package also `breakage` and, for a batch, `feed_retained`, for a mill,
//! `contents_retained`).

use comminute_core::{SieveSeries, SizeDistribution};
use comminute_io::pbm_config::{BatchConfig, ContinuousConfig};
use comminute_pbm::batch::{BatchGrinding, BatchMethod};
use comminute_pbm::circuit::{CircuitConfiguration, CircuitSolution, ClosedCircuit, Mill};
use comminute_pbm::classifier::ClassifierCurve;
use comminute_pbm::dynamic::{DynamicMill, DynamicSolution, FeedStep};
use comminute_pbm::mills::{ContinuousMill, MillReport};
use serde_json::{Value, json};

use crate::error::Result;

/// The size (mm) 80 % of the mass `w` (per class, any total) passes; `None` where it is not
/// defined.
pub fn p80_mm(sieves: &SieveSeries, w: &[f64]) -> Option<f64> {
    let total: f64 = w.iter().sum();
    let frac: Vec<f64> = w.iter().map(|v| v / total).collect();
    SizeDistribution::from_retained(sieves.clone(), frac).ok()?.percent_passing_size(80.0).ok().map(|x| x * 1e3)
}

/// The mass fractions of `w` (all 0 for no mass).
pub fn fractions(w: &[f64]) -> Vec<f64> {
    let t: f64 = w.iter().sum();
    w.iter().map(|v| if t > 0.0 { v / t } else { 0.0 }).collect()
}

/// kg/s in t/h.
pub fn t_per_h(kg_s: f64) -> f64 {
    kg_s * 3.6
}

fn sieves_mm(sieves: &SieveSeries) -> Vec<f64> {
    sieves.sizes().iter().map(|x| x * 1e3).collect()
}

/// A batch grinding run (M-17) of a configuration.
#[derive(Debug, Clone)]
pub struct BatchRun<'a> {
    /// The configuration.
    pub config: &'a BatchConfig,
    /// The model (its rates are the selection times the rate factors).
    pub model: BatchGrinding,
    /// How the solution was evaluated.
    pub method: BatchMethod,
    /// The configuration's times (min).
    pub times_min: Vec<f64>,
    /// The retained fractions at each time, `[time][class]`.
    pub w: Vec<Vec<f64>>,
}

impl BatchRun<'_> {
    /// P80 (mm) at each time.
    pub fn p80_mm(&self) -> Vec<Option<f64>> {
        self.w.iter().map(|w| p80_mm(&self.config.sieves, w)).collect()
    }

    /// The JSON object of the run (without `config`).
    pub fn json(&self) -> Value {
        let feed_total: f64 = self.config.feed.iter().sum();
        json!({
            "method": self.method,
            "sieves_mm": sieves_mm(&self.config.sieves),
            "rate_per_min": self.model.rates().iter().map(|s| s * 60.0).collect::<Vec<_>>(),
            "times_min": self.times_min,
            "w": self.w,
            "P80_mm": self.p80_mm(),
            "mass_balance_error": self.w.iter().map(|w| (w.iter().sum::<f64>() - feed_total).abs()).fold(0.0, f64::max),
        })
    }
}

/// Batch grinding (M-17) of `cfg`, solved exactly at its times.
pub fn batch(cfg: &BatchConfig) -> Result<BatchRun<'_>> {
    let rates: Vec<f64> =
        cfg.selection.rates(&cfg.sieves).iter().zip(&cfg.breakage.rate_factor).map(|(s, f)| s * f).collect();
    let model = BatchGrinding::new(rates, cfg.breakage.b.clone())?;
    let sol = model.solve(&cfg.feed)?;
    let w: Vec<Vec<f64>> = sol.at_times(&cfg.times_s)?;
    let times_min: Vec<f64> = cfg.times_s.iter().map(|t| t / 60.0).collect();
    Ok(BatchRun { config: cfg, model, method: sol.method(), times_min, w })
}

/// A continuous mill of a configuration at steady state, and in time with `[dynamic]`.
#[derive(Debug, Clone)]
pub struct ContinuousRun<'a> {
    /// The configuration.
    pub config: &'a ContinuousConfig,
    /// The steady state.
    pub report: MillReport,
    /// The product's mass fractions.
    pub product: Vec<f64>,
    /// The run in time from an empty mill (M-25), with `[dynamic]`.
    pub dynamic: Option<DynamicSolution>,
}

impl ContinuousRun<'_> {
    /// The JSON object of the run (without `config`).
    pub fn json(&self) -> Value {
        let cfg = self.config;
        let rep = &self.report;
        let dyn_json = self.dynamic.as_ref().map(|d| {
            json!({
                "times_min": d.times_s.iter().map(|t| t / 60.0).collect::<Vec<_>>(),
                "hold_up_t": d.contents_kg.iter().map(|c| c.iter().sum::<f64>() / 1000.0).collect::<Vec<_>>(),
                "product_t_per_h": d.product_kg_s.iter().map(|p| t_per_h(p.iter().sum::<f64>())).collect::<Vec<_>>(),
                "product_P80_mm": d.product_kg_s.iter().map(|p| p80_mm(&cfg.sieves, p)).collect::<Vec<_>>(),
            })
        });
        json!({
            "mill": cfg.mill.label(),
            "feed_t_per_h": t_per_h(cfg.feed_rate_kg_s),
            "sieves_mm": sieves_mm(&cfg.sieves),
            "feed_retained": cfg.feed_fractions,
            "product_retained": self.product,
            "product_t_per_h": t_per_h(rep.product_kg_s.iter().sum::<f64>()),
            "feed_P80_mm": p80_mm(&cfg.sieves, &cfg.feed_fractions),
            "product_P80_mm": p80_mm(&cfg.sieves, &self.product),
            "hold_up_t": rep.hold_up_kg.map(|w| w / 1000.0),
            "residence_time_min": rep.residence_time_s.map(|t| t / 60.0),
            "q_max_per_min": rep.q_max_per_s.map(|q| q * 60.0),
            "recycle_ratio": rep.recycle_ratio,
            "iterations": rep.iterations,
            "mass_balance_error": rep.mass_balance_error,
            "dynamic": dyn_json,
        })
    }
}

/// The continuous mill of `cfg` (M-20, M-21, M-24, M-26) at steady state, and in time from an
/// empty mill with `[dynamic]` (M-25). A `[classifier]` table is not looked at (see [`circuit`]).
pub fn continuous(cfg: &ContinuousConfig) -> Result<ContinuousRun<'_>> {
    let feed: Vec<f64> = cfg.feed_fractions.iter().map(|w| w * cfg.feed_rate_kg_s).collect();
    let report = cfg.mill.run(&feed)?;
    let product = fractions(&report.product_kg_s);
    let dynamic =
        match (&cfg.dynamic, &cfg.mill) {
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
    Ok(ContinuousRun { config: cfg, report, product, dynamic })
}

/// A closed circuit of a configuration at steady state.
#[derive(Debug, Clone)]
pub struct CircuitRun<'a> {
    /// The configuration.
    pub config: &'a ContinuousConfig,
    /// The circuit's configuration.
    pub configuration: CircuitConfiguration,
    /// The steady state.
    pub solution: CircuitSolution,
}

impl CircuitRun<'_> {
    /// The six streams (kg/s per class) by name, fresh feed first.
    pub fn streams(&self) -> [(&'static str, &Vec<f64>); 6] {
        let st = &self.solution.streams;
        [
            ("fresh_feed", &st.fresh_feed),
            ("mill_feed", &st.mill_feed),
            ("mill_product", &st.mill_product),
            ("classifier_feed", &st.classifier_feed),
            ("recycle", &st.recycle),
            ("product", &st.product),
        ]
    }

    /// The JSON object of the run (without `config`).
    pub fn json(&self) -> Value {
        let cfg = self.config;
        let sol = &self.solution;
        let mut s = serde_json::Map::new();
        for (name, w) in &self.streams() {
            s.insert(
                name.to_string(),
                json!({"t_per_h": t_per_h(w.iter().sum::<f64>()), "retained": fractions(w), "P80_mm": p80_mm(&cfg.sieves, w)}),
            );
        }
        json!({
            "mill": cfg.mill.label(),
            "configuration": format!("{:?}", self.configuration).to_lowercase(),
            "sieves_mm": sieves_mm(&cfg.sieves),
            "streams": s,
            "circulating_load_pct": sol.circulating_load_percent,
            "mass_balance_error": sol.mass_balance_closure,
            "convergence": sol.convergence,
        })
    }
}

/// The closed circuit (M-25b) of `cfg`'s mill and the classifier `curve` in `configuration`
/// (the configuration's `[classifier]` table) at steady state.
pub fn circuit<'a>(
    cfg: &'a ContinuousConfig,
    curve: &ClassifierCurve,
    configuration: CircuitConfiguration,
) -> Result<CircuitRun<'a>> {
    let feed: Vec<f64> = cfg.feed_fractions.iter().map(|w| w * cfg.feed_rate_kg_s).collect();
    let c = ClosedCircuit::with_classifier(curve, &cfg.sieves, configuration)?;
    let mill: &dyn Mill = &cfg.mill;
    let solution = c.solve(mill, &feed)?;
    Ok(CircuitRun { config: cfg, configuration, solution })
}
