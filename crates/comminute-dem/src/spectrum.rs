//! The collision energy spectrum (MODELS.md M-39), the charge's toe and shoulder, and the mill
//! power bookkeeping. Pure computation: no I/O.
//!
//! # Spectrum
//! [`Spectrum::from_events`] takes the [`CollisionEvent`]s logged by the simulation and keeps
//! those that **end** in the measuring window `[window_start_s, window_end_s)`; an event that
//! began before the window keeps its whole energy. Of those, events with energy below the cutoff
//! (1e-4 J = 0.1 mJ by default; an event *at* the cutoff counts) are dropped as artefacts. The
//! energy is, by default, [`EnergyMeasure::NormalDissipated`]: the energy dissipated by the normal
//! damping force over the contact (`e_normal_j`), the energy of M-39 and of the mechanistic mill
//! model. For each type (overall, ball-ball, ball-wall) it reports the number of events, the
//! collision frequency (events counted / window length), the median, 10th and 90th percentiles
//! (linear interpolation between closest ranks, as `analyze.py` of the LIGGGHTS reference and
//! NumPy's default), mean and total energy, and the sorted energies, from which
//! [`Spectrum::cumulative_fraction`] gives the cumulative distribution.
//!
//! # The LIGGGHTS reference
//! The tables of the LIGGGHTS benchmark that [`Spectrum::compare`] compares with are validation
//! data, in [`crate::reference`] (re-exported here): [`liggghts_reference`], [`ReferenceMill`].
//!
//! # Angles, toe and shoulder
//! The mill axis is +y through the origin, gravity is -z, and the shell turns at `omega` about
//! +y. [`angle_from_bottom`] measures a position's angle about the axis from the bottom of the
//! shell (the -z direction), positive **in the direction of rotation**, in `(-pi, pi]`. For
//! `omega > 0` (counter-clockwise as seen from +y looking towards -y, the view in which -x is on
//! the right), the bottom of the shell moves towards -x, so positive angles run up the -x side:
//! +90 degrees is the -x side at mid-height, 180 degrees the top, -90 degrees the +x side. For
//! `omega < 0` the sense is mirrored (positive angles run up the +x side), so the same numbers
//! describe the same physical picture whatever the sense of rotation.
//!
//! [`AngularHistogram::toe_shoulder`] finds, from the peak of the contact density, the **toe**
//! going backwards (against the rotation): the lowest point where the charge meets the shell, on
//! the descending side, where the cascading and cataracting balls come back onto the shell; and
//! the **shoulder** going forwards (with the rotation): the highest point of contact on the rising
//! side, where the charge leaves the shell. In this convention the toe normally has a negative
//! angle (e.g. -40 degrees) and the shoulder a positive one (e.g. +130 degrees).
//!
//! # Mill power
//! [`PowerAccumulator`] checks the mill power two ways (M-39): the time average of
//! `-T_y omega`, `T_y` being the torque that the charge exerts on the shell, lifters and end plates
//! about the axis (positive power = power drawn by the mill, the convention of the LIGGGHTS
//! reference), against the dissipation rate, split into normal damping, tangential damping and
//! sliding friction, and rolling friction. At steady state the two agree up to the drift of the
//! charge's mechanical energy and the edge effects of the window.

use std::fmt;

use comminute_core::CoreError;
use comminute_core::error::{finite, positive};
use serde::{Deserialize, Serialize};

use crate::error::{DemError, Result};
use crate::events::{CollisionEvent, CollisionKind};
pub use crate::reference::{LiggghtsReference, REFERENCE_ENERGIES_J, ReferenceMill, ReferenceType, liggghts_reference};

/// The default energy cutoff of the spectrum: 1e-4 J (0.1 mJ), M-39.
pub const DEFAULT_CUTOFF_J: f64 = 1e-4;

/// The header of [`Spectrum::csv`].
pub const CSV_HEADER: &str = "energy_j,cumulative_fraction,cumulative_fraction_ball_ball,cumulative_fraction_ball_wall";

/// Which energy of a collision event the spectrum is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum EnergyMeasure {
    /// `e_normal_j`: the energy dissipated by the normal damping force (M-39; the default).
    #[default]
    NormalDissipated,
    /// `e_normal_j + e_tangential_j`: normal plus tangential damping and sliding friction.
    TotalDissipated,
}

impl EnergyMeasure {
    /// The energy of `event` in this measure (J).
    pub fn of(self, event: &CollisionEvent) -> f64 {
        match self {
            EnergyMeasure::NormalDissipated => event.e_normal_j,
            EnergyMeasure::TotalDissipated => event.e_normal_j + event.e_tangential_j,
        }
    }
}

/// What [`Spectrum::from_events`] counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpectrumOptions {
    /// Events with energy below this are dropped (J; default [`DEFAULT_CUTOFF_J`], 1e-4 J). An
    /// event exactly at the cutoff counts.
    pub cutoff_j: f64,
    /// Start of the measuring window (s, inclusive): an event counts if its `t_end_s` is in
    /// `[window_start_s, window_end_s)`.
    pub window_start_s: f64,
    /// End of the measuring window (s, exclusive).
    pub window_end_s: f64,
    /// The energy of each event (default [`EnergyMeasure::NormalDissipated`]). Ignored by
    /// [`Spectrum::from_events_with`].
    pub energy: EnergyMeasure,
}

impl SpectrumOptions {
    /// The window `[window_start_s, window_end_s)` with the default cutoff and energy measure.
    pub fn new(window_start_s: f64, window_end_s: f64) -> Self {
        Self { cutoff_j: DEFAULT_CUTOFF_J, window_start_s, window_end_s, energy: EnergyMeasure::default() }
    }

    fn validate(&self) -> Result<()> {
        finite("spectrum cutoff_j", self.cutoff_j)?;
        if self.cutoff_j < 0.0 {
            return Err(CoreError::OutOfRange {
                what: "spectrum cutoff_j".into(),
                value: self.cutoff_j,
                min: 0.0,
                max: f64::INFINITY,
            }
            .into());
        }
        finite("spectrum window_start_s", self.window_start_s)?;
        finite("spectrum window_end_s", self.window_end_s)?;
        positive("spectrum window length (window_end_s - window_start_s)", self.window_end_s - self.window_start_s)?;
        Ok(())
    }
}

/// Statistics of the counted events of one type (or of all).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeStats {
    /// Events that ended in the window with energy at or above the cutoff.
    pub events: usize,
    /// Events that ended in the window but fell below the cutoff (not counted anywhere else).
    pub below_cutoff: usize,
    /// Collision frequency: `events` / window length (1/s).
    pub frequency_per_s: f64,
    /// Median energy of the counted events (J); `None` without events.
    pub median_energy_j: Option<f64>,
    /// 10th percentile (J).
    pub p10_j: Option<f64>,
    /// 90th percentile (J).
    pub p90_j: Option<f64>,
    /// Largest energy (J).
    pub max_energy_j: Option<f64>,
    /// Mean energy of the counted events (J); 0 without events.
    pub mean_energy_j: f64,
    /// Sum of the energies of the counted events (J).
    pub total_energy_j: f64,
}

