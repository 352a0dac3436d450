//! The pipeline end to end on small problems: conservation and ordering of the products,
//! progress and stopping, identical results for any thread count, the sweep's cache, and the
//! errors of bad input.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use comminute_dem::progress::Stoppable;
use comminute_io::materials::MaterialLibrary;
use comminute_io::simulate_config::{parse_simulate_config, read_simulate_config};
use comminute_sim::simulate::{RunOptions, simulate};
use comminute_sim::sweep::SweepPlan;

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

/// A small DEM mill (51 balls of 20 mm, half a revolution measured): about a second.
const SMALL_MILL: &str = r#"
version = 1
[mill]
diameter_m = 0.15
length_m = 0.10
speed_fraction = 0.70
ball_filling = 0.20
ball_mm = 20.0
settle_s = 0.05
warmup_revolutions = 0.05
measure_revolutions = 0.5
[material]
name = "copper_ore"
[sieves]
top_mm = 4.75
ratio = 1.4142135623730951
classes = 10
[feed]
monosize_class = 2
[holdup]
powder_filling = 1.0
[output]
times_min = [1, 5]
"#;

/// The summary without the machine's measures.
fn without_timings(mut v: serde_json::Value) -> serde_json::Value {
    fn mask(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m.iter_mut() {
                    if k.contains("wall") || k.contains("steps_per_s") {
                        *x = serde_json::Value::Null;
                    } else {
                        mask(x);
                    }
                }
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(mask),
            _ => {}
        }
    }
    mask(&mut v);
    v
}

#[test]
fn simulate_from_spectrum_tables_conserves_mass_and_grinds_finer_with_time() {
    let cfg = read_simulate_config(&examples().join("simulate-from-spectra.toml")).unwrap();
    let sim = simulate(&cfg, &MaterialLibrary::builtin(), &RunOptions::default(), &mut |_: f64| {}).unwrap();
    assert!(sim.dem.is_none());
    assert_eq!(sim.power_w, Some(111.4));
    let batch = &sim.mechanistic.batch;
    assert_eq!(batch.times_s.len(), cfg.times_s.len() + 1);
    for w in &batch.retained {
        let total: f64 = w.iter().sum();
        assert!((total - 1.0).abs() < 1e-6, "mass {total}");
    }
    // The P80 falls with time; the rates are positive for every breakable class.
    let p80: Vec<f64> = sim.mechanistic.p80_m.iter().map(|p| p.unwrap()).collect();
    assert!(p80.windows(2).all(|w| w[1] < w[0]), "{p80:?}");
    assert_eq!(sim.mechanistic.rates.len(), cfg.sieves.n_classes() - 1);
    assert!(sim.mechanistic.rates.iter().all(|r| r.rate_per_s > 0.0));
    let s = sim.summary(sim.wall_s);
    assert_eq!(s["spectrum_source"], "tables");
    assert_eq!(s["k_per_min"].as_array().unwrap().len(), cfg.sieves.n_classes() - 1);
    assert!((s["specific_power_kw_t"].as_f64().unwrap() - 111.4 / sim.holdup_kg).abs() < 1e-9);
}

#[test]
fn a_dem_simulation_reports_progress_to_the_end_and_does_not_depend_on_the_threads() {
    let cfg = parse_simulate_config(Path::new("small.toml"), SMALL_MILL).unwrap();
    let lib = MaterialLibrary::builtin();
    let mut seen = Vec::new();
    let one = simulate(&cfg, &lib, &RunOptions { threads: 1, allow_large: false }, &mut |f: f64| seen.push(f)).unwrap();
    assert!(seen.len() > 10, "{} reports", seen.len());
    assert!(seen.windows(2).all(|w| w[1] >= w[0]), "progress goes forward");
    assert_eq!(*seen.last().unwrap(), 1.0);
    let dem = one.dem.as_ref().unwrap();
    assert!(dem.n_balls > 20 && dem.power_w > 0.0);
    assert!(!dem.energies_ball_ball_j.is_empty());
    let two = simulate(&cfg, &lib, &RunOptions { threads: 2, allow_large: false }, &mut |_: f64| {}).unwrap();
    assert_eq!(without_timings(one.summary(0.0)), without_timings(two.summary(0.0)));
    assert_eq!(one.dem.as_ref().unwrap().energies_ball_wall_j, two.dem.as_ref().unwrap().energies_ball_wall_j);
}

