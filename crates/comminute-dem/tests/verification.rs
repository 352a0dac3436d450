//! World-level verification of the DEM engine: head-on collisions through the full step,
//! energy conservation of an elastic cloud, rolling friction on a plane, determinism.

use comminute_dem::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel};
use comminute_dem::mill::{Liner, MillSpec};
use comminute_dem::walls::Plane;
use comminute_dem::world::World;
use glam::DVec3;

const R: f64 = 0.0125;
const RHO: f64 = 7800.0;

fn params(e: f64, mu_s: f64, mu_r: f64, rolling: RollingModel) -> PairParams {
    let s = ElasticMaterial::ct13_steel();
    PairParams::mix(&s, &s, e, mu_s, mu_r, NormalModel::HertzMindlin, rolling).unwrap()
}

fn zero_g(mut w: World) -> World {
    w.gravity = DVec3::ZERO;
    w
}

#[test]
fn head_on_ball_ball_restitution_and_logged_energy() {
    // dt = 1.5e-6 s is about t_c / 100 (t_c = 1.73e-4 s at 1 m/s); at the mill's 7.5e-6 s
    // (t_c / 23) the half-step damping gives e = 0.338 for 0.35 (see the module doc of world).
    for e in [0.35, 0.8] {
        let p = params(e, 0.0, 0.0, RollingModel::None);
        let mut w = zero_g(World::new(1.5e-6, p, p));
        w.add_sphere(DVec3::new(-0.0126, 0.0, 0.0), DVec3::new(0.5, 0.0, 0.0), R, RHO, 0);
        w.add_sphere(DVec3::new(0.0126, 0.0, 0.0), DVec3::new(-0.5, 0.0, 0.0), R, RHO, 0);
        let ke0 = w.kinetic_energy();
        let mut events = Vec::new();
        for _ in 0..1000 {
            w.step().unwrap();
            events.extend(w.take_events());
        }
        let v_out = w.vel[1].x - w.vel[0].x;
        let e_out = v_out / 1.0;
        assert!((e_out / e - 1.0).abs() < 0.01, "e = {e}: rebound {e_out}");
        assert_eq!(events.len(), 1);
        let lost = ke0 - w.kinetic_energy();
        assert!((events[0].e_normal_j / lost - 1.0).abs() < 0.01, "logged {} vs lost {lost}", events[0].e_normal_j);
        assert!((events[0].impact_speed_m_s - 1.0).abs() < 1e-3);
        // The work of the contact force while loading is the relative kinetic energy 1/2 m* v^2.
        let m_star = 0.5 * RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
        let want = 0.5 * m_star * 1.0;
        assert!((events[0].e_loading_j / want - 1.0).abs() < 0.01, "loading {} vs {want}", events[0].e_loading_j);
    }
}

#[test]
fn head_on_ball_wall_restitution() {
    let p = params(0.35, 0.0, 0.0, RollingModel::None);
    let mut w = zero_g(World::new(1.5e-6, p, p));
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    w.add_sphere(DVec3::new(0.0, 0.0, R + 1e-4), DVec3::new(0.0, 0.0, -1.0), R, RHO, 0);
    let ke0 = w.kinetic_energy();
    let mut events = Vec::new();
    for _ in 0..2000 {
        w.step().unwrap();
        events.extend(w.take_events());
    }
    assert!((w.vel[0].z / 0.35 - 1.0).abs() < 0.01, "rebound {}", w.vel[0].z);
    assert_eq!(events.len(), 1);
    let lost = ke0 - w.kinetic_energy();
    assert!((events[0].e_normal_j / lost - 1.0).abs() < 0.01);
}

