//! Analytic walls of a tumbling mill (MODELS.md M-38): the rotating drum (concave cylindrical
//! shell, two end plates, lifter bars) and plain planes.
//!
//! # Frames and sign conventions
//!
//! * Lab frame: the mill axis is +y through the origin, gravity is along -z, the drum spans
//!   `y` in `[0, L]` (end plates at `y = 0` and `y = L`), as in `shared/benchmarks/liggghts`.
//! * Drum frame: fixed to the drum and rotated by `theta` about +y relative to the lab frame,
//!   right-handed: `p_lab = R_y(theta) p_drum` with `R_y` = `glam::DMat3::from_rotation_y`, i.e.
//!   `x_lab = cos(theta) x + sin(theta) z`, `z_lab = -sin(theta) x + cos(theta) z`. At `theta = 0` the
//!   two frames coincide (the frame in which `make_drum_stl.py` writes the STL).
//! * The drum turns at `omega` (rad/s) about +y: `omega_vec = (0, omega, 0)`, `theta(t) = omega t`,
//!   and the wall material at lab point `r` moves at `omega_vec x r = (omega z, 0, -omega x)`. This is
//!   LIGGGHTS' `fix move/mesh ... rotate origin 0 0 0 axis 0 1 0 period T` with `T > 0` in
//!   `in.run` (mesh velocity `omegaVec x rPA`, `omegaVec = axis * 2 pi / T`): with `omega > 0` the
//!   side at +x moves down (-z) and the side at -x moves up, so the charge is lifted on the -x side.
//! * Angles in the drum cross-section are measured in the x-z plane from +x towards +z, like
//!   `make_drum_stl.py` (`er = (cos phi, sin phi)` in `(x, z)`). A drum-frame angle `phi` is seen in
//!   the lab frame at `phi - theta` (the right-handed turn about +y takes +x towards -z).
//! * Torque about the axis: [`axial_torque`] returns `(r x F)_y` for a force `F` acting on the wall
//!   at `r`. LIGGGHTS' `f_drum[5]` is the same quantity summed over the mesh, and the mill draws the
//!   power `P = -T_y omega` ([`shaft_power_w`]), positive when the charge resists the rotation.
//!
//! # Wall ids
//!
//! [`WALL_SHELL`] = 0 the shell `r = R`; [`WALL_END_Y0`] = 1 the end plate `y = 0`;
//! [`WALL_END_YL`] = 2 the end plate `y = L`; [`WALL_LIFTER_BASE`] + k = 10 + k lifter `k` (its
//! index in [`Drum::lifters`]). One query returns at most one contact per wall id, so the id is a
//! key for the tangential history of a ball-wall contact. [`Plane`] queries take their id as an
//! argument (use 1000 and up).
//!
//! # Geometry
//!
//! A lifter bar is a convex polygon in the drum cross-section (x-z plane) extruded along the whole
//! axis. In the bar's own coordinates (`s_r` radial along the bar axis, `s_t` tangential) its top
//! face is the line `s_r = R - h`, `|s_t| <= w/2`, and its two side faces leave the top corners at
//! the face angle `alpha` to the shell tangent (90 degrees: parallel sides, a square or rectangular
//! bar exactly as in `make_drum_stl.py`; below 90: a trapezoid whose base is wider than its top by
//! `2 h cot(alpha)`), running down to their feet on the circle `r = R`. The closest point on that
//! boundary gives one contact per bar: a flat face gives one contact with the face normal, the two
//! convex top corners are rounded (the normal lies along the corner-to-centre line), and there is
//! no double counting at the top/side edge. The feet are concave corners with the shell: the shell
//! contact covers them and the bar gives none there. The shell is the concave cylinder `r = R`,
//! except under a bar's footprint (between its two feet), where it is covered by the bar and gives
//! no contact. End plates are planes. A sphere pressing into a concave corner (lifter side and
//! shell, shell and end plate, lifter and end plate) gets one contact from each wall, as from a
//! triangle mesh.
//!
//! A sphere whose centre has gone inside a bar is pushed out through the nearest top or side face
//! (its overlap then exceeds its radius); the contact point is then the projection of the centre on
//! that face's plane. In all cases `centre = contact_point + (radius - overlap) * normal`.
//!
//! # Files
//!
//! This module holds what all walls share: the wall ids, the frames and the torque of the drum,
//! the contact type [`WallContact`] and its fixed list [`WallContacts`], and the contact queries
//! of the drum ([`Drum::contacts`] and the prepared query the world's force loop calls). The
//! walls themselves live in one file each, re-exported here: `drum` the drum ([`Drum`]: shell,
//! end plates, dimensions, validation, and the query's body), `lifters` the lifter bars
//! ([`LifterBar`], [`Lifter`], their closest-point geometry and the per-drum preparation with
//! the nearest-bar lookup), `planes` the plane walls ([`Plane`]).

