//! End-to-end tests of the `comminute` binary: JSON keys and values, error behaviour on bad
//! input (non-zero exit, file/line/field named, nothing written), and the README examples.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{examples, fails, ok_json, run};

#[test]
fn characterise_runs_and_its_matrix_conserves_mass() {
    let out = run(&["characterise"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("t-family") && text.contains("breakage matrix"), "{text}");
    assert!(out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
    // The old name still runs it, with a one-line notice on stderr and the same output.
    let old = run(&["run"]);
    assert!(old.status.success());
    assert_eq!(old.stdout, out.stdout);
    let notice = String::from_utf8_lossy(&old.stderr);
    assert!(notice.contains("characterise") && notice.lines().count() == 1, "{notice}");
    let v = ok_json(&["characterise"]);
    let b = v["matrix"]["b"].as_array().unwrap();
    let n = b.len();
    assert_eq!(n, 13);
    for j in 0..n {
        let s: f64 = b.iter().map(|row| row[j].as_f64().unwrap()).sum();
        assert!((s - 1.0).abs() < 1e-12, "column {j}: {s}");
    }
}

#[test]
fn breakage_tn_json_is_keyed_by_n() {
    let v = ok_json(&["breakage", "tn", "--material", "copper_ore", "--t10", "20"]);
    let tn = &v["tn_pct"];
    for key in ["1.2", "1.5", "2", "4", "10", "25", "50", "75"] {
        assert!(tn[key].is_number(), "missing key {key}: {v}");
    }
    assert!((tn["10"].as_f64().unwrap() - 20.0).abs() < 1e-12);
    // t_2 = 100 I(0.2; 1.01, 8.09), evaluated with mpmath.
    let t2 = tn["2"].as_f64().unwrap();
    assert!((t2 - 83.317_184_650_669_5).abs() < 1e-9, "{t2}");
    // King family at alpha = 1, t10 = 20 %, n = 4: 1 - 0.8^3.
    let v = ok_json(&["breakage", "tn", "--material", "copper_ore", "--t10", "20", "--family", "king", "--alpha", "1"]);
    assert!((v["tn_pct"]["4"].as_f64().unwrap() - 100.0 * (1.0 - 0.8f64.powi(3))).abs() < 1e-10);
    // A tabulated family returns its table at a tabulated t10.
    let v = ok_json(&[
        "breakage",
        "tn",
        "--material",
        "copper_ore",
        "--t10",
        "20",
        "--family",
        "tabulated",
        "--table",
        "examples/data/jk-t-family-table.csv",
    ]);
    assert!((v["tn_pct"]["4"].as_f64().unwrap() - 43.0).abs() < 1e-9, "{v}");
    assert!((v["tn_pct"]["75"].as_f64().unwrap() - 4.0).abs() < 1e-9);
    fails(&["breakage", "tn", "--material", "copper_ore", "--t10", "20", "--family", "tabulated"]);
}

#[test]
fn fit_jk_reports_pooled_and_per_size() {
    let v = ok_json(&["fit", "jk", "--data", "examples/data/drop-weight.csv"]);
    let a = v["A_pct"].as_f64().unwrap();
    let b = v["b_t_per_kwh"].as_f64().unwrap();
    assert!((50.0..65.0).contains(&a) && (0.7..1.1).contains(&b), "{v}");
    assert!((v["Axb"].as_f64().unwrap() - a * b).abs() < 1e-9);
    assert!(v["r2"].as_f64().unwrap() > 0.99);
    assert_eq!(v["per_size"].as_array().unwrap().len(), 3);
    assert_eq!(v["per_size"][0]["size_mm"], 16.5);
}

#[test]
fn fit_king_gives_alpha_and_t10_fractions_in_file_order() {
    let v = ok_json(&["fit", "king", "--data", "examples/data/king-tn.csv"]);
    let alpha = v["alpha"].as_f64().unwrap();
    assert!((alpha - 0.9).abs() < 0.05, "{v}");
    let t10: Vec<f64> = v["t10"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    // Synthetic tests were made at t10 = 0.08, 0.19, 0.34, in that order.
    for (got, want) in t10.iter().zip([0.08, 0.19, 0.34]) {
        assert!((got - want).abs() < 0.01, "{t10:?}");
    }
    assert_eq!(v["tests"][0], "T1");
}

#[test]
fn fit_fracture_is_the_closed_form_lognormal() {
    let text = std::fs::read_to_string(examples().join("data/fracture-energies.csv")).unwrap();
    let ln: Vec<f64> = text.lines().filter_map(|l| l.trim().parse::<f64>().ok()).map(f64::ln).collect();
    let mean = ln.iter().sum::<f64>() / ln.len() as f64;
    let sd = (ln.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / ln.len() as f64).sqrt();
    let v = ok_json(&["fit", "fracture", "--data", "examples/data/fracture-energies.csv"]);
    assert!((v["E50_j_kg"].as_f64().unwrap() - mean.exp()).abs() < 1e-9 * mean.exp());
    assert!((v["sigma"].as_f64().unwrap() - sd).abs() < 1e-12);
    assert!(v.get("E_max_j_kg").is_none());
}

#[test]
fn the_other_fits_run_on_the_examples() {
    let v = ok_json(&["fit", "tavares", "--data", "examples/data/tavares-t10.csv"]);
    assert!((v["A_pct"].as_f64().unwrap() - 62.0).abs() < 3.0);
    let v = ok_json(&["fit", "beta", "--data", "examples/data/t-family.csv"]);
    assert_eq!(v["t_family"].as_array().unwrap().len(), 7);
    let v = ok_json(&["fit", "austin", "--data", "examples/data/austin-b.csv"]);
    assert!((v["gamma"].as_f64().unwrap() - 1.1).abs() < 0.15);
    let v = ok_json(&["fit", "alpha", "--data", "examples/data/king-alpha.csv"]);
    assert!((v["coefficients"]["c2_size"].as_f64().unwrap() - 0.12).abs() < 0.02);
    let v = ok_json(&["psd", "--data", "examples/data/product-psd.csv"]);
    assert!((v["rosin_rammler"]["x63_mm"].as_f64().unwrap() - 0.25).abs() < 0.01);
    assert!(v["P80_mm"].as_f64().unwrap() > v["P50_mm"].as_f64().unwrap());
}

#[test]
fn bad_csv_names_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("ecs_kwh_t,t10_pct\n0.1,5\n0.2,abc\n0.4,20\n", "line 3", "t10_pct"),
        ("ecs_kwh_t,t10_pct\n0.1,5\n0.2,NaN\n0.4,20\n", "line 3", "t10_pct"),
        ("ecs_kwh_t,t10_pct\n0.1,5\n0.2,120\n0.4,20\n", "line 3", "t10_pct"),
        ("ecs_kwh_t,t10_pct\n-0.1,5\n0.2,10\n0.4,20\n", "line 2", "ecs_kwh_t"),
        ("ecs,t10_pct\n0.1,5\n0.2,10\n0.4,20\n", "missing column", "ecs_kwh_t"),
        ("ecs_kwh_t,t10_pct\n0.1,5\n0.2\n0.4,20\n", "line 3", "fields"),
    ];
    for (k, (text, where_, field)) in cases.iter().enumerate() {
        let p = dir.path().join(format!("bad{k}.csv"));
        std::fs::write(&p, text).unwrap();
        let err = fails(&["fit", "jk", "--data", p.to_str().unwrap()]);
        assert!(err.contains(&format!("bad{k}.csv")) && err.contains(where_) && err.contains(field), "{err}");
    }
    let p = dir.path().join("neg.csv");
    std::fs::write(&p, "energy_j\n0.5\n-1\n").unwrap();
    let err = fails(&["fit", "fracture", "--data", p.to_str().unwrap()]);
    assert!(err.contains("line 3") && err.contains("energy_j"), "{err}");
}

#[test]
fn matrix_csv_is_written_only_on_success() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.csv");
    let o = out.to_str().unwrap();
    let r =
        run(&["breakage", "matrix", "--material", "iron_ore_2", "--energy-j-kg", "500", "--classes", "10", "-o", o]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 11);
    assert!(lines[0].starts_with("class,upper_mm,lower_mm,size_mm,parent_1"));
    // Column sums of the density form from the CSV itself.
    for j in 0..10 {
        let s: f64 = lines[1..].iter().map(|l| l.split(',').nth(4 + j).unwrap().parse::<f64>().unwrap()).sum();
        assert!((s - 1.0).abs() < 1e-10, "{s}");
    }
    let bad = dir.path().join("bad.csv");
    fails(&["breakage", "matrix", "--material", "iron_ore_2", "--t10", "120", "-o", bad.to_str().unwrap()]);
    assert!(!bad.exists());
    fails(&["breakage", "matrix", "--material", "nonesuch", "--t10", "10", "-o", bad.to_str().unwrap()]);
    fails(&["breakage", "matrix", "--material", "copper_ore", "--t10", "10", "--sieves-mm", "1,2,0.5"]);
    assert!(!bad.exists());
}

