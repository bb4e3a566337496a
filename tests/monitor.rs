//! The collision monitor's candidate pairs (found at the attitude rate, checked every tick)
//! count exactly the contacts the exhaustive every-tick grid counts, in runs full of them.

mod common;

use quadswarm::prelude::*;
use quadswarm::resources::CollisionConfig;

fn run(v: &ValidScenario, exhaustive: bool) -> Summary {
    let mut sim = Simulation::new(v, &SimOptions::default()).expect("simulation builds");
    sim.app_mut()
        .world_mut()
        .resource_mut::<CollisionConfig>()
        .exhaustive_contacts = exhaustive;
    sim.run(None, |_, _| {});
    sim.summary()
}

/// Two 3x3 blocks flying through each other with no vehicle term: many contacts, entered
/// and left again; plus a lost vehicle falling through the block behind it.
fn crash_course() -> ValidScenario {
    let block = |x: f64, to: f64| {
        let offsets: Vec<String> = (0..9)
            .map(|k| {
                format!(
                    "[0.0, {:.1}, {:.1}]",
                    (k % 3) as f64 * 1.0,
                    (k / 3) as f64 * 1.0
                )
            })
            .collect();
        format!(
            "[[formations]]\noffsets_m = [{}]\nstart_m = [{x}, 0.0, 3.0]\nwaypoints_m = [[{to}, 0.0, 3.0]]\ncruise_speed_mps = 2.0\nramp_s = 0.0\n",
            offsets.join(", ")
        )
    };
    common::scenario(&format!(
        "[sim]\nduration_s = 14.0\n[planner]\navoidance = \"constraint\"\n\
         [[planner.terms]]\nname = \"leader_tracking\"\n[[planner.terms]]\nname = \"slot_tracking\"\n\
         [[planner.terms]]\nname = \"acceleration_effort\"\n\
         {}{}\
         [[faults]]\nkind = \"vehicle_loss\"\ntime_s = 4.0\nvehicle = 4\n",
        block(0.0, 16.0),
        block(16.0, 0.0)
    ))
}

#[test]
fn candidate_pairs_count_the_same_contacts_as_the_exhaustive_grid() {
    let v = crash_course();
    let fast = run(&v, false);
    let full = run(&v, true);
    println!(
        "contacts {:?}, min pair {:?}",
        fast.collisions, fast.min_vehicle_distance_m
    );
    assert!(
        fast.collisions.vehicle_vehicle >= 5,
        "the scenario must be full of contacts: {:?}",
        fast.collisions
    );
    assert_eq!(
        fast.collisions.vehicle_vehicle,
        full.collisions.vehicle_vehicle
    );
    assert_eq!(
        fast.collisions.vehicle_obstacle,
        full.collisions.vehicle_obstacle
    );
    assert_eq!(fast.min_vehicle_distance_m, full.min_vehicle_distance_m);
    assert_eq!(fast.min_obstacle_clearance_m, full.min_obstacle_clearance_m);
}

#[test]
fn the_paper_scenario_is_the_same_either_way() {
    let v = common::scenario_file("paper_constraint.toml");
    let (a, b) = (run(&v, false), run(&v, true));
    assert_eq!(a.collisions.vehicle_vehicle, b.collisions.vehicle_vehicle);
    assert_eq!(a.min_vehicle_distance_m, b.min_vehicle_distance_m);
    assert_eq!(a.formation_error_max_m, b.formation_error_max_m);
}

/// Moves the scenario's one obstacle onto the vehicle's path at tick 1000 (2 s).
fn move_obstacle(
    clock: bevy_ecs::prelude::Res<quadswarm::resources::SimClock>,
    mut obstacles: bevy_ecs::prelude::ResMut<quadswarm::resources::ObstacleList>,
) {
    if clock.tick == 1000 {
        obstacles.0[0].center = glam::DVec3::new(4.0, 0.0, 2.0);
    }
}

#[test]
fn an_obstacle_a_user_system_moves_is_seen_where_it_is_now() {
    // No planner: the vehicle flies straight through x = 4 m at about 4 s.
    let v = common::scenario(
        r#"
        [sim]
        duration_s = 6.0
        [planner]
        enabled = false
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0]]
        start_m = [0.0, 0.0, 2.0]
        waypoints_m = [[6.0, 0.0, 2.0]]
        cruise_speed_mps = 1.0
        ramp_s = 0.0
        [[obstacles]]
        center_m = [50.0, 50.0, 2.0]
        radius_m = 0.5
        "#,
    );
    let mut sim = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        use bevy_ecs::schedule::IntoScheduleConfigs;
        let last = move_obstacle.in_set(SimSystems::Last);
        app.add_systems(
            SimStep,
            last.before(quadswarm::systems::clock::advance_clock),
        );
    })
    .expect("simulation builds");
    sim.run(None, |_, _| {});
    let s = sim.summary();
    assert_eq!(s.collisions.vehicle_obstacle, 1, "{:?}", s.collisions);
    let clearance = s
        .min_obstacle_clearance_m
        .expect("an obstacle was measured");
    assert!(clearance < 0.0, "{clearance}");
}
