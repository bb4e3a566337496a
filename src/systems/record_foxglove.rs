//! The Foxglove sink (MCAP file, live view): snapshots every vehicle at the record rate and
//! hands the snapshot to the writer thread (`recording::foxglove`), which encodes and logs it.

use std::sync::{Arc, Mutex};

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::components::{
    AttitudeSetpoint, Formation, MemberOf, Plan, PlannerStats, PlannerTermCosts, RigidBody,
    RotorCommand, RotorSpeeds, TrackingReference, VehicleId,
};
use crate::recording::foxglove::{Targets, WriterThread};
use crate::recording::sample::{PlanSnapshot, Sample, VehicleSnapshot};
use crate::recording::{PlanTicks, RecordError, RunContext, sample_time_ns};
use crate::resources::{PlannerTerms, SimClock};
use crate::summary::Summary;

/// The open MCAP file and live server. Errors are kept and reported by
/// [`FoxgloveSink::finish`]; a failed write never stops the simulation.
#[derive(Resource)]
pub struct FoxgloveSink {
    path: String,
    writer: Mutex<WriterThread>,
    error: Mutex<Option<String>>,
}

impl FoxgloveSink {
    /// Opens the targets, logs the run context (`/scenario`) and the static obstacles (with
    /// danger shells of `danger_m`, if positive), and starts the writer thread.
    pub fn create(
        targets: &Targets,
        context: &RunContext,
        danger_m: f64,
    ) -> Result<Self, RecordError> {
        let path = match (&targets.mcap, targets.live) {
            (Some(p), _) => p.display().to_string(),
            (None, Some(a)) => format!("ws://{a}"),
            (None, None) => String::new(),
        };
        Ok(Self {
            path,
            writer: Mutex::new(WriterThread::create(targets, context, danger_m)?),
            error: Mutex::new(None),
        })
    }

    /// The live server's address, when there is one.
    pub fn live_addr(&self) -> Option<std::net::SocketAddr> {
        self.writer
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .live_addr()
    }

    fn fail(&self, e: impl std::fmt::Display) {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(e.to_string());
        }
    }

    /// Waits for the queued samples, logs the summary message, writes the summary section and
    /// indexes, closes the file and stops the server.
    pub fn finish(&self, summary: &Summary) -> Result<(), RecordError> {
        let result = self
            .writer
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .finish(summary.clone());
        let err = |message: String| RecordError::Mcap {
            path: self.path.clone(),
            message,
        };
        // The writer's own error says more than "stopped early"; report it first.
        let ours = self.error.lock().unwrap_or_else(|p| p.into_inner()).take();
        match (result, ours) {
            (Err(e), _) | (Ok(()), Some(e)) => Err(err(e)),
            (Ok(()), None) => Ok(()),
        }
    }
}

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
    Option<&'a PlannerStats>,
);

/// What the system remembers between samples.
#[derive(Default)]
pub struct FoxgloveSeen {
    plans: PlanTicks,
    term_names: Option<Arc<[String]>>,
}

/// Snapshots every vehicle (state, set-points, the plans made since the last sample) and
/// queues the snapshot for the writer thread.
pub fn record_foxglove(
    clock: Res<SimClock>,
    sink: Res<FoxgloveSink>,
    terms: Option<Res<PlannerTerms>>,
    vehicles: Query<VehicleRow>,
    formations: Query<&Formation>,
    mut seen: Local<FoxgloveSeen>,
) {
    let seen = &mut *seen;
    let names = seen
        .term_names
        .get_or_insert_with(|| terms.map(|t| t.names()).unwrap_or_default().into())
        .clone();
    let ns = sample_time_ns(&clock);
    let mut rows: Vec<VehicleRow> = vehicles.iter().collect();
    rows.sort_unstable_by_key(|r| r.0.0);
    let mut snaps = Vec::with_capacity(rows.len());
    for (id, body, rotors, reference, setpoint, command, plan, costs, member, stats) in rows {
        let (formation, slot_offset) = formations
            .get(member.formation)
            .map_or((u32::MAX as usize, DVec3::NAN), |f| {
                (f.index, f.slot_offset(member.slot))
            });
        let plan = plan
            .filter(|p| seen.plans.is_new(id.0, p.tick))
            .map(|p| PlanSnapshot {
                made_s: p.tick.unwrap_or(0) as f64 * clock.dt_s,
                outcome: p.outcome,
                start_position: p.start_position,
                positions: p.positions.clone(),
                accelerations: p.accelerations.clone(),
                term_costs: costs.map(|c| c.last.clone()).unwrap_or_default(),
                solve_time_us: stats.map_or(f64::NAN, |s| s.0.last_us),
                slack_m: p.slack_m,
            });
        snaps.push(VehicleSnapshot {
            id: id.0,
            state: body.0,
            rotors: rotors.omega_radps,
            reference: reference.0,
            thrust_n: setpoint.0.thrust_n,
            attitude_setpoint: setpoint.0.attitude_rad,
            torques: DVec3::new(command.u2_n, command.u3_n, command.u4_nm),
            formation,
            slot: member.slot,
            slot_offset,
            plan,
        });
    }
    let sample = Sample {
        ns,
        t_s: ns as f64 * 1e-9,
        term_names: names,
        vehicles: snaps,
    };
    let sent = sink
        .writer
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .send(sample);
    if !sent {
        sink.fail("the Foxglove writer stopped early");
    }
}
