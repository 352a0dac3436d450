//! The time step of a [`World`](crate::world::World) and its workspace.
//!
//! Step order (velocity Verlet): half kick (v, omega) -> drift (x, drum angle) -> breakage ->
//! neighbour-list check -> forces (gravity, ball-ball pairs, walls) -> half kick. Forces use the
//! half-step velocities, as LIGGGHTS' `nve/sphere` does. The stages, one file each:
//!
//! * this file: the [`Workspace`] (everything a step derives, caches and scratch, the thread
//!   team and the energy watchdog: nothing a checkpoint holds), a run ([`Workspace::run`]), the
//!   step and its integration (kicks and drift), the breakage stage, the overlap and energy
//!   checks, and the threads' particle ranges;
//! * [`neighbours`]: the neighbour-list build (with the spatial renumbering) and the wall caches
//!   (mesh candidates, particles clear of the walls);
//! * [`forces`]: the force evaluation in blocks on the thread team, and the sums of its outputs
//!   onto the particles with the second half kick;
//! * [`pair_kernel`] and [`wall_kernel`]: the blocks of ball-ball pairs and of particles against
//!   the walls, calling the contact law ([`crate::contact`], its lanes in [`crate::lanes`]).
//!
//! The simulated state is [`WorldState`]: the workspace reads and writes it through the `&mut
//! WorldState` each stage is given, and the state holds nothing of the workspace. Everything here
//! is derived from the state or scratch: a world restored from a checkpoint rebuilds it and
//! continues on the same trajectory, bit for bit.

use crate::error::{DemError, Result};
use crate::state::{ENERGY_TOLERANCE, WorldState, occupied_slots};
use crate::team::{Team, one_phase};

pub(crate) mod blocks;
pub(crate) mod forces;
pub(crate) mod neighbours;
pub(crate) mod pair_kernel;
pub(crate) mod wall_kernel;
pub(crate) mod workspace;

pub use workspace::HISTOGRAM_EVERY;
pub(crate) use workspace::{
    FUSED_DRIFT_MAX, RANGE_CONTACT_COST, RANGE_PARTICLE_COST, RANGE_WALL_CONTACT_COST, TeamSlot, WALL_BLOCK, Watchdog,
    Workspace, split_ranges,
};

impl Workspace {
    /// The stage of breakage after the drift: evaluates the ended loading episodes and replaces
    /// the broken particles by their progeny ([`WorldState::break_pending`]); with the energy
    /// check of the breakage settings on, it books the largest jump of the mechanical energy
    /// (less the fines' share) that a breakage caused, with the neighbour list current before
    /// and after (the elastic energy of the contacts counts).
    pub(crate) fn apply_breakage(&mut self, s: &mut WorldState) -> Result<()> {
        let check = s.breakage.as_ref().is_some_and(|b| b.check_energy);
        let e0 = if check {
            self.ensure_neighbours(s)?;
            Some(s.mechanical_energy())
        } else {
            None
        };
        let Some(before) = s.breakage.as_ref().map(|b| (b.records.len(), b.counts.fines_energy_j)) else {
            return Ok(());
        };
        let r = s.break_pending();
        // The broken particles' contacts were reset and pairs renamed: the flags are stale.
        self.invalidate_contact_flags();
        if let Some(e0) = e0
            && s.breakage_records().len() > before.0
        {
            self.ensure_neighbours(s)?;
            let fines = s.breakage.as_ref().map_or(0.0, |b| b.counts.fines_energy_j - before.1);
            let jump = s.mechanical_energy() + fines - e0;
            if let Some(b) = &mut s.breakage {
                b.counts.max_energy_jump_j = Some(b.counts.max_energy_jump_j.map_or(jump, |m| m.max(jump)));
            }
        }
        r
    }
}

impl Workspace {
    /// Sets the threads of the force computation (see [`crate::world::World::set_threads`]).
    pub(crate) fn set_threads(&mut self, threads: usize) -> Result<()> {
        self.team = TeamSlot(None);
        self.threads = threads.max(1);
        self.start_team()
    }

    /// Threads of the force computation.
    pub(crate) fn threads(&self) -> usize {
        self.threads.max(1)
    }

