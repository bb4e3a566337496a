//! Same scenario, different thread counts: identical summaries (every field but wall time).

mod common;

#[test]
fn one_and_two_threads_give_identical_summaries() {
    // With faults on too: seeded link losses and turbulence, a lost leader.
    for scenario in [
        "paper_constraint.toml",
        "paper.toml",
        "windy.toml",
        "lossy_comm.toml",
        "leader_loss.toml",
    ] {
        let a = common::summary_without_timing(scenario, 1, 30.0);
        let b = common::summary_without_timing(scenario, 2, 30.0);
        assert_eq!(a, b, "{scenario}");
        assert!(a["planner"]["solves"].as_u64().unwrap() > 0);
    }
}

/// The per-vehicle stages give the same results on one thread and spread over the pool: the
/// same flight with every threshold at 1 (everything parallel) and at the defaults (serial
/// below 2048 vehicles).
#[test]
fn parallel_and_serial_stages_give_identical_summaries() {
    use quadswarm::prelude::*;
    use quadswarm::resources::Parallelism;
    let v = common::scenario_file("swarm50.toml");
    let flown = |parallelism| {
        let options = SimOptions {
            duration_s: Some(15.0),
            parallelism,
            ..Default::default()
        };
        let mut sim = Simulation::new(&v, &options).expect("simulation builds");
        sim.run(None, |_, _| {});
        let mut j = serde_json::to_value(sim.summary()).unwrap();
        common::strip_timing(&mut j);
        j
    };
    let all_parallel = Some(Parallelism {
        cheap_min: 1,
        mpc_min: 1,
        planner_min: 1,
    });
    assert_eq!(flown(all_parallel), flown(None));
}
