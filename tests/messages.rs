//! The run's typed messages: `CollisionStarted` once per contact on entry (what the summary
//! counts), and failover by the observer on `Lost` when a leader and its successor are lost
//! on the same tick.

mod common;

use bevy_ecs::prelude::*;
use quadswarm::prelude::*;
use quadswarm::resources::{CollisionStarted, ContactWith};

/// Every contact message a user system saw.
#[derive(Resource, Default)]
struct Seen(Vec<CollisionStarted>);

fn collect(mut started: MessageReader<CollisionStarted>, mut seen: ResMut<Seen>) {
    seen.0.extend(started.read().copied());
}

/// Two vehicles flying through each other with no planner: they touch.
fn head_on_without_planner() -> ValidScenario {
    common::scenario(
        r#"
        [sim]
        duration_s = 14.0
        [planner]
        enabled = false
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0]]
        start_m = [0.0, 0.0, 2.0]
        waypoints_m = [[12.0, 0.0, 2.0]]
        cruise_speed_mps = 1.0
        ramp_s = 0.0
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0]]
        start_m = [12.0, 0.0, 2.0]
        waypoints_m = [[0.0, 0.0, 2.0]]
        cruise_speed_mps = 1.0
        ramp_s = 0.0
        "#,
    )
}

#[test]
fn every_contact_is_one_collision_started_message_and_the_summary_counts_them() {
    let v = head_on_without_planner();
    let mut sim = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.init_resource::<Seen>()
            .add_systems(SimStep, collect.in_set(SimSystems::Last));
    })
    .unwrap();
    sim.run(None, |_, _| {});
    let seen = sim.world().resource::<Seen>().0.clone();
    let s = sim.summary();
    println!("{seen:?}\n{}", s.table());
    assert!(s.collisions.vehicle_vehicle >= 1, "{:?}", s.collisions);
    let pairs = seen
        .iter()
        .filter(|c| matches!(c.with, ContactWith::Vehicle(_)))
        .count() as u64;
    assert_eq!(pairs, s.collisions.vehicle_vehicle);
    for c in &seen {
        assert_eq!(c.vehicle, 0, "the lower id first: {c:?}");
        assert_eq!(c.with, ContactWith::Vehicle(1));
        // Head-on at 1 m/s each from 12 m apart: they meet near 6 s.
        assert!((4.0..9.0).contains(&c.time_s), "{c:?}");
    }
}

#[test]
fn a_leader_and_its_successor_lost_together_leave_the_next_slot_leading() {
    let text = std::fs::read_to_string(format!(
        "{}/scenarios/leader_loss.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let extra = r#"
[[faults]]
kind = "vehicle_loss"
time_s = 20.0
vehicle = 1
"#;
    let v = common::scenario(&format!("{text}\n{extra}"));
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    let before: Vec<glam::DVec3> = {
        let w = sim.app_mut().world_mut();
        let mut q = w.query::<&Formation>();
        q.iter(w).next().unwrap().offsets.clone()
    };
    sim.step_n((20.1 / v.dt_s).round() as u64);
    let w = sim.app_mut().world_mut();
    let f = w.query::<&Formation>().iter(w).next().unwrap().clone();
    assert_eq!(f.leader_id, 2, "the lowest surviving slot leads");
    assert_eq!(f.offsets[0], glam::DVec3::ZERO);
    for (k, o) in f.offsets.iter().enumerate().skip(1) {
        let want = before[k] - before[2];
        assert!((*o - want).length() < 1e-12, "slot {k}: {o} vs {want}");
    }
    let leader = w
        .query::<(&VehicleId, &Slot)>()
        .iter(w)
        .find(|(id, _)| id.0 == 2)
        .map(|(_, s)| s.0);
    assert_eq!(leader, Some(0));
    let s = sim.summary();
    println!("{:#?}", s.events);
    let what: Vec<&str> = s.events.iter().map(|e| e.what.as_str()).collect();
    assert_eq!(what[..2], ["vehicle_loss", "vehicle_loss"]);
    // The losses are applied in order: vehicle 1 leads for no time, then vehicle 2.
    let failovers: Vec<&str> = s
        .events
        .iter()
        .filter(|e| e.what == "leader_failover")
        .map(|e| e.detail.as_str())
        .collect();
    assert_eq!(
        failovers,
        ["vehicle 1 (slot 1) leads", "vehicle 2 (slot 2) leads"]
    );
    assert!(s.events.iter().all(|e| e.time_s <= 20.1 + 1e-9));
}

#[cfg(feature = "mcap")]
/// The `/events` messages of an MCAP file, decoded with the schema it stores: (level, text,
/// stamp [s]).
fn mcap_events(path: &std::path::Path) -> Vec<(i32, String, f64)> {
    use prost_reflect::{DescriptorPool, DynamicMessage, Value};
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        if msg.channel.topic != "/events" {
            continue;
        }
        let schema = msg.channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, "foxglove.Log");
        let pool = DescriptorPool::decode(schema.data.as_ref()).unwrap();
        let desc = pool.get_message_by_name(&schema.name).unwrap();
        let m = DynamicMessage::decode(desc, msg.data.as_ref()).unwrap();
        let get = |f: &str| m.get_field_by_name(f).unwrap().into_owned();
        let (Value::EnumNumber(level), Value::String(text), Value::Message(stamp)) =
            (get("level"), get("message"), get("timestamp"))
        else {
            panic!("unexpected Log fields");
        };
        let part = |f: &str| match stamp.get_field_by_name(f).unwrap().into_owned() {
            Value::I64(v) => v as f64,
            Value::I32(v) => v as f64,
            other => panic!("{other:?}"),
        };
        out.push((level, text, part("seconds") + part("nanos") * 1e-9));
    }
    out
}

