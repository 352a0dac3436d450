//! Ore particles that break inside the DEM (MODELS.md section 7).
//!
//! # The energy a particle receives
//! Each contact's normal force does work on the approach of the two bodies while they load
//! (`F_n,total x approach speed`, integrated while the overlap grows); a particle takes the
//! share `C_i / (C_i + C_j)` of it, `C = (1 - nu^2) / E` its compliance (a steel ball, four times
//! stiffer than a typical ore, takes a fifth; [`crate::contact::compliance_share`]). A particle
//! loaded through several contacts at once (squeezed between a ball and the shell, or between
//! a drop weight and the anvil) adds its shares of all of them. A **loading episode** lasts
//! while at least one of the particle's contacts is loading; when it ends (no contact of the
//! particle loads in a step), the energy received divided by the particle's mass is the
//! specific impact energy `E_k` (J/kg) of that impact.
//!
//! # Breakage
//! With [`BreakageCriterion::FractureEnergy`] (the default) the particle breaks when `E_k`
//! reaches its fracture energy, drawn at its size from M-9 .. M-12 (per seed and particle id,
//! [`OreStrength`]); an impact that does not break it lowers its fracture energy by the damage
//! of M-14. With [`BreakageCriterion::SpecificEnergy`] it breaks when `E_k` reaches a fixed
//! threshold, as in JK-style models (no damage).
//!
//! # Progeny
//! A broken particle is replaced, one step after its loading episode ended (after the drift of
//! the next step, so the new particles' forces are evaluated before the kick), by progeny drawn
//! by [`generate_progeny`]: King's t_n (M-3) with t10 from M-1 (JK, `Ecs = E_k / 3600` kWh/t) or
//! M-2 (Tavares, `E_k / E50` with E50 the median fracture energy at the parent's size), or at a
//! fixed nominal `Ecs` ([`T10Energy::Nominal`], for drop-weight tests). t10 is kept inside
//! `[1e-4, 0.9999]` (King's formula needs `0 < t10 < 1`). Mass is conserved exactly: progeny
//! below the cut-off size are tallied as fines ([`BreakageRecord`]) and leave the simulation.
//! The progeny take the parent's velocity and spin (no orbital velocity: the kinetic energy
//! cannot exceed the parent's, since `sum 2/5 m_k r_k^2 <= 2/5 M R^2`). The largest progeny
//! takes the parent's index; a parent broken entirely into fines is removed (the last
//! particle takes its index). The parent's contacts end (their events are logged) and their
//! histories are cleared; the new contacts are built from the new masses and radii.
//!
//! # Overlaps at birth
//! Exact mass and progeny strictly inside the parent cannot both hold (packings fill less than
//! the volume), so progeny may overlap one another and, after the centre-of-mass shift, poke
//! out of the parent. The rules:
//! 1. Each body the parent touched (a particle or a wall, normal `n` from the parent towards it,
//!    overlap `delta`) bounds the progeny by the half-space `(c - x_0) . n + r <= R - delta`;
//!    a progeny beyond it is moved back along `-n` (exact for planes and for sphere partners, to
//!    second order for the concave shell).
//! 2. Any pair of particles of which one is newborn and which overlap at birth does not interact
//!    until the two first separate (siblings, and the rare overlaps with other neighbours): no
//!    elastic energy appears at a breakage event.
//! 3. A newborn still overlapping a wall after rule 1 is moved out of it along the wall normal.
//!
//! So kinetic plus elastic energy never jumps up at breakage; the parent's elastic contact
//! energy at the moment of breakage is lost with it (it went into the fracture). The fines
//! take their kinetic and gravitational energy out of the simulation
//! ([`BreakageCounts::fines_energy_j`]): with the potential energy's zero at a mill's axis,
//! above the charge, the world's energy rises when fines leave, by that much and no more.
//!
//! In a periodic drum ([`crate::walls::Drum::periodic`]) the rules see the partners through
//! the slice's boundary: rule 1 bounds the progeny by the nearest image of each body the
//! parent touched, and rule 2 finds the overlapping pairs through the boundary.

use std::collections::BTreeSet;

use comminute_breakage::fracture::FractureEnergyDistribution;
use comminute_breakage::t10::{JkT10, TavaresT10};
use comminute_core::{CoreError, Material};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{DemError, Result};
use crate::neighbor::reorder;
use crate::progeny::{Progeny, ProgenySpec, generate_progeny};
use crate::strength::{ImpactOutcome, OreStrength, particle_rng};