use glam::DVec3;
use serde::{Deserialize, Serialize};

mod drum;
mod lifters;
mod planes;

pub use drum::Drum;
pub(crate) use lifters::PreparedLifters;
use lifters::{Bars, LifterFrame, LifterSector};
pub use lifters::{Lifter, LifterBar};
pub use planes::Plane;

/// Wall id of the cylindrical shell.
pub const WALL_SHELL: u32 = 0;
/// Wall id of the end plate at `y = 0` (normal +y).
pub const WALL_END_Y0: u32 = 1;
/// Wall id of the end plate at `y = L` (normal -y).
pub const WALL_END_YL: u32 = 2;
/// Wall id of lifter 0; lifter `k` has `WALL_LIFTER_BASE + k`.
pub const WALL_LIFTER_BASE: u32 = 10;

/// Wall id of lifter `k`.
#[inline]
pub const fn lifter_wall_id(k: usize) -> u32 {
    WALL_LIFTER_BASE + k as u32
}

/// The lifter index of a drum wall id (as returned by [`Drum::contacts`]), `None` for the shell
/// and the end plates. Ids handed to [`Plane`] queries are not drum ids.
#[inline]
pub const fn lifter_index(wall_id: u32) -> Option<usize> {
    if wall_id >= WALL_LIFTER_BASE { Some((wall_id - WALL_LIFTER_BASE) as usize) } else { None }
}

/// Rotates a lab-frame point (or vector) into the drum frame, the drum being turned by `theta`
/// (rad) about +y (right-handed) relative to the lab.
#[inline]
pub fn to_drum_frame(p_lab: DVec3, theta: f64) -> DVec3 {
    DrumPose::new(theta, 0.0).to_drum(p_lab)
}

/// Rotates a drum-frame point (or vector) into the lab frame: the inverse of [`to_drum_frame`].
#[inline]
pub fn to_lab_frame(p_drum: DVec3, theta: f64) -> DVec3 {
    DrumPose::new(theta, 0.0).to_lab(p_drum)
}

/// Lab velocity of the drum material at the lab point `p_lab`: `(0, omega, 0) x p_lab`.
#[inline]
pub fn drum_wall_velocity(p_lab: DVec3, omega: f64) -> DVec3 {
    DVec3::new(omega * p_lab.z, 0.0, -omega * p_lab.x)
}

/// Torque about the mill axis (+y through the origin) of the force `force_on_wall` acting on the
/// wall at `contact_point`: the y component of `contact_point x force_on_wall` (N m).
#[inline]
pub fn axial_torque(contact_point: DVec3, force_on_wall: DVec3) -> f64 {
    contact_point.z * force_on_wall.x - contact_point.x * force_on_wall.z
}

/// Power drawn by the mill (W) from the total axial torque on the drum walls (N m, as summed by
/// [`axial_torque`]) and the drum speed `omega` (rad/s about +y): `-torque_y * omega`, the
/// convention of the LIGGGHTS reference (`v_P = -f_drum[5] * omega`).
#[inline]
pub fn shaft_power_w(torque_y_on_walls: f64, omega: f64) -> f64 {
    -torque_y_on_walls * omega
}

/// The drum's rotation angle and speed, with the angle's cosine and sine computed once: build one
/// per time step and pass it to [`Drum::contacts_with_pose`] to save a `sin_cos` per query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrumPose {
    theta: f64,
    omega: f64,
    cos: f64,
    sin: f64,
}

impl DrumPose {
    /// Pose at angle `theta` (rad, drum frame relative to the lab, right-handed about +y) turning
    /// at `omega` (rad/s about +y).
    #[inline]
    pub fn new(theta: f64, omega: f64) -> Self {
        let (sin, cos) = theta.sin_cos();
        Self { theta, omega, cos, sin }
    }

    /// Rotation angle (rad).
    #[inline]
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// Angular speed (rad/s about +y).
    #[inline]
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// Lab frame to drum frame.
    #[inline]
    pub fn to_drum(&self, p_lab: DVec3) -> DVec3 {
        DVec3::new(self.cos * p_lab.x - self.sin * p_lab.z, p_lab.y, self.sin * p_lab.x + self.cos * p_lab.z)
    }