#[cfg(feature = "mcap")]
fn record_to(v: &ValidScenario, name: &str) -> (Summary, common::TempDir, std::path::PathBuf) {
    let dir = common::TempDir::new("messages");
    let path = dir.join(name);
    let mut sim = Simulation::new(v, &SimOptions::default()).unwrap();
    sim.record(&quadswarm::recording::RecordOptions {
        mcap: Some(path.clone()),
        hz: 50.0,
        ..Default::default()
    })
    .unwrap();
    sim.run(None, |_, _| {});
    let (s, errors) = sim.finish();
    assert!(errors.is_empty(), "{errors:?}");
    (s, dir, path)
}

#[cfg(feature = "mcap")]
#[test]
fn contacts_and_events_reach_the_mcap_as_foxglove_logs() {
    let (s, _dir, path) = record_to(&head_on_without_planner(), "head_on.mcap");
    let logs = mcap_events(&path);
    println!("{logs:?}");
    assert_eq!(logs.len() as u64, s.collisions.vehicle_vehicle);
    for (level, text, t) in &logs {
        assert_eq!(*level, 3, "warning");
        assert_eq!(text, "contact: vehicle 0 touched vehicle 1");
        assert!((4.0..9.0).contains(t), "{t}");
    }

    let (s, _dir, path) = record_to(
        &common::scenario_file("leader_loss.toml"),
        "leader_loss.mcap",
    );
    let logs = mcap_events(&path);
    // Info: the run's events; warnings: plans that relaxed rows (no contacts here).
    let (info, warnings): (Vec<_>, Vec<_>) = logs.iter().partition(|l| l.0 == 2);
    println!("{info:?}\n{} slack warnings", warnings.len());
    assert_eq!(info.len(), s.events.len());
    for ((_, text, t), e) in info.iter().zip(&s.events) {
        assert_eq!(*text, format!("{}: {}, {}", e.what, e.who, e.detail));
        assert!((t - e.time_s).abs() < 1e-9, "{t} vs {}", e.time_s);
    }
    assert!(
        warnings
            .iter()
            .all(|w| w.0 == 3 && w.1.starts_with("slack: vehicle "))
    );
}

#[cfg(feature = "rerun")]
#[test]
fn contacts_and_events_reach_rerun_as_text_logs() {
    let v = head_on_without_planner();
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    let (rec, storage) = rerun::RecordingStreamBuilder::new("quadswarm-messages")
        .memory()
        .unwrap();
    sim.add_rerun(rec, true, quadswarm::recording::RecordRate { every: 10 })
        .unwrap();
    sim.run(None, |_, _| {});
    let (s, errors) = sim.finish();
    assert!(errors.is_empty(), "{errors:?}");
    let rows = common::chunks_of(storage.take());
    assert!(s.collisions.vehicle_vehicle >= 1);
    assert_eq!(
        rows.get("/events/contacts").copied().unwrap_or(0) as u64,
        s.collisions.vehicle_vehicle
    );
    assert!(!rows.contains_key("/events/swarm"), "no fault, no event");
}

/// Every slack message a user system saw.
#[derive(Resource, Default)]
struct SlackSeen(Vec<quadswarm::resources::SlackUsed>);

fn collect_slack(
    mut used: MessageReader<quadswarm::resources::SlackUsed>,
    mut seen: ResMut<SlackSeen>,
) {
    seen.0.extend(used.read().copied());
}

#[test]
fn relaxed_plans_are_slack_used_messages_on_planner_ticks() {
    let v = common::scenario_file("crossing.toml");
    let mut sim = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.init_resource::<SlackSeen>()
            .add_systems(SimStep, collect_slack.in_set(SimSystems::Last));
    })
    .unwrap();
    sim.run(None, |_, _| {});
    let seen = sim.world().resource::<SlackSeen>().0.clone();
    let s = sim.summary();
    println!("{} messages; summary slack {:?}", seen.len(), s.slack);
    let limit = quadswarm::resources::SLACK_REPORTED_M;
    assert!(
        s.slack.max_m > limit,
        "the crossing relaxes rows: {:?}",
        s.slack
    );
    assert!(!seen.is_empty());
    let planner_period_s = v.rates.planner_every as f64 * v.dt_s;
    let mut largest = 0.0f64;
    for w in seen.windows(2) {
        assert!(
            w[0].time_s < w[1].time_s || w[0].vehicle < w[1].vehicle,
            "{w:?}"
        );
    }
    for m in &seen {
        assert!(m.slack_m.iter().any(|x| *x > limit), "{m:?}");
        let ticks = m.time_s / planner_period_s;
        assert!(
            (ticks - ticks.round()).abs() < 1e-9,
            "{m:?} not on a planner tick"
        );
        largest = m.slack_m.iter().fold(largest, |a, b| a.max(*b));
    }
    assert!(
        (largest - s.slack.max_m).abs() < 1e-12,
        "{largest} vs {:?}",
        s.slack
    );
}
