//! Hostile scenario files: a table of malformed files, each rejected with exit code 2 and its
//! key named, never a panic; and property tests over the parser and validator.

mod common;

use proptest::prelude::*;
use quadswarm::scenario::Scenario;

const FORMATION: &str = "[[formations]]\noffsets_m = [[0.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 2.0]\nwaypoints_m = [[20.0, 0.0, 2.0]]\n";

/// (file text, text the error must contain).
fn cases() -> Vec<(String, &'static str)> {
    let f = FORMATION;
    let with = |head: &str, key: &'static str| (format!("{head}\n{f}"), key);
    vec![
        with("[sim]\ndt_s = nan", "sim.dt_s"),
        with("[sim]\ndt_s = inf", "sim.dt_s"),
        with("[sim]\ndt_s = 0.0", "sim.dt_s"),
        with("[sim]\nduration_s = -1.0", "sim.duration_s"),
        with("[sim]\nduration_s = 1e12", "sim.duration_s"),
        with("[sim]\nseed = -4", "seed"),
        with("[sim]\ndt_s = \"fast\"", "dt_s"),
        with("[quadrotor]\nmass_kg = -0.74", "quadrotor.mass_kg"),
        with("[quadrotor]\narm_m = 0", "quadrotor.arm_m"),
        with("[quadrotor]\ninertia_kgm2 = [0.004, 0.004]", "inertia_kgm2"),
        with("[quadrotor]\nthrust_coeff = -inf", "quadrotor.thrust_coeff"),
        with("[quadrotor]\nbody_radius_m = 0.0", "quadrotor.body_radius_m"),
        with("[quadrotor]\nrotor_speed_min_radps = 400.0", "quadrotor.rotor_speed_max_radps"),
        with("[position_mpc]\nperiod_s = 0.0901", "position_mpc.period_s"),
        with("[position_mpc]\nhorizon_z = 100000", "position_mpc.horizon_z"),
        with("[position_mpc]\ntilt_max_deg = 95.0", "position_mpc.tilt_max_deg"),
        with("[position_mpc]\nz_state_weights = [1.0, -0.1, 0.1]", "position_mpc.z_state_weights[1]"),
        with("[position_mpc]\nlimits = \"maybe\"", "limits"),
        with("[attitude_mpc]\nperiod_s = 0.0", "attitude_mpc.period_s"),
        with("[attitude_mpc]\ninput_weight = 0.0", "attitude_mpc.input_weight"),
        with("[planner]\nperiod_s = 1e-9", "planner.period_s"),
        with("[planner]\nhorizon = 1", "planner.horizon"),
        with("[planner]\nmax_accel_mps2 = -2.0", "planner.max_accel_mps2"),
        with("[planner]\nsqp_iterations = 0", "planner.sqp_iterations"),
        with("[planner.vehicle]\ndanger_m = nan", "planner.vehicle.danger_m"),
        with("[planner.obstacle]\ntie_break_rad = 3.0", "planner.obstacle.tie_break_rad"),
        with("[planner.obstacle]\nshape = \"cube\"", "shape"),
        ("".to_string(), "formations"),
        ("[[formations]]\noffsets_m = []\nstart_m = [0.0, 0.0, 1.0]\n".to_string(), "formations[0].offsets_m"),
        ("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 1.0]\n".to_string(), "formations[0] vehicle 1"),
        ("[[formations]]\nshape = { kind = \"ring\", count = 1000000000, spacing_m = 1.0 }\nstart_m = [0.0, 0.0, 1.0]\n".to_string(), "formations[0].shape.count"),
        ("[[formations]]\nshape = { kind = \"blob\", count = 3, spacing_m = 1.0 }\nstart_m = [0.0, 0.0, 1.0]\n".to_string(), "kind"),
        ("[[formations]]\nshape = { kind = \"line\", count = 3, spacing_m = -1.0 }\nstart_m = [0.0, 0.0, 1.0]\n".to_string(), "formations[0].shape.spacing_m"),
        ("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, nan, 1.0]\n".to_string(), "formations[0].start_m[1]"),
        ("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 1.0]\ncruise_speed_mps = 0.0\n".to_string(), "formations[0].cruise_speed_mps"),
        ("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 1.0]\nwaypoints_m = [[1.0, inf, 1.0]]\n".to_string(), "formations[0].waypoints_m[0][1]"),
        (format!("{f}[[obstacles]]\ncenter_m = [5.0, 5.0, 5.0]\nradius_m = 0.0\n"), "obstacles[0].radius_m"),
        (format!("{f}[[obstacles]]\ncenter_m = [0.0, 0.0, 2.0]\nradius_m = 1.0\n"), "inside obstacles[0]"),
        (format!("{f}[[obstacles]]\ncenter_m = [5.0, 5.0]\nradius_m = 1.0\n"), "center_m"),
        (format!("{f}[[faults]]\nkind = \"vehicle_loss\"\ntime_s = 5.0\nvehicle = 7\n"), "faults[0].vehicle"),
        (format!("{f}[[faults]]\nkind = \"vehicle_loss\"\ntime_s = -5.0\nvehicle = 0\n"), "faults[0].time_s"),
        (format!("{f}[[faults]]\nkind = \"motor_failure\"\ntime_s = 5.0\nvehicle = 0\nrotor = 5\nfraction = 0.5\n"), "faults[0].rotor"),
        (format!("{f}[[faults]]\nkind = \"comm\"\ntime_s = 5.0\ndrop_probability = 1.5\n"), "faults[0].drop_probability"),
        (format!("{f}[[faults]]\nkind = \"wind\"\nvelocity_mps = [1e9, 0.0, 0.0]\n"), "faults[0].velocity_mps"),
        (format!("{f}[[faults]]\nkind = \"earthquake\"\ntime_s = 1.0\n"), "earthquake"),
        (format!("{f}[[faults]]\nkind = \"wind\"\nvelocity_mps = [1.0, 0.0, 0.0]\nregion = {{ min_m = [0.0, 0.0, 0.0], max_m = [0.0, 1.0, 1.0] }}\n"), "faults[0].region"),
        (format!("{f}[[planner.terms]]\nname = \"teleport\"\n"), "planner.terms[0].name"),
        (format!("x = {}{}\n{f}", "[".repeat(5000), "]".repeat(5000)), "nested deeper"),
        (format!("{f}\n[sim\nduration_s = 3\n"), "line"),
        (format!("{f}wings = 2\n"), "wings"),
        // What the model derives from the numbers (these passed validation and then panicked).
        with("[quadrotor]\nmass_kg = 1e-300", "quadrotor.mass_kg"),
        with("[quadrotor]\ninertia_kgm2 = [1e-200, 1e-200, 1e-200]", "quadrotor.inertia_kgm2[0]"),
        with("[quadrotor]\nthrust_coeff = 1.0", "quadrotor.thrust_coeff"),
        with("[quadrotor]\nrotor_speed_min_radps = 300.0", "quadrotor.rotor_speed_min_radps"),
        (format!("{f}[[faults]]\nkind = \"solver_failure\"\ntime_s = 1.0\nduration_s = 1e17\n"), "faults[0].duration_s"),
        (format!("{f}[[faults]]\nkind = \"wind\"\nvelocity_mps = [1.0, 0.0, 0.0]\ngust_period_s = 1e300\n"), "faults[0].gust_period_s"),
        // Silently dropped or contradictory values.
        (format!("{f}[[obstacles]]\ncenter_m = [5.0, 5.0, 5.0, 7.0]\nradius_m = 1.0\n"), "center_m"),
        ("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0, 1.0]]\nstart_m = [0.0, 0.0, 1.0]\n".to_string(), "offsets_m"),
        ("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 1.0, 2.0]\n".to_string(), "start_m"),
        with("[planner.obstacle]\ndanger_m = 1.0", "planner.obstacle.danger_m"),
        with("[planner.vehicle]\ndanger_m = 0.3", "planner.vehicle.danger_m"),
        // A weight that would be ignored is refused.
        (format!("[planner]\navoidance = \"constraint\"\n[[planner.terms]]\nname = \"leader_tracking\"\n[[planner.terms]]\nname = \"vehicle_avoidance\"\nweight = 50.0\n{f}"), "planner.terms[1].weight"),
        ("\u{0}\u{1}\u{2}".to_string(), "invalid scenario"),
    ]
}