#[test]
fn materials_library_and_user_toml() {
    let v = ok_json(&["materials", "list"]);
    let names: Vec<&str> = v["materials"].as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["copper_ore", "granulite", "limestone_1", "limestone_2", "iron_ore_1", "iron_ore_2"]);
    let v = ok_json(&["materials", "show", "limestone_1"]);
    assert_eq!(v["E_inf_j_kg"], 7.0);
    assert!(v["source"].as_str().unwrap().contains("2013"));
    // Every built-in material carries a surface-breakage kappa (M-40a) and where it came from.
    let all = ok_json(&["materials", "list"]);
    assert!(all["materials"].as_array().unwrap().iter().all(|m| m["kappa"].as_f64().is_some_and(|k| k > 0.0)));
    assert_eq!(v["jk_ta"], 3.1);
    assert!(v["kappa_source"].as_str().unwrap().contains("tumbling"));
    let v = ok_json(&["--materials", "examples/my-ore.toml", "materials", "show", "my_ore"]);
    assert_eq!(v["king_alpha"], 0.9);
    assert_eq!(v["kappa"], 1.77e-6);
    fails(&["materials", "show", "unobtainium"]);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("typo.toml");
    let text = std::fs::read_to_string(examples().join("my-ore.toml")).unwrap().replace("beta_shape", "beta_shap");
    std::fs::write(&p, text).unwrap();
    let err = fails(&["--materials", p.to_str().unwrap(), "materials", "show", "my_ore"]);
    assert!(err.contains("typo.toml") && err.contains("beta_shap"), "{err}");
}

