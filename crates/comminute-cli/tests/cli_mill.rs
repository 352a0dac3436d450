//! End-to-end tests of `comminute dem mill` and `comminute dem run` with a `[mill]`: lifters with
//! a face angle, ball mixes, and checkpoints that resume exactly. A small mill (0.15 m x 0.10 m,
//! 20 mm balls, J = 0.2: 51 balls) keeps them fast.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{fails, ok_json};

/// `dem mill` of the small mill with six 60-degree lifters, measuring `revs` revolutions.
fn small_mill(revs: &str) -> Vec<String> {
    [
        "dem",
        "mill",
        "--diameter-m",
        "0.15",
        "--length-m",
        "0.1",
        "--ball-filling",
        "0.2",
        "--ball-mm",
        "20",
        "--liner",
        "trapezoid",
        "--lifter-face-angle-deg",
        "60",
        "--lifters",
        "6",
        "--lifter-height-mm",
        "8",
        "--lifter-width-mm",
        "8",
        "--settle-s",
        "0.05",
        "--warmup-revolutions",
        "0.02",
        "--quiet",
        "--measure-revolutions",
        revs,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn args(v: &[String], more: &[&str]) -> Vec<String> {
    v.iter().cloned().chain(more.iter().map(|s| s.to_string())).collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Measuring revolutions that give `steps` steps, and `2 steps` when doubled.
fn revolutions_for(summary: &Value, steps: u64) -> f64 {
    let rev_s = 60.0 / summary["rpm"].as_f64().unwrap();
    (steps as f64 - 0.25) / (rev_s / summary["dt_s"].as_f64().unwrap())
}

fn world(path: &PathBuf) -> Value {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["payload"]["world"].clone()
}

#[test]
fn dem_mill_resumes_exactly_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let probe = ok_json(&strs(&small_mill("0.001")));
    assert_eq!(probe["n_balls"], 51);
    assert_eq!(probe["mill"]["lifter_face_angle_deg"], 60.0);
    assert_eq!(probe["mill"]["ball_mm"], 20.0);
    // The summary's mill is the `[mill]` table of the options: the keys of `dem run`.
    assert_eq!(probe["mill"]["liner"], "trapezoid");
    assert_eq!(probe["mill"]["lifters"], 6);
    assert_eq!(probe["mill"]["lifter_width_mm"], 8.0);
    assert_eq!(probe["mill"]["ball_filling"], 0.2);
    assert!(probe["resumed_at_s"].is_null());
    // Without --threads a mill runs on all cores.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(probe["threads"], cores as u64);
    let m = revolutions_for(&probe, 1000);
    let (once, twice) = (format!("{m}"), format!("{}", 2.0 * m));
    let (whole, first, second) = (dir.path().join("whole.json"), dir.path().join("a.json"), dir.path().join("b.json"));
    let w = ok_json(&strs(&args(&small_mill(&twice), &["--checkpoint", whole.to_str().unwrap()])));
    let a = ok_json(&strs(&args(&small_mill(&once), &["--checkpoint", first.to_str().unwrap()])));
    let b = ok_json(&strs(&args(
        &small_mill(&once),
        &["--resume", first.to_str().unwrap(), "--checkpoint", second.to_str().unwrap(), "--threads", "1"],
    )));
    assert_eq!(w["steps"], b["steps"]);
    assert_eq!(w["steps"].as_u64().unwrap(), a["steps"].as_u64().unwrap() + 1000);
    assert_eq!(b["resumed_at_s"], a["simulated_s"]);
    assert_eq!(w["simulated_s"], b["simulated_s"]);
    let (ww, wb) = (world(&whole), world(&second));
    assert_eq!(ww["pos"], wb["pos"], "bit-identical positions");
    assert_eq!(ww["vel"], wb["vel"]);
    assert_eq!(ww["omega"], wb["omega"]);
    // Another mill, or a scene's checkpoint, is refused with a message.
    let mut faster = small_mill(&once);
    faster.extend(["--speed-fraction", "0.75", "--resume", first.to_str().unwrap()].map(String::from));
    let err = fails(&strs(&faster));
    assert!(err.contains("another mill") && err.contains("speed"), "{err}");
    let scene = dir.path().join("scene.json");
    std::fs::write(&scene, serde_json::to_string(&ww).unwrap()).unwrap();
    let err = fails(&strs(&args(&small_mill(&once), &["--resume", scene.to_str().unwrap()])));
    assert!(err.contains("not a mill checkpoint"), "{err}");
}

#[test]
fn dem_run_of_a_mill_config_checkpoints_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let text = "version = 1\n[mill]\ndiameter_m = 0.15\nlength_m = 0.1\nball_filling = 0.2\nball_mm = 20\n\
        liner = \"trapezoid\"\nlifters = 6\nlifter_height_mm = 8\nlifter_top_width_mm = 8\n\
        lifter_face_angle_deg = 60\nsettle_s = 0.05\nwarmup_revolutions = 0.02\nmeasure_revolutions = 0.01\n";
    let cfg = dir.path().join("mill.toml");
    std::fs::write(&cfg, text).unwrap();
    let ck = dir.path().join("mill.json");
    let c = cfg.to_str().unwrap();
    let a = ok_json(&["dem", "run", c, "--checkpoint", ck.to_str().unwrap()]);
    assert_eq!(a["n_balls"], 51);
    assert_eq!(a["mill"]["liner"], "trapezoid");
    let b = ok_json(&["dem", "run", c, "--resume", ck.to_str().unwrap()]);
    assert_eq!(b["resumed_at_s"], a["simulated_s"]);
    // VTK snapshots of a continued run are numbered on after those of the runs before it.
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let vtk = ["--out", o, "--vtk-every-s", "1"];
    ok_json(&[&["dem", "run", c, "--checkpoint", ck.to_str().unwrap()][..], &vtk].concat());
    let count = || {
        std::fs::read_dir(out.join("vtk"))
            .unwrap()
            .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("particles_"))
            .count()
    };
    let n0 = count();
    assert!(n0 >= 1 && out.join("vtk/particles_00000.vtu").exists());
    ok_json(&[&["dem", "run", c, "--resume", ck.to_str().unwrap()][..], &vtk].concat());
    assert_eq!(count(), 2 * n0, "the continued run's snapshots come after the first run's");
    assert!(out.join(format!("vtk/particles_{n0:05}.vtu")).exists());
    // Also into another folder: the checkpoint counts the snapshots written before it.
    let out2 = dir.path().join("out2");
    let vtk2 = ["--out", out2.to_str().unwrap(), "--vtk-every-s", "1"];
    ok_json(&[&["dem", "run", c, "--resume", ck.to_str().unwrap()][..], &vtk2].concat());
    assert!(out2.join(format!("vtk/particles_{n0:05}.vtu")).exists());
    assert!(!out2.join("vtk/particles_00000.vtu").exists());
    // A checkpoint of a version that did not count them: numbered after the folder's files.
    let file: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&ck).unwrap()).unwrap();
    // (The bare payload, without the checksum's envelope, as that version wrote it.)
    let mut old = file["payload"].clone();
    assert_eq!(old["snapshots"], n0);
    old.as_object_mut().unwrap().remove("snapshots");
    let old_ck = dir.path().join("old.json");
    std::fs::write(&old_ck, old.to_string()).unwrap();
    ok_json(&[&["dem", "run", c, "--resume", old_ck.to_str().unwrap()][..], &vtk].concat());
    assert_eq!(count(), 3 * n0);
    assert!(out.join(format!("vtk/particles_{:05}.vtu", 2 * n0)).exists());
    assert!(b["simulated_s"].as_f64().unwrap() > a["simulated_s"].as_f64().unwrap());
    // The same checkpoint with another [mill] is refused.
    let other = dir.path().join("other.toml");
    std::fs::write(&other, text.replace("ball_filling = 0.2", "ball_filling = 0.25")).unwrap();
    let err = fails(&["dem", "run", other.to_str().unwrap(), "--resume", ck.to_str().unwrap()]);
    assert!(err.contains("another mill") && err.contains("ball charge"), "{err}");
}

