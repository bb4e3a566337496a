//! Formations are entities; vehicles are related to theirs ([`MemberOf`], with the members
//! listed on the formation by bevy in [`FormationMembers`]) and fly a [`Slot`] in it.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::mpc::path::ReferencePath;

/// A formation: slot offsets relative to the leader and the leader's reference path.
#[derive(Component, Debug, Clone)]
pub struct Formation {
    /// Slot offsets \[m\]; slot 0 is the leader (zero).
    pub offsets: Vec<DVec3>,
    /// Leader reference.
    pub path: ReferencePath,
    /// The vehicle flying slot 0.
    pub leader: Entity,
    /// Its vehicle id.
    pub leader_id: u32,
    /// Index of the formation in the scenario.
    pub index: usize,
    /// Set when the formation lost its leader and re-forms: the time of the loss \[s\].
    pub reforming_since: Option<f64>,
}

impl Formation {
    /// The current offset of `slot` from the leader (NaN for a slot the formation lacks).
    pub fn slot_offset(&self, slot: usize) -> DVec3 {
        self.offsets.get(slot).copied().unwrap_or(DVec3::NAN)
    }
}

/// The formation a vehicle belongs to: a bevy relationship, so the formation's
/// [`FormationMembers`] lists its vehicles (kept by bevy when a vehicle leaves: `Lost` vehicles
/// have it removed). Immutable, as relationships are; the slot changes, so it is its own
/// component.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
#[relationship(relationship_target = FormationMembers)]
pub struct MemberOf {
    /// The formation entity.
    #[relationship]
    pub formation: Entity,
}

/// The vehicles of a formation, in the order they joined (bevy keeps it from [`MemberOf`]).
#[derive(Component, Debug, Default)]
#[relationship_target(relationship = MemberOf)]
pub struct FormationMembers(Vec<Entity>);

impl FormationMembers {
    /// The member vehicles.
    pub fn vehicles(&self) -> &[Entity] {
        &self.0
    }
}

/// The slot a vehicle flies in its formation (0 = leader); a new leader takes slot 0.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot(pub usize);
