//! Batch grinding in a ball mill with an ore charge that breaks in the DEM (MODELS.md section 7):
//! balls plus ore particles of a feed size distribution, the product size distribution over
//! time from the particles and the fines tally.
//!
//! The balls are inserted as for [`MillSpec`] (material 0); the ore (material 1) on a lattice of
//! the free space between and above them, the coarsest particles on the lowest sites. The ore mass follows the powder
//! filling `U`, the fraction of the ball bed's voids at rest that the ore bed fills (at the ball
//! bed's porosity): `m_ore = U J eps V_drum (1 - eps) rho_ore`. The shell turns at speed from
//! the start (no settling phase: the ore falls into the tumbling charge), and time zero is the
//! feed. The time step is the smaller of the mill's and `dt_fraction` of the Rayleigh time of
//! the smallest progeny (the cut-off size), since progeny down to it are simulated.
//!
//! The drum is the analytic one, with end plates or periodic along its axis
//! ([`MillSpec::periodic`]: the ore is placed clear of the balls' nearest images too, and the
//! breakage rules see the partners through the slice's boundary), or a triangle mesh
//! ([`MillSpec::drum_mesh`]: the ore is placed inside the mesh's inner radius less a ball
//! radius). Every feed site is also kept clear of the walls.
//!
//! The energy split between ore and steel follows the compliances of the contact materials:
//! when the moduli are softened for speed (as the CT13 steel's 10 GPa shear modulus is), keep
//! the ore's and the steel's in their real ratio.

use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::breakage::{BreakageSpec, OreProduct, OreSpec, T10Energy};
use crate::checkpoint::{all_finite, bad, validate_world_at};
use crate::contact::{ElasticMaterial, NormalModel, PairParams, compliance_share, rayleigh_time};
use crate::error::{DemError, Result};
use crate::events::{CollisionEvent, CollisionKind};
use crate::mill::MillSpec;
use crate::neighbor::nearest_image;
use crate::walls::WallContacts;
use crate::world::{TimeStepKey, World};

/// The ore charge of a mill.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OreCharge {
    /// How the ore breaks.
    pub ore: OreSpec,
    /// Its contact material (density included).
    pub elastic: ElasticMaterial,
    /// Restitution of ore against ore, and against steel (balls and walls).
    pub restitution_ore_ore: f64,
    /// Restitution of ore against steel.
    pub restitution_ore_steel: f64,
    /// Static friction of the ore's contacts.
    pub mu_s: f64,
    /// Rolling friction of the ore's contacts.
    pub mu_r: f64,
    /// Feed sizes (m): particles of these diameters.
    pub feed_sizes_m: Vec<f64>,
    /// Mass fraction of each feed size (sums to 1).
    pub feed_mass_fractions: Vec<f64>,
    /// Powder filling `U` (fraction of the ball bed's voids filled by the ore bed).
    pub powder_filling: f64,
    /// Progeny finer than this are tallied as fines (m).
    pub cutoff_diameter_m: f64,
    /// Progeny classes per octave.
    pub classes_per_octave: usize,
    /// Placement tries per progeny.
    pub placement_tries: usize,
    /// Seed of strengths and progeny.
    pub seed: u64,
    /// Energy of the t10 evaluation.
    pub t10_energy: T10Energy,
}

/// A batch-grinding run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OreMillSpec {
    /// The mill and its balls (its settling, warm-up and measuring times are not used).
    pub mill: MillSpec,
    /// The ore.
    pub charge: OreCharge,
    /// Grinding time (s).
    pub grind_s: f64,
    /// Interval between product samples (s).
    pub sample_every_s: f64,
    /// Sieves of the product size distribution (m).
    pub sieves_m: Vec<f64>,
    /// Fraction of the Rayleigh time of the cut-off size for the time step.
    pub dt_fraction: f64,
}

