//! The fault systems join a simulation's schedule only once something puts them in play, and
//! the schedule is still checked with them before the first tick.

mod common;

use bevy_ecs::prelude::*;
use quadswarm::components::RotorLimits;
use quadswarm::prelude::*;
use quadswarm::resources::{ActiveFaults, FaultsInPlay};

/// Whether `apply_faults` (one of the set) is in the simulation's schedule.
fn fault_systems_scheduled(sim: &mut Simulation) -> bool {
    let world = sim.app_mut().world_mut();
    world.schedule_scope(SimStep, |_, schedule| {
        schedule
            .systems()
            .unwrap()
            .any(|(_, s)| s.name().to_string().ends_with("apply_faults"))
    })
}

#[test]
fn a_vehicle_lost_between_steps_brings_the_fault_systems_in_for_the_next_tick() {
    let v = common::scenario_file("paper_constraint.toml");
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    sim.step_n(100);
    assert!(!fault_systems_scheduled(&mut sim), "nothing in play: out");
    // Lost from outside the schedule, the way a `vehicle_loss` fault marks it.
    let world = sim.app_mut().world_mut();
    let (e, _) = world
        .query::<(Entity, &VehicleId)>()
        .iter(world)
        .find(|(_, id)| id.0 == 0)
        .unwrap();
    world.get_mut::<RotorLimits>(e).unwrap().0 = Some([0.0; 4]);
    world
        .entity_mut(e)
        .insert(Lost)
        .remove::<(MemberOf, Plan)>();
    assert!(world.resource::<FaultsInPlay>().0, "the observer saw it");
    sim.step();
    assert!(fault_systems_scheduled(&mut sim), "in for the next tick");
    sim.step_n((20.0 / v.dt_s).round() as u64);
    // `ground_lost_vehicles` holds it on the ground; `fail_over` and `watch_reformation` ran.
    let world = sim.app_mut().world_mut();
    let body = world.get::<RigidBody>(e).unwrap().0;
    assert_eq!((body.position.z, body.velocity), (0.0, DVec3::ZERO));
    let s = sim.summary();
    let what: Vec<&str> = s.events.iter().map(|e| e.what.as_str()).collect();
    assert!(what.contains(&"leader_failover"), "{what:?}");
    assert!(what.contains(&"reformed"), "{what:?}");

    // A scenario with faults has them from the start.
    let mut sim = Simulation::new(
        &common::scenario_file("leader_loss.toml"),
        &SimOptions::default(),
    )
    .unwrap();
    sim.step();
    assert!(fault_systems_scheduled(&mut sim));
}

/// Writes what `apply_faults` writes, unordered with it.
fn clash_with_apply_faults(mut active: ResMut<ActiveFaults>) {
    active.max_disturbance_mps2 += 0.0;
}

#[test]
#[should_panic(expected = "apply_faults")]
fn an_ambiguity_with_a_fault_system_is_an_error_at_the_first_tick_without_faults() {
    let v = common::scenario_file("paper_constraint.toml");
    let mut sim = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.add_systems(SimStep, clash_with_apply_faults.in_set(SimSystems::Events));
    })
    .unwrap();
    sim.step();
}