impl TypeStats {
    fn from_sorted(e: &[f64], below_cutoff: usize, window_s: f64) -> Self {
        let total: f64 = e.iter().sum();
        Self {
            events: e.len(),
            below_cutoff,
            frequency_per_s: e.len() as f64 / window_s,
            median_energy_j: percentile_sorted(e, 0.5),
            p10_j: percentile_sorted(e, 0.1),
            p90_j: percentile_sorted(e, 0.9),
            max_energy_j: e.last().copied(),
            mean_energy_j: if e.is_empty() { 0.0 } else { total / e.len() as f64 },
            total_energy_j: total,
        }
    }
}

/// The `p`-quantile (0 <= p <= 1) of ascending `v` by linear interpolation between closest
/// ranks (position `(n - 1) p`); the median of an even count is the mean of the middle two.
/// `None` for an empty slice.
pub fn percentile_sorted(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = (v.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let i = k.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    Some(v[i] + (v[j] - v[i]) * (k - i as f64))
}

/// `per_decade` log-spaced points `10^(k / per_decade)` (k integer) from the largest such point
/// at or below `start` to the first at or above `end`: a grid aligned on round values (1e-4,
/// 1.26e-4, ...). Empty unless `0 < start <= end` (both finite) and `per_decade >= 1`.
pub fn log_grid(start: f64, end: f64, per_decade: usize) -> Vec<f64> {
    if !(start > 0.0 && start.is_finite() && end.is_finite() && end >= start && per_decade >= 1) {
        return Vec::new();
    }
    let n = per_decade as f64;
    // Round the exponents so that start = 1e-4 gives k = -40 exactly, not -39.999...
    let snap = |x: f64| {
        let k = x.log10() * n;
        if (k - k.round()).abs() < 1e-9 { k.round() } else { k }
    };
    let k0 = snap(start).floor() as i64;
    let k1 = snap(end).ceil() as i64;
    (k0..=k1).map(|k| 10f64.powf(k as f64 / n)).collect()
}

/// A collision energy spectrum: the counted events of a window, overall and per type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spectrum {
    /// All counted events.
    pub overall: TypeStats,
    /// Ball-ball events.
    pub ball_ball: TypeStats,
    /// Ball-wall events (shell, lifters, end plates).
    pub ball_wall: TypeStats,
    /// The cutoff used (J).
    pub cutoff_j: f64,
    /// Start of the window (s).
    pub window_start_s: f64,
    /// End of the window (s).
    pub window_end_s: f64,
    /// Length of the window (s).
    pub window_s: f64,
    /// The energy measure; `None` when the caller supplied the energy ([`Spectrum::from_events_with`]).
    pub measure: Option<EnergyMeasure>,
    /// Energies of all counted events, ascending (J).
    pub energies_j: Vec<f64>,
    /// Energies of the counted ball-ball events, ascending (J).
    pub energies_ball_ball_j: Vec<f64>,
    /// Energies of the counted ball-wall events, ascending (J).
    pub energies_ball_wall_j: Vec<f64>,
}

impl Spectrum {
    /// The spectrum of `events` in the window of `options`, each event's energy taken by
    /// `options.energy`.
    ///
    /// # Errors
    /// An invalid cutoff or window (non-finite, negative cutoff, `window_end_s <= window_start_s`),
    /// an event with a non-finite `t_end_s`, or a non-finite energy of an event in the window.
    pub fn from_events(events: &[CollisionEvent], options: &SpectrumOptions) -> Result<Self> {
        let measure = options.energy;
        let mut s = Self::from_events_with(events, options, |e| measure.of(e))?;
        s.measure = Some(measure);
        Ok(s)
    }

    /// As [`Spectrum::from_events`], with the energy of each event (J) given by `energy` (for
    /// instance an impact energy `1/2 m* v_n^2` from `impact_speed_m_s` and the masses the caller
    /// knows); `options.energy` is ignored and [`Spectrum::measure`] is `None`.
    ///
    /// # Errors
    /// As [`Spectrum::from_events`].
    pub fn from_events_with(
        events: &[CollisionEvent],
        options: &SpectrumOptions,
        energy: impl Fn(&CollisionEvent) -> f64,
    ) -> Result<Self> {
        options.validate()?;
        let (t0, t1) = (options.window_start_s, options.window_end_s);
        let mut bb = Vec::new();
        let mut bw = Vec::new();
        let (mut bb_below, mut bw_below) = (0usize, 0usize);
        for (k, ev) in events.iter().enumerate() {
            if !ev.t_end_s.is_finite() {
                finite(&format!("t_end_s of collision event {k}"), ev.t_end_s)?;
            }
            if !(t0..t1).contains(&ev.t_end_s) {
                continue;
            }
            let e = energy(ev);
            if !e.is_finite() {
                finite(&format!("energy of collision event {k}"), e)?;
            }
            let above = e >= options.cutoff_j;
            match (ev.kind, above) {
                (CollisionKind::BallBall, true) => bb.push(e),
                (CollisionKind::BallWall, true) => bw.push(e),
                (CollisionKind::BallBall, false) => bb_below += 1,
                (CollisionKind::BallWall, false) => bw_below += 1,
            }
        }
        bb.sort_by(f64::total_cmp);
        bw.sort_by(f64::total_cmp);
        let mut all = Vec::with_capacity(bb.len() + bw.len());
        all.extend_from_slice(&bb);
        all.extend_from_slice(&bw);
        all.sort_by(f64::total_cmp);
        let w = t1 - t0;
        Ok(Self {
            overall: TypeStats::from_sorted(&all, bb_below + bw_below, w),
            ball_ball: TypeStats::from_sorted(&bb, bb_below, w),
            ball_wall: TypeStats::from_sorted(&bw, bw_below, w),
            cutoff_j: options.cutoff_j,
            window_start_s: t0,
            window_end_s: t1,
            window_s: w,
            measure: None,
            energies_j: all,
            energies_ball_ball_j: bb,
            energies_ball_wall_j: bw,
        })
    }

    /// The statistics of one type (`None`: all events).
    pub fn stats(&self, kind: Option<CollisionKind>) -> &TypeStats {
        match kind {
            None => &self.overall,
            Some(CollisionKind::BallBall) => &self.ball_ball,
            Some(CollisionKind::BallWall) => &self.ball_wall,
        }
    }

    /// The sorted energies of one type (`None`: all events).
    pub fn energies(&self, kind: Option<CollisionKind>) -> &[f64] {
        match kind {
            None => &self.energies_j,
            Some(CollisionKind::BallBall) => &self.energies_ball_ball_j,
            Some(CollisionKind::BallWall) => &self.energies_ball_wall_j,
        }
    }

    /// The fraction of the counted events of `kind` (`None`: all) with energy `<= e_j`:
    /// non-decreasing in `e_j`, 0 below the smallest, 1 from the largest on. NaN when there are
    /// no counted events of that kind.
    pub fn cumulative_fraction(&self, kind: Option<CollisionKind>, e_j: f64) -> f64 {
        let v = self.energies(kind);
        if v.is_empty() {
            return f64::NAN;
        }
        v.partition_point(|&x| x <= e_j) as f64 / v.len() as f64
    }

