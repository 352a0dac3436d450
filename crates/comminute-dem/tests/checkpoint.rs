//! Checkpoints are checked before a restored world runs (`comminute_dem::checkpoint`): damaged
//! or edited checkpoints of a small mill and a small scene give errors, never a panic or a hang;
//! the checksum of a checkpoint file detects an edit; a scene refuses a checkpoint of another
//! scene.

use std::panic::{AssertUnwindSafe, catch_unwind};

use comminute_dem::checkpoint::{CheckpointKind, open, seal, validate_world};
use comminute_dem::mill::{Liner, MillCheckpoint, MillSpec, run_mill, run_mill_from};
use comminute_dem::scene::{ParticleSpec, SceneSpec, run_scene, run_scene_from};
use comminute_dem::walls::Plane;
use comminute_dem::world::World;
use glam::DVec3;
use serde_json::{Value, json};

/// A small mill: 0.15 m x 0.10 m, 20 mm balls, J = 0.2 (51 balls), six lifters; 50 measuring
/// steps.
fn small_mill() -> MillSpec {
    let spec = MillSpec {
        diameter_m: 0.15,
        length_m: 0.10,
        filling: 0.2,
        ball_diameter_m: 0.020,
        liner: Liner::Lifters { count: 6, height_m: 0.008, top_width_m: 0.008, face_angle_deg: 60.0 },
        settle_s: 0.02,
        warmup_revolutions: 0.01,
        ..MillSpec::default()
    };
    let steps_per_rev = std::f64::consts::TAU / spec.omega() / spec.time_step();
    MillSpec { measure_revolutions: 49.75 / steps_per_rev, ..spec }
}

/// Two 10 mm balls side by side, resting on a plane (touching it), one rolling into the other.
fn two_balls_on_a_plane() -> SceneSpec {
    let mut spec = SceneSpec::single(0.01, DVec3::new(0.0, 0.0, 0.01), DVec3::new(0.5, 0.0, 0.0));
    spec.particles.push(ParticleSpec {
        position_m: DVec3::new(0.0205, 0.0, 0.01),
        velocity_m_s: DVec3::ZERO,
        omega_rad_s: DVec3::ZERO,
        radius_m: 0.01,
        material: 0,
    });
    spec.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    spec.duration_s = 2e-4;
    spec
}