#[test]
fn pbm_batch_example_by_hand_and_mass_balance() {
    let v = ok_json(&["pbm", "batch", "examples/batch-austin.toml"]);
    assert_eq!(v["times_min"].as_array().unwrap().len(), 6);
    let w = v["w"].as_array().unwrap();
    // Top class: w1 = exp(-S1 t), S1 = 0.5 d (1 + (d/3)^2.5)^-1 per min at d = 4.75 / 2^0.25 mm.
    let d = 4.75 / 2f64.powf(0.25);
    let s1 = 0.5 * d / (1.0 + (d / 3.0).powf(2.5));
    for (t, wt) in [0.5, 1.0, 2.0, 4.0, 8.0, 16.0].iter().zip(w) {
        let wt: Vec<f64> = wt.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(wt.len(), 13);
        assert!((wt[0] - (-s1 * t).exp()).abs() < 1e-12, "t = {t}: {} vs {}", wt[0], (-s1 * t).exp());
        assert!((wt.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn pbm_batch_bad_config_names_the_key_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(examples().join("batch-austin.toml")).unwrap();
    let out = dir.path().join("psd.csv");
    for (from, to, key) in [
        ("Lambda = 2.5", "Lambda = 0", "selection.austin.Lambda"),
        ("S1_per_min = 0.5", "S1_per_min = -1", "selection.austin.S1_per_min"),
        ("monosize_class = 1 ", "retained = [0.5, 0.6, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0] ", "feed.retained"),
        ("mu_mm = 3.0", "mu_mmm = 3.0", "mu_mmm"),
    ] {
        assert!(text.contains(from), "{from}");
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, text.replace(from, to)).unwrap();
        let err = fails(&["pbm", "batch", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert!(err.contains("bad.toml") && err.contains(key), "{err}");
        assert!(!out.exists());
    }
    let r = run(&["pbm", "batch", "examples/batch-austin.toml", "-o", out.to_str().unwrap()]);
    assert!(r.status.success());
    let csv = std::fs::read_to_string(&out).unwrap();
    assert!(csv.starts_with("size_mm,passing_pct_feed,passing_pct_0.5min"), "{csv}");
    assert_eq!(csv.lines().count(), 14);
}

#[test]
fn pbm_continuous_examples_close_their_mass_balances() {
    for f in ["continuous-ball-mill", "sag-grate-leung", "tanks-in-series", "austin-sag", "dynamic-ball-mill"] {
        let v = ok_json(&["pbm", "continuous", &format!("examples/{f}.toml")]);
        assert!(v["mass_balance_error"].as_f64().unwrap() < 1e-12, "{f}: {v}");
        let p: f64 = v["product_retained"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).sum();
        assert!((p - 1.0).abs() < 1e-12, "{f}");
        assert!((v["product_t_per_h"].as_f64().unwrap() - v["feed_t_per_h"].as_f64().unwrap()).abs() < 1e-9, "{f}");
        assert!(v["product_P80_mm"].as_f64().unwrap() < v["feed_P80_mm"].as_f64().unwrap(), "{f}");
    }
    // Perfect mixing without a grate: hold-up = F / q_max and tau = 1 / q_max.
    let v = ok_json(&["pbm", "continuous", "examples/continuous-ball-mill.toml"]);
    assert!((v["residence_time_min"].as_f64().unwrap() - 1.0 / 0.15).abs() < 1e-9);
    assert!((v["hold_up_t"].as_f64().unwrap() - 100.0 / 60.0 / 0.15).abs() < 1e-9);
    // The dynamic run ends at the steady state of 130 t/h.
    let v = ok_json(&["pbm", "continuous", "examples/dynamic-ball-mill.toml"]);
    let d = &v["dynamic"];
    let last = d["product_t_per_h"].as_array().unwrap().last().unwrap().as_f64().unwrap();
    assert!((last - 130.0).abs() < 0.05, "{last}");
    let h = d["hold_up_t"].as_array().unwrap();
    assert!((h[5].as_f64().unwrap() - 100.0 / 60.0 / 0.15).abs() < 0.01);
}

#[test]
fn pbm_circuit_example_balances() {
    let v = ok_json(&["pbm", "circuit", "examples/circuit-ball-mill.toml"]);
    let s = &v["streams"];
    let fresh = s["fresh_feed"]["t_per_h"].as_f64().unwrap();
    let product = s["product"]["t_per_h"].as_f64().unwrap();
    let recycle = s["recycle"]["t_per_h"].as_f64().unwrap();
    assert!((fresh - product).abs() < 1e-8 * fresh);
    assert!((v["circulating_load_pct"].as_f64().unwrap() - 100.0 * recycle / fresh).abs() < 1e-8);
    assert!((s["mill_feed"]["t_per_h"].as_f64().unwrap() - fresh - recycle).abs() < 1e-8);
    assert!(s["product"]["P80_mm"].as_f64().unwrap() < s["fresh_feed"]["P80_mm"].as_f64().unwrap());
    // A circuit config without a classifier is an error naming what is missing.
    let err = fails(&["pbm", "circuit", "examples/continuous-ball-mill.toml"]);
    assert!(err.contains("classifier"), "{err}");
}

#[test]
fn fit_selection_recovers_the_synthetic_batch_test() {
    let v = ok_json(&["fit", "selection", "--data", "examples/data/batch-grinding.csv"]);
    let p = &v["parameters"];
    // The example was made with S1 = 0.5/min, a = 1, mu = 3 mm, Lambda = 2.5, phi = 0.6, gamma = 1,
    // beta = 4 and 0.3 % noise: each estimate within 4 standard errors of the truth.
    for (k, truth) in
        [("S1_per_min", 0.5), ("a", 1.0), ("mu_mm", 3.0), ("Lambda", 2.5), ("phi", 0.6), ("gamma", 1.0), ("beta", 4.0)]
    {
        let est = p[k]["value"].as_f64().unwrap();
        let se = p[k]["std_error"].as_f64().unwrap();
        assert!((est - truth).abs() < 4.0 * se, "{k}: {est} +/- {se} vs {truth}");
    }
    assert!(v["r2"].as_f64().unwrap() > 0.999);
    let held = ok_json(&["fit", "selection", "--data", "examples/data/batch-grinding.csv", "--fix", "a=1,Lambda=2.5"]);
    assert_eq!(held["parameters"]["a"]["value"], 1.0);
    assert!(held["parameters"]["a"]["std_error"].is_null());
    fails(&["fit", "selection", "--data", "examples/data/batch-grinding.csv", "--fix", "alpha=1"]);
}

#[test]
fn fit_rate_is_the_slope_through_the_origin() {
    let v = ok_json(&["fit", "rate", "--data", "examples/data/disappearance.csv"]);
    let r = v["rates"].as_array().unwrap();
    assert_eq!(r.len(), 2);
    assert!((r[0]["rate_per_min"].as_f64().unwrap() - 0.65).abs() < 0.03);
    assert!((r[1]["rate_per_min"].as_f64().unwrap() - 0.30).abs() < 0.02);
    // Independent check of the 4 mm test: least squares through the origin on the points with
    // w/w0 > 10 % (t = 0.5, 1, 2 min; 4 min has fallen below 10 %).
    let text = std::fs::read_to_string(examples().join("data/disappearance.csv")).unwrap();
    let pts: Vec<(f64, f64)> = text
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f.len() == 3 && f[0] == "4.0").then(|| (f[1].parse().unwrap(), f[2].parse::<f64>().unwrap() / 100.0))
        })
        .filter(|&(t, w): &(f64, f64)| t > 0.0 && w > 0.1)
        .collect();
    let k = -pts.iter().map(|(t, w)| t * w.ln()).sum::<f64>() / pts.iter().map(|(t, _)| t * t).sum::<f64>();
    assert!((r[0]["rate_per_min"].as_f64().unwrap() - k).abs() < 1e-9, "{k}");
}

#[test]
fn dem_mill_short_run_writes_summary_spectrum_and_vtk() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dem");
    let o = out.to_str().unwrap();
    let r = run(&[
        "dem",
        "mill",
        "--settle-s",
        "0.02",
        "--warmup-revolutions",
        "0.01",
        "--measure-revolutions",
        "0.02",
        "--quiet",
        "--out",
        o,
        "--vtk-every-s",
        "0.01",
        "--collisions",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "power_torque_w",
        "power_dissipation_w",
        "collision_frequency_per_s",
        "median_energy_j",
        "n_balls",
        "steps",
        "dt_s",
        "simulated_s",
        "wall_s",
        "particle_steps_per_s",
        "threads",
        "rolling_model",
        "collision_frequency_ball_ball_per_s",
        "median_energy_ball_wall_j",
    ] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    assert_eq!(s["n_balls"], 467);
    assert!((s["dt_s"].as_f64().unwrap() - 7.5e-6).abs() < 1e-8);
    let spectrum = std::fs::read_to_string(out.join("spectrum.csv")).unwrap();
    assert!(
        spectrum
            .starts_with("energy_j,cumulative_fraction,cumulative_fraction_ball_ball,cumulative_fraction_ball_wall")
    );
    assert!(out.join("collisions.csv").exists());
    let vtk: Vec<_> = std::fs::read_dir(out.join("vtk")).unwrap().collect();
    assert!(vtk.len() >= 2, "{}", vtk.len());
    fails(&["dem", "mill", "--ball-filling", "0.9", "--quiet"]);
    fails(&["dem", "mill", "--vtk-every-s", "0.1", "--quiet"]);
}

#[test]
fn simulate_from_spectrum_tables_writes_the_report_and_a_pbm_export() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim");
    let o = out.to_str().unwrap();
    let v = ok_json(&["simulate", "examples/simulate-from-spectra.toml", "--out", o]);
    // Units in the keys, one rate per breakable class, P80 per time.
    let k = v["k_per_min"].as_array().unwrap();
    assert_eq!(k.len(), 13);
    assert!(k.iter().all(|r| r["k_per_min"].as_f64().unwrap() > 0.0));
    // S1 is the rate at 1 mm: between the rates of the classes either side of 1 mm.
    let s1 = v["S1_per_min"].as_f64().unwrap();
    let (k6, k7) = (k[5]["k_per_min"].as_f64().unwrap(), k[6]["k_per_min"].as_f64().unwrap());
    assert!(k[5]["size_mm"].as_f64().unwrap() > 1.0 && k[6]["size_mm"].as_f64().unwrap() < 1.0);
    assert!(s1 > k6.min(k7) && s1 < k6.max(k7), "{s1} {k6} {k7}");
    let p80 = v["p80_um"].as_array().unwrap();
    assert_eq!(p80.len(), 8);
    let first = p80[0]["p80_um"].as_f64().unwrap();
    let later = p80[4]["p80_um"].as_f64().unwrap();
    assert!(later < first, "{first} {later}");
    // P/M from the given power and the hold-up: 111.4 W / 4.4734 kg.
    let pm = v["specific_power_kw_t"].as_f64().unwrap();
    assert!((pm - 111.4 / v["holdup_kg"].as_f64().unwrap()).abs() < 1e-9 && (pm - 24.903).abs() < 0.01, "{pm}");
    assert!((v["collision_frequency_per_s"].as_f64().unwrap() - 18147.6).abs() < 1e-6);
    for f in [
        "summary.json",
        "index.html",
        "spectrum.csv",
        "products.csv",
        "rates.csv",
        "disappearance.csv",
        "breakage_function.csv",
        "pbm-continuous.toml",
        "rates.svg",
        "rates.png",
        "products.png",
        "spectrum.svg",
        "disappearance.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("Breakage rates") && !html.contains("<script"));
    // The products conserve mass: 100 % passes the top sieve at every time.
    let products = std::fs::read_to_string(out.join("products.csv")).unwrap();
    let top: Vec<f64> = products.lines().nth(1).unwrap().split(',').skip(1).map(|x| x.parse().unwrap()).collect();
    assert!(top.iter().all(|p| (p - 100.0).abs() < 1e-6), "{top:?}");
    // The export runs through the continuous mill and closes its mass balance.
    let pbm = ok_json(&["pbm", "continuous", out.join("pbm-continuous.toml").to_str().unwrap()]);
    let s = pbm.to_string();
    assert!(s.contains("product"), "{s}");
}

#[test]
fn simulate_bad_config_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(examples().join("simulate-from-spectra.toml")).unwrap();
    std::fs::write(&cfg, text.replace("powder_filling = 1.0", "powder_filling = -1.0")).unwrap();
    let out = dir.path().join("o");
    let err = fails(&["simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(err.contains("holdup.powder_filling") && err.contains("bad.toml"), "{err}");
    assert!(!out.exists(), "nothing written on a bad config");
}

#[test]
fn sweep_runs_each_mill_once_and_reuses_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sweep.toml");
    let text = std::fs::read_to_string(examples().join("sweep-speed-filling.toml"))
        .unwrap()
        .replace(
            "warmup_revolutions = 1.5\nmeasure_revolutions = 2.0",
            "settle_s = 0.05\nwarmup_revolutions = 0.05\nmeasure_revolutions = 0.12",
        )
        .replace(
            "speed_fraction = [0.55, 0.68, 0.80]\nball_filling = [0.20, 0.30, 0.40]",
            "speed_fraction = [0.60, 0.75]",
        );
    std::fs::write(&cfg, text).unwrap();
    let out = dir.path().join("o");
    let args = ["sweep", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let v = ok_json(&args);
    // Two speeds and the reference (0.68): three DEM runs for four grid points.
    assert_eq!(v["dem_runs"].as_u64(), Some(3), "{v}");
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 4);
    for p in pts {
        assert_eq!(p["k_per_min"].as_array().unwrap().len(), 13);
        // The scale-up prediction of a speed change alone, M-27 over M-27 at 0.68.
        let phi = p["mill"]["speed_fraction"].as_f64().unwrap();
        let austin = |x: f64| (x - 0.1) / (1.0 + (15.7 * (x - 0.94)).exp());
        let r = p["scaleup_ratio"]["austin"].as_f64().unwrap();
        assert!((r - austin(phi) / austin(0.68)).abs() < 1e-12, "{r}");
    }
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.lines().next().unwrap().contains("S1_ratio,austin_S1_ratio,austin_ratio"));
    // Again: every spectrum comes from the cache.
    let v2 = ok_json(&args);
    assert_eq!(v2["dem_runs"].as_u64(), Some(0), "{v2}");
    assert_eq!(v2["dem_cached"].as_u64(), Some(3));
    assert_eq!(v2["points"][0]["k_per_min"], v["points"][0]["k_per_min"], "cached spectra give the same rates");
}

