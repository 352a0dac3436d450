//! A tumbling mill from its parameters (M-38): ball count from the filling, insertion without
//! overlap, settling in the still drum, warm-up and a measuring window, with the collision
//! energy spectrum (M-39), the mill power two ways and the charge's toe and shoulder.
//!
//! The liner is smooth or has lifter bars of any face angle ([`Liner`]), or the whole drum is a
//! triangle mesh (an STL drum, [`MillSpec::drum_mesh`]); the charge is one ball size or a mix
//! given by mass fractions ([`BallSize`]); a run can be saved at its end and continued exactly
//! ([`MillCheckpoint`], [`run_mill_from`]).

use std::time::Instant;

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{all_finite, bad, validate_world_at};
use crate::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel, rayleigh_time};
use crate::error::{DemError, Result};
use crate::events::CollisionEvent;
use crate::mesh::{MeshWall, TriMesh};
use crate::spectrum::{AngularHistogram, Spectrum, SpectrumOptions};
use crate::walls::{Drum, LifterBar};
use crate::world::{DrumState, TimeStepKey, World};

/// Shell liner profile (M-38).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Liner {
    /// No lifters.
    Smooth,
    /// Rectangular bars along the full length, the first at +x (the 90-degree case of
    /// [`Liner::Lifters`], kept for the reference geometry of CT13 / LIGGGHTS).
    SquareLifters {
        /// Number of bars.
        count: usize,
        /// Height (m).
        height_m: f64,
        /// Width (m).
        width_m: f64,
    },
    /// Bars of any face angle along the full length, equally spaced, the first at +x: the
    /// cross-section of [`LifterBar`] (a symmetric trapezoid whose base is wider than its top by
    /// `2 h cot(face_angle)`; 90 degrees is a rectangular bar).
    Lifters {
        /// Number of bars.
        count: usize,
        /// Height (m), from the shell to the top face.
        height_m: f64,
        /// Width of the top face (m).
        top_width_m: f64,
        /// Angle between a side face and the shell tangent (degrees, in (0, 90]).
        face_angle_deg: f64,
    },
}

/// The kind of a liner, as a configuration names it (`liner = "square"`, `--liner square`): the
/// shape without its dimensions. `Square` is [`Liner::SquareLifters`], `Smooth`
/// [`Liner::Smooth`], `Trapezoid` [`Liner::Lifters`]. (The variants' comments are the help of
/// the command line's choices.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LinerKind {
    /// Square bars (by default 8 bars 10 mm high and 10 mm wide, the reference geometry), the
    /// first at +x.
    Square,
    /// A smooth shell.
    Smooth,
    /// Trapezoidal bars of a given face angle between a side and the shell tangent.
    Trapezoid,
}

impl Liner {
    /// The kind of this liner (a [`Liner::Lifters`] of 90 degrees is still `Trapezoid`).
    pub fn kind(&self) -> LinerKind {
        match self {
            Liner::Smooth => LinerKind::Smooth,
            Liner::SquareLifters { .. } => LinerKind::Square,
            Liner::Lifters { .. } => LinerKind::Trapezoid,
        }
    }

    /// The number of bars and their cross-section (`None` for a smooth shell).
    pub fn bars(&self) -> Option<(usize, LifterBar)> {
        match *self {
            Liner::Smooth => None,
            Liner::SquareLifters { count, height_m, width_m } => Some((count, LifterBar::square(height_m, width_m))),
            Liner::Lifters { count, height_m, top_width_m, face_angle_deg } => {
                Some((count, LifterBar { height_m, top_width_m, face_angle_deg }))
            }
        }
    }

    /// Height of the bars (m), 0 for a smooth shell (insertion keeps the balls inside it).
    pub fn lifter_height_m(&self) -> f64 {
        self.bars().map_or(0.0, |(_, b)| b.height_m)
    }
}

/// One size of a ball charge: its diameter and its share of the charge's mass (all balls are of
/// the same steel, so the mass fraction is the volume fraction).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BallSize {
    /// Diameter (m).
    pub diameter_m: f64,
    /// Mass fraction of the charge.
    pub mass_fraction: f64,
}

/// Ball mass fractions must sum to 1 within this (they are never normalised).
pub const MASS_FRACTION_TOLERANCE: f64 = 1e-9;

/// A ball size of a built charge with its count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BallCount {
    /// Diameter (m).
    pub diameter_m: f64,
    /// The mass fraction asked for.
    pub mass_fraction: f64,
    /// Balls of this size.
    pub count: usize,
    /// The mass fraction the counts give (`n_i d_i^3 / sum n_k d_k^3`).
    pub actual_mass_fraction: f64,
}

fn invalid(message: String) -> DemError {
    DemError::Invalid(comminute_core::CoreError::InsufficientData(message))
}

/// Checks a ball size distribution: at least one size; every diameter positive, finite and
/// listed once; every mass fraction positive; the fractions summing to 1 within
/// [`MASS_FRACTION_TOLERANCE`] (they are not normalised: a list that does not sum to 1 is an
/// error).
pub fn validate_ball_sizes(sizes: &[BallSize]) -> Result<()> {
    if sizes.is_empty() {
        return Err(invalid("a ball charge needs at least one size".into()));
    }
    for (k, b) in sizes.iter().enumerate() {
        if !(b.diameter_m.is_finite() && b.diameter_m > 0.0) {
            return Err(invalid(format!("ball size {}: the diameter must be positive, got {} m", k + 1, b.diameter_m)));
        }
        if !(b.mass_fraction.is_finite() && b.mass_fraction > 0.0) {
            return Err(invalid(format!(
                "ball size {} ({} mm): the mass fraction must be positive, got {}",
                k + 1,
                b.diameter_m * 1e3,
                b.mass_fraction
            )));
        }
        if sizes[..k].iter().any(|o| o.diameter_m == b.diameter_m) {
            return Err(invalid(format!("ball size {} mm is listed twice", b.diameter_m * 1e3)));
        }
    }
    let sum: f64 = sizes.iter().map(|b| b.mass_fraction).sum();
    if (sum - 1.0).abs() > MASS_FRACTION_TOLERANCE {
        return Err(invalid(format!(
            "the ball mass fractions sum to {sum}, not 1 (within {MASS_FRACTION_TOLERANCE}); they are not normalised"
        )));
    }
    Ok(())
}

/// Largest speed (m/s) along each axis of a ball at insertion (see [`MillSpec::build`]): small
/// against the ~0.5 m/s at which the balls land on the bed after falling from the lattice.
pub const INSERTION_SPEED_M_S: f64 = 0.01;

/// Seed of the insertion velocities (fixed: a mill is built the same on every run).
const INSERTION_SEED: u64 = 0x6D69_6C6C_6A69_7474;

/// Everything that defines a mill run. Defaults: the CT13 lab mill (0.30 x 0.30 m, 25 mm steel
/// balls, J = 0.30, 68 % of critical, 8 square lifters 10 x 10 mm, e = 0.35, mu_s = 0.34,
/// mu_r = 0.28, G = 10 GPa, nu = 0.3, 7800 kg/m3), EDEM rolling friction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MillSpec {
    /// Inner diameter (m).
    pub diameter_m: f64,
    /// Length (m).
    pub length_m: f64,
    /// Speed as a fraction of critical (M-32: N_c = 42.3 / sqrt(D - d) rpm).
    pub speed_fraction: f64,
    /// Fraction of the mill volume occupied by the ball bed at rest.
    pub filling: f64,
    /// Porosity of the ball bed (default 0.4).
    pub bed_porosity: f64,
    /// Ball diameter (m) of a one-size charge (not used when `ball_sizes` is given).
    pub ball_diameter_m: f64,
    /// A mix of ball sizes by mass fraction (see [`validate_ball_sizes`]); empty (the default):
    /// one size, `ball_diameter_m`.
    pub ball_sizes: Vec<BallSize>,
    /// Liner profile of the analytic drum (not used when `drum_mesh` is given).
    pub liner: Liner,
    /// An STL drum: a triangle mesh (m, drum frame: axis +y through the origin, the charge
    /// between `y = 0` and `y = length_m`, as [`crate::mesh`] describes) in place of the analytic
    /// shell, end plates and lifters. [`MillSpec::build`] keeps the analytic drum's state, without
    /// walls ([`Drum::without_walls`]), to carry the angle and speed, and adds the mesh turning
    /// with it ([`MeshWall::rotating`]). `diameter_m` and `length_m` still give the ball count
    /// (M-38, the full drum volume) and the critical speed (M-32). `None` (the default): the
    /// analytic drum of `liner`. The mesh is parsed by the caller (e.g.
    /// [`TriMesh::from_stl_bytes`]); the library reads no file.
    pub drum_mesh: Option<TriMesh>,
    /// Periodic along the axis: the analytic drum has no end plates and the world is a slice
    /// `length_m` long of an endless mill (no end-wall effects; see [`World::period_y`](crate::world::WorldState::period_y)). The
    /// ball count is still that of the slice's volume (M-38). Not with a `drum_mesh`, and the
    /// slice must be longer than about 2.2 ball diameters.
    pub periodic: bool,
    /// Ball material.
    pub ball: ElasticMaterial,
    /// Shell (and lifter, end plate) material.
    pub wall: ElasticMaterial,
    /// Coefficient of restitution (ball-ball and ball-wall).
    pub restitution: f64,
    /// Static friction coefficient.
    pub mu_s: f64,
    /// Rolling friction coefficient.
    pub mu_r: f64,
    /// Rolling friction model.
    pub rolling: RollingModel,
    /// Time step (s); `None` = 20 % of the Rayleigh time of the smallest ball (M-37).
    pub dt_s: Option<f64>,
    /// Settling time in the still drum (s).
    pub settle_s: f64,
    /// Warm-up at speed before measuring (revolutions).
    pub warmup_revolutions: f64,
    /// Measuring window (revolutions).
    pub measure_revolutions: f64,
    /// Spectrum cut-off (J).
    pub cutoff_j: f64,
    /// Threads of the force computation (results do not depend on it).
    pub threads: usize,
    /// Build a charge of more than [`crate::world::MAX_PARTICLES`] balls (default `false`: such a
    /// mill is refused with the estimate before anything is allocated).
    #[serde(skip)]
    pub allow_large: bool,
}

