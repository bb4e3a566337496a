//! What the monitor measures, one resource per writing system (all in the `Monitor` set):
//!
//! | resource | written by | read by |
//! |---|---|---|
//! | [`SwarmIndex`] | `index_positions` (every tick) | the monitor, the recorder |
//! | [`ContactMetrics`] | `detect_collisions` (every tick) | the summary |
//! | [`ContactTotals`] | `count_contacts` (every tick, from the `CollisionStarted` messages) | the summary, the recorder |
//! | [`Separation`] | `measure_separation` (attitude ticks) | flight metrics, summary, recorder |
//! | [`LastAttitudeTick`] | `measure_separation` (attitude ticks) | `detect_collisions` on the ticks after, flight metrics |
//! | [`FlightMetrics`] | `sample_flight_metrics` (attitude ticks) | the summary |

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::spatial::SpatialGrid;

/// Range within which the monitor measures pair distances exactly \[m\].
pub const MONITOR_RANGE_M: f64 = 6.0;

/// Every live vehicle's id and position this tick, in one order (the grid points' order).
#[derive(Resource, Debug, Clone, Default)]
pub struct SwarmIndex {
    /// Vehicle id of each point.
    pub ids: Vec<u32>,
    /// Point of each vehicle id (`u32::MAX` if absent).
    pub index_of: Vec<u32>,
    /// Each vehicle's position this tick, in the order of `ids`.
    pub points: Vec<DVec3>,
}

impl SwarmIndex {
    /// The point of vehicle `id`, if it is live.
    pub fn point_of(&self, id: u32) -> Option<usize> {
        self.index_of
            .get(id as usize)
            .filter(|&&k| k != u32::MAX)
            .map(|&k| k as usize)
    }
}

/// Contacts so far, counted on entry from the `CollisionStarted` messages.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ContactTotals {
    /// Vehicle pairs that came closer than two body radii.
    pub vehicle_contacts: u64,
    /// Vehicle-obstacle contacts.
    pub obstacle_contacts: u64,
}

/// The contact checks' state: who touches whom now, and the closest approaches they saw.
#[derive(Resource, Debug, Clone)]
pub struct ContactMetrics {
    /// Smallest vehicle-vehicle centre distance among pairs within the contact distance \[m\].
    pub min_contact_distance_m: f64,
    /// Smallest distance from a vehicle centre to an obstacle surface \[m\].
    pub min_obstacle_clearance_m: f64,
    /// Pairs in contact on the last check (to count contacts on entry).
    pub touching_pairs: Vec<(u32, u32)>,
    /// (vehicle, obstacle) in contact on the last check.
    pub touching_obstacles: Vec<(u32, u32)>,
    /// Contact grid over the points (rebuilt on the ticks the candidate pairs cannot be used).
    pub grid: SpatialGrid,
}

impl Default for ContactMetrics {
    fn default() -> Self {
        Self {
            min_contact_distance_m: f64::INFINITY,
            min_obstacle_clearance_m: f64::INFINITY,
            touching_pairs: Vec::new(),
            touching_obstacles: Vec::new(),
            grid: SpatialGrid::default(),
        }
    }
}

/// Pair distances within the monitor range, at the attitude rate.
#[derive(Resource, Debug, Clone)]
pub struct Separation {
    /// Smallest vehicle-vehicle centre distance within the monitor range so far \[m\].
    pub min_vehicle_distance_m: f64,
    /// Distance from each point to its nearest vehicle within the monitor range \[m\]
    /// (infinite if none), as of the last attitude tick.
    pub nearest_m: Vec<f64>,
    /// The pairs within the monitor range, from lists with a skin.
    pub range_pairs: crate::spatial_skin::PairSkin,
}

impl Default for Separation {
    fn default() -> Self {
        Self {
            min_vehicle_distance_m: f64::INFINITY,
            nearest_m: Vec::new(),
            range_pairs: Default::default(),
        }
    }
}

/// What `measure_separation` found at the last attitude tick, for the contact checks of every
/// tick until the next one: deliberately up to an attitude period old (a vehicle moves
/// centimetres in that time, far less than the margins these lists carry).
#[derive(Resource, Debug, Clone, Default)]
pub struct LastAttitudeTick {
    /// Pairs (indices into the points) that could touch before the next attitude tick:
    /// closer than the contact distance plus what they can close in that time.
    pub contact_candidates: Vec<(u32, u32)>,
    /// The ids the candidates were found for (`None`: no valid candidates).
    pub candidates_for: Option<Vec<u32>>,
    /// Obstacles whose surface was within the monitor range of each point:
    /// `near_obstacles[near_offsets[k]..near_offsets[k + 1]]`.
    pub near_obstacles: Vec<u32>,
    /// Offsets into `near_obstacles`, one more than points.
    pub near_offsets: Vec<u32>,
    /// The near-obstacle lists with a skin, reused while the vehicles stay near where they
    /// were built.
    pub obstacle_skin: crate::spatial_skin::ObstacleSkin,
}

/// Formation error, tilt, non-finite states and goal arrival over the run.
#[derive(Resource, Debug, Clone, Default)]
pub struct FlightMetrics {
    /// Σ e² over follower samples.
    pub formation_sq_sum: f64,
    /// Number of follower samples.
    pub formation_samples: u64,
    /// Σ e² over samples in free flight.
    pub formation_free_sq_sum: f64,
    /// Number of free-flight samples.
    pub formation_free_samples: u64,
    /// Largest formation error \[m\].
    pub formation_max_m: f64,
    /// Largest formation error in free flight \[m\].
    pub formation_free_max_m: f64,
    /// Largest tilt \[rad\].
    pub max_tilt_rad: f64,
    /// Vehicle-ticks with a non-finite state.
    pub nonfinite_states: u64,
    /// First time every formation's leader was within 0.1 m of its last waypoint \[s\]
    /// (a formation lost entirely never arrives).
    pub time_to_goal_s: Option<f64>,
    /// First time every surviving vehicle was within 0.5 m of its goal \[s\] (the dense
    /// benchmarks' makespan).
    pub all_at_goal_s: Option<f64>,
}

impl FlightMetrics {
    /// Adds one follower's formation error `e` \[m\], to the free-flight series too when its
    /// formation is `free` (nobody near a danger distance).
    pub fn add_formation_error(&mut self, e: f64, free: bool) {
        self.formation_sq_sum += e * e;
        self.formation_samples += 1;
        self.formation_max_m = self.formation_max_m.max(e);
        if free {
            self.formation_free_sq_sum += e * e;
            self.formation_free_samples += 1;
            self.formation_free_max_m = self.formation_free_max_m.max(e);
        }
    }
}
