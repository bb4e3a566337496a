//! Faults on the full stack: leader loss and failover, lossy and delayed links, wind, motor
//! failure, and injected solver failures.

mod common;

use quadswarm::prelude::*;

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
    println!("{}\n{:?}", s.table(), s.plan_exchange);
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
    // The link acted: plans were lost (a receiver misses a neighbour only when every recent
    // plan of it was dropped, so well under the 20 % drop rate), and the ones used are at
    // least two planner ticks old (one tick of delay on top of the exchange's one).
    let x = &s.plan_exchange;
    assert!(x.missed > 0, "plans were dropped: {x:?}");
    assert!(
        (x.missed as f64) < 0.2 * (x.received + x.missed) as f64,
        "{x:?}"
    );
    let age = x.mean_age_ticks.expect("plans were used");
    assert!((2.0..3.0).contains(&age), "delayed by a tick: {x:?}");
    // The same swarm on a perfect link: nothing missed, every plan last tick's.
    let text = std::fs::read_to_string(format!(
        "{}/scenarios/lossy_comm.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let clean = &text[..text.find("[[faults]]").unwrap()];
    let v = common::scenario(clean).with_duration_s(10.0).unwrap();
    let perfect = common::run(&v);
    assert_eq!(
        perfect.plan_exchange.missed, 0,
        "{:?}",
        perfect.plan_exchange
    );
    assert_eq!(perfect.plan_exchange.mean_age_ticks, Some(1.0));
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
    use quadswarm::mpc::planner::PlanOutcome;
    // Without the fault no planner QP fails in this scenario.
    let calm = common::run(&common::scenario_file("paper_constraint.toml"));
    assert_eq!(calm.planner.failures, 0);
    let v = with_faults(
        "paper_constraint.toml",
        "[[faults]]\nkind = \"solver_failure\"\ntime_s = 12.0\nduration_s = 2.0\n",
    );
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    let dt = v.dt_s;
    let (mut fell_back_inside, mut fell_back_outside) = (0, 0);
    while sim.tick() < sim.total_ticks() {
        sim.step();
        let now = sim.tick();
        let world = sim.app_mut().world_mut();
        let mut plans = world.query::<&Plan>();
        for p in plans.iter(world) {
            let Some(tick) = p.tick else { continue };
            if tick + 1 != now {
                continue; // only plans made in this step
            }
            if matches!(
                p.outcome,
                Some(PlanOutcome::ShiftedPrevious | PlanOutcome::Brake)
            ) {
                if (12.0..14.0 + 1e-9).contains(&(tick as f64 * dt)) {
                    fell_back_inside += 1;
                } else {
                    fell_back_outside += 1;
                }
            }
        }
    }
    let s = sim.summary();
    println!("{}", s.table());
    assert_eq!(s.nonfinite_states, 0);
    // Only QPs that need clarabel can fail (closed-form ones are exact without it); those
    // inside the window fell back, none outside it, and the summary counts exactly them.
    assert!(fell_back_inside > 0, "failures were injected");
    assert_eq!(fell_back_outside, 0);
    assert_eq!(s.planner.failures, fell_back_inside);
    assert_eq!(
        s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
        0
    );
    assert!(s.goal_reached);
}

#[test]
fn a_weak_motor_is_flown_around() {
    // 75 % of 340 rad/s is 255 rad/s, 6 % above the 240.8 rad/s hover speed: rotor 2 can carry
    // its quarter of the weight but not the climbs and turns, so the limit binds in flight.
    // (At 70 %, below hover, the vehicle cannot hold attitude: see docs/faults.md.)
    let v = with_faults(
        "paper_constraint.toml",
        "[[faults]]\nkind = \"motor_failure\"\ntime_s = 15.0\nvehicle = 1\nrotor = 2\nfraction = 0.75\n",
    );
    let limit = 0.75 * v.airframe.rotor_speed_max_radps;
    assert!(limit > v.airframe.hover_rotor_speed_radps());
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    let dt = v.dt_s;
    let (mut at_limit, mut above_limit, mut before_above) = (0u64, 0u64, 0u64);
    while sim.tick() < sim.total_ticks() {
        sim.step();
        let t = sim.tick() as f64 * dt;
        let world = sim.app_mut().world_mut();
        let mut q = world.query::<(&VehicleId, &RotorSpeeds)>();
        for (id, w) in q.iter(world) {
            if id.0 != 1 {
                continue;
            }
            let w2 = w.omega_radps[1];
            if t > 15.0 + 1e-9 {
                above_limit += u64::from(w2 > limit + 1e-9);
                at_limit += u64::from((w2 - limit).abs() < 1e-9);
            } else {
                before_above += u64::from(w2 > limit + 1e-9);
            }
        }
    }
    let s = sim.summary();
    println!("{}", s.table());
    assert!(
        before_above > 0,
        "before the fault the rotor ran above the later limit"
    );
    assert_eq!(above_limit, 0, "after it, never above");
    assert!(at_limit > 0, "and the limit bound");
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

/// Marks vehicle 0 lost at t = 20 s from a user's system, the way a `vehicle_loss` fault
/// does: rotors off, `Lost`, out of its formation.
fn lose_vehicle_0_at_20_s(
    mut commands: bevy_ecs::prelude::Commands,
    clock: bevy_ecs::prelude::Res<SimClock>,
    mut vehicles: bevy_ecs::prelude::Query<(
        bevy_ecs::prelude::Entity,
        &VehicleId,
        &mut quadswarm::components::RotorLimits,
    )>,
) {
    if clock.tick != (20.0 / clock.dt_s).round() as u64 {
        return;
    }
    for (e, id, mut limits) in vehicles.iter_mut() {
        if id.0 == 0 {
            limits.0 = Some([0.0; 4]);
            commands.entity(e).insert(Lost).remove::<(MemberOf, Plan)>();
        }
    }
}

#[test]
fn a_vehicle_lost_by_a_users_system_puts_the_fault_systems_in_play() {
    use bevy_ecs::schedule::IntoScheduleConfigs;
    use quadswarm::resources::FaultsInPlay;
    let v = common::scenario_file("paper_constraint.toml");
    let mut sim = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.add_systems(SimStep, lose_vehicle_0_at_20_s.in_set(SimSystems::Record));
    })
    .unwrap();
    let in_play = |sim: &Simulation| sim.world().resource::<FaultsInPlay>().0;
    sim.step_n((20.0 / v.dt_s).round() as u64);
    assert!(!in_play(&sim), "no fault scheduled, none lost: not in play");
    sim.step_n((40.0 / v.dt_s).round() as u64);
    assert!(in_play(&sim), "a vehicle was marked Lost");
    // `ground_lost_vehicles` (in the set) holds the fallen vehicle on the ground.
    let w = sim.app_mut().world_mut();
    let body = w
        .query::<(&VehicleId, &RigidBody)>()
        .iter(w)
        .find(|(id, _)| id.0 == 0)
        .map(|(_, b)| b.0)
        .unwrap();
    assert_eq!(body.position.z, 0.0);
    assert_eq!(body.velocity, DVec3::ZERO);
    // The monitor's index dropped the lost vehicle and follows the others.
    let index = w.resource::<quadswarm::resources::SwarmIndex>().clone();
    let mut ids = index.ids.clone();
    ids.sort_unstable();
    assert_eq!(ids, [1, 2]);
    assert_eq!(index.point_of(0), None);
    for (id, b) in w.query::<(&VehicleId, &RigidBody)>().iter(w) {
        if let Some(k) = index.point_of(id.0) {
            assert_eq!(index.points[k], b.0.position, "vehicle {}", id.0);
        }
    }
    // Failover (an observer) and the watch for the shape coming back (in the set) both ran.
    let s = sim.summary();
    let what: Vec<(&str, f64)> = s
        .events
        .iter()
        .map(|e| (e.what.as_str(), e.time_s))
        .collect();
    println!("{what:?}");
    assert!(
        what.iter().any(|(w, _)| *w == "leader_failover"),
        "{what:?}"
    );
    assert!(
        what.iter().any(|(w, t)| *w == "reformed" && *t > 20.0),
        "{what:?}"
    );

    let mut sim = Simulation::new(
        &common::scenario_file("leader_loss.toml"),
        &SimOptions::default(),
    )
    .unwrap();
    sim.step();
    assert!(
        in_play(&sim),
        "a scheduled fault puts the set in play from the start"
    );
}
