//! The writer thread: takes samples from the simulation and logs them on the run's Foxglove
//! context, whose sinks are the MCAP file and the live server's clients. The simulation pays
//! only for copying a snapshot; encoding, compression and sending happen here, in order.

use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::Instant;

use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use foxglove::{Channel, ChannelId, Context, Encode, McapWriteOptions, McapWriterHandle, SinkId};

use super::live::LiveServer;
use super::messages::{Plan, Scenario, Setpoint, VehicleState};
use super::scene;
use crate::recording::batch::{Feed, Job};
use crate::recording::sample::Sample;
use crate::recording::{RecordError, RunContext};
use crate::summary::Summary;

/// Longest stretch of wall time between chunk flushes [s]: a killed process loses less.
const FLUSH_WALL_S: f64 = 0.5;
/// Longest stretch of simulated time between chunk flushes [s].
const FLUSH_SIM_S: f64 = 1.0;

/// Where the samples go.
#[derive(Debug, Clone, Default)]
pub struct Targets {
    /// An MCAP file.
    pub mcap: Option<PathBuf>,
    /// A Foxglove WebSocket server on this address (port 0: any free port).
    pub live: Option<SocketAddr>,
}

struct VehicleChannels {
    state: Channel<VehicleState>,
    setpoint: Channel<Setpoint>,
    plan: Channel<Plan>,
}

/// What a client that connects late is sent again.
struct Statics {
    scenario: Scenario,
    obstacles: SceneUpdate,
    /// Vehicles whose bodies are on `/scene`, and when they were first sent [ns].
    bodies: Vec<(u32, u64)>,
    /// Whether vehicle id k is in `bodies`.
    has_body: Vec<bool>,
}

struct Writer {
    ctx: Arc<Context>,
    mcap: Option<(String, McapWriterHandle<BufWriter<File>>)>,
    live: Option<LiveServer>,
    tf: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    links: Channel<SceneUpdate>,
    obstacles: Channel<SceneUpdate>,
    scenario: Channel<Scenario>,
    summary: Channel<Summary>,
    /// `/events` (`foxglove.Log`), opened at the run's first event or contact.
    events: Option<Channel<Log>>,
    vehicles: Vec<Option<VehicleChannels>>,
    statics: Statics,
    last_flush_wall: Instant,
    last_flush_ns: u64,
    last_ns: u64,
}

/// The writer thread and the queue feeding it.
pub struct WriterThread {
    feed: Feed<Box<Summary>>,
    worker: Option<JoinHandle<Result<(), String>>>,
    live_addr: Option<SocketAddr>,
}

fn mcap_options() -> McapWriteOptions {
    McapWriteOptions::new()
        .compression(Some(foxglove::McapCompression::Zstd))
        .chunk_size(Some(1 << 20))
        .compression_level(1)
        .compression_threads(0)
        .profile("")
}

fn open_mcap(
    ctx: &Arc<Context>,
    path: &std::path::Path,
) -> Result<McapWriterHandle<BufWriter<File>>, RecordError> {
    let err = |message: String| RecordError::Mcap {
        path: path.display().to_string(),
        message,
    };
    let file = File::create(path).map_err(|e| err(e.to_string()))?;
    ctx.mcap_writer_with_options(mcap_options())
        .create(BufWriter::new(file))
        .map_err(|e| err(e.to_string()))
}

impl WriterThread {
    /// Opens the targets on a new Foxglove context, logs the run context (`/scenario`) and
    /// the static obstacles (danger shells of `danger_m`, if positive), and starts the thread.
    pub fn create(
        targets: &Targets,
        context: &RunContext,
        danger_m: f64,
    ) -> Result<Self, RecordError> {
        let ctx = Context::new();
        let mcap = match &targets.mcap {
            Some(p) => Some((p.display().to_string(), open_mcap(&ctx, p)?)),
            None => None,
        };
        let live = match targets.live {
            Some(addr) => Some(LiveServer::start(&ctx, addr, &context.name)?),
            None => None,
        };
        let live_addr = live.as_ref().map(|l| l.addr);
        let channel = |topic: &str| ctx.channel_builder(topic);
        let w = Writer {
            tf: channel("/tf").build(),
            scene: channel("/scene").build(),
            links: channel("/scene/links").build(),
            obstacles: channel("/scene/obstacles").build(),
            scenario: channel("/scenario").build(),
            summary: channel("/summary").build(),
            events: None,
            vehicles: Vec::new(),
            statics: Statics {
                scenario: Scenario::of(context),
                obstacles: scene::obstacles(context, danger_m),
                bodies: Vec::new(),
                has_body: Vec::new(),
            },
            ctx,
            mcap,
            live,
            last_flush_wall: Instant::now(),
            last_flush_ns: 0,
            last_ns: 0,
        };
        w.scenario.log_with_time(&w.statics.scenario, 0u64);
        w.obstacles.log_with_time(&w.statics.obstacles, 0u64);
        let (feed, rx) = Feed::new();
        let worker = std::thread::Builder::new()
            .name("quadswarm-foxglove".into())
            .spawn(move || w.serve(rx))
            .map_err(|_| RecordError::Thread("Foxglove"))?;
        Ok(Self {
            feed,
            worker: Some(worker),
            live_addr,
        })
    }

