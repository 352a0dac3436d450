//! The LIGGGHTS reference of the collision energy spectrum and the mill power: validation data,
//! not part of the spectrum library ([`crate::spectrum`] compares any spectrum with a
//! [`ReferenceMill`], and re-exports this module's items where its callers have found them).
//!
//! [`liggghts_reference`] holds the tables of `shared/benchmarks/liggghts/README.md` for the
//! 0.30 x 0.30 m lab mill at 68 % of critical speed, with 8 square lifters and smooth. **They are
//! not measured dissipation**: LIGGGHTS 3.8 cannot log dissipated energy, so the contact lists were
//! dumped every 4 steps and each collision was given its *impact* normal energy at first touch,
//! `E_imp = 1/2 m* v_n^2 + (8/15) E* sqrt(R*) delta^2.5`; the normal dissipation was only estimated
//! as `(1 - e^2) E_imp` (e = 0.35), which is exact for an isolated binary collision alone. The
//! cutoff (0.1 mJ), the frequencies, medians, percentiles and cumulative fractions all refer to
//! `E_imp`. [`crate::spectrum::Spectrum::compare`] compares at the reference energies whatever spectrum it is
//! given; for a like-for-like comparison of our normal dissipation, either compare against
//! [`ReferenceMill::as_dissipation_estimate`] (the reference energies times `1 - e^2`) or build
//! the spectrum of an impact energy with [`crate::spectrum::Spectrum::from_events_with`].

use serde::{Deserialize, Serialize};

use crate::spectrum::DEFAULT_CUTOFF_J;

/// The energies of the cumulative-fraction rows of the LIGGGHTS reference (J).
pub const REFERENCE_ENERGIES_J: [f64; 11] =
    [1.8e-4, 3.2e-4, 5.6e-4, 1e-3, 1.8e-3, 3.2e-3, 5.6e-3, 1e-2, 1.8e-2, 3.2e-2, 5.6e-2];

/// The reference statistics of one collision type (of impact energy `E_imp`, events >= 0.1 mJ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceType {
    /// Collisions per second with `E_imp` at or above the cutoff (1/s).
    pub frequency_per_s: f64,
    /// Median `E_imp` (J).
    pub median_j: f64,
    /// 10th percentile of `E_imp` (J).
    pub p10_j: f64,
    /// 90th percentile of `E_imp` (J).
    pub p90_j: f64,
    /// Cumulative fraction of the counted events with `E_imp <= E`, at [`ReferenceMill::energies_j`].
    pub cumulative: [f64; 11],
}

/// The reference spectrum of one mill of the LIGGGHTS benchmark.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceMill {
    /// Which mill, e.g. `"LIGGGHTS D = 0.30 m, 8 square lifters (impact energy)"`.
    pub name: String,
    /// The energies of the cumulative-fraction rows (J).
    pub energies_j: [f64; 11],
    /// The cutoff below which events were dropped (J).
    pub cutoff_j: f64,
    /// Ball-ball collisions.
    pub ball_ball: ReferenceType,
    /// Ball-wall collisions.
    pub ball_wall: ReferenceType,
    /// Mill power, `-T_y omega` averaged over t > 0.5 s (W).
    pub power_w: f64,
    /// Mean numbers of ball-ball and ball-wall contacts after 0.5 s, where the README gives them.
    pub mean_contacts: Option<[f64; 2]>,
}

impl ReferenceMill {
    /// The overall cumulative fraction: the frequency-weighted mixture of the two types.
    pub fn overall_cumulative(&self) -> [f64; 11] {
        let (fb, fw) = (self.ball_ball.frequency_per_s, self.ball_wall.frequency_per_s);
        std::array::from_fn(|k| (fb * self.ball_ball.cumulative[k] + fw * self.ball_wall.cumulative[k]) / (fb + fw))
    }

    /// Total reference collision frequency (1/s).
    pub fn frequency_per_s(&self) -> f64 {
        self.ball_ball.frequency_per_s + self.ball_wall.frequency_per_s
    }

    /// The reference read as a spectrum of estimated normal dissipation `(1 - e^2) E_imp`: the
    /// energies, cutoff, medians and percentiles multiplied by `1 - e^2` (`restitution` = e;
    /// 0.35 in the benchmark), the fractions and frequencies unchanged. The estimate is exact
    /// only for isolated binary collisions, and the cutoff becomes `(1 - e^2)` 0.1 mJ, so compare
    /// it with a spectrum built with that cutoff.
    pub fn as_dissipation_estimate(&self, restitution: f64) -> ReferenceMill {
        let f = 1.0 - restitution * restitution;
        let scale = |t: &ReferenceType| ReferenceType {
            median_j: t.median_j * f,
            p10_j: t.p10_j * f,
            p90_j: t.p90_j * f,
            ..t.clone()
        };
        ReferenceMill {
            name: format!("{} x (1 - e^2) = {f:.4}", self.name),
            energies_j: self.energies_j.map(|e| e * f),
            cutoff_j: self.cutoff_j * f,
            ball_ball: scale(&self.ball_ball),
            ball_wall: scale(&self.ball_wall),
            ..self.clone()
        }
    }
}

