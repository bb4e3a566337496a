//! The rerun logger: turns snapshots of the swarm into rerun entities on its own thread, so
//! the simulation pays only for the copy. Poses, bodies, trails, plans, references, formation
//! links, contacts and the scalar series the paper plots, on one `sim_time` timeline.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;

use glam::DVec3;
use rerun::RecordingStream;

use super::batch::{Feed, Job};
use super::rerun_columns::{Columns, FLUSH_ROWS, FLUSH_SAMPLES, FLUSH_WALL_S};
use super::rerun_sink::{StaticScene, log_static_scene, send_blueprint};
use crate::mpc::planner::SphereObstacle;
use crate::recording::sample::{Sample, VehicleSnapshot};

/// Trail points kept per vehicle, and the samples between two trail points (6 s at 50 Hz):
/// (points, every) for a few vehicles, and for a swarm, whose trails are most of a
/// recording's data otherwise (each point is sent again at every refresh while it is in the
/// window: 25.7 of ~47 MB in a 75 s swarm of 50); its trails are as long, half as dense.
const TRAIL_FEW: (usize, u64) = (60, 5);
const TRAIL_SWARM: (usize, u64) = (30, 10);
/// Up to this many vehicles every vehicle gets its own series (and every pair its distance);
/// beyond it the plots show swarm aggregates (and leaders' attitude), which stay readable and
/// keep recording cheap.
pub const PER_VEHICLE_UP_TO: usize = 8;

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

/// What the logger remembers between samples.
struct Logger {
    rec: RecordingStream,
    obstacles: Vec<SphereObstacle>,
    paths: Vec<Option<VehiclePaths>>,
    trails: Vec<VecDeque<[f32; 3]>>,
    logged_bodies: Vec<bool>,
    pair_paths: Vec<((u32, u32), String)>,
    planner_seen: (u64, f64, u64),
    /// The series names logged on `plots/planner/term_cost` and `.../slack_m`.
    term_names: Vec<String>,
    slack_names: Vec<String>,
    /// Each formation's links and reference-point paths, formatted once.
    formation_paths: Vec<(String, String)>,
    samples: u64,
    /// The time series (scalars, poses), sent as columns every [`FLUSH_SAMPLES`] samples.
    columns: Columns,
}

/// The logger thread and the queue feeding it.
pub struct RerunThread {
    /// The stream (file, viewer, or memory), for flushing.
    pub stream: RecordingStream,
    feed: Feed<()>,
    /// Ends with the stream flushed, or the flush's error.
    worker: Option<JoinHandle<Result<(), String>>>,
}

impl RerunThread {
    /// Starts the logger thread over `rec`, which logs the default blueprint and `scene`
    /// (whose obstacles the clearances are measured to) before the first sample.
    pub fn start(rec: RecordingStream, scene: StaticScene) -> std::io::Result<Self> {
        let logger = Logger {
            rec: rec.clone(),
            obstacles: scene.obstacles.0.clone(),
            paths: Vec::new(),
            trails: Vec::new(),
            logged_bodies: Vec::new(),
            pair_paths: Vec::new(),
            planner_seen: (0, 0.0, 0),
            term_names: Vec::new(),
            slack_names: Vec::new(),
            formation_paths: Vec::new(),
            samples: 0,
            columns: Columns::default(),
        };
        let (feed, rx) = Feed::new();
        let worker = std::thread::Builder::new()
            .name("quadswarm-rerun".into())
            .spawn(move || {
                send_blueprint(&logger.rec);
                let danger = scene.danger_m;
                log_static_scene(&logger.rec, &scene.obstacles, danger, &scene.paths);
                logger.serve(rx)
            })?;
        Ok(Self {
            stream: rec,
            feed,
            worker: Some(worker),
        })
    }

    /// Queues a sample (in batches), waiting while the queue is full; false when the logger
    /// has stopped.
    pub fn send(&mut self, sample: Arc<Sample>) -> bool {
        self.feed.send(sample)
    }

    /// Hands over the last samples: the thread logs them, sends the buffered series and
    /// flushes the stream while the caller goes on.
    pub fn close(&mut self) {
        self.feed.close(Some(()));
    }

    /// Waits for the thread (closing its queue first if [`RerunThread::close`] was not
    /// called): everything logged is flushed to the stream's sinks when this returns.
    pub fn finish(&mut self) -> Result<(), String> {
        self.close();
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(flushed)) => flushed,
            Some(Err(_)) => {
                // What the thread logged before it panicked still goes out.
                let _ = self.stream.flush_blocking();
                Err("the rerun logger thread panicked".into())
            }
            None => Err("already finished".into()),
        }
    }
}

