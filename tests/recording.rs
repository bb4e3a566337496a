//! Recorded runs read back: the MCAP file through the `mcap` crate's reader, the rerun data
//! through rerun's own decoding (in-memory sink and .rrd file), and an interrupted run.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use quadswarm::prelude::*;
use quadswarm::recording::{RecordOptions, RecordRate};

fn short_paper(duration_s: f64) -> ValidScenario {
    common::scenario_file("paper_constraint.toml")
        .with_duration_s(duration_s)
        .unwrap()
}

/// `file` in a folder of its own, removed when the guard goes.
fn temp_path(tag: &str, file: &str) -> (common::TempDir, std::path::PathBuf) {
    let dir = common::TempDir::new(tag);
    let path = dir.join(file);
    (dir, path)
}

/// Runs the first `duration_s` of the constraint scenario recorded with `options`, and
/// finishes the recordings without an error.
fn record_short_paper(duration_s: f64, options: &RecordOptions) {
    let v = short_paper(duration_s);
    let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
    sim.record(options).expect("recordings open");
    sim.run(None, |_, _| {});
    let (_, errors) = sim.finish();
    assert!(errors.is_empty(), "{errors:?}");
}

/// Every message decoded with its channel's protobuf schema (stored in the file): log times
/// per topic, schema names, and the decoded `/summary`.
fn read_mcap(
    bytes: &[u8],
) -> (
    BTreeMap<String, Vec<u64>>,
    BTreeMap<String, String>,
    Option<prost_reflect::DynamicMessage>,
) {
    let mut times: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let mut schemas: BTreeMap<String, String> = BTreeMap::new();
    let mut summary = None;
    let mut descriptors = BTreeMap::<u16, prost_reflect::MessageDescriptor>::new();
    for msg in mcap::MessageStream::new(bytes).expect("valid MCAP") {
        let msg = msg.expect("message decodes");
        let topic = msg.channel.topic.clone();
        assert_eq!(msg.channel.message_encoding, "protobuf", "{topic}");
        let schema = msg
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(schema.encoding, "protobuf", "{topic}");
        let desc = descriptors.entry(schema.id).or_insert_with(|| {
            let pool = prost_reflect::DescriptorPool::decode(schema.data.as_ref())
                .unwrap_or_else(|e| panic!("{topic}: schema is not a FileDescriptorSet: {e}"));
            pool.get_message_by_name(&schema.name)
                .unwrap_or_else(|| panic!("{topic}: schema {} is not in its set", schema.name))
        });
        let desc = desc.clone();
        let value = prost_reflect::DynamicMessage::decode(desc, msg.data.as_ref())
            .unwrap_or_else(|e| panic!("{topic}: message does not decode: {e}"));
        if topic == "/summary" {
            summary = Some(value);
        }
        schemas.insert(topic.clone(), schema.name.clone());
        times.entry(topic).or_default().push(msg.log_time);
    }
    (times, schemas, summary)
}

fn expect_rerun_content(rows: &BTreeMap<String, usize>, samples: usize) {
    let paths: BTreeSet<&str> = rows.keys().map(|s| s.as_str()).collect();
    for p in [
        "/world/obstacles",
        "/world/obstacles/danger",
        "/world/vehicles/0",
        "/world/vehicles/0/body",
        "/world/vehicles/0/up",
        "/world/trails",
        "/world/plans",
        "/world/reference/0/path",
        "/world/reference/0/now",
        "/world/formations/0/links",
        "/plots/attitude/0",
        "/plots/pair_distance_m/0-1",
        "/plots/obstacle_clearance_m/2",
        "/plots/formation_error_m/1",
        "/plots/planner/mean_solve_time_us",
        "/plots/planner/fallbacks",
        "/plots/planner/term_cost",
        "/plots/planner/slack_m",
    ] {
        assert!(paths.contains(p), "missing {p}; have {paths:?}");
    }
    // A planner plot's named series are one entity (one chunk per flush), not one each.
    for prefix in ["/plots/planner/term_cost/", "/plots/planner/slack_m/"] {
        assert!(
            !paths.iter().any(|p| p.starts_with(prefix)),
            "no entities under {prefix}; have {paths:?}"
        );
    }
    for p in [
        "/world/vehicles/1",
        "/plots/pair_distance_m/1-2",
        "/plots/formation_error_m/2",
    ] {
        assert_eq!(rows[p], samples, "{p}");
    }
    // One static row (the series names), then a row per sample.
    assert_eq!(rows["/plots/attitude/1"], samples + 1);
    // Trails are refreshed every 5th sample.
    assert_eq!(rows["/world/trails"], samples / 5);
    assert_eq!(rows["/world/obstacles"], 1, "static, logged once");
}

