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
use foxglove::{ChannelId, Context, McapWriteOptions, McapWriterHandle, SinkId};

use super::live::LiveServer;
use super::messages::{Plan, Scenario, Setpoint, VehicleState};
use super::scene;
use super::typed::Typed;
use crate::recording::batch::{Feed, Job};
use crate::recording::sample::Sample;
use crate::recording::{RecordError, RunContext};
use crate::summary::Summary;

/// Longest stretch of wall time between chunk flushes \[s\]: a killed process loses less.
const FLUSH_WALL_S: f64 = 0.5;
/// Longest stretch of simulated time between chunk flushes \[s\].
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
    state: Typed<VehicleState>,
    setpoint: Typed<Setpoint>,
    plan: Typed<Plan>,
}

/// What a client that connects late is sent again.
struct Statics {
    scenario: Scenario,
    obstacles: SceneUpdate,
    /// Vehicles whose bodies are on `/scene`, and when they were first sent \[ns\].
    bodies: Vec<(u32, u64)>,
    /// Whether vehicle id k is in `bodies`.
    has_body: Vec<bool>,
}

struct Writer {
    ctx: Arc<Context>,
    mcap: Option<McapWriterHandle<BufWriter<File>>>,
    live: Option<LiveServer>,
    tf: Typed<FrameTransforms>,
    scene: Typed<SceneUpdate>,
    links: Typed<SceneUpdate>,
    obstacles: Typed<SceneUpdate>,
    scenario: Typed<Scenario>,
    summary: Typed<Summary>,
    /// `/events` (`foxglove.Log`), opened at the run's first event or contact.
    events: Option<Typed<Log>>,
    vehicles: Vec<Option<VehicleChannels>>,
    /// Vehicle id k's body frame (`vehicle/k`), made once.
    frames: Vec<String>,
    /// Every message is encoded here before it goes to the sinks.
    buf: Vec<u8>,
    /// The state and `/tf` messages, written over at each sample (their vectors and
    /// strings kept, not allocated per message).
    state: VehicleState,
    tf_msg: FrameTransforms,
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
    /// Whether there is a file (which takes every sample).
    has_file: bool,
    /// The live server's news, for its client count.
    live: Option<Arc<super::live::Subscriptions>>,
}

/// The chunks' zstd level: −1 (`zstd --fast=1`), zstd's fastest standard level. On our
/// messages (mostly doubles; ~2.4:1 at level 1) it compresses ~1.5x as fast as level 1, and
/// a run's file comes out ~3 % larger (paper, swarm50); compression is half of the writer
/// thread's work (BENCHMARKS.md).
/// `mcap` takes the level as a `u32` and hands it to zstd as an `i32`, so the level goes in
/// as its two's complement; a test checks that it arrives as −1.
pub const ZSTD_LEVEL: i32 = -1;

fn mcap_options() -> McapWriteOptions {
    mcap_options_at(ZSTD_LEVEL)
}

fn mcap_options_at(zstd_level: i32) -> McapWriteOptions {
    McapWriteOptions::new()
        .compression(Some(foxglove::McapCompression::Zstd))
        .chunk_size(Some(1 << 20))
        .compression_level(zstd_level as u32)
        .compression_threads(0)
        .profile("")
}

/// The MCAP file, opened for writing without truncating it: a path that cannot be written
/// fails here, before the run, while emptying an earlier recording (milliseconds for a few
/// MB on ext4) is left to the writer thread.
fn open_file(path: &std::path::Path) -> Result<File, RecordError> {
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| RecordError::Mcap {
            path: path.display().to_string(),
            message: e.to_string(),
        })
}

/// On the writer thread: empties the file and starts the MCAP writer on it (header, zstd
/// context) as a sink of `ctx`. The error names no file: the sink adds its path.
fn start_mcap(ctx: &Arc<Context>, file: File) -> Result<McapWriterHandle<BufWriter<File>>, String> {
    file.set_len(0).map_err(|e| e.to_string())?;
    ctx.mcap_writer_with_options(mcap_options())
        .create(BufWriter::new(file))
        .map_err(|e| e.to_string())
}

