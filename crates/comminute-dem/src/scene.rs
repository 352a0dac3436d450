//! Free-form scenes: listed particles with positions and velocities, planes, one particle
//! material and one wall material, run for a given time (verification cases such as a two-ball
//! collision or a ball dropped on a plane, and later drop-weight tests).

use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use crate::contact::{ElasticMaterial, NormalModel, PairParams, RollingModel, rayleigh_time};
use crate::error::{DemError, Result};
use crate::events::CollisionEvent;
use crate::spectrum::{Spectrum, SpectrumOptions};
use crate::walls::Plane;
use crate::world::World;

/// One particle of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParticleSpec {
    /// Centre (m).
    pub position_m: DVec3,
    /// Velocity (m/s).
    pub velocity_m_s: DVec3,
    /// Angular velocity (rad/s).
    pub omega_rad_s: DVec3,
    /// Radius (m).
    pub radius_m: f64,
}

/// A free-form scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneSpec {
    /// Particles.
    pub particles: Vec<ParticleSpec>,
    /// Fixed or translating planes.
    pub planes: Vec<Plane>,
    /// Particle material.
    pub particle_material: ElasticMaterial,
    /// Wall material.
    pub wall_material: ElasticMaterial,
    /// Coefficient of restitution (all pairs).
    pub restitution: f64,
    /// Static friction.
    pub mu_s: f64,
    /// Rolling friction.
    pub mu_r: f64,
    /// Normal contact law.
    pub normal: NormalModel,
    /// Rolling friction model.
    pub rolling: RollingModel,
    /// Clip the normal force at zero (LIGGGHTS' `limitForce`).
    pub clip_normal: bool,
    /// Gravity (m/s2).
    pub gravity: DVec3,
    /// Time step (s); `None` = `dt_fraction` of the Rayleigh time of the smallest particle.
    pub dt_s: Option<f64>,
    /// Fraction of the Rayleigh time when `dt_s` is `None`.
    pub dt_fraction: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Start of the measuring window (s); events ending after it count.
    pub measure_from_s: f64,
    /// Spectrum cut-off (J).
    pub cutoff_j: f64,
    /// Threads of the force computation.
    pub threads: usize,
}

/// What a scene run gives.
#[derive(Debug, Clone, Serialize)]
pub struct SceneResult {
    /// Time step (s).
    pub dt_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Wall-clock time of the run (s).
    pub wall_s: f64,
    /// Particle-steps per second.
    pub particle_steps_per_s: f64,
    /// Threads used.
    pub threads: usize,
    /// Kinetic energy at the start and at the end (J).
    pub kinetic_energy_j: [f64; 2],
    /// Potential energy (gravity) at the start and at the end (J).
    pub potential_energy_j: [f64; 2],
    /// Energy dissipated over the whole run: normal, tangential, rolling (J).
    pub dissipated_j: [f64; 3],
    /// Final positions (m).
    pub positions_m: Vec<DVec3>,
    /// Final velocities (m/s).
    pub velocities_m_s: Vec<DVec3>,
    /// Final angular velocities (rad/s).
    pub omega_rad_s: Vec<DVec3>,
    /// Spectrum of the events that ended in the window.
    pub spectrum: Spectrum,
    /// All collision events of the run.
    #[serde(skip)]
    pub events: Vec<CollisionEvent>,
    /// The world at the end (a checkpoint to continue from, see [`run_scene_from`]).
    #[serde(skip)]
    pub world: World,
}

impl SceneSpec {
    /// The world of the scene at t = 0.
    pub fn build(&self) -> Result<World> {
        if self.particles.is_empty() {
            return Err(DemError::Insertion("a scene needs at least one particle".into()));
        }
        let mix = |b: &ElasticMaterial| -> Result<PairParams> {
            let mut p = PairParams::mix(
                &self.particle_material,
                b,
                self.restitution,
                self.mu_s,
                self.mu_r,
                self.normal,
                self.rolling,
            )?;
            p.clip_normal = self.clip_normal;
            Ok(p)
        };
        let bb = mix(&self.particle_material)?;
        let bw = mix(&self.wall_material)?;
        let r_min = self.particles.iter().map(|p| p.radius_m).fold(f64::INFINITY, f64::min);
        let dt = match self.dt_s {
            Some(dt) => comminute_core::error::positive("time step dt_s", dt)?,
            None => {
                comminute_core::error::positive("dt_fraction", self.dt_fraction)?;
                self.dt_fraction * rayleigh_time(r_min, &self.particle_material)
            }
        };
        comminute_core::error::positive("duration_s", self.duration_s)?;
        let mut w = World::new(dt, bb, bw);
        w.set_threads(self.threads)?;
        w.gravity = self.gravity;
        for (k, p) in self.particles.iter().enumerate() {
            if !(p.position_m.is_finite() && p.velocity_m_s.is_finite() && p.omega_rad_s.is_finite()) {
                return Err(DemError::Insertion(format!("particle {}: non-finite position or velocity", k + 1)));
            }
            comminute_core::error::positive(&format!("particle {} radius", k + 1), p.radius_m)?;
            let i = w.add_sphere(p.position_m, p.velocity_m_s, p.radius_m, self.particle_material.density_kg_m3, 0);
            w.omega[i] = p.omega_rad_s;
        }
        for i in 0..self.particles.len() {
            for j in i + 1..self.particles.len() {
                let (a, b) = (&self.particles[i], &self.particles[j]);
                if a.position_m.distance(b.position_m) < 0.9 * (a.radius_m + b.radius_m) {
                    return Err(DemError::Insertion(format!(
                        "particles {} and {} overlap by more than 10 % of their radii",
                        i + 1,
                        j + 1
                    )));
                }
            }
        }
        w.planes = self.planes.clone();
        Ok(w)
    }
}

