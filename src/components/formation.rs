//! Formations are entities; vehicles point at theirs.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::mpc::path::ReferencePath;

/// A formation: slot offsets relative to the leader and the leader's reference path.
#[derive(Component, Debug, Clone)]
pub struct Formation {
    /// Slot offsets [m]; slot 0 is the leader (zero).
    pub offsets: Vec<DVec3>,
    /// Leader reference.
    pub path: ReferencePath,
    /// The vehicle flying slot 0.
    pub leader: Entity,
    /// Its vehicle id.
    pub leader_id: u32,
    /// Index of the formation in the scenario.
    pub index: usize,
    /// Set when the formation lost its leader and re-forms: the time of the loss [s].
    pub reforming_since: Option<f64>,
}

impl Formation {
    /// The current offset of `slot` from the leader (NaN for a slot the formation lacks).
    pub fn slot_offset(&self, slot: usize) -> DVec3 {
        self.offsets.get(slot).copied().unwrap_or(DVec3::NAN)
    }
}

/// A vehicle's place in a formation.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemberOf {
    /// The formation entity.
    pub formation: Entity,
    /// Slot index (0 = leader).
    pub slot: usize,
}
