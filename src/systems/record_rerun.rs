//! The rerun sink: poses, bodies, trails, plans, references, formation links, contacts and the
//! scalar series the paper plots, on one `sim_time` timeline.

use std::collections::VecDeque;

use bevy_ecs::prelude::*;
use glam::DVec3;
use rerun::RecordingStream;

use crate::components::{
    AttitudeSetpoint, Formation, MemberOf, Plan, PlannerStats, PlannerTermCosts, RigidBody,
    TrackingReference, VehicleId,
};
use crate::recording::sample_time_ns;
use crate::resources::{ObstacleList, PlannerTerms, RunMetrics, SimClock};

/// Trail points kept per vehicle, and the samples between two trail points.
const TRAIL_POINTS: usize = 60;
const TRAIL_EVERY: u64 = 5;
/// Up to this many vehicles every vehicle gets its own series (and every pair its distance);
/// beyond it the plots show swarm aggregates (and leaders' attitude), which stay readable and
/// keep recording cheap.
const PER_VEHICLE_UP_TO: usize = 8;

/// Entity paths of one vehicle, formatted once.
struct VehiclePaths {
    pose: String,
    attitude: String,
    nearest: String,
    clearance: String,
    formation_error: String,
}

impl VehiclePaths {
    fn new(id: u32) -> Self {
        Self {
            pose: format!("world/vehicles/{id}"),
            attitude: format!("plots/attitude/{id}"),
            nearest: format!("plots/nearest_vehicle_m/{id}"),
            clearance: format!("plots/obstacle_clearance_m/{id}"),
            formation_error: format!("plots/formation_error_m/{id}"),
        }
    }
}

/// The open rerun stream and what the sink remembers between samples.
#[derive(Resource)]
pub struct RerunSink {
    /// The stream (file, viewer, or memory).
    pub stream: RecordingStream,
    paths: Vec<Option<VehiclePaths>>,
    trails: Vec<VecDeque<[f32; 3]>>,
    last_plan: Vec<Option<u64>>,
    logged_bodies: Vec<bool>,
    pair_paths: Vec<((u32, u32), String)>,
    contacts_seen: (u64, u64),
    planner_seen: (u64, f64, u64),
    term_paths: Vec<String>,
    samples: u64,
}

impl RerunSink {
    /// A sink over `stream`.
    pub fn new(stream: RecordingStream) -> Self {
        Self {
            stream,
            paths: Vec::new(),
            trails: Vec::new(),
            last_plan: Vec::new(),
            logged_bodies: Vec::new(),
            pair_paths: Vec::new(),
            contacts_seen: (0, 0),
            planner_seen: (0, 0.0, 0),
            term_paths: Vec::new(),
            samples: 0,
        }
    }

    fn ensure(&mut self, id: u32) {
        let k = id as usize;
        if self.paths.len() <= k {
            self.paths.resize_with(k + 1, || None);
            self.trails.resize_with(k + 1, VecDeque::new);
            self.last_plan.resize(k + 1, None);
            self.logged_bodies.resize(k + 1, false);
        }
        if self.paths[k].is_none() {
            self.paths[k] = Some(VehiclePaths::new(id));
        }
    }

