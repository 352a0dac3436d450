//! Progeny of a broken particle for DEM with breakage (MODELS.md section 7): sphere sizes whose
//! mass distribution follows King's t-family (M-3), exact mass conservation with the progeny
//! below a cut-off kept as a tallied fines mass, and placement inside the parent's volume.
//!
//! # Sizes
//! The progeny's cumulative mass fraction finer than `x` is King's `P(x) = t_n(t10, alpha)` at
//! `n = D / x` (`D` the parent's diameter; `P(D) = 1`, `P -> 0` as `x -> 0`). Between `D` and the
//! cut-off the sizes are cut into classes of ratio `2^(1 / classes_per_octave)`; class `k` gets the
//! mass `M [P(x_k) - P(x_{k+1})]` in expectation: its budget is the mass not yet placed times
//! `[P(x_k) - P(x_{k+1})] / P(x_k)`, the share King's curve gives the class of everything finer
//! than its top (so that a coarse piece drawn above its expectation leaves proportionally less
//! to all finer classes, and less below it more; the expected mass left at class `k` is
//! `M P(x_k)`). The class is filled with spheres whose diameters are drawn inside it by number
//! from King's curve (on 8 sub-intervals) while the next one fits the budget; the sphere that
//! does not fit is placed with probability (budget left) / (its mass), unless the spheres would
//! then outweigh the parent. The fines mass is `M` minus the spheres' masses, so mass is
//! conserved to rounding. The progeny's mass distribution follows `P` in expectation, even in
//! the coarse classes that hold less than one sphere's mass per event (a single parent's t_2
//! of King's curve, ~5 % coarser than D/2, is below the 12.5 % of one D/2 sphere), and each
//! event's distribution below its coarsest pieces has King's shape.
//!
//! # Placement
//! Spheres are placed from the largest down at random points of the parent's volume where they
//! fit inside the parent (`|c| <= R - r`), avoiding overlaps with the siblings placed so far for a
//! number of tries (the largest [`MAX_CHECKED`] only; smaller ones are placed unchecked); after
//! that a sphere may overlap its siblings. The caller must not let
//! siblings exert contact forces on one another until they first separate (the rule of
//! MODELS.md section 7: exact mass and progeny strictly inside the parent cannot both hold, since
//! packings fill less than the whole volume). Finally the positions are shifted so that the
//! progeny's centre of mass is the parent's centre (then the progeny's linear momentum, with the
//! parent's velocity plus the rigid rotation `omega x r`, equals the parent's).

use comminute_core::CoreError;
use comminute_core::error::{finite, positive};
use glam::DVec3;
use rand::RngExt;
use serde::Serialize;

use crate::error::{DemError, Result};

/// King's cumulative fraction (0..1) of the progeny finer than `x_over_d` times the parent size
/// (M-3): `t_n` at `n = 1 / x_over_d`.
pub fn king_passing(x_over_d: f64, t10: f64, alpha: f64) -> f64 {
    if x_over_d >= 1.0 {
        return 1.0;
    }
    if x_over_d <= 0.0 {
        return 0.0;
    }
    let n = 1.0 / x_over_d;
    let expo = (9.0 / (n - 1.0)).powf(alpha);
    -(expo * (-t10).ln_1p()).exp_m1()
}

/// What breaks and how.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProgenySpec {
    /// Diameter of the parent (m).
    pub parent_diameter_m: f64,
    /// Solid density (kg/m3); the parent's mass is `rho pi D^3 / 6`.
    pub density_kg_m3: f64,
    /// t10 of the breakage event, a fraction in (0, 1).
    pub t10: f64,
    /// King's alpha (M-3).
    pub alpha: f64,
    /// Progeny finer than this are tallied as fines, not spheres (m).
    pub cutoff_diameter_m: f64,
    /// Size classes per factor of 2 in size (4 = the fourth root of 2).
    pub classes_per_octave: usize,
    /// Placement tries per sphere before it may overlap its siblings.
    pub placement_tries: usize,
}

impl ProgenySpec {
    /// Checks the inputs.
    pub fn validate(&self) -> Result<()> {
        positive("parent diameter (m)", self.parent_diameter_m)?;
        positive("density (kg/m3)", self.density_kg_m3)?;
        finite("t10", self.t10)?;
        if !(self.t10 > 0.0 && self.t10 < 1.0) {
            return Err(
                CoreError::OutOfRange { what: "t10 (fraction)".into(), value: self.t10, min: 0.0, max: 1.0 }.into()
            );
        }
        positive("King's alpha", self.alpha)?;
        positive("progeny cut-off diameter (m)", self.cutoff_diameter_m)?;
        if self.cutoff_diameter_m >= self.parent_diameter_m {
            return Err(CoreError::OutOfRange {
                what: "progeny cut-off diameter (must be below the parent's)".into(),
                value: self.cutoff_diameter_m,
                min: 0.0,
                max: self.parent_diameter_m,
            }
            .into());
        }
        check_counts(self.classes_per_octave, self.placement_tries)
    }