impl Default for MillSpec {
    fn default() -> Self {
        Self {
            diameter_m: 0.30,
            length_m: 0.30,
            speed_fraction: 0.68,
            filling: 0.30,
            bed_porosity: 0.4,
            ball_diameter_m: 0.025,
            ball_sizes: Vec::new(),
            liner: Liner::SquareLifters { count: 8, height_m: 0.010, width_m: 0.010 },
            drum_mesh: None,
            periodic: false,
            ball: ElasticMaterial::ct13_steel(),
            wall: ElasticMaterial::ct13_steel(),
            restitution: 0.35,
            mu_s: 0.34,
            mu_r: 0.28,
            rolling: RollingModel::Edem,
            dt_s: None,
            settle_s: 0.6,
            warmup_revolutions: 2.0,
            measure_revolutions: 3.0,
            cutoff_j: 1e-4,
            threads: 1,
            allow_large: false,
        }
    }
}

/// A value of a [`MillSpec`] that [`MillSpec::validate`] refuses: the key the user writes it
/// under (in a `[mill]` table, and as the flag of `comminute dem mill` with `-` for `_`; e.g.
/// `speed_fraction`, `lifter_height_mm`, `ball_sizes_mm[1]`, `ball.young_gpa`), the value in the
/// key's units, and why. The configuration readers put the file (and the table) in front of
/// the key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidMillKey {
    /// The key, as the user writes it.
    pub key: String,
    /// The value, in the key's units.
    pub value: String,
    /// What is wrong with it.
    pub message: String,
}

impl InvalidMillKey {
    /// The flag of `comminute dem mill` that sets the key (`--speed-fraction`), if one does.
    pub fn flag(&self) -> Option<String> {
        let key = self.key.split('[').next().unwrap_or(&self.key);
        (!key.contains('.')).then(|| format!("--{}", key.replace('_', "-")))
    }
}

impl std::fmt::Display for InvalidMillKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.flag() {
            Some(flag) => write!(f, "{} ({flag}) = {}: {}", self.key, self.value, self.message),
            None => write!(f, "{} = {}: {}", self.key, self.value, self.message),
        }
    }
}

impl std::error::Error for InvalidMillKey {}

/// The largest speed of a mill, as a fraction of critical (exclusive).
pub const MAX_SPEED_FRACTION: f64 = 2.0;

/// The largest ball filling J (exclusive): above it the balls of a bed at rest do not fit below
/// the axis with room to move.
pub const MAX_BALL_FILLING: f64 = 0.6;

/// The largest friction coefficient (static or rolling) a mill accepts (exclusive).
pub const MAX_FRICTION: f64 = 10.0;

impl MillSpec {
    /// Checks every field, naming the user's key of the first that is invalid: the diameter
    /// and length (`diameter_m`, `length_m`: positive), the speed (`speed_fraction` in (0, 2)),
    /// the filling (`ball_filling` in (0, 0.6)) and the bed's porosity (`bed_porosity` in
    /// [0, 1)), the balls (`ball_mm`, or `ball_sizes_mm[k]` and `ball_mass_fractions` of a mix
    /// as [`validate_ball_sizes`] checks them: positive, smaller than half the mill's diameter),
    /// the liner (`lifters` from 1 to [`comminute_core::limits::MAX_LIFTERS`],
    /// `lifter_height_mm` and `lifter_width_mm` positive, `lifter_face_angle_deg` in (0, 90]),
    /// `periodic` not with a drum mesh, the materials (`ball.young_gpa`, `ball.poisson`,
    /// `ball.density_kg_m3` and the same of `wall`), the contact (`restitution` in (0, 1],
    /// `mu_s` and `mu_r` in [0, 10)), the time step (`dt_s` positive when given), the durations
    /// (`settle_s` and `warmup_revolutions` >= 0, `measure_revolutions` > 0), `cutoff_j` > 0
    /// and `threads` >= 1. Whether the run fits in the step and particle limits is checked when
    /// the mill is built ([`MillSpec::build`], [`MillSpec::checked_phases`]).
    pub fn check_keys(&self) -> std::result::Result<(), InvalidMillKey> {
        let bad = |key: &str, value: String, message: &str| {
            Err(InvalidMillKey { key: key.to_string(), value, message: message.to_string() })
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { bad(key, v.to_string(), "must be a positive number") }
        };
        let at_least_zero = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { bad(key, v.to_string(), "must be a number >= 0") }
        };
        let open = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v > lo && v < hi {
                Ok(())
            } else {
                bad(key, v.to_string(), &format!("must lie in ({lo}, {hi})"))
            }
        };
        positive("diameter_m", self.diameter_m)?;
        positive("length_m", self.length_m)?;
        open("speed_fraction", self.speed_fraction, 0.0, MAX_SPEED_FRACTION)?;
        open("ball_filling", self.filling, 0.0, MAX_BALL_FILLING)?;
        if !(self.bed_porosity.is_finite() && (0.0..1.0).contains(&self.bed_porosity)) {
            return bad("bed_porosity", self.bed_porosity.to_string(), "must lie in [0, 1)");
        }
        let half = 0.5 * self.diameter_m;
        let too_large = "balls must be smaller than half the mill diameter";
        if self.ball_sizes.is_empty() {
            let d_mm = self.ball_diameter_m * 1e3;
            positive("ball_mm", d_mm)?;
            if self.ball_diameter_m >= half {
                return bad("ball_mm", d_mm.to_string(), too_large);
            }
        } else {
            for (k, b) in self.ball_sizes.iter().enumerate() {
                let (key, d_mm) = (format!("ball_sizes_mm[{k}]"), b.diameter_m * 1e3);
                if !(d_mm.is_finite() && d_mm > 0.0) {
                    return bad(&key, d_mm.to_string(), "the diameter must be positive");
                }
                if b.diameter_m >= half {
                    return bad(&key, d_mm.to_string(), too_large);
                }
            }
            if let Err(e) = validate_ball_sizes(&self.ball_sizes) {
                let fractions: Vec<String> = self.ball_sizes.iter().map(|b| b.mass_fraction.to_string()).collect();
                return bad("ball_mass_fractions", format!("[{}]", fractions.join(", ")), &e.to_string());
            }
        }
        if let Some((count, bar)) = self.liner.bars() {
            let max = comminute_core::limits::MAX_LIFTERS;
            if count == 0 {
                return bad("lifters", "0".into(), "a liner with lifter bars needs at least one");
            }
            if count > max {
                return bad("lifters", count.to_string(), &format!("is above the limit of {max}"));
            }
            positive("lifter_height_mm", bar.height_m * 1e3)?;
            positive("lifter_width_mm", bar.top_width_m * 1e3)?;
            let a = bar.face_angle_deg;
            if !(a.is_finite() && a > 0.0 && a <= 90.0) {
                return bad("lifter_face_angle_deg", a.to_string(), "must lie in (0, 90]");
            }
        }
        if self.periodic && self.drum_mesh.is_some() {
            return bad(
                "periodic",
                "true".into(),
                "a periodic mill runs the analytic drum (an STL drum's open ends are edges, not a continuing shell)",
            );
        }
        for (name, m) in [("ball", &self.ball), ("wall", &self.wall)] {
            positive(&format!("{name}.young_gpa"), m.young_pa * 1e-9)?;
            if !(m.poisson.is_finite() && m.poisson > -1.0 && m.poisson <= 0.5) {
                return bad(&format!("{name}.poisson"), m.poisson.to_string(), "must lie in (-1, 0.5]");
            }
            positive(&format!("{name}.density_kg_m3"), m.density_kg_m3)?;
        }
        if !(self.restitution.is_finite() && self.restitution > 0.0 && self.restitution <= 1.0) {
            return bad("restitution", self.restitution.to_string(), "must lie in (0, 1]");
        }
        for (key, v) in [("mu_s", self.mu_s), ("mu_r", self.mu_r)] {
            if !(v.is_finite() && (0.0..MAX_FRICTION).contains(&v)) {
                return bad(key, v.to_string(), &format!("must lie in [0, {MAX_FRICTION})"));
            }
        }
        if let Some(dt) = self.dt_s
            && !(dt.is_finite() && dt > 0.0)
        {
            return bad("dt_s", format!("{dt} s"), "the time step must be a positive, finite number of seconds");
        }
        at_least_zero("settle_s", self.settle_s)?;
        at_least_zero("warmup_revolutions", self.warmup_revolutions)?;
        positive("measure_revolutions", self.measure_revolutions)?;
        positive("cutoff_j", self.cutoff_j)?;
        if self.threads == 0 {
            return bad("threads", "0".into(), "must be at least 1");
        }
        Ok(())
    }

    /// [`MillSpec::check_keys`] as this crate's error (the message names the key, the flag and
    /// the value), which [`MillSpec::build`] (and so every run) calls first.
    pub fn validate(&self) -> Result<()> {
        self.check_keys().map_err(|e| invalid(e.to_string()))
    }
}

/// What a mill run measured.
#[derive(Debug, Clone, Serialize)]
pub struct MillResult {
    /// Balls in the mill.
    pub n_balls: usize,
    /// The ball sizes and their counts (one entry for a one-size charge).
    pub ball_sizes: Vec<BallCount>,
    /// Time step (s).
    pub dt_s: f64,
    /// Steps taken in total (settling, warm-up, measurement; with those of the runs before a
    /// resumed one).
    pub steps: u64,
    /// Simulated time in total (s).
    pub simulated_s: f64,
    /// Simulated time at which this run continued from a checkpoint (s), `None` for a run from
    /// the start.
    pub resumed_at_s: Option<f64>,
    /// Length of the measuring window (s).
    pub measured_s: f64,
    /// Wall-clock time of the timed part (warm-up + measurement) (s).
    pub wall_s: f64,
    /// Particle-steps per second over the timed part.
    pub particle_steps_per_s: f64,
    /// Mill speed (rpm) and angular speed (rad/s).
    pub rpm: f64,
    /// Angular speed of the shell about +y (rad/s).
    pub omega_rad_s: f64,
    /// Power from the shell torque: -<T_y> omega (W).
    pub power_torque_w: f64,
    /// Power from the total dissipation rate (W).
    pub power_dissipation_w: f64,
    /// Normal, tangential, rolling parts of the dissipation (W).
    pub dissipation_split_w: [f64; 3],
    /// (torque - dissipation) / torque.
    pub power_relative_difference: f64,
    /// Rate of change of the charge's kinetic + potential energy over the window (W): at steady
    /// state the torque power equals the dissipation plus this.
    pub mechanical_energy_rate_w: f64,
    /// Power delivered by the moving walls, `<sum F . v_wall>` (W): a check of the torque power.
    pub power_wall_work_w: f64,
    /// Shell-torque power without the reaction of the rolling-friction torques on the shell
    /// (W): what LIGGGHTS' mesh stress reports, for side-by-side comparisons (equal to
    /// `power_torque_w` when the rolling model puts no reaction on the shell, as EDEM's does).
    pub power_torque_no_rolling_reaction_w: f64,
    /// Mean number of ball-ball and ball-wall contacts.
    pub mean_contacts: [f64; 2],
    /// Charge toe and shoulder angles (degrees from the bottom, in the direction of rotation).
    pub toe_shoulder_deg: Option<(f64, f64)>,
    /// The collision energy spectrum of the window.
    pub spectrum: Spectrum,
    /// Rolling friction model used.
    pub rolling_model: String,
    /// Threads used.
    pub threads: usize,
    /// The collision events that ended in the window (those above 1/1000 of the cut-off).
    #[serde(skip)]
    pub events: Vec<CollisionEvent>,
    /// The state at the end of the run, to continue it with [`run_mill_from`].
    #[serde(skip)]
    pub checkpoint: MillCheckpoint,
}