/// The t10 model of the progeny.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum T10Model {
    /// JK drop-weight model M-1, `t10 = A (1 - exp(-b Ecs))`, `Ecs` in kWh/t.
    Jk(JkT10),
    /// Tavares model M-2, `t10 = A (1 - exp(-b' E / E50))`.
    Tavares(TavaresT10),
}

/// What decides that a particle breaks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum BreakageCriterion {
    /// The specific impact energy reaches the particle's fracture energy (M-9 .. M-12, lowered by
    /// damage M-14).
    #[default]
    FractureEnergy,
    /// The specific impact energy reaches a fixed threshold (J/kg); no damage.
    SpecificEnergy {
        /// Threshold (J/kg).
        threshold_j_kg: f64,
    },
}

/// The energy at which t10 is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum T10Energy {
    /// The specific energy the particle received in the breaking impact.
    #[default]
    Received,
    /// A fixed specific comminution energy (kWh/t), e.g. the nominal `Ecs` of a drop-weight test.
    Nominal {
        /// `Ecs` (kWh/t).
        ecs_kwh_t: f64,
    },
}

/// How one particle material breaks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OreSpec {
    /// Fracture-energy distribution (M-9 .. M-12) and damage parameter `gamma` (M-14).
    pub material: Material,
    /// t10 of the progeny.
    pub t10: T10Model,
    /// King's alpha (M-3).
    pub alpha: f64,
    /// Breakage criterion.
    pub criterion: BreakageCriterion,
}

/// Breakage settings of a world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BreakageSpec {
    /// By particle material index: how it breaks, or `None` for unbreakable media.
    pub ores: Vec<Option<OreSpec>>,
    /// `share[mi][mj]`: the fraction of a contact's loading work that a particle of material `mi`
    /// takes against one of material `mj` (`share[mi][mj] + share[mj][mi] = 1`).
    pub share: Vec<Vec<f64>>,
    /// `wall_share[mi]`: the same against the walls.
    pub wall_share: Vec<f64>,
    /// Progeny finer than this are tallied as fines (m).
    pub cutoff_diameter_m: f64,
    /// Progeny size classes per factor of 2 ([`ProgenySpec::classes_per_octave`]).
    pub classes_per_octave: usize,
    /// Placement tries per progeny ([`ProgenySpec::placement_tries`]).
    pub placement_tries: usize,
    /// Seed of the strengths and progeny.
    pub seed: u64,
    /// Energy of the t10 evaluation.
    pub t10_energy: T10Energy,
}

pub(crate) fn invalid(m: String) -> DemError {
    DemError::Invalid(CoreError::InsufficientData(m))
}

impl BreakageSpec {
    /// Checks the settings for a world of `n_materials` particle materials.
    pub fn validate(&self, n_materials: usize) -> Result<()> {
        let n = n_materials;
        if self.ores.len() != n || self.share.len() != n || self.wall_share.len() != n {
            return Err(invalid(format!("breakage settings need {n} materials (ores, shares, wall shares)")));
        }
        for (i, row) in self.share.iter().enumerate() {
            if row.len() != n {
                return Err(invalid(format!("breakage share table row {i} has {} entries, not {n}", row.len())));
            }
            for (j, &s) in row.iter().enumerate() {
                if !(0.0..=1.0).contains(&s) || (s + self.share[j][i] - 1.0).abs() > 1e-9 {
                    return Err(invalid(format!(
                        "energy shares of materials {i} and {j} must lie in [0, 1] and sum to 1 ({s}, {})",
                        self.share[j][i]
                    )));
                }
            }
        }
        for &s in &self.wall_share {
            if !(0.0..=1.0).contains(&s) {
                return Err(invalid(format!("energy share against the walls must lie in [0, 1], not {s}")));
            }
        }
        comminute_core::error::positive("progeny cut-off diameter (m)", self.cutoff_diameter_m)?;
        crate::progeny::check_counts(self.classes_per_octave, self.placement_tries)?;
        if let T10Energy::Nominal { ecs_kwh_t } = self.t10_energy {
            comminute_core::error::positive("nominal Ecs (kWh/t)", ecs_kwh_t)?;
        }
        for (k, ore) in self.ores.iter().enumerate() {
            let Some(o) = ore else { continue };
            let what = |s: &str| format!("material {k} ({}): {s}", o.material.name);
            o.material.validate().map_err(DemError::Invalid)?;
            comminute_core::error::positive(&what("King's alpha"), o.alpha)?;
            comminute_core::error::positive(&what("damage gamma"), o.material.gamma_damage)?;
            match o.t10 {
                T10Model::Jk(m) => {
                    JkT10::new(m.a_pct, m.b_t_per_kwh).map_err(|e| invalid(what(&e.to_string())))?;
                }
                T10Model::Tavares(m) => {
                    TavaresT10::new(m.a_pct, m.b_prime).map_err(|e| invalid(what(&e.to_string())))?;
                }
            }
            if let BreakageCriterion::SpecificEnergy { threshold_j_kg } = o.criterion {
                comminute_core::error::positive(&what("breakage threshold (J/kg)"), threshold_j_kg)?;
            }
        }
        Ok(())
    }
}

