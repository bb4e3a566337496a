//! Fifty vehicles in one formation crossing an obstacle field (`scenarios/swarm50.toml`), on
//! all cores: prints the summary and the time per simulated second.
//!
//! `cargo run --release --example swarm_50 -- [scenarios/swarm50.toml] [threads]`

use quadswarm::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "scenarios/swarm50.toml".into());
    let threads = args.next().map(|t| t.parse()).transpose()?;
    let scenario = Scenario::load(&path)?.validate()?;
    let mut sim = Simulation::new(
        &scenario,
        &SimOptions {
            threads,
            ..Default::default()
        },
    )?;
    sim.run(None, |done, total| {
        if done % 5000 == 0 {
            eprintln!("{:>5.1} %", 100.0 * done as f64 / total as f64);
        }
    });
    let (summary, _) = sim.finish();
    print!("{}", summary.table());
    println!(
        "{} vehicles, {:.0} s simulated: {:.1} ms of wall time per simulated second",
        summary.vehicles,
        summary.sim_time_s,
        1e3 * summary.wall_time_s / summary.sim_time_s
    );
    Ok(())
}
