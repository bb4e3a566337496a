//! The MCAP sink: per-vehicle JSON channels plus Foxglove transforms and scene updates.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::sync::Mutex;
use std::time::Instant;

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};
use serde_json::{Value, json};

use crate::components::{
    AttitudeSetpoint, Formation, MemberOf, Plan, PlannerStats, PlannerTermCosts, RigidBody,
    RotorCommand, RotorSpeeds, TrackingReference, VehicleId,
};
use crate::mpc::planner::PlanOutcome;
use crate::recording::{RecordError, RunContext, sample_time_ns, schemas};
use crate::resources::{PlannerTerms, SimClock};
use crate::summary::Summary;

/// Longest stretch of wall time between chunk flushes [s]: a killed process loses less.
const FLUSH_WALL_S: f64 = 0.5;
/// Longest stretch of simulated time between chunk flushes [s].
const FLUSH_SIM_S: f64 = 1.0;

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
    last_plan_tick: Vec<Option<u64>>,
    body_sent: Vec<bool>,
    buf: String,
    sequence: u32,
    last_flush_wall: Instant,
    last_flush_ns: u64,
    last_ns: u64,
}

/// The open MCAP file. Errors are kept and reported by [`McapSink::finish`]; a failed write
/// never stops the simulation.
#[derive(Resource)]
pub struct McapSink {
    path: String,
    inner: Mutex<Option<Writer>>,
    error: Mutex<Option<String>>,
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

impl McapSink {
    /// Creates the file, its schemas and shared channels, and writes the run context
    /// (`/scenario`) and the static obstacles (with danger shells of `danger_m`, if positive).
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
            last_plan_tick: Vec::new(),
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
        Ok(Self {
            path: p,
            inner: Mutex::new(Some(w)),
            error: Mutex::new(None),
        })
    }

    fn fail(&self, e: impl std::fmt::Display) {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(e.to_string());
        }
    }

    /// Writes the summary message, then the summary section and indexes, and closes the file.
    pub fn finish(&self, summary: &Summary) -> Result<(), RecordError> {
        let err = |m: String| RecordError::Mcap {
            path: self.path.clone(),
            message: m,
        };
        let taken = self.inner.lock().unwrap_or_else(|p| p.into_inner()).take();
        let Some(mut w) = taken else {
            return Err(err("already finished".into()));
        };
        let result = (|| -> mcap::McapResult<()> {
            let ch = w
                .mcap
                .add_channel(w.summary_schema, "/summary", "json", &BTreeMap::new())?;
            let value = serde_json::to_value(summary).unwrap_or(Value::Null);
            let t = w.last_ns;
            w.write(ch, t, &value)?;
            w.mcap.finish()?;
            Ok(())
        })();
        if let Some(e) = self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(err(e));
        }
        result.map_err(|e| err(e.to_string()))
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
            self.last_plan_tick.resize(k + 1, None);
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

