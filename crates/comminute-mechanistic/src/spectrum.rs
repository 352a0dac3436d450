//! The collision environment of a mill: collision frequencies and energy spectra per collision
//! type (M-39), discretised into impact bins for the mechanistic model (M-40).
//!
//! A [`CollisionType`] is one kind of collision (ball-ball, ball-wall) with its frequency
//! `omega_k` (events per second above the spectrum's cut-off), its discretised spectrum (bins of
//! energy `E_b` (J) with probability `p_b`, summing to 1) and its contact geometry for capture
//! (M-42: radius of curvature `K_g` and elastic stiffness `K_e`).
//!
//! # Discretisation
//!
//! * From event energies (a DEM run, [`CollisionType::from_samples`]): the energies above the
//!   cut-off are binned on a logarithmic grid with `bins_per_decade` bins per decade, starting at
//!   the cut-off; each bin carries the fraction of events in it and sits at the **mean energy of
//!   its events**, so the binned spectrum keeps both the event count and the energy dissipated
//!   (`omega sum p_b E_b` is the dissipation rate above the cut-off, exactly).
//! * From a cumulative distribution (`energy_j, cumulative_fraction` rows, as other DEM codes
//!   report it, [`CollisionType::from_cdf`]): each interval between two rows becomes one bin with
//!   the probability `F_k - F_{k-1}`, placed at the mean energy of a log-uniform density on the
//!   interval, `(E_k - E_{k-1}) / ln(E_k / E_{k-1})`; a positive first value `F_0` is a bin at
//!   `E_0`. When the table is coarse, [`CollisionType::from_cdf_refined`] first interpolates
//!   `F` linearly in `ln E` onto `bins_per_decade` sub-intervals per decade.

use comminute_breakage::special::norm_inv;
use comminute_core::CoreError;
use comminute_core::error::positive;
use serde::{Deserialize, Serialize};

use crate::error::{MechError, Result};

/// `n` collision energies (J) that sample a lognormal spectrum of median `median_j` (J) and
/// log-spread `log_spread` deterministically, at the quantiles `(k + 1/2) / n`: a synthetic
/// collision environment for studies, benchmarks and tests when no DEM spectrum is at hand.
pub fn lognormal_energies(median_j: f64, log_spread: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| median_j * (log_spread * norm_inv((k as f64 + 0.5) / n as f64)).exp()).collect()
}

/// Elastic stiffness `K = Y / (1 - nu^2)` (Pa) of a body of Young's modulus `young_pa` and
/// Poisson ratio `poisson`.
pub fn plane_strain_modulus(young_pa: f64, poisson: f64) -> f64 {
    young_pa / (1.0 - poisson * poisson)
}

/// Young's modulus (Pa) of real steel, the default for capture (M-42).
pub const STEEL_YOUNG_PA: f64 = 210e9;
/// Poisson ratio of steel.
pub const STEEL_POISSON: f64 = 0.3;

/// Contact geometry and stiffness of one collision type, for the capture model (M-42).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactGeometry {
    /// Effective radius of curvature `K_g = r1 r2 / (r1 + r2)` (m).
    pub k_g_m: f64,
    /// Effective stiffness `K_e = K1 K2 / (K1 + K2)`, `K = Y / (1 - nu^2)` (Pa).
    pub k_e_pa: f64,
}

impl ContactGeometry {
    /// Two balls of diameter `ball_d_m` of real steel: `K_g = R / 2`, `K_e = K_steel / 2`.
    pub fn steel_ball_ball(ball_d_m: f64) -> Self {
        let k = plane_strain_modulus(STEEL_YOUNG_PA, STEEL_POISSON);
        Self { k_g_m: 0.25 * ball_d_m, k_e_pa: 0.5 * k }
    }

    /// A ball of diameter `ball_d_m` on a flat steel wall: `K_g = R`, `K_e = K_steel / 2`.
    pub fn steel_ball_wall(ball_d_m: f64) -> Self {
        let k = plane_strain_modulus(STEEL_YOUNG_PA, STEEL_POISSON);
        Self { k_g_m: 0.5 * ball_d_m, k_e_pa: 0.5 * k }
    }

