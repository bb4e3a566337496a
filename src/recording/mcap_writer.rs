//! The MCAP writer: formats samples as JSON messages (Foxglove schemas for the scene) and
//! writes them on its own thread, so the simulation pays only for copying a snapshot. The
//! file's content is the same as if it were written inline: samples arrive in order.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

use glam::{DQuat, DVec3};
use serde_json::{Value, json};

use crate::mpc::lower::TranslationalReference;
use crate::mpc::planner::PlanOutcome;
use crate::mpc::quadrotor::QuadState;
use crate::recording::{RecordError, RunContext, schemas};

/// Longest stretch of wall time between chunk flushes [s]: a killed process loses less.
const FLUSH_WALL_S: f64 = 0.5;
/// Longest stretch of simulated time between chunk flushes [s].
const FLUSH_SIM_S: f64 = 1.0;
/// Samples that may wait for the writer before the simulation waits for it.
const QUEUE: usize = 32;

/// A plan made since the last sample.
#[derive(Debug, Clone)]
pub struct PlanSnapshot {
    /// When it was made [s].
    pub made_s: f64,
    /// How it was obtained.
    pub outcome: Option<PlanOutcome>,
    /// Start position [m].
    pub start_position: DVec3,
    /// Predicted positions [m].
    pub positions: Vec<DVec3>,
    /// Planned accelerations [m/s²].
    pub accelerations: Vec<DVec3>,
    /// Each term's cost, in `Sample::term_names` order.
    pub term_costs: Vec<f64>,
    /// Wall time of the solve [µs] (NaN: unknown).
    pub solve_time_us: f64,
    /// Largest violation of its soft rows per kind (vehicle, obstacle, ground, other) [m].
    pub slack_m: [f64; 4],
}

/// One vehicle at one sample.
#[derive(Debug, Clone)]
pub struct VehicleSnapshot {
    /// Vehicle id.
    pub id: u32,
    /// Rigid-body state.
    pub state: QuadState,
    /// Rotor speeds [rad/s].
    pub rotors: [f64; 4],
    /// Position reference.
    pub reference: TranslationalReference,
    /// Thrust U1 [N].
    pub thrust_n: f64,
    /// Attitude set-point [rad].
    pub attitude_setpoint: DVec3,
    /// Commanded U2, U3 [N], U4 [N m].
    pub torques: DVec3,
    /// Formation index.
    pub formation: usize,
    /// Slot (0 = leader).
    pub slot: usize,
    /// The slot's current offset from the leader [m].
    pub slot_offset: DVec3,
    /// A new plan, if one was made since the last sample.
    pub plan: Option<PlanSnapshot>,
}

/// Everything one sample writes.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Sample time [ns].
    pub ns: u64,
    /// Sample time [s].
    pub t_s: f64,
    /// Planner term names (for the plans' `term_costs`).
    pub term_names: Arc<[String]>,
    /// Vehicles, sorted by id.
    pub vehicles: Vec<VehicleSnapshot>,
}

enum Job {
    Sample(Box<Sample>),
    Finish(Value),
}

struct Channels {
    state: u16,
    setpoint: u16,
    plan: u16,
}

struct Writer {
    mcap: mcap::Writer<BufWriter<File>>,
    schema_state: u16,
    schema_setpoint: u16,
    schema_plan: u16,
    tf: u16,
    scene: u16,
    summary_schema: u16,
    vehicles: Vec<Option<Channels>>,
    body_sent: Vec<bool>,
    buf: String,
    sequence: u32,
    last_flush_wall: Instant,
    last_flush_ns: u64,
    last_ns: u64,
}

fn num(b: &mut String, v: f64) {
    if v.is_finite() {
        b.push_str(ryu::Buffer::new().format_finite(v));
    } else {
        b.push_str("null");
    }
}

