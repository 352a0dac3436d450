//! The DEM world: particle state, contact bookkeeping and the time step (velocity Verlet).
//!
//! Step order: half kick (v, omega) -> drift (x, drum angle) -> neighbour-list check ->
//! forces (gravity, ball-ball pairs, walls) -> half kick. Forces use the half-step velocities,
//! as LIGGGHTS' `nve/sphere` does. Every contact carries its history (tangential spring) and the
//! energy it has dissipated so far; when it ends, a [`CollisionEvent`] is logged (M-39).
//!
//! Energies are accumulated as `power x dt` of the damping, friction and rolling forces at the
//! force evaluation of each step, i.e. consistently with the integrator (the head-on tests
//! compare them with the kinetic energy actually lost).

use glam::DVec3;

use crate::contact::{ContactForces, ContactGeometry, ContactHistory, PairParams, RollingModel, contact_force_pred};
use crate::error::{DemError, Result};
use crate::events::{CollisionEvent, CollisionKind};
use crate::lanes::{F, LaneKind, LaneParams, Lanes, V, Width, contact_forces};
use crate::mesh::{MESH_WALL_ID_BASE, MeshMotion, MeshWall, add_mesh_contacts, is_rotating_mesh_id};
use crate::neighbor::{Pair, build_pairs_periodic, periodic_shift};
use crate::spectrum::angle_from_bottom;
use crate::team::{Finished, Team, one_phase, phases};
use crate::walls::{
    Drum, DrumPose, Plane, PreparedLifters, WALL_END_Y0, WALL_END_YL, WallContact, WallContacts, axial_torque,
};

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
    history: ContactHistory,
    e_normal: f64,
    e_tangential: f64,
    e_loading: f64,
    max_overlap: f64,
    impact_speed: f64,
    t_start: f64,
    /// Rolling torques on i and j of this step, and the spin of the wall (for walls), whose work
    /// is booked after the second half kick, at the end-of-step spins.
    tau_i: DVec3,
    tau_j: DVec3,
    wall_spin: DVec3,
}

impl Contact {
    fn begin(&mut self, t: f64, approach: f64) {
        *self = Contact { active: true, t_start: t, impact_speed: approach.max(0.0), ..Contact::default() };
    }

    /// `approach_speed` is the normal approach speed at the end of the step (the work a force
    /// evaluated in this step does over the kicks it acts in is its product with the end-of-step
    /// velocity, as for the damping powers).
    fn accumulate(&mut self, f: &ContactForces, overlap: f64, approach_speed: f64, dt: f64) {
        if approach_speed > 0.0 {
            self.e_loading += f.fn_total.max(0.0) * approach_speed * dt;
        }
        self.e_normal += f.power_normal_w * dt;
        self.e_tangential += f.power_tangential_w * dt;
        self.max_overlap = self.max_overlap.max(overlap);
    }

    /// The contact's [`PAIR_ACTIVE`] and [`PAIR_EXCLUDED`] bits (`World::pair_flags`).
    fn flags(&self) -> u8 {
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
const PAIR_ACTIVE: u8 = 1;
/// `World::pair_flags`: the pair is excluded (see [`Contact::excluded`]).
const PAIR_EXCLUDED: u8 = 2;

/// A ball-ball pair of a force evaluation with something for the sequential sum: it touches
/// (forces), its exclusion was released, or it is an excluded pair still flagged active (its
/// rolling torque of an earlier step is booked, as before).
#[derive(Debug, Clone, Copy)]
struct PairHit {
    k: u32,
    flags: u8,
    force_i: DVec3,
    torque_i: DVec3,
    torque_j: DVec3,
    /// Power of the normal force on the approach while loading (W), for the breakage energy.
    load_w: f64,
    /// The rolling torques on i and j whose work is booked at the end-of-step spins (with
    /// [`HIT_ACTIVE`]).
    roll_i: DVec3,
    roll_j: DVec3,
}

impl PairHit {
    /// A hit that carries only flags (no force).
    fn flags_only(k: usize, flags: u8) -> Self {
        Self {
            k: k as u32,
            flags,
            force_i: DVec3::ZERO,
            torque_i: DVec3::ZERO,
            torque_j: DVec3::ZERO,
            load_w: 0.0,
            roll_i: DVec3::ZERO,
            roll_j: DVec3::ZERO,
        }
    }
}

/// [`PairHit::flags`]: the pair touches and its forces are summed.
const HIT_TOUCHING: u8 = 1;
/// [`PairHit::flags`]: an excluded pair separated (it interacts from now on).
const HIT_RELEASED: u8 = 2;
/// [`PairHit::flags`]: the contact is active after the force evaluation (its rolling work is
/// booked).
const HIT_ACTIVE: u8 = 4;

/// What the walls give one particle with at least one wall contact in a force evaluation.
#[derive(Debug, Clone, Copy, Default)]
struct WallHit {
    i: u32,
    contacts: u32,
    force: DVec3,
    torque: DVec3,
    drum_torque: f64,
    drum_torque_rolling: f64,
    wall_work: f64,
    /// The work of the walls that are not the drum's (translating planes and meshes), for the
    /// energy watchdog only.
    other_wall_work: f64,
    e_n: f64,
    e_t: f64,
    /// Loading power of the wall contacts (W), for the breakage energy.
    load_w: f64,
    /// The sum of the rolling torques of the wall contacts (their work is booked at the
    /// end-of-step spin).
    roll: DVec3,
}

/// The output of one block of pairs or particles of a force evaluation (blocks are evaluated
/// independently, by any thread, and summed in block order).
#[derive(Debug, Clone, Default)]
#[repr(align(128))] // blocks written by different threads share no cache line
struct BlockOut {
    pair_hits: Vec<PairHit>,
    wall_hits: Vec<WallHit>,
    /// Collisions that ended in this block, in pair (particle, slot) order.
    events: Vec<CollisionEvent>,
    /// Shell-histogram angles, in particle order.
    angles: Vec<f64>,
    /// The largest overlap of the block as a fraction of the smaller radius, and a particle of
    /// that contact.
    worst_overlap: (f64, u32),
    /// Wall blocks: the contacts found by the queries, and for each particle with contacts (or
    /// slots to free) its index in the block and its range in `wall_found`.
    wall_found: Vec<WallContact>,
    wall_spans: Vec<(u32, u32, u32)>,
    /// Pair blocks: the hits (indices in `pair_hits`) whose two particles are in the ranges of
    /// different threads (see [`World::thread_ranges`]): what the sums of other threads read.
    cross: Vec<u32>,
    /// Sums over the block's contacts.
    totals: BlockTotals,
    /// Pair blocks: the hits whose exclusion was released ([`HIT_RELEASED`]).
    released: u32,
}

/// Sums over the contacts of one block of a force evaluation.
#[derive(Debug, Clone, Copy, Default)]
struct BlockTotals {
    /// Dissipated energies (J).
    e_n: f64,
    e_t: f64,
    contacts: u64,
    /// The torque on the drum with and without the rolling reaction (N m).
    drum_torque: f64,
    drum_torque_rolling: f64,
    /// The walls' work (J).
    wall_work: f64,
    /// The work of the walls that are not the drum's (J, for the energy watchdog).
    other_wall_work: f64,
    /// `tau . Omega_wall` of the rolling torques against a turning wall (W, for the rolling
    /// work).
    rolling_spin: f64,
}

/// What the sequential part of a step reads of a block's output, on cache lines of its own (the
/// thread that evaluates the block keeps the lines of the output itself, which it writes all
/// through the block, in its cache).
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(128))]
struct BlockSums {
    totals: BlockTotals,
    worst_overlap: (f64, u32),
    /// Lengths of [`BlockOut::events`] and [`BlockOut::angles`].
    events: u32,
    angles: u32,
    /// [`BlockOut::released`].
    released: u32,
}

impl BlockOut {
    fn sums(&self) -> BlockSums {
        BlockSums {
            totals: self.totals,
            worst_overlap: self.worst_overlap,
            events: self.events.len() as u32,
            angles: self.angles.len() as u32,
            released: self.released,
        }
    }
}

/// The shell contact density ([`World::shell_histogram`]) is sampled at every this many steps
/// (the angle of each contact costs an `atan2`; successive steps are strongly correlated).
pub const HISTOGRAM_EVERY: u64 = 4;

/// The work of a particle's kicks, sums and wall query, in units of the work of screening one
/// pair of the neighbour list, for sharing the particles out among threads
/// ([`World::thread_ranges`]); from instruction counts on the lab mill (about 30 instructions
/// to screen a pair, 280 per particle, 1000 per ball-ball contact, 1500 per wall contact).
const RANGE_PARTICLE_COST: f64 = 9.0;
/// The work of a ball-ball contact, in the units of [`RANGE_PARTICLE_COST`].
const RANGE_CONTACT_COST: f64 = 33.0;
/// The work of a wall contact, in the units of [`RANGE_PARTICLE_COST`].
const RANGE_WALL_CONTACT_COST: f64 = 50.0;

/// Worlds of up to this many particles do the next step's first half kick and drift in the
/// force evaluation ([`World::forces`]): it saves a hand-over of work between threads, a few
/// microseconds per step, but writes five more arrays; in larger worlds memory traffic
/// dominates and the kick and drift stay a pass of their own, in place.
const FUSED_DRIFT_MAX: usize = 16384;

/// Pairs per block of the force evaluation.
const PAIR_BLOCK: usize = 192;
/// Particles per block of the wall loop.
const WALL_BLOCK: usize = 48;

/// One block of work of a force evaluation.
#[derive(Debug)]
enum Job<'a> {
    Pairs {
        k0: usize,
        contacts: &'a mut [Contact],
        flags: &'a mut [u8],
        out: &'a mut BlockOut,
        sums: &'a mut BlockSums,
    },
    Walls {
        i0: usize,
        slots: &'a mut [[WallSlot; MAX_WALL_CONTACTS]],
        busy: &'a mut [u8],
        out: &'a mut BlockOut,
        sums: &'a mut BlockSums,
    },
}

/// The read-only inputs of the contact kernels.
struct ForceCtx<'a> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    omega: &'a [DVec3],
    vel_pred: &'a [DVec3],
    omega_pred: &'a [DVec3],
    radius: &'a [f64],
    mass: &'a [f64],
    material: &'a [u32],
    materials: &'a Option<MaterialTable>,
    ball_ball: &'a PairParams,
    ball_wall: &'a PairParams,
    pairs: &'a [Pair],
    /// The y shift of each pair's separation to its nearest image (periodic drums; empty
    /// otherwise).
    pair_shift: &'a [f64],
    drum: &'a Option<DrumState>,
    pose: Option<DrumPose>,
    lifters: &'a PreparedLifters,
    planes: &'a [Plane],
    meshes: &'a [MeshWall],
    /// [`World::wall_clear`] (empty: query every particle).
    wall_clear: &'a [bool],
    /// [`MeshCandidates::start`] and [`MeshCandidates::tris`] when fresh (`None`: query the
    /// meshes' grids).
    mesh_candidates: Option<(&'a [u32], &'a [u32])>,
    histogram: bool,
    /// The kind of law all particle pairs share, if they share one (then their contacts are
    /// evaluated several at once).
    pair_kind: Option<LaneKind>,
    lane_width: Width,
    /// `[h / m, h / I]` of each particle (the second half kick).
    kick: &'a [[f64; 2]],
    /// The particles of each thread ([`World::thread_ranges`]).
    ranges: &'a [std::ops::Range<usize>],
    /// The positions of the last neighbour build (empty when unknown).
    ref_pos: &'a [DVec3],
    gravity: DVec3,
    dt: f64,
    t: f64,
}

/// The particles `i0..` of one thread's share of the sums of a force evaluation: their forces,
/// torques and rolling torques, and their end-of-step velocities after the second half kick.
struct SumJob<'a> {
    i0: usize,
    force: &'a mut [DVec3],
    torque: &'a mut [DVec3],
    roll: &'a mut [DVec3],
    vel_end: &'a mut [DVec3],
    omega_end: &'a mut [DVec3],
    /// The rolling work of the contacts of each block of [`WALL_BLOCK`] particles (W; a fixed
    /// partition, which the ranges follow: the total does not depend on the number of threads).
    rolling: &'a mut [f64],
    /// The next step's first half kick and drift, when done here ([`World::forces`]).
    next: Option<[&'a mut [DVec3]; 5]>,
    /// The largest squared displacement since the last neighbour build after that drift.
    max_d2: f64,
    /// Breakage: the loading energy the range's particles receive ([`Receipts`]).
    receipts: Option<Receipts<'a>>,
}

/// The loading energy that the particles of one range receive in a step (breakage, see
/// [`crate::breakage::receive`]): their episode energies and loaded flags, and
/// what decides each contact's share.
struct Receipts<'a> {
    episode_j: &'a mut [f64],
    loaded: &'a mut [bool],
    state: &'a crate::breakage::BreakageShares<'a>,
    /// The episodes that ended in this step, (particle, specific energy J/kg), in particle order
    /// ([`crate::breakage::end_episode`]).
    ended: &'a mut Vec<(u32, f64)>,
}

