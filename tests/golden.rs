//! Golden summaries: every ready scenario's summary, without the measured timings, equals
//! the one committed in `tests/golden/`. A change meant to keep behaviour (a refactor, a
//! speed-up) passes unchanged; a change meant to alter it regenerates them and says why:
//!
//! ```sh
//! QUADSWARM_BLESS=1 cargo test --release --test golden   # rewrites tests/golden/*.json
//! git diff tests/golden                                  # the behaviour change, field by field
//! ```

mod common;

/// Simulated time per scenario: the whole run, except the 1000-vehicle one (its first 5 s).
fn duration(name: &str) -> Option<f64> {
    (name == "swarm1000.toml").then_some(5.0)
}

#[test]
fn every_ready_scenario_matches_its_golden_summary() {
    let root = env!("CARGO_MANIFEST_DIR");
    let names = common::ready_scenarios();
    assert!(names.len() >= 9, "{names:?}");
    let bless = std::env::var_os("QUADSWARM_BLESS").is_some();
    let mut differ = Vec::new();
    for name in &names {
        let full = common::scenario_file(name).duration_s;
        let got = common::summary_without_timing(name, 2, duration(name).unwrap_or(full));
        let path = format!("{root}/tests/golden/{}", name.replace(".toml", ".json"));
        if bless {
            std::fs::write(&path, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
            continue;
        }
        let want: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{path}: {e} (QUADSWARM_BLESS=1 writes it)")),
        )
        .unwrap();
        if got != want {
            differ.push(diff(name, &want, &got));
        }
    }
    assert!(
        differ.is_empty(),
        "summaries changed:\n{}",
        differ.join("\n")
    );
}

/// The fields that differ, as `scenario: path: golden -> now` lines.
fn diff(name: &str, want: &serde_json::Value, got: &serde_json::Value) -> String {
    let mut out = Vec::new();
    walk("", want, got, &mut out);
    out.iter()
        .take(20)
        .map(|l| format!("{name}: {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value::{Array, Object};
    match (a, b) {
        (Object(x), Object(y)) => {
            for k in x.keys().chain(y.keys().filter(|k| !x.contains_key(*k))) {
                let null = serde_json::Value::Null;
                walk(
                    &format!("{path}.{k}"),
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                    out,
                );
            }
        }
        (Array(x), Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                walk(&format!("{path}[{i}]"), p, q, out);
            }
        }
        _ if a != b => out.push(format!("{path}: {a} -> {b}")),
        _ => {}
    }
}