fn arr3(b: &mut String, v: DVec3) {
    b.push('[');
    num(b, v.x);
    b.push(',');
    num(b, v.y);
    b.push(',');
    num(b, v.z);
    b.push(']');
}

fn xyz(b: &mut String, v: DVec3) {
    b.push_str("{\"x\":");
    num(b, v.x);
    b.push_str(",\"y\":");
    num(b, v.y);
    b.push_str(",\"z\":");
    num(b, v.z);
    b.push('}');
}

fn v3(v: DVec3) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

fn arr(v: DVec3) -> Value {
    json!([v.x, v.y, v.z])
}

fn quat(q: DQuat) -> Value {
    json!({"x": q.x, "y": q.y, "z": q.z, "w": q.w})
}

fn stamp(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

fn entity(ns: u64, id: String, frame: &str, lifetime_ns: u64) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    m.insert("timestamp".into(), stamp(ns));
    m.insert("frame_id".into(), json!(frame));
    m.insert("id".into(), json!(id));
    m.insert("lifetime".into(), stamp(lifetime_ns));
    m.insert("frame_locked".into(), json!(false));
    for k in [
        "metadata",
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ] {
        m.insert(k.into(), json!([]));
    }
    m
}

fn identity_pose(at: DVec3) -> Value {
    json!({"position": v3(at), "orientation": quat(DQuat::IDENTITY)})
}

fn outcome_name(o: Option<PlanOutcome>) -> &'static str {
    match o {
        Some(PlanOutcome::ClosedForm) | None => "closed_form",
        Some(PlanOutcome::Solved) => "solved",
        Some(PlanOutcome::ShiftedPrevious) => "shifted_previous",
        Some(PlanOutcome::Brake) => "brake",
    }
}

/// The writer thread and the queue feeding it.
pub struct WriterThread {
    tx: Option<SyncSender<Job>>,
    worker: Option<JoinHandle<Result<(), String>>>,
}

