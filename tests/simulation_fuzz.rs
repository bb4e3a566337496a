//! Fuzzing that reaches the simulation: a small scenario that uses every section (faults and
//! `[[planner.terms]]` included) gets one or two of its numbers replaced by arbitrary values;
//! then it is parsed, validated, built into a `Simulation` and stepped (bounded). Either the
//! file is refused with an error that names the section of the value, or the run never
//! panics, never holds a NaN in any state, and gives a finite summary.

use proptest::prelude::*;
use quadswarm::prelude::*;

/// Key paths an error may start from.
const SECTIONS: [&str; 9] = [
    "sim.",
    "quadrotor.",
    "position_mpc.",
    "attitude_mpc.",
    "planner.",
    "formations[",
    "obstacles[",
    "faults[",
    "planner.terms[",
];

/// Most ticks one case steps (a tiny `dt_s` would otherwise make a short run long).
const MAX_TICKS: u64 = 300;

/// The scenario as (table header, [(key, value literal)]), every numeric key present.
fn base() -> Vec<(&'static str, Vec<(&'static str, String)>)> {
    let s = |v: &str| v.to_string();
    vec![
        (
            "[sim]",
            vec![
                ("dt_s", s("0.002")),
                ("duration_s", s("0.6")),
                ("seed", s("3")),
                ("perturbation_m", s("0.1")),
            ],
        ),
        (
            "[quadrotor]",
            vec![
                ("mass_kg", s("0.74")),
                ("arm_m", s("0.21")),
                ("inertia_kgm2", s("[0.004, 0.004, 0.0084]")),
                ("thrust_coeff", s("2.9842e-5")),
                ("drag_coeff", s("3.2320e-7")),
                ("rotor_inertia_kgm2", s("2.8385e-5")),
                ("rotor_speed_min_radps", s("0.0")),
                ("rotor_speed_max_radps", s("340.0")),
                ("body_radius_m", s("0.2")),
            ],
        ),
        (
            "[position_mpc]",
            vec![
                ("period_s", s("0.09")),
                ("horizon_z", s("3")),
                ("horizon_xy", s("10")),
                ("z_input_weight", s("10.0")),
                ("z_tracking_weight", s("10000.0")),
                ("z_state_weights", s("[1.0, 0.1, 0.1]")),
                ("xy_input_weight", s("10.0")),
                ("xy_tracking_weight", s("10000.0")),
                ("xy_state_weights", s("[1.0, 0.1, 0.1]")),
                ("tilt_max_deg", s("30.0")),
            ],
        ),
        (
            "[attitude_mpc]",
            vec![
                ("period_s", s("0.01")),
                ("horizon", s("10")),
                ("input_weight", s("1.0")),
                ("tracking_weight", s("10000.0")),
                ("state_weights", s("[1.0, 0.0, 1.0]")),
            ],
        ),
        (
            "[planner]",
            vec![
                ("period_s", s("0.35")),
                ("horizon", s("5")),
                ("tracking_weight", s("10.0")),
                ("accel_weight", s("1.0")),
                ("max_accel_mps2", s("2.0")),
                ("max_speed_mps", s("2.0")),
                ("ground_min_m", s("0.5")),
                ("slack_weight", s("10000.0")),
                ("sqp_iterations", s("2")),
                ("avoidance", s("\"constraint\"")),
            ],
        ),
        (
            "[planner.obstacle]",
            vec![
                ("weight", s("1000.0")),
                ("danger_m", s("4.0")),
                ("margin_m", s("2.0")),
                ("buffer_m", s("0.25")),
                ("tie_break_rad", s("0.2")),
            ],
        ),
        (
            "[planner.vehicle]",
            vec![
                ("weight", s("500.0")),
                ("danger_m", s("1.25")),
                ("margin_m", s("0.5")),
                ("buffer_m", s("0.5")),
                ("tie_break_rad", s("0.2")),
            ],
        ),
        (
            "[[planner.terms]]",
            vec![("name", s("\"leader_tracking\"")), ("weight", s("10.0"))],
        ),
        (
            "[[planner.terms]]",
            vec![("name", s("\"slot_tracking\"")), ("weight", s("10.0"))],
        ),
        (
            "[[planner.terms]]",
            vec![("name", s("\"acceleration_effort\"")), ("weight", s("1.0"))],
        ),
        // (Their penalty weights act only in the penalty formulation; refused here.)
        (
            "[[planner.terms]]",
            vec![("name", s("\"obstacle_avoidance\""))],
        ),
        (
            "[[planner.terms]]",
            vec![("name", s("\"vehicle_avoidance\""))],
        ),
        (
            "[[planner.terms]]",
            vec![
                ("name", s("\"altitude_band\"")),
                ("min_m", s("0.5")),
                ("max_m", s("8.0")),
                ("weight", s("50.0")),
            ],
        ),
        (
            "[[formations]]",
            vec![
                (
                    "offsets_m",
                    s("[[0.0, 0.0, 0.0], [-2.0, 1.5, 0.0], [-2.0, -1.5, 0.0]]"),
                ),
                ("start_m", s("[0.0, 0.0, 2.0]")),
                ("waypoints_m", s("[[6.0, 0.0, 2.0]]")),
                ("cruise_speed_mps", s("1.0")),
                ("ramp_s", s("3.0")),
            ],
        ),
        (
            "[[obstacles]]",
            vec![("center_m", s("[4.0, 3.0, 2.0]")), ("radius_m", s("1.0"))],
        ),
        (
            "[[faults]]",
            vec![
                ("kind", s("\"vehicle_loss\"")),
                ("time_s", s("0.4")),
                ("vehicle", s("2")),
            ],
        ),
        (
            "[[faults]]",
            vec![
                ("kind", s("\"motor_failure\"")),
                ("time_s", s("0.1")),
                ("vehicle", s("1")),
                ("rotor", s("2")),
                ("fraction", s("0.8")),
            ],
        ),
        (
            "[[faults]]",
            vec![
                ("kind", s("\"comm\"")),
                ("time_s", s("0.0")),
                ("delay_ticks", s("1")),
                ("drop_probability", s("0.3")),
                ("range_m", s("30.0")),
            ],
        ),
        (
            "[[faults]]",
            vec![
                ("kind", s("\"wind\"")),
                ("time_s", s("0.05")),
                ("velocity_mps", s("[2.0, 0.0, 0.0]")),
                ("gust_mps", s("1.0")),
                ("gust_period_s", s("2.0")),
                ("turbulence_mps", s("0.5")),
                ("turbulence_time_s", s("1.0")),
            ],
        ),
        (
            "[[faults]]",
            vec![
                ("kind", s("\"solver_failure\"")),
                ("time_s", s("0.3")),
                ("duration_s", s("0.2")),
                ("vehicle", s("0")),
            ],
        ),
    ]
}

