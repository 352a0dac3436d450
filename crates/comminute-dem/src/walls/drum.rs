//! The analytic drum: the concave cylindrical shell `r = R` about +y and the two end plates
//! `y = 0` and `y = L` (see the module [`crate::walls`] for the frames and wall ids), its
//! dimensions and validation, and the body of its contact query (shell, end plates and the bars
//! of [`super::lifters`]); the query's entry points are in [`crate::walls`].

use std::f64::consts::{PI, TAU};

use comminute_core::CoreError;
use comminute_core::error::positive;
use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::lifters::{Bars, LifterFrame, bar_closest, wrap_angle};
use super::{
    DrumPose, Lifter, LifterBar, WALL_END_Y0, WALL_END_YL, WALL_SHELL, WallContact, WallContacts, lifter_wall_id,
    to_lab_frame,
};
use crate::error::Result;

/// A rotating cylindrical drum (MODELS.md M-38): shell of inner radius `radius_m`, axis +y through
/// the origin, spanning `y` in `[0, length_m]`, optional end plates and lifter bars.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Drum {
    /// Inner radius of the shell (m).
    pub radius_m: f64,
    /// Inner length (m), between the end plates at `y = 0` and `y = length_m`.
    pub length_m: f64,
    /// Whether the end plates are walls; `false` = periodic along y (the caller wraps positions
    /// into `[0, length_m)`).
    pub end_plates: bool,
    /// The lifter bars; lifter `k` has wall id `10 + k`.
    pub lifters: Vec<Lifter>,
    /// Whether the shell, the end plates and the lifters are walls (the default). `false`: the
    /// drum has no analytic wall and only carries the rotation (the angle and speed of
    /// [`crate::world::DrumState`]) of the triangle-mesh walls that turn with it
    /// ([`crate::mesh::MeshMotion::Rotating`]), e.g. an STL drum: see [`Drum::without_walls`].
    #[serde(default = "analytic_walls_default")]
    pub analytic_walls: bool,
}

fn analytic_walls_default() -> bool {
    true
}

