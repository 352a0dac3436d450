//! Mutation fuzzing of every shipped example, in-process: each example (the TOML configurations
//! in `examples/`, the embedded default of `simulate`, the CSV data and the STL in
//! `examples/data`) is mutated (a number to 0, -1, NaN, infinity, 1e308, 2^32, 2^64 - 1, a
//! string or an array; a key removed or written twice; a table header written twice; the text
//! cut short; a byte-order mark; a byte that is not UTF-8; a CSV column written twice) and
//! handed to the entry point a user would reach it through: the command itself (`pbm`, `fit`,
//! `psd`, `breakage`, `materials`, `simulate` from spectra, parsed from its command line and run
//! in this process), or, where the command runs a long DEM, the configuration's reader, the
//! world's builder and a few steps.
//!
//! Each case must end in a result or an error: a panic, an allocation beyond
//! [`ALLOC_LIMIT`] (the counting allocator refuses it and the process aborts naming the case),
//! or a case that runs longer than [`CASE_LIMIT`] (the watchdog aborts naming it) fails.
//!
//! CI runs a sample of the cases (every case whose number is a multiple of the stride that
//! leaves about [`CI_CASES`]); before a release run all of them:
//!
//! ```text
//! COMMINUTE_FUZZ_ALL=1 cargo test --release -p comminute-cli fuzz -- --nocapture
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use clap::Parser;

/// The most memory the process may hold at once during the fuzz test (bytes).
const ALLOC_LIMIT: usize = 3 << 30;

/// The longest a case may run.
const CASE_LIMIT: Duration = Duration::from_secs(120);

/// About how many cases CI runs.
const CI_CASES: usize = 500;

/// Steps of the DEM run of a world built from a mutated configuration.
const DEM_STEPS: u64 = 20;

/// An allocator that counts the bytes held and refuses an allocation that would take them past
/// [`ALLOC_LIMIT`] (the process then aborts; [`CASE`] names the case on stderr first).
struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static REFUSED: AtomicBool = AtomicBool::new(false);

// SAFETY: every call is forwarded to the system allocator with the same layout; the counter
// only decides whether to forward an allocation at all.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let held = HELD.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        if held > ALLOC_LIMIT {
            HELD.fetch_sub(layout.size(), Ordering::Relaxed);
            if !REFUSED.swap(true, Ordering::Relaxed) {
                report_case("allocation beyond the limit");
            }
            return std::ptr::null_mut();
        }
        PEAK.fetch_max(held, Ordering::Relaxed);
        // SAFETY: the caller's layout, forwarded.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        HELD.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The case being run (fixed-size, so that naming it needs no allocation).
static CASE: Mutex<([u8; 512], usize)> = Mutex::new(([0; 512], 0));
/// Milliseconds since [`START`] at which the current case began.
static CASE_START_MS: AtomicU64 = AtomicU64::new(0);
static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();

fn set_case(name: &str) {
    if let Ok(mut c) = CASE.lock() {
        let n = name.len().min(512);
        c.0[..n].copy_from_slice(&name.as_bytes()[..n]);
        c.1 = n;
    }
    let start = START.get_or_init(Instant::now);
    CASE_START_MS.store(start.elapsed().as_millis() as u64, Ordering::Relaxed);
}

/// Writes the current case to stderr without allocating (uncaptured: it survives an abort).
fn report_case(what: &str) {
    if let Ok(c) = CASE.try_lock() {
        let mut e = std::io::stderr();
        let _ = e.write_all(b"\nfuzz: ");
        let _ = e.write_all(what.as_bytes());
        let _ = e.write_all(b" in case: ");
        let _ = e.write_all(&c.0[..c.1]);
        let _ = e.write_all(b"\n");
    }
}

/// How a case's input reaches the code.
#[derive(Clone, Copy, Debug)]
enum Entry {
    /// A command line; `{}` is the mutated file.
    Cli(&'static [&'static str]),
    /// `dem run CONFIG`: the reader, the builder and [`DEM_STEPS`] steps.
    Dem,
    /// `sweep CONFIG`: the reader, the grid and its validation, the reference mill built and run
    /// a few steps.
    Sweep,
    /// `simulate` of a DEM configuration: the reader, the mill built and run a few steps.
    SimulateDem,
    /// `dwt simulate CONFIG`: the reader and the first drop-weight test.
    Dwt,
    /// An STL file: the mesh reader.
    Stl,
}

