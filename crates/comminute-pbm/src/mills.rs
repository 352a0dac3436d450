//! One steady-state continuous mill of any of the crate's models, behind the [`Mill`] trait,
//! so that configurations, circuits and reports treat them alike.

use comminute_core::SieveSeries;
use serde::Serialize;

use crate::batch::BatchGrinding;
use crate::circuit::Mill;
use crate::continuous::{AustinGrateMill, LeungHoldUp, PerfectMixingMill};
use crate::error::Result;
use crate::rtd::ResidenceTimeModel;

/// How the maximum discharge rate of a perfect-mixing mill is set.
#[derive(Debug, Clone, PartialEq)]
pub enum DischargeRate {
    /// A given `q_max` (1/s).
    Fixed(f64),
    /// Solved from Leung's hold-up relation (M-21) for the feed at hand.
    Leung {
        /// The relation's constants.
        relation: LeungHoldUp,
        /// The sieve series (for the sub-grate split).
        sieves: SieveSeries,
        /// Grate size (m).
        grate_size_m: f64,
        /// Feed volume rate (m3/s).
        feed_volume_m3_s: f64,
        /// Active mill volume (m3).
        mill_volume_m3: f64,
    },
}

/// A continuous mill at steady state.
#[derive(Debug, Clone)]
pub enum ContinuousMill {
    /// JKMRC perfect mixing with discharge classification (M-20).
    PerfectMixing {
        /// The mill.
        mill: PerfectMixingMill,
        /// Its discharge rate.
        discharge: DischargeRate,
    },
    /// First-order grinding through a residence time distribution (M-26).
    ResidenceTime {
        /// Grinding kinetics.
        kinetics: BatchGrinding,
        /// The residence time model.
        model: ResidenceTimeModel,
    },
    /// Austin's AG/SAG mill with internal grate classification (M-24), mean residence time `tau_s`.
    AustinGrate {
        /// The mill.
        mill: AustinGrateMill,
        /// Mean residence time `W / F` (s).
        tau_s: f64,
    },
}

/// What a steady-state run reports beyond the product.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MillReport {
    /// Product flow per class (kg/s).
    pub product_kg_s: Vec<f64>,
    /// Mill contents per class (kg), where the model defines them.
    pub contents_kg: Option<Vec<f64>>,
    /// Hold-up (kg), where defined.
    pub hold_up_kg: Option<f64>,
    /// Mean residence time (s).
    pub residence_time_s: Option<f64>,
    /// Maximum discharge rate used (1/s), perfect mixing only.
    pub q_max_per_s: Option<f64>,
    /// Internal recycle ratio `C'` (Austin's grate model).
    pub recycle_ratio: Option<f64>,
    /// Iterations of an inner root find (Leung, Austin), if any.
    pub iterations: Option<usize>,
    /// Mass balance closure `|sum f - sum p| / sum f`.
    pub mass_balance_error: f64,
}

impl ContinuousMill {
    /// Runs the mill at steady state for `feed_kg_s` (kg/s per class). The product is checked:
    /// finite and carrying the feed's mass within [`crate::error::MASS_BALANCE_TOLERANCE`]
    /// ([`crate::PbmError::Unsolvable`] otherwise), whatever the model.
    pub fn run(&self, feed_kg_s: &[f64]) -> Result<MillReport> {
        let report = self.run_unchecked(feed_kg_s)?;
        let total: f64 = feed_kg_s.iter().sum();
        crate::error::check_mass_balance("mill product", &report.product_kg_s, total, total)?;
        if let Some(c) = &report.contents_kg {
            let w: f64 = c.iter().sum();
            crate::error::check_mass_balance("mill contents", c, w, w)?;
        }
        Ok(report)
    }

