//! What the position MPC tracks: the planner's plan, or (without a planner) the formation
//! reference directly.

use bevy_ecs::prelude::*;

use crate::components::{Formation, MemberOf, Plan, Slot, TrackingReference};
use crate::mpc::lower::TranslationalReference;
use crate::resources::{Parallelism, PlannerConfig, SimClock};

/// Integrates the planned accelerations exactly from the plan's measured start state
/// (spec §3.10), segment by segment; past the horizon the acceleration is zero.
pub fn reference_from_plan(
    clock: Res<SimClock>,
    config: Res<PlannerConfig>,
    par: Res<Parallelism>,
    mut vehicles: Query<(&Plan, &mut TrackingReference)>,
) {
    let dt_h = config.0.dt_s;
    super::for_each_vehicle!(vehicles, par.cheap_min, |(plan, mut reference)| {
        let Some(tick) = plan.tick else { return };
        let mut tau = clock.tick.saturating_sub(tick) as f64 * clock.dt_s;
        let (mut p, mut v) = (plan.start_position, plan.start_velocity);
        let mut a = glam::DVec3::ZERO;
        for acc in &plan.accelerations {
            let step = tau.min(dt_h);
            a = *acc;
            p += v * step + *acc * (0.5 * step * step);
            v += *acc * step;
            tau -= step;
            if tau <= 0.0 {
                break;
            }
        }
        if tau > 0.0 {
            p += v * tau;
            a = glam::DVec3::ZERO;
        }
        reference.0 = TranslationalReference {
            position: p,
            velocity: v,
            acceleration: a,
        };
    });
}

/// Without a planner: each vehicle tracks its formation's reference plus its slot offset.
pub fn reference_from_path(
    clock: Res<SimClock>,
    par: Res<Parallelism>,
    formations: Query<&Formation>,
    mut vehicles: Query<(&MemberOf, &Slot, &mut TrackingReference)>,
) {
    let t = clock.time_s();
    super::for_each_vehicle!(vehicles, par.cheap_min, |(member, slot, mut reference)| {
        let Ok(f) = formations.get(member.formation) else {
            return;
        };
        let s = f.path.sample(t);
        reference.0 = TranslationalReference {
            position: s.position + f.offsets[slot.0],
            velocity: s.velocity,
            acceleration: s.acceleration,
        };
    });
}