/// The shipped inputs and their entry points (paths relative to `examples/`).
const TARGETS: &[(&str, Entry)] = &[
    ("batch-austin.toml", Entry::Cli(&["pbm", "batch", "{}"])),
    ("austin-sag.toml", Entry::Cli(&["pbm", "continuous", "{}"])),
    ("continuous-ball-mill.toml", Entry::Cli(&["pbm", "continuous", "{}"])),
    ("dynamic-ball-mill.toml", Entry::Cli(&["pbm", "continuous", "{}"])),
    ("sag-grate-leung.toml", Entry::Cli(&["pbm", "continuous", "{}"])),
    ("tanks-in-series.toml", Entry::Cli(&["pbm", "continuous", "{}"])),
    ("circuit-ball-mill.toml", Entry::Cli(&["pbm", "circuit", "{}"])),
    ("my-ore.toml", Entry::Cli(&["--materials", "{}", "materials", "list"])),
    ("simulate-from-spectra.toml", Entry::Cli(&["simulate", "{}", "--quiet", "--out", "{out}"])),
    ("dem-two-balls.toml", Entry::Dem),
    ("dem-drop-on-plane.toml", Entry::Dem),
    ("dem-drop-weight.toml", Entry::Dem),
    ("dem-impact-breakage.toml", Entry::Dem),
    ("dem-chute.toml", Entry::Dem),
    ("dem-lab-mill.toml", Entry::Dem),
    ("dem-mill-mix.toml", Entry::Dem),
    ("dem-ore-mill.toml", Entry::Dem),
    ("sweep-speed-filling.toml", Entry::Sweep),
    ("<simulate default>", Entry::SimulateDem),
    ("dwt-series.toml", Entry::Dwt),
    ("data/drop-weight.csv", Entry::Cli(&["fit", "jk", "--data", "{}"])),
    ("data/king-tn.csv", Entry::Cli(&["fit", "king", "--data", "{}"])),
    ("data/fracture-energies.csv", Entry::Cli(&["fit", "fracture", "--data", "{}"])),
    ("data/tavares-t10.csv", Entry::Cli(&["fit", "tavares", "--data", "{}"])),
    ("data/t-family.csv", Entry::Cli(&["fit", "beta", "--data", "{}"])),
    ("data/austin-b.csv", Entry::Cli(&["fit", "austin", "--data", "{}"])),
    ("data/king-alpha.csv", Entry::Cli(&["fit", "alpha", "--data", "{}"])),
    ("data/batch-grinding.csv", Entry::Cli(&["fit", "selection", "--data", "{}"])),
    ("data/disappearance.csv", Entry::Cli(&["fit", "rate", "--data", "{}"])),
    ("data/product-psd.csv", Entry::Cli(&["psd", "--data", "{}"])),
    (
        "data/jk-t-family-table.csv",
        Entry::Cli(&[
            "breakage",
            "tn",
            "--material",
            "copper_ore",
            "--t10",
            "15",
            "--family",
            "tabulated",
            "--table",
            "{}",
        ]),
    ),
    ("data/spectrum-ball-ball.csv", Entry::Cli(&["simulate", "{cfg}", "--quiet", "--out", "{out}"])),
    ("data/chute-20deg.stl", Entry::Stl),
];

/// The values a number is replaced by.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "4294967296",
    "18446744073709551615",
    "1e-300",
    "\"text\"",
    "[1.0, 2.0, 3.0, 4.0]",
];

/// The values a number in a CSV is replaced by.
const CSV_NUMBERS: &[&str] = &["0", "-1", "NaN", "inf", "1e308", "4294967296", "18446744073709551615", "x", ""];

/// One mutated input.
struct Case {
    name: String,
    bytes: Vec<u8>,
}

fn is_number(v: &str) -> bool {
    let v = v.trim();
    !v.is_empty() && v.parse::<f64>().is_ok() && !v.chars().all(|c| c.is_alphabetic())
}

