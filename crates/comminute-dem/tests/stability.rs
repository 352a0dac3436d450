//! A DEM that would go unstable stops: time steps too long are refused (or caught by the energy
//! watchdog), initial overlaps with particles and walls are refused, and sizes are bounded
//! before anything is allocated.

use comminute_dem::DemError;
use comminute_dem::contact::{ElasticMaterial, PairParams, RollingModel, rayleigh_time};
use comminute_dem::mill::MillSpec;
use comminute_dem::neighbor::{MAX_PAIRS, build_pairs};
use comminute_dem::scene::SceneSpec;
use comminute_dem::walls::Plane;
use comminute_dem::world::World;
use glam::DVec3;

const R: f64 = 0.0125;
const RHO: f64 = 7800.0;

fn steel() -> PairParams {
    PairParams::ct13_steel(RollingModel::None)
}

/// Two 25 mm balls meeting head-on at 1 m/s, no gravity, at time step `dt`.
fn two_balls(dt: f64) -> World {
    let mut w = World::new(dt, steel(), steel());
    w.gravity = DVec3::ZERO;
    w.add_sphere(DVec3::new(-0.0126, 0.0, 0.0), DVec3::new(0.5, 0.0, 0.0), R, RHO, 0);
    w.add_sphere(DVec3::new(0.0126, 0.0, 0.0), DVec3::new(-0.5, 0.0, 0.0), R, RHO, 0);
    w
}

/// A 25 mm ball 0.1 m above a plane.
fn drop(dt: f64) -> World {
    let mut w = World::new(dt, steel(), steel());
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    w.add_sphere(DVec3::new(0.0, 0.0, 0.1125), DVec3::ZERO, R, RHO, 0);
    w
}

/// The critical time step of 25 mm CT13 steel balls is their Rayleigh time, 3.75e-5 s.
#[test]
fn the_critical_time_step_is_the_rayleigh_time_of_the_stiffest_contact() {
    let c = two_balls(1e-6).critical_time_step().unwrap();
    let t_r = rayleigh_time(R, &ElasticMaterial::ct13_steel());
    assert!((t_r / 3.75e-5 - 1.0).abs() < 1e-3);
    assert!((c.time_s / t_r - 1.0).abs() < 1e-12, "{c:?}");
    assert!(!c.wall);
    // Against a plane of the same steel: the ball's mass and radius give a 2^(1/5) longer time,
    // so the pair still sets the limit with two balls; a single ball on a plane gets the wall's.
    let c = drop(1e-6).critical_time_step().unwrap();
    assert!(c.wall && (c.time_s / (t_r * 2f64.powf(0.2)) - 1.0).abs() < 1e-12, "{c:?}");
}

#[test]
fn time_steps_ten_and_a_hundred_times_too_long_are_refused() {
    // 20 % of the Rayleigh time runs; 10 x and 100 x that are refused before the first step.
    let dt_ok = 7.5e-6;
    two_balls(dt_ok).run(400).unwrap();
    drop(dt_ok).run(400).unwrap();
    for k in [10.0, 100.0] {
        for (name, mut w) in [("two balls", two_balls(k * dt_ok)), ("drop", drop(k * dt_ok))] {
            let e = w.run(100).unwrap_err().to_string();
            assert!(
                e.contains("times the critical time step of the stiffest contact")
                    && e.contains("particle 0")
                    && e.contains("the limit is 0.5")
                    && e.contains("set dt below"),
                "{name}, {k} x: {e}"
            );
            assert_eq!(w.steps, 0);
        }
    }
}

#[test]
fn zero_negative_and_non_finite_time_steps_are_refused() {
    for dt in [0.0, -1e-6, f64::NAN, f64::INFINITY] {
        let e = two_balls(dt).run(10).unwrap_err().to_string();
        assert!(e.contains("dt = ") && e.contains("must be a positive, finite number of seconds"), "{dt}: {e}");
    }
    // `--dt-s 0` for a mill: refused by the build, naming the flag.
    let spec = MillSpec { dt_s: Some(0.0), ..MillSpec::default() };
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("dt_s (--dt-s) = 0 s"), "{e}");
}

/// With the time-step check lifted, the energy watchdog stops the runs whose step is too long:
/// the energy they create is named with the step and the particle. The cases of the report: two
/// balls at `dt_s = 1e-3` (a 0.016 J collision became 19,051 J) and 100 x too long, a drop at
/// `dt_fraction = 5` and 100 x too long. (At 10 x, two balls resolve their one collision in two
/// steps and a drop its bounces without creating energy beyond the tolerance: the time-step
/// check refuses those.)
#[test]
fn the_energy_watchdog_stops_a_run_that_creates_energy() {
    let t_r = rayleigh_time(R, &ElasticMaterial::ct13_steel());
    let cases = [
        ("two balls", two_balls(1e-3)),
        ("two balls", two_balls(100.0 * 7.5e-6)),
        ("drop", drop(5.0 * t_r)),
        ("drop", drop(100.0 * 7.5e-6)),
    ];
    {
        for (name, mut w) in cases {
            let k = w.dt / 7.5e-6;
            w.max_time_step_fraction = f64::INFINITY;
            w.max_overlap_fraction = f64::INFINITY;
            let steps = if name == "drop" { (0.5 / w.dt) as u64 } else { 4096 };
            let e = w.run(steps).unwrap_err();
            let DemError::Unstable { message, .. } = &e else { panic!("{name}, {k} x: {e}") };
            assert!(message.contains("energy created from nothing at step"), "{name}, {k} x: {message}");
            assert!(message.contains("times the run's energy scale"), "{message}");
            assert!(message.contains("particle 0") || message.contains("particle 1"), "{message}");
            assert!(message.contains("time step") && message.contains("too long"), "{message}");
        }
    }
}

