//! The dense-swarm benchmark table (`quadswarm bench --dense`): one row per generated case
//! ([`crate::generate`]), with safety (contacts, flown and planned minimum distance, slack),
//! liveness (vehicles at goal, makespan against the straight-line time) and cost.

use crate::generate::Generated;
use crate::scenario::ScenarioError;
use crate::summary::Summary;

/// One benchmark case, measured.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DenseRow {
    /// What was flown (e.g. `swap 64, 1 m/s, jitter 0°`).
    pub case: String,
    /// Vehicles.
    pub vehicles: usize,
    /// Vehicle-vehicle contacts.
    pub contacts: u64,
    /// Smallest flown centre distance \[m\].
    pub min_distance_m: Option<f64>,
    /// Smallest planned separation \[m\].
    pub min_planned_m: Option<f64>,
    /// First time every vehicle was within 0.5 m of its goal, over the straight-line time at
    /// cruise speed (null: not all arrived).
    pub makespan_ratio: Option<f64>,
    /// Vehicles within 0.5 m of their goal at the end.
    pub at_goal: usize,
    /// Planner fallbacks.
    pub fallbacks: u64,
    /// Vehicle planner ticks with slack on a vehicle row, and the largest \[m\].
    pub vehicle_slack: (u64, f64),
    /// Planner ticks with any slack.
    pub slack_ticks: u64,
    /// Real-time factor.
    pub real_time_factor: f64,
    /// Planner solve p99 \[µs\].
    pub planner_p99_us: f64,
}

/// Runs one generated case to its end.
pub fn dense_case(
    case: &str,
    g: &Generated,
    threads: Option<usize>,
) -> Result<(DenseRow, Summary), ScenarioError> {
    let s = crate::bench::run_to_end(&g.toml, threads)?;
    let row = DenseRow {
        case: case.to_string(),
        vehicles: s.vehicles,
        contacts: s.collisions.vehicle_vehicle,
        min_distance_m: s.min_vehicle_distance_m,
        min_planned_m: s.min_planned_separation_m,
        makespan_ratio: s.all_at_goal_s.map(|t| t / g.straight_line_s),
        at_goal: s.vehicles_at_goal,
        fallbacks: s.planner.fallbacks,
        vehicle_slack: (s.slack.vehicle.ticks, s.slack.vehicle.max_m),
        slack_ticks: s.slack.ticks,
        real_time_factor: s.real_time_factor,
        planner_p99_us: s.planner.solve_time_us.p99,
    };
    Ok((row, s))
}

/// The rows as a Markdown table.
pub fn dense_table(rows: &[DenseRow]) -> String {
    let opt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |x| format!("{x:.d$}"));
    let mut out = String::from(
        "| case | N | contacts | min distance m (flown / planned) | makespan / straight line | at goal | fallbacks | slack ticks (vehicle rows, max m) | real-time factor | planner p99 us |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out += &format!(
            "| {} | {} | {} | {} / {} | {} | {}/{} | {} | {} ({}, {:.3}) | {:.1} | {:.0} |\n",
            r.case,
            r.vehicles,
            r.contacts,
            opt(r.min_distance_m, 2),
            opt(r.min_planned_m, 2),
            opt(r.makespan_ratio, 2),
            r.at_goal,
            r.vehicles,
            r.fallbacks,
            r.slack_ticks,
            r.vehicle_slack.0,
            r.vehicle_slack.1,
            r.real_time_factor,
            r.planner_p99_us
        );
    }
    out
}