#[test]
fn elastic_frictionless_cloud_conserves_energy() {
    let p = params(1.0, 0.0, 0.0, RollingModel::None);
    let mut w = zero_g(World::new(2e-6, p, p));
    let l = 0.2;
    for (pt, n) in [
        (DVec3::ZERO, DVec3::X),
        (DVec3::ZERO, DVec3::Y),
        (DVec3::ZERO, DVec3::Z),
        (DVec3::splat(l), -DVec3::X),
        (DVec3::splat(l), -DVec3::Y),
        (DVec3::splat(l), -DVec3::Z),
    ] {
        w.planes.push(Plane::new(pt, n).unwrap());
    }
    let mut k = 0u64;
    for ix in 0..4 {
        for iy in 0..4 {
            for iz in 0..4 {
                k += 1;
                let s = (k * 2654435761 % 1000) as f64 / 1000.0 - 0.5;
                let v = DVec3::new(s, -0.7 * s + 0.2, 0.3 - s);
                w.add_sphere(
                    DVec3::new(0.03 + 0.045 * ix as f64, 0.03 + 0.045 * iy as f64, 0.03 + 0.045 * iz as f64),
                    v,
                    0.015,
                    RHO,
                    0,
                );
            }
        }
    }
    let e0 = w.kinetic_energy() + w.contact_elastic_energy();
    let mut collisions = 0;
    for _ in 0..50_000 {
        w.step().unwrap();
        collisions += w.take_events().len();
    }
    assert!(collisions > 100, "{collisions}");
    let e1 = w.kinetic_energy() + w.contact_elastic_energy();
    // Kinetic plus contact elastic energy is conserved up to the integrator's error.
    assert!((e1 / e0 - 1.0).abs() < 1e-4, "energy drift {}", e1 / e0 - 1.0);
}

/// A ball rolling without slip at 0.3 m/s on a plane (mu_r = 0.1, dt 5e-6 s) under the rolling
/// model `rolling`: the world after 22,000 steps, and the deceleration measured over the last
/// 20,000 of them.
fn rolling_ball(rolling: RollingModel) -> (World, f64) {
    let dt = 5e-6;
    let p = params(0.35, 0.5, 0.1, rolling);
    let mut w = World::new(dt, p, p);
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let delta = (m * 9.81 / (4.0 / 3.0 * p.e_star * R.sqrt())).powf(2.0 / 3.0);
    w.add_sphere(DVec3::new(0.0, 0.0, R - delta), DVec3::new(0.3, 0.0, 0.0), R, RHO, 0);
    w.omega[0] = DVec3::new(0.0, 0.3 / R, 0.0);
    w.run(2000).unwrap();
    let v0 = w.vel[0].x;
    w.run(20_000).unwrap();
    let a = (w.vel[0].x - v0) / (20_000.0 * dt);
    (w, a)
}

#[test]
fn rolling_friction_decelerates_a_rolling_ball_at_five_sevenths_mu_r_g() {
    // A ball rolling without slip on a plane under a constant rolling torque mu_r F_n R:
    // m a = F_t, I alpha = -F_t R - tau  ->  a = -(5/7) mu_r g.
    for rolling in [RollingModel::Edem, RollingModel::Liggghts] {
        let (_, a) = rolling_ball(rolling);
        let want = -5.0 / 7.0 * 0.1 * 9.81;
        assert!((a / want - 1.0).abs() < 0.02, "{rolling:?}: a = {a}, want {want}");
    }
}

#[test]
fn epsd2_rolling_spring_decelerates_like_cdt_and_then_holds_the_ball() {
    // At full mobilisation the EPSD2 spring torque is mu_r |F_n| R (the total normal force, which
    // is the weight at rest): the same deceleration as the constant torque, a = -(5/7) mu_r g.
    // Then the ball stops where a constant torque would stop it, and stays.
    let (mut w, a) = rolling_ball(RollingModel::Epsd2);
    let want = -5.0 / 7.0 * 0.1 * 9.81;
    assert!((a / want - 1.0).abs() < 0.02, "a = {a}, want {want}");
    // 0.3 m/s stops after about 0.44 s; run 0.6 s in all and watch the last 0.1 s.
    w.run(80_000).unwrap();
    let x = w.pos[0].x;
    let mut v_max = 0.0_f64;
    for _ in 0..20 {
        w.run(1000).unwrap();
        v_max = v_max.max(w.vel[0].x.abs());
    }
    assert!(v_max < 1e-4, "the ball rocks or creeps at {v_max} m/s");
    assert!((w.pos[0].x - x).abs() < 1e-5, "it moved {} m", w.pos[0].x - x);
    let stop = 0.3 * 0.3 / (2.0 * want.abs());
    assert!((x - stop).abs() < 0.05 * stop, "stopped at {x} m, want about {stop} m");
}

