//! The recording system: at each record tick it takes a [`Sample`] of the swarm and hands it
//! to every sink ([`Sinks`]); what each sink makes of it is the sink's business
//! (`recording::Sink`). The run's messages between samples are kept in [`SinceLastSample`]
//! by the rotation of their buffers, which runs every tick anyway, so recording adds no
//! system to the ticks between samples.

use std::sync::Arc;

use bevy_ecs::message::MessageCursor;
use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::components::{
    AttitudeSetpoint, Formation, MemberOf, Plan, PlannerStats, PlannerTermCosts, RigidBody,
    RotorCommand, RotorSpeeds, Slot, TrackingReference, VehicleId,
};
use crate::recording::sample::{PlanSnapshot, Sample, VehicleSnapshot};
use crate::recording::{PlanTicks, RecordRate, Sink, sample_time_ns};
use crate::resources::{
    CollisionStarted, ContactTotals, PlannerTerms, Separation, SimClock, SlackUsed, SwarmEvent,
    SwarmIndex,
};

/// The sinks, in the order they were added; [`crate::sim::Simulation::finish`] finishes them.
#[derive(Resource, Default)]
pub struct Sinks(pub Vec<Box<dyn Sink>>);

type VehicleRow<'a> = (
    &'a VehicleId,
    &'a RigidBody,
    &'a RotorSpeeds,
    &'a TrackingReference,
    &'a AttitudeSetpoint,
    &'a RotorCommand,
    Option<&'a Plan>,
    Option<&'a PlannerTermCosts>,
    &'a MemberOf,
    &'a Slot,
    Option<&'a PlannerStats>,
);

/// The run's messages since the last sample. Messages last two ticks and samples come every
/// few, so what the sampler has not read yet is kept here at the start of every tick, before
/// the buffers rotate (`systems::events::rotate_run_messages`), and the sampler reads the
/// rest itself. One cursor per kind: no message is kept twice or lost.
#[derive(Resource, Default)]
pub struct SinceLastSample {
    /// The events, in the order they were written.
    events: Vec<crate::resources::Event>,
    /// The contacts that began.
    contacts: Vec<CollisionStarted>,
    /// The relaxed plans.
    slack: Vec<SlackUsed>,
    cursors: (
        MessageCursor<SwarmEvent>,
        MessageCursor<CollisionStarted>,
        MessageCursor<SlackUsed>,
    ),
}

impl SinceLastSample {
    /// Keeps the events not read yet.
    pub fn keep_events(&mut self, m: &Messages<SwarmEvent>) {
        self.events
            .extend(self.cursors.0.read(m).map(SwarmEvent::record));
    }

    /// Keeps the contacts not read yet.
    pub fn keep_contacts(&mut self, m: &Messages<CollisionStarted>) {
        self.contacts.extend(self.cursors.1.read(m).copied());
    }

    /// Keeps the relaxed plans not read yet.
    pub fn keep_slack(&mut self, m: &Messages<SlackUsed>) {
        self.slack.extend(self.cursors.2.read(m).copied());
    }
}

/// What the sampler reads of the run's messages: those kept since the last sample and
/// those of this tick.
#[derive(bevy_ecs::system::SystemParam)]
pub struct RunMessages<'w> {
    since: ResMut<'w, SinceLastSample>,
    events: Res<'w, Messages<SwarmEvent>>,
    contacts: Res<'w, Messages<CollisionStarted>>,
    slack: Res<'w, Messages<SlackUsed>>,
}

impl RunMessages<'_> {
    /// Every message since the last sample, in the order written; none is kept after.
    fn take(
        &mut self,
    ) -> (
        Vec<crate::resources::Event>,
        Vec<CollisionStarted>,
        Vec<SlackUsed>,
    ) {
        let since = &mut *self.since;
        since.keep_events(&self.events);
        since.keep_contacts(&self.contacts);
        since.keep_slack(&self.slack);
        (
            std::mem::take(&mut since.events),
            std::mem::take(&mut since.contacts),
            std::mem::take(&mut since.slack),
        )
    }
}

/// What the sampler remembers between samples.
#[derive(Default)]
pub struct SampleSeen {
    plans: PlanTicks,
    term_names: Option<Arc<[String]>>,
}

/// Run condition of [`record_sample`]: this tick ends an interval of `rate` (the sinks'
/// rate, fixed by the first sink). It reads only the clock, so bevy fetches one resource
/// to evaluate it, every tick.
pub fn on_record_ticks(rate: RecordRate) -> impl FnMut(Res<SimClock>) -> bool + Clone {
    move |clock: Res<SimClock>| rate.is_sample_tick(&clock)
}

/// The planner's totals over the swarm: solves, their wall time \[s\], fallbacks.
fn planner_totals(rows: &[VehicleRow]) -> (u64, f64, u64) {
    let mut t = (0u64, 0.0f64, 0u64);
    for st in rows.iter().filter_map(|r| r.10) {
        t.0 += st.0.solves;
        t.1 += st.0.total_s;
        t.2 += st.0.fallbacks;
    }
    t
}