#[test]
fn dem_mill_with_a_ball_mix() {
    let mut mix = small_mill("0.01");
    let k = mix.iter().position(|a| a == "--ball-mm").unwrap();
    mix[k] = "--ball-sizes-mm".into();
    mix[k + 1] = "25,15".into();
    let v = ok_json(&strs(&args(&mix, &["--ball-mass-fractions", "0.6,0.4"])));
    let sizes = v["ball_sizes"].as_array().unwrap();
    assert_eq!(sizes.len(), 2);
    assert_eq!(sizes[0]["diameter_mm"], 25.0);
    let n: u64 = sizes.iter().map(|s| s["count"].as_u64().unwrap()).sum();
    assert_eq!(v["n_balls"].as_u64().unwrap(), n);
    // Each size's mass within one ball of its fraction.
    let charge = 0.2 * 0.6 * std::f64::consts::PI * 0.075f64.powi(2) * 0.1;
    for s in sizes {
        let v_ball = std::f64::consts::PI / 6.0 * (s["diameter_mm"].as_f64().unwrap() * 1e-3).powi(3);
        let want = s["mass_fraction"].as_f64().unwrap() * charge / v_ball;
        assert!((s["count"].as_f64().unwrap() - want).abs() <= 0.5, "{s}");
    }
    assert_eq!(v["mill"]["ball_sizes_mm"], serde_json::json!([25.0, 15.0]));
    assert!(v["mill"].get("ball_mm").is_none(), "{}", v["mill"]);
    // The old spelling of a mix is refused with the option that takes it.
    let old: Vec<String> = small_mill("0.01").into_iter().map(|a| if a == "20" { "25,15".into() } else { a }).collect();
    let e = fails(&strs(&old));
    assert!(e.contains("--ball-sizes-mm 25,15"), "{e}");
    let e = fails(&strs(&args(&mix, &["--ball-mass-fractions", "0.5,0.4"])));
    assert!(e.contains("sum to 0.9"), "{e}");
    assert!(fails(&strs(&mix)).contains("--ball-mass-fractions"));
    assert!(fails(&strs(&args(&mix, &["--ball-mass-fractions", "1"]))).contains("1 values for 2"));
    // One size with a fraction of 1 is today's one-size mill.
    let one = ok_json(&strs(&small_mill("0.01")));
    let mut listed = small_mill("0.01");
    let k = listed.iter().position(|a| a == "--ball-mm").unwrap();
    listed[k] = "--ball-sizes-mm".into();
    let one_listed = ok_json(&strs(&args(&listed, &["--ball-mass-fractions", "1"])));
    assert!(fails(&strs(&args(&small_mill("0.01"), &["--ball-mass-fractions", "1"]))).contains("needs ball_sizes_mm"));
    assert_eq!(one["power_torque_w"], one_listed["power_torque_w"]);
    assert_eq!(one["ball_sizes"][0]["count"], 51);
}