/// One breakage event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BreakageRecord {
    /// Time of the replacement (s).
    pub time_s: f64,
    /// Identity of the parent (unique in the run; the first particles get their index).
    pub particle_id: u64,
    /// Material index of the parent.
    pub material: u32,
    /// Diameter of the parent (m).
    pub parent_diameter_m: f64,
    /// Mass of the parent (kg).
    pub parent_mass_kg: f64,
    /// Specific energy of the breaking impact (J/kg).
    pub specific_energy_j_kg: f64,
    /// t10 of the progeny (fraction).
    pub t10: f64,
    /// King's alpha of the progeny.
    pub alpha: f64,
    /// Progeny spheres created.
    pub n_progeny: u32,
    /// Mass tallied as fines, below the cut-off (kg).
    pub fines_mass_kg: f64,
    /// The cut-off size of the fines (m).
    pub cutoff_diameter_m: f64,
}

impl BreakageRecord {
    /// Fraction of this event's fines finer than `x_m` (King's curve below the cut-off).
    pub fn fines_fraction_finer(&self, x_m: f64) -> f64 {
        Progeny::fines_fraction_finer(&self.progeny_spec(), x_m)
    }

    fn progeny_spec(&self) -> ProgenySpec {
        ProgenySpec {
            parent_diameter_m: self.parent_diameter_m,
            density_kg_m3: 1.0,
            t10: self.t10,
            alpha: self.alpha,
            cutoff_diameter_m: self.cutoff_diameter_m,
            classes_per_octave: 1,
            placement_tries: 1,
        }
    }
}

/// Counters of the breakage model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BreakageCounts {
    /// Loading episodes of ore particles evaluated.
    pub impacts: u64,
    /// Of which broke the particle.
    pub broken: u64,
    /// Progeny spheres created.
    pub progeny: u64,
    /// Pairs that started without interaction (overlapping at birth).
    pub excluded_pairs: u64,
    /// Newborn particles moved out of a wall.
    pub wall_pushes: u64,
    /// Wall-clock time spent replacing broken particles (s; for benchmarks, not deterministic).
    #[serde(default)]
    pub apply_s: f64,
    /// With [`World::check_breakage_energy`](crate::world::WorldState::check_breakage_energy): the largest change of the world's kinetic +
    /// gravitational + elastic energy across the replacement of the particles broken in one
    /// step, the energy the fines took out of the simulation counted as kept
    /// ([`BreakageCounts::fines_energy_j`]) (J); it must not be positive (up to rounding).
    #[serde(default)]
    pub max_energy_jump_j: Option<f64>,
    /// Kinetic plus gravitational energy that the fines took out of the simulation (J): each
    /// event's fines mass at the parent's velocity and centre (the world's energy, zero at the
    /// origin, falls by this when fines leave: by a negative amount for fines below the
    /// origin, as in a mill whose axis is the origin).
    #[serde(default)]
    pub fines_energy_j: f64,
}

/// A particle receives the loading energy `e` (J) of a contact into its loading episode
/// (breakable particles only), added up over the steps of the episode ([`end_episode`]).
#[inline]
pub(crate) fn receive(episode_j: &mut f64, loaded: &mut bool, breakable: bool, e: f64) {
    if breakable && e > 0.0 {
        *episode_j += e;
        *loaded = true;
    }
}