    /// Geometry from two radii of curvature (m; `f64::INFINITY` for a flat wall) and the Young's
    /// moduli (Pa) and Poisson ratios of the two bodies.
    pub fn from_bodies(r1_m: f64, r2_m: f64, young1_pa: f64, nu1: f64, young2_pa: f64, nu2: f64) -> Result<Self> {
        positive("radius of curvature 1", r1_m)?;
        if r2_m.is_nan() || r2_m <= 0.0 {
            return Err(CoreError::NotPositive { what: "radius of curvature 2".into(), value: r2_m }.into());
        }
        positive("Young's modulus 1", young1_pa)?;
        positive("Young's modulus 2", young2_pa)?;
        for (what, nu) in [("Poisson ratio 1", nu1), ("Poisson ratio 2", nu2)] {
            if !(-1.0 < nu && nu < 0.5) {
                return Err(CoreError::OutOfRange { what: what.into(), value: nu, min: -1.0, max: 0.5 }.into());
            }
        }
        let k_g = if r2_m.is_infinite() { r1_m } else { r1_m * r2_m / (r1_m + r2_m) };
        let (k1, k2) = (plane_strain_modulus(young1_pa, nu1), plane_strain_modulus(young2_pa, nu2));
        Ok(Self { k_g_m: k_g, k_e_pa: k1 * k2 / (k1 + k2) })
    }
}

/// One bin of a discretised spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnergyBin {
    /// Collision energy of the bin (J).
    pub energy_j: f64,
    /// Fraction of the collisions in the bin.
    pub probability: f64,
}

/// One collision type: frequency, discretised spectrum, contact geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollisionType {
    /// Name (`ball-ball`, `ball-wall`, ...).
    pub name: String,
    /// Collisions per second above the cut-off (1/s).
    pub frequency_per_s: f64,
    /// Bins of the spectrum, increasing energy, probabilities summing to 1.
    pub bins: Vec<EnergyBin>,
    /// Contact geometry for capture.
    pub geometry: ContactGeometry,
}

fn check_frequency(frequency_per_s: f64) -> Result<()> {
    comminute_core::error::finite("collision frequency (1/s)", frequency_per_s)?;
    if frequency_per_s < 0.0 {
        return Err(CoreError::OutOfRange {
            what: "collision frequency (1/s)".into(),
            value: frequency_per_s,
            min: 0.0,
            max: f64::MAX,
        }
        .into());
    }
    Ok(())
}

impl CollisionType {
    /// Bins the collision energies `energies_j` (J) of events above `cutoff_j` on a log grid
    /// with `bins_per_decade` bins per decade from the cut-off; each bin sits at the mean energy
    /// of its events (see the module documentation). Energies below the cut-off are ignored;
    /// `frequency_per_s` is the frequency of the events above it. A NaN or negative energy is
    /// an error; no energy above the cut-off with a positive frequency is an error.
    pub fn from_samples(
        name: &str,
        energies_j: &[f64],
        cutoff_j: f64,
        frequency_per_s: f64,
        bins_per_decade: usize,
        geometry: ContactGeometry,
    ) -> Result<Self> {
        positive("spectrum cut-off (J)", cutoff_j)?;
        check_frequency(frequency_per_s)?;
        if bins_per_decade == 0 {
            return Err(MechError::Spectrum("bins_per_decade must be at least 1".into()));
        }
        let mut sum = Vec::<(f64, usize)>::new();
        let mut total = 0usize;
        for (k, &e) in energies_j.iter().enumerate() {
            if !e.is_finite() || e < 0.0 {
                return Err(MechError::Spectrum(format!(
                    "{name}: energy [{}] = {e} J is not a finite non-negative number",
                    k + 1
                )));
            }
            if e < cutoff_j {
                continue;
            }
            let b = ((e / cutoff_j).log10() * bins_per_decade as f64).floor().max(0.0) as usize;
            if b >= sum.len() {
                sum.resize(b + 1, (0.0, 0));
            }
            sum[b].0 += e;
            sum[b].1 += 1;
            total += 1;
        }
        if total == 0 {
            if frequency_per_s > 0.0 {
                return Err(MechError::Spectrum(format!(
                    "{name}: no collision energy at or above the cut-off {cutoff_j} J, but a frequency of {frequency_per_s} /s"
                )));
            }
            return Ok(Self { name: name.into(), frequency_per_s: 0.0, bins: Vec::new(), geometry });
        }
        let bins = sum
            .into_iter()
            .filter(|&(_, c)| c > 0)
            .map(|(s, c)| EnergyBin { energy_j: s / c as f64, probability: c as f64 / total as f64 })
            .collect();
        Ok(Self { name: name.into(), frequency_per_s, bins, geometry })
    }

