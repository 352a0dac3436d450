//! The state's side of particle breakage ([`crate::breakage`]): enabling it on a world, the
//! replacement of broken particles by their progeny (which the step's breakage stage calls) and
//! the records, counts and products a run reports.

use glam::DVec3;

use crate::breakage::{
    Bound, BreakageCounts, BreakageRecord, BreakageSpec, BreakageState, OreProduct, apply_bounds, invalid,
};
use crate::error::Result;
use crate::events::CollisionKind;
use crate::neighbor::nearest_image;
use crate::state::{Contact, FREE, WallSlot, WorldState};
use crate::strength::OreStrength;
use crate::walls::WallContacts;

impl WorldState {
    /// Lets the particles of the ore materials of `spec` break (see the module documentation).
    /// Every particle's material must be below `spec.ores.len()`; strengths are drawn now for
    /// the particles present and, for particles added later, when the world next runs.
    pub fn enable_breakage(&mut self, spec: BreakageSpec) -> Result<()> {
        spec.validate(spec.ores.len())?;
        if let Some((k, &m)) = self.material.iter().enumerate().find(|(_, m)| **m as usize >= spec.ores.len()) {
            return Err(invalid(format!(
                "particle {k} has material {m}, but the breakage settings have {} materials",
                spec.ores.len()
            )));
        }
        self.breakage = Some(Box::new(BreakageState::new(spec)));
        self.sync_breakage()
    }

    /// Draws the strengths of particles added since breakage was enabled.
    pub(crate) fn sync_breakage(&mut self) -> Result<()> {
        let n = self.len();
        if let Some(b) = &mut self.breakage {
            for k in b.strength.len()..n {
                if self.material[k] as usize >= b.spec.ores.len() {
                    return Err(invalid(format!("particle {k} has material {} beyond the breakage settings", k)));
                }
                b.push(self.material[k], 2.0 * self.radius[k])?;
            }
        }
        Ok(())
    }

    /// Measures the change of kinetic + gravitational + elastic energy across every replacement
    /// of broken particles ([`BreakageCounts::max_energy_jump_j`]; a verification aid: it costs
    /// a full energy sum at every step with breakage).
    pub fn check_breakage_energy(&mut self, on: bool) {
        if let Some(b) = &mut self.breakage {
            b.check_energy = on;
        }
    }

    /// The breakage events so far (empty without breakage).
    pub fn breakage_records(&self) -> &[BreakageRecord] {
        self.breakage.as_ref().map_or(&[], |b| &b.records)
    }

    /// Counters of the breakage model (`None` without breakage).
    pub fn breakage_counts(&self) -> Option<BreakageCounts> {
        self.breakage.as_ref().map(|b| b.counts)
    }

    /// Strength of particle `i` (`None`: unbreakable, or no breakage).
    pub fn ore_strength(&self, i: usize) -> Option<OreStrength> {
        self.breakage.as_ref().and_then(|b| b.strength.get(i).copied().flatten())
    }

    /// Identity of particle `i` (unique in the run; its index for particles not born from
    /// breakage; `None` without breakage).
    pub fn particle_id(&self, i: usize) -> Option<u64> {
        self.breakage.as_ref().and_then(|b| b.id.get(i).copied())
    }

    /// Kinetic + gravitational + elastic contact energy (J): without breakage it can only fall
    /// (dissipation) or rise by the work of moving walls.
    pub fn mechanical_energy(&self) -> f64 {
        self.kinetic_energy() + self.potential_energy() + self.contact_elastic_energy()
    }

    /// The ore's size distribution on `sieves_m` (m, any order): the particles of breakable
    /// materials plus the fines tally.
    pub fn ore_product(&self, sieves_m: &[f64]) -> Result<OreProduct> {
        for &x in sieves_m {
            comminute_core::error::positive("sieve size (m)", x)?;
        }
        let b = self.breakage.as_ref().ok_or_else(|| invalid("the world has no breakage settings".into()))?;
        let ore: Vec<usize> = (0..self.len())
            .filter(|&i| b.spec.ores.get(self.material[i] as usize).is_some_and(|o| o.is_some()))
            .collect();
        let particle_mass: f64 = ore.iter().map(|&i| self.mass[i]).sum();
        let fines: f64 = b.records.iter().map(|r| r.fines_mass_kg).sum();
        let total = particle_mass + fines;
        let passing = sieves_m
            .iter()
            .map(|&x| {
                let p: f64 = ore.iter().filter(|&&i| 2.0 * self.radius[i] <= x).map(|&i| self.mass[i]).sum();
                let f: f64 = b.records.iter().map(|r| r.fines_mass_kg * r.fines_fraction_finer(x)).sum();
                if total > 0.0 { (p + f) / total + 0.0 } else { 0.0 }
            })
            .collect();
        Ok(OreProduct {
            sieves_m: sieves_m.to_vec(),
            passing,
            particle_mass_kg: particle_mass,
            fines_mass_kg: fines,
            particles: ore.len(),
        })
    }

