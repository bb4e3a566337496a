//! Recording options shared by the sinks (rerun; MCAP and the live view through the Foxglove
//! SDK; figures), the sample they are handed, and the scenario facts a recording carries.

pub mod batch;
mod context;
#[cfg(feature = "figures")]
mod figures_sink;
#[cfg(feature = "mcap")]
pub mod foxglove;
mod open;
#[cfg(feature = "rerun")]
mod rerun_columns;
#[cfg(feature = "rerun")]
pub mod rerun_logger;
#[cfg(feature = "rerun")]
mod rerun_sink;
pub mod sample;
mod sink;

pub use context::{FormationInfo, ObstacleInfo, RunContext};
#[cfg(feature = "figures")]
pub use figures_sink::FigureSink;
#[cfg(feature = "rerun")]
pub use open::rerun_on;
pub use open::{Opened, open_sinks};
#[cfg(feature = "rerun")]
pub use rerun_sink::{RerunSink, StaticScene, log_static_scene, send_blueprint};
pub use sink::Sink;

use std::path::PathBuf;

use bevy_ecs::prelude::*;

use crate::resources::SimClock;

/// Default address of the live view (`--foxglove` without a value): Foxglove's own default.
pub const FOXGLOVE_DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// What to record and where. The CLI's `--rrd`, `--spawn`, `--connect`, `--mcap`,
/// `--foxglove`, `--realtime` and `--record-hz` map onto these fields.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// Write a rerun recording (.rrd) here.
    pub rrd: Option<PathBuf>,
    /// Start a rerun viewer and stream to it.
    pub spawn: bool,
    /// Stream to a running rerun viewer at this gRPC address (`rerun+http://host:port/proxy`).
    pub connect: Option<String>,
    /// Write an MCAP file here.
    pub mcap: Option<PathBuf>,
    /// Serve the live view (Foxglove WebSocket protocol) on this address (port 0: any free
    /// port; [`crate::sim::Simulation::live_addr`] tells which).
    pub foxglove: Option<std::net::SocketAddr>,
    /// Pace the run to real time (simulated time never ahead of wall time).
    pub realtime: bool,
    /// Samples per simulated second. Default 50.
    pub hz: f64,
    /// Draw the obstacles' danger shells (l_D) in rerun. Default true.
    pub danger_shells: bool,
    /// Write the figures (PNG and SVG) into this folder when the run ends.
    pub figures: Option<PathBuf>,
    /// Figure size in pixels (width, height). Default 1280 x 800.
    pub figure_size: (u32, u32),
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            rrd: None,
            spawn: false,
            connect: None,
            mcap: None,
            foxglove: None,
            realtime: false,
            hz: 50.0,
            danger_shells: true,
            figures: None,
            figure_size: (1280, 800),
        }
    }
}

impl RecordOptions {
    /// Whether anything is to be recorded.
    pub fn any(&self) -> bool {
        self.rrd.is_some()
            || self.spawn
            || self.connect.is_some()
            || self.mcap.is_some()
            || self.foxglove.is_some()
            || self.figures.is_some()
    }

    /// Base ticks between samples: `1 / (hz · dt)`, which must be a whole number.
    pub fn every_ticks(&self, dt_s: f64) -> Result<u64, RecordError> {
        let hz = self.hz;
        if !(hz.is_finite() && hz > 0.0) {
            return Err(RecordError::Option(format!(
                "--record-hz must be a positive number, got {hz}"
            )));
        }
        let ratio = 1.0 / (hz * dt_s);
        let n = ratio.round();
        if n < 1.0 || (ratio - n).abs() > 1e-6 * ratio {
            return Err(RecordError::Option(format!(
                "--record-hz must divide the tick rate 1/sim.dt_s = {} Hz into whole ticks, got {hz}",
                1.0 / dt_s
            )));
        }
        Ok(n as u64)
    }
}

