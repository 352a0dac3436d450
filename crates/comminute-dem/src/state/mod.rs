//! The simulated state of a DEM world ([`WorldState`]: what a checkpoint holds), its contact
//! bookkeeping and the checks of a run's inputs (bodies, time step against the critical one,
//! initial overlaps, run sizes). The time step itself is in `step/`; [`crate::world::World`]
//! pairs the state with the step's workspace.

use glam::DVec3;

mod breakage;

pub(crate) use crate::limits::short_num;
pub use crate::limits::{BYTES_PER_PARTICLE, MAX_PARTICLES, MAX_STEPS, check_run_size, step_count};
pub(crate) use crate::neighbor::reorder;

use crate::contact::{ContactForces, ContactHistory, PairParams};
use crate::error::{DemError, Result};
use crate::events::{CollisionEvent, CollisionKind};
use crate::mesh::{MESH_WALL_ID_BASE, MeshWall, add_mesh_contacts};
use crate::neighbor::{Pair, build_pairs_periodic};
use crate::walls::{Drum, DrumPose, Plane, WALL_END_Y0, WALL_END_YL, WallContacts};

/// Most simultaneous wall contacts tracked per particle.
pub const MAX_WALL_CONTACTS: usize = 6;

/// Bookkeeping of one contact while it lasts.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Contact {
    pub(crate) active: bool,
    /// The pair overlapped when one of them was born from a breakage: no forces until the two
    /// first separate (see [`crate::breakage`]).
    #[serde(default)]
    pub(crate) excluded: bool,
    pub(crate) history: ContactHistory,
    pub(crate) e_normal: f64,
    pub(crate) e_tangential: f64,
    pub(crate) e_loading: f64,
    pub(crate) max_overlap: f64,
    pub(crate) impact_speed: f64,
    pub(crate) t_start: f64,
    /// Rolling torques on i and j of this step, and the spin of the wall (for walls), whose work
    /// is booked after the second half kick, at the end-of-step spins.
    pub(crate) tau_i: DVec3,
    pub(crate) tau_j: DVec3,
    pub(crate) wall_spin: DVec3,
}

impl Contact {
    pub(crate) fn begin(&mut self, t: f64, approach: f64) {
        *self = Contact { active: true, t_start: t, impact_speed: approach.max(0.0), ..Contact::default() };
    }

    /// `approach_speed` is the normal approach speed at the end of the step (the work a force
    /// evaluated in this step does over the kicks it acts in is its product with the end-of-step
    /// velocity, as for the damping powers).
    pub(crate) fn accumulate(&mut self, f: &ContactForces, overlap: f64, approach_speed: f64, dt: f64) {
        if approach_speed > 0.0 {
            self.e_loading += f.fn_total.max(0.0) * approach_speed * dt;
        }
        self.e_normal += f.power_normal_w * dt;
        self.e_tangential += f.power_tangential_w * dt;
        self.max_overlap = self.max_overlap.max(overlap);
    }

    /// The contact's [`PAIR_ACTIVE`] and [`PAIR_EXCLUDED`] bits (`World::pair_flags`).
    pub(crate) fn flags(&self) -> u8 {
        (u8::from(self.active) * PAIR_ACTIVE) | (u8::from(self.excluded) * PAIR_EXCLUDED)
    }

    /// The same contact seen from the other particle (the pair's order swapped).
    pub(crate) fn flipped(&self) -> Self {
        let history = ContactHistory { xi: -self.history.xi, rolling_torque: -self.history.rolling_torque };
        Contact { history, tau_i: self.tau_j, tau_j: self.tau_i, ..*self }
    }

    pub(crate) fn event(&self, kind: CollisionKind, i: u32, j: u32, t_end: f64) -> CollisionEvent {
        CollisionEvent {
            kind,
            i,
            j,
            t_start_s: self.t_start,
            t_end_s: t_end,
            e_normal_j: self.e_normal,
            e_tangential_j: self.e_tangential,
            max_overlap_m: self.max_overlap,
            impact_speed_m_s: self.impact_speed,
            e_loading_j: self.e_loading,
        }
    }
}

#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub(crate) struct WallSlot {
    pub(crate) wall_id: u32,
    pub(crate) contact: Contact,
}

pub(crate) const FREE: u32 = u32::MAX;

/// `World::pair_flags`: the pair's contact is active.
pub(crate) const PAIR_ACTIVE: u8 = 1;
/// `World::pair_flags`: the pair is excluded (see [`Contact::excluded`]).
pub(crate) const PAIR_EXCLUDED: u8 = 2;

impl Default for WallSlot {
    fn default() -> Self {
        Self { wall_id: FREE, contact: Contact::default() }
    }
}

/// Contact parameters of every pair of particle materials and of each material against the
/// walls, mixed once up front.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct MaterialTable {
    pub(crate) n: usize,
    /// `pair[mi * n + mj]`, symmetric.
    pub(crate) pair: Vec<PairParams>,
    /// `wall[mi]`.
    pub(crate) wall: Vec<PairParams>,
}

/// The parameters of a particle pair (materials `mi`, `mj`).
#[inline]
pub(crate) fn pair_params<'a>(
    table: &'a Option<MaterialTable>,
    default: &'a PairParams,
    mi: u32,
    mj: u32,
) -> &'a PairParams {
    match table {
        Some(t) => &t.pair[mi as usize * t.n + mj as usize],
        None => default,
    }
}