/// Writes one sample of every vehicle: state, set-points, new plans, transforms and the scene.
pub fn record_mcap(
    clock: Res<SimClock>,
    sink: Res<McapSink>,
    terms: Option<Res<PlannerTerms>>,
    vehicles: Query<VehicleRow>,
    formations: Query<&Formation>,
) {
    let names = terms.map(|t| t.names()).unwrap_or_default();
    let mut guard = sink.inner.lock().unwrap_or_else(|p| p.into_inner());
    let Some(w) = guard.as_mut() else { return };
    let ns = sample_time_ns(&clock);
    let t = ns as f64 * 1e-9;
    let mut rows: Vec<VehicleRow> = vehicles.iter().collect();
    rows.sort_unstable_by_key(|r| r.0.0);
    let mut scene_entities = Vec::with_capacity(2 * rows.len());
    let result = (|| -> mcap::McapResult<()> {
        let mut plans_changed = false;
        for (id, body, rotors, reference, setpoint, command, plan, costs, member, stats) in &rows {
            let (formation, slot_offset) =
                formations
                    .get(member.formation)
                    .map_or((u32::MAX as usize, DVec3::NAN), |f| {
                        let o = f.offsets.get(member.slot).copied();
                        (f.index, o.unwrap_or(DVec3::NAN))
                    });
            let s = &body.0;
            let ch = w.channels(id.0)?;
            let (state_ch, setpoint_ch, plan_ch) = (ch.state, ch.setpoint, ch.plan);
            // The per-sample messages are written by hand into one reused buffer: building
            // serde_json values for them cost more than the simulation itself.
            let b = &mut w.buf;
            b.clear();
            b.push_str("{\"t_s\":");
            num(b, t);
            let _ = write!(b, ",\"vehicle\":{},\"position_m\":", id.0);
            arr3(b, s.position);
            b.push_str(",\"velocity_mps\":");
            arr3(b, s.velocity);
            b.push_str(",\"attitude_rad\":");
            arr3(b, s.attitude);
            b.push_str(",\"rates_radps\":");
            arr3(b, s.rates);
            b.push_str(",\"rotor_speeds_radps\":[");
            for (k, w_) in rotors.omega_radps.iter().enumerate() {
                if k > 0 {
                    b.push(',');
                }
                num(b, *w_);
            }
            let _ = write!(
                b,
                "],\"formation\":{formation},\"slot\":{},\"slot_offset_m\":",
                member.slot
            );
            arr3(b, slot_offset);
            b.push('}');
            w.write_buf(state_ch, ns)?;
            let b = &mut w.buf;
            b.clear();
            b.push_str("{\"t_s\":");
            num(b, t);
            let _ = write!(b, ",\"vehicle\":{},\"reference_position_m\":", id.0);
            arr3(b, reference.0.position);
            b.push_str(",\"reference_velocity_mps\":");
            arr3(b, reference.0.velocity);
            b.push_str(",\"reference_acceleration_mps2\":");
            arr3(b, reference.0.acceleration);
            b.push_str(",\"thrust_n\":");
            num(b, setpoint.0.thrust_n);
            b.push_str(",\"attitude_setpoint_rad\":");
            arr3(b, setpoint.0.attitude_rad);
            b.push_str(",\"torques\":");
            arr3(b, DVec3::new(command.u2_n, command.u3_n, command.u4_nm));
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
                id.0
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
            let k = id.0 as usize;
            if !w.body_sent[k] {
                // Frame-locked to the vehicle's frame, lifetime forever: sent once, it follows /tf.
                w.body_sent[k] = true;
                let mut body_e = entity(
                    ns,
                    format!("vehicle/{}", id.0),
                    &format!("vehicle/{}", id.0),
                    0,
                );
                body_e.insert("frame_locked".into(), json!(true));
                body_e.insert("cubes".into(), json!([{"pose": identity_pose(DVec3::ZERO), "size": v3(DVec3::new(0.42, 0.42, 0.06)), "color": color(0.2, 0.5, 0.9, 1.0)}]));
                let up = DQuat::from_rotation_arc(DVec3::X, DVec3::Z);
                body_e.insert("arrows".into(), json!([{"pose": {"position": v3(DVec3::ZERO), "orientation": quat(up)}, "shaft_length": 0.3, "shaft_diameter": 0.02, "head_length": 0.08, "head_diameter": 0.05, "color": color(0.1, 0.9, 0.3, 1.0)}]));
                scene_entities.push(Value::Object(body_e));
            }
            if let Some(plan) = plan.filter(|p| p.tick.is_some() && w.last_plan_tick[k] != p.tick) {
                w.last_plan_tick[k] = plan.tick;
                plans_changed = true;
                let mut line = entity(ns, format!("plan/{}", id.0), "world", 0);
                let pts: Vec<Value> = std::iter::once(plan.start_position)
                    .chain(plan.positions.iter().copied())
                    .map(v3)
                    .collect();
                line.insert("lines".into(), json!([{"type": 0, "pose": identity_pose(DVec3::ZERO), "thickness": 0.03, "scale_invariant": false,
                    "points": pts, "color": color(1.0, 0.8, 0.1, 1.0), "colors": [], "indices": []}]));
                scene_entities.push(Value::Object(line));
                let made = plan.tick.unwrap_or(0) as f64 * clock.dt_s;
                let solve_us = stats.map_or(f64::NAN, |s| s.0.last_us);
                let msg = json!({"t_s": made, "vehicle": id.0, "outcome": outcome_name(plan.outcome),
                    "solve_time_us": solve_us.is_finite().then_some(solve_us),
                    "start_position_m": arr(plan.start_position),
                    "positions_m": plan.positions.iter().map(|p| arr(*p)).collect::<Vec<_>>(),
                    "accelerations_mps2": plan.accelerations.iter().map(|a| arr(*a)).collect::<Vec<_>>(),
                    "term_costs": names.iter().zip(costs.map(|c| c.last.as_slice()).unwrap_or(&[])).map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>()});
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
    })();
    if let Err(e) = result {
        drop(guard);
        sink.fail(e);
    }
}