/// Valid runs: the watchdog does not fire, and their energy balance is far inside its tolerance.
#[test]
fn the_energy_watchdog_leaves_a_valid_run_alone() {
    let mut w = two_balls(1.5e-6);
    w.run(2000).unwrap();
    let mut w = drop(7.5e-6);
    w.run(60_000).unwrap();
    assert!(w.pos[0].z < 0.0126, "the ball has come to rest on the plane: z = {}", w.pos[0].z);
    let t = w.totals;
    let lost = 0.0638136 * 9.81 * 0.1;
    assert!(((t.e_normal + t.e_tangential + t.e_rolling) / lost - 1.0).abs() < 0.02);
}

#[test]
fn initial_overlaps_with_a_plane_and_between_particles_are_refused() {
    // A ball 1 mm into a plane (8 % of its radius).
    let mut s = SceneSpec::single(R, DVec3::new(0.0, 0.0, R - 1e-3), DVec3::ZERO);
    s.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    let e = s.build().unwrap_err().to_string();
    assert!(e.contains("particle 0 starts 1.000e-3 m") && e.contains("into plane 0"), "{e}");
    // Resting on it within round-off: accepted.
    s.particles[0].position_m.z = R;
    s.build().unwrap();
    // Two balls 4 % into each other (accepted before, below the 10 % tolerance): refused,
    // naming both, with the overlap allowed.
    let mut s = SceneSpec::single(R, DVec3::ZERO, DVec3::ZERO);
    let mut b = s.particles[0];
    b.position_m = DVec3::new(2.0 * R * 0.96, 0.0, 0.0);
    s.particles.push(b);
    let e = s.build().unwrap_err().to_string();
    assert!(e.contains("particles 0 and 1 start overlapping by 1.000e-3 m") && e.contains("at most 7.0"), "{e}");
    // What it would have done: the released elastic energy multiplies the energy of the pair.
    let mut w = World::new(1.5e-6, steel(), steel());
    w.add_sphere(DVec3::ZERO, DVec3::ZERO, R, RHO, 0);
    w.add_sphere(DVec3::new(2.0 * R * 0.96, 0.0, 0.0), DVec3::ZERO, R, RHO, 0);
    let e0 = 2.0 * 0.0638136 * 9.81 * 2.0 * R;
    w.run(2000).unwrap();
    assert!(w.kinetic_energy() > 100.0 * e0, "kinetic energy {} J", w.kinetic_energy());
}

#[test]
fn a_mill_of_millions_of_balls_is_refused_before_it_is_built() {
    let t = std::time::Instant::now();
    let spec = MillSpec { ball_diameter_m: 1e-3, ..MillSpec::default() };
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("about 7290000 particles") && e.contains("GB of memory") && e.contains("--allow-large"), "{e}");
    assert!(t.elapsed().as_secs_f64() < 1.0);
    // The default lab mill is far below the limit.
    assert_eq!(MillSpec::default().ball_counts().unwrap()[0].count, 467);
}

#[test]
fn a_neighbour_list_beyond_its_bound_is_refused() {
    // 3,000 particles in one point: 4.5 million pairs, beyond MAX_PAIRS.
    let n = 3000;
    let pos = vec![DVec3::ZERO; n];
    let radius = vec![1e-3; n];
    let mut pairs = Vec::new();
    let e = build_pairs(&pos, &radius, 1e-4, &mut pairs).unwrap_err().to_string();
    assert!(e.contains(&format!("more than {MAX_PAIRS} pairs")), "{e}");
    assert!(pairs.capacity() <= 2 * MAX_PAIRS);
}

/// Durations that need more than `MAX_STEPS` steps, and bodies whose mass overflows, are refused
/// before a step (they ran without end, or overflowed an integer in the neighbour search).
#[test]
fn endless_durations_and_overflowing_bodies_are_refused() {
    use comminute_dem::world::{MAX_STEPS, step_count};
    assert_eq!(step_count("duration_s", 1.0, 0.25).unwrap(), 4);
    assert_eq!(step_count("duration_s", 0.0, 1e-6).unwrap(), 0);
    let e = step_count("settle_s", 1e300, 1e-6).unwrap_err().to_string();
    assert!(e.contains("settle_s: 1.000e300 s") && e.contains(&format!("limit of {MAX_STEPS}")), "{e}");
    assert!(step_count("grind_s", f64::NAN, 1e-6).is_err());
    assert!(step_count("grind_s", -1.0, 1e-6).is_err());
    assert!(step_count("grind_s", 1.0, 1e-300).is_err());
    // A mill that would settle for 1e300 s.
    let spec = MillSpec { settle_s: 1e300, ..MillSpec::default() };
    let e = spec.checked_phases().unwrap_err().to_string();
    assert!(e.contains("settle_s"), "{e}");
    assert!(MillSpec::default().checked_phases().is_ok());
    // A ball of 1e300 m: its mass is infinite.
    let mut w = two_balls(1e-6);
    w.add_sphere(DVec3::new(0.0, 5.0, 0.0), DVec3::ZERO, 1e300, RHO, 0);
    let e = w.run(1).unwrap_err().to_string();
    assert!(e.contains("particle 2") && e.contains("finite and positive"), "{e}");
}