#[test]
fn two_identical_runs_are_identical() {
    let spec =
        MillSpec { liner: Liner::SquareLifters { count: 8, height_m: 0.01, width_m: 0.01 }, ..MillSpec::default() };
    let run = || {
        let mut w = spec.build().unwrap();
        if let Some(d) = &mut w.drum {
            d.omega = spec.omega();
        }
        w.run(3000).unwrap();
        (w.pos.clone(), w.vel.clone(), w.totals.e_normal)
    };
    let (a, b) = (run(), run());
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2.to_bits(), b.2.to_bits());
}

#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    let run = |threads: usize| {
        let spec = MillSpec { threads, ..MillSpec::default() };
        let mut w = spec.build().unwrap();
        assert_eq!(w.threads(), threads);
        if let Some(d) = &mut w.drum {
            d.omega = spec.omega();
        }
        w.run(12000).unwrap();
        let events = w.take_events();
        (w.pos.clone(), w.omega.clone(), w.totals, events)
    };
    let (a, b, c) = (run(1), run(2), run(3));
    assert!(!a.3.is_empty(), "the test needs collisions");
    for other in [&b, &c] {
        assert_eq!(a.0, other.0);
        assert_eq!(a.1, other.1);
        assert_eq!(a.2, other.2);
        assert_eq!(a.3, other.3);
    }
}

#[test]
fn a_run_of_many_steps_equals_the_same_steps_run_one_at_a_time() {
    // Within a run, each force evaluation also does the next step's first half kick and
    // drift; a run of one step does them at its start: both must give the same trajectory.
    for threads in [1, 2] {
        let spec = MillSpec { threads, ..MillSpec::default() };
        let start = || {
            let mut w = spec.build().unwrap();
            if let Some(d) = &mut w.drum {
                d.omega = spec.omega();
            }
            // Until the charge has landed and tumbles (0.12 s).
            w.run(16000).unwrap();
            w
        };
        let (mut a, mut b) = (start(), start());
        a.run(400).unwrap();
        for _ in 0..400 {
            b.step().unwrap();
        }
        assert!(a.totals.pair_contact_steps > 0 && a.totals.wall_contact_steps > 0);
        assert_eq!(a.pos, b.pos, "{threads} threads");
        assert_eq!(a.vel, b.vel, "{threads} threads");
        assert_eq!(a.omega, b.omega, "{threads} threads");
        assert_eq!(a.totals, b.totals, "{threads} threads");
        assert_eq!(a.take_events(), b.take_events(), "{threads} threads");
    }
}

#[test]
fn results_of_a_large_world_do_not_depend_on_the_number_of_threads() {
    // Many pair and wall blocks per thread, and threads' particle ranges that move with the
    // contacts at each neighbour build: a 0.45 m mill of 10 mm balls (about 5,000) in their
    // insertion lattice, each thrown at about 0.5 m/s in its own direction, 1200 steps.
    let spec = MillSpec { diameter_m: 0.45, length_m: 0.2, ball_diameter_m: 0.010, ..MillSpec::default() };
    let run = |threads: usize| {
        let mut w = MillSpec { threads, ..spec.clone() }.build().unwrap();
        assert!(w.len() > 4000, "{} balls", w.len());
        for (k, v) in w.vel.iter_mut().enumerate() {
            let a = k as f64;
            *v = 0.5 * DVec3::new(a.sin(), (2.0 * a).cos(), (3.0 * a).sin());
        }
        w.run(1200).unwrap();
        (w.pos.clone(), w.vel.clone(), w.omega.clone(), w.totals)
    };
    let (a, b, c) = (run(1), run(2), run(3));
    assert!(a.3.wall_contact_steps > 0 && a.3.pair_contact_steps > 0, "the test needs contacts: {:?}", a.3);
    assert_eq!(a, b);
    assert_eq!(a, c);
}

