//! Readers for the laboratory data files of the fits. Each checks its columns, types and
//! physical ranges, and reports the first problem with file, line and field.
//!
//! | data | columns |
//! |---|---|
//! | drop-weight (JK, M-1) | `ecs_kwh_t,t10_pct[,size_mm]` |
//! | t_n of tests (King, M-3) | `test,n,tn_pct` |
//! | Tavares t10 (M-2) | `e_over_e50,t10_pct` |
//! | incomplete-beta family (M-4) | `t10_pct,n,tn_pct` |
//! | fracture energies (M-9) | `energy_j` or `energy_j_kg` |
//! | Klimpel-Austin B (M-7) | `size_ratio,cumulative_pct` |
//! | King alpha regression (M-3) | `alpha,ecs_kwh_t,size_mm[,wi_kwh_t]` |
//! | size distribution | `size_mm` with `passing_pct` or `retained_pct` |
//!
//! Each `read_*` reads a file; its `parse_*` twin reads the same CSV text from memory (data
//! that is not a file, such as a table handed over by the Python package), with the same checks
//! and messages, naming the label it is given where a reader names the file.

use std::path::Path;

use crate::error::IoError;
use crate::table::Table;

/// Drop-weight results: specific comminution energy and t10, optionally per feed size.
#[derive(Debug, Clone, PartialEq)]
pub struct DropWeightData {
    /// Specific comminution energy (kWh/t) per test.
    pub ecs_kwh_t: Vec<f64>,
    /// t10 (%) per test.
    pub t10_pct: Vec<f64>,
    /// Feed size (mm) per test, when the file has a `size_mm` column.
    pub size_mm: Option<Vec<f64>>,
}