    pub(crate) fn start_team(&mut self) -> Result<()> {
        let threads = self.threads.max(1);
        if threads > 1 && self.team.0.as_ref().is_none_or(|t| t.threads() != threads) {
            self.team =
                TeamSlot(Some(Team::new(threads).map_err(|e| DemError::Threads(format!("{threads} threads: {e}")))?));
        }
        Ok(())
    }

    /// The particles of each thread, in contiguous ranges: a thread moves and sums its
    /// particles, and evaluates the pair blocks whose first pair's `i` is among them and the wall
    /// blocks that start among them. Pairs are sorted by `i`, so that most of a thread's pairs
    /// join two of its own particles, which stay in its cache from step to step. The ranges share
    /// the work out evenly (pairs by their `i`, see [`RANGE_PARTICLE_COST`]), start at multiples
    /// of [`WALL_BLOCK`] particles (so that each thread has whole wall blocks) and are chosen again after each
    /// neighbour build. They decide who computes what, never the results.
    pub(crate) fn thread_ranges(&mut self, s: &WorldState) -> Vec<std::ops::Range<usize>> {
        let (n, threads) = (s.len(), self.threads_running());
        let key = (n, threads, s.rebuilds, s.pairs.len());
        if self.range_key != Some(key) {
            self.range_key = Some(key);
            self.range_starts.clear();
            self.range_starts.push(0);
            if threads > 1 {
                let cost = self.range_costs(s);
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

    /// The expected work of each particle in a step, for `World::thread_ranges`: its pairs in
    /// the neighbour list (as `i`), those in contact, its wall contacts.
    pub(crate) fn range_costs(&self, s: &WorldState) -> Vec<f64> {
        let mut cost = vec![RANGE_PARTICLE_COST; s.len()];
        for (&(i, _), c) in s.pairs.iter().zip(&s.pair_contacts) {
            cost[i as usize] += if c.active { RANGE_CONTACT_COST } else { 1.0 };
        }
        for (c, busy) in cost.iter_mut().zip(&self.wall_busy) {
            *c += RANGE_WALL_CONTACT_COST * f64::from(busy.count_ones());
        }
        cost
    }

    /// Threads of the running team (1 without one).
    pub(crate) fn threads_running(&self) -> usize {
        self.team.0.as_ref().map_or(1, Team::threads)
    }

    /// Advances `n` steps (on the world's threads, see [`World::set_threads`]; they wake up at
    /// the first step of a call when the world has been idle, so advance many steps per call).
    pub fn run(&mut self, s: &mut WorldState, n: u64) -> Result<()> {
        s.sync_breakage()?;
        s.check_periodic()?;
        s.check_bodies()?;
        if let Some(t) = &s.materials
            && let Some((k, &m)) = s.material.iter().enumerate().find(|(_, m)| **m as usize >= t.n)
        {
            return Err(DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
                "particle {k} has material {m}, but the material table has {} materials",
                t.n
            ))));
        }
        s.check_time_step()?;
        self.start_team()?;
        // The state may have been edited since the last run: a new baseline for the watchdog.
        let n_now = s.len();
        if self.watch.end != Some(((s.kinetic_energy() + s.potential_energy()).to_bits(), n_now)) {
            self.watch_baseline(s);
        }
        // The drum, the walls or the skin may have been edited between runs.
        self.ensure_wall_caches(s);
        // Within a run the drum turns, its lifters stay.
        self.lifters = s.drum.as_ref().map(|ds| ds.drum.prepare()).unwrap_or_default();
        // The kick factors follow the masses, which change within a run only by breakage (which
        // updates them); between runs the public fields may have been edited.
        self.update_kicks(s, 0.5 * s.dt);
        self.run_here(s, n)?;
        self.watch.end = Some(((s.kinetic_energy() + s.potential_energy()).to_bits(), s.len()));
        Ok(())
    }

    pub(crate) fn run_here(&mut self, s: &mut WorldState, n: u64) -> Result<()> {
        // The state may have been edited since the last run.
        self.next_drifted = None;
        for k in 0..n {
            // The last step of the run leaves the next step's kick and drift to the next run.
            self.step_here(s, k + 1 < n)?;
        }
        Ok(())
    }

