//! Sweeps over MPI ranks (feature `mpi`): `mpirun -np 2` and `-np 3` give the outputs of the
//! single-process run, a failing condition fails alone and a rerun does only the rest, a rank
//! that dies ends the job, and threads that would oversubscribe the cores are refused.
//! Needs OpenMPI's `mpirun` on the path (`.ci/run` installs Debian's `openmpi-bin`).

#![cfg(feature = "mpi")]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A small sweep: three speeds of a 0.15 m mill (51 balls of 20 mm) and two materials.
fn config(dir: &Path, measure_revolutions: f64, materials: &str) -> PathBuf {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/sweep-small-mill.toml"))
            .unwrap()
            .replace("speed_fraction = [0.60, 0.70]", "speed_fraction = [0.60, 0.70, 0.80]")
            .replace("measure_revolutions = 0.5", &format!("measure_revolutions = {measure_revolutions}"))
            .replace("material = [\"copper_ore\", \"limestone_2\"]", &format!("material = {materials}"));
    let path = dir.join("sweep.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `mpirun` with the binary under test and `args`, from the repository root. OpenMPI refuses
/// more ranks than cores and runs as root only when asked: both are asked here (the CI machine
/// has 2 cores and runs as root).
fn mpirun(np: usize, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--oversubscribe", "-np", &np.to_string(), env!("CARGO_BIN_EXE_comminute")])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .current_dir(common::examples().join(".."));
    c
}

fn output(mut c: Command) -> Output {
    c.output().expect("mpirun runs (is OpenMPI installed?)")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// An output file with the lines that measure the machine masked, the only lines that differ: a
/// sweep's `"wall_s"`, or (`broad`) every line holding `wall` or `steps_per_s` (the timing keys
/// of `cli_golden.rs`) or the threads that the model stage had.
fn masked(dir: &Path, file: &str, broad: bool) -> String {
    let t = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(file).display()));
    let timing = |l: &str| {
        l.contains("\"wall_s\"")
            || (broad && (l.contains("wall") || l.contains("steps_per_s") || l.contains("\"threads\"")))
    };
    t.lines().map(|l| if timing(l) { "#" } else { l }).collect::<Vec<_>>().join("\n")
}

#[test]
fn two_and_three_ranks_write_the_outputs_of_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), 0.5, "[\"copper_ore\", \"limestone_2\"]");
    let single = dir.path().join("single");
    let out = common::run(&["sweep", cfg.to_str().unwrap(), "--out", single.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    for np in [2, 3] {
        let o = dir.path().join(format!("np{np}"));
        let out =
            output(mpirun(np, &["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap(), "--oversubscribe"]));
        let err = text(&out.stderr);
        assert!(out.status.success(), "np {np}: {err}");
        assert!(err.contains(&format!("over {np} MPI ranks x 1 thread(s)")), "{err}");
        // Every mill's DEM ran once, on some rank.
        assert_eq!(err.lines().filter(|l| l.starts_with("DEM ")).count(), 3, "{err}");
        for f in ["sweep.json", "sweep.csv", "index.html", "s1_vs_specific_power.svg"] {
            assert_eq!(masked(&single, f, false), masked(&o, f, false), "np {np}: {f} differs");
        }
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(o.join("sweep.json")).unwrap()).unwrap();
        assert_eq!(v["dem_runs"], 3);
        assert_eq!(v["points"].as_array().unwrap().len(), 6);
    }
    // A rerun over the ranks finds every DEM in the cache and runs none.
    let o = dir.path().join("np2");
    let out = output(mpirun(2, &["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap(), "--json"]));
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object, from rank 0 only");
    assert_eq!((v["dem_runs"].as_u64(), v["dem_cached"].as_u64()), (Some(0), Some(3)));
}

#[test]
fn a_failing_condition_fails_alone_and_the_rerun_does_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    // `my_ore` is a user material: without `--materials` its points fail.
    let cfg = config(dir.path(), 0.5, "[\"copper_ore\", \"my_ore\"]");
    let o = dir.path().join("out");
    let args = ["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap()];
    let out = output(mpirun(2, &args));
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("3 of 6 sweep conditions failed"), "{err}");
    assert_eq!(err.matches("my_ore at D = 0.15 m").count(), 6, "each failed condition, warned and listed: {err}");
    assert!(!err.contains("panicked"), "{err}");
    // The other conditions finished: every mill's DEM is in the cache; no output looks complete.
    assert_eq!(err.lines().filter(|l| l.starts_with("DEM ")).count(), 3, "{err}");
    let cached = std::fs::read_dir(o.join("dem-cache"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("dem-"))
        .count();
    assert_eq!(cached, 3);
    assert!(!o.join("sweep.json").exists());
    // With the material, the rerun runs no DEM and completes.
    let mut with = vec!["--materials", "examples/my-ore.toml"];
    with.extend(args);
    with.push("--json");
    let out = output(mpirun(2, &with));
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["dem_runs"].as_u64(), v["dem_cached"].as_u64()), (Some(0), Some(3)));
    assert!(v["points"].as_array().unwrap().iter().any(|p| p["material"] == "my_ore"));
}

#[test]
fn a_failing_dem_fails_its_conditions_while_the_others_finish() {
    let dir = tempfile::tempdir().unwrap();
    // 1 mm balls: 408,000 in the mill, refused without --allow-large before anything is
    // allocated; the 20 mm mills run.
    let cfg = config(dir.path(), 0.5, "[\"copper_ore\"]");
    let t = std::fs::read_to_string(&cfg).unwrap().replace("[sweep]\n", "[sweep]\nball_mm = [20.0, 1.0]\n");
    std::fs::write(&cfg, t).unwrap();
    let o = dir.path().join("out");
    let out = output(mpirun(2, &["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap()]));
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("3 of 6 sweep conditions failed"), "{err}");
    assert!(
        err.contains(
            "copper_ore at D = 0.15 m, speed 0.6 of critical, J = 0.2, 1 mm balls, square liner: DEM of the mill:"
        ),
        "{err}"
    );
    assert!(err.contains("--allow-large"), "{err}");
    let cached = std::fs::read_dir(o.join("dem-cache")).unwrap().count();
    assert_eq!(cached, 3, "the three 20 mm mills are kept");
    assert!(!o.join("sweep.json").exists());
}

/// The process ids of the ranks of `mpirun` whose command line holds `marker`.
fn rank_pids(marker: &str, rank: usize) -> Vec<u32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let env = std::fs::read(e.path().join("environ")).unwrap_or_default();
        let has = |hay: &[u8], needle: &str| hay.windows(needle.len()).any(|w| w == needle.as_bytes());
        if has(&cmd, marker) && has(&env, &format!("OMPI_COMM_WORLD_RANK={rank}\0")) && !has(&cmd, "mpirun") {
            pids.push(pid);
        }
    }
    pids
}

/// Starts a 2-rank sweep of long DEM runs into `dir/name` and waits until rank 1 runs: the job,
/// the output folder and rank 1's process id.
fn start_long_sweep(dir: &Path, name: &str) -> (std::process::Child, PathBuf, u32) {
    // Long enough DEM runs that rank 1 is still working when it is stopped.
    let cfg = config(dir, 20.0, "[\"copper_ore\"]");
    let o = dir.join(name);
    let mut c = mpirun(2, &["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap()]);
    let child = c.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    let pid = loop {
        if let Some(&p) = rank_pids(o.to_str().unwrap(), 1).first() {
            break p;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "rank 1 did not start");
        std::thread::sleep(Duration::from_millis(50));
    };
    (child, o, pid)
}

#[test]
fn a_rank_that_dies_ends_the_job_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, o, pid) = start_long_sweep(dir.path(), "killed-rank-run");
    let marker = o.to_str().unwrap().to_string();
    std::thread::sleep(Duration::from_millis(500));
    assert!(Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap().success());
    // The job ends (no hang) within a minute, with a non-zero status and the launcher's word.
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t1.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("the job hung after rank 1 died");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "{err}");
    assert!(err.contains("signal 9") || err.contains("Killed"), "{err}");
    assert!(!o.join("sweep.json").exists());
    assert!(rank_pids(&marker, 0).is_empty(), "rank 0 is gone too");
}

#[test]
fn ctrl_c_to_mpirun_leaves_no_partial_output() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, o, _) = start_long_sweep(dir.path(), "interrupted-run");
    std::thread::sleep(Duration::from_millis(1500));
    // mpirun passes the interrupt on to the ranks as SIGTERM.
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "{err}");
    assert!(err.contains("interrupted: the run's partial output was removed"), "{err}");
    let left: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(left.iter().all(|f| !f.contains("partial")), "{left:?}");
    assert!(!o.join("sweep.json").exists());
}

