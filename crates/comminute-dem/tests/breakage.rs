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

use comminute_breakage::fracture::damage;
use comminute_dem::breakage::{BreakageSpec, T10Energy};
use comminute_dem::contact::{NormalModel, PairParams, RollingModel, compliance_share, rayleigh_time};
use comminute_dem::progeny::king_passing;
use comminute_dem::walls::Plane;
use comminute_dem::world::World;
use glam::DVec3;

const ORE: ElasticMaterial = ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2800.0 };
const STEEL: ElasticMaterial = ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 };

fn mix(a: &ElasticMaterial, b: &ElasticMaterial) -> PairParams {
    PairParams::mix(a, b, 0.4, 0.4, 0.0, NormalModel::HertzMindlin, RollingModel::None).unwrap()
}

/// A world with ore (material 0) and steel balls (material 1) and steel walls.
fn world(dt: f64, criterion: BreakageCriterion, cutoff_m: f64, seed: u64, build: impl FnOnce(&mut World)) -> World {
    let mut w = World::new(dt, mix(&ORE, &ORE), mix(&ORE, &STEEL));
    build(&mut w);
    w.set_materials(
        vec![vec![mix(&ORE, &ORE), mix(&ORE, &STEEL)], vec![mix(&STEEL, &ORE), mix(&STEEL, &STEEL)]],
        vec![mix(&ORE, &STEEL), mix(&STEEL, &STEEL)],
    )
    .unwrap();
    let s = compliance_share(&ORE, &STEEL);
    w.enable_breakage(BreakageSpec {
        ores: vec![Some(OreSpec { criterion, ..ore_spec() }), None],
        share: vec![vec![0.5, s], vec![1.0 - s, 0.5]],
        wall_share: vec![s, 0.5],
        cutoff_diameter_m: cutoff_m,
        classes_per_octave: 4,
        placement_tries: 10,
        seed,
        t10_energy: T10Energy::Received,
    })
    .unwrap();
    w
}

/// Ore particles and steel balls flying about in a closed steel box (no gravity): many
/// breakage events, progeny breaking again.
fn box_world(threads: usize) -> World {
    let cutoff = 2.5e-3;
    let dt = 0.2 * rayleigh_time(0.5 * cutoff, &ORE);
    let mut w = world(dt, BreakageCriterion::SpecificEnergy { threshold_j_kg: 20.0 }, cutoff, 5, |w| {
        w.gravity = DVec3::ZERO;
        let mut s = 99u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for ix in 0..4 {
            for iy in 0..3 {
                for iz in 0..3 {
                    let p = DVec3::new(ix as f64, iy as f64, iz as f64) * 0.016 + DVec3::splat(0.01);
                    let v = DVec3::new(rnd(), rnd(), rnd()) * 60.0;
                    let steel = (ix + iy + iz) % 3 == 0;
                    if steel {
                        w.add_sphere(p, v, 0.006, STEEL.density_kg_m3, 1);
                    } else {
                        w.add_sphere(p, v, 0.005, ORE.density_kg_m3, 0);
                    }
                }
            }
        }
        let hi = DVec3::new(0.068, 0.052, 0.052);
        for (pt, n) in [
            (DVec3::ZERO, DVec3::X),
            (DVec3::ZERO, DVec3::Y),
            (DVec3::ZERO, DVec3::Z),
            (hi, -DVec3::X),
            (hi, -DVec3::Y),
            (hi, -DVec3::Z),
        ] {
            w.planes.push(Plane::new(pt, n).unwrap());
        }
    });
    w.set_threads(threads).unwrap();
    w
}

fn ore_mass(w: &World) -> f64 {
    (0..w.len()).filter(|&i| w.material[i] == 0).map(|i| w.mass[i]).sum::<f64>()
        + w.breakage_records().iter().map(|r| r.fines_mass_kg).sum::<f64>()
}

