//! Scheduled faults, their active effects, and the event log.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::faults::{Fault, LinkModel, Wind};

/// Faults still to come, sorted by tick.
#[derive(Resource, Debug, Clone, Default)]
pub struct FaultSchedule {
    /// The faults.
    pub faults: Vec<Fault>,
    /// Index of the next fault to apply.
    pub next: usize,
}

/// Effects of the faults applied so far.
#[derive(Resource, Debug, Clone, Default)]
pub struct ActiveFaults {
    /// Winds with the tick each began on.
    pub winds: Vec<(u64, Wind)>,
    /// Plan-exchange conditions, once a comm fault applied.
    pub link: Option<LinkModel>,
    /// Solver-failure windows `[from, until)` and their vehicle (or all).
    pub solver_failures: Vec<(u64, u64, Option<u32>)>,
    /// The scenario's seed.
    pub seed: u64,
    /// Largest disturbance acceleration applied to any vehicle [m/s²].
    pub max_disturbance_mps2: f64,
}

/// Something that happened during the run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct Event {
    /// When \[s\].
    pub time_s: f64,
    /// What, e.g. `vehicle_loss`, `leader_failover`, `reformed`.
    pub what: String,
    /// Who: vehicle or formation, in words.
    pub who: String,
    /// Details.
    pub detail: String,
}

/// Every event, in order.
#[derive(Resource, Debug, Clone, Default)]
pub struct EventLog(pub Vec<Event>);
