//! Output folders are complete or plainly not: staged and renamed when finished, with a
//! manifest; stale files of an earlier run gone; an interrupt leaves nothing partial; inputs and
//! folders of other files are refused.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{bin, examples, fails, ok_json};

/// `dem mill` of a small mill (about 60 balls) for `revs` revolutions.
fn small_mill(revs: &str, more: &[&str]) -> Vec<String> {
    let base = [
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
        "--quiet",
        "--measure-revolutions",
        revs,
    ];
    base.iter().chain(more).map(|s| s.to_string()).collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(|s| s.as_str()).collect()
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_rerun_replaces_the_folder_and_its_stale_snapshots() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let o = out.to_str().unwrap();
    ok_json(&strs(&small_mill("0.3", &["--out", o, "--vtk-every-s", "0.02"])));
    let first = names(&out.join("vtk"));
    assert!(first.len() >= 6, "{first:?}");
    let m = comminute_io::outdir::verify(&out).unwrap();
    assert_eq!(m.command, "dem");
    assert!(m.files.contains_key("summary.json") && m.files.contains_key("vtk/particles_00000.vtu"));
    // Fewer snapshots the second time: none of the first run's later ones may stay.
    ok_json(&strs(&small_mill("0.3", &["--out", o, "--vtk-every-s", "0.2"])));
    let second = names(&out.join("vtk"));
    assert!(second.len() < first.len(), "{second:?}");
    let m = comminute_io::outdir::verify(&out).unwrap();
    let listed: Vec<&String> = m.files.keys().filter(|k| k.starts_with("vtk/")).collect();
    assert_eq!(listed.len(), second.len());
    // Nothing but the folder is left beside it.
    assert_eq!(names(tmp.path()), ["o"]);
}

#[test]
fn inputs_in_the_output_and_folders_of_other_files_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let ex = examples();
    // A config inside the output folder (e.g. the config.toml a run wrote there).
    let out = tmp.path().join("sim");
    std::fs::create_dir_all(&out).unwrap();
    let cfg = out.join("config.toml");
    let text = std::fs::read_to_string(ex.join("simulate-from-spectra.toml")).unwrap();
    // The spectra are resolved against the config's folder: point them at the examples.
    let text = text.replace("data/", &format!("{}/data/", ex.display()));
    std::fs::write(&cfg, text).unwrap();
    let err = fails(&["simulate", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(err.contains("holds an input of the run"), "{err}");
    assert!(cfg.exists());
    // The same config elsewhere runs; then a folder of the user's files is refused.
    let cfg2 = tmp.path().join("config.toml");
    std::fs::rename(&cfg, &cfg2).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let err = fails(&["simulate", cfg2.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(err.contains("not an output folder of a finished run") && err.contains("notes.txt"), "{err}");
    assert!(out.join("notes.txt").exists());
    let good = tmp.path().join("good");
    ok_json(&["simulate", cfg2.to_str().unwrap(), "--out", good.to_str().unwrap(), "--quiet"]);
    comminute_io::outdir::verify(&good).unwrap();
    // A checkpoint or an output CSV over an input.
    let two = tmp.path().join("two-balls.toml");
    std::fs::copy(ex.join("dem-two-balls.toml"), &two).unwrap();
    let ck = two.to_str().unwrap();
    let err = fails(&["dem", "run", ck, "--checkpoint", ck]);
    assert!(err.contains("checkpoint is also an input"), "{err}");
    let batch = ex.join("batch-austin.toml");
    let b = batch.to_str().unwrap();
    let err = fails(&["pbm", "batch", b, "--output", b]);
    assert!(err.contains("output CSV is also an input"), "{err}");
}

/// Waits until `pred` holds (at most `secs`).
fn wait_for(secs: u64, mut pred: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(secs) {
        if pred() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

#[cfg(unix)]
#[test]
fn an_interrupt_leaves_no_partial_output_and_a_killed_run_is_cleaned_up() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let args = small_mill("200", &["--out", out.to_str().unwrap(), "--vtk-every-s", "0.05"]);
    let signal = |pid: u32, sig: &str| {
        assert!(std::process::Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success());
    };
    let staging_of = |pid: u32| tmp.path().join(format!(".o.partial-{pid}"));
    // Ctrl-C once snapshots are being written.
    let mut child = bin().args(&args).spawn().unwrap();
    let pid = child.id();
    let staging = staging_of(pid);
    assert!(
        wait_for(60, || staging.join("vtk/particles_00001.vtu").exists()),
        "the run writes its snapshots into the staging folder"
    );
    assert!(!out.exists(), "nothing under the final name during the run");
    signal(pid, "-INT");
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    assert!(!staging.exists() && !out.exists(), "{:?}", names(tmp.path()));
    // kill -9 cannot be caught: its staging folder stays, plainly partial, and the next run into
    // the same folder removes it.
    let mut child = bin().args(&args).spawn().unwrap();
    let pid = child.id();
    let staging = staging_of(pid);
    assert!(wait_for(60, || staging.join("vtk/particles_00000.vtu").exists()));
    signal(pid, "-KILL");
    child.wait().unwrap();
    assert!(staging.exists() && !out.exists());
    ok_json(&strs(&small_mill("0.1", &["--out", out.to_str().unwrap()])));
    assert_eq!(names(tmp.path()), ["o"]);
    comminute_io::outdir::verify(&out).unwrap();
}
