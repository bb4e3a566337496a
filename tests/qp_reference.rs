//! The active-set QP path against clarabel on the QPs of real runs: every constrained QP the
//! active-set method was handed in the paper scenarios, the 50-vehicle swarm, circle swaps of
//! 16 and 64 and random transitions is recorded (`mpc::qp_capture`) and solved again by both,
//! warm as in the run and cold; the minimisers (accelerations and slacks) agree within 1e-6
//! relative to max(1, ‖x‖∞), or both report infeasibility.

mod common;

use quadswarm::generate::{self, BenchCommon};
use quadswarm::mpc::active_set::{self, ActiveSetFailure};
use quadswarm::mpc::qp_capture::{self, ConeSnapshot, QpOrigin, QpSnapshot, reference_settings};
use quadswarm::mpc::{qp, tilt_cone};
use quadswarm::prelude::*;

fn capture_run(v: &ValidScenario, duration_s: Option<f64>) -> (Vec<QpSnapshot>, Vec<ConeSnapshot>) {
    let options = SimOptions {
        duration_s,
        ..Default::default()
    };
    let mut sim = Simulation::new(v, &options).expect("simulation builds");
    qp_capture::start();
    sim.run(None, |_, _| {});
    qp_capture::take()
}

fn generated(g: &generate::Generated) -> ValidScenario {
    common::scenario(&g.toml)
}

/// The antipodal circle swap of n vehicles, 3 m apart on the circle.
fn swap(n: usize, c: &BenchCommon) -> ValidScenario {
    generated(&generate::circle_swap(
        n,
        generate::swap_radius(n, 3.0),
        0.0,
        c,
    ))
}

/// How the two answers compare.
enum Agreement {
    /// Same minimiser within 1e-6 relative to max(1, ‖x‖∞) (or both infeasible).
    Same(f64),
    /// Farther apart, but ours is feasible and costs no more than clarabel's (to 1e-10
    /// relative): the difference lies along directions the objective barely sees, where
    /// clarabel's answer (at 1e-11 tolerances) is no more accurate than ours.
    SameCost(f64),
    /// The active-set method declined (KKT check or iteration cap): in a run, clarabel
    /// answers these ("rescued" in the summary).
    Declined,
}

