//! Inputs that crashed, aborted or gave silently wrong results (issue 19, parts 1, 6, 7): each
//! is refused with the file, the key, the value and what to do, or read correctly.

use std::path::{Path, PathBuf};

use comminute_io::IoError;
use comminute_io::dem_config::parse_dem_config;
use comminute_io::labdata::{read_disappearance, read_drop_weight, read_t_family, read_tn_tests};
use comminute_io::material_toml::{parse_materials, read_materials};
use comminute_io::pbm_config::{parse_batch_config, parse_continuous_config, read_batch_config};
use comminute_io::toml_util::cut;

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn example(name: &str) -> String {
    std::fs::read_to_string(examples().join(name)).unwrap()
}

/// The built-in materials (as the commands search them without `--materials`).
fn builtin() -> comminute_io::materials::MaterialLibrary {
    comminute_io::materials::MaterialLibrary::builtin()
}

fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn absurd_class_counts_are_refused_quickly_with_key_value_and_limit() {
    let text = example("batch-austin.toml");
    for classes in ["18446744073709551615", "9223372036854775807", "4294967296"] {
        let t = text.replace("classes = 13", &format!("classes = {classes}"));
        let start = std::time::Instant::now();
        let e = parse_batch_config(Path::new("b.toml"), &t, &builtin()).unwrap_err().to_string();
        assert!(start.elapsed().as_secs_f64() < 1.0);
        // 2^64 - 1 is beyond a TOML integer: the parser says so; the others hit the limit.
        if classes.len() < 20 {
            assert_eq!(e, format!("b.toml: sieves.classes = {classes}: is above the limit of 1000"));
        } else {
            assert!(e.starts_with("b.toml") && e.contains("classes"), "{e}");
        }
    }
}

#[test]
fn tanks_repeats_and_time_points_are_bounded() {
    let t = example("tanks-in-series.toml");
    let n_line = t.lines().find(|l| l.trim_start().starts_with("n =")).unwrap();
    let t = t.replace(n_line, "n = 4294967296");
    let e = parse_continuous_config(Path::new("t.toml"), &t, &builtin()).unwrap_err().to_string();
    assert_eq!(e, "t.toml: mill.tanks_in_series.n = 4294967296: is above the limit of 10000");

    let t = example("dwt-series.toml");
    let r_line = t.lines().find(|l| l.trim_start().starts_with("repeats =")).unwrap();
    let t = t.replace(r_line, "repeats = 4294967296");
    let e = comminute_io::dwt_config::parse_dwt_config(&examples().join("dwt-series.toml"), &t, &builtin())
        .unwrap_err()
        .to_string();
    assert!(e.contains("test.repeats = 4294967296: is above the limit of 10000"), "{e}");
}

#[test]
fn a_duplicated_csv_column_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "dw.csv", b"# lab sheet\necs_kwh_t,t10_pct,t10_pct\n0.25,8.1,9\n1.0,25.3,26\n2.5,44.0,45\n");
    let e = read_drop_weight(&p).unwrap_err().to_string();
    assert!(e.contains("dw.csv, line 2: column 't10_pct' appears twice (fields 2 and 3)"), "{e}");
}

#[test]
fn all_zero_tn_tables_and_remaining_above_100_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "tf.csv", b"t10_pct,n,tn_pct\n10,2,0\n20,2,0\n10,4,0\n20,4,0\n");
    let e = read_t_family(&p).unwrap_err().to_string();
    assert!(e.contains("tf.csv") && e.contains("every tn_pct is 0"), "{e}");
    let p = write(&dir, "king.csv", b"test,n,tn_pct\na,2,0\na,4,0\n");
    assert!(read_tn_tests(&p).unwrap_err().to_string().contains("every tn_pct is 0"));

    let p = write(&dir, "dis.csv", b"time_min,remaining_pct\n0,100\n1,101\n2,50\n");
    let e = read_disappearance(&p).unwrap_err().to_string();
    assert!(e.contains("dis.csv, line 3, field 'remaining_pct': 101 is out of range"), "{e}");
    let p = write(&dir, "dis.csv", b"time_min,remaining_pct\n0,100\n1,-1\n");
    assert!(read_disappearance(&p).is_err());
}

