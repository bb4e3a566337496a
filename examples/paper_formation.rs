//! Runs the paper's scenario through the library API and prints its summary; with a second
//! argument, also writes a CSV trace (time, vehicle, position, formation error) every 0.35 s.
//!
//! `cargo run --release --example paper_formation -- [scenarios/paper.toml] [trace.csv]`

use std::io::Write;

use quadswarm::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "scenarios/paper.toml".into());
    let trace_path = args.next();
    let scenario = Scenario::load(&path)?.validate()?;
    let mut sim = Simulation::new(&scenario, &SimOptions::default())?;
    let mut trace = match &trace_path {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
            writeln!(f, "t_s,vehicle,x_m,y_m,z_m,formation_error_m")?;
            Some(f)
        }
        None => None,
    };
    let every = scenario.rates.planner_every;
    while sim.tick() < sim.total_ticks() {
        if let Some(f) = trace.as_mut().filter(|_| sim.tick() % every == 0) {
            write_trace(&mut sim, f)?;
        }
        sim.step();
    }
    print!("{}", sim.summary().table());
    Ok(())
}

fn write_trace(sim: &mut Simulation, f: &mut impl Write) -> std::io::Result<()> {
    let t = sim.tick() as f64 * sim.scenario().dt_s;
    let world = sim.app_mut().world_mut();
    let mut q = world.query::<(&VehicleId, &RigidBody, &MemberOf, &Slot)>();
    let rows: Vec<_> = q
        .iter(world)
        .map(|(id, b, m, s)| (id.0, b.0.position, m.formation, s.0))
        .collect();
    for (id, p, formation_entity, slot) in &rows {
        let formation = world
            .get::<Formation>(*formation_entity)
            .expect("formation entity");
        // The leader is the formation's slot 0 (its members are listed on the formation).
        let leader = rows
            .iter()
            .find(|r| r.2 == *formation_entity && r.3 == 0)
            .map_or(*p, |r| r.1);
        let err = (*p - (leader + formation.offsets[*slot])).length();
        writeln!(f, "{t:.3},{id},{:.4},{:.4},{:.4},{err:.4}", p.x, p.y, p.z)?;
    }
    Ok(())
}