    /// One row per energy: `[energy, overall, ball-ball, ball-wall]` cumulative fractions.
    pub fn table(&self, energies_j: &[f64]) -> Vec<[f64; 4]> {
        energies_j
            .iter()
            .map(|&e| {
                [
                    e,
                    self.cumulative_fraction(None, e),
                    self.cumulative_fraction(Some(CollisionKind::BallBall), e),
                    self.cumulative_fraction(Some(CollisionKind::BallWall), e),
                ]
            })
            .collect()
    }

    /// Ten log-spaced points per decade, on round values, from the cutoff (or the smallest
    /// counted energy, if the cutoff is 0) to the first point at or above the largest counted
    /// energy, so that the last row's fractions are 1. Just the cutoff without events.
    pub fn default_grid(&self) -> Vec<f64> {
        let max = self.overall.max_energy_j;
        let start = if self.cutoff_j > 0.0 {
            self.cutoff_j
        } else {
            match self.energies_j.iter().copied().find(|&e| e > 0.0) {
                Some(e) => e,
                None => return max.map_or_else(|| vec![self.cutoff_j], |m| vec![m]),
            }
        };
        match max {
            Some(m) if m > start => {
                let mut g = log_grid(start, m, 10);
                // The grid starts at or below the cutoff: start exactly at it.
                g.retain(|&e| e > start * (1.0 + 1e-9));
                g.insert(0, start);
                g
            }
            _ => vec![start],
        }
    }

    /// The cumulative fractions on `grid` as CSV ([`CSV_HEADER`], then one row per energy;
    /// NaN where a type has no events). The DEM command writes it as `spectrum.csv`.
    pub fn csv(&self, grid: &[f64]) -> String {
        let mut s = String::with_capacity(CSV_HEADER.len() + 1 + grid.len() * 64);
        s.push_str(CSV_HEADER);
        s.push('\n');
        for r in self.table(grid) {
            s.push_str(&format!("{:e},{},{},{}\n", r[0], r[1], r[2], r[3]));
        }
        s
    }

    /// Our cumulative fractions at the reference's energies minus the reference's, per type and
    /// overall, the largest absolute differences (a Kolmogorov-Smirnov-like statistic, taken at
    /// the reference energies only, hence a lower bound of the true one), and the frequencies,
    /// medians and percentiles side by side. See the module documentation: the LIGGGHTS
    /// reference is of impact energy, not dissipation.
    pub fn compare(&self, reference: &ReferenceMill) -> ComparisonRows {
        let ref_overall = reference.overall_cumulative();
        let mut rows = Vec::with_capacity(reference.energies_j.len());
        for (k, &e) in reference.energies_j.iter().enumerate() {
            let ours_bb = self.cumulative_fraction(Some(CollisionKind::BallBall), e);
            let ours_bw = self.cumulative_fraction(Some(CollisionKind::BallWall), e);
            let ours_all = self.cumulative_fraction(None, e);
            let (rbb, rbw) = (reference.ball_ball.cumulative[k], reference.ball_wall.cumulative[k]);
            rows.push(ComparisonRow {
                energy_j: e,
                ours_ball_ball: ours_bb,
                reference_ball_ball: rbb,
                diff_ball_ball: ours_bb - rbb,
                ours_ball_wall: ours_bw,
                reference_ball_wall: rbw,
                diff_ball_wall: ours_bw - rbw,
                ours_overall: ours_all,
                reference_overall: ref_overall[k],
                diff_overall: ours_all - ref_overall[k],
            });
        }
        // NaN (no events of the type) propagates, unlike f64::max.
        let max_abs = |f: fn(&ComparisonRow) -> f64| {
            rows.iter()
                .map(|r| f(r).abs())
                .fold(0.0, |m: f64, d| if m.is_nan() || d.is_nan() { f64::NAN } else { m.max(d) })
        };
        let ks_ball_ball = max_abs(|r| r.diff_ball_ball);
        let ks_ball_wall = max_abs(|r| r.diff_ball_wall);
        let ks_overall = max_abs(|r| r.diff_overall);
        let type_cmp = |ours: &TypeStats, r: &ReferenceType| TypeComparison {
            frequency_per_s: [ours.frequency_per_s, r.frequency_per_s],
            median_j: [ours.median_energy_j, Some(r.median_j)],
            p10_j: [ours.p10_j, Some(r.p10_j)],
            p90_j: [ours.p90_j, Some(r.p90_j)],
        };
        ComparisonRows {
            reference: reference.name.clone(),
            cutoff_ours_j: self.cutoff_j,
            cutoff_reference_j: reference.cutoff_j,
            measure: self.measure,
            rows,
            ks_ball_ball,
            ks_ball_wall,
            ks_overall,
            ball_ball: type_cmp(&self.ball_ball, &reference.ball_ball),
            ball_wall: type_cmp(&self.ball_wall, &reference.ball_wall),
        }
    }
}

/// One energy of a [`ComparisonRows`]: cumulative fractions, ours minus the reference's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ComparisonRow {
    /// The energy (J).
    pub energy_j: f64,
    /// Our ball-ball fraction (NaN without ball-ball events).
    pub ours_ball_ball: f64,
    /// The reference's ball-ball fraction.
    pub reference_ball_ball: f64,
    /// `ours_ball_ball - reference_ball_ball`.
    pub diff_ball_ball: f64,
    /// Our ball-wall fraction.
    pub ours_ball_wall: f64,
    /// The reference's ball-wall fraction.
    pub reference_ball_wall: f64,
    /// `ours_ball_wall - reference_ball_wall`.
    pub diff_ball_wall: f64,
    /// Our overall fraction.
    pub ours_overall: f64,
    /// The reference's overall fraction (frequency-weighted mixture of the types).
    pub reference_overall: f64,
    /// `ours_overall - reference_overall`.
    pub diff_overall: f64,
}

/// Scalar statistics of one type side by side: `[ours, reference]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TypeComparison {
    /// Collision frequency (1/s).
    pub frequency_per_s: [f64; 2],
    /// Median energy (J).
    pub median_j: [Option<f64>; 2],
    /// 10th percentile (J).
    pub p10_j: [Option<f64>; 2],
    /// 90th percentile (J).
    pub p90_j: [Option<f64>; 2],
}

/// A spectrum compared with a reference ([`Spectrum::compare`]); `Display` prints it as a
/// plain-text table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComparisonRows {
    /// The reference's name.
    pub reference: String,
    /// Our cutoff (J).
    pub cutoff_ours_j: f64,
    /// The reference's cutoff (J); the fractions are of different event sets if they differ.
    pub cutoff_reference_j: f64,
    /// Our energy measure (`None`: supplied by the caller).
    pub measure: Option<EnergyMeasure>,
    /// One row per reference energy.
    pub rows: Vec<ComparisonRow>,
    /// Largest `|diff_ball_ball|` over the rows (NaN without ball-ball events).
    pub ks_ball_ball: f64,
    /// Largest `|diff_ball_wall|`.
    pub ks_ball_wall: f64,
    /// Largest `|diff_overall|`.
    pub ks_overall: f64,
    /// Ball-ball frequency, median and percentiles.
    pub ball_ball: TypeComparison,
    /// Ball-wall frequency, median and percentiles.
    pub ball_wall: TypeComparison,
}