#[test]
fn threads_beyond_the_cores_are_refused_and_a_bad_configuration_is_reported_once() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), 0.5, "[\"copper_ore\"]");
    let o = dir.path().join("out");
    let many = (std::thread::available_parallelism().unwrap().get() + 1).to_string();
    let out =
        output(mpirun(1, &["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap(), "--threads-per-rank", &many]));
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(&format!("fewer than --threads-per-rank {many}")) || err.contains("cores: launch fewer ranks"),
        "{err}"
    );
    assert!(err.contains("--oversubscribe"), "{err}");
    assert!(!o.join("sweep.json").exists());
    // An unknown key: rank 0's error, once; the other ranks stop without a word.
    let t = std::fs::read_to_string(&cfg).unwrap().replace("[sweep]\n", "[sweep]\nspeed_fractoin = [0.5]\n");
    std::fs::write(&cfg, t).unwrap();
    let out = output(mpirun(3, &["sweep", cfg.to_str().unwrap(), "--out", o.to_str().unwrap(), "--oversubscribe"]));
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert_eq!(err.matches("unknown field `speed_fractoin`").count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `validate ct13 --quick` over two ranks writes the files of one process (a few minutes on 2
/// cores, so not in CI: `cargo test -p comminute-cli --features mpi --test cli_mpi -- --ignored`).
#[test]
#[ignore]
fn validate_over_two_ranks_writes_the_outputs_of_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let out = common::run(&["validate", "ct13", "--quick", "--out", one.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = output(mpirun(2, &["validate", "ct13", "--quick", "--out", two.to_str().unwrap(), "--oversubscribe"]));
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut files: Vec<String> = std::fs::read_dir(&one)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        // The report's text and the manifest show the wall time and the files' sizes.
        .filter(|f| f == "validation.json" || f.ends_with(".csv") || f.ends_with(".svg"))
        .collect();
    files.sort();
    assert!(files.len() > 3, "{files:?}");
    for f in &files {
        assert_eq!(masked(&one, f, true), masked(&two, f, true), "{f} differs");
    }
}
