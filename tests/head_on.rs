//! Spec §4.4's extra scenario: two vehicles swap places head-on (constraint formulation).

mod common;

fn swap(lateral_m: f64) -> quadswarm::summary::Summary {
    let v = common::scenario(&format!(
        r#"
        [sim]
        duration_s = 20.0
        [planner]
        avoidance = "constraint"
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0]]
        start_m = [0.0, 0.0, 2.0]
        waypoints_m = [[12.0, {lateral_m}, 2.0]]
        cruise_speed_mps = 1.0
        ramp_s = 0.0
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0]]
        start_m = [12.0, {lateral_m}, 2.0]
        waypoints_m = [[0.0, 0.0, 2.0]]
        cruise_speed_mps = 1.0
        ramp_s = 0.0
        "#
    ));
    common::run(&v)
}

#[test]
fn head_on_swap_keeps_one_metre_for_every_lateral_offset() {
    for lateral in [0.0, 0.1, 0.5] {
        let s = swap(lateral);
        println!(
            "lateral {lateral}: min pair {:?}, goal error {:.3}",
            s.min_vehicle_distance_m, s.goal_error_max_m
        );
        assert_eq!(s.collisions.vehicle_vehicle, 0);
        assert!(
            s.min_vehicle_distance_m.unwrap() >= 1.0,
            "lateral {lateral}: {:?}",
            s.min_vehicle_distance_m
        );
        assert!(
            s.goal_reached,
            "lateral {lateral}: goal error {}",
            s.goal_error_max_m
        );
    }
}
