//! Replays the planner QPs of a circle swap through the active-set method, warm-started as in
//! the run, to time the solver alone (BENCHMARKS.md: "QP replay").
//!
//! ```sh
//! cargo run --release --example swap_qp_replay -- [VEHICLES=64] [SECONDS=110] [TABLE=0] [PERFECT=0]
//! ```
//!
//! Flies the swap once with QP capture on, then solves every captured planner QP three times
//! and keeps the fastest; prints the sum, p98 and p99 of those times and of the steps, the
//! same of the first of the three solves (closer to what the run sees: its caches have just
//! served another QP), and the time per QP of the 40 slowest solved 200 times each (the
//! tail, with less timer noise).
//! With TABLE = k > 0 it also lists the k slowest: their size, the run's warm start, what
//! the warm start kept, the final active set and the steps, the same solved cold, and how
//! many rows and freed slacks the run's guess shares with the answer.
//! With PERFECT = 1 it also times each QP warm-started from its own answer's active set and
//! free slacks, beside the run's guess: what a perfect guess would be worth.

use std::collections::BTreeSet;
use std::time::Instant;

use quadswarm::generate::{self, BenchCommon};
use quadswarm::mpc::active_set::ActiveSet;
use quadswarm::mpc::qp_capture::{self, QpOrigin, QpSnapshot};
use quadswarm::prelude::*;

fn arg(k: usize, default: f64) -> f64 {
    match std::env::args().nth(k) {
        None => default,
        Some(s) => s.parse().unwrap_or_else(|_| {
            eprintln!("argument {k} must be a number, got {s:?}");
            std::process::exit(2)
        }),
    }
}

/// The planner QPs of an `n`-vehicle swap flown for `seconds`.
fn capture(n: usize, seconds: f64) -> Vec<QpSnapshot> {
    let c = BenchCommon::default();
    let g = generate::circle_swap(n, generate::swap_radius(n, 3.0), 0.0, &c);
    let scenario = Scenario::from_toml(&g.toml).and_then(|s| s.validate());
    let valid = scenario.unwrap_or_else(|e| {
        eprintln!("swap scenario: {e}");
        std::process::exit(2)
    });
    let options = SimOptions {
        duration_s: Some(seconds),
        ..Default::default()
    };
    let mut sim = Simulation::new(&valid, &options).expect("the generated swap builds");
    qp_capture::start();
    sim.run(None, |_, _| {});
    let (qps, _) = qp_capture::take();
    qps.into_iter()
        .filter(|q| q.origin == QpOrigin::Planner)
        .collect()
}

/// One warm solve as in the run: (µs, steps; steps are 0 for a QP the method declines).
fn solve(s: &mut ActiveSet, qp: &QpSnapshot) -> (f64, u32) {
    let t = Instant::now();
    let steps = match qp.load(s) {
        Ok(()) => s
            .solve_warm(&qp.warm, &qp.warm_free)
            .map_or(0, |st| st.iterations),
        Err(_) => 0,
    };
    (t.elapsed().as_secs_f64() * 1e6, steps)
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(((v.len().max(1) - 1) as f64 * q) as usize)
        .copied()
        .unwrap_or(0.0)
}

fn main() {
    let (n, seconds) = (arg(1, 64.0) as usize, arg(2, 110.0));
    let qps = capture(n, seconds);
    let mut s = ActiveSet::default();
    let (mut times, mut firsts, mut steps) = (Vec::new(), Vec::new(), Vec::new());
    for qp in &qps {
        let runs: Vec<(f64, u32)> = (0..3).map(|_| solve(&mut s, qp)).collect();
        let best = runs
            .iter()
            .fold((f64::MAX, 0), |a, b| if b.0 < a.0 { *b } else { a });
        firsts.push(runs[0].0);
        times.push(best.0);
        steps.push(best.1 as f64);
    }
    println!(
        "{} planner QPs of the {n}-swap ({seconds} s), best of 3 warm solves: sum {:.0} us, p98 {:.0} us, p99 {:.0} us; steps sum {:.0}, p99 {:.0}",
        qps.len(),
        times.iter().sum::<f64>(),
        quantile(&times, 0.98),
        quantile(&times, 0.99),
        steps.iter().sum::<f64>(),
        quantile(&steps, 0.99)
    );
    // The run solves each QP once, after another vehicle's, with its data not yet in the
    // caches (BENCHMARKS.md: the first solve costs ~1.2x the best, ~1.4x with its load).
    println!(
        "the first of the 3 solves: sum {:.0} us, p98 {:.0} us, p99 {:.0} us",
        firsts.iter().sum::<f64>(),
        quantile(&firsts, 0.98),
        quantile(&firsts, 0.99),
    );
    let mut order: Vec<usize> = (0..qps.len()).collect();
    order.sort_by(|a, b| times[*b].total_cmp(&times[*a]));
    let tail: Vec<&QpSnapshot> = order.iter().take(40).map(|&k| &qps[k]).collect();
    let t = Instant::now();
    for _ in 0..200 {
        tail.iter().for_each(|qp| {
            std::hint::black_box(solve(&mut s, qp));
        });
    }
    let per = t.elapsed().as_secs_f64() * 1e6 / (200 * tail.len().max(1)) as f64;
    println!(
        "the {} slowest, 200 times each: {per:.1} us a QP",
        tail.len()
    );
    if arg(4, 0.0) > 0.0 {
        perfect_guess(&mut s, &qps, &order);
    }
    let table = arg(3, 0.0) as usize;
    if table > 0 {
        print_tail(&mut s, &qps, &order[..table.min(order.len())], &times);
    }
}