    /// Evaluates the ended loading episodes and replaces the broken particles by their progeny
    /// (the breakage stage of a step, `step::Workspace::apply_breakage`, calls it and books the
    /// energy check).
    pub(crate) fn break_pending(&mut self) -> Result<()> {
        let Some(mut b) = self.breakage.take() else { return Ok(()) };
        let t0 = std::time::Instant::now();
        let r = self.apply_breakage_with(&mut b);
        b.counts.apply_s += t0.elapsed().as_secs_f64();
        self.breakage = Some(b);
        r
    }

    fn apply_breakage_with(&mut self, b: &mut BreakageState) -> Result<()> {
        let pending = std::mem::take(&mut b.pending);
        let mut breaking = Vec::new();
        for (i, e) in pending {
            let iu = i as usize;
            if iu < self.len() && b.impact(iu, e, self.material[iu])? {
                breaking.push((i, e));
            }
        }
        if breaking.is_empty() {
            return Ok(());
        }
        // From the highest index down: a removal moves the last particle, never one still to break.
        breaking.sort_by_key(|x| std::cmp::Reverse(x.0));
        breaking.dedup_by_key(|x| x.0);
        let mut newborn = Vec::new();
        for (i, e_k) in breaking {
            self.break_one(b, i as usize, e_k, &mut newborn)?;
        }
        self.settle_newborn(b, &newborn)?;
        self.ref_pos.clear();
        Ok(())
    }

    fn break_one(&mut self, b: &mut BreakageState, i: usize, e_k: f64, newborn: &mut Vec<usize>) -> Result<()> {
        let (x0, r0, m0, mat) = (self.pos[i], self.radius[i], self.mass[i], self.material[i]);
        let (v0, w0) = (self.vel[i], self.omega[i]);
        let rho = m0 / (4.0 / 3.0 * std::f64::consts::PI * r0.powi(3));
        let t = self.time;
        let period = self.period_y();
        // The bodies the parent touches bound the progeny; its contacts end.
        let mut bounds = Vec::new();
        for k in 0..self.pairs.len() {
            let (a, c) = (self.pairs[k].0 as usize, self.pairs[k].1 as usize);
            if a != i && c != i {
                continue;
            }
            let j = if a == i { c } else { a };
            // The partner's nearest image (a periodic drum: the pair may meet through the slice's
            // boundary).
            let d = nearest_image(self.pos[j] - x0, period);
            let dist = d.length();
            let overlap = r0 + self.radius[j] - dist;
            if !self.pair_contacts[k].excluded && overlap > 0.0 && dist > 0.0 {
                bounds.push(Bound { n: d / dist, h: r0 - overlap });
            }
            if self.pair_contacts[k].active {
                let ev = self.pair_contacts[k].event(CollisionKind::BallBall, a as u32, c as u32, t);
                self.events.push(ev.with_ids(&self.id));
            }
            self.pair_contacts[k] = Contact::default();
        }
        b.excluded.retain(|&(p, q)| p as usize != i && q as usize != i);
        let mut wc = WallContacts::default();
        self.wall_contacts_at(x0, r0, &mut wc);
        for c in wc.iter() {
            bounds.push(Bound { n: -c.normal, h: r0 - c.overlap_m });
        }
        for s in 0..self.wall_slots[i].len() {
            let slot = self.wall_slots[i][s];
            if slot.wall_id != FREE && slot.contact.active {
                let ev = slot.contact.event(CollisionKind::BallWall, i as u32, slot.wall_id, t);
                self.events.push(ev.with_ids(&self.id));
            }
            self.wall_slots[i][s] = WallSlot::default();
        }
        let (prog, t10, alpha) = b.progeny(i, mat, 2.0 * r0, rho, e_k)?;
        let masses = prog.masses_kg(rho);
        let fines = m0 - masses.iter().sum::<f64>();
        b.counts.fines_energy_j += fines * (0.5 * v0.length_squared() - self.gravity.dot(x0));
        b.records.push(BreakageRecord {
            time_s: t,
            particle_id: b.id[i],
            material: mat,
            parent_diameter_m: 2.0 * r0,
            parent_mass_kg: m0,
            specific_energy_j_kg: e_k,
            t10,
            alpha,
            n_progeny: masses.len() as u32,
            fines_mass_kg: fines,
            cutoff_diameter_m: b.spec.cutoff_diameter_m,
        });
        b.counts.progeny += masses.len() as u64;
        if masses.is_empty() {
            let last = self.len() - 1;
            self.swap_remove_particle(b, i);
            for k in newborn.iter_mut() {
                if *k == last {
                    *k = i;
                }
            }
            return Ok(());
        }
        for (k, (&d, &m)) in prog.diameters_m.iter().zip(&masses).enumerate() {
            let r = 0.5 * d;
            let c = apply_bounds(prog.offsets_m[k], r, &bounds);
            let idx = if k == 0 {
                // The first fragment takes the parent's place, not its id.
                if !self.id.is_empty() {
                    self.id[i] = self.fresh_id();
                }
                self.pos[i] = x0 + c;
                self.radius[i] = r;
                b.id[i] = b.next_id;
                b.next_id += 1;
                b.strength[i] = match b.spec.ores[mat as usize].as_ref() {
                    Some(o) => Some(OreStrength::draw(&o.material, d, b.spec.seed, b.id[i])?),
                    None => None,
                };
                b.episode_j[i] = 0.0;
                b.loaded[i] = false;
                i
            } else {
                let idx = self.add_sphere(x0 + c, v0, r, rho, mat);
                b.push(mat, d)?;
                idx
            };
            self.mass[idx] = m;
            self.inertia[idx] = 0.4 * m * r * r;
            self.vel[idx] = v0;
            self.omega[idx] = w0;
            self.vel_pred[idx] = v0;
            self.omega_pred[idx] = w0;
            self.force[idx] = self.gravity * m;
            self.torque[idx] = DVec3::ZERO;
            newborn.push(idx);
        }
        Ok(())
    }

