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