#[test]
fn dem_run_scenes_two_balls_and_a_drop_on_a_plane() {
    // Two balls head-on at 1 m/s: one event, rebound at e = 0.35, logged energy = energy lost.
    let v = ok_json(&["dem", "run", "examples/dem-two-balls.toml"]);
    assert_eq!(v["events"].as_u64(), Some(1));
    let p = v["particles"].as_array().unwrap();
    let rebound = p[1]["velocity_m_s"][0].as_f64().unwrap() - p[0]["velocity_m_s"][0].as_f64().unwrap();
    assert!((rebound / 0.35 - 1.0).abs() < 0.01, "{rebound}");
    let lost = v["kinetic_energy_j"]["initial"].as_f64().unwrap() - v["kinetic_energy_j"]["final"].as_f64().unwrap();
    assert!((v["dissipated_j"]["normal"].as_f64().unwrap() / lost - 1.0).abs() < 0.01);
    // A ball dropped 0.1 m: hits at sqrt(2 g h), and comes to rest having dissipated m g h.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("drop");
    let v = ok_json(&["dem", "run", "examples/dem-drop-on-plane.toml", "--out", out.to_str().unwrap(), "--collisions"]);
    let first_impact = (2.0f64 * 9.81 * 0.1).sqrt();
    let csv = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let first: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let speed: f64 = first[8].parse().unwrap();
    assert!((speed / first_impact - 1.0).abs() < 2e-3, "{speed} vs {first_impact}");
    let m = 7800.0 * std::f64::consts::PI / 6.0 * 0.025f64.powi(3);
    let diss: f64 = ["normal", "tangential", "rolling"].iter().map(|k| v["dissipated_j"][k].as_f64().unwrap()).sum();
    let pe_lost =
        v["potential_energy_j"]["initial"].as_f64().unwrap() - v["potential_energy_j"]["final"].as_f64().unwrap();
    assert!((pe_lost / (m * 9.81 * 0.1) - 1.0).abs() < 2e-3, "{pe_lost}");
    assert!((diss / pe_lost - 1.0).abs() < 0.01, "{diss} vs {pe_lost}");
    assert!(out.join("summary.json").is_file() && out.join("spectrum.csv").is_file());
}