impl fmt::Display for ComparisonRows {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let measure = match self.measure {
            Some(EnergyMeasure::NormalDissipated) => "normal dissipated energy",
            Some(EnergyMeasure::TotalDissipated) => "total dissipated energy",
            None => "caller-supplied energy",
        };
        writeln!(f, "collision energy spectrum: ours ({measure}) vs {}", self.reference)?;
        writeln!(
            f,
            "note: the reference is of impact energy E_imp at first touch (its dissipation only estimated as (1 - e^2) E_imp)"
        )?;
        if self.cutoff_ours_j != self.cutoff_reference_j {
            writeln!(
                f,
                "note: cutoffs differ: ours {:.3e} J, reference {:.3e} J",
                self.cutoff_ours_j, self.cutoff_reference_j
            )?;
        }
        let opt = |x: Option<f64>| x.map_or_else(|| "-".to_string(), |v| format!("{:.3e}", v));
        writeln!(f, "{:<10} {:>22} {:>22} {:>22} {:>22}", "type", "collisions/s", "median J", "p10 J", "p90 J")?;
        for (name, c) in [("ball-ball", &self.ball_ball), ("ball-wall", &self.ball_wall)] {
            writeln!(
                f,
                "{:<10} {:>10.0} / {:<9.0} {:>10} / {:<9} {:>10} / {:<9} {:>10} / {:<9}",
                name,
                c.frequency_per_s[0],
                c.frequency_per_s[1],
                opt(c.median_j[0]),
                opt(c.median_j[1]),
                opt(c.p10_j[0]),
                opt(c.p10_j[1]),
                opt(c.p90_j[0]),
                opt(c.p90_j[1]),
            )?;
        }
        writeln!(f, "cumulative fraction <= E (ours / reference / difference):")?;
        writeln!(f, "{:>9} {:>23} {:>23} {:>23}", "E J", "ball-ball", "ball-wall", "overall")?;
        for r in &self.rows {
            writeln!(
                f,
                "{:>9.2e} {:>6.3} {:>6.3} {:>+9.3} {:>6.3} {:>6.3} {:>+9.3} {:>6.3} {:>6.3} {:>+9.3}",
                r.energy_j,
                r.ours_ball_ball,
                r.reference_ball_ball,
                r.diff_ball_ball,
                r.ours_ball_wall,
                r.reference_ball_wall,
                r.diff_ball_wall,
                r.ours_overall,
                r.reference_overall,
                r.diff_overall,
            )?;
        }
        writeln!(
            f,
            "max |difference| at these energies: ball-ball {:.3}, ball-wall {:.3}, overall {:.3}",
            self.ks_ball_ball, self.ks_ball_wall, self.ks_overall
        )
    }
}

/// The angle of the position `p_lab` (m, lab frame) about the mill axis (+y), measured from
/// the bottom of the shell (the -z direction) and positive in the direction of rotation, in
/// `(-pi, pi]` (rad). `omega_sign` is the sign of the shell's angular velocity about +y (any
/// value of that sign, e.g. omega itself; zero counts as positive). For `omega > 0` positive
/// angles run up the -x side; see the module documentation.
pub fn angle_from_bottom(p_lab: [f64; 3], omega_sign: f64) -> f64 {
    let s = if omega_sign < 0.0 { -1.0 } else { 1.0 };
    // omega > 0 about +y: v = omega (z, 0, -x), so the bottom (0, 0, -r) moves towards -x.
    let a = (-s * p_lab[0]).atan2(-p_lab[2]);
    if a == -std::f64::consts::PI { std::f64::consts::PI } else { a }
}

/// A histogram over the full circle of an angle from [`angle_from_bottom`], accumulating a
/// contact density (e.g. ball-shell contacts, or their normal forces, per bin and sample) for
/// the charge's toe and shoulder. Bin `k` of `n` covers `[-180 + k w, -180 + (k + 1) w)`
/// degrees, `w = 360 / n`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AngularHistogram {
    bins: Vec<f64>,
}

impl AngularHistogram {
    /// An empty histogram of `n_bins` bins (at least 3; e.g. 72 for 5 degrees).
    ///
    /// # Errors
    /// Fewer than 3 bins.
    pub fn new(n_bins: usize) -> Result<Self> {
        if n_bins < 3 {
            return Err(DemError::Invalid(CoreError::InsufficientData(format!(
                "an angular histogram needs at least 3 bins, got {n_bins}"
            ))));
        }
        Ok(Self { bins: vec![0.0; n_bins] })
    }

    /// The accumulated density per bin.
    pub fn bins(&self) -> &[f64] {
        &self.bins
    }

    /// Bin width (rad).
    pub fn bin_width_rad(&self) -> f64 {
        std::f64::consts::TAU / self.bins.len() as f64
    }

    /// Centre of bin `k` (degrees, in (-180, 180)).
    pub fn bin_center_deg(&self, k: usize) -> f64 {
        -180.0 + (k as f64 + 0.5) * 360.0 / self.bins.len() as f64
    }

    /// The bin of an angle (rad, any value: it is wrapped onto the circle).
    pub fn bin_of(&self, angle_rad: f64) -> usize {
        let n = self.bins.len();
        let u = (angle_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) / self.bin_width_rad();
        (u.floor() as usize).min(n - 1)
    }

    /// Adds `weight` at `angle_rad` (measured as by [`angle_from_bottom`]). Non-finite angles or
    /// weights are ignored.
    pub fn add(&mut self, angle_rad: f64, weight: f64) {
        if angle_rad.is_finite() && weight.is_finite() {
            let k = self.bin_of(angle_rad);
            self.bins[k] += weight;
        }
    }

    /// Adds another histogram of the same number of bins.
    ///
    /// # Errors
    /// A different number of bins.
    pub fn merge(&mut self, other: &AngularHistogram) -> Result<()> {
        if other.bins.len() != self.bins.len() {
            return Err(DemError::Invalid(CoreError::LengthMismatch {
                what: "angular histogram bins".into(),
                expected: self.bins.len(),
                got: other.bins.len(),
            }));
        }
        self.bins.iter_mut().zip(&other.bins).for_each(|(a, b)| *a += b);
        Ok(())
    }

    /// A copy smoothed by `passes` passes of the circular [1, 2, 1] / 4 filter (totals kept), to
    /// run [`AngularHistogram::toe_shoulder`] on noisy densities.
    pub fn smoothed(&self, passes: usize) -> AngularHistogram {
        let n = self.bins.len();
        let mut b = self.bins.clone();
        for _ in 0..passes {
            b = (0..n).map(|k| 0.25 * b[(k + n - 1) % n] + 0.5 * b[k] + 0.25 * b[(k + 1) % n]).collect();
        }
        AngularHistogram { bins: b }
    }