/// The steps of the phases of a run from the start: settling in the still drum, warm-up at
/// speed, measuring window (each phase's time over the time step, rounded up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct MillPhases {
    /// Settling steps (`ceil(settle_s / dt)`).
    pub settle: u64,
    /// Warm-up steps (`ceil(warmup_revolutions T / dt)`, T the period of a revolution).
    pub warmup: u64,
    /// Measuring steps (`ceil(measure_revolutions T / dt)`).
    pub measure: u64,
}

/// The state of a mill at the end of a run, to continue it (see [`run_mill_from`]): the world
/// (which serialises completely) and the step counters of the phases it has been through. It
/// serialises with serde (JSON with `serde_json`'s `float_roundtrip` restores it exactly).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MillCheckpoint {
    /// Format tag, [`MillCheckpoint::FORMAT`].
    pub format: String,
    /// Step at which the shell was set turning (the end of settling).
    pub spin_up_step: u64,
    /// Step at which the warm-up ended (the first measuring window began).
    pub warmup_end_step: u64,
    /// Angular speed of the shell (rad/s).
    pub omega_rad_s: f64,
    /// Measuring windows run so far.
    pub windows: u32,
    /// Snapshots handed out so far ([`run_mill_from`], over all the runs that led to
    /// this state), so that a continued run numbers its snapshots on; `None` in checkpoints of
    /// versions that did not count them.
    #[serde(default)]
    pub snapshots: Option<u64>,
    /// The world.
    pub world: World,
}

impl MillCheckpoint {
    /// The format tag of this version.
    pub const FORMAT: &'static str = "comminute-mill-checkpoint-1";
}

impl MillSpec {
    /// The ball size distribution: `ball_sizes`, or the one size `ball_diameter_m`.
    pub fn ball_size_distribution(&self) -> Vec<BallSize> {
        if self.ball_sizes.is_empty() {
            vec![BallSize { diameter_m: self.ball_diameter_m, mass_fraction: 1.0 }]
        } else {
            self.ball_sizes.clone()
        }
    }

    /// The largest ball diameter (m).
    pub fn largest_ball_m(&self) -> f64 {
        self.ball_size_distribution().iter().fold(0.0, |m, b| m.max(b.diameter_m))
    }

    /// The smallest ball diameter (m).
    pub fn smallest_ball_m(&self) -> f64 {
        self.ball_size_distribution().iter().fold(f64::INFINITY, |m, b| m.min(b.diameter_m))
    }

    /// Solid volume of the charge (m^3): `J (1 - porosity) V_drum`, the full drum volume
    /// `pi D^2 L / 4` (lifters not subtracted).
    pub fn ball_volume_m3(&self) -> f64 {
        let v_drum = std::f64::consts::PI * (0.5 * self.diameter_m).powi(2) * self.length_m;
        self.filling * (1.0 - self.bed_porosity) * v_drum
    }

    /// The balls of each size (in the order of [`MillSpec::ball_size_distribution`]): the
    /// charge's solid volume `J (1 - porosity) V_drum` split by the mass fractions, each size's
    /// count rounded to the nearest, `n_i = round(w_i J (1 - porosity) V_drum / (pi d_i^3 / 6))`.
    /// Each size's mass is then within half a ball of its fraction of the charge (the total
    /// within half a ball per size); one size gives 467 balls for the lab mill. Errors: an
    /// invalid distribution ([`validate_ball_sizes`]) or a size that gets no ball.
    pub fn ball_counts(&self) -> Result<Vec<BallCount>> {
        let sizes = self.ball_size_distribution();
        validate_ball_sizes(&sizes)?;
        let v_total = self.ball_volume_m3();
        // The count before anything is allocated (a 1 mm ball in the lab mill gives millions).
        let estimate: f64 =
            sizes.iter().map(|b| b.mass_fraction * v_total / (std::f64::consts::PI / 6.0 * b.diameter_m.powi(3))).sum();
        crate::world::check_run_size(
            &format!(
                "the mill ({} x {} m, filling {}, balls of {:.4} .. {:.4} mm)",
                self.diameter_m,
                self.length_m,
                self.filling,
                1e3 * self.smallest_ball_m(),
                1e3 * self.largest_ball_m()
            ),
            estimate,
            self.allow_large,
            "use larger balls (ball_mm, --ball-mm), a lower filling or a smaller mill",
        )?;
        let mut counts = Vec::with_capacity(sizes.len());
        for b in &sizes {
            let v_ball = std::f64::consts::PI / 6.0 * b.diameter_m.powi(3);
            let n = (b.mass_fraction * v_total / v_ball).round();
            if n.is_nan() || n < 1.0 {
                return Err(invalid(format!(
                    "the filling holds no ball of {} mm at mass fraction {} ({:.3} balls): raise the filling or the fraction",
                    b.diameter_m * 1e3,
                    b.mass_fraction,
                    b.mass_fraction * v_total / v_ball
                )));
            }
            counts.push(BallCount {
                diameter_m: b.diameter_m,
                mass_fraction: b.mass_fraction,
                count: n as usize,
                actual_mass_fraction: 0.0,
            });
        }
        let total: f64 = counts.iter().map(|c| c.count as f64 * c.diameter_m.powi(3)).sum();
        for c in &mut counts {
            c.actual_mass_fraction = c.count as f64 * c.diameter_m.powi(3) / total;
        }
        Ok(counts)
    }

    /// Number of balls: the sum of [`MillSpec::ball_counts`] (`J (1 - porosity) V_drum / V_ball`
    /// rounded to the nearest for one size, lifters not subtracted: 467 for the lab mill); 0
    /// when the ball sizes are invalid ([`MillSpec::build`] reports why).
    pub fn ball_count(&self) -> usize {
        self.ball_counts().map_or(0, |c| c.iter().map(|b| b.count).sum())
    }

    /// Critical speed (rpm), M-32, with `d` the largest ball of the charge.
    pub fn critical_rpm(&self) -> f64 {
        42.3 / (self.diameter_m - self.largest_ball_m()).sqrt()
    }

    /// Shell angular speed (rad/s), positive about +y.
    pub fn omega(&self) -> f64 {
        self.speed_fraction * self.critical_rpm() * std::f64::consts::TAU / 60.0
    }

    /// The time step: given, or 20 % of the Rayleigh time of the smallest ball (M-37).
    pub fn time_step(&self) -> f64 {
        self.dt_s.unwrap_or_else(|| 0.2 * rayleigh_time(0.5 * self.smallest_ball_m(), &self.ball))
    }

    /// The steps of each phase of a run from the start, with [`MillSpec::time_step`].
    pub fn phases(&self) -> MillPhases {
        let dt = self.time_step();
        let rev_s = std::f64::consts::TAU / self.omega();
        MillPhases {
            settle: (self.settle_s / dt).ceil() as u64,
            warmup: (self.warmup_revolutions * rev_s / dt).ceil() as u64,
            measure: (self.measure_revolutions * rev_s / dt).ceil() as u64,
        }
    }

