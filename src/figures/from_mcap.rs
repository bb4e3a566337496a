//! [`FigureData`] from an MCAP recording written by quadswarm: `/scenario` for the context,
//! `/vehicles/N/state` and `/setpoint` for the samples, `/vehicles/N/plan` for the solves.
//! Messages are protobuf, decoded with the schemas stored in the file. A file cut short (a
//! killed run) is read up to where it ends.

use std::path::Path;

use super::data::{FigureData, Marker, SolveSample, VehicleSample};
use super::proto::{Msg, Schemas};
use crate::recording::foxglove::messages::Outcome;
use crate::recording::{FormationInfo, ObstacleInfo, RunContext};

/// What reading a recording gave.
#[derive(Debug)]
pub struct McapRead {
    /// The series.
    pub data: FigureData,
    /// Set when the file ended early or held a bad record: what stopped the reading.
    pub truncated: Option<String>,
}

/// Why a recording could not be read at all.
#[derive(Debug, thiserror::Error)]
pub enum McapReadError {
    /// The file could not be opened or is not MCAP.
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

enum Topic {
    State,
    Setpoint,
    Plan,
    Other,
}

fn topic(t: &str) -> Topic {
    let Some(rest) = t.strip_prefix("/vehicles/") else {
        return Topic::Other;
    };
    match rest.rsplit_once('/').map(|r| r.1) {
        Some("state") => Topic::State,
        Some("setpoint") => Topic::Setpoint,
        Some("plan") => Topic::Plan,
        _ => Topic::Other,
    }
}

fn context(m: &Msg) -> Result<RunContext, String> {
    let obstacles = m.messages("obstacles")?;
    let formations = m.messages("formations")?;
    Ok(RunContext {
        name: m.string("name")?,
        obstacles: obstacles
            .iter()
            .map(|o| {
                Ok(ObstacleInfo {
                    center_m: o.vec3("center_m")?,
                    radius_m: o.f64("radius_m")?,
                })
            })
            .collect::<Result<_, String>>()?,
        obstacle_min_m: m.f64("obstacle_min_m")?,
        obstacle_danger_m: m.f64("obstacle_danger_m")?,
        vehicle_min_m: m.f64("vehicle_min_m")?,
        vehicle_danger_m: m.f64("vehicle_danger_m")?,
        formations: formations
            .iter()
            .map(|f| {
                Ok(FormationInfo {
                    offsets_m: f.vec3s("offsets_m")?,
                    path_m: f.vec3s("path_m")?,
                })
            })
            .collect::<Result<_, String>>()?,
    })
}

/// The run's events (faults, hand-overs), which come with the summary at the end.
fn events(m: &Msg) -> Result<Vec<Marker>, String> {
    m.messages("events")?
        .iter()
        .map(|e| {
            Ok(Marker {
                t_s: e.f64("time_s")?,
                label: e.string("what")?,
            })
        })
        .collect()
}

fn push_state(d: &mut FigureData, m: &Msg, new_sample: bool) -> Result<(), String> {
    if new_sample {
        d.begin_sample(m.f64("t_s")?);
    }
    let (formation, slot) = (m.u32("formation")?, m.u32("slot")?);
    d.push_vehicle(VehicleSample {
        id: m.u32("vehicle")?,
        formation,
        slot,
        slot_offset: m.vec3("slot_offset_m")?,
        position: m.vec3("position_m")?,
        attitude: m.vec3("attitude_rad")?,
    });
    Ok(())
}

fn push_plan(d: &mut FigureData, m: &Msg) -> Result<(), String> {
    let outcome = usize::try_from(m.enum_number("outcome")?)
        .ok()
        .and_then(|k| Outcome::ALL.get(k));
    if let (Some(o), Some(us)) = (outcome, m.opt_f64("solve_time_us")?) {
        d.push_solve(SolveSample {
            t_s: m.f64("t_s")?,
            vehicle: m.u32("vehicle")?,
            time_us: us,
            outcome: o.outcome(),
        });
    }
    Ok(())
}

/// Reads the figure series from a quadswarm MCAP file.
pub fn read_mcap(path: &Path) -> Result<McapRead, McapReadError> {
    let input = |message: String| McapReadError::Input {
        path: path.display().to_string(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| input(format!("cannot read: {e}")))?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(input(
            "not an MCAP file (no MCAP magic at the start)".into(),
        ));
    }
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| input(format!("not a readable MCAP file: {e}")))?;
    let mut schemas = Schemas::default();
    let mut data: Option<FigureData> = None;
    let mut truncated = None;
    let mut current_ns = None;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                truncated = Some(format!("the recording ends early: {e}"));
                break;
            }
        };
        let t = m.channel.topic.as_str();
        let kind = topic(t);
        if matches!(kind, Topic::Other) && t != "/scenario" && t != "/summary" {
            continue;
        }
        let msg = schemas.decode(&m.channel, &m.data).map_err(input)?;
        if t == "/scenario" {
            let ctx = context(&msg).map_err(|e| input(format!("/scenario: {e}")))?;
            data.get_or_insert_with(|| FigureData::new(ctx));
            continue;
        }
        let Some(d) = data.as_mut() else {
            return Err(input(
                "no /scenario message before the samples: not written by this version of quadswarm (re-record the run)".into(),
            ));
        };
        let r = match kind {
            Topic::State => {
                let new_sample = current_ns != Some(m.log_time);
                current_ns = Some(m.log_time);
                push_state(d, &msg, new_sample)
            }
            Topic::Setpoint => (|| {
                let v = msg.u32("vehicle")?;
                let att = msg.vec3("attitude_setpoint_rad")?;
                d.set_setpoint(v, att, msg.vec3("reference_position_m")?);
                Ok(())
            })(),
            Topic::Plan => push_plan(d, &msg),
            Topic::Other => events(&msg).map(|e| d.events = e),
        };
        r.map_err(|e| input(format!("{t}: {e}")))?;
    }
    let Some(mut data) = data else {
        return Err(input(
            "no /scenario message: not a quadswarm recording, or one from an older version".into(),
        ));
    };
    if data.times.is_empty() {
        return Err(input("the recording holds no vehicle samples".into()));
    }
    data.finish();
    Ok(McapRead { data, truncated })
}