/// The (section, key) of every number in [`base`], with how to print a value for it.
fn slots() -> Vec<(usize, usize)> {
    base()
        .iter()
        .enumerate()
        .flat_map(|(i, (_, kv))| {
            kv.iter()
                .enumerate()
                .filter(|(_, (k, v))| *k != "name" && *k != "kind" && !v.starts_with('"'))
                .map(move |(j, _)| (i, j))
        })
        .collect()
}

/// A number as TOML: integers where the key is a count, arrays keep their shape with the
/// value at one position.
fn literal(default: &str, value: f64, position: usize) -> String {
    let num = |v: f64| {
        if v.is_nan() {
            "nan".to_string()
        } else if v.is_infinite() {
            if v > 0.0 { "inf".into() } else { "-inf".into() }
        } else {
            format!("{v:e}")
        }
    };
    if default.starts_with("[[") {
        // One coordinate of the first point.
        let end = default.find(']').unwrap_or(default.len());
        let mut parts: Vec<String> = default[2..end]
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        parts[position % 3] = num(value);
        return format!("[[{}{}", parts.join(", "), &default[end..]);
    }
    if default.starts_with('[') {
        let mut parts: Vec<String> = default
            .trim_matches(|c| c == '[' || c == ']')
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        parts[position % 3] = num(value);
        return format!("[{}]", parts.join(", "));
    }
    if !default.contains('.') && !default.contains('e') {
        // An integer key: integral values as integers, others as they are (a type error).
        if value.is_finite() && value.fract() == 0.0 && value.abs() < 9e15 {
            return format!("{}", value as i64);
        }
    }
    num(value)
}

fn text(changes: &[(usize, usize, String)]) -> String {
    let mut out = String::new();
    for (i, (header, kv)) in base().into_iter().enumerate() {
        out += header;
        out.push('\n');
        for (j, (k, v)) in kv.into_iter().enumerate() {
            let v = changes
                .iter()
                .find(|c| c.0 == i && c.1 == j)
                .map_or(v, |c| c.2.clone());
            out += &format!("{k} = {v}\n");
        }
    }
    out
}