    /// A spectrum from a cumulative distribution: `energy_j` (J, strictly increasing, positive)
    /// and `cumulative` (fraction of collisions with energy at or below it, non-decreasing, in
    /// [0, 1], the last equal to 1 within 1e-6). See the module documentation for the bins.
    pub fn from_cdf(
        name: &str,
        energy_j: &[f64],
        cumulative: &[f64],
        frequency_per_s: f64,
        geometry: ContactGeometry,
    ) -> Result<Self> {
        Self::from_cdf_refined(name, energy_j, cumulative, frequency_per_s, 0, geometry)
    }

    /// [`from_cdf`](Self::from_cdf), with the table first refined to `bins_per_decade`
    /// sub-intervals per decade (linear interpolation of `F` in `ln E`; 0 = no refinement).
    pub fn from_cdf_refined(
        name: &str,
        energy_j: &[f64],
        cumulative: &[f64],
        frequency_per_s: f64,
        bins_per_decade: usize,
        geometry: ContactGeometry,
    ) -> Result<Self> {
        check_frequency(frequency_per_s)?;
        let n = energy_j.len();
        if cumulative.len() != n {
            return Err(CoreError::LengthMismatch {
                what: format!("{name}: cumulative fractions (one per energy)"),
                expected: n,
                got: cumulative.len(),
            }
            .into());
        }
        if n == 0 {
            return Err(MechError::Spectrum(format!("{name}: the cumulative distribution has no rows")));
        }
        for k in 0..n {
            let (e, f) = (energy_j[k], cumulative[k]);
            if !(e.is_finite() && e > 0.0) {
                return Err(MechError::Spectrum(format!(
                    "{name}: energy_j of row {} = {e} is not a positive number",
                    k + 1
                )));
            }
            if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
                return Err(MechError::Spectrum(format!(
                    "{name}: cumulative_fraction of row {} = {f} is not in [0, 1]",
                    k + 1
                )));
            }
            if k > 0 && e <= energy_j[k - 1] {
                return Err(MechError::Spectrum(format!(
                    "{name}: energies must increase strictly: row {} ({e} J) follows {} J",
                    k + 1,
                    energy_j[k - 1]
                )));
            }
            if k > 0 && f < cumulative[k - 1] {
                return Err(MechError::Spectrum(format!(
                    "{name}: the cumulative fraction decreases at row {} ({f} after {})",
                    k + 1,
                    cumulative[k - 1]
                )));
            }
        }
        if (cumulative[n - 1] - 1.0).abs() > 1e-6 {
            return Err(MechError::Spectrum(format!(
                "{name}: the cumulative distribution must end at 1, got {}",
                cumulative[n - 1]
            )));
        }
        // Optional refinement, linear in ln E.
        let (e, f): (Vec<f64>, Vec<f64>) = if bins_per_decade > 0 {
            let mut e2 = vec![energy_j[0]];
            let mut f2 = vec![cumulative[0]];
            for k in 1..n {
                let decades = (energy_j[k] / energy_j[k - 1]).log10();
                let m = ((decades * bins_per_decade as f64).ceil() as usize).max(1);
                for s in 1..=m {
                    let u = s as f64 / m as f64;
                    e2.push(energy_j[k - 1] * (energy_j[k] / energy_j[k - 1]).powf(u));
                    f2.push(cumulative[k - 1] + u * (cumulative[k] - cumulative[k - 1]));
                }
            }
            (e2, f2)
        } else {
            (energy_j.to_vec(), cumulative.to_vec())
        };
        let mut bins = Vec::new();
        if f[0] > 0.0 {
            bins.push(EnergyBin { energy_j: e[0], probability: f[0] });
        }
        for k in 1..e.len() {
            let p = f[k] - f[k - 1];
            if p > 0.0 {
                let mean = (e[k] - e[k - 1]) / (e[k] / e[k - 1]).ln();
                bins.push(EnergyBin { energy_j: mean, probability: p });
            }
        }
        let total: f64 = bins.iter().map(|b| b.probability).sum();
        for b in &mut bins {
            b.probability /= total;
        }
        Ok(Self { name: name.into(), frequency_per_s, bins, geometry })
    }

    /// Mean collision energy of the binned spectrum (J).
    pub fn mean_energy_j(&self) -> f64 {
        self.bins.iter().map(|b| b.energy_j * b.probability).sum()
    }

    /// Median collision energy of the binned spectrum (J): the first bin where the cumulative
    /// probability reaches 1/2 (`None` for an empty spectrum).
    pub fn median_energy_j(&self) -> Option<f64> {
        let mut c = 0.0;
        for b in &self.bins {
            c += b.probability;
            if c >= 0.5 {
                return Some(b.energy_j);
            }
        }
        self.bins.last().map(|b| b.energy_j)
    }

    /// Energy dissipated per second by this type's collisions above the cut-off (W).
    pub fn power_w(&self) -> f64 {
        self.frequency_per_s * self.mean_energy_j()
    }
}

