//! Save and restore of the whole simulation ([`Restore`]).

use crate::env::Episode;
use crate::world::Sets;
use crate::PusherEnv;
use eatc_core::Restore;

/// A complete snapshot of a [`PusherEnv`]: every rapier structure (bodies,
/// colliders with the obstacles' current shapes, joints with their servo
/// targets, islands, broad phase, narrow phase with its contact manifolds and
/// warm-start impulses) plus the episode bookkeeping. Restoring it continues
/// bit-identically.
#[derive(Clone)]
pub struct PusherState {
    pub(crate) sets: Sets,
    pub(crate) ep: Episode,
}

impl std::fmt::Debug for PusherState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PusherState")
            .field("task", &self.ep.task_ref)
            .field("steps", &self.ep.steps)
            .field("phase", &self.ep.phase)
            .finish_non_exhaustive()
    }
}

/// Equality of the observable simulation state: bookkeeping, every body's pose
/// and velocity, every collider's pose and bounding box (so obstacle shapes),
/// compared bitwise.
impl PartialEq for PusherState {
    fn eq(&self, other: &Self) -> bool {
        if self.ep != other.ep
            || self.sets.bodies.len() != other.sets.bodies.len()
            || self.sets.colliders.len() != other.sets.colliders.len()
        {
            return false;
        }
        let bodies =
            self.sets
                .bodies
                .iter()
                .zip(other.sets.bodies.iter())
                .all(|((ha, a), (hb, b))| {
                    ha == hb
                        && a.position() == b.position()
                        && a.linvel() == b.linvel()
                        && a.angvel().to_bits() == b.angvel().to_bits()
                });
        let colliders = self
            .sets
            .colliders
            .iter()
            .zip(other.sets.colliders.iter())
            .all(|((ha, a), (hb, b))| {
                ha == hb && a.position() == b.position() && a.compute_aabb() == b.compute_aabb()
            });
        bodies && colliders
    }
}

impl Restore for PusherEnv {
    type State = PusherState;

    fn save_state(&self) -> PusherState {
        PusherState {
            sets: self.world.sets.clone(),
            ep: self.ep.clone(),
        }
    }

    fn restore_state(&mut self, state: &PusherState) {
        self.world.sets = state.sets.clone();
        self.ep = state.ep.clone();
    }
}
