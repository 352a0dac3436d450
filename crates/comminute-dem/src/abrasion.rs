//! A DEM of the JKMRC tumbling (abrasion) test, to calibrate the surface-breakage fraction per
//! stressing event `kappa` of the mechanistic model (MODELS.md M-40a).
//!
//! The test tumbles about 3 kg of -55+38 mm rocks dry for 10 minutes at 70 % of the critical
//! speed (critical from the drum diameter alone, `N_c = 42.3 / sqrt(D)` rpm: 53.6 rpm in the
//! 305 mm drum) in a 305 x 305 mm drum with four lifter bars; its abrasion parameter `t_a` is a
//! tenth of the product's t10. If a rock loses the fraction `kappa` of its mass at each stressing
//! event and takes part in `N_T` events during the test, `(1 - kappa)^N_T = 1 - t_a / 10`, so
//! `kappa = -ln(1 - t_a / 10) / N_T` ([`kappa_from_ta`]).
//!
//! [`run_abrasion_test`] runs the test as a mill ([`crate::mill`]): the rocks are spheres of the
//! geometric mean of the size range (45.7 mm for -55+38 mm) and of the material's density, as
//! many as make the charge's mass (rounded to the nearest rock); the drum is steel. The stressing
//! events are the collision events of the mill spectrum (M-39: one contact from first touch to
//! separation, its normal damping loss as its energy), counted per rock: a rock-rock event counts
//! for both rocks, a rock-wall event for its rock. `N_T` is the mean count per rock above each
//! cut-off over the measuring window, scaled to the test's duration; its standard error comes
//! from the spread of the counts between equal sub-windows (batch means).

use serde::Serialize;

use crate::contact::{ElasticMaterial, RollingModel};
use crate::error::{DemError, Result};
use crate::events::{CollisionEvent, CollisionKind};
use crate::mill::{Liner, MillResult, MillSpec, run_mill};

/// Critical speed (rpm) of a drum of inner diameter `d_m` from the diameter alone, as the
/// tumbling test defines it: `42.3 / sqrt(D)`.
pub fn drum_critical_rpm(d_m: f64) -> f64 {
    42.3 / d_m.sqrt()
}

/// Number of sub-windows of the measuring window for the batch-means standard error of `N_T`.
pub const BATCHES: usize = 10;

/// The tumbling test as simulated. Defaults: the JKMRC test as described in MODELS.md M-40a
/// (305 x 305 mm steel drum, four square bars 6 x 6 mm, 70 % of the drum's critical speed, 3 kg of
/// -55+38 mm rocks, 10 min), rocks with the elastic values assumed for the ores (see
/// [`AbrasionTestSpec::assumed_rock`]), a 60 s measuring window scaled to the 10 min.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AbrasionTestSpec {
    /// Inner diameter of the drum (m).
    pub drum_diameter_m: f64,
    /// Inner length of the drum (m).
    pub drum_length_m: f64,
    /// The liner: bars along the full length (the test's four lifters) or smooth.
    pub liner: Liner,
    /// Speed as a fraction of the drum's critical speed [`drum_critical_rpm`].
    pub speed_fraction: f64,
    /// Mass of the charge (kg).
    pub charge_mass_kg: f64,
    /// Size range of the rocks (m), lower and upper sieve.
    pub rock_size_range_m: (f64, f64),
    /// The rocks' material (density: the ore's).
    pub rock: ElasticMaterial,
    /// The drum's material.
    pub wall: ElasticMaterial,
    /// Coefficient of restitution (rock-rock and rock-wall).
    pub restitution: f64,
    /// Static friction coefficient.
    pub mu_s: f64,
    /// Rolling friction coefficient.
    pub mu_r: f64,
    /// Rolling friction model.
    pub rolling: RollingModel,
    /// Duration of the test the counts are scaled to (s).
    pub test_duration_s: f64,
    /// Simulated measuring window (s).
    pub window_s: f64,
    /// Warm-up at speed before measuring (revolutions).
    pub warmup_revolutions: f64,
    /// Cut-offs at which `N_T` is counted (J), increasing.
    pub cutoffs_j: Vec<f64>,
    /// Threads of the DEM (results do not depend on it).
    pub threads: usize,
}

impl AbrasionTestSpec {
    /// The elastic values assumed for an ore rock of density `density_kg_m3` (the paper gives
    /// none): Young's modulus 50 GPa, Poisson's ratio 0.25 (typical of hard crystalline rock).
    pub fn assumed_rock(density_kg_m3: f64) -> ElasticMaterial {
        ElasticMaterial { young_pa: 50e9, poisson: 0.25, density_kg_m3 }
    }