#[test]
fn a_vector_of_four_components_is_refused() {
    let two = example("dem-two-balls.toml");
    let line = two.lines().find(|l| l.starts_with("position_m")).unwrap();
    let e = parse_dem_config(Path::new("two.toml"), &two.replacen(line, "position_m = [0.1, 0, 0, 7]", 1))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("two.toml") && e.contains("position_m") && e.contains('3'), "{e}");
    let e = parse_dem_config(Path::new("two.toml"), &two.replacen(line, "position_m = [0.1, 0]", 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("position_m"), "{e}");
}

#[test]
fn nan_and_inf_in_a_float_key_are_refused_with_the_key() {
    let text = example("my-ore.toml");
    let line = text.lines().find(|l| l.starts_with("bond_wi_kwh_t")).unwrap();
    for v in ["nan", "inf", "-inf", "+nan"] {
        let e = parse_materials(Path::new("m.toml"), &text.replace(line, &format!("bond_wi_kwh_t = {v}")))
            .unwrap_err()
            .to_string();
        let shown = if v.contains("nan") { "NaN" } else { v };
        assert!(e.starts_with(&format!("m.toml: material[0].bond_wi_kwh_t = {shown}: ")), "{e}");
        assert!(e.contains("must be a finite number"), "{e}");
    }
    // In an array of a pbm config too.
    let t = example("batch-austin.toml").replace("times_min = [0.5,", "times_min = [nan,");
    let e = parse_batch_config(Path::new("b.toml"), &t, &builtin()).unwrap_err().to_string();
    assert!(e.starts_with("b.toml: output.times_min[0] = NaN"), "{e}");
    // A negative work index (previously accepted) names the key the user wrote.
    let e = parse_materials(Path::new("m.toml"), &text.replace(line, "bond_wi_kwh_t = -3")).unwrap_err().to_string();
    assert!(e.contains("material[0].bond_wi_kwh_t") && e.contains("-3"), "{e}");
}

#[test]
fn a_byte_order_mark_is_accepted_in_toml_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"\xef\xbb\xbf".to_vec();
    bytes.extend(example("batch-austin.toml").as_bytes());
    let p = write(&dir, "b.toml", &bytes);
    assert_eq!(read_batch_config(&p, &builtin()).unwrap().sieves.n_classes(), 13);
    let mut bytes = b"\xef\xbb\xbf".to_vec();
    bytes.extend(example("my-ore.toml").as_bytes());
    assert_eq!(read_materials(&write(&dir, "m.toml", &bytes)).unwrap().len(), 1);
    let p = write(&dir, "dw.csv", b"\xef\xbb\xbfecs_kwh_t,t10_pct\n0.25,8.1\n1.0,25.3\n2.5,44.0\n");
    assert_eq!(read_drop_weight(&p).unwrap().t10_pct, vec![8.1, 25.3, 44.0]);
}

#[test]
fn a_byte_that_is_not_utf8_is_reported_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = example("batch-austin.toml");
    let line = 1 + text.lines().position(|l| l.starts_with("Lambda")).unwrap();
    let mut bytes = text.clone().into_bytes();
    bytes[text.find("\nLambda").unwrap() + 6] = 0xff;
    let p = write(&dir, "b.toml", &bytes);
    let e = read_batch_config(&p, &builtin()).unwrap_err().to_string();
    assert!(e.contains(&format!("b.toml, line {line}: byte 0xff at column 6 is not UTF-8")), "{e}");
    let p = write(&dir, "dw.csv", b"ecs_kwh_t,t10_pct\n0.25,8.1\n1.0,2\xe95.3\n");
    let e = read_drop_weight(&p).unwrap_err().to_string();
    assert!(e.contains("dw.csv, line 3: byte 0xe9 at column 6 is not UTF-8"), "{e}");
}

