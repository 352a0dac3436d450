//! The DEM world: its simulated state ([`WorldState`], what a checkpoint holds) and the
//! workspace of its time steps, side by side.
//!
//! A [`World`] dereferences to its state, so the particles, walls, clocks and totals read and
//! write as `world.pos`, `world.drum`, `world.totals`; [`World::run`] advances it (velocity Verlet,
//! the stages of `step/`). Every contact carries its history (tangential spring) and the
//! energy it has dissipated so far; when it ends, a [`CollisionEvent`](crate::events::CollisionEvent)
//! is logged (M-39).
//!
//! Energies are accumulated as `power x dt` of the damping, friction and rolling forces at the
//! force evaluation of each step, i.e. consistently with the integrator (the head-on tests
//! compare them with the kinetic energy actually lost).
//!
//! Where things are: the state, its contacts and the checks of a run's inputs in
//! [`crate::state`]; the step's stages in `step/` (`mod.rs`: the workspace, the run, kicks and
//! drift, breakage, the overlap and energy checks; `neighbours.rs`: the neighbour list and the
//! wall caches; `forces.rs`: the force evaluation on the thread team; `pair_kernel.rs` and
//! `wall_kernel.rs`: the contact blocks); the contact law in [`crate::contact`] (scalar) and
//! `lanes.rs` (the same law for several contacts at once); the walls in [`crate::walls`]
//! and [`crate::mesh`].

use crate::error::Result;
use crate::step::Workspace;

pub use crate::state::{
    BYTES_PER_PARTICLE, CriticalStep, DEFAULT_MAX_OVERLAP_FRACTION, DEFAULT_MAX_TIME_STEP_FRACTION, DrumState,
    ENERGY_TOLERANCE, INITIAL_OVERLAP_ENERGY_FRACTION, MAX_PARTICLES, MAX_STEPS, MAX_WALL_CONTACTS, TimeStepKey,
    Totals, WorldState, check_run_size, step_count,
};
pub use crate::step::HISTOGRAM_EVERY;

/// A DEM world: the simulated state and the workspace of its steps. It serialises as its state
/// alone ([`WorldState`]: particles, contact histories, neighbour list, wall slots, totals,
/// pending events), so that a run restored from a checkpoint continues on exactly the trajectory
/// of an uninterrupted run; the workspace (caches, scratch, the thread team, the energy
/// watchdog) is rebuilt by the first step. A restored world runs on one thread until
/// [`World::set_threads`].
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct World {
    /// The simulated state.
    pub state: WorldState,
    /// The step's workspace: derived, never saved.
    #[serde(skip)]
    pub(crate) work: Workspace,
}

impl std::ops::Deref for World {
    type Target = WorldState;
    fn deref(&self) -> &WorldState {
        &self.state
    }
}

impl std::ops::DerefMut for World {
    fn deref_mut(&mut self) -> &mut WorldState {
        &mut self.state
    }
}

impl From<WorldState> for World {
    fn from(state: WorldState) -> Self {
        Self { state, work: Workspace::default() }
    }
}

impl World {
    /// A world with no particles, time step `dt` (s) and the contact parameters of every
    /// ball-ball and ball-wall contact.
    pub fn new(dt: f64, ball_ball: crate::contact::PairParams, ball_wall: crate::contact::PairParams) -> Self {
        WorldState::new(dt, ball_ball, ball_wall).into()
    }

    /// The simulated state alone (what a checkpoint holds).
    pub fn into_state(self) -> WorldState {
        self.state
    }

    /// Sets the number of threads of the force computation (1 = this thread only). Results do
    /// not depend on it: contacts are evaluated independently and summed in a fixed order. The
    /// extra threads are started here and live as long as the world; between steps of a run they
    /// wait spinning (they sleep once the world has been idle for a few milliseconds).
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        self.work.set_threads(threads)
    }

    /// Threads of the force computation.
    pub fn threads(&self) -> usize {
        self.work.threads()
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<()> {
        self.run(1)
    }

    /// Advances `n` steps (on the world's threads, see [`World::set_threads`]; they wake up at
    /// the first step of a call when the world has been idle, so advance many steps per call).
    /// Before stepping it checks what may have been edited since the last run (the bodies, the
    /// materials, the time step against the critical one, a periodic drum's length) and fails
    /// with [`DemError::Invalid`](crate::error::DemError::Invalid); a run that goes unstable (an overlap beyond
    /// [`WorldState::max_overlap_fraction`], non-finite state, energy created) stops with
    /// [`DemError::Unstable`](crate::error::DemError::Unstable).
    pub fn run(&mut self, n: u64) -> Result<()> {
        let World { state, work } = self;
        work.run(state, n)
    }

    /// The energy watchdog, which a run calls every 256 steps: fails with
    /// [`DemError::Unstable`](crate::error::DemError::Unstable) when the energy balance since its baseline shows energy created
    /// from nothing (see `step::Workspace::check_energy` for the balance and its tolerance,
    /// [`ENERGY_TOLERANCE`]).
    pub fn check_energy(&mut self) -> Result<()> {
        let World { state, work } = self;
        work.check_energy(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::CollisionKind;
    use crate::lanes::Width;
    use crate::mill::MillSpec;
    use crate::step::WALL_BLOCK;
    use glam::DVec3;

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
        start.work.renumber(&mut start.state, &order);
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
                w.work.lane_width = width;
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
            let ranges = w.work.thread_ranges(&w.state);
            assert_eq!(ranges.len(), threads);
            assert_eq!(ranges[0].start, 0);
            assert_eq!(ranges[threads - 1].end, n);
            for r in ranges.windows(2) {
                assert_eq!(r[0].end, r[1].start, "{ranges:?}");
            }
            assert!(ranges.iter().all(|r| r.start.is_multiple_of(WALL_BLOCK) || r.is_empty()), "{ranges:?}");
            // Each share of the expected work is within one wall block of the mean.
            let cost = w.work.range_costs(&w.state);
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