/// The names an error about (section, key) may carry: the key, its section's key path.
fn names(i: usize, j: usize) -> Vec<String> {
    let b = base();
    let (header, kv) = &b[i];
    let section = header.trim_matches(|c| c == '[' || c == ']');
    let index = b[..i].iter().filter(|(h, _)| h == header).count();
    vec![
        kv[j].0.to_string(),
        if header.starts_with("[[") {
            format!("{section}[{index}]")
        } else {
            section.to_string()
        },
    ]
}

fn check(changes: &[(usize, usize, String)]) -> Result<(), TestCaseError> {
    let text = text(changes);
    let valid = Scenario::from_toml(&text).and_then(|s| s.validate());
    let v = match valid {
        Err(e) => {
            let msg = e.to_string();
            // The changed key or its section; a cross-field rule may name the other side
            // (a larger body radius makes two starts overlap: `formations[0] vehicle 2`).
            let named = changes
                .iter()
                .flat_map(|(i, j, _)| names(*i, *j))
                .chain(SECTIONS.iter().map(|s| s.to_string()))
                .any(|n| msg.contains(&n));
            prop_assert!(named, "error names no key {changes:?}: {msg}");
            return Ok(());
        }
        Ok(v) => v,
    };
    let mut sim = match Simulation::new(
        &v,
        &SimOptions {
            duration_s: None,
            threads: Some(1),
            ..Default::default()
        },
    ) {
        Ok(sim) => sim,
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(
                msg.contains('.') || msg.contains('['),
                "unnamed error: {msg}"
            );
            return Ok(());
        }
    };
    let ticks = sim.total_ticks().min(MAX_TICKS);
    for _ in 0..ticks {
        sim.step();
    }
    let world = sim.app_mut().world_mut();
    let mut bodies = world.query::<&RigidBody>();
    for b in bodies.iter(world) {
        prop_assert!(
            b.0.is_finite(),
            "non-finite state {:?} for {changes:?}",
            b.0
        );
    }
    let s = sim.summary();
    prop_assert_eq!(s.nonfinite_states, 0);
    prop_assert!(
        s.nonfinite_fields().is_empty(),
        "{:?}",
        s.nonfinite_fields()
    );
    prop_assert!(serde_json::to_string(&s).is_ok());
    Ok(())
}

fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(1e308),
        Just(-1e308),
        Just(1e-308),
        Just(1e-300),
        Just(1e17),
        Just(1e6),
        Just(2.0),
        any::<f64>(),
        -1e6f64..1e6,
        -10.0f64..10.0,
        0.0f64..1.0,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// One number anywhere.
    #[test]
    fn one_value_anywhere_is_refused_by_name_or_flies_finite(slot in any::<prop::sample::Index>(), value in number(), pos in 0usize..3) {
        let slots = slots();
        let (i, j) = slots[slot.index(slots.len())];
        let default = base()[i].1[j].1.clone();
        check(&[(i, j, literal(&default, value, pos))])?;
    }

    /// Two at once (cross-field rules).
    #[test]
    fn two_values_anywhere(a in any::<prop::sample::Index>(), b in any::<prop::sample::Index>(), va in -1e3f64..1e3, vb in number(), pos in 0usize..3) {
        let slots = slots();
        let (i, j) = slots[a.index(slots.len())];
        let (k, l) = slots[b.index(slots.len())];
        let (da, db) = (base()[i].1[j].1.clone(), base()[k].1[l].1.clone());
        let mut changes = vec![(i, j, literal(&da, va, pos))];
        if (k, l) != (i, j) {
            changes.push((k, l, literal(&db, vb, pos)));
        }
        check(&changes)?;
    }
}

#[test]
fn the_unchanged_base_flies_every_section() {
    let v = Scenario::from_toml(&text(&[])).unwrap().validate().unwrap();
    assert_eq!(v.faults.len(), 5);
    let mut sim = Simulation::new(&v, &SimOptions::default()).unwrap();
    sim.run(None, |_, _| {});
    let s = sim.summary();
    assert_eq!(s.nonfinite_states, 0);
    assert_eq!(s.vehicles_lost, 1);
    assert_eq!(s.planner_terms.len(), 6);
}
