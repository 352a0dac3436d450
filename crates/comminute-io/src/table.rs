//! A small typed view over a CSV file: the header, the rows with their line numbers, and
//! column accessors that turn every bad field into an [`IoError`] naming file, line and field.

use std::path::{Path, PathBuf};

use crate::error::IoError;

/// A CSV file read into memory. Blank lines are skipped; lines starting with `#` are comments.
#[derive(Debug, Clone)]
pub struct Table {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<(u64, Vec<String>)>,
}

impl Table {
    /// Reads and checks the structure of a CSV file (header on the first non-comment line).
    pub fn read(path: &Path) -> Result<Self, IoError> {
        Self::parse(path, &crate::toml_util::read_text(path)?)
    }

    /// Parses CSV text; `path` is used in messages only. A column named twice is refused (a
    /// reader would take one of them and silently ignore the other).
    pub fn parse(path: &Path, text: &str) -> Result<Self, IoError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // Blank and comment lines become a one-field placeholder record rather than being
        // dropped (the csv reader does not count skipped lines), so the reader's line numbers
        // stay those of the file; placeholders are skipped below.
        let first_data = text.lines().position(|l| !is_skipped(l)).unwrap_or(0);
        let cleaned: String = text
            .lines()
            .enumerate()
            .filter(|(k, _)| *k >= first_data)
            .map(|(_, l)| if is_skipped(l) { SKIP } else { l })
            .collect::<Vec<_>>()
            .join("\n");
        let offset = first_data as u64;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(cleaned.as_bytes());
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| csv_error(path, &e))?
            .iter()
            .map(|h| h.trim_start_matches('\u{feff}').to_string())
            .collect();
        for (k, h) in header.iter().enumerate() {
            if let Some(first) = header[..k].iter().position(|g| g == h) {
                return Err(IoError::Csv {
                    path: path.to_path_buf(),
                    line: offset + 1,
                    message: format!(
                        "column '{}' appears twice (fields {} and {}): give each column once",
                        crate::toml_util::cut(h),
                        first + 1,
                        k + 1
                    ),
                });
            }
        }
        let mut rows = Vec::new();
        for rec in reader.records() {
            let rec = rec.map_err(|e| csv_error(path, &e))?;
            let line = rec.position().map_or(0, |p| p.line()) + offset;
            if rec.len() == 1 && &rec[0] == SKIP {
                continue;
            }
            if rec.len() != header.len() {
                return Err(IoError::Csv {
                    path: path.to_path_buf(),
                    line,
                    message: format!("expected {} fields ({}), found {}", header.len(), header.join(","), rec.len()),
                });
            }
            rows.push((line, rec.iter().map(str::to_string).collect()));
        }
        if rows.is_empty() {
            return Err(IoError::Content { path: path.to_path_buf(), message: "no data rows".into() });
        }
        Ok(Self { path: path.to_path_buf(), header, rows })
    }

    /// The file the table came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no data rows (never true for a table that was read successfully).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Whether a column exists.
    pub fn has(&self, column: &str) -> bool {
        self.header.iter().any(|h| h == column)
    }

    fn index(&self, column: &str) -> Result<usize, IoError> {
        self.header.iter().position(|h| h == column).ok_or_else(|| IoError::MissingColumn {
            path: self.path.clone(),
            column: column.to_string(),
            header: self.header.join(","),
        })
    }

    /// Line number of row `r` (1-based, as an editor shows it).
    pub fn line(&self, r: usize) -> u64 {
        self.rows[r].0
    }

    /// The error for row `r`, field `column`.
    pub fn field_error(&self, r: usize, column: &str, message: impl Into<String>) -> IoError {
        IoError::Field {
            path: self.path.clone(),
            line: self.rows[r].0,
            field: column.to_string(),
            message: crate::toml_util::cut_quoted(&message.into()),
        }
    }

    /// A text column.
    pub fn strings(&self, column: &str) -> Result<Vec<String>, IoError> {
        let k = self.index(column)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(r, (_, f))| {
                let v = &f[k];
                if v.is_empty() { Err(self.field_error(r, column, "empty value")) } else { Ok(v.clone()) }
            })
            .collect()
    }

    /// A numeric column: every value must parse and be finite (NaN and inf are rejected).
    pub fn numbers(&self, column: &str) -> Result<Vec<f64>, IoError> {
        let k = self.index(column)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(r, (_, f))| {
                let v = &f[k];
                let x: f64 = v.parse().map_err(|_| self.field_error(r, column, format!("'{v}' is not a number")))?;
                if x.is_finite() {
                    Ok(x)
                } else {
                    Err(self.field_error(r, column, format!("'{v}' is not a finite number")))
                }
            })
            .collect()
    }

    /// A numeric column whose values must lie in `[min, max]`; `what` describes the range.
    pub fn numbers_in(&self, column: &str, min: f64, max: f64, what: &str) -> Result<Vec<f64>, IoError> {
        let v = self.numbers(column)?;
        for (r, &x) in v.iter().enumerate() {
            if !(min..=max).contains(&x) {
                return Err(self.field_error(r, column, format!("{x} is out of range: {what}")));
            }
        }
        Ok(v)
    }

    /// A numeric column whose values must be strictly positive.
    pub fn positive(&self, column: &str) -> Result<Vec<f64>, IoError> {
        let v = self.numbers(column)?;
        for (r, &x) in v.iter().enumerate() {
            if x <= 0.0 {
                return Err(self.field_error(r, column, format!("{x} must be positive")));
            }
        }
        Ok(v)
    }

    /// Fails with a clear message if the table has fewer than `n` rows.
    pub fn require_rows(&self, n: usize, purpose: &str) -> Result<(), IoError> {
        if self.rows.len() < n {
            return Err(IoError::Content {
                path: self.path.clone(),
                message: format!("{purpose} needs at least {n} data rows, the file has {}", self.rows.len()),
            });
        }
        Ok(())
    }
}

const SKIP: &str = "\u{1}";

fn is_skipped(line: &str) -> bool {
    let t = line.trim();
    t.is_empty() || t.starts_with('#')
}

fn csv_error(path: &Path, e: &csv::Error) -> IoError {
    let line = e.position().map_or(0, |p| p.line());
    IoError::Csv { path: path.to_path_buf(), line, message: e.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_numbers_and_errors() {
        let p = Path::new("lab.csv");
        let t = Table::parse(p, "# comment\nx,y\n1,2\n\n# another\n3,NaN\n").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.numbers("x").unwrap(), vec![1.0, 3.0]);
        let e = t.numbers("y").unwrap_err().to_string();
        assert_eq!(e, "lab.csv, line 6, field 'y': 'NaN' is not a finite number");
        let e = t.numbers("z").unwrap_err().to_string();
        assert!(e.contains("missing column 'z'"), "{e}");
        let e = Table::parse(p, "x,y\n1,2\n3\n").unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
        assert!(Table::parse(p, "x,y\n").is_err());
    }
}