#[test]
fn mass_is_conserved_and_no_energy_is_created_through_many_breakage_events() {
    let mut w = box_world(1);
    w.check_breakage_energy(true);
    let m0 = ore_mass(&w);
    let n0 = w.len();
    let mut e_prev = w.mechanical_energy();
    let e0 = e_prev;
    let mut d_prev = 0.0;
    let mut worst_rise = 0.0_f64;
    let mut worst_at_breakage = 0.0_f64;
    let mut records = 0;
    for _ in 0..12000 {
        w.step().unwrap();
        let t = w.totals;
        let d = t.e_normal + t.e_tangential + t.e_rolling;
        let e = w.mechanical_energy();
        // Energy + dissipation can only stay (integration error aside): a jump up at a breakage
        // event would be energy created by overlapping progeny.
        let rise = (e + d) - (e_prev + d_prev);
        worst_rise = worst_rise.max(rise);
        if w.breakage_records().len() > records {
            worst_at_breakage = worst_at_breakage.max(rise);
            records = w.breakage_records().len();
        }
        e_prev = e;
        d_prev = d;
    }
    let m1 = ore_mass(&w);
    let c = w.breakage_counts().unwrap();
    eprintln!(
        "{} events, {} impacts, {} progeny, {} -> {} particles, excluded pairs {}, wall pushes {}, \
         mass error {:e}, worst rise {:e} J (at breakage {:e} J) of E0 = {e0} J",
        records,
        c.impacts,
        c.progeny,
        n0,
        w.len(),
        c.excluded_pairs,
        c.wall_pushes,
        (m1 - m0) / m0,
        worst_rise,
        worst_at_breakage
    );
    assert!(records >= 20, "only {records} breakage events");
    assert!(w.breakage_records().iter().any(|r| r.particle_id >= n0 as u64), "no progeny broke again");
    assert!(((m1 - m0) / m0).abs() < 1e-12, "mass {m0} -> {m1}");
    // Across the replacements themselves (the world's energy just before and just after), no
    // energy appears.
    let jump = c.max_energy_jump_j.unwrap();
    eprintln!("largest energy change across a replacement: {jump:e} J");
    assert!(jump <= 1e-12 * e0, "a replacement created {jump} J");
    // Over the whole run, energy plus dissipation (the integrator's step-to-step wobble, ~2e-3 of
    // E0 at these 60 m/s impacts, aside) has not grown.
    let (e1, d1) = (w.mechanical_energy(), w.totals.e_normal + w.totals.e_tangential + w.totals.e_rolling);
    assert!(e1 + d1 <= e0 * (1.0 + 1e-3), "energy {e0} J -> {e1} J + {d1} J dissipated");
}

#[test]
fn breakage_runs_do_not_depend_on_the_number_of_threads() {
    let (mut a, mut b) = (box_world(1), box_world(2));
    a.run(6000).unwrap();
    b.run(6000).unwrap();
    assert!(!a.breakage_records().is_empty());
    assert_eq!(a.breakage_records(), b.breakage_records());
    assert_eq!(a.pos, b.pos);
    assert_eq!(a.vel, b.vel);
}

/// One ore particle (10 mm) flying at `v` onto a steel plane, no gravity.
fn impact(v: f64, seed: u64) -> World {
    let dt = 0.2 * rayleigh_time(0.5e-3, &ORE);
    let mut w = world(dt, BreakageCriterion::FractureEnergy, 1e-3, seed, |w| {
        w.gravity = DVec3::ZERO;
        w.add_sphere(DVec3::new(0.0, 0.0, 0.0051), DVec3::new(0.0, 0.0, -v), 0.005, ORE.density_kg_m3, 0);
        w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    });
    w.run((2e-4 / dt) as u64).unwrap();
    w
}

