//! Bad scenario files and command lines: exit code 2, a message naming the key and the value,
//! and no panic.

mod common;

const BASE: &str = r#"
[[formations]]
offsets_m = [[0.0, 0.0, 0.0]]
start_m = [0.0, 0.0, 1.5]
waypoints_m = [[10.0, 0.0, 1.5]]
"#;

fn run_file(text: &str, args: &[&str]) -> (i32, String) {
    let dir = common::TempDir::new("bad");
    let path = dir.join(format!("case-{:x}.toml", fxhash(text)));
    std::fs::write(&path, text).unwrap();
    let out = common::bin()
        .arg(args[0])
        .arg(&path)
        .args(&args[1..])
        .output()
        .expect("binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "panic for:\n{text}\n{stderr}");
    (out.status.code().unwrap_or(-1), stderr)
}

fn fxhash(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

#[test]
fn a_bad_value_in_each_section_exits_2_naming_the_key() {
    let cases: &[(&str, &str)] = &[
        ("[sim]\ndt_s = -0.002\n", "sim.dt_s"),
        ("[sim]\nduration_s = nan\n", "sim.duration_s"),
        ("[sim]\nqp_solver = \"fast\"\n", "qp_solver = \"fast\""),
        ("[quadrotor]\nmass_kg = 0.0\n", "quadrotor.mass_kg"),
        (
            "[quadrotor]\ninertia_kgm2 = [0.004, -1.0, 0.0084]\n",
            "quadrotor.inertia_kgm2[1]",
        ),
        (
            "[quadrotor]\nrotor_speed_max_radps = 100.0\n",
            "quadrotor.rotor_speed_max_radps",
        ),
        (
            "[position_mpc]\nperiod_s = 0.091\n",
            "position_mpc.period_s",
        ),
        (
            "[position_mpc]\nhorizon_xy = 0\n",
            "position_mpc.horizon_xy",
        ),
        (
            "[attitude_mpc]\ntracking_weight = -5.0\n",
            "attitude_mpc.tracking_weight",
        ),
        (
            "[attitude_mpc]\nperiod_s = 0.007\n",
            "attitude_mpc.period_s",
        ),
        ("[planner]\nperiod_s = 0.3501\n", "planner.period_s"),
        ("[planner]\navoidance = \"magic\"\n", "avoidance"),
        (
            "[planner.obstacle]\ndanger_m = -4.0\n",
            "planner.obstacle.danger_m",
        ),
        (
            "[planner.vehicle]\nmargin_m = inf\n",
            "planner.vehicle.margin_m",
        ),
        ("[planner]\nmax_speed_mps = \"fast\"\n", "max_speed_mps"),
        ("[sim]\nunknown_key = 1\n", "unknown_key"),
    ];
    for (section, key) in cases {
        let text = format!("{section}{BASE}");
        for cmd in ["validate", "run"] {
            let (code, stderr) =
                run_file(&text, &[cmd, "--quiet"][..if cmd == "run" { 2 } else { 1 }]);
            assert_eq!(code, 2, "{cmd} {key}: exit {code}\n{stderr}");
            assert!(
                stderr.contains(key),
                "{cmd}: message does not name {key}: {stderr}"
            );
        }
    }
}

#[test]
fn bad_formations_and_obstacles_are_named() {
    let cases: &[(&str, &str)] = &[
        ("", "formations"),
        (
            "[[formations]]\nstart_m = [0.0, 0.0, 1.0]\n",
            "formations[0]",
        ),
        (
            "[[formations]]\noffsets_m = [[1.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 1.0]\n",
            "formations[0].offsets_m[0]",
        ),
        (
            "[[formations]]\nshape = { kind = \"line\", count = 0, spacing_m = 2.0 }\nstart_m = [0.0, 0.0, 1.0]\n",
            "formations[0].shape.count",
        ),
        (
            "[[formations]]\nshape = { kind = \"line\", count = 1000000000, spacing_m = 2.0 }\nstart_m = [0.0, 0.0, 1.0]\n",
            "formations[0].shape.count",
        ),
        (
            &format!("{BASE}[[obstacles]]\ncenter_m = [5.0, 5.0, 5.0]\nradius_m = -3.0\n"),
            "obstacles[0].radius_m must be > 0, got -3",
        ),
        (
            &format!("{BASE}[[obstacles]]\ncenter_m = [0.0, 0.0, 1.5]\nradius_m = 1.0\n"),
            "inside obstacles[0]",
        ),
    ];
    for (text, key) in cases {
        let (code, stderr) = run_file(text, &["validate"]);
        assert_eq!(code, 2, "{key}: exit {code}\n{stderr}");
        assert!(
            stderr.contains(key),
            "message does not name {key}: {stderr}"
        );
    }
}

#[test]
fn bad_command_line_values_exit_2() {
    let good = format!("{}/scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    for (args, key) in [
        (
            vec!["run", good.as_str(), "--duration-s", "-1"],
            "--duration-s",
        ),
        (vec!["run", good.as_str(), "--threads", "0"], "--threads"),
        (
            vec!["run", good.as_str(), "--duration-s", "abc"],
            "--duration-s",
        ),
        (
            vec!["run", "/nonexistent/file.toml"],
            "/nonexistent/file.toml",
        ),
        (vec!["frobnicate"], "frobnicate"),
        (
            vec![
                "run",
                good.as_str(),
                "--record-hz",
                "7",
                "--mcap",
                "/tmp/never.mcap",
            ],
            "--record-hz",
        ),
        (
            vec![
                "run",
                good.as_str(),
                "--record-hz",
                "-50",
                "--mcap",
                "/tmp/never.mcap",
            ],
            "--record-hz",
        ),
        (
            vec!["run", good.as_str(), "--connect", "garbage"],
            "--connect",
        ),
        (vec!["run", good.as_str(), "--spawn"], "--spawn"),
    ] {
        // --spawn reuses a viewer that already listens on rerun's port; only without one
        // must it fail.
        if args.contains(&"--spawn") && std::net::TcpListener::bind("127.0.0.1:9876").is_err() {
            continue;
        }
        // An empty PATH: --spawn finds no viewer, deterministically.
        let out = common::bin()
            .args(&args)
            .env("PATH", "/nonexistent")
            .output()
            .expect("binary runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(key), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
    }
}