/// At the end of a step: a particle's loading episode goes on if it was loaded in the step
/// (the flag is reset), or ends, giving its specific energy (J/kg; its energy is reset).
#[inline]
pub(crate) fn end_episode(episode_j: &mut f64, loaded: &mut bool, mass_kg: f64) -> Option<f64> {
    if *loaded {
        *loaded = false;
        None
    } else if *episode_j > 0.0 {
        let e = *episode_j / mass_kg;
        *episode_j = 0.0;
        Some(e)
    } else {
        None
    }
}

/// What the force loop's sums read to book the loading energy of the contacts to the
/// particles (see [`receive`]).
pub(crate) struct BreakageShares<'a> {
    pub strength: &'a [Option<OreStrength>],
    pub share: &'a [Vec<f64>],
    pub wall_share: &'a [f64],
}

/// Breakage state of a world (per particle, aligned with the particle arrays).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct BreakageState {
    pub spec: BreakageSpec,
    /// Strength of each particle (`None`: unbreakable material).
    pub strength: Vec<Option<OreStrength>>,
    /// Identity of each particle.
    pub id: Vec<u64>,
    pub next_id: u64,
    /// Energy received in the current loading episode (J).
    pub episode_j: Vec<f64>,
    /// Whether the particle was loaded in this step.
    pub loaded: Vec<bool>,
    /// Ended episodes waiting for evaluation: (particle, specific energy J/kg).
    pub pending: Vec<(u32, f64)>,
    /// Pairs that do not interact until they separate.
    pub excluded: BTreeSet<(u32, u32)>,
    pub records: Vec<BreakageRecord>,
    pub counts: BreakageCounts,
    /// Measure the energy jump of every replacement (costs a full energy sum per breakage step).
    #[serde(default)]
    pub check_energy: bool,
}

impl BreakageState {
    pub fn new(spec: BreakageSpec) -> Self {
        Self {
            spec,
            strength: Vec::new(),
            id: Vec::new(),
            next_id: 0,
            episode_j: Vec::new(),
            loaded: Vec::new(),
            pending: Vec::new(),
            excluded: BTreeSet::new(),
            records: Vec::new(),
            counts: BreakageCounts::default(),
            check_energy: false,
        }
    }

    /// Adds the per-particle state of a new particle (material `m`, diameter `d`).
    pub fn push(&mut self, m: u32, d: f64) -> Result<()> {
        let id = self.next_id;
        self.next_id += 1;
        let s = match self.spec.ores.get(m as usize).and_then(|o| o.as_ref()) {
            Some(o) => Some(OreStrength::draw(&o.material, d, self.spec.seed, id)?),
            None => None,
        };
        self.strength.push(s);
        self.id.push(id);
        self.episode_j.push(0.0);
        self.loaded.push(false);
        Ok(())
    }

    pub fn swap_remove(&mut self, i: usize) {
        self.strength.swap_remove(i);
        self.id.swap_remove(i);
        self.episode_j.swap_remove(i);
        self.loaded.swap_remove(i);
    }

    /// Puts the state of particle `order[k]` at `k`, and renames the excluded pairs, as
    /// [`World::sort_particles`](crate::world::WorldState::sort_particles) renumbers the particles (see [`BreakageState::rename_excluded`]).
    pub fn renumber(&mut self, order: &[usize], keep: impl Fn((u32, u32)) -> bool, new: impl Fn(u32) -> u32) {
        debug_assert!(self.pending.is_empty());
        reorder(&mut self.strength, order);
        reorder(&mut self.id, order);
        reorder(&mut self.episode_j, order);
        reorder(&mut self.loaded, order);
        self.rename_excluded(keep, new);
    }

    /// Renames the particles of the excluded pairs (`new`), dropping the pairs `keep` refuses.
    pub fn rename_excluded(&mut self, keep: impl Fn((u32, u32)) -> bool, new: impl Fn(u32) -> u32) {
        self.excluded = self
            .excluded
            .iter()
            .filter(|p| keep(**p))
            .map(|&(p, q)| {
                let (p, q) = (new(p), new(q));
                (p.min(q), p.max(q))
            })
            .collect();
    }