#[test]
fn rerun_memory_sink_holds_every_entity_path_and_row() {
    let v = short_paper(4.0);
    let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
    let (rec, storage) = rerun::RecordingStreamBuilder::new("quadswarm-test")
        .memory()
        .expect("memory sink");
    sim.add_rerun(rec, true, RecordRate { every: 10 })
        .expect("rerun sink starts");
    sim.run(None, |_, _| {});
    let (_, errors) = sim.finish();
    assert!(errors.is_empty(), "{errors:?}");
    let rows = common::chunks_of(storage.take());
    expect_rerun_content(&rows, 200);
}

/// Beyond 8 vehicles the rerun sink logs the swarm as batches and aggregate series.
#[test]
fn rerun_swarm_is_batched_and_aggregated() {
    let v = common::scenario_file("swarm50.toml")
        .with_duration_s(2.0)
        .unwrap();
    let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
    let (rec, storage) = rerun::RecordingStreamBuilder::new("quadswarm-swarm")
        .memory()
        .expect("memory sink");
    sim.add_rerun(rec, true, RecordRate { every: 10 })
        .expect("rerun sink starts");
    sim.run(None, |_, _| {});
    let (_, errors) = sim.finish();
    assert!(errors.is_empty(), "{errors:?}");
    let rows = common::chunks_of(storage.take());
    let samples = 100;
    for p in [
        "/world/swarm/bodies",
        "/world/swarm/up",
        "/plots/formation_error_m/swarm_max",
        "/plots/obstacle_clearance_m/swarm_min",
    ] {
        assert_eq!(rows.get(p), Some(&samples), "{p}");
    }
    // A swarm's trails are refreshed every 10th sample.
    assert_eq!(rows["/world/trails"], samples / 10);
    assert!(
        !rows.contains_key("/world/vehicles/1"),
        "no per-vehicle poses"
    );
    assert!(
        !rows.contains_key("/plots/pair_distance_m/0-1"),
        "no pair series"
    );
    // The leader's attitude is still plotted: names once, then a row per sample.
    assert_eq!(rows["/plots/attitude/0"], samples + 1);
}

#[test]
fn rrd_file_decodes_with_rerun() {
    let (_dir, path) = temp_path("rrd", "paper.rrd");
    let options = RecordOptions {
        rrd: Some(path.clone()),
        hz: 50.0,
        ..Default::default()
    };
    record_short_paper(4.0, &options);
    expect_rerun_content(&common::decode_rrd(&path), 200);
}

/// The file is opened before the run and emptied on the writer thread: a recording over a
/// longer, earlier one holds this run only (no tail of the old file after it).
#[test]
fn mcap_over_an_earlier_longer_recording_holds_only_the_new_run() {
    let (_dir, path) = temp_path("over", "over.mcap");
    let options = RecordOptions {
        mcap: Some(path.clone()),
        hz: 50.0,
        ..Default::default()
    };
    let record = |duration_s: f64| {
        record_short_paper(duration_s, &options);
        std::fs::read(&path).unwrap()
    };
    let long = record(6.0);
    let short = record(1.0);
    assert!(
        short.len() < long.len() / 2,
        "{} vs {}",
        short.len(),
        long.len()
    );
    assert!(
        mcap::Summary::read(&short)
            .expect("summary reads")
            .is_some()
    );
    let (times, _, _) = read_mcap(&short);
    assert_eq!(times["/vehicles/0/state"].len(), 50, "1 s at 50 Hz");
    assert_eq!(times["/summary"].len(), 1);
}