    /// One step; with `then_drift`, the force evaluation also does the next step's first half
    /// kick and drift.
    pub(crate) fn step_here(&mut self, s: &mut WorldState, then_drift: bool) -> Result<()> {
        let h = 0.5 * s.dt;
        if s.steps == 0 && s.ref_pos.is_empty() {
            s.vel_pred.copy_from_slice(&s.vel);
            s.omega_pred.copy_from_slice(&s.omega);
            self.ensure_neighbours(s)?;
            self.forces(s, false, None);
            self.check_overlaps(s)?;
            s.reset_totals();
            s.events.clear();
            self.watch_baseline(s);
        }
        if self.kick.len() != s.len() {
            self.update_kicks(s, h);
        }
        let dt = s.dt;
        // Half kick and drift, in one pass with the end-of-step velocities predicted with the
        // previous forces, for the energy accounting (the forces themselves use the half-step
        // velocities, as LIGGGHTS' nve/sphere does), and the largest displacement since the last
        // neighbour build.
        let max_d2 = match self.next_drifted.take() {
            // Done by the last force evaluation (the same operations, on the same particles).
            Some(max_d2) if self.scratch.next[0].len() == s.len() => {
                let [x, v, w, vp, wp] = &mut self.scratch.next;
                std::mem::swap(&mut s.pos, x);
                std::mem::swap(&mut s.vel, v);
                std::mem::swap(&mut s.omega, w);
                std::mem::swap(&mut s.vel_pred, vp);
                std::mem::swap(&mut s.omega_pred, wp);
                max_d2
            }
            _ => self.kick_and_drift(s, dt),
        };
        if let Some(d) = &mut s.drum {
            d.theta += d.omega * s.dt;
        }
        s.time += s.dt;
        s.steps += 1;
        if s.breakage.as_ref().is_some_and(|b| !b.pending.is_empty()) {
            self.apply_breakage(s)?;
            // Breakage moves mass and energy between particles and the fines: a new baseline.
            self.watch.active = false;
            self.update_kicks(s, h);
            for (((vp, wp), (v, w)), (f, (tq, k))) in s
                .vel_pred
                .iter_mut()
                .zip(s.omega_pred.iter_mut())
                .zip(s.vel.iter().zip(&s.omega))
                .zip(s.force.iter().zip(s.torque.iter().zip(&self.kick)))
            {
                *vp = *v + *f * k[0];
                *wp = *w + *tq * k[1];
            }
            self.ensure_neighbours(s)?;
        } else {
            self.ensure_neighbours_moved(s, max_d2)?;
        }
        // The forces and the second half kick (with the rolling work at the end-of-step spins).
        self.forces(s, true, (then_drift && s.len() <= FUSED_DRIFT_MAX).then_some(dt));
        self.check_overlaps(s)?;
        if s.steps.is_multiple_of(256) {
            s.check()?;
            self.check_energy(s)?;
        }
        Ok(())
    }