    /// The toe and shoulder angles (degrees, in (-180, 180], the convention of
    /// [`angle_from_bottom`]): from the bin of highest density, the density is followed
    /// backwards (against the rotation) to the first bin below `threshold_fraction` (e.g. 0.10)
    /// of the peak, the **toe**, and forwards (with the rotation) to the first such bin, the
    /// **shoulder**. Each crossing is placed by linear interpolation between the centres of the
    /// last bin at or above the threshold and the first below it. The raw bins are used: smooth
    /// noisy data first ([`AngularHistogram::smoothed`]), since a single empty bin stops the walk.
    ///
    /// `None` if `threshold_fraction` is not in (0, 1), the peak is not positive and finite, or
    /// the density never falls below the threshold (a charge all round the shell).
    pub fn toe_shoulder(&self, threshold_fraction: f64) -> Option<(f64, f64)> {
        if !(threshold_fraction > 0.0 && threshold_fraction < 1.0) {
            return None;
        }
        let n = self.bins.len();
        let (peak_k, peak) = self
            .bins
            .iter()
            .copied()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |m, (k, v)| if v > m.1 { (k, v) } else { m });
        if !(peak > 0.0 && peak.is_finite()) {
            return None;
        }
        let level = threshold_fraction * peak;
        let w = 360.0 / n as f64;
        // Distance (in bins, fractional) from the peak's centre to the crossing, walking `dir`.
        let walk = |dir: isize| -> Option<f64> {
            let mut prev = peak;
            for s in 1..n {
                let k = (peak_k as isize + dir * s as isize).rem_euclid(n as isize) as usize;
                let v = self.bins[k];
                if v < level {
                    let frac = (prev - level) / (prev - v);
                    return Some((s - 1) as f64 + frac);
                }
                prev = v;
            }
            None
        };
        let back = walk(-1)?;
        let fwd = walk(1)?;
        let c = self.bin_center_deg(peak_k);
        Some((wrap_deg(c - back * w), wrap_deg(c + fwd * w)))
    }
}

/// An angle in degrees wrapped into (-180, 180].
fn wrap_deg(a: f64) -> f64 {
    let r = (a + 180.0).rem_euclid(360.0) - 180.0;
    if r <= -180.0 { r + 360.0 } else { r }
}

/// The two estimates of mill power over a window ([`PowerAccumulator::report`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerReport {
    /// Time average of `-T_y omega` over the torque samples in the window (W); `None` without samples.
    pub power_torque_w: Option<f64>,
    /// Total dissipation rate: dissipated energy in the window / window length (W).
    pub power_dissipation_w: f64,
    /// Of which normal damping (W).
    pub normal_w: f64,
    /// Of which tangential damping and sliding friction (W).
    pub tangential_w: f64,
    /// Of which rolling friction (W).
    pub rolling_w: f64,
    /// `(power_dissipation_w - power_torque_w) / power_torque_w`; `None` without torque
    /// samples or with zero torque power.
    pub relative_difference: Option<f64>,
    /// Torque samples counted.
    pub torque_samples: usize,
    /// Collision events counted.
    pub events: usize,
    /// Window length (s).
    pub window_s: f64,
}

/// Accumulates the two measures of mill power (M-39) over a window `[start, end)`: shell torque
/// samples, and dissipated energies (collision events by their `t_end_s`, as the spectrum counts
/// them, and/or per-step increments, e.g. of rolling friction, by their time).
///
/// Feed each dissipation once: either the events' `e_normal_j` / `e_tangential_j`
/// ([`PowerAccumulator::add_event`]) or per-step increments of the same contacts
/// ([`PowerAccumulator::add_dissipation`]), not both. Events count by their end, whole, so
/// contacts that straddle the window's edges make an edge error of the order of one contact's
/// energy per edge; enduring contacts still open at the end of the window are missed.
///
/// Note that the LIGGGHTS reference's shell torque leaves out the reaction of the rolling-friction
/// torque on the shell, so its torque power does not see the rolling dissipation at the wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PowerAccumulator {
    window_start_s: f64,
    window_end_s: f64,
    torque_energy_j: f64,
    torque_time_s: f64,
    torque_samples: usize,
    normal_j: f64,
    tangential_j: f64,
    rolling_j: f64,
    events: usize,
}

impl PowerAccumulator {
    /// An empty accumulator for the window `[window_start_s, window_end_s)` (s).
    ///
    /// # Errors
    /// A non-finite bound or `window_end_s <= window_start_s`.
    pub fn new(window_start_s: f64, window_end_s: f64) -> Result<Self> {
        finite("power window_start_s", window_start_s)?;
        finite("power window_end_s", window_end_s)?;
        positive("power window length (window_end_s - window_start_s)", window_end_s - window_start_s)?;
        Ok(Self {
            window_start_s,
            window_end_s,
            torque_energy_j: 0.0,
            torque_time_s: 0.0,
            torque_samples: 0,
            normal_j: 0.0,
            tangential_j: 0.0,
            rolling_j: 0.0,
            events: 0,
        })
    }

    /// Whether time `t_s` is in the window.
    pub fn in_window(&self, t_s: f64) -> bool {
        (self.window_start_s..self.window_end_s).contains(&t_s)
    }

    /// Window length (s).
    pub fn window_s(&self) -> f64 {
        self.window_end_s - self.window_start_s
    }

    /// A sample of the torque `torque_y_n_m` (N m) that the charge exerts on the shell, lifters
    /// and end plates about +y, at time `t_s` with the shell at `omega_rad_s`, standing for an
    /// interval `dt_s` (e.g. the time step, or the sampling interval): adds the power
    /// `-torque_y omega` with weight `dt_s`. Returns whether the sample was in the window (and
    /// had a finite power and a positive finite `dt_s`).
    pub fn add_shell_torque(&mut self, t_s: f64, dt_s: f64, torque_y_n_m: f64, omega_rad_s: f64) -> bool {
        self.add_power_sample(t_s, dt_s, -torque_y_n_m * omega_rad_s)
    }

    /// A sample of the drawn power (W) directly, as [`PowerAccumulator::add_shell_torque`].
    pub fn add_power_sample(&mut self, t_s: f64, dt_s: f64, power_w: f64) -> bool {
        if !(self.in_window(t_s) && power_w.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return false;
        }
        self.torque_energy_j += power_w * dt_s;
        self.torque_time_s += dt_s;
        self.torque_samples += 1;
        true
    }

    /// A collision event: its normal and tangential dissipation count, whole, if it ended in the
    /// window (no energy cutoff: the power needs every event). Returns whether it counted.
    pub fn add_event(&mut self, event: &CollisionEvent) -> bool {
        if !self.in_window(event.t_end_s) {
            return false;
        }
        self.normal_j += event.e_normal_j;
        self.tangential_j += event.e_tangential_j;
        self.events += 1;
        true
    }

    /// Dissipated energies (J) at time `t_s`: normal damping, tangential damping and sliding,
    /// rolling friction (e.g. one step's rolling-friction work summed over the contacts).
    /// Returns whether `t_s` was in the window.
    pub fn add_dissipation(&mut self, t_s: f64, normal_j: f64, tangential_j: f64, rolling_j: f64) -> bool {
        if !self.in_window(t_s) {
            return false;
        }
        self.normal_j += normal_j;
        self.tangential_j += tangential_j;
        self.rolling_j += rolling_j;
        true
    }

    /// Time average of `-T_y omega` over the samples (W); `None` without samples.
    pub fn power_torque_w(&self) -> Option<f64> {
        (self.torque_time_s > 0.0).then(|| self.torque_energy_j / self.torque_time_s)
    }