    /// Mass of the parent (kg).
    pub fn parent_mass_kg(&self) -> f64 {
        sphere_mass(self.density_kg_m3, self.parent_diameter_m)
    }
}

/// The most progeny classes per octave (`classes_per_octave`): 64 classes per factor of 2 in
/// size is far finer than any sieve series (4 is the default).
pub const MAX_CLASSES_PER_OCTAVE: usize = 64;

/// The most placement tries per progeny sphere (`placement_tries`): each try of the largest
/// [`MAX_CHECKED`] spheres tests the siblings placed so far, so a breakage costs up to
/// `tries x 200^2 / 2` distance tests (20 million at this bound).
pub const MAX_PLACEMENT_TRIES: usize = 1_000;

/// The most progeny spheres of one breakage event: the generation stops with an error beyond it
/// (the count grows as the cube of the parent-to-cut-off size ratio), before the world holds
/// them. The limit of a whole run, [`crate::limits::MAX_PARTICLES`].
pub const MAX_PROGENY: usize = crate::limits::MAX_PARTICLES;

/// Checks the counts of the progeny settings (`classes_per_octave`, `placement_tries`) against
/// their bounds.
pub fn check_counts(classes_per_octave: usize, placement_tries: usize) -> Result<()> {
    if classes_per_octave == 0 || classes_per_octave > MAX_CLASSES_PER_OCTAVE {
        return Err(CoreError::InsufficientData(format!(
            "classes_per_octave = {classes_per_octave}: it must be at least 1 and at most {MAX_CLASSES_PER_OCTAVE}"
        ))
        .into());
    }
    if placement_tries > MAX_PLACEMENT_TRIES {
        return Err(CoreError::InsufficientData(format!(
            "placement_tries = {placement_tries}: at most {MAX_PLACEMENT_TRIES} tries per progeny sphere (each try \
             tests up to {MAX_CHECKED} siblings)"
        ))
        .into());
    }
    Ok(())
}

fn sphere_mass(rho: f64, d: f64) -> f64 {
    rho * std::f64::consts::PI / 6.0 * d * d * d
}

/// The progeny of one breakage event.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Progeny {
    /// Diameters of the progeny spheres (m), largest first.
    pub diameters_m: Vec<f64>,
    /// Centres relative to the parent's centre (m); the mass-weighted mean is zero.
    pub offsets_m: Vec<DVec3>,
    /// Mass below the cut-off, tallied rather than simulated (kg).
    pub fines_mass_kg: f64,
    /// Mass of the parent (kg).
    pub parent_mass_kg: f64,
    /// Number of the checked (largest [`MAX_CHECKED`]) spheres placed overlapping a sibling
    /// after the tries ran out.
    pub overlapping: usize,
}

impl Progeny {
    /// The fraction of the fines finer than `x_m` (m): the fines are taken to be distributed below
    /// the cut-off as King's curve is, `P(x) / P(cut-off)` (for the fines tally per size class).
    pub fn fines_fraction_finer(spec: &ProgenySpec, x_m: f64) -> f64 {
        let p = |x: f64| king_passing(x / spec.parent_diameter_m, spec.t10, spec.alpha);
        if x_m >= spec.cutoff_diameter_m { 1.0 } else { p(x_m) / p(spec.cutoff_diameter_m) }
    }

    /// Masses of the spheres (kg).
    pub fn masses_kg(&self, density_kg_m3: f64) -> Vec<f64> {
        self.diameters_m.iter().map(|&d| sphere_mass(density_kg_m3, d)).collect()
    }
}

