//! Verification of the mechanistic model (issue 5's "done when" list): mass conservation, no
//! breakage under weak collisions, complete breakage above E_max with the product equal to the
//! breakage function, damage breaking particles under repeated sub-critical impacts, and
//! convergence under halved step sizes.

#![allow(clippy::needless_range_loop)]

use comminute_breakage::energy::beta_family;
use comminute_breakage::matrix::BreakageMatrix;
use comminute_breakage::t10::TavaresT10;
use comminute_core::material::builtin_material;
use comminute_core::{Material, SieveSeries, SizeDistribution};
use comminute_mechanistic::capture::capture;
use comminute_mechanistic::spectrum::lognormal_energies;
use comminute_mechanistic::{
    BedCompression, CollisionEnvironment, CollisionType, ContactGeometry, Discretisation, MechanisticModel,
    ModelOptions,
};
use proptest::prelude::*;

/// A lab-mill-like environment: ball-ball and ball-wall spectra with a median near 0.5 mJ and
/// a long tail, 13,000 + 5,000 collisions per second above 0.1 mJ.
fn lab_environment(bins_per_decade: usize) -> CollisionEnvironment {
    let bb_e = lognormal_energies(4e-4, 1.6, 4000);
    let bw_e = lognormal_energies(5e-4, 1.8, 4000);
    let bb = CollisionType::from_samples(
        "ball-ball",
        &bb_e,
        1e-4,
        13000.0,
        bins_per_decade,
        ContactGeometry::steel_ball_ball(0.025),
    )
    .unwrap();
    let bw = CollisionType::from_samples(
        "ball-wall",
        &bw_e,
        1e-4,
        5000.0,
        bins_per_decade,
        ContactGeometry::steel_ball_wall(0.025),
    )
    .unwrap();
    CollisionEnvironment::new(vec![bb, bw]).unwrap()
}

fn single_energy(e_j: f64, freq: f64) -> CollisionEnvironment {
    let t =
        CollisionType::from_cdf("ball-ball", &[e_j], &[1.0], freq, ContactGeometry::steel_ball_ball(0.025)).unwrap();
    CollisionEnvironment::new(vec![t]).unwrap()
}

fn sieves(n: usize) -> SieveSeries {
    SieveSeries::geometric(7.9e-3, 2f64.sqrt(), n).unwrap()
}

fn copper() -> Material {
    builtin_material("copper_ore").unwrap()
}

fn mono(n: usize, i: usize) -> Vec<f64> {
    let mut f = vec![0.0; n];
    f[i] = 1.0;
    f
}

fn fast() -> ModelOptions {
    ModelOptions {
        discretisation: Discretisation { nodes_per_sigma: 4.0, t10_nodes: 24, rtol: 1e-5, ..Discretisation::default() },
        ..ModelOptions::default()
    }
}

#[test]
fn mass_is_conserved_to_1e_10() {
    let n = 14;
    let model =
        MechanisticModel::new(&copper(), sieves(n), &lab_environment(10), 4.47, &ModelOptions::default()).unwrap();
    let r = model.simulate(&mono(n, 0), &[0.0, 60.0, 600.0, 1800.0]).unwrap();
    for w in &r.retained {
        let s: f64 = w.iter().sum();
        assert!((s - 1.0).abs() < 1e-10, "sum = {s}");
        // Runge-Kutta may undershoot an emptied class by about the absolute tolerance.
        assert!(w.iter().all(|&v| v > -1e-9), "{w:?}");
    }
    // Something happened, and the product got finer over time.
    assert!(r.retained[3][0] < r.retained[1][0] && r.retained[3][0] < 0.9, "{:?}", r.retained[3]);
    assert!(r.retained[3][n - 1] > r.retained[1][n - 1]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    #[test]
    fn mass_is_conserved_for_any_feed(raw in proptest::collection::vec(0.0f64..1.0, 8), mat in 0usize..6) {
        let s: f64 = raw.iter().sum::<f64>() + 1e-9;
        let feed: Vec<f64> = raw.iter().map(|v| v / s).collect();
        let rest = 1.0 - feed.iter().sum::<f64>();
        let mut feed = feed;
        feed[7] += rest;
        let m = comminute_core::material::builtin_materials()[mat].clone();
        let model = MechanisticModel::new(&m, sieves(8), &lab_environment(6), 3.0, &fast()).unwrap();
        let r = model.simulate(&feed, &[0.0, 300.0, 900.0]).unwrap();
        for w in &r.retained {
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-10);
        }
        // Nothing gets coarser: the cumulative mass finer than each sieve never decreases.
        let fine = |w: &Vec<f64>, i: usize| w[i..].iter().sum::<f64>();
        for i in 1..8 {
            prop_assert!(fine(&r.retained[2], i) >= fine(&r.retained[0], i) - 1e-9);
        }
    }
}