    /// Drum frame to lab frame.
    #[inline]
    pub fn to_lab(&self, p_drum: DVec3) -> DVec3 {
        DVec3::new(self.cos * p_drum.x + self.sin * p_drum.z, p_drum.y, -self.sin * p_drum.x + self.cos * p_drum.z)
    }

    /// Lab velocity of the drum material at the lab point `p_lab` (`omega_vec x p_lab`).
    #[inline]
    pub fn wall_velocity(&self, p_lab: DVec3) -> DVec3 {
        drum_wall_velocity(p_lab, self.omega)
    }
}

/// One contact between a sphere and a wall.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WallContact {
    /// Which wall: [`WALL_SHELL`] 0, [`WALL_END_Y0`] 1, [`WALL_END_YL`] 2, `10 + k` lifter `k`, or
    /// the id given to a [`Plane`] query. Unique within one drum query.
    pub wall_id: u32,
    /// Overlap (m), > 0: the sphere's radius minus the signed distance from its centre to the wall
    /// surface.
    pub overlap_m: f64,
    /// Unit normal in the lab frame, pointing from the wall into the particle.
    pub normal: DVec3,
    /// Contact point on the wall surface, lab frame (m). The centre is
    /// `contact_point + (radius - overlap_m) * normal`.
    pub contact_point: DVec3,
    /// Lab velocity of the wall material at the contact point (m/s): `(0, omega, 0) x contact_point`
    /// for the drum, the translation velocity for a plane.
    pub wall_velocity: DVec3,
}

impl WallContact {
    const EMPTY: WallContact = WallContact {
        wall_id: 0,
        overlap_m: 0.0,
        normal: DVec3::ZERO,
        contact_point: DVec3::ZERO,
        wall_velocity: DVec3::ZERO,
    };
}

/// A fixed-capacity list of wall contacts filled by a query without allocating.
///
/// When more than [`WallContacts::CAPACITY`] contacts arise (not possible for a valid drum and one
/// ball smaller than the bars' spacing), the deepest ones are kept and [`WallContacts::dropped`]
/// counts the others.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContacts {
    items: [WallContact; WallContacts::CAPACITY],
    len: usize,
    dropped: u32,
}

impl Default for WallContacts {
    fn default() -> Self {
        Self::new()
    }
}

impl WallContacts {
    /// Maximum number of contacts held.
    pub const CAPACITY: usize = 8;

    /// An empty list.
    pub const fn new() -> Self {
        Self { items: [WallContact::EMPTY; Self::CAPACITY], len: 0, dropped: 0 }
    }

    /// Empties the list (and resets the dropped count).
    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }

    /// Number of contacts held.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no contacts.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// How many contacts were left out since the last [`clear`](Self::clear) because the list was
    /// full.
    #[inline]
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// The contacts held.
    #[inline]
    pub fn as_slice(&self) -> &[WallContact] {
        &self.items[..self.len]
    }

    /// Iterator over the contacts held.
    #[inline]
    pub fn iter(&self) -> std::slice::Iter<'_, WallContact> {
        self.as_slice().iter()
    }

    /// The contact with wall `wall_id`, if any.
    #[inline]
    pub fn get_by_wall(&self, wall_id: u32) -> Option<&WallContact> {
        self.iter().find(|c| c.wall_id == wall_id)
    }

    /// Adds a contact. When the list is full, the new contact replaces the shallowest one if it is
    /// deeper; returns whether it was stored.
    #[inline]
    pub fn push(&mut self, contact: WallContact) -> bool {
        if self.len < Self::CAPACITY {
            self.items[self.len] = contact;
            self.len += 1;
            return true;
        }
        self.dropped += 1;
        let (mut k, mut min) = (0, f64::INFINITY);
        for (i, c) in self.items.iter().enumerate() {
            if c.overlap_m < min {
                (k, min) = (i, c.overlap_m);
            }
        }
        if contact.overlap_m > min {
            self.items[k] = contact;
            true
        } else {
            false
        }
    }
}

impl<'a> IntoIterator for &'a WallContacts {
    type Item = &'a WallContact;
    type IntoIter = std::slice::Iter<'a, WallContact>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// The contact queries of the drum (its walls are in the files `drum` and `lifters`).
impl Drum {
    /// Contacts of a sphere (centre `p_lab`, `radius` m) with the drum's walls when the drum is at
    /// angle `theta` (rad about +y) turning at `omega` (rad/s about +y). Clears `out` and fills it
    /// (lab frame). See [`Drum::contacts_with_pose`] to reuse the angle's `sin_cos` over many
    /// queries.
    #[inline]
    pub fn contacts(&self, p_lab: DVec3, radius: f64, theta: f64, omega: f64, out: &mut WallContacts) {
        self.contacts_with_pose(p_lab, radius, &DrumPose::new(theta, omega), out);
    }