#[test]
fn lifter_options_are_checked() {
    let base = ["dem", "mill", "--measure-revolutions", "0.01", "--quiet"];
    fn with<'a>(base: &[&'a str], more: &[&'a str]) -> Vec<&'a str> {
        base.iter().chain(more).copied().collect()
    }
    assert!(fails(&with(&base, &["--liner", "trapezoid"])).contains("--lifter-face-angle-deg"));
    assert!(fails(&with(&base, &["--lifter-face-angle-deg", "60"])).contains("liner = \"trapezoid\""));
    assert!(fails(&with(&base, &["--liner", "trapezoid", "--lifter-face-angle-deg", "120"])).contains("(0, 90]"));
    assert!(fails(&with(&base, &["--liner", "smooth", "--lifters", "4"])).contains("no lifter bars"));
    let e = fails(&with(&base, &["--lifters", "0"]));
    assert!(e.contains("lifters (--lifters) = 0") && e.contains("at least one"), "{e}");
    // `--lifters` was the liner profile: a profile there is refused, naming the option to use.
    let e = fails(&with(&base, &["--lifters", "smooth"]));
    assert!(e.contains("the liner profile is --liner smooth"), "{e}");
    // The old spellings of the other options still work (hidden aliases).
    assert!(fails(&with(&base, &["--lifter-count", "0"])).contains("at least one"));
    assert!(
        fails(&with(&base, &["--filling", "0.9"]))
            .contains("ball_filling (--ball-filling) = 0.9: must lie in (0, 0.6)")
    );
    assert!(
        fails(&with(&base, &["--speed-fraction", "2"]))
            .contains("speed_fraction (--speed-fraction) = 2: must lie in (0, 2)")
    );
}