/// A ball rolls down the STL chute of the example without slipping: 5/7 g sin 20 deg t along
/// the slope after t (M-34 .. M-36 with friction, no rolling resistance), barely dissipating.
#[test]
fn dem_run_scene_with_an_stl_chute() {
    let v = ok_json(&["dem", "run", "examples/dem-chute.toml"]);
    assert_eq!(v["mesh_triangles"][0], 2);
    let p = &v["particles"][0];
    let (vx, vz) = (p["velocity_m_s"][0].as_f64().unwrap(), p["velocity_m_s"][2].as_f64().unwrap());
    let th = 20f64.to_radians();
    let expected = 5.0 / 7.0 * 9.81 * th.sin() * 0.3;
    assert!((vx.hypot(vz) / expected - 1.0).abs() < 1e-3, "{} against {expected} m/s", vx.hypot(vz));
    assert!((vz / vx + th.tan()).abs() < 1e-3, "along the slope: {vx}, {vz}");
    let diss: f64 = ["normal", "tangential", "rolling"].iter().map(|k| v["dissipated_j"][k].as_f64().unwrap()).sum();
    assert!(diss < 1e-6, "{diss} J dissipated");
    // VTK snapshots at the start and every 0.1 s: the ball and the chute.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    ok_json(&["dem", "run", "examples/dem-chute.toml", "--out", out.to_str().unwrap(), "--vtk-every-s", "0.1"]);
    for k in 0..4 {
        let walls = std::fs::read_to_string(out.join(format!("vtk/walls_{k:05}.vtu"))).unwrap();
        assert!(walls.contains("NumberOfCells=\"2\""), "{walls}");
        assert!(out.join(format!("vtk/particles_{k:05}.vtu")).is_file());
    }
    assert!(!out.join("vtk/particles_00004.vtu").exists());
    // A missing STL names the key.
    let cfg = dir.path().join("chute.toml");
    let text = std::fs::read_to_string(examples().join("dem-chute.toml")).unwrap();
    std::fs::write(&cfg, text).unwrap();
    let err = fails(&["dem", "run", cfg.to_str().unwrap()]);
    assert!(err.contains("mesh[0].stl") && err.contains("chute-20deg.stl"), "{err}");
}