    /// [`MillSpec::phases`], refused when a phase is not finite or their sum is more than
    /// [`crate::world::MAX_STEPS`] steps (naming the key).
    pub fn checked_phases(&self) -> Result<MillPhases> {
        let dt = self.time_step();
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
                "dt_s (--dt-s) = {dt} s: the time step must be a positive, finite number of seconds"
            ))));
        }
        let rev_s = std::f64::consts::TAU / self.omega();
        let settle = crate::world::step_count("settle_s", self.settle_s, dt)?;
        let warmup = crate::world::step_count("warmup_revolutions", self.warmup_revolutions * rev_s, dt)?;
        let measure = crate::world::step_count("measure_revolutions", self.measure_revolutions * rev_s, dt)?;
        crate::world::step_count("the whole run", (settle + warmup + measure) as f64 * dt, dt)?;
        Ok(self.phases())
    }

    /// The analytic drum: the shell with end plates and the liner's bars (M-38). With a
    /// [`MillSpec::drum_mesh`], [`MillSpec::build`] uses the smooth drum of the same size
    /// without walls instead (see there).
    pub fn drum(&self) -> Result<Drum> {
        let drum = match self.liner.bars() {
            None => Drum::smooth(self.diameter_m, self.length_m),
            Some((count, bar)) => Drum::with_lifters(self.diameter_m, self.length_m, count, bar),
        }?;
        Ok(drum.periodic(self.periodic))
    }

    /// The world with the balls inserted in the lower part of the still drum, without overlap.
    ///
    /// The drum is the analytic one of [`MillSpec::drum`]; or, with a [`MillSpec::drum_mesh`],
    /// `Drum::smooth(diameter_m, length_m)` without walls carrying the mesh, which turns with it
    /// (its search grid rebuilt with cells of `0.4 d_max` reaching the largest ball radius,
    /// which changes no result).
    ///
    /// Insertion: a cubic lattice of spacing `1.05 d_max` (the largest ball) inside the shell
    /// less the lifter height (for a mesh: inside its inner radius about the axis, see
    /// [`mesh_inner_radius_m`], and the shell radius `diameter_m / 2` if that is smaller),
    /// filled from the lowest site (ties by x, then y). With a mix the
    /// sizes take the sites in an interleaved order (each next ball is of the size furthest
    /// behind its share of the balls so far, the largest size on ties), so that the bed does not
    /// start segregated. When that lattice has too few sites (a mix with many small balls), the
    /// balls are placed one by one in the same order at the lowest free position of a finer
    /// grid (spacing `max(0.525 d_min, 0.2625 d_max)`), keeping the lattice's gaps
    /// (`0.05 (d_i + d_j) / 2` between balls).
    ///
    /// Each ball starts with a small pseudo-random velocity, the same on every run (each
    /// component uniform within [`INSERTION_SPEED_M_S`], from a fixed seed). At rest, the balls
    /// of one column of the lattice (the same x and z in every y layer) would fall, land and
    /// move alike: in a drum whose walls do not depend on y (the analytic shell and lifters; the
    /// end plates are never reached while no force has a y component) every contact normal would
    /// stay in the x-z plane, and the charge would remain a stack of identical two-dimensional
    /// copies for the whole run, which fluctuates like a charge of one layer and can lock arches
    /// of balls between two lifters that turn with the drum under large forces (a triangle mesh
    /// breaks the symmetry by itself through its round-off).
    ///
    /// The world keeps its balls in a spatial order ([`World::sort_particles`](crate::world::WorldState::sort_particles)): a run renumbers
    /// them at its neighbour builds, and they keep their ids ([`World::id`](crate::world::WorldState::id): the order of
    /// insertion), by which collision events and [`World::indices_by_id`](crate::world::WorldState::indices_by_id) name them.
    pub fn build(&self) -> Result<World> {
        self.validate()?;
        let counts = self.ball_counts()?;
        let bb = PairParams::mix(
            &self.ball,
            &self.ball,
            self.restitution,
            self.mu_s,
            self.mu_r,
            NormalModel::HertzMindlin,
            self.rolling,
        )?;
        let bw = PairParams::mix(
            &self.ball,
            &self.wall,
            self.restitution,
            self.mu_s,
            self.mu_r,
            NormalModel::HertzMindlin,
            self.rolling,
        )?;
        let mut w = World::new(self.time_step(), bb, bw);
        w.set_threads(self.threads)?;
        match &self.drum_mesh {
            None => w.drum = Some(DrumState { drum: self.drum()?, theta: 0.0, omega: 0.0 }),
            Some(_) if self.periodic => {
                return Err(invalid(
                    "a periodic mill cannot have an STL drum (the mesh's open ends are edges, not a continuing \
                     shell): use the analytic drum"
                        .into(),
                ));
            }
            Some(mesh) => {
                self.check_drum_mesh(mesh)?;
                let drum = Drum::smooth(self.diameter_m, self.length_m)?.without_walls();
                w.drum = Some(DrumState { drum, theta: 0.0, omega: 0.0 });
                let d = self.largest_ball_m();
                w.meshes.push(MeshWall::rotating(mesh.clone().with_grid(0.4 * d, 0.5 * d)?));
            }
        }
        let order = insertion_order(&counts);
        let diameters: Vec<f64> = counts.iter().map(|c| c.diameter_m).collect();
        let n = order.len();
        let lifter_h = self.insertion_inset_m();
        let sites = self.lattice_sites();
        let placed: Vec<(DVec3, usize)> = if sites.len() >= n {
            sites.into_iter().zip(order.iter().copied()).collect()
        } else {
            self.dense_packing(&order, &diameters, lifter_h).ok_or_else(|| {
                let sizes: Vec<String> =
                    counts.iter().map(|c| format!("{} x {} mm", c.count, c.diameter_m * 1e3)).collect();
                DemError::Insertion(format!(
                    "{n} balls ({}) do not fit in the drum ({} sites on the lattice of the largest ball, and not \
                     packed densely either): lower the filling",
                    sizes.join(", "),
                    sites.len()
                ))
            })?
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(INSERTION_SEED);
        for (p, i) in placed {
            let mut u = || INSERTION_SPEED_M_S * (2.0 * rng.random::<f64>() - 1.0);
            let v = DVec3::new(u(), u(), u());
            w.add_sphere(p, v, 0.5 * diameters[i], self.ball.density_kg_m3, 0);
        }
        // The balls in a spatial order, renewed at neighbour builds: the threads' ranges stay
        // regions of the charge as it mixes.
        w.sort_particles = true;
        w.check_time_step_as(TimeStepKey::Seconds("dt_s (--dt-s)"))?;
        Ok(w)
    }

    /// Checks that a drum mesh is the size of this mill (within 5 %: its largest distance from
    /// the axis is `diameter_m / 2`, it spans `0 <= y <= length_m`), which catches an STL in mm
    /// read as metres.
    fn check_drum_mesh(&self, mesh: &TriMesh) -> Result<()> {
        let (lo, hi) = mesh.bounds();
        let r_out = mesh.vertices().iter().fold(0.0_f64, |m, v| m.max(v.x.hypot(v.z)));
        let (r, l) = (0.5 * self.diameter_m, self.length_m);
        let tol = 0.05;
        if (r_out - r).abs() > tol * r
            || lo.y > tol * l
            || hi.y < (1.0 - tol) * l
            || lo.y < -tol * l
            || hi.y > (1.0 + tol) * l
        {
            return Err(invalid(format!(
                "the drum mesh reaches {r_out} m from the axis and spans y = {} .. {} m, but the mill is {} m in \
                 diameter and {} m long (axis +y through the origin, from y = 0): check the mesh's frame and \
                 scale (m per STL unit)",
                lo.y, hi.y, self.diameter_m, self.length_m
            )));
        }
        Ok(())
    }

    /// How far inside the shell radius `diameter_m / 2` the balls are inserted (m): the lifter
    /// height of the analytic liner, or for a mesh drum `diameter_m / 2` less its inner radius
    /// ([`mesh_inner_radius_m`]), at least 0.
    pub(crate) fn insertion_inset_m(&self) -> f64 {
        match &self.drum_mesh {
            None => self.liner.lifter_height_m(),
            Some(mesh) => (0.5 * self.diameter_m - mesh_inner_radius_m(mesh, self.length_m)).max(0.0),
        }
    }

    /// The sites of the insertion lattice for the largest ball, lowest first.
    fn lattice_sites(&self) -> Vec<DVec3> {
        let d = self.largest_ball_m();
        let rmax = 0.5 * self.diameter_m - 0.5 * d - self.insertion_inset_m() - 0.1 * d;
        insertion_lattice(rmax, self.length_m, d)
    }

    /// Balls of the sizes `order` (indices into `diameters`), one by one at the lowest free
    /// site of a fine grid (z, then x, then y), each size resuming its search where the previous
    /// ball of that size stopped (a site that does not fit a size never fits it later). Sites
    /// are generated one z-layer at a time. `None` if a ball finds no site.
    fn dense_packing(&self, order: &[usize], diameters: &[f64], lifter_h: f64) -> Option<Vec<(DVec3, usize)>> {
        let d_min = diameters.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let d_max = diameters.iter().fold(0.0_f64, |a, &b| a.max(b));
        let h = (0.525 * d_min).max(0.2625 * d_max);
        let r_free = 0.5 * self.diameter_m - lifter_h - 0.1 * d_max;
        let r_sites = r_free - 0.5 * d_min;
        if r_sites <= 0.0 {
            return None;
        }
        let m = (r_sites / h).ceil() as i64;
        let y0 = 0.52 * d_min;
        let ny = ((self.length_m - y0) / h).floor() as i64 + 1;
        let layer = |iz: i64| -> Vec<DVec3> {
            let z = iz as f64 * h;
            let mut out = Vec::new();
            for ix in -m..=m {
                let x = ix as f64 * h;
                if x * x + z * z > r_sites * r_sites {
                    continue;
                }
                for iy in 0..ny {
                    out.push(DVec3::new(x, y0 + iy as f64 * h, z));
                }
            }
            out
        };
        let mut sites: Vec<DVec3> = Vec::new();
        let mut next_layer = -m;
        let cell = 1.05 * d_max;
        let key = |p: DVec3| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64, (p.z / cell).floor() as i64);
        let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> = std::collections::HashMap::new();
        let mut placed: Vec<(DVec3, usize)> = Vec::with_capacity(order.len());
        let mut ptr = vec![0usize; diameters.len()];
        for &i in order {
            let r = 0.5 * diameters[i];
            let lim = r_free - r;
            loop {
                while ptr[i] >= sites.len() {
                    if next_layer > m {
                        return None;
                    }
                    sites.extend(layer(next_layer));
                    next_layer += 1;
                }
                let p = sites[ptr[i]];
                let inside =
                    p.x * p.x + p.z * p.z <= lim * lim && p.y - r >= 0.02 * diameters[i] && p.y + r < self.length_m;
                let free = inside && {
                    let (kx, ky, kz) = key(p);
                    !(-1..=1).any(|a| {
                        (-1..=1).any(|b| {
                            (-1..=1).any(|c| {
                                grid.get(&(kx + a, ky + b, kz + c)).is_some_and(|v| {
                                    v.iter().any(|&k| {
                                        let (q, j) = placed[k];
                                        p.distance(q) < 1.05 * (r + 0.5 * diameters[j])
                                    })
                                })
                            })
                        })
                    })
                };
                if free {
                    grid.entry(key(p)).or_default().push(placed.len());
                    placed.push((p, i));
                    break;
                }
                ptr[i] += 1;
            }
        }
        Some(placed)
    }

    /// Checks that `cp` was written by a run of this mill (everything but the measuring window,
    /// the cut-off, the threads, and the settling and warm-up once they are done).
    fn check_checkpoint(&self, cp: &MillCheckpoint) -> Result<()> {
        if cp.format != MillCheckpoint::FORMAT {
            return Err(invalid(format!(
                "not a mill checkpoint of this version (format '{}', expected '{}')",
                cp.format,
                MillCheckpoint::FORMAT
            )));
        }
        let fresh = self.build()?;
        let w = &cp.world;
        let differs = |what: &str| {
            Err(invalid(format!(
                "the checkpoint was written for another mill: its {what} differs from this one's (resume with the \
                 same mill; only the measuring window, the cut-off and the threads may change)"
            )))
        };
        // The balls by id (a run renumbers them in a spatial order).
        let order = w.indices_by_id();
        let by_id = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        if w.len() != fresh.len() || by_id(&w.radius) != fresh.radius || by_id(&w.mass) != fresh.mass {
            return differs("ball charge");
        }
        match (&w.drum, &fresh.drum) {
            (Some(a), Some(b)) if a.drum == b.drum => {}
            _ => return differs("drum (diameter, length, liner or periodic axis)"),
        }
        if w.meshes != fresh.meshes {
            return differs("drum mesh (STL)");
        }
        if w.dt.to_bits() != fresh.dt.to_bits() {
            return differs("time step");
        }
        if w.ball_ball != fresh.ball_ball || w.ball_wall != fresh.ball_wall || w.gravity != fresh.gravity {
            return differs("contact parameters");
        }
        if cp.omega_rad_s.to_bits() != self.omega().to_bits() {
            return differs("speed");
        }
        if cp.warmup_end_step < cp.spin_up_step {
            return Err(invalid("corrupt mill checkpoint: the warm-up ends before the spin-up".into()));
        }
        Ok(())
    }
}

