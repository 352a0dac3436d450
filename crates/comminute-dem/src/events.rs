//! Collision events (MODELS.md M-39) and the statistics made from them.

use serde::{Deserialize, Serialize};

/// The type of a collision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CollisionKind {
    /// Two balls.
    BallBall,
    /// A ball and the shell, a lifter, an end plate or another wall.
    BallWall,
}

/// One collision event: a contact from first touch to separation, however long it lasts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CollisionEvent {
    /// Ball-ball or ball-wall.
    pub kind: CollisionKind,
    /// First particle.
    pub i: u32,
    /// Second particle, or the wall index for ball-wall events.
    pub j: u32,
    /// Time of first touch (s).
    pub t_start_s: f64,
    /// Time of separation (s): the event counts in the window in which it ends.
    pub t_end_s: f64,
    /// Energy dissipated by the normal damping force over the contact (J).
    pub e_normal_j: f64,
    /// Energy dissipated by tangential damping and sliding friction over the contact (J).
    pub e_tangential_j: f64,
    /// Largest overlap reached (m).
    pub max_overlap_m: f64,
    /// Normal approach speed at first touch (m/s).
    pub impact_speed_m_s: f64,
    /// Work of the normal contact force (elastic plus damping) over the loading phases of the
    /// contact, while the overlap grows (J): the impact energy the two bodies receive, to be
    /// split between them by their compliances ([`crate::contact::compliance_share`]). For a
    /// binary collision it is `1/2 m* v_n^2`.
    #[serde(default)]
    pub e_loading_j: f64,
}

impl CollisionEvent {
    /// The event with the particles named by their ids (`id[i]`; `id` empty: the indices are
    /// the ids) instead of their indices.
    pub(crate) fn with_ids(mut self, id: &[u32]) -> Self {
        if !id.is_empty() {
            self.i = id[self.i as usize];
            if self.kind == CollisionKind::BallBall {
                self.j = id[self.j as usize];
            }
        }
        self
    }
}
