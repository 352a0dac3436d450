//! The population-balance prediction of a DEM grind of an ore charge (`dem run` with `[mill]`
//! and `[ore]`) with the same breakage functions: the mechanistic model (MODELS.md section 6)
//! fed with the media's collision spectrum of the DEM run, the ore's fracture-energy
//! distribution and damage (M-9 .. M-14), t10 from M-2 and King's t-family (M-3) with the ore's
//! alpha, no surface breakage (the DEM has none).

use comminute_core::SieveSeries;
use comminute_dem::breakage::T10Model;
use comminute_dem::events::CollisionKind;
use comminute_dem::ore_mill::{OreMillResult, OreMillSpec};
use comminute_mechanistic::{CollisionEnvironment, CollisionType, ContactGeometry, MechanisticModel, ModelOptions};

use crate::error::Result;

/// The population-balance prediction on the DEM's sieves.
#[derive(Debug, Clone, PartialEq)]
pub struct PbmPrediction {
    /// Cumulative passing at the DEM's sieves at each DEM sampling time.
    pub passing: Vec<Vec<f64>>,
    /// Collision frequencies of the media used (ball-ball, ball-wall, per s).
    pub frequency_per_s: [f64; 2],
    /// Why the prediction could not be made, if it could not.
    pub skipped: Option<String>,
}

/// Spectrum bins per decade of the media's spectrum.
const BINS_PER_DECADE: usize = 10;

/// The mechanistic model's prediction of the DEM grind.
pub fn pbm_prediction(spec: &OreMillSpec, r: &OreMillResult) -> Result<PbmPrediction> {
    let c = &spec.charge;
    let mill = &spec.mill;
    let grind = r.samples.last().map_or(spec.grind_s, |s| s.time_s);
    let cutoff = mill.cutoff_j;
    let (mut bb, mut bw) = (Vec::new(), Vec::new());
    for e in &r.media_events {
        match e.kind {
            CollisionKind::BallBall => bb.push(e.e_normal_j),
            CollisionKind::BallWall => bw.push(e.e_normal_j),
        }
    }
    let freq = |v: &[f64]| v.iter().filter(|&&e| e >= cutoff).count() as f64 / grind;
    let frequency_per_s = [freq(&bb), freq(&bw)];
    let skip = |why: String| Ok(PbmPrediction { passing: Vec::new(), frequency_per_s, skipped: Some(why) });
    let (alpha, t10_is_tavares) = (c.ore.alpha, matches!(c.ore.t10, T10Model::Tavares(_)));
    if !t10_is_tavares {
        return skip(
            "the ore's t10 follows the JK model M-1; the mechanistic model uses M-2 (t10 = \"tavares\")".into(),
        );
    }
    if mill.ball_size_distribution().len() > 1 {
        return skip(format!(
            "the mechanistic model takes one ball size in this version (the DEM grind has {})",
            mill.ball_size_distribution().len()
        ));
    }
    // The balls are the particles of the first ids (the mill renumbers its particles).
    let r_ball = r.world.indices_by_id().iter().take(r.n_balls).fold(0.0_f64, |a, &i| a.max(r.world.radius[i]));
    let b = &mill.ball;
    let g_bb = ContactGeometry::from_bodies(r_ball, r_ball, b.young_pa, b.poisson, b.young_pa, b.poisson)?;
    let g_bw = ContactGeometry::from_bodies(r_ball, f64::INFINITY, b.young_pa, b.poisson, b.young_pa, b.poisson)?;
    let mut types = Vec::new();
    for (name, e, f, g) in [("ball-ball", &bb, frequency_per_s[0], g_bb), ("ball-wall", &bw, frequency_per_s[1], g_bw)]
    {
        if f > 0.0 {
            types.push(CollisionType::from_samples(name, e, cutoff, f, BINS_PER_DECADE, g)?);
        }
    }
    if types.is_empty() {
        return skip(format!("no media collision above the {cutoff} J cut-off in the DEM run"));
    }
    let env = CollisionEnvironment::new(types)?;
    // Classes of ratio sqrt(2) centred on the coarsest feed size, down below the finest sieve.
    let d_max = c.feed_sizes_m.iter().fold(0.0_f64, |a, &d| a.max(d));
    let top = d_max * 2f64.powf(0.25);
    let finest = spec.sieves_m.iter().fold(f64::INFINITY, |a, &x| a.min(x));
    let count = ((top / finest).ln() / 2f64.sqrt().ln()).ceil() as usize + 2;
    let sieves = SieveSeries::geometric(top, 2f64.sqrt(), count.max(3))?;
    let mut material = c.ore.material.clone();
    material.density_kg_m3 = c.elastic.density_kg_m3;
    if let T10Model::Tavares(t) = c.ore.t10 {
        material.t10_a_pct = t.a_pct;
        material.t10_b_prime = t.b_prime;
    }
    let opts = ModelOptions { surface_breakage: false, king_alpha: Some(alpha), ..ModelOptions::default() };
    let model = MechanisticModel::new(&material, sieves.clone(), &env, r.ore_mass_kg, &opts)?;
    let mut feed = vec![0.0; sieves.n_classes()];
    for (&d, &f) in c.feed_sizes_m.iter().zip(&c.feed_mass_fractions) {
        let k = (0..sieves.n_classes())
            .find(|&i| d <= sieves.upper(i) && sieves.lower(i).is_none_or(|lo| d > lo))
            .unwrap_or(sieves.sink());
        feed[k] += f;
    }
    let times: Vec<f64> = r.samples.iter().map(|s| s.time_s).collect();
    let batch = model.simulate(&feed, &times)?;
    let passing =
        batch.retained.iter().map(|ret| spec.sieves_m.iter().map(|&x| passing_at(&sieves, ret, x)).collect()).collect();
    Ok(PbmPrediction { passing, frequency_per_s, skipped: None })
}

/// Cumulative passing of a class distribution at `x` (m), log-linear between the sieves.
fn passing_at(sieves: &SieveSeries, retained: &[f64], x: f64) -> f64 {
    let s = sieves.sizes();
    let n = s.len();
    // Passing at sieve k = the mass in classes k.. (class k lies below sieve k).
    let at = |k: usize| retained[k..].iter().sum::<f64>().clamp(0.0, 1.0);
    if x >= s[0] {
        return 1.0;
    }
    if x <= s[n - 1] {
        return at(n - 1) * (x / s[n - 1]);
    }
    let k = s.iter().position(|&v| v < x).unwrap_or(n - 1);
    let (hi, lo) = (s[k - 1], s[k]);
    let w = (x / lo).ln() / (hi / lo).ln();
    at(k) + w * (at(k - 1) - at(k))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passing_interpolates_between_sieves() {
        let s = SieveSeries::geometric(8e-3, 2.0, 3).unwrap(); // 8, 4, 2 mm
        let ret = [0.5, 0.3, 0.2]; // 8-4, 4-2, < 2
        assert_eq!(passing_at(&s, &ret, 9e-3), 1.0);
        assert!((passing_at(&s, &ret, 4e-3) - 0.5).abs() < 1e-12);
        assert!((passing_at(&s, &ret, 2e-3) - 0.2).abs() < 1e-12);
        let mid = passing_at(&s, &ret, (8e-3f64 * 4e-3).sqrt());
        assert!((mid - 0.75).abs() < 1e-12, "{mid}");
    }
}
