//! Strength of ore particles in DEM with breakage (MODELS.md section 7): each particle gets a
//! mass-specific fracture energy drawn from its material's distribution at its size (M-9 ..
//! M-12), deterministically from a seed and the particle's identity (so results do not depend
//! on the order or thread in which particles are created), and an impact that does not break it
//! weakens it by damage (M-14).

use comminute_breakage::fracture::{FractureEnergyDistribution, damage};
use comminute_core::Material;
use comminute_core::error::positive;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// The strength state of one ore particle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OreStrength {
    /// Current mass-specific fracture energy (J/kg), lowered by damage.
    pub fracture_energy_j_kg: f64,
    /// The fracture energy it was born with (J/kg).
    pub initial_fracture_energy_j_kg: f64,
    /// Impacts survived so far.
    pub impacts_survived: u32,
}

/// What an impact did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum ImpactOutcome {
    /// The specific energy reached the fracture energy: the particle breaks.
    Broken,
    /// It survived, weakened by the damage `d` (M-14) to `fracture_energy_j_kg`.
    Damaged {
        /// Damage of this impact, `0 <= D < 1`.
        d: f64,
        /// The new fracture energy (J/kg).
        fracture_energy_j_kg: f64,
    },
}

/// A random stream for one particle: the seed and the particle's identity (any 64-bit id that is
/// unique in the run, e.g. a creation counter) mixed by SplitMix64, so that every particle's
/// strength is reproducible whatever the order of creation.
pub fn particle_rng(seed: u64, particle_id: u64) -> Xoshiro256PlusPlus {
    let mut z = seed ^ particle_id.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    Xoshiro256PlusPlus::seed_from_u64(z)
}

impl OreStrength {
    /// A particle of size `d_m` (m) of `material`, its fracture energy drawn from M-9 .. M-12
    /// (mass-specific, the material's size effects) with the stream of `particle_rng`.
    pub fn draw(material: &Material, d_m: f64, seed: u64, particle_id: u64) -> Result<Self> {
        let dist = FractureEnergyDistribution::for_class(material, d_m)
            .map_err(|e| crate::error::DemError::Insertion(format!("fracture energy of a {d_m} m particle: {e}")))?;
        let mut rng = particle_rng(seed, particle_id);
        // u in (0, 1): never exactly 0 (an infinitely weak particle).
        let u = (rng.random::<f64>() + 0.5 / (1u64 << 53) as f64).min(1.0 - 1e-16);
        let e = dist.quantile(u);
        Ok(Self { fracture_energy_j_kg: e, initial_fracture_energy_j_kg: e, impacts_survived: 0 })
    }

    /// An impact delivering the mass-specific energy `e_j_kg` (J/kg) to the particle: it breaks
    /// when `e_j_kg >= fracture energy`; otherwise its fracture energy becomes `E (1 - D)` with
    /// `D` from M-14 at `e_j_kg / E` and the damage parameter `gamma`.
    pub fn impact(&mut self, e_j_kg: f64, gamma: f64) -> Result<ImpactOutcome> {
        positive("damage parameter gamma", gamma)?;
        if !(e_j_kg.is_finite() && e_j_kg >= 0.0) {
            return Err(
                comminute_core::CoreError::NotFinite { what: "specific impact energy".into(), value: e_j_kg }.into()
            );
        }
        if e_j_kg >= self.fracture_energy_j_kg {
            return Ok(ImpactOutcome::Broken);
        }
        let d = damage(e_j_kg / self.fracture_energy_j_kg, gamma);
        self.fracture_energy_j_kg *= 1.0 - d;
        self.impacts_survived += 1;
        Ok(ImpactOutcome::Damaged { d, fracture_energy_j_kg: self.fracture_energy_j_kg })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use comminute_core::material::builtin_material;

    #[test]
    fn drawn_energies_follow_the_material_distribution() {
        let m = builtin_material("copper_ore").unwrap();
        let d = 5e-3;
        let dist = FractureEnergyDistribution::for_class(&m, d).unwrap();
        let mut e: Vec<f64> =
            (0..4000).map(|k| OreStrength::draw(&m, d, 42, k).unwrap().fracture_energy_j_kg).collect();
        e.sort_by(f64::total_cmp);
        // Kolmogorov-Smirnov distance against M-9; the 1 % critical value for n = 4000 is 0.026.
        let n = e.len() as f64;
        let ks = e
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let f = dist.cdf(x);
                (f - k as f64 / n).abs().max((f - (k + 1) as f64 / n).abs())
            })
            .fold(0.0, f64::max);
        assert!(ks < 0.026, "KS = {ks}");
        // Reproducible per particle, whatever the order.
        assert_eq!(OreStrength::draw(&m, d, 42, 17).unwrap(), OreStrength::draw(&m, d, 42, 17).unwrap());
        assert_ne!(OreStrength::draw(&m, d, 42, 17).unwrap(), OreStrength::draw(&m, d, 43, 17).unwrap());
    }

    #[test]
    fn damage_follows_m14_and_repeated_sub_critical_impacts_break() {
        let mut s =
            OreStrength { fracture_energy_j_kg: 100.0, initial_fracture_energy_j_kg: 100.0, impacts_survived: 0 };
        // MODELS.md M-14: gamma = 5, E_k / E = 0.5 -> D = 0.120615.
        match s.impact(50.0, 5.0).unwrap() {
            ImpactOutcome::Damaged { d, fracture_energy_j_kg } => {
                assert!((d - 0.120615).abs() < 1e-6, "{d}");
                assert!((fracture_energy_j_kg - 100.0 * (1.0 - d)).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        // A far sub-critical impact breaks nothing and barely weakens.
        let before = s.fracture_energy_j_kg;
        assert!(matches!(s.impact(1e-3, 5.0).unwrap(), ImpactOutcome::Damaged { .. }));
        assert!(s.fracture_energy_j_kg > before * (1.0 - 1e-9));
        // Repeated impacts at 60 % of the original strength break it after a few.
        let mut n = 0;
        while let ImpactOutcome::Damaged { .. } = s.impact(60.0, 5.0).unwrap() {
            n += 1;
            assert!(n < 100, "never broke");
        }
        assert!(n >= 1, "broke at the first impact");
        assert!(s.impact(-1.0, 5.0).is_err());
    }
}
