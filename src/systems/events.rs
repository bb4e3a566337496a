//! The run's messages: this tick's [`SwarmEvent`]s into the [`EventLog`] (which the summary
//! keeps), and the message buffers' rotation.

use bevy_ecs::prelude::*;

use crate::resources::{EventLog, SwarmEvent};

/// Appends this tick's events to the [`EventLog`], in the order they were written.
pub fn log_events(mut events: MessageReader<SwarmEvent>, mut log: ResMut<EventLog>) {
    log.0.extend(events.read().map(SwarmEvent::record));
}

/// Rotates a message type's buffers once a tick, before any writer (what bevy's
/// `message_update_system` does in an app's `First` schedule): a message is readable on the
/// tick it was written and the next, so readers in any set (`Last` included) see it once.
pub fn update_messages<M: Message>(mut messages: ResMut<Messages<M>>) {
    messages.update();
}