/// The slowest QPs (`order`, slowest first) warm as in the run and cold (no guess), and how
/// far the run's guess was from the answer: rows (and freed slacks) in both, in the guess
/// only, in the answer only.
fn print_tail(s: &mut ActiveSet, qps: &[QpSnapshot], order: &[usize], times: &[f64]) {
    println!(
        "us | n hard soft | warm rows, freed slacks | kept, active, steps | cold: active, steps | guess vs answer: rows both, guess only, answer only; freed slacks the same"
    );
    for &k in order {
        let qp = &qps[k];
        let cold = tail_stats(s, qp, &[], &[]);
        let warm = tail_stats(s, qp, &qp.warm, &qp.warm_free);
        // After a warm solve that succeeded, `s` holds its answer.
        let guess = match warm {
            Some(_) => {
                let rows = overlap(&qp.warm, s.active().iter().copied());
                let freed = overlap(&qp.warm_free, s.free_slacks());
                format!(
                    "{} {} {}; {} {} {}",
                    rows.0, rows.1, rows.2, freed.0, freed.1, freed.2
                )
            }
            None => "-".into(),
        };
        let show = |st: Option<(u32, u32, u32)>, full: bool| match st {
            Some((kept, active, steps)) if full => format!("{kept} {active} {steps}"),
            Some((_, active, steps)) => format!("{active} {steps}"),
            None => "failed".into(),
        };
        println!(
            "{:.0} | {} {} {} | {} {} | {} | {} | {guess}",
            times[k],
            qp.linear.len(),
            qp.hard.len(),
            qp.soft.len(),
            qp.warm.len(),
            qp.warm_free.len(),
            show(warm, true),
            show(cold, false),
        );
    }
}

/// One solve of `qp` from a guess: (rows kept by the warm start, final active set, steps),
/// or `None` when the method gave no answer.
fn tail_stats(
    s: &mut ActiveSet,
    qp: &QpSnapshot,
    warm: &[usize],
    free: &[usize],
) -> Option<(u32, u32, u32)> {
    qp.load(s)
        .and_then(|()| s.solve_warm(warm, free))
        .ok()
        .map(|st| (st.warm_kept, st.active, st.iterations))
}

/// (in both, in `guess` only, in `answer` only) of two sets of indices.
fn overlap(guess: &[usize], answer: impl Iterator<Item = usize>) -> (usize, usize, usize) {
    let guess: BTreeSet<usize> = guess.iter().copied().collect();
    let answer: BTreeSet<usize> = answer.collect();
    (
        guess.intersection(&answer).count(),
        guess.difference(&answer).count(),
        answer.difference(&guess).count(),
    )
}

/// Best-of-3 times and steps of every QP warm-started from the run's guess and from its own
/// answer (active rows and free slacks), over all QPs and the 1 % slowest (`order`, slowest
/// first by the run's guess).
fn perfect_guess(s: &mut ActiveSet, qps: &[QpSnapshot], order: &[usize]) {
    let tail = (qps.len() / 100).max(1);
    // [guess][all, tail]: (µs, steps)
    let mut sums = [[(0.0f64, 0u64); 2]; 2];
    for (rank, &k) in order.iter().enumerate() {
        let qp = &qps[k];
        if tail_stats(s, qp, &qp.warm, &qp.warm_free).is_none() {
            continue;
        }
        let answer: Vec<usize> = s.active().to_vec();
        let answer_free: Vec<usize> = s.free_slacks().collect();
        let guesses = [
            (&qp.warm[..], &qp.warm_free[..]),
            (&answer[..], &answer_free[..]),
        ];
        for (g, (warm, free)) in guesses.into_iter().enumerate() {
            let best = (0..3)
                .map(|_| {
                    let t = Instant::now();
                    let steps = tail_stats(s, qp, warm, free).map_or(0, |st| st.2);
                    (t.elapsed().as_secs_f64() * 1e6, steps)
                })
                .fold((f64::MAX, 0), |a, b| if b.0 < a.0 { b } else { a });
            for (slot, counts) in [(0, true), (1, rank < tail)] {
                if counts {
                    sums[g][slot].0 += best.0;
                    sums[g][slot].1 += u64::from(best.1);
                }
            }
        }
    }
    for (name, v) in [
        ("the run's guess", sums[0]),
        ("the answer as guess", sums[1]),
    ] {
        println!(
            "{name}: all {:.0} us ({} steps), the {tail} slowest {:.0} us ({} steps)",
            v[0].0, v[0].1, v[1].0, v[1].1
        );
    }
}