/// Runs a scene; `progress` gets the fraction done.
pub fn run_scene(spec: &SceneSpec, progress: &mut dyn FnMut(f64)) -> Result<SceneResult> {
    run_scene_from(spec, None, progress)
}

/// Runs a scene for `spec.duration_s` from `start` (a world saved at the end of an earlier run,
/// e.g. [`SceneResult::world`] serialised and read back) or, when `None`, from the scene's
/// initial state. A resumed run continues exactly the trajectory of an uninterrupted one; its
/// measuring window starts at `max(spec.measure_from_s, start time)`.
pub fn run_scene_from(spec: &SceneSpec, start: Option<World>, progress: &mut dyn FnMut(f64)) -> Result<SceneResult> {
    let mut w = match start {
        Some(mut w) => {
            w.set_threads(spec.threads)?;
            w
        }
        None => spec.build()?,
    };
    let t_begin = w.time;
    // Whole steps covering the duration (a duration that is a whole number of steps up to
    // rounding gives exactly that number).
    let steps = (spec.duration_s / w.dt * (1.0 - 1e-12)).ceil() as u64;
    comminute_core::error::positive("duration_s", spec.duration_s)?;
    let ke0 = w.kinetic_energy();
    let pe0 = w.potential_energy();
    let t0 = Instant::now();
    let mut events = Vec::new();
    let mut done = 0;
    while done < steps {
        let k = (steps - done).min(256);
        w.run(k)?;
        done += k;
        events.extend(w.take_events());
        progress(done as f64 / steps as f64);
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let mut opts = SpectrumOptions::new(spec.measure_from_s.max(t_begin), w.time + 0.5 * w.dt);
    opts.cutoff_j = spec.cutoff_j;
    let spectrum = Spectrum::from_events(&events, &opts)?;
    let tot = w.totals;
    Ok(SceneResult {
        dt_s: w.dt,
        steps: w.steps,
        simulated_s: w.time,
        wall_s,
        particle_steps_per_s: (w.len() as f64 * steps as f64) / wall_s.max(1e-12),
        threads: w.threads(),
        kinetic_energy_j: [ke0, w.kinetic_energy()],
        potential_energy_j: [pe0, w.potential_energy()],
        dissipated_j: [tot.e_normal, tot.e_tangential, tot.e_rolling],
        positions_m: w.pos.clone(),
        velocities_m_s: w.vel.clone(),
        omega_rad_s: w.omega.clone(),
        spectrum,
        events,
        world: w,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_balls(v: f64, e: f64) -> SceneSpec {
        let r = 0.0125;
        SceneSpec {
            particles: vec![
                ParticleSpec {
                    position_m: DVec3::new(-0.013, 0.0, 0.0),
                    velocity_m_s: DVec3::new(v, 0.0, 0.0),
                    omega_rad_s: DVec3::ZERO,
                    radius_m: r,
                },
                ParticleSpec {
                    position_m: DVec3::new(0.013, 0.0, 0.0),
                    velocity_m_s: DVec3::new(-v, 0.0, 0.0),
                    omega_rad_s: DVec3::ZERO,
                    radius_m: r,
                },
            ],
            planes: Vec::new(),
            particle_material: ElasticMaterial::ct13_steel(),
            wall_material: ElasticMaterial::ct13_steel(),
            restitution: e,
            mu_s: 0.0,
            mu_r: 0.0,
            normal: NormalModel::HertzMindlin,
            rolling: RollingModel::None,
            clip_normal: false,
            gravity: DVec3::ZERO,
            dt_s: Some(1.5e-6),
            dt_fraction: 0.2,
            duration_s: 2e-3,
            measure_from_s: 0.0,
            cutoff_j: 1e-9,
            threads: 1,
        }
    }

    #[test]
    fn two_ball_scene_rebounds_with_the_restitution_and_logs_the_loss() {
        let r = run_scene(&two_balls(0.5, 0.35), &mut |_| {}).unwrap();
        let rebound = r.velocities_m_s[1].x - r.velocities_m_s[0].x;
        assert!((rebound / 1.0 / 0.35 - 1.0).abs() < 0.01, "{rebound}");
        assert_eq!(r.events.len(), 1);
        let lost = r.kinetic_energy_j[0] - r.kinetic_energy_j[1];
        assert!((r.events[0].e_normal_j / lost - 1.0).abs() < 0.01);
        assert!((r.dissipated_j[0] / lost - 1.0).abs() < 0.01);
        assert_eq!(r.spectrum.ball_ball.events, 1);
    }

    #[test]
    fn overlapping_or_empty_scenes_are_errors() {
        let mut s = two_balls(0.5, 0.35);
        s.particles[1].position_m.x = -0.012;
        assert!(matches!(s.build(), Err(DemError::Insertion(_))));
        s.particles.clear();
        assert!(s.build().is_err());
    }
}
