//! The planner's relaxed rows as messages.

use bevy_ecs::prelude::*;

use crate::components::{Plan, VehicleId};
use crate::resources::{SLACK_REPORTED_M, SimClock, SlackUsed};

/// A [`SlackUsed`] for each plan made this tick whose slack exceeds [`SLACK_REPORTED_M`] for
/// some kind of row, in vehicle id order.
pub fn report_slack(
    clock: Res<SimClock>,
    plans: Query<(&VehicleId, &Plan)>,
    mut used: MessageWriter<SlackUsed>,
    mut relaxed: Local<Vec<SlackUsed>>,
) {
    relaxed.clear();
    for (id, plan) in &plans {
        if plan.tick == Some(clock.tick) && plan.slack_m.iter().any(|s| *s > SLACK_REPORTED_M) {
            relaxed.push(SlackUsed {
                time_s: clock.time_s(),
                vehicle: id.0,
                slack_m: plan.slack_m,
            });
        }
    }
    relaxed.sort_unstable_by_key(|s| s.vehicle);
    used.write_batch(relaxed.drain(..));
}