#[test]
fn a_run_resumed_from_a_checkpoint_follows_the_uninterrupted_trajectory() {
    let spec = MillSpec::default();
    let start = || {
        let mut w = spec.build().unwrap();
        if let Some(d) = &mut w.drum {
            d.omega = spec.omega();
        }
        w.shell_histogram = Some(comminute_dem::spectrum::AngularHistogram::new(36).unwrap());
        w
    };
    let mut whole = start();
    whole.run(6000).unwrap();
    let mut first = start();
    first.run(3000).unwrap();
    let text = serde_json::to_string(&first).unwrap();
    drop(first);
    let mut resumed: World = serde_json::from_str(&text).unwrap();
    resumed.run(3000).unwrap();
    assert_eq!(whole.pos, resumed.pos);
    assert_eq!(whole.vel, resumed.vel);
    assert_eq!(whole.omega, resumed.omega);
    assert_eq!(whole.totals, resumed.totals);
    assert_eq!(whole.take_events(), resumed.take_events());
    assert_eq!(whole.shell_histogram, resumed.shell_histogram);
}

#[test]
fn each_material_pair_uses_its_own_parameters() {
    // Materials 0 and 1: e = 0.35 within each, 0.6 between them, and 0.8 for material 1 on walls.
    let (p00, p01) = (params(0.35, 0.0, 0.0, RollingModel::None), params(0.6, 0.0, 0.0, RollingModel::None));
    let (w0, w1) = (params(0.35, 0.0, 0.0, RollingModel::None), params(0.8, 0.0, 0.0, RollingModel::None));
    let mut w = zero_g(World::new(1.5e-6, p00, w0));
    w.add_sphere(DVec3::new(-0.0126, 0.0, 0.1), DVec3::new(0.5, 0.0, 0.0), R, RHO, 0);
    w.add_sphere(DVec3::new(0.0126, 0.0, 0.1), DVec3::new(-0.5, 0.0, 0.0), R, RHO, 1);
    // A third ball of material 1, well away from the others, heading for a plane at z = 0.
    w.add_sphere(DVec3::new(0.0, 0.2, 0.0126), DVec3::new(0.0, 0.0, -1.0), R, RHO, 1);
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    assert!(w.set_materials(vec![vec![p00, p01], vec![p00, p00]], vec![w0, w1]).is_err(), "asymmetric table");
    w.set_materials(vec![vec![p00, p01], vec![p01, p00]], vec![w0, w1]).unwrap();
    w.run(1500).unwrap();
    let rebound = w.vel[1].x - w.vel[0].x;
    assert!((rebound / 0.6 - 1.0).abs() < 0.01, "pair 0-1: {rebound}");
    assert!((w.vel[2].z / 0.8 - 1.0).abs() < 0.01, "material 1 on the wall: {}", w.vel[2].z);
    // A particle whose material is outside the table is refused.
    w.add_sphere(DVec3::new(0.0, 0.5, 0.5), DVec3::ZERO, R, RHO, 2);
    assert!(w.run(1).is_err());
}

