//! The force stage of a step: gravity, the ball-ball pairs and the particles' walls evaluated in
//! fixed blocks on the thread team ([`pair_kernel`](super::pair_kernel),
//! [`wall_kernel`](super::wall_kernel)), then summed onto the particles in a fixed order with the
//! second half kick, so that the outcome does not depend on the number of threads.

use glam::DVec3;

use super::blocks::{BlockOut, BlockSums, ForceCtx, HIT_ACTIVE, HIT_RELEASED, HIT_TOUCHING, PairHit};
use super::pair_kernel::pair_block;
use super::wall_kernel::wall_block;
use super::workspace::{HISTOGRAM_EVERY, PAIR_BLOCK, StepScratch, WALL_BLOCK, Workspace, range_of, split_ranges};
use crate::contact::law::LawKind;
use crate::state::{Contact, MAX_WALL_CONTACTS, WallSlot, WorldState};
use crate::team::{Finished, phases};
use crate::walls::DrumPose;

/// One block of work of a force evaluation.
#[derive(Debug)]
pub(crate) enum Job<'a> {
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

/// The particles `i0..` of one thread's share of the sums of a force evaluation: their forces,
/// torques and rolling torques, and their end-of-step velocities after the second half kick.
pub(crate) struct SumJob<'a> {
    pub(crate) i0: usize,
    pub(crate) force: &'a mut [DVec3],
    pub(crate) torque: &'a mut [DVec3],
    pub(crate) roll: &'a mut [DVec3],
    pub(crate) vel_end: &'a mut [DVec3],
    pub(crate) omega_end: &'a mut [DVec3],
    /// The rolling work of the contacts of each block of [`WALL_BLOCK`] particles (W; a fixed
    /// partition, which the ranges follow: the total does not depend on the number of threads).
    pub(crate) rolling: &'a mut [f64],
    /// The next step's first half kick and drift, when done here (`World::forces`).
    pub(crate) next: Option<[&'a mut [DVec3]; 5]>,
    /// The largest squared displacement since the last neighbour build after that drift.
    pub(crate) max_d2: f64,
    /// Breakage: the loading energy the range's particles receive ([`Receipts`]).
    pub(crate) receipts: Option<Receipts<'a>>,
}

/// The loading energy that the particles of one range receive in a step (breakage, see
/// [`crate::breakage::receive`]): their episode energies and loaded flags, and
/// what decides each contact's share.
pub(crate) struct Receipts<'a> {
    pub(crate) episode_j: &'a mut [f64],
    pub(crate) loaded: &'a mut [bool],
    pub(crate) state: &'a crate::breakage::BreakageShares<'a>,
    /// The episodes that ended in this step, (particle, specific energy J/kg), in particle order
    /// ([`crate::breakage::end_episode`]).
    pub(crate) ended: &'a mut Vec<(u32, f64)>,
}

impl Receipts<'_> {
    /// Particle `m` of the range (`i` in the world) receives the loading energy `e` (J).
    #[inline]
    fn receive(&mut self, m: usize, i: usize, e: f64) {
        crate::breakage::receive(&mut self.episode_j[m], &mut self.loaded[m], self.state.strength[i].is_some(), e);
    }
}