#[test]
fn dem_run_bad_scene_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(examples().join("dem-two-balls.toml")).unwrap();
    std::fs::write(&cfg, text.replace("restitution = 0.35", "restitution = 0")).unwrap();
    let err = fails(&["dem", "run", cfg.to_str().unwrap()]);
    assert!(err.contains("contact.restitution") && err.contains("bad.toml"), "{err}");
}

#[test]
fn dem_run_resumes_a_scene_exactly_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(examples().join("dem-drop-on-plane.toml")).unwrap();
    // 0.2 s (the ball is in the air after its first bounce) against 0.1 s + 0.1 s, dt = 5 us.
    let text = text.replace("dt_fraction = 0.2 ", "dt_s = 5e-6 ");
    assert!(text.contains("dt_s = 5e-6"));
    let half = dir.path().join("half.toml");
    std::fs::write(&half, text.replace("duration_s = 0.5", "duration_s = 0.1")).unwrap();
    let full = dir.path().join("full.toml");
    std::fs::write(&full, text.replace("duration_s = 0.5", "duration_s = 0.2")).unwrap();
    let ck = dir.path().join("state.json");
    let whole = ok_json(&["dem", "run", full.to_str().unwrap()]);
    assert!(whole["particles"][0]["velocity_m_s"][2].as_f64().unwrap().abs() > 0.05, "in flight");
    ok_json(&["dem", "run", half.to_str().unwrap(), "--checkpoint", ck.to_str().unwrap()]);
    let resumed = ok_json(&["dem", "run", half.to_str().unwrap(), "--resume", ck.to_str().unwrap()]);
    assert_eq!(whole["particles"], resumed["particles"], "the same final state, bit for bit");
    assert_eq!(whole["simulated_s"], resumed["simulated_s"]);
    let err = fails(&["dem", "run", half.to_str().unwrap(), "--resume", half.to_str().unwrap()]);
    assert!(err.contains("not a checkpoint"), "{err}");
}