#[test]
fn a_sub_critical_impact_breaks_nothing_and_damages_as_m14_says() {
    let w0 = impact(3.0, 3);
    let e0 = impact(3.0, 3).ore_strength(0).unwrap().initial_fracture_energy_j_kg;
    let mut w = w0;
    let events = w.take_events();
    assert_eq!(events.len(), 1, "one impact");
    assert!(w.breakage_records().is_empty(), "a sub-critical impact broke the particle");
    let s = w.ore_strength(0).unwrap();
    let share = compliance_share(&ORE, &STEEL);
    let e_k = share * events[0].e_loading_j / w.mass[0];
    assert!(e_k > 0.0 && e_k < e0, "E_k = {e_k}, E = {e0}");
    let want = e0 * (1.0 - damage(e_k / e0, ore_spec().material.gamma_damage));
    assert!((s.fracture_energy_j_kg / want - 1.0).abs() < 1e-12, "{} vs {want}", s.fracture_energy_j_kg);
    assert!(s.fracture_energy_j_kg < e0);
    assert_eq!(s.impacts_survived, 1);
    // The same particle at a speed giving three times its fracture energy breaks.
    let v = (2.0 * 3.0 * e0 / share).sqrt();
    let w = impact(v, 3);
    let r = w.breakage_records();
    assert_eq!(r.len(), 1);
    assert!(r[0].specific_energy_j_kg >= e0);
    assert!(w.len() > 1);
}

#[test]
fn drop_weight_progeny_follow_king_over_many_tests() {
    // t10 at the nominal energy: pooled over tests, the product's t_n must follow M-3 with the
    // t10 of M-1.
    let mut o = dwt_options();
    o.cutoff_ratio = 20.0;
    let (d, ecs) = (0.008, 0.8);
    let want_t10 = 0.6 * (1.0 - (-1.2f64 * ecs).exp());
    let ns = [2.0, 4.0, 10.0];
    let mut sum = [0.0; 3];
    let tests = 200;
    for seed in 0..tests {
        let r = drop_weight_test(&o, d, ecs, seed).unwrap();
        assert!(r.broken);
        assert!(r.mass_error.abs() < 1e-12);
        for (k, n) in ns.iter().enumerate() {
            let j = comminute_dem::dwt::TN_N.iter().position(|x| x == n).unwrap();
            sum[k] += r.tn_pct[j] / 100.0;
        }
    }
    for (k, &n) in ns.iter().enumerate() {
        let got = sum[k] / tests as f64;
        let want = king_passing(1.0 / n, want_t10, 0.8);
        eprintln!("t_{n}: {got:.4} vs King {want:.4}");
        assert!((got - want).abs() < 0.015, "t_{n}: {got} vs King {want}");
    }
}

use comminute_dem::mill::{Liner, MillSpec};
use comminute_dem::ore_mill::{OreCharge, OreMillSpec, run_ore_mill};

/// A small mill (0.15 m, 15 mm balls) with 6 mm ore, the ore's modulus softened with the
/// steel's (the CT13 steel has G = 10 GPa; the ore G = 2.9 GPa keeps the real ratio 60/210).
pub fn small_ore_mill(grind_s: f64) -> OreMillSpec {
    let ore_elastic = ElasticMaterial::from_shear_modulus(2.9e9, 0.25, 2800.0);
    OreMillSpec {
        mill: MillSpec {
            diameter_m: 0.15,
            length_m: 0.06,
            ball_diameter_m: 0.015,
            filling: 0.35,
            speed_fraction: 0.75,
            liner: Liner::SquareLifters { count: 6, height_m: 0.006, width_m: 0.006 },
            ..MillSpec::default()
        },
        charge: OreCharge {
            ore: ore_spec(),
            elastic: ore_elastic,
            restitution_ore_ore: 0.3,
            restitution_ore_steel: 0.3,
            mu_s: 0.5,
            mu_r: 0.1,
            feed_sizes_m: vec![0.006],
            feed_mass_fractions: vec![1.0],
            powder_filling: 0.6,
            cutoff_diameter_m: 0.0015,
            classes_per_octave: 4,
            placement_tries: 10,
            seed: 3,
            t10_energy: T10Energy::Received,
        },
        grind_s,
        sample_every_s: grind_s / 4.0,
        sieves_m: vec![0.0015, 0.002, 0.003, 0.004, 0.005, 0.006],
        dt_fraction: 0.2,
    }
}