/// The parameters of a particle (material `mi`) against the walls.
#[inline]
pub(crate) fn wall_params<'a>(table: &'a Option<MaterialTable>, default: &'a PairParams, mi: u32) -> &'a PairParams {
    match table {
        Some(t) => &t.wall[mi as usize],
        None => default,
    }
}

/// A rotating drum and its angle.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DrumState {
    /// The geometry.
    pub drum: Drum,
    /// Angle of the drum frame about +y (rad).
    pub theta: f64,
    /// Angular speed about +y (rad/s).
    pub omega: f64,
}

/// Running totals over a measuring window.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Totals {
    /// Integral of the torque of the particles on the drum about +y over time (N m s).
    pub drum_torque_integral: f64,
    /// The same without the reaction of the rolling-friction torques (what LIGGGHTS' mesh
    /// stress reports) (N m s).
    pub drum_torque_integral_no_rolling: f64,
    /// Energy dissipated by normal damping (J).
    pub e_normal: f64,
    /// Energy dissipated by tangential damping and sliding (J).
    pub e_tangential: f64,
    /// Energy dissipated by rolling friction (J).
    pub e_rolling: f64,
    /// Work done on the balls by the moving walls, `sum F . v_wall dt` (J): equals the torque
    /// power integral when the torque is consistent.
    pub wall_work: f64,
    /// Time covered (s).
    pub time: f64,
    /// Sum over steps of the number of ball-ball contacts (for the mean).
    pub pair_contact_steps: u64,
    /// Sum over steps of the number of ball-wall contacts.
    pub wall_contact_steps: u64,
    /// Steps covered.
    pub steps: u64,
}

/// The simulated state of a DEM world: what a checkpoint holds. It serialises completely
/// (particles, contact histories, neighbour list, wall slots, totals, pending events): a run
/// restored from it continues on exactly the trajectory of an uninterrupted run. The step's
/// caches, scratch buffers, thread team and energy watchdog are not here but in the
/// workspace (`step::Workspace`) of the [`World`](crate::world::World) that steps it,
/// which this type cannot reach.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct WorldState {
    /// Positions (m).
    pub pos: Vec<DVec3>,
    /// Velocities (m/s).
    pub vel: Vec<DVec3>,
    /// Angular velocities (rad/s).
    pub omega: Vec<DVec3>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// Masses (kg).
    pub mass: Vec<f64>,
    /// Material index of each particle (for reports).
    pub material: Vec<u32>,
    pub(crate) force: Vec<DVec3>,
    pub(crate) torque: Vec<DVec3>,
    pub(crate) inertia: Vec<f64>,
    /// Velocities predicted at the end of the step (for the energy accounting only).
    pub(crate) vel_pred: Vec<DVec3>,
    pub(crate) omega_pred: Vec<DVec3>,
    /// Time step (s).
    pub dt: f64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Gravity (m/s2).
    pub gravity: DVec3,
    /// Ball-ball contact parameters.
    pub ball_ball: PairParams,
    /// Ball-wall contact parameters.
    pub ball_wall: PairParams,
    /// Per-material-pair parameters when the particles have several materials (see
    /// [`World::set_materials`](crate::world::WorldState::set_materials)); `None`: every pair uses `ball_ball` / `ball_wall`.
    pub(crate) materials: Option<MaterialTable>,
    /// The rotating drum, if any.
    pub drum: Option<DrumState>,
    /// Planes, fixed or translating ([`Plane::point_at`]).
    pub planes: Vec<Plane>,
    /// Triangle-mesh walls (STL): fixed, translating, or turning with `drum` (see
    /// [`crate::mesh`]; their wall ids start at [`MESH_WALL_ID_BASE`]). The contacts of a rotating
    /// mesh add to the drum torque like the analytic drum's, and count in the shell histogram
    /// unless their normal is within 60 degrees of the axis (end plates).
    #[serde(default)]
    pub meshes: Vec<MeshWall>,
    pub(crate) skin: f64,
    pub(crate) pairs: Vec<Pair>,
    /// Periodic drums: the shift along y that takes each pair's `pos[i] - pos[j]` to the
    /// nearest images, fixed at each neighbour-list build (positions are wrapped into the slice
    /// only then, so it holds until the next build). Empty otherwise.
    #[serde(default)]
    pub(crate) pair_shift: Vec<f64>,
    pub(crate) pair_contacts: Vec<Contact>,
    pub(crate) ref_pos: Vec<DVec3>,
    pub(crate) wall_slots: Vec<[WallSlot; MAX_WALL_CONTACTS]>,
    /// Ended collisions not yet taken by [`World::take_events`](crate::world::WorldState::take_events).
    pub(crate) events: Vec<CollisionEvent>,
    /// Ore breakage, when enabled ([`World::enable_breakage`](crate::world::WorldState::enable_breakage)).
    #[serde(default)]
    pub(crate) breakage: Option<Box<crate::breakage::BreakageState>>,
    /// Totals since the last [`World::reset_totals`](crate::world::WorldState::reset_totals).
    pub totals: Totals,
    /// Number of neighbour-list builds.
    pub rebuilds: u64,
    /// Contact density of balls on the shell and lifters by angle from the bottom (contacts
    /// summed over the steps sampled, one in [`HISTOGRAM_EVERY`](crate::world::HISTOGRAM_EVERY)), when enabled.
    pub shell_histogram: Option<crate::spectrum::AngularHistogram>,
    /// Keep the particles in a spatial order, renewed at each neighbour build (off by default;
    /// mills turn it on, [`crate::mill::MillSpec::build`]): a thread's range of particles is then a
    /// region of the charge, and few pairs join two threads' ranges (as a charge mixes, particles
    /// of one range spread over the whole mill otherwise). It renumbers the particles: their ids
    /// ([`World::id`](crate::world::WorldState::id)) stay, and collision events name particles by id (breakage records by
    /// their own ids, as before).
    #[serde(default)]
    pub sort_particles: bool,
    /// The id of each particle (its index when it was added), once the particles have been
    /// renumbered; empty while the ids are the indices.
    #[serde(default)]
    pub(crate) id: Vec<u32>,
    /// The id of the next particle added while `id` is in use: ids are never given twice,
    /// not even those of removed particles (0: not known, as in a checkpoint of an earlier
    /// version; then one more than the largest id).
    #[serde(default)]
    pub(crate) next_id: u32,
    /// The largest overlap a contact may reach, as a fraction of the smaller radius of the pair
    /// (of the particle's radius at a wall), before a step fails with [`DemError::Unstable`]
    /// (default [`DEFAULT_MAX_OVERLAP_FRACTION`]). Pairs excluded after a breakage are not
    /// checked.
    #[serde(default = "default_max_overlap_fraction")]
    pub max_overlap_fraction: f64,
    /// The longest time step [`World::run`](crate::world::World::run) accepts, as a fraction of the critical time step of
    /// the stiffest contact ([`World::check_time_step`](crate::world::WorldState::check_time_step); default
    /// [`DEFAULT_MAX_TIME_STEP_FRACTION`]).
    #[serde(default = "default_max_time_step_fraction")]
    pub max_time_step_fraction: f64,
}