#[test]
fn a_progress_observer_stops_a_run_with_an_error_that_says_so() {
    let cfg = parse_simulate_config(Path::new("small.toml"), SMALL_MILL).unwrap();
    let mut stop = Stoppable(|f: f64| if f >= 0.3 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) });
    let e = simulate(&cfg, &MaterialLibrary::builtin(), &RunOptions::default(), &mut stop).unwrap_err();
    assert!(e.is_stopped(), "{e}");
    assert!(!e.is_input());
    assert!(e.to_string().contains("stopped at"), "{e}");
}

#[test]
fn a_sweep_reuses_its_cache_and_gives_the_same_rows() {
    let text = SMALL_MILL.replace(
        "[material]",
        "[sweep]\nspeed_fraction = [0.60, 0.70]\nmaterial = [\"copper_ore\", \"limestone_2\"]\n[material]",
    );
    let cfg = parse_simulate_config(Path::new("sweep.toml"), &text).unwrap();
    let lib = MaterialLibrary::builtin();
    let plan = SweepPlan::new(&cfg, &lib).unwrap();
    assert_eq!(plan.points.len(), 4);
    // The reference (0.70) is one of the grid's two mills.
    assert_eq!(plan.mills.len(), 2);
    let cache = tempfile::tempdir().unwrap();
    let mut last = 0.0;
    let first = plan.run(&lib, cache.path(), false, &mut |f: f64| last = f).unwrap();
    assert_eq!(last, 1.0);
    assert_eq!(first.summary["dem_runs"], 2);
    assert_eq!(std::fs::read_dir(cache.path()).unwrap().count(), 2);
    let again = plan.run(&lib, cache.path(), false, &mut |_: f64| {}).unwrap();
    assert_eq!(again.summary["dem_cached"], 2);
    let col = first.header.iter().position(|h| h == "dem_cached").unwrap();
    for (a, b) in first.rows.iter().zip(&again.rows) {
        let strip =
            |r: &[String]| r.iter().enumerate().filter(|(i, _)| *i != col).map(|x| x.1.clone()).collect::<Vec<_>>();
        assert_eq!(strip(a), strip(b));
    }
    // S1 ratio 1 at the reference condition, for each material.
    let s1r = first.header.iter().position(|h| h == "S1_ratio").unwrap();
    let speed = first.header.iter().position(|h| h == "speed_fraction").unwrap();
    for r in first.rows.iter().filter(|r| r[speed] == "0.7") {
        assert!((r[s1r].parse::<f64>().unwrap() - 1.0).abs() < 1e-12, "{r:?}");
    }
    assert_eq!(first.csv().lines().count(), 5);
}

#[test]
fn bad_input_is_an_input_error_naming_the_file_or_the_material() {
    let lib = MaterialLibrary::builtin();
    let cfg = parse_simulate_config(Path::new("small.toml"), SMALL_MILL).unwrap();
    let e = SweepPlan::new(&cfg, &lib).unwrap_err();
    assert!(e.is_input() && e.to_string().contains("small.toml: no [sweep] table"), "{e}");
    let other = parse_simulate_config(Path::new("m.toml"), &SMALL_MILL.replace("copper_ore", "unobtainium")).unwrap();
    let e = simulate(&other, &lib, &RunOptions::default(), &mut |_: f64| {}).unwrap_err();
    assert!(e.is_input() && e.to_string().contains("unobtainium"), "{e}");
}

/// A plan of three speeds (the reference 0.70 among them) with two materials, without a DEM.
fn three_speed_plan(materials: &str, lib: &MaterialLibrary) -> SweepPlan {
    let text = SMALL_MILL.replace(
        "[material]",
        &format!("[sweep]\nspeed_fraction = [0.60, 0.70, 0.80]\nmaterial = {materials}\n[material]"),
    );
    let cfg = parse_simulate_config(Path::new("sweep.toml"), &text).unwrap();
    SweepPlan::new(&cfg, lib).unwrap()
}