const TINY_ORE_MILL: &str = "version = 1
[mill]
diameter_m = 0.1
length_m = 0.03
speed_fraction = 0.75
ball_filling = 0.35
ball_mm = 10.0
liner = \"smooth\"
[ore]
material = \"copper_ore\"
king_alpha = 0.8
fracture_energy_scale = 0.001
feed_sizes_mm = [4.0]
feed_mass_fractions = [1.0]
powder_filling = 0.5
cutoff_mm = 1.5
grind_s = 0.04
sample_every_s = 0.02
";

#[test]
fn dem_run_grinds_an_ore_charge_and_compares_with_the_population_balance() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cfg = dir.join("ore.toml");
    std::fs::write(&cfg, TINY_ORE_MILL).unwrap();
    let out = dir.join("out");
    let s = ok_json(&[
        "dem",
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--vtk-every-s",
        "1",
    ]);
    assert!(s["n_feed_particles"].as_u64().unwrap() > 10);
    assert_eq!(s["periodic"], false);
    let dem = s["dem_passing_final"].as_array().unwrap();
    let pbm = s["pbm_passing_final"].as_array().unwrap();
    assert_eq!(dem.len(), s["sieves_mm"].as_array().unwrap().len());
    assert_eq!(pbm.len(), dem.len());
    assert!(pbm.iter().all(|v| (0.0..=1.0).contains(&v.as_f64().unwrap())));
    // The feed and two samples in both products; snapshots colour by size and damage.
    for f in ["product.csv", "pbm-product.csv"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert_eq!(text.lines().count(), 4, "{f}: {text}");
        assert!(text.starts_with("time_s,passing_"), "{f}");
    }
    assert!(std::fs::read_to_string(out.join("breakage.csv")).unwrap().starts_with("time_s,particle_id,"));
    assert!(std::fs::read_to_string(out.join("index.html")).unwrap().contains("population balance"));
    let vtu = std::fs::read_to_string(out.join("vtk/particles_00002.vtu")).unwrap();
    assert!(vtu.contains("Name=\"diameter_mm\"") && vtu.contains("Name=\"damage\""));
    // The particles in the order of their ids (the run renumbers them), each id once.
    let ids = vtu_values(&vtu, "id");
    assert!(ids.len() > 10 && ids.windows(2).all(|w| w[0] < w[1]), "ids {ids:?}");
    // An [ore] without a [mill], and an unknown key, are refused with their key named.
    std::fs::write(&cfg, TINY_ORE_MILL.replace("[mill]", "[run]\nduration_s = 1\n[other]")).unwrap();
    let e = fails(&["dem", "run", cfg.to_str().unwrap()]);
    assert!(e.contains("other") || e.contains("ore"), "{e}");
    std::fs::write(&cfg, TINY_ORE_MILL.replace("grind_s", "grind_time_s")).unwrap();
    let e = fails(&["dem", "run", cfg.to_str().unwrap()]);
    assert!(e.contains("grind_time_s"), "{e}");
}

#[test]
fn dem_run_grinds_an_ore_charge_with_a_ball_mix() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("ore.toml");
    let text = TINY_ORE_MILL.replace("ball_mm = 10.0", "ball_sizes_mm = [12, 8]\nball_mass_fractions = [0.5, 0.5]");
    std::fs::write(&cfg, &text).unwrap();
    let out = tmp.path().join("out");
    let s = ok_json(&[
        "dem",
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--vtk-every-s",
        "1",
    ]);
    // Both ball sizes in the charge (the snapshot's diameters), the ore ground and sampled.
    let vtu = std::fs::read_to_string(out.join("vtk/particles_00000.vtu")).unwrap();
    let d = vtu_values(&vtu, "diameter_mm");
    let n_balls = s["n_balls"].as_u64().unwrap() as usize;
    for size in [12.0, 8.0] {
        assert!(d[..n_balls].iter().any(|&x| (x - size).abs() < 1e-9), "no {size} mm ball in {:?}", &d[..n_balls]);
    }
    assert!(s["n_feed_particles"].as_u64().unwrap() > 10);
    assert_eq!(std::fs::read_to_string(out.join("product.csv")).unwrap().lines().count(), 4);
    // The population balance takes one ball size: it is skipped, and says why.
    assert!(s["pbm_skipped"].as_str().unwrap().contains("one ball size"), "{}", s["pbm_skipped"]);
    assert!(s["pbm_passing_final"].is_null() || s["pbm_passing_final"].as_array().is_some_and(|a| a.is_empty()));
}

