//! A tumbling mill from its parameters (M-38): ball count from the filling, insertion without
//! overlap, settling in the still drum, warm-up and a measuring window, with the collision
//! energy spectrum (M-39), the mill power two ways and the charge's toe and shoulder.

use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use crate::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel, rayleigh_time};
use crate::error::{DemError, Result};
use crate::events::CollisionEvent;
use crate::spectrum::{AngularHistogram, Spectrum, SpectrumOptions};
use crate::walls::Drum;
use crate::world::{DrumState, World};

/// Shell liner profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Liner {
    /// No lifters.
    Smooth,
    /// Rectangular bars along the full length, the first at +x.
    SquareLifters {
        /// Number of bars.
        count: usize,
        /// Height (m).
        height_m: f64,
        /// Width (m).
        width_m: f64,
    },
}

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
    /// Ball diameter (m).
    pub ball_diameter_m: f64,
    /// Liner profile.
    pub liner: Liner,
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
    /// Time step (s); `None` = 20 % of the Rayleigh time of the balls.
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
            liner: Liner::SquareLifters { count: 8, height_m: 0.010, width_m: 0.010 },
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
        }
    }
}

/// What a mill run measured.
#[derive(Debug, Clone, Serialize)]
pub struct MillResult {
    /// Balls in the mill.
    pub n_balls: usize,
    /// Time step (s).
    pub dt_s: f64,
    /// Steps taken in total (settling, warm-up, measurement).
    pub steps: u64,
    /// Simulated time in total (s).
    pub simulated_s: f64,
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
}

impl MillSpec {
    /// Number of balls: `J (1 - porosity) V_drum / V_ball`, rounded to the nearest, lifters not
    /// subtracted (467 for the lab mill).
    pub fn ball_count(&self) -> usize {
        let v_drum = std::f64::consts::PI * (0.5 * self.diameter_m).powi(2) * self.length_m;
        let v_ball = std::f64::consts::PI / 6.0 * self.ball_diameter_m.powi(3);
        (self.filling * (1.0 - self.bed_porosity) * v_drum / v_ball).round() as usize
    }

    /// Critical speed (rpm), M-32.
    pub fn critical_rpm(&self) -> f64 {
        42.3 / (self.diameter_m - self.ball_diameter_m).sqrt()
    }

    /// Shell angular speed (rad/s), positive about +y.
    pub fn omega(&self) -> f64 {
        self.speed_fraction * self.critical_rpm() * std::f64::consts::TAU / 60.0
    }

    /// The time step: given, or 20 % of the Rayleigh time.
    pub fn time_step(&self) -> f64 {
        self.dt_s.unwrap_or_else(|| 0.2 * rayleigh_time(0.5 * self.ball_diameter_m, &self.ball))
    }

    fn drum(&self) -> Result<Drum> {
        match self.liner {
            Liner::Smooth => Drum::smooth(self.diameter_m, self.length_m),
            Liner::SquareLifters { count, height_m, width_m } => {
                Drum::with_square_lifters(self.diameter_m, self.length_m, count, height_m, width_m)
            }
        }
    }

    /// The world with the balls inserted on a lattice in the lower part of the still drum.
    pub fn build(&self) -> Result<World> {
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
        w.drum = Some(DrumState { drum: self.drum()?, theta: 0.0, omega: 0.0 });
        let n = self.ball_count();
        let d = self.ball_diameter_m;
        let r = 0.5 * d;
        let lifter_h = match self.liner {
            Liner::Smooth => 0.0,
            Liner::SquareLifters { height_m, .. } => height_m,
        };
        let rmax = 0.5 * self.diameter_m - r - lifter_h - 0.1 * d;
        let s = 1.05 * d;
        let mut sites = Vec::new();
        let m = (rmax / s).ceil() as i64;
        let ny = ((self.length_m - d) / s).floor() as i64 + 1;
        for iz in -m..=m {
            for ix in -m..=m {
                let (x, z) = (ix as f64 * s, iz as f64 * s);
                if x * x + z * z > rmax * rmax {
                    continue;
                }
                for iy in 0..ny {
                    let y = r + 0.02 * d + iy as f64 * s;
                    if y + r < self.length_m {
                        sites.push(DVec3::new(x, y, z));
                    }
                }
            }
        }
        if sites.len() < n {
            return Err(DemError::Insertion(format!(
                "{n} balls of {} mm do not fit on the insertion lattice ({} sites): lower the filling",
                d * 1e3,
                sites.len()
            )));
        }
        // Lowest sites first; ties broken by x then y so the order is deterministic.
        sites.sort_by(|a, b| a.z.total_cmp(&b.z).then(a.x.total_cmp(&b.x)).then(a.y.total_cmp(&b.y)));
        for p in sites.into_iter().take(n) {
            w.add_sphere(p, DVec3::ZERO, r, self.ball.density_kg_m3, 0);
        }
        Ok(w)
    }
}

/// Runs the mill: settle, spin up to speed, warm up, measure. `progress(fraction)` is called
/// now and then with the fraction of the steps done.
pub fn run_mill(spec: &MillSpec, progress: &mut dyn FnMut(f64)) -> Result<MillResult> {
    run_mill_observed(spec, progress, None)
}

/// An observer of the measuring window: called with the world, may fail (e.g. a file writer).
pub type Snapshot<'a> = &'a mut dyn FnMut(&World) -> Result<()>;

/// [`run_mill`] that also hands the world to `snapshot` every `every_s` seconds of the
/// measuring window (for VTK output): `(every_s, snapshot)`.
pub fn run_mill_observed(
    spec: &MillSpec,
    progress: &mut dyn FnMut(f64),
    mut snapshot: Option<(f64, Snapshot<'_>)>,
) -> Result<MillResult> {
    let mut w = spec.build()?;
    let dt = w.dt;
    let omega = spec.omega();
    let rev_s = std::f64::consts::TAU / omega;
    let settle_steps = (spec.settle_s / dt).ceil() as u64;
    let warm_steps = (spec.warmup_revolutions * rev_s / dt).ceil() as u64;
    let measure_steps = (spec.measure_revolutions * rev_s / dt).ceil() as u64;
    let total = settle_steps + warm_steps + measure_steps;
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
            progress(*done as f64 / total as f64);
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
    progress(1.0);
    Ok(MillResult {
        n_balls: w.len(),
        dt_s: dt,
        steps: w.steps,
        simulated_s: w.time,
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
    })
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
    }
}