    /// The first half kick and the drift, in one pass, with the end-of-step velocities predicted
    /// with the previous forces (for the energy accounting; the forces themselves use the
    /// half-step velocities); returns the largest squared displacement since the last neighbour
    /// build (`INFINITY` when unknown). Each thread moves its range of particles (those it sums
    /// the forces of); every particle is updated alone, so the result does not depend on it.
    pub(crate) fn kick_and_drift(&mut self, s: &mut WorldState, dt: f64) -> f64 {
        let n = s.len();
        let known = s.ref_pos.len() == n;
        let ranges = self.thread_ranges(s);
        let mut jobs: Vec<_> = split_ranges(&mut s.vel, &ranges)
            .into_iter()
            .zip(split_ranges(&mut s.omega, &ranges))
            .zip(split_ranges(&mut s.pos, &ranges))
            .zip(split_ranges(&mut s.vel_pred, &ranges).into_iter().zip(split_ranges(&mut s.omega_pred, &ranges)))
            .zip(&ranges)
            .map(|((((v, w), x), (vp, wp)), r)| (r.start, v, w, x, vp, wp, 0.0_f64))
            .collect();
        let (force, torque, kick, refs) = (&s.force, &s.torque, &self.kick, &s.ref_pos);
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
    pub(crate) fn update_kicks(&mut self, s: &WorldState, h: f64) {
        self.kick.clear();
        self.kick.extend(s.mass.iter().zip(&s.inertia).map(|(&m, &j)| [h / m, h / j]));
    }

    /// Fails on a contact of the last force evaluation that overlaps more than
    /// [`World::max_overlap_fraction`](crate::world::WorldState::max_overlap_fraction).
    pub(crate) fn check_overlaps(&self, s: &WorldState) -> Result<()> {
        let limit = s.max_overlap_fraction;
        let worst =
            self.block_sums.iter().map(|o| o.worst_overlap).fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        if worst.0 > limit {
            return Err(DemError::Unstable {
                time_s: s.time,
                particle: s.id(worst.1 as usize) as usize,
                message: format!(
                    "a contact overlaps {:.1} % of the radius (limit {:.1} %): the time step ({} s) is too long for \
                     these impacts, or particles were placed overlapping; reduce the time step (a fraction 0.1 to 0.2 \
                     of the Rayleigh time, M-37) or check the initial positions",
                    100.0 * worst.0,
                    100.0 * limit,
                    s.dt
                ),
            });
        }
        Ok(())
    }

    /// Starts a new baseline of the energy watchdog: the kinetic, potential and elastic contact
    /// energy now.
    pub(crate) fn watch_baseline(&mut self, s: &WorldState) {
        let ke = s.kinetic_energy();
        self.watch = Watchdog {
            active: true,
            base: ke + s.potential_energy() + s.contact_elastic_energy(),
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
    pub fn check_energy(&mut self, s: &WorldState) -> Result<()> {
        if !self.watch.active {
            self.watch_baseline(s);
            return Ok(());
        }
        let (ke, pe) = (s.kinetic_energy(), s.potential_energy());
        let w = &mut self.watch;
        w.ke_max = w.ke_max.max(ke);
        let created = ke + pe + w.ledger - w.base;
        let scale = w.ke_max.max(w.throughput);
        let floor = 1e-9 * (w.base.abs() + pe.abs() + ke);
        if !(created > ENERGY_TOLERANCE * scale && created > floor) {
            return Ok(());
        }
        let (base, ledger) = (w.base, w.ledger);
        let ke_of =
            |i: usize| 0.5 * s.mass[i] * s.vel[i].length_squared() + 0.5 * s.inertia[i] * s.omega[i].length_squared();
        let i = (0..s.len()).max_by(|&a, &b| ke_of(a).total_cmp(&ke_of(b))).unwrap_or(0);
        let partner = s
            .pairs
            .iter()
            .zip(&s.pair_contacts)
            .find(|((a, b), c)| c.active && (*a as usize == i || *b as usize == i))
            .map(|(&(a, b), _)| if a as usize == i { b } else { a });
        let touching = match partner {
            Some(j) => format!(", in contact with particle {}", s.id(j as usize)),
            None if s.wall_slots.get(i).is_some_and(|s| occupied_slots(s) != 0) => ", in contact with a wall".into(),
            None => String::new(),
        };
        let ratio = s
            .critical_time_step()
            .map_or(String::new(), |c| format!(", {:.3} of the critical time step", s.dt / c.time_s));
        Err(DemError::Unstable {
            time_s: s.time,
            particle: s.id(i) as usize,
            message: format!(
                "energy created from nothing at step {}: kinetic + potential energy {:.6e} J plus {:.6e} J dissipated \
                 less wall work exceeds the {:.6e} J at the baseline by {:.6e} J, {:.3} times the run's energy scale \
                 {:.6e} J (tolerance {ENERGY_TOLERANCE}); particle {} has the largest kinetic energy ({:.6e} J){touching}. \
                 Likely causes: the time step ({} s{ratio}) is too long for the contact stiffness, or particles \
                 started overlapping; reduce the time step or check the initial positions",
                s.steps,
                ke + pe,
                ledger,
                base,
                created,
                created / scale.max(f64::MIN_POSITIVE),
                scale,
                s.id(i),
                ke_of(i),
                s.dt
            ),
        })
    }
}