#[test]
fn compliance_share_by_hand() {
    use comminute_dem::contact::compliance_share;
    // Steel (210 GPa, 0.3) on an ore (60 GPa, 0.25): 0.91/210 / (0.91/210 + 0.9375/60) = 0.217119.
    let steel = ElasticMaterial { young_pa: 210e9, poisson: 0.3, density_kg_m3: 7800.0 };
    let ore = ElasticMaterial { young_pa: 60e9, poisson: 0.25, density_kg_m3: 2700.0 };
    let s = compliance_share(&steel, &ore);
    assert!((s - 0.91 / 210.0 / (0.91 / 210.0 + 0.9375 / 60.0)).abs() < 1e-15);
    assert!((s - 0.217119).abs() < 1e-6);
    assert!((s + compliance_share(&ore, &steel) - 1.0).abs() < 1e-15);
}

#[test]
fn drum_triangulation_counts_and_radius() {
    let d = comminute_dem::walls::Drum::with_square_lifters(0.3, 0.3, 8, 0.01, 0.01).unwrap();
    let (v, t) = d.triangulate(0.3, 96);
    assert_eq!(v.len(), 2 * 96 + 8 * 8);
    assert_eq!(t.len(), 2 * 96 + 8 * 6);
    for p in &v[..2 * 96] {
        assert!(((p[0] * p[0] + p[2] * p[2]).sqrt() - 0.15).abs() < 1e-12);
    }
    assert!(t.iter().flatten().all(|&k| (k as usize) < v.len()));
}

/// A head-on oblique collision of two spheres, run in free space around `y = 0` and in a periodic
/// drum slice with the two on either side of its boundary (`y = 0` = `y = L`): the same
/// rebound, spins and logged energy (the nearest-image separation, the neighbour search through
/// the boundary and the wrapping of positions).
#[test]
fn collision_through_the_periodic_boundary_matches_free_space() {
    use comminute_dem::walls::Drum;
    use comminute_dem::world::DrumState;
    let p = params(0.5, 0.3, 0.05, RollingModel::Edem);
    let run = |periodic: bool| {
        let mut w = zero_g(World::new(1.5e-6, p, p));
        let l = 0.12;
        let y0 = if periodic {
            w.drum = Some(DrumState { drum: Drum::smooth(0.3, l).unwrap().periodic(true), theta: 0.0, omega: 0.0 });
            l
        } else {
            0.0
        };
        // Ball 0 just below the boundary, ball 1 just above it, approaching at 1.4 m/s while
        // both move at +3 m/s along y (ball 0 crosses the boundary during the contact), offset
        // in x (an oblique impact: friction and spin).
        w.add_sphere(DVec3::new(0.0, y0 - 0.0135, 0.0), DVec3::new(0.0, 3.7, 0.1), R, RHO, 0);
        w.add_sphere(DVec3::new(0.004, 0.0135, 0.0), DVec3::new(0.0, 2.3, 0.0), R, RHO, 0);
        let mut events = Vec::new();
        let mut ys = Vec::new();
        for _ in 0..6000 {
            w.step().unwrap();
            events.extend(w.take_events());
            ys.push(w.pos[0].y);
        }
        (w, events, ys)
    };
    let (free, ev_free, _) = run(false);
    let (per, ev_per, ys) = run(true);
    assert_eq!(ev_free.len(), 1);
    assert_eq!(ev_per.len(), 1);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-300);
    assert!(rel(ev_per[0].e_normal_j, ev_free[0].e_normal_j) < 1e-9, "{:?} vs {:?}", ev_per[0], ev_free[0]);
    assert!(rel(ev_per[0].e_tangential_j, ev_free[0].e_tangential_j) < 1e-9);
    assert!(ev_free[0].e_tangential_j > 0.0);
    for i in 0..2 {
        assert!((per.vel[i] - free.vel[i]).length() < 1e-9, "ball {i}: {} vs {}", per.vel[i], free.vel[i]);
        assert!((per.omega[i] - free.omega[i]).length() < 1e-6, "ball {i}: {} vs {}", per.omega[i], free.omega[i]);
        // Same place, up to the period.
        let d = per.pos[i] - free.pos[i];
        let l = 0.12;
        assert!((d.x.abs() + d.z.abs()) < 1e-9 && (d.y - l * (d.y / l).round()).abs() < 1e-9, "ball {i}: {d}");
    }
    // Ball 0 crossed (or was wrapped across) the boundary: it stays within half a skin of the
    // slice.
    assert!(ys.iter().any(|&y| y < 0.06) && ys.iter().any(|&y| y > 0.06));
    assert!(ys.iter().all(|&y| (-0.002..0.122).contains(&y)));
    assert!(free.pos[0].y > 0.0, "ball 0 ends beyond y = 0 in free space: {}", free.pos[0].y);
}

