//! The rerun sink: snapshots the swarm at the record rate and hands the snapshot to the
//! logger thread (`recording::rerun_logger`); the static scene and the default blueprint.

use std::sync::{Arc, Mutex};

use bevy_ecs::prelude::*;
use glam::DVec3;
use rerun::RecordingStream;

use crate::components::{
    AttitudeSetpoint, Formation, MemberOf, Plan, PlannerStats, PlannerTermCosts, RigidBody,
    TrackingReference, VehicleId,
};
use crate::recording::RecordError;
use crate::recording::rerun_logger::{RerunSample, RerunThread, RerunVehicle};
use crate::resources::{ObstacleList, PlannerTerms, RunMetrics, SimClock};

/// The open rerun stream and its logger thread.
#[derive(Resource)]
pub struct RerunSink {
    thread: Mutex<RerunThread>,
    error: Mutex<Option<String>>,
}

impl RerunSink {
    /// A sink over `stream` (file, viewer, or memory); `obstacles` give the clearances.
    pub fn new(stream: RecordingStream, obstacles: &ObstacleList) -> Result<Self, RecordError> {
        let thread = RerunThread::start(stream, obstacles.0.clone())
            .map_err(|e| RecordError::Rerun(format!("cannot start the logger thread: {e}")))?;
        Ok(Self {
            thread: Mutex::new(thread),
            error: Mutex::new(None),
        })
    }

    /// Logs what is queued and flushes the stream.
    pub fn finish(&self) -> Result<(), RecordError> {
        let result = self
            .thread
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .finish();
        let ours = self.error.lock().unwrap_or_else(|p| p.into_inner()).take();
        match (result, ours) {
            (Err(e), _) | (Ok(()), Some(e)) => Err(RecordError::Rerun(e)),
            (Ok(()), None) => Ok(()),
        }
    }
}

fn f3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// Logs the static scene: obstacles (and their danger shells), reference paths.
pub fn log_static_scene(
    rec: &RecordingStream,
    obstacles: &ObstacleList,
    danger_m: Option<f64>,
    paths: &[Vec<DVec3>],
) {
    let centers: Vec<[f32; 3]> = obstacles.0.iter().map(|o| f3(o.center)).collect();
    let radii: Vec<f32> = obstacles.0.iter().map(|o| o.radius as f32).collect();
    if !centers.is_empty() {
        let _ = rec.log_static(
            "world/obstacles",
            &rerun::Ellipsoids3D::from_centers_and_radii(centers.clone(), radii.clone())
                .with_colors([rerun::Color::from_rgb(200, 80, 50)])
                .with_fill_mode(rerun::FillMode::Solid),
        );
        if let Some(d) = danger_m {
            let shell: Vec<f32> = radii.iter().map(|r| r + d as f32).collect();
            let _ = rec.log_static(
                "world/obstacles/danger",
                &rerun::Ellipsoids3D::from_centers_and_radii(centers, shell)
                    .with_colors([rerun::Color::from_unmultiplied_rgba(255, 160, 30, 60)]),
            );
        }
    }
    for (k, p) in paths.iter().enumerate() {
        let pts: Vec<[f32; 3]> = p.iter().map(|v| f3(*v)).collect();
        let _ = rec.log_static(
            format!("world/reference/{k}/path"),
            &rerun::LineStrips3D::new([pts]).with_colors([rerun::Color::from_rgb(120, 120, 120)]),
        );
    }
}

/// Sends the default layout: the 3D view beside the paper's plots.
pub fn send_blueprint(rec: &RecordingStream) {
    use rerun::blueprint::components::{PanelState, PlayState};
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, BlueprintOpts, BlueprintPanel, Horizontal, SelectionPanel,
        Spatial3DView, TimePanel, TimeSeriesView, Vertical,
    };
    let plots = Vertical::new([
        TimeSeriesView::new("roll / pitch and set-points [deg]")
            .with_origin("plots/attitude")
            .into(),
        TimeSeriesView::new("inter-vehicle distance [m]")
            .with_contents(["plots/pair_distance_m/**", "plots/nearest_vehicle_m/**"])
            .into(),
        TimeSeriesView::new("obstacle clearance [m]")
            .with_origin("plots/obstacle_clearance_m")
            .into(),
        TimeSeriesView::new("formation error [m]")
            .with_origin("plots/formation_error_m")
            .into(),
        TimeSeriesView::new("planner")
            .with_origin("plots/planner")
            .into(),
    ]);
    let root = Horizontal::new([
        Spatial3DView::new("swarm").with_origin("world").into(),
        plots.into(),
    ])
    .with_column_shares([0.6, 0.4]);
    // The views get the room (the side panels start collapsed, one click away); the time
    // panel shows `sim_time` and follows the newest data, so an opened file shows the whole
    // run and a live stream its present.
    let blueprint = Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline("sim_time")
                .with_play_state(PlayState::Following),
        );
    let opts = BlueprintOpts {
        blueprint,
        activation: BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    };
    let _ = rec.send_blueprint_opts(&opts);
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