impl Receipts<'_> {
    /// Particle `m` of the range (`i` in the world) receives the loading energy `e` (J).
    #[inline]
    fn receive(&mut self, m: usize, i: usize, e: f64) {
        crate::breakage::receive(&mut self.episode_j[m], &mut self.loaded[m], self.state.strength[i].is_some(), e);
    }
}

/// Per-step buffers of the force evaluation and the second kick.
#[derive(Debug, Clone, Default)]
struct StepScratch {
    vel_end: Vec<DVec3>,
    omega_end: Vec<DVec3>,
    roll: Vec<DVec3>,
    rolling: Vec<f64>,
    /// The next step's positions, half-step velocities and spins, and predicted end-of-step
    /// velocities and spins, when the force evaluation has done its first half kick and drift.
    next: [Vec<DVec3>; 5],
    /// Breakage: the loading episodes that ended in each range ([`Receipts::ended`]).
    ended: Vec<Vec<(u32, f64)>>,
}

/// `v` in the order `order` (its item `order[k]` at `k`), when it holds an item per particle
/// (derived arrays that are empty or stale are left to be rebuilt).
pub(crate) fn reorder<T: Clone>(v: &mut Vec<T>, order: &[usize]) {
    if v.len() == order.len() {
        *v = order.iter().map(|&o| v[o].clone()).collect();
    }
}

/// `v` cut into the pieces of `ranges` (consecutive, from 0).
fn split_ranges<'a, T>(mut v: &'a mut [T], ranges: &[std::ops::Range<usize>]) -> Vec<&'a mut [T]> {
    ranges
        .iter()
        .map(|r| {
            let (a, b) = std::mem::take(&mut v).split_at_mut(r.len());
            v = b;
            a
        })
        .collect()
}

/// The world's worker threads: not saved, not shared between clones (a clone starts its own
/// when it first runs).
#[derive(Default)]
struct TeamSlot(Option<Team>);

impl Clone for TeamSlot {
    fn clone(&self) -> Self {
        TeamSlot(None)
    }
}

impl std::fmt::Debug for TeamSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl Default for WallSlot {
    fn default() -> Self {
        Self { wall_id: FREE, contact: Contact::default() }
    }
}

/// Contact parameters of every pair of particle materials and of each material against the
/// walls, mixed once up front.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct MaterialTable {
    n: usize,
    /// `pair[mi * n + mj]`, symmetric.
    pair: Vec<PairParams>,
    /// `wall[mi]`.
    wall: Vec<PairParams>,
}

/// The parameters of a particle pair (materials `mi`, `mj`).
#[inline]
fn pair_params<'a>(table: &'a Option<MaterialTable>, default: &'a PairParams, mi: u32, mj: u32) -> &'a PairParams {
    match table {
        Some(t) => &t.pair[mi as usize * t.n + mj as usize],
        None => default,
    }
}

/// The parameters of a particle (material `mi`) against the walls.
#[inline]
fn wall_params<'a>(table: &'a Option<MaterialTable>, default: &'a PairParams, mi: u32) -> &'a PairParams {
    match table {
        Some(t) => &t.wall[mi as usize],
        None => default,
    }
}

/// The triangles of each mesh that each particle may touch until the next neighbour build
/// (or until the meshes have moved too far: see [`World::mesh_candidates_fresh`]), so that a
/// wall query visits a few triangles instead of the grid cells around the particle.
#[derive(Debug, Clone, Default)]
pub(crate) struct MeshCandidates {
    /// The triangles of particle `i` and mesh `m` are `tris[start[i * n_meshes + m] ..
    /// start[i * n_meshes + m + 1]]`.
    start: Vec<u32>,
    tris: Vec<u32>,
    /// The drum angle (rad) and the world time (s) of the build.
    pub(crate) theta: f64,
    time: f64,
    /// The largest distance of a particle from the drum axis at the build (m).
    pub(crate) r_max: f64,
    pub(crate) built: bool,
    /// Builds so far.
    pub(crate) builds: u64,
}

/// What the wall caches ([`World::wall_clear`], [`World::mesh_candidates`]) were built from: a
/// run keeps them when this is unchanged (the fields are public and may be edited between runs).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct WallCacheKey {
    n: usize,
    /// A fingerprint of the radii.
    radii: u64,
    skin: f64,
    drum: Option<Drum>,
    planes: usize,
    /// A fingerprint of each mesh: its motion, vertices and triangles.
    meshes: Vec<u64>,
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

/// The DEM world. It serialises completely (particles, contact histories, neighbour list,
/// wall slots, totals, pending events): a run restored from a checkpoint continues on exactly
/// the trajectory of an uninterrupted run. The thread pool is not saved (a restored world runs
/// on one thread until [`World::set_threads`]).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct World {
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
    /// [`World::set_materials`]); `None`: every pair uses `ball_ball` / `ball_wall`.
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
    skin: f64,
    pub(crate) pairs: Vec<Pair>,
    /// Periodic drums: the shift along y that takes each pair's `pos[i] - pos[j]` to the
    /// nearest images, fixed at each neighbour-list build (positions are wrapped into the slice
    /// only then, so it holds until the next build). Empty otherwise.
    #[serde(default)]
    pub(crate) pair_shift: Vec<f64>,
    pub(crate) pair_contacts: Vec<Contact>,
    pub(crate) ref_pos: Vec<DVec3>,
    pub(crate) wall_slots: Vec<[WallSlot; MAX_WALL_CONTACTS]>,
    /// Ended collisions not yet taken by [`World::take_events`].
    pub(crate) events: Vec<CollisionEvent>,
    /// Ore breakage, when enabled ([`World::enable_breakage`]).
    #[serde(default)]
    pub(crate) breakage: Option<Box<crate::breakage::BreakageState>>,
    /// Totals since the last [`World::reset_totals`].
    pub totals: Totals,
    /// Number of neighbour-list builds.
    pub rebuilds: u64,
    /// Contact density of balls on the shell and lifters by angle from the bottom (contacts
    /// summed over the steps sampled, one in [`HISTOGRAM_EVERY`]), when enabled.
    pub shell_histogram: Option<crate::spectrum::AngularHistogram>,
    /// Per-block outputs of the last force evaluation (pair blocks first, then wall blocks).
    #[serde(skip)]
    block_out: Vec<BlockOut>,
    /// [`BlockOut::sums`] of each block of the last force evaluation.
    #[serde(skip)]
    block_sums: Vec<BlockSums>,
    /// Pair blocks in `block_out`.
    #[serde(skip)]
    pair_blocks: usize,
    /// [`Contact::active`] and [`Contact::excluded`] of each listed pair ([`PAIR_ACTIVE`],
    /// [`PAIR_EXCLUDED`]), derived from `pair_contacts`: the pair screening reads these bytes
    /// and not the contacts (176 bytes each) of the pairs apart, most of the list, so that
    /// the step's data stay in a core's cache. Kept by the force loop; every other change of
    /// `pair_contacts` empties it, and the next force evaluation rebuilds it.
    #[serde(skip)]
    pair_flags: Vec<u8>,
    /// Occupied wall slots of each particle (bit `s` for slot `s`), derived from `wall_slots`
    /// (rebuilt whenever its length is off; every other change of `wall_slots` empties it).
    #[serde(skip)]
    wall_busy: Vec<u8>,
    /// Particles that cannot touch a wall until the next neighbour-list build (they were, at
    /// the build, farther than their radius plus half the skin from every wall of the drum);
    /// empty when unknown or when there are planes or meshes (every particle is then queried).
    #[serde(skip)]
    pub(crate) wall_clear: Vec<bool>,
    /// The mesh triangles near each particle (derived, rebuilt when stale).
    #[serde(skip)]
    pub(crate) mesh_candidates: MeshCandidates,
    /// The inputs the wall caches were built from (`None`: not built).
    #[serde(skip)]
    wall_cache_key: Option<WallCacheKey>,
    /// The lifters of the drum, prepared for the contact queries of a run ([`World::run`]).
    #[serde(skip)]
    lifters: PreparedLifters,
    /// Threads of the force loops (1: this thread only).
    #[serde(skip)]
    threads: usize,
    #[serde(skip)]
    team: TeamSlot,
    /// `[h / m, h / I]` of each particle for the kicks of the current step.
    #[serde(skip)]
    kick: Vec<[f64; 2]>,
    #[serde(skip)]
    scratch: StepScratch,
    /// Where the threads' particle ranges start ([`World::thread_ranges`]), and what they were
    /// chosen for (particles, threads, neighbour builds, pairs).
    #[serde(skip)]
    range_starts: Vec<usize>,
    #[serde(skip)]
    range_key: Option<(usize, usize, u64, usize)>,
    /// The next step's first half kick and drift are done, in [`StepScratch::next`], with this
    /// largest squared displacement since the last neighbour build (`None`: not done).
    #[serde(skip)]
    next_drifted: Option<f64>,
    /// How many contacts the kernels evaluate at once (the results do not depend on it).
    #[serde(skip)]
    pub(crate) lane_width: Width,
    /// Keep the particles in a spatial order, renewed at each neighbour build (off by default;
    /// mills turn it on, [`crate::mill::MillSpec::build`]): a thread's range of particles is then a
    /// region of the charge, and few pairs join two threads' ranges (as a charge mixes, particles
    /// of one range spread over the whole mill otherwise). It renumbers the particles: their ids
    /// ([`World::id`]) stay, and collision events name particles by id (breakage records by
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
    next_id: u32,
    /// The largest overlap a contact may reach, as a fraction of the smaller radius of the pair
    /// (of the particle's radius at a wall), before a step fails with [`DemError::Unstable`]
    /// (default [`DEFAULT_MAX_OVERLAP_FRACTION`]). Pairs excluded after a breakage are not
    /// checked.
    #[serde(default = "default_max_overlap_fraction")]
    pub max_overlap_fraction: f64,
    /// The longest time step [`World::run`] accepts, as a fraction of the critical time step of
    /// the stiffest contact ([`World::check_time_step`]; default
    /// [`DEFAULT_MAX_TIME_STEP_FRACTION`]).
    #[serde(default = "default_max_time_step_fraction")]
    pub max_time_step_fraction: f64,
    /// The energy watchdog ([`World::check_energy`]).
    #[serde(skip)]
    watch: Watchdog,
}

/// Default of [`World::max_overlap_fraction`]: 10 % of the radius, about ten times the largest
/// overlap of a well-resolved mill (25 mm steel balls at 10 m/s reach about 1.5 %).
pub const DEFAULT_MAX_OVERLAP_FRACTION: f64 = 0.1;

fn default_max_overlap_fraction() -> f64 {
    DEFAULT_MAX_OVERLAP_FRACTION
}

/// The largest time step accepted, as a fraction of the critical time step of the stiffest
/// contact ([`World::critical_time_step`]); the default of [`World::max_time_step_fraction`].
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

fn default_max_time_step_fraction() -> f64 {
    DEFAULT_MAX_TIME_STEP_FRACTION
}

/// `x` for a message: as Rust prints it, or with an exponent when huge or tiny (`{}` of 1e300
/// prints all its 301 digits).
fn short_num(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e6).contains(&x.abs()) { format!("{x:.3e}") } else { format!("{x}") }
}

/// The most time steps one run may take: 10^9 (some hours of a small scene, days of a lab mill).
/// A duration that needs more, e.g. `settle_s = 1e308` or a time step 10^-300 of the Rayleigh
/// time, is refused by [`step_count`] before it starts instead of running without end.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// The whole steps of `dt` that cover `duration_s` (`ceil`, a duration that is a whole number of
/// steps up to rounding giving exactly that number); an error naming `key` when the duration is
/// negative or not finite, or the count is above [`MAX_STEPS`].
pub fn step_count(key: &str, duration_s: f64, dt: f64) -> Result<u64> {
    if !(duration_s.is_finite() && duration_s >= 0.0) {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{key}: the duration must be finite and not negative, got {} s",
            short_num(duration_s)
        ))));
    }
    let n = (duration_s / dt * (1.0 - 1e-12)).ceil();
    if !(n.is_finite() && n <= MAX_STEPS as f64) {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{key}: {} s at the time step of {dt:.3e} s is {n:.3e} steps, more than the limit of {MAX_STEPS}; \
             shorten it or use a longer time step",
            short_num(duration_s)
        ))));
    }
    Ok(n as u64)
}

/// The most particles a mill, ore-mill or drop-weight run builds unless the user asks for a
/// large run (`allow_large`, `--allow-large`): 100,000, about 0.3 GB ([`BYTES_PER_PARTICLE`]).
/// The largest shipped runs stay far below it: the 1.8 m slice of `comminute validate ct13` has
/// about 4,200 balls, the lab mill with 15 mm balls 2,200, the default lab mill 467.
pub const MAX_PARTICLES: usize = 100_000;

/// The memory a particle takes in a run, for the estimates of [`check_run_size`]: its state
/// (about 0.4 kB), its six wall-contact slots (1.1 kB) and its share of the neighbour list (about
/// six pairs of 200 bytes), rounded up.
pub const BYTES_PER_PARTICLE: f64 = 3_000.0;