    fn run_unchecked(&self, feed_kg_s: &[f64]) -> Result<MillReport> {
        let total: f64 = feed_kg_s.iter().sum();
        let closure = |p: &[f64]| if total > 0.0 { (total - p.iter().sum::<f64>()).abs() / total } else { 0.0 };
        Ok(match self {
            Self::PerfectMixing { mill, discharge } => {
                let (ss, q, it) = match discharge {
                    DischargeRate::Fixed(q) => (mill.steady_state(feed_kg_s, *q)?, *q, None),
                    DischargeRate::Leung { relation, sieves, grate_size_m, feed_volume_m3_s, mill_volume_m3 } => {
                        let sol = relation.solve(
                            mill,
                            feed_kg_s,
                            sieves,
                            *grate_size_m,
                            *feed_volume_m3_s,
                            *mill_volume_m3,
                        )?;
                        (sol.steady_state, sol.q_max_per_s, Some(sol.convergence.iterations))
                    }
                };
                MillReport {
                    mass_balance_error: ss.mass_balance_error,
                    product_kg_s: ss.product_kg_s,
                    hold_up_kg: Some(ss.hold_up_kg),
                    residence_time_s: Some(ss.residence_time_s),
                    contents_kg: Some(ss.contents_kg),
                    q_max_per_s: Some(q),
                    recycle_ratio: None,
                    iterations: it,
                }
            }
            Self::ResidenceTime { kinetics, model } => {
                let p = model.product(kinetics, feed_kg_s)?;
                MillReport {
                    mass_balance_error: closure(&p),
                    product_kg_s: p,
                    contents_kg: None,
                    hold_up_kg: Some(total * model.mean_residence_time_s()),
                    residence_time_s: Some(model.mean_residence_time_s()),
                    q_max_per_s: None,
                    recycle_ratio: None,
                    iterations: None,
                }
            }
            Self::AustinGrate { mill, tau_s } => {
                if total <= 0.0 {
                    let n = feed_kg_s.len();
                    return Ok(MillReport {
                        product_kg_s: vec![0.0; n],
                        contents_kg: Some(vec![0.0; n]),
                        hold_up_kg: Some(0.0),
                        residence_time_s: Some(*tau_s),
                        q_max_per_s: None,
                        recycle_ratio: None,
                        iterations: None,
                        mass_balance_error: 0.0,
                    });
                }
                let f: Vec<f64> = feed_kg_s.iter().map(|v| v / total).collect();
                let sol = mill.solve(&f, *tau_s)?;
                // The discharge p_i = (1 + C') (1 - c_i) w_i (M-24), equal to the reported
                // product up to rounding, and non-negative by construction.
                let p: Vec<f64> = sol
                    .contents
                    .iter()
                    .zip(mill.grate_retention())
                    .map(|(w, c)| (1.0 + sol.recycle_ratio) * (1.0 - c) * w * total)
                    .collect();
                MillReport {
                    mass_balance_error: closure(&p),
                    product_kg_s: p,
                    contents_kg: Some(sol.contents.iter().map(|w| w * total * tau_s).collect()),
                    hold_up_kg: Some(total * tau_s),
                    residence_time_s: Some(*tau_s),
                    q_max_per_s: None,
                    recycle_ratio: Some(sol.recycle_ratio),
                    iterations: Some(sol.convergence.iterations),
                }
            }
        })
    }

    /// A short label.
    pub fn label(&self) -> String {
        match self {
            Self::PerfectMixing { discharge: DischargeRate::Fixed(_), .. } => "perfect mixing (M-20)".into(),
            Self::PerfectMixing { .. } => "perfect mixing (M-20), q_max from Leung's hold-up (M-21)".into(),
            Self::ResidenceTime { model, .. } => format!("residence time distribution (M-26): {model:?}"),
            Self::AustinGrate { .. } => "Austin AG/SAG grate model (M-24)".into(),
        }
    }
}

impl Mill for ContinuousMill {
    fn product(&self, feed_kg_s: &[f64]) -> Result<Vec<f64>> {
        Ok(self.run(feed_kg_s)?.product_kg_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinetics() -> BatchGrinding {
        let b = vec![vec![0.0; 3], vec![0.6, 0.0, 0.0], vec![0.4, 1.0, 0.0]];
        BatchGrinding::new(vec![0.02, 0.01, 0.0], b).unwrap()
    }

    #[test]
    fn every_model_closes_its_mass_balance() {
        let k = kinetics();
        let feed = [1.0, 0.5, 0.0];
        let mills = [
            ContinuousMill::PerfectMixing {
                mill: PerfectMixingMill::from_kinetics(k.clone(), vec![1.0, 0.5, 1.0]).unwrap(),
                discharge: DischargeRate::Fixed(0.01),
            },
            ContinuousMill::ResidenceTime {
                kinetics: k.clone(),
                model: ResidenceTimeModel::TanksInSeries { tau_s: 100.0, n: 3 },
            },
            ContinuousMill::AustinGrate { mill: AustinGrateMill::new(k.clone(), vec![0.0; 3]).unwrap(), tau_s: 100.0 },
        ];
        for m in &mills {
            let r = m.run(&feed).unwrap();
            assert!(r.mass_balance_error < 1e-12, "{}: {}", m.label(), r.mass_balance_error);
            assert!((r.product_kg_s.iter().sum::<f64>() - 1.5).abs() < 1e-12);
        }
        // Perfect mixing with C = 1 and q = 1/tau equals one RTD mixer and Austin with c = 0.
        let pm = ContinuousMill::PerfectMixing {
            mill: PerfectMixingMill::from_kinetics(k.clone(), vec![1.0; 3]).unwrap(),
            discharge: DischargeRate::Fixed(0.01),
        }
        .run(&feed)
        .unwrap();
        let mx = ContinuousMill::ResidenceTime {
            kinetics: k.clone(),
            model: ResidenceTimeModel::PerfectMixer { tau_s: 100.0 },
        }
        .run(&feed)
        .unwrap();
        let au = ContinuousMill::AustinGrate { mill: AustinGrateMill::new(k, vec![0.0; 3]).unwrap(), tau_s: 100.0 }
            .run(&feed)
            .unwrap();
        for i in 0..3 {
            assert!((pm.product_kg_s[i] - mx.product_kg_s[i]).abs() < 1e-12);
            assert!((pm.product_kg_s[i] - au.product_kg_s[i]).abs() < 1e-12);
        }
    }
}
