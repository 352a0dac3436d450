//! Mill checkpoints (`run_mill_from`): a run saved at its end and continued follows the
//! uninterrupted trajectory bit for bit; and short runs of mills with trapezoidal lifters
//! (M-38) and ball mixes.

use comminute_dem::mill::{BallSize, Liner, MillCheckpoint, MillSpec, run_mill, run_mill_from};

/// A small mill: 0.15 m x 0.10 m, 20 mm balls, J = 0.2 (51 balls), six 60-degree lifters.
fn small_mill() -> MillSpec {
    MillSpec {
        diameter_m: 0.15,
        length_m: 0.10,
        filling: 0.2,
        ball_diameter_m: 0.020,
        liner: Liner::Lifters { count: 6, height_m: 0.008, top_width_m: 0.008, face_angle_deg: 60.0 },
        settle_s: 0.05,
        warmup_revolutions: 0.02,
        ..MillSpec::default()
    }
}

/// Revolutions that give exactly `steps` measuring steps, also when doubled (`2 steps`): a
/// quarter step below the whole number, so the rounding up is far from any tie.
fn revolutions_for(spec: &MillSpec, steps: u64) -> f64 {
    let steps_per_rev = std::f64::consts::TAU / spec.omega() / spec.time_step();
    (steps as f64 - 0.25) / steps_per_rev
}

#[test]
fn a_mill_resumed_from_its_json_checkpoint_follows_the_uninterrupted_run() {
    let base = small_mill();
    let half = 1000;
    let once = MillSpec { measure_revolutions: revolutions_for(&base, half), ..base.clone() };
    let twice = MillSpec { measure_revolutions: 2.0 * once.measure_revolutions, ..base.clone() };
    assert_eq!(once.phases().measure, half);
    assert_eq!(twice.phases().measure, 2 * half);

    let whole = run_mill(&twice, &mut |_| {}).unwrap();
    let first = run_mill(&once, &mut |_| {}).unwrap();
    assert_eq!(first.n_balls, 51);
    let json = serde_json::to_string(&first.checkpoint).unwrap();
    drop(first);
    let restored: MillCheckpoint = serde_json::from_str(&json).unwrap();
    let t_restored = restored.world.time;
    // The second part runs on two threads: the results do not depend on it.
    let second = run_mill_from(&MillSpec { threads: 2, ..once.clone() }, Some(restored), &mut |_| {}, None).unwrap();

    let (a, b) = (&whole.checkpoint.world, &second.checkpoint.world);
    assert_eq!(whole.steps, second.steps);
    assert_eq!(whole.steps, base.phases().settle + base.phases().warmup + 2 * half);
    assert_eq!(a.time.to_bits(), b.time.to_bits());
    assert_eq!(a.pos, b.pos, "bit-identical positions");
    assert_eq!(a.vel, b.vel);
    assert_eq!(a.omega, b.omega);
    assert_eq!(a.drum.as_ref().unwrap().theta.to_bits(), b.drum.as_ref().unwrap().theta.to_bits());
    // The continued run measured the second half only.
    assert_eq!(second.resumed_at_s, Some(t_restored));
    assert!((second.measured_s - half as f64 * base.time_step()).abs() < 1e-12);
    assert_eq!(second.checkpoint.windows, 2);
    assert_eq!(
        (second.checkpoint.spin_up_step, second.checkpoint.warmup_end_step),
        (whole.checkpoint.spin_up_step, whole.checkpoint.warmup_end_step)
    );
    // The collisions of the second window are the whole run's that ended in it.
    let late: Vec<_> = whole.events.iter().filter(|e| e.t_end_s > t_restored).collect();
    assert!(!late.is_empty());
    assert_eq!(late.len(), second.events.len());
    assert!(late.iter().zip(&second.events).all(|(x, y)| **x == *y));
}