/// Refuses a run of about `particles` particles (an estimate made before anything is allocated)
/// above [`MAX_PARTICLES`] unless `allow_large`; `what` says what was estimated and `fix` what the
/// user can change. The message gives the estimate, its memory, the limit and the flag.
pub fn check_run_size(what: &str, particles: f64, allow_large: bool, fix: &str) -> Result<()> {
    if !particles.is_finite() || particles > u32::MAX as f64 {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{what}: about {particles:.3e} particles, more than any run can hold (at most {} particles); {fix}",
            u32::MAX
        ))));
    }
    if particles > MAX_PARTICLES as f64 && !allow_large {
        return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
            "{what}: about {:.0} particles, about {:.1} GB of memory, above the {MAX_PARTICLES} particles a run takes \
             unless asked: {fix}, or ask for a large run (allow_large = true, or --allow-large)",
            particles,
            particles * BYTES_PER_PARTICLE * 1e-9
        ))));
    }
    Ok(())
}

/// The contact that sets the critical time step of a world ([`World::critical_time_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalStep {
    /// The critical time step (s).
    pub time_s: f64,
    /// The particle (its id, [`World::id`]).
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

/// How the user gave the time step, for the messages of [`World::check_time_step_as`].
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
/// [`World::check_energy`]).
///
/// The balance `E_kin + E_pot - E_0 + dissipated - wall work` (with `E_0` the kinetic,
/// potential and elastic contact energy at the baseline) stays within a few per cent of the
/// scale in a resolved run (the dissipation is booked consistently with the integrator; the
/// elastic energy of the contacts at a check, not counted then, only lowers it). A step too long
/// for the stiffness multiplies the energy of every collision it resolves (a 0.016 J collision
/// became 19,051 J), so half the scale separates the two by orders of magnitude.
pub const ENERGY_TOLERANCE: f64 = 0.5;