/// Draws the progeny of a parent broken with `spec` (see the module documentation).
pub fn generate_progeny<R: rand::Rng + ?Sized>(spec: &ProgenySpec, rng: &mut R) -> Result<Progeny> {
    spec.validate()?;
    let d0 = spec.parent_diameter_m;
    let rho = spec.density_kg_m3;
    let m0 = spec.parent_mass_kg();
    let ratio = 2f64.powf(1.0 / spec.classes_per_octave as f64);
    // Class bounds from D down to the cut-off.
    let mut bounds = vec![d0];
    while *bounds.last().expect("non-empty") / ratio > spec.cutoff_diameter_m {
        let next = bounds.last().expect("non-empty") / ratio;
        bounds.push(next);
    }
    bounds.push(spec.cutoff_diameter_m);
    let passing = |x: f64| king_passing(x / d0, spec.t10, spec.alpha);
    let mut diameters = Vec::new();
    let mut placed_mass = 0.0;
    for w in bounds.windows(2) {
        let (hi, lo) = (w[0], w[1]);
        // The class's share of the mass still to place, as King's curve divides the mass finer
        // than its top: `E[remaining at class k] = M P(x_k)` (by induction), so the class gets
        // `M [P(x_k) - P(x_{k+1})]` in expectation.
        let p_hi = passing(hi);
        if p_hi <= 0.0 {
            break;
        }
        let remaining = m0 - placed_mass;
        let mut budget = remaining * ((p_hi - passing(lo)) / p_hi).clamp(0.0, 1.0);
        // Sizes inside the class follow King's curve by number: sub-interval s (of SUB, equal in
        // ln d) is picked with probability proportional to its mass over its mean sphere mass,
        // then the size is log-uniform inside it.
        let (ln_lo, ln_hi) = (lo.ln(), hi.ln());
        let step = (ln_hi - ln_lo) / SUB as f64;
        let mut cum = [0.0; SUB + 1];
        for k in 0..SUB {
            let (a, b) = ((ln_lo + step * k as f64).exp(), (ln_lo + step * (k + 1) as f64).exp());
            let mid = (a * b).sqrt();
            cum[k + 1] = cum[k] + (passing(b) - passing(a)).max(0.0) / (mid * mid * mid);
        }
        loop {
            let d = if cum[SUB] > 0.0 {
                let u = rng.random::<f64>() * cum[SUB];
                let k = cum[1..].iter().position(|&c| u < c).unwrap_or(SUB - 1);
                (ln_lo + step * (k as f64 + rng.random::<f64>())).exp()
            } else {
                (ln_lo + (ln_hi - ln_lo) * rng.random::<f64>()).exp()
            };
            let m = sphere_mass(rho, d);
            if m <= budget && placed_mass + m <= m0 {
                if diameters.len() >= MAX_PROGENY {
                    return Err(too_many_progeny(spec));
                }
                diameters.push(d);
                placed_mass += m;
                budget -= m;
                continue;
            }
            // The class's last sphere does not fit in its budget: it is placed with probability
            // budget / m, so that the class gets its budget in expectation (unless the spheres
            // would then outweigh the parent).
            if budget > 0.0 && placed_mass + m <= m0 && rng.random::<f64>() * m < budget {
                diameters.push(d);
                placed_mass += m;
            }
            break;
        }
    }
    // Largest first, then place.
    diameters.sort_by(|a, b| b.total_cmp(a));
    let r0 = 0.5 * d0;
    let mut offsets: Vec<DVec3> = Vec::with_capacity(diameters.len());
    let mut overlapping = 0;
    for (k, &d) in diameters.iter().enumerate() {
        let r = 0.5 * d;
        let reach = (r0 - r).max(0.0);
        let mut best = DVec3::ZERO;
        let mut ok = false;
        // Overlap checks against the siblings placed so far, for the largest
        // `MAX_CHECKED` spheres only (the cost grows as the square of their number).
        let tries = if k < MAX_CHECKED { spec.placement_tries.max(1) } else { 1 };
        for _ in 0..tries {
            let c = random_in_ball(rng) * reach;
            if k >= MAX_CHECKED || offsets.iter().zip(&diameters).all(|(o, &ds)| o.distance(c) >= 0.5 * (ds + d)) {
                best = c;
                ok = true;
                break;
            }
            best = c;
        }
        if !ok && k < MAX_CHECKED {
            overlapping += 1;
        }
        offsets.push(best);
    }
    // Centre of mass on the parent's centre.
    let masses: Vec<f64> = diameters.iter().map(|&d| sphere_mass(rho, d)).collect();
    if placed_mass > 0.0 {
        let com = offsets.iter().zip(&masses).fold(DVec3::ZERO, |acc, (o, m)| acc + *o * *m) / placed_mass;
        for o in &mut offsets {
            *o -= com;
        }
    }
    Ok(Progeny {
        diameters_m: diameters,
        offsets_m: offsets,
        fines_mass_kg: m0 - placed_mass,
        parent_mass_kg: m0,
        overlapping,
    })
}

/// The error of a breakage event with more than [`MAX_PROGENY`] progeny.
fn too_many_progeny(spec: &ProgenySpec) -> DemError {
    CoreError::InsufficientData(format!(
        "a parent of {:.4} mm breaks into more than {MAX_PROGENY} progeny spheres down to the cut-off of {:.4} mm \
         (parent / cut-off = {:.1}): raise the cut-off diameter (a lower cutoff_ratio)",
        1e3 * spec.parent_diameter_m,
        1e3 * spec.cutoff_diameter_m,
        spec.parent_diameter_m / spec.cutoff_diameter_m
    ))
    .into()
}

