//! Lifter bars: their cross-sections ([`LifterBar`]: rectangular or trapezoidal profiles, areas,
//! validation), their placement on the shell ([`Lifter`]), the closest point on a bar's exposed
//! boundary, and the lifters of a drum prepared once for many queries ([`PreparedLifters`]: each
//! bar's frame, and for equally spaced bars the nearest-bar lookup [`LifterSector`] with its
//! polynomial arctangent). The drum's query ([`crate::walls::Drum::add_contacts`]) turns a bar's
//! closest point into a contact.

use std::f64::consts::TAU;

use comminute_core::CoreError;
use comminute_core::error::{in_range, positive};
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// Cross-section of a lifter bar running the full length of the drum.
///
/// `face_angle_deg` is the angle between each side face and the shell tangent at the bar's base:
/// 90 gives parallel sides (a square or rectangular bar, `make_drum_stl.py`'s geometry); smaller
/// angles give a symmetric trapezoid whose base is wider than its top by `2 h cot(alpha)`. Allowed
/// range (0, 90]. The sides run from the top corners down to the shell circle `r = R`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LifterBar {
    /// Height (m): radial distance from the shell (at the bar's centre line) to the top face, which
    /// lies at `r = R - height_m` along the bar axis.
    pub height_m: f64,
    /// Width of the top face (m), tangential.
    pub top_width_m: f64,
    /// Face angle (degrees) between a side face and the shell tangent: 90 = rectangular bar.
    pub face_angle_deg: f64,
}

/// Local geometry of a bar in a shell of radius `R`, upper half (`s_t >= 0`) of the symmetric
/// polygon: top line `s_r = a` up to corner `T = (a, hw)`, side from `T` along `d` to the foot
/// `F = (c, hf)` on the circle.
#[derive(Debug, Clone, Copy)]
pub(super) struct BarGeom {
    pub(super) a: f64,
    pub(super) hw: f64,
    pub(super) d: (f64, f64),
    pub(super) n_side: (f64, f64),
    pub(super) side_len: f64,
    pub(super) c: f64,
    pub(super) hf: f64,
}

impl LifterBar {
    /// A rectangular bar (face angle 90 degrees), `height_m` high and `width_m` wide; the
    /// benchmark's bars are `square(0.010, 0.010)`.
    pub fn square(height_m: f64, width_m: f64) -> Self {
        Self { height_m, top_width_m: width_m, face_angle_deg: 90.0 }
    }

    /// Checks the bar against a shell of radius `shell_radius_m`: positive height and width, face
    /// angle in (0, 90], top corners inside the shell.
    pub fn validate(&self, shell_radius_m: f64) -> Result<()> {
        positive("lifter height_m", self.height_m)?;
        positive("lifter top_width_m", self.top_width_m)?;
        in_range("lifter face_angle_deg", self.face_angle_deg, f64::MIN_POSITIVE, 90.0)?;
        let a = shell_radius_m - self.height_m;
        let hw = 0.5 * self.top_width_m;
        if a <= 0.0 || a * a + hw * hw >= shell_radius_m * shell_radius_m {
            return Err(CoreError::OutOfRange {
                what: "lifter height_m (top corners must lie inside the shell)".to_string(),
                value: self.height_m,
                min: 0.0,
                max: shell_radius_m - (shell_radius_m * shell_radius_m - hw * hw).max(0.0).sqrt(),
            }
            .into());
        }
        Ok(())
    }

    /// Width of the nominal base (m): `top_width + 2 h cot(alpha)` (the base on the shell tangent).
    pub fn base_width_m(&self) -> f64 {
        self.top_width_m + 2.0 * self.height_m * cot_deg(self.face_angle_deg)
    }

    /// Nominal cross-section (m^2), a trapezoid on a flat base: `h (top + base) / 2` (`h w` for a
    /// rectangular bar).
    pub fn nominal_area_m2(&self) -> f64 {
        0.5 * self.height_m * (self.top_width_m + self.base_width_m())
    }