impl WriterThread {
    /// Creates the file, its schemas and channels, writes the run context (`/scenario`) and the
    /// static obstacles (danger shells of `danger_m`, if positive), and starts the thread.
    pub fn create(
        path: &std::path::Path,
        context: &RunContext,
        danger_m: f64,
    ) -> Result<Self, RecordError> {
        let obstacles = context.spheres();
        let p = path.display().to_string();
        let err = |e: &dyn std::fmt::Display| RecordError::Mcap {
            path: p.clone(),
            message: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .compression_level(1)
            .compression_threads(0)
            .profile("")
            .library(concat!("quadswarm ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| err(&e))?;
        let js = "jsonschema";
        let none = BTreeMap::new();
        let mut add = |name: &str, schema: &str| mcap.add_schema(name, js, schema.as_bytes());
        let schema_state =
            add("quadswarm.VehicleState", schemas::VEHICLE_STATE).map_err(|e| err(&e))?;
        let schema_setpoint = add("quadswarm.Setpoint", schemas::SETPOINT).map_err(|e| err(&e))?;
        let schema_plan = add("quadswarm.Plan", schemas::PLAN).map_err(|e| err(&e))?;
        let summary_schema = add("quadswarm.Summary", schemas::SUMMARY).map_err(|e| err(&e))?;
        let context_schema = add("quadswarm.Scenario", schemas::SCENARIO).map_err(|e| err(&e))?;
        let tf_schema =
            add("foxglove.FrameTransform", &schemas::frame_transform()).map_err(|e| err(&e))?;
        let scene_schema =
            add("foxglove.SceneUpdate", &schemas::scene_update()).map_err(|e| err(&e))?;
        let tf = mcap
            .add_channel(tf_schema, "/tf", "json", &none)
            .map_err(|e| err(&e))?;
        let scene = mcap
            .add_channel(scene_schema, "/scene", "json", &none)
            .map_err(|e| err(&e))?;
        let statics = mcap
            .add_channel(scene_schema, "/scene/obstacles", "json", &none)
            .map_err(|e| err(&e))?;
        let context_ch = mcap
            .add_channel(context_schema, "/scenario", "json", &none)
            .map_err(|e| err(&e))?;
        let mut w = Writer {
            mcap,
            schema_state,
            schema_setpoint,
            schema_plan,
            tf,
            scene,
            summary_schema,
            vehicles: Vec::new(),
            body_sent: Vec::new(),
            buf: String::with_capacity(1024),
            sequence: 0,
            last_flush_wall: Instant::now(),
            last_flush_ns: 0,
            last_ns: 0,
        };
        let ctx = serde_json::to_value(context).map_err(|e| err(&e))?;
        w.write(context_ch, 0, &ctx).map_err(|e| err(&e))?;
        let mut entities = Vec::new();
        for (k, o) in obstacles.iter().enumerate() {
            let mut e = entity(0, format!("obstacle/{k}"), "world", 0);
            let d = 2.0 * o.radius;
            let mut spheres = vec![
                json!({"pose": identity_pose(o.center), "size": v3(DVec3::splat(d)), "color": color(0.8, 0.3, 0.2, 0.9)}),
            ];
            if danger_m > 0.0 {
                let dd = 2.0 * (o.radius + danger_m);
                spheres.push(json!({"pose": identity_pose(o.center), "size": v3(DVec3::splat(dd)), "color": color(1.0, 0.6, 0.1, 0.12)}));
            }
            e.insert("spheres".into(), Value::Array(spheres));
            entities.push(Value::Object(e));
        }
        let msg = json!({"deletions": [], "entities": entities});
        w.write(statics, 0, &msg).map_err(|e| err(&e))?;

        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let worker = std::thread::Builder::new()
            .name("quadswarm-mcap".into())
            .spawn(move || w.serve(rx))
            .map_err(|e| err(&e))?;
        Ok(Self {
            tx: Some(tx),
            worker: Some(worker),
        })
    }

    /// Queues a sample, waiting while the queue is full; false when the writer has stopped
    /// (its error comes from [`WriterThread::finish`]).
    pub fn send(&self, sample: Sample) -> bool {
        self.tx
            .as_ref()
            .is_some_and(|tx| tx.send(Job::Sample(Box::new(sample))).is_ok())
    }

    /// Writes the summary message, closes the file and ends the thread.
    pub fn finish(&mut self, summary: Value) -> Result<(), String> {
        let Some(tx) = self.tx.take() else {
            return Err("already finished".into());
        };
        let _ = tx.send(Job::Finish(summary));
        drop(tx);
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err("the MCAP writer thread panicked".into()),
            None => Err("already finished".into()),
        }
    }
}

impl Drop for WriterThread {
    /// Without `finish` (a panic upstream, a forgotten call) the file is still closed
    /// properly, without the summary message.
    fn drop(&mut self) {
        self.tx.take();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

impl Writer {
    fn write(&mut self, channel: u16, ns: u64, v: &Value) -> mcap::McapResult<()> {
        let data = serde_json::to_vec(v).unwrap_or_default();
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.mcap.write_to_known_channel(&header, &data)
    }

    fn write_buf(&mut self, channel: u16, ns: u64) -> mcap::McapResult<()> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.mcap
            .write_to_known_channel(&header, self.buf.as_bytes())
    }

    fn channels(&mut self, id: u32) -> mcap::McapResult<&Channels> {
        let k = id as usize;
        if self.vehicles.len() <= k {
            self.vehicles.resize_with(k + 1, || None);
            self.body_sent.resize(k + 1, false);
        }
        if self.vehicles[k].is_none() {
            let none = BTreeMap::new();
            let state = self.mcap.add_channel(
                self.schema_state,
                &format!("/vehicles/{id}/state"),
                "json",
                &none,
            )?;
            let setpoint = self.mcap.add_channel(
                self.schema_setpoint,
                &format!("/vehicles/{id}/setpoint"),
                "json",
                &none,
            )?;
            let plan = self.mcap.add_channel(
                self.schema_plan,
                &format!("/vehicles/{id}/plan"),
                "json",
                &none,
            )?;
            self.vehicles[k] = Some(Channels {
                state,
                setpoint,
                plan,
            });
        }
        Ok(self.vehicles[k].as_ref().expect("set above"))
    }

    fn serve(mut self, rx: Receiver<Job>) -> Result<(), String> {
        let mut error: Option<String> = None;
        let mut summary = None;
        for job in rx {
            match job {
                Job::Sample(s) => {
                    // After the first error the rest is not written; the error is reported.
                    if error.is_none()
                        && let Err(e) = self.write_sample(&s)
                    {
                        error = Some(e.to_string());
                    }
                }
                Job::Finish(v) => {
                    summary = Some(v);
                    break;
                }
            }
        }
        let closed = (|| -> mcap::McapResult<()> {
            if let Some(v) = summary {
                let ch = self.mcap.add_channel(
                    self.summary_schema,
                    "/summary",
                    "json",
                    &BTreeMap::new(),
                )?;
                let t = self.last_ns;
                self.write(ch, t, &v)?;
            }
            self.mcap.finish().map(|_| ())
        })();
        match (error, closed) {
            (Some(e), _) => Err(e),
            (None, Err(e)) => Err(e.to_string()),
            (None, Ok(())) => Ok(()),
        }
    }

    fn write_sample(&mut self, sample: &Sample) -> mcap::McapResult<()> {
        let w = self;
        let (ns, t) = (sample.ns, sample.t_s);
        let mut scene_entities = Vec::with_capacity(2 * sample.vehicles.len());
        let mut plans_changed = false;
        for v in &sample.vehicles {
            let s = &v.state;
            let id = v.id;
            let ch = w.channels(id)?;
            let (state_ch, setpoint_ch, plan_ch) = (ch.state, ch.setpoint, ch.plan);
            // The per-sample messages are written by hand into one reused buffer: building
            // serde_json values for them cost more than the simulation itself.
            let b = &mut w.buf;
            b.clear();
            b.push_str("{\"t_s\":");
            num(b, t);
            let _ = write!(b, ",\"vehicle\":{},\"position_m\":", id);
            arr3(b, s.position);
            b.push_str(",\"velocity_mps\":");
            arr3(b, s.velocity);
            b.push_str(",\"attitude_rad\":");
            arr3(b, s.attitude);
            b.push_str(",\"rates_radps\":");
            arr3(b, s.rates);
            b.push_str(",\"rotor_speeds_radps\":[");
            for (k, w_) in v.rotors.iter().enumerate() {
                if k > 0 {
                    b.push(',');
                }
                num(b, *w_);
            }
            let _ = write!(
                b,
                "],\"formation\":{},\"slot\":{},\"slot_offset_m\":",
                v.formation, v.slot
            );
            arr3(b, v.slot_offset);
            b.push('}');
            w.write_buf(state_ch, ns)?;
            let b = &mut w.buf;
            b.clear();
            b.push_str("{\"t_s\":");
            num(b, t);
            let _ = write!(b, ",\"vehicle\":{},\"reference_position_m\":", id);
            arr3(b, v.reference.position);
            b.push_str(",\"reference_velocity_mps\":");
            arr3(b, v.reference.velocity);
            b.push_str(",\"reference_acceleration_mps2\":");
            arr3(b, v.reference.acceleration);
            b.push_str(",\"thrust_n\":");
            num(b, v.thrust_n);
            b.push_str(",\"attitude_setpoint_rad\":");
            arr3(b, v.attitude_setpoint);
            b.push_str(",\"torques\":");
            arr3(b, v.torques);
            b.push('}');
            w.write_buf(setpoint_ch, ns)?;
            let q = s.orientation();
            let b = &mut w.buf;
            b.clear();
            let _ = write!(
                b,
                "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"parent_frame_id\":\"world\",\"child_frame_id\":\"vehicle/{}\",\"translation\":",
                ns / 1_000_000_000,
                ns % 1_000_000_000,
                id
            );
            xyz(b, s.position);
            b.push_str(",\"rotation\":{\"x\":");
            num(b, q.x);
            b.push_str(",\"y\":");
            num(b, q.y);
            b.push_str(",\"z\":");
            num(b, q.z);
            b.push_str(",\"w\":");
            num(b, q.w);
            b.push_str("}}");
            let tf = w.tf;
            w.write_buf(tf, ns)?;
            let k = id as usize;
            if !w.body_sent[k] {
                // Frame-locked to the vehicle's frame, lifetime forever: sent once, it follows /tf.
                w.body_sent[k] = true;
                let mut body_e =
                    entity(ns, format!("vehicle/{}", id), &format!("vehicle/{}", id), 0);
                body_e.insert("frame_locked".into(), json!(true));
                body_e.insert("cubes".into(), json!([{"pose": identity_pose(DVec3::ZERO), "size": v3(DVec3::new(0.42, 0.42, 0.06)), "color": color(0.2, 0.5, 0.9, 1.0)}]));
                let up = DQuat::from_rotation_arc(DVec3::X, DVec3::Z);
                body_e.insert("arrows".into(), json!([{"pose": {"position": v3(DVec3::ZERO), "orientation": quat(up)}, "shaft_length": 0.3, "shaft_diameter": 0.02, "head_length": 0.08, "head_diameter": 0.05, "color": color(0.1, 0.9, 0.3, 1.0)}]));
                scene_entities.push(Value::Object(body_e));
            }
            if let Some(plan) = &v.plan {
                plans_changed = true;
                let mut line = entity(ns, format!("plan/{id}"), "world", 0);
                let pts: Vec<Value> = std::iter::once(plan.start_position)
                    .chain(plan.positions.iter().copied())
                    .map(v3)
                    .collect();
                line.insert("lines".into(), json!([{"type": 0, "pose": identity_pose(DVec3::ZERO), "thickness": 0.03, "scale_invariant": false,
                    "points": pts, "color": color(1.0, 0.8, 0.1, 1.0), "colors": [], "indices": []}]));
                scene_entities.push(Value::Object(line));
                let solve_us = plan.solve_time_us;
                let msg = json!({"t_s": plan.made_s, "vehicle": id, "outcome": outcome_name(plan.outcome),
                    "solve_time_us": solve_us.is_finite().then_some(solve_us),
                    "start_position_m": arr(plan.start_position),
                    "positions_m": plan.positions.iter().map(|p| arr(*p)).collect::<Vec<_>>(),
                    "accelerations_mps2": plan.accelerations.iter().map(|a| arr(*a)).collect::<Vec<_>>(),
                    "slack_m": crate::components::RowKind::NAMES.iter().zip(plan.slack_m).map(|(n, v)| (n.to_string(), json!(v))).collect::<serde_json::Map<_, _>>(),
                    "term_costs": sample.term_names.iter().zip(&plan.term_costs).map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()});
                w.write(plan_ch, ns, &msg)?;
            }
        }
        // Scene updates only when something changed: new plans (every planner tick) or the
        // first sample's vehicle bodies.
        if !scene_entities.is_empty() || plans_changed {
            let scene = json!({"deletions": [], "entities": scene_entities});
            w.write(w.scene, ns, &scene)?;
        }
        w.last_ns = ns;
        let sim_since = (ns - w.last_flush_ns.min(ns)) as f64 * 1e-9;
        if w.last_flush_wall.elapsed().as_secs_f64() >= FLUSH_WALL_S || sim_since >= FLUSH_SIM_S {
            w.mcap.flush()?;
            w.last_flush_wall = Instant::now();
            w.last_flush_ns = ns;
        }
        Ok(())
    }
}
