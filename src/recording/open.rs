//! The sinks that [`RecordOptions`] asks for, opened in a fixed order (rerun, MCAP and live
//! view, figures): one opener per sink, each with its feature's two sides next to each other
//! (the sink, or "this build has no ..." when the option is given to a build without it).

use super::{RecordError, RecordOptions, Sink};
use crate::scenario::ValidScenario;

/// An opened sink and, for the live view, the address it serves.
pub struct Opened {
    /// The sink.
    pub sink: Box<dyn Sink>,
    /// The live view's address (the bound port when 0 was asked for).
    pub live_addr: Option<std::net::SocketAddr>,
}

impl Opened {
    #[cfg_attr(
        not(any(feature = "rerun", feature = "figures")),
        allow(dead_code, reason = "no sink of this build uses it")
    )]
    fn new(sink: impl Sink) -> Self {
        Self {
            sink: Box::new(sink),
            live_addr: None,
        }
    }
}

/// Opens one kind of sink if `opts` asks for it.
type Opener = fn(&RecordOptions, &ValidScenario) -> Result<Option<Opened>, RecordError>;

/// Every sink `opts` asks for, in the order they are finished; the first error stops.
pub fn open_sinks(
    opts: &RecordOptions,
    scenario: &ValidScenario,
) -> Result<Vec<Opened>, RecordError> {
    let openers: [Opener; 3] = [rerun, foxglove, figures];
    let mut out = Vec::new();
    for open in openers {
        out.extend(open(opts, scenario)?);
    }
    Ok(out)
}

#[cfg_attr(
    all(feature = "rerun", feature = "mcap", feature = "figures"),
    allow(dead_code, reason = "every sink is in this build")
)]
fn missing(what: &str, feature: &str) -> RecordError {
    RecordError::Option(format!(
        "this build has no {what} (built without the `{feature}` feature)"
    ))
}

/// The rerun stream (file, spawned or remote viewer) with the static scene and blueprint.
fn rerun(opts: &RecordOptions, scenario: &ValidScenario) -> Result<Option<Opened>, RecordError> {
    if opts.rrd.is_none() && !opts.spawn && opts.connect.is_none() {
        return Ok(None);
    }
    #[cfg(feature = "rerun")]
    {
        let stream = super::rerun_stream(opts, &scenario.name)?;
        let sink = rerun_on(stream, scenario, opts.danger_shells)?;
        Ok(Some(Opened::new(sink)))
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = scenario;
        Err(missing("rerun support", "rerun"))
    }
}

/// A rerun sink on an opened stream; its logger thread logs the default blueprint and the
/// static scene (obstacles, danger shells if asked, the formations' reference paths) first.
#[cfg(feature = "rerun")]
pub fn rerun_on(
    stream: rerun::RecordingStream,
    scenario: &ValidScenario,
    danger_shells: bool,
) -> Result<super::RerunSink, RecordError> {
    let paths: Vec<Vec<glam::DVec3>> = scenario
        .formations
        .iter()
        .map(|f| {
            let n = 64;
            let t_end = f.path.arrival_time_s();
            (0..=n)
                .map(|k| f.path.sample(t_end * k as f64 / n as f64).position)
                .collect()
        })
        .collect();
    let scene = super::StaticScene {
        obstacles: crate::resources::ObstacleList(scenario.obstacles.clone()),
        danger_m: danger_shells.then_some(scenario.planner.obstacle.danger_m),
        paths,
    };
    super::RerunSink::new(stream, scene)
}

/// The MCAP file and/or the live view, through the Foxglove SDK.
fn foxglove(opts: &RecordOptions, scenario: &ValidScenario) -> Result<Option<Opened>, RecordError> {
    if opts.mcap.is_none() && opts.foxglove.is_none() {
        return Ok(None);
    }
    #[cfg(feature = "mcap")]
    {
        let danger = if opts.danger_shells {
            scenario.planner.obstacle.danger_m
        } else {
            0.0
        };
        let targets = super::foxglove::Targets {
            mcap: opts.mcap.clone(),
            live: opts.foxglove,
        };
        let context = super::RunContext::from_scenario(scenario);
        let sink = super::foxglove::FoxgloveSink::create(&targets, &context, danger)?;
        let live_addr = sink.live_addr();
        Ok(Some(Opened {
            sink: Box::new(sink),
            live_addr,
        }))
    }
    #[cfg(not(feature = "mcap"))]
    {
        let _ = scenario;
        Err(missing("MCAP or live view", "mcap"))
    }
}

/// The figures, drawn into their folder when the run finishes (the folder is made now, so
/// that a bad path fails before the run, not after it).
fn figures(opts: &RecordOptions, scenario: &ValidScenario) -> Result<Option<Opened>, RecordError> {
    let Some(dir) = &opts.figures else {
        return Ok(None);
    };
    #[cfg(feature = "figures")]
    {
        std::fs::create_dir_all(dir).map_err(|e| {
            RecordError::Option(format!(
                "--figures {}: cannot create the folder: {e}",
                dir.display()
            ))
        })?;
        let data = crate::figures::FigureData::new(super::RunContext::from_scenario(scenario));
        let options = crate::figures::FigureOptions {
            size: opts.figure_size,
            svg: true,
        };
        let sink = super::FigureSink::new(data, dir.clone(), options);
        Ok(Some(Opened::new(sink)))
    }
    #[cfg(not(feature = "figures"))]
    {
        let _ = (dir, scenario);
        Err(missing("figure support", "figures"))
    }
}