    /// The standard test for rocks of density `density_kg_m3`, with the contact values assumed
    /// for ore on ore and on steel: restitution 0.5, static friction 0.5, rolling friction 0.1
    /// (EDEM's model, as the mill DEM of the mechanistic model), a steel drum of 210 GPa.
    pub fn standard(density_kg_m3: f64) -> Self {
        Self {
            drum_diameter_m: 0.305,
            drum_length_m: 0.305,
            liner: Liner::SquareLifters { count: 4, height_m: 0.006, width_m: 0.006 },
            speed_fraction: 0.70,
            charge_mass_kg: 3.0,
            rock_size_range_m: (0.038, 0.055),
            rock: Self::assumed_rock(density_kg_m3),
            wall: ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 },
            restitution: 0.5,
            mu_s: 0.5,
            mu_r: 0.1,
            rolling: RollingModel::Edem,
            test_duration_s: 600.0,
            window_s: 60.0,
            warmup_revolutions: 2.0,
            cutoffs_j: vec![1e-4, 1e-3, 1e-2],
            threads: 1,
        }
    }

    /// Diameter of the rock spheres (m): the geometric mean of the size range.
    pub fn rock_diameter_m(&self) -> f64 {
        (self.rock_size_range_m.0 * self.rock_size_range_m.1).sqrt()
    }

    /// Mass of one rock (kg).
    pub fn rock_mass_kg(&self) -> f64 {
        self.rock.density_kg_m3 * std::f64::consts::PI / 6.0 * self.rock_diameter_m().powi(3)
    }

    /// Number of rocks: the charge mass over a rock's, rounded to the nearest (at least 1).
    pub fn rock_count(&self) -> usize {
        (self.charge_mass_kg / self.rock_mass_kg()).round().max(1.0) as usize
    }

    /// Drum speed (rpm).
    pub fn rpm(&self) -> f64 {
        self.speed_fraction * drum_critical_rpm(self.drum_diameter_m)
    }

    /// Revolutions of the drum in the test.
    pub fn test_revolutions(&self) -> f64 {
        self.rpm() * self.test_duration_s / 60.0
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| DemError::Invalid(comminute_core::CoreError::InsufficientData(m));
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(bad(format!("{name} must be positive, got {v}"))) }
        };
        pos("drum diameter", self.drum_diameter_m)?;
        pos("drum length", self.drum_length_m)?;
        pos("charge mass", self.charge_mass_kg)?;
        pos("test duration", self.test_duration_s)?;
        pos("measuring window", self.window_s)?;
        let (lo, hi) = self.rock_size_range_m;
        pos("lower rock size", lo)?;
        if !(hi.is_finite() && hi > lo) {
            return Err(bad(format!("the rock size range must be lower < upper, got {lo} .. {hi} m")));
        }
        if !(self.speed_fraction > 0.0 && self.speed_fraction < 1.0) {
            return Err(bad(format!(
                "the speed must lie between 0 and 1 of the critical speed, got {}",
                self.speed_fraction
            )));
        }
        if self.rock_diameter_m() >= 0.5 * self.drum_diameter_m {
            return Err(bad(format!(
                "rocks of {:.1} mm do not tumble in a drum of {:.0} mm",
                self.rock_diameter_m() * 1e3,
                self.drum_diameter_m * 1e3
            )));
        }
        if self.cutoffs_j.is_empty() || self.cutoffs_j.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
            return Err(bad("the cut-offs must be positive energies (J)".into()));
        }
        if self.cutoffs_j.windows(2).any(|w| w[1] <= w[0]) {
            return Err(bad("the cut-offs must increase".into()));
        }
        let rocks = self.rock_count();
        if rocks > 10_000 {
            return Err(bad(format!(
                "{rocks} rocks of {:.2} mm: a tumbling test has tens of rocks",
                self.rock_diameter_m() * 1e3
            )));
        }
        Ok(())
    }

    /// The mill that runs the test: the drum, the rocks as its balls (their count through the
    /// filling), the drum's speed through the mill's critical speed (which takes `D - d`).
    pub fn mill_spec(&self) -> Result<MillSpec> {
        self.validate()?;
        let d = self.rock_diameter_m();
        let v_rock = std::f64::consts::PI / 6.0 * d.powi(3);
        let bed_porosity = 0.4;
        let v_drum = std::f64::consts::PI * (0.5 * self.drum_diameter_m).powi(2) * self.drum_length_m;
        let filling = self.rock_count() as f64 * v_rock / ((1.0 - bed_porosity) * v_drum);
        let mut spec = MillSpec {
            diameter_m: self.drum_diameter_m,
            length_m: self.drum_length_m,
            filling,
            bed_porosity,
            ball_diameter_m: d,
            liner: self.liner,
            ball: self.rock,
            wall: self.wall,
            restitution: self.restitution,
            mu_s: self.mu_s,
            mu_r: self.mu_r,
            rolling: self.rolling,
            warmup_revolutions: self.warmup_revolutions,
            cutoff_j: self.cutoffs_j[0],
            threads: self.threads,
            ..MillSpec::default()
        };
        // The mill's critical speed uses D - d; the test's uses D.
        spec.speed_fraction = self.rpm() / spec.critical_rpm();
        spec.measure_revolutions = self.window_s * self.rpm() / 60.0;
        debug_assert_eq!(spec.ball_count(), self.rock_count());
        Ok(spec)
    }
}