/// The inner radius of a mesh drum about its axis (+y through the origin, m): the smallest
/// distance from the axis to a triangle of the shell or the lifters, i.e. to a triangle whose
/// normal is more than 60 degrees from the axis (end plates excluded) and that reaches into the
/// charge's span `0 < y < length_m`; infinite for a mesh with no such triangle. The distance is
/// that of the triangle's projection on the xz-plane (0 when it covers the axis), so a flat facet
/// counts by its closest chord, not its vertices: a 48-facet cylinder of radius R gives
/// `R cos(3.75 deg)`, the reference lab drum (square lifters 10 mm high) `R - 10 mm`.
pub fn mesh_inner_radius_m(mesh: &TriMesh, length_m: f64) -> f64 {
    let v = mesh.vertices();
    let mut r_in = f64::INFINITY;
    for (k, t) in mesh.triangles().iter().enumerate() {
        if mesh.normal(k).y.abs() > 0.5 {
            continue;
        }
        let [a, b, c] = t.map(|i| v[i as usize]);
        if a.y.max(b.y).max(c.y) <= 0.0 || a.y.min(b.y).min(c.y) >= length_m {
            continue;
        }
        let p = [(a.x, a.z), (b.x, b.z), (c.x, c.z)];
        r_in = r_in.min(distance_to_origin_2d(p));
    }
    r_in
}