#[test]
fn every_malformed_file_exits_2_and_names_its_key() {
    let dir = common::TempDir::new("hostile");
    let cases = cases();
    assert!(cases.len() >= 30, "{} cases", cases.len());
    for (i, (text, key)) in cases.iter().enumerate() {
        let path = dir.join(format!("case{i}.toml"));
        std::fs::write(&path, text).unwrap();
        for cmd in ["validate", "run"] {
            let out = common::bin()
                .arg(cmd)
                .arg(&path)
                .args(if cmd == "run" {
                    &["--quiet", "--duration-s", "0.01"][..]
                } else {
                    &[][..]
                })
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(2),
                "case {i} ({key}) via {cmd}: exit {:?}\n{err}",
                out.status.code()
            );
            assert!(
                err.contains(key),
                "case {i} via {cmd}: message does not name {key:?}: {err}"
            );
            assert!(!err.contains("panicked"), "case {i}: {err}");
        }
    }
}

#[test]
fn a_huge_file_is_refused_before_it_is_read() {
    let dir = common::TempDir::new("huge");
    let path = dir.join("huge.toml");
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(quadswarm::scenario::MAX_FILE_BYTES + 1).unwrap();
    let out = common::bin().arg("validate").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("limited to"));
}

fn parse_and_validate(text: &str) {
    // Must return, never panic; errors are fine.
    if let Ok(s) = Scenario::from_toml(text) {
        let _ = s.validate();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Arbitrary text.
    #[test]
    fn parser_and_validator_never_panic_on_any_text(text in "\\PC{0,400}") {
        parse_and_validate(&text);
    }

    /// A valid file with one value replaced by an arbitrary number (NaN, ±inf, huge, tiny,
    /// negative, zero included).
    #[test]
    fn validator_never_panics_on_any_number_anywhere(which in 0usize..14, value in prop_oneof![
        Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(0.0), Just(-0.0),
        Just(1e308), Just(-1e308), Just(1e-308), any::<f64>(), -1e6f64..1e6,
    ]) {
        let keys = ["dt_s", "duration_s", "mass_kg", "arm_m", "thrust_coeff", "body_radius_m", "period_s", "tilt_max_deg",
                    "max_accel_mps2", "max_speed_mps", "danger_m", "radius_m", "cruise_speed_mps", "ramp_s"];
        let v = if value.is_nan() { "nan".to_string() } else if value.is_infinite() { if value > 0.0 { "inf".into() } else { "-inf".into() } } else { format!("{value:e}") };
        let key = keys[which];
        let text = match key {
            "dt_s" | "duration_s" => format!("[sim]\n{key} = {v}\n{FORMATION}"),
            "mass_kg" | "arm_m" | "thrust_coeff" | "body_radius_m" => format!("[quadrotor]\n{key} = {v}\n{FORMATION}"),
            "period_s" | "tilt_max_deg" => format!("[position_mpc]\n{key} = {v}\n{FORMATION}"),
            "max_accel_mps2" | "max_speed_mps" => format!("[planner]\n{key} = {v}\n{FORMATION}"),
            "danger_m" => format!("[planner.obstacle]\n{key} = {v}\n{FORMATION}"),
            "radius_m" => format!("{FORMATION}[[obstacles]]\ncenter_m = [9.0, 9.0, 9.0]\nradius_m = {v}\n"),
            _ => format!("[[formations]]\noffsets_m = [[0.0, 0.0, 0.0]]\nstart_m = [0.0, 0.0, 2.0]\nwaypoints_m = [[5.0, 0.0, 2.0]]\n{key} = {v}\n"),
        };
        parse_and_validate(&text);
    }

    /// Valid files truncated or with a byte flipped.
    #[test]
    fn damaged_real_files_never_panic(file in 0usize..4, cut in 0usize..4000, flip in 0usize..4000, byte in any::<u8>()) {
        let name = ["paper.toml", "swarm50.toml", "leader_loss.toml", "windy.toml"][file];
        let mut bytes = std::fs::read(format!("{}/scenarios/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let n = bytes.len();
        bytes[flip % n] = byte;
        bytes.truncate(cut % (n + 1));
        parse_and_validate(&String::from_utf8_lossy(&bytes));
    }
}

#[test]
fn every_scenario_file_validates() {
    for entry in std::fs::read_dir(format!("{}/scenarios", env!("CARGO_MANIFEST_DIR"))).unwrap() {
        let path = entry.unwrap().path();
        let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        s.validate()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}
