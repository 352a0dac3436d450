//! Speed of the DEM on the standard lab mill (0.30 m x 0.30 m, 467 balls of 25 mm, J = 0.30,
//! 68 % of critical, 8 square lifters, dt 7.5e-6 s): 100 time steps of the running mill, on one
//! and two threads, after 0.3 s of settling in the still drum and 0.1 s at speed.
//!
//! `cargo bench -p comminute-dem --bench mill` (particle-steps per second = 467 x 100 / time).

use comminute_dem::mill::MillSpec;
use comminute_dem::world::World;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const STEPS: u64 = 100;

/// The lab mill, settled and spun up.
fn running_mill() -> World {
    let spec = MillSpec::default();
    let mut w = spec.build().expect("the lab mill builds");
    let settle = (0.3 / w.dt).ceil() as u64;
    w.run(settle).expect("the balls settle");
    if let Some(d) = &mut w.drum {
        d.omega = spec.omega();
    }
    let spin_up = (0.1 / w.dt).ceil() as u64;
    w.run(spin_up).expect("the mill spins up");
    w
}

fn mill(c: &mut Criterion) {
    let base = running_mill();
    let mut g = c.benchmark_group("lab_mill");
    g.throughput(Throughput::Elements(base.len() as u64 * STEPS));
    g.sample_size(30);
    for threads in [1, 2] {
        let mut w = base.clone();
        w.set_threads(threads).expect("threads start");
        g.bench_function(format!("{STEPS}_steps_{threads}_threads"), |b| {
            b.iter(|| w.run(STEPS).expect("the mill runs"))
        });
    }
    g.finish();
}

criterion_group!(benches, mill);
criterion_main!(benches);
