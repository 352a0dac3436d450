//! The data of a force evaluation's blocks: what the kernels read ([`ForceCtx`]) and what each
//! block writes ([`BlockOut`], summed in block order by [`super::forces`]).

use glam::DVec3;

use crate::contact::PairParams;
use crate::contact::law::LawKind;
use crate::events::CollisionEvent;
use crate::lanes::Width;
use crate::mesh::MeshWall;
use crate::neighbor::Pair;
use crate::state::{DrumState, MaterialTable};
use crate::walls::{DrumPose, Plane, PreparedLifters, WallContact};

/// A ball-ball pair of a force evaluation with something for the sequential sum: it touches
/// (forces), its exclusion was released, or it is an excluded pair still flagged active (its
/// rolling torque of an earlier step is booked, as before).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairHit {
    pub(crate) k: u32,
    pub(crate) flags: u8,
    pub(crate) force_i: DVec3,
    pub(crate) torque_i: DVec3,
    pub(crate) torque_j: DVec3,
    /// Power of the normal force on the approach while loading (W), for the breakage energy.
    pub(crate) load_w: f64,
    /// The rolling torques on i and j whose work is booked at the end-of-step spins (with
    /// [`HIT_ACTIVE`]).
    pub(crate) roll_i: DVec3,
    pub(crate) roll_j: DVec3,
}

impl PairHit {
    /// A hit that carries only flags (no force).
    pub(crate) fn flags_only(k: usize, flags: u8) -> Self {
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
pub(crate) const HIT_TOUCHING: u8 = 1;
/// [`PairHit::flags`]: an excluded pair separated (it interacts from now on).
pub(crate) const HIT_RELEASED: u8 = 2;
/// [`PairHit::flags`]: the contact is active after the force evaluation (its rolling work is
/// booked).
pub(crate) const HIT_ACTIVE: u8 = 4;

/// What the walls give one particle with at least one wall contact in a force evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct WallHit {
    pub(crate) i: u32,
    pub(crate) contacts: u32,
    pub(crate) force: DVec3,
    pub(crate) torque: DVec3,
    pub(crate) drum_torque: f64,
    pub(crate) drum_torque_rolling: f64,
    pub(crate) wall_work: f64,
    /// The work of the walls that are not the drum's (translating planes and meshes), for the
    /// energy watchdog only.
    pub(crate) other_wall_work: f64,
    pub(crate) e_n: f64,
    pub(crate) e_t: f64,
    /// Loading power of the wall contacts (W), for the breakage energy.
    pub(crate) load_w: f64,
    /// The sum of the rolling torques of the wall contacts (their work is booked at the
    /// end-of-step spin).
    pub(crate) roll: DVec3,
}

/// The output of one block of pairs or particles of a force evaluation (blocks are evaluated
/// independently, by any thread, and summed in block order).
#[derive(Debug, Clone, Default)]
#[repr(align(128))] // blocks written by different threads share no cache line
pub(crate) struct BlockOut {
    pub(crate) pair_hits: Vec<PairHit>,
    pub(crate) wall_hits: Vec<WallHit>,
    /// Collisions that ended in this block, in pair (particle, slot) order.
    pub(crate) events: Vec<CollisionEvent>,
    /// Shell-histogram angles, in particle order.
    pub(crate) angles: Vec<f64>,
    /// The largest overlap of the block as a fraction of the smaller radius, and a particle of
    /// that contact.
    pub(crate) worst_overlap: (f64, u32),
    /// Wall blocks: the contacts found by the queries, and for each particle with contacts (or
    /// slots to free) its index in the block and its range in `wall_found`.
    pub(crate) wall_found: Vec<WallContact>,
    pub(crate) wall_spans: Vec<(u32, u32, u32)>,
    /// Pair blocks: the hits (indices in `pair_hits`) whose two particles are in the ranges of
    /// different threads (see `World::thread_ranges`): what the sums of other threads read.
    pub(crate) cross: Vec<u32>,
    /// Sums over the block's contacts.
    pub(crate) totals: BlockTotals,
    /// Pair blocks: the hits whose exclusion was released ([`HIT_RELEASED`]).
    pub(crate) released: u32,
}

/// Sums over the contacts of one block of a force evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BlockTotals {
    /// Dissipated energies (J).
    pub(crate) e_n: f64,
    pub(crate) e_t: f64,
    pub(crate) contacts: u64,
    /// The torque on the drum with and without the rolling reaction (N m).
    pub(crate) drum_torque: f64,
    pub(crate) drum_torque_rolling: f64,
    /// The walls' work (J).
    pub(crate) wall_work: f64,
    /// The work of the walls that are not the drum's (J, for the energy watchdog).
    pub(crate) other_wall_work: f64,
    /// `tau . Omega_wall` of the rolling torques against a turning wall (W, for the rolling
    /// work).
    pub(crate) rolling_spin: f64,
}