/// The values of the point-data array `name` of a `.vtu` file's text.
fn vtu_values(vtu: &str, name: &str) -> Vec<f64> {
    let at = vtu.find(&format!("Name=\"{name}\"")).unwrap_or_else(|| panic!("no {name} array"));
    let values = &vtu[vtu[at..].find('>').unwrap() + at + 1..];
    values[..values.find('<').unwrap()].split_whitespace().map(|v| v.parse().unwrap()).collect()
}

/// The reference STL drum of the lab mill (8 square lifters), if the shared benchmarks are there.
fn reference_stl() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/benchmarks/liggghts/meshes/mill_D300_L300_8sq10.stl");
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: {} is not there", p.display());
        None
    }
}

#[test]
fn dem_mill_runs_on_the_reference_stl_drum() {
    let Some(stl) = reference_stl() else { return };
    let stl = stl.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cp = dir.path().join("cp.json");
    // The lab mill on its STL drum for a few hundred steps, with a snapshot and a checkpoint.
    let lab = |more: &[&str]| -> Vec<String> {
        let base = [
            "dem",
            "mill",
            "--drum-stl",
            stl,
            "--rolling",
            "liggghts",
            "--settle-s",
            "0.002",
            "--warmup-revolutions",
            "0",
        ];
        base.iter().chain(more).map(|s| s.to_string()).collect()
    };
    let s = ok_json(&strs(&lab(&[
        "--measure-revolutions",
        "0.002",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--vtk-every-s",
        "1",
        "--checkpoint",
        cp.to_str().unwrap(),
    ])));
    assert_eq!(s["n_balls"], 467);
    assert_eq!(s["mill"]["drum_stl"], stl);
    assert_eq!(s["mill"]["drum_stl_triangles"], 1104);
    assert!(s["mill"].get("lifters").is_none() && s["mill"].get("liner").is_none(), "{}", s["mill"]);
    assert!(s["power_torque_w"].as_f64().unwrap().is_finite());
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["mill"]["drum_stl_triangles"], 1104);
    // The snapshot draws the mesh (not the empty analytic triangulation).
    let drum = std::fs::read_to_string(out.join("vtk/drum_00000.vtu")).unwrap();
    assert!(drum.contains("NumberOfCells=\"1104\""), "{}", &drum[..300]);
    // The run continues from its checkpoint; the analytic drum is another mill.
    let r = ok_json(&strs(&lab(&["--measure-revolutions", "0.001", "--quiet", "--resume", cp.to_str().unwrap()])));
    assert_eq!(r["resumed_at_s"], s["simulated_s"]);
    let analytic: Vec<String> =
        ["dem", "mill", "--settle-s", "0.002", "--warmup-revolutions", "0", "--rolling", "liggghts"]
            .iter()
            .chain(&["--measure-revolutions", "0.001", "--quiet", "--resume", cp.to_str().unwrap()])
            .map(|s| s.to_string())
            .collect();
    let e = fails(&strs(&analytic));
    assert!(e.contains("drum"), "{e}");
    // Lifter options do not go with an STL drum.
    let e = fails(&strs(&lab(&["--measure-revolutions", "0.001", "--lifters", "4"])));
    assert!(e.contains("--lifters") && e.contains("leave out the liner keys"), "{e}");

    // `dem run` with `drum_stl` relative to the config file, its scale, and its errors.
    std::fs::create_dir_all(dir.path().join("meshes")).unwrap();
    std::fs::copy(stl, dir.path().join("meshes/drum.stl")).unwrap();
    let cfg = dir.path().join("mill.toml");
    let text = "version = 1\n[mill]\ndrum_stl = \"meshes/drum.stl\"\nstl_scale_m_per_unit = 1.0\nrolling = \"liggghts\"\n\
        settle_s = 0.002\nwarmup_revolutions = 0\nmeasure_revolutions = 0.001\n";
    std::fs::write(&cfg, text).unwrap();
    let s = ok_json(&["dem", "run", cfg.to_str().unwrap(), "--quiet"]);
    assert_eq!(s["n_balls"], 467);
    assert_eq!(s["mill"]["drum_stl_triangles"], 1104);
    assert!(s["mill"]["drum_stl"].as_str().unwrap().ends_with("drum.stl"));
    for (body, key) in [
        (text.replace("drum.stl", "missing.stl"), "missing.stl"),
        (text.replace("stl_scale_m_per_unit", "stl_scale"), "stl_scale"),
        (format!("{text}lifters = 4\n"), "mill.lifters"),
        (text.replace("drum_stl = \"meshes/drum.stl\"\n", "").replace("1.0", "0.001"), "mill.stl_scale_m_per_unit"),
    ] {
        std::fs::write(&cfg, &body).unwrap();
        let e = fails(&["dem", "run", cfg.to_str().unwrap()]);
        assert!(e.contains(key), "{body}: {e}");
    }
    // An STL in mm read as metres is refused by the size check.
    std::fs::write(&cfg, text.replace("1.0", "1000.0")).unwrap();
    let e = fails(&["dem", "run", cfg.to_str().unwrap()]);
    assert!(e.contains("scale"), "{e}");

    // An ore mill on the STL drum: the summary counts the mesh, the snapshots draw it.
    let ore = "version = 1\n[mill]\ndrum_stl = \"meshes/drum.stl\"\n[ore]\nmaterial = \"copper_ore\"\n\
        king_alpha = 0.8\nfeed_sizes_mm = [12.0]\nfeed_mass_fractions = [1.0]\npowder_filling = 0.3\n\
        cutoff_mm = 4.0\ngrind_s = 0.002\nsample_every_s = 0.001\n";
    std::fs::write(&cfg, ore).unwrap();
    let ore_out = dir.path().join("ore");
    let s = ok_json(&[
        "dem",
        "run",
        cfg.to_str().unwrap(),
        "--quiet",
        "--out",
        ore_out.to_str().unwrap(),
        "--vtk-every-s",
        "1",
    ]);
    assert_eq!(s["drum_stl_triangles"], 1104);
    assert_eq!(s["n_balls"], 467);
    assert!(s["n_feed_particles"].as_u64().unwrap() > 100);
    let drum = std::fs::read_to_string(ore_out.join("vtk/drum_00000.vtu")).unwrap();
    assert!(drum.contains("NumberOfCells=\"1104\""), "{}", &drum[..300]);
}