#[test]
fn no_breakage_when_collisions_are_far_below_the_weakest_particle() {
    // 1 uJ collisions: specific energies ~1e-3 of the median fracture energy, 7+ sigma below.
    let n = 10;
    let opts = ModelOptions { surface_breakage: false, ..ModelOptions::default() };
    let model = MechanisticModel::new(&copper(), sieves(n), &single_energy(1e-6, 2e4), 4.47, &opts).unwrap();
    let r = model.simulate(&mono(n, 0), &[0.0, 1800.0]).unwrap();
    assert!((r.retained[1][0] - 1.0).abs() < 1e-9, "{:?}", r.retained[1]);
    // With surface breakage on, the same collisions abrade: mass leaves by abrasion only.
    let model =
        MechanisticModel::new(&copper(), sieves(n), &single_energy(1e-6, 2e4), 4.47, &ModelOptions::default()).unwrap();
    let d = model.initial_rates(&mono(n, 0)).unwrap();
    let c = model.classes()[0].capture_rate_per_s;
    assert!((-d[0] - model.kappa() * c).abs() < 1e-9 * c, "{} vs {}", -d[0], model.kappa() * c);
}

#[test]
fn complete_body_breakage_above_e_max_gives_the_breakage_function() {
    let n = 10;
    let mut m = copper();
    m.e_max_j_kg = Some(1.0e4); // above every class's E50 (the finest, ~0.2 mm, has ~2000 J/kg)
    let e = 50.0; // J: every captured particle gets far more than E_max
    let env = single_energy(e, 100.0);
    let opts = ModelOptions { surface_breakage: false, ..ModelOptions::default() };
    let s = sieves(n);
    let model = MechanisticModel::new(&m, s.clone(), &env, 4.47, &opts).unwrap();
    let info = &model.classes()[0];
    // Independent capture: every captured particle breaks, so the class disappears at the
    // capture rate omega m(E) / M (times 1 - b_11, the part that stays in the class).
    let d = s.representative_size(0);
    let m_p = info.particle_mass_kg;
    let c =
        capture(e, &ContactGeometry::steel_ball_ball(0.025), d, m_p, info.e50_j_kg * m_p, &BedCompression::default());
    let eps = c.energy_per_particle_j / m_p;
    assert!(eps > 1.0e4, "eps = {eps}");
    let rate = 100.0 * c.mass_kg / 4.47;
    assert!((info.capture_rate_per_s - rate).abs() < 1e-12 * rate);
    // Expected progeny: M-2 at eps / E50b with E50b the median of the whole class (M-13, all
    // broke), then the t-family and M-6.
    let dist = comminute_breakage::fracture::FractureEnergyDistribution::for_class(&m, d).unwrap();
    let t10 = TavaresT10::new(m.t10_a_pct, m.t10_b_prime).unwrap().t10_pct(eps / dist.median());
    let bm = BreakageMatrix::from_t_family(s.clone(), &beta_family(&m).unwrap(), &vec![t10; n]).unwrap();
    let dw = model.initial_rates(&mono(n, 0)).unwrap();
    assert!((-dw[0] - rate * (1.0 - bm.density(0, 0))).abs() < 2e-3 * rate, "{} vs {}", -dw[0], rate);
    for i in 1..n {
        let expected = rate * bm.density(i, 0);
        assert!((dw[i] - expected).abs() < 2e-3 * rate, "class {}: {} vs {}", i + 1, dw[i], expected);
    }
    // After one short event time (C t = 1e-3) the product is the breakage function.
    let t = 1e-3 / rate;
    let r = model.simulate(&mono(n, 0), &[0.0, t]).unwrap();
    let broken = 1.0 - r.retained[1][0];
    for i in 1..n {
        let frac = r.retained[1][i] / broken;
        let expected = bm.density(i, 0) / (1.0 - bm.density(0, 0));
        assert!((frac - expected).abs() < 5e-3, "class {}: {frac} vs {expected}", i + 1);
    }
}

