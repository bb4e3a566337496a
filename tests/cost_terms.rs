//! Planner terms as plugins: custom terms move the solution the expected way, built-ins can be
//! removed by name, every term's gradient matches finite differences of its cost, and the
//! example runs.

mod common;

use glam::DVec3;
use quadswarm::mpc::planner::terms::{
    AccelerationEffort, AltitudeBand, LeaderTracking, ObstacleAvoidance, SlotTracking,
    VehicleAvoidance,
};
use quadswarm::mpc::planner::{Avoidance, BoardEntry, PlanBoard, Prediction, SphereObstacle};
use quadswarm::prelude::*;

#[derive(Clone)]
struct Ceiling(f64);

impl PlannerTerm for Ceiling {
    fn name(&self) -> &str {
        "ceiling"
    }
    fn add_to(&self, _: &TermContext<'_>, qp: &mut QpBuilder) {
        for s in 1..=qp.horizon() {
            qp.add_upper_bound(Quantity::Position, s, DVec3::Z, self.0, true);
        }
    }
}

#[derive(Clone)]
struct PullLeft(f64);

impl PlannerTerm for PullLeft {
    fn name(&self) -> &str {
        "pull_left"
    }
    fn add_to(&self, _: &TermContext<'_>, qp: &mut QpBuilder) {
        for s in 1..=qp.horizon() {
            qp.add_linear(Quantity::Position, s, DVec3::new(0.0, -self.0, 0.0));
        }
    }
}

/// Runs `sim` to its end and returns (max z, mean y) over all vehicle samples.
fn fly(mut sim: Simulation) -> (f64, f64, Summary) {
    let (mut top, mut y_sum, mut n) = (f64::MIN, 0.0, 0.0);
    while sim.tick() < sim.total_ticks() {
        sim.step_n(5);
        let world = sim.app_mut().world_mut();
        for b in world.query::<&RigidBody>().iter(world) {
            top = top.max(b.0.position.z);
            y_sum += b.0.position.y;
            n += 1.0;
        }
    }
    let s = sim.summary();
    (top, y_sum / n, s)
}

#[test]
fn an_altitude_ceiling_holds_within_10_cm() {
    let v = common::scenario_file("paper_constraint.toml");
    let (free_top, _, _) = fly(Simulation::new(&v, &SimOptions::default()).unwrap());
    let capped = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.add_plugins(CostTermPlugin(Ceiling(4.0)));
    })
    .unwrap();
    let (top, _, s) = fly(capped);
    println!("without: {free_top:.3} m, with a 4 m ceiling: {top:.3} m");
    assert!(
        free_top > 5.0,
        "the scenario must climb above the ceiling without the term: {free_top}"
    );
    assert!(top <= 4.1, "ceiling violated: {top}");
    assert_eq!(
        s.collisions.vehicle_obstacle + s.collisions.vehicle_vehicle,
        0
    );
    assert!(s.goal_reached);
    assert_eq!(s.planner_terms.last().unwrap().name, "ceiling");
}