#[test]
fn a_missing_file_is_reported_once() {
    let e = fails(&["dem", "run", "/nonexistent/mill.toml"]);
    assert!(e.contains("/nonexistent/mill.toml"), "{e}");
    assert_eq!(e.matches("os error").count(), 1, "{e}");
}

#[test]
fn dem_mill_periodic_along_the_axis() {
    let v = ok_json(&strs(&args(&small_mill("0.05"), &["--periodic"])));
    assert_eq!(v["mill"]["periodic"], true);
    assert_eq!(v["n_balls"], 51);
    assert!(v["power_torque_w"].as_f64().unwrap() > 0.0);
    let closed = ok_json(&strs(&small_mill("0.05")));
    assert!(closed["mill"].get("periodic").is_none());
    let e = fails(&strs(&args(&small_mill("0.05"), &["--periodic", "--drum-stl", "no-such.stl"])));
    assert!(e.contains("--periodic") && e.contains("analytic drum"), "{e}");
    // Too short a slice for the balls.
    let mut short = small_mill("0.05");
    let k = short.iter().position(|a| a == "0.1").unwrap();
    short[k] = "0.04".into();
    let e = fails(&strs(&args(&short, &["--periodic"])));
    assert!(e.contains("too short"), "{e}");
}

/// An ore mill in a periodic slice (no end plates) grinds; the summary says it is periodic.
#[test]
fn dem_run_grinds_ore_in_a_periodic_slice() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("ore.toml");
    let periodic = TINY_ORE_MILL.replace("length_m = 0.03\n", "length_m = 0.03\nperiodic = true\n");
    assert_ne!(periodic, TINY_ORE_MILL);
    std::fs::write(&cfg, periodic.replace("grind_s = 0.04", "grind_s = 0.02")).unwrap();
    let s = ok_json(&["dem", "run", cfg.to_str().unwrap(), "--quiet"]);
    assert_eq!(s["periodic"], true);
    assert!(s["n_feed_particles"].as_u64().unwrap() > 0);
    assert!(s["power_torque_w"].as_f64().unwrap().is_finite());
    let passing: Vec<f64> = s["dem_passing_final"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(passing.windows(2).all(|w| w[0] <= w[1]), "{passing:?}");
}

