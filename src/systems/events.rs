//! The run's events: this tick's [`SwarmEvent`] messages into the [`EventLog`], and the message
//! buffers' rotation.

use bevy_ecs::prelude::*;

use crate::resources::{EventLog, SwarmEvent};

/// Appends this tick's events to the [`EventLog`], in the order they were written.
pub fn log_events(mut events: MessageReader<SwarmEvent>, mut log: ResMut<EventLog>) {
    log.0.extend(events.read().map(SwarmEvent::record));
}

/// Rotates the message buffers once a tick, after every reader has run (what bevy's
/// `message_update_system` does in an app's `First` schedule, which this schedule replaces).
pub fn update_events(mut events: ResMut<Messages<SwarmEvent>>) {
    events.update();
}