/// Default of [`World::max_overlap_fraction`](crate::world::WorldState::max_overlap_fraction): 10 % of the radius, about ten times the largest
/// overlap of a well-resolved mill (25 mm steel balls at 10 m/s reach about 1.5 %).
pub const DEFAULT_MAX_OVERLAP_FRACTION: f64 = 0.1;

pub(crate) fn default_max_overlap_fraction() -> f64 {
    DEFAULT_MAX_OVERLAP_FRACTION
}

/// The largest time step accepted, as a fraction of the critical time step of the stiffest
/// contact ([`World::critical_time_step`](crate::world::WorldState::critical_time_step)); the default of [`World::max_time_step_fraction`](crate::world::WorldState::max_time_step_fraction).
///
/// Why 0.5: the usual choice is 0.1 to 0.2 of the Rayleigh time (M-37; LIGGGHTS warns above
/// 20 % of it, EDEM's guidance is 20 % for dense systems and up to 40 % for loose ones), and
/// every shipped example, default and test runs at 0.28 of it or less (a default
/// `dt_fraction = 0.2` of an ore's Rayleigh time against a steel anvil). Above half of it a
/// Hertz contact at 10 m/s is resolved by fewer than six steps, a linear one by two, and
/// velocity Verlet stops being stable for a linear spring at `2 / pi = 0.64` of its
/// `pi sqrt(m*/k)`: a step beyond that creates energy. So 0.5 leaves room for a user who trades
/// accuracy for speed (0.3 .. 0.4), and refuses only what cannot be right.
pub const DEFAULT_MAX_TIME_STEP_FRACTION: f64 = 0.5;

pub(crate) fn default_max_time_step_fraction() -> f64 {
    DEFAULT_MAX_TIME_STEP_FRACTION
}

/// The contact that sets the critical time step of a world ([`World::critical_time_step`](crate::world::WorldState::critical_time_step)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalStep {
    /// The critical time step (s).
    pub time_s: f64,
    /// The particle (its id, [`World::id`](crate::world::WorldState::id)).
    pub particle: u32,
    /// Its radius (m).
    pub radius_m: f64,
    /// Against a wall (drum, plane or mesh); otherwise against another particle.
    pub wall: bool,
    /// The material of the other particle (for particle-particle contacts).
    pub other_material: u32,
    /// Linear spring-dashpot (`pi sqrt(m*/K_n)`); otherwise Hertz (the Rayleigh time scaled).
    pub linear: bool,
}

impl CriticalStep {
    /// A description for messages: which contact, which particle, which estimate.
    pub fn describe(&self) -> String {
        let with =
            if self.wall { "a wall".to_string() } else { format!("a particle of material {}", self.other_material) };
        let how = if self.linear {
            "pi sqrt(m*/K_n) of the linear spring, M-34"
        } else {
            "the Rayleigh time of the particle scaled to the contact's Hertz stiffness, M-37"
        };
        format!(
            "particle {} ({:.4} mm radius) against {with}: {:.4e} s, {how}",
            self.particle,
            1e3 * self.radius_m,
            self.time_s
        )
    }
}

/// How the user gave the time step, for the messages of [`World::check_time_step_as`](crate::world::WorldState::check_time_step_as).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStepKey<'a> {
    /// A time step in seconds under this key (e.g. `dt_s`, `--dt-s`).
    Seconds(&'a str),
    /// A fraction of a Rayleigh time under this key (e.g. `dt_fraction`), with its value.
    Fraction(&'a str, f64),
}

impl TimeStepKey<'_> {
    fn name(&self) -> &str {
        match self {
            TimeStepKey::Seconds(k) | TimeStepKey::Fraction(k, _) => k,
        }
    }
}