/// Distance from the origin to a triangle of the plane (possibly degenerate: a segment or a
/// point); 0 when the origin lies inside it.
fn distance_to_origin_2d(p: [(f64, f64); 3]) -> f64 {
    let cross = |a: (f64, f64), b: (f64, f64)| a.0 * b.1 - a.1 * b.0;
    let sides = [cross(p[0], p[1]), cross(p[1], p[2]), cross(p[2], p[0])];
    let area = sides.iter().sum::<f64>();
    if area != 0.0 && sides.iter().all(|&s| s * area >= 0.0) {
        return 0.0;
    }
    let segment = |a: (f64, f64), b: (f64, f64)| {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        let s = if len2 > 0.0 { (-(a.0 * dx + a.1 * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (a.0 + s * dx).hypot(a.1 + s * dy)
    };
    segment(p[0], p[1]).min(segment(p[1], p[2])).min(segment(p[2], p[0]))
}

/// The size (index into `counts`) of each ball in insertion order: each next ball is of the size
/// furthest behind its share of the balls so far (`(k + 1) n_i / N - placed_i`, in integers),
/// the largest ball on ties; one size gives all zeros.
fn insertion_order(counts: &[BallCount]) -> Vec<usize> {
    let n: u64 = counts.iter().map(|c| c.count as u64).sum();
    let mut rank: Vec<usize> = (0..counts.len()).collect();
    rank.sort_by(|&a, &b| counts[b].diameter_m.total_cmp(&counts[a].diameter_m));
    let mut placed = vec![0u64; counts.len()];
    let mut order = Vec::with_capacity(n as usize);
    for k in 0..n {
        let mut best = rank[0];
        let mut best_deficit = i128::MIN;
        for &i in &rank {
            let deficit = i128::from(k + 1) * counts[i].count as i128 - i128::from(placed[i]) * i128::from(n);
            if deficit > best_deficit {
                best_deficit = deficit;
                best = i;
            }
        }
        placed[best] += 1;
        order.push(best);
    }
    order
}

/// Runs the mill: settle, spin up to speed, warm up, measure. `progress` is told now and then
/// the fraction of the steps done, and may stop the run ([`crate::progress`]).
pub fn run_mill(spec: &MillSpec, progress: &mut dyn crate::Progress) -> Result<MillResult> {
    run_mill_from(spec, None, progress, None)
}

/// An observer of the measuring window: called with the world, may fail (e.g. a file writer).
pub type Snapshot<'a> = &'a mut dyn FnMut(&World) -> Result<()>;

/// [`run_mill`] that also hands the world to `snapshot` every `every_s` seconds of the
/// measuring window (for VTK output): `(every_s, snapshot)`.
pub fn run_mill_observed(
    spec: &MillSpec,
    progress: &mut dyn crate::Progress,
    snapshot: Option<(f64, Snapshot<'_>)>,
) -> Result<MillResult> {
    run_mill_from(spec, None, progress, snapshot)
}

/// Runs the mill from the start (`start = None`: settle, spin up, warm up, measure) or continues
/// a run from its checkpoint ([`MillResult::checkpoint`], e.g. serialised to JSON and read
/// back): the phases the checkpoint has been through are skipped (those it had not finished are
/// completed first, with its own step counters), and a further measuring window of
/// `spec.measure_revolutions` follows. A continued run follows exactly the trajectory of an
/// uninterrupted one: N steps, saved, restored and M more give bit for bit the state after N + M
/// steps in one go. The mill must be the one of the checkpoint (same drum, balls, contact
/// parameters, time step and speed; an error says which differs); the measuring window, the
/// cut-off, the threads and the snapshots may change. The result's spectrum, powers and
/// contacts are those of the new window only.
pub fn run_mill_from(
    spec: &MillSpec,
    start: Option<MillCheckpoint>,
    progress: &mut dyn crate::Progress,
    mut snapshot: Option<(f64, Snapshot<'_>)>,
) -> Result<MillResult> {
    let ball_sizes = spec.ball_counts()?;
    let phases = spec.checked_phases()?;
    let omega = spec.omega();
    let (mut w, spin_up_step, warmup_end_step, windows, resumed_at_s, snapshots_before) = match start {
        None => (spec.build()?, phases.settle, phases.settle + phases.warmup, 0, None, Some(0)),
        Some(cp) => {
            validate_mill_checkpoint(&cp, &phases)?;
            spec.check_checkpoint(&cp)?;
            let mut w = cp.world;
            w.set_threads(spec.threads)?;
            let t = w.time;
            (w, cp.spin_up_step, cp.warmup_end_step, cp.windows, Some(t), cp.snapshots)
        }
    };
    let mut snapshots = 0u64;
    let dt = w.dt;
    let settle_steps = spin_up_step.saturating_sub(w.steps);
    let warm_steps = warmup_end_step.saturating_sub(w.steps.max(spin_up_step));
    let measure_steps = phases.measure;
    let total = (settle_steps + warm_steps + measure_steps).max(1);
    // Steps are taken in chunks (the thread pool is entered once per chunk).
    const CHUNK: u64 = 128;
    let mut done = 0u64;
    let mut advance = |w: &mut World, n: u64, done: &mut u64| -> Result<()> {
        let mut left = n;
        while left > 0 {
            let k = left.min(CHUNK);
            w.run(k)?;
            left -= k;
            *done += k;
            crate::progress::report(progress, *done as f64 / total as f64)?;
        }
        Ok(())
    };
    advance(&mut w, settle_steps, &mut done)?;
    if let Some(d) = &mut w.drum {
        d.omega = omega;
    }
    let t_timed = Instant::now();
    let steps_timed_start = w.steps;
    advance(&mut w, warm_steps, &mut done)?;
    w.take_events();
    w.reset_totals();
    w.shell_histogram = Some(AngularHistogram::new(360)?);
    let window_start = w.time;
    let e_start = w.kinetic_energy() + w.potential_energy();
    let mut events: Vec<CollisionEvent> = Vec::new();
    // Snapshots after every `every` steps of the window (and at its start).
    let snap_every = snapshot.as_ref().map(|(s, _)| ((s / dt).round() as u64).max(1));
    let mut k = 0u64;
    while k < measure_steps {
        if let (Some(every), Some((_, f))) = (snap_every, snapshot.as_mut())
            && k.is_multiple_of(every)
        {
            f(&w)?;
            snapshots += 1;
        }
        let to_snap = snap_every.map_or(CHUNK, |e| e - k % e);
        let n = CHUNK.min(to_snap).min(measure_steps - k);
        advance(&mut w, n, &mut done)?;
        k += n;
        events.extend(w.take_events().into_iter().filter(|e| e.e_normal_j >= spec.cutoff_j * 1e-3));
    }
    events.extend(w.take_events());
    let wall_s = t_timed.elapsed().as_secs_f64();
    let e_end = w.kinetic_energy() + w.potential_energy();
    let timed_steps = w.steps - steps_timed_start;
    let window_end = w.time;
    let mut opts = SpectrumOptions::new(window_start, window_end + 0.5 * dt);
    opts.cutoff_j = spec.cutoff_j;
    let spectrum = Spectrum::from_events(&events, &opts)?;
    events.retain(|e| e.t_end_s >= window_start);
    let tot = w.totals;
    let power_torque = -(tot.drum_torque_integral / tot.time) * omega;
    let split = [tot.e_normal / tot.time, tot.e_tangential / tot.time, tot.e_rolling / tot.time];
    let power_diss = split.iter().sum::<f64>();
    let toe_shoulder = w.shell_histogram.as_ref().and_then(|h| h.smoothed(2).toe_shoulder(0.10));
    crate::progress::report(progress, 1.0)?;
    Ok(MillResult {
        n_balls: w.len(),
        ball_sizes,
        dt_s: dt,
        steps: w.steps,
        simulated_s: w.time,
        resumed_at_s,
        measured_s: window_end - window_start,
        wall_s,
        particle_steps_per_s: (w.len() as f64 * timed_steps as f64) / wall_s.max(1e-9),
        rpm: spec.speed_fraction * spec.critical_rpm(),
        omega_rad_s: omega,
        power_torque_w: power_torque,
        power_dissipation_w: power_diss,
        dissipation_split_w: split,
        power_relative_difference: (power_torque - power_diss) / power_torque,
        mechanical_energy_rate_w: (e_end - e_start) / (window_end - window_start),
        power_wall_work_w: tot.wall_work / tot.time,
        power_torque_no_rolling_reaction_w: -(tot.drum_torque_integral_no_rolling / tot.time) * omega,
        mean_contacts: [
            tot.pair_contact_steps as f64 / tot.steps as f64,
            tot.wall_contact_steps as f64 / tot.steps as f64,
        ],
        toe_shoulder_deg: toe_shoulder,
        spectrum,
        rolling_model: spec.rolling.name().to_string(),
        threads: w.threads(),
        events,
        checkpoint: MillCheckpoint {
            format: MillCheckpoint::FORMAT.to_string(),
            spin_up_step,
            warmup_end_step,
            omega_rad_s: omega,
            windows: windows + 1,
            snapshots: snapshots_before.map(|s| s + snapshots),
            world: w,
        },
    })
}

/// Sites of a cubic lattice of spacing `1.05 d` for spheres of diameter `d` in a drum of length
/// `length_m` along +y: centres within `r_max` of the axis and the sphere inside `0 < y < L`,
/// lowest first (ties broken by x then y, so the order is deterministic).
pub(crate) fn insertion_lattice(r_max: f64, length_m: f64, d: f64) -> Vec<DVec3> {
    let r = 0.5 * d;
    let s = 1.05 * d;
    let mut sites = Vec::new();
    let m = (r_max / s).ceil() as i64;
    let ny = ((length_m - d) / s).floor() as i64 + 1;
    for iz in -m..=m {
        for ix in -m..=m {
            let (x, z) = (ix as f64 * s, iz as f64 * s);
            if x * x + z * z > r_max * r_max {
                continue;
            }
            for iy in 0..ny {
                let y = r + 0.02 * d + iy as f64 * s;
                if y + r < length_m {
                    sites.push(DVec3::new(x, y, z));
                }
            }
        }
    }
    sites.sort_by(|a, b| a.z.total_cmp(&b.z).then(a.x.total_cmp(&b.x)).then(a.y.total_cmp(&b.y)));
    sites
}

/// Checks a mill checkpoint before it is continued: its world
/// ([`validate_world`](crate::checkpoint::validate_world)) and its phase counters against
/// themselves and against the `phases` of the mill that continues it (a counter beyond them would
/// run phases longer than the mill's; see [`crate::mill::run_mill_from`]).
pub(crate) fn validate_mill_checkpoint(cp: &MillCheckpoint, phases: &MillPhases) -> Result<()> {
    all_finite(cp, "")?;
    validate_world_at(&cp.world, "world")?;
    if cp.warmup_end_step < cp.spin_up_step {
        return Err(bad(format!(
            "warmup_end_step ({}) is before spin_up_step ({})",
            cp.warmup_end_step, cp.spin_up_step
        )));
    }
    let end = phases.settle.saturating_add(phases.warmup).max(cp.world.steps);
    if cp.warmup_end_step > end {
        return Err(bad(format!(
            "warmup_end_step ({}) is beyond both this mill's settling and warm-up ({} steps) and the checkpoint's \
             step ({})",
            cp.warmup_end_step,
            phases.settle.saturating_add(phases.warmup),
            cp.world.steps
        )));
    }
    if cp.world.drum.is_none() {
        return Err(bad("world.drum is missing: a mill checkpoint has a drum".into()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_mill_ball_count_and_time_step() {
        let s = MillSpec::default();
        assert_eq!(s.ball_count(), 467);
        assert!((s.critical_rpm() * 0.68 - 54.85).abs() < 0.01);
        assert!((s.omega() - 5.7440).abs() < 1e-3);
        let w = s.build().unwrap();
        assert_eq!(w.len(), 467);
        // No two balls overlap after insertion.
        for i in 0..w.len() {
            for j in i + 1..w.len() {
                assert!(w.pos[i].distance(w.pos[j]) >= 0.025);
            }
        }
        // The square liner is the 90-degree case of the general one.
        let general = MillSpec {
            liner: Liner::Lifters { count: 8, height_m: 0.010, top_width_m: 0.010, face_angle_deg: 90.0 },
            ..MillSpec::default()
        };
        assert_eq!(general.drum().unwrap(), s.drum().unwrap());
        assert_eq!(general.build().unwrap().pos, w.pos);
        assert_eq!(
            s.ball_counts().unwrap(),
            vec![BallCount { diameter_m: 0.025, mass_fraction: 1.0, count: 467, actual_mass_fraction: 1.0 }]
        );
    }

    #[test]
    fn balls_in_register_along_the_axis_are_inserted_moving_apart() {
        // Every (x, z) column of the insertion lattice holds a ball in each y layer (11 in the
        // lab mill). At rest, they would all move alike in the analytic drum, whose walls do not
        // depend on y (see MillSpec::build).
        let s = MillSpec::default();
        let w = s.build().unwrap();
        let n = w.len();
        let mut in_register = 0;
        for i in 0..n {
            assert!(w.vel[i].abs().max_element() <= INSERTION_SPEED_M_S);
            for j in i + 1..n {
                if (w.pos[i].x - w.pos[j].x).abs() < 1e-12 && (w.pos[i].z - w.pos[j].z).abs() < 1e-12 {
                    in_register += 1;
                    assert!(w.vel[i].distance(w.vel[j]) > 1e-4 * INSERTION_SPEED_M_S, "{i} and {j} move alike");
                }
            }
        }
        assert!(in_register > n, "{in_register}");
        // the same on every build
        let again = s.build().unwrap();
        assert_eq!((&again.pos, &again.vel), (&w.pos, &w.vel));
    }

    #[test]
    fn the_charge_in_the_analytic_drum_does_not_stay_two_dimensional() {
        // The lab mill's charge settling in the analytic drum: once on the bed, the balls touch
        // with normals off the x-z plane, which carry forces along the axis. With the balls
        // inserted at rest, every contact normal stayed exactly in the x-z plane (no force ever
        // had a y component) and the 11 y layers moved alike for the whole run.
        let s = MillSpec::default();
        let mut w = s.build().unwrap();
        w.run((0.15 / w.dt).ceil() as u64).unwrap();
        let n = w.len();
        let (mut touching, mut off_plane) = (0, 0);
        for i in 0..n {
            for j in i + 1..n {
                let d = w.pos[i] - w.pos[j];
                if d.length() < w.radius[i] + w.radius[j] {
                    touching += 1;
                    if d.y.abs() > 1e-3 * d.length() {
                        off_plane += 1;
                    }
                }
            }
        }
        assert!(touching > n / 2, "the bed has not formed: {touching} contacts");
        assert!(off_plane > touching / 2, "{off_plane} of {touching} contacts off the x-z plane");
    }

    fn mix(sizes: &[(f64, f64)]) -> Vec<BallSize> {
        sizes.iter().map(|&(d, f)| BallSize { diameter_m: d, mass_fraction: f }).collect()
    }

    #[test]
    fn two_size_mix_meets_the_mass_fractions_within_a_ball() {
        let spec = MillSpec { ball_sizes: mix(&[(0.030, 0.7), (0.020, 0.3)]), ..MillSpec::default() };
        let counts = spec.ball_counts().unwrap();
        let v = spec.ball_volume_m3();
        for c in &counts {
            let v_ball = std::f64::consts::PI / 6.0 * c.diameter_m.powi(3);
            // Within half a ball of the size's share of the charge volume.
            assert!((c.count as f64 * v_ball - c.mass_fraction * v).abs() <= 0.5 * v_ball, "{c:?}");
        }
        assert_eq!(counts.iter().map(|c| c.count).collect::<Vec<_>>(), vec![189, 273]);
        assert_eq!(spec.ball_count(), 462);
        assert!((spec.largest_ball_m() - 0.030).abs() < 1e-15 && (spec.smallest_ball_m() - 0.020).abs() < 1e-15);
        // The time step follows the smallest ball (M-37), the critical speed the largest (M-32).
        let small = MillSpec { ball_diameter_m: 0.020, ..MillSpec::default() };
        assert_eq!(spec.time_step(), small.time_step());
        let big = MillSpec { ball_diameter_m: 0.030, ..MillSpec::default() };
        assert_eq!(spec.omega(), big.omega());
        // J = 0.3 does not fit the lattice of the 30 mm ball (the fine grid packs it), J = 0.2
        // does: both are interleaved and free of overlaps.
        for (filling, n30, n20, lattice) in [(0.3, 189, 273, false), (0.2, 126, 182, true)] {
            let spec = MillSpec { filling, ..spec.clone() };
            assert_eq!(spec.lattice_sites().len() >= n30 + n20, lattice);
            let w = spec.build().unwrap();
            assert_eq!(w.len(), n30 + n20);
            let big = w.radius.iter().filter(|&&r| r == 0.015).count();
            assert_eq!((big, w.len() - big), (n30, n20));
            for i in 0..w.len() {
                for j in i + 1..w.len() {
                    assert!(w.pos[i].distance(w.pos[j]) >= 1.05 * (w.radius[i] + w.radius[j]) - 1e-12);
                }
            }
            // Not segregated: the lower half of the bed has the mix's share of 30 mm balls.
            let mut z: Vec<f64> = w.pos.iter().map(|p| p.z).collect();
            z.sort_by(f64::total_cmp);
            let z_mid = z[z.len() / 2];
            let low: Vec<usize> = (0..w.len()).filter(|&i| w.pos[i].z < z_mid).collect();
            let low30 = low.iter().filter(|&&i| w.radius[i] == 0.015).count();
            let share = (low30 as f64 / low.len() as f64) / (n30 as f64 / w.len() as f64);
            assert!((share - 1.0).abs() < 0.2, "J = {filling}: {low30} of {}", low.len());
        }
    }

    #[test]
    fn validate_names_the_key_of_every_invalid_field() {
        let lab = MillSpec::default();
        assert_eq!(lab.check_keys(), Ok(()));
        let soft = ElasticMaterial { young_pa: -1.0, ..ElasticMaterial::ct13_steel() };
        let cases: Vec<(MillSpec, &str, &str)> = vec![
            (MillSpec { diameter_m: 0.0, ..lab.clone() }, "diameter_m (--diameter-m) = 0", "positive"),
            (MillSpec { length_m: f64::NAN, ..lab.clone() }, "length_m (--length-m) = NaN", "positive"),
            (MillSpec { speed_fraction: 2.0, ..lab.clone() }, "speed_fraction (--speed-fraction) = 2", "(0, 2)"),
            (MillSpec { filling: 0.6, ..lab.clone() }, "ball_filling (--ball-filling) = 0.6", "(0, 0.6)"),
            (MillSpec { bed_porosity: 1.0, ..lab.clone() }, "bed_porosity (--bed-porosity) = 1", "[0, 1)"),
            (MillSpec { ball_diameter_m: 0.15, ..lab.clone() }, "ball_mm (--ball-mm) = 150", "half the mill diameter"),
            (
                MillSpec { ball_sizes: mix(&[(0.03, 0.5), (0.2, 0.5)]), ..lab.clone() },
                "ball_sizes_mm[1] (--ball-sizes-mm) = 200",
                "half the mill diameter",
            ),
            (
                MillSpec { ball_sizes: mix(&[(0.03, 0.5), (0.02, 0.4)]), ..lab.clone() },
                "ball_mass_fractions (--ball-mass-fractions) = [0.5, 0.4]",
                "sum to 0.9",
            ),
            (
                MillSpec { liner: Liner::SquareLifters { count: 0, height_m: 0.01, width_m: 0.01 }, ..lab.clone() },
                "lifters (--lifters) = 0",
                "at least one",
            ),
            (
                MillSpec { liner: Liner::SquareLifters { count: 8, height_m: -0.01, width_m: 0.01 }, ..lab.clone() },
                "lifter_height_mm (--lifter-height-mm) = -10",
                "positive",
            ),
            (
                MillSpec { liner: Liner::SquareLifters { count: 8, height_m: 0.01, width_m: 0.0 }, ..lab.clone() },
                "lifter_width_mm (--lifter-width-mm) = 0",
                "positive",
            ),
            (
                MillSpec {
                    liner: Liner::Lifters { count: 8, height_m: 0.01, top_width_m: 0.01, face_angle_deg: 95.0 },
                    ..lab.clone()
                },
                "lifter_face_angle_deg (--lifter-face-angle-deg) = 95",
                "(0, 90]",
            ),
            (MillSpec { ball: soft, ..lab.clone() }, "ball.young_gpa = -0.000000001", "positive"),
            (
                MillSpec { wall: ElasticMaterial { poisson: 0.7, ..ElasticMaterial::ct13_steel() }, ..lab.clone() },
                "wall.poisson = 0.7",
                "(-1, 0.5]",
            ),
            (MillSpec { restitution: 0.0, ..lab.clone() }, "restitution (--restitution) = 0", "(0, 1]"),
            (MillSpec { mu_s: -0.1, ..lab.clone() }, "mu_s (--mu-s) = -0.1", "[0, 10)"),
            (MillSpec { mu_r: 10.0, ..lab.clone() }, "mu_r (--mu-r) = 10", "[0, 10)"),
            (MillSpec { dt_s: Some(-1e-6), ..lab.clone() }, "dt_s (--dt-s) = -0.000001 s", "positive, finite"),
            (MillSpec { settle_s: -1.0, ..lab.clone() }, "settle_s (--settle-s) = -1", ">= 0"),
            (
                MillSpec { warmup_revolutions: f64::INFINITY, ..lab.clone() },
                "warmup_revolutions (--warmup-revolutions) = inf",
                ">= 0",
            ),
            (
                MillSpec { measure_revolutions: 0.0, ..lab.clone() },
                "measure_revolutions (--measure-revolutions) = 0",
                "positive",
            ),
            (MillSpec { cutoff_j: 0.0, ..lab.clone() }, "cutoff_j (--cutoff-j) = 0", "positive"),
            (MillSpec { threads: 0, ..lab.clone() }, "threads (--threads) = 0", "at least 1"),
        ];
        for (spec, key, why) in cases {
            let e = spec.build().unwrap_err().to_string();
            assert!(e.starts_with(key) && e.contains(why), "{key}: {e}");
            assert_eq!(spec.validate().unwrap_err().to_string(), e);
        }
        // The face angle of square bars is theirs (90 degrees); the lab mill's speed is in range.
        assert!(MillSpec { speed_fraction: 1.99, ..lab.clone() }.check_keys().is_ok());
        let e = MillSpec { periodic: true, drum_mesh: Some(cylinder_mesh(0.15, 0.3, 24)), ..lab }.check_keys();
        assert_eq!(e.unwrap_err().key, "periodic");
    }

    #[test]
    fn ball_size_errors_are_clear() {
        let bad = |sizes: &[(f64, f64)]| {
            MillSpec { ball_sizes: mix(sizes), ..MillSpec::default() }.build().unwrap_err().to_string()
        };
        assert!(bad(&[(0.03, 0.5), (0.02, 0.4)]).contains("sum to 0.9"), "{}", bad(&[(0.03, 0.5), (0.02, 0.4)]));
        assert!(bad(&[(0.03, 0.5 + 2e-9), (0.02, 0.5)]).contains("not normalised"));
        assert!(bad(&[(0.03, 1.2), (0.02, -0.2)]).contains("positive"));
        assert!(bad(&[(0.03, 0.5), (0.03, 0.5)]).contains("twice"));
        assert!(bad(&[(0.0, 0.5), (0.03, 0.5)]).contains("diameter"));
        assert!(bad(&[(0.03, 1.0 - 1e-7), (0.02, 1e-7)]).contains("no ball of 20 mm"));
        // Within the tolerance is fine, and the counts are those of the exact fractions.
        let ok = MillSpec { ball_sizes: mix(&[(0.03, 0.7 + 4e-10), (0.02, 0.3)]), ..MillSpec::default() };
        assert_eq!(ok.ball_count(), 462);
        assert_eq!(MillSpec { ball_sizes: mix(&[(0.03, 0.5)]), ..MillSpec::default() }.ball_count(), 0);
    }

    /// A closed cylinder of radius `r` and length `l` (axis +y from the origin): `n` flat facets
    /// (two triangles each, the facet vertices on the circle) and two end caps (fans from the
    /// axis), as an STL drum would have it.
    fn cylinder_mesh(r: f64, l: f64, n: usize) -> TriMesh {
        TriMesh::closed_cylinder(r, l, n).unwrap()
    }

    /// The small smooth mill of the STL tests: 0.15 m x 0.10 m, 20 mm balls of a soft steel
    /// (G = 0.1 GPa, so that the step is 10 times longer: 6e-5 s), J = 0.25 (64 balls).
    fn small_smooth_mill() -> MillSpec {
        let soft = ElasticMaterial::from_shear_modulus(1e8, 0.3, 7800.0);
        MillSpec {
            diameter_m: 0.15,
            length_m: 0.10,
            filling: 0.25,
            ball_diameter_m: 0.020,
            liner: Liner::Smooth,
            ball: soft,
            wall: soft,
            settle_s: 0.25,
            warmup_revolutions: 1.0,
            measure_revolutions: 3.0,
            ..MillSpec::default()
        }
    }

    #[test]
    fn skipping_the_wall_queries_of_particles_clear_of_the_walls_changes_nothing() {
        // The lab mill with its lifters, settling and then turning; the second world has a plane
        // far below the drum, which no ball reaches but which turns the skip off (every particle
        // is queried at every step). The trajectories must agree bit for bit.
        let spec = MillSpec { settle_s: 0.0, ..MillSpec::default() };
        let mut skipping = spec.build().unwrap();
        let mut querying = skipping.clone();
        querying.planes.push(crate::walls::Plane::new(DVec3::new(0.0, 0.0, -10.0), DVec3::Z).unwrap());
        for w in [&mut skipping, &mut querying] {
            w.run(15_000).unwrap();
            w.drum.as_mut().unwrap().omega = spec.omega();
            w.run(5_000).unwrap();
        }
        let clear = skipping.work.wall_clear.iter().filter(|&&c| c).count();
        assert!(clear > 100 && clear < skipping.len() - 50, "{clear} of {} balls clear of the walls", skipping.len());
        assert!(querying.work.wall_clear.is_empty());
        assert!(skipping.totals.wall_contact_steps > 500_000, "{}", skipping.totals.wall_contact_steps);
        assert_eq!(skipping.pos, querying.pos);
        assert_eq!(skipping.omega, querying.omega);
        assert_eq!(skipping.totals, querying.totals);
    }

    #[test]
    fn mesh_candidates_are_rebuilt_when_the_drum_has_turned_too_far() {
        let spec = MillSpec { settle_s: 0.0, drum_mesh: Some(cylinder_mesh(0.075, 0.10, 48)), ..small_smooth_mill() };
        let mut w = spec.build().unwrap();
        w.run(200).unwrap();
        assert!(w.work.mesh_candidates.built && w.work.mesh_candidates_fresh(&w.state));
        let built_at = w.work.mesh_candidates.theta;
        // Half the skin at the largest distance from the axis is the most the drum may turn.
        let turn = 0.5 * w.neighbour_skin() / w.work.mesh_candidates.r_max;
        w.drum.as_mut().unwrap().theta = built_at + 0.9 * turn;
        assert!(w.work.mesh_candidates_fresh(&w.state));
        w.drum.as_mut().unwrap().theta = built_at + 1.1 * turn;
        assert!(!w.work.mesh_candidates_fresh(&w.state));
        w.run(1).unwrap();
        assert!(w.work.mesh_candidates_fresh(&w.state));
        assert!(w.work.mesh_candidates.theta > built_at + turn);
    }

    #[test]
    fn mesh_candidates_are_kept_across_runs_until_the_walls_change() {
        let spec = MillSpec { settle_s: 0.0, drum_mesh: Some(cylinder_mesh(0.075, 0.10, 48)), ..small_smooth_mill() };
        let mut w = spec.build().unwrap();
        w.run(50).unwrap();
        let builds = w.work.mesh_candidates.builds;
        // A new run on the same walls keeps them (a mill advances in chunks, each a run).
        w.run(0).unwrap();
        assert_eq!(w.work.mesh_candidates.builds, builds);
        // A different mesh, a changed drum or a new radius rebuilds them.
        w.meshes[0].mesh = cylinder_mesh(0.075, 0.10, 96);
        w.run(0).unwrap();
        assert_eq!(w.work.mesh_candidates.builds, builds + 1);
        w.drum.as_mut().unwrap().drum.length_m *= 1.01;
        w.run(0).unwrap();
        assert_eq!(w.work.mesh_candidates.builds, builds + 2);
        w.radius[0] *= 0.99;
        w.run(0).unwrap();
        assert_eq!(w.work.mesh_candidates.builds, builds + 3);
        w.run(0).unwrap();
        assert_eq!(w.work.mesh_candidates.builds, builds + 3);
    }

    #[test]
    fn mesh_inner_radius_counts_facets_by_their_chords() {
        let m = cylinder_mesh(0.075, 0.10, 48);
        let expected = 0.075 * (std::f64::consts::PI / 48.0).cos();
        assert!((mesh_inner_radius_m(&m, 0.10) - expected).abs() < 1e-12);
        assert_eq!(distance_to_origin_2d([(-1.0, -1.0), (1.0, -1.0), (0.0, 1.0)]), 0.0);
        assert!((distance_to_origin_2d([(1.0, -1.0), (1.0, 1.0), (1.0, 1.0)]) - 1.0).abs() < 1e-15);
        // Balls inserted in the mesh drum stay clear of its facets.
        let spec = MillSpec { drum_mesh: Some(m), ..small_smooth_mill() };
        let w = spec.build().unwrap();
        assert_eq!(w.len(), spec.ball_count());
        assert!(w.drum.as_ref().is_some_and(|d| !d.drum.analytic_walls));
        assert_eq!(w.meshes.len(), 1);
        for (p, r) in w.pos.iter().zip(&w.radius) {
            assert!(p.x.hypot(p.z) + r < expected);
        }
        // A mesh of the wrong size (an STL in mm read as metres) is refused.
        let mm = MillSpec { drum_mesh: Some(cylinder_mesh(75.0, 100.0, 48)), ..small_smooth_mill() };
        assert!(mm.build().unwrap_err().to_string().contains("scale"));
        // The mesh drawn in the lab frame turns with the drum.
        let (v, t) = w.meshes[0].lab_triangles(std::f64::consts::FRAC_PI_2, 0.0);
        assert_eq!(t.len(), 4 * 48);
        let first = w.meshes[0].mesh.vertices()[t[0][0] as usize];
        let lab = to_lab(first, std::f64::consts::FRAC_PI_2);
        assert!(DVec3::from_array(v[t[0][0] as usize]).distance(lab) < 1e-15);
    }

    fn to_lab(p: DVec3, theta: f64) -> DVec3 {
        crate::walls::to_lab_frame(p, theta)
    }

    #[test]
    fn an_stl_drum_draws_the_power_of_the_analytic_drum() {
        // The same smooth mill on the analytic cylinder and on a 96-facet STL cylinder with end
        // caps, 1 revolution of warm-up and 3 measured (54,000 steps of 64 balls each). The
        // facets grip the charge a little more than the smooth cylinder: over 12 revolutions the
        // mesh draws +14 % with 48 facets, +4 % with 96 and +3 % with 192 (over 3 revolutions,
        // +5 % to +9 % with 96 facets for other seeds of the insertion velocities).
        let analytic = small_smooth_mill();
        let mut stl_bytes = Vec::new();
        let mesh = cylinder_mesh(0.075, 0.10, 96);
        let tris: Vec<stl_io::Triangle> = mesh
            .triangles()
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let v = |i: u32| {
                    let p = mesh.vertices()[i as usize] * 1e3;
                    stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32])
                };
                let n = mesh.normal(k);
                stl_io::Triangle {
                    normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]),
                    vertices: [v(t[0]), v(t[1]), v(t[2])],
                }
            })
            .collect();
        stl_io::write_stl(&mut stl_bytes, tris.iter()).unwrap();
        // Written in mm, read back with the scale 1e-3 m per unit.
        let from_stl = TriMesh::from_stl_bytes(&stl_bytes, 1e-3).unwrap();
        assert_eq!(from_stl.len(), 4 * 96);
        let stl = MillSpec { drum_mesh: Some(from_stl), ..analytic.clone() };
        let a = run_mill(&analytic, &mut |_| {}).unwrap();
        let b = run_mill(&stl, &mut |_| {}).unwrap();
        assert_eq!(a.n_balls, b.n_balls);
        let rel = (b.power_torque_w - a.power_torque_w) / a.power_torque_w;
        let rel_diss = (b.power_dissipation_w - a.power_dissipation_w) / a.power_dissipation_w;
        eprintln!(
            "analytic {:.3} W (dissipation {:.3} W), STL {:.3} W ({:.3} W): {:+.1} %, {:+.1} %; wall {:.2} s + {:.2} s",
            a.power_torque_w,
            a.power_dissipation_w,
            b.power_torque_w,
            b.power_dissipation_w,
            100.0 * rel,
            100.0 * rel_diss,
            a.wall_s,
            b.wall_s
        );
        assert!(a.power_torque_w > 0.0 && b.power_torque_w > 0.0);
        assert!(rel.abs() < 0.15, "STL power {} W vs analytic {} W", b.power_torque_w, a.power_torque_w);
        assert!(rel_diss.abs() < 0.15);
        // The balls stayed in the drum and touched the mesh.
        assert!(b.mean_contacts[1] > 1.0);
        let w = &b.checkpoint.world;
        assert!(w.pos.iter().all(|p| p.x.hypot(p.z) < 0.075 && p.y > 0.0 && p.y < 0.10));
    }

    #[test]
    fn a_run_on_an_stl_drum_resumes_exactly_from_its_checkpoint() {
        let base = MillSpec {
            drum_mesh: Some(cylinder_mesh(0.075, 0.10, 48)),
            settle_s: 0.01,
            warmup_revolutions: 0.01,
            ..small_smooth_mill()
        };
        let rev_steps = std::f64::consts::TAU / base.omega() / base.time_step();
        let half = 300.0;
        let once = MillSpec { measure_revolutions: (half - 0.25) / rev_steps, ..base.clone() };
        let twice = MillSpec { measure_revolutions: 2.0 * once.measure_revolutions, ..base.clone() };
        assert_eq!(2 * once.phases().measure, twice.phases().measure);
        let whole = run_mill(&twice, &mut |_| {}).unwrap();
        let first = run_mill(&once, &mut |_| {}).unwrap();
        let json = serde_json::to_string(&first.checkpoint).unwrap();
        let restored: MillCheckpoint = serde_json::from_str(&json).unwrap();
        assert_eq!(restored.world.meshes, first.checkpoint.world.meshes);
        let second = run_mill_from(&once, Some(restored.clone()), &mut |_| {}, None).unwrap();
        let (a, b) = (&whole.checkpoint.world, &second.checkpoint.world);
        assert_eq!(a.steps, b.steps);
        assert_eq!(a.pos, b.pos, "bit-identical positions");
        assert_eq!(a.vel, b.vel);
        assert_eq!(a.drum.as_ref().unwrap().theta.to_bits(), b.drum.as_ref().unwrap().theta.to_bits());
        // Another mesh, or the analytic drum, is not this checkpoint's mill.
        let other = MillSpec { drum_mesh: Some(cylinder_mesh(0.075, 0.10, 40)), ..once.clone() };
        let e = run_mill_from(&other, Some(restored.clone()), &mut |_| {}, None).unwrap_err().to_string();
        assert!(e.contains("drum mesh"), "{e}");
        let analytic = MillSpec { drum_mesh: None, ..once };
        let e = run_mill_from(&analytic, Some(restored), &mut |_| {}, None).unwrap_err().to_string();
        assert!(e.contains("drum"), "{e}");
    }

    #[test]
    fn a_mix_with_many_small_balls_is_packed_densely() {
        // 40/30/20 mm at J = 0.3: 3.7 times as many lattice sites of the 40 mm ball as a 40 mm
        // charge would need, more than the drum holds; the fine grid packs them.
        let spec = MillSpec {
            ball_sizes: mix(&[(0.040, 0.3), (0.030, 0.4), (0.020, 0.3)]),
            liner: Liner::Lifters { count: 8, height_m: 0.010, top_width_m: 0.010, face_angle_deg: 60.0 },
            ..MillSpec::default()
        };
        let w = spec.build().unwrap();
        assert_eq!(w.len(), spec.ball_count());
        let drum = &w.drum.as_ref().unwrap().drum;
        for i in 0..w.len() {
            let p = w.pos[i];
            assert!(p.x.hypot(p.z) + w.radius[i] < drum.radius_m - 0.010);
            assert!(p.y - w.radius[i] > 0.0 && p.y + w.radius[i] < drum.length_m);
            for j in i + 1..w.len() {
                assert!(p.distance(w.pos[j]) >= 1.05 * (w.radius[i] + w.radius[j]) - 1e-12);
            }
        }
        // Too full a drum is an insertion error, not a panic.
        let full = MillSpec { filling: 0.59, ..spec };
        assert!(matches!(full.build(), Err(DemError::Insertion(_))));
    }

    #[test]
    fn a_periodic_mill_has_no_end_plates_and_balls_cross_the_slice_boundary() {
        use crate::events::CollisionKind;
        use crate::walls::{WALL_END_Y0, WALL_END_YL};
        // The small smooth mill with friction-carrying lifters, so that the charge mixes along
        // the axis.
        let base = MillSpec {
            liner: Liner::SquareLifters { count: 6, height_m: 0.008, width_m: 0.008 },
            settle_s: 0.15,
            ..small_smooth_mill()
        };
        let run = |spec: &MillSpec| {
            let mut w = spec.build().unwrap();
            assert_eq!(w.period_y(), spec.periodic.then_some(spec.length_m));
            // The lattice is symmetric along the axis: give the balls axial speeds, or nothing
            // would move along it.
            for (k, v) in w.vel.iter_mut().enumerate() {
                v.y = if k % 2 == 0 { 0.4 } else { -0.3 };
            }
            w.run(spec.phases().settle).unwrap();
            w.drum.as_mut().unwrap().omega = spec.omega();
            let (mut end_events, mut wraps, mut events) = (0, 0, 0);
            let l = spec.length_m;
            let mut last_y = vec![0.0; w.len()];
            for (i, p) in w.pos.iter().enumerate() {
                last_y[w.id(i) as usize] = p.y;
            }
            for chunk in 0..200 {
                if chunk == 60 {
                    w.reset_totals();
                }
                w.run(50).unwrap();
                for e in w.take_events() {
                    events += 1;
                    if e.kind == CollisionKind::BallWall && (e.j == WALL_END_Y0 || e.j == WALL_END_YL) {
                        end_events += 1;
                    }
                }
                // By id: the mill renumbers its balls in a spatial order.
                for (i, p) in w.pos.iter().enumerate() {
                    let y = &mut last_y[w.id(i) as usize];
                    wraps += usize::from((p.y - *y).abs() > 0.5 * l);
                    *y = p.y;
                    let skin = 0.2 * 0.010;
                    assert!(p.y > -0.5 * skin - 1e-12 && p.y < l + 0.5 * skin + 1e-12 || !spec.periodic, "y = {}", p.y);
                }
            }
            let tot = w.totals;
            let omega = spec.omega();
            let torque_w = -tot.drum_torque_integral * omega / tot.time;
            let dissipation_w = (tot.e_normal + tot.e_tangential + tot.e_rolling) / tot.time;
            (end_events, wraps, events, torque_w, dissipation_w)
        };
        let closed = run(&base);
        let periodic = MillSpec { periodic: true, ..base.clone() };
        let open = run(&periodic);
        eprintln!("end plates: {closed:?}; periodic: {open:?}");
        assert!(closed.0 > 100, "the closed mill's balls touch its end plates: {closed:?}");
        assert_eq!(closed.1, 0);
        assert_eq!(open.0, 0, "no end-plate contacts in the periodic mill");
        assert!(open.1 >= 1, "balls cross the slice boundary: {open:?}");
        assert!(open.2 > 1000);
        // The power balance (shell torque against dissipation, M-39) holds in the periodic
        // mill as in the closed one (this small mill's balance is a few % off at 6e-5 s).
        for (name, (_, _, _, torque_w, dissipation_w)) in [("closed", closed), ("periodic", open)] {
            let rel = (torque_w - dissipation_w) / dissipation_w;
            eprintln!("{name}: torque {torque_w:.4} W, dissipation {dissipation_w:.4} W ({:+.2} %)", 100.0 * rel);
            assert!(torque_w > 1.0 && rel.abs() < 0.06, "{name}: {rel}");
        }
    }
}