/// The collision environment of a mill: all its collision types.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollisionEnvironment {
    /// The collision types (typically ball-ball and ball-wall).
    pub types: Vec<CollisionType>,
}

impl CollisionEnvironment {
    /// Validated environment: at least one type with a positive frequency and bins.
    pub fn new(types: Vec<CollisionType>) -> Result<Self> {
        if !types.iter().any(|t| t.frequency_per_s > 0.0 && !t.bins.is_empty()) {
            return Err(MechError::Spectrum("no collision type has collisions above the cut-off".into()));
        }
        for t in &types {
            positive(&format!("{}: K_g (m)", t.name), t.geometry.k_g_m)?;
            positive(&format!("{}: K_e (Pa)", t.name), t.geometry.k_e_pa)?;
            let s: f64 = t.bins.iter().map(|b| b.probability).sum();
            if !t.bins.is_empty() && (s - 1.0).abs() > 1e-9 {
                return Err(MechError::Spectrum(format!("{}: bin probabilities sum to {s}, not 1", t.name)));
            }
            for b in &t.bins {
                if !(b.energy_j.is_finite() && b.energy_j > 0.0 && b.probability >= 0.0) {
                    return Err(MechError::Spectrum(format!("{}: invalid bin {b:?}", t.name)));
                }
            }
        }
        Ok(Self { types })
    }

    /// Total collision frequency (1/s).
    pub fn frequency_per_s(&self) -> f64 {
        self.types.iter().map(|t| t.frequency_per_s).sum()
    }

    /// Median collision energy over all types, weighted by frequency (J).
    pub fn median_energy_j(&self) -> Option<f64> {
        let mut all: Vec<(f64, f64)> = self
            .types
            .iter()
            .flat_map(|t| t.bins.iter().map(move |b| (b.energy_j, b.probability * t.frequency_per_s)))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = all.iter().map(|x| x.1).sum();
        let mut c = 0.0;
        for (e, w) in &all {
            c += w;
            if c >= 0.5 * total {
                return Some(*e);
            }
        }
        None
    }

