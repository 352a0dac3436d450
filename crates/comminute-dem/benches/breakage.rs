//! Cost of breakage in the DEM: drawing the progeny of one event, and a whole simulated
//! drop-weight test (two bodies falling into contact, the breakage event, the product).
//!
//! `cargo bench -p comminute-dem --bench breakage`

use comminute_breakage::t10::JkT10;
use comminute_core::material::builtin_material;
use comminute_dem::breakage::{BreakageCriterion, OreSpec, T10Model};
use comminute_dem::contact::ElasticMaterial;
use comminute_dem::dwt::{DropWeightOptions, drop_weight_test};
use comminute_dem::progeny::{ProgenySpec, generate_progeny};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn progeny(c: &mut Criterion) {
    let mut g = c.benchmark_group("progeny");
    for ratio in [10.0, 20.0, 40.0] {
        let spec = ProgenySpec {
            parent_diameter_m: 0.02,
            density_kg_m3: 2800.0,
            t10: 0.3,
            alpha: 0.8,
            cutoff_diameter_m: 0.02 / ratio,
            classes_per_octave: 4,
            placement_tries: 20,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let n = generate_progeny(&spec, &mut rng).unwrap().diameters_m.len();
        g.bench_function(format!("t10_30pct_cutoff_D_over_{ratio}_{n}_spheres"), |b| {
            b.iter(|| generate_progeny(&spec, &mut rng).unwrap())
        });
    }
    g.finish();
}

fn drop_weight(c: &mut Criterion) {
    let opts = DropWeightOptions {
        ore: OreSpec {
            material: builtin_material("copper_ore").unwrap(),
            t10: T10Model::Jk(JkT10 { a_pct: 60.0, b_t_per_kwh: 1.2 }),
            alpha: 0.8,
            criterion: BreakageCriterion::FractureEnergy,
        },
        ore_elastic: ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 },
        steel: ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 },
        restitution: 0.3,
        mu_s: 0.5,
        weight_mass_kg: 20.0,
        weight_diameter_m: 0.1,
        cutoff_ratio: 20.0,
        classes_per_octave: 4,
        placement_tries: 20,
        dt_fraction: 0.2,
        t10_at_nominal_energy: true,
    };
    let mut g = c.benchmark_group("drop_weight");
    g.sample_size(10);
    let mut seed = 0;
    g.bench_function("10mm_1kWh_t_cutoff_D_over_20", |b| {
        b.iter(|| {
            seed += 1;
            drop_weight_test(&opts, 0.01, 1.0, seed).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, progeny, drop_weight);
criterion_main!(benches);