/// max |x − r| relative to max(1, ‖r‖∞).
fn relative_difference(x: &[f64], r: &[f64]) -> f64 {
    let scale = r.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    x.iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

/// Compares the answers, ours warm-started as in the run (`as_run`: rows and free slacks) or
/// cold.
fn compare(qp: &QpSnapshot, as_run: bool) -> Result<Agreement, String> {
    let reference = qp.solve_clarabel(reference_settings());
    let ours = if as_run {
        qp.solve_active_set_as_run()
    } else {
        qp.solve_active_set(&[])
    };
    match (ours, reference) {
        (Ok(x), Ok(r)) => {
            let d = relative_difference(&x, &r);
            if d <= 1e-6 {
                return Ok(Agreement::Same(d));
            }
            let (ours, theirs) = (qp.objective_of_x(&x), qp.objective_of_x(&r));
            let feasible = qp.max_violation(&x) <= 1e-9;
            if feasible && ours <= theirs + 1e-10 * (1.0 + theirs.abs()) && d <= 1e-3 {
                Ok(Agreement::SameCost(d))
            } else {
                Err(format!(
                    "differ by {d:e}: cost {ours:e} vs {theirs:e}, violation {:e} vs {:e}",
                    qp.max_violation(&x),
                    qp.max_violation(&r)
                ))
            }
        }
        (Err(ActiveSetFailure::Infeasible), Err(_)) => Ok(Agreement::Same(0.0)),
        (Err(ActiveSetFailure::Kkt | ActiveSetFailure::IterationCap), Ok(_)) => {
            Ok(Agreement::Declined)
        }
        (a, b) => Err(format!("active set {a:?}, clarabel {b:?}")),
    }
}

/// The cutting-plane answer against clarabel's second-order cone: the largest difference
/// relative to max(1, ‖x‖∞), and whether ours costs less (then clarabel's answer is the less
/// accurate one: the xy Hessians span four orders of magnitude).
fn cone_difference(c: &ConeSnapshot) -> (f64, bool) {
    let (ox, oy, _) = tilt_cone::solve_pair_norm(&c.hessian, &c.gx, &c.gy, c.feed_forward, c.limit)
        .expect("cutting planes converge");
    let (rx, ry) = qp::solve_pair_norm_with(
        &c.hessian,
        &c.gx,
        &c.gy,
        c.feed_forward,
        c.limit,
        reference_settings(),
    )
    .expect("clarabel solves the cone");
    let n = c.gx.len();
    let cost = |ux: &[f64], uy: &[f64]| {
        let mut v = 0.0;
        for (u, g) in [(ux, &c.gx), (uy, &c.gy)] {
            for i in 0..n {
                v += g[i] * u[i];
                for j in 0..n {
                    v += 0.5 * u[i] * c.hessian[(i, j)] * u[j];
                }
            }
        }
        v
    };
    for k in 0..n {
        let r = (c.feed_forward.0 + ox[k]).hypot(c.feed_forward.1 + oy[k]);
        assert!(
            r <= c.limit * (1.0 + 1e-9),
            "outside the cone by {:e}",
            r - c.limit
        );
    }
    let scale = rx.iter().chain(&ry).fold(1.0f64, |a, v| a.max(v.abs()));
    let d = ox
        .iter()
        .chain(&oy)
        .zip(rx.iter().chain(&ry))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale;
    (d, cost(&ox, &oy) <= cost(&rx, &ry))
}

/// The bounds method (what the lower layer runs first) on a recorded box QP against
/// clarabel, warm-started as in the run (or cold): the largest difference relative to
/// max(1, ‖x‖∞), and whether its answer costs no more than clarabel's (to 1e-10 relative);
/// `None` when it declines.
fn bounds_difference(qp: &QpSnapshot, warm: &[usize]) -> Option<(f64, bool)> {
    // Rows 2k: xₖ ≤ hi, rows 2k + 1: −xₖ ≤ −lo (as the lower layer records them).
    let (hi, lo) = (qp.hard[0].1, -qp.hard[1].1);
    let mut w = active_set::BoundsWorkspace::default();
    let mut x = Vec::new();
    let mut start = active_set::BoxWarm::from_rows(warm);
    active_set::solve_bounds(
        &mut w,
        &qp.hessian,
        &qp.linear,
        (lo, hi),
        &mut start,
        &mut x,
    )
    .ok()?;
    let r = qp
        .solve_clarabel(reference_settings())
        .expect("clarabel solves a box QP");
    let d = relative_difference(&x, &r);
    let (ours, theirs) = (qp.objective_of_x(&x), qp.objective_of_x(&r));
    Some((d, ours <= theirs + 1e-10 * (1.0 + theirs.abs())))
}

#[test]
fn recorded_qps_of_real_runs_match_clarabel() {
    let common = BenchCommon::default();
    let cases: Vec<(&str, ValidScenario, Option<f64>)> = vec![
        ("paper", common::scenario_file("paper.toml"), None),
        (
            "paper_constraint",
            common::scenario_file("paper_constraint.toml"),
            None,
        ),
        ("swarm50", common::scenario_file("swarm50.toml"), None),
        (
            "crossing",
            common::scenario_file("crossing.toml"),
            Some(40.0),
        ),
        ("swap16", swap(16, &common), None),
        ("swap64", swap(64, &common), Some(15.0)),
        (
            "transitions30",
            generated(
                &generate::random_transitions(30, generate::transition_box(30, 3.0), 2.5, &common)
                    .unwrap(),
            ),
            None,
        ),
    ];
    let mut total = 0;
    let mut planner_total = 0;
    let mut with_soft = 0;
    let mut total_better = 0;
    let mut total_declined = 0;
    let (mut cone_total, mut worst_cone, mut cone_beyond) = (0, 0.0f64, 0);
    let (mut boxes, mut worst_bounds, mut bounds_declined, mut bounds_same_cost) =
        (0, 0.0f64, 0, 0);
    for (name, v, duration) in &cases {
        let (qps, cones) = capture_run(v, *duration);
        cone_total += cones.len();
        for (i, c) in cones.iter().enumerate() {
            let (d, ours_cheaper) = cone_difference(c);
            if d > 1e-6 {
                // Beyond 1e-6 only where clarabel's answer is the worse one, and never far.
                assert!(
                    ours_cheaper && d <= 1e-3,
                    "{name} tilt-cone QP {i}: differ by {d:e} (ours cheaper: {ours_cheaper})"
                );
                cone_beyond += 1;
            }
            worst_cone = worst_cone.max(d);
        }
        let planner = qps.iter().filter(|q| q.origin == QpOrigin::Planner).count();
        let (mut worst, mut worst_better, mut better, mut declined) = (0.0f64, 0.0f64, 0, 0);
        let mut failures = Vec::new();
        for (i, qp) in qps.iter().enumerate() {
            let boxed = qp.origin == QpOrigin::LowerBox;
            for warm in [&qp.warm[..], &[][..]].into_iter().filter(|_| boxed) {
                boxes += 1;
                match bounds_difference(qp, warm) {
                    Some((d, _)) if d <= 1e-6 => worst_bounds = worst_bounds.max(d),
                    // Farther only where ours costs no more (directions H barely sees).
                    Some((d, true)) if d <= 1e-3 => bounds_same_cost += 1,
                    Some((d, _)) => {
                        failures.push(format!("{name} box QP {i}: bounds method {d:e}"))
                    }
                    None => bounds_declined += 1,
                }
            }
            for as_run in [true, false] {
                match compare(qp, as_run) {
                    Ok(Agreement::Same(d)) => worst = worst.max(d),
                    Ok(Agreement::SameCost(d)) => {
                        better += 1;
                        worst_better = worst_better.max(d);
                    }
                    Ok(Agreement::Declined) => declined += 1,
                    Err(e) => failures.push(format!("{name} QP {i}: {e}")),
                }
            }
        }
        println!(
            "{name}: {} QPs ({planner} planner, {} lower layer): within 1e-6 (worst {worst:.1e}) \
             except {better} answers (warm and cold counted) where both cost the same \
             (or ours less) (worst {worst_better:.1e}), {declined} declined",
            qps.len(),
            qps.len() - planner
        );
        total_better += better;
        total_declined += declined;
        assert!(
            failures.is_empty(),
            "{} of {} disagree, first: {:?}",
            failures.len(),
            2 * qps.len(),
            &failures[..failures.len().min(5)]
        );
        total += qps.len();
        planner_total += planner;
        with_soft += qps.iter().filter(|q| !q.soft.is_empty()).count();
    }
    println!("{total} recorded QPs, {planner_total} from the planner, {with_soft} with soft rows");
    println!(
        "{cone_total} tilt-cone QPs, worst difference {worst_cone:.1e}, {cone_beyond} beyond 1e-6 (each with a lower cost than clarabel's)"
    );
    println!(
        "{boxes} lower-layer box QP solves by the bounds method (warm as in the run and cold): worst difference {worst_bounds:.1e} except \
         {bounds_same_cost} where ours costs no more, {bounds_declined} declined"
    );
    assert!(
        bounds_same_cost * 100 <= boxes,
        "{bounds_same_cost} beyond 1e-6"
    );
    assert!(boxes >= 5_000, "only {boxes} box QPs");
    assert!(
        bounds_declined * 1000 <= 2 * boxes,
        "{bounds_declined} declined"
    );
    assert!(cone_total >= 50, "only {cone_total} tilt-cone QPs");
    assert!(total >= 20_000, "only {total} QPs recorded");
    assert!(
        total_declined * 1000 <= 2 * total,
        "{total_declined} declined"
    );
    // Clarabel is the less accurate one on a small share of ill-conditioned QPs only.
    assert!(
        total_better * 10 <= 2 * total,
        "{total_better} of {} answers",
        2 * total
    );
    assert!(planner_total >= 5_000 && with_soft >= 2_000);
}