/// The charge at one sampling time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OreMillSample {
    /// Time (s).
    pub time_s: f64,
    /// Product size distribution.
    pub product: OreProduct,
    /// Particles in the world (balls + ore).
    pub particles: usize,
    /// Breakage events so far.
    pub breakage_events: usize,
    /// Particle-steps per second over the window ending here.
    pub particle_steps_per_s: f64,
}

/// What a batch-grinding run gives.
#[derive(Debug, Clone, Serialize)]
pub struct OreMillResult {
    /// Balls.
    pub n_balls: usize,
    /// Ore particles of the feed.
    pub n_feed_particles: usize,
    /// Ore mass (kg).
    pub ore_mass_kg: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// Steps.
    pub steps: u64,
    /// Wall-clock time (s).
    pub wall_s: f64,
    /// Wall-clock time spent replacing broken particles (s).
    pub breakage_wall_s: f64,
    /// The samples, the feed first.
    pub samples: Vec<OreMillSample>,
    /// Mean shell-torque power over the run (W).
    pub power_torque_w: f64,
    /// Breakage events.
    pub breakage_events: usize,
    /// Specific energies of the breaking impacts (J/kg), in order.
    pub breaking_energies_j_kg: Vec<f64>,
    /// Collision events between balls and between balls and walls (the media's spectrum, for a
    /// population balance of the same mill).
    #[serde(skip)]
    pub media_events: Vec<CollisionEvent>,
    /// The world at the end.
    #[serde(skip)]
    pub world: World,
    /// Simulated time at which this run continued from a checkpoint (s), `None` for a run from
    /// the feed.
    pub resumed_at_s: Option<f64>,
}

impl OreMillResult {
    /// The state at the end of the run, to continue the grind with [`run_ore_mill_from`].
    pub fn checkpoint(&self) -> OreMillCheckpoint {
        OreMillCheckpoint {
            format: OreMillCheckpoint::FORMAT.to_string(),
            n_balls: self.n_balls,
            n_feed_particles: self.n_feed_particles,
            ore_mass_kg: self.ore_mass_kg,
            samples: self.samples.clone(),
            media_events: self.media_events.clone(),
            world: self.world.clone(),
        }
    }
}

/// The state of a batch grind at the end of a run, to continue it (see [`run_ore_mill_from`]):
/// the world (particles, contacts, breakage state with every particle's strength and damage,
/// fines tally, totals), the product samples so far and the media's collision events, so that
/// the continued run reports the whole grind from the feed. It serialises with serde (JSON
/// with `serde_json`'s `float_roundtrip` restores it exactly).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OreMillCheckpoint {
    /// Format tag, [`OreMillCheckpoint::FORMAT`].
    pub format: String,
    /// Balls (the particles of the first ids, [`World::id`](crate::world::WorldState::id)).
    pub n_balls: usize,
    /// Ore particles of the feed.
    pub n_feed_particles: usize,
    /// Ore mass of the feed (kg).
    pub ore_mass_kg: f64,
    /// The product samples so far, the feed first.
    pub samples: Vec<OreMillSample>,
    /// The media's collision events so far.
    pub media_events: Vec<CollisionEvent>,
    /// The world.
    pub world: World,
}

impl OreMillCheckpoint {
    /// The format tag of this version.
    pub const FORMAT: &'static str = "comminute-ore-mill-checkpoint-1";
}

fn invalid(m: String) -> DemError {
    DemError::Invalid(comminute_core::CoreError::InsufficientData(m))
}