/// An ore mill renumbers its particles in a spatial order as it grinds (the breakage state goes
/// with them), the same on 1 and 2 threads: the same breakage records, products and state.
#[test]
fn an_ore_grind_in_a_spatial_order_does_not_depend_on_the_number_of_threads() {
    let mut spec = small_ore_mill(0.04);
    spec.charge.ore.criterion = BreakageCriterion::SpecificEnergy { threshold_j_kg: 0.3 };
    spec.charge.powder_filling = 0.3;
    let runs: Vec<_> = [1, 2]
        .iter()
        .map(|&threads| {
            let mut s = spec.clone();
            s.mill.threads = threads;
            run_ore_mill(&s, &mut |_| {}).unwrap()
        })
        .collect();
    let (a, b) = (&runs[0], &runs[1]);
    assert!(a.world.sort_particles);
    assert!((0..a.world.len()).any(|i| a.world.id(i) as usize != i), "the particles were renumbered");
    assert!(a.breakage_events > 0);
    assert_eq!(a.breakage_events, b.breakage_events);
    assert_eq!(a.world.pos, b.world.pos);
    assert_eq!(
        (0..a.world.len()).map(|i| a.world.id(i)).collect::<Vec<_>>(),
        (0..b.world.len()).map(|i| b.world.id(i)).collect::<Vec<_>>()
    );
    for (x, y) in a.samples.iter().zip(&b.samples) {
        assert_eq!(x.product.passing, y.product.passing);
        assert_eq!(x.product.fines_mass_kg.to_bits(), y.product.fines_mass_kg.to_bits());
    }
    let m = a.samples.last().unwrap().product.particle_mass_kg + a.samples.last().unwrap().product.fines_mass_kg;
    assert!((m / a.ore_mass_kg - 1.0).abs() < 1e-12);
}

#[test]
fn ore_in_a_ball_mill_breaks_with_exact_mass_and_a_product_that_only_gets_finer() {
    // A low JK-style threshold, so that the first drops into the bed break particles.
    let mut spec = small_ore_mill(0.04);
    spec.charge.ore.criterion = BreakageCriterion::SpecificEnergy { threshold_j_kg: 0.3 };
    spec.charge.powder_filling = 0.3;
    let t = std::time::Instant::now();
    let r = run_ore_mill(&spec, &mut |_| {}).unwrap();
    eprintln!(
        "{} balls, {} feed particles ({:.3} kg), dt {:e} s, {} steps, {} breakage events, {:.1} s wall ({:.2} s in breakage)",
        r.n_balls,
        r.n_feed_particles,
        r.ore_mass_kg,
        r.dt_s,
        r.steps,
        r.breakage_events,
        t.elapsed().as_secs_f64(),
        r.breakage_wall_s
    );
    for s in &r.samples {
        eprintln!(
            "t = {:.3} s: {} particles, {} events, passing {:?}, {:.2e} p-steps/s",
            s.time_s,
            s.particles,
            s.breakage_events,
            s.product.passing.iter().map(|p| (p * 1e4).round() / 1e4).collect::<Vec<_>>(),
            s.particle_steps_per_s
        );
        let m = s.product.particle_mass_kg + s.product.fines_mass_kg;
        assert!((m / r.ore_mass_kg - 1.0).abs() < 1e-12, "ore mass {m} vs {}", r.ore_mass_kg);
        assert!(s.product.passing.windows(2).all(|p| p[0] <= p[1] + 1e-15));
    }
    for w in r.samples.windows(2) {
        for (a, b) in w[0].product.passing.iter().zip(&w[1].product.passing) {
            assert!(b + 1e-15 >= *a, "the product got coarser: {a} -> {b}");
        }
    }
    // The feed and four samples, the last at the end of the grind.
    assert_eq!(r.samples.len(), 5);
    assert!((r.samples[4].time_s - 0.04).abs() < r.dt_s);
    assert!(r.breakage_events > 0);
    assert!(r.samples.last().unwrap().product.passing[4] > r.samples[0].product.passing[4]);
}