impl Workspace {
    /// Gravity, ball-ball and ball-wall forces and, with `kick`, the second half kick (into
    /// `vel` and `omega`) and the work of the rolling torques at the end-of-step spins; with
    /// `drift` as well, the next step's first half kick and drift (with the step `drift`, s),
    /// into [`StepScratch::next`], which that step takes up (see `World::next_drifted`), on the
    /// same threads: it saves a pass over the particles and, on several threads, a hand-over.
    ///
    /// In two phases: first the pairs and the particles' walls in fixed blocks, each evaluated on
    /// its own (by whichever thread takes it) into its own output; then each thread's range of
    /// particles sums the outputs onto its particles (every particle in pair order, then its
    /// walls: the order of a sum over all contacts) and kicks them. Each thread works
    /// preferably on the same pairs, walls and particles from step to step (they stay in its
    /// cache). The outcome does not depend on the number of threads.
    pub(crate) fn forces(&mut self, s: &mut WorldState, kick: bool, drift: Option<f64>) {
        let drift = drift.filter(|_| kick);
        let n = s.len();
        let (dt, t) = (s.dt, s.time);
        let self_steps = s.steps;
        if self.wall_busy.len() != n {
            self.rebuild_wall_busy(s);
        }
        if self.pair_flags.len() != s.pair_contacts.len() {
            self.pair_flags.clear();
            self.pair_flags.extend(s.pair_contacts.iter().map(Contact::flags));
        }
        if !s.meshes.is_empty() && !self.mesh_candidates_fresh(s) {
            self.refresh_wall_caches(s);
        }
        if self.kick.len() != n {
            self.update_kicks(s, 0.5 * dt);
        }
        let threads = self.threads_running();
        let ranges = self.thread_ranges(s);
        let mut max_d2 = None;
        let n_pairs = s.pairs.len();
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
        let WorldState {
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
            ball_ball,
            ball_wall,
            materials,
            material,
            drum,
            planes,
            meshes,
            wall_slots,
            shell_histogram,
            gravity,
            ref_pos,
            breakage,
            ..
        } = s;
        let Workspace {
            pair_flags,
            wall_busy,
            block_out,
            block_sums,
            lifters,
            wall_clear,
            mesh_candidates,
            team,
            kick: kicks,
            scratch,
            lane_width,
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
                Some(t) => LawKind::shared(t.pair.iter()),
                None => Some(LawKind::of(ball_ball)),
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
            std::mem::swap(&mut s.vel, &mut self.scratch.vel_end);
            std::mem::swap(&mut s.omega, &mut self.scratch.omega_end);
        }
        // Totals, events and the breakage energy in block order.
        let (mut e_n, mut e_t) = (0.0, 0.0);
        let mut e_rolling = 0.0;
        let mut pair_contacts = 0u64;
        let mut breakage = s.breakage.take();
        for (out, sums) in self.block_out[..pair_blocks].iter().zip(&self.block_sums) {
            if sums.events > 0 {
                s.events.extend(out.events.iter().map(|e| e.with_ids(&s.id)));
            }
            e_n += sums.totals.e_n;
            e_t += sums.totals.e_t;
            pair_contacts += sums.totals.contacts;
            // (The loading energies were received in the sums.)
            if let Some(b) = &mut breakage
                && sums.released > 0
            {
                for o in out.pair_hits.iter().filter(|o| o.flags & HIT_RELEASED != 0) {
                    b.excluded.remove(&s.pairs[o.k as usize]);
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
                s.events.extend(out.events.iter().map(|e| e.with_ids(&s.id)));
            }
            if let Some(h) = &mut s.shell_histogram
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
        s.breakage = breakage;
        if kick {
            e_rolling = self.scratch.rolling.iter().sum::<f64>() + rolling_spin;
        }
        let tot = &mut s.totals;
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
}

/// One thread's share of the sums of a force evaluation (see `World::forces`): the forces and
/// torques on its particles, gravity first, then the pair contacts in pair order, then the walls
/// (for each particle, the order of a sequential sum over all contacts); with `kick`, the
/// second half kick into [`StepScratch::vel_end`] and the work of the rolling torques at the
/// end-of-step spins. The kinetic energy a rolling torque removes over the two half kicks it
/// acts in is `tau . omega(n+1) dt`; with the half-step spin instead, a constant torque whose
/// relative spin flips sign from step to step (neighbours spinning alike) would be booked
/// `|tau| |w|` per step that it never takes.
pub(crate) fn sum_job(
    ctx: &ForceCtx<'_>,
    s: &mut SumJob<'_>,
    jobs: &Finished<'_, Job<'_>>,
    kick: bool,
    drift: Option<f64>,
) {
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

/// Evaluates one block of a force evaluation into its output.
pub(crate) fn run_job(ctx: &ForceCtx<'_>, job: &mut Job<'_>) {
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