/// The largest slack per kind of row among the vehicles' current plans.
fn max_slack(rows: &[VehicleRow]) -> [f64; 4] {
    let mut m = [0.0f64; 4];
    for pl in rows.iter().filter_map(|r| r.6) {
        for (a, b) in m.iter_mut().zip(pl.slack_m) {
            *a = a.max(b);
        }
    }
    m
}

fn plan_snapshot(
    plan: &Plan,
    new: bool,
    costs: Option<&PlannerTermCosts>,
    stats: Option<&PlannerStats>,
    dt_s: f64,
) -> PlanSnapshot {
    PlanSnapshot {
        new,
        made_s: plan.tick.unwrap_or(0) as f64 * dt_s,
        outcome: plan.outcome,
        start_position: plan.start_position,
        positions: plan.positions.clone(),
        accelerations: plan.accelerations.clone(),
        term_costs: costs.map(|c| c.last.clone()).unwrap_or_default(),
        solve_time_us: stats.map_or(f64::NAN, |s| s.0.last_us),
        slack_m: plan.slack_m,
    }
}

/// One vehicle's row of the sample: its plan only when some vehicle's plan changed
/// (any vehicle's changed, this one's is new), its formation slot and nearest neighbour.
fn vehicle_snapshot(
    row: &VehicleRow,
    (changed, is_new): (bool, bool),
    (formations, index, separation): (&Query<&Formation>, &SwarmIndex, &Separation),
    dt_s: f64,
) -> VehicleSnapshot {
    let &(id, body, rotors, reference, setpoint, command, plan, costs, member, slot, stats) = row;
    let (formation, slot_offset) = formations
        .get(member.formation)
        .map_or((usize::MAX, DVec3::NAN), |f| {
            (f.index, f.slot_offset(slot.0))
        });
    let nearest_m = index
        .point_of(id.0)
        .and_then(|k| separation.nearest_m.get(k).copied())
        .unwrap_or(f64::INFINITY);
    let plan = plan
        .filter(|pl| changed && pl.tick.is_some())
        .map(|pl| plan_snapshot(pl, is_new, costs, stats, dt_s));
    VehicleSnapshot {
        id: id.0,
        state: body.0,
        rotors: rotors.omega_radps,
        reference: reference.0,
        thrust_n: setpoint.0.thrust_n,
        attitude_setpoint: setpoint.0.attitude_rad,
        torques: DVec3::new(command.u2_n, command.u3_n, command.u4_nm),
        formation,
        slot: slot.0,
        slot_offset,
        nearest_m,
        plan,
    }
}

/// At each record tick ([`on_record_ticks`]): takes one sample of every vehicle, the run-wide
/// counters and the messages since the last sample, and gives it to every sink. When no sink
/// takes samples now (a live view without clients), none is taken, and the messages since
/// the last one go unrecorded, as for a client that connects later.
pub fn record_sample(
    clock: Res<SimClock>,
    mut sinks: ResMut<Sinks>,
    index: Res<SwarmIndex>,
    separation: Res<Separation>,
    contacts: Option<Res<ContactTotals>>,
    terms: Option<Res<PlannerTerms>>,
    mut messages: RunMessages,
    vehicles: Query<VehicleRow>,
    formations: Query<&Formation>,
    mut seen: Local<SampleSeen>,
) {
    if !sinks.0.iter().any(|s| s.wants_samples()) {
        messages.take();
        return;
    }
    let seen = &mut *seen;
    let names = seen
        .term_names
        .get_or_insert_with(|| terms.map(|t| t.names()).unwrap_or_default().into())
        .clone();
    let ns = sample_time_ns(&clock);
    let mut rows: Vec<VehicleRow> = vehicles.iter().collect();
    rows.sort_unstable_by_key(|r| r.0.0);
    // Every vehicle is remembered, not only up to the first new plan.
    let new: Vec<bool> = rows
        .iter()
        .map(|r| r.6.is_some_and(|pl| seen.plans.is_new(r.0.0, pl.tick)))
        .collect();
    let plans_changed = new.iter().any(|&n| n);
    let snaps: Vec<VehicleSnapshot> = rows
        .iter()
        .zip(&new)
        .map(|(row, &is_new)| {
            let plan_new = (plans_changed, is_new);
            let seen_from = (&formations, &*index, &*separation);
            vehicle_snapshot(row, plan_new, seen_from, clock.dt_s)
        })
        .collect();
    let term_cost_sums = plans_changed.then(|| {
        let mut sums = vec![0.0; names.len()];
        for c in rows.iter().filter_map(|r| r.7) {
            for (s, v) in sums.iter_mut().zip(&c.last) {
                *s += v;
            }
        }
        sums
    });
    let (new_events, new_contacts, new_slack) = messages.take();
    let contacts = contacts.map_or((0, 0), |c| (c.vehicle_contacts, c.obstacle_contacts));
    let sample = Arc::new(Sample {
        ns,
        t_s: ns as f64 * 1e-9,
        term_names: names,
        planner: planner_totals(&rows),
        slack_m: plans_changed.then(|| max_slack(&rows)),
        vehicles: snaps,
        formations: formations.iter().count(),
        plans_changed,
        term_cost_sums,
        contacts,
        new_events,
        new_contacts,
        new_slack,
    });
    for sink in &mut sinks.0 {
        sink.write(&sample);
    }
}