#[test]
fn periodic_drum_refuses_a_slice_too_short_and_meshes() {
    use comminute_dem::walls::Drum;
    use comminute_dem::world::DrumState;
    let p = params(0.5, 0.3, 0.05, RollingModel::Edem);
    let mut w = World::new(1e-6, p, p);
    w.drum = Some(DrumState { drum: Drum::smooth(0.3, 0.05).unwrap().periodic(true), theta: 0.0, omega: 0.0 });
    w.add_sphere(DVec3::new(0.0, 0.02, -0.1), DVec3::ZERO, R, RHO, 0);
    let e = w.step().unwrap_err().to_string();
    assert!(e.contains("too short"), "{e}");
    // Long enough.
    w.drum = Some(DrumState { drum: Drum::smooth(0.3, 0.06).unwrap().periodic(true), theta: 0.0, omega: 0.0 });
    w.step().unwrap();
    let tri = [[DVec3::ZERO, DVec3::X, DVec3::Y]];
    let mesh = comminute_dem::mesh::TriMesh::from_triangles(&tri).unwrap();
    let spec = MillSpec { periodic: true, drum_mesh: Some(mesh), ..MillSpec::default() };
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("periodic"), "{e}");
}

#[test]
fn excessive_overlap_stops_the_run_with_the_particle_and_advice() {
    let p = params(0.35, 0.3, 0.0, RollingModel::None);
    // Placed 20 % into each other: the first step fails, naming particle and remedy.
    let mut w = zero_g(World::new(1e-6, p, p));
    w.add_sphere(DVec3::ZERO, DVec3::ZERO, R, RHO, 0);
    w.add_sphere(DVec3::new(2.0 * R - 0.2 * R, 0.0, 0.0), DVec3::ZERO, R, RHO, 0);
    let e = w.step().unwrap_err().to_string();
    assert!(e.contains("overlaps 20.0 %") && e.contains("reduce the time step") && e.contains("t = 0 s"), "{e}");
    // A ball fired at a plane at 30 m/s with a step 40 times too long sinks in.
    let mut w = zero_g(World::new(4e-4, p, p));
    // (A step this long is refused before the run by default: let it run to reach the check.)
    w.max_time_step_fraction = f64::INFINITY;
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    w.add_sphere(DVec3::new(0.0, 0.0, R + 1e-4), DVec3::new(0.0, 0.0, -30.0), R, RHO, 0);
    let e = w.run(10).unwrap_err().to_string();
    assert!(e.contains("particle 0") && e.contains("overlaps"), "{e}");
    // The same impact well resolved runs, and a looser limit lets the first case start.
    let mut w = zero_g(World::new(1e-6, p, p));
    w.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    w.add_sphere(DVec3::new(0.0, 0.0, R + 1e-4), DVec3::new(0.0, 0.0, -30.0), R, RHO, 0);
    w.run(2000).unwrap();
    assert!(w.vel[0].z > 0.0);
    let mut w = zero_g(World::new(1e-6, p, p));
    w.max_overlap_fraction = 0.3;
    w.add_sphere(DVec3::ZERO, DVec3::ZERO, R, RHO, 0);
    w.add_sphere(DVec3::new(2.0 * R - 0.2 * R, 0.0, 0.0), DVec3::ZERO, R, RHO, 0);
    w.step().unwrap();
}