    /// Total dissipation rate (W): the dissipated energy in the window over its length.
    pub fn power_dissipation_w(&self) -> f64 {
        (self.normal_j + self.tangential_j + self.rolling_j) / self.window_s()
    }

    /// The report: both powers, the split of dissipation, and their relative difference.
    pub fn report(&self) -> PowerReport {
        let w = self.window_s();
        let pt = self.power_torque_w();
        let pd = self.power_dissipation_w();
        PowerReport {
            power_torque_w: pt,
            power_dissipation_w: pd,
            normal_w: self.normal_j / w,
            tangential_w: self.tangential_j / w,
            rolling_w: self.rolling_j / w,
            relative_difference: pt.filter(|&p| p != 0.0).map(|p| (pd - p) / p),
            torque_samples: self.torque_samples,
            events: self.events,
            window_s: w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: CollisionKind, t_end_s: f64, e_normal_j: f64) -> CollisionEvent {
        CollisionEvent {
            kind,
            i: 0,
            j: 1,
            t_start_s: t_end_s - 1e-4,
            t_end_s,
            e_normal_j,
            e_tangential_j: 0.5 * e_normal_j,
            max_overlap_m: 1e-5,
            impact_speed_m_s: 1.0,
            e_loading_j: e_normal_j,
        }
    }

    use CollisionKind::{BallBall as BB, BallWall as BW};

    fn sample() -> Vec<CollisionEvent> {
        vec![
            ev(BB, 0.5, 5e-3),  // in
            ev(BB, 1.0, 1e-3),  // in (t_end = start)
            ev(BB, 1.2, 3e-3),  // in
            ev(BB, 1.5, 2e-3),  // in
            ev(BB, 1.7, 5e-5),  // below the cutoff
            ev(BB, 2.0, 9.0),   // t_end = end: out
            ev(BW, 1.1, 4e-3),  // in
            ev(BW, 1.9, 1e-4),  // in: exactly at the cutoff
            ev(BW, 2.5, 1.0),   // out
            ev(BW, 0.99, 7e-3), // out, though it ended just before
        ]
    }

    fn opts() -> SpectrumOptions {
        SpectrumOptions::new(1.0, 2.0)
    }

    #[test]
    fn counts_window_cutoff_frequency() {
        let mut o = opts();
        o.window_start_s = 0.9;
        o.window_end_s = 1.9; // 1.9 itself excluded
        let s = Spectrum::from_events(&sample(), &o).unwrap();
        assert_eq!(s.ball_ball.events, 3); // 1.0, 1.2, 1.5
        assert_eq!(s.ball_ball.below_cutoff, 1);
        assert_eq!(s.ball_wall.events, 2); // 1.1, 0.99
        assert!((s.window_s - 1.0).abs() < 1e-15);

        let s = Spectrum::from_events(&sample(), &opts()).unwrap();
        assert_eq!(s.ball_ball.events, 3);
        assert_eq!(s.ball_wall.events, 2);
        assert_eq!(s.overall.events, 5);
        assert_eq!(s.overall.below_cutoff, 1);
        assert_eq!(s.energies_ball_ball_j, vec![1e-3, 2e-3, 3e-3]);
        assert_eq!(s.energies_ball_wall_j, vec![1e-4, 4e-3]);
        assert_eq!(s.energies_j, vec![1e-4, 1e-3, 2e-3, 3e-3, 4e-3]);
        assert_eq!(s.ball_ball.frequency_per_s, 3.0);
        assert_eq!(s.overall.frequency_per_s, 5.0);
        assert_eq!(s.measure, Some(EnergyMeasure::NormalDissipated));

        let mut o = opts();
        o.window_end_s = 3.0; // 2 s long
        let s = Spectrum::from_events(&sample(), &o).unwrap();
        assert_eq!(s.ball_ball.events, 4);
        assert_eq!(s.ball_wall.events, 3);
        assert!((s.ball_wall.frequency_per_s - 1.5).abs() < 1e-15);
        assert_eq!(s.ball_ball.max_energy_j, Some(9.0));

        // A higher cutoff drops more; zero keeps everything in the window.
        let mut o = opts();
        o.cutoff_j = 2e-3;
        let s = Spectrum::from_events(&sample(), &o).unwrap();
        assert_eq!(s.energies_j, vec![2e-3, 3e-3, 4e-3]);
        assert_eq!(s.overall.below_cutoff, 3);
        o.cutoff_j = 0.0;
        assert_eq!(Spectrum::from_events(&sample(), &o).unwrap().overall.events, 6);
    }

    #[test]
    fn medians_percentiles_means() {
        let s = Spectrum::from_events(&sample(), &opts()).unwrap();
        // Odd count: the middle one.
        assert_eq!(s.ball_ball.median_energy_j, Some(2e-3));
        // Even count: the mean of the middle two.
        let m = s.ball_wall.median_energy_j.unwrap();
        assert!((m - 0.5 * (1e-4 + 4e-3)).abs() < 1e-18);
        // p10 of [1, 2, 3] mJ: position 0.2 -> 1.2 mJ; p90: position 1.8 -> 2.8 mJ.
        assert!((s.ball_ball.p10_j.unwrap() - 1.2e-3).abs() < 1e-15);
        assert!((s.ball_ball.p90_j.unwrap() - 2.8e-3).abs() < 1e-15);
        assert!((s.ball_ball.total_energy_j - 6e-3).abs() < 1e-15);
        assert!((s.ball_ball.mean_energy_j - 2e-3).abs() < 1e-15);
        assert_eq!(percentile_sorted(&[], 0.5), None);
        assert_eq!(percentile_sorted(&[3.0], 0.9), Some(3.0));
        assert_eq!(percentile_sorted(&[1.0, 2.0, 3.0, 4.0], 0.5), Some(2.5));
    }

    #[test]
    fn energy_measures_and_closure() {
        let mut o = opts();
        o.energy = EnergyMeasure::TotalDissipated;
        let s = Spectrum::from_events(&sample(), &o).unwrap();
        // 5e-5 * 1.5 = 7.5e-5 stays below; the event at the cutoff rises to 1.5e-4.
        assert_eq!(s.overall.events, 5);
        assert!((s.ball_ball.median_energy_j.unwrap() - 3e-3).abs() < 1e-15);
        let s = Spectrum::from_events_with(&sample(), &opts(), |e| e.impact_speed_m_s).unwrap();
        assert_eq!(s.measure, None);
        assert_eq!(s.overall.events, 6); // every event in the window, energy 1 J
    }

    #[test]
    fn empty_and_invalid() {
        let s = Spectrum::from_events(&[], &opts()).unwrap();
        assert_eq!(s.overall.events, 0);
        assert_eq!(s.overall.median_energy_j, None);
        assert_eq!(s.overall.mean_energy_j, 0.0);
        assert!(s.cumulative_fraction(None, 1.0).is_nan());
        assert_eq!(s.default_grid(), vec![1e-4]);

        let bad = |o: SpectrumOptions| Spectrum::from_events(&sample(), &o).is_err();
        assert!(bad(SpectrumOptions::new(2.0, 2.0)));
        assert!(bad(SpectrumOptions::new(0.0, f64::INFINITY)));
        assert!(bad(SpectrumOptions { cutoff_j: -1.0, ..opts() }));
        assert!(bad(SpectrumOptions { cutoff_j: f64::NAN, ..opts() }));
        let mut evs = sample();
        evs[0].t_end_s = f64::NAN;
        assert!(Spectrum::from_events(&evs, &opts()).is_err());
        let mut evs = sample();
        evs[1].e_normal_j = f64::INFINITY; // in the window
        assert!(Spectrum::from_events(&evs, &opts()).is_err());
        let mut evs = sample();
        evs[8].e_normal_j = f64::NAN; // outside the window: not looked at
        assert!(Spectrum::from_events(&evs, &opts()).is_ok());
    }

    #[test]
    fn cumulative_fraction_monotone_and_one_at_max() {
        // A spread of energies, ball-ball and ball-wall.
        let evs: Vec<_> = (0..200)
            .map(|k| {
                let e = 1e-4 * 10f64.powf(k as f64 / 50.0) * (1.0 + 0.3 * ((k * 7) % 11) as f64 / 11.0);
                ev(if k % 3 == 0 { BW } else { BB }, 1.0 + k as f64 * 1e-3, e)
            })
            .collect();
        let s = Spectrum::from_events(&evs, &opts()).unwrap();
        assert_eq!(s.overall.events, 200);
        let grid = log_grid(1e-5, 10.0, 40);
        for kind in [None, Some(BB), Some(BW)] {
            let mut prev = 0.0;
            for &e in &grid {
                let c = s.cumulative_fraction(kind, e);
                assert!((0.0..=1.0).contains(&c) && c >= prev, "{kind:?} {e} {c} {prev}");
                prev = c;
            }
            let max = s.stats(kind).max_energy_j.unwrap();
            assert_eq!(s.cumulative_fraction(kind, max), 1.0);
            assert!(s.cumulative_fraction(kind, max * (1.0 - 1e-12)) < 1.0);
            assert_eq!(s.cumulative_fraction(kind, 0.999e-4), 0.0);
        }
        // The median splits the events in half.
        let med = s.overall.median_energy_j.unwrap();
        assert!((s.cumulative_fraction(None, med) - 0.5).abs() <= 0.5 / 200.0 + 1e-12);

        let g = s.default_grid();
        assert_eq!(g[0], 1e-4);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
        let max = s.overall.max_energy_j.unwrap();
        assert!(*g.last().unwrap() >= max && g[g.len() - 2] < max);
        // 10 per decade: the ratio of neighbours is 10^0.1.
        assert!((g[2] / g[1] - 10f64.powf(0.1)).abs() < 1e-12);
        let t = s.table(&g);
        assert_eq!(t.len(), g.len());
        assert_eq!(t.last().unwrap()[1..], [1.0, 1.0, 1.0]);
    }

    #[test]
    fn log_grid_alignment() {
        let g = log_grid(1e-4, 1e-2, 10);
        assert_eq!(g.len(), 21);
        assert!((g[0] - 1e-4).abs() < 1e-19 && (g[20] - 1e-2).abs() < 1e-17);
        assert!(log_grid(0.0, 1.0, 10).is_empty());
        assert!(log_grid(1.0, 0.5, 10).is_empty());
        assert_eq!(log_grid(2e-4, 2e-4, 10).len(), 2); // bracketed by 10^(-37/10) and 10^(-36/10)
    }

    #[test]
    fn csv_header_and_rows() {
        let s = Spectrum::from_events(&sample(), &opts()).unwrap();
        let g = s.default_grid();
        let text = s.csv(&g);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        assert_eq!(
            lines[0],
            "energy_j,cumulative_fraction,cumulative_fraction_ball_ball,cumulative_fraction_ball_wall"
        );
        assert_eq!(lines.len(), g.len() + 1);
        for (line, &e) in lines[1..].iter().zip(&g) {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 4);
            assert_eq!(v[0], e);
        }
        let last: Vec<f64> = lines.last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(last[1..], [1.0, 1.0, 1.0]);
        // The first row (1e-4 J): one of five overall, none of the ball-ball events.
        let first: Vec<f64> = lines[1].split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(first[1..], [0.2, 0.0, 0.5]);
    }

