//! DEM with breakage (issue 6): drop-weight tests, mass and energy through breakage events,
//! damage, and the progeny's t_n against King's formula.

use comminute_breakage::t10::JkT10;
use comminute_core::material::builtin_material;
use comminute_dem::breakage::{BreakageCriterion, OreSpec, T10Model};
use comminute_dem::contact::ElasticMaterial;
use comminute_dem::dwt::{DropWeightOptions, drop_weight_test};

fn ore_spec() -> OreSpec {
    OreSpec {
        material: builtin_material("copper_ore").unwrap(),
        t10: T10Model::Jk(JkT10 { a_pct: 60.0, b_t_per_kwh: 1.2 }),
        alpha: 0.8,
        criterion: BreakageCriterion::FractureEnergy,
    }
}

fn dwt_options() -> DropWeightOptions {
    DropWeightOptions {
        ore: ore_spec(),
        ore_elastic: ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 },
        steel: ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 },
        restitution: 0.3,
        mu_s: 0.5,
        weight_mass_kg: 20.0,
        weight_diameter_m: 0.1,
        cutoff_ratio: 40.0,
        classes_per_octave: 4,
        placement_tries: 20,
        dt_fraction: 0.2,
        t10_at_nominal_energy: true,
    }
}

#[test]
fn drop_weight_breaks_and_conserves_mass() {
    let o = dwt_options();
    let t = std::time::Instant::now();
    let r = drop_weight_test(&o, 0.02, 1.0, 7).unwrap();
    println!("{r:#?} in {:?}", t.elapsed());
    assert!(r.broken);
    assert!(r.mass_error.abs() < 1e-12);
}