impl OreMillSpec {
    /// Checks the inputs.
    pub fn validate(&self) -> Result<()> {
        use comminute_core::error::positive;
        let c = &self.charge;
        positive("grinding time (s)", self.grind_s)?;
        positive("sampling interval (s)", self.sample_every_s)?;
        positive("dt_fraction", self.dt_fraction)?;
        positive("powder filling U", c.powder_filling)?;
        positive("progeny cut-off diameter (m)", c.cutoff_diameter_m)?;
        if c.feed_sizes_m.is_empty() || c.feed_sizes_m.len() != c.feed_mass_fractions.len() {
            return Err(invalid("the ore feed needs as many mass fractions as sizes (at least one)".into()));
        }
        for (&d, &f) in c.feed_sizes_m.iter().zip(&c.feed_mass_fractions) {
            positive("feed size (m)", d)?;
            if !(f.is_finite() && f >= 0.0) {
                return Err(invalid(format!("feed mass fraction {f} of size {d} m must be finite and >= 0")));
            }
        }
        let s: f64 = c.feed_mass_fractions.iter().sum();
        if (s - 1.0).abs() > 1e-6 {
            return Err(invalid(format!("the feed mass fractions sum to {s}, not 1")));
        }
        if self.sieves_m.is_empty() {
            return Err(invalid("the product needs at least one sieve".into()));
        }
        for &x in &self.sieves_m {
            positive("sieve size (m)", x)?;
        }
        for (name, e) in [("ore-ore", c.restitution_ore_ore), ("ore-steel", c.restitution_ore_steel)] {
            if !(e > 0.0 && e <= 1.0) {
                return Err(invalid(format!("restitution {name} must be in (0, 1], not {e}")));
            }
        }
        Ok(())
    }