/// The LIGGGHTS benchmark of `shared/benchmarks/liggghts/README.md`: the two lab mills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiggghtsReference {
    /// D = L = 0.30 m, 8 square lifters 10 x 10 mm, 467 balls of 25 mm, 54.85 rpm.
    pub lifters: ReferenceMill,
    /// The same mill with a smooth shell.
    pub smooth: ReferenceMill,
}

/// The reference spectra of the LIGGGHTS lab mill (0.30 x 0.30 m, 467 steel balls of 25 mm,
/// 68 % of critical speed, omega = 5.7440 rad/s), reconstructed from contact lists dumped every
/// 4 steps over 0.3 s of steady rotation after 1.0 s. Of **impact** energy `E_imp` at first
/// touch, events >= 0.1 mJ; the dissipation was only estimated as `(1 - e^2) E_imp` (see the
/// module documentation and [`ReferenceMill::as_dissipation_estimate`]).
pub fn liggghts_reference() -> LiggghtsReference {
    let mill = |name: &str, bb: ReferenceType, bw: ReferenceType, power_w, mean_contacts| ReferenceMill {
        name: format!("LIGGGHTS D = 0.30 m, {name} (impact energy E_imp)"),
        energies_j: REFERENCE_ENERGIES_J,
        cutoff_j: DEFAULT_CUTOFF_J,
        ball_ball: bb,
        ball_wall: bw,
        power_w,
        mean_contacts,
    };
    let t = |frequency_per_s, median_j, p10_j, p90_j, cumulative| ReferenceType {
        frequency_per_s,
        median_j,
        p10_j,
        p90_j,
        cumulative,
    };
    LiggghtsReference {
        lifters: mill(
            "8 square lifters",
            t(
                14_020.0,
                0.60e-3,
                0.13e-3,
                6.0e-3,
                [0.183, 0.349, 0.487, 0.613, 0.729, 0.825, 0.891, 0.945, 0.978, 0.995, 1.000],
            ),
            t(
                2_793.0,
                0.78e-3,
                0.14e-3,
                21e-3,
                [0.178, 0.331, 0.440, 0.547, 0.647, 0.716, 0.784, 0.845, 0.885, 0.926, 0.952],
            ),
            93.9,
            Some([214.0, 134.0]),
        ),
        smooth: mill(
            "smooth shell",
            t(
                21_340.0,
                0.31e-3,
                0.12e-3,
                2.1e-3,
                [0.293, 0.506, 0.677, 0.799, 0.879, 0.935, 0.968, 0.988, 0.996, 0.999, 1.000],
            ),
            t(
                2_530.0,
                0.31e-3,
                0.12e-3,
                7.3e-3,
                [0.286, 0.507, 0.630, 0.734, 0.798, 0.848, 0.885, 0.917, 0.954, 0.980, 0.989],
            ),
            112.5,
            None,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_and_dissipation_estimate() {
        let r = liggghts_reference();
        for m in [&r.lifters, &r.smooth] {
            for t in [&m.ball_ball, &m.ball_wall] {
                assert!(t.cumulative.windows(2).all(|w| w[1] >= w[0]));
                assert!(t.p10_j < t.median_j && t.median_j < t.p90_j);
                // The tabulated median lies where the cumulative fraction passes 0.5.
                let k = t.cumulative.iter().position(|&c| c >= 0.5).unwrap();
                assert!(m.energies_j[k] >= t.median_j && (k == 0 || m.energies_j[k - 1] <= t.median_j));
            }
            assert_eq!(m.cutoff_j, 1e-4);
        }
        assert_eq!(r.lifters.ball_ball.frequency_per_s, 14_020.0);
        assert_eq!(r.smooth.ball_wall.cumulative[10], 0.989);
        assert_eq!(r.lifters.ball_wall.p90_j, 21e-3);
        let o = r.lifters.overall_cumulative();
        assert!((o[0] - (14_020.0 * 0.183 + 2_793.0 * 0.178) / 16_813.0).abs() < 1e-12);

        // The dissipation estimate scales energies by 1 - e^2, keeps fractions.
        let d = r.lifters.as_dissipation_estimate(0.35);
        assert!((d.energies_j[3] - 1e-3 * 0.8775).abs() < 1e-15);
        assert!((d.cutoff_j - 0.8775e-4).abs() < 1e-18);
        assert_eq!(d.ball_ball.cumulative, r.lifters.ball_ball.cumulative);
        assert_eq!(d.ball_ball.frequency_per_s, 14_020.0);
    }
}