/// The largest elastic energy an initial overlap may hold, as a fraction of the energy scale of
/// the particles involved ([`World::check_initial_overlaps`]).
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
fn overlap_refused(p: &PairParams, delta: f64, r_eff: f64, r_min: f64, scale: f64) -> Option<f64> {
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
fn wall_name(id: u32) -> String {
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

/// The state of the energy watchdog ([`World::check_energy`]), not saved: a restored world
/// starts a new baseline.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Watchdog {
    /// A baseline is set.
    active: bool,
    /// Kinetic + potential + elastic energy at the baseline (J).
    base: f64,
    /// Dissipated energy less the work of the moving walls since the baseline (J).
    ledger: f64,
    /// The energy that passed through the balance since the baseline: dissipation and the
    /// magnitude of the wall work, step by step (J).
    throughput: f64,
    /// The largest kinetic energy seen, at the baseline and the checks (J).
    ke_max: f64,
    /// Kinetic + potential energy and particle count at the end of the last run, to tell an
    /// edit of the state between runs (which starts a new baseline).
    end: Option<(u64, usize)>,
}

impl World {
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
            block_out: Vec::new(),
            block_sums: Vec::new(),
            pair_blocks: 0,
            pair_flags: Vec::new(),
            wall_busy: Vec::new(),
            wall_clear: Vec::new(),
            mesh_candidates: MeshCandidates::default(),
            wall_cache_key: None,
            lifters: PreparedLifters::default(),
            threads: 1,
            team: TeamSlot(None),
            kick: Vec::new(),
            scratch: StepScratch::default(),
            range_starts: Vec::new(),
            range_key: None,
            next_drifted: None,
            lane_width: Width::Auto,
            sort_particles: false,
            id: Vec::new(),
            next_id: 0,
            max_overlap_fraction: DEFAULT_MAX_OVERLAP_FRACTION,
            max_time_step_fraction: DEFAULT_MAX_TIME_STEP_FRACTION,
            watch: Watchdog::default(),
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
    /// [`World::sort_particles`] renumbers them).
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

    /// Renumbers the particles in a spatial order when [`World::sort_particles`] asks for it:
    /// by cells of one largest diameter, along the particles' longest extent first (the drum
    /// axis of a periodic drum last), so that contiguous ranges of particles are slabs of the
    /// charge. Called at neighbour builds, before the pairs are listed; the contacts go with
    /// their particles (a pair whose order turns is seen from its other particle). The same
    /// positions give the same order, whatever the number of threads.
    fn sort_spatially(&mut self) {
        let n = self.len();
        let r_max = self.radius.iter().fold(0.0_f64, |m, &r| m.max(r));
        let pending = self.breakage.as_ref().is_some_and(|b| !b.pending.is_empty());
        if !self.sort_particles || pending || n < 2 || r_max.is_nan() || r_max <= 0.0 {
            return;
        }
        let (lo, hi) =
            self.pos.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                (lo.min(*p), hi.max(*p))
            });
        let mut extent = (hi - lo).to_array();
        if self.period_y().is_some() {
            extent[1] = -1.0;
        }
        let mut axes = [0usize, 1, 2];
        axes.sort_by(|&a, &b| extent[b].total_cmp(&extent[a]));
        let cell = 2.0 * r_max;
        let (lo, max_cell) = (lo.to_array(), (1u64 << 21) - 1);
        let key = |p: &DVec3| {
            let p = p.to_array();
            axes.iter().fold(0u64, |k, &a| (k << 21) | (((p[a] - lo[a]) / cell).max(0.0) as u64).min(max_cell))
        };
        let keys: Vec<u64> = self.pos.iter().map(key).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| keys[i]);
        if order.iter().enumerate().all(|(k, &i)| k == i) {
            return;
        }
        self.renumber(&order);
    }

    /// Puts particle `order[k]` at index `k`, with its state, contacts and id.
    fn renumber(&mut self, order: &[usize]) {
        debug_assert!(self.next_drifted.is_none());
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
        reorder(&mut self.wall_busy, order);
        reorder(&mut self.kick, order);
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
        self.wall_clear.clear();
    }

    /// Renames the particles of the listed pairs (`new`), dropping the pairs `keep` refuses,
    /// and puts the pairs and their contacts back in pair order. A pair whose order turns is seen
    /// from its other particle ([`Contact::flipped`]).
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
        self.pair_flags.clear();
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

    pub(crate) fn ensure_neighbours(&mut self) -> Result<()> {
        let max_d2 = if self.ref_pos.len() == self.len() {
            self.pos.iter().zip(&self.ref_pos).fold(0.0_f64, |m, (p, r)| m.max(p.distance_squared(*r)))
        } else {
            f64::INFINITY
        };
        self.ensure_neighbours_moved(max_d2)
    }

    /// [`World::ensure_neighbours`] given the largest squared displacement of a particle since the
    /// last build (`INFINITY` when unknown).
    fn ensure_neighbours_moved(&mut self, max_d2: f64) -> Result<()> {
        let n = self.len();
        if self.skin == 0.0 {
            self.skin = self.neighbour_skin();
        }
        let half = 0.5 * self.skin;
        if self.ref_pos.len() == n && max_d2 <= half * half {
            return Ok(());
        }
        let period = self.period_y();
        if let Some(l) = period {
            // Into the slice `0 <= y < L`; between builds positions move less than half the skin.
            for p in &mut self.pos {
                p.y = p.y.rem_euclid(l);
            }
        }
        self.sort_spatially();
        let mut new_pairs = Vec::with_capacity(self.pairs.len().max(4 * n));
        build_pairs_periodic(&self.pos, &self.radius, self.skin, period, &mut new_pairs)?;
        self.pair_shift.clear();
        if let Some(l) = period {
            let pos = &self.pos;
            self.pair_shift
                .extend(new_pairs.iter().map(|&(i, j)| periodic_shift(pos[i as usize].y - pos[j as usize].y, l)));
        }
        // Carry contact state across the rebuild (both lists are sorted).
        let mut new_contacts = vec![Contact::default(); new_pairs.len()];
        let mut k = 0;
        for (m, p) in new_pairs.iter().enumerate() {
            while k < self.pairs.len() && self.pairs[k] < *p {
                // A pair dropped from the list while in contact cannot happen (it is within the
                // skin), but close its event if it does.
                if self.pair_contacts[k].active {
                    let (i, j) = self.pairs[k];
                    let e = self.pair_contacts[k].event(CollisionKind::BallBall, i, j, self.time);
                    self.events.push(e.with_ids(&self.id));
                }
                k += 1;
            }
            if k < self.pairs.len() && self.pairs[k] == *p {
                new_contacts[m] = self.pair_contacts[k];
                k += 1;
            }
        }
        if let Some(b) = &mut self.breakage
            && !b.excluded.is_empty()
        {
            // Excluded pairs keep their rule; those no longer listed have separated.
            let mut kept = std::collections::BTreeSet::new();
            for (m, p) in new_pairs.iter().enumerate() {
                if b.excluded.contains(p) {
                    new_contacts[m].excluded = true;
                    kept.insert(*p);
                }
            }
            b.excluded = kept;
        }
        self.pairs = new_pairs;
        self.pair_contacts = new_contacts;
        self.pair_flags.clear();
        self.ref_pos = self.pos.clone();
        self.rebuilds += 1;
        self.refresh_wall_caches();
        Ok(())
    }

    /// The mesh candidates and [`World::wall_clear`], from the positions of the last neighbour
    /// build.
    fn refresh_wall_caches(&mut self) {
        self.build_mesh_candidates();
        self.update_wall_clear();
    }

    /// The wall caches as a run starts: kept when the walls, the skin and the particle count are
    /// those they were built from and the mesh candidates are still fresh (a mill advances in
    /// chunks of steps, each a run), rebuilt otherwise. Either way the contacts are the same.
    /// The key is taken here only: within a run the walls do not change, and the caches that
    /// neighbour builds refresh keep being built from them.
    fn ensure_wall_caches(&mut self) {
        let key = self.wall_cache_key();
        let fresh = self.meshes.is_empty() || self.mesh_candidates_fresh();
        if !(fresh && self.wall_cache_key.as_ref() == Some(&key)) {
            self.refresh_wall_caches();
        }
        self.wall_cache_key = Some(key);
    }

    /// What the wall caches depend on, now.
    fn wall_cache_key(&self) -> WallCacheKey {
        use std::hash::{Hash, Hasher};
        let meshes = self
            .meshes
            .iter()
            .map(|m| {
                let mut h = std::collections::hash_map::DefaultHasher::new();
                match m.motion {
                    MeshMotion::Rotating => 0u8.hash(&mut h),
                    MeshMotion::Translating { velocity_m_s, offset_m } => {
                        1u8.hash(&mut h);
                        velocity_m_s.to_array().map(f64::to_bits).hash(&mut h);
                        offset_m.to_array().map(f64::to_bits).hash(&mut h);
                    }
                }
                for v in m.mesh.vertices() {
                    v.to_array().map(f64::to_bits).hash(&mut h);
                }
                m.mesh.triangles().hash(&mut h);
                h.finish()
            })
            .collect();
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for r in &self.radius {
            r.to_bits().hash(&mut h);
        }
        WallCacheKey {
            n: self.len(),
            radii: h.finish(),
            skin: self.neighbour_skin(),
            drum: self.drum.as_ref().map(|ds| ds.drum.clone()),
            planes: self.planes.len(),
            meshes,
        }
    }

    /// [`World::mesh_candidates`] at the positions of the last neighbour build, the current drum
    /// angle and time: the triangles within the particle's radius plus the skin. Half the skin
    /// covers the particle's motion until the next build, the other half the meshes' motion
    /// until [`World::mesh_candidates_fresh`] says they are stale.
    fn build_mesh_candidates(&mut self) {
        let mc = &mut self.mesh_candidates;
        mc.built = false;
        mc.start.clear();
        mc.tris.clear();
        if self.meshes.is_empty() || self.ref_pos.len() != self.pos.len() || self.skin <= 0.0 {
            return;
        }
        let pose = self.drum.as_ref().map(|ds| DrumPose::new(ds.theta, ds.omega));
        mc.start.push(0);
        for (p, r) in self.ref_pos.iter().zip(&self.radius) {
            for m in &self.meshes {
                let q = m.mesh_frame_point(*p, pose.as_ref(), self.time);
                m.mesh.candidates(q, r + self.skin, &mut mc.tris);
                mc.start.push(mc.tris.len() as u32);
            }
        }
        mc.theta = pose.map_or(0.0, |p| p.theta());
        mc.time = self.time;
        mc.r_max = self.ref_pos.iter().fold(0.0_f64, |m, p| m.max((p.x * p.x + p.z * p.z).sqrt()));
        mc.built = true;
        mc.builds += 1;
    }

    /// Whether the mesh candidates still hold every triangle a particle can touch: a particle
    /// is within half the skin of its position at the last neighbour build, and the meshes have
    /// moved less than half the skin since the candidates were built (a rotating mesh: the
    /// angle turned times the largest distance from the axis; a translating one: its speed
    /// times the time elapsed).
    pub(crate) fn mesh_candidates_fresh(&self) -> bool {
        let mc = &self.mesh_candidates;
        if !mc.built || mc.start.len() != self.len() * self.meshes.len() + 1 {
            return false;
        }
        let half = 0.5 * self.skin;
        let theta = self.drum.as_ref().map_or(0.0, |ds| ds.theta);
        self.meshes.iter().all(|m| match m.motion {
            MeshMotion::Rotating => (theta - mc.theta).abs() * mc.r_max <= half,
            MeshMotion::Translating { velocity_m_s, .. } => velocity_m_s.length() * (self.time - mc.time).abs() <= half,
        })
    }

    /// [`World::wall_clear`] from the positions of the last neighbour build: a particle moves
    /// less than half the skin before the next one, the drum's walls (shell, lifter tops, end
    /// plates) are the same at every angle, and the mesh candidates cover the meshes' motion.
    fn update_wall_clear(&mut self) {
        self.wall_clear.clear();
        let nm = self.meshes.len();
        if !self.planes.is_empty() || self.ref_pos.len() != self.len() || (nm > 0 && !self.mesh_candidates.built) {
            return;
        }
        let half = 0.5 * self.skin;
        let (drum, start) = (&self.drum, &self.mesh_candidates.start);
        self.wall_clear.extend(self.ref_pos.iter().zip(&self.radius).enumerate().map(|(i, (&p, &r))| {
            drum.as_ref().is_none_or(|ds| ds.drum.clear_of_walls(p, r + half))
                && (nm == 0 || start[i * nm] == start[(i + 1) * nm])
        }));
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
    fn check_periodic(&self) -> Result<()> {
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

    /// Sets the number of threads of the force computation (1 = this thread only). Results do
    /// not depend on it: contacts are evaluated independently and summed in a fixed order. The
    /// extra threads are started here and live as long as the world; between steps of a run they
    /// wait spinning (they sleep once the world has been idle for a few milliseconds).
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        let threads = threads.max(1);
        self.team = TeamSlot(None);
        self.threads = threads;
        self.start_team()
    }

    fn start_team(&mut self) -> Result<()> {
        let threads = self.threads.max(1);
        if threads > 1 && self.team.0.as_ref().is_none_or(|t| t.threads() != threads) {
            self.team =
                TeamSlot(Some(Team::new(threads).map_err(|e| DemError::Threads(format!("{threads} threads: {e}")))?));
        }
        Ok(())
    }

    /// Threads of the force computation.
    pub fn threads(&self) -> usize {
        self.threads.max(1)
    }

    /// Empties the caches derived from the contacts (`pair_flags`, `wall_busy`) after a change
    /// of `pair_contacts` or `wall_slots` outside the force loop: the next force evaluation
    /// rebuilds them.
    pub(crate) fn invalidate_contact_flags(&mut self) {
        self.pair_flags.clear();
        self.wall_busy.clear();
    }

    /// The occupied-slot masks, from the wall slots.
    fn rebuild_wall_busy(&mut self) {
        self.wall_busy.clear();
        self.wall_busy.extend(self.wall_slots.iter().map(occupied_slots));
    }

    /// The particles of each thread, in contiguous ranges: a thread moves and sums its
    /// particles, and evaluates the pair blocks whose first pair's `i` is among them and the wall
    /// blocks that start among them. Pairs are sorted by `i`, so that most of a thread's pairs
    /// join two of its own particles, which stay in its cache from step to step. The ranges share
    /// the work out evenly (pairs by their `i`, see [`RANGE_PARTICLE_COST`]), start at multiples
    /// of [`WALL_BLOCK`] particles (so that each thread has whole wall blocks) and are chosen again after each
    /// neighbour build. They decide who computes what, never the results.
    fn thread_ranges(&mut self) -> Vec<std::ops::Range<usize>> {
        let (n, threads) = (self.len(), self.threads_running());
        let key = (n, threads, self.rebuilds, self.pairs.len());
        if self.range_key != Some(key) {
            self.range_key = Some(key);
            self.range_starts.clear();
            self.range_starts.push(0);
            if threads > 1 {
                let cost = self.range_costs();
                let total: f64 = cost.iter().sum();
                let mut acc = 0.0;
                for (i, c) in cost.iter().enumerate() {
                    let next = self.range_starts.len();
                    if next < threads && acc >= total * next as f64 / threads as f64 {
                        let start = (i + WALL_BLOCK / 2) / WALL_BLOCK * WALL_BLOCK;
                        self.range_starts.push(start.min(n).max(*self.range_starts.last().unwrap_or(&0)));
                    }
                    acc += c;
                }
                self.range_starts.resize(threads, n);
            }
        }
        let s = &self.range_starts;
        (0..threads).map(|t| s[t]..s.get(t + 1).copied().unwrap_or(n)).collect()
    }

    /// The expected work of each particle in a step, for [`World::thread_ranges`]: its pairs in
    /// the neighbour list (as `i`), those in contact, its wall contacts.
    fn range_costs(&self) -> Vec<f64> {
        let mut cost = vec![RANGE_PARTICLE_COST; self.len()];
        for (&(i, _), c) in self.pairs.iter().zip(&self.pair_contacts) {
            cost[i as usize] += if c.active { RANGE_CONTACT_COST } else { 1.0 };
        }
        for (c, busy) in cost.iter_mut().zip(&self.wall_busy) {
            *c += RANGE_WALL_CONTACT_COST * f64::from(busy.count_ones());
        }
        cost
    }

    /// Threads of the running team (1 without one).
    fn threads_running(&self) -> usize {
        self.team.0.as_ref().map_or(1, Team::threads)
    }

    /// Gravity, ball-ball and ball-wall forces and, with `kick`, the second half kick (into
    /// `vel` and `omega`) and the work of the rolling torques at the end-of-step spins; with
    /// `drift` as well, the next step's first half kick and drift (with the step `drift`, s),
    /// into [`StepScratch::next`], which that step takes up (see [`World::next_drifted`]), on the
    /// same threads: it saves a pass over the particles and, on several threads, a hand-over.
    ///
    /// In two phases: first the pairs and the particles' walls in fixed blocks, each evaluated on
    /// its own (by whichever thread takes it) into its own output; then each thread's range of
    /// particles sums the outputs onto its particles (every particle in pair order, then its
    /// walls: the order of a sum over all contacts) and kicks them. Each thread works
    /// preferably on the same pairs, walls and particles from step to step (they stay in its
    /// cache). The outcome does not depend on the number of threads.
    fn forces(&mut self, kick: bool, drift: Option<f64>) {
        let drift = drift.filter(|_| kick);
        let n = self.len();
        let (dt, t) = (self.dt, self.time);
        let self_steps = self.steps;
        if self.wall_busy.len() != n {
            self.rebuild_wall_busy();
        }
        if self.pair_flags.len() != self.pair_contacts.len() {
            self.pair_flags.clear();
            self.pair_flags.extend(self.pair_contacts.iter().map(Contact::flags));
        }
        if !self.meshes.is_empty() && !self.mesh_candidates_fresh() {
            self.refresh_wall_caches();
        }
        if self.kick.len() != n {
            self.update_kicks(0.5 * dt);
        }
        let threads = self.threads_running();
        let ranges = self.thread_ranges();
        let mut max_d2 = None;
        let n_pairs = self.pairs.len();
        let pair_blocks = n_pairs.div_ceil(PAIR_BLOCK);
        let wall_blocks = n.div_ceil(WALL_BLOCK);
        let blocks = pair_blocks + wall_blocks;
        self.block_out.resize_with(blocks, BlockOut::default);
        self.block_sums.resize(blocks, BlockSums::default());
        self.pair_blocks = pair_blocks;
        let sc = &mut self.scratch;
        sc.vel_end.resize(n, DVec3::ZERO);
        sc.omega_end.resize(n, DVec3::ZERO);
        sc.roll.resize(n, DVec3::ZERO);
        sc.rolling.resize(wall_blocks, 0.0);
        if drift.is_some() {
            for v in &mut sc.next {
                v.resize(n, DVec3::ZERO);
            }
        }
        let World {
            pos,
            vel,
            omega,
            vel_pred,
            omega_pred,
            radius,
            mass,
            force,
            torque,
            pairs,
            pair_shift,
            pair_contacts,
            pair_flags,
            ball_ball,
            ball_wall,
            materials,
            material,
            drum,
            planes,
            meshes,
            wall_slots,
            wall_busy,
            block_out,
            block_sums,
            shell_histogram,
            lifters,
            wall_clear,
            mesh_candidates,
            team,
            kick: kicks,
            scratch,
            gravity,
            ref_pos,
            lane_width,
            breakage,
            ..
        } = self;
        let ctx = ForceCtx {
            pos,
            vel,
            omega,
            vel_pred,
            omega_pred,
            radius,
            mass,
            material,
            materials,
            ball_ball,
            ball_wall,
            pairs,
            pair_shift,
            drum,
            pose: drum.as_ref().map(|ds| DrumPose::new(ds.theta, ds.omega)),
            lifters,
            planes,
            meshes,
            wall_clear: if wall_clear.len() == n { wall_clear } else { &[] },
            mesh_candidates: mesh_candidates.built.then_some((&mesh_candidates.start[..], &mesh_candidates.tris[..])),
            histogram: shell_histogram.is_some() && self_steps.is_multiple_of(HISTOGRAM_EVERY),
            pair_kind: match &*materials {
                Some(t) => LaneKind::shared(t.pair.iter()),
                None => Some(LaneKind::of(ball_ball)),
            },
            lane_width: *lane_width,
            kick: kicks,
            ranges: &ranges,
            ref_pos: if ref_pos.len() == n { ref_pos } else { &[] },
            gravity: *gravity,
            dt,
            t,
        };
        {
            let mut outs = block_out.iter_mut().zip(block_sums.iter_mut());
            let mut jobs: Vec<Job<'_>> = Vec::with_capacity(blocks);
            for (b, (contacts, flags)) in
                pair_contacts.chunks_mut(PAIR_BLOCK).zip(pair_flags.chunks_mut(PAIR_BLOCK)).enumerate()
            {
                let (out, sums) = outs.next().expect("a block output per block");
                jobs.push(Job::Pairs { k0: b * PAIR_BLOCK, contacts, flags, out, sums });
            }
            for (b, (slots, busy)) in
                wall_slots.chunks_mut(WALL_BLOCK).zip(wall_busy.chunks_mut(WALL_BLOCK)).enumerate()
            {
                let (out, sums) = outs.next().expect("a block output per block");
                jobs.push(Job::Walls { i0: b * WALL_BLOCK, slots, busy, out, sums });
            }
            let StepScratch { vel_end, omega_end, roll, rolling, next, ended } = scratch;
            debug_assert!(ranges.iter().all(|r| r.start.is_multiple_of(WALL_BLOCK) || r.is_empty()));
            let block_ranges: Vec<_> =
                ranges.iter().map(|r| r.start.div_ceil(WALL_BLOCK)..r.end.div_ceil(WALL_BLOCK)).collect();
            let mut nexts: Vec<Option<[&mut [DVec3]; 5]>> = match drift {
                Some(_) => {
                    let [a, b, c, d, e] = next;
                    let mut parts = [a, b, c, d, e].map(|v| split_ranges(v, &ranges).into_iter());
                    (0..threads).map(|_| Some(parts.each_mut().map(|p| p.next().expect("a part per range")))).collect()
                }
                None => (0..threads).map(|_| None).collect(),
            };
            // Breakage: each range's particles receive their loading energy in its sums.
            let shares;
            ended.resize_with(threads, Vec::new);
            let receipts: Vec<Option<Receipts<'_>>> = match breakage.as_deref_mut() {
                Some(b) => {
                    let crate::breakage::BreakageState { spec, strength, episode_j, loaded, .. } = b;
                    shares =
                        crate::breakage::BreakageShares { strength, share: &spec.share, wall_share: &spec.wall_share };
                    let shares = &shares;
                    split_ranges(episode_j, &ranges)
                        .into_iter()
                        .zip(split_ranges(loaded, &ranges))
                        .zip(ended.iter_mut())
                        .map(|((episode_j, loaded), ended)| {
                            ended.clear();
                            Some(Receipts { episode_j, loaded, state: shares, ended })
                        })
                        .collect()
                }
                None => (0..threads).map(|_| None).collect(),
            };
            let mut sums: Vec<SumJob<'_>> = split_ranges(force, &ranges)
                .into_iter()
                .zip(split_ranges(torque, &ranges))
                .zip(split_ranges(roll, &ranges))
                .zip(split_ranges(vel_end, &ranges).into_iter().zip(split_ranges(omega_end, &ranges)))
                .zip(split_ranges(rolling, &block_ranges).into_iter().zip(nexts.iter_mut()))
                .zip(ranges.iter().zip(receipts))
                .map(|(((((force, torque), roll), (vel_end, omega_end)), (rolling, next)), (r, receipts))| SumJob {
                    i0: r.start,
                    force,
                    torque,
                    roll,
                    vel_end,
                    omega_end,
                    rolling,
                    next: next.take(),
                    max_d2: 0.0,
                    receipts,
                })
                .collect();
            // A block is the thread's whose range holds its first particle.
            let block_owner = |k: usize| {
                let i = if k < pair_blocks { pairs[k * PAIR_BLOCK].0 as usize } else { (k - pair_blocks) * WALL_BLOCK };
                range_of(&ranges, i)
            };
            let ctx = &ctx;
            phases(
                team.0.as_ref(),
                &mut jobs,
                &block_owner,
                &|job| run_job(ctx, job),
                &mut sums,
                &|k| k,
                &|s, jobs| sum_job(ctx, s, jobs, kick, drift),
            );
            if drift.is_some() {
                let known = !ctx.ref_pos.is_empty();
                max_d2 = Some(if known { sums.iter().fold(0.0_f64, |m, s| m.max(s.max_d2)) } else { f64::INFINITY });
            }
        }
        self.next_drifted = max_d2;
        if kick {
            std::mem::swap(&mut self.vel, &mut self.scratch.vel_end);
            std::mem::swap(&mut self.omega, &mut self.scratch.omega_end);
        }
        // Totals, events and the breakage energy in block order.
        let (mut e_n, mut e_t) = (0.0, 0.0);
        let mut e_rolling = 0.0;
        let mut pair_contacts = 0u64;
        let mut breakage = self.breakage.take();
        for (out, sums) in self.block_out[..pair_blocks].iter().zip(&self.block_sums) {
            if sums.events > 0 {
                self.events.extend(out.events.iter().map(|e| e.with_ids(&self.id)));
            }
            e_n += sums.totals.e_n;
            e_t += sums.totals.e_t;
            pair_contacts += sums.totals.contacts;
            // (The loading energies were received in the sums.)
            if let Some(b) = &mut breakage
                && sums.released > 0
            {
                for o in out.pair_hits.iter().filter(|o| o.flags & HIT_RELEASED != 0) {
                    b.excluded.remove(&self.pairs[o.k as usize]);
                }
            }
        }
        let mut drum_torque = 0.0;
        let mut drum_torque_rolling = 0.0;
        let mut wall_work = 0.0;
        let mut other_wall_work = 0.0;
        let mut wall_contacts = 0u64;
        let mut rolling_spin = 0.0;
        for (out, sums) in self.block_out[pair_blocks..blocks].iter().zip(&self.block_sums[pair_blocks..]) {
            let b = &sums.totals;
            e_n += b.e_n;
            e_t += b.e_t;
            wall_contacts += b.contacts;
            drum_torque += b.drum_torque;
            drum_torque_rolling += b.drum_torque_rolling;
            wall_work += b.wall_work;
            other_wall_work += b.other_wall_work;
            rolling_spin += b.rolling_spin;
            if sums.events > 0 {
                self.events.extend(out.events.iter().map(|e| e.with_ids(&self.id)));
            }
            if let Some(h) = &mut self.shell_histogram
                && sums.angles > 0
            {
                for &a in &out.angles {
                    h.add(a, 1.0);
                }
            }
        }
        if let Some(b) = &mut breakage {
            // The episodes that ended, in particle order (the ranges are in order).
            for e in &self.scratch.ended[..threads] {
                b.pending.extend_from_slice(e);
            }
        }
        self.breakage = breakage;
        if kick {
            e_rolling = self.scratch.rolling.iter().sum::<f64>() + rolling_spin;
        }
        let tot = &mut self.totals;
        tot.drum_torque_integral += drum_torque * dt;
        tot.drum_torque_integral_no_rolling += (drum_torque - drum_torque_rolling) * dt;
        tot.wall_work += wall_work;
        tot.e_normal += e_n;
        tot.e_tangential += e_t;
        tot.e_rolling += e_rolling * dt;
        tot.time += dt;
        let diss = e_n + e_t + e_rolling * dt;
        self.watch.ledger += diss - wall_work - other_wall_work;
        self.watch.throughput += diss.abs() + wall_work.abs() + other_wall_work.abs();
        tot.pair_contact_steps += pair_contacts;
        tot.wall_contact_steps += wall_contacts;
        tot.steps += 1;
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<()> {
        self.run(1)
    }

    /// Advances `n` steps (on the world's threads, see [`World::set_threads`]; they wake up at
    /// the first step of a call when the world has been idle, so advance many steps per call).
    pub fn run(&mut self, n: u64) -> Result<()> {
        self.sync_breakage()?;
        self.check_periodic()?;
        self.check_bodies()?;
        if let Some(t) = &self.materials
            && let Some((k, &m)) = self.material.iter().enumerate().find(|(_, m)| **m as usize >= t.n)
        {
            return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
                "particle {k} has material {m}, but the material table has {} materials",
                t.n
            ))));
        }
        self.check_time_step()?;
        self.start_team()?;
        // The state may have been edited since the last run: a new baseline for the watchdog.
        let n_now = self.len();
        if self.watch.end != Some(((self.kinetic_energy() + self.potential_energy()).to_bits(), n_now)) {
            self.watch_baseline();
        }
        // The drum, the walls or the skin may have been edited between runs.
        self.ensure_wall_caches();
        // Within a run the drum turns, its lifters stay.
        self.lifters = self.drum.as_ref().map(|ds| ds.drum.prepare()).unwrap_or_default();
        // The kick factors follow the masses, which change within a run only by breakage (which
        // updates them); between runs the public fields may have been edited.
        self.update_kicks(0.5 * self.dt);
        self.run_here(n)?;
        self.watch.end = Some(((self.kinetic_energy() + self.potential_energy()).to_bits(), self.len()));
        Ok(())
    }

    fn run_here(&mut self, n: u64) -> Result<()> {
        // The state may have been edited since the last run.
        self.next_drifted = None;
        for k in 0..n {
            // The last step of the run leaves the next step's kick and drift to the next run.
            self.step_here(k + 1 < n)?;
        }
        Ok(())
    }

    /// One step; with `then_drift`, the force evaluation also does the next step's first half
    /// kick and drift.
    fn step_here(&mut self, then_drift: bool) -> Result<()> {
        let h = 0.5 * self.dt;
        if self.steps == 0 && self.ref_pos.is_empty() {
            self.vel_pred.copy_from_slice(&self.vel);
            self.omega_pred.copy_from_slice(&self.omega);
            self.ensure_neighbours()?;
            self.forces(false, None);
            self.check_overlaps()?;
            self.reset_totals();
            self.events.clear();
            self.watch_baseline();
        }
        if self.kick.len() != self.len() {
            self.update_kicks(h);
        }
        let dt = self.dt;
        // Half kick and drift, in one pass with the end-of-step velocities predicted with the
        // previous forces, for the energy accounting (the forces themselves use the half-step
        // velocities, as LIGGGHTS' nve/sphere does), and the largest displacement since the last
        // neighbour build.
        let max_d2 = match self.next_drifted.take() {
            // Done by the last force evaluation (the same operations, on the same particles).
            Some(max_d2) if self.scratch.next[0].len() == self.len() => {
                let [x, v, w, vp, wp] = &mut self.scratch.next;
                std::mem::swap(&mut self.pos, x);
                std::mem::swap(&mut self.vel, v);
                std::mem::swap(&mut self.omega, w);
                std::mem::swap(&mut self.vel_pred, vp);
                std::mem::swap(&mut self.omega_pred, wp);
                max_d2
            }
            _ => self.kick_and_drift(dt),
        };
        if let Some(d) = &mut self.drum {
            d.theta += d.omega * self.dt;
        }
        self.time += self.dt;
        self.steps += 1;
        if self.breakage.as_ref().is_some_and(|b| !b.pending.is_empty()) {
            self.apply_breakage()?;
            // Breakage moves mass and energy between particles and the fines: a new baseline.
            self.watch.active = false;
            self.update_kicks(h);
            for (((vp, wp), (v, w)), (f, (tq, k))) in self
                .vel_pred
                .iter_mut()
                .zip(self.omega_pred.iter_mut())
                .zip(self.vel.iter().zip(&self.omega))
                .zip(self.force.iter().zip(self.torque.iter().zip(&self.kick)))
            {
                *vp = *v + *f * k[0];
                *wp = *w + *tq * k[1];
            }
            self.ensure_neighbours()?;
        } else {
            self.ensure_neighbours_moved(max_d2)?;
        }
        // The forces and the second half kick (with the rolling work at the end-of-step spins).
        self.forces(true, (then_drift && self.len() <= FUSED_DRIFT_MAX).then_some(dt));
        self.check_overlaps()?;
        if self.steps.is_multiple_of(256) {
            self.check()?;
            self.check_energy()?;
        }
        Ok(())
    }

    /// The first half kick and the drift, in one pass, with the end-of-step velocities predicted
    /// with the previous forces (for the energy accounting; the forces themselves use the
    /// half-step velocities); returns the largest squared displacement since the last neighbour
    /// build (`INFINITY` when unknown). Each thread moves its range of particles (those it sums
    /// the forces of); every particle is updated alone, so the result does not depend on it.
    fn kick_and_drift(&mut self, dt: f64) -> f64 {
        let n = self.len();
        let known = self.ref_pos.len() == n;
        let ranges = self.thread_ranges();
        let mut jobs: Vec<_> = split_ranges(&mut self.vel, &ranges)
            .into_iter()
            .zip(split_ranges(&mut self.omega, &ranges))
            .zip(split_ranges(&mut self.pos, &ranges))
            .zip(split_ranges(&mut self.vel_pred, &ranges).into_iter().zip(split_ranges(&mut self.omega_pred, &ranges)))
            .zip(&ranges)
            .map(|((((v, w), x), (vp, wp)), r)| (r.start, v, w, x, vp, wp, 0.0_f64))
            .collect();
        let (force, torque, kick, refs) = (&self.force, &self.torque, &self.kick, &self.ref_pos);
        one_phase(self.team.0.as_ref(), &mut jobs, &|k| k, &|(k0, v, w, x, vp, wp, max_d2)| {
            let ks = *k0..*k0 + v.len();
            let (force, torque, kick) = (&force[ks.clone()], &torque[ks.clone()], &kick[ks.clone()]);
            let refs = if known { &refs[ks] } else { &[] };
            // In a local: the jobs share cache lines, which would pass between the cores at
            // every particle if each wrote its maximum there.
            let mut d2 = 0.0_f64;
            for (m, ((v, w), (x, (vp, wp)))) in
                v.iter_mut().zip(w.iter_mut()).zip(x.iter_mut().zip(vp.iter_mut().zip(wp.iter_mut()))).enumerate()
            {
                let (f, tq, kk) = (force[m], torque[m], kick[m]);
                *v += f * kk[0];
                *w += tq * kk[1];
                *x += *v * dt;
                *vp = *v + f * kk[0];
                *wp = *w + tq * kk[1];
                if let Some(r) = refs.get(m) {
                    d2 = d2.max(x.distance_squared(*r));
                }
            }
            *max_d2 = d2;
        });
        if known { jobs.iter().fold(0.0_f64, |m, j| m.max(j.6)) } else { f64::INFINITY }
    }

    /// The half-kick factors `h / m` and `h / I` of every particle (the same divisions as in
    /// each kick, once per step).
    fn update_kicks(&mut self, h: f64) {
        self.kick.clear();
        self.kick.extend(self.mass.iter().zip(&self.inertia).map(|(&m, &j)| [h / m, h / j]));
    }

    /// Fails on a contact of the last force evaluation that overlaps more than
    /// [`World::max_overlap_fraction`].
    fn check_overlaps(&self) -> Result<()> {
        let limit = self.max_overlap_fraction;
        let worst =
            self.block_sums.iter().map(|o| o.worst_overlap).fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        if worst.0 > limit {
            return Err(DemError::Unstable {
                time_s: self.time,
                particle: self.id(worst.1 as usize) as usize,
                message: format!(
                    "a contact overlaps {:.1} % of the radius (limit {:.1} %): the time step ({} s) is too long for \
                     these impacts, or particles were placed overlapping; reduce the time step (a fraction 0.1 to 0.2 \
                     of the Rayleigh time, M-37) or check the initial positions",
                    100.0 * worst.0,
                    100.0 * limit,
                    self.dt
                ),
            });
        }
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

    /// [`World::check_time_step_as`] with the key `dt` (the world's [`World::dt`]).
    pub fn check_time_step(&self) -> Result<()> {
        self.check_time_step_as(TimeStepKey::Seconds("dt"))
    }

    /// Refuses a time step that is zero, negative, not finite, or longer than
    /// [`World::max_time_step_fraction`] of the critical time step of the stiffest contact
    /// ([`World::critical_time_step`]); the message names the user's `key`, the contact and
    /// particle that set the limit, the limit, and what to do. [`World::run`] calls it before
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
    /// ([`World::id`]), the overlap, its energy and the largest overlap allowed. The specs call it
    /// as they build (scenes, drop-weight tests); [`World::run`] does not (a world built by hand
    /// may start in contact on purpose, [`World::max_overlap_fraction`] bounds it there).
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

    /// Starts a new baseline of the energy watchdog: the kinetic, potential and elastic contact
    /// energy now.
    fn watch_baseline(&mut self) {
        let ke = self.kinetic_energy();
        self.watch = Watchdog {
            active: true,
            base: ke + self.potential_energy() + self.contact_elastic_energy(),
            ledger: 0.0,
            throughput: 0.0,
            ke_max: ke,
            end: None,
        };
    }

    /// The energy watchdog, run every 256 steps: fails with [`DemError::Unstable`] when the
    /// energy balance since the baseline (set as a run starts, after the state was edited between
    /// runs, and after each breakage) shows energy created from nothing, `E_kin + E_pot - E_0 +
    /// dissipated - wall work` (the work of the turning drum and the moving walls, M-39), above
    /// [`ENERGY_TOLERANCE`] of the run's energy scale: the largest kinetic energy seen, or the
    /// energy passed through the balance (dissipation and wall work, so that a drum feeding a
    /// charge for minutes keeps its tolerance in proportion), whichever is larger, and at least a
    /// round-off floor. The message names the step, the particle with the largest kinetic
    /// energy (and what it touches) and the likely causes. The elastic energy of the contacts
    /// at the check is not counted (it can only hide energy, never create it). Costs two sums
    /// over the particles.
    pub fn check_energy(&mut self) -> Result<()> {
        if !self.watch.active {
            self.watch_baseline();
            return Ok(());
        }
        let (ke, pe) = (self.kinetic_energy(), self.potential_energy());
        let w = &mut self.watch;
        w.ke_max = w.ke_max.max(ke);
        let created = ke + pe + w.ledger - w.base;
        let scale = w.ke_max.max(w.throughput);
        let floor = 1e-9 * (w.base.abs() + pe.abs() + ke);
        if !(created > ENERGY_TOLERANCE * scale && created > floor) {
            return Ok(());
        }
        let (base, ledger) = (w.base, w.ledger);
        let ke_of = |i: usize| {
            0.5 * self.mass[i] * self.vel[i].length_squared() + 0.5 * self.inertia[i] * self.omega[i].length_squared()
        };
        let i = (0..self.len()).max_by(|&a, &b| ke_of(a).total_cmp(&ke_of(b))).unwrap_or(0);
        let partner = self
            .pairs
            .iter()
            .zip(&self.pair_contacts)
            .find(|((a, b), c)| c.active && (*a as usize == i || *b as usize == i))
            .map(|(&(a, b), _)| if a as usize == i { b } else { a });
        let touching = match partner {
            Some(j) => format!(", in contact with particle {}", self.id(j as usize)),
            None if self.wall_slots.get(i).is_some_and(|s| occupied_slots(s) != 0) => ", in contact with a wall".into(),
            None => String::new(),
        };
        let ratio = self
            .critical_time_step()
            .map_or(String::new(), |c| format!(", {:.3} of the critical time step", self.dt / c.time_s));
        Err(DemError::Unstable {
            time_s: self.time,
            particle: self.id(i) as usize,
            message: format!(
                "energy created from nothing at step {}: kinetic + potential energy {:.6e} J plus {:.6e} J dissipated \
                 less wall work exceeds the {:.6e} J at the baseline by {:.6e} J, {:.3} times the run's energy scale \
                 {:.6e} J (tolerance {ENERGY_TOLERANCE}); particle {} has the largest kinetic energy ({:.6e} J){touching}. \
                 Likely causes: the time step ({} s{ratio}) is too long for the contact stiffness, or particles \
                 started overlapping; reduce the time step or check the initial positions",
                self.steps,
                ke + pe,
                ledger,
                base,
                created,
                created / scale.max(f64::MIN_POSITIVE),
                scale,
                self.id(i),
                ke_of(i),
                self.dt
            ),
        })
    }

    /// Refuses a particle whose radius, mass or moment of inertia is not finite and positive
    /// (e.g. a size of 1e308 m, whose mass overflows), before any step uses it.
    fn check_bodies(&self) -> Result<()> {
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

/// The thread whose range ([`World::thread_ranges`]) holds particle `i`.
#[inline]
fn range_of(ranges: &[std::ops::Range<usize>], i: usize) -> usize {
    ranges.partition_point(|r| r.end <= i).min(ranges.len() - 1)
}

/// One thread's share of the sums of a force evaluation (see [`World::forces`]): the forces and
/// torques on its particles, gravity first, then the pair contacts in pair order, then the walls
/// (for each particle, the order of a sequential sum over all contacts); with `kick`, the
/// second half kick into [`StepScratch::vel_end`] and the work of the rolling torques at the
/// end-of-step spins. The kinetic energy a rolling torque removes over the two half kicks it
/// acts in is `tau . omega(n+1) dt`; with the half-step spin instead, a constant torque whose
/// relative spin flips sign from step to step (neighbours spinning alike) would be booked
/// `|tau| |w|` per step that it never takes.
fn sum_job(ctx: &ForceCtx<'_>, s: &mut SumJob<'_>, jobs: &Finished<'_, Job<'_>>, kick: bool, drift: Option<f64>) {
    let (i0, len) = (s.i0, s.force.len());
    for (m, ((f, tq), rl)) in s.force.iter_mut().zip(s.torque.iter_mut()).zip(s.roll.iter_mut()).enumerate() {
        *f = ctx.gravity * ctx.mass[i0 + m];
        *tq = DVec3::ZERO;
        *rl = DVec3::ZERO;
    }
    let mine = |p: u32| {
        let m = (p as usize).wrapping_sub(i0);
        (m < len).then_some(m)
    };
    {
        // Of length `len`: the range checks above are the bounds checks.
        let (force, torque, roll) = (&mut s.force[..len], &mut s.torque[..len], &mut s.roll[..len]);
        // Breakage: the loading energy of the contacts, to the particles as their materials
        // share it, in the order of the pairs and then of the walls, as one thread would.
        let mut receipts = s.receipts.as_mut();
        let dt = ctx.dt;
        // For each particle, in pair order: first the pairs `(q, p)` of smaller `q` (in blocks of
        // pairs wholly below the range only those joining a particle of another range can reach
        // it: the block's cross list), then its own pairs `(p, r)`; the blocks of pairs above the
        // range cannot reach it (`i < j`).
        let mut add = |o: &PairHit| {
            let (i, j) = ctx.pairs[o.k as usize];
            let (mi, mj) = (mine(i), mine(j));
            if o.flags & HIT_TOUCHING != 0 {
                if let Some(m) = mi {
                    force[m] += o.force_i;
                    torque[m] += o.torque_i;
                }
                if let Some(m) = mj {
                    force[m] -= o.force_i;
                    torque[m] += o.torque_j;
                }
                if o.load_w > 0.0
                    && let Some(r) = receipts.as_deref_mut()
                {
                    let share = r.state.share[ctx.material[i as usize] as usize][ctx.material[j as usize] as usize];
                    if let Some(m) = mi {
                        r.receive(m, i as usize, share * o.load_w * dt);
                    }
                    if let Some(m) = mj {
                        r.receive(m, j as usize, (1.0 - share) * o.load_w * dt);
                    }
                }
            }
            if o.flags & HIT_ACTIVE != 0 {
                if let Some(m) = mi {
                    roll[m] += o.roll_i;
                }
                if let Some(m) = mj {
                    roll[m] += o.roll_j;
                }
            }
        };
        let n_pairs = ctx.pairs.len();
        let pair_blocks = n_pairs.div_ceil(PAIR_BLOCK);
        debug_assert_eq!(jobs.len(), pair_blocks + ctx.pos.len().div_ceil(WALL_BLOCK));
        for b in 0..pair_blocks {
            let k0 = b * PAIR_BLOCK;
            let (first_i, last_i) =
                (ctx.pairs[k0].0 as usize, ctx.pairs[(k0 + PAIR_BLOCK).min(n_pairs) - 1].0 as usize);
            if first_i >= i0 + len {
                break;
            }
            let Job::Pairs { out, .. } = jobs.get(b) else { unreachable!("pair blocks come first") };
            if last_i < i0 {
                for &h in &out.cross {
                    add(&out.pair_hits[h as usize]);
                }
                continue;
            }
            for o in &out.pair_hits {
                add(o);
            }
        }
        for c in i0.div_ceil(WALL_BLOCK)..(i0 + len).div_ceil(WALL_BLOCK) {
            let Job::Walls { out, .. } = jobs.get(pair_blocks + c) else { unreachable!("wall blocks come last") };
            for o in &out.wall_hits {
                let Some(m) = mine(o.i) else { continue };
                force[m] += o.force;
                torque[m] += o.torque;
                roll[m] += o.roll;
                if o.load_w > 0.0
                    && let Some(r) = receipts.as_deref_mut()
                {
                    let share = r.state.wall_share[ctx.material[o.i as usize] as usize];
                    r.receive(m, o.i as usize, share * o.load_w * dt);
                }
            }
        }
        // The episodes of the particles not loaded in this step end.
        if let Some(r) = receipts {
            for (m, (e, loaded)) in r.episode_j.iter_mut().zip(r.loaded.iter_mut()).enumerate() {
                let i = i0 + m;
                if let Some(ended) = crate::breakage::end_episode(e, loaded, ctx.mass[i]) {
                    r.ended.push((i as u32, ended));
                }
            }
        }
    }
    if !kick {
        return;
    }
    // One pass: the second half kick, the rolling work of each block of particles at the
    // end-of-step spins and, with `drift`, the next step's first half kick and drift (the same
    // operations as `World::kick_and_drift`). Large worlds are limited by memory traffic: each
    // pass over the particles costs.
    let (vel, omega, kicks, pos) =
        (&ctx.vel[i0..i0 + len], &ctx.omega[i0..i0 + len], &ctx.kick[i0..i0 + len], &ctx.pos[i0..i0 + len]);
    let refs = ctx.ref_pos.get(i0..i0 + len).unwrap_or(&[]);
    let mut d2 = 0.0_f64;
    let mut next = s
        .next
        .as_mut()
        .map(|[x, v, w, vp, wp]| (&mut x[..len], &mut v[..len], &mut w[..len], &mut vp[..len], &mut wp[..len]));
    let (force, torque, roll) = (&s.force[..len], &s.torque[..len], &s.roll[..len]);
    let (vel_end, omega_end) = (&mut s.vel_end[..len], &mut s.omega_end[..len]);
    for (c, e) in s.rolling.iter_mut().enumerate() {
        let ms = c * WALL_BLOCK..((c + 1) * WALL_BLOCK).min(len);
        let mut rolling = 0.0;
        for m in ms {
            let (f, tq, kk) = (force[m], torque[m], kicks[m]);
            let v = vel[m] + f * kk[0];
            let w = omega[m] + tq * kk[1];
            (vel_end[m], omega_end[m]) = (v, w);
            rolling -= roll[m].dot(w);
            if let (Some(dt), Some((x1, v1, w1, vp1, wp1))) = (drift, &mut next) {
                let v = v + f * kk[0];
                let w = w + tq * kk[1];
                let x = pos[m] + v * dt;
                (x1[m], v1[m], w1[m]) = (x, v, w);
                vp1[m] = v + f * kk[0];
                wp1[m] = w + tq * kk[1];
                if let Some(r) = refs.get(m) {
                    d2 = d2.max(x.distance_squared(*r));
                }
            }
        }
        *e = rolling;
    }
    s.max_d2 = d2;
}

/// The occupied slots of a particle (bit `s` for slot `s`).
fn occupied_slots(slots: &[WallSlot; MAX_WALL_CONTACTS]) -> u8 {
    slots.iter().enumerate().fold(0u8, |m, (k, s)| if s.wall_id != FREE { m | (1 << k) } else { m })
}

/// The set bits of `mask`, lowest first.
fn bits(mut mask: u8) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let s = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            s
        })
    })
}

