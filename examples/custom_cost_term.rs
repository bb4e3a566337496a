//! A planner term written outside the crate with only its public API: an altitude ceiling,
//! shipped as a plugin that also makes it usable from scenario files by name. The paper
//! scenario (constraint formulation) climbs over its obstacles; with a 4 m ceiling it must
//! go round them instead. Prints the highest altitude flown with and without the term.
//!
//! `cargo run --release --example custom_cost_term -- [scenarios/paper_constraint.toml] [ceiling_m] [duration_s]`

use bevy_app::{App, Plugin};
use quadswarm::glam::DVec3;
use quadswarm::mpc::planner::TermParams;
use quadswarm::prelude::*;

/// Keeps every predicted altitude at or below `max_m` (a soft row per horizon step, priced at
/// `weight` per metre of violation).
#[derive(Clone)]
struct AltitudeCeiling {
    max_m: f64,
    weight: f64,
}

impl PlannerTerm for AltitudeCeiling {
    fn name(&self) -> &str {
        "altitude_ceiling"
    }

    fn add_to(&self, _ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        for s in 1..=qp.horizon() {
            // z(k+s) ≤ max  ⇔  (−ẑ)ᵀ p(k+s) ≥ −max
            qp.add_soft_lower_bound(Quantity::Position, s, -DVec3::Z, -self.max_m, self.weight);
        }
    }
}

/// Adds the ceiling to every vehicle and registers `altitude_ceiling` for scenario files.
struct AltitudeCeilingPlugin {
    max_m: f64,
}

impl Plugin for AltitudeCeilingPlugin {
    fn build(&self, app: &mut App) {
        app.add_planner_term(AltitudeCeiling {
            max_m: self.max_m,
            weight: 1e4,
        });
        app.register_planner_term(
            "altitude_ceiling",
            Box::new(|p: &mut TermParams<'_>| {
                let max_m = p.f64("max_m")?;
                let weight = p.f64_or("weight", 1e4)?;
                Ok(Box::new(AltitudeCeiling { max_m, weight }) as Box<dyn PlannerTerm>)
            }),
        );
    }
}

fn highest_altitude(sim: &mut Simulation) -> f64 {
    let mut top = f64::MIN;
    while sim.tick() < sim.total_ticks() {
        sim.step_n(5);
        let world = sim.app_mut().world_mut();
        for body in world.query::<&RigidBody>().iter(world) {
            top = top.max(body.0.position.z);
        }
    }
    top
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "scenarios/paper_constraint.toml".into());
    let ceiling: f64 = args.next().map_or(Ok(4.0), |a| a.parse())?;
    let duration: Option<f64> = args.next().map(|a| a.parse()).transpose()?;
    let scenario = Scenario::load(&path)?.validate()?;
    let options = SimOptions {
        duration_s: duration,
        ..Default::default()
    };

    let mut plain = Simulation::new(&scenario, &options)?;
    let top_plain = highest_altitude(&mut plain);
    let mut capped = Simulation::with_plugins(&scenario, &options, |app| {
        app.add_plugins(AltitudeCeilingPlugin { max_m: ceiling });
    })?;
    let top_capped = highest_altitude(&mut capped);
    let s = capped.summary();
    println!("highest altitude without the term: {top_plain:.3} m");
    println!("highest altitude with a {ceiling} m ceiling: {top_capped:.3} m");
    for t in &s.planner_terms {
        println!("  term {:<20} total cost {:>14.3}", t.name, t.total);
    }
    println!(
        "contacts: {} vehicle-vehicle, {} vehicle-obstacle; min clearance {:.3} m; goal reached {}",
        s.collisions.vehicle_vehicle,
        s.collisions.vehicle_obstacle,
        s.min_obstacle_clearance_m.unwrap_or(f64::NAN),
        s.goal_reached
    );
    Ok(())
}