/// Corrupted copies of the world at `at` (a JSON pointer) of `cp`, each with what was done.
fn corruptions(cp: &Value, at: &str) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    let w = cp.pointer(at).unwrap().clone();
    let n = w["pos"].as_array().unwrap().len();
    let mut edit = |what: &str, f: &dyn Fn(&mut Value)| {
        let mut c = cp.clone();
        f(c.pointer_mut(at).unwrap());
        out.push((what.to_string(), c));
    };
    for key in [
        "pos",
        "vel",
        "omega",
        "radius",
        "mass",
        "material",
        "force",
        "torque",
        "inertia",
        "vel_pred",
        "omega_pred",
        "wall_slots",
        "ref_pos",
        "pairs",
        "pair_contacts",
        "id",
    ] {
        if w[key].as_array().is_some_and(|a| !a.is_empty()) {
            edit(&format!("{key} truncated"), &|w| {
                w[key].as_array_mut().unwrap().pop();
            });
        }
    }
    edit("a velocity moved to the positions", &|w| {
        let v = w["vel"].as_array_mut().unwrap().pop().unwrap();
        w["pos"].as_array_mut().unwrap().push(v);
    });
    edit("pair index out of range", &|w| w["pairs"][0] = json!([0, n + 7]));
    edit("a self pair", &|w| w["pairs"][0] = json!([1, 1]));
    edit("a pair reversed", &|w| {
        let (i, j) = (w["pairs"][0][0].clone(), w["pairs"][0][1].clone());
        w["pairs"][0] = json!([j, i]);
    });
    edit("a pair listed twice", &|w| {
        let p = w["pairs"][0].clone();
        w["pairs"].as_array_mut().unwrap().insert(0, p.clone());
        let c = w["pair_contacts"][0].clone();
        w["pair_contacts"].as_array_mut().unwrap().insert(0, c);
    });
    edit("a pair shift in a drum without period", &|w| w["pair_shift"] = json!([0.0]));
    edit("a wall the world does not have", &|w| w["wall_slots"][0][0]["wall_id"] = json!(77_777));
    edit("dt = 0", &|w| w["dt"] = json!(0.0));
    edit("dt < 0", &|w| w["dt"] = json!(-1e-5));
    edit("dt = 1e-300", &|w| w["dt"] = json!(1e-300));
    edit("time beyond the steps", &|w| w["time"] = json!(1e9));
    edit("a huge step count", &|w| w["steps"] = json!(1u64 << 62));
    edit("a negative radius", &|w| w["radius"][1] = json!(-0.01));
    edit("a zero mass", &|w| w["mass"][0] = json!(0.0));
    edit("no overlap allowed", &|w| w["max_overlap_fraction"] = json!(0.0));
    edit("a negative skin", &|w| w["skin"] = json!(-1.0));
    edit("totals of more steps than taken", &|w| w["totals"]["steps"] = json!(1u64 << 40));
    edit("contact parameters", &|w| w["ball_ball"]["e_star"] = json!(-1.0));
    edit("restitution beyond 1", &|w| w["ball_wall"]["beta"] = json!(0.5));
    if w["id"].as_array().is_some_and(|a| a.len() > 1) {
        edit("an id given twice", &|w| w["id"][1] = w["id"][0].clone());
    }
    if !w["drum"].is_null() {
        edit("a drum of negative radius", &|w| w["drum"]["drum"]["radius_m"] = json!(-0.075));
        edit("a lifter inside out", &|w| w["drum"]["drum"]["lifters"][0]["bar"]["height_m"] = json!(1.0));
        edit("ten thousand lifters", &|w| {
            let l = w["drum"]["drum"]["lifters"][0].clone();
            w["drum"]["drum"]["lifters"] = Value::Array(vec![l; 10_000]);
        });
        if !w["shell_histogram"].is_null() {
            edit("a histogram without bins", &|w| w["shell_histogram"]["bins"] = json!([]));
        }
    }
    if !w["planes"].as_array().unwrap().is_empty() {
        edit("a plane normal of length 2", &|w| w["planes"][0]["normal"] = json!([0.0, 0.0, 2.0]));
    }
    out
}

/// Runs `f`, which must fail with an error (a panic fails the test, naming `what`).
fn refused<T>(what: &str, f: impl FnOnce() -> comminute_dem::Result<T>) -> String {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(_)) => panic!("{what}: accepted"),
        Ok(Err(e)) => e.to_string(),
        Err(_) => panic!("{what}: panicked"),
    }
}