    /// The world at time zero: balls, ore feed, breakage enabled, the shell at speed.
    pub fn build(&self) -> Result<(World, usize, usize)> {
        self.validate()?;
        let c = &self.charge;
        let m = &self.mill;
        let mut w = m.build()?;
        let n_balls = w.len();
        let r_ball = w.radius.iter().fold(0.0_f64, |a, &r| a.max(r));
        let mix = |a: &ElasticMaterial, b: &ElasticMaterial, e: f64, mu_s: f64, mu_r: f64| {
            PairParams::mix(a, b, e, mu_s, mu_r, NormalModel::HertzMindlin, m.rolling)
        };
        let bb = mix(&m.ball, &m.ball, m.restitution, m.mu_s, m.mu_r)?;
        let bw = mix(&m.ball, &m.wall, m.restitution, m.mu_s, m.mu_r)?;
        let ob = mix(&c.elastic, &m.ball, c.restitution_ore_steel, c.mu_s, c.mu_r)?;
        let oo = mix(&c.elastic, &c.elastic, c.restitution_ore_ore, c.mu_s, c.mu_r)?;
        let ow = mix(&c.elastic, &m.wall, c.restitution_ore_steel, c.mu_s, c.mu_r)?;
        // Ore particle counts per size from the ore mass.
        let v_drum = std::f64::consts::PI * (0.5 * m.diameter_m).powi(2) * m.length_m;
        let eps = m.bed_porosity;
        let ore_mass = c.powder_filling * m.filling * eps * v_drum * (1.0 - eps) * c.elastic.density_kg_m3;
        // The particle count before anything is allocated: the feed, and the lattice its
        // largest size is inserted on.
        let mp_of = |d: f64| c.elastic.density_kg_m3 * std::f64::consts::PI / 6.0 * d.powi(3);
        let n_feed: f64 =
            c.feed_sizes_m.iter().zip(&c.feed_mass_fractions).map(|(&d, &f)| (f * ore_mass / mp_of(d)).round()).sum();
        let d_largest = c.feed_sizes_m.iter().fold(0.0_f64, |a, &b| a.max(b));
        let n_sites = v_drum / (1.05 * d_largest).powi(3);
        crate::world::check_run_size(
            &format!(
                "the ore charge ({ore_mass:.3} kg of feed sizes {:?} m, and its insertion lattice)",
                c.feed_sizes_m
            ),
            n_balls as f64 + n_feed.max(n_sites),
            m.allow_large,
            "use coarser feed sizes, a lower powder filling or a smaller mill",
        )?;
        let mut feed: Vec<f64> = Vec::new();
        for (&d, &f) in c.feed_sizes_m.iter().zip(&c.feed_mass_fractions) {
            let mp = c.elastic.density_kg_m3 * std::f64::consts::PI / 6.0 * d.powi(3);
            let k = (f * ore_mass / mp).round() as usize;
            feed.extend(std::iter::repeat_n(d, k));
        }
        if feed.is_empty() {
            return Err(invalid(format!(
                "the ore charge ({:.3} kg) holds no particle of the feed sizes: raise the powder filling",
                ore_mass
            )));
        }
        feed.sort_by(|a, b| b.total_cmp(a));
        // A lattice over the shell's interior (analytic lifters kept clear by one ball radius, a
        // mesh drum's liner by its inner radius and one ball radius), minus the sites that would
        // touch a ball or a wall: the lowest free sites are filled first, so the ore starts in the
        // ball bed's voids and above it.
        let d_max = feed[0];
        let inset = if m.drum_mesh.is_some() { m.insertion_inset_m() } else { 0.0 };
        let r_in = 0.5 * m.diameter_m - inset - r_ball - 0.5 * d_max;
        let clear = r_ball + 0.5 * d_max + 0.02 * d_max;
        let mut walls = WallContacts::default();
        let mut clear_of_walls = |p: DVec3| {
            w.wall_contacts_at(p, 0.5 * d_max * 1.02, &mut walls);
            walls.is_empty()
        };
        // In a periodic drum a ball near one end of the slice is near a site at the other.
        let period = w.period_y();
        let apart = |b: DVec3, p: DVec3| nearest_image(b - p, period).length_squared() > clear * clear;
        let sites: Vec<DVec3> = crate::mill::insertion_lattice(r_in, m.length_m, d_max)
            .into_iter()
            .filter(|p| w.pos[..n_balls].iter().all(|b| apart(*b, *p)))
            .filter(|p| clear_of_walls(*p))
            .collect();
        if sites.len() < feed.len() {
            return Err(DemError::Insertion(format!(
                "{} ore particles do not fit between and above the balls ({} sites): lower the powder filling",
                feed.len(),
                sites.len()
            )));
        }
        for (p, &d) in sites.into_iter().zip(&feed) {
            w.add_sphere(p, DVec3::ZERO, 0.5 * d, c.elastic.density_kg_m3, 1);
        }
        w.set_materials(vec![vec![bb, ob], vec![ob, oo]], vec![bw, ow])?;
        let share = compliance_share(&c.elastic, &m.ball);
        let mut ore = c.ore.clone();
        ore.material.density_kg_m3 = c.elastic.density_kg_m3;
        w.enable_breakage(BreakageSpec {
            ores: vec![None, Some(ore)],
            share: vec![vec![0.5, 1.0 - share], vec![share, 0.5]],
            wall_share: vec![compliance_share(&m.ball, &m.wall), compliance_share(&c.elastic, &m.wall)],
            cutoff_diameter_m: c.cutoff_diameter_m,
            classes_per_octave: c.classes_per_octave,
            placement_tries: c.placement_tries,
            seed: c.seed,
            t10_energy: c.t10_energy,
        })?;
        w.dt = w.dt.min(self.dt_fraction * rayleigh_time(0.5 * c.cutoff_diameter_m, &c.elastic));
        if let Some(ds) = &mut w.drum {
            ds.omega = m.omega();
        }
        w.check_time_step_as(if w.dt < m.time_step() {
            TimeStepKey::Fraction("dt_fraction", self.dt_fraction)
        } else {
            TimeStepKey::Seconds("dt_s (--dt-s)")
        })?;
        Ok((w, n_balls, feed.len()))
    }
}

/// Runs a batch grind; `progress` gets the fraction done.
pub fn run_ore_mill(spec: &OreMillSpec, progress: &mut dyn crate::Progress) -> Result<OreMillResult> {
    run_ore_mill_observed(spec, progress, &mut |_| Ok(()))
}

/// [`run_ore_mill`] with an observer called with the world at every sampling time, the feed
/// first (e.g. to write snapshots); its error stops the run.
pub fn run_ore_mill_observed(
    spec: &OreMillSpec,
    progress: &mut dyn crate::Progress,
    observer: &mut dyn FnMut(&World) -> Result<()>,
) -> Result<OreMillResult> {
    run_ore_mill_from(spec, None, progress, observer)
}