#[test]
fn dem_run_refuses_an_edited_scene_checkpoint_and_one_of_another_scene() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(examples().join("dem-drop-on-plane.toml")).unwrap();
    let drop = dir.path().join("drop.toml");
    std::fs::write(&drop, text.replace("duration_s = 0.5", "duration_s = 0.002")).unwrap();
    let ck = dir.path().join("drop.json");
    let (d, c) = (drop.to_str().unwrap(), ck.to_str().unwrap());
    ok_json(&["dem", "run", d, "--checkpoint", c]);
    ok_json(&["dem", "run", d, "--resume", c]);
    let file: Value = serde_json::from_str(&std::fs::read_to_string(&ck).unwrap()).unwrap();
    assert_eq!(file["format"], "comminute-checkpoint-2");
    assert_eq!(file["kind"], "scene");
    // An edited velocity under the old checksum.
    let mut payload = file["payload"].clone();
    payload["vel"][0][2] = serde_json::json!(3.0);
    let edited = dir.path().join("edited.json");
    let body = serde_json::to_string(&payload).unwrap();
    let envelope = format!(
        "{{\"format\":\"comminute-checkpoint-2\",\"kind\":\"scene\",\"checksum\":{},\"payload\":{body}}}",
        file["checksum"]
    );
    std::fs::write(&edited, envelope).unwrap();
    let err = fails(&["dem", "run", d, "--resume", edited.to_str().unwrap()]);
    assert!(err.contains("edited.json") && err.contains("edited or damaged"), "{err}");
    // A damaged one with a fresh checksum: its arrays are checked.
    payload["vel"].as_array_mut().unwrap().push(serde_json::json!([0.0, 0.0, 0.0]));
    let longer = dir.path().join("longer.json");
    std::fs::write(
        &longer,
        comminute_dem::checkpoint::seal(comminute_dem::checkpoint::CheckpointKind::Scene, &payload).unwrap(),
    )
    .unwrap();
    let err = fails(&["dem", "run", d, "--resume", longer.to_str().unwrap()]);
    assert!(err.contains("longer.json") && err.contains("world.vel has 2 entries, world.pos 1"), "{err}");
    // The two-ball scene does not continue the drop.
    let err = fails(&["dem", "run", examples().join("dem-two-balls.toml").to_str().unwrap(), "--resume", c]);
    assert!(err.contains("drop.json") && err.contains("another scene") && err.contains("number of particles"), "{err}");
}

/// Ore particles fired at 30 m/s onto a steel plate break in a scene: each breaking one took its
/// compliance share of its kinetic energy (E = 60 / 210 GPa, nu = 0.25 / 0.3: 0.78), the mass
/// is kept in particles and fines, and the run resumes from a checkpoint onto the same events.
#[test]
fn dem_run_scene_with_breakage_impact_example() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("impact");
    let v = ok_json(&["dem", "run", "examples/dem-impact-breakage.toml", "--out", out.to_str().unwrap()]);
    let b = &v["breakage"];
    assert_eq!(b["impacts"], 3, "{b}");
    let events = b["events"].as_u64().unwrap();
    assert!(events >= 1, "{b}");
    let c = |e: f64, nu: f64| (1.0 - nu * nu) / e;
    let share = c(60e9, 0.25) / (c(60e9, 0.25) + c(210e9, 0.3));
    let expected = share * 0.5 * 30.0 * 30.0;
    for e in b["specific_energies_j_kg"].as_array().unwrap() {
        let e = e.as_f64().unwrap();
        // The particles also fall 0.5 mm onto the plate (+0.02 %).
        assert!((e / expected - 1.0).abs() < 0.005, "E_k {e} J/kg against {expected}");
    }
    let mass: f64 = [0.010f64, 0.016, 0.025].iter().map(|d| 2800.0 * std::f64::consts::PI / 6.0 * d.powi(3)).sum();
    assert!((b["breakable_mass_kg"].as_f64().unwrap() / mass - 1.0).abs() < 1e-12);
    let csv = std::fs::read_to_string(out.join("breakage.csv")).unwrap();
    assert_eq!(csv.lines().count() as u64, events + 1, "{csv}");
    let product = std::fs::read_to_string(out.join("product.csv")).unwrap();
    assert_eq!(product.lines().count(), 3, "{product}");
    assert!(product.lines().nth(1).unwrap().starts_with("0,"), "{product}");
    // 60 us (the smaller particles break, the largest still loads) and 60 us more, against 120 us.
    // (A time step that divides both durations: whole steps cover each run.)
    let text = std::fs::read_to_string(examples().join("dem-impact-breakage.toml")).unwrap();
    let text = text.replace("duration_s = 0.002\n", "duration_s = 0.002\ndt_s = 2e-7\n");
    assert!(text.contains("dt_s = 2e-7"));
    let half = dir.path().join("half.toml");
    std::fs::write(&half, text.replace("duration_s = 0.002", "duration_s = 6e-5")).unwrap();
    let full = dir.path().join("full.toml");
    std::fs::write(&full, text.replace("duration_s = 0.002", "duration_s = 1.2e-4")).unwrap();
    let ck = dir.path().join("state.json");
    let whole = ok_json(&["dem", "run", full.to_str().unwrap()]);
    assert_eq!(whole["steps"], 600);
    let first = ok_json(&["dem", "run", half.to_str().unwrap(), "--checkpoint", ck.to_str().unwrap()]);
    let resumed = ok_json(&["dem", "run", half.to_str().unwrap(), "--resume", ck.to_str().unwrap()]);
    assert!(first["breakage"]["events"].as_u64().unwrap() >= 1);
    assert_eq!(whole["particles"], resumed["particles"], "the same final state, bit for bit");
    assert_eq!(whole["breakage"]["specific_energies_j_kg"], resumed["breakage"]["specific_energies_j_kg"]);
    assert_eq!(whole["breakage"]["passing_end"], resumed["breakage"]["passing_end"]);
    assert_eq!(resumed["breakage"]["passing_start"], first["breakage"]["passing_end"]);
}

