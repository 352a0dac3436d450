//! The DEM record of a mill: what a DEM run gives the mechanistic model (the collision
//! energies above the cut-off, their frequencies and the shell power), cached by sweeps.

use comminute_dem::events::{CollisionEvent, CollisionKind, merge_chatter};
use comminute_dem::mill::{MillSpec, run_mill};
use comminute_dem::progress::Progress;
use comminute_io::simulate_config::MillToml;
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// What the DEM run gives the mechanistic model (cached by sweeps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemRecord {
    /// The mill configuration that produced it.
    pub mill: MillToml,
    /// Balls.
    pub n_balls: usize,
    /// Mill speed (rpm).
    pub rpm: f64,
    /// Shell-torque power (W).
    pub power_w: f64,
    /// Dissipation-rate power (W).
    pub power_dissipation_w: f64,
    /// Length of the measuring window (s).
    pub measured_s: f64,
    /// Spectrum cut-off (J).
    pub cutoff_j: f64,
    /// Ball-ball collisions per second above the cut-off.
    pub frequency_ball_ball_per_s: f64,
    /// Ball-wall collisions per second above the cut-off.
    pub frequency_ball_wall_per_s: f64,
    /// Ball-ball collision energies (J) above the cut-off.
    pub energies_ball_ball_j: Vec<f64>,
    /// Ball-wall collision energies (J) above the cut-off.
    pub energies_ball_wall_j: Vec<f64>,
    /// Toe and shoulder angles (deg), if found.
    pub toe_shoulder_deg: Option<(f64, f64)>,
    /// Wall-clock time of the DEM (s).
    pub wall_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// The spectrum's statistics with the chatter of each pair merged over 1, 5 and 20 ms (the
    /// readings of one collision compared with `[CT13]` Fig. 3); empty in records of older versions.
    #[serde(default)]
    pub chatter: Vec<ChatterReading>,
}

/// The events of a DEM run above the cut-off with the chatter of each pair merged over a window
/// ([`comminute_dem::events::merge_chatter`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChatterReading {
    /// Merge window (ms).
    pub merge_ms: f64,
    /// Events per second above the cut-off.
    pub frequency_per_s: f64,
    /// Their median energy (J).
    pub median_energy_j: f64,
    /// Their mean energy (J).
    pub mean_energy_j: f64,
}

/// The ball-ball and ball-wall energies (J) above `cutoff_j` of the events that end in
/// `[t0, t1)`, with the chatter of each pair merged over `merge_ms`.
fn merged_energies(events: &[CollisionEvent], merge_ms: f64, cutoff_j: f64, (t0, t1): (f64, f64)) -> [Vec<f64>; 2] {
    let merged = merge_chatter(events, merge_ms * 1e-3);
    let of = |kind| {
        merged
            .iter()
            .filter(|e| e.kind == kind && e.e_normal_j >= cutoff_j && e.t_end_s >= t0 && e.t_end_s < t1)
            .map(|e| e.e_normal_j)
            .collect()
    };
    [of(CollisionKind::BallBall), of(CollisionKind::BallWall)]
}

/// Runs the DEM of mill `m` on `threads` threads (the results do not depend on it), telling
/// `progress` the fraction done (it may stop the run: [`comminute_dem::progress`]); a mill of
/// more than [`comminute_dem::limits::MAX_PARTICLES`] balls only with `allow_large`.
pub fn dem_record(m: &MillToml, threads: usize, allow_large: bool, progress: &mut dyn Progress) -> Result<DemRecord> {
    let spec = MillSpec { threads: threads.max(1), allow_large, ..m.spec() };
    let r = run_mill(&spec, progress)?;
    let s = &r.spectrum;
    let window = (r.simulated_s - r.measured_s, r.simulated_s);
    let chatter = [1.0, 5.0, 20.0]
        .iter()
        .map(|&ms| {
            let mut e = merged_energies(&r.events, ms, s.cutoff_j, window).concat();
            e.sort_by(f64::total_cmp);
            let n = e.len();
            ChatterReading {
                merge_ms: ms,
                frequency_per_s: n as f64 / r.measured_s,
                median_energy_j: if n > 0 { e[n / 2] } else { 0.0 },
                mean_energy_j: if n > 0 { e.iter().sum::<f64>() / n as f64 } else { 0.0 },
            }
        })
        .collect();
    // The spectrum the model takes: every contact its own event, or the pairs' chatter merged.
    let (energies_bb, energies_bw, frequency_bb, frequency_bw) = if m.merge_chatter_ms > 0.0 {
        let [bb, bw] = merged_energies(&r.events, m.merge_chatter_ms, s.cutoff_j, window);
        let (fbb, fbw) = (bb.len() as f64 / r.measured_s, bw.len() as f64 / r.measured_s);
        (bb, bw, fbb, fbw)
    } else {
        (
            s.energies_ball_ball_j.clone(),
            s.energies_ball_wall_j.clone(),
            s.ball_ball.frequency_per_s,
            s.ball_wall.frequency_per_s,
        )
    };
    Ok(DemRecord {
        chatter,
        frequency_ball_ball_per_s: frequency_bb,
        frequency_ball_wall_per_s: frequency_bw,
        energies_ball_ball_j: energies_bb,
        energies_ball_wall_j: energies_bw,
        mill: m.clone(),
        n_balls: r.n_balls,
        rpm: r.rpm,
        power_w: r.power_torque_w,
        power_dissipation_w: r.power_dissipation_w,
        measured_s: r.measured_s,
        cutoff_j: s.cutoff_j,
        toe_shoulder_deg: r.toe_shoulder_deg,
        wall_s: r.wall_s,
        particle_steps_per_s: r.particle_steps_per_s,
    })
}

/// The median of a DEM run's collision energies above its cut-off, both types (J).
pub fn dem_median_energy_j(d: &DemRecord) -> Option<f64> {
    let mut all: Vec<f64> =
        d.energies_ball_ball_j.iter().chain(&d.energies_ball_wall_j).copied().filter(|e| *e >= d.cutoff_j).collect();
    all.sort_by(f64::total_cmp);
    (!all.is_empty()).then(|| all[all.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dem_median_is_the_median_of_the_events_above_the_cut_off_of_both_types() {
        let rec = DemRecord {
            mill: MillToml::default(),
            n_balls: 1,
            rpm: 1.0,
            power_w: 1.0,
            power_dissipation_w: 1.0,
            measured_s: 1.0,
            cutoff_j: 1e-4,
            frequency_ball_ball_per_s: 3.0,
            frequency_ball_wall_per_s: 2.0,
            energies_ball_ball_j: vec![5e-3, 1e-5, 2e-3, 4e-3],
            energies_ball_wall_j: vec![1e-3, 3e-3],
            toe_shoulder_deg: None,
            wall_s: 0.0,
            particle_steps_per_s: 0.0,
            chatter: Vec::new(),
        };
        // Above 1e-4 J: 1, 2, 3, 4, 5 mJ -> 3 mJ.
        assert_eq!(dem_median_energy_j(&rec), Some(3e-3));
        let empty = DemRecord { energies_ball_ball_j: vec![1e-5], energies_ball_wall_j: Vec::new(), ..rec };
        assert_eq!(dem_median_energy_j(&empty), None);
    }
}
