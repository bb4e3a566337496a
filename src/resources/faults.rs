//! Scheduled faults, their active effects, and the event log.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::faults::{Fault, LinkModel, Wind};

/// Faults still to come, sorted by tick. (One who adds faults to a running app sets
/// [`FaultsInPlay`] too.)
#[derive(Resource, Debug, Clone, Default)]
pub struct FaultSchedule {
    /// The faults.
    pub faults: Vec<Fault>,
    /// Index of the next fault to apply.
    pub next: usize,
}

/// Whether the fault systems have anything to do: the scenario schedules faults, or a vehicle
/// has been marked `Lost` (by a fault or by anyone's system; an observer sets it). Until then
/// a `Simulation` keeps the `FaultSystems` out of its schedule (and an app run by hand skips
/// them by this run condition): each of the six would cost bevy's executor ~175 instructions
/// a tick to find nothing to do.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultsInPlay(pub bool);

/// The fault systems' run condition: [`FaultsInPlay`].
pub fn faults_in_play(in_play: Res<FaultsInPlay>) -> bool {
    in_play.0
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