/// What the system remembers between samples.
#[derive(Default)]
pub struct RerunSeen {
    plans: crate::recording::PlanTicks,
    term_names: Option<Arc<[String]>>,
}

/// Snapshots every vehicle and the run-wide counters and queues them for the logger thread.
#[allow(clippy::too_many_arguments, reason = "one query or resource per input")]
pub fn record_rerun(
    clock: Res<SimClock>,
    sink: Res<RerunSink>,
    metrics: Res<RunMetrics>,
    formations: Query<&Formation>,
    vehicles: Query<Row>,
    terms: Option<Res<PlannerTerms>>,
    costs: Query<&PlannerTermCosts>,
    mut seen: Local<RerunSeen>,
) {
    let seen = &mut *seen;
    let t = crate::recording::sample_time_ns(&clock) as f64 * 1e-9;
    let mut rows: Vec<Row> = vehicles.iter().collect();
    rows.sort_unstable_by_key(|r| r.0.0);
    let mut plans_changed = false;
    for (id, .., plan, _) in &rows {
        // Every vehicle is remembered, not only up to the first new plan.
        plans_changed |= plan.is_some_and(|pl| seen.plans.is_new(id.0, pl.tick));
    }
    let mut planner = (0u64, 0.0f64, 0u64);
    // The largest slack per kind of row among this sample's new plans.
    let slack_m = plans_changed.then(|| {
        let mut m = [0.0f64; 4];
        for (.., plan, _) in &rows {
            if let Some(pl) = plan {
                for (a, b) in m.iter_mut().zip(pl.slack_m) {
                    *a = a.max(b);
                }
            }
        }
        m
    });
    let snaps = rows
        .iter()
        .map(|(id, body, setpoint, reference, member, plan, stats)| {
            if let Some(st) = stats {
                planner.0 += st.0.solves;
                planner.1 += st.0.total_s;
                planner.2 += st.0.fallbacks;
            }
            let (formation, slot_offset) = formations
                .get(member.formation)
                .map_or((usize::MAX, DVec3::NAN), |f| {
                    (f.index, f.slot_offset(member.slot))
                });
            let slot = metrics
                .index_of
                .get(id.0 as usize)
                .copied()
                .unwrap_or(u32::MAX) as usize;
            RerunVehicle {
                id: id.0,
                state: body.0,
                attitude_setpoint: setpoint.0.attitude_rad,
                reference: reference.0.position,
                formation,
                slot: member.slot,
                slot_offset,
                nearest_m: metrics
                    .nearest_m
                    .get(slot)
                    .copied()
                    .unwrap_or(f64::INFINITY),
                plan: plan
                    .filter(|pl| plans_changed && pl.tick.is_some())
                    .map(|pl| {
                        std::iter::once(pl.start_position)
                            .chain(pl.positions.iter().copied())
                            .collect()
                    }),
            }
        })
        .collect();
    let term_costs = terms.filter(|_| plans_changed).map(|terms| {
        let names = seen
            .term_names
            .get_or_insert_with(|| terms.names().into())
            .clone();
        let mut sums = vec![0.0; names.len()];
        for c in costs.iter() {
            for (s, v) in sums.iter_mut().zip(&c.last) {
                *s += v;
            }
        }
        (names, sums)
    });
    let sample = RerunSample {
        t_s: t,
        vehicles: snaps,
        formations: formations.iter().count(),
        plans_changed,
        planner,
        term_costs,
        slack_m,
        contacts: (metrics.vehicle_contacts, metrics.obstacle_contacts),
    };
    let sent = sink
        .thread
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .send(sample);
    if !sent {
        let mut e = sink.error.lock().unwrap_or_else(|p| p.into_inner());
        e.get_or_insert_with(|| "the rerun logger stopped early".into());
    }
}
