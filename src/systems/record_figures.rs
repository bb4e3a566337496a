//! The figures sink: collects the series the figures are drawn from, at the record rate.

use std::path::PathBuf;

use bevy_ecs::prelude::*;

use crate::components::{
    AttitudeSetpoint, Formation, MemberOf, Plan, PlannerStats, RigidBody, TrackingReference,
    VehicleId,
};
use crate::figures::{FigureData, FigureOptions, Marker, SolveSample, VehicleSample};
use crate::mpc::planner::PlanOutcome;
use crate::recording::{PlanTicks, sample_time_ns};
use crate::resources::{EventLog, SimClock};

/// The series collected so far and where the figures go when the run ends.
#[derive(Resource)]
pub struct FigureRecorder {
    /// The series.
    pub data: FigureData,
    /// Output folder.
    pub dir: PathBuf,
    /// Size and formats.
    pub options: FigureOptions,
    plans: PlanTicks,
}

impl FigureRecorder {
    /// Copies the events not seen yet.
    pub fn sync_events(&mut self, log: &EventLog) {
        let have = self.data.events.len();
        self.data
            .events
            .extend(log.0.iter().skip(have).map(|e| Marker {
                t_s: e.time_s,
                label: e.what.clone(),
            }));
    }

    /// An empty recorder writing into `dir`.
    pub fn new(data: FigureData, dir: PathBuf, options: FigureOptions) -> Self {
        Self {
            data,
            dir,
            options,
            plans: PlanTicks::default(),
        }
    }
}

type Row<'a> = (
    &'a VehicleId,
    &'a RigidBody,
    &'a AttitudeSetpoint,
    &'a TrackingReference,
    &'a MemberOf,
    Option<&'a Plan>,
    Option<&'a PlannerStats>,
);

/// Appends one sample of every vehicle, and the solve of every plan made since the last one.
pub fn record_figures(
    clock: Res<SimClock>,
    mut rec: ResMut<FigureRecorder>,
    vehicles: Query<Row>,
    formations: Query<&Formation>,
    events: Option<Res<EventLog>>,
) {
    let rec = &mut *rec;
    if let Some(log) = events {
        rec.sync_events(&log);
    }
    let t = sample_time_ns(&clock) as f64 * 1e-9;
    let mut rows: Vec<Row> = vehicles.iter().collect();
    rows.sort_unstable_by_key(|r| r.0.0);
    rec.data.begin_sample(t);
    for (id, body, setpoint, reference, member, plan, stats) in rows {
        let s = &body.0;
        let (formation, slot_offset) = formations
            .get(member.formation)
            .map_or((u32::MAX, glam::DVec3::NAN), |f| {
                (f.index as u32, f.slot_offset(member.slot))
            });
        rec.data.push_vehicle(VehicleSample {
            id: id.0,
            formation,
            slot: member.slot as u32,
            slot_offset,
            position: s.position,
            attitude: s.attitude,
        });
        rec.data
            .set_setpoint(id.0, setpoint.0.attitude_rad, reference.0.position);
        if let Some(plan) = plan.filter(|p| rec.plans.is_new(id.0, p.tick)) {
            let us = stats.map_or(f64::NAN, |s| s.0.last_us);
            if us.is_finite() {
                rec.data.push_solve(SolveSample {
                    t_s: plan.tick.unwrap_or(0) as f64 * clock.dt_s,
                    vehicle: id.0,
                    time_us: us,
                    outcome: plan.outcome.unwrap_or(PlanOutcome::ClosedForm),
                });
            }
        }
    }
}