    /// Exact cross-section (m^2) of the bar inside a shell of radius `shell_radius_m`: the region
    /// between the top face, the side faces and the shell arc (slightly less than the nominal area:
    /// 9.972e-5 m^2 for a 10 mm x 10 mm bar in a 0.3 m drum).
    pub fn area_m2(&self, shell_radius_m: f64) -> f64 {
        let g = self.geom(shell_radius_m);
        let r = shell_radius_m;
        let trapezoid = (g.c - g.a) * (g.hw + g.hf);
        let half = (g.hf / r).clamp(-1.0, 1.0).asin();
        let segment = 0.5 * r * r * (2.0 * half - (2.0 * half).sin());
        trapezoid + segment
    }

    #[inline]
    pub(super) fn geom(&self, shell_radius_m: f64) -> BarGeom {
        let r = shell_radius_m;
        let a = r - self.height_m;
        let hw = 0.5 * self.top_width_m;
        let (d, n_side) = if self.face_angle_deg == 90.0 {
            ((1.0, 0.0), (0.0, 1.0))
        } else {
            let (s, c) = self.face_angle_deg.to_radians().sin_cos();
            ((s, c), (-c, s))
        };
        // foot: |T + t d| = R, t > 0 (T inside the circle)
        let td = a * d.0 + hw * d.1;
        let side_len = -td + (td * td - (a * a + hw * hw - r * r)).max(0.0).sqrt();
        BarGeom { a, hw, d, n_side, side_len, c: a + side_len * d.0, hf: hw + side_len * d.1 }
    }
}

fn cot_deg(angle_deg: f64) -> f64 {
    if angle_deg == 90.0 { 0.0 } else { 1.0 / angle_deg.to_radians().tan() }
}

/// A lifter bar placed on the shell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lifter {
    /// The bar's cross-section.
    pub bar: LifterBar,
    /// Angular position of the bar's centre line in the drum frame (rad), measured in the x-z plane
    /// from +x towards +z (`make_drum_stl.py`'s `phi`).
    pub angle_rad: f64,
}

/// Result of the closest-point search on one bar, in the bar's local (s_r, s_t) coordinates.
pub(super) struct LocalHit {
    pub(super) dist: f64,
    pub(super) n: (f64, f64),
    pub(super) cp: (f64, f64),
}

/// Closest point on the exposed boundary of bar `g` to the local point `(sr, st)` with `st >= 0`.
#[inline]
pub(super) fn bar_closest(g: &BarGeom, sr: f64, st: f64) -> Option<LocalHit> {
    let dq = (sr - g.a, st - g.hw);
    let side_out = dq.0 * g.n_side.0 + dq.1 * g.n_side.1;
    if sr >= g.a && side_out <= 0.0 {
        // centre inside the bar: out through the nearest top or side face
        let d_top = g.a - sr;
        return Some(if d_top >= side_out {
            LocalHit { dist: d_top, n: (-1.0, 0.0), cp: (g.a, st) }
        } else {
            LocalHit { dist: side_out, n: g.n_side, cp: (sr - side_out * g.n_side.0, st - side_out * g.n_side.1) }
        });
    }
    if st <= g.hw {
        // above the top face (sr < a here)
        return Some(LocalHit { dist: g.a - sr, n: (-1.0, 0.0), cp: (g.a, st) });
    }
    let along = dq.0 * g.d.0 + dq.1 * g.d.1;
    if along <= 0.0 {
        // rounded top corner T
        let dist = (dq.0 * dq.0 + dq.1 * dq.1).sqrt();
        if dist <= 0.0 {
            return None;
        }
        Some(LocalHit { dist, n: (dq.0 / dist, dq.1 / dist), cp: (g.a, g.hw) })
    } else if along >= g.side_len {
        // beyond the foot: concave corner with the shell, which the shell contact covers
        None
    } else {
        Some(LocalHit { dist: side_out, n: g.n_side, cp: (g.a + along * g.d.0, g.hw + along * g.d.1) })
    }
}