    /// [`Drum::contacts`] with a precomputed pose. Clears `out`.
    #[inline]
    pub fn contacts_with_pose(&self, p_lab: DVec3, radius: f64, pose: &DrumPose, out: &mut WallContacts) {
        out.clear();
        self.add_contacts(p_lab, radius, pose, out);
    }

    /// Appends the sphere's contacts with the drum's walls to `out` (not cleared); none when the
    /// drum has no analytic walls ([`Drum::without_walls`]).
    pub fn add_contacts(&self, p_lab: DVec3, radius: f64, pose: &DrumPose, out: &mut WallContacts) {
        let r = self.radius_m;
        let bars = Bars {
            max_height: self.max_lifter_height(),
            sector: None,
            frame: |k| LifterFrame::new(&self.lifters[k], r),
        };
        self.add_contacts_with(p_lab, radius, pose, out, bars);
    }

    /// Whether a sphere of radius `reach` (m) centred at `p_lab` cannot touch any wall of the
    /// drum, whatever its angle: it lies inside the cylinder the lifter tops sweep (the shell
    /// radius less the tallest bar) and, with end plates, clear of both. A drum without
    /// analytic walls touches nothing.
    #[inline]
    pub(crate) fn clear_of_walls(&self, p_lab: DVec3, reach: f64) -> bool {
        if !self.analytic_walls {
            return true;
        }
        let inner = self.radius_m - self.max_lifter_height() - reach;
        let radial = inner > 0.0 && p_lab.x * p_lab.x + p_lab.z * p_lab.z < inner * inner;
        radial && (!self.end_plates || (p_lab.y > reach && self.length_m - p_lab.y > reach))
    }

    /// The lifters' placements and geometries computed once, for many queries
    /// ([`Drum::add_contacts_prepared`]).
    pub(crate) fn prepare(&self) -> PreparedLifters {
        let r = self.radius_m;
        let frames: Vec<LifterFrame> = self.lifters.iter().map(|l| LifterFrame::new(l, r)).collect();
        let max_height = self.max_lifter_height();
        PreparedLifters { sector: LifterSector::new(&self.lifters, &frames, r, max_height), frames, max_height }
    }

    /// [`Drum::add_contacts`] with the lifters prepared by [`Drum::prepare`] on this drum (the same
    /// contacts, bit for bit, without the per-query trigonometry).
    #[inline]
    pub(crate) fn add_contacts_prepared(
        &self,
        p_lab: DVec3,
        radius: f64,
        pose: &DrumPose,
        prepared: &PreparedLifters,
        out: &mut WallContacts,
    ) {
        debug_assert_eq!(prepared.frames.len(), self.lifters.len());
        let bars = Bars {
            max_height: prepared.max_height,
            sector: prepared.sector.as_ref().filter(|s| radius <= s.max_radius_m),
            frame: |k| prepared.frames[k],
        };
        self.add_contacts_with(p_lab, radius, pose, out, bars);
    }
}

#[cfg(test)]
mod test_support {
    //! Helpers of the walls' tests: the lab drum's dimensions and queries.

    use super::lifters::BarGeom;
    use super::*;

    pub(super) const R: f64 = 0.15;
    pub(super) const L: f64 = 0.30;
    pub(super) const H: f64 = 0.010;
    pub(super) const HW: f64 = 0.005;

    pub(super) fn lab_drum() -> Drum {
        Drum::with_square_lifters(0.30, 0.30, 8, 0.010, 0.010).unwrap()
    }

    pub(super) fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    pub(super) fn vclose(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).length() <= tol
    }

    /// Drum-frame point from lifter-k local coordinates (s_r, s_t).
    pub(super) fn local_to_drum(phi: f64, sr: f64, st: f64, y: f64) -> DVec3 {
        DVec3::new(sr * phi.cos() - st * phi.sin(), y, sr * phi.sin() + st * phi.cos())
    }

    pub(super) fn query(drum: &Drum, p_lab: DVec3, r: f64, theta: f64, omega: f64) -> WallContacts {
        let mut out = WallContacts::new();
        drum.contacts(p_lab, r, theta, omega, &mut out);
        out
    }