#[test]
fn the_schedule_hands_out_the_largest_dem_first_and_each_model_after_its_mill() {
    use comminute_sim::sweep::{Schedule, Work, dem_cost};
    let lib = MaterialLibrary::builtin();
    let plan = three_speed_plan("[\"copper_ore\", \"limestone_2\"]", &lib);
    // The slowest speed takes the most steps for the same revolutions.
    let order = plan.dem_order();
    assert_eq!(order.len(), 3);
    let speeds: Vec<f64> = order.iter().map(|&k| plan.mills[k].speed_fraction).collect();
    assert_eq!(speeds, [0.60, 0.70, 0.80]);
    assert!(dem_cost(&plan.mills[order[0]]) > dem_cost(&plan.mills[order[2]]));
    let tasks = plan.model_tasks();
    assert_eq!(tasks.len(), 6, "the reference (0.70) is a grid point: no task of its own");
    let mut s = Schedule::new(&plan);
    let handed: Vec<Work> = (0..3).map(|_| s.next_work().unwrap()).collect();
    assert_eq!(handed, order.iter().map(|&k| Work::Dem(k)).collect::<Vec<_>>());
    // Nothing is ready until a DEM finishes; then only the tasks of that mill.
    assert_eq!(s.next_work(), None);
    assert!(s.dem_finished(order[2], true).is_empty());
    let mut models = Vec::new();
    while let Some(Work::Model(t)) = s.next_work() {
        assert_eq!(plan.task_mill(&tasks[t]), order[2]);
        models.push(t);
    }
    assert_eq!(models.len(), 2);
    // A failed DEM fails its tasks, which are never handed out.
    let failed = s.dem_finished(order[0], false);
    assert_eq!(failed.len(), 2);
    assert!(failed.iter().all(|&t| plan.task_mill(&tasks[t]) == order[0]));
    assert!(s.dem_finished(order[1], true).is_empty());
    for _ in 0..2 {
        assert!(matches!(s.next_work(), Some(Work::Model(_))));
    }
    assert_eq!(s.next_work(), None, "four model tasks still out");
    for _ in 0..4 {
        s.model_finished();
    }
    assert_eq!(s.next_work(), Some(Work::Stop));
}

#[test]
fn a_condition_that_fails_does_not_stop_the_others_and_the_rerun_does_the_rest() {
    let builtin = MaterialLibrary::builtin();
    // `my_ore` is a user material (examples/my-ore.toml): not in the built-in library.
    let plan = three_speed_plan("[\"copper_ore\", \"my_ore\"]", &builtin);
    assert_eq!(plan.point_errors.iter().filter(|e| e.is_some()).count(), 3);
    let cache = tempfile::tempdir().unwrap();
    let e = plan.run(&builtin, cache.path(), false, &mut |_: f64| {}).unwrap_err();
    match &e {
        comminute_sim::SimError::Sweep { failures, conditions } => {
            assert_eq!((failures.len(), *conditions), (3, 6));
            assert!(failures.iter().all(|f| f.condition.starts_with("my_ore at D = 0.15 m")), "{failures:?}");
            assert!(failures[0].error.contains("my_ore"), "{failures:?}");
        }
        other => panic!("{other}"),
    }
    assert!(!e.is_input() && !e.is_stopped());
    assert!(e.to_string().contains("3 of 6 sweep conditions failed"), "{e}");
    // Every mill's DEM finished and is cached.
    assert_eq!(std::fs::read_dir(cache.path()).unwrap().count(), 3);
    let lib = MaterialLibrary::with_user_file(Some(&examples().join("my-ore.toml"))).unwrap();
    let plan = three_speed_plan("[\"copper_ore\", \"my_ore\"]", &lib);
    let r = plan.run(&lib, cache.path(), false, &mut |_: f64| {}).unwrap();
    assert_eq!((r.summary["dem_runs"].as_u64(), r.summary["dem_cached"].as_u64()), (Some(0), Some(3)));
    assert_eq!(r.rows.len(), 6);
    // A sweep in which no condition can run is refused before any DEM.
    let text = SMALL_MILL.replace("[material]", "[sweep]\nmaterial = [\"my_ore\"]\n[material]");
    let cfg = parse_simulate_config(Path::new("sweep.toml"), &text).unwrap();
    let e = SweepPlan::new(&cfg, &builtin).unwrap_err();
    assert!(e.is_input() && e.to_string().contains("my_ore"), "{e}");
}