impl Drum {
    /// A triangle mesh of the drum in the lab frame at angle `theta` (for visualisation): the shell
    /// as `segments` quads along the length, the lifter bars as extruded prisms; end plates are left
    /// open so the charge stays visible. Returns (vertices, triangles), both empty for a drum
    /// without analytic walls.
    pub fn triangulate(&self, theta: f64, segments: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut v: Vec<[f64; 3]> = Vec::new();
        let mut t: Vec<[u32; 3]> = Vec::new();
        if !self.analytic_walls {
            return (v, t);
        }
        let mut push = |p: DVec3| {
            let q = to_lab_frame(p, theta);
            v.push([q.x, q.y, q.z]);
            (v.len() - 1) as u32
        };
        let r = self.radius_m;
        let l = self.length_m;
        let n = segments.max(8);
        let ring: Vec<(u32, u32)> = (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                let (s, c) = a.sin_cos();
                (push(DVec3::new(r * c, 0.0, r * s)), push(DVec3::new(r * c, l, r * s)))
            })
            .collect();
        for k in 0..n {
            let (a0, a1) = ring[k];
            let (b0, b1) = ring[(k + 1) % n];
            t.push([a0, b0, b1]);
            t.push([a0, b1, a1]);
        }
        for lf in &self.lifters {
            let (s, c) = lf.angle_rad.sin_cos();
            let radial = DVec3::new(c, 0.0, s);
            let tangent = DVec3::new(-s, 0.0, c);
            let h = lf.bar.height_m;
            let (wt, wb) = (0.5 * lf.bar.top_width_m, 0.5 * lf.bar.base_width_m());
            let corners = [
                radial * r + tangent * wb,
                radial * (r - h) + tangent * wt,
                radial * (r - h) - tangent * wt,
                radial * r - tangent * wb,
            ];
            let ids: Vec<(u32, u32)> = corners.iter().map(|&p| (push(p), push(p + DVec3::new(0.0, l, 0.0)))).collect();
            for k in 0..3 {
                let (a0, a1) = ids[k];
                let (b0, b1) = ids[k + 1];
                t.push([a0, b0, b1]);
                t.push([a0, b1, a1]);
            }
        }
        (v, t)
    }

    /// A smooth drum of inner diameter `d_m` and length `l_m` with end plates.
    pub fn smooth(d_m: f64, l_m: f64) -> Result<Self> {
        let drum =
            Self { radius_m: 0.5 * d_m, length_m: l_m, end_plates: true, lifters: Vec::new(), analytic_walls: true };
        drum.validate()?;
        Ok(drum)
    }

    /// A drum of inner diameter `d_m` and length `l_m` with end plates and `count` rectangular bars
    /// `height_m` high and `width_m` wide, equally spaced, the first at +x (lifter `k` at
    /// `2 pi k / count` from +x towards +z in the drum frame): the LIGGGHTS benchmark's drum is
    /// `with_square_lifters(0.30, 0.30, 8, 0.010, 0.010)`.
    pub fn with_square_lifters(d_m: f64, l_m: f64, count: usize, height_m: f64, width_m: f64) -> Result<Self> {
        Self::with_lifters(d_m, l_m, count, LifterBar::square(height_m, width_m))
    }

    /// A drum with end plates and `count` equal bars `bar`, equally spaced, the first at +x.
    pub fn with_lifters(d_m: f64, l_m: f64, count: usize, bar: LifterBar) -> Result<Self> {
        let lifters = (0..count).map(|k| Lifter { bar, angle_rad: TAU * k as f64 / count as f64 }).collect();
        let drum = Self { radius_m: 0.5 * d_m, length_m: l_m, end_plates: true, lifters, analytic_walls: true };
        drum.validate()?;
        Ok(drum)
    }

    /// The same drum, periodic along y (no end plates) when `periodic` is true.
    pub fn periodic(mut self, periodic: bool) -> Self {
        self.end_plates = !periodic;
        self
    }

    /// The same drum without analytic walls: no contact with its shell, end plates or lifters,
    /// and an empty [`Drum::triangulate`]. Its [`crate::world::DrumState`] still turns, carrying
    /// the mesh walls that rotate with it: an STL drum in place of the analytic one is
    /// `Drum::smooth(d, l)?.without_walls()` plus a [`crate::mesh::MeshWall::rotating`] in
    /// [`crate::world::World::meshes`](crate::world::WorldState::meshes).
    pub fn without_walls(mut self) -> Self {
        self.analytic_walls = false;
        self
    }

    /// Checks the dimensions, every bar and that no two bars overlap.
    pub fn validate(&self) -> Result<()> {
        positive("drum radius_m", self.radius_m)?;
        positive("drum length_m", self.length_m)?;
        let r = self.radius_m;
        for (k, l) in self.lifters.iter().enumerate() {
            l.bar.validate(r)?;
            comminute_core::error::finite(&format!("lifter {k} angle_rad"), l.angle_rad)?;
        }
        let half = |l: &Lifter| (l.bar.geom(r).hf / r).clamp(-1.0, 1.0).asin();
        for (i, li) in self.lifters.iter().enumerate() {
            for (j, lj) in self.lifters.iter().enumerate().skip(i + 1) {
                let gap = wrap_angle(li.angle_rad - lj.angle_rad).abs();
                if gap < half(li) + half(lj) {
                    return Err(CoreError::InsufficientData(format!(
                        "lifters {i} and {j} overlap: {gap:.4} rad apart, need at least {:.4} rad",
                        half(li) + half(lj)
                    ))
                    .into());
                }
            }
        }
        Ok(())
    }

    /// Inner diameter (m).
    pub fn diameter_m(&self) -> f64 {
        2.0 * self.radius_m
    }

    /// Volume of the full cylinder, `pi R^2 L` (m^3), lifters not subtracted (the LIGGGHTS
    /// reference's convention for the filling): 0.0212058 m^3 for the 0.3 m x 0.3 m drum.
    pub fn drum_volume_m3(&self) -> f64 {
        PI * self.radius_m * self.radius_m * self.length_m
    }

    /// Total cross-section of the lifter bars inside the shell (m^2), see [`LifterBar::area_m2`].
    pub fn lifter_area_m2(&self) -> f64 {
        self.lifters.iter().map(|l| l.bar.area_m2(self.radius_m)).sum()
    }

    /// Number of balls of diameter `ball_diameter_m` filling the fraction `filling` of the drum
    /// volume as a bed of porosity `porosity`: `round(J (1 - porosity) V / (pi/6 d^3))` with the full
    /// drum volume (467 for the 0.3 m x 0.3 m drum, J = 0.3, porosity 0.4, 25 mm balls).
    pub fn ball_count(&self, filling: f64, porosity: f64, ball_diameter_m: f64) -> usize {
        let v_ball = PI / 6.0 * ball_diameter_m.powi(3);
        (filling * (1.0 - porosity) * self.drum_volume_m3() / v_ball).round().max(0.0) as usize
    }

    #[inline(always)]
    pub(super) fn add_contacts_with(
        &self,
        p_lab: DVec3,
        radius: f64,
        pose: &DrumPose,
        out: &mut WallContacts,
        bars: Bars<'_, impl Fn(usize) -> LifterFrame>,
    ) {
        let Bars { max_height: max_lifter_height, sector, frame } = bars;
        if !self.analytic_walls {
            return;
        }
        let p = pose.to_drum(p_lab);
        let mut push = |wall_id: u32, overlap_m: f64, n_drum: DVec3, cp_drum: DVec3| {
            let contact_point = pose.to_lab(cp_drum);
            out.push(WallContact {
                wall_id,
                overlap_m,
                normal: pose.to_lab(n_drum),
                contact_point,
                wall_velocity: pose.wall_velocity(contact_point),
            });
        };

        if self.end_plates {
            if p.y < radius {
                push(WALL_END_Y0, radius - p.y, DVec3::Y, DVec3::new(p.x, 0.0, p.z));
            }
            let dl = self.length_m - p.y;
            if dl < radius {
                push(WALL_END_YL, radius - dl, DVec3::NEG_Y, DVec3::new(p.x, self.length_m, p.z));
            }
        }

        let big_r = self.radius_m;
        let rxz = (p.x * p.x + p.z * p.z).sqrt();
        // shell candidate (pushed after the bars, which may cover it)
        let mut shell = rxz > 0.0 && big_r - rxz < radius;

        if !self.lifters.is_empty() && rxz + radius > big_r - max_lifter_height {
            // Equally spaced bars, and a sphere small enough that only the nearest bar can touch
            // it or cover the shell under it: that bar alone (the same contacts as all of them).
            let bars = match sector {
                Some(s) => {
                    let k = s.nearest(p.x, p.z);
                    k..k + 1
                }
                None => 0..self.lifters.len(),
            };
            for (k, l) in self.lifters.iter().enumerate().skip(bars.start).take(bars.len()) {
                if rxz + radius <= big_r - l.bar.height_m {
                    continue;
                }
                let f = frame(k);
                let (sp, cp) = (f.sin, f.cos);
                let st_signed = -p.x * sp + p.z * cp;
                let st = st_signed.abs();
                let sr = p.x * cp + p.z * sp;
                let g = &f.geom;
                if shell && sr > 0.0 && st * g.c < g.hf * sr {
                    // the shell point under this bar's footprint is covered by the bar
                    shell = false;
                }
                // The bar lies within |s_t| <= reach_t: farther than the radius from that strip (with
                // a margin far above rounding), the sphere cannot touch it.
                if st > (f.reach_t + radius) * (1.0 + 1e-9) {
                    continue;
                }
                let sign = if st_signed < 0.0 { -1.0 } else { 1.0 };
                if let Some(hit) = bar_closest(g, sr, st)
                    && hit.dist < radius
                {
                    let (nr, nt) = (hit.n.0, sign * hit.n.1);
                    let (cr, ct) = (hit.cp.0, sign * hit.cp.1);
                    let n_drum = DVec3::new(nr * cp - nt * sp, 0.0, nr * sp + nt * cp);
                    let cp_drum = DVec3::new(cr * cp - ct * sp, p.y, cr * sp + ct * cp);
                    push(lifter_wall_id(k), radius - hit.dist, n_drum, cp_drum);
                }
            }
        }

        if shell {
            let inv = 1.0 / rxz;
            let (ux, uz) = (p.x * inv, p.z * inv);
            push(
                WALL_SHELL,
                radius - (big_r - rxz),
                DVec3::new(-ux, 0.0, -uz),
                DVec3::new(big_r * ux, p.y, big_r * uz),
            );
        }
    }

    #[inline]
    pub(super) fn max_lifter_height(&self) -> f64 {
        self.lifters.iter().fold(0.0, |m, l| f64::max(m, l.bar.height_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::test_support::*;
    use crate::walls::{WallContacts, lifter_index, to_drum_frame};
    use proptest::prelude::*;

    #[test]
    fn shell_distance_normal_by_hand() {
        let drum = Drum::smooth(0.30, 0.30).unwrap();
        for theta in [0.0, 0.7, -2.0] {
            let out = query(&drum, DVec3::new(0.1, 0.15, 0.0), 0.06, theta, 5.744);
            assert_eq!(out.len(), 1);
            let c = out.as_slice()[0];
            assert_eq!(c.wall_id, WALL_SHELL);
            assert!(close(c.overlap_m, 0.01, 1e-12));
            assert!(vclose(c.normal, DVec3::new(-1.0, 0.0, 0.0), 1e-12));
            assert!(vclose(c.contact_point, DVec3::new(0.15, 0.15, 0.0), 1e-12));
            // at +x the shell moves down for omega > 0 (LIGGGHTS' rotate about +y with period > 0)
            assert!(vclose(c.wall_velocity, DVec3::new(0.0, 0.0, -5.744 * 0.15), 1e-12));
        }
        // a diagonal point
        let p = DVec3::new(-0.09, 0.2, -0.09);
        let out = query(&drum, p, 0.03, 0.3, 1.0);
        let c = out.as_slice()[0];
        let rxz = 0.09 * 2f64.sqrt();
        assert!(close(c.overlap_m, 0.03 - (R - rxz), 1e-12));
        assert!(vclose(c.normal, DVec3::new(1.0, 0.0, 1.0).normalize(), 1e-12));
        // away from the shell: nothing
        assert!(query(&drum, DVec3::new(0.0, 0.15, 0.1), 0.0125, 0.0, 1.0).is_empty());
    }

    #[test]
    fn end_plates_by_hand_and_periodic() {
        let drum = Drum::smooth(0.30, 0.30).unwrap();
        let out = query(&drum, DVec3::new(0.02, 0.004, -0.03), 0.005, 1.0, 2.0);
        assert_eq!(out.len(), 1);
        let c = out.as_slice()[0];
        assert_eq!(c.wall_id, WALL_END_Y0);
        assert!(close(c.overlap_m, 0.001, 1e-12));
        assert!(vclose(c.normal, DVec3::Y, 1e-12));
        assert!(vclose(c.contact_point, DVec3::new(0.02, 0.0, -0.03), 1e-12));
        assert!(vclose(c.wall_velocity, DVec3::new(2.0 * -0.03, 0.0, -2.0 * 0.02), 1e-12));

        let out = query(&drum, DVec3::new(0.0, L - 0.003, 0.0), 0.005, 0.0, 2.0);
        let c = out.get_by_wall(WALL_END_YL).unwrap();
        assert!(close(c.overlap_m, 0.002, 1e-12));
        assert!(vclose(c.normal, DVec3::NEG_Y, 1e-12));
        assert!(close(c.contact_point.y, L, 1e-15));

        let periodic = drum.clone().periodic(true);
        assert!(!periodic.end_plates);
        assert!(query(&periodic, DVec3::new(0.0, 0.001, 0.0), 0.005, 0.0, 2.0).is_empty());

        // corner between the shell and an end plate: two contacts
        let out = query(&drum, DVec3::new(0.0, 0.004, R - 0.004), 0.005, 0.0, 1.0);
        assert_eq!(out.len(), 2);
        assert!(out.get_by_wall(WALL_SHELL).is_some() && out.get_by_wall(WALL_END_Y0).is_some());
    }

    #[test]
    fn shell_between_lifters_one_contact() {
        let drum = lab_drum();
        let r = 0.0125;
        let phi = PI / 8.0; // halfway between lifters 0 and 1
        let p = local_to_drum(phi, R - r + 0.0002, 0.0, 0.15);
        let out = query(&drum, p, r, 0.0, 5.744);
        assert_eq!(out.len(), 1, "{out:?}");
        let c = out.as_slice()[0];
        assert_eq!(c.wall_id, WALL_SHELL);
        assert!(close(c.overlap_m, 0.0002, 1e-12));
        assert!(vclose(c.normal, -DVec3::new(phi.cos(), 0.0, phi.sin()), 1e-12));
    }

    #[test]
    fn corner_between_lifter_and_shell_two_contacts() {
        let drum = lab_drum();
        // small sphere against the side face and the shell
        let r = 0.003;
        let (d_side, d_shell) = (0.0004, 0.0002);
        let st = HW + r - d_side;
        let rad = R - r + d_shell;
        let sr = (rad * rad - st * st).sqrt();
        let out = query(&drum, DVec3::new(sr, 0.1, st), r, 0.0, 1.0);
        assert_eq!(out.len(), 2, "{out:?}");
        let side = out.get_by_wall(10).unwrap();
        assert!(close(side.overlap_m, d_side, 1e-12));
        assert!(vclose(side.normal, DVec3::Z, 1e-12));
        let shell = out.get_by_wall(WALL_SHELL).unwrap();
        assert!(close(shell.overlap_m, d_shell, 1e-12));
        assert!(vclose(shell.normal, -DVec3::new(sr, 0.0, st) / rad, 1e-12));

        // a 25 mm ball on the shell against the top corner of a bar
        let r = 0.0125;
        let rad = R - r + 0.0003;
        // place it so it touches the corner T = (R - H, HW) with overlap 0.0002
        let want = r - 0.0002;
        // solve |P - T| = want with |P| = rad, P = rad (cos b, sin b)
        let (tx, tz) = (R - H, HW);
        let mut b: f64 = 0.2;
        for _ in 0..100 {
            let f = (rad * b.cos() - tx).hypot(rad * b.sin() - tz) - want;
            let h = 1e-7;
            let f2 = (rad * (b + h).cos() - tx).hypot(rad * (b + h).sin() - tz) - want;
            b -= f * h / (f2 - f);
        }
        let p = DVec3::new(rad * b.cos(), 0.2, rad * b.sin());
        let out = query(&drum, p, r, 0.0, 1.0);
        assert_eq!(out.len(), 2, "{out:?}");
        let c = out.get_by_wall(10).unwrap();
        assert!(close(c.overlap_m, 0.0002, 1e-9));
        assert!(vclose(c.normal, (p - DVec3::new(tx, 0.2, tz)).normalize(), 1e-9));
        assert!(close(out.get_by_wall(WALL_SHELL).unwrap().overlap_m, 0.0003, 1e-12));
    }

    #[test]
    fn shell_under_a_bar_is_covered() {
        // a centre pushed deep into a bar near its base gets the bar contact only
        let drum = lab_drum();
        let p = DVec3::new(R - 0.002, 0.1, 0.0);
        let out = query(&drum, p, 0.003, 0.0, 1.0);
        assert_eq!(out.len(), 1, "{out:?}");
        let c = out.as_slice()[0];
        assert_eq!(c.wall_id, 10);
        // nearest face: the sides, 5 mm away (the top is 8 mm away)
        assert!(close(c.overlap_m, 0.003 + 0.005, 1e-12));
        assert!(close(c.normal.z.abs(), 1.0, 1e-12));
    }

    #[test]
    fn volume_ball_count_and_areas() {
        let drum = lab_drum();
        assert!(close(drum.drum_volume_m3(), 0.0212058, 5e-8));
        let d = 0.025;
        let v_ball = PI / 6.0 * d * d * d;
        let n = 0.3 * (1.0 - 0.4) * drum.drum_volume_m3() / v_ball;
        assert!(close(n, 466.6, 0.05));
        assert_eq!(n.round() as usize, 467);
        assert_eq!(drum.ball_count(0.3, 0.4, d), 467);
        let big = Drum::with_square_lifters(0.90, 0.30, 8, 0.010, 0.010).unwrap();
        assert_eq!(big.ball_count(0.3, 0.4, d), 4199);

        let bar = LifterBar::square(0.010, 0.010);
        assert!(close(bar.nominal_area_m2(), 1e-4, 1e-18));
        // 1e-4 minus the sliver between the tangent line and the arc, hw^3 / (3 R) to leading order
        let exact = bar.area_m2(R);
        assert!(close(exact, 1e-4 - HW.powi(3) / (3.0 * R), 2e-10), "{exact}");
        assert!(close(drum.lifter_area_m2(), 8.0 * exact, 1e-15));
        assert_eq!(Drum::smooth(0.3, 0.3).unwrap().lifter_area_m2(), 0.0);
        // trapezoid: nominal area h (top + base) / 2 with base = top + 2 h cot(alpha)
        let trap = LifterBar { height_m: 0.01, top_width_m: 0.01, face_angle_deg: 45.0 };
        assert!(close(trap.base_width_m(), 0.03, 1e-15));
        assert!(close(trap.nominal_area_m2(), 2e-4, 1e-15));
        // exact areas against a midpoint-rule count of the region inside top, sides and shell
        for b in [bar, trap, LifterBar { height_m: 0.02, top_width_m: 0.004, face_angle_deg: 70.0 }] {
            let g = b.geom(R);
            let n = 2000;
            let (w, hgt) = (2.0 * g.hf, R - g.a);
            let cell = (w / n as f64) * (hgt / n as f64);
            let mut count = 0usize;
            for i in 0..n {
                let sr = g.a + (i as f64 + 0.5) * hgt / n as f64;
                for j in 0..n {
                    let st = (-g.hf + (j as f64 + 0.5) * w / n as f64).abs();
                    let inside_side = (sr - g.a) * g.n_side.0 + (st - g.hw) * g.n_side.1 <= 0.0;
                    if inside_side && sr * sr + st * st <= R * R {
                        count += 1;
                    }
                }
            }
            let numeric = count as f64 * cell;
            assert!((b.area_m2(R) - numeric).abs() < 2e-3 * numeric, "{} vs {numeric}", b.area_m2(R));
            assert!(b.area_m2(R) < b.nominal_area_m2());
        }
    }

    #[test]
    fn validation() {
        assert!(Drum::smooth(0.0, 0.3).is_err());
        assert!(Drum::smooth(0.3, -1.0).is_err());
        assert!(Drum::with_square_lifters(0.3, 0.3, 8, 0.2, 0.01).is_err());
        assert!(Drum::with_square_lifters(0.3, 0.3, 8, 0.01, 0.0).is_err());
        assert!(
            Drum::with_lifters(0.3, 0.3, 8, LifterBar { face_angle_deg: 100.0, ..LifterBar::square(0.01, 0.01) })
                .is_err()
        );
        // 100 bars 10 mm wide do not fit on a 0.94 m circumference
        assert!(Drum::with_square_lifters(0.3, 0.3, 100, 0.01, 0.01).is_err());
        assert!(Drum::with_square_lifters(0.3, 0.3, 40, 0.01, 0.01).is_ok());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn normals_unit_and_overlap_matches_distance(
            rr in 0.10f64..0.155,
            ang in -PI..PI,
            y in -0.005f64..0.305,
            radius in 0.002f64..0.02,
            theta in -10.0f64..10.0,
            omega in -6.0f64..6.0,
            alpha in prop::sample::select(vec![90.0, 75.0, 50.0]),
        ) {
            let bar = LifterBar { height_m: H, top_width_m: 0.01, face_angle_deg: alpha };
            let drum = Drum::with_lifters(0.30, 0.30, 8, bar).unwrap();
            let p_drum = DVec3::new(rr * ang.cos(), y, rr * ang.sin());
            let p_lab = to_lab_frame(p_drum, theta);
            let mut out = WallContacts::new();
            drum.contacts(p_lab, radius, theta, omega, &mut out);
            let g = bar.geom(R);
            let mut lifter_seen = [false; 8];
            for c in &out {
                prop_assert!((c.normal.length() - 1.0).abs() < 1e-12);
                prop_assert!(c.overlap_m > 0.0);
                // centre = contact point + (radius - overlap) normal
                let back = c.contact_point + (radius - c.overlap_m) * c.normal;
                prop_assert!((back - p_lab).length() < 1e-12);
                let cp = to_drum_frame(c.contact_point, theta);
                match c.wall_id {
                    WALL_SHELL => {
                        prop_assert!((cp.x.hypot(cp.z) - R).abs() < 1e-12);
                        prop_assert!((c.overlap_m - (radius - (R - rr))).abs() < 1e-12);
                    }
                    WALL_END_Y0 => prop_assert!((c.overlap_m - (radius - y)).abs() < 1e-12),
                    WALL_END_YL => prop_assert!((c.overlap_m - (radius - (L - y))).abs() < 1e-12),
                    id => {
                        let k = lifter_index(id).unwrap();
                        prop_assert!(!lifter_seen[k]);
                        lifter_seen[k] = true;
                        let phi = drum.lifters[k].angle_rad;
                        let sr = p_drum.x * phi.cos() + p_drum.z * phi.sin();
                        let st = (-p_drum.x * phi.sin() + p_drum.z * phi.cos()).abs();
                        if let Some(d) = reference_bar_distance(&g, sr, st) {
                            prop_assert!((c.overlap_m - (radius - d)).abs() < 1e-12);
                        }
                    }
                }
                prop_assert!((c.wall_velocity - DVec3::new(0.0, omega, 0.0).cross(c.contact_point)).length() < 1e-12);
            }
            // completeness: every bar the sphere overlaps from outside appears
            for (k, l) in drum.lifters.iter().enumerate() {
                let phi = l.angle_rad;
                let sr = p_drum.x * phi.cos() + p_drum.z * phi.sin();
                let st = (-p_drum.x * phi.sin() + p_drum.z * phi.cos()).abs();
                if let Some(d) = reference_bar_distance(&g, sr, st)
                    && d < radius
                {
                    prop_assert!(lifter_seen[k], "lifter {} missed at distance {}", k, d);
                }
            }
            // the shell appears unless the centre is off it or it is covered by a bar
            if R - rr < radius && out.get_by_wall(WALL_SHELL).is_none() {
                let covered = drum.lifters.iter().any(|l| {
                    let a = wrap_angle(ang - l.angle_rad).abs();
                    a < (g.hf / g.c).atan()
                });
                prop_assert!(covered);
            }
        }
    }
}
