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

use std::f64::consts::{PI, TAU};

use comminute_core::CoreError;
use comminute_core::error::{in_range, positive};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::Result;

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
struct BarGeom {
    a: f64,
    hw: f64,
    d: (f64, f64),
    n_side: (f64, f64),
    side_len: f64,
    c: f64,
    hf: f64,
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
    fn geom(&self, shell_radius_m: f64) -> BarGeom {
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
struct LocalHit {
    dist: f64,
    n: (f64, f64),
    cp: (f64, f64),
}

/// Closest point on the exposed boundary of bar `g` to the local point `(sr, st)` with `st >= 0`.
#[inline]
fn bar_closest(g: &BarGeom, sr: f64, st: f64) -> Option<LocalHit> {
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

    #[inline(always)]
    fn add_contacts_with(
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
    fn max_lifter_height(&self) -> f64 {
        self.lifters.iter().fold(0.0, |m, l| f64::max(m, l.bar.height_m))
    }
}

/// A lifter's placement (sine and cosine of its angle) and its local geometry.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LifterFrame {
    sin: f64,
    cos: f64,
    geom: BarGeom,
    /// Largest |s_t| of the bar's cross-section (its top corners or its feet).
    reach_t: f64,
}

impl LifterFrame {
    #[inline]
    fn new(l: &Lifter, shell_radius_m: f64) -> Self {
        let (sin, cos) = l.angle_rad.sin_cos();
        let geom = l.bar.geom(shell_radius_m);
        Self { sin, cos, geom, reach_t: geom.hw.max(geom.hf) }
    }
}

/// The bars of one contact query: the tallest bar's height, the nearest-bar lookup when it
/// applies to the sphere, and each bar's placement.
struct Bars<'a, F> {
    max_height: f64,
    sector: Option<&'a LifterSector>,
    frame: F,
}

/// A drum's lifters prepared once for many contact queries (see [`Drum::prepare`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct PreparedLifters {
    frames: Vec<LifterFrame>,
    max_height: f64,
    sector: Option<LifterSector>,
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
    max_radius_m: f64,
}

