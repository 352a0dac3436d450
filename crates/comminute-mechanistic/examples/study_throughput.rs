//! Throughput of the mechanistic model at the scale of the published study (~5,000 batch
//! simulations): N 30-min batch simulations (13 classes plus the sink) spread over the six
//! built-in materials and 20 synthetic lab-mill environments, in parallel with rayon.
//!
//! Run: `cargo run --release -p comminute-mechanistic --example study_throughput -- [N]`
//! (default 5000; `RAYON_NUM_THREADS` sets the threads). The checksum (sum of the final sink
//! fractions) must not depend on the number of threads.

use std::time::Instant;

use comminute_core::SieveSeries;
use comminute_core::material::builtin_materials;
use comminute_mechanistic::spectrum::lognormal_energies;
use comminute_mechanistic::{CollisionEnvironment, CollisionType, ContactGeometry, MechanisticModel, ModelOptions};
use rayon::prelude::*;

const HOLDUP_KG: f64 = 4.47;
const TIMES_S: [f64; 7] = [0.0, 60.0, 120.0, 300.0, 600.0, 1200.0, 1800.0];
/// Breakable classes; the state has one more entry, the sink.
const CLASSES: usize = 13;
/// Median-energy factors x frequency factors: 4 x 5 = 20 environments.
const ENERGY_FACTORS: usize = 4;
const FREQUENCY_FACTORS: usize = 5;

/// `count` factors from 0.5 to 2, uniform in log.
fn factors(count: usize) -> Vec<f64> {
    (0..count).map(|k| (2f64.ln() * (2.0 * k as f64 / (count - 1) as f64 - 1.0)).exp()).collect()
}

/// The lab mill of `lab_rates.rs` with both spectra's median energies scaled by `fe` and both
/// frequencies by `ff`.
fn environment(fe: f64, ff: f64) -> CollisionEnvironment {
    let bb = CollisionType::from_samples(
        "ball-ball",
        &lognormal_energies(4e-4 * fe, 1.6, 4000),
        1e-4,
        13000.0 * ff,
        10,
        ContactGeometry::steel_ball_ball(0.025),
    )
    .unwrap();
    let bw = CollisionType::from_samples(
        "ball-wall",
        &lognormal_energies(5e-4 * fe, 1.8, 4000),
        1e-4,
        5000.0 * ff,
        10,
        ContactGeometry::steel_ball_wall(0.025),
    )
    .unwrap();
    CollisionEnvironment::new(vec![bb, bw]).unwrap()
}

/// Feed `kind`: a narrow-size feed of class `kind` (0..13) or, for 13, equal fractions in
/// classes 1-6.
fn feed(kind: usize) -> Vec<f64> {
    let mut w = vec![0.0; CLASSES + 1];
    if kind < CLASSES {
        w[kind] = 1.0;
    } else {
        w[..6].fill(1.0 / 6.0);
    }
    w
}

fn main() {
    let n: usize = match std::env::args().nth(1) {
        Some(a) => a.parse().expect("N (first argument) must be a non-negative integer"),
        None => 5000,
    };
    let threads = rayon::current_num_threads();
    let sieves = SieveSeries::geometric(7.9e-3, 1.4308100657886194, CLASSES + 1).unwrap();
    let materials = builtin_materials();
    let (fe, ff) = (factors(ENERGY_FACTORS), factors(FREQUENCY_FACTORS));
    let envs: Vec<CollisionEnvironment> =
        fe.iter().flat_map(|&e| ff.iter().map(move |&f| (e, f))).map(|(e, f)| environment(e, f)).collect();
    let options = ModelOptions::default();

    // One model per (material, environment), built in parallel.
    let t0 = Instant::now();
    let pairs: Vec<(usize, usize)> = (0..materials.len()).flat_map(|m| (0..envs.len()).map(move |e| (m, e))).collect();
    let models: Vec<MechanisticModel> = pairs
        .par_iter()
        .map(|&(m, e)| MechanisticModel::new(&materials[m], sieves.clone(), &envs[e], HOLDUP_KG, &options).unwrap())
        .collect();
    let build_s = t0.elapsed().as_secs_f64();

    // Simulation k: model k mod 120, feed kind (k + k / 120) mod 14, so that consecutive
    // simulations cycle through the feeds and every pair sees every feed once in 1680.
    let feeds: Vec<Vec<f64>> = (0..=CLASSES).map(feed).collect();
    let t1 = Instant::now();
    let results: Vec<(f64, f64, u64)> = (0..n)
        .into_par_iter()
        .map(|k| {
            let ts = Instant::now();
            let model = &models[k % models.len()];
            let r = model.simulate(&feeds[(k + k / models.len()) % feeds.len()], &TIMES_S).unwrap();
            let sink = r.retained.last().unwrap()[CLASSES];
            (sink, ts.elapsed().as_secs_f64(), r.stats.evaluations)
        })
        .collect();
    let sim_s = t1.elapsed().as_secs_f64();

    // Sum in simulation order: independent of the scheduling.
    let checksum: f64 = results.iter().map(|r| r.0).sum();
    let busy_s: f64 = results.iter().map(|r| r.1).sum();
    let evaluations: u64 = results.iter().map(|r| r.2).sum();
    let slowest_s = results.iter().map(|r| r.1).fold(0.0, f64::max);

    println!("threads: {threads}");
    println!(
        "models: {} ({} materials x {} environments), built in {:.3} s ({:.1} ms per model per thread)",
        models.len(),
        materials.len(),
        envs.len(),
        build_s,
        build_s * 1e3 * threads as f64 / models.len() as f64
    );
    println!("simulations: {n} x 30 min, {} classes + sink, {} output times", CLASSES, TIMES_S.len());
    println!("simulation wall time: {sim_s:.3} s; total wall time (build + simulations): {:.3} s", build_s + sim_s);
    if n > 0 {
        println!("simulations per second: {:.1}", n as f64 / sim_s);
        println!(
            "mean ms per simulation per thread: {:.3} (wall x threads / N); mean busy time per simulation: {:.3} ms, slowest {:.1} ms",
            sim_s * 1e3 * threads as f64 / n as f64,
            busy_s * 1e3 / n as f64,
            slowest_s * 1e3
        );
        println!("solver evaluations: {evaluations} ({:.1} per simulation)", evaluations as f64 / n as f64);
    }
    println!("checksum (sum of final sink fractions): {checksum:.15e}");
}
