//! The kernel of the walls of a force evaluation: for a block of particles, the contacts with
//! the drum (shell, lifters, end plates), the planes and the meshes, each in the particle's wall
//! slot that keeps its tangential history, evaluated with the contact law.

use glam::DVec3;

use super::blocks::{BlockOut, BlockTotals, ForceCtx, WallHit, bits};
use crate::contact::{ContactGeometry, RollingModel, contact_force_pred};
use crate::events::CollisionKind;
use crate::mesh::{MESH_WALL_ID_BASE, add_mesh_contacts, is_rotating_mesh_id};
use crate::spectrum::angle_from_bottom;
use crate::state::{Contact, MAX_WALL_CONTACTS, WallSlot, occupied_slots, wall_params};
use crate::walls::{WALL_END_Y0, WALL_END_YL, WallContacts, axial_torque};

/// The wall contacts of the particles `i0..i0 + slots.len()`.
#[inline(never)]
pub(crate) fn wall_block(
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
