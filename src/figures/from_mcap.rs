//! [`FigureData`] from an MCAP recording written by quadswarm: `/scenario` for the context,
//! `/vehicles/N/state` and `/setpoint` for the samples, `/vehicles/N/plan` for the solves.
//! A file cut short (a killed run) is read up to where it ends.

use std::path::Path;

use glam::DVec3;
use serde::Deserialize;

use super::data::{FigureData, NO_SLOT, SolveSample, VehicleSample};
use crate::mpc::planner::PlanOutcome;
use crate::recording::RunContext;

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

#[derive(Deserialize)]
struct State {
    t_s: f64,
    vehicle: u32,
    position_m: DVec3,
    attitude_rad: DVec3,
    formation: Option<u32>,
    slot: Option<u32>,
    slot_offset_m: Option<DVec3>,
}

#[derive(Deserialize)]
struct Setpoint {
    vehicle: u32,
    reference_position_m: DVec3,
    attitude_setpoint_rad: DVec3,
}

#[derive(Deserialize)]
struct PlanMsg {
    t_s: f64,
    vehicle: u32,
    outcome: String,
    solve_time_us: Option<f64>,
}

fn outcome(s: &str) -> Option<PlanOutcome> {
    Some(match s {
        "closed_form" => PlanOutcome::ClosedForm,
        "solved" => PlanOutcome::Solved,
        "shifted_previous" => PlanOutcome::ShiftedPrevious,
        "brake" => PlanOutcome::Brake,
        _ => return None,
    })
}

#[derive(Deserialize)]
struct EventMsg {
    time_s: f64,
    what: String,
}

#[derive(Deserialize)]
struct SummaryMsg {
    #[serde(default)]
    events: Vec<EventMsg>,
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
    let mut data: Option<FigureData> = None;
    let mut truncated = None;
    let mut current_ns = None;
    let bad = |topic: &str, e: serde_json::Error| format!("bad message on {topic}: {e}");
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                truncated = Some(format!("the recording ends early: {e}"));
                break;
            }
        };
        let t = m.channel.topic.as_str();
        if t == "/scenario" {
            let ctx: RunContext = serde_json::from_slice(&m.data).map_err(|e| input(bad(t, e)))?;
            data.get_or_insert_with(|| FigureData::new(ctx));
            continue;
        }
        if t == "/summary" {
            // The run's events (faults, hand-overs) come with the summary at the end.
            if let (Some(d), Ok(s)) = (data.as_mut(), serde_json::from_slice::<SummaryMsg>(&m.data))
            {
                d.events = s
                    .events
                    .into_iter()
                    .map(|e| super::data::Marker {
                        t_s: e.time_s,
                        label: e.what,
                    })
                    .collect();
            }
            continue;
        }
        let kind = topic(t);
        if matches!(kind, Topic::Other) {
            continue;
        }
        let Some(d) = data.as_mut() else {
            return Err(input(
                "no /scenario message before the samples: not written by this version of quadswarm (re-record the run)".into(),
            ));
        };
        match kind {
            Topic::State => {
                let s: State = serde_json::from_slice(&m.data).map_err(|e| input(bad(t, e)))?;
                if current_ns != Some(m.log_time) {
                    current_ns = Some(m.log_time);
                    d.begin_sample(s.t_s);
                }
                let (formation, slot) = (s.formation.unwrap_or(NO_SLOT), s.slot.unwrap_or(NO_SLOT));
                let slot_offset = s.slot_offset_m.unwrap_or_else(|| {
                    d.context
                        .formations
                        .get(formation as usize)
                        .and_then(|f| f.offsets_m.get(slot as usize).copied())
                        .unwrap_or(DVec3::NAN)
                });
                d.push_vehicle(VehicleSample {
                    id: s.vehicle,
                    formation,
                    slot,
                    slot_offset,
                    position: s.position_m,
                    attitude: s.attitude_rad,
                });
            }
            Topic::Setpoint => {
                let s: Setpoint = serde_json::from_slice(&m.data).map_err(|e| input(bad(t, e)))?;
                d.set_setpoint(s.vehicle, s.attitude_setpoint_rad, s.reference_position_m);
            }
            Topic::Plan => {
                let p: PlanMsg = serde_json::from_slice(&m.data).map_err(|e| input(bad(t, e)))?;
                if let (Some(o), Some(us)) = (outcome(&p.outcome), p.solve_time_us) {
                    d.push_solve(SolveSample {
                        t_s: p.t_s,
                        vehicle: p.vehicle,
                        time_us: us,
                        outcome: o,
                    });
                }
            }
            Topic::Other => {}
        }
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