/// The energy watchdog's tolerance: a run stops with [`DemError::Unstable`] when the energy
/// balance shows more than this fraction of the run's energy scale created from nothing (see
/// [`World::check_energy`](crate::world::World::check_energy)).
///
/// The balance `E_kin + E_pot - E_0 + dissipated - wall work` (with `E_0` the kinetic,
/// potential and elastic contact energy at the baseline) stays within a few per cent of the
/// scale in a resolved run (the dissipation is booked consistently with the integrator; the
/// elastic energy of the contacts at a check, not counted then, only lowers it). A step too long
/// for the stiffness multiplies the energy of every collision it resolves (a 0.016 J collision
/// became 19,051 J), so half the scale separates the two by orders of magnitude.
pub const ENERGY_TOLERANCE: f64 = 0.5;

/// The largest elastic energy an initial overlap may hold, as a fraction of the energy scale of
/// the particles involved ([`World::check_initial_overlaps`](crate::world::WorldState::check_initial_overlaps)).
///
/// The bound: an overlap `delta` stores `U = 8/15 E* sqrt(R*) delta^(5/2)` (Hertz, M-35) or
/// `K_n delta^2 / 2` (linear, M-34), and the first steps release it as kinetic energy. Against
/// the energy the particles have anyway, `E = m* |v_rel|^2 / 2 + m* g (R_i + R_j)` (their
/// relative motion, and a fall through their diameters for particles at rest; the particle's
/// mass and radius at a wall), `U <= 0.01 E` adds at most 1 % to the run's energy: for two
/// 25 mm steel balls (CT13) at rest that is 7 um (0.056 % of the radius, well above the round-off
/// of positions written with micrometres). The 10 % of the radius allowed before stores 33 J,
/// 4,300 times their energy scale of 7.8 mJ (a 4 % overlap multiplied a scene's kinetic energy
/// by 340). Overlaps below `1e-9` of the radius (round-off) are
/// always accepted.
pub const INITIAL_OVERLAP_ENERGY_FRACTION: f64 = 0.01;

/// `Some(largest overlap allowed)` when an initial overlap `delta` (m) of a contact with
/// parameters `p` and effective radius `r_eff` stores more than
/// [`INITIAL_OVERLAP_ENERGY_FRACTION`] of `scale` (J); `r_min` sets the round-off floor.
pub(crate) fn overlap_refused(p: &PairParams, delta: f64, r_eff: f64, r_min: f64, scale: f64) -> Option<f64> {
    if delta.is_nan() || delta <= 1e-9 * r_min {
        return None;
    }
    let budget = INITIAL_OVERLAP_ENERGY_FRACTION * scale;
    if p.normal_elastic_energy(delta, r_eff) <= budget {
        return None;
    }
    // The overlap whose energy is the budget (U grows with delta: bisection).
    let (mut lo, mut hi) = (0.0, delta);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if p.normal_elastic_energy(mid, r_eff) <= budget { lo = mid } else { hi = mid }
    }
    Some(lo.max(1e-9 * r_min))
}

/// A wall of a contact query, for messages.
pub(crate) fn wall_name(id: u32) -> String {
    use crate::walls::{WALL_LIFTER_BASE, WALL_SHELL};
    match id {
        WALL_SHELL => "the drum's shell".into(),
        WALL_END_Y0 => "the drum's end plate at y = 0".into(),
        WALL_END_YL => "the drum's end plate at y = L".into(),
        k if (WALL_LIFTER_BASE..1000).contains(&k) => format!("lifter {}", k - WALL_LIFTER_BASE),
        k if (1000..MESH_WALL_ID_BASE).contains(&k) => format!("plane {}", k - 1000),
        _ => "a mesh wall".into(),
    }
}

impl WorldState {
    /// A world with no particles.
    pub fn new(dt: f64, ball_ball: PairParams, ball_wall: PairParams) -> Self {
        Self {
            pos: Vec::new(),
            vel: Vec::new(),
            omega: Vec::new(),
            radius: Vec::new(),
            mass: Vec::new(),
            material: Vec::new(),
            force: Vec::new(),
            torque: Vec::new(),
            inertia: Vec::new(),
            vel_pred: Vec::new(),
            omega_pred: Vec::new(),
            dt,
            time: 0.0,
            steps: 0,
            gravity: DVec3::new(0.0, 0.0, -9.81),
            ball_ball,
            ball_wall,
            materials: None,
            drum: None,
            planes: Vec::new(),
            meshes: Vec::new(),
            skin: 0.0,
            pairs: Vec::new(),
            pair_shift: Vec::new(),
            pair_contacts: Vec::new(),
            ref_pos: Vec::new(),
            wall_slots: Vec::new(),
            events: Vec::new(),
            totals: Totals::default(),
            rebuilds: 0,
            shell_histogram: None,
            breakage: None,
            sort_particles: false,
            id: Vec::new(),
            next_id: 0,
            max_overlap_fraction: DEFAULT_MAX_OVERLAP_FRACTION,
            max_time_step_fraction: DEFAULT_MAX_TIME_STEP_FRACTION,
        }
    }

    /// Adds a sphere; returns its index.
    pub fn add_sphere(&mut self, pos: DVec3, vel: DVec3, radius: f64, density: f64, material: u32) -> usize {
        let m = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        self.pos.push(pos);
        self.vel.push(vel);
        self.omega.push(DVec3::ZERO);
        self.radius.push(radius);
        self.mass.push(m);
        self.inertia.push(0.4 * m * radius * radius);
        self.material.push(material);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.vel_pred.push(vel);
        self.omega_pred.push(DVec3::ZERO);
        self.wall_slots.push([WallSlot::default(); MAX_WALL_CONTACTS]);
        if !self.id.is_empty() {
            let id = self.fresh_id();
            self.id.push(id);
        }
        self.ref_pos.clear();
        self.pos.len() - 1
    }

