//! The `quadswarm bench` measurements: real-time factor and per-layer wall time per
//! vehicle-second, for lower-layer-only swarms of several sizes and for the paper scenarios.

use std::path::PathBuf;

use crate::scenario::{FormationSection, Scenario, ScenarioError, ShapeKind, ShapeSection};
use crate::sim::{SimOptions, Simulation};
use crate::summary::Summary;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Simulated seconds per case.
    pub duration_s: f64,
    /// Vehicle counts of the lower-layer-only cases.
    pub vehicles: Vec<usize>,
    /// Folder holding `paper.toml` and `paper_constraint.toml`.
    pub paper_dir: Option<PathBuf>,
    /// Worker threads.
    pub threads: Option<usize>,
}

/// A lower-layer-only swarm: `n` vehicles in a grid 3 m apart tracking a straight 1 m/s
/// reference directly (no planner).
pub fn lower_layer_scenario(n: usize, duration_s: f64) -> Scenario {
    let mut s = Scenario::from_toml("").expect("empty scenario parses");
    s.name = Some(format!("lower-layer-{n}"));
    s.sim.duration_s = duration_s;
    s.planner.enabled = false;
    s.formations.push(FormationSection {
        offsets_m: None,
        shape: Some(ShapeSection {
            kind: ShapeKind::Grid,
            count: n,
            spacing_m: 3.0,
        }),
        start_m: [0.0, 0.0, 2.0],
        waypoints_m: vec![[1000.0, 0.0, 2.0]],
        cruise_speed_mps: 1.0,
        ramp_s: 3.0,
    });
    s
}

fn per_vehicle_us(total_s: f64, s: &Summary) -> f64 {
    total_s * 1e6 / (s.vehicles as f64 * s.sim_time_s)
}

fn row(label: &str, s: &Summary) -> String {
    format!(
        "| {label} | {} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.1} / {:.1} | {:.1} % |",
        s.vehicles,
        s.sim_time_s,
        s.real_time_factor,
        per_vehicle_us(s.planner.total_time_s, s),
        per_vehicle_us(s.position_mpc.total_time_s, s),
        per_vehicle_us(s.attitude_mpc.total_time_s, s),
        s.planner.solve_time_us.median,
        s.planner.solve_time_us.p99,
        if s.planner.solves > 0 {
            100.0 * s.planner.constrained as f64 / s.planner.solves as f64
        } else {
            0.0
        },
    )
}

/// Runs every case and returns a Markdown table.
pub fn run(opts: &BenchOptions) -> Result<String, ScenarioError> {
    let mut out = String::new();
    out += "| case | vehicles | sim s | real-time factor | planner us/veh-s | position MPC us/veh-s | attitude MPC us/veh-s | planner solve median / p99 us | planner QPs via clarabel |\n";
    out += "|---|---|---|---|---|---|---|---|---|\n";
    let options = SimOptions {
        duration_s: None,
        threads: opts.threads,
    };
    for &n in &opts.vehicles {
        let v = lower_layer_scenario(n, opts.duration_s).validate()?;
        let mut sim = Simulation::new(&v, &options)?;
        sim.run(None, |_, _| {});
        out += &row("lower layer only", &sim.summary());
        out.push('\n');
    }
    if let Some(dir) = &opts.paper_dir {
        for file in ["paper.toml", "paper_constraint.toml"] {
            let v = Scenario::load(dir.join(file))?.validate()?;
            let mut sim = Simulation::new(&v, &options)?;
            sim.run(None, |_, _| {});
            out += &row(file, &sim.summary());
            out.push('\n');
        }
    }
    Ok(out)
}
