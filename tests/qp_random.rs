//! The active-set QP path against clarabel on random and degenerate problems: the same
//! minimiser within 1e-6, or both infeasible.

mod common;

use common::Rng;
use quadswarm::mpc::active_set::ActiveSetFailure;
use quadswarm::mpc::dense::Mat;
use quadswarm::mpc::qp_capture::{QpOrigin, QpSnapshot, reference_settings};

/// Uniform in [−1, 1).
fn signed(rng: &mut Rng) -> f64 {
    rng.range(-1.0, 1.0)
}

fn random_qp(rng: &mut Rng, n: usize, hard: usize, soft: usize, degenerate: bool) -> QpSnapshot {
    let mut m = Mat::zeros(n, n);
    for v in &mut m.data {
        *v = signed(rng);
    }
    let mut h = m.t().mul(&m);
    for i in 0..n {
        h[(i, i)] += 0.1 + signed(rng).abs();
    }
    let linear: Vec<f64> = (0..n).map(|_| 5.0 * signed(rng)).collect();
    let row = |rng: &mut Rng| -> (Vec<f64>, f64) {
        let c: Vec<f64> = (0..n).map(|_| signed(rng)).collect();
        (c, 0.5 * signed(rng))
    };
    let mut hard_rows: Vec<(Vec<f64>, f64)> = (0..hard).map(|_| row(rng)).collect();
    let mut soft_rows: Vec<(Vec<f64>, f64, f64)> = (0..soft)
        .map(|_| {
            let (c, d) = row(rng);
            (c, d, 1.0 + 10.0 * signed(rng).abs())
        })
        .collect();
    if degenerate && hard > 2 {
        // Repeated, scaled and zero rows; a row through the unconstrained optimum.
        hard_rows[1] = hard_rows[0].clone();
        hard_rows[2] = (
            hard_rows[0].0.iter().map(|v| 3.0 * v).collect(),
            3.0 * hard_rows[0].1,
        );
        hard_rows.push((vec![0.0; n], 1.0));
        if let Some(s) = soft_rows.first_mut() {
            s.0 = hard_rows[0].0.clone();
            s.1 = hard_rows[0].1;
        }
    }
    QpSnapshot {
        origin: QpOrigin::Planner,
        hessian: h,
        linear,
        hard: hard_rows,
        soft: soft_rows,
        warm: Vec::new(),
        warm_free: Vec::new(),
        along: None,
    }
}

/// The largest difference, `None` when both report infeasibility.
fn compare(qp: &QpSnapshot, warm: &[usize], free: &[usize]) -> Result<Option<f64>, String> {
    let reference = qp.solve_clarabel(reference_settings());
    let ours = qp.solve_active_set_from(warm, free);
    match (ours, reference) {
        (Ok(x), Ok(r)) => {
            let scale = r.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            let err = x
                .iter()
                .zip(&r)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / scale;
            if err <= 1e-6 {
                Ok(Some(err))
            } else {
                Err(format!("differ by {err:e}: ours {x:?}, clarabel {r:?}"))
            }
        }
        (Err(ActiveSetFailure::Infeasible), Err(_)) => Ok(None),
        (a, b) => Err(format!("ours {a:?}, clarabel {b:?}")),
    }
}

#[test]
fn random_problems_match_clarabel() {
    let mut rng = Rng(7);
    let mut worst = 0.0f64;
    let mut cases = 0;
    let mut infeasible = 0;
    for case in 0..3000 {
        let n = 2 + case % 14;
        let hard = case % 23;
        let soft = (case / 3) % 11;
        let qp = random_qp(&mut rng, n, hard, soft, case % 5 == 0);
        // Cold, warm from a random guess (which may be nonsense), and that guess with some
        // soft rows' slacks starting free (also nonsense at times: rows not in the guess).
        let guess: Vec<usize> = (0..hard + 2 * soft)
            .filter(|i| (i + case) % 3 == 0)
            .collect();
        let free: Vec<usize> = (0..soft + 2).filter(|j| (j + case) % 2 == 0).collect();
        for (warm, free) in [
            (&[][..], &[][..]),
            (&guess[..], &[][..]),
            (&guess[..], &free[..]),
        ] {
            match compare(&qp, warm, free) {
                Ok(Some(e)) => worst = worst.max(e),
                Ok(None) => infeasible += 1,
                Err(msg) => panic!("case {case} (n {n}, hard {hard}, soft {soft}): {msg}"),
            }
            cases += 1;
        }
    }
    eprintln!("{cases} random QPs ({infeasible} infeasible for both), worst difference {worst:e}");
    // The generator makes both kinds; both must have been exercised.
    assert!(
        infeasible >= 75 && cases - infeasible >= 4500,
        "{infeasible} of {cases}"
    );
}