#[test]
fn damaged_mill_checkpoints_are_refused_and_the_intact_one_resumes() {
    let spec = small_mill();
    let first = run_mill(&spec, &mut |_| {}).unwrap();
    let cp = serde_json::to_value(&first.checkpoint).unwrap();
    let n = first.checkpoint.world.len();
    assert_eq!(n, 51);
    assert!(cp["world"]["id"].as_array().unwrap().len() == n, "the mill renumbers its balls");
    let cases = corruptions(&cp, "/world");
    assert!(cases.len() >= 35, "{} cases", cases.len());
    let mut messages = Vec::new();
    for (what, c) in &cases {
        let e = refused(what, || {
            let restored: MillCheckpoint = serde_json::from_value(c.clone())
                .map_err(|e| comminute_dem::DemError::Checkpoint(format!("not readable: {e}")))?;
            run_mill_from(&spec, Some(restored), &mut |_| {}, None)
        });
        messages.push((what.clone(), e));
    }
    let msg = |what: &str| &messages.iter().find(|m| m.0 == what).unwrap().1;
    assert_eq!(msg("vel truncated"), &format!("world.vel has {} entries, world.pos {n}", n - 1));
    assert!(msg("a velocity moved to the positions").contains(&format!(
        "world.vel has {} entries, world.pos {}",
        n - 1,
        n + 1
    )));
    assert!(msg("pair index out of range").contains("world.pairs[0]"), "{}", msg("pair index out of range"));
    assert!(msg("dt = 0").contains("world.dt is 0.0 s"), "{}", msg("dt = 0"));
    assert!(msg("a wall the world does not have").contains("wall 77777"));
    // The phase counters of a damaged checkpoint (they ran the settling for 2^62 steps).
    let mut far = first.checkpoint.clone();
    far.spin_up_step = 1 << 62;
    far.warmup_end_step = 1 << 62;
    let e = refused("phases beyond the mill's", || run_mill_from(&spec, Some(far), &mut |_| {}, None));
    assert!(e.contains("warmup_end_step"), "{e}");
    // Non-finite floats, which JSON cannot carry, but a checkpoint built in memory can.
    for (what, f) in [
        ("a NaN velocity", &(|c: &mut MillCheckpoint| c.world.vel[3].x = f64::NAN) as &dyn Fn(&mut MillCheckpoint)),
        ("an infinite position", &|c: &mut MillCheckpoint| c.world.pos[0].z = f64::INFINITY),
        ("a NaN drum angle", &|c: &mut MillCheckpoint| c.world.drum.as_mut().unwrap().theta = f64::NAN),
        ("a NaN speed", &|c: &mut MillCheckpoint| c.omega_rad_s = f64::NAN),
    ] {
        let mut c = first.checkpoint.clone();
        f(&mut c);
        let e = refused(what, || run_mill_from(&spec, Some(c), &mut |_| {}, None));
        assert!(e.contains("not a finite number"), "{what}: {e}");
    }
    let mut c = first.checkpoint.clone();
    c.world.vel[3].x = f64::NAN;
    assert_eq!(validate_world(&c.world).unwrap_err().to_string(), "world.vel[3][0] is NaN, not a finite number");
    // The intact checkpoint passes and runs on.
    let restored: MillCheckpoint = serde_json::from_value(cp).unwrap();
    let r = run_mill_from(&spec, Some(restored), &mut |_| {}, None).unwrap();
    assert_eq!(r.steps, first.steps + spec.phases().measure);
}

#[test]
fn damaged_scene_checkpoints_are_refused_and_the_intact_one_resumes() {
    let spec = two_balls_on_a_plane();
    let first = run_scene(&spec, &mut |_| {}).unwrap();
    let cp = serde_json::to_value(&first.world).unwrap();
    assert!(!cp["pairs"].as_array().unwrap().is_empty(), "the balls are neighbours");
    let cases = corruptions(&cp, "");
    assert!(cases.len() >= 30, "{} cases", cases.len());
    for (what, c) in &cases {
        refused(what, || {
            let restored: World = serde_json::from_value(c.clone())
                .map_err(|e| comminute_dem::DemError::Checkpoint(format!("not readable: {e}")))?;
            run_scene_from(&spec, Some(restored), &mut |_| {})
        });
    }
    let mut c = first.world.clone();
    c.omega[1].y = f64::NEG_INFINITY;
    let e = refused("an infinite spin", || run_scene_from(&spec, Some(c), &mut |_| {}));
    assert!(e.contains("world.omega[1][1] is -inf"), "{e}");
    // The intact one: the resumed run continues for another duration.
    let restored: World = serde_json::from_value(cp).unwrap();
    let r = run_scene_from(&spec, Some(restored), &mut |_| {}).unwrap();
    assert_eq!(r.steps, 2 * first.steps);
}