#[test]
fn a_checkpoint_of_another_mill_is_refused() {
    let spec = MillSpec { measure_revolutions: revolutions_for(&small_mill(), 50), ..small_mill() };
    let first = run_mill(&spec, &mut |_| {}).unwrap();
    for (other, what) in [
        (MillSpec { speed_fraction: 0.75, ..spec.clone() }, "speed"),
        (MillSpec { liner: Liner::Smooth, ..spec.clone() }, "drum"),
        (MillSpec { filling: 0.25, ..spec.clone() }, "ball charge"),
        (MillSpec { restitution: 0.5, ..spec.clone() }, "contact parameters"),
        (MillSpec { dt_s: Some(5e-6), ..spec.clone() }, "time step"),
    ] {
        let e = run_mill_from(&other, Some(first.checkpoint.clone()), &mut |_| {}, None).unwrap_err().to_string();
        assert!(e.contains("another mill") && e.contains(what), "{what}: {e}");
    }
    let mut bad = first.checkpoint.clone();
    bad.format = "something else".into();
    let e = run_mill_from(&spec, Some(bad), &mut |_| {}, None).unwrap_err().to_string();
    assert!(e.contains("not a mill checkpoint"), "{e}");
    // A longer measuring window and another cut-off are fine.
    let more = MillSpec { measure_revolutions: 2.0 * spec.measure_revolutions, cutoff_j: 1e-3, ..spec.clone() };
    let r = run_mill_from(&more, Some(first.checkpoint), &mut |_| {}, None).unwrap();
    assert_eq!(r.steps, first.steps + 2 * spec.phases().measure);
}

#[test]
fn a_mill_with_60_degree_lifters_runs() {
    let spec = MillSpec { measure_revolutions: revolutions_for(&small_mill(), 300), ..small_mill() };
    let r = run_mill(&spec, &mut |_| {}).unwrap();
    let w = &r.checkpoint.world;
    let drum = &w.drum.as_ref().unwrap().drum;
    assert_eq!(drum.lifters.len(), 6);
    assert_eq!(drum.lifters[0].bar.face_angle_deg, 60.0);
    // base = top + 2 h cot(60)
    assert!((drum.lifters[0].bar.base_width_m() - (0.008 + 2.0 * 0.008 / 3f64.sqrt())).abs() < 1e-15);
    assert!(w.pos.iter().all(|p| p.is_finite() && p.x.hypot(p.z) < 0.075));
    assert!(r.power_torque_w.is_finite() && r.mean_contacts[1] > 0.0);
}

#[test]
fn a_two_size_mix_runs() {
    // 25 and 15 mm by mass 0.6 / 0.4 in the small mill.
    let spec = MillSpec {
        ball_sizes: vec![
            BallSize { diameter_m: 0.025, mass_fraction: 0.6 },
            BallSize { diameter_m: 0.015, mass_fraction: 0.4 },
        ],
        ..small_mill()
    };
    let spec = MillSpec { measure_revolutions: revolutions_for(&spec, 300), ..spec };
    let r = run_mill(&spec, &mut |_| {}).unwrap();
    let counts: Vec<usize> = r.ball_sizes.iter().map(|b| b.count).collect();
    let v = spec.ball_volume_m3();
    for b in &r.ball_sizes {
        let v_ball = std::f64::consts::PI / 6.0 * b.diameter_m.powi(3);
        assert!((b.count as f64 * v_ball - b.mass_fraction * v).abs() <= 0.5 * v_ball, "{b:?}");
    }
    assert_eq!(r.n_balls, counts.iter().sum::<usize>());
    let w = &r.checkpoint.world;
    assert_eq!(w.radius.iter().filter(|&&x| x == 0.0125).count(), counts[0]);
    assert_eq!(w.radius.iter().filter(|&&x| x == 0.0075).count(), counts[1]);
    // The time step is the smallest ball's (M-37).
    assert_eq!(r.dt_s, MillSpec { ball_diameter_m: 0.015, ..MillSpec::default() }.time_step());
    assert!(w.pos.iter().all(|p| p.is_finite()));
    assert!(r.spectrum.overall.events > 0);
}
