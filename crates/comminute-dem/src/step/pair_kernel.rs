//! The kernel of the ball-ball pairs of a force evaluation: screens a block of the neighbour
//! list and evaluates the touching pairs with the contact law, several at once in lanes
//! ([`crate::lanes`]) where their laws are of one kind.

use glam::DVec3;

use super::blocks::{BlockOut, BlockTotals, ForceCtx, HIT_ACTIVE, HIT_RELEASED, HIT_TOUCHING, PairHit};
use super::workspace::PAIR_BLOCK;
use super::workspace::range_of;
use crate::contact::law::LawKind;
use crate::events::CollisionKind;
use crate::lanes::{F, LaneParams, Lanes, V, Width, contact_forces};
use crate::state::{Contact, PAIR_ACTIVE, PAIR_EXCLUDED, pair_params};

/// The ball-ball pairs `k0..k0 + contacts.len()`.
#[inline(never)]
pub(crate) fn pair_block(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    flags: &mut [u8],
    out: &mut BlockOut,
) {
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
pub(crate) fn touching_pairs_widest(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    touching: &[(u32, f64)],
    out: &mut BlockOut,
    kind: LawKind,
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
pub(crate) fn touching_pairs_avx2(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    touching: &[(u32, f64)],
    out: &mut BlockOut,
    kind: LawKind,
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
pub(crate) fn touching_pairs<const L: usize>(
    ctx: &ForceCtx<'_>,
    k0: usize,
    contacts: &mut [Contact],
    touching: &[(u32, f64)],
    out: &mut BlockOut,
    kind: Option<LawKind>,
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
        let params = LaneParams::of_lanes(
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
            LawKind::of(pair_params(ctx.materials, ctx.ball_ball, ctx.material[i as usize], ctx.material[j as usize]))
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
pub(crate) fn gather3<const L: usize>(a: &[DVec3], idx: &[usize; L]) -> V<L> {
    let v: [DVec3; L] = idx.map(|i| a[i]);
    V { x: F(v.map(|v| v.x)), y: F(v.map(|v| v.y)), z: F(v.map(|v| v.z)) }
}

/// Items `idx` of `a`, as lanes.
#[inline(always)]
pub(crate) fn gather<const L: usize>(a: &[f64], idx: &[usize; L]) -> F<L> {
    F(idx.map(|i| a[i]))
}

/// The pairs of the block's hits that reach from one thread's particles into another's.
pub(crate) fn cross_pairs(ctx: &ForceCtx<'_>, out: &mut BlockOut) {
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
