//! The workspace of a world's steps ([`Workspace`]): everything a step derives from the state
//! and keeps from step to step (caches, scratch buffers, the thread team, the energy watchdog),
//! and the constants of the step's blocks and threads.

use glam::DVec3;

use super::blocks::{BlockOut, BlockSums};
use crate::lanes::Width;
use crate::team::Team;
use crate::walls::{Drum, PreparedLifters};

/// What a step derives from the [`WorldState`] and keeps from step to step and run to run: the
/// caches, the scratch buffers, the thread team and the energy watchdog. Not saved; a world
/// restored from a checkpoint starts with an empty one, which the first step fills. The state
/// cannot reach it; every stage is a method here that is given the state.
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    /// Per-block outputs of the last force evaluation (pair blocks first, then wall blocks).
    pub(crate) block_out: Vec<BlockOut>,
    /// [`BlockOut::sums`] of each block of the last force evaluation.
    pub(crate) block_sums: Vec<BlockSums>,
    /// Pair blocks in `block_out`.
    pub(crate) pair_blocks: usize,
    /// [`Contact::active`] and [`Contact::excluded`] of each listed pair ([`PAIR_ACTIVE`],
    /// [`PAIR_EXCLUDED`]), derived from `pair_contacts`: the pair screening reads these bytes
    /// and not the contacts (176 bytes each) of the pairs apart, most of the list, so that
    /// the step's data stay in a core's cache. Kept by the force loop; every other change of
    /// `pair_contacts` empties it, and the next force evaluation rebuilds it.
    pub(crate) pair_flags: Vec<u8>,
    /// Occupied wall slots of each particle (bit `s` for slot `s`), derived from `wall_slots`
    /// (rebuilt whenever its length is off; every other change of `wall_slots` empties it).
    pub(crate) wall_busy: Vec<u8>,
    /// Particles that cannot touch a wall until the next neighbour-list build (they were, at
    /// the build, farther than their radius plus half the skin from every wall of the drum);
    /// empty when unknown or when there are planes or meshes (every particle is then queried).
    pub(crate) wall_clear: Vec<bool>,
    /// The mesh triangles near each particle (derived, rebuilt when stale).
    pub(crate) mesh_candidates: MeshCandidates,
    /// The inputs the wall caches were built from (`None`: not built).
    pub(crate) wall_cache_key: Option<WallCacheKey>,
    /// The lifters of the drum, prepared for the contact queries of a run ([`World::run`]).
    pub(crate) lifters: PreparedLifters,
    /// Threads of the force loops (1: this thread only).
    pub(crate) threads: usize,
    pub(crate) team: TeamSlot,
    /// `[h / m, h / I]` of each particle for the kicks of the current step.
    pub(crate) kick: Vec<[f64; 2]>,
    pub(crate) scratch: StepScratch,
    /// Where the threads' particle ranges start (`World::thread_ranges`), and what they were
    /// chosen for (particles, threads, neighbour builds, pairs).
    pub(crate) range_starts: Vec<usize>,
    pub(crate) range_key: Option<(usize, usize, u64, usize)>,
    /// The next step's first half kick and drift are done, in [`StepScratch::next`], with this
    /// largest squared displacement since the last neighbour build (`None`: not done).
    pub(crate) next_drifted: Option<f64>,
    /// How many contacts the kernels evaluate at once (the results do not depend on it).
    pub(crate) lane_width: Width,
    /// The energy watchdog ([`World::check_energy`]).
    pub(crate) watch: Watchdog,
}

/// The shell contact density ([`World::shell_histogram`](crate::world::WorldState::shell_histogram)) is
/// sampled at every this many steps (the angle of each contact costs an `atan2`; successive steps are strongly correlated).
pub const HISTOGRAM_EVERY: u64 = 4;

/// The work of a particle's kicks, sums and wall query, in units of the work of screening one
/// pair of the neighbour list, for sharing the particles out among threads
/// (`World::thread_ranges`); from instruction counts on the lab mill (about 30 instructions
/// to screen a pair, 280 per particle, 1000 per ball-ball contact, 1500 per wall contact).
pub(crate) const RANGE_PARTICLE_COST: f64 = 9.0;
/// The work of a ball-ball contact, in the units of [`RANGE_PARTICLE_COST`].
pub(crate) const RANGE_CONTACT_COST: f64 = 33.0;
/// The work of a wall contact, in the units of [`RANGE_PARTICLE_COST`].
pub(crate) const RANGE_WALL_CONTACT_COST: f64 = 50.0;