#[test]
fn a_scene_refuses_the_checkpoint_of_another_scene() {
    let two = two_balls_on_a_plane();
    let mut drop = SceneSpec::single(0.0125, DVec3::new(0.0, 0.0, 0.0225), DVec3::ZERO);
    drop.planes.push(Plane::new(DVec3::ZERO, DVec3::Z).unwrap());
    drop.duration_s = 2e-4;
    let dropped = run_scene(&drop, &mut |_| {}).unwrap().world;
    let e = refused("a drop for two balls", || run_scene_from(&two, Some(dropped.clone()), &mut |_| {}));
    assert!(e.contains("another scene") && e.contains("number of particles (1 against 2)"), "{e}");
    // The same particle count, another radius, another plane, another time step or gravity.
    let mut bigger = drop.clone();
    bigger.particles[0].radius_m = 0.013;
    let mut tilted = drop.clone();
    tilted.planes[0] = Plane::new(DVec3::ZERO, DVec3::new(0.0, 0.1, 1.0)).unwrap();
    let mut finer = drop.clone();
    finer.dt_fraction = 0.1;
    let mut moon = drop.clone();
    moon.gravity = DVec3::new(0.0, 0.0, -1.62);
    let mut softer = drop.clone();
    softer.restitution = 0.5;
    for (other, what) in
        [(bigger, "radii"), (tilted, "planes"), (finer, "time step"), (moon, "gravity"), (softer, "contact parameters")]
    {
        let e = refused(what, || run_scene_from(&other, Some(dropped.clone()), &mut |_| {}));
        assert!(e.contains("another scene") && e.contains(what), "{what}: {e}");
    }
    // A longer duration is the same scene.
    let longer = SceneSpec { duration_s: 4e-4, ..drop.clone() };
    assert!(run_scene_from(&longer, Some(dropped), &mut |_| {}).is_ok());
}

#[test]
fn the_checksum_of_a_checkpoint_file_detects_an_edit() {
    let spec = two_balls_on_a_plane();
    let w = run_scene(&spec, &mut |_| {}).unwrap().world;
    let text = seal(CheckpointKind::Scene, &w).unwrap();
    assert!(text.starts_with("{\"format\":\"comminute-checkpoint-2\",\"kind\":\"scene\",\"checksum\":\"sha256:"));
    let back = open::<World>(CheckpointKind::Scene, &text).unwrap();
    assert!(back.verified);
    assert_eq!(back.value.pos, w.pos);
    assert_eq!(serde_json::to_string(&back.value).unwrap(), serde_json::to_string(&w).unwrap());
    // One digit of the time changed, the checksum kept.
    let start = text.find("\"time\":").unwrap() + 7;
    let k = start + text[start..].find(|c: char| !"0123456789.eE+-".contains(c)).unwrap() - 1;
    let mut edited = text.clone().into_bytes();
    edited[k] = b'0' + (edited[k] - b'0' + 1) % 10;
    let edited = String::from_utf8(edited).unwrap();
    let e = open::<World>(CheckpointKind::Scene, &edited).unwrap_err().to_string();
    assert!(e.contains("edited or damaged"), "{e}");
    // Another kind, another format, not JSON.
    let e = open::<MillCheckpoint>(CheckpointKind::Mill, &text).unwrap_err().to_string();
    assert!(e.contains("of a scene, not of a mill"), "{e}");
    let e = open::<World>(CheckpointKind::Scene, &text.replace("checkpoint-2", "checkpoint-9")).unwrap_err();
    assert!(e.to_string().contains("format 'comminute-checkpoint-9'"), "{e}");
    assert!(
        open::<World>(CheckpointKind::Scene, "version = 1\n").unwrap_err().to_string().contains("not a checkpoint")
    );
    // A file of the earlier version (no envelope) is read, unverified.
    let old = open::<World>(CheckpointKind::Scene, &serde_json::to_string(&w).unwrap()).unwrap();
    assert!(!old.verified);
    assert_eq!(old.value.vel, w.vel);
}