    /// Dissipation rate above the cut-off, all types (W).
    pub fn power_w(&self) -> f64 {
        self.types.iter().map(|t| t.power_w()).sum()
    }

    /// Total number of bins.
    pub fn n_bins(&self) -> usize {
        self.types.iter().map(|t| t.bins.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geo() -> ContactGeometry {
        ContactGeometry::steel_ball_ball(0.025)
    }

    #[test]
    fn samples_keep_count_and_energy() {
        let e: Vec<f64> = (0..1000).map(|k| 1e-4 * (1.0 + k as f64 * 0.37)).chain([5e-5, 2e-5]).collect();
        let t = CollisionType::from_samples("bb", &e, 1e-4, 100.0, 10, geo()).unwrap();
        let above: Vec<f64> = e.iter().copied().filter(|&x| x >= 1e-4).collect();
        let mean = above.iter().sum::<f64>() / above.len() as f64;
        assert!((t.mean_energy_j() - mean).abs() < 1e-15 * mean.max(1.0) * 10.0);
        let p: f64 = t.bins.iter().map(|b| b.probability).sum();
        assert!((p - 1.0).abs() < 1e-14);
        assert!(t.bins.windows(2).all(|w| w[0].energy_j < w[1].energy_j));
        assert!((t.power_w() - 100.0 * mean).abs() < 1e-9);
    }

    #[test]
    fn cdf_bins_use_log_uniform_means() {
        let t = CollisionType::from_cdf("bw", &[1e-4, 1e-3, 1e-2], &[0.0, 0.8, 1.0], 10.0, geo()).unwrap();
        assert_eq!(t.bins.len(), 2);
        assert!((t.bins[0].probability - 0.8).abs() < 1e-15);
        let m0 = (1e-3 - 1e-4) / 10f64.ln();
        assert!((t.bins[0].energy_j - m0).abs() < 1e-18);
        // Refinement keeps the probability of each original interval.
        let r = CollisionType::from_cdf_refined("bw", &[1e-4, 1e-3, 1e-2], &[0.0, 0.8, 1.0], 10.0, 5, geo()).unwrap();
        assert_eq!(r.bins.len(), 10);
        let p: f64 = r.bins[..5].iter().map(|b| b.probability).sum();
        assert!((p - 0.8).abs() < 1e-14);
    }

    #[test]
    fn bad_tables_are_errors() {
        assert!(CollisionType::from_cdf("x", &[1e-4, 1e-4], &[0.5, 1.0], 1.0, geo()).is_err());
        assert!(CollisionType::from_cdf("x", &[1e-4, 1e-3], &[0.5, 0.4], 1.0, geo()).is_err());
        assert!(CollisionType::from_cdf("x", &[1e-4, 1e-3], &[0.5, 0.9], 1.0, geo()).is_err());
        assert!(CollisionType::from_cdf("x", &[-1e-4, 1e-3], &[0.5, 1.0], 1.0, geo()).is_err());
        assert!(CollisionType::from_cdf("x", &[1e-4, 1e-3], &[f64::NAN, 1.0], 1.0, geo()).is_err());
        assert!(CollisionType::from_samples("x", &[f64::NAN], 1e-4, 1.0, 10, geo()).is_err());
        assert!(CollisionType::from_samples("x", &[1e-5], 1e-4, 1.0, 10, geo()).is_err());
        assert!(CollisionType::from_samples("x", &[1e-3], 1e-4, -1.0, 10, geo()).is_err());
    }

    #[test]
    fn steel_geometry() {
        let g = ContactGeometry::steel_ball_ball(0.025);
        assert!((g.k_g_m - 0.00625).abs() < 1e-15);
        assert!((g.k_e_pa - 0.5 * 210e9 / 0.91).abs() < 1.0);
        let h = ContactGeometry::from_bodies(0.0125, f64::INFINITY, 210e9, 0.3, 210e9, 0.3).unwrap();
        assert_eq!(h, ContactGeometry::steel_ball_wall(0.025));
    }
}