impl WriterThread {
    /// Opens the targets on a new Foxglove context and starts the thread, which starts the
    /// MCAP writer, opens the channels and logs the run context (`/scenario`) and the static
    /// obstacles (danger shells of `danger_m`, if positive) before the first sample: the
    /// simulation's thread only opens the file and binds the live server, whose errors are
    /// the caller's to see before the run.
    pub fn create(
        targets: &Targets,
        context: &RunContext,
        danger_m: f64,
    ) -> Result<Self, RecordError> {
        let ctx = Context::new();
        let file = match &targets.mcap {
            Some(p) => Some(open_file(p)?),
            None => None,
        };
        let live = match targets.live {
            Some(addr) => Some(LiveServer::start(&ctx, addr, &context.name)?),
            None => None,
        };
        let live_addr = live.as_ref().map(|l| l.addr);
        let live_news = live.as_ref().map(|l| l.subscriptions.clone());
        let has_file = file.is_some();
        let context = context.clone();
        let (feed, rx) = Feed::new();
        let worker = std::thread::Builder::new()
            .name("quadswarm-foxglove".into())
            .spawn(move || {
                let mcap = match file {
                    Some(f) => Some(start_mcap(&ctx, f)?),
                    None => None,
                };
                Writer::new(ctx, mcap, live, &context, danger_m).serve(rx)
            })
            .map_err(|_| RecordError::Thread("Foxglove"))?;
        Ok(Self {
            feed,
            worker: Some(worker),
            live_addr,
            has_file,
            live: live_news,
        })
    }

    /// The live server's address, when there is one.
    pub fn live_addr(&self) -> Option<SocketAddr> {
        self.live_addr
    }

    /// Whether samples go anywhere now: to the file, or to a connected client.
    pub fn wants_samples(&self) -> bool {
        self.has_file || self.live.as_ref().is_some_and(|l| l.clients() > 0)
    }

    /// Queues a sample (in batches), waiting while the queue is full; false when the writer
    /// has stopped (its error comes from [`WriterThread::finish`]).
    pub fn send(&mut self, sample: Arc<Sample>) -> bool {
        self.feed.send(sample)
    }

    /// Hands over the last samples and the summary; the thread logs them, closes the file
    /// and stops the server while the caller goes on. False when that was done already.
    pub fn close(&mut self, summary: Summary) -> bool {
        self.feed.close(Some(Box::new(summary)))
    }

    /// Whether [`WriterThread::close`] was called.
    pub fn is_closed(&self) -> bool {
        self.feed.is_closed()
    }

    /// Waits for the thread to end (after [`WriterThread::close`]; without it, the file is
    /// closed without the summary message) and returns its error.
    pub fn finish(&mut self) -> Result<(), String> {
        self.feed.close(None);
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

/// Vehicle `id`'s channels, opened on first use.
fn channels<'a>(
    vehicles: &'a mut Vec<Option<VehicleChannels>>,
    ctx: &Arc<Context>,
    id: u32,
) -> &'a VehicleChannels {
    let k = id as usize;
    if vehicles.len() <= k {
        vehicles.resize_with(k + 1, || None);
    }
    vehicles[k].get_or_insert_with(|| VehicleChannels {
        state: Typed::new(ctx, format!("/vehicles/{id}/state")),
        setpoint: Typed::new(ctx, format!("/vehicles/{id}/setpoint")),
        plan: Typed::new(ctx, format!("/vehicles/{id}/plan")),
    })
}

