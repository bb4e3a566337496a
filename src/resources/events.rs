//! The run's events as a typed bevy message: written by the systems that detect them (faults,
//! leader failover, re-formation), collected every tick into the [`super::EventLog`] that the
//! summary and the sinks read (`systems::events`). The log's text form (`what`, `who`,
//! `detail`) is made in one place, [`SwarmEvent::record`].

use bevy_ecs::prelude::*;

use super::Event;
use crate::faults::{LinkModel, Wind};

/// What happened.
#[derive(Debug, Clone, PartialEq)]
pub enum SwarmEventKind {
    /// A vehicle's motors went off; it left the swarm.
    VehicleLost {
        /// Vehicle id.
        vehicle: u32,
    },
    /// One rotor's top speed was scaled down.
    MotorFailure {
        /// Vehicle id.
        vehicle: u32,
        /// Rotor index (0-based).
        rotor: usize,
        /// Fraction of its top speed left.
        fraction: f64,
    },
    /// Every link got this delay, drop rate and range.
    CommDegraded {
        /// The link model from now on.
        link: LinkModel,
    },
    /// A wind started.
    WindStarted {
        /// The wind.
        wind: Wind,
    },
    /// Planner QPs fail on purpose for a while.
    SolverFailure {
        /// The vehicle, or every vehicle.
        vehicle: Option<u32>,
        /// For how many base ticks.
        ticks: u64,
    },
    /// A formation's leader was lost and another vehicle leads.
    LeaderChanged {
        /// Formation index.
        formation: usize,
        /// The new leader.
        vehicle: u32,
        /// Its slot before.
        slot: usize,
    },
    /// A formation has no vehicle left.
    FormationLost {
        /// Formation index.
        formation: usize,
    },
    /// A formation that lost its leader is back in shape.
    Reformed {
        /// Formation index.
        formation: usize,
        /// Time since the leader was lost \[s\].
        after_s: f64,
    },
}

/// One event of the run.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct SwarmEvent {
    /// When \[s\].
    pub time_s: f64,
    /// What.
    pub kind: SwarmEventKind,
}

impl SwarmEventKind {
    /// The event's name in the summary (`what`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::VehicleLost { .. } => "vehicle_loss",
            Self::MotorFailure { .. } => "motor_failure",
            Self::CommDegraded { .. } => "comm",
            Self::WindStarted { .. } => "wind",
            Self::SolverFailure { .. } => "solver_failure",
            Self::LeaderChanged { .. } => "leader_failover",
            Self::FormationLost { .. } => "formation_lost",
            Self::Reformed { .. } => "reformed",
        }
    }

    /// Who, in words.
    fn who(&self) -> String {
        match self {
            Self::VehicleLost { vehicle } | Self::MotorFailure { vehicle, .. } => {
                format!("vehicle {vehicle}")
            }
            Self::CommDegraded { .. } => "all links".into(),
            Self::WindStarted { wind } => wind.region.map_or("everywhere".into(), |(lo, hi)| {
                format!("region {:?}..{:?}", lo.to_array(), hi.to_array())
            }),
            Self::SolverFailure { vehicle, .. } => {
                vehicle.map_or("all vehicles".into(), |v| format!("vehicle {v}"))
            }
            Self::LeaderChanged { formation, .. }
            | Self::FormationLost { formation }
            | Self::Reformed { formation, .. } => format!("formation {formation}"),
        }
    }

    /// Details, in words.
    fn detail(&self) -> String {
        match self {
            Self::VehicleLost { .. } => "motors off, left the swarm".into(),
            Self::MotorFailure {
                rotor, fraction, ..
            } => format!(
                "rotor {} at {:.0} % of its top speed",
                rotor + 1,
                100.0 * fraction
            ),
            Self::CommDegraded { link } => format!(
                "delay {} ticks, drop {:.0} %, range {} m",
                link.delay_ticks,
                100.0 * link.drop_probability,
                link.range_m
            ),
            Self::WindStarted { wind } => {
                let v = wind.velocity_mps;
                format!(
                    "mean ({:.1}, {:.1}, {:.1}) m/s, gusts {} m/s, turbulence {} m/s",
                    v.x, v.y, v.z, wind.gust_mps, wind.turbulence_mps
                )
            }
            Self::SolverFailure { ticks, .. } => format!("planner QPs fail for {ticks} ticks"),
            Self::LeaderChanged { vehicle, slot, .. } => {
                format!("vehicle {vehicle} (slot {slot}) leads")
            }
            Self::FormationLost { .. } => "no vehicle left".into(),
            Self::Reformed { after_s, .. } => format!("{after_s:.2} s after the leader was lost"),
        }
    }
}

impl SwarmEvent {
    /// The event as the summary records it.
    pub fn record(&self) -> Event {
        Event {
            time_s: self.time_s,
            what: self.kind.name().into(),
            who: self.kind.who(),
            detail: self.kind.detail(),
        }
    }
}

/// What a vehicle touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactWith {
    /// Another vehicle (its id; the pair is written once, lower id first).
    Vehicle(u32),
    /// An obstacle (its index in the scenario's obstacle list).
    Obstacle(u32),
}

/// A contact began this tick (the twin of avian's `CollisionStart`): written by
/// `detect_collisions` once per contact on entry, counted into
/// [`ContactTotals`](super::ContactTotals) by `count_contacts`.
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct CollisionStarted {
    /// When \[s\].
    pub time_s: f64,
    /// The vehicle (for a vehicle pair, the lower id).
    pub vehicle: u32,
    /// What it touched.
    pub with: ContactWith,
}

impl CollisionStarted {
    /// The contact in words ("vehicle 3 touched vehicle 7", "vehicle 3 touched obstacle 0").
    pub fn describe(&self) -> String {
        match self.with {
            ContactWith::Vehicle(b) => format!("vehicle {} touched vehicle {b}", self.vehicle),
            ContactWith::Obstacle(k) => format!("vehicle {} touched obstacle {k}", self.vehicle),
        }
    }
}

/// Slack above which a plan's relaxed rows are reported as [`SlackUsed`] \[m\] (the recordings'
/// slack warning).
pub const SLACK_REPORTED_M: f64 = 0.01;

/// A vehicle's new plan relaxed some of its soft rows by more than [`SLACK_REPORTED_M`]:
/// written by `report_slack` on planner ticks, read by the recorder (the Foxglove `/events`
/// warnings).
#[derive(Message, Debug, Clone, Copy, PartialEq)]
pub struct SlackUsed {
    /// When the plan was made \[s\].
    pub time_s: f64,
    /// Vehicle id.
    pub vehicle: u32,
    /// The plan's largest violation per kind of row (vehicle, obstacle, ground, other) \[m\].
    pub slack_m: [f64; 4],
}

impl SlackUsed {
    /// The relaxation in words ("vehicle 3 relaxed its rows by vehicle 0.021 m, ground 0.012 m").
    pub fn describe(&self) -> String {
        let kinds = ["vehicle", "obstacle", "ground", "other"];
        let parts: Vec<String> = kinds
            .iter()
            .zip(self.slack_m)
            .filter(|(_, s)| *s > SLACK_REPORTED_M)
            .map(|(k, s)| format!("{k} {s:.3} m"))
            .collect();
        format!(
            "vehicle {} relaxed its rows by {}",
            self.vehicle,
            parts.join(", ")
        )
    }
}