#[test]
fn damage_makes_sub_critical_impacts_break_particles() {
    // One collision energy, chosen so that the top class's particles get eps ~ E50 exp(-2.5 sigma):
    // about 0.6 % break per capture at first.
    let n = 8;
    let m = copper();
    let s = sieves(n);
    let opts_d = ModelOptions { surface_breakage: false, ..ModelOptions::default() };
    let opts_nd = ModelOptions { damage: false, ..opts_d };
    let env = single_energy(0.08, 300.0);
    let with = MechanisticModel::new(&m, s.clone(), &env, 4.47, &opts_d).unwrap();
    let without = MechanisticModel::new(&m, s, &env, 4.47, &opts_nd).unwrap();
    let info = &with.classes()[0];
    let z = (info.mean_specific_energy_j_kg / info.e50_j_kg).ln() / info.sigma;
    assert!(z < -1.5 && z > -3.5, "eps sits {z} sigma from the median");
    let times: Vec<f64> = (0..=12).map(|k| 150.0 * k as f64).collect();
    let a = with.simulate(&mono(n, 0), &times).unwrap();
    let b = without.simulate(&mono(n, 0), &times).unwrap();
    let rate =
        |r: &comminute_mechanistic::BatchResult, k: usize| (r.retained[k][0] / r.retained[k + 1][0]).ln() / 150.0;
    // Without damage the weak are picked off and the rate falls; with damage it rises.
    eprintln!("no damage: {} then {}; damage: {} then {}", rate(&b, 0), rate(&b, 10), rate(&a, 0), rate(&a, 10));
    eprintln!("left after 30 min: {} (damage) vs {} (none)", a.retained[12][0], b.retained[12][0]);
    assert!(rate(&b, 10) < 0.8 * rate(&b, 0), "no damage: {} then {}", rate(&b, 0), rate(&b, 10));
    assert!(rate(&a, 10) > 1.2 * rate(&a, 0), "damage: {} then {}", rate(&a, 0), rate(&a, 10));
    assert!(a.retained[12][0] < 0.8 * b.retained[12][0], "{} vs {}", a.retained[12][0], b.retained[12][0]);
}

#[test]
fn halving_every_step_changes_p80_after_10_min_by_less_than_half_a_percent() {
    let n = 14;
    let s = sieves(n);
    let base = ModelOptions::default();
    let fine = ModelOptions { discretisation: base.discretisation.refined(), ..base };
    let p80 = |env: &CollisionEnvironment, opts: &ModelOptions| {
        let model = MechanisticModel::new(&copper(), s.clone(), env, 4.47, opts).unwrap();
        let r = model.simulate(&mono(n, 2), &[0.0, 600.0]).unwrap();
        SizeDistribution::from_retained(s.clone(), r.retained[1].clone()).unwrap().percent_passing_size(80.0).unwrap()
    };
    let coarse = p80(&lab_environment(10), &base);
    let refined = p80(&lab_environment(20), &fine);
    let rel = (coarse - refined).abs() / refined;
    assert!(rel < 5e-3, "P80 {coarse} vs {refined}: {rel}");
}

#[test]
fn king_family_option_conserves_mass_and_changes_the_progeny() {
    let n = 12;
    let king = ModelOptions { king_alpha: Some(0.8), ..fast() };
    let a = MechanisticModel::new(&copper(), sieves(n), &lab_environment(10), 4.47, &king).unwrap();
    let b = MechanisticModel::new(&copper(), sieves(n), &lab_environment(10), 4.47, &fast()).unwrap();
    let ra = a.simulate(&mono(n, 0), &[0.0, 300.0]).unwrap();
    let rb = b.simulate(&mono(n, 0), &[0.0, 300.0]).unwrap();
    let total: f64 = ra.retained[1].iter().sum();
    assert!((total - 1.0).abs() < 1e-10, "{total}");
    // The family does not enter the breakage probability, only the progeny, and with them the
    // share of the progeny that stays in the parent class (b_jj, no self-appearance): the top
    // class empties at nearly, not exactly, the same rate (0.893 against 0.864 left after 5 min
    // here). The old exact check passed only while abrasion (kappa = t_a / 100) emptied the class
    // in both runs.
    let (ka, kb) = (-ra.retained[1][0].ln(), -rb.retained[1][0].ln());
    assert!(ka > 0.05 && kb > 0.05, "{ka} {kb}");
    assert!((ka / kb - 1.0).abs() < 0.3, "{ka} {kb}");
    let diff: f64 = ra.retained[1][1..].iter().zip(&rb.retained[1][1..]).map(|(x, y)| (x - y).abs()).sum();
    assert!(diff > 1e-3, "King and beta progeny identical: {diff}");
    assert!(
        MechanisticModel::new(
            &copper(),
            sieves(n),
            &lab_environment(10),
            4.47,
            &ModelOptions { king_alpha: Some(-1.0), ..fast() }
        )
        .is_err()
    );
}

#[test]
fn an_output_time_beyond_the_step_budget_is_refused_at_once() {
    let n = 8;
    let model = MechanisticModel::new(&copper(), sieves(n), &lab_environment(4), 4.47, &fast()).unwrap();
    let t0 = std::time::Instant::now();
    // 2^32 min: about 8,000 years of grinding, which the integrator would step through for days.
    let err = model.simulate(&mono(n, 0), &[0.0, 60.0, 4294967296.0 * 60.0]).unwrap_err().to_string();
    assert!(err.contains("more than the limit of 100000") && err.contains("max_step_s"), "{err}");
    assert!(t0.elapsed().as_secs() < 5);
    // A day is within it.
    let r = model.simulate(&mono(n, 0), &[0.0, 86400.0]).unwrap();
    let last: f64 = r.retained.last().unwrap().iter().sum();
    assert!((last - 1.0).abs() < 1e-9);
}