impl Drop for RerunThread {
    fn drop(&mut self) {
        self.feed.close(None);
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

fn f3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

fn role_color(slot: usize) -> rerun::Color {
    if slot == 0 {
        rerun::Color::from_rgb(230, 60, 60)
    } else {
        rerun::Color::from_rgb(50, 120, 230)
    }
}

impl Logger {
    /// Logs the samples as they come; at the end (finished or dropped) sends the buffered
    /// series and flushes the stream, so the caller need not wait for that itself.
    fn serve(mut self, rx: Receiver<Job<()>>) -> Result<(), String> {
        let mut flushed = std::time::Instant::now();
        // Samples and vehicle rows buffered since the last flush.
        let (mut buffered, mut buffered_rows) = (0u64, 0usize);
        for job in rx {
            match job {
                Job::Samples(batch) => {
                    for s in &batch {
                        self.log(s);
                        buffered += 1;
                        buffered_rows += s.vehicles.len();
                        if buffered >= FLUSH_SAMPLES || buffered_rows >= FLUSH_ROWS {
                            self.columns.flush(&self.rec);
                            (buffered, buffered_rows) = (0, 0);
                            flushed = std::time::Instant::now();
                        }
                    }
                    if flushed.elapsed().as_secs_f64() >= FLUSH_WALL_S {
                        self.columns.flush(&self.rec);
                        (buffered, buffered_rows) = (0, 0);
                        flushed = std::time::Instant::now();
                    }
                }
                Job::Finish(()) => break,
            }
        }
        // Finished or dropped: what is buffered is sent either way.
        self.columns.flush(&self.rec);
        self.rec.flush_blocking().map_err(|e| e.to_string())
    }

    fn ensure(&mut self, id: u32) {
        let k = id as usize;
        if self.paths.len() <= k {
            self.paths.resize_with(k + 1, || None);
            self.trails.resize_with(k + 1, VecDeque::new);
            self.logged_bodies.resize(k + 1, false);
        }
        if self.paths[k].is_none() {
            self.paths[k] = Some(VehiclePaths::new(id));
        }
    }

    /// Index of pair (a, b)'s series path in `pair_paths` (formatted on first use).
    fn pair_index(&mut self, a: u32, b: u32) -> usize {
        match self.pair_paths.binary_search_by_key(&(a, b), |p| p.0) {
            Ok(k) => k,
            Err(k) => {
                self.pair_paths
                    .insert(k, ((a, b), format!("plots/pair_distance_m/{a}-{b}")));
                k
            }
        }
    }

    /// Logs one sample of every vehicle and the run-wide series.
    fn log(&mut self, s: &Sample) {
        let rec = self.rec.clone();
        rec.set_duration_secs("sim_time", s.t_s);
        let rows = &s.vehicles;
        let per_vehicle = rows.len() <= PER_VEHICLE_UP_TO;
        let (trail_points, trail_every) = if per_vehicle { TRAIL_FEW } else { TRAIL_SWARM };
        let trail_now = self.samples.is_multiple_of(trail_every);
        self.samples += 1;
        let (mut min_near, mut min_clear, mut max_form) = (f64::INFINITY, f64::INFINITY, 0.0f64);
        // Each formation's leader position, found once per sample.
        let mut leaders: Vec<Option<DVec3>> = vec![None; s.formations];
        for r in rows.iter().filter(|r| r.slot == 0) {
            if let Some(l) = leaders.get_mut(r.formation) {
                *l = Some(r.state.position);
            }
        }
        for r in rows {
            self.vehicle(&rec, r, per_vehicle, s.t_s);
            let p = &r.state.position;
            if trail_now {
                let trail = &mut self.trails[r.id as usize];
                while trail.len() >= trail_points {
                    trail.pop_front();
                }
                trail.push_back(f3(*p));
            }
            let clearance = self
                .obstacles
                .iter()
                .map(|o| (*p - o.center).length() - o.radius)
                .fold(f64::INFINITY, f64::min);
            let formation_error = (r.slot != 0)
                .then(|| leaders.get(r.formation).copied().flatten())
                .flatten()
                .map(|l| (*p - (l + r.slot_offset)).length());
            if per_vehicle {
                let paths = self.paths[r.id as usize].as_ref().expect("ensured");
                let (c, t) = (&mut self.columns, s.t_s);
                if clearance.is_finite() {
                    c.scalars(&paths.clearance, t, &[clearance]);
                }
                if r.nearest_m.is_finite() {
                    c.scalars(&paths.nearest, t, &[r.nearest_m]);
                }
                if let Some(e) = formation_error {
                    c.scalars(&paths.formation_error, t, &[e]);
                }
            }
            min_clear = min_clear.min(clearance);
            min_near = min_near.min(r.nearest_m);
            max_form = max_form.max(formation_error.unwrap_or(0.0));
        }
        if !per_vehicle {
            swarm_bodies(&mut self.columns, s.t_s, rows);
        }
        self.strips(s, trail_now);
        self.distances(s, per_vehicle, (min_clear, min_near, max_form));
        while self.formation_paths.len() < s.formations {
            let f = self.formation_paths.len();
            self.formation_paths.push((
                format!("world/formations/{f}/links"),
                format!("world/reference/{f}/now"),
            ));
        }
        formation_links(&mut self.columns, &self.formation_paths, s);
        self.planner_series(s);
        self.events(&rec, s);
    }

    /// The trails (when they were refreshed) and the current plans (when they changed) as
    /// line strips, buffered with the other series.
    fn strips(&mut self, s: &Sample, trail_now: bool) {
        let rows = &s.vehicles;
        if trail_now {
            let strips: Vec<Vec<[f32; 3]>> = rows
                .iter()
                .map(|r| self.trails[r.id as usize].iter().copied().collect())
                .collect();
            self.columns.strips("world/trails", s.t_s, strips, None);
        }
        if s.plans_changed {
            let strips: Vec<Vec<[f32; 3]>> = rows
                .iter()
                .filter_map(|r| r.plan.as_ref())
                .map(|pl| {
                    std::iter::once(pl.start_position)
                        .chain(pl.positions.iter().copied())
                        .map(f3)
                        .collect()
                })
                .collect();
            let color = rerun::Color::from_rgb(250, 200, 30);
            self.columns
                .strips("world/plans", s.t_s, strips, Some(color));
        }
    }

    /// A vehicle's pose and body (few vehicles) and its attitude series (few, or a leader).
    fn vehicle(&mut self, rec: &RecordingStream, r: &VehicleSnapshot, per_vehicle: bool, t_s: f64) {
        self.ensure(r.id);
        let k = r.id as usize;
        let paths = self.paths[k].as_ref().expect("ensured");
        let s = &r.state;
        if per_vehicle {
            let q = s.orientation().as_quat();
            self.columns.pose(&paths.pose, t_s, f3(s.position), q);
            if !self.logged_bodies[k] {
                let arms = rerun::Boxes3D::from_centers_and_half_sizes(
                    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
                    [[0.21, 0.02, 0.015], [0.02, 0.21, 0.015]],
                )
                .with_colors([role_color(r.slot)]);
                let _ = rec.log_static(format!("{}/body", paths.pose), &arms);
                let _ = rec.log_static(
                    format!("{}/up", paths.pose),
                    &rerun::Arrows3D::from_vectors([[0.0, 0.0, 0.35]])
                        .with_colors([rerun::Color::from_rgb(40, 200, 80)]),
                );
            }
        }
        if !self.logged_bodies[k] {
            if per_vehicle || r.slot == 0 {
                let _ = rec.log_static(
                    paths.attitude.as_str(),
                    &rerun::SeriesLines::new().with_names([
                        "roll",
                        "pitch",
                        "roll set-point",
                        "pitch set-point",
                    ]),
                );
            }
            self.logged_bodies[k] = true;
        }
        if per_vehicle || r.slot == 0 {
            let a = [
                s.attitude.x,
                s.attitude.y,
                r.attitude_setpoint.x,
                r.attitude_setpoint.y,
            ]
            .map(f64::to_degrees);
            self.columns.scalars(&paths.attitude, t_s, &a);
        }
    }

    /// Pair distances (few vehicles) or the swarm's minima and maximum formation error.
    fn distances(
        &mut self,
        s: &Sample,
        per_vehicle: bool,
        (min_clear, min_near, max_form): (f64, f64, f64),
    ) {
        let rows = &s.vehicles;
        if per_vehicle {
            for i in 0..rows.len() {
                for j in i + 1..rows.len() {
                    let d = (rows[i].state.position - rows[j].state.position).length();
                    let k = self.pair_index(rows[i].id, rows[j].id);
                    self.columns.scalars(&self.pair_paths[k].1, s.t_s, &[d]);
                }
            }
            return;
        }
        let (c, t) = (&mut self.columns, s.t_s);
        if min_clear.is_finite() {
            c.scalars("plots/obstacle_clearance_m/swarm_min", t, &[min_clear]);
        }
        if min_near.is_finite() {
            c.scalars("plots/nearest_vehicle_m/swarm_min", t, &[min_near]);
        }
        c.scalars("plots/formation_error_m/swarm_max", t, &[max_form]);
    }

    /// Mean solve time since the last sample, fallbacks, and the terms' costs.
    fn planner_series(&mut self, s: &Sample) {
        let (solves, total_s, fallbacks) = s.planner;
        let (s0, t0, _) = self.planner_seen;
        let (c, t) = (&mut self.columns, s.t_s);
        if solves > s0 {
            let mean_us = (total_s - t0) * 1e6 / (solves - s0) as f64;
            c.scalars("plots/planner/mean_solve_time_us", t, &[mean_us]);
        }
        c.scalars("plots/planner/fallbacks", t, &[fallbacks as f64]);
        self.planner_seen = s.planner;
        let (c, rec) = (&mut self.columns, &self.rec);
        if let Some(slack) = &s.slack_m {
            let names = &crate::components::RowKind::NAMES;
            let entity = (&mut self.slack_names, "plots/planner/slack_m");
            named_scalars((c, rec), entity, names, slack, s.t_s);
        }
        if let Some(sums) = &s.term_cost_sums {
            let entity = (&mut self.term_names, "plots/planner/term_cost");
            named_scalars((c, rec), entity, &s.term_names, sums, s.t_s);
        }
    }

    /// The run's events (`events/swarm`), each contact that began (`events/contacts`, with
    /// the totals so far) and each plan that relaxed its rows by more than 1 cm
    /// (`events/slack`) since the last sample, as text logs.
    fn events(&self, rec: &RecordingStream, s: &Sample) {
        for e in &s.new_events {
            let text = format!("t = {:.3} s: {}: {}, {}", e.time_s, e.what, e.who, e.detail);
            let _ = rec.log(
                "events/swarm",
                &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::INFO),
            );
        }
        for used in &s.new_slack {
            let text = format!("t = {:.3} s: {}", used.time_s, used.describe());
            let _ = rec.log(
                "events/slack",
                &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::WARN),
            );
        }
        let c = s.contacts;
        for contact in &s.new_contacts {
            let text = format!(
                "contact at t = {:.3} s: {} (so far: vehicle-vehicle {}, vehicle-obstacle {})",
                contact.time_s,
                contact.describe(),
                c.0,
                c.1
            );
            let _ = rec.log(
                "events/contacts",
                &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::WARN),
            );
        }
    }
}