#[test]
fn ore_and_material_errors_name_the_file_and_the_key_the_user_wrote() {
    // A material's d0 is checked by the library in m; the user wrote d0_mm, in mm.
    let text = example("my-ore.toml");
    let line = text.lines().find(|l| l.starts_with("d0_mm")).unwrap();
    let e = parse_materials(Path::new("m.toml"), &text.replace(line, "d0_mm = -400")).unwrap_err().to_string();
    assert!(e.starts_with("m.toml: material[0].d0_mm") && e.contains("d0_mm must be positive, got -400"), "{e}");
    // An ore mill's placement tries.
    let mill = example("dem-ore-mill.toml");
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "ore.toml", mill.as_bytes());
    let t = mill.replace("seed = 1\n", "seed = 1\nplacement_tries = 4294967296\n");
    match parse_dem_config(&p, &t).unwrap() {
        comminute_io::dem_config::DemConfig::OreMill(m, ore) => {
            let spec = comminute_dem::mill::MillSpec { diameter_m: m.diameter_m, ..Default::default() };
            let e = comminute_io::ore_config::ore_mill_spec(&p, &ore, spec, &builtin()).unwrap_err().to_string();
            assert!(e.contains("ore.toml: ore.placement_tries = 4294967296: is above the limit of 100000"), "{e}");
        }
        _ => panic!("an ore mill"),
    }
}

#[test]
fn long_values_are_cut_in_messages() {
    assert_eq!(cut("short"), "short");
    let long = "x".repeat(10_000);
    assert_eq!(cut(&long), format!("{}... (10000 characters)", "x".repeat(60)));
    let text = example("batch-austin.toml")
        .replace("phi = 0.6\ngamma = 1.0\nbeta = 4.0", &format!("name = \"{long}\"\nt10_pct = 20"))
        .replace("[breakage.austin]", "[breakage.material]");
    let e = parse_batch_config(Path::new("b.toml"), &text, &builtin()).unwrap_err();
    let s = e.to_string();
    assert!(s.starts_with("b.toml: breakage.material.name"), "{s}");
    assert!(s.len() < 400 && s.contains("(10000 characters)"), "{} characters: {}", s.len(), &s[..200]);
    // A parser's message quoting a long line of the file.
    let text = example("batch-austin.toml").replace("a = 1.0", &format!("a = \"{long}\""));
    let s = parse_batch_config(Path::new("b.toml"), &text, &builtin()).unwrap_err().to_string();
    assert!(s.starts_with("b.toml") && s.len() < 1000, "{} characters", s.len());
    assert!(matches!(e, IoError::Key { .. }));
}

#[test]
fn every_shipped_example_still_reads() {
    let mut n = 0;
    for entry in std::fs::read_dir(examples()).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let r: Result<(), IoError> = if name.starts_with("dem-") {
            comminute_io::dem_config::read_dem_config(&p).map(|_| ())
        } else if name.starts_with("dwt-") {
            comminute_io::dwt_config::read_dwt_config(&p, &builtin()).map(|_| ())
        } else if name == "my-ore.toml" {
            read_materials(&p).map(|_| ())
        } else if name.starts_with("simulate-") || name.starts_with("sweep-") {
            comminute_io::simulate_config::read_simulate_config(&p).map(|_| ())
        } else if name.starts_with("batch-") {
            read_batch_config(&p, &builtin()).map(|_| ())
        } else {
            comminute_io::pbm_config::read_continuous_config(&p, &builtin()).map(|_| ())
        };
        r.unwrap_or_else(|e| panic!("{name}: {e}"));
        n += 1;
    }
    assert!(n >= 19, "{n} examples");
}
