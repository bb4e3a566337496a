//! The lower layer alone (no planner): step responses and tracking of a ramped reference on
//! the nonlinear plant.

mod common;

use glam::DVec3;
use quadswarm::prelude::*;

/// One vehicle hovering at (0, 0, 2); its state is displaced by −1 m along `axis`, which is
/// a +1 m step of the reference. Returns the position along `axis` every 10 ms for 10 s.
fn step_response(axis: usize) -> Vec<f64> {
    let v = common::scenario(
        r#"
        [sim]
        duration_s = 10.0
        [planner]
        enabled = false
        [[formations]]
        offsets_m = [[0.0, 0.0, 0.0]]
        start_m = [0.0, 0.0, 2.0]
        "#,
    );
    let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
    let world = sim.app_mut().world_mut();
    let mut q = world.query::<&mut RigidBody>();
    for mut body in q.iter_mut(world) {
        body.0.position[axis] -= 1.0;
    }
    let mut out = Vec::new();
    while sim.tick() < sim.total_ticks() {
        sim.step_n(5);
        let world = sim.app_mut().world_mut();
        let p = world
            .query::<&RigidBody>()
            .single(world)
            .expect("one vehicle")
            .0
            .position;
        out.push(p[axis] - [0.0, 0.0, 2.0][axis]);
    }
    out
}

#[test]
fn one_metre_steps_settle_within_2_cm_with_under_10_percent_overshoot() {
    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
        let r = step_response(axis);
        // r goes from −1 to 0: overshoot is how far it passes 0.
        let overshoot = r.iter().copied().fold(f64::MIN, f64::max).max(0.0);
        let settle = r
            .iter()
            .rposition(|e| e.abs() > 0.02)
            .map_or(0.0, |k| (k + 1) as f64 * 0.01);
        println!(
            "{name}: overshoot {:.1} %, settles (2 cm) at {settle:.2} s, final {:.4} m",
            overshoot * 100.0,
            r.last().unwrap()
        );
        assert!(overshoot < 0.10, "{name} overshoot {overshoot}");
        assert!(
            r.last().unwrap().abs() < 0.02,
            "{name} not settled: {}",
            r.last().unwrap()
        );
        assert!(settle < 9.0, "{name} settles only at {settle} s");
    }
}

#[test]
fn three_vehicles_follow_a_ramped_straight_reference_within_10_cm() {
    let v = common::scenario(
        r#"
        [sim]
        duration_s = 30.0
        [planner]
        enabled = false
        [[formations]]
        shape = { kind = "triangle", count = 3, spacing_m = 3.0 }
        start_m = [0.0, 0.0, 1.5]
        waypoints_m = [[60.0, 20.0, 4.0]]
        cruise_speed_mps = 1.5
        ramp_s = 3.0
        "#,
    );
    let mut sim = Simulation::new(&v, &SimOptions::default()).expect("simulation builds");
    let mut worst: f64 = 0.0;
    let dt = v.dt_s;
    while sim.tick() < sim.total_ticks() {
        sim.step_n(45);
        let t = sim.tick() as f64 * dt;
        let world = sim.app_mut().world_mut();
        let rows: Vec<(DVec3, Slot)> = world
            .query::<(&RigidBody, &Slot)>()
            .iter(world)
            .map(|(b, s)| (b.0.position, *s))
            .collect();
        let f = world
            .query::<&Formation>()
            .single(world)
            .expect("one formation")
            .clone();
        if t > 10.0 {
            for (p, slot) in rows {
                let target = f.path.sample(t).position + f.offsets[slot.0];
                worst = worst.max((p - target).length());
            }
        }
    }
    let s = sim.summary();
    println!("worst steady-state error {worst:.3e} m; {}", s.table());
    assert!(worst <= 0.1, "steady-state position error {worst} m");
    assert_eq!(s.nonfinite_states, 0);
}