#[test]
fn the_altitude_band_term_works_from_the_scenario_file() {
    let text = std::fs::read_to_string(format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let text = text.replace(
        "[[formations]]",
        "[[planner.terms]]\nname = \"leader_tracking\"\n[[planner.terms]]\nname = \"slot_tracking\"\n\
         [[planner.terms]]\nname = \"acceleration_effort\"\n[[planner.terms]]\nname = \"obstacle_avoidance\"\n\
         [[planner.terms]]\nname = \"vehicle_avoidance\"\n\
         [[planner.terms]]\nname = \"altitude_band\"\nmin_m = 1.0\nmax_m = 4.5\nweight = 1e4\n\n[[formations]]",
    );
    let v = common::scenario(&text);
    let (top, _, s) = fly(Simulation::new(&v, &SimOptions::default()).unwrap());
    assert!(top <= 4.6, "band violated: {top}");
    assert_eq!(
        s.planner_terms
            .iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>()
            .last(),
        Some(&"altitude_band")
    );
}

#[test]
fn a_lateral_attraction_shifts_the_path() {
    let v = common::scenario(
        "[sim]\nduration_s = 20.0\n[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 2.0]\nwaypoints_m = [[20.0, 0.0, 2.0]]\n",
    );
    let (_, y0, _) = fly(Simulation::new(&v, &SimOptions::default()).unwrap());
    let pulled = Simulation::with_plugins(&v, &SimOptions::default(), |app| {
        app.add_plugins(CostTermPlugin(PullLeft(20.0)));
    })
    .unwrap();
    let (_, y1, _) = fly(pulled);
    println!("mean y without {y0:.3} m, with the pull {y1:.3} m");
    assert!(y0.abs() < 0.05);
    assert!(y1 > 0.3, "the path did not move left: {y1}");
}

#[test]
fn removing_the_vehicle_term_by_name_lets_a_head_on_pair_collide() {
    let swap = |terms: &str| {
        common::scenario(&format!(
            "[sim]\nduration_s = 20.0\n[planner]\navoidance = \"constraint\"\n{terms}\n\
             [[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 2.0]\nwaypoints_m = [[12.0, 0.0, 2.0]]\nramp_s = 0.0\n\
             [[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [12.0, 0.0, 2.0]\nwaypoints_m = [[0.0, 0.0, 2.0]]\nramp_s = 0.0\n"
        ))
    };
    let all = common::run(&swap(""));
    let without = swap(
        "[[planner.terms]]\nname = \"leader_tracking\"\n[[planner.terms]]\nname = \"acceleration_effort\"\n[[planner.terms]]\nname = \"obstacle_avoidance\"\n",
    );
    let s = common::run(&without);
    println!(
        "with: {:?}, without: {:?}",
        all.min_vehicle_distance_m, s.min_vehicle_distance_m
    );
    assert!(all.min_vehicle_distance_m.unwrap() >= 1.0);
    assert!(
        s.collisions.vehicle_vehicle > 0,
        "without vehicle_avoidance they meet: {:?}",
        s.min_vehicle_distance_m
    );
}

#[test]
fn unknown_term_names_and_bad_parameters_exit_2() {
    let dir = common::TempDir::new("terms");
    let base = "[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 1.5]\n";
    for (i, (terms, key)) in [
        (
            "[[planner.terms]]\nname = \"warp_drive\"\n",
            "planner.terms[0].name",
        ),
        (
            "[[planner.terms]]\nname = \"leader_tracking\"\nweight = -1.0\n",
            "planner.terms[0].weight",
        ),
        (
            "[[planner.terms]]\nname = \"altitude_band\"\nmax_m = \"high\"\n",
            "planner.terms[0].max_m",
        ),
        (
            "[[planner.terms]]\nname = \"altitude_band\"\nceiling = 3.0\n",
            "planner.terms[0].ceiling",
        ),
        ("[[planner.terms]]\nweight = 3.0\n", "planner.terms[0].name"),
    ]
    .iter()
    .enumerate()
    {
        let path = dir.join(format!("t{i}.toml"));
        std::fs::write(&path, format!("{terms}{base}")).unwrap();
        for cmd in ["validate", "run"] {
            let out = common::bin().arg(cmd).arg(&path).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd} {key}: {err}");
            assert!(err.contains(key), "{cmd}: {err} does not name {key}");
            assert!(!err.contains("panicked"));
        }
    }
}

/// A context where every built-in term is active: a follower near an obstacle and a
/// neighbour, with a linearisation point that is not the current position.
fn busy_context<'a>(
    params: &'a PlannerParams,
    board: &'a PlanBoard,
    obstacles: &'a [SphereObstacle],
    lin: &'a [DVec3],
    reference: &'a [DVec3],
    role: PlannerRole,
) -> TermContext<'a> {
    TermContext {
        me: 0,
        role,
        position: DVec3::new(0.0, 0.0, 2.0),
        velocity: DVec3::new(0.8, 0.1, 0.0),
        reference,
        leader_plan: lin,
        linearization: lin,
        board,
        neighbours: &[1],
        neighbour_plans: &board.entries[1].plan,
        obstacles,
        params,
    }
}

