//! The run's messages: this tick's [`SwarmEvent`]s into the [`EventLog`] (which the summary
//! keeps), and the message buffers' rotation.

use bevy_ecs::prelude::*;

use super::record::SinceLastSample;
use crate::resources::{CollisionStarted, EventLog, SlackUsed, SwarmEvent};

/// Appends this tick's events to the [`EventLog`], in the order they were written.
pub fn log_events(mut events: MessageReader<SwarmEvent>, mut log: ResMut<EventLog>) {
    log.0.extend(events.read().map(SwarmEvent::record));
}

/// Rotates the buffers of the run's own messages once a tick, first (one system for the
/// three kinds: a system run costs more than the rotation). A plugin that leaves one out
/// (no faults, no monitor, no planner) has no buffer to rotate. When the run records, the
/// messages the sampler has not read yet are kept for it first ([`SinceLastSample`]), so
/// the ticks between samples need no recording system of their own.
pub fn rotate_run_messages(
    events: Option<ResMut<Messages<SwarmEvent>>>,
    contacts: Option<ResMut<Messages<CollisionStarted>>>,
    slack: Option<ResMut<Messages<SlackUsed>>>,
    mut since: Option<ResMut<SinceLastSample>>,
) {
    if let Some(mut m) = events {
        if let Some(s) = since.as_deref_mut() {
            s.keep_events(&m);
        }
        m.update();
    }
    if let Some(mut m) = contacts {
        if let Some(s) = since.as_deref_mut() {
            s.keep_contacts(&m);
        }
        m.update();
    }
    if let Some(mut m) = slack {
        if let Some(s) = since.as_deref_mut() {
            s.keep_slack(&m);
        }
        m.update();
    }
}

/// Rotates a message type's buffers once a tick, before any writer; for a user's own
/// message type, add it to `SimSystems::First` (what bevy's
/// `message_update_system` does in an app's `First` schedule): a message is readable on the
/// tick it was written and the next, so readers in any set (`Last` included) see it once.
pub fn update_messages<M: Message>(mut messages: ResMut<Messages<M>>) {
    messages.update();
}