    #[test]
    fn comparison_with_the_reference() {
        let r = liggghts_reference();
        // Events that reproduce the lifter mill's ball-ball fractions at its energies.
        let mut evs = Vec::new();
        let mut prev = 0.0;
        for (k, &c) in r.lifters.ball_ball.cumulative.iter().enumerate() {
            let n = ((c - prev) * 1000.0).round() as usize;
            let e = r.lifters.energies_j[k] * 0.99; // just below the tabulated energy
            evs.extend((0..n).map(|i| ev(BB, 1.0 + i as f64 * 1e-6, e)));
            prev = c;
        }
        evs.push(ev(BW, 1.5, 1.0)); // one huge ball-wall event
        let s = Spectrum::from_events(&evs, &opts()).unwrap();
        let c = s.compare(&r.lifters);
        assert_eq!(c.rows.len(), 11);
        assert!(c.ks_ball_ball < 1e-9, "{}", c.ks_ball_ball);
        assert!((c.rows[0].diff_ball_wall - (0.0 - 0.178)).abs() < 1e-12);
        assert!((c.ks_ball_wall - 0.952).abs() < 1e-12);
        assert_eq!(c.ball_ball.frequency_per_s, [1000.0, 14_020.0]);
        assert_eq!(c.ball_wall.median_j, [Some(1.0), Some(0.78e-3)]);
        let text = c.to_string();
        assert!(text.contains("impact energy") && text.contains("ball-wall"), "{text}");
        assert_eq!(text.lines().filter(|l| l.trim_start().starts_with(|ch: char| ch.is_ascii_digit())).count(), 11);

        // The dissipation estimate against ours: the cutoffs differ.
        let d = r.lifters.as_dissipation_estimate(0.35);
        let c = s.compare(&d);
        assert!(c.to_string().contains("cutoffs differ"));

        // No ball-wall events: NaN fractions and NaN maximum difference, not a panic.
        let s = Spectrum::from_events(&evs[..evs.len() - 1], &opts()).unwrap();
        let c = s.compare(&r.smooth);
        assert!(c.ks_ball_wall.is_nan() && c.ks_ball_ball.is_finite());
        assert!(!c.to_string().is_empty());
    }