impl LifterSector {
    /// The sector lookup for `lifters` (bar `k` at `phi0 + 2 pi k / N` within 1e-9 rad), or
    /// `None`. A sphere of radius `r` in the lifters' annulus (its centre beyond
    /// `R - h_max - r` from the axis) is at least `pi / N` from every bar but the nearest, so
    /// `s_t >= (R - h_max - r) sin(pi / N)` there: the bar cannot touch it when that exceeds the
    /// bar's reach plus `r` (with margins far above rounding), and cannot cover the shell under
    /// it when its footprint's half-angle is below `pi / N`. Bars beyond a quarter turn never
    /// touch (the sphere is on the other side of the axis).
    fn new(lifters: &[Lifter], frames: &[LifterFrame], shell_radius_m: f64, max_height: f64) -> Option<Self> {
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
    fn nearest(&self, x: f64, z: f64) -> usize {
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
fn wrap_angle(a: f64) -> f64 {
    a - TAU * (a / TAU).round()
}

/// An infinite plane wall: particles live on the side the unit `normal` points to.
///
/// Its contacts carry the wall id the caller passes (choose ids clear of the drum's, e.g.
/// `1000 + index`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// A point on the plane at world time 0 (m, lab frame); at time `t` the plane passes through
    /// `point + velocity t`.
    pub point: DVec3,
    /// Unit normal, pointing into the half-space where particles live.
    pub normal: DVec3,
    /// Translation velocity of the plane (m/s), zero for a fixed wall.
    pub velocity: DVec3,
}

impl Plane {
    /// A fixed plane through `point` with normal `normal` (normalised here; it must be non-zero).
    pub fn new(point: DVec3, normal: DVec3) -> Result<Self> {
        let len = normal.length();
        positive("plane normal length", len)?;
        if !point.is_finite() {
            return Err(CoreError::NotFinite { what: "plane point".to_string(), value: f64::NAN }.into());
        }
        Ok(Self { point, normal: normal / len, velocity: DVec3::ZERO })
    }

    /// The same plane translating at `velocity` (m/s).
    pub fn with_velocity(mut self, velocity: DVec3) -> Self {
        self.velocity = velocity;
        self
    }

    /// The plane's point at world time `time_s` (s): `point + velocity time_s` (`point` itself
    /// for a fixed plane, bit for bit).
    #[inline]
    pub fn point_at(&self, time_s: f64) -> DVec3 {
        self.point + self.velocity * time_s
    }

    /// Signed distance (m) from `p` to the plane at world time `time_s`, positive on the
    /// particles' side.
    #[inline]
    pub fn signed_distance(&self, p: DVec3, time_s: f64) -> f64 {
        (p - self.point_at(time_s)).dot(self.normal)
    }

    /// The sphere's contact with the plane at world time `time_s`, if it overlaps, reported as
    /// wall `wall_id`.
    #[inline]
    pub fn contact(&self, p: DVec3, radius: f64, wall_id: u32, time_s: f64) -> Option<WallContact> {
        let d = self.signed_distance(p, time_s);
        (d < radius).then(|| WallContact {
            wall_id,
            overlap_m: radius - d,
            normal: self.normal,
            contact_point: p - d * self.normal,
            wall_velocity: self.velocity,
        })
    }

    /// Appends the sphere's contact with the plane at world time `time_s` (zero or one, as wall
    /// `wall_id`) to `out`, which is not cleared, so it composes after [`Drum::contacts`].
    #[inline]
    pub fn contacts(&self, p: DVec3, radius: f64, wall_id: u32, time_s: f64, out: &mut WallContacts) {
        if let Some(c) = self.contact(p, radius, wall_id, time_s) {
            out.push(c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    const R: f64 = 0.15;
    const L: f64 = 0.30;
    const H: f64 = 0.010;
    const HW: f64 = 0.005;

    fn lab_drum() -> Drum {
        Drum::with_square_lifters(0.30, 0.30, 8, 0.010, 0.010).unwrap()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn vclose(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).length() <= tol
    }

    /// Drum-frame point from lifter-k local coordinates (s_r, s_t).
    fn local_to_drum(phi: f64, sr: f64, st: f64, y: f64) -> DVec3 {
        DVec3::new(sr * phi.cos() - st * phi.sin(), y, sr * phi.sin() + st * phi.cos())
    }

    fn query(drum: &Drum, p_lab: DVec3, r: f64, theta: f64, omega: f64) -> WallContacts {
        let mut out = WallContacts::new();
        drum.contacts(p_lab, r, theta, omega, &mut out);
        out
    }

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
    fn plane_contact() {
        let plane = Plane::new(DVec3::new(0.0, 0.0, -0.1), DVec3::new(0.0, 0.0, 2.0)).unwrap();
        assert!(vclose(plane.normal, DVec3::Z, 0.0));
        let mut out = WallContacts::new();
        plane.contacts(DVec3::new(0.3, 0.2, -0.095), 0.01, 1000, 0.0, &mut out);
        assert_eq!(out.len(), 1);
        let c = out.as_slice()[0];
        assert_eq!(c.wall_id, 1000);
        assert!(close(c.overlap_m, 0.005, 1e-15));
        assert!(vclose(c.normal, DVec3::Z, 0.0));
        assert!(vclose(c.contact_point, DVec3::new(0.3, 0.2, -0.1), 1e-15));
        assert_eq!(c.wall_velocity, DVec3::ZERO);
        assert!(plane.contact(DVec3::new(0.3, 0.2, 0.0), 0.01, 1000, 0.0).is_none());
        let moving = plane.with_velocity(DVec3::new(0.0, 0.0, 1.5));
        assert_eq!(moving.contact(DVec3::new(0.0, 0.0, -0.1), 0.01, 1, 0.0).unwrap().wall_velocity.z, 1.5);
        // It moves: 0.1 s later it has risen 0.15 m, to z = 0.05, and overlaps a sphere there.
        assert!(moving.contact(DVec3::new(0.0, 0.0, 0.055), 0.01, 1, 0.0).is_none());
        let c = moving.contact(DVec3::new(0.0, 0.0, 0.055), 0.01, 1, 0.1).unwrap();
        assert!(close(c.overlap_m, 0.005, 1e-14) && close(c.contact_point.z, 0.05, 1e-14), "{c:?}");
        assert_eq!(plane.point_at(3.0), plane.point, "a fixed plane stays, bit for bit");
        assert!(Plane::new(DVec3::ZERO, DVec3::ZERO).is_err());
        // appended after a drum's contacts (Drum::contacts clears, Plane::contacts appends)
        let drum = Drum::smooth(0.3, 0.3).unwrap();
        let p = DVec3::new(0.0, 0.15, -0.145);
        drum.contacts_with_pose(p, 0.01, &DrumPose::new(0.0, 1.0), &mut out);
        Plane::new(DVec3::new(0.0, 0.0, -0.14), DVec3::Z).unwrap().contacts(p, 0.01, 1001, 0.0, &mut out);
        assert_eq!(out.len(), 2);
        assert!(out.get_by_wall(WALL_SHELL).is_some() && out.get_by_wall(1001).is_some());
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

    /// Reference: signed distance from local (sr, st >= 0) to the exposed boundary of a bar, by
    /// brute force over its segments; `None` where the nearest exposed point is a foot.
    fn reference_bar_distance(g: &BarGeom, sr: f64, st: f64) -> Option<f64> {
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