/// Evaluates one block of a force evaluation into its output.
fn run_job(ctx: &ForceCtx<'_>, job: &mut Job<'_>) {
    match job {
        Job::Pairs { k0, contacts, flags, out, sums } => {
            pair_block(ctx, *k0, contacts, flags, out);
            **sums = out.sums();
        }
        Job::Walls { i0, slots, busy, out, sums } => {
            wall_block(ctx, *i0, slots, busy, out);
            **sums = out.sums();
        }
    }
}

/// The ball-ball pairs `k0..k0 + contacts.len()`.
#[inline(never)]
fn pair_block(ctx: &ForceCtx<'_>, k0: usize, contacts: &mut [Contact], flags: &mut [u8], out: &mut BlockOut) {
    assert_eq!(flags.len(), contacts.len());
    out.pair_hits.clear();
    out.released = 0;
    out.cross.clear();
    out.events.clear();
    out.worst_overlap = (0.0, 0);
    out.totals = BlockTotals::default();
    let (pos, radius, t) = (ctx.pos, ctx.radius, ctx.t);
    let pairs = &ctx.pairs[k0..k0 + contacts.len()];
    let shifts = ctx.pair_shift.get(k0..k0 + contacts.len());
    let mut touching = [(0u32, 0.0f64); PAIR_BLOCK];
    let mut n_touching = 0;
    for (m, (&(i, j), flag)) in pairs.iter().zip(flags.iter_mut()).enumerate() {
        debug_assert_eq!(*flag, contacts[m].flags(), "the pair flags follow the contacts");
        let (iu, ju) = (i as usize, j as usize);
        let mut d = pos[iu] - pos[ju];
        if let Some(shifts) = shifts {
            d.y += shifts[m];
        }
        let dist2 = d.length_squared();
        let reach = radius[iu] + radius[ju];
        if dist2 >= reach * reach {
            // Apart: most pairs of the list. Only a contact that ends or an exclusion to release
            // needs anything.
            if *flag != 0 {
                let c = &mut contacts[m];
                *flag = 0;
                if c.active {
                    c.tau_i = DVec3::ZERO;
                    c.tau_j = DVec3::ZERO;
                    out.events.push(c.event(CollisionKind::BallBall, i, j, t));
                    c.active = false;
                }
                if c.excluded {
                    c.excluded = false;
                    out.pair_hits.push(PairHit::flags_only(k0 + m, HIT_RELEASED));
                    out.released += 1;
                }
            }
            continue;
        }
        if *flag & PAIR_EXCLUDED != 0 {
            let c = &contacts[m];
            if c.active {
                // Its rolling torques of an earlier step are booked, as before its exclusion.
                out.pair_hits.push(PairHit {
                    roll_i: c.tau_i,
                    roll_j: c.tau_j,
                    ..PairHit::flags_only(k0 + m, HIT_ACTIVE)
                });
            }
            continue;
        }
        // It touches: its contact is (or becomes, in touching_pairs) active.
        *flag = PAIR_ACTIVE;
        touching[n_touching] = (m as u32, dist2);
        n_touching += 1;
    }
    // The touching pairs, in pair order: a loop without the screening's unpredictable branch,
    // whose contacts are independent of each other, several at once.
    let touching = &touching[..n_touching];
    match (ctx.pair_kind, ctx.lane_width) {
        (Some(kind), Width::Auto) => touching_pairs_widest(ctx, k0, contacts, touching, out, kind),
        (Some(kind), Width::Portable) => {
            touching_pairs::<2>(ctx, k0, contacts, touching, out, Some(kind), gather3, gather);
        }
        (kind, _) => touching_pairs::<1>(ctx, k0, contacts, touching, out, kind, gather3, gather),
    }
    cross_pairs(ctx, out);
}