/// `N_T` and `kappa` at one cut-off.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StressingEvents {
    /// The cut-off (J): events with a normal damping loss at or above it count.
    pub cutoff_j: f64,
    /// Stressing events per rock in the test, `N_T` (the mean over the rocks, scaled to the
    /// test's duration).
    pub n_t: f64,
    /// Standard error of `n_t` from the batch means of [`BATCHES`] sub-windows.
    pub n_t_std_error: f64,
    /// The fewest and the most events of one rock in the window, scaled to the test.
    pub n_t_rock_range: (f64, f64),
    /// Share of the counted rock events that are rock-wall events.
    pub wall_share: f64,
    /// Median energy of the counted events (J).
    pub median_energy_j: f64,
}

/// What the simulated test gave.
#[derive(Debug, Clone, Serialize)]
pub struct AbrasionResult {
    /// The test as simulated.
    pub spec: AbrasionTestSpec,
    /// Rocks in the drum.
    pub n_rocks: usize,
    /// Diameter of a rock sphere (m).
    pub rock_diameter_m: f64,
    /// Mass of a rock (kg).
    pub rock_mass_kg: f64,
    /// Drum speed (rpm).
    pub rpm: f64,
    /// Drum revolutions in the test.
    pub test_revolutions: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// `N_T` at each cut-off.
    pub events: Vec<StressingEvents>,
    /// Torque power of the drum (W).
    pub power_w: f64,
    /// The mill run (spectrum, powers, toe and shoulder).
    pub mill: MillResult,
}

impl AbrasionResult {
    /// `N_T` at the cut-off `cutoff_j` (one of the spec's), if counted.
    pub fn n_t_at(&self, cutoff_j: f64) -> Option<f64> {
        self.events.iter().find(|e| e.cutoff_j == cutoff_j).map(|e| e.n_t)
    }
}

/// The surface-breakage fraction per stressing event from the tumbling test's `t_a` and the
/// stressing events per rock `n_t` (M-40a): `kappa = -ln(1 - t_a / 10) / N_T`. Errors: `t_a` not
/// in `[0, 10)` or `n_t` not positive.
pub fn kappa_from_ta(ta: f64, n_t: f64) -> Result<f64> {
    if !(ta.is_finite() && (0.0..10.0).contains(&ta)) {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "the tumbling test's t_a must lie in [0, 10) (t10 / 10, %), got {ta}"
        ))));
    }
    if !(n_t.is_finite() && n_t > 0.0) {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "the stressing events per rock N_T must be positive, got {n_t}"
        ))));
    }
    Ok(comminute_core::material::kappa_from_tumbling(ta, n_t))
}

