//! Rates k_i of the six built-in materials in a synthetic lab-mill environment (a quick look;
//! `comminute simulate` does the same from a real DEM spectrum).

use std::time::Instant;

use comminute_core::SieveSeries;
use comminute_core::material::builtin_materials;
use comminute_mechanistic::spectrum::lognormal_energies;
use comminute_mechanistic::{
    CollisionEnvironment, CollisionType, ContactGeometry, MechanisticModel, ModelOptions, RateOptions, class_rates,
    fit_austin_rates,
};

fn main() {
    let bb = CollisionType::from_samples(
        "ball-ball",
        &lognormal_energies(4e-4, 1.6, 4000),
        1e-4,
        13000.0,
        10,
        ContactGeometry::steel_ball_ball(0.025),
    )
    .unwrap();
    let bw = CollisionType::from_samples(
        "ball-wall",
        &lognormal_energies(5e-4, 1.8, 4000),
        1e-4,
        5000.0,
        10,
        ContactGeometry::steel_ball_wall(0.025),
    )
    .unwrap();
    let env = CollisionEnvironment::new(vec![bb, bw]).unwrap();
    // 13 classes from 5.6-7.9 mm down to 75-106 um (sqrt 2 series), plus the sink.
    let sieves = SieveSeries::geometric(7.9e-3, 2f64.sqrt(), 14).unwrap();
    for m in builtin_materials() {
        let t0 = Instant::now();
        let model = MechanisticModel::new(&m, sieves.clone(), &env, 4.47, &ModelOptions::default()).unwrap();
        let t1 = Instant::now();
        let mut feed = vec![0.0; 14];
        feed[0] = 1.0;
        let r = model.simulate(&feed, &[0.0, 1800.0]).unwrap();
        let t2 = Instant::now();
        let rates = class_rates(&model, None, &RateOptions::default()).unwrap();
        let t3 = Instant::now();
        let d: Vec<f64> = rates.iter().map(|r| r.size_m).collect();
        let k: Vec<f64> = rates.iter().map(|r| r.rate_per_s).collect();
        let fit = fit_austin_rates(&d, &k);
        println!(
            "{}: build {:.1} ms, 30-min batch {:.1} ms ({} evals), 13 rates {:.1} ms",
            m.name,
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            r.stats.evaluations,
            (t3 - t2).as_secs_f64() * 1e3
        );
        for r in &rates {
            print!("{:.3}:{:.3} ", r.size_m * 1e3, r.rate_per_s * 60.0);
        }
        println!();
        match fit {
            Ok(f) => println!(
                "  Austin S1 {:.3}/min a {:.2} mu {:.2} mm Lambda {:.2} max at {:?} mm",
                f.s1_per_min.value, f.a.value, f.mu_mm.value, f.lambda.value, f.size_of_max_mm
            ),
            Err(e) => println!("  fit failed: {e}"),
        }
    }
}
