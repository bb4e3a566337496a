//! The paper's formation loses its leader at t = 20 s (`scenarios/leader_loss.toml`): the next
//! slot takes the lead on the same tick, the two survivors re-form and fly on. Prints the
//! events and where every vehicle ended up.
//!
//! `cargo run --release --example leader_failover -- [scenarios/leader_loss.toml]`

use quadswarm::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "scenarios/leader_loss.toml".into());
    let scenario = Scenario::load(&path)?.validate()?;
    let mut sim = Simulation::new(&scenario, &SimOptions::default())?;
    sim.run(None, |_, _| {});
    let (summary, _) = sim.finish();
    for e in &summary.events {
        println!(
            "{:>7.2} s  {:<16} {:<12} {}",
            e.time_s, e.what, e.who, e.detail
        );
    }
    let world = sim.app_mut().world_mut();
    let mut q = world.query::<(&VehicleId, &RigidBody, Option<&Lost>)>();
    let mut rows: Vec<_> = q
        .iter(world)
        .map(|(id, b, lost)| (id.0, b.0.position, lost.is_some()))
        .collect();
    rows.sort_by_key(|r| r.0);
    for (id, p, lost) in rows {
        println!(
            "vehicle {id}: ({:.2}, {:.2}, {:.2}){}",
            p.x,
            p.y,
            p.z,
            if lost { "  lost" } else { "" }
        );
    }
    println!(
        "survivors at their goals: {} (max error {:.3} m); contacts {}",
        summary.goal_reached,
        summary.goal_error_max_m,
        summary.collisions.vehicle_vehicle + summary.collisions.vehicle_obstacle
    );
    Ok(())
}