impl Writer {
    /// The writer over its sinks, with every run-wide channel open and the run context and
    /// obstacles logged.
    fn new(
        ctx: Arc<Context>,
        mcap: Option<McapWriterHandle<BufWriter<File>>>,
        live: Option<LiveServer>,
        context: &RunContext,
        danger_m: f64,
    ) -> Self {
        let mut w = Writer {
            tf: Typed::new(&ctx, "/tf"),
            scene: Typed::new(&ctx, "/scene"),
            links: Typed::new(&ctx, "/scene/links"),
            obstacles: Typed::new(&ctx, "/scene/obstacles"),
            scenario: Typed::new(&ctx, "/scenario"),
            summary: Typed::new(&ctx, "/summary"),
            events: None,
            vehicles: Vec::new(),
            frames: Vec::new(),
            buf: Vec::with_capacity(1 << 16),
            state: VehicleState::default(),
            tf_msg: FrameTransforms::default(),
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
        w.scenario.log(&w.statics.scenario, 0, &mut w.buf, None);
        w.obstacles.log(&w.statics.obstacles, 0, &mut w.buf, None);
        w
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
            self.summary.log(&*s, self.last_ns, &mut self.buf, None);
        }
        if let Some(mut live) = self.live.take() {
            live.stop();
        }
        // The sink adds the file's path to the error.
        match self.mcap.take() {
            Some(handle) => handle.close().map(|_| ()).map_err(|e| e.to_string()),
            None => Ok(()),
        }
    }

    /// Sends the static parts to the clients that subscribed to them since the last sample.
    fn serve_late_subscribers(&mut self) {
        let Some(live) = &self.live else { return };
        for (sink, channel) in live.subscriptions.take() {
            self.resend_static(sink, channel);
        }
    }

