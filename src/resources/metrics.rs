//! Run-wide measurements kept by the monitor.

use bevy_ecs::prelude::*;

use crate::spatial::SpatialGrid;

/// Contacts, minimum distances and formation-error accumulators over the run.
#[derive(Resource, Debug, Clone)]
pub struct RunMetrics {
    /// Vehicle pairs that came closer than two body radii (counted on entry).
    pub vehicle_contacts: u64,
    /// Vehicle-obstacle contacts (counted on entry).
    pub obstacle_contacts: u64,
    /// Smallest vehicle-vehicle centre distance seen within the monitor range [m].
    pub min_vehicle_distance_m: f64,
    /// Smallest distance from a vehicle centre to an obstacle surface [m].
    pub min_obstacle_clearance_m: f64,
    /// Σ e² and count over follower samples.
    pub formation_sq_sum: f64,
    /// Number of follower samples.
    pub formation_samples: u64,
    /// Σ e² over samples in free flight.
    pub formation_free_sq_sum: f64,
    /// Number of free-flight samples.
    pub formation_free_samples: u64,
    /// Largest formation error [m].
    pub formation_max_m: f64,
    /// Largest formation error in free flight [m].
    pub formation_free_max_m: f64,
    /// Largest tilt [rad].
    pub max_tilt_rad: f64,
    /// Vehicle-ticks with a non-finite state.
    pub nonfinite_states: u64,
    /// First time every formation's leader was within 0.1 m of its last waypoint [s]
    /// (a formation lost entirely never arrives).
    pub time_to_goal_s: Option<f64>,
    /// First time every surviving vehicle was within 0.5 m of its goal [s] (the dense
    /// benchmarks' makespan).
    pub all_at_goal_s: Option<f64>,
    /// Pairs in contact on the last check (to count contacts on entry).
    pub touching_pairs: Vec<(u32, u32)>,
    /// (vehicle, obstacle) in contact on the last check.
    pub touching_obstacles: Vec<(u32, u32)>,
    /// Every vehicle's position this tick, in the order of `ids`.
    pub points: Vec<glam::DVec3>,
    /// Contact grid over `points` (rebuilt on the ticks the candidate pairs cannot be used).
    pub grid: SpatialGrid,
    /// Pairs (indices into `points`) that could touch before the next attitude tick: closer
    /// than the contact distance plus what they can close in that time. Empty and invalid
    /// until the first attitude tick.
    pub contact_candidates: Vec<(u32, u32)>,
    /// The `ids` the candidates were found for (`None`: no valid candidates).
    pub candidates_for: Option<Vec<u32>>,
    /// Sweep and prune for the per-tick contact pass.
    pub sweep: crate::spatial::SweepAndPrune,
    /// Obstacles whose surface was within the monitor range of each point at the last
    /// attitude tick: `near_obstacles[near_offsets[k]..near_offsets[k + 1]]`.
    pub near_obstacles: Vec<u32>,
    /// Offsets into `near_obstacles`, one more than points.
    pub near_offsets: Vec<u32>,
    /// Grid over the obstacle centres (built on first use).
    pub obstacle_grid: Option<SpatialGrid>,
    /// Grid over the same points with monitor-range cells (attitude rate).
    pub range_grid: SpatialGrid,
    /// Scratch copy of the points for `range_grid`.
    pub range_points: Vec<glam::DVec3>,
    /// Vehicle id of each grid point.
    pub ids: Vec<u32>,
    /// Grid point of each vehicle id (`u32::MAX` if absent).
    pub index_of: Vec<u32>,
    /// Distance from each grid point to its nearest vehicle within the monitor range [m]
    /// (infinite if none), from the last attitude tick.
    pub nearest_m: Vec<f64>,
}

impl Default for RunMetrics {
    fn default() -> Self {
        Self {
            vehicle_contacts: 0,
            obstacle_contacts: 0,
            min_vehicle_distance_m: f64::INFINITY,
            min_obstacle_clearance_m: f64::INFINITY,
            formation_sq_sum: 0.0,
            formation_samples: 0,
            formation_free_sq_sum: 0.0,
            formation_free_samples: 0,
            formation_max_m: 0.0,
            formation_free_max_m: 0.0,
            max_tilt_rad: 0.0,
            nonfinite_states: 0,
            time_to_goal_s: None,
            all_at_goal_s: None,
            touching_pairs: Vec::new(),
            touching_obstacles: Vec::new(),
            points: Vec::new(),
            grid: SpatialGrid::default(),
            contact_candidates: Vec::new(),
            candidates_for: None,
            range_grid: SpatialGrid::default(),
            sweep: crate::spatial::SweepAndPrune::default(),
            near_obstacles: Vec::new(),
            near_offsets: Vec::new(),
            obstacle_grid: None,
            range_points: Vec::new(),
            ids: Vec::new(),
            index_of: Vec::new(),
            nearest_m: Vec::new(),
        }
    }
}

/// Range within which the monitor measures pair distances exactly [m].
pub const MONITOR_RANGE_M: f64 = 6.0;