    /// The live server's address, when there is one.
    pub fn live_addr(&self) -> Option<SocketAddr> {
        self.live_addr
    }

    /// Queues a sample (in batches), waiting while the queue is full; false when the writer
    /// has stopped (its error comes from [`WriterThread::finish`]).
    pub fn send(&mut self, sample: Arc<Sample>) -> bool {
        self.feed.send(sample)
    }

    /// Logs the summary message, closes the file, stops the server and ends the thread.
    pub fn finish(&mut self, summary: Summary) -> Result<(), String> {
        if !self.feed.close(Some(Box::new(summary))) {
            return Err("already finished".into());
        }
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err("the Foxglove writer thread panicked".into()),
            None => Err("already finished".into()),
        }
    }
}

impl Drop for WriterThread {
    /// Without `finish` (a panic upstream, a forgotten call) the file is still closed
    /// properly, without the summary message.
    fn drop(&mut self) {
        self.feed.close(None);
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// Logs `msg` at `ns` to one sink only (a client that subscribed late).
fn resend<T: Encode>(channel: &Channel<T>, msg: &T, ns: u64, sink: SinkId) {
    let meta = foxglove::PartialMetadata::with_log_time(ns);
    channel.log_with_meta_to_sink(msg, meta, Some(sink));
}

impl Writer {
    fn channels(&mut self, id: u32) -> &VehicleChannels {
        let k = id as usize;
        if self.vehicles.len() <= k {
            self.vehicles.resize_with(k + 1, || None);
        }
        let ctx = &self.ctx;
        self.vehicles[k].get_or_insert_with(|| VehicleChannels {
            state: ctx.channel_builder(format!("/vehicles/{id}/state")).build(),
            setpoint: ctx
                .channel_builder(format!("/vehicles/{id}/setpoint"))
                .build(),
            plan: ctx.channel_builder(format!("/vehicles/{id}/plan")).build(),
        })
    }

    fn serve(mut self, rx: Receiver<Job<Box<Summary>>>) -> Result<(), String> {
        let mut summary = None;
        for job in rx {
            match job {
                Job::Samples(batch) => batch.iter().for_each(|s| self.write_sample(s)),
                Job::Finish(v) => {
                    summary = Some(v);
                    break;
                }
            }
        }
        if let Some(s) = summary {
            self.summary.log_with_time(&*s, self.last_ns);
        }
        if let Some(mut live) = self.live.take() {
            live.stop();
        }
        match self.mcap.take() {
            Some((path, handle)) => handle
                .close()
                .map(|_| ())
                .map_err(|e| format!("{path}: {e}")),
            None => Ok(()),
        }
    }

    /// Sends the static parts to the clients that subscribed to them since the last sample.
    fn serve_late_subscribers(&self) {
        let Some(live) = &self.live else { return };
        for (sink, channel) in live.subscriptions.take() {
            self.resend_static(sink, channel);
        }
    }

    fn resend_static(&self, sink: SinkId, channel: ChannelId) {
        let s = &self.statics;
        if channel == self.scenario.id() {
            resend(&self.scenario, &s.scenario, 0, sink);
        } else if channel == self.obstacles.id() {
            resend(&self.obstacles, &s.obstacles, 0, sink);
        } else if channel == self.scene.id() && !s.bodies.is_empty() {
            let entities = s.bodies.iter().map(|&(id, ns)| scene::body(ns, id));
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: entities.collect(),
            };
            resend(&self.scene, &update, self.last_ns, sink);
        }
    }

    fn write_sample(&mut self, sample: &Sample) {
        self.serve_late_subscribers();
        let (ns, t) = (sample.ns, sample.t_s);
        let names = &sample.term_names;
        // Encoding is skipped on channels nobody listens to (a live view without clients);
        // with a file every channel has a sink, and asking costs a lookup per message.
        let file = self.mcap.is_some();
        for v in &sample.vehicles {
            let ch = self.channels(v.id);
            if file || ch.state.has_sinks() {
                ch.state.log_with_time(&VehicleState::of(v, t), ns);
            }
            if file || ch.setpoint.has_sinks() {
                ch.setpoint.log_with_time(&Setpoint::of(v, t), ns);
            }
            if let Some(p) = v.plan.as_ref().filter(|p| p.new)
                && (file || ch.plan.has_sinks())
            {
                ch.plan.log_with_time(&Plan::of(v.id, p, names), ns);
            }
        }
        if self.tf.has_sinks() {
            self.tf.log_with_time(&scene::transforms(sample), ns);
        }
        self.log_scene(sample);
        self.log_events(sample);
        if self.links.has_sinks()
            && let Some(links) = scene::links(sample)
        {
            self.links.log_with_time(&links, ns);
        }
        self.last_ns = ns;
        self.flush_now_and_then(ns);
    }

    /// `/events`: the run's events (info), each contact that began (warning) since the last
    /// sample, and each new plan that relaxed its rows by more than 1 cm (warning), stamped
    /// with their own time and logged at the sample's.
    fn log_events(&mut self, sample: &Sample) {
        if sample.new_events.is_empty()
            && sample.new_contacts.is_empty()
            && sample.new_slack.is_empty()
        {
            return;
        }
        let ctx = &self.ctx;
        let channel = self
            .events
            .get_or_insert_with(|| ctx.channel_builder("/events").build());
        let log = |level: foxglove::messages::log::Level, time_s: f64, message: String| Log {
            timestamp: Some(scene::stamp((time_s * 1e9).round().max(0.0) as u64)),
            level: level as i32,
            message,
            name: "quadswarm".into(),
            file: String::new(),
            line: 0,
        };
        use foxglove::messages::log::Level;
        for e in &sample.new_events {
            let text = format!("{}: {}, {}", e.what, e.who, e.detail);
            channel.log_with_time(&log(Level::Info, e.time_s, text), sample.ns);
        }
        for c in &sample.new_contacts {
            let text = format!("contact: {}", c.describe());
            channel.log_with_time(&log(Level::Warning, c.time_s, text), sample.ns);
        }
        for s in &sample.new_slack {
            let text = format!("slack: {}", s.describe());
            channel.log_with_time(&log(Level::Warning, s.time_s, text), sample.ns);
        }
    }

    /// `/scene`: the bodies of vehicles seen for the first time, and the new plans.
    fn log_scene(&mut self, sample: &Sample) {
        let ns = sample.ns;
        let s = &mut self.statics;
        let known = s.bodies.len();
        for v in &sample.vehicles {
            let k = v.id as usize;
            if s.has_body.len() <= k {
                s.has_body.resize(k + 1, false);
            }
            if !s.has_body[k] {
                s.has_body[k] = true;
                s.bodies.push((v.id, ns));
            }
        }
        if !self.scene.has_sinks() {
            return;
        }
        let mut update = scene::plans(sample).unwrap_or_default();
        let new_bodies = &self.statics.bodies[known..];
        update
            .entities
            .extend(new_bodies.iter().map(|&(id, ns)| scene::body(ns, id)));
        if !update.entities.is_empty() {
            self.scene.log_with_time(&update, ns);
        }
    }

    fn flush_now_and_then(&mut self, ns: u64) {
        let Some((_, handle)) = &self.mcap else {
            return;
        };
        let sim_since = (ns - self.last_flush_ns.min(ns)) as f64 * 1e-9;
        if self.last_flush_wall.elapsed().as_secs_f64() >= FLUSH_WALL_S || sim_since >= FLUSH_SIM_S
        {
            // A failed flush shows again, as the close's error, when the file is finished.
            let _ = handle.flush();
            self.last_flush_wall = Instant::now();
            self.last_flush_ns = ns;
        }
    }
}