    fn resend_static(&mut self, sink: SinkId, channel: ChannelId) {
        let s = &self.statics;
        let buf = &mut self.buf;
        if channel == self.scenario.id() {
            self.scenario.log(&s.scenario, 0, buf, Some(sink));
        } else if channel == self.obstacles.id() {
            self.obstacles.log(&s.obstacles, 0, buf, Some(sink));
        } else if channel == self.scene.id() && !s.bodies.is_empty() {
            let entities = s.bodies.iter().map(|&(id, ns)| scene::body(ns, id));
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: entities.collect(),
            };
            self.scene.log(&update, self.last_ns, buf, Some(sink));
        }
    }

    fn write_sample(&mut self, sample: &Sample) {
        self.serve_late_subscribers();
        let (ns, t) = (sample.ns, sample.t_s);
        let names = &sample.term_names;
        // Encoding is skipped on channels nobody listens to (a live view without clients);
        // with a file every channel has a sink, and asking costs a lookup per message.
        let file = self.mcap.is_some();
        let buf = &mut self.buf;
        for v in &sample.vehicles {
            let ch = channels(&mut self.vehicles, &self.ctx, v.id);
            if file || ch.state.has_sinks() {
                self.state.fill(v, t);
                ch.state.log(&self.state, ns, buf, None);
            }
            if file || ch.setpoint.has_sinks() {
                ch.setpoint.log(&Setpoint::of(v, t), ns, buf, None);
            }
            if let Some(p) = v.plan.as_ref().filter(|p| p.new)
                && (file || ch.plan.has_sinks())
            {
                ch.plan.log(&Plan::of(v.id, p, names), ns, buf, None);
            }
        }
        if self.tf.has_sinks() {
            let frames = &mut self.frames;
            for v in &sample.vehicles {
                let k = v.id as usize;
                while frames.len() <= k {
                    frames.push(scene::vehicle_frame(frames.len() as u32));
                }
            }
            scene::fill_transforms(&mut self.tf_msg, sample, frames);
            self.tf.log(&self.tf_msg, ns, &mut self.buf, None);
        }
        self.log_scene(sample);
        self.log_events(sample);
        if self.links.has_sinks()
            && let Some(links) = scene::links(sample)
        {
            self.links.log(&links, ns, &mut self.buf, None);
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
            .get_or_insert_with(|| Typed::new(ctx, "/events"));
        let buf = &mut self.buf;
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
            channel.log(&log(Level::Info, e.time_s, text), sample.ns, buf, None);
        }
        for c in &sample.new_contacts {
            let text = format!("contact: {}", c.describe());
            channel.log(&log(Level::Warning, c.time_s, text), sample.ns, buf, None);
        }
        for s in &sample.new_slack {
            let text = format!("slack: {}", s.describe());
            channel.log(&log(Level::Warning, s.time_s, text), sample.ns, buf, None);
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
            self.scene.log(&update, ns, &mut self.buf, None);
        }
    }

    fn flush_now_and_then(&mut self, ns: u64) {
        let Some(handle) = &self.mcap else {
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

#[cfg(test)]
mod tests {
    use super::{Targets, WriterThread};
    use crate::recording::RunContext;

    fn context() -> RunContext {
        RunContext {
            name: "test".into(),
            obstacles: Vec::new(),
            obstacle_min_m: 0.5,
            obstacle_danger_m: 1.0,
            vehicle_min_m: 0.3,
            vehicle_danger_m: 0.6,
            formations: Vec::new(),
        }
    }

    /// The chunks' zstd level arrives as −1 through `mcap`'s `u32`: the same messages
    /// (doubles along smooth paths, like a run's) come out larger than at level 1 and
    /// smaller than uncompressed, and read back whole.
    #[test]
    fn chunks_are_compressed_at_zstd_level_minus_one() {
        use std::io::Cursor;
        let write = |options: foxglove::McapWriteOptions| -> Vec<u8> {
            let mut w = options.create(Cursor::new(Vec::new())).expect("writer");
            let channel = w
                .add_channel(0, "/numbers", "raw", &Default::default())
                .expect("channel");
            for k in 0..20_000u32 {
                let t = f64::from(k) * 0.02;
                let v = [t.sin() * 30.0, (0.7 * t).cos() * 12.0, 1.0 + t * 1e-3];
                let data: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                let header = mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: k,
                    log_time: u64::from(k) * 20_000_000,
                    publish_time: u64::from(k) * 20_000_000,
                };
                w.write_to_known_channel(&header, &data).expect("write");
            }
            w.finish().expect("finish");
            w.into_inner().into_inner()
        };
        let fast = write(super::mcap_options());
        let level1 = write(super::mcap_options_at(1));
        let plain = write(super::mcap_options().compression(None));
        assert_eq!(super::ZSTD_LEVEL, -1);
        assert!(
            level1.len() < fast.len() && fast.len() < plain.len(),
            "level 1 {} B, level -1 {} B, uncompressed {} B",
            level1.len(),
            fast.len(),
            plain.len()
        );
        let read = mcap::MessageStream::new(&fast).expect("reads").count();
        assert_eq!(read, 20_000);
    }

    /// A live view takes samples only while a client is connected; a file always does.
    #[test]
    fn an_idle_live_view_wants_no_samples_and_a_file_does() {
        let live = Targets {
            mcap: None,
            live: Some("127.0.0.1:0".parse().unwrap()),
        };
        let w = WriterThread::create(&live, &context(), 0.0).expect("server starts");
        assert!(!w.wants_samples(), "nobody is connected");
        let addr = w.live_addr().expect("listening");
        let stream = std::net::TcpStream::connect(addr).expect("connects");
        let mut req =
            tungstenite::client::IntoClientRequest::into_client_request(format!("ws://{addr}"))
                .unwrap();
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        let (mut ws, _) = tungstenite::client(req, stream).expect("handshake");
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while !w.wants_samples() {
            assert!(
                std::time::Instant::now() < deadline,
                "the client is not seen"
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let _ = ws.close(None);
        // Dropped without `finish`: the server stops (as after a panic elsewhere).
        drop(w);

        let dir = std::env::temp_dir().join(format!("quadswarm-wants-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = Targets {
            mcap: Some(dir.join("run.mcap")),
            live: None,
        };
        let w = WriterThread::create(&file, &context(), 0.0).expect("file opens");
        assert!(w.wants_samples());
        drop(w);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