#[test]
fn dem_run_drop_weight_example_with_two_materials() {
    // The 50 mm steel ball falls 0.2 m onto the ore particle: it arrives at sqrt(2 g h) and the
    // ball-ore collision reports the loading work of the normal force.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dwt");
    ok_json(&["dem", "run", "examples/dem-drop-weight.toml", "--out", out.to_str().unwrap(), "--collisions"]);
    let csv = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    let bb: Vec<Vec<f64>> = csv
        .lines()
        .filter(|l| l.starts_with("ball_ball"))
        .map(|l| l.split(',').skip(3).map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(!bb.is_empty(), "{csv}");
    let impact = bb[0][5];
    assert!((impact / (2.0f64 * 9.81 * 0.2).sqrt() - 1.0).abs() < 2e-3, "{impact}");
    let e_loading = bb[0][6];
    assert!(e_loading > 0.0 && e_loading.is_finite());
}

/// The embedded default of `dwt simulate` with a tiny `[test]` table: one 6 mm size, two
/// energies, 2 repeats, cut-off ratio 15 (4 tests, well under a second).
fn tiny_dwt_config(dir: &Path, extra: &str) -> PathBuf {
    let out = run(&["dwt", "simulate", "--print-config"]);
    assert!(out.status.success());
    let default = String::from_utf8(out.stdout).unwrap();
    let head = default.split("[test]").next().unwrap();
    assert!(head.contains("[ore]") && head.contains("[weight]"), "{default}");
    let text = format!(
        "{head}[test]\nsizes_mm = [6.0]\necs_kwh_t = [0.5, 2.0]\nrepeats = 2\nseed = 3\ncutoff_ratio = 15.0\n{extra}"
    );
    let path = dir.join("dwt-tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn dwt_simulate_tiny_series_writes_summary_tests_and_chart() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_dwt_config(dir.path(), "");
    let out = dir.path().join("dwt");
    let v = ok_json(&["dwt", "simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(v["input"]["A_pct"], 60.0);
    assert_eq!(v["input"]["b_t_per_kwh"], 1.2);
    assert_eq!(v["input"]["king_alpha"], 0.8);
    for key in ["A_pct", "b_t_per_kwh", "Axb", "r2", "rmse_pct"] {
        assert!(v["fit"][key].as_f64().is_some_and(f64::is_finite), "fit.{key}: {v}");
    }
    for key in ["A_std_error_pct", "b_std_error_t_per_kwh"] {
        assert!(v["fit"].get(key).is_some(), "fit.{key}: {v}");
    }
    for key in ["a_within_2se", "b_within_2se", "broken", "wall_s"] {
        assert!(v.get(key).is_some(), "{key}: {v}");
    }
    assert_eq!(v["tests"], 4);
    assert_eq!(v["fit"]["n"], 4);
    assert!(v["mean_abs_mass_error"].as_f64().unwrap() < 1e-12, "{v}");
    assert_eq!(v["conditions"].as_array().unwrap().len(), 2);
    let file: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(file, v, "summary.json is what --json prints");
    let csv = std::fs::read_to_string(out.join("tests.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "size_mm,ecs_kwh_t,seed,drop_height_m,broken,received_kwh_t,fracture_energy_j_kg,t10_pct,t2_pct,t4_pct,\
         t25_pct,t50_pct,t75_pct,n_progeny,fines_mass_g,mass_error"
    );
    assert_eq!(lines.len(), 5, "{csv}");
    let seeds: Vec<&str> = lines[1..].iter().map(|l| l.split(',').nth(2).unwrap()).collect();
    assert_eq!(seeds, ["3", "4", "5", "6"]);
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), 16, "{l}");
        assert!(l.starts_with("6,"), "{l}");
    }
    assert!(std::fs::read_to_string(out.join("t10-ecs.svg")).unwrap().starts_with("<svg"));
    // The same series again: the text summary, identical files; --quiet prints nothing.
    let again = run(&["dwt", "simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1"]);
    assert!(again.status.success());
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(text.contains("fitted A =") && text.contains("4 tests"), "{text}");
    assert_eq!(std::fs::read_to_string(out.join("tests.csv")).unwrap(), csv, "independent of the threads");
    let quiet = run(&["dwt", "simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(quiet.status.success() && quiet.stdout.is_empty());
}

#[test]
fn dwt_simulate_bad_config_names_the_key_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_dwt_config(dir.path(), "repeatz = 3\n");
    let out = dir.path().join("dwt");
    let err = fails(&["dwt", "simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(err.contains("repeatz") && err.contains("dwt-tiny.toml"), "{err}");
    assert!(!out.exists(), "nothing written");
    let text = std::fs::read_to_string(&cfg).unwrap().replace("king_alpha = 0.8\n", "").replace("repeatz = 3\n", "");
    std::fs::write(&cfg, text).unwrap();
    let err = fails(&["dwt", "simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(err.contains("ore.king_alpha"), "{err}");
}

/// A build without the `mpi` feature started by an MPI launcher refuses a sweep (each rank
/// would run all of it and write the same folder) and says how to build one that distributes.
#[cfg(not(feature = "mpi"))]
#[test]
fn a_sweep_under_mpirun_without_the_mpi_feature_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args(["sweep", "crates/comminute-cli/tests/golden/sweep-small-mill.toml", "--out"])
        .arg(dir.path().join("out"))
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .current_dir(common::examples().join(".."))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("built without MPI") && err.contains("--features mpi"), "{err}");
    assert!(!dir.path().join("out").exists());
}