    /// t10 (fraction) of a parent of material `m`, diameter `d`, broken at `e_k` (J/kg).
    pub fn t10(&self, ore: &OreSpec, d: f64, e_k: f64) -> Result<f64> {
        let pct = match (self.spec.t10_energy, ore.t10) {
            (T10Energy::Nominal { ecs_kwh_t }, T10Model::Jk(m)) => m.t10_pct(ecs_kwh_t),
            (T10Energy::Received, T10Model::Jk(m)) => m.t10_pct(e_k / 3600.0),
            (energy, T10Model::Tavares(m)) => {
                let e50 = FractureEnergyDistribution::for_class(&ore.material, d)
                    .map_err(|e| invalid(format!("median fracture energy at {d} m: {e}")))?
                    .median();
                let e = match energy {
                    T10Energy::Nominal { ecs_kwh_t } => ecs_kwh_t * 3600.0,
                    T10Energy::Received => e_k,
                };
                m.t10_pct(e / e50)
            }
        };
        Ok((pct / 100.0).clamp(1e-4, 0.9999))
    }

    /// Decides the outcome of an impact of particle `i`; `true` when it breaks.
    pub fn impact(&mut self, i: usize, e_k: f64, material: u32) -> Result<bool> {
        let Some(ore) = self.spec.ores.get(material as usize).and_then(|o| o.as_ref()) else { return Ok(false) };
        let (criterion, gamma) = (ore.criterion, ore.material.gamma_damage);
        let Some(s) = self.strength[i].as_mut() else { return Ok(false) };
        self.counts.impacts += 1;
        let broken = match criterion {
            BreakageCriterion::FractureEnergy => matches!(s.impact(e_k, gamma)?, ImpactOutcome::Broken),
            BreakageCriterion::SpecificEnergy { threshold_j_kg } => e_k >= threshold_j_kg,
        };
        if broken {
            self.counts.broken += 1;
        }
        Ok(broken)
    }

    /// Draws the progeny of particle `i`.
    pub fn progeny(&self, i: usize, material: u32, d: f64, density: f64, e_k: f64) -> Result<(Progeny, f64, f64)> {
        let ore = self.spec.ores[material as usize]
            .as_ref()
            .ok_or_else(|| invalid("an unbreakable particle broke".into()))?;
        let t10 = self.t10(ore, d, e_k)?;
        let spec = ProgenySpec {
            parent_diameter_m: d,
            density_kg_m3: density,
            t10,
            alpha: ore.alpha,
            cutoff_diameter_m: self.spec.cutoff_diameter_m,
            classes_per_octave: self.spec.classes_per_octave,
            placement_tries: self.spec.placement_tries,
        };
        if d <= self.spec.cutoff_diameter_m {
            let m0 = spec.parent_mass_kg();
            return Ok((
                Progeny {
                    diameters_m: Vec::new(),
                    offsets_m: Vec::new(),
                    fines_mass_kg: m0,
                    parent_mass_kg: m0,
                    overlapping: 0,
                },
                t10,
                ore.alpha,
            ));
        }
        // The progeny stream: the seed and the parent's identity, apart from the strength stream.
        let mut rng = particle_rng(self.spec.seed ^ 0x5EED_0FB1_2EA4_A6C3, self.id[i]);
        Ok((generate_progeny(&spec, &mut rng)?, t10, ore.alpha))
    }
}

/// A half-space bounding the progeny: `(c - x0) . n + r <= h`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bound {
    pub n: DVec3,
    pub h: f64,
}

/// Moves an offset `c` (from the parent's centre) of a sphere of radius `r` inside the bounds.
pub(crate) fn apply_bounds(mut c: DVec3, r: f64, bounds: &[Bound]) -> DVec3 {
    for _ in 0..2 {
        for b in bounds {
            let s = c.dot(b.n) + r - b.h;
            if s > 0.0 {
                c -= b.n * s;
            }
        }
    }
    c
}

/// Mass distribution of the ore in a world: particles plus the fines tally.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OreProduct {
    /// Sieve sizes (m), as given.
    pub sieves_m: Vec<f64>,
    /// Mass fraction of the ore finer than each sieve (a sphere of diameter `d` passes `x` when
    /// `d <= x`; the fines of each event are spread below its cut-off as King's curve is).
    pub passing: Vec<f64>,
    /// Ore mass in particles (kg).
    pub particle_mass_kg: f64,
    /// Ore mass tallied as fines (kg).
    pub fines_mass_kg: f64,
    /// Ore particles.
    pub particles: usize,
}