/// Truncations, a byte-order mark, a byte that is not UTF-8, an empty file.
fn byte_cases(name: &str, text: &[u8], out: &mut Vec<Case>) {
    for f in [0.1, 0.25, 0.5, 0.75, 0.9, 0.99] {
        let n = (text.len() as f64 * f) as usize;
        out.push(Case { name: format!("{name}: cut at {n} bytes"), bytes: text[..n].to_vec() });
    }
    let mut bom = b"\xEF\xBB\xBF".to_vec();
    bom.extend_from_slice(text);
    out.push(Case { name: format!("{name}: byte-order mark"), bytes: bom });
    let mid = text.len() / 2;
    let mut bad = text[..mid].to_vec();
    bad.push(0xFF);
    bad.extend_from_slice(&text[mid..]);
    out.push(Case { name: format!("{name}: byte 0xFF at {mid}"), bytes: bad });
    out.push(Case { name: format!("{name}: empty"), bytes: Vec::new() });
}

/// The mutations of a TOML file.
fn toml_cases(name: &str, text: &str) -> Vec<Case> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let with = |k: usize, new: &str| -> Vec<u8> {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v[k] = new.to_string();
        (v.join("\n") + "\n").into_bytes()
    };
    for (k, line) in lines.iter().enumerate() {
        let code = line.split('#').next().unwrap_or("").trim_end();
        let t = code.trim_start();
        if t.starts_with('[') && t.ends_with(']') && !t.contains('=') {
            let mut v: Vec<&str> = lines.clone();
            v.insert(k, t);
            out.push(Case {
                name: format!("{name}:{}: header {t} twice", k + 1),
                bytes: (v.join("\n") + "\n").into_bytes(),
            });
            continue;
        }
        let Some((key, value)) = t.split_once('=') else { continue };
        let (key, value) = (key.trim(), value.trim());
        if key.is_empty() || key.starts_with('"') {
            continue;
        }
        out.push(Case { name: format!("{name}:{}: {key} removed", k + 1), bytes: with(k, "") });
        out.push(Case { name: format!("{name}:{}: {key} twice", k + 1), bytes: with(k, &format!("{t}\n{t}")) });
        if is_number(value) {
            for n in NUMBERS {
                out.push(Case {
                    name: format!("{name}:{}: {key} = {n}", k + 1),
                    bytes: with(k, &format!("{key} = {n}")),
                });
            }
        } else if value.starts_with('[') && value.ends_with(']') {
            let inner = &value[1..value.len() - 1];
            let items: Vec<&str> = inner.split(',').map(|s| s.trim()).filter(|s| !s.is_empty()).collect();
            if items.iter().all(|s| is_number(s)) {
                let mut variants: Vec<String> = vec!["[]".into(), format!("[{inner}, 1.0]"), "[\"a\"]".into()];
                for n in ["0", "-1", "nan", "1e308", "4294967296"] {
                    let mut v = items.clone();
                    if !v.is_empty() {
                        v[0] = n;
                        variants.push(format!("[{}]", v.join(", ")));
                    }
                    if v.len() > 1 {
                        let mut w = items.clone();
                        let last = w.len() - 1;
                        w[last] = n;
                        variants.push(format!("[{}]", w.join(", ")));
                    }
                }
                for var in variants {
                    out.push(Case {
                        name: format!("{name}:{}: {key} = {var}", k + 1),
                        bytes: with(k, &format!("{key} = {var}")),
                    });
                }
            }
        } else if value.starts_with('"') {
            for s in ["\"\"", "\"nonesuch\"", "1", &format!("\"{}\"", "x".repeat(300))] {
                let short: String = s.chars().take(20).collect();
                out.push(Case {
                    name: format!("{name}:{}: {key} = {short}", k + 1),
                    bytes: with(k, &format!("{key} = {s}")),
                });
            }
        } else if value == "true" || value == "false" {
            out.push(Case { name: format!("{name}:{}: {key} = 1", k + 1), bytes: with(k, &format!("{key} = 1")) });
        }
    }
    byte_cases(name, text.as_bytes(), &mut out);
    out
}