/// [`touching_pairs`] with the widest vectors of the processor.
fn touching_pairs_widest(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    touching: &[(u32, f64)],
    out: &mut BlockOut,
    kind: LaneKind,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has the AVX2 instructions.
            unsafe { touching_pairs_avx2(ctx, k0, contacts, touching, out, kind) };
            return;
        }
    }
    touching_pairs::<2>(ctx, k0, contacts, touching, out, Some(kind), gather3, gather);
}

/// [`touching_pairs`] with AVX2 vectors of 4 lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn touching_pairs_avx2(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    touching: &[(u32, f64)],
    out: &mut BlockOut,
    kind: LaneKind,
) {
    let n = ctx.pos.len();
    assert!([ctx.vel, ctx.omega, ctx.vel_pred, ctx.omega_pred].iter().all(|a| a.len() == n));
    assert!(ctx.radius.len() == n && ctx.mass.len() == n);
    // SAFETY (both): the processor has AVX2 (this function's feature), and `touching_pairs`
    // gathers only indices of particles (below `n`, checked there) from arrays of `n` items.
    touching_pairs::<4>(
        ctx,
        k0,
        contacts,
        touching,
        out,
        Some(kind),
        |a, idx| unsafe { crate::lanes::gather3_avx2(a, idx) },
        |a, idx| unsafe { crate::lanes::gather_avx2(a, idx) },
    );
}

