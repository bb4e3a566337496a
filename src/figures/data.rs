//! What the figures plot: the run context and the sampled series, filled either live (the
//! figures plugin) or from an MCAP recording, through the same calls.

use glam::DVec3;

use crate::mpc::planner::PlanOutcome;
use crate::recording::RunContext;

/// `slot` value of a sample where the vehicle was not seen.
pub const NO_SLOT: u32 = u32::MAX;

const NAN3: DVec3 = DVec3::splat(f64::NAN);

/// One vehicle's series; every vector has one entry per sample (NaN where unknown).
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleTrack {
    /// Vehicle id.
    pub id: u32,
    /// Formation index per sample ([`NO_SLOT`] where unseen).
    pub formation: Vec<u32>,
    /// Slot per sample (0 = leader; [`NO_SLOT`] where unseen).
    pub slot: Vec<u32>,
    /// The slot's offset from the leader per sample \[m\] (offsets move when a leader is lost).
    pub slot_offset: Vec<DVec3>,
    /// Position \[m\].
    pub position: Vec<DVec3>,
    /// Roll, pitch, yaw \[rad\].
    pub attitude: Vec<DVec3>,
    /// Attitude set-point \[rad\].
    pub attitude_setpoint: Vec<DVec3>,
    /// Tracking reference position \[m\].
    pub reference: Vec<DVec3>,
}

impl VehicleTrack {
    fn new(id: u32) -> Self {
        Self {
            id,
            formation: Vec::new(),
            slot: Vec::new(),
            slot_offset: Vec::new(),
            position: Vec::new(),
            attitude: Vec::new(),
            attitude_setpoint: Vec::new(),
            reference: Vec::new(),
        }
    }

    fn pad_to(&mut self, n: usize) {
        self.formation.resize(n, NO_SLOT);
        self.slot.resize(n, NO_SLOT);
        self.slot_offset.resize(n, NAN3);
        self.position.resize(n, NAN3);
        self.attitude.resize(n, NAN3);
        self.attitude_setpoint.resize(n, NAN3);
        self.reference.resize(n, NAN3);
    }
}

/// One vehicle at one sample.
#[derive(Debug, Clone, Copy)]
pub struct VehicleSample {
    /// Vehicle id.
    pub id: u32,
    /// Formation index.
    pub formation: u32,
    /// Slot (0 = leader).
    pub slot: u32,
    /// The slot's current offset from the leader \[m\].
    pub slot_offset: DVec3,
    /// Position \[m\].
    pub position: DVec3,
    /// Roll, pitch, yaw \[rad\].
    pub attitude: DVec3,
}

/// One planner solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveSample {
    /// When the plan was made \[s\].
    pub t_s: f64,
    /// Vehicle id.
    pub vehicle: u32,
    /// Wall time of the solve \[µs\].
    pub time_us: f64,
    /// How the plan was obtained.
    pub outcome: PlanOutcome,
}

/// Something that happened, drawn as a vertical line on the time plots.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// When \[s\].
    pub t_s: f64,
    /// What (e.g. `leader_failover`).
    pub label: String,
}

/// Everything the figures are drawn from.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureData {
    /// The run context (obstacles, distances, formations).
    pub context: RunContext,
    /// Sample times \[s\].
    pub times: Vec<f64>,
    /// One track per vehicle, sorted by id once [`FigureData::finish`] ran.
    pub vehicles: Vec<VehicleTrack>,
    /// Planner solves in the order they were seen.
    pub solves: Vec<SolveSample>,
    /// The run's events (faults, hand-overs), in time order.
    pub events: Vec<Marker>,
    by_id: Vec<u32>,
}

impl FigureData {
    /// Empty series over `context`.
    pub fn new(context: RunContext) -> Self {
        Self {
            context,
            times: Vec::new(),
            vehicles: Vec::new(),
            solves: Vec::new(),
            events: Vec::new(),
            by_id: Vec::new(),
        }
    }

    /// Starts a sample at `t_s`; vehicles not pushed before the next one stay NaN.
    pub fn begin_sample(&mut self, t_s: f64) {
        self.end_sample();
        self.times.push(t_s);
    }

    /// Pads every track to the sample count.
    pub fn end_sample(&mut self) {
        let n = self.times.len();
        for v in &mut self.vehicles {
            if v.position.len() < n {
                v.pad_to(n);
            }
        }
    }

    /// Whether every series of every track has one entry per sample.
    pub fn is_complete(&self) -> bool {
        let n = self.times.len();
        self.vehicles.iter().all(|v| {
            [
                v.formation.len(),
                v.slot.len(),
                v.slot_offset.len(),
                v.position.len(),
                v.attitude.len(),
                v.attitude_setpoint.len(),
                v.reference.len(),
            ]
            .iter()
            .all(|&l| l == n)
        })
    }

    fn track(&mut self, id: u32) -> &mut VehicleTrack {
        let k = id as usize;
        if self.by_id.len() <= k {
            self.by_id.resize(k + 1, u32::MAX);
        }
        if self.by_id[k] == u32::MAX {
            self.by_id[k] = self.vehicles.len() as u32;
            self.vehicles.push(VehicleTrack::new(id));
        }
        &mut self.vehicles[self.by_id[k] as usize]
    }

    /// Adds one vehicle's state to the current sample.
    pub fn push_vehicle(&mut self, s: VehicleSample) {
        let n = self.times.len();
        if n == 0 {
            return;
        }
        let t = self.track(s.id);
        t.pad_to(n - 1);
        t.formation.push(s.formation);
        t.slot.push(s.slot);
        t.slot_offset.push(s.slot_offset);
        t.position.push(s.position);
        t.attitude.push(s.attitude);
        t.attitude_setpoint.push(NAN3);
        t.reference.push(NAN3);
    }

    /// Sets a vehicle's set-points in the current sample (after its state).
    pub fn set_setpoint(&mut self, id: u32, attitude_setpoint: DVec3, reference: DVec3) {
        let n = self.times.len();
        let t = self.track(id);
        if n > 0 && t.position.len() == n {
            t.attitude_setpoint[n - 1] = attitude_setpoint;
            t.reference[n - 1] = reference;
        }
    }

    /// Records one planner solve.
    pub fn push_solve(&mut self, s: SolveSample) {
        self.solves.push(s);
    }

    /// Brings every series to one entry per sample (NaN padding) and sorts the tracks by
    /// vehicle id.
    pub fn finish(&mut self) {
        let n = self.times.len();
        for v in &mut self.vehicles {
            v.pad_to(n);
        }
        self.vehicles.sort_by_key(|v| v.id);
        self.by_id.clear();
        for (k, v) in self.vehicles.iter().enumerate() {
            let id = v.id as usize;
            if self.by_id.len() <= id {
                self.by_id.resize(id + 1, u32::MAX);
            }
            self.by_id[id] = k as u32;
        }
    }

    /// Number of formations seen in the context.
    pub fn formation_count(&self) -> usize {
        self.context.formations.len()
    }
}