    #[test]
    fn angle_convention() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(angle_from_bottom([0.0, 0.2, -0.15], 1.0), 0.0));
        // omega > 0 about +y: the bottom moves towards -x, so -x is +90 degrees.
        assert!(close(angle_from_bottom([-0.15, 0.0, 0.0], 5.744), FRAC_PI_2));
        assert!(close(angle_from_bottom([0.15, 0.0, 0.0], 5.744), -FRAC_PI_2));
        assert!(close(angle_from_bottom([0.0, 0.0, 0.15], 1.0), PI));
        assert!(close(angle_from_bottom([0.0, 0.0, 0.15], -1.0), PI));
        // Mirrored for omega < 0.
        assert!(close(angle_from_bottom([0.15, 0.0, 0.0], -5.744), FRAC_PI_2));
        // Consistent with the velocity of the shell: v = omega (z, 0, -x) at the bottom.
        let omega = 2.0;
        let r = [0.1, 0.0, -0.1];
        let dt = 1e-6;
        let p2 = [r[0] + omega * r[2] * dt, 0.0, r[2] - omega * r[0] * dt];
        assert!(angle_from_bottom(p2, omega) > angle_from_bottom(r, omega));
    }

    #[test]
    fn toe_shoulder_triangle() {
        // Triangular density: 0 at 30 and 120 degrees, peak 1 at 75 degrees; 1-degree bins.
        let mut h = AngularHistogram::new(360).unwrap();
        let tri = |deg: f64| (1.0 - (deg - 75.0).abs() / 45.0).max(0.0);
        for k in 0..360 {
            let c = h.bin_center_deg(k);
            h.add(c.to_radians(), tri(c));
        }
        let peak = h.bins().iter().copied().fold(0.0, f64::max);
        assert!((peak - tri(74.5)).abs() < 1e-12);
        let (toe, shoulder) = h.toe_shoulder(0.10).unwrap();
        // 10 % of the peak is crossed on the straight flanks.
        assert!((toe - (30.0 + 45.0 * 0.1 * peak)).abs() < 1e-9, "{toe}");
        assert!((shoulder - (120.0 - 45.0 * 0.1 * peak)).abs() < 1e-9, "{shoulder}");
        // Light smoothing hardly moves them.
        let (t2, s2) = h.smoothed(1).toe_shoulder(0.10).unwrap();
        assert!((t2 - toe).abs() < 0.1 && (s2 - shoulder).abs() < 0.1, "{t2} {s2}");
        // Bad thresholds, empty or full-circle densities.
        assert_eq!(h.toe_shoulder(0.0), None);
        assert_eq!(h.toe_shoulder(1.0), None);
        assert_eq!(AngularHistogram::new(36).unwrap().toe_shoulder(0.1), None);
        let mut full = AngularHistogram::new(36).unwrap();
        (0..36).for_each(|k| full.add(full.bin_center_deg(k).to_radians(), 1.0 + 0.01 * k as f64));
        assert_eq!(full.toe_shoulder(0.1), None);
        assert!(AngularHistogram::new(2).is_err());
    }

    #[test]
    fn toe_shoulder_across_the_bottom_and_wrapping() {
        // A charge from -40 (toe) to +130 degrees (shoulder), peak at +20, 5-degree bins.
        let mut h = AngularHistogram::new(72).unwrap();
        let dens = |d: f64| {
            if (-40.0..=20.0).contains(&d) {
                (d + 40.0) / 60.0
            } else if (20.0..=130.0).contains(&d) {
                (130.0 - d) / 110.0
            } else {
                0.0
            }
        };
        for k in 0..72 {
            let c = h.bin_center_deg(k);
            // Sampled contacts, several per bin, at angles from angle_from_bottom.
            for j in 0..5 {
                let a = (c - 2.0 + j as f64).to_radians();
                let p = [-0.15 * a.sin(), 0.0, -0.15 * a.cos()];
                h.add(angle_from_bottom(p, 1.0), dens(c) / 5.0);
            }
        }
        let (toe, shoulder) = h.toe_shoulder(0.1).unwrap();
        let peak = h.bins().iter().copied().fold(0.0, f64::max);
        assert!((toe - (-40.0 + 60.0 * 0.1 * peak)).abs() < 1e-9, "{toe}");
        assert!((shoulder - (130.0 - 110.0 * 0.1 * peak)).abs() < 1e-9, "{shoulder}");

        // Wrapping: a bump around 180 degrees.
        let mut h = AngularHistogram::new(36).unwrap();
        h.add(175f64.to_radians(), 1.0); // bin 35
        h.add(-175f64.to_radians(), 2.0); // bin 0, the peak
        h.add(-165f64.to_radians(), 1.0); // bin 1
        h.add(500f64.to_radians(), 0.0); // 140 degrees, wraps
        let (toe, shoulder) = h.toe_shoulder(0.1).unwrap();
        // Back: bin 35 (1), bin 34 (0): 1.8 bins before -175 -> -193 = 167; forward likewise -157.
        assert!((toe - 167.0).abs() < 1e-9, "{toe}");
        assert!((shoulder + 157.0).abs() < 1e-9, "{shoulder}");
        h.add(f64::NAN, 1.0);
        h.add(0.0, f64::INFINITY);
        assert_eq!(h.bins().iter().sum::<f64>(), 4.0);
        let mut g = AngularHistogram::new(36).unwrap();
        g.merge(&h).unwrap();
        assert_eq!(g, h);
        assert!(g.merge(&AngularHistogram::new(72).unwrap()).is_err());
    }

    #[test]
    fn power_accumulator() {
        let mut p = PowerAccumulator::new(1.0, 3.0).unwrap();
        assert_eq!(p.power_torque_w(), None);
        // Torque on the shell opposes rotation: T = -10 N m at omega = 5 rad/s -> 50 W drawn.
        let dt = 0.01;
        let mut counted = 0;
        for k in 0..400 {
            let t = k as f64 / 100.0;
            // 40 W for t < 2, 60 W after, inside the window; 1000 W outside it.
            let torque = if !(1.0..3.0).contains(&t) {
                -200.0
            } else if t < 2.0 {
                -8.0
            } else {
                -12.0
            };
            counted += p.add_shell_torque(t, dt, torque, 5.0) as usize;
        }
        assert_eq!(counted, 200);
        assert!((p.power_torque_w().unwrap() - 50.0).abs() < 1e-9);
        assert!(!p.add_power_sample(1.5, 0.0, 1e6)); // zero weight
        assert!(!p.add_power_sample(1.5, dt, f64::NAN));

        // Events: 60 J normal + 20 J tangential in the window; rolling 10 J per step increments.
        for k in 0..6 {
            let mut e = ev(BB, 1.0 + 0.3 * k as f64, 10.0);
            e.e_tangential_j = 20.0 / 6.0;
            assert!(p.add_event(&e));
        }
        assert!(!p.add_event(&ev(BW, 3.0, 1e3))); // ends at the window's end: out
        assert!(!p.add_event(&ev(BW, 0.5, 1e3)));
        assert!(p.add_dissipation(2.0, 0.0, 0.0, 10.0));
        assert!(!p.add_dissipation(3.5, 1e3, 1e3, 1e3));
        let r = p.report();
        assert_eq!(r.events, 6);
        assert_eq!(r.torque_samples, 200);
        assert_eq!(r.window_s, 2.0);
        assert!((r.normal_w - 30.0).abs() < 1e-12);
        assert!((r.tangential_w - 10.0).abs() < 1e-12);
        assert!((r.rolling_w - 5.0).abs() < 1e-12);
        assert!((r.power_dissipation_w - 45.0).abs() < 1e-12);
        assert!((r.relative_difference.unwrap() - (45.0 - 50.0) / 50.0).abs() < 1e-12);
        assert!(PowerAccumulator::new(1.0, 1.0).is_err());
        assert!(PowerAccumulator::new(f64::NAN, 1.0).is_err());
        let empty = PowerAccumulator::new(0.0, 1.0).unwrap().report();
        assert_eq!((empty.power_torque_w, empty.relative_difference), (None, None));
    }
}
