//! The neighbour-list stage of a step: the list of pairs within the skin, rebuilt when a
//! particle has moved half the skin (with the contact histories carried across and the
//! particles renumbered in a spatial order, [`WorldState::sort_particles`]), and the wall caches
//! built with it (the mesh triangles near each particle, the particles clear of every wall).

use glam::DVec3;

use super::workspace::{WallCacheKey, Workspace};
use crate::error::Result;
use crate::events::CollisionKind;
use crate::mesh::MeshMotion;
use crate::neighbor::{build_pairs_periodic, periodic_shift};
use crate::state::{Contact, WorldState, occupied_slots, reorder};
use crate::walls::DrumPose;

impl Workspace {
    pub(crate) fn ensure_neighbours(&mut self, s: &mut WorldState) -> Result<()> {
        let max_d2 = if s.ref_pos.len() == s.len() {
            s.pos.iter().zip(&s.ref_pos).fold(0.0_f64, |m, (p, r)| m.max(p.distance_squared(*r)))
        } else {
            f64::INFINITY
        };
        self.ensure_neighbours_moved(s, max_d2)
    }

    /// `World::ensure_neighbours` given the largest squared displacement of a particle since the
    /// last build (`INFINITY` when unknown).
    pub(crate) fn ensure_neighbours_moved(&mut self, s: &mut WorldState, max_d2: f64) -> Result<()> {
        let n = s.len();
        if s.skin == 0.0 {
            s.skin = s.neighbour_skin();
        }
        let half = 0.5 * s.skin;
        if s.ref_pos.len() == n && max_d2 <= half * half {
            return Ok(());
        }
        let period = s.period_y();
        if let Some(l) = period {
            // Into the slice `0 <= y < L`; between builds positions move less than half the skin.
            for p in &mut s.pos {
                p.y = p.y.rem_euclid(l);
            }
        }
        self.sort_spatially(s);
        let mut new_pairs = Vec::with_capacity(s.pairs.len().max(4 * n));
        build_pairs_periodic(&s.pos, &s.radius, s.skin, period, &mut new_pairs)?;
        s.pair_shift.clear();
        if let Some(l) = period {
            let pos = &s.pos;
            s.pair_shift
                .extend(new_pairs.iter().map(|&(i, j)| periodic_shift(pos[i as usize].y - pos[j as usize].y, l)));
        }
        // Carry contact state across the rebuild (both lists are sorted).
        let mut new_contacts = vec![Contact::default(); new_pairs.len()];
        let mut k = 0;
        for (m, p) in new_pairs.iter().enumerate() {
            while k < s.pairs.len() && s.pairs[k] < *p {
                // A pair dropped from the list while in contact cannot happen (it is within the
                // skin), but close its event if it does.
                if s.pair_contacts[k].active {
                    let (i, j) = s.pairs[k];
                    let e = s.pair_contacts[k].event(CollisionKind::BallBall, i, j, s.time);
                    s.events.push(e.with_ids(&s.id));
                }
                k += 1;
            }
            if k < s.pairs.len() && s.pairs[k] == *p {
                new_contacts[m] = s.pair_contacts[k];
                k += 1;
            }
        }
        if let Some(b) = &mut s.breakage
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
        s.pairs = new_pairs;
        s.pair_contacts = new_contacts;
        self.pair_flags.clear();
        s.ref_pos = s.pos.clone();
        s.rebuilds += 1;
        self.refresh_wall_caches(s);
        Ok(())
    }

