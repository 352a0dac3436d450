//! The CLI's output files are those of earlier versions, byte for byte: the SHA-256 of every
//! file a run writes is compared with the list in `tests/golden/<case>.sha256`, written by the
//! version before the pipeline moved into `comminute-sim` (`94ade46`). Only what measures the
//! machine is masked before hashing: the wall-clock seconds and particle-steps per second in
//! JSON files (keys holding `wall` or `steps_per_s`) and the digits of the report lines that
//! show them, and the byte sizes in the run manifest (they follow those numbers' lengths).
//!
//! To write the lists again (after a change of the outputs that is meant), run the tests with
//! `COMMINUTE_BLESS=1`; `COMMINUTE_GOLDEN_BIN=PATH` runs another build of the binary instead.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Whether a JSON key holds a measure of the machine.
fn is_timing_key(k: &str) -> bool {
    k.contains("wall") || k.contains("steps_per_s")
}

fn mask_json(v: &mut serde_json::Value, manifest: bool) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m.iter_mut() {
                if is_timing_key(k) {
                    *x = serde_json::Value::Null;
                } else if manifest && k == "files" {
                    if let serde_json::Value::Object(files) = x {
                        files.values_mut().for_each(|s| *s = serde_json::Value::Null);
                    }
                } else {
                    mask_json(x, manifest);
                }
            }
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(|x| mask_json(x, manifest)),
        _ => {}
    }
}

/// `line` with every number (a run of digits and points) as one `#`, whatever its length.
fn mask_numbers(line: &str) -> String {
    let mut out = String::new();
    let mut in_number = false;
    for c in line.chars() {
        let digit = c.is_ascii_digit() || (in_number && c == '.');
        if digit && !in_number {
            out.push('#');
        } else if !digit {
            out.push(c);
        }
        in_number = digit;
    }
    out
}

/// A file's bytes with the machine's measures masked.
fn masked(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    let name = path.file_name().unwrap().to_string_lossy();
    if name.ends_with(".json") {
        let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        mask_json(&mut v, name == "comminute-run.json");
        return serde_json::to_vec_pretty(&v).unwrap();
    }
    if name.ends_with(".html") {
        let text = String::from_utf8(bytes).unwrap();
        let lines: Vec<String> = text
            .lines()
            .map(|l| {
                if l.contains("wall") || l.contains("steps_per_s") || l.contains("steps/s") {
                    mask_numbers(l)
                } else {
                    l.to_string()
                }
            })
            .collect();
        return lines.join("\n").into_bytes();
    }
    bytes
}

/// `(relative path, SHA-256)` of every file under `dir`, sorted.
fn hashes(dir: &Path) -> Vec<(String, String)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
                let h = Sha256::digest(masked(&p));
                out.push((rel, h.iter().map(|b| format!("{b:02x}")).collect()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// Runs `args` (with `--out DIR` and `--quiet`, in the repository root) and compares the output
/// folder with `tests/golden/<case>.sha256`.
fn compare(case: &str, args: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut cmd = match std::env::var_os("COMMINUTE_GOLDEN_BIN") {
        Some(b) => Command::new(b),
        None => common::bin(),
    };
    let run = cmd
        .args(args)
        .args(["--quiet", "--out"])
        .arg(&out)
        .current_dir(common::examples().join(".."))
        .output()
        .expect("binary runs");
    assert!(run.status.success(), "{args:?}: {}", String::from_utf8_lossy(&run.stderr));
    let got = hashes(&out);
    let list = golden().join(format!("{case}.sha256"));
    let text: String = got.iter().map(|(p, h)| format!("{h}  {p}\n")).collect();
    if std::env::var_os("COMMINUTE_BLESS").is_some() {
        std::fs::write(&list, text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&list).unwrap();
    let want: Vec<(String, String)> = want
        .lines()
        .map(|l| {
            let (h, p) = l.split_once("  ").unwrap();
            (p.to_string(), h.to_string())
        })
        .collect();
    let names = |v: &[(String, String)]| v.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&got), names(&want), "{case}: the files written");
    let differ: Vec<&str> = got.iter().zip(&want).filter(|(g, w)| g.1 != w.1).map(|(g, _)| g.0.as_str()).collect();
    assert!(differ.is_empty(), "{case}: these files differ from those of the earlier version: {differ:?}");
}

#[test]
fn simulate_from_spectrum_tables_writes_the_files_of_the_earlier_version() {
    compare("simulate-from-spectra", &["simulate", "examples/simulate-from-spectra.toml"]);
}

#[test]
fn simulate_of_a_dem_mill_writes_the_files_of_the_earlier_version() {
    compare("simulate-small-mill", &["simulate", "crates/comminute-cli/tests/golden/simulate-small-mill.toml"]);
}

#[test]
fn a_sweep_writes_the_files_of_the_earlier_version() {
    compare("sweep-small-mill", &["sweep", "crates/comminute-cli/tests/golden/sweep-small-mill.toml"]);
}

#[test]
fn an_ore_mill_grind_writes_the_files_of_the_earlier_version() {
    compare("ore-mill-short", &["dem", "run", "crates/comminute-cli/tests/golden/ore-mill-short.toml"]);
}

#[test]
fn a_dem_mill_writes_the_files_of_the_earlier_version() {
    let mill = [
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
        "--settle-s",
        "0.05",
        "--warmup-revolutions",
        "0.02",
        "--measure-revolutions",
        "0.3",
        "--collisions",
    ];
    compare("dem-mill-small", &mill);
}

#[test]
fn a_dem_scene_writes_the_files_of_the_earlier_version() {
    compare("dem-two-balls", &["dem", "run", "examples/dem-two-balls.toml"]);
    compare("dem-impact-breakage", &["dem", "run", "examples/dem-impact-breakage.toml"]);
}

#[test]
fn masking_hides_the_machine_s_measures_and_nothing_else() {
    let mut v = serde_json::json!({"wall_s": 1.5, "dem": {"particle_steps_per_s": 2.0, "rpm": 82.1}, "k": [1, 2]});
    mask_json(&mut v, false);
    assert_eq!(v, serde_json::json!({"wall_s": null, "dem": {"particle_steps_per_s": null, "rpm": 82.1}, "k": [1, 2]}));
    assert_eq!(mask_numbers("5.562 W, 0.585 s wall"), mask_numbers("5.562 W, 12.1 s wall"));
    assert_eq!(mask_numbers("5.562 W, 0.585 s wall"), "# W, # s wall");
}