/// One row of named scalars at `t_s` on the entity `path`: one series per name in one
/// entity, as for the attitude plots. The names go out once, as the entity's static
/// `SeriesLines`, when `logged` (kept by the caller) does not hold them yet; a run's names
/// are fixed, so one entity (one chunk per flush, against one per name) keeps rerun's file
/// writer, whose cost goes mostly by chunk, cheaper.
fn named_scalars(
    (columns, rec): (&mut Columns, &RecordingStream),
    (logged, path): (&mut Vec<String>, &str),
    names: &[impl AsRef<str>],
    values: &[f64],
    t_s: f64,
) {
    if logged.len() != names.len() || logged.iter().zip(names).any(|(a, b)| a != b.as_ref()) {
        *logged = names.iter().map(|n| n.as_ref().to_string()).collect();
        let lines = rerun::SeriesLines::new().with_names(logged.iter().map(String::as_str));
        let _ = rec.log_static(path, &lines);
    }
    columns.scalars(path, t_s, values);
}

/// A swarm: every body in one batch (box per vehicle, rotated; up-axis arrows).
fn swarm_bodies(columns: &mut Columns, t_s: f64, rows: &[VehicleSnapshot]) {
    let centers: Vec<[f32; 3]> = rows.iter().map(|r| f3(r.state.position)).collect();
    // The attitude as a quaternion once per vehicle (trigonometry), for the box and the arrow.
    let orientations: Vec<glam::DQuat> = rows.iter().map(|r| r.state.orientation()).collect();
    let quats = orientations
        .iter()
        .map(|q| rerun::Quaternion::from(q.as_quat()));
    let ups = orientations
        .iter()
        .map(|q| f3(*q * DVec3::new(0.0, 0.0, 0.35)));
    let colors = rows.iter().map(|r| role_color(r.slot));
    columns.swarm(t_s, &centers, quats, colors, ups);
}

/// Each formation's leader-to-follower links and its current reference point; `paths[f]` are
/// formation f's (links, reference point).
fn formation_links(columns: &mut Columns, paths: &[(String, String)], s: &Sample) {
    for (f, (links, now_path)) in paths.iter().enumerate().take(s.formations) {
        let members: Vec<&VehicleSnapshot> =
            s.vehicles.iter().filter(|r| r.formation == f).collect();
        let Some(leader) = members.iter().find(|r| r.slot == 0) else {
            continue;
        };
        let lp = f3(leader.state.position);
        let strips: Vec<Vec<[f32; 3]>> = members
            .iter()
            .filter(|r| r.slot != 0)
            .map(|r| vec![lp, f3(r.state.position)])
            .collect();
        let color = rerun::Color::from_unmultiplied_rgba(200, 200, 200, 120);
        columns.strips(links, s.t_s, strips, Some(color));
        let now = f3(leader.reference.position);
        columns.point(now_path, s.t_s, now, 0.08);
    }
}