/// A lifter's placement (sine and cosine of its angle) and its local geometry.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LifterFrame {
    pub(super) sin: f64,
    pub(super) cos: f64,
    pub(super) geom: BarGeom,
    /// Largest |s_t| of the bar's cross-section (its top corners or its feet).
    pub(super) reach_t: f64,
}

impl LifterFrame {
    #[inline]
    pub(super) fn new(l: &Lifter, shell_radius_m: f64) -> Self {
        let (sin, cos) = l.angle_rad.sin_cos();
        let geom = l.bar.geom(shell_radius_m);
        Self { sin, cos, geom, reach_t: geom.hw.max(geom.hf) }
    }
}

/// The bars of one contact query: the tallest bar's height, the nearest-bar lookup when it
/// applies to the sphere, and each bar's placement.
pub(super) struct Bars<'a, F> {
    pub(super) max_height: f64,
    pub(super) sector: Option<&'a LifterSector>,
    pub(super) frame: F,
}

/// A drum's lifters prepared once for many contact queries (see [`crate::walls::Drum::prepare`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct PreparedLifters {
    pub(super) frames: Vec<LifterFrame>,
    pub(super) max_height: f64,
    pub(super) sector: Option<LifterSector>,
}

/// Equally spaced lifters: the bar nearest a point is found from the point's angle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LifterSector {
    /// Number of bars, `N >= 3`.
    n: usize,
    /// Angle of bar 0 (rad).
    phi0: f64,
    /// Spheres up to this radius (m) can touch only the nearest bar, and only it can cover the
    /// shell under them.
    pub(super) max_radius_m: f64,
}

impl LifterSector {
    /// The sector lookup for `lifters` (bar `k` at `phi0 + 2 pi k / N` within 1e-9 rad), or
    /// `None`. A sphere of radius `r` in the lifters' annulus (its centre beyond
    /// `R - h_max - r` from the axis) is at least `pi / N` from every bar but the nearest, so
    /// `s_t >= (R - h_max - r) sin(pi / N)` there: the bar cannot touch it when that exceeds the
    /// bar's reach plus `r` (with margins far above rounding), and cannot cover the shell under
    /// it when its footprint's half-angle is below `pi / N`. Bars beyond a quarter turn never
    /// touch (the sphere is on the other side of the axis).
    pub(super) fn new(
        lifters: &[Lifter],
        frames: &[LifterFrame],
        shell_radius_m: f64,
        max_height: f64,
    ) -> Option<Self> {
        let n = lifters.len();
        if n < 3 {
            return None;
        }
        let phi0 = lifters[0].angle_rad;
        let step = TAU / n as f64;
        if lifters.iter().enumerate().any(|(k, l)| wrap_angle(l.angle_rad - phi0 - step * k as f64).abs() > 1e-9) {
            return None;
        }
        // (The margin covers the error of the angle's approximation, below 1e-5 rad.)
        let half = std::f64::consts::PI / n as f64 - 1e-3;
        let sin_half = half.sin();
        if frames.iter().any(|f| (f.geom.hf / shell_radius_m).clamp(-1.0, 1.0).asin() >= half) {
            return None;
        }
        let reach = frames.iter().fold(0.0_f64, |m, f| m.max(f.reach_t));
        // (R - h - r) sin(half) > (reach + r) (1 + 1e-6)
        let slack = 1.0 + 1e-6;
        let max_radius_m = 0.999 * ((shell_radius_m - max_height) * sin_half - reach * slack) / (sin_half + slack);
        (max_radius_m > 0.0).then_some(Self { n, phi0, max_radius_m })
    }

    /// The bar nearest the drum-frame point `(x, z)` in angle (the angle to within 1e-5 rad,
    /// which the margin of [`LifterSector::new`] covers).
    #[inline]
    pub(super) fn nearest(&self, x: f64, z: f64) -> usize {
        let turns = (approx_atan2(z, x) - self.phi0) * (self.n as f64 / TAU);
        (turns.round() as i64).rem_euclid(self.n as i64) as usize
    }
}