#[test]
fn dem_run_ore_mill_resumes_from_its_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (whole_cfg, half_cfg) = (dir.join("whole.toml"), dir.join("half.toml"));
    std::fs::write(&whole_cfg, TINY_ORE_MILL).unwrap();
    std::fs::write(&half_cfg, TINY_ORE_MILL.replace("grind_s = 0.04", "grind_s = 0.02")).unwrap();
    let cp = dir.join("ore-cp.json");
    let p = |x: &PathBuf| x.to_str().unwrap().to_string();
    let whole = ok_json(&["dem", "run", &p(&whole_cfg), "--quiet"]);
    let first = ok_json(&["dem", "run", &p(&half_cfg), "--quiet", "--checkpoint", &p(&cp)]);
    assert!(first["resumed_at_s"].is_null());
    let out = dir.join("out");
    let second = ok_json(&[
        "dem",
        "run",
        &p(&half_cfg),
        "--quiet",
        "--resume",
        &p(&cp),
        "--out",
        &p(&out),
        "--vtk-every-s",
        "1",
        "--collisions",
    ]);
    // The same grind as the uninterrupted one: steps, products, breakage and power.
    assert!(second["resumed_at_s"].as_f64().unwrap() > 0.019);
    for k in ["steps", "simulated_s", "dem_passing_final", "breakage_events", "power_torque_w", "particles_final"] {
        assert_eq!(second[k], whole[k], "{k}");
    }
    // The product over the whole grind; the VTK snapshots numbered on (feed and first sample in
    // the first run, so the continued run starts at 2).
    let text = std::fs::read_to_string(out.join("product.csv")).unwrap();
    assert_eq!(text.lines().count(), 4, "{text}");
    assert!(out.join("vtk/particles_00002.vtu").exists() && !out.join("vtk/particles_00000.vtu").exists());
    // The media's collisions of the whole grind (balls with balls and walls: ids below the balls').
    let csv = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    assert!(csv.starts_with("type,i,j,t_start_s"));
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(rows.len() > 50, "{} collisions", rows.len());
    let n_balls = whole["n_balls"].as_u64().unwrap();
    assert!(rows.iter().all(|r| r.split(',').nth(1).unwrap().parse::<u64>().unwrap() < n_balls));
    let started = |r: &&str| r.split(',').nth(3).unwrap().parse::<f64>().unwrap();
    assert!(rows.iter().any(|r| started(r) < 0.02), "events of the first run");
    assert!(fails(&["dem", "run", &p(&whole_cfg), "--quiet", "--collisions"]).contains("--out"));
    // Another ore is not this checkpoint's grind.
    std::fs::write(&half_cfg, TINY_ORE_MILL.replace("grind_s = 0.04", "grind_s = 0.02").replace("[4.0]", "[3.5]"))
        .unwrap();
    let e = fails(&["dem", "run", &p(&half_cfg), "--quiet", "--resume", &p(&cp)]);
    assert!(e.contains("differs"), "{e}");
}

/// A mill of millions of balls is refused at once with the estimate and the flag that runs it,
/// a zero time step names `--dt-s`, and a time step far too long says which contact limits it.
#[test]
fn huge_mills_and_bad_time_steps_are_refused_before_running() {
    let t = std::time::Instant::now();
    let err = fails(&["dem", "mill", "--ball-mm", "1", "--quiet"]);
    assert!(
        err.contains("about 7290000 particles") && err.contains("21.9 GB") && err.contains("--allow-large"),
        "{err}"
    );
    assert!(t.elapsed().as_secs_f64() < 10.0);
    let err = fails(&["dem", "mill", "--dt-s", "0", "--quiet"]);
    assert!(err.contains("dt_s (--dt-s) = 0 s") && err.contains("positive"), "{err}");
    let err = fails(&["dem", "mill", "--dt-s", "1e-3", "--quiet"]);
    assert!(err.contains("times the critical time step") && err.contains("set dt_s (--dt-s) below"), "{err}");
}