/// Runs a batch grind from the feed (`start = None`, as [`run_ore_mill_observed`]) or continues
/// one from its checkpoint ([`OreMillResult::checkpoint`]) for `spec.grind_s` more: samples every
/// `spec.sample_every_s` from the checkpoint's time on (the observer is not called at the
/// checkpoint itself, which the earlier run has seen), and the result covers the whole grind
/// (its samples, events and shell power from the feed). A continued run follows exactly the
/// trajectory of an uninterrupted one. The spec must be the checkpoint's, but for the grinding
/// time, the sampling interval and the threads (an error says what differs).
pub fn run_ore_mill_from(
    spec: &OreMillSpec,
    start: Option<OreMillCheckpoint>,
    progress: &mut dyn crate::Progress,
    observer: &mut dyn FnMut(&World) -> Result<()>,
) -> Result<OreMillResult> {
    let resumed_at_s = start.as_ref().map(|cp| cp.world.time);
    let (mut w, n_balls, n_feed, ore_mass, mut samples, mut media_events) = match start {
        None => {
            let (w, n_balls, n_feed) = spec.build()?;
            observer(&w)?;
            let feed = w.ore_product(&spec.sieves_m)?;
            let ore_mass = feed.particle_mass_kg;
            let first = OreMillSample {
                time_s: 0.0,
                product: feed,
                particles: w.len(),
                breakage_events: 0,
                particle_steps_per_s: 0.0,
            };
            (w, n_balls, n_feed, ore_mass, vec![first], Vec::new())
        }
        Some(cp) => {
            validate_ore_mill_checkpoint(&cp)?;
            check_checkpoint(spec, &cp)?;
            let mut w = cp.world;
            w.set_threads(spec.mill.threads)?;
            (w, cp.n_balls, cp.n_feed_particles, cp.ore_mass_kg, cp.samples, cp.media_events)
        }
    };
    let dt = w.dt;
    // Whole steps covering the grind (a time that is a whole number of steps up to rounding
    // gives exactly that number); sample k at the step nearest to k intervals, the last at the end.
    let total_steps = crate::world::step_count("grind_s", spec.grind_s, dt)?;
    // (A mark closer than half an interval to the end is dropped: the end is sampled anyway.)
    let every = spec.sample_every_s / dt;
    let mut marks: Vec<u64> = (1..)
        .map(|k| (k as f64 * every).round() as u64)
        .take_while(|&m| (m as f64) < total_steps as f64 - 0.5 * every)
        .filter(|&m| m > 0)
        .collect();
    marks.dedup();
    marks.push(total_steps);
    let t0 = Instant::now();
    let mut done = 0;
    if resumed_at_s.is_none() {
        w.reset_totals();
    }
    let keep = |e: &CollisionEvent| {
        (e.i as usize) < n_balls && (e.kind == CollisionKind::BallWall || (e.j as usize) < n_balls)
    };
    for &target in &marks {
        let (mut p_steps, tw) = (0.0, Instant::now());
        while done < target {
            let k = (target - done).min(64);
            p_steps += (w.len() as u64 * k) as f64;
            w.run(k)?;
            done += k;
            media_events.extend(w.take_events().into_iter().filter(keep));
        }
        samples.push(OreMillSample {
            time_s: w.time,
            product: w.ore_product(&spec.sieves_m)?,
            particles: w.len(),
            breakage_events: w.breakage_records().len(),
            particle_steps_per_s: p_steps / tw.elapsed().as_secs_f64().max(1e-12),
        });
        observer(&w)?;
        crate::progress::report(progress, done as f64 / total_steps as f64)?;
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let tot = w.totals;
    let omega = w.drum.as_ref().map_or(0.0, |d| d.omega);
    Ok(OreMillResult {
        n_balls,
        n_feed_particles: n_feed,
        ore_mass_kg: ore_mass,
        dt_s: dt,
        steps: w.steps,
        wall_s,
        breakage_wall_s: w.breakage_counts().map_or(0.0, |c| c.apply_s),
        samples,
        power_torque_w: -tot.drum_torque_integral / tot.time.max(1e-300) * omega,
        breakage_events: w.breakage_records().len(),
        breaking_energies_j_kg: w.breakage_records().iter().map(|r| r.specific_energy_j_kg).collect(),
        media_events,
        world: w,
        resumed_at_s,
    })
}

/// Checks that a checkpoint is of this batch grind (see [`run_ore_mill_from`]).
fn check_checkpoint(spec: &OreMillSpec, cp: &OreMillCheckpoint) -> Result<()> {
    if cp.format != OreMillCheckpoint::FORMAT {
        return Err(invalid(format!(
            "not an ore-mill checkpoint of this version (format '{}', expected '{}')",
            cp.format,
            OreMillCheckpoint::FORMAT
        )));
    }
    let (fresh, n_balls, n_feed) = spec.build()?;
    let w = &cp.world;
    let differs = |what: &str| {
        Err(invalid(format!(
            "the checkpoint was written for another grind: its {what} differs from this one's (resume with the same \
             mill and ore; only the grinding time, the sampling interval and the threads may change)"
        )))
    };
    // The balls are the particles of the first ids (the mill renumbers its particles).
    let balls: Vec<f64> = w.indices_by_id().iter().take(n_balls).map(|&i| w.radius[i]).collect();
    if cp.n_balls != n_balls || balls[..] != fresh.radius[..n_balls] {
        return differs("ball charge");
    }
    if cp.n_feed_particles != n_feed || cp.samples.first().map(|s| s.product.particle_mass_kg) != Some(cp.ore_mass_kg) {
        return differs("ore feed");
    }
    match (&w.drum, &fresh.drum) {
        (Some(a), Some(b)) if a.drum == b.drum && a.omega.to_bits() == b.omega.to_bits() => {}
        _ => return differs("drum or speed"),
    }
    if w.dt.to_bits() != fresh.dt.to_bits() {
        return differs("time step");
    }
    if w.materials != fresh.materials {
        return differs("contact parameters");
    }
    let spec_of = |w: &World| w.breakage.as_ref().map(|b| b.spec.clone());
    if spec_of(w) != spec_of(&fresh) {
        return differs("ore (breakage parameters, seed or cut-off)");
    }
    if cp.samples.last().is_some_and(|s| s.product.sieves_m != spec.sieves_m) {
        return differs("sieves");
    }
    Ok(())
}

/// Checks an ore-mill checkpoint before it is continued: its world
/// ([`validate_world`](crate::checkpoint::validate_world)), that the balls and the feed are within
/// the particles ever added, the samples.
pub(crate) fn validate_ore_mill_checkpoint(cp: &OreMillCheckpoint) -> Result<()> {
    all_finite(cp, "")?;
    let w = &cp.world;
    validate_world_at(w, "world")?;
    if cp.n_balls > w.len() {
        return Err(bad(format!("n_balls is {}, but world.pos has {} particles", cp.n_balls, w.len())));
    }
    if w.breakage.is_none() {
        return Err(bad("world.breakage is missing: an ore-mill checkpoint has breakage".into()));
    }
    if w.drum.is_none() {
        return Err(bad("world.drum is missing: a mill checkpoint has a drum".into()));
    }
    if cp.samples.is_empty() {
        return Err(bad("samples is empty: an ore-mill checkpoint has the feed's sample at least".into()));
    }
    if cp.ore_mass_kg < 0.0 {
        return Err(bad(format!("ore_mass_kg is {}, below zero", cp.ore_mass_kg)));
    }
    for (k, s) in cp.samples.iter().enumerate() {
        if s.product.passing.len() != s.product.sieves_m.len() {
            return Err(bad(format!(
                "samples[{k}].product.passing has {} entries, samples[{k}].product.sieves_m {}",
                s.product.passing.len(),
                s.product.sieves_m.len()
            )));
        }
    }
    Ok(())
}