#[test]
fn an_ore_grind_resumes_exactly_from_its_checkpoint() {
    use comminute_dem::ore_mill::{OreMillCheckpoint, run_ore_mill_from};
    // The breaking grind of the test above: 0.03 s, a checkpoint (through JSON) and 0.01 s more,
    // against 0.04 s at once, with breakage events before and after the checkpoint.
    let mut spec = small_ore_mill(0.04);
    spec.charge.ore.criterion = BreakageCriterion::SpecificEnergy { threshold_j_kg: 0.1 };
    spec.charge.powder_filling = 0.3;
    let dt = spec.build().unwrap().0.dt;
    let q = (0.01 / dt).round() * dt;
    let whole = OreMillSpec { grind_s: 4.0 * q, sample_every_s: q / 2.0, ..spec.clone() };
    let first_spec = OreMillSpec { grind_s: 3.0 * q, ..whole.clone() };
    let half = OreMillSpec { grind_s: q, ..whole.clone() };
    let a = run_ore_mill(&whole, &mut |_| {}).unwrap();
    let first = run_ore_mill(&first_spec, &mut |_| {}).unwrap();
    eprintln!("breakage events: {} before the checkpoint, {} in all", first.breakage_events, a.breakage_events);
    assert!(first.breakage_events > 0 && a.breakage_events > first.breakage_events);
    let json = serde_json::to_string(&first.checkpoint()).unwrap();
    let cp: OreMillCheckpoint = serde_json::from_str(&json).unwrap();
    let mut seen = 0;
    let b = run_ore_mill_from(&half, Some(cp.clone()), &mut |_| {}, &mut |_| {
        seen += 1;
        Ok(())
    })
    .unwrap();
    assert_eq!(seen, 2, "the observer at the two new samples only");
    assert_eq!(b.resumed_at_s, Some(first.world.time));
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.world.len(), b.world.len());
    assert_eq!(a.world.pos, b.world.pos, "bit-identical positions");
    assert_eq!(a.world.vel, b.world.vel);
    assert_eq!(a.breakage_events, b.breakage_events);
    assert_eq!(a.breaking_energies_j_kg, b.breaking_energies_j_kg);
    assert_eq!(a.media_events, b.media_events);
    assert_eq!(a.power_torque_w.to_bits(), b.power_torque_w.to_bits());
    let times = |r: &comminute_dem::ore_mill::OreMillResult| r.samples.iter().map(|s| s.time_s).collect::<Vec<_>>();
    assert_eq!(times(&a), times(&b));
    for (sa, sb) in a.samples.iter().zip(&b.samples) {
        assert_eq!(sa.product, sb.product);
    }
    // Another ore (a different seed) or other sieves are not this checkpoint's grind.
    let mut other = half.clone();
    other.charge.seed += 1;
    let e = run_ore_mill_from(&other, Some(cp.clone()), &mut |_| {}, &mut |_| Ok(())).unwrap_err().to_string();
    assert!(e.contains("ore (breakage"), "{e}");
    let other = OreMillSpec { sieves_m: vec![0.002, 0.004], ..half.clone() };
    let e = run_ore_mill_from(&other, Some(cp), &mut |_| {}, &mut |_| Ok(())).unwrap_err().to_string();
    assert!(e.contains("sieves"), "{e}");
}

