//! Same scenario, different thread counts: identical summaries (every field but wall time).

mod common;

fn summary_with_threads(threads: usize, scenario: &str) -> serde_json::Value {
    let path = format!("{}/scenarios/{scenario}", env!("CARGO_MANIFEST_DIR"));
    let out = common::bin()
        .args([
            "run",
            &path,
            "--quiet",
            "--summary",
            "-",
            "--threads",
            &threads.to_string(),
            "--duration-s",
            "30",
        ])
        .output()
        .expect("binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("summary is JSON");
    strip_timing(&mut v);
    v
}

/// Removes wall-clock measurements, which legitimately differ between runs.
fn strip_timing(v: &mut serde_json::Value) {
    if let Some(map) = v.as_object_mut() {
        map.retain(|k, _| {
            !(k.starts_with("wall_time")
                || k == "real_time_factor"
                || k.ends_with("time_us")
                || k == "total_time_s")
        });
        for (_, child) in map.iter_mut() {
            strip_timing(child);
        }
    }
}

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
        let a = summary_with_threads(1, scenario);
        let b = summary_with_threads(2, scenario);
        assert_eq!(a, b, "{scenario}");
        assert!(a["planner"]["solves"].as_u64().unwrap() > 0);
    }
}
