//! Plane walls ([`Plane`]): an infinite plane, fixed or translating, whose contact with a sphere
//! is reported under the wall id the caller gives.

use comminute_core::CoreError;
use comminute_core::error::positive;
use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{WallContact, WallContacts};
use crate::error::Result;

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
    /// `wall_id`) to `out`, which is not cleared, so it composes after [`crate::walls::Drum::contacts`].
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
    use crate::walls::test_support::*;
    use crate::walls::{Drum, DrumPose, WALL_SHELL};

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
}
