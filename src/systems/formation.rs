//! Formation bookkeeping around a lost leader: failover (an observer on [`Lost`]), the watch
//! for the shape coming back (read-only, a message), and the end of the re-formation (the
//! formation's one writer besides failover, in the `Events` set).

use bevy_ecs::prelude::*;

use crate::components::{Formation, FormationMembers, Lost, RigidBody, Slot, VehicleId};
use crate::resources::{SimClock, SwarmEvent, SwarmEventKind};

/// Followers within this distance of their slot \[m\]: the formation is back in shape.
const REFORMED_WITHIN_M: f64 = 0.25;

/// Leader failover, when a vehicle is marked [`Lost`] (the fault's commands are applied inside
/// the `Events` set, so this runs on the tick of the loss): a formation it led makes its
/// lowest remaining slot the leader. Slots are re-based on the new leader so the shape is kept
/// with one vehicle fewer, and the reference path moves with it (every survivor keeps its
/// goal). A formation with no vehicle left is reported lost.
pub fn fail_over(
    lost: On<Add<Lost>>,
    clock: Res<SimClock>,
    mut log: MessageWriter<SwarmEvent>,
    mut formations: Query<(&mut Formation, Option<&FormationMembers>)>,
    mut members: Query<(&VehicleId, &mut Slot), Without<Lost>>,
) {
    let time_s = clock.time_s();
    for (mut f, roster) in formations
        .iter_mut()
        .filter(|(f, _)| f.leader == lost.entity)
    {
        // The surviving member with the lowest slot (the lost vehicle is filtered out).
        let next = roster
            .map_or(&[][..], FormationMembers::vehicles)
            .iter()
            .filter_map(|&e| members.get(e).ok().map(|(id, s)| (e, id.0, s.0)))
            .min_by_key(|m| m.2);
        let Some((e, id, slot)) = next else {
            if f.reforming_since.is_none() {
                let kind = SwarmEventKind::FormationLost { formation: f.index };
                log.write(SwarmEvent { time_s, kind });
                f.reforming_since = Some(f64::INFINITY);
            }
            continue;
        };
        let shift = f.offsets[slot];
        for o in &mut f.offsets {
            *o -= shift;
        }
        // The new leader moves to slot 0 (offset zero); its old slot stays empty.
        f.offsets[0] = glam::DVec3::ZERO;
        f.path = f.path.shifted(shift);
        f.leader = e;
        f.leader_id = id;
        f.reforming_since = Some(time_s);
        if let Ok((_, mut s)) = members.get_mut(e) {
            s.0 = 0;
        }
        let kind = SwarmEventKind::LeaderChanged {
            formation: f.index,
            vehicle: id,
            slot,
        };
        log.write(SwarmEvent { time_s, kind });
    }
}

/// Reports ([`SwarmEventKind::Reformed`]) when a formation that lost its leader is back in
/// shape: every follower within 0.25 m of its slot. Read-only: the formation is marked as no
/// longer re-forming by [`end_reformation`] at the start of the next tick.
pub fn watch_reformation(
    clock: Res<SimClock>,
    mut log: MessageWriter<SwarmEvent>,
    formations: Query<(&Formation, Option<&FormationMembers>)>,
    members: Query<(&RigidBody, &Slot), Without<Lost>>,
) {
    for (f, roster) in formations.iter() {
        let Some(since) = f.reforming_since.filter(|s| s.is_finite()) else {
            continue;
        };
        let Ok((leader, _)) = members.get(f.leader) else {
            continue;
        };
        let worst = roster
            .map_or(&[][..], FormationMembers::vehicles)
            .iter()
            .filter_map(|&e| members.get(e).ok())
            .filter(|(_, s)| s.0 != 0)
            .map(|(b, s)| (b.0.position - (leader.0.position + f.offsets[s.0])).length())
            .fold(0.0, f64::max);
        if worst < REFORMED_WITHIN_M {
            let kind = SwarmEventKind::Reformed {
                formation: f.index,
                after_s: clock.time_s() - since,
            };
            log.write(SwarmEvent {
                time_s: clock.time_s(),
                kind,
            });
        }
    }
}

/// Ends the re-formation of the formations [`watch_reformation`] reported back in shape on
/// the tick before (first in the `Events` set, so a leader lost on this tick starts a new
/// one after it).
pub fn end_reformation(
    mut events: MessageReader<SwarmEvent>,
    mut formations: Query<&mut Formation>,
) {
    for e in events.read() {
        if let SwarmEventKind::Reformed { formation, .. } = e.kind {
            for mut f in formations.iter_mut().filter(|f| f.index == formation) {
                f.reforming_since = None;
            }
        }
    }
}
