//! Dense swarms on the field's standard benchmarks (`quadswarm::generate`): the constraint
//! formulation stays collision-free and live (every vehicle at its goal within 1.6× the
//! straight-line time), a boxed-in vehicle keeps its distance, slack is reported; the paper's
//! penalty formulation collides on the swap, as measured and documented.

mod common;

use quadswarm::dense_bench::dense_case;
use quadswarm::generate::{self, BenchCommon};
use quadswarm::mpc::planner::Avoidance;
use quadswarm::prelude::*;

fn assert_safe_and_live(case: &str, g: &generate::Generated) -> Summary {
    let (row, s) = dense_case(case, g, None).unwrap();
    println!("{}", s.table());
    println!("{row:?}");
    assert_eq!(s.collisions.vehicle_vehicle, 0, "{case}: contacts");
    assert_eq!(
        s.vehicles_at_goal, s.vehicles,
        "{case}: every vehicle at its goal"
    );
    let ratio = row.makespan_ratio.expect("all arrived");
    assert!(
        ratio <= 1.6,
        "{case}: makespan {ratio:.2}× the straight-line time"
    );
    // The planned separation is reported next to the flown one, and is itself safe.
    let planned = s
        .min_planned_separation_m
        .expect("neighbours were planned around");
    assert!(planned > 2.0 * 0.36, "{case}: planned {planned}");
    s
}

#[test]
fn circle_swap_of_16_is_collision_free_and_live() {
    let c = BenchCommon::default();
    let g = generate::circle_swap(16, generate::swap_radius(16, 3.0), 0.0, &c);
    let s = assert_safe_and_live("swap 16", &g);
    // The summary's slack section adds up: ticks per kind never exceed the total.
    let sl = &s.slack;
    assert!(sl.vehicle.ticks <= sl.ticks && sl.max_m >= sl.vehicle.max_m);
}

#[test]
fn circle_swap_of_64_is_collision_free_and_live() {
    let c = BenchCommon::default();
    let g = generate::circle_swap(64, generate::swap_radius(64, 3.0), 0.0, &c);
    assert_safe_and_live("swap 64", &g);
}

#[test]
fn random_transitions_over_several_seeds_are_collision_free_and_live() {
    for seed in 1..=3 {
        let c = BenchCommon {
            seed,
            ..BenchCommon::default()
        };
        let g =
            generate::random_transitions(30, generate::transition_box(30, 3.0), 2.5, &c).unwrap();
        assert_safe_and_live(&format!("transitions 30, seed {seed}"), &g);
    }
}

#[test]
fn a_boxed_in_vehicle_keeps_its_distance() {
    // Vehicle 0 must cross a ring of eight hovering neighbours 1.6 m around it (just above
    // the 1.5 m its separation rows ask for): its QP cannot both track and keep every row.
    // Safety wins: nobody touches, and nobody is pushed below 2 d_M.
    let mut text = String::from(
        "[sim]\nduration_s = 40.0\n[planner]\navoidance = \"constraint\"\n\
         [[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 3.0]\nwaypoints_m = [[12.0, 0.0, 3.0]]\ncruise_speed_mps = 1.0\nramp_s = 1.0\n",
    );
    for k in 0..8 {
        let a = std::f64::consts::TAU * k as f64 / 8.0;
        let (x, y) = (1.6 * a.cos(), 1.6 * a.sin());
        text += &format!(
            "[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [{x:.3}, {y:.3}, 3.0]\nwaypoints_m = [[{x:.3}, {y:.3}, 3.0]]\n"
        );
    }
    let s = common::run(&common::scenario(&text));
    println!("{}", s.table());
    assert_eq!(s.collisions.vehicle_vehicle, 0);
    let flown = s.min_vehicle_distance_m.unwrap();
    assert!(flown >= 1.0, "kept 2 d_M: {flown}");
    // The crossing vehicle got out (the ring made room) rather than freezing.
    assert!(s.vehicles_at_goal >= 1, "{}", s.vehicles_at_goal);
}

#[test]
fn the_penalty_formulation_collides_on_the_swap_as_documented() {
    // docs/results.md: the paper's penalties (no hard separation) collide on the 16-vehicle
    // swap (measured: 18 contacts, 0.008 m); the constraint formulation has none.
    let c = BenchCommon {
        avoidance: Avoidance::Penalty,
        ..BenchCommon::default()
    };
    let g = generate::circle_swap(16, generate::swap_radius(16, 3.0), 0.0, &c);
    let (_, s) = dense_case("penalty swap 16", &g, None).unwrap();
    println!("{}", s.table());
    assert!(
        s.collisions.vehicle_vehicle >= 10,
        "{}",
        s.collisions.vehicle_vehicle
    );
    assert!(s.min_vehicle_distance_m.unwrap() < 0.72);
}

#[test]
fn generate_writes_valid_files_and_refuses_bad_values() {
    let dir = common::TempDir::new("generate");
    for (args, file) in [
        (
            vec!["swap", "--vehicles", "12", "--jitter-deg", "2"],
            "s.toml",
        ),
        (
            vec!["transitions", "--vehicles", "20", "--seed", "4"],
            "t.toml",
        ),
        (
            vec!["crossing", "--per-formation", "9", "--angle-deg", "60"],
            "x.toml",
        ),
    ] {
        let path = dir.join(file);
        let out = common::bin()
            .arg("generate")
            .args(&args)
            .arg("--out")
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v = Scenario::load(&path).unwrap().validate().unwrap();
        assert!(!v.formations.is_empty());
        let again = common::bin().arg("generate").args(&args).output().unwrap();
        assert_eq!(again.stdout, std::fs::read(&path).unwrap(), "reproducible");
    }
    for (args, key) in [
        (vec!["swap", "--vehicles", "1"], "--vehicles"),
        (
            vec!["swap", "--vehicles", "8", "--speed-mps", "-1"],
            "--speed-mps",
        ),
        (
            vec!["swap", "--vehicles", "8", "--avoidance", "magic"],
            "--avoidance",
        ),
        (
            vec!["swap", "--vehicles", "8", "--jitter-deg", "90"],
            "--jitter-deg",
        ),
        (
            vec![
                "transitions",
                "--vehicles",
                "50",
                "--min-separation-m",
                "40",
            ],
            "--min-separation-m",
        ),
        (vec!["crossing", "--angle-deg", "nan"], "--angle-deg"),
    ] {
        let out = common::bin().arg("generate").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(key) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    let out = common::bin()
        .args(["bench", "--dense", "--speeds", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--speeds"));
}