    /// An id never given before, for a particle added while the ids are in use.
    pub(crate) fn fresh_id(&mut self) -> u32 {
        if self.next_id == 0 {
            self.next_id = self.id.iter().max().map_or(0, |m| m + 1);
        }
        self.next_id += 1;
        self.next_id - 1
    }

    /// The id of particle `i`: its index when it was added (particles keep their ids when
    /// [`World::sort_particles`](crate::world::WorldState::sort_particles) renumbers them).
    pub fn id(&self, i: usize) -> u32 {
        self.id.get(i).copied().unwrap_or(i as u32)
    }

    /// The particles' indices in the order of their ids (for outputs that list particles in
    /// the order they were added).
    pub fn indices_by_id(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.len()).collect();
        if !self.id.is_empty() {
            order.sort_by_key(|&i| self.id[i]);
        }
        order
    }

    /// Puts particle `order[k]` at index `k`, with its state, contacts and id (the workspace
    /// reorders its own per-particle arrays: `step::Workspace::renumber`).
    pub(crate) fn renumber(&mut self, order: &[usize]) {
        let n = order.len();
        if self.id.len() != n {
            self.id = (0..n as u32).collect();
            self.next_id = n as u32;
        }
        reorder(&mut self.pos, order);
        reorder(&mut self.vel, order);
        reorder(&mut self.omega, order);
        reorder(&mut self.radius, order);
        reorder(&mut self.mass, order);
        reorder(&mut self.inertia, order);
        reorder(&mut self.material, order);
        reorder(&mut self.force, order);
        reorder(&mut self.torque, order);
        reorder(&mut self.vel_pred, order);
        reorder(&mut self.omega_pred, order);
        reorder(&mut self.wall_slots, order);
        reorder(&mut self.ref_pos, order);
        reorder(&mut self.id, order);
        let mut new_of = vec![0u32; n];
        for (k, &o) in order.iter().enumerate() {
            new_of[o] = k as u32;
        }
        let new = |i: u32| new_of[i as usize];
        self.rename_pairs(|_| true, new);
        if let Some(b) = &mut self.breakage {
            b.renumber(order, |_| true, new);
        }
        self.pair_shift.clear();
    }

    /// Renames the particles of the listed pairs (`new`), dropping the pairs `keep` refuses,
    /// and puts the pairs and their contacts back in pair order. A pair whose order turns is seen
    /// from its other particle ([`Contact::flipped`]). The
    /// caller empties the workspace's pair flags ([`crate::step::Workspace::invalidate_contact_flags`]).
    pub(crate) fn rename_pairs(&mut self, keep: impl Fn(Pair) -> bool, new: impl Fn(u32) -> u32) {
        let mut moved: Vec<(Pair, Contact)> = self
            .pairs
            .iter()
            .zip(&self.pair_contacts)
            .filter(|(p, _)| keep(**p))
            .map(|(&(i, j), c)| {
                let (a, b) = (new(i), new(j));
                if a < b { ((a, b), *c) } else { ((b, a), c.flipped()) }
            })
            .collect();
        moved.sort_unstable_by_key(|m| m.0);
        (self.pairs, self.pair_contacts) = moved.into_iter().unzip();
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Ended collision events since the last call.
    pub fn take_events(&mut self) -> Vec<CollisionEvent> {
        std::mem::take(&mut self.events)
    }

    /// Clears the window totals (torque integral, dissipation).
    pub fn reset_totals(&mut self) {
        self.totals = Totals::default();
    }

    /// Elastic energy stored in the normal springs of the current contacts (J), Hertz or linear.
    pub fn contact_elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        for (k, &(i, j)) in self.pairs.iter().enumerate() {
            if self.pair_contacts[k].excluded {
                continue;
            }
            let (i, j) = (i as usize, j as usize);
            let mut d = self.pos[i] - self.pos[j];
            if let Some(shift) = self.pair_shift.get(k) {
                d.y += shift;
            }
            let delta = self.radius[i] + self.radius[j] - d.length();
            if delta > 0.0 {
                let p = pair_params(&self.materials, &self.ball_ball, self.material[i], self.material[j]);
                e +=
                    p.normal_elastic_energy(delta, self.radius[i] * self.radius[j] / (self.radius[i] + self.radius[j]));
            }
        }
        let mut out = WallContacts::default();
        for i in 0..self.len() {
            self.wall_contacts_at(self.pos[i], self.radius[i], &mut out);
            let p = wall_params(&self.materials, &self.ball_wall, self.material[i]);
            e += out.iter().map(|c| p.normal_elastic_energy(c.overlap_m, self.radius[i])).sum::<f64>();
        }
        e
    }

    /// The contacts of a sphere at `p` of radius `r` with the drum, the planes and the meshes
    /// (clears `out`).
    pub(crate) fn wall_contacts_at(&self, p: DVec3, r: f64, out: &mut WallContacts) {
        out.clear();
        if let Some(ds) = &self.drum {
            ds.drum.contacts(p, r, ds.theta, ds.omega, out);
        }
        for (k, plane) in self.planes.iter().enumerate() {
            plane.contacts(p, r, 1000 + k as u32, self.time, out);
        }
        if !self.meshes.is_empty() {
            let pose = self.drum.as_ref().map(|ds| DrumPose::new(ds.theta, ds.omega));
            add_mesh_contacts(&self.meshes, p, r, pose.as_ref(), self.time, out);
        }
    }

    /// Potential energy in gravity (J), zero at the origin.
    pub fn potential_energy(&self) -> f64 {
        (0..self.len()).map(|i| -self.mass[i] * self.gravity.dot(self.pos[i])).sum()
    }

    /// Total kinetic energy, translational + rotational (J).
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass[i] * self.vel[i].length_squared()
                    + 0.5 * self.inertia[i] * self.omega[i].length_squared()
            })
            .sum()
    }

    /// The neighbour-list skin (m): the one in use, or for the first build 0.2 of the largest
    /// radius.
    pub(crate) fn neighbour_skin(&self) -> f64 {
        if self.skin > 0.0 { self.skin } else { 0.2 * self.radius.iter().fold(0.0_f64, |m, &r| m.max(r)) }
    }

    /// The period along the drum axis (y) when the drum is periodic ([`Drum::periodic`]: no end
    /// plates): the world is the slice `0 <= y < L` of a long mill, repeated along the axis.
    pub fn period_y(&self) -> Option<f64> {
        self.drum.as_ref().filter(|ds| !ds.drum.end_plates).map(|ds| ds.drum.length_m)
    }

    /// Refuses what a periodic axis does not support, and a period too short for the particles.
    pub(crate) fn check_periodic(&self) -> Result<()> {
        let Some(l) = self.period_y() else { return Ok(()) };
        let bad = |m: String| Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(m)));
        if !self.meshes.is_empty() {
            return bad("a periodic drum (no end plates) cannot have mesh walls: their open ends are edges, \
                 not a continuing shell; use the analytic drum"
                .into());
        }
        let max_r = self.radius.iter().fold(0.0_f64, |m, &r| m.max(r));
        let need = 2.0 * (2.0 * max_r + self.neighbour_skin());
        if l <= need {
            return bad(format!(
                "a periodic drum {l} m long is too short for particles of {} mm: it needs more than {need} m \
                 (twice the largest diameter plus the neighbour skin)",
                2e3 * max_r
            ));
        }
        Ok(())
    }

    /// Several particle materials: `pair[mi][mj]` are the contact parameters of a particle of
    /// material `mi` with one of material `mj` (a square, symmetric table; mix them with
    /// [`PairParams::mix`]) and `wall[mi]` those of material `mi` against every wall. Every
    /// particle's `material` must be below the table size. Replaces `ball_ball` / `ball_wall`
    /// for all contacts.
    pub fn set_materials(&mut self, pair: Vec<Vec<PairParams>>, wall: Vec<PairParams>) -> Result<()> {
        let n = pair.len();
        let bad = |m: String| Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(m)));
        if n == 0 || wall.len() != n || pair.iter().any(|r| r.len() != n) {
            return bad(format!("a material table needs n x n pair parameters and n wall parameters (n = {n})"));
        }
        for (i, row) in pair.iter().enumerate() {
            for (j, p) in row.iter().enumerate() {
                if p != &pair[j][i] {
                    return bad(format!("pair parameters of materials {i} and {j} differ from those of {j} and {i}"));
                }
            }
        }
        if let Some((k, &m)) = self.material.iter().enumerate().find(|(_, m)| **m as usize >= n) {
            return bad(format!("particle {k} has material {m}, but the table has {n} materials"));
        }
        self.materials = Some(MaterialTable { n, pair: pair.into_iter().flatten().collect(), wall });
        Ok(())
    }

    /// The critical time step of the stiffest contact the world's particles can have (`None`
    /// without particles). Per particle, material and contact kind:
    ///
    /// * Hertz (M-35): the Rayleigh time of the particle (M-37,
    ///   `T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)`, `rho` from its mass and radius; `G`
    ///   and `nu` of the material the particle-particle parameters of its own material stand
    ///   for, `nu = (q - 4) / (q - 2)` with `q = E* / G*` and `G = E* (1 - nu)`, exact for a pair
    ///   of one material), scaled to the contact by the ratio of Hertz contact durations at equal
    ///   impact speed, `(m*^2 / (R* E*^2))^(1/5)` (the speed cancels): 1 against a particle of
    ///   its own material and size, `2^(1/5) (E*_self / E*_wall)^(2/5)` against a wall (the
    ///   particle's mass and radius), `(E*_self / E*_pair)^(2/5)` against another material (at
    ///   its own size; a smaller partner is covered by the partner's own estimate).
    /// * Linear spring-dashpot (M-34): `pi sqrt(m* / K_n)`, `m* = m / 2` against a particle,
    ///   `m` against a wall.
    ///
    /// Walls count when the world has a drum, a plane or a mesh. The estimate needs the
    /// smallest `m / R` (Hertz) and `m` (linear) of each material only: one pass over the
    /// particles.
    pub fn critical_time_step(&self) -> Option<CriticalStep> {
        let groups = self.materials.as_ref().map_or(1, |t| t.n);
        let group = |i: usize| if self.materials.is_some() { self.material[i] as usize } else { 0 };
        // Per group: (smallest m / r, its index), (smallest m, its index), particles.
        let mut by = vec![((f64::INFINITY, 0usize), (f64::INFINITY, 0usize), 0usize); groups];
        for i in 0..self.len() {
            let Some(g) = by.get_mut(group(i)) else { continue };
            let (m, r) = (self.mass[i], self.radius[i]);
            if m / r < g.0.0 {
                g.0 = (m / r, i);
            }
            if m < g.1.0 {
                g.1 = (m, i);
            }
            g.2 += 1;
        }
        let walls = self.drum.is_some() || !self.planes.is_empty() || !self.meshes.is_empty();
        let total = self.len();
        let mut best: Option<CriticalStep> = None;
        let mut consider = |c: CriticalStep| {
            if c.time_s.is_finite() && c.time_s > 0.0 && best.is_none_or(|b| c.time_s < b.time_s) {
                best = Some(c);
            }
        };
        for (g, &((_, ih), (_, il), count)) in by.iter().enumerate() {
            if count == 0 {
                continue;
            }
            let gu = g as u32;
            let own = pair_params(&self.materials, &self.ball_ball, gu, gu);
            let mut contacts: Vec<(Option<u32>, &PairParams)> = Vec::new();
            if walls {
                contacts.push((None, wall_params(&self.materials, &self.ball_wall, gu)));
            }
            for (h, other) in by.iter().enumerate() {
                // A particle meets another of its own material only if there are two.
                if other.2 > usize::from(h == g) || (h == g && total > 1 && count > 1) {
                    contacts.push((Some(h as u32), pair_params(&self.materials, &self.ball_ball, gu, h as u32)));
                }
            }
            for (other, p) in contacts {
                let wall = other.is_none();
                let c = match p.normal {
                    crate::contact::NormalModel::LinearSpringDashpot { kn_n_per_m, .. } => {
                        let m_eff = if wall { self.mass[il] } else { 0.5 * self.mass[il] };
                        CriticalStep {
                            time_s: std::f64::consts::PI * (m_eff / kn_n_per_m).sqrt(),
                            particle: self.id(il),
                            radius_m: self.radius[il],
                            wall,
                            other_material: other.unwrap_or(0),
                            linear: true,
                        }
                    }
                    crate::contact::NormalModel::HertzMindlin => {
                        let reference =
                            if matches!(own.normal, crate::contact::NormalModel::HertzMindlin) { own } else { p };
                        let q = reference.e_star / reference.g_star;
                        let nu = ((q - 4.0) / (q - 2.0)).clamp(-0.99, 0.5);
                        let g_mod = reference.e_star * (1.0 - nu);
                        let (m, r) = (self.mass[ih], self.radius[ih]);
                        let rho = m / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
                        let t_r = std::f64::consts::PI * r * (rho / g_mod).sqrt() / (0.1631 * nu + 0.8766);
                        let scale = (reference.e_star / p.e_star).powf(0.4) * if wall { 2f64.powf(0.2) } else { 1.0 };
                        CriticalStep {
                            time_s: t_r * scale,
                            particle: self.id(ih),
                            radius_m: r,
                            wall,
                            other_material: other.unwrap_or(0),
                            linear: false,
                        }
                    }
                };
                consider(c);
            }
        }
        best
    }

    /// [`World::check_time_step_as`](crate::world::WorldState::check_time_step_as) with the key `dt` (the world's [`World::dt`](crate::world::WorldState::dt)).
    pub fn check_time_step(&self) -> Result<()> {
        self.check_time_step_as(TimeStepKey::Seconds("dt"))
    }

    /// Refuses a time step that is zero, negative, not finite, or longer than
    /// [`World::max_time_step_fraction`](crate::world::WorldState::max_time_step_fraction) of the critical time step of the stiffest contact
    /// ([`World::critical_time_step`](crate::world::WorldState::critical_time_step)); the message names the user's `key`, the contact and
    /// particle that set the limit, the limit, and what to do. [`World::run`](crate::world::World::run) calls it before
    /// stepping; the specs call it as they build, with the key the user wrote.
    pub fn check_time_step_as(&self, key: TimeStepKey<'_>) -> Result<()> {
        let dt = self.dt;
        let bad = |m: String| Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(m)));
        if !(dt.is_finite() && dt > 0.0) {
            return match key {
                TimeStepKey::Seconds(k) => {
                    bad(format!("{k} = {dt} s: the time step must be a positive, finite number of seconds"))
                }
                TimeStepKey::Fraction(k, f) => {
                    bad(format!("{k} = {f} gives the time step {dt} s: it must be a positive, finite fraction"))
                }
            };
        }
        let limit = self.max_time_step_fraction;
        let Some(c) = self.critical_time_step() else { return Ok(()) };
        let ratio = dt / c.time_s;
        if ratio > limit {
            let what = match key {
                TimeStepKey::Seconds(k) => format!("{k} = {} s", short_num(dt)),
                TimeStepKey::Fraction(k, f) => format!("{k} = {f} (a time step of {dt:.4e} s)"),
            };
            let fix = match key {
                TimeStepKey::Seconds(_) => format!("{:.3e} s", limit * c.time_s),
                TimeStepKey::Fraction(_, f) => short_num(f * limit / ratio),
            };
            let ratio = if ratio < 1e6 { format!("{ratio:.3}") } else { format!("{ratio:.3e}") };
            return bad(format!(
                "{what} is {ratio} times the critical time step of the stiffest contact ({}); the limit is {limit} \
                 of it, beyond which the contacts are not resolved and the run creates energy: set {} below {fix} \
                 (0.1 to 0.2 of the critical time step is the usual choice)",
                c.describe(),
                key.name()
            ));
        }
        Ok(())
    }

    /// Refuses particles that start overlapping each other or a wall (the drum's shell, end
    /// plates and lifters, a plane, a mesh) by more than [`INITIAL_OVERLAP_ENERGY_FRACTION`] of
    /// their energy scale in elastic energy (see there for the bound), naming the particles by id
    /// ([`World::id`](crate::world::WorldState::id)), the overlap, its energy and the largest overlap allowed. The specs call it
    /// as they build (scenes, drop-weight tests); [`World::run`](crate::world::World::run) does not (a world built by hand
    /// may start in contact on purpose, [`World::max_overlap_fraction`](crate::world::WorldState::max_overlap_fraction) bounds it there).
    pub fn check_initial_overlaps(&self) -> Result<()> {
        let g = self.gravity.length();
        let mut pairs = Vec::new();
        build_pairs_periodic(&self.pos, &self.radius, 0.0, self.period_y(), &mut pairs)?;
        for &(i, j) in &pairs {
            let (i, j) = (i as usize, j as usize);
            let d = crate::neighbor::nearest_image(self.pos[i] - self.pos[j], self.period_y()).length();
            let delta = self.radius[i] + self.radius[j] - d;
            let (ri, rj) = (self.radius[i], self.radius[j]);
            let r_eff = ri * rj / (ri + rj);
            let m_eff = self.mass[i] * self.mass[j] / (self.mass[i] + self.mass[j]);
            let scale = 0.5 * m_eff * (self.vel[i] - self.vel[j]).length_squared() + m_eff * g * (ri + rj);
            let p = pair_params(&self.materials, &self.ball_ball, self.material[i], self.material[j]);
            if let Some(allowed) = overlap_refused(p, delta, r_eff, ri.min(rj), scale) {
                return Err(DemError::Insertion(format!(
                    "particles {} and {} start overlapping by {delta:.3e} m ({:.3} % of the smaller radius): its elastic \
                     energy, {:.3e} J, would be released at the first step, more than {} % of their energy scale \
                     {scale:.3e} J (relative motion and a fall through their diameters); place them at most \
                     {allowed:.3e} m into each other",
                    self.id(i),
                    self.id(j),
                    100.0 * delta / ri.min(rj),
                    p.normal_elastic_energy(delta, r_eff),
                    100.0 * INITIAL_OVERLAP_ENERGY_FRACTION
                )));
            }
        }
        let mut out = WallContacts::default();
        for i in 0..self.len() {
            let r = self.radius[i];
            self.wall_contacts_at(self.pos[i], r, &mut out);
            let p = wall_params(&self.materials, &self.ball_wall, self.material[i]);
            let scale = 0.5 * self.mass[i] * self.vel[i].length_squared() + self.mass[i] * g * r;
            for c in out.iter() {
                if let Some(allowed) = overlap_refused(p, c.overlap_m, r, r, scale) {
                    return Err(DemError::Insertion(format!(
                        "particle {} starts {:.3e} m ({:.3} % of its radius) into {}: its elastic energy, {:.3e} J, \
                         would be released at the first step, more than {} % of its energy scale {scale:.3e} J \
                         (its motion and a fall through its radius); place it at most {allowed:.3e} m into the wall",
                        self.id(i),
                        c.overlap_m,
                        100.0 * c.overlap_m / r,
                        wall_name(c.wall_id),
                        p.normal_elastic_energy(c.overlap_m, r),
                        100.0 * INITIAL_OVERLAP_ENERGY_FRACTION
                    )));
                }
            }
        }
        Ok(())
    }

    /// Refuses a particle whose radius, mass or moment of inertia is not finite and positive
    /// (e.g. a size of 1e308 m, whose mass overflows), before any step uses it.
    pub(crate) fn check_bodies(&self) -> Result<()> {
        let bad = |x: f64| !(x.is_finite() && x > 0.0);
        for i in 0..self.len() {
            let (r, m, j) = (self.radius[i], self.mass[i], self.inertia[i]);
            if bad(r) || bad(m) || bad(j) {
                return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
                    "particle {}: radius {r} m, mass {m} kg, moment of inertia {j} kg m^2: each must be finite and \
                     positive (check its size and density)",
                    self.id(i)
                ))));
            }
        }
        Ok(())
    }

    /// Checks for non-finite state (excessive overlap is checked at every step).
    pub fn check(&self) -> Result<()> {
        for i in 0..self.len() {
            if !(self.pos[i].is_finite() && self.vel[i].is_finite() && self.omega[i].is_finite()) {
                return Err(DemError::Unstable {
                    time_s: self.time,
                    particle: self.id(i) as usize,
                    message: format!("non-finite state; reduce the time step (dt = {} s)", self.dt),
                });
            }
        }
        Ok(())
    }
}

/// The occupied slots of a particle (bit `s` for slot `s`).
pub(crate) fn occupied_slots(slots: &[WallSlot; MAX_WALL_CONTACTS]) -> u8 {
    slots.iter().enumerate().fold(0u8, |m, (k, s)| if s.wall_id != FREE { m | (1 << k) } else { m })
}

/// What the checkpoint checks ([`crate::checkpoint::validate_world`]) read of the private state.
impl WorldState {
    /// The neighbour skin in use (0 before the first build) and the id of the next particle
    /// added while the ids are in use (0: not known).
    pub(crate) fn skin_and_next_id(&self) -> (f64, u32) {
        (self.skin, self.next_id)
    }
}

impl MaterialTable {
    /// The number of materials and the pair (`n * n`) and wall (`n`) entries.
    pub(crate) fn parts(&self) -> (usize, &[PairParams], &[PairParams]) {
        (self.n, &self.pair, &self.wall)
    }
}