/// Counts, for each rock (ids `0 .. n_rocks`) and each of `batches` equal sub-windows of
/// `[t0, t1)`, the events at or above `cutoff_j` that it takes part in (by the time the event
/// ended): `counts[batch][rock]`. A rock-rock event counts for both rocks, a rock-wall event for
/// its rock. Also returns the number of rock-wall participations and the energies counted.
pub fn count_events(
    events: &[CollisionEvent],
    n_rocks: usize,
    cutoff_j: f64,
    (t0, t1): (f64, f64),
    batches: usize,
) -> (Vec<Vec<u64>>, u64, Vec<f64>) {
    let batches = batches.max(1);
    let mut counts = vec![vec![0u64; n_rocks]; batches];
    let mut wall = 0u64;
    let mut energies = Vec::new();
    let span = t1 - t0;
    for e in events {
        if e.e_normal_j < cutoff_j || e.t_end_s < t0 || e.t_end_s >= t1 {
            continue;
        }
        let b = (((e.t_end_s - t0) / span * batches as f64) as usize).min(batches - 1);
        energies.push(e.e_normal_j);
        let i = e.i as usize;
        if i < n_rocks {
            counts[b][i] += 1;
        }
        match e.kind {
            CollisionKind::BallBall => {
                let j = e.j as usize;
                if j < n_rocks {
                    counts[b][j] += 1;
                }
            }
            CollisionKind::BallWall => wall += 1,
        }
    }
    (counts, wall, energies)
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The stressing-event statistics of one cut-off from the per-batch, per-rock counts of a
/// window of `window_s` seconds, scaled to `test_s`.
pub fn stressing_events(
    counts: &[Vec<u64>],
    wall: u64,
    energies: &mut [f64],
    cutoff_j: f64,
    window_s: f64,
    test_s: f64,
) -> StressingEvents {
    let batches = counts.len().max(1) as f64;
    let n_rocks = counts.first().map_or(0, Vec::len).max(1) as f64;
    let scale_window = test_s / window_s;
    let per_rock: Vec<f64> = (0..n_rocks as usize)
        .map(|r| counts.iter().map(|b| b.get(r).copied().unwrap_or(0) as f64).sum::<f64>() * scale_window)
        .collect();
    let total: f64 = per_rock.iter().sum::<f64>() / scale_window;
    let n_t = per_rock.iter().sum::<f64>() / n_rocks;
    // Batch means: each batch's mean count per rock, scaled to the test.
    let scale_batch = test_s / (window_s / batches);
    let means: Vec<f64> = counts.iter().map(|b| b.iter().sum::<u64>() as f64 / n_rocks * scale_batch).collect();
    let mean = means.iter().sum::<f64>() / batches;
    let var =
        if means.len() > 1 { means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (batches - 1.0) } else { 0.0 };
    let lo = per_rock.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = per_rock.iter().copied().fold(0.0, f64::max);
    StressingEvents {
        cutoff_j,
        n_t,
        n_t_std_error: (var / batches).sqrt(),
        n_t_rock_range: (if lo.is_finite() { lo } else { 0.0 }, hi),
        wall_share: if total > 0.0 { wall as f64 / total } else { 0.0 },
        median_energy_j: median(energies),
    }
}

/// Runs the simulated tumbling test: the mill of [`AbrasionTestSpec::mill_spec`] settles, warms
/// up and measures `window_s`; the rocks' events are counted at each cut-off and scaled to the
/// test's duration. `progress(fraction)` as for [`run_mill`].
pub fn run_abrasion_test(spec: &AbrasionTestSpec, progress: &mut dyn crate::Progress) -> Result<AbrasionResult> {
    let mill_spec = spec.mill_spec()?;
    let n_rocks = spec.rock_count();
    let mill = run_mill(&mill_spec, progress)?;
    let t1 = mill.simulated_s;
    let t0 = t1 - mill.measured_s;
    let events = spec
        .cutoffs_j
        .iter()
        .map(|&c| {
            let (counts, wall, mut energies) = count_events(&mill.events, n_rocks, c, (t0, t1), BATCHES);
            stressing_events(&counts, wall, &mut energies, c, mill.measured_s, spec.test_duration_s)
        })
        .collect();
    Ok(AbrasionResult {
        spec: spec.clone(),
        n_rocks,
        rock_diameter_m: spec.rock_diameter_m(),
        rock_mass_kg: spec.rock_mass_kg(),
        rpm: spec.rpm(),
        test_revolutions: spec.test_revolutions(),
        dt_s: mill.dt_s,
        events,
        power_w: mill.power_torque_w,
        mill,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: CollisionKind, i: u32, j: u32, t: f64, e: f64) -> CollisionEvent {
        CollisionEvent {
            kind,
            i,
            j,
            t_start_s: t - 1e-4,
            t_end_s: t,
            e_normal_j: e,
            e_tangential_j: 0.0,
            max_overlap_m: 0.0,
            impact_speed_m_s: 0.0,
            e_loading_j: 0.0,
        }
    }

    #[test]
    fn the_standard_test() {
        let s = AbrasionTestSpec::standard(2930.0);
        // 45.7 mm rocks of 146 g: 3 kg is 21 rocks; 53.6 rpm, 536 revolutions.
        assert!((s.rock_diameter_m() - 0.045716).abs() < 1e-5);
        assert!((s.rock_mass_kg() - 0.146584).abs() < 1e-5, "{}", s.rock_mass_kg());
        assert_eq!(s.rock_count(), 20);
        assert!((s.rpm() - 53.61).abs() < 0.01, "{}", s.rpm());
        assert!((s.test_revolutions() - 536.1).abs() < 0.1);
        let m = s.mill_spec().unwrap();
        assert_eq!(m.ball_count(), 20);
        assert!((m.omega() * 60.0 / std::f64::consts::TAU - s.rpm()).abs() < 1e-9);
        let dense = AbrasionTestSpec::standard(4350.0);
        assert_eq!(dense.rock_count(), 14);
    }

    #[test]
    fn kappa_of_the_test() {
        // Copper ore, t_a = 0.45: 4.6 % of the mass lost over N_T events.
        let k = kappa_from_ta(0.45, 5000.0).unwrap();
        assert!((k - 9.20886e-6).abs() < 1e-10, "{k}");
        assert!((1.0 - k).powf(5000.0) - (1.0 - 0.045) < 1e-6);
        assert!(kappa_from_ta(10.0, 1.0).is_err());
        assert!(kappa_from_ta(-0.1, 1.0).is_err());
        assert!(kappa_from_ta(1.0, 0.0).is_err());
    }

    #[test]
    fn events_count_for_each_rock_they_touch() {
        let events = vec![
            ev(CollisionKind::BallBall, 0, 1, 0.5, 2e-4),
            ev(CollisionKind::BallWall, 2, 0, 1.5, 5e-4),
            ev(CollisionKind::BallWall, 2, 1, 1.6, 5e-5), // below the cut-off
            ev(CollisionKind::BallBall, 1, 2, 2.5, 1e-3), // after the window
            ev(CollisionKind::BallBall, 1, 2, 0.2, 1e-3), // before it
        ];
        let (counts, wall, mut e) = count_events(&events, 3, 1e-4, (0.4, 2.4), 2);
        assert_eq!(counts, vec![vec![1, 1, 0], vec![0, 0, 1]]);
        assert_eq!(wall, 1);
        let s = stressing_events(&counts, wall, &mut e, 1e-4, 2.0, 600.0);
        // 3 participations over 3 rocks in 2 s: one per rock per 2 s, 300 in 600 s.
        assert!((s.n_t - 300.0).abs() < 1e-9);
        assert!((s.wall_share - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.n_t_rock_range, (300.0, 300.0));
        assert!((s.median_energy_j - 3.5e-4).abs() < 1e-15);
        // Batch means 2/3 and 1/3 per rock per second, scaled: 400 and 200; standard error 100.
        assert!((s.n_t_std_error - 100.0).abs() < 1e-9, "{}", s.n_t_std_error);
    }

    #[test]
    fn refuses_bad_tests() {
        let mut s = AbrasionTestSpec::standard(2930.0);
        s.speed_fraction = 1.2;
        assert!(s.mill_spec().is_err());
        let mut s = AbrasionTestSpec::standard(2930.0);
        s.rock_size_range_m = (0.05, 0.04);
        assert!(s.mill_spec().is_err());
        let mut s = AbrasionTestSpec::standard(2930.0);
        s.charge_mass_kg = 1e6;
        assert!(s.mill_spec().is_err());
        let mut s = AbrasionTestSpec::standard(2930.0);
        s.cutoffs_j = vec![1e-3, 1e-4];
        assert!(s.mill_spec().is_err());
    }

    #[test]
    fn a_short_test_counts_events() {
        // One second of the standard test: the rocks tumble and take part in events.
        let mut s = AbrasionTestSpec::standard(2930.0);
        s.window_s = 1.0;
        s.warmup_revolutions = 1.0;
        let r = run_abrasion_test(&s, &mut |_| {}).unwrap();
        assert_eq!(r.n_rocks, 20);
        let n = &r.events;
        assert_eq!(n.len(), 3);
        assert!(n[0].n_t > 100.0, "{:?}", n[0]);
        assert!(n[0].n_t >= n[1].n_t && n[1].n_t >= n[2].n_t, "{n:?}");
        assert!(r.power_w > 0.0);
    }
}
