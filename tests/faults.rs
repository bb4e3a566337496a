//! Faults on the full stack: leader loss and failover, lossy and delayed links, wind, motor
//! failure, and injected solver failures.

mod common;

fn with_faults(file: &str, faults: &str) -> quadswarm::prelude::ValidScenario {
    let text = std::fs::read_to_string(format!("{}/scenarios/{file}", env!("CARGO_MANIFEST_DIR")))
        .unwrap();
    common::scenario(&format!("{text}\n{faults}"))
}

#[test]
fn after_the_leader_is_lost_the_survivors_reform_and_reach_the_goal() {
    let s = common::run(&common::scenario_file("leader_loss.toml"));
    println!("{}\n{:#?}", s.table(), s.events);
    assert_eq!(s.vehicles_lost, 1);
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(
        s.goal_reached,
        "survivors' goal error {}",
        s.goal_error_max_m
    );
    let what: Vec<(&str, f64)> = s
        .events
        .iter()
        .map(|e| (e.what.as_str(), e.time_s))
        .collect();
    assert_eq!(what[0], ("vehicle_loss", 20.0));
    // Failover within one planner tick (here: the same tick).
    assert!(
        what.iter()
            .any(|(w, t)| *w == "leader_failover" && *t <= 20.35)
    );
    assert!(
        what.iter().any(|(w, t)| *w == "reformed" && *t > 20.0),
        "{what:?}"
    );
}

#[test]
fn fifty_vehicles_stay_collision_free_with_20_percent_drops_and_a_tick_of_delay() {
    let s = common::run(&common::scenario_file("lossy_comm.toml"));
    println!("{}", s.table());
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(
        s.goal_error_max_m <= 1.0,
        "goal error {}",
        s.goal_error_max_m
    );
    assert!(s.events.iter().any(|e| e.what == "comm"));
}

#[test]
fn the_paper_scenario_reaches_its_goal_in_a_gusty_5_mps_wind() {
    let s = common::run(&common::scenario_file("windy.toml"));
    println!("{}", s.table());
    assert!(
        s.max_disturbance_mps2 > 1.0,
        "the wind was applied: {}",
        s.max_disturbance_mps2
    );
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(s.goal_reached, "goal error {}", s.goal_error_max_m);
    // The same scenario without wind feels nothing.
    let calm = common::run(&common::scenario_file("paper_constraint.toml"));
    assert_eq!(calm.max_disturbance_mps2, 0.0);
}

#[test]
fn injected_solver_failures_fall_back_without_nan_and_are_counted() {
    let v = with_faults(
        "paper_constraint.toml",
        "[[faults]]\nkind = \"solver_failure\"\ntime_s = 12.0\nduration_s = 2.0\n",
    );
    let s = common::run(&v);
    println!("{}", s.table());
    assert_eq!(s.nonfinite_states, 0);
    // Only QPs that need clarabel can fail; the closed-form ones are exact without it.
    assert!(s.planner.failures > 0, "failures were injected and counted");
    assert_eq!(s.planner.failures, s.planner.fallbacks);
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(s.goal_reached);
}

#[test]
fn a_weak_motor_is_flown_around() {
    let v = with_faults(
        "paper_constraint.toml",
        "[[faults]]\nkind = \"motor_failure\"\ntime_s = 15.0\nvehicle = 1\nrotor = 2\nfraction = 0.85\n",
    );
    let s = common::run(&v);
    println!("{}", s.table());
    assert_eq!(s.nonfinite_states, 0);
    assert!(
        s.events
            .iter()
            .any(|e| e.what == "motor_failure" && e.who == "vehicle 1")
    );
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(
        s.goal_error_max_m < 2.0,
        "goal error {}",
        s.goal_error_max_m
    );
}