    /// Reference: signed distance from local (sr, st >= 0) to the exposed boundary of a bar, by
    /// brute force over its segments; `None` where the nearest exposed point is a foot.
    pub(super) fn reference_bar_distance(g: &BarGeom, sr: f64, st: f64) -> Option<f64> {
        let seg = |p0: (f64, f64), p1: (f64, f64)| {
            let (dx, dy) = (p1.0 - p0.0, p1.1 - p0.1);
            let t = (((sr - p0.0) * dx + (st - p0.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            ((sr - p0.0 - t * dx).hypot(st - p0.1 - t * dy), t)
        };
        let top = seg((g.a, -g.hw), (g.a, g.hw)).0;
        let (side, t) = seg((g.a, g.hw), (g.c, g.hf));
        let inside = sr >= g.a && (sr - g.a) * g.n_side.0 + (st - g.hw) * g.n_side.1 <= 0.0;
        if inside {
            return None; // checked separately
        }
        if side < top && t >= 1.0 { None } else { Some(top.min(side)) }
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;
    use glam::DMat3;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn rotation_round_trip_and_matches_glam() {
        let p = DVec3::new(0.11, -0.03, 0.07);
        for theta in [0.0, 0.3, 2.0, -1.1, 7.5] {
            let d = to_drum_frame(p, theta);
            assert!(vclose(to_lab_frame(d, theta), p, 1e-15));
            assert!(vclose(to_lab_frame(p, theta), DMat3::from_rotation_y(theta) * p, 1e-15));
            assert!(close(d.y, p.y, 0.0));
        }
        // a quarter turn takes the drum's +x to the lab's -z
        assert!(vclose(to_lab_frame(DVec3::X, FRAC_PI_2), DVec3::NEG_Z, 1e-15));
    }

    #[test]
    fn wall_velocity_is_omega_cross_r() {
        let drum = lab_drum();
        let omega = 5.744;
        let omega_vec = DVec3::new(0.0, omega, 0.0);
        let theta = 1.234;
        let mut out = WallContacts::new();
        for i in 0..400 {
            let a = i as f64 * 0.0157;
            let p = DVec3::new((R - 0.01) * a.cos(), 0.004 + 0.0007 * i as f64, (R - 0.01) * a.sin());
            drum.contacts(p, 0.0125, theta, omega, &mut out);
            for c in &out {
                assert!(vclose(c.wall_velocity, omega_vec.cross(c.contact_point), 1e-12));
            }
        }
        // the velocity is the time derivative of the drum-fixed point's lab position
        let q = DVec3::new(0.12, 0.1, -0.05);
        let h = 1e-6;
        let v_fd = (to_lab_frame(q, omega * (theta + h)) - to_lab_frame(q, omega * (theta - h))) / (2.0 * h);
        let v = drum_wall_velocity(to_lab_frame(q, omega * theta), omega);
        assert!(vclose(v, v_fd, 1e-8));
    }

    #[test]
    fn axial_torque_and_power_sign() {
        // a ball pressing down (-z) on the wall at +x: torque +y, against omega < 0 ...
        let t = axial_torque(DVec3::new(0.15, 0.1, 0.0), DVec3::new(0.0, 0.0, -10.0));
        assert!(close(t, 1.5, 1e-15));
        let r = DVec3::new(0.05, 0.2, -0.13);
        let f = DVec3::new(3.0, -2.0, 7.0);
        assert!(close(axial_torque(r, f), r.cross(f).y, 1e-15));
        // ... and the charge on the rising (-x) side pushes down on it: it resists omega > 0
        let t = axial_torque(DVec3::new(-0.15, 0.1, 0.0), DVec3::new(0.0, 0.0, -10.0));
        assert!(t < 0.0 && shaft_power_w(t, 5.744) > 0.0);
    }

    #[test]
    fn contacts_capacity_keeps_deepest() {
        let mut out = WallContacts::new();
        for i in 0..10 {
            out.push(WallContact { wall_id: i, overlap_m: i as f64, ..Default::default() });
        }
        assert_eq!(out.len(), WallContacts::CAPACITY);
        assert_eq!(out.dropped(), 2);
        let mut ids: Vec<u32> = out.iter().map(|c| c.wall_id).collect();
        ids.sort();
        assert_eq!(ids, vec![2, 3, 4, 5, 6, 7, 8, 9]);
        out.clear();
        assert!(out.is_empty() && out.dropped() == 0);
    }
}