    fn pair_path(&mut self, a: u32, b: u32) -> &str {
        let k = match self.pair_paths.binary_search_by_key(&(a, b), |p| p.0) {
            Ok(k) => k,
            Err(k) => {
                self.pair_paths
                    .insert(k, ((a, b), format!("plots/pair_distance_m/{a}-{b}")));
                k
            }
        };
        &self.pair_paths[k].1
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
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, BlueprintOpts, Horizontal, Spatial3DView, TimeSeriesView,
        Vertical,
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
    let opts = BlueprintOpts {
        blueprint: Blueprint::new(root),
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

/// Logs one sample of every vehicle and the run-wide series.
pub fn record_rerun(
    clock: Res<SimClock>,
    mut sink: ResMut<RerunSink>,
    metrics: Res<RunMetrics>,
    obstacles: Res<ObstacleList>,
    formations: Query<(Entity, &Formation)>,
    vehicles: Query<Row>,
    terms: Option<Res<PlannerTerms>>,
    costs: Query<&PlannerTermCosts>,
) {
    let sink = &mut *sink;
    let rec = sink.stream.clone();
    let t = sample_time_ns(&clock) as f64 * 1e-9;
    rec.set_duration_secs("sim_time", t);
    let mut rows: Vec<Row> = vehicles.iter().collect();
    rows.sort_unstable_by_key(|r| r.0.0);
    let per_vehicle = rows.len() <= PER_VEHICLE_UP_TO;
    let trail_now = sink.samples.is_multiple_of(TRAIL_EVERY);
    sink.samples += 1;
    let (mut solves, mut total_s, mut fallbacks) = (0u64, 0.0f64, 0u64);
    let (mut plans_changed, mut min_near, mut min_clear, mut max_form) =
        (false, f64::INFINITY, f64::INFINITY, 0.0f64);
    // Each formation's leader position, found once per sample (not once per vehicle).
    let leaders: Vec<(Entity, &Formation, DVec3)> = formations
        .iter()
        .filter_map(|(fe, f)| {
            rows.iter()
                .find(|r| r.4.formation == fe && r.4.slot == 0)
                .map(|l| (fe, f, l.1.0.position))
        })
        .collect();
    for (id, body, setpoint, _reference, member, plan, stats) in &rows {
        sink.ensure(id.0);
        let k = id.0 as usize;
        let s = &body.0;
        let p = sink.paths[k].as_ref().expect("ensured");
        if per_vehicle {
            let q = s.orientation().as_quat();
            let _ = rec.log(
                p.pose.as_str(),
                &rerun::Transform3D::from_translation_rotation(f3(s.position), q),
            );
            if !sink.logged_bodies[k] {
                let color = if member.slot == 0 {
                    rerun::Color::from_rgb(230, 60, 60)
                } else {
                    rerun::Color::from_rgb(50, 120, 230)
                };
                let arms = rerun::Boxes3D::from_centers_and_half_sizes(
                    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
                    [[0.21, 0.02, 0.015], [0.02, 0.21, 0.015]],
                )
                .with_colors([color]);
                let _ = rec.log_static(format!("{}/body", p.pose), &arms);
                let _ = rec.log_static(
                    format!("{}/up", p.pose),
                    &rerun::Arrows3D::from_vectors([[0.0, 0.0, 0.35]])
                        .with_colors([rerun::Color::from_rgb(40, 200, 80)]),
                );
            }
        }
        if !sink.logged_bodies[k] {
            if per_vehicle || member.slot == 0 {
                let _ = rec.log_static(
                    p.attitude.as_str(),
                    &rerun::SeriesLines::new().with_names([
                        "roll",
                        "pitch",
                        "roll set-point",
                        "pitch set-point",
                    ]),
                );
            }
            sink.logged_bodies[k] = true;
        }
        if trail_now {
            let trail = &mut sink.trails[k];
            if trail.len() == TRAIL_POINTS {
                trail.pop_front();
            }
            trail.push_back(f3(s.position));
        }
        if plan.is_some_and(|pl| pl.tick.is_some() && pl.tick != sink.last_plan[k]) {
            sink.last_plan[k] = plan.and_then(|pl| pl.tick);
            plans_changed = true;
        }
        if per_vehicle || member.slot == 0 {
            let a = [
                s.attitude.x,
                s.attitude.y,
                setpoint.0.attitude_rad.x,
                setpoint.0.attitude_rad.y,
            ]
            .map(f64::to_degrees);
            let _ = rec.log(p.attitude.as_str(), &rerun::Scalars::new(a));
        }
        let clearance = obstacles
            .0
            .iter()
            .map(|o| (s.position - o.center).length() - o.radius)
            .fold(f64::INFINITY, f64::min);
        let slot = metrics
            .index_of
            .get(id.0 as usize)
            .copied()
            .unwrap_or(u32::MAX) as usize;
        let nearest = metrics
            .nearest_m
            .get(slot)
            .copied()
            .unwrap_or(f64::INFINITY);
        let formation_error = (member.slot != 0)
            .then(|| {
                let (_, f, leader) = leaders.iter().find(|l| l.0 == member.formation)?;
                Some((s.position - (*leader + f.offsets[member.slot])).length())
            })
            .flatten();
        if per_vehicle {
            if clearance.is_finite() {
                let _ = rec.log(p.clearance.as_str(), &rerun::Scalars::single(clearance));
            }
            if nearest.is_finite() {
                let _ = rec.log(p.nearest.as_str(), &rerun::Scalars::single(nearest));
            }
            if let Some(e) = formation_error {
                let _ = rec.log(p.formation_error.as_str(), &rerun::Scalars::single(e));
            }
        }
        min_clear = min_clear.min(clearance);
        min_near = min_near.min(nearest);
        max_form = max_form.max(formation_error.unwrap_or(0.0));
        if let Some(st) = stats {
            solves += st.0.solves;
            total_s += st.0.total_s;
            fallbacks += st.0.fallbacks;
        }
    }
    if !per_vehicle {
        // A swarm: every body in one batch (box per vehicle, rotated; up-axis arrows).
        let centers: Vec<[f32; 3]> = rows.iter().map(|r| f3(r.1.0.position)).collect();
        let quats: Vec<rerun::Quaternion> = rows
            .iter()
            .map(|r| rerun::Quaternion::from(r.1.0.orientation().as_quat()))
            .collect();
        let ups: Vec<[f32; 3]> = rows
            .iter()
            .map(|r| f3(r.1.0.orientation() * DVec3::new(0.0, 0.0, 0.35)))
            .collect();
        let colors: Vec<rerun::Color> = rows
            .iter()
            .map(|r| {
                if r.4.slot == 0 {
                    rerun::Color::from_rgb(230, 60, 60)
                } else {
                    rerun::Color::from_rgb(50, 120, 230)
                }
            })
            .collect();
        let _ = rec.log(
            "world/swarm/bodies",
            &rerun::Boxes3D::from_centers_and_half_sizes(centers.clone(), [[0.21, 0.21, 0.03]])
                .with_quaternions(quats)
                .with_colors(colors),
        );
        let _ = rec.log(
            "world/swarm/up",
            &rerun::Arrows3D::from_vectors(ups).with_origins(centers),
        );
    }
    if trail_now {
        let strips: Vec<Vec<[f32; 3]>> = rows
            .iter()
            .map(|r| sink.trails[r.0.0 as usize].iter().copied().collect())
            .collect();
        let _ = rec.log("world/trails", &rerun::LineStrips3D::new(strips));
    }
    if plans_changed {
        let strips: Vec<Vec<[f32; 3]>> = rows
            .iter()
            .filter_map(|r| r.5.filter(|pl| pl.tick.is_some()))
            .map(|pl| {
                std::iter::once(pl.start_position)
                    .chain(pl.positions.iter().copied())
                    .map(f3)
                    .collect()
            })
            .collect();
        let _ = rec.log(
            "world/plans",
            &rerun::LineStrips3D::new(strips).with_colors([rerun::Color::from_rgb(250, 200, 30)]),
        );
    }
    if per_vehicle {
        for i in 0..rows.len() {
            for j in i + 1..rows.len() {
                let d = (rows[i].1.0.position - rows[j].1.0.position).length();
                let path = sink.pair_path(rows[i].0.0, rows[j].0.0).to_string();
                let _ = rec.log(path, &rerun::Scalars::single(d));
            }
        }
    } else {
        if min_clear.is_finite() {
            let _ = rec.log(
                "plots/obstacle_clearance_m/swarm_min",
                &rerun::Scalars::single(min_clear),
            );
        }
        if min_near.is_finite() {
            let _ = rec.log(
                "plots/nearest_vehicle_m/swarm_min",
                &rerun::Scalars::single(min_near),
            );
        }
        let _ = rec.log(
            "plots/formation_error_m/swarm_max",
            &rerun::Scalars::single(max_form),
        );
    }
    for (fe, f) in formations.iter() {
        let members: Vec<&Row> = rows.iter().filter(|r| r.4.formation == fe).collect();
        if let Some(leader) = members.iter().find(|r| r.4.slot == 0) {
            let lp = f3(leader.1.0.position);
            let strips: Vec<Vec<[f32; 3]>> = members
                .iter()
                .filter(|r| r.4.slot != 0)
                .map(|r| vec![lp, f3(r.1.0.position)])
                .collect();
            let _ = rec.log(
                format!("world/formations/{}/links", f.index),
                &rerun::LineStrips3D::new(strips)
                    .with_colors([rerun::Color::from_unmultiplied_rgba(200, 200, 200, 120)]),
            );
            let _ = rec.log(
                format!("world/reference/{}/now", f.index),
                &rerun::Points3D::new([f3(leader.3.0.position)]).with_radii([0.08]),
            );
        }
    }
    let (s0, t0, _) = sink.planner_seen;
    if solves > s0 {
        let mean_us = (total_s - t0) * 1e6 / (solves - s0) as f64;
        let _ = rec.log(
            "plots/planner/mean_solve_time_us",
            &rerun::Scalars::single(mean_us),
        );
    }
    let _ = rec.log(
        "plots/planner/fallbacks",
        &rerun::Scalars::single(fallbacks as f64),
    );
    sink.planner_seen = (solves, total_s, fallbacks);
    if let Some(terms) = terms.filter(|_| plans_changed) {
        if sink.term_paths.len() != terms.0.len() {
            sink.term_paths = terms
                .0
                .iter()
                .map(|t| format!("plots/planner/term_cost/{}", t.name()))
                .collect();
        }
        let mut sums = vec![0.0; sink.term_paths.len()];
        for c in costs.iter() {
            for (s, v) in sums.iter_mut().zip(&c.last) {
                *s += v;
            }
        }
        for (path, v) in sink.term_paths.iter().zip(sums) {
            let _ = rec.log(path.as_str(), &rerun::Scalars::single(v));
        }
    }
    let contacts = (metrics.vehicle_contacts, metrics.obstacle_contacts);
    if contacts != sink.contacts_seen {
        let text = format!(
            "contact at t = {t:.3} s: vehicle-vehicle {} (+{}), vehicle-obstacle {} (+{})",
            contacts.0,
            contacts.0 - sink.contacts_seen.0,
            contacts.1,
            contacts.1 - sink.contacts_seen.1
        );
        let _ = rec.log(
            "events/contacts",
            &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::WARN),
        );
        sink.contacts_seen = contacts;
    }
}