/// The forces of the touching pairs `touching` (index in the block, squared distance) of the
/// block of pairs from `k0`, `L` at a time ([`crate::lanes`]), in pair order. `kind` is the
/// kind of law the pairs share; `None` (with `L` = 1): each pair's own.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn touching_pairs<const L: usize>(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    touching: &[(u32, f64)],
    out: &mut BlockOut,
    kind: Option<LaneKind>,
    gather3: impl Fn(&[DVec3], &[usize; L]) -> V<L>,
    gather: impl Fn(&[f64], &[usize; L]) -> F<L>,
) {
    let (pos, radius, dt, t) = (ctx.pos, ctx.radius, ctx.dt, ctx.t);
    let (vel, omega, vel_pred, omega_pred, mass) = (ctx.vel, ctx.omega, ctx.vel_pred, ctx.omega_pred, ctx.mass);
    let pairs = &ctx.pairs[k0..k0 + contacts.len()];
    let shifts = ctx.pair_shift.get(k0..k0 + contacts.len());
    for chunk in touching.chunks(L) {
        // Gather: lanes past the chunk's end repeat its last pair (their results are dropped).
        let lane = |l: usize| chunk[l.min(chunk.len() - 1)];
        let ij: [(usize, usize); L] = std::array::from_fn(|l| {
            let (i, j) = pairs[lane(l).0 as usize];
            (i as usize, j as usize)
        });
        let n = pos.len();
        assert!(ij.iter().all(|&(i, j)| i < n && j < n));
        let (idx_i, idx_j) = (ij.map(|p| p.0), ij.map(|p| p.1));
        let mut d = gather3(pos, &idx_i) - gather3(pos, &idx_j);
        if let Some(shifts) = shifts {
            d.y = d.y + F(std::array::from_fn(|l| shifts[lane(l).0 as usize]));
        }
        let dist2 = F(std::array::from_fn(|l| lane(l).1));
        let (ri, rj, mi, mj) =
            (gather(radius, &idx_i), gather(radius, &idx_j), gather(mass, &idx_i), gather(mass, &idx_j));
        let (vel_i, vel_j) = (gather3(vel, &idx_i), gather3(vel, &idx_j));
        let (w_i, w_j) = (gather3(omega, &idx_i), gather3(omega, &idx_j));
        let (vp_i, vp_j) = (gather3(vel_pred, &idx_i), gather3(vel_pred, &idx_j));
        let (wp_i, wp_j) = (gather3(omega_pred, &idx_i), gather3(omega_pred, &idx_j));
        let params = LaneParams::of(
            ij.map(|(iu, ju)| pair_params(ctx.materials, ctx.ball_ball, ctx.material[iu], ctx.material[ju])),
        );
        // The geometry, as ContactGeometry describes it.
        let dist = dist2.sqrt();
        let nrm = (F::splat(1.0) / dist).times(d);
        let overlap = (ri + rj) - dist;
        let half = F::splat(0.5);
        let (ai, aj) = (ri - half * overlap, rj - half * overlap);
        let v_rel = (vel_i + w_i.cross((-ai).times(nrm))) - (vel_j + w_j.cross(aj.times(nrm)));
        let v_pred = (vp_i + wp_i.cross((-ai).times(nrm))) - (vp_j + wp_j.cross(aj.times(nrm)));
        let approach_begin = -v_rel.dot(nrm);
        let approach = -v_pred.dot(nrm);
        // The histories, after the start of the contacts that begin now.
        let (mut xi, mut rolling_torque) = (V::<L>::ZERO, V::<L>::ZERO);
        for (l, &(m, _)) in chunk.iter().enumerate() {
            let (i, j) = pairs[m as usize];
            let (ri, rj) = (ri.0[l], rj.0[l]);
            let ratio = overlap.0[l] / ri.min(rj);
            if ratio > out.worst_overlap.0 {
                out.worst_overlap = (ratio, if ri <= rj { i } else { j });
            }
            let contact = &mut contacts[m as usize];
            if !contact.active {
                contact.begin(t, approach_begin.0[l]);
            }
            xi.set(l, contact.history.xi);
            rolling_torque.set(l, contact.history.rolling_torque);
        }
        let c = Lanes {
            overlap,
            normal: nrm,
            r_eff: ri * rj / (ri + rj),
            m_eff: mi * mj / (mi + mj),
            radius_i: ri,
            radius_j: rj,
            v_rel,
            omega_i: w_i,
            omega_j: w_j,
            v_pred,
            xi,
            rolling_torque,
            params,
        };
        let kind = kind.unwrap_or_else(|| {
            let (i, j) = pairs[chunk[0].0 as usize];
            LaneKind::of(pair_params(ctx.materials, ctx.ball_ball, ctx.material[i as usize], ctx.material[j as usize]))
        });
        let f = contact_forces(&c, kind, dt);
        for (l, &(m, _)) in chunk.iter().enumerate() {
            let contact = &mut contacts[m as usize];
            contact.history = f.history(l);
            let fl = f.forces(l);
            let approach = approach.0[l];
            contact.accumulate(&fl, overlap.0[l], approach, dt);
            contact.tau_i = fl.rolling_torque_i;
            contact.tau_j = fl.rolling_torque_j;
            let (e_n, e_t) = (fl.power_normal_w * dt, fl.power_tangential_w * dt);
            out.totals.e_n += e_n;
            out.totals.e_t += e_t;
            out.totals.contacts += 1;
            out.pair_hits.push(PairHit {
                k: (k0 + m as usize) as u32,
                flags: HIT_TOUCHING | HIT_ACTIVE,
                force_i: fl.force_i,
                torque_i: fl.torque_i,
                torque_j: fl.torque_j,
                load_w: if approach > 0.0 { fl.fn_total.max(0.0) * approach } else { 0.0 },
                roll_i: fl.rolling_torque_i,
                roll_j: fl.rolling_torque_j,
            });
        }
    }
}

/// Items `idx` of `a`, as lanes.
#[inline(always)]
fn gather3<const L: usize>(a: &[DVec3], idx: &[usize; L]) -> V<L> {
    let v: [DVec3; L] = idx.map(|i| a[i]);
    V { x: F(v.map(|v| v.x)), y: F(v.map(|v| v.y)), z: F(v.map(|v| v.z)) }
}

/// Items `idx` of `a`, as lanes.
#[inline(always)]
fn gather<const L: usize>(a: &[f64], idx: &[usize; L]) -> F<L> {
    F(idx.map(|i| a[i]))
}

/// The pairs of the block's hits that reach from one thread's particles into another's.
fn cross_pairs(ctx: &ForceCtx<'_>, out: &mut BlockOut) {
    if ctx.ranges.len() > 1 {
        for (h, o) in out.pair_hits.iter().enumerate() {
            let (i, j) = ctx.pairs[o.k as usize];
            if o.flags & (HIT_TOUCHING | HIT_ACTIVE) != 0
                && range_of(ctx.ranges, i as usize) != range_of(ctx.ranges, j as usize)
            {
                out.cross.push(h as u32);
            }
        }
    }
}

