//! Beyond the paper's geometry: seeded random formations (3 to 16 vehicles) crossing sparse
//! random obstacle fields with the constraint formulation.

mod common;

use glam::DVec3;

use common::Rng;

const KINDS: [&str; 5] = ["triangle", "line", "v", "grid", "ring"];

/// A random scenario: formation, straight path and a field of spheres placed on or beside it.
fn random_scenario(seed: u64) -> String {
    let mut rng = Rng(seed);
    let count = 3 + (rng.next() * 14.0) as usize;
    let kind = KINDS[(rng.next() * 5.0) as usize % 5];
    let start = DVec3::new(0.0, 0.0, rng.range(1.5, 4.0));
    let heading = rng.range(0.0, std::f64::consts::TAU);
    let dist = rng.range(40.0, 60.0);
    let goal = DVec3::new(
        heading.cos() * dist,
        heading.sin() * dist,
        rng.range(1.5, 5.0),
    );
    let spacing = 3.0;
    let offsets = quadswarm::scenario::shapes::shape_offsets(
        serde_plain_kind(kind),
        count,
        spacing,
        DVec3::new(heading.cos(), heading.sin(), 0.0),
    );
    let lateral = DVec3::Z.cross(DVec3::new(heading.cos(), heading.sin(), 0.0));
    let mut obstacles: Vec<(DVec3, f64)> = Vec::new();
    let n_obs = 2 + (rng.next() * 5.0) as usize;
    let mut tries = 0;
    while obstacles.len() < n_obs && tries < 500 {
        tries += 1;
        let r = rng.range(1.0, 3.0);
        let along = start.lerp(goal, rng.range(0.15, 0.85));
        let c = DVec3::new(0.0, 0.0, 0.0) + along + lateral * rng.range(-6.0, 6.0);
        let c = DVec3::new(c.x, c.y, rng.range(0.0, 6.0));
        let apart = obstacles
            .iter()
            .all(|(o, ro)| (c - *o).length() - r - ro >= 5.0);
        let clear_of = |p: DVec3| (p - c).length() - r > 4.0 + 0.5;
        let ends_clear = offsets
            .iter()
            .all(|o| clear_of(start + *o) && clear_of(goal + *o));
        if apart && ends_clear {
            obstacles.push((c, r));
        }
    }
    let duration = dist + 30.0;
    let mut s = format!(
        "name = \"random-{seed}\"\n[sim]\nduration_s = {duration:.1}\n[planner]\navoidance = \"constraint\"\n\
         [[formations]]\nshape = {{ kind = \"{kind}\", count = {count}, spacing_m = {spacing} }}\n\
         start_m = [{}, {}, {}]\nwaypoints_m = [[{}, {}, {}]]\ncruise_speed_mps = 1.0\nramp_s = 3.0\n",
        start.x, start.y, start.z, goal.x, goal.y, goal.z
    );
    for (c, r) in obstacles {
        s += &format!(
            "[[obstacles]]\ncenter_m = [{}, {}, {}]\nradius_m = {r}\n",
            c.x, c.y, c.z
        );
    }
    s
}

fn serde_plain_kind(kind: &str) -> quadswarm::scenario::ShapeKind {
    use quadswarm::scenario::ShapeKind::*;
    match kind {
        "triangle" => Triangle,
        "line" => Line,
        "v" => V,
        "grid" => Grid,
        _ => Ring,
    }
}

#[test]
fn random_formations_cross_random_fields_without_contact() {
    let runs = 50;
    let mut at_goal = 0;
    for seed in 0..runs {
        let text = random_scenario(1000 + seed);
        let s = common::run(&common::scenario(&text));
        println!(
            "seed {seed}: {} vehicles, contacts {}/{}, min pair {:?}, min clearance {:?}, goal error {:.3}",
            s.vehicles,
            s.collisions.vehicle_vehicle,
            s.collisions.vehicle_obstacle,
            s.min_vehicle_distance_m,
            s.min_obstacle_clearance_m,
            s.goal_error_max_m
        );
        assert_eq!(
            s.collisions.vehicle_vehicle + s.collisions.vehicle_obstacle,
            0,
            "contact in:\n{text}"
        );
        assert_eq!(s.nonfinite_states, 0);
        if s.goal_reached {
            at_goal += 1;
        }
    }
    assert!(
        at_goal as f64 >= 0.98 * runs as f64,
        "{at_goal} of {runs} runs had every vehicle at its goal"
    );
}

/// A vehicle (and a whole formation) aimed exactly at an obstacle's centre, at its height:
/// the half-space alone gives no sideways pull there; the tie-break must carry it round.
#[test]
fn dead_centre_approach_does_not_stall() {
    for shape in [
        "offsets_m = [[0.0, 0.0, 0.0]]",
        "shape = { kind = \"triangle\", count = 3, spacing_m = 3.0 }",
    ] {
        let v = common::scenario(&format!(
            "[sim]\nduration_s = 60.0\n[[formations]]\n{shape}\nstart_m = [0.0, 0.0, 3.0]\nwaypoints_m = [[30.0, 0.0, 3.0]]\n\
             [[obstacles]]\ncenter_m = [15.0, 0.0, 3.0]\nradius_m = 3.0\n"
        ));
        let s = common::run(&v);
        println!(
            "{shape}: goal error {:.3}, clearance {:?}",
            s.goal_error_max_m, s.min_obstacle_clearance_m
        );
        assert_eq!(
            s.collisions.vehicle_obstacle + s.collisions.vehicle_vehicle,
            0
        );
        assert!(
            s.goal_reached,
            "{shape}: stalled, goal error {}",
            s.goal_error_max_m
        );
    }
}
