//! Summary metrics that must not lie: arrival is measured at the state's own time, a lost
//! vehicle is never at its goal, and a diverged value surfaces instead of being dropped.

mod common;

use quadswarm::prelude::*;

const ONE: &str = "[sim]\nduration_s = 12.0\n[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 2.0]\nwaypoints_m = [[3.0, 0.0, 2.0]]\ncruise_speed_mps = 1.0\nramp_s = 1.0\n";

#[test]
fn time_to_goal_is_the_time_of_the_first_state_within_0_1_m() {
    let v = common::scenario(ONE);
    let goal = v.formations[0].path.goal();
    let dt = v.dt_s;
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    let mut first = None;
    while sim.tick() < sim.total_ticks() {
        sim.step();
        // After a step the clock has advanced: the state is the one at tick·dt.
        let world = sim.app_mut().world_mut();
        let mut q = world.query::<&RigidBody>();
        let p = q.iter(world).next().unwrap().0.position;
        if first.is_none() && (p - goal).length() < 0.1 {
            first = Some(sim.tick() as f64 * dt);
        }
    }
    let s = sim.summary();
    let first = first.expect("the vehicle arrived");
    assert_eq!(
        s.time_to_goal_s,
        Some(first),
        "stamped with the state's time"
    );
}

#[test]
fn a_run_whose_every_vehicle_is_lost_has_not_reached_its_goal() {
    let v = common::scenario(&format!(
        "{ONE}[[faults]]\nkind = \"vehicle_loss\"\ntime_s = 0.0\nvehicle = 0\n"
    ));
    let s = common::run(&v);
    assert_eq!(s.vehicles_lost, 1);
    assert!(!s.goal_reached, "{}", s.table());
    assert_eq!(s.time_to_goal_s, None);
}

#[test]
fn a_formation_lost_entirely_keeps_the_run_from_its_goal() {
    // Two formations; the second (one vehicle) is lost at once, the first arrives.
    let v = common::scenario(&format!(
        "{ONE}[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 10.0, 2.0]\nwaypoints_m = [[3.0, 10.0, 2.0]]\n\
         [[faults]]\nkind = \"vehicle_loss\"\ntime_s = 0.0\nvehicle = 1\n"
    ));
    let s = common::run(&v);
    assert!(
        s.goal_error_max_m < 0.5,
        "the survivor arrived: {}",
        s.goal_error_max_m
    );
    assert!(!s.goal_reached);
    assert_eq!(s.time_to_goal_s, None);
}

#[test]
fn a_diverged_leader_surfaces_as_non_finite_not_zero() {
    let v = common::scenario(ONE);
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    sim.step_n(100);
    let world = sim.app_mut().world_mut();
    let mut q = world.query::<&mut RigidBody>();
    for mut b in q.iter_mut(world) {
        b.0.position.x = f64::NAN;
    }
    let s = sim.summary();
    assert!(s.leader_goal_error_m.is_nan(), "{}", s.leader_goal_error_m);
    assert!(!s.goal_reached);
    assert!(s.nonfinite_fields().contains(&"leader_goal_error_m"));
    let json = serde_json::to_value(&s).unwrap();
    assert!(json["leader_goal_error_m"].is_null() && json["goal_error_max_m"].is_null());
}