/// `atan2(y, x)` to within 1e-5 rad: a polynomial for the octant, about a tenth of the C
/// library's cost.
#[inline]
fn approx_atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if hi == 0.0 {
        return 0.0;
    }
    let a = lo / hi;
    let s = a * a;
    let mut r = a
        * (0.999_977_26
            + s * (-0.332_623_47 + s * (0.193_543_46 + s * (-0.116_432_87 + s * (0.052_653_32 + s * -0.011_721_20)))));
    if ay > ax {
        r = std::f64::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = std::f64::consts::PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// Wraps an angle into `[-pi, pi]`.
#[inline]
pub(super) fn wrap_angle(a: f64) -> f64 {
    a - TAU * (a / TAU).round()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::test_support::*;
    use crate::walls::{
        Drum, DrumPose, WALL_END_YL, WALL_SHELL, WallContacts, lifter_index, lifter_wall_id, to_lab_frame,
    };
    use glam::DVec3;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn lifter_top_face_one_contact() {
        let drum = lab_drum();
        let r = 0.0125;
        let delta = 0.0007;
        // on the top face of lifter 0 (+x), also off the centre line, up to the corner
        for st in [0.0, 0.002, -0.0049, 0.005] {
            let p = DVec3::new(R - H - r + delta, 0.1, st);
            let out = query(&drum, p, r, 0.0, 5.744);
            assert_eq!(out.len(), 1, "{out:?}");
            let c = out.as_slice()[0];
            assert_eq!(c.wall_id, 10);
            assert!(close(c.overlap_m, delta, 1e-12));
            assert!(vclose(c.normal, DVec3::new(-1.0, 0.0, 0.0), 1e-12));
            assert!(vclose(c.contact_point, DVec3::new(R - H, 0.1, st), 1e-12));
        }
        // lifter 2 (at +z, 90 degrees) with the drum turned: frame-invariant answer
        let theta = 0.4;
        let phi = FRAC_PI_2;
        let p_drum = local_to_drum(phi, R - H - r + delta, 0.001, 0.2);
        let out = query(&drum, to_lab_frame(p_drum, theta), r, theta, 5.744);
        assert_eq!(out.len(), 1);
        let c = out.as_slice()[0];
        assert_eq!(c.wall_id, 12);
        assert!(close(c.overlap_m, delta, 1e-12));
        assert!(vclose(c.normal, to_lab_frame(DVec3::new(0.0, 0.0, -1.0), theta), 1e-12));
        assert!(vclose(c.contact_point, to_lab_frame(local_to_drum(phi, R - H, 0.001, 0.2), theta), 1e-12));
    }

    #[test]
    fn lifter_side_faces() {
        let drum = lab_drum();
        let r = 0.003;
        let delta = 0.0005;
        for sign in [1.0, -1.0] {
            // lifter 0: e_t = +z
            let p = DVec3::new(R - 0.5 * H, 0.15, sign * (HW + r - delta));
            let out = query(&drum, p, r, 0.0, 1.0);
            assert_eq!(out.len(), 1, "{out:?}");
            let c = out.as_slice()[0];
            assert_eq!(c.wall_id, 10);
            assert!(close(c.overlap_m, delta, 1e-12));
            assert!(vclose(c.normal, DVec3::new(0.0, 0.0, sign), 1e-12));
            assert!(vclose(c.contact_point, DVec3::new(R - 0.5 * H, 0.15, sign * HW), 1e-12));
        }
        // lifter 4 at -x: e_t = (-sin pi, cos pi) = -z
        let p = local_to_drum(PI, R - 0.5 * H, HW + r - delta, 0.15);
        let c = query(&drum, p, r, 0.0, 1.0).as_slice()[0];
        assert_eq!(c.wall_id, 14);
        assert!(close(c.overlap_m, delta, 1e-12));
        assert!(vclose(c.normal, DVec3::new(0.0, 0.0, -1.0), 1e-12));
    }

    #[test]
    fn lifter_corner_normal_along_corner_to_centre() {
        let drum = lab_drum();
        let r = 0.0125;
        let delta = 0.0004;
        let corner = (R - H, HW);
        for ang in [0.1_f64, 0.5, 1.0, 1.4] {
            // direction from the corner, between the top normal (-1, 0) and the side normal (0, 1)
            let u = (-ang.cos(), ang.sin());
            let sr = corner.0 + (r - delta) * u.0;
            let st = corner.1 + (r - delta) * u.1;
            let p = DVec3::new(sr, 0.15, st);
            let out = query(&drum, p, r, 0.0, 1.0);
            let lift: Vec<_> = out.iter().filter(|c| c.wall_id == 10).collect();
            assert_eq!(lift.len(), 1);
            let c = lift[0];
            assert!(close(c.overlap_m, delta, 1e-12));
            assert!(vclose(c.normal, DVec3::new(u.0, 0.0, u.1), 1e-12));
            assert!(vclose(c.contact_point, DVec3::new(corner.0, 0.15, corner.1), 1e-12));
        }
    }

    #[test]
    fn rounded_corner_is_continuous_and_single() {
        // sweep a sphere at constant clearance around the top face, the corner and the side face
        let drum = lab_drum();
        let r = 0.004;
        let gap = r - 0.0003;
        let mut prev: Option<DVec3> = None;
        for i in 0..=200 {
            let s = i as f64 / 200.0;
            // path: along the top (st from 0 to HW), around the corner (quarter circle), down the side
            let (sr, st) = if s < 1.0 / 3.0 {
                (R - H - gap, 3.0 * s * HW)
            } else if s < 2.0 / 3.0 {
                let a = (3.0 * s - 1.0) * FRAC_PI_2;
                (R - H - gap * a.cos(), HW + gap * a.sin())
            } else {
                (R - H + (3.0 * s - 2.0) * 0.004, HW + gap)
            };
            let out = query(&drum, DVec3::new(sr, 0.1, st), r, 0.0, 1.0);
            let lift: Vec<_> = out.iter().filter(|c| c.wall_id == 10).collect();
            assert_eq!(lift.len(), 1, "s = {s}");
            assert!(close(lift[0].overlap_m, 0.0003, 1e-12));
            if let Some(n) = prev {
                assert!((lift[0].normal - n).length() < 0.05, "normal jumps at s = {s}");
            }
            prev = Some(lift[0].normal);
        }
    }

    #[test]
    fn lifter_k_at_2pi_k_over_n_rotates_with_theta() {
        let drum = lab_drum();
        let n = drum.lifters.len();
        assert_eq!(n, 8);
        for theta in [0.0, 0.5, 3.0] {
            for k in 0..n {
                let phi = TAU * k as f64 / n as f64;
                assert!(close(drum.lifters[k].angle_rad, phi, 1e-15));
                let p_drum = local_to_drum(phi, R - H - 0.0125 + 0.0001, 0.0, 0.15);
                let out = query(&drum, to_lab_frame(p_drum, theta), 0.0125, theta, 1.0);
                assert_eq!(out.len(), 1);
                let c = out.as_slice()[0];
                assert_eq!(c.wall_id, lifter_wall_id(k));
                assert_eq!(lifter_index(c.wall_id), Some(k));
                // the lab angle of the bar's top is phi - theta
                let lab_angle = c.contact_point.z.atan2(c.contact_point.x);
                assert!(wrap_angle(lab_angle - (phi - theta)).abs() < 1e-12);
                assert!(close(c.contact_point.x.hypot(c.contact_point.z), R - H, 1e-12));
            }
        }
        assert_eq!(lifter_index(WALL_SHELL), None);
        assert_eq!(lifter_index(WALL_END_YL), None);
    }

    #[test]
    fn trapezoid_side_face() {
        let alpha = 60.0_f64;
        let bar = LifterBar { height_m: H, top_width_m: 0.01, face_angle_deg: alpha };
        let drum = Drum::with_lifters(0.30, 0.30, 6, bar).unwrap();
        let (s, c) = alpha.to_radians().sin_cos();
        // a point on the side face halfway down, and a sphere off it along the face normal
        let t = 0.5 * H / s;
        let face = (R - H + t * s, HW + t * c);
        let n = (-c, s);
        let r = 0.003;
        let delta = 0.0004;
        let p = DVec3::new(face.0 + (r - delta) * n.0, 0.1, face.1 + (r - delta) * n.1);
        let out = query(&drum, p, r, 0.0, 1.0);
        let hit = out.get_by_wall(10).unwrap();
        assert!(close(hit.overlap_m, delta, 1e-12));
        assert!(vclose(hit.normal, DVec3::new(n.0, 0.0, n.1), 1e-12));
        assert!(vclose(hit.contact_point, DVec3::new(face.0, 0.1, face.1), 1e-12));
        assert!(drum.lifter_area_m2() > 0.0);
    }

    #[test]
    fn the_approximate_angle_is_within_1e_5_rad() {
        let mut worst = 0.0_f64;
        for k in 0..100_000 {
            let a = TAU * k as f64 / 100_000.0 - PI + 1e-7;
            let (x, y) = (0.13 * a.cos(), 0.13 * a.sin());
            worst = worst.max(wrap_angle(approx_atan2(y, x) - y.atan2(x)).abs());
        }
        assert!(worst < 1e-5, "{worst}");
        assert_eq!(approx_atan2(0.0, 0.0), 0.0);
    }

    /// The bar nearest in angle (prepared drums with equally spaced bars) gives the contacts of
    /// the loop over all bars, bit for bit, and the lookup is on for the mills' balls.
    #[test]
    fn the_nearest_bar_lookup_gives_the_contacts_of_all_bars() {
        let drums = [
            lab_drum(),
            Drum::with_lifters(0.30, 0.30, 6, LifterBar { height_m: 0.02, top_width_m: 0.01, face_angle_deg: 60.0 })
                .unwrap(),
            Drum::with_square_lifters(0.15, 0.06, 6, 0.006, 0.006).unwrap(),
            Drum::with_square_lifters(0.9, 0.3, 24, 0.05, 0.05).unwrap(),
            Drum::with_square_lifters(0.3, 0.3, 3, 0.01, 0.01).unwrap(),
        ];
        let mut s = 12345u64;
        let mut u = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut fast = 0;
        for drum in &drums {
            let prep = drum.prepare();
            let sector = prep.sector.expect("equally spaced bars");
            let r_big = drum.radius_m;
            for _ in 0..20000 {
                let radius = 0.002 + 0.03 * u();
                let rr = r_big - 0.06 * u();
                let ang = TAU * u();
                let p_drum = DVec3::new(rr * ang.cos(), drum.length_m * u(), rr * ang.sin());
                let pose = DrumPose::new(TAU * u(), 5.0 * (u() - 0.5));
                let p_lab = pose.to_lab(p_drum);
                let (mut all, mut near) = (WallContacts::new(), WallContacts::new());
                drum.add_contacts(p_lab, radius, &pose, &mut all);
                drum.add_contacts_prepared(p_lab, radius, &pose, &prep, &mut near);
                assert_eq!(all.as_slice(), near.as_slice(), "at {p_drum:?}, radius {radius}");
                fast += usize::from(radius <= sector.max_radius_m);
            }
        }
        assert!(fast > 20000, "{fast} queries took the lookup");
        // The lab mill's 12.5 mm balls and the small mill's 7.5 mm ones take it.
        assert!(drums[0].prepare().sector.unwrap().max_radius_m > 0.0125);
        assert!(drums[2].prepare().sector.unwrap().max_radius_m > 0.0075);
        // Unequally spaced bars: the loop over all.
        let mut odd = lab_drum();
        odd.lifters[3].angle_rad += 0.1;
        assert!(odd.prepare().sector.is_none());
    }
}
