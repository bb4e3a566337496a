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

/// The rotor map keeps a vehicle's rotor speeds between attitude ticks only while nobody
/// writes its command or its speeds: a command set (or speeds overwritten) from outside on a
/// tick without an attitude solve is mapped on the next step.
#[test]
fn a_command_or_speeds_written_between_attitude_ticks_are_mapped_on_the_next_step() {
    use quadswarm::mpc::quadrotor::{actuation_from_rotor_speeds, rotor_speeds_from_commands};
    let v = common::scenario_file("paper.toml");
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    let every = v.rates.attitude_every;
    assert!(every > 2, "the test needs ticks between attitude ticks");
    // Run to just after an attitude tick, so the next two steps solve no attitude MPC.
    sim.step_n(10 * every + 1);
    let speeds_of = |sim: &mut Simulation| {
        let w = sim.app_mut().world_mut();
        let mut q = w.query::<(&VehicleId, &QuadParams, &RotorCommand, &RotorSpeeds)>();
        let (_, p, c, s) = q.iter(w).find(|(id, ..)| id.0 == 1).unwrap();
        let want = rotor_speeds_from_commands(&p.0, c.u1_n, c.u2_n, c.u3_n, c.u4_nm);
        (s.omega_radps, want, actuation_from_rotor_speeds(&p.0, want))
    };
    let (before, want, _) = speeds_of(&mut sim);
    assert_eq!(before, want);

    // A new command, written from outside.
    {
        let w = sim.app_mut().world_mut();
        let mut q = w.query::<(&VehicleId, &mut RotorCommand)>();
        let (_, mut c) = q.iter_mut(w).find(|(id, _)| id.0 == 1).unwrap();
        c.u1_n *= 1.1;
        c.u2_n += 0.01;
    }
    sim.step();
    let (after, want, act) = speeds_of(&mut sim);
    assert_ne!(after, before, "the new command was mapped");
    assert_eq!(after, want);
    let w = sim.app_mut().world_mut();
    let mut q = w.query::<(&VehicleId, &RotorSpeeds)>();
    assert_eq!(
        q.iter(w).find(|(id, _)| id.0 == 1).unwrap().1.actuation,
        act
    );

    // Speeds overwritten from outside are mapped again from the command.
    {
        let w = sim.app_mut().world_mut();
        let mut q = w.query::<(&VehicleId, &mut RotorSpeeds)>();
        let (_, mut s) = q.iter_mut(w).find(|(id, _)| id.0 == 1).unwrap();
        s.omega_radps = [0.0; 4];
    }
    sim.step();
    let (again, want, _) = speeds_of(&mut sim);
    assert_eq!(again, want);
}