/// The mutations of a CSV file.
fn csv_cases(name: &str, text: &str) -> Vec<Case> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let join = |v: &[String]| (v.join("\n") + "\n").into_bytes();
    let header = lines.iter().position(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty()).unwrap_or(0);
    for (k, line) in lines.iter().enumerate() {
        if line.trim_start().starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        if k == header {
            let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            v[k] = format!("{line},{}", cells[0]);
            out.push(Case { name: format!("{name}: column {} twice", cells[0]), bytes: join(&v) });
            continue;
        }
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v.remove(k);
        out.push(Case { name: format!("{name}:{}: row removed", k + 1), bytes: join(&v) });
        for (c, cell) in cells.iter().enumerate() {
            if !is_number(cell) {
                continue;
            }
            for n in CSV_NUMBERS {
                let mut cs: Vec<&str> = cells.clone();
                cs[c] = n;
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[k] = cs.join(",");
                out.push(Case { name: format!("{name}:{}: field {} = {n:?}", k + 1, c + 1), bytes: join(&v) });
            }
        }
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v[k] = format!("{line},1");
        out.push(Case { name: format!("{name}:{}: an extra field", k + 1), bytes: join(&v) });
    }
    // Only the header; every data row the same as the first.
    let h: Vec<String> = lines.iter().take(header + 1).map(|s| s.to_string()).collect();
    out.push(Case { name: format!("{name}: header only"), bytes: join(&h) });
    byte_cases(name, text.as_bytes(), &mut out);
    out
}

/// The mutations of a binary or ASCII STL file.
fn stl_cases(name: &str, bytes: &[u8]) -> Vec<Case> {
    let mut out = Vec::new();
    byte_cases(name, bytes, &mut out);
    if bytes.len() >= 84 && !bytes.starts_with(b"solid") {
        for count in [0u32, 1, 3, 1000, u32::MAX] {
            let mut b = bytes.to_vec();
            b[80..84].copy_from_slice(&count.to_le_bytes());
            out.push(Case { name: format!("{name}: face count {count}"), bytes: b });
        }
        let mut b = bytes.to_vec();
        b[..5].copy_from_slice(b"solid");
        out.push(Case { name: format!("{name}: binary header starting with solid"), bytes: b });
        for off in [84 + 12, 84 + 16, 84 + 24] {
            let mut b = bytes.to_vec();
            if off + 4 <= b.len() {
                b[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
                out.push(Case { name: format!("{name}: NaN at byte {off}"), bytes: b });
            }
        }
    } else {
        let text = String::from_utf8_lossy(bytes);
        out.extend(toml_like_lines(name, &text));
    }
    out
}

/// Line mutations of a text STL: each number to NaN, 1e308; lines removed.
fn toml_like_lines(name: &str, text: &str) -> Vec<Case> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for k in 0..lines.len() {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v.remove(k);
        out.push(Case { name: format!("{name}:{}: line removed", k + 1), bytes: (v.join("\n") + "\n").into_bytes() });
        let words: Vec<&str> = lines[k].split_whitespace().collect();
        if let Some(i) = words.iter().position(|w| w.parse::<f64>().is_ok()) {
            for n in ["nan", "1e308", "x"] {
                let mut w = words.clone();
                w[i] = n;
                let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                v[k] = w.join(" ");
                out.push(Case { name: format!("{name}:{}: {n}", k + 1), bytes: (v.join("\n") + "\n").into_bytes() });
            }
        }
    }
    if let Some(first) = lines.first() {
        let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        v[0] = "solid".into();
        let _ = first;
        out.push(Case { name: format!("{name}: bare solid"), bytes: (v.join("\n") + "\n").into_bytes() });
    }
    out
}

