//! Swarm scale: the 50-vehicle and crossing scenarios fly collision-free to their goals, and a
//! 1000-vehicle run (every stage parallel) gives the same summary on 1 and 2 threads.

mod common;

#[test]
fn fifty_vehicles_cross_the_obstacle_field_to_the_goal() {
    let s = common::run(&common::scenario_file("swarm50.toml"));
    println!("{}", s.table());
    assert_eq!(s.vehicles, 50);
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(
        s.goal_error_max_m <= 1.0,
        "goal error {}",
        s.goal_error_max_m
    );
    assert_eq!(s.nonfinite_states, 0);
}

#[test]
fn two_formations_cross_head_on_without_contact() {
    let s = common::run(&common::scenario_file("crossing.toml"));
    println!("{}", s.table());
    assert_eq!(s.vehicles, 50);
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(
        s.goal_error_max_m <= 1.0,
        "goal error {}",
        s.goal_error_max_m
    );
    assert!(
        s.min_vehicle_distance_m.unwrap() < 2.5,
        "the formations really met: {:?}",
        s.min_vehicle_distance_m
    );
}

#[test]
fn the_1000_vehicle_file_is_the_benchmark_generator_output() {
    let file = std::fs::read_to_string(format!(
        "{}/scenarios/swarm1000.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    assert_eq!(file, quadswarm::bench::swarm_scenario_toml(1000, 60.0));
}

#[test]
fn a_thousand_vehicles_give_identical_summaries_on_one_and_two_threads() {
    let (a, b) = (
        common::summary_without_timing("swarm1000.toml", 1, 4.0),
        common::summary_without_timing("swarm1000.toml", 2, 4.0),
    );
    assert_eq!(a["vehicles"], 1000);
    assert_eq!(a, b);
}