/// Worlds of up to this many particles do the next step's first half kick and drift in the
/// force evaluation (`World::forces`): it saves a hand-over of work between threads, a few
/// microseconds per step, but writes five more arrays; in larger worlds memory traffic
/// dominates and the kick and drift stay a pass of their own, in place.
pub(crate) const FUSED_DRIFT_MAX: usize = 16384;

/// Pairs per block of the force evaluation.
pub(crate) const PAIR_BLOCK: usize = 192;
/// Particles per block of the wall loop.
pub(crate) const WALL_BLOCK: usize = 48;

/// Per-step buffers of the force evaluation and the second kick.
#[derive(Debug, Clone, Default)]
pub(crate) struct StepScratch {
    pub(crate) vel_end: Vec<DVec3>,
    pub(crate) omega_end: Vec<DVec3>,
    pub(crate) roll: Vec<DVec3>,
    pub(crate) rolling: Vec<f64>,
    /// The next step's positions, half-step velocities and spins, and predicted end-of-step
    /// velocities and spins, when the force evaluation has done its first half kick and drift.
    pub(crate) next: [Vec<DVec3>; 5],
    /// Breakage: the loading episodes that ended in each range ([`Receipts::ended`]).
    pub(crate) ended: Vec<Vec<(u32, f64)>>,
}

/// `v` cut into the pieces of `ranges` (consecutive, from 0).
pub(crate) fn split_ranges<'a, T>(mut v: &'a mut [T], ranges: &[std::ops::Range<usize>]) -> Vec<&'a mut [T]> {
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
pub(crate) struct TeamSlot(pub(crate) Option<Team>);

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

/// The state of the energy watchdog ([`World::check_energy`]), not saved: a restored world
/// starts a new baseline.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Watchdog {
    /// A baseline is set.
    pub(crate) active: bool,
    /// Kinetic + potential + elastic energy at the baseline (J).
    pub(crate) base: f64,
    /// Dissipated energy less the work of the moving walls since the baseline (J).
    pub(crate) ledger: f64,
    /// The energy that passed through the balance since the baseline: dissipation and the
    /// magnitude of the wall work, step by step (J).
    pub(crate) throughput: f64,
    /// The largest kinetic energy seen, at the baseline and the checks (J).
    pub(crate) ke_max: f64,
    /// Kinetic + potential energy and particle count at the end of the last run, to tell an
    /// edit of the state between runs (which starts a new baseline).
    pub(crate) end: Option<(u64, usize)>,
}

/// The thread whose range (`World::thread_ranges`) holds particle `i`.
#[inline]
pub(crate) fn range_of(ranges: &[std::ops::Range<usize>], i: usize) -> usize {
    ranges.partition_point(|r| r.end <= i).min(ranges.len() - 1)
}

/// The triangles of each mesh that each particle may touch until the next neighbour build
/// (or until the meshes have moved too far: see [`Workspace::mesh_candidates_fresh`]), so that a
/// wall query visits a few triangles instead of the grid cells around the particle.
#[derive(Debug, Clone, Default)]
pub(crate) struct MeshCandidates {
    /// The triangles of particle `i` and mesh `m` are `tris[start[i * n_meshes + m] ..
    /// start[i * n_meshes + m + 1]]`.
    pub(crate) start: Vec<u32>,
    pub(crate) tris: Vec<u32>,
    /// The drum angle (rad) and the world time (s) of the build.
    pub(crate) theta: f64,
    pub(crate) time: f64,
    /// The largest distance of a particle from the drum axis at the build (m).
    pub(crate) r_max: f64,
    pub(crate) built: bool,
    /// Builds so far.
    pub(crate) builds: u64,
}

/// What the wall caches (`World::wall_clear`, `World::mesh_candidates`) were built from: a
/// run keeps them when this is unchanged (the fields are public and may be edited between runs).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct WallCacheKey {
    pub(crate) n: usize,
    /// A fingerprint of the radii.
    pub(crate) radii: u64,
    pub(crate) skin: f64,
    pub(crate) drum: Option<Drum>,
    pub(crate) planes: usize,
    /// A fingerprint of each mesh: its motion, vertices and triangles.
    pub(crate) meshes: Vec<u64>,
}