/// Runs one case's input through its entry point; `file` holds the mutated input, `dir` is the
/// scratch folder (with a copy of `examples/data`).
fn run_case(entry: Entry, target: &str, file: &Path, dir: &Path) -> anyhow::Result<()> {
    let global = crate::Global::new(None, true);
    match entry {
        Entry::Cli(argv) => {
            let out = dir.join("out");
            let cfg = dir.join("spectra.toml");
            let args: Vec<String> = std::iter::once("comminute".to_string())
                .chain(argv.iter().map(|a| {
                    a.replace("{}", &file.to_string_lossy())
                        .replace("{out}", &out.to_string_lossy())
                        .replace("{cfg}", &cfg.to_string_lossy())
                }))
                .collect();
            let cli = crate::Cli::try_parse_from(&args)?;
            crate::dispatch(cli)?;
        }
        Entry::Dem => {
            use comminute_io::dem_config::DemConfig;
            let user = comminute_io::materials::MaterialLibrary::builtin();
            match comminute_io::dem_config::read_dem_config(file)? {
                DemConfig::Mill(m) => dem_steps(mill_world(&m)?)?,
                DemConfig::OreMill(m, ore) => {
                    let spec = mill_spec_of(&m)?;
                    let ore = comminute_io::ore_config::ore_mill_spec(file, &ore, spec, &user)?;
                    let w = ore.build()?.0;
                    comminute_dem::world::step_count("grind_s", ore.grind_s, w.dt)?;
                    dem_steps(w)?
                }
                DemConfig::Scene(mut scene, breakage) => {
                    if let Some(b) = &breakage {
                        scene.breakage = Some(b.resolve(file, &scene, &user)?);
                    }
                    scene.threads = 1;
                    let w = scene.build()?;
                    comminute_dem::world::step_count("duration_s", scene.duration_s, w.dt)?;
                    dem_steps(w)?
                }
            }
        }
        Entry::Sweep => {
            let cfg = comminute_io::simulate_config::read_simulate_config(file)?;
            for p in comminute_sim::sweep::grid(&cfg)? {
                p.mill.validate(&cfg.path, "sweep point")?;
                comminute_sim::sweep::conditions(&p.mill)?;
            }
            dem_steps(mill_world(&cfg.mill)?)?
        }
        Entry::SimulateDem => {
            let text = std::fs::read(file)?;
            let text = String::from_utf8(text)?;
            let cfg = comminute_io::simulate_config::parse_simulate_config(file, &text)?;
            comminute_sim::mechanistic::material(global.library()?, &cfg, &cfg.material)?;
            dem_steps(mill_world(&cfg.mill)?)?
        }
        Entry::Dwt => {
            let cfg =
                comminute_io::dwt_config::read_dwt_config(file, &comminute_io::materials::MaterialLibrary::builtin())?;
            if let Some(&(size_m, ecs)) = cfg.conditions.first() {
                comminute_dem::dwt::drop_weight_test(&cfg.options, size_m, ecs, cfg.seed)?;
            }
        }
        Entry::Stl => {
            let bytes = std::fs::read(file)?;
            comminute_dem::mesh::TriMesh::from_stl_bytes(&bytes, 1.0)?;
        }
    }
    let _ = target;
    Ok(())
}

/// The mill spec of a `[mill]` table, its STL drum read, one thread.
fn mill_spec_of(m: &comminute_io::simulate_config::MillToml) -> anyhow::Result<comminute_dem::mill::MillSpec> {
    let mut spec = m.spec();
    spec.threads = 1;
    if let Some(p) = &m.drum_stl {
        let bytes = std::fs::read(p)?;
        spec.drum_mesh = Some(comminute_dem::mesh::TriMesh::from_stl_bytes(&bytes, m.stl_scale_m_per_unit)?);
    }
    Ok(spec)
}

/// The world of a mill, its phases checked as a run checks them.
fn mill_world(m: &comminute_io::simulate_config::MillToml) -> anyhow::Result<comminute_dem::world::World> {
    let spec = mill_spec_of(m)?;
    spec.checked_phases()?;
    Ok(spec.build()?)
}

fn dem_steps(mut w: comminute_dem::world::World) -> anyhow::Result<()> {
    w.run(DEM_STEPS)?;
    Ok(())
}

/// Every case of every target.
fn all_cases(examples: &Path) -> Vec<(Entry, &'static str, Case)> {
    let mut v = Vec::new();
    for &(target, entry) in TARGETS {
        let cases = if target == "<simulate default>" {
            toml_cases(target, comminute_io::simulate_config::DEFAULT_SIMULATE_TOML)
        } else {
            let p = examples.join(target);
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            if target.ends_with(".stl") {
                stl_cases(target, &bytes)
            } else if target.ends_with(".csv") {
                csv_cases(target, &String::from_utf8(bytes).expect("UTF-8 example"))
            } else {
                toml_cases(target, &String::from_utf8(bytes).expect("UTF-8 example"))
            }
        };
        v.extend(cases.into_iter().map(|c| (entry, target, c)));
    }
    v
}

