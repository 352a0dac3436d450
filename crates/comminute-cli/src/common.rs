//! Helpers shared by the commands: sieve options, table and JSON output, output folders. The
//! material library of a run is `Global::library`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::Args;
use comminute_core::SieveSeries;
use comminute_core::sieve::{RATIO_ROOT4_2, RATIO_SQRT2};

use crate::Global;

/// Sieve series options.
#[derive(Args, Debug, Clone)]
pub struct SieveArgs {
    /// Top sieve (mm).
    #[arg(long, default_value_t = 4.75)]
    pub top_mm: f64,
    /// Ratio between consecutive sieves: `sqrt2`, `root4-2` (fourth root of 2) or a number > 1.
    #[arg(long, default_value = "sqrt2")]
    pub ratio: String,
    /// Number of sieves, which is also the number of classes (the last is the sink).
    #[arg(long, default_value_t = 13)]
    pub classes: usize,
    /// An explicit sieve list (mm, coarsest first, comma separated); overrides the series options.
    #[arg(long, value_delimiter = ',', value_name = "MM,MM,...")]
    pub sieves_mm: Option<Vec<f64>>,
}

impl SieveArgs {
    /// The sieve series these options describe.
    pub fn series(&self) -> Result<SieveSeries> {
        if let Some(list) = &self.sieves_mm {
            return SieveSeries::explicit(list.iter().map(|x| x * 1e-3).collect()).context("--sieves-mm");
        }
        let ratio = match self.ratio.as_str() {
            "sqrt2" => RATIO_SQRT2,
            "root4-2" => RATIO_ROOT4_2,
            s => s.parse::<f64>().with_context(|| format!("--ratio: '{s}' is not sqrt2, root4-2 or a number"))?,
        };
        if self.classes < 2 {
            bail!("--classes must be at least 2");
        }
        comminute_core::error::bounded_count("--classes", self.classes, comminute_core::limits::MAX_CLASSES)?;
        SieveSeries::geometric(self.top_mm * 1e-3, ratio, self.classes).context("sieve series")
    }
}

/// A plain text table with right-aligned columns.
pub fn table(header: &[String], rows: &[Vec<String>]) -> String {
    let ncol = header.len();
    let mut width: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in rows {
        for (k, c) in r.iter().enumerate().take(ncol) {
            width[k] = width[k].max(c.len());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::new();
        for (k, c) in cells.iter().enumerate() {
            if k > 0 {
                s.push_str("  ");
            }
            s.push_str(&format!("{c:>w$}", w = width[k]));
        }
        s.push('\n');
        s
    };
    let mut out = line(header);
    out.push_str(&width.iter().map(|w| "-".repeat(*w)).collect::<Vec<_>>().join("  "));
    out.push('\n');
    for r in rows {
        out.push_str(&line(r));
    }
    out
}

/// Headers from string literals.
pub fn header(cols: &[&str]) -> Vec<String> {
    cols.iter().map(|s| s.to_string()).collect()
}

/// A number as every table shows it: [`comminute_report::fmt_num`] (4 significant digits, an
/// exponent only for magnitudes below 1e-3 or from 1e6).
pub fn num(x: f64) -> String {
    comminute_report::fmt_num(x)
}

/// An optional standard error as text.
pub fn se(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), num)
}

/// Serialises a JSON value with a trailing newline.
pub fn json(v: &serde_json::Value) -> Result<String> {
    Ok(serde_json::to_string_pretty(v)? + "\n")
}

/// A progress bar over a fraction done (set with [`progress_update`]), labelled `label`
/// (e.g. `"DEM "`), or none when `quiet`.
pub fn progress_bar(label: &str, quiet: bool) -> Option<indicatif::ProgressBar> {
    (!quiet).then(|| {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{label}{{spinner}} [{{elapsed_precise}}] {{bar:40}} {{percent:>3}}% ETA {{eta}}"
            ))
            .expect("valid template"),
        );
        b
    })
}

/// A spinner with the elapsed time and `message`, for work whose progress is not reported, or
/// none when `quiet`.
pub fn spinner(message: &str, quiet: bool) -> Option<indicatif::ProgressBar> {
    (!quiet).then(|| {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").expect("valid template"),
        );
        b.set_message(message.to_string());
        b.enable_steady_tick(std::time::Duration::from_millis(200));
        b
    })
}

/// Sets `bar` to the fraction `f` done.
pub fn progress_update(bar: &Option<indicatif::ProgressBar>, f: f64) {
    if let Some(b) = bar {
        b.set_position((f * 1000.0) as u64);
    }
}

/// Writes `text` atomically to `path`.
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    comminute_io::atomic::write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Starts the output folder `out` of a run (see `comminute_io::outdir`): the run writes into
/// the returned folder's `path()` and calls `finish` at the end; until then `out` stays as it
/// was. `inputs`: the run's input files (the `--materials` file is added), which may not lie in
/// `out`; `keep`: entries of `out` that outlive a run (a DEM cache).
pub fn begin_output(
    global: &Global,
    out: &Path,
    inputs: &[Option<&Path>],
    keep: &[&str],
) -> Result<comminute_io::outdir::OutputDir> {
    let mut all: Vec<&Path> = inputs.iter().flatten().copied().collect();
    all.extend(global.materials.as_deref());
    Ok(comminute_io::outdir::OutputDir::begin(out, &all, keep)?)
}

/// The entry of the output folder `out` that holds `cache` when the cache lies in it (kept
/// across runs by `finish`), e.g. `dem-cache` for the default `OUT/dem-cache`.
pub fn cache_entry(out: &Path, cache: &Path) -> Option<String> {
    cache.strip_prefix(out).ok()?.components().next().map(|c| c.as_os_str().to_string_lossy().into_owned())
}

/// Refuses a single output file (a checkpoint, a CSV) that is one of the run's inputs.
pub fn check_output_file(global: &Global, out: &Path, inputs: &[Option<&Path>], what: &str) -> Result<()> {
    let mut all: Vec<&Path> = inputs.iter().flatten().copied().collect();
    all.extend(global.materials.as_deref());
    Ok(comminute_io::outdir::check_not_input(out, &all, what)?)
}

/// The material `name` of the run's library ([`Global::library`]).
pub fn find_material(global: &Global, name: &str) -> Result<comminute_core::Material> {
    Ok(global.library()?.get(name)?)
}