    /// Removes particle `i` (its contacts already ended): the last particle takes its index.
    fn swap_remove_particle(&mut self, b: &mut BreakageState, i: usize) {
        let last = (self.len() - 1) as u32;
        let iu = i as u32;
        let rename = |p: u32| if p == last { iu } else { p };
        let other = |(p, q): (u32, u32)| p != iu && q != iu;
        self.rename_pairs(other, rename);
        b.rename_excluded(other, rename);
        self.pos.swap_remove(i);
        self.vel.swap_remove(i);
        self.omega.swap_remove(i);
        self.radius.swap_remove(i);
        self.mass.swap_remove(i);
        self.material.swap_remove(i);
        self.force.swap_remove(i);
        self.torque.swap_remove(i);
        self.inertia.swap_remove(i);
        self.vel_pred.swap_remove(i);
        self.omega_pred.swap_remove(i);
        self.wall_slots.swap_remove(i);
        if !self.id.is_empty() {
            self.id.swap_remove(i);
        }
        b.swap_remove(i);
        self.ref_pos.clear();
    }

    /// Rules 2 and 3 of the module documentation for the particles born in this step.
    fn settle_newborn(&mut self, b: &mut BreakageState, newborn: &[usize]) -> Result<()> {
        let n = self.len();
        let mut is_new = vec![false; n];
        let mut wc = WallContacts::default();
        for &k in newborn {
            is_new[k] = true;
            for _ in 0..3 {
                self.wall_contacts_at(self.pos[k], self.radius[k], &mut wc);
                if wc.is_empty() {
                    break;
                }
                let push = wc.iter().fold(DVec3::ZERO, |acc, c| acc + c.normal * (c.overlap_m * (1.0 + 1e-9)));
                self.pos[k] += push;
                b.counts.wall_pushes += 1;
            }
        }
        let mut pairs = Vec::new();
        crate::neighbor::build_pairs_periodic(&self.pos, &self.radius, 0.0, self.period_y(), &mut pairs)?;
        for (p, q) in pairs {
            if is_new[p as usize] || is_new[q as usize] {
                b.excluded.insert((p, q));
                b.counts.excluded_pairs += 1;
            }
        }
        Ok(())
    }
}
