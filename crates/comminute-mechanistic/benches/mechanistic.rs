//! Benchmarks of the mechanistic ball mill model (run: `cargo bench -p comminute-mechanistic`).
//!
//! The environment is the synthetic lab mill of `examples/lab_rates.rs` (lognormal spectra,
//! ball-ball and ball-wall), the material copper ore, 13 classes from 7.9 mm to 75 um plus the
//! sink. The model caches the stage matrices of each step size after the first simulation, so
//! the batch is timed both on a reused (`warm`) model and with the model built in the loop
//! (`cold`: build + simulate).

use std::hint::black_box;
use std::time::Duration;

use comminute_core::material::builtin_material;
use comminute_core::{Material, SieveSeries};
use comminute_mechanistic::spectrum::lognormal_energies;
use comminute_mechanistic::{
    CollisionEnvironment, CollisionType, ContactGeometry, MechanisticModel, ModelOptions, RateOptions, class_rates,
};
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main, measurement::WallTime};

const HOLDUP_KG: f64 = 4.47;
const TIMES_S: [f64; 7] = [0.0, 60.0, 120.0, 300.0, 600.0, 1200.0, 1800.0];

fn lab_mill() -> CollisionEnvironment {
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
    CollisionEnvironment::new(vec![bb, bw]).unwrap()
}

/// 13 classes (7.9 mm .. 75 um) plus the sink.
fn sieves() -> SieveSeries {
    SieveSeries::geometric(7.9e-3, 1.4308100657886194, 14).unwrap()
}

/// Equal fractions in classes 1-6, nothing finer.
fn full_feed() -> Vec<f64> {
    (0..14).map(|i| if i < 6 { 1.0 / 6.0 } else { 0.0 }).collect()
}

struct Setup {
    material: Material,
    sieves: SieveSeries,
    env: CollisionEnvironment,
    options: ModelOptions,
}

impl Setup {
    fn new() -> Self {
        Self {
            material: builtin_material("copper_ore").unwrap(),
            sieves: sieves(),
            env: lab_mill(),
            options: ModelOptions::default(),
        }
    }

    fn model(&self) -> MechanisticModel {
        MechanisticModel::new(&self.material, self.sieves.clone(), &self.env, HOLDUP_KG, &self.options).unwrap()
    }
}

fn configure(g: &mut BenchmarkGroup<'_, WallTime>) {
    g.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(5));
}

fn batch(c: &mut Criterion) {
    let s = Setup::new();
    let feed = full_feed();
    let warm = s.model();
    // Fill the step-size cache before timing.
    warm.simulate(&feed, &TIMES_S).unwrap();
    let mut g = c.benchmark_group("batch_13_classes_30min");
    configure(&mut g);
    g.bench_function("warm", |b| b.iter(|| black_box(warm.simulate(black_box(&feed), &TIMES_S).unwrap())));
    g.bench_function("cold", |b| {
        b.iter(|| {
            let m = s.model();
            black_box(m.simulate(black_box(&feed), &TIMES_S).unwrap())
        })
    });
    g.finish();
}

fn build(c: &mut Criterion) {
    let s = Setup::new();
    let mut g = c.benchmark_group("model_build");
    configure(&mut g);
    g.bench_function("copper_ore_13_classes", |b| b.iter(|| black_box(s.model())));
    g.finish();
}

fn rates(c: &mut Criterion) {
    let s = Setup::new();
    let model = s.model();
    let opts = RateOptions::default();
    class_rates(&model, None, &opts).unwrap();
    let mut g = c.benchmark_group("class_rates_13");
    configure(&mut g);
    g.bench_function("copper_ore_warm", |b| b.iter(|| black_box(class_rates(&model, None, &opts).unwrap())));
    g.finish();
}

criterion_group!(benches, batch, build, rates);
criterion_main!(benches);