    /// Renumbers the particles in a spatial order when [`World::sort_particles`](crate::world::WorldState::sort_particles) asks for it:
    /// by cells of one largest diameter, along the particles' longest extent first (the drum
    /// axis of a periodic drum last), so that contiguous ranges of particles are slabs of the
    /// charge. Called at neighbour builds, before the pairs are listed; the contacts go with
    /// their particles (a pair whose order turns is seen from its other particle). The same
    /// positions give the same order, whatever the number of threads.
    pub(crate) fn sort_spatially(&mut self, s: &mut WorldState) {
        let n = s.len();
        let r_max = s.radius.iter().fold(0.0_f64, |m, &r| m.max(r));
        let pending = s.breakage.as_ref().is_some_and(|b| !b.pending.is_empty());
        if !s.sort_particles || pending || n < 2 || r_max.is_nan() || r_max <= 0.0 {
            return;
        }
        let (lo, hi) =
            s.pos.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                (lo.min(*p), hi.max(*p))
            });
        let mut extent = (hi - lo).to_array();
        if s.period_y().is_some() {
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
        let keys: Vec<u64> = s.pos.iter().map(key).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| keys[i]);
        if order.iter().enumerate().all(|(k, &i)| k == i) {
            return;
        }
        self.renumber(s, &order);
    }

    /// Puts particle `order[k]` at index `k` ([`WorldState::renumber`]), with the workspace's
    /// arrays per particle and per pair.
    pub(crate) fn renumber(&mut self, s: &mut WorldState, order: &[usize]) {
        debug_assert!(self.next_drifted.is_none());
        s.renumber(order);
        reorder(&mut self.wall_busy, order);
        reorder(&mut self.kick, order);
        self.pair_flags.clear();
        self.wall_clear.clear();
    }

    /// The mesh candidates and `World::wall_clear`, from the positions of the last neighbour
    /// build.
    pub(crate) fn refresh_wall_caches(&mut self, s: &WorldState) {
        self.build_mesh_candidates(s);
        self.update_wall_clear(s);
    }

    /// The wall caches as a run starts: kept when the walls, the skin and the particle count are
    /// those they were built from and the mesh candidates are still fresh (a mill advances in
    /// chunks of steps, each a run), rebuilt otherwise. Either way the contacts are the same.
    /// The key is taken here only: within a run the walls do not change, and the caches that
    /// neighbour builds refresh keep being built from them.
    pub(crate) fn ensure_wall_caches(&mut self, s: &WorldState) {
        let key = self.wall_cache_key(s);
        let fresh = s.meshes.is_empty() || self.mesh_candidates_fresh(s);
        if !(fresh && self.wall_cache_key.as_ref() == Some(&key)) {
            self.refresh_wall_caches(s);
        }
        self.wall_cache_key = Some(key);
    }

    /// What the wall caches depend on, now.
    pub(crate) fn wall_cache_key(&self, s: &WorldState) -> WallCacheKey {
        use std::hash::{Hash, Hasher};
        let meshes = s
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
        for r in &s.radius {
            r.to_bits().hash(&mut h);
        }
        WallCacheKey {
            n: s.len(),
            radii: h.finish(),
            skin: s.neighbour_skin(),
            drum: s.drum.as_ref().map(|ds| ds.drum.clone()),
            planes: s.planes.len(),
            meshes,
        }
    }

    /// `World::mesh_candidates` at the positions of the last neighbour build, the current drum
    /// angle and time: the triangles within the particle's radius plus the skin. Half the skin
    /// covers the particle's motion until the next build, the other half the meshes' motion
    /// until `World::mesh_candidates_fresh` says they are stale.
    pub(crate) fn build_mesh_candidates(&mut self, s: &WorldState) {
        let mc = &mut self.mesh_candidates;
        mc.built = false;
        mc.start.clear();
        mc.tris.clear();
        if s.meshes.is_empty() || s.ref_pos.len() != s.pos.len() || s.skin <= 0.0 {
            return;
        }
        let pose = s.drum.as_ref().map(|ds| DrumPose::new(ds.theta, ds.omega));
        mc.start.push(0);
        for (p, r) in s.ref_pos.iter().zip(&s.radius) {
            for m in &s.meshes {
                let q = m.mesh_frame_point(*p, pose.as_ref(), s.time);
                m.mesh.candidates(q, r + s.skin, &mut mc.tris);
                mc.start.push(mc.tris.len() as u32);
            }
        }
        mc.theta = pose.map_or(0.0, |p| p.theta());
        mc.time = s.time;
        mc.r_max = s.ref_pos.iter().fold(0.0_f64, |m, p| m.max((p.x * p.x + p.z * p.z).sqrt()));
        mc.built = true;
        mc.builds += 1;
    }

    /// Whether the mesh candidates still hold every triangle a particle can touch: a particle
    /// is within half the skin of its position at the last neighbour build, and the meshes have
    /// moved less than half the skin since the candidates were built (a rotating mesh: the
    /// angle turned times the largest distance from the axis; a translating one: its speed
    /// times the time elapsed).
    pub(crate) fn mesh_candidates_fresh(&self, s: &WorldState) -> bool {
        let mc = &self.mesh_candidates;
        if !mc.built || mc.start.len() != s.len() * s.meshes.len() + 1 {
            return false;
        }
        let half = 0.5 * s.skin;
        let theta = s.drum.as_ref().map_or(0.0, |ds| ds.theta);
        s.meshes.iter().all(|m| match m.motion {
            MeshMotion::Rotating => (theta - mc.theta).abs() * mc.r_max <= half,
            MeshMotion::Translating { velocity_m_s, .. } => velocity_m_s.length() * (s.time - mc.time).abs() <= half,
        })
    }

    /// `World::wall_clear` from the positions of the last neighbour build: a particle moves
    /// less than half the skin before the next one, the drum's walls (shell, lifter tops, end
    /// plates) are the same at every angle, and the mesh candidates cover the meshes' motion.
    pub(crate) fn update_wall_clear(&mut self, s: &WorldState) {
        self.wall_clear.clear();
        let nm = s.meshes.len();
        if !s.planes.is_empty() || s.ref_pos.len() != s.len() || (nm > 0 && !self.mesh_candidates.built) {
            return;
        }
        let half = 0.5 * s.skin;
        let (drum, start) = (&s.drum, &self.mesh_candidates.start);
        self.wall_clear.extend(s.ref_pos.iter().zip(&s.radius).enumerate().map(|(i, (&p, &r))| {
            drum.as_ref().is_none_or(|ds| ds.drum.clear_of_walls(p, r + half))
                && (nm == 0 || start[i * nm] == start[(i + 1) * nm])
        }));
    }

    /// Empties the caches derived from the contacts (`pair_flags`, `wall_busy`) after a change
    /// of `pair_contacts` or `wall_slots` outside the force loop: the next force evaluation
    /// rebuilds them.
    pub(crate) fn invalidate_contact_flags(&mut self) {
        self.pair_flags.clear();
        self.wall_busy.clear();
    }

    /// The occupied-slot masks, from the wall slots.
    pub(crate) fn rebuild_wall_busy(&mut self, s: &WorldState) {
        self.wall_busy.clear();
        self.wall_busy.extend(s.wall_slots.iter().map(occupied_slots));
    }
}
