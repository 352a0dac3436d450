//! The collision environment of the mechanistic model (M-41): the collision energy spectra of
//! the media per collision type, from a DEM record or from the tables of another DEM code.

use std::path::Path;

use comminute_io::simulate_config::{EnvironmentSource, SimulateConfig};
use comminute_io::table::Table;
use comminute_mechanistic::{CollisionEnvironment, CollisionType, ContactGeometry};

use crate::error::{Context, Result, SimError};
use crate::record::{DemRecord, dem_median_energy_j};

/// Contact geometries of the mill's media for capture (M-42), ball-ball and ball-wall, with the
/// given elastic properties.
pub fn geometries(ball_mm: f64, young_pa: f64, poisson: f64) -> Result<(ContactGeometry, ContactGeometry)> {
    let r = 0.5e-3 * ball_mm;
    Ok((
        ContactGeometry::from_bodies(r, r, young_pa, poisson, young_pa, poisson)?,
        ContactGeometry::from_bodies(r, f64::INFINITY, young_pa, poisson, young_pa, poisson)?,
    ))
}

/// The collision environment from a DEM record.
pub fn environment_from_dem(rec: &DemRecord, cfg: &SimulateConfig) -> Result<CollisionEnvironment> {
    let (gbb, gbw) = geometries(rec.mill.ball_mm, cfg.young_pa, cfg.poisson)?;
    let bb = CollisionType::from_samples(
        "ball-ball",
        &rec.energies_ball_ball_j,
        rec.cutoff_j,
        rec.frequency_ball_ball_per_s,
        cfg.bins_per_decade,
        gbb,
    )?;
    let bw = CollisionType::from_samples(
        "ball-wall",
        &rec.energies_ball_wall_j,
        rec.cutoff_j,
        rec.frequency_ball_wall_per_s,
        cfg.bins_per_decade,
        gbw,
    )?;
    Ok(CollisionEnvironment::new(vec![bb, bw])?)
}

/// A cumulative collision energy spectrum from a table (`energy_j`, `cumulative_fraction`).
fn read_cdf(path: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let t = Table::read(path)?;
    t.require_rows(1, "a collision energy spectrum")?;
    Ok((t.positive("energy_j")?, t.numbers_in("cumulative_fraction", 0.0, 1.0, "a cumulative fraction")?))
}

/// Median collision energy (J) over all collision types: from the DEM's events themselves when
/// the spectrum comes from a DEM run (the exact median of the events above the cut-off), else
/// from the binned spectra of the tables (the bin energy where the cumulative frequency reaches
/// one half). The one definition `simulate` and `sweep` report.
pub fn median_collision_energy_j(dem: Option<&DemRecord>, env: &CollisionEnvironment) -> Option<f64> {
    match dem {
        Some(d) => dem_median_energy_j(d),
        None => env.median_energy_j(),
    }
}

/// The environment and (when known) the shell power (W) of a configuration: from its DEM
/// record (`dem`, when the configuration's spectra come from DEM) or from its tables.
pub fn environment(cfg: &SimulateConfig, dem: Option<&DemRecord>) -> Result<(CollisionEnvironment, Option<f64>)> {
    match (&cfg.environment, dem) {
        (EnvironmentSource::Dem, Some(rec)) => Ok((environment_from_dem(rec, cfg)?, Some(rec.power_w))),
        (EnvironmentSource::Dem, None) => Err(SimError::Input(format!(
            "{}: the collision spectra come from DEM ([mill]) but no DEM record was given",
            cfg.path.display()
        ))),
        (EnvironmentSource::Tables { ball_ball, ball_wall, power_w, bins_per_decade }, _) => {
            let (gbb, gbw) = geometries(cfg.mill.ball_mm, cfg.young_pa, cfg.poisson)?;
            let mut types = Vec::new();
            for (name, src, g) in [("ball-ball", ball_ball, gbb), ("ball-wall", ball_wall, gbw)] {
                if let Some((p, f)) = src {
                    let (e, c) = read_cdf(p)?;
                    types.push(
                        CollisionType::from_cdf_refined(name, &e, &c, *f, *bins_per_decade, g)
                            .with_context(|| format!("{}", p.display()))?,
                    );
                }
            }
            Ok((CollisionEnvironment::new(types)?, *power_w))
        }
    }
}