/// Reads `ecs_kwh_t,t10_pct[,size_mm]`.
pub fn read_drop_weight(path: &Path) -> Result<DropWeightData, IoError> {
    parse_drop_weight(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_drop_weight`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_drop_weight(path: &Path, text: &str) -> Result<DropWeightData, IoError> {
    let t = Table::parse(path, text)?;
    let ecs_kwh_t = t.numbers_in("ecs_kwh_t", 0.0, f64::MAX, "specific energy must not be negative")?;
    let t10_pct = t.numbers_in("t10_pct", 0.0, 100.0, "t10 is a percentage between 0 and 100")?;
    let size_mm = if t.has("size_mm") { Some(t.positive("size_mm")?) } else { None };
    t.require_rows(3, "a JK A, b fit")?;
    Ok(DropWeightData { ecs_kwh_t, t10_pct, size_mm })
}

/// One King test: its id and t_n values.
#[derive(Debug, Clone, PartialEq)]
pub struct TnTest {
    /// Test identifier as written in the file.
    pub id: String,
    /// `n` values (> 1).
    pub n: Vec<f64>,
    /// `t_n` (%) values.
    pub tn_pct: Vec<f64>,
}

/// Reads `test,n,tn_pct`; tests are returned in the order they first appear.
pub fn read_tn_tests(path: &Path) -> Result<Vec<TnTest>, IoError> {
    parse_tn_tests(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_tn_tests`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_tn_tests(path: &Path, text: &str) -> Result<Vec<TnTest>, IoError> {
    let t = Table::parse(path, text)?;
    let ids = t.strings("test")?;
    let n = t.numbers("n")?;
    for (r, &v) in n.iter().enumerate() {
        if v <= 1.0 {
            return Err(t.field_error(r, "n", format!("{v}: n is parent size over sieve size and must exceed 1")));
        }
    }
    let tn = t.numbers_in("tn_pct", 0.0, 100.0, "t_n is a percentage between 0 and 100")?;
    all_zero_tn(&t, &tn)?;
    let mut tests: Vec<TnTest> = Vec::new();
    for r in 0..ids.len() {
        match tests.iter_mut().find(|x| x.id == ids[r]) {
            Some(x) => {
                x.n.push(n[r]);
                x.tn_pct.push(tn[r]);
            }
            None => tests.push(TnTest { id: ids[r].clone(), n: vec![n[r]], tn_pct: vec![tn[r]] }),
        }
    }
    Ok(tests)
}

/// Refuses a `tn_pct` column that is all zero (no breakage was measured: a fit to it is
/// meaningless, and a t-family made of it gives t_n = 0 everywhere).
fn all_zero_tn(t: &Table, tn: &[f64]) -> Result<(), IoError> {
    if tn.iter().all(|&v| v == 0.0) {
        return Err(IoError::Content {
            path: t.path().to_path_buf(),
            message: "every tn_pct is 0: a t_n table needs measured breakage (check the column)".into(),
        });
    }
    Ok(())
}

/// Reads `e_over_e50,t10_pct` (Tavares t10 data).
pub fn read_tavares(path: &Path) -> Result<(Vec<f64>, Vec<f64>), IoError> {
    parse_tavares(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_tavares`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_tavares(path: &Path, text: &str) -> Result<(Vec<f64>, Vec<f64>), IoError> {
    let t = Table::parse(path, text)?;
    let x = t.numbers_in("e_over_e50", 0.0, f64::MAX, "E/E50 must not be negative")?;
    let y = t.numbers_in("t10_pct", 0.0, 100.0, "t10 is a percentage between 0 and 100")?;
    t.require_rows(3, "a Tavares t10 fit")?;
    Ok((x, y))
}

/// Incomplete-beta t-family data: rows of `(t10, n, t_n)`.
#[derive(Debug, Clone, PartialEq)]
pub struct TFamilyData {
    /// t10 (%) per row.
    pub t10_pct: Vec<f64>,
    /// n per row.
    pub n: Vec<f64>,
    /// t_n (%) per row.
    pub tn_pct: Vec<f64>,
}

/// Reads `t10_pct,n,tn_pct`.
pub fn read_t_family(path: &Path) -> Result<TFamilyData, IoError> {
    parse_t_family(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_t_family`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_t_family(path: &Path, text: &str) -> Result<TFamilyData, IoError> {
    let t = Table::parse(path, text)?;
    let t10_pct = t.numbers_in("t10_pct", 0.0, 100.0, "t10 is a percentage between 0 and 100")?;
    let n = t.numbers("n")?;
    for (r, &v) in n.iter().enumerate() {
        if v <= 1.0 {
            return Err(t.field_error(r, "n", format!("{v}: n must exceed 1")));
        }
    }
    let tn_pct = t.numbers_in("tn_pct", 0.0, 100.0, "t_n is a percentage between 0 and 100")?;
    all_zero_tn(&t, &tn_pct)?;
    Ok(TFamilyData { t10_pct, n, tn_pct })
}

/// The unit of a list of fracture energies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnergyUnit {
    /// Energy per particle (J), column `energy_j`.
    JoulePerParticle,
    /// Mass-specific energy (J/kg), column `energy_j_kg`.
    JoulePerKg,
}

/// Reads single-particle fracture energies from `energy_j` or `energy_j_kg` (not both).
pub fn read_fracture_energies(path: &Path) -> Result<(Vec<f64>, EnergyUnit), IoError> {
    parse_fracture_energies(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_fracture_energies`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_fracture_energies(path: &Path, text: &str) -> Result<(Vec<f64>, EnergyUnit), IoError> {
    let t = Table::parse(path, text)?;
    let (column, unit) = match (t.has("energy_j"), t.has("energy_j_kg")) {
        (true, false) => ("energy_j", EnergyUnit::JoulePerParticle),
        (false, true) => ("energy_j_kg", EnergyUnit::JoulePerKg),
        (true, true) => {
            return Err(IoError::Content {
                path: path.to_path_buf(),
                message: "give either energy_j or energy_j_kg, not both".into(),
            });
        }
        (false, false) => {
            return Err(IoError::MissingColumn {
                path: path.to_path_buf(),
                column: "energy_j (or energy_j_kg)".into(),
                header: String::new(),
            });
        }
    };
    let e = t.positive(column)?;
    t.require_rows(2, "a fracture-energy fit")?;
    Ok((e, unit))
}

/// Reads `size_ratio,cumulative_pct` (Klimpel-Austin cumulative breakage data).
pub fn read_cumulative_breakage(path: &Path) -> Result<(Vec<f64>, Vec<f64>), IoError> {
    parse_cumulative_breakage(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_cumulative_breakage`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_cumulative_breakage(path: &Path, text: &str) -> Result<(Vec<f64>, Vec<f64>), IoError> {
    let t = Table::parse(path, text)?;
    let r = t.numbers_in("size_ratio", f64::MIN_POSITIVE, 1.0, "x_i / x_(j+1) lies in (0, 1]")?;
    let b = t.numbers_in("cumulative_pct", 0.0, 100.0, "cumulative % finer lies between 0 and 100")?;
    t.require_rows(4, "a Klimpel-Austin fit")?;
    Ok((r, b.into_iter().map(|v| v / 100.0).collect()))
}

/// The table of tests for the alpha regression of M-3.
#[derive(Debug, Clone, PartialEq)]
pub struct AlphaTable {
    /// alpha per test.
    pub alpha: Vec<f64>,
    /// Specific comminution energy (kWh/t).
    pub ecs_kwh_t: Vec<f64>,
    /// Feed size (mm).
    pub size_mm: Vec<f64>,
    /// Bond work index (kWh/t); `None` when the column is absent.
    pub wi_kwh_t: Option<Vec<f64>>,
}

/// Reads `alpha,ecs_kwh_t,size_mm[,wi_kwh_t]`.
pub fn read_alpha_table(path: &Path) -> Result<AlphaTable, IoError> {
    parse_alpha_table(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_alpha_table`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_alpha_table(path: &Path, text: &str) -> Result<AlphaTable, IoError> {
    let t = Table::parse(path, text)?;
    Ok(AlphaTable {
        alpha: t.positive("alpha")?,
        ecs_kwh_t: t.positive("ecs_kwh_t")?,
        size_mm: t.positive("size_mm")?,
        wi_kwh_t: if t.has("wi_kwh_t") { Some(t.positive("wi_kwh_t")?) } else { None },
    })
}

/// A measured size distribution: sieve sizes (mm, any order in the file; returned coarsest
/// first) with % passing, or % retained on each sieve.
#[derive(Debug, Clone, PartialEq)]
pub struct PsdData {
    /// Sieve sizes (mm), coarsest first.
    pub size_mm: Vec<f64>,
    /// % passing each sieve, coarsest first.
    pub passing_pct: Vec<f64>,
}

/// Reads `size_mm` with `passing_pct` (or `retained_pct`: % retained on each sieve, the
/// finest row's complement being the pan).
pub fn read_psd(path: &Path) -> Result<PsdData, IoError> {
    parse_psd(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_psd`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_psd(path: &Path, text: &str) -> Result<PsdData, IoError> {
    let t = Table::parse(path, text)?;
    let size = t.positive("size_mm")?;
    let mut rows: Vec<(f64, f64, usize)> = if t.has("passing_pct") {
        let p = t.numbers_in("passing_pct", 0.0, 100.0, "% passing lies between 0 and 100")?;
        size.iter().zip(p).enumerate().map(|(r, (&s, p))| (s, p, r)).collect()
    } else if t.has("retained_pct") {
        let ret = t.numbers_in("retained_pct", 0.0, 100.0, "% retained lies between 0 and 100")?;
        let mut order: Vec<usize> = (0..size.len()).collect();
        order.sort_by(|&a, &b| size[b].total_cmp(&size[a]));
        let mut above = 0.0;
        order
            .into_iter()
            .map(|r| {
                above += ret[r];
                (size[r], 100.0 - above, r)
            })
            .collect()
    } else {
        return Err(IoError::MissingColumn {
            path: path.to_path_buf(),
            column: "passing_pct (or retained_pct)".into(),
            header: String::new(),
        });
    };
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    for k in 1..rows.len() {
        if rows[k].0 == rows[k - 1].0 {
            return Err(t.field_error(rows[k].2, "size_mm", format!("sieve {} mm appears twice", rows[k].0)));
        }
        if rows[k].1 > rows[k - 1].1 + 1e-9 {
            return Err(t.field_error(
                rows[k].2,
                "passing_pct",
                format!(
                    "% passing {} at {} mm exceeds {} at the coarser {} mm",
                    rows[k].1,
                    rows[k].0,
                    rows[k - 1].1,
                    rows[k - 1].0
                ),
            ));
        }
    }
    if rows.last().is_some_and(|r| r.1 < -1e-9) {
        return Err(IoError::Content {
            path: path.to_path_buf(),
            message: "retained percentages add up to more than 100".into(),
        });
    }
    t.require_rows(2, "a size distribution")?;
    Ok(PsdData {
        size_mm: rows.iter().map(|r| r.0).collect(),
        passing_pct: rows.iter().map(|r| r.1.max(0.0)).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn drop_weight_errors_name_line_and_field() {
        let d = tempfile::tempdir().unwrap();
        let p = write(&d, "a.csv", "ecs_kwh_t,t10_pct\n0.1,5\n0.2,105\n0.3,20\n");
        let e = read_drop_weight(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("t10_pct") && e.contains("105"), "{e}");
        let p = write(&d, "b.csv", "ecs_kwh_t,t10_pct\n-0.1,5\n0.2,10\n0.3,20\n");
        assert!(read_drop_weight(&p).unwrap_err().to_string().contains("line 2, field 'ecs_kwh_t'"));
        let p = write(&d, "c.csv", "ecs,t10_pct\n0.1,5\n");
        assert!(read_drop_weight(&p).unwrap_err().to_string().contains("missing column 'ecs_kwh_t'"));
        let p = write(&d, "d.csv", "ecs_kwh_t,t10_pct,size_mm\n0.1,5,10\n0.2,9,10\n0.4,15,20\n");
        assert_eq!(read_drop_weight(&p).unwrap().size_mm.unwrap(), vec![10.0, 10.0, 20.0]);
    }

    #[test]
    fn parse_reads_text_as_read_reads_the_file() {
        let d = tempfile::tempdir().unwrap();
        let text = "ecs_kwh_t,t10_pct,size_mm\n0.1,5,10\n0.2,9,10\n0.4,15,20\n";
        let p = write(&d, "a.csv", text);
        assert_eq!(parse_drop_weight(Path::new("DataFrame"), text).unwrap(), read_drop_weight(&p).unwrap());
        let e = parse_drop_weight(Path::new("DataFrame"), "ecs_kwh_t,t10_pct\n0.1,5\n0.2,105\n0.3,20\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("DataFrame, line 3, field 't10_pct'"), "{e}");
    }

    #[test]
    fn tn_tests_grouped_in_order() {
        let d = tempfile::tempdir().unwrap();
        let p = write(&d, "k.csv", "test,n,tn_pct\nB,2,50\nA,2,40\nB,4,30\nA,10,10\n");
        let t = read_tn_tests(&p).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].id, "B");
        assert_eq!(t[0].n, vec![2.0, 4.0]);
        assert_eq!(t[1].tn_pct, vec![40.0, 10.0]);
        let p = write(&d, "k2.csv", "test,n,tn_pct\nB,1,50\n");
        assert!(read_tn_tests(&p).unwrap_err().to_string().contains("field 'n'"));
    }

    #[test]
    fn fracture_units_and_negatives() {
        let d = tempfile::tempdir().unwrap();
        let p = write(&d, "f.csv", "energy_j_kg\n10\n20\n");
        assert_eq!(read_fracture_energies(&p).unwrap().1, EnergyUnit::JoulePerKg);
        let p = write(&d, "g.csv", "energy_j\n0.1\n-0.2\n");
        let e = read_fracture_energies(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("energy_j"), "{e}");
    }

    #[test]
    fn psd_from_retained_and_passing() {
        let d = tempfile::tempdir().unwrap();
        let p = write(&d, "p.csv", "size_mm,retained_pct\n1,30\n4,0\n2,20\n");
        let psd = read_psd(&p).unwrap();
        assert_eq!(psd.size_mm, vec![4.0, 2.0, 1.0]);
        assert_eq!(psd.passing_pct, vec![100.0, 80.0, 50.0]);
        let p = write(&d, "q.csv", "size_mm,passing_pct\n4,100\n2,40\n1,60\n");
        assert!(read_psd(&p).unwrap_err().to_string().contains("passing_pct"));
    }
}

/// Batch-grinding test results: a size distribution at each grinding time (time 0 = feed).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchTestData {
    /// Sieve sizes (mm), coarsest first: the distinct `size_mm` of the file.
    pub size_mm: Vec<f64>,
    /// Grinding times (min), increasing; the first is 0 (the feed).
    pub times_min: Vec<f64>,
    /// % passing each sieve at each time, `[time][sieve]`.
    pub passing_pct: Vec<Vec<f64>>,
}

/// Reads `time_min,size_mm,passing_pct` (long format; every time must list the same sieves;
/// time 0 is the feed).
pub fn read_batch_tests(path: &Path) -> Result<BatchTestData, IoError> {
    parse_batch_tests(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_batch_tests`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_batch_tests(path: &Path, text: &str) -> Result<BatchTestData, IoError> {
    let t = Table::parse(path, text)?;
    let time = t.numbers_in("time_min", 0.0, f64::MAX, "grinding time must not be negative")?;
    let size = t.positive("size_mm")?;
    let pass = t.numbers_in("passing_pct", 0.0, 100.0, "% passing lies between 0 and 100")?;
    let mut sizes: Vec<f64> = size.clone();
    sizes.sort_by(|a, b| b.total_cmp(a));
    sizes.dedup();
    let mut times: Vec<f64> = time.clone();
    times.sort_by(f64::total_cmp);
    times.dedup();
    if times[0] != 0.0 {
        return Err(IoError::Content {
            path: path.to_path_buf(),
            message: "the feed (time_min = 0) is missing".into(),
        });
    }
    if times.len() < 2 || sizes.len() < 3 {
        return Err(IoError::Content {
            path: path.to_path_buf(),
            message: format!(
                "need the feed and at least one grinding time on at least 3 sieves; found {} times, {} sieves",
                times.len(),
                sizes.len()
            ),
        });
    }
    let mut grid = vec![vec![f64::NAN; sizes.len()]; times.len()];
    for r in 0..t.len() {
        let kt = times.iter().position(|&v| v == time[r]).unwrap_or_default();
        let ks = sizes.iter().position(|&v| v == size[r]).unwrap_or_default();
        if !grid[kt][ks].is_nan() {
            return Err(t.field_error(r, "size_mm", format!("a second row for {} mm at {} min", size[r], time[r])));
        }
        grid[kt][ks] = pass[r];
    }
    for (kt, row) in grid.iter().enumerate() {
        if let Some(ks) = row.iter().position(|v| v.is_nan()) {
            return Err(IoError::Content {
                path: path.to_path_buf(),
                message: format!(
                    "no row for sieve {} mm at {} min (every time needs every sieve)",
                    sizes[ks], times[kt]
                ),
            });
        }
    }
    Ok(BatchTestData { size_mm: sizes, times_min: times, passing_pct: grid })
}

/// Disappearance data: the mass remaining in the feed class over time, per test.
#[derive(Debug, Clone, PartialEq)]
pub struct DisappearanceData {
    /// Test label (the `size_mm` of the class, or "1" when the file has no `size_mm`).
    pub tests: Vec<(String, Vec<f64>, Vec<f64>)>,
}

/// Reads `time_min,remaining_pct[,size_mm]` (remaining % of the feed class; one test per
/// `size_mm`, in order of appearance).
pub fn read_disappearance(path: &Path) -> Result<DisappearanceData, IoError> {
    parse_disappearance(path, &crate::toml_util::read_text(path)?)
}

/// Parses CSV text in the form [`read_disappearance`] reads (`path` names it in messages: a file,
/// or a label such as `DataFrame` for data that never was one).
pub fn parse_disappearance(path: &Path, text: &str) -> Result<DisappearanceData, IoError> {
    let t = Table::parse(path, text)?;
    let time = t.numbers_in("time_min", 0.0, f64::MAX, "grinding time must not be negative")?;
    let rem = t.numbers_in("remaining_pct", 0.0, 100.0, "the remaining % of the feed class lies between 0 and 100")?;
    let label: Vec<String> = if t.has("size_mm") {
        t.positive("size_mm")?.iter().map(|s| format!("{s}")).collect()
    } else {
        vec!["1".into(); t.len()]
    };
    let mut tests: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for r in 0..t.len() {
        match tests.iter_mut().find(|x| x.0 == label[r]) {
            Some(x) => {
                x.1.push(time[r] * 60.0);
                x.2.push(rem[r]);
            }
            None => tests.push((label[r].clone(), vec![time[r] * 60.0], vec![rem[r]])),
        }
    }
    Ok(DisappearanceData { tests })
}