/// In a world that renumbers its particles (spatial order), every particle that breaks leaves
/// with its id, and every fragment gets an id never given before: the ids that leave are the
/// broken particles, those that come are their progeny, and none comes back.
#[test]
fn ids_of_broken_particles_leave_with_them_and_are_never_given_again() {
    let mut w = box_world(1);
    w.sort_particles = true;
    // The first step builds the neighbour list and gives the ids.
    w.step().unwrap();
    let records_before = w.breakage_records().len();
    let ids = |w: &World| (0..w.len()).map(|i| w.id(i)).collect::<std::collections::BTreeSet<u32>>();
    let mut alive = ids(&w);
    assert_eq!(alive.len(), w.len(), "the ids are unique");
    let mut gone = std::collections::BTreeSet::new();
    let mut added = 0;
    for _ in 0..12_000 {
        w.step().unwrap();
        let now = ids(&w);
        assert_eq!(now.len(), w.len(), "the ids are unique");
        assert!(now.is_disjoint(&gone), "an id was given again: {:?}", now.intersection(&gone).collect::<Vec<_>>());
        added += now.difference(&alive).count();
        gone.extend(alive.difference(&now).copied());
        alive = now;
    }
    let records = &w.breakage_records()[records_before..];
    let progeny: usize = records.iter().map(|r| r.n_progeny as usize).sum();
    eprintln!("{} breakage events, {} ids left, {added} ids came, {progeny} progeny", records.len(), gone.len());
    assert!(records.len() >= 20, "only {} breakage events", records.len());
    assert_eq!(gone.len(), records.len(), "one id leaves per broken particle");
    assert_eq!(added, progeny, "one new id per fragment");
}

use comminute_dem::walls::Drum;
use comminute_dem::world::DrumState;

/// An ore particle (r = 8 mm) flying at 30 m/s along -y into a steel ball (r = 8 mm) at rest,
/// with a second steel ball beside its path, in a periodic slice 64 mm long of a wide smooth
/// drum (no gravity, the shell far away). The ore starts at `y0`, 0.5 mm from the first ball
/// (its centre 16.5 mm further along -y); the second ball's centre is 16.005 mm away along +x
/// and 0.6 mm along -y, so that the ore stops 5 um from it, where it breaks: the progeny that
/// poke out of the parent overlap that ball (positions mod the period).
fn periodic_impact(y0: f64, seed: u64) -> World {
    let l = 0.064;
    let cutoff = 1.5e-3;
    let dt = 0.2 * rayleigh_time(0.5 * cutoff, &ORE);
    let mut w = world(dt, BreakageCriterion::SpecificEnergy { threshold_j_kg: 20.0 }, cutoff, seed, |w| {
        w.gravity = DVec3::ZERO;
        w.drum = Some(DrumState { drum: Drum::smooth(2.0, l).unwrap().periodic(true), theta: 0.0, omega: 0.0 });
        let steel = STEEL.density_kg_m3;
        w.add_sphere(DVec3::new(0.3, y0, 0.3), DVec3::new(0.0, -30.0, 0.0), 0.008, ORE.density_kg_m3, 0);
        w.add_sphere(DVec3::new(0.3, (y0 - 0.0165).rem_euclid(l), 0.3), DVec3::ZERO, 0.008, steel, 1);
        w.add_sphere(DVec3::new(0.316005, (y0 - 0.0006).rem_euclid(l), 0.3), DVec3::ZERO, 0.008, steel, 1);
    });
    w.check_breakage_energy(true);
    w
}