#[test]
fn every_term_gradient_matches_finite_differences_of_its_cost() {
    let lin: Vec<DVec3> = (1..=5)
        .map(|s| DVec3::new(0.3 * s as f64, 0.05 * s as f64, 2.0 + 0.02 * s as f64))
        .collect();
    let reference: Vec<DVec3> = (1..=5)
        .map(|s| DVec3::new(0.4 * s as f64, 0.0, 2.5))
        .collect();
    let board = PlanBoard {
        entries: vec![
            BoardEntry {
                position: DVec3::new(0.0, 0.0, 2.0),
                plan: lin.clone(),
            },
            BoardEntry {
                position: DVec3::new(1.2, 0.4, 2.0),
                plan: (1..=5)
                    .map(|s| DVec3::new(1.2 - 0.2 * s as f64, 0.4, 2.0))
                    .collect(),
            },
        ],
    };
    let obstacles = [SphereObstacle {
        center: DVec3::new(3.0, 0.5, 1.5),
        radius: 1.0,
    }];
    let terms: Vec<Box<dyn PlannerTerm>> = vec![
        Box::new(LeaderTracking::default()),
        Box::new(SlotTracking::default()),
        Box::new(AccelerationEffort::default()),
        Box::new(ObstacleAvoidance::default()),
        Box::new(VehicleAvoidance::default()),
        Box::new(AltitudeBand {
            min_m: 2.1,
            max_m: 2.3,
            weight: 50.0,
        }),
        Box::new(PullLeft(3.0)),
    ];
    for avoidance in [Avoidance::Penalty, Avoidance::Constraint] {
        let params = PlannerParams {
            avoidance,
            ..Default::default()
        };
        for role in [
            PlannerRole::Leader,
            PlannerRole::Follower {
                offset: DVec3::new(-1.0, -2.0, 0.0),
            },
        ] {
            let ctx = busy_context(&params, &board, &obstacles, &lin, &reference, role);
            for term in &terms {
                let mut qp = QpBuilder::new(Prediction::new(params.dt_s, params.horizon));
                qp.reset(ctx.position, ctx.velocity);
                term.add_to(&ctx, &mut qp);
                let x: Vec<f64> = (0..15)
                    .map(|i| ((i * 7 % 11) as f64 - 5.0) * 0.31)
                    .collect();
                let mut grad = vec![0.0; 15];
                qp.value_gradient(&x, params.slack_weight, &mut grad);
                let h = 1e-6;
                for i in 0..15 {
                    let (mut xp, mut xm) = (x.clone(), x.clone());
                    xp[i] += h;
                    xm[i] -= h;
                    let fd = (qp.value(&xp, params.slack_weight)
                        - qp.value(&xm, params.slack_weight))
                        / (2.0 * h);
                    let tol = 1e-5 * (1.0 + fd.abs());
                    assert!(
                        (fd - grad[i]).abs() < tol,
                        "{} ({avoidance:?}, {role:?}) d/dx{i}: fd {fd} vs {}",
                        term.name(),
                        grad[i]
                    );
                }
            }
        }
    }
    // The leader-tracking value is the cost it claims to be: Σ Q_t ‖p(k+s) − r_s‖².
    let params = PlannerParams::default();
    let ctx = busy_context(
        &params,
        &board,
        &obstacles,
        &lin,
        &reference,
        PlannerRole::Leader,
    );
    let pred = Prediction::new(0.35, 5);
    let mut qp = QpBuilder::new(pred.clone());
    qp.reset(ctx.position, ctx.velocity);
    LeaderTracking::default().add_to(&ctx, &mut qp);
    let x: Vec<f64> = (0..15).map(|i| (i as f64 * 0.7).sin()).collect();
    let direct: f64 = (1..=5)
        .map(|s| {
            10.0 * (pred.position(ctx.position, ctx.velocity, &x, s) - reference[s - 1])
                .length_squared()
        })
        .sum();
    assert!((qp.value(&x, 1e4) - direct).abs() < 1e-9 * direct.max(1.0));
}

#[test]
fn the_custom_cost_term_example_runs() {
    let bin = std::path::Path::new(env!("CARGO_BIN_EXE_quadswarm"))
        .parent()
        .unwrap()
        .join("examples/custom_cost_term");
    let scenario = format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = std::process::Command::new(&bin)
        .args([scenario.as_str(), "4.0", "80"])
        .output()
        .expect("example built by cargo test");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let top: f64 = text
        .lines()
        .find(|l| l.starts_with("highest altitude with a "))
        .and_then(|l| l.split(": ").nth(1))
        .and_then(|v| v.trim_end_matches(" m").parse().ok())
        .expect("prints the capped altitude");
    assert!(top <= 4.1, "{text}");
}

/// The new user's check from the review: weights 0.5 / 0.5 / 50 on the tracking and effort
/// terms of paper_constraint.toml must change the flight the expected way (weaker tracking,
/// dearer acceleration: larger formation error, gentler tilt), not leave it identical.
#[test]
fn term_weights_in_the_scenario_file_change_the_flight() {
    let text = std::fs::read_to_string(format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let terms = "\n[[planner.terms]]\nname = \"leader_tracking\"\nweight = 0.5\n\
                 [[planner.terms]]\nname = \"slot_tracking\"\nweight = 0.5\n\
                 [[planner.terms]]\nname = \"acceleration_effort\"\nweight = 50.0\n\
                 [[planner.terms]]\nname = \"obstacle_avoidance\"\n\
                 [[planner.terms]]\nname = \"vehicle_avoidance\"\n";
    let short = |t: String| {
        let v = common::scenario(&t).with_duration_s(20.0).unwrap();
        common::run(&v)
    };
    let plain = short(text.clone());
    let weighted = short(format!("{text}{terms}"));
    println!("{}\n{}", plain.table(), weighted.table());
    assert!(
        weighted.formation_error_rms_m > plain.formation_error_rms_m,
        "{} vs {}",
        weighted.formation_error_rms_m,
        plain.formation_error_rms_m
    );
    assert!(weighted.max_tilt_deg < plain.max_tilt_deg);
}
