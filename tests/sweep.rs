//! Sweeps: parallel runs equal the same runs made one by one, a bad value fails only its own
//! rows, and the shards of a sweep together are the whole sweep.

mod common;

use std::collections::BTreeSet;

fn scenario_file(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(format!(
        "{}/scenarios/paper_constraint.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let text = text.replace(
        "duration_s = 80.0",
        "duration_s = 12.0\nperturbation_m = 0.3",
    );
    let path = dir.join("short.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn dir(tag: &str) -> common::TempDir {
    common::TempDir::new(&format!("sweep-{tag}"))
}

fn sweep(args: &[&str]) -> String {
    let out = common::bin()
        .arg("sweep")
        .args(args)
        .args(["--out", "-", "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Rows without the wall-clock columns (wall_time_s, real_time_factor), which differ run to run.
fn comparable(csv: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let skip: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| **h == "wall_time_s" || **h == "real_time_factor")
        .map(|(i, _)| i)
        .collect();
    lines
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !skip.contains(i))
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn ten_parallel_runs_equal_the_same_runs_one_by_one() {
    let d = dir("par");
    let file = scenario_file(&d);
    let f = file.to_str().unwrap();
    let csv = sweep(&[f, "--seeds", "1..10", "--jobs", "2"]);
    let rows = comparable(&csv);
    assert_eq!(rows.len(), 10);
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let lines: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    for (k, seed) in (1..=10).enumerate() {
        let text = std::fs::read_to_string(&file)
            .unwrap()
            .replace("[sim]", &format!("[sim]\nseed = {seed}"));
        let one = d.join(format!("seed{seed}.toml"));
        std::fs::write(&one, text).unwrap();
        let out = common::bin()
            .args([
                "run",
                one.to_str().unwrap(),
                "--quiet",
                "--summary",
                "-",
                "--threads",
                "1",
            ])
            .output()
            .unwrap();
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let row = &lines[k];
        assert_eq!(row[col("seed")], seed.to_string());
        assert_eq!(row[col("status")], "ok");
        for key in [
            "min_vehicle_distance_m",
            "formation_error_rms_m",
            "goal_error_max_m",
            "max_tilt_deg",
        ] {
            let v: f64 = row[col(key)].parse().unwrap();
            assert_eq!(v, s[key].as_f64().unwrap(), "seed {seed} {key}");
        }
        assert_eq!(
            row[col("planner_solves")],
            s["planner"]["solves"].to_string()
        );
    }
    // Seeds perturb the starts: the runs are not all the same.
    let distinct: BTreeSet<&str> = lines
        .iter()
        .map(|r| r[col("min_vehicle_distance_m")])
        .collect();
    assert!(distinct.len() > 5, "{distinct:?}");
}

#[test]
fn an_invalid_value_fails_its_rows_and_the_rest_finish() {
    let d = dir("bad");
    let file = scenario_file(&d);
    let csv = sweep(&[
        file.to_str().unwrap(),
        "--seeds",
        "1..2",
        "--set",
        "planner.max_speed_mps=1.5,-1,2",
    ]);
    let lines: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(lines.len(), 6);
    let errors: Vec<&&str> = lines.iter().filter(|l| l.contains(",error,")).collect();
    assert_eq!(errors.len(), 2, "{csv}");
    assert!(
        errors
            .iter()
            .all(|l| l.contains("planner.max_speed_mps must be > 0, got -1"))
    );
    assert_eq!(lines.iter().filter(|l| l.contains(",ok,")).count(), 4);

    // The table plots: one summary figure, the failed rows counted in its title.
    let table = d.join("results.csv");
    std::fs::write(&table, &csv).unwrap();
    let figs = d.join("figs");
    let out = common::bin()
        .arg("plot")
        .arg(&table)
        .args(["--figure-size", "900x600", "--out"])
        .arg(&figs)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let png = std::fs::read(figs.join("sweep_summary.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    // IHDR: width and height, big-endian, at bytes 16..24.
    assert_eq!(&png[16..24], &[0, 0, 3, 132, 0, 0, 2, 88]);
    let svg = std::fs::read_to_string(figs.join("sweep_summary.svg")).unwrap();
    assert!(
        svg.contains("6 runs (2 failed)"),
        "title counts the failures"
    );
    assert!(svg.contains("planner.max_speed_mps"), "x axis named");

    // A table whose last row is cut (a sweep still running) plots the rows before it; a
    // short row in the middle is bad input.
    let cut = d.join("cut.csv");
    std::fs::write(&cut, &csv[..csv.len() - 40]).unwrap();
    let plot = |file: &std::path::Path| {
        common::bin()
            .arg("plot")
            .arg(file)
            .args(["--no-svg", "--out"])
            .arg(&figs)
            .output()
            .unwrap()
    };
    let out = plot(&cut);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("cut short"), "{stderr}");
    let mut rows: Vec<&str> = csv.lines().collect();
    rows[2] = "1,1,oops";
    let broken = d.join("broken.csv");
    std::fs::write(&broken, rows.join("\n")).unwrap();
    let out = plot(&broken);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("row 3: 3 fields, the header has"),
        "{stderr}"
    );
}

#[test]
fn the_shards_together_are_the_whole_sweep() {
    let d = dir("shard");
    let file = scenario_file(&d);
    let f = file.to_str().unwrap();
    let args = [f, "--seeds", "1..4", "--set", "planner.max_speed_mps=1.5,2"];
    let whole: BTreeSet<String> = comparable(&sweep(&args)).into_iter().collect();
    let mut union = BTreeSet::new();
    for k in 1..=3 {
        let shard = format!("{k}/3");
        let part = comparable(&sweep(&[&args[..], &["--shard", &shard]].concat()));
        assert!(!part.is_empty());
        for r in part {
            assert!(union.insert(r), "a row in two shards");
        }
    }
    assert_eq!(whole.len(), 8);
    assert_eq!(union, whole);
}

#[test]
fn bad_sweep_options_exit_2() {
    for args in [
        vec!["--seeds", "9..1"],
        vec!["--set", "nokey"],
        vec!["--shard", "4/3"],
        vec!["--jobs", "0"],
    ] {
        let path = format!("{}/scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
        let out = common::bin()
            .arg("sweep")
            .arg(&path)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(args[0]),
            "{args:?}"
        );
    }
}