/// Copies `examples/data` into `dir/data` and the spectra example into `dir`, so that the
/// mutated files find their relative paths.
fn scratch(examples: &Path, dir: &Path) {
    let data = dir.join("data");
    std::fs::create_dir_all(&data).unwrap();
    for e in std::fs::read_dir(examples.join("data")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), data.join(e.file_name())).unwrap();
    }
    std::fs::copy(examples.join("simulate-from-spectra.toml"), dir.join("spectra.toml")).unwrap();
}

#[test]
fn fuzz_every_shipped_example() {
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let cases = all_cases(&examples);
    let all = std::env::var_os("COMMINUTE_FUZZ_ALL").is_some();
    let stride = if all { 1 } else { cases.len().div_ceil(CI_CASES).max(1) };
    let tmp = tempfile::tempdir().unwrap();
    // The watchdog: a case that runs without end aborts the test, naming it.
    START.get_or_init(Instant::now);
    std::thread::spawn(|| {
        loop {
            std::thread::sleep(Duration::from_secs(1));
            let now = START.get().map_or(0, |s| s.elapsed().as_millis() as u64);
            if now.saturating_sub(CASE_START_MS.load(Ordering::Relaxed)) > CASE_LIMIT.as_millis() as u64 {
                report_case("no end within the time limit");
                std::process::abort();
            }
        }
    });
    let quiet_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let (mut ok, mut errors, mut no_file) = (0usize, 0usize, Vec::new());
    let mut panics: Vec<String> = Vec::new();
    let mut slowest = (Duration::ZERO, String::new());
    let mut run = 0usize;
    for (k, (entry, target, case)) in cases.iter().enumerate() {
        if k % stride != 0 {
            continue;
        }
        run += 1;
        let dir: PathBuf = tmp.path().join(format!("c{k}"));
        scratch(&examples, &dir);
        let file_name = Path::new(target).file_name().map_or("input".into(), |n| n.to_string_lossy().into_owned());
        let file_name = if *target == "<simulate default>" { "default.toml".into() } else { file_name };
        let sub = if target.starts_with("data/") { dir.join("data") } else { dir.clone() };
        let file = sub.join(&file_name);
        std::fs::write(&file, &case.bytes).unwrap();
        set_case(&case.name);
        let t0 = Instant::now();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_case(*entry, target, &file, &dir)));
        let dt = t0.elapsed();
        if dt > slowest.0 {
            slowest = (dt, case.name.clone());
        }
        match r {
            Ok(Ok(())) => ok += 1,
            Ok(Err(e)) => {
                errors += 1;
                let msg = format!("{e:#}");
                // Errors from the file's own content should name it.
                if !msg.contains(&file_name)
                    && !matches!(entry, Entry::Stl | Entry::Sweep | Entry::SimulateDem | Entry::Dem | Entry::Dwt)
                {
                    no_file.push(format!("{}: {}", case.name, cut(&msg, 160)));
                }
            }
            Err(p) => {
                let what = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                panics.push(format!("{}: {}", case.name, cut(&what, 200)));
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    std::panic::set_hook(quiet_hook);
    let peak_mib = PEAK.load(Ordering::Relaxed) >> 20;
    eprintln!(
        "fuzz: {} cases of {} ({} inputs), {ok} accepted, {errors} clean errors, {} panics; peak memory {peak_mib} MiB; \
         slowest {:.1} s ({})",
        run,
        cases.len(),
        TARGETS.len(),
        panics.len(),
        slowest.0.as_secs_f64(),
        slowest.1
    );
    eprintln!("fuzz: {} of the errors do not name the file (the first 20 below)", no_file.len());
    for m in no_file.iter().take(20) {
        eprintln!("fuzz: error without the file's name: {m}");
    }
    assert!(panics.is_empty(), "{} of {run} cases panicked:\n{}", panics.len(), panics.join("\n"));
}

fn cut(s: &str, n: usize) -> String {
    if s.chars().count() <= n { s.to_string() } else { s.chars().take(n).collect::<String>() + "..." }
}