/// Sub-intervals per size class for the sizes' distribution inside the class.
const SUB: usize = 8;

/// Spheres placed with overlap checks (the largest ones); the rest are placed at random points
/// of the parent's volume without checks.
pub const MAX_CHECKED: usize = 200;

/// A point uniformly distributed in the unit ball.
fn random_in_ball<R: rand::Rng + ?Sized>(rng: &mut R) -> DVec3 {
    loop {
        let p = DVec3::new(
            2.0 * rng.random::<f64>() - 1.0,
            2.0 * rng.random::<f64>() - 1.0,
            2.0 * rng.random::<f64>() - 1.0,
        );
        if p.length_squared() <= 1.0 {
            return p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn spec(t10: f64) -> ProgenySpec {
        ProgenySpec {
            parent_diameter_m: 0.02,
            density_kg_m3: 2700.0,
            t10,
            alpha: 0.9,
            cutoff_diameter_m: 1.5e-3,
            classes_per_octave: 4,
            placement_tries: 50,
        }
    }

    #[test]
    fn king_passing_is_t10_at_a_tenth_and_monotone() {
        assert!((king_passing(0.1, 0.2, 0.9) - 0.2).abs() < 1e-15);
        assert_eq!(king_passing(1.0, 0.2, 0.9), 1.0);
        let mut last = 0.0;
        for k in 1..200 {
            let p = king_passing(k as f64 / 200.0, 0.3, 1.1);
            assert!(p >= last);
            last = p;
        }
    }

    #[test]
    fn mass_is_conserved_exactly_over_many_events() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        for k in 0..200 {
            let s = spec(0.05 + 0.9 * (k as f64 / 200.0));
            let p = generate_progeny(&s, &mut rng).unwrap();
            let total: f64 = p.masses_kg(s.density_kg_m3).iter().sum::<f64>() + p.fines_mass_kg;
            assert!((total - p.parent_mass_kg).abs() <= 1e-12 * p.parent_mass_kg, "{total} vs {}", p.parent_mass_kg);
            assert!(p.fines_mass_kg >= 0.0);
            assert!(p.diameters_m.iter().all(|&d| d >= s.cutoff_diameter_m && d <= s.parent_diameter_m));
            // Centre of mass at the parent's centre, every sphere within the parent's extent.
            let m = p.masses_kg(s.density_kg_m3);
            let mt: f64 = m.iter().sum();
            let com = p.offsets_m.iter().zip(&m).fold(DVec3::ZERO, |a, (o, mi)| a + *o * *mi) / mt;
            assert!(com.length() < 1e-12 * s.parent_diameter_m);
        }
    }

    #[test]
    fn progeny_size_distribution_follows_king_over_many_events() {
        // Averaged over events, the mass finer than D/n (spheres + fines) matches King's t_n
        // within 1 % of the mass, at n = 1.5, 2, 4 and 10 (sizes above the cut-off, D/13.3),
        // including the coarse end where one event holds less than one sphere's mass.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let s = spec(0.25);
        let ns = [1.5, 2.0, 4.0, 10.0];
        let mut finer = [0.0; 4];
        let events = 400;
        let mut total = 0.0;
        for _ in 0..events {
            let p = generate_progeny(&s, &mut rng).unwrap();
            let m = p.masses_kg(s.density_kg_m3);
            total += p.parent_mass_kg;
            for (k, &n) in ns.iter().enumerate() {
                let x = s.parent_diameter_m / n;
                finer[k] += p.fines_mass_kg
                    + p.diameters_m.iter().zip(&m).filter(|(d, _)| **d < x).map(|(_, mi)| mi).sum::<f64>();
            }
        }
        for (k, &n) in ns.iter().enumerate() {
            let got = finer[k] / total;
            let want = king_passing(1.0 / n, s.t10, s.alpha);
            eprintln!("t_{n}: progeny {got:.4}, King {want:.4}");
            assert!((got - want).abs() < 0.01, "t_{n}: {got} vs King {want}");
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for s in [
            ProgenySpec { t10: 0.0, ..spec(0.2) },
            ProgenySpec { t10: 1.2, ..spec(0.2) },
            ProgenySpec { cutoff_diameter_m: 0.03, ..spec(0.2) },
            ProgenySpec { alpha: f64::NAN, ..spec(0.2) },
            ProgenySpec { classes_per_octave: 0, ..spec(0.2) },
        ] {
            assert!(generate_progeny(&s, &mut rng).is_err(), "{s:?}");
        }
    }
}