/// A breakage through the boundary of a periodic slice is the one inside the slice: the same
/// progeny, bounded by the ball the parent presses into (rule 1 of the breakage module, with
/// the ball's nearest image), and the newborn that overlap the ball beside them kept from
/// interacting with it (rule 2, pairs found through the boundary). The impact at the boundary
/// (the ore at y = 0.2 mm, the balls at y = L - 16.3 mm and L - 0.4 mm) against the same
/// impact moved half a period along the axis. Without the nearest image in rule 1 seeds 2 and
/// 5 differ by 0.2 and 0.9 mm; without it in rule 2 seed 4 stops with a progeny deep inside
/// the second ball.
#[test]
fn a_breakage_through_the_periodic_boundary_is_the_one_inside_the_slice() {
    let l = 0.064;
    for seed in [2, 4, 5] {
        let (mut across, mut inside) = (periodic_impact(0.0002, seed), periodic_impact(0.0002 + 0.5 * l, seed));
        across.run(3000).unwrap();
        inside.run(3000).unwrap();
        let (ra, rb) = (across.breakage_records(), inside.breakage_records());
        assert_eq!((ra.len(), rb.len()), (1, 1), "one breakage each: {ra:?} {rb:?}");
        assert!(ra[0].n_progeny >= 20 && ra[0].n_progeny == rb[0].n_progeny, "{ra:?} {rb:?}");
        let rel = (ra[0].specific_energy_j_kg / rb[0].specific_energy_j_kg - 1.0).abs();
        assert!(rel < 1e-9, "impact energies differ by {rel:e}");
        let jump = across.breakage_counts().unwrap().max_energy_jump_j.unwrap();
        assert!(jump <= 0.0, "the breakage created {jump} J");
        let (a, b) = (across.indices_by_id(), inside.indices_by_id());
        assert_eq!(a.len(), b.len());
        let mut worst = 0.0_f64;
        for (&i, &j) in a.iter().zip(&b) {
            let mut d = across.pos[i] - inside.pos[j];
            d.y -= 0.5 * l;
            d.y -= l * (d.y / l).round();
            worst = worst.max(d.length()).max((across.vel[i] - inside.vel[j]).length() * 1e-3);
        }
        eprintln!("seed {seed}: {} progeny, worst difference {worst:e} m, energy jump {jump:e} J", ra[0].n_progeny);
        assert!(worst < 1e-9, "seed {seed}: the runs differ by {worst:e} m");
    }
}

/// A batch grind in the small mill with end plates and in a periodic slice of it (no end
/// plates): the ore is placed clear of the balls (through the slice's boundary too), breaks
/// with exact mass, creates no energy at any breakage event (the energy the fines take out
/// counted as kept: without it the mill's energy rises by up to 1e-5 J at an event, the fines'
/// negative potential energy leaving) and grinds finer; in the slice particles touch through
/// the boundary.
#[test]
fn ore_mills_closed_and_periodic_grind_with_exact_mass_and_no_energy_created_at_breakage() {
    for periodic in [false, true] {
        let mut spec = small_ore_mill(0.06);
        spec.mill.periodic = periodic;
        spec.charge.ore.criterion = BreakageCriterion::SpecificEnergy { threshold_j_kg: 0.3 };
        spec.charge.powder_filling = 0.3;
        let (mut w, n_balls, n_feed) = spec.build().unwrap();
        assert_eq!(w.period_y(), periodic.then_some(spec.mill.length_m));
        let l = w.period_y().unwrap_or(f64::INFINITY);
        // The pairs that touch, and those of them that touch through the slice's boundary.
        let touching = |w: &World| {
            let (mut all, mut through) = (0, 0);
            for i in 0..w.len() {
                for j in i + 1..w.len() {
                    let mut d = w.pos[i] - w.pos[j];
                    let shift = if periodic { l * (d.y / l).round() } else { 0.0 };
                    d.y -= shift;
                    if d.length() < w.radius[i] + w.radius[j] {
                        all += 1;
                        through += usize::from(shift != 0.0);
                    }
                }
            }
            (all, through)
        };
        assert_eq!(touching(&w), (0, 0), "no two particles overlap at the feed, through the boundary either");
        w.check_breakage_energy(true);
        let feed = w.ore_product(&spec.sieves_m).unwrap();
        let m0 = feed.particle_mass_kg;
        let steps = (spec.grind_s / w.dt).round() as u64;
        // Contacts through the boundary, seen every 1000 steps.
        let (mut all, mut through) = (0, 0);
        for k in (0..steps).step_by(1000) {
            w.run(1000.min(steps - k)).unwrap();
            let (a, t) = touching(&w);
            (all, through) = (all + a, through + t);
        }
        let product = w.ore_product(&spec.sieves_m).unwrap();
        let c = w.breakage_counts().unwrap();
        let jump = c.max_energy_jump_j.unwrap_or(f64::NAN);
        eprintln!(
            "periodic {periodic}: {n_balls} balls, {n_feed} ore particles, {steps} steps: {} breakage events, \
             {} particles, {all} contacts in samples ({through} through the boundary), largest energy change at breakage \
             {jump:e} J, fines took {:e} J, passing {:?} -> {:?}",
            w.breakage_records().len(),
            w.len(),
            c.fines_energy_j,
            feed.passing,
            product.passing
        );
        assert!(w.breakage_records().len() >= 5, "{} breakage events", w.breakage_records().len());
        assert_eq!(through > 0, periodic, "contacts through the boundary: {through}");
        let m1 = product.particle_mass_kg + product.fines_mass_kg;
        assert!((m1 / m0 - 1.0).abs() < 1e-12, "ore mass {m0} -> {m1}");
        assert!(jump <= 1e-12, "a breakage created {jump:e} J");
        assert!(product.passing[4] > feed.passing[4]);
    }
}