#[expect(unsafe_code, reason = "libc::kill on our own child")]
#[test]
fn sigint_stops_the_run_and_leaves_every_recording_readable() {
    let dir = common::TempDir::new("int");
    let (rrd, mcap_path, figures) = (dir.join("int.rrd"), dir.join("int.mcap"), dir.join("figs"));
    let scenario = format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let child = common::bin()
        .args(["run", &scenario, "--duration-s", "100000", "--threads", "1"])
        .arg("--rrd")
        .arg(&rrd)
        .arg("--mcap")
        .arg(&mcap_path)
        .arg("--figures")
        .arg(&figures)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary starts");
    std::thread::sleep(std::time::Duration::from_millis(2500));
    // SAFETY: sends SIGINT to our own child process; no memory is touched.
    let rc = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(rc, 0);
    let out = child.wait_with_output().expect("binary ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted (SIGINT) at t ="), "{stderr}");
    assert!(stderr.contains("contacts"), "summary printed: {stderr}");
    let bytes = std::fs::read(&mcap_path).unwrap();
    assert!(
        mcap::Summary::read(&bytes)
            .expect("summary reads")
            .is_some(),
        "mcap finished"
    );
    let (times, _, _) = read_mcap(&bytes);
    assert_eq!(times["/summary"].len(), 1);
    assert!(times["/vehicles/0/state"].len() > 50);
    let rows = common::decode_rrd(&rrd);
    assert!(rows["/world/vehicles/0"] > 50);
    for stem in [
        "fig3_trajectories_top",
        "fig4_leader_attitude",
        "fig5_distances",
    ] {
        let png = std::fs::read(figures.join(format!("{stem}.png"))).expect("figure written");
        assert!(png.starts_with(b"\x89PNG"), "{stem}.png is a PNG");
    }
}

/// A test sink: hands every sample it is given to `on_sample`; takes samples only if
/// `wants`.
struct Probe<F> {
    wants: bool,
    on_sample: F,
}