/// The wall contacts of the particles `i0..i0 + slots.len()`.
#[inline(never)]
fn wall_block(
    ctx: &ForceCtx<'_>,
    i0: usize,
    slots: &mut [[WallSlot; MAX_WALL_CONTACTS]],
    busy: &mut [u8],
    out: &mut BlockOut,
) {
    out.wall_hits.clear();
    out.events.clear();
    out.angles.clear();
    out.worst_overlap = (0.0, 0);
    out.totals = BlockTotals::default();
    let (pos, vel, omega, vel_pred, omega_pred, radius, mass) =
        (ctx.pos, ctx.vel, ctx.omega, ctx.vel_pred, ctx.omega_pred, ctx.radius, ctx.mass);
    let (drum, meshes, dt, t) = (ctx.drum, ctx.meshes, ctx.dt, ctx.t);
    // First the queries: the particles with wall contacts, or with slots to free, and their
    // contacts (in particle order); then their forces, in a loop of independent particles.
    let mut contacts = WallContacts::default();
    out.wall_found.clear();
    out.wall_spans.clear();
    let clear = ctx.wall_clear.get(i0..i0 + busy.len());
    for (m, busy) in busy.iter().enumerate() {
        let i = i0 + m;
        if *busy == 0 && clear.is_some_and(|c| c[m]) {
            continue;
        }
        contacts.clear();
        if let (Some(ds), Some(pose)) = (drum, &ctx.pose) {
            ds.drum.add_contacts_prepared(pos[i], radius[i], pose, ctx.lifters, &mut contacts);
        }
        for (pk, plane) in ctx.planes.iter().enumerate() {
            plane.contacts(pos[i], radius[i], 1000 + pk as u32, t, &mut contacts);
        }
        if !meshes.is_empty() {
            match ctx.mesh_candidates {
                Some((start, tris)) => {
                    let (nm, mut base) = (meshes.len(), MESH_WALL_ID_BASE);
                    for (k, mw) in meshes.iter().enumerate() {
                        let among = &tris[start[i * nm + k] as usize..start[i * nm + k + 1] as usize];
                        mw.add_contacts_among(pos[i], radius[i], ctx.pose.as_ref(), t, base, among, &mut contacts);
                        base += mw.mesh.id_span();
                    }
                }
                None => add_mesh_contacts(meshes, pos[i], radius[i], ctx.pose.as_ref(), t, &mut contacts),
            }
        }
        if contacts.is_empty() && *busy == 0 {
            // Away from every wall, as in the previous step: nothing to do.
            continue;
        }
        let start = out.wall_found.len() as u32;
        out.wall_found.extend(contacts.iter().copied());
        out.wall_spans.push((m as u32, start, out.wall_found.len() as u32));
    }
    let BlockOut { wall_found, wall_spans, wall_hits, events, angles, worst_overlap, totals, .. } = out;
    for &(m, start, end) in wall_spans.iter() {
        let m = m as usize;
        let (slots, busy) = (&mut slots[m], &mut busy[m]);
        let i = i0 + m;
        let mut o = WallHit { i: i as u32, ..WallHit::default() };
        let params = wall_params(ctx.materials, ctx.ball_wall, ctx.material[i]);
        let couple = matches!(params.rolling, RollingModel::Liggghts | RollingModel::Epsd2);
        let mut n_angles = 0usize;
        let mut seen = 0u8;
        // The occupied slots, from the bits (a particle's six slots span 17 cache lines: only
        // those in use are read).
        debug_assert_eq!(*busy, occupied_slots(slots), "the busy bits follow the wall slots");
        let mut occupied = *busy;
        for wc in &wall_found[start as usize..end as usize] {
            let slot = match bits(occupied).find(|&s| slots[s].wall_id == wc.wall_id) {
                Some(s) => s,
                // The first free slot.
                None => match (!occupied).trailing_zeros() as usize {
                    s if s < MAX_WALL_CONTACTS => {
                        slots[s].wall_id = wc.wall_id;
                        slots[s].contact = Contact::default();
                        occupied |= 1 << s;
                        s
                    }
                    _ => continue,
                },
            };
            seen |= 1 << slot;
            let ri = radius[i];
            if wc.overlap_m > worst_overlap.0 * ri {
                *worst_overlap = (wc.overlap_m / ri, i as u32);
            }
            let nrm = wc.normal;
            let a = ri - 0.5 * wc.overlap_m;
            let v_rel = vel[i] + omega[i].cross(-a * nrm) - wc.wall_velocity;
            let v_pred = vel_pred[i] + omega_pred[i].cross(-a * nrm) - wc.wall_velocity;
            // The analytic drum's walls and the meshes turning with it.
            let is_drum = wc.wall_id < 1000 || is_rotating_mesh_id(meshes, wc.wall_id, drum.is_some());
            let wall_omega = match (drum, is_drum) {
                (Some(ds), true) => DVec3::new(0.0, ds.omega, 0.0),
                _ => DVec3::ZERO,
            };
            let c = &mut slots[slot].contact;
            if !c.active {
                c.begin(t, -v_rel.dot(nrm));
            }
            let g = ContactGeometry {
                overlap: wc.overlap_m,
                normal: nrm,
                r_eff: ri,
                m_eff: mass[i],
                radius_i: ri,
                radius_j: f64::INFINITY,
                v_rel,
                omega_i: omega[i],
                // LIGGGHTS' cdt takes omega_i itself at a wall; EDEM's torque uses omega_i
                // alone in any case. The power is recomputed below with the wall's rotation.
                omega_j: DVec3::ZERO,
            };
            let f = contact_force_pred(&g, params, &mut c.history, dt, v_pred);
            // LIGGGHTS' couple: the shell takes the reaction and the dissipation is the power
            // of the pair, -tau . (omega_i - Omega). EDEM: no reaction, -tau . omega_i.
            let approach = -v_pred.dot(nrm);
            c.accumulate(&f, wc.overlap_m, approach, dt);
            if approach > 0.0 {
                o.load_w += f.fn_total.max(0.0) * approach;
            }
            c.tau_i = f.rolling_torque_i;
            c.tau_j = DVec3::ZERO;
            c.wall_spin = if couple { wall_omega } else { DVec3::ZERO };
            o.roll += f.rolling_torque_i;
            totals.rolling_spin += f.rolling_torque_i.dot(c.wall_spin);
            o.e_n += f.power_normal_w * dt;
            o.e_t += f.power_tangential_w * dt;
            o.contacts += 1;
            o.force += f.force_i;
            o.torque += f.torque_i;
            if is_drum {
                // The wall feels -F at the contact point c_i - (R_i - delta/2) n and the
                // reaction of the rolling torque.
                o.drum_torque += axial_torque(pos[i] - a * nrm, -f.force_i) + f.rolling_torque_j.y;
                o.drum_torque_rolling += f.rolling_torque_j.y;
                o.wall_work += (f.force_i.dot(wc.wall_velocity) - f.rolling_torque_j.dot(wall_omega)) * dt;
                if ctx.histogram
                    && wc.wall_id != WALL_END_Y0
                    && wc.wall_id != WALL_END_YL
                    && (wc.wall_id < MESH_WALL_ID_BASE || wc.normal.y.abs() < 0.5)
                    && let Some(ds) = drum
                    && n_angles < MAX_WALL_CONTACTS
                {
                    let p = wc.contact_point;
                    angles.push(angle_from_bottom([p.x, p.y, p.z], ds.omega.signum()));
                    n_angles += 1;
                }
            } else {
                o.other_wall_work += f.force_i.dot(wc.wall_velocity) * dt;
            }
        }
        // Slots whose wall is no longer touched: their contacts end (logged) and they are freed.
        for s in bits(occupied & !seen) {
            let slot = &mut slots[s];
            if slot.contact.active {
                events.push(slot.contact.event(CollisionKind::BallWall, i as u32, slot.wall_id, t));
            }
            *slot = WallSlot::default();
        }
        if *busy != seen {
            *busy = seen;
        }
        if o.contacts > 0 {
            totals.e_n += o.e_n;
            totals.e_t += o.e_t;
            totals.contacts += u64::from(o.contacts);
            totals.drum_torque += o.drum_torque;
            totals.drum_torque_rolling += o.drum_torque_rolling;
            totals.wall_work += o.wall_work;
            totals.other_wall_work += o.other_wall_work;
            wall_hits.push(o);
        }
    }
}

/// What the checkpoint checks ([`crate::checkpoint::validate_world`]) read of the private state.
impl World {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mill::MillSpec;

    /// A mill renumbers its balls in a spatial order at neighbour builds: the trajectory (by id)
    /// and the energies are those of the same mill in its first order, to rounding; the events
    /// name the balls by id; the order is spatial (contiguous ranges are slabs).
    #[test]
    fn sorting_the_particles_keeps_the_trajectory_and_the_ids() {
        let spec =
            MillSpec { diameter_m: 0.15, length_m: 0.1, filling: 0.2, ball_diameter_m: 0.02, ..MillSpec::default() };
        let mut start = spec.build().unwrap();
        assert!(start.sort_particles);
        start.sort_particles = false;
        start.run((0.1 / start.dt) as u64).unwrap();
        if let Some(d) = &mut start.drum {
            d.omega = spec.omega();
        }
        start.run(1000).unwrap();
        // Shuffle the order, as a charge that has mixed for a while.
        let n = start.len();
        let mut order: Vec<usize> = (0..n).rev().collect();
        order.rotate_left(n / 3);
        start.renumber(&order);
        start.take_events();
        let mut runs = Vec::new();
        for sort in [false, true] {
            let mut w = start.clone();
            w.sort_particles = sort;
            w.run(1500).unwrap();
            runs.push(w);
        }
        let (plain, sorted) = (&runs[0], &runs[1]);
        assert!(sorted.rebuilds > start.rebuilds, "a neighbour build happened");
        let moved = (0..n).filter(|&i| sorted.id(i) != plain.id(i)).count();
        assert!(moved > n / 2, "renumbered: {moved} of {n}");
        let by_id = |w: &World| w.indices_by_id().iter().map(|&i| w.pos[i]).collect::<Vec<_>>();
        let (a, b) = (by_id(plain), by_id(sorted));
        let worst = a.iter().zip(&b).map(|(x, y)| x.distance(*y)).fold(0.0, f64::max);
        assert!(worst < 1e-9, "positions by id differ by {worst} m");
        let (ta, tb) = (plain.totals, sorted.totals);
        assert!(((ta.e_normal - tb.e_normal) / ta.e_normal).abs() < 1e-9);
        // The same collisions, by id.
        let key = |w: &mut World| {
            let dt = w.dt;
            let step = |t: f64| (t / dt).round() as u64;
            let mut e: Vec<(u32, u32, u64)> = w
                .take_events()
                .iter()
                .map(|e| match e.kind {
                    // The order of a pair follows the balls' order.
                    CollisionKind::BallBall => (e.i.min(e.j), e.i.max(e.j), step(e.t_start_s)),
                    CollisionKind::BallWall => (e.i, e.j, step(e.t_start_s)),
                })
                .collect();
            e.sort_unstable();
            e
        };
        let (ea, eb) = (key(&mut runs[0].clone()), key(&mut runs[1].clone()));
        assert!(ea.len() > 20);
        assert_eq!(ea, eb);
        // Spatial: along the sort's first axis, the first half of the balls lies below the second.
        let sorted = &runs[1];
        let axis = |p: DVec3| [p.x, p.y, p.z];
        let spread: Vec<f64> = (0..3)
            .map(|a| {
                let v: Vec<f64> = sorted.pos.iter().map(|p| axis(*p)[a]).collect();
                v.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x)) - v.iter().fold(f64::INFINITY, |m, &x| m.min(x))
            })
            .collect();
        let a = (0..3).max_by(|&x, &y| spread[x].total_cmp(&spread[y])).unwrap();
        let half = n / 2;
        let below = sorted.pos[..half].iter().map(|p| axis(*p)[a]).fold(f64::NEG_INFINITY, f64::max);
        let above = sorted.pos[half..].iter().map(|p| axis(*p)[a]).fold(f64::INFINITY, f64::min);
        assert!(below < above + 2.0 * 0.02 + 0.002, "slabs along axis {a}: {below} vs {above}");
        let order = sorted.indices_by_id();
        assert!(order.iter().enumerate().all(|(k, &i)| sorted.id(i) == k as u32));
    }

    /// The touching pairs evaluated 4 at a time (with AVX2 gathers, where the processor has
    /// them), 2 at a time and one at a time give the same trajectory, energies and collisions,
    /// bit for bit, on 1 and 2 threads.
    #[test]
    fn the_lane_widths_give_the_same_trajectory_bit_for_bit() {
        // A small mill (51 balls of 20 mm), settled for 0.1 s and turning.
        let spec =
            MillSpec { diameter_m: 0.15, length_m: 0.1, filling: 0.2, ball_diameter_m: 0.02, ..MillSpec::default() };
        let mut start = spec.build().unwrap();
        start.run((0.1 / start.dt) as u64).unwrap();
        if let Some(d) = &mut start.drum {
            d.omega = spec.omega();
        }
        start.run(2000).unwrap();
        start.take_events();
        let mut reference: Option<Vec<u64>> = None;
        for width in [Width::One, Width::Portable, Width::Auto] {
            for threads in [1, 2] {
                let mut w = start.clone();
                w.lane_width = width;
                w.set_threads(threads).unwrap();
                w.run(3000).unwrap();
                let t = w.totals;
                let mut bits: Vec<u64> = [w.pos.as_slice(), &w.vel, &w.omega]
                    .iter()
                    .flat_map(|a| a.iter().flat_map(|v| [v.x, v.y, v.z]))
                    .chain([t.e_normal, t.e_tangential, t.e_rolling, t.drum_torque_integral])
                    .map(f64::to_bits)
                    .collect();
                let events = w.take_events();
                assert!(events.len() > 20, "{} collisions", events.len());
                bits.extend(
                    events.iter().flat_map(|e| [e.e_normal_j, e.e_tangential_j, e.max_overlap_m]).map(f64::to_bits),
                );
                match &reference {
                    None => reference = Some(bits),
                    Some(r) => assert!(r == &bits, "{width:?} on {threads} threads differs"),
                }
            }
        }
    }

    #[test]
    fn thread_ranges_cover_the_particles_in_whole_wall_blocks_and_share_the_work() {
        let spec = MillSpec::default();
        let mut w = spec.build().unwrap();
        if let Some(d) = &mut w.drum {
            d.omega = spec.omega();
        }
        w.run(4000).unwrap();
        let n = w.len();
        for threads in 1..=5 {
            w.set_threads(threads).unwrap();
            w.run(1).unwrap();
            let ranges = w.thread_ranges();
            assert_eq!(ranges.len(), threads);
            assert_eq!(ranges[0].start, 0);
            assert_eq!(ranges[threads - 1].end, n);
            for r in ranges.windows(2) {
                assert_eq!(r[0].end, r[1].start, "{ranges:?}");
            }
            assert!(ranges.iter().all(|r| r.start.is_multiple_of(WALL_BLOCK) || r.is_empty()), "{ranges:?}");
            // Each share of the expected work is within one wall block of the mean.
            let cost = w.range_costs();
            let total: f64 = cost.iter().sum();
            let block_max = cost.chunks(WALL_BLOCK).map(|c| c.iter().sum::<f64>()).fold(0.0, f64::max);
            for r in &ranges {
                let share: f64 = cost[r.clone()].iter().sum();
                assert!(
                    (share - total / threads as f64).abs() <= block_max,
                    "{threads} threads, {ranges:?}: {share} of {total}"
                );
            }
        }
    }
}
