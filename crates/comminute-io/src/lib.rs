//! # comminute-io
//!
//! The file layer of comminute, kept apart from the numerical crates: CSV laboratory data read
//! with errors that name the file, line and field; user materials from TOML (unknown keys are
//! errors); and output files written atomically (temporary file, then rename), so an
//! interrupted run never leaves a half-written file that looks complete.
//!
//! ```
//! use comminute_io::labdata::read_drop_weight;
//! let dir = std::env::temp_dir().join(format!("comminute-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("dw.csv");
//! std::fs::write(&path, "ecs_kwh_t,t10_pct\n0.25,8.1\n1.0,25.3\n2.5,44.0\n").unwrap();
//! let data = read_drop_weight(&path).unwrap();
//! assert_eq!(data.ecs_kwh_t, vec![0.25, 1.0, 2.5]);
//! assert!(data.size_mm.is_none());
//!
//! std::fs::write(&path, "ecs_kwh_t,t10_pct\n0.25,8.1\n1.0,abc\n").unwrap();
//! let err = read_drop_weight(&path).unwrap_err().to_string();
//! assert!(err.contains("line 3") && err.contains("t10_pct"), "{err}");
//! ```

#![warn(missing_docs)]

pub mod atomic;
pub mod dem_config;
pub mod dwt_config;
pub mod error;
pub mod labdata;
pub mod material_toml;
pub mod materials;
pub mod ore_config;
pub mod outdir;
pub mod pbm_config;
pub mod simulate_config;
pub mod staging;
pub mod table;
pub mod toml_util;
pub mod vtk;

pub use error::IoError;