/// What the sequential part of a step reads of a block's output, on cache lines of its own (the
/// thread that evaluates the block keeps the lines of the output itself, which it writes all
/// through the block, in its cache).
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(128))]
pub(crate) struct BlockSums {
    pub(crate) totals: BlockTotals,
    pub(crate) worst_overlap: (f64, u32),
    /// Lengths of [`BlockOut::events`] and [`BlockOut::angles`].
    pub(crate) events: u32,
    pub(crate) angles: u32,
    /// [`BlockOut::released`].
    pub(crate) released: u32,
}

impl BlockOut {
    pub(crate) fn sums(&self) -> BlockSums {
        BlockSums {
            totals: self.totals,
            worst_overlap: self.worst_overlap,
            events: self.events.len() as u32,
            angles: self.angles.len() as u32,
            released: self.released,
        }
    }
}

/// The read-only inputs of the contact kernels.
pub(crate) struct ForceCtx<'a> {
    pub(crate) pos: &'a [DVec3],
    pub(crate) vel: &'a [DVec3],
    pub(crate) omega: &'a [DVec3],
    pub(crate) vel_pred: &'a [DVec3],
    pub(crate) omega_pred: &'a [DVec3],
    pub(crate) radius: &'a [f64],
    pub(crate) mass: &'a [f64],
    pub(crate) material: &'a [u32],
    pub(crate) materials: &'a Option<MaterialTable>,
    pub(crate) ball_ball: &'a PairParams,
    pub(crate) ball_wall: &'a PairParams,
    pub(crate) pairs: &'a [Pair],
    /// The y shift of each pair's separation to its nearest image (periodic drums; empty
    /// otherwise).
    pub(crate) pair_shift: &'a [f64],
    pub(crate) drum: &'a Option<DrumState>,
    pub(crate) pose: Option<DrumPose>,
    pub(crate) lifters: &'a PreparedLifters,
    pub(crate) planes: &'a [Plane],
    pub(crate) meshes: &'a [MeshWall],
    /// `World::wall_clear` (empty: query every particle).
    pub(crate) wall_clear: &'a [bool],
    /// [`MeshCandidates::start`] and [`MeshCandidates::tris`] when fresh (`None`: query the
    /// meshes' grids).
    pub(crate) mesh_candidates: Option<(&'a [u32], &'a [u32])>,
    pub(crate) histogram: bool,
    /// The kind of law all particle pairs share, if they share one (then their contacts are
    /// evaluated several at once).
    pub(crate) pair_kind: Option<LawKind>,
    pub(crate) lane_width: Width,
    /// `[h / m, h / I]` of each particle (the second half kick).
    pub(crate) kick: &'a [[f64; 2]],
    /// The particles of each thread (`World::thread_ranges`).
    pub(crate) ranges: &'a [std::ops::Range<usize>],
    /// The positions of the last neighbour build (empty when unknown).
    pub(crate) ref_pos: &'a [DVec3],
    pub(crate) gravity: DVec3,
    pub(crate) dt: f64,
    pub(crate) t: f64,
}

/// The set bits of `mask`, lowest first.
pub(crate) fn bits(mut mask: u8) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let s = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            s
        })
    })
}