impl<F> quadswarm::recording::Sink for Probe<F>
where
    F: FnMut(&quadswarm::recording::sample::Sample) + Send + Sync + 'static,
{
    fn write(&mut self, sample: &std::sync::Arc<quadswarm::recording::sample::Sample>) {
        (self.on_sample)(sample);
    }
    fn finish(
        self: Box<Self>,
        _summary: &quadswarm::summary::Summary,
    ) -> Result<(), quadswarm::recording::RecordError> {
        Ok(())
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
    fn wants_samples(&self) -> bool {
        self.wants
    }
}

/// No sample is taken while no sink wants one (a live view without clients); while any sink
/// does, every sink gets every sample.
#[test]
fn samples_are_taken_only_while_a_sink_wants_them() {
    let run = |sinks: &[bool]| -> Vec<usize> {
        let v = short_paper(1.0);
        let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
        let counters: Vec<_> = sinks
            .iter()
            .map(|&wants| {
                let seen = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
                let count = seen.clone();
                let sink = Probe {
                    wants,
                    on_sample: move |_: &quadswarm::recording::sample::Sample| {
                        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    },
                };
                sim.add_sink(sink, RecordRate { every: 10 });
                seen
            })
            .collect();
        sim.run(None, |_, _| {});
        let (_, errors) = sim.finish();
        assert!(errors.is_empty(), "{errors:?}");
        counters
            .iter()
            .map(|c| c.load(std::sync::atomic::Ordering::Relaxed))
            .collect()
    };
    assert_eq!(run(&[false]), [0], "an idle sink alone: no samples");
    assert_eq!(run(&[false, true]), [50, 50], "1 s at 50 Hz, to both");
}

/// A test sink that notes when it is told to begin finishing and to finish.
struct Ordered {
    name: &'static str,
    log: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl quadswarm::recording::Sink for Ordered {
    fn write(&mut self, _: &std::sync::Arc<quadswarm::recording::sample::Sample>) {}
    fn begin_finish(&mut self, summary: &quadswarm::summary::Summary) {
        let t = summary.sim_time_s;
        self.log
            .lock()
            .unwrap()
            .push(format!("begin {} {t}", self.name));
    }
    fn finish(
        self: Box<Self>,
        summary: &quadswarm::summary::Summary,
    ) -> Result<(), quadswarm::recording::RecordError> {
        let t = summary.sim_time_s;
        self.log
            .lock()
            .unwrap()
            .push(format!("finish {} {t}", self.name));
        Ok(())
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// Every sink is told the run is over (with the final summary) before any is waited for, so
/// sinks with threads of their own (rerun, Foxglove, the figures) finish side by side; then
/// each is finished in the order it was added.
#[test]
fn sinks_begin_finishing_together_then_finish_in_order() {
    let v = short_paper(0.5);
    let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
    let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    for name in ["a", "b"] {
        let log = log.clone();
        sim.add_sink(Ordered { name, log }, RecordRate { every: 10 });
    }
    sim.run(None, |_, _| {});
    let (summary, errors) = sim.finish();
    assert!(errors.is_empty(), "{errors:?}");
    let t = summary.sim_time_s;
    let expected = ["begin a", "begin b", "finish a", "finish b"].map(|s| format!("{s} {t}"));
    assert_eq!(*log.lock().unwrap(), expected);
}

/// The run's messages as the samples carried them: (sample time, message time, what).
type Carried = Vec<(f64, f64, String)>;

/// What a sample carries of the run's messages, appended to `seen`.
fn carry(seen: &std::sync::Mutex<Carried>, s: &quadswarm::recording::sample::Sample) {
    let mut seen = seen.lock().unwrap();
    for e in &s.new_events {
        seen.push((s.t_s, e.time_s, format!("event {} {}", e.what, e.who)));
    }
    for c in &s.new_contacts {
        seen.push((s.t_s, c.time_s, format!("contact {}", c.describe())));
    }
    for l in &s.new_slack {
        seen.push((s.t_s, l.time_s, format!("slack {}", l.describe())));
    }
}

/// Every event, contact and relaxed plan reaches the samples once, in order, at the first
/// sample at or after it, whatever the sample rate: sampling every 7 or 10 ticks carries the
/// same messages as sampling every tick (up to the last sample).
#[test]
fn run_messages_reach_the_samples_once_at_any_rate() {
    for (file, seconds) in [("crossing.toml", 20.0), ("leader_loss.toml", 40.0)] {
        let run = |every: u64| -> (Carried, Vec<quadswarm::resources::Event>) {
            let v = common::scenario_file(file)
                .with_duration_s(seconds)
                .unwrap();
            let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
            let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
            let into = seen.clone();
            let sink = Probe {
                wants: true,
                on_sample: move |s: &quadswarm::recording::sample::Sample| carry(&into, s),
            };
            sim.add_sink(sink, RecordRate { every });
            sim.run(None, |_, _| {});
            let (summary, errors) = sim.finish();
            assert!(errors.is_empty(), "{errors:?}");
            let seen = seen.lock().unwrap().clone();
            (seen, summary.events)
        };
        let (every_tick, events) = run(1);
        assert!(
            every_tick.len() >= 3,
            "{file}: too few messages to test ({})",
            every_tick.len()
        );
        let carried_events = every_tick.iter().filter(|m| m.2.starts_with("event"));
        assert_eq!(carried_events.count(), events.len(), "{file}: events");
        for every in [7, 10] {
            let (sparse, _) = run(every);
            let dt_record = every as f64 * 0.002 + 1e-9;
            for (sample_s, at_s, what) in &sparse {
                assert!(
                    at_s <= sample_s && *sample_s < at_s + dt_record,
                    "{file}, every {every}: {what} at {at_s} s in the sample of {sample_s} s"
                );
            }
            let strip = |m: &Carried| m.iter().map(|x| (x.1, x.2.clone())).collect::<Vec<_>>();
            let (a, b) = (strip(&sparse), strip(&every_tick));
            assert_eq!(
                a[..],
                b[..a.len()],
                "{file}, every {every}: the same messages"
            );
            let last_sample = sparse.last().map_or(0.0, |m| m.0);
            assert!(
                b[a.len()..].iter().all(|m| m.0 > last_sample - dt_record),
                "{file}, every {every}: only the messages after the last sample are missing"
            );
        }
    }
}