/// A batch grind in the small mill with a triangle-mesh drum (a closed 48-facet cylinder in
/// place of the analytic shell, lifters and end plates): the ore is placed inside the mesh,
/// breaks with exact mass and no energy created at any event, grinds finer, and every particle
/// stays inside the drum.
#[test]
fn an_ore_mill_with_a_mesh_drum_grinds_with_exact_mass_inside_the_mesh() {
    let mut spec = small_ore_mill(0.06);
    spec.mill.drum_mesh = Some(comminute_dem::mesh::TriMesh::closed_cylinder(0.075, 0.06, 48).unwrap());
    spec.charge.ore.criterion = BreakageCriterion::SpecificEnergy { threshold_j_kg: 0.3 };
    spec.charge.powder_filling = 0.3;
    let (mut w, n_balls, n_feed) = spec.build().unwrap();
    assert!(!w.meshes.is_empty());
    // The smallest gap between a particle and the facets (each facet's plane at the facet's
    // inner radius from the axis, along its middle's normal) and the end caps.
    let r_in = 0.075 * (std::f64::consts::PI / 48.0).cos();
    let inside = |w: &World| {
        (0..w.len())
            .map(|i| {
                let (p, r) = (w.pos[i], w.radius[i]);
                let out = (0..48)
                    .map(|k| {
                        let a = std::f64::consts::TAU * (k as f64 + 0.5) / 48.0;
                        p.x * a.cos() + p.z * a.sin()
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                (r_in - out - r).min(p.y - r).min(0.06 - p.y - r)
            })
            .fold(f64::INFINITY, f64::min)
    };
    assert!(inside(&w) > 0.0, "the feed lies inside the mesh: {:e}", inside(&w));
    w.check_breakage_energy(true);
    let feed = w.ore_product(&spec.sieves_m).unwrap();
    let steps = (spec.grind_s / w.dt).round() as u64;
    w.run(steps).unwrap();
    let product = w.ore_product(&spec.sieves_m).unwrap();
    let c = w.breakage_counts().unwrap();
    let jump = c.max_energy_jump_j.unwrap_or(f64::NAN);
    let gap = inside(&w);
    eprintln!(
        "{n_balls} balls, {n_feed} ore particles, {steps} steps: {} breakage events, {} particles, deepest \
         wall overlap {:e} m, largest energy change at breakage {jump:e} J, passing {:?} -> {:?}",
        w.breakage_records().len(),
        w.len(),
        -gap,
        feed.passing,
        product.passing
    );
    assert!(w.breakage_records().len() >= 5, "{} breakage events", w.breakage_records().len());
    // Inside the drum: no deeper into a facet than a contact's overlap (0.1 mm here).
    assert!(gap > -1e-4, "a particle {:e} m into the mesh", -gap);
    let m1 = product.particle_mass_kg + product.fines_mass_kg;
    assert!((m1 / feed.particle_mass_kg - 1.0).abs() < 1e-12, "ore mass {} -> {m1}", feed.particle_mass_kg);
    assert!(jump <= 1e-12, "a breakage created {jump:e} J");
    assert!(product.passing[4] > feed.passing[4]);
}