/// A recording that could not be set up or finished.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A bad option value (exit code 2).
    #[error("{0}")]
    Option(String),
    /// The rerun viewer could not be started or reached.
    #[error("rerun: {0}")]
    Rerun(String),
    /// The figures could not be drawn or written.
    #[error("figures {dir}: {message}")]
    Figures {
        /// The folder.
        dir: String,
        /// What failed.
        message: String,
    },
    /// A writer thread could not be started.
    #[error("cannot start the {0} writer thread")]
    Thread(&'static str),
    /// The live view's server could not listen on its address (exit code 2).
    #[error("--foxglove {addr}: cannot serve the live view: {message}")]
    Live {
        /// The address asked for.
        addr: String,
        /// What failed.
        message: String,
    },
    /// The MCAP file could not be written.
    #[error("mcap {path}: {message}")]
    Mcap {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
}

/// Which plans a sink has already written: each vehicle's last plan tick seen.
#[derive(Debug, Clone, Default)]
pub struct PlanTicks(Vec<Option<u64>>);

impl PlanTicks {
    /// Whether vehicle `id`'s plan made on `tick` is new to this sink (and remembers it).
    pub fn is_new(&mut self, id: u32, tick: Option<u64>) -> bool {
        let k = id as usize;
        if self.0.len() <= k {
            self.0.resize(k + 1, None);
        }
        if tick.is_some() && self.0[k] != tick {
            self.0[k] = tick;
            true
        } else {
            false
        }
    }
}

/// Base ticks between recorded samples.
#[derive(Resource, Debug, Clone, Copy)]
pub struct RecordRate {
    /// A sample is taken after ticks t with (t + 1) % every == 0.
    pub every: u64,
}

impl RecordRate {
    /// Whether this tick ends on a sample time.
    pub fn is_sample_tick(&self, clock: &SimClock) -> bool {
        (clock.tick + 1).is_multiple_of(self.every.max(1))
    }
}

/// Simulation time at the end of this tick \[ns\] (the state the Record set sees).
pub fn sample_time_ns(clock: &SimClock) -> u64 {
    ((clock.tick + 1) as f64 * clock.dt_s * 1e9).round() as u64
}

/// Opens the rerun stream `opts` asks for: a file sink, a spawned viewer, a remote viewer, or
/// several at once.
#[cfg(feature = "rerun")]
pub fn rerun_stream(
    opts: &RecordOptions,
    name: &str,
) -> Result<rerun::RecordingStream, RecordError> {
    use rerun::sink::{FileSink, GrpcSink, LogSink};
    let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
    if let Some(path) = &opts.rrd {
        let sink = FileSink::new(path)
            .map_err(|e| RecordError::Rerun(format!("cannot write {}: {e}", path.display())))?;
        sinks.push(Box::new(sink));
    }
    if opts.spawn {
        let spawn = rerun::SpawnOptions::default();
        rerun::spawn(&spawn).map_err(|e| {
            RecordError::Option(format!(
                "--spawn: could not start the rerun viewer ({e}); install it (`cargo install rerun-cli --locked` or `pip install rerun-sdk`) so `rerun` is on PATH, or record to a file with --rrd PATH"
            ))
        })?;
        let uri = format!("rerun+http://{}/proxy", spawn.connect_addr());
        let uri = uri
            .parse()
            .map_err(|e| RecordError::Rerun(format!("{uri}: {e}")))?;
        sinks.push(Box::new(GrpcSink::new(uri)));
    }
    if let Some(addr) = &opts.connect {
        let uri = addr.parse().map_err(|e| RecordError::Option(format!("--connect must be a rerun gRPC address like rerun+http://127.0.0.1:9876/proxy, got {addr:?} ({e})")))?;
        sinks.push(Box::new(GrpcSink::new(uri)));
    }
    let rec = rerun::RecordingStreamBuilder::new("quadswarm")
        .recording_name(name)
        .buffered()
        .map_err(|e| RecordError::Rerun(e.to_string()))?;
    rec.set_sinks(sinks);
    Ok(rec)
}
