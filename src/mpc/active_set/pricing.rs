//! Pricing: the row to add at the current primal point, skipping rows that provably
//! cannot be violated yet.
//!
//! A hard row, or a soft row whose slack is pinned (σⱼ = 0), depends on y alone, so between
//! two primal points its residual changes by at most ‖ñ‖ (its dense part's norm, ≤ 1 as
//! rows have unit norm over (y, σ)) times the distance y moved. When such a row is
//! evaluated, pricing turns its residual into a deadline: the total distance y may move
//! before the row could be violated (with a wide margin for rounding, which grows with
//! ‖(y, σ)‖ — and that grows by at most the distance moved). Until y has moved that far the
//! row is not evaluated. A dense swap's soft rows have ‖ñ‖ ≈ 0.1-0.2 (the slack's
//! coefficient carries most of the norm), so they wait five to ten times as long as the
//! distance alone would let them. The rows that depend on a free slack (its soft row, its
//! own row −σⱼ ≤ 0) are few and evaluated at every pricing. A pass over a dense swap's
//! ~250 rows is then one comparison per block of eight for most of them.
//! The rows evaluated are evaluated exactly as before and the skipped ones could not have
//! been chosen (their residual is at most `FEAS_TOL`), so the choice — by class, then the
//! largest residual above `FEAS_TOL`, the first on ties — is the one a full pass makes. A
//! dense swap's QP has hundreds of rows, most far from binding, and its hardest QPs take
//! 100-200 steps: pricing them all at every step was the largest part of those solves.
//!
//! Partial pricing on top: a full pass keeps the rows it found violated, and the pricings
//! after it choose among those still violated (and the free slacks' own rows) the way a
//! full pass would among them. Only when none of them is violated does the next pricing
//! pass over every row again, and only a full pass ends a solve, so the answer is the
//! problem's unique optimum; the path to it (which violated row enters when) differs from
//! pricing everything every time, and so the answer's last bits.

use super::dots::dots;
use super::{ActiveSet, FEAS_TOL};

/// Rows whose deadlines are tested together before any of them is looked at.
const BLOCK: usize = 8;

/// Relative margin on the skipping bound: rounding in a residual is ~n·ε·‖y‖, ~1e-14 here.
pub(super) const MARGIN: f64 = 1e-9;

/// What pricing remembers during one solve.
#[derive(Debug, Clone, Default)]
pub(super) struct Pricing {
    /// Per row, the value of `moved` below which it cannot be violated (−∞: evaluate it).
    deadline: Vec<f64>,
    /// Total distance the dense part y of the primal point has moved between pricings of
    /// this solve.
    moved: f64,
    /// y at the last pricing (empty: none yet this solve).
    prev: Vec<f64>,
    /// The rows due at this pricing, and their dense parts' inner products with y.
    due: Vec<usize>,
    values: Vec<f64>,
    /// Rows the last full pass found violated and that have not entered yet, in row order:
    /// the next pricings look at them (and at the free slacks' rows) first.
    short: Vec<usize>,
    /// Tests only: evaluate every row, as the plain method does.
    #[cfg(test)]
    pub(super) full: bool,
    /// Tests only: skip rows by their deadlines, but price every time (no shortlist).
    #[cfg(test)]
    pub(super) deadlines_only: bool,
    /// Tests only: rows a full pass would have evaluated that this one skipped.
    #[cfg(test)]
    pub(super) skipped: u64,
}

impl Pricing {
    /// Forgets everything: the next pricing evaluates every row.
    pub(super) fn start(&mut self, rows: usize) {
        self.deadline.clear();
        self.deadline.resize(rows, f64::NEG_INFINITY);
        self.moved = 0.0;
        self.prev.clear();
        self.short.clear();
    }

    /// Row i cannot be chosen until [`Pricing::release`] (it is in the active set, a pinned
    /// slack's row, or holds for every x): one comparison skips it.
    pub(super) fn hold(&mut self, i: usize) {
        if let Some(d) = self.deadline.get_mut(i) {
            *d = f64::INFINITY;
        }
    }

    /// Row i is a candidate again: the next pricing evaluates it.
    pub(super) fn release(&mut self, i: usize) {
        if let Some(d) = self.deadline.get_mut(i) {
            *d = f64::NEG_INFINITY;
        }
    }

    /// Adds the distance y moved since the last pricing, remembers y, and returns
    /// ‖(y, σ)‖ (the scale of a residual's rounding; only the `free` slacks are nonzero).
    fn advance(&mut self, y: &[f64], sigma: &[f64], free: &[u32]) -> f64 {
        if self.prev.len() != y.len() {
            self.prev.clear();
            self.prev.extend_from_slice(y);
        }
        let (mut d2, mut norm2) = (0.0, 0.0);
        for (p, &v) in self.prev.iter_mut().zip(y) {
            d2 += (v - *p) * (v - *p);
            norm2 += v * v;
            *p = v;
        }
        for &j in free {
            norm2 += sigma[j as usize] * sigma[j as usize];
        }
        self.moved += d2.sqrt();
        norm2.sqrt()
    }

    /// Whether none of `deadlines` is due at `moved` (a branch-free test of a block).
    fn none_due(&self, deadlines: &[f64]) -> bool {
        let moved = self.moved;
        deadlines.iter().fold(true, |all, &d| all & (moved < d))
    }

    /// The deadline of a row whose residual is `r` now, at ‖(y, σ)‖ = `norm`, whose dense
    /// part has norm ‖ñ‖ and whose slack (if any) stays pinned: after y moves Δ further its
    /// residual is at most r + ‖ñ‖Δ and the rounding margin `MARGIN·(1 + |r| + norm + Δ)`;
    /// the row is skipped while that stays below the tolerance. `reach` = 1/(‖ñ‖ + MARGIN).
    fn deadline_after(&self, r: f64, norm: f64, reach: f64) -> f64 {
        self.moved + (FEAS_TOL - r - MARGIN * (1.0 + r.abs() + norm)) * reach
    }
}

impl Pricing {
    /// Tests only: whether this is a full pass (no block of rows is skipped either).
    #[cfg(test)]
    fn full_pass(&self) -> bool {
        self.full
    }
    #[cfg(not(test))]
    fn full_pass(&self) -> bool {
        false
    }
    /// Tests only: whether the shortlist is off (a full pass at every pricing).
    #[cfg(test)]
    fn no_shortlist(&self) -> bool {
        self.full || self.deadlines_only
    }
    #[cfg(not(test))]
    fn no_shortlist(&self) -> bool {
        false
    }
    #[cfg(test)]
    fn evaluate_all(&mut self) -> bool {
        self.skipped += (!self.full) as u64;
        self.full
    }
    #[cfg(not(test))]
    fn evaluate_all(&mut self) -> bool {
        false
    }
}

impl ActiveSet {
    /// The row to add: a violated slack row (a free slack gone negative) if any, else a
    /// violated soft row, else a violated hard row; within the class the one with the
    /// largest residual above `FEAS_TOL` (the first of equals). The dual method converges
    /// whichever violated row it adds; this order keeps the acceleration box's hard rows,
    /// which the soft rows then push out again, from entering early (on the 64-swap's
    /// planner QPs: −27 % steps against the most violated row overall, see
    /// docs/solvers.md). Without `by_class` (a solve that has taken one pass over the
    /// dimension already: an infeasible problem's soft rows could keep the method from ever
    /// reaching the hard row that proves it) the most violated row overall. The rows due
    /// are listed first, their dense parts evaluated four at a time ([`dots`]), then judged
    /// in order.
    pub(super) fn most_violated(&mut self, by_class: bool) -> Option<usize> {
        if let Some(p) = self.choose_from_shortlist(by_class) {
            return Some(p);
        }
        let mut pricing = std::mem::take(&mut self.pricing);
        let norm = pricing.advance(&self.y, &self.sigma, &self.free);
        let moved = pricing.moved;
        let explicit = self.hard + self.soft;
        let mut due = std::mem::take(&mut pricing.due);
        due.clear();
        // The explicit rows in blocks of eight, most of which are wholly not due; then the
        // free slacks' own rows in row order, every one (a pinned slack's is never a
        // candidate).
        let mut consider = |i: usize, pricing: &mut Pricing| {
            if moved < pricing.deadline[i] && !pricing.evaluate_all() {
                return;
            }
            // Held rows stop at the deadline; these tests matter to the tests' full passes.
            if !self.trivial[i] && !self.in_active[i] {
                due.push(i);
            }
        };
        for start in (0..explicit).step_by(BLOCK) {
            let end = (start + BLOCK).min(explicit);
            if !pricing.none_due(&pricing.deadline[start..end]) || pricing.full_pass() {
                (start..end).for_each(|i| consider(i, &mut pricing));
            }
        }
        for &j in &self.free {
            let i = explicit + j as usize;
            if !self.trivial[i] && !self.in_active[i] {
                due.push(i);
            }
        }
        // Rows are numbered hard, soft, then the slacks' own rows (no dense part).
        let dense = due.partition_point(|&i| i < explicit);
        dots(&self.a, &due[..dense], &self.y, &mut pricing.values);
        // The most violated row of each class: slacks' own rows, soft rows, hard rows.
        let mut best = [(FEAS_TOL, None); 3];
        pricing.short.clear();
        for (k, &i) in due.iter().enumerate() {
            let r = match pricing.values.get(k) {
                Some(&d) => self.residual_from(i, d),
                None => self.residual(i),
            };
            // Rows on a free slack stay due (their deadline stays −∞).
            if i < explicit && !self.on_free_slack(i) {
                pricing.deadline[i] = pricing.deadline_after(r, norm, self.reach[i]);
            }
            let class = if i >= explicit {
                0
            } else if i >= self.hard {
                1
            } else {
                2
            };
            if r > best[class].0 {
                best[class] = (r, Some(i));
            }
            if r > FEAS_TOL && i < explicit {
                pricing.short.push(i);
            }
        }
        pricing.due = due;
        self.pricing = pricing;
        choose(&best, by_class)
    }

    /// The row to add among the last full pass's violated rows and the free slacks' own
    /// rows, chosen as a full pass would choose among them; `None` (and the list is
    /// forgotten) when none of them is violated any more.
    fn choose_from_shortlist(&mut self, by_class: bool) -> Option<usize> {
        if self.pricing.short.is_empty() || self.pricing.no_shortlist() {
            return None;
        }
        let explicit = self.hard + self.soft;
        let mut best = [(FEAS_TOL, None); 3];
        let mut short = std::mem::take(&mut self.pricing.short);
        short.retain(|&i| {
            if self.in_active[i] {
                return false;
            }
            let r = self.residual(i);
            let class = if i >= self.hard { 1 } else { 2 };
            if r > best[class].0 {
                best[class] = (r, Some(i));
            }
            r > FEAS_TOL
        });
        for &j in &self.free {
            let i = explicit + j as usize;
            if !self.trivial[i] && !self.in_active[i] {
                let r = self.residual(i);
                if r > best[0].0 {
                    best[0] = (r, Some(i));
                }
            }
        }
        self.pricing.short = short;
        choose(&best, by_class)
    }
}

/// The row to add from each class's most violated row (`best`: slacks' own rows, soft rows,
/// hard rows): the first class that has one, or (not `by_class`) the most violated overall,
/// of equals the first in row order (the classes come hard, soft, slack rows there).
fn choose(best: &[(f64, Option<usize>); 3], by_class: bool) -> Option<usize> {
    if by_class {
        best.iter().find_map(|b| b.1)
    } else {
        let top = best
            .iter()
            .rev()
            .fold((FEAS_TOL, None), |a, b| if b.0 > a.0 { *b } else { a });
        top.1
    }
}

#[cfg(test)]
mod tests {
    use super::super::ActiveSet;
    use crate::mpc::dense::Mat;

    /// A row: coefficients, right-hand side, slack price (none: hard).
    type Row = (Vec<f64>, f64, Option<f64>);

    /// A random strictly convex QP with `hard` hard and `soft` soft rows, most far from
    /// binding and some tight, as a dense swap's are.
    fn problem(seed: u64, n: usize, hard: usize, soft: usize) -> (Mat, Vec<f64>, Vec<Row>) {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let h = super::super::test_spd(n, &mut next);
        let q: Vec<f64> = (0..n).map(|_| 3.0 * next()).collect();
        let rows = (0..hard + soft)
            .map(|k| {
                let c: Vec<f64> = (0..n).map(|_| next()).collect();
                // A few rows cut the unconstrained optimum, the rest hold with room to spare.
                let d = if k % 7 == 0 {
                    -0.5 + next()
                } else {
                    2.0 + 20.0 * next().abs()
                };
                (c, d, (k >= hard).then(|| 1.0 + next().abs()))
            })
            .collect();
        (h, q, rows)
    }

    type Answer = Result<(Vec<u64>, u32, Vec<usize>, u64), super::super::ActiveSetFailure>;

    /// How a test prices: every row every time, by deadlines, or by deadlines and the
    /// shortlist (the solver's own way).
    #[derive(Clone, Copy, PartialEq)]
    enum Mode {
        Full,
        Deadlines,
        Shortlist,
    }

    fn solve(mode: Mode, h: &Mat, q: &[f64], rows: &[Row], warm: &[usize]) -> Answer {
        solve_with(mode, h, q, rows, warm).map(|(ans, _)| ans)
    }

    /// [`solve`], and the minimiser and slacks as numbers.
    fn solve_with(
        mode: Mode,
        h: &Mat,
        q: &[f64],
        rows: &[Row],
        warm: &[usize],
    ) -> Result<((Vec<u64>, u32, Vec<usize>, u64), Vec<f64>), super::super::ActiveSetFailure> {
        let mut a = ActiveSet::default();
        a.reset(h, q).unwrap();
        for (c, d, price) in rows {
            match price {
                None => a.push_hard(c, *d),
                Some(p) => a.push_soft(c, *d, *p),
            }
        }
        a.pricing.full = mode == Mode::Full;
        a.pricing.deadlines_only = mode == Mode::Deadlines;
        let stats = a.solve(warm)?;
        let x = a.x().iter().map(|v| v.to_bits()).collect();
        let numbers = a.x().iter().chain(a.slacks()).copied().collect();
        Ok((
            (x, stats.iterations, a.active().to_vec(), a.pricing.skipped),
            numbers,
        ))
    }

    /// The tests' 200 problems (seed, H, q, rows) of 6-15 variables, 20-79 hard and 0-39
    /// soft rows, each with a warm guess of every eleventh row.
    fn cases() -> impl Iterator<Item = (u64, Mat, Vec<f64>, Vec<Row>, Vec<usize>)> {
        (0..200u64).map(|seed| {
            let (n, hard, soft) = (
                6 + (seed as usize % 10),
                20 + seed as usize % 60,
                (seed as usize * 7) % 40,
            );
            let (h, q, rows) = problem(seed, n, hard, soft);
            let warm = (0..hard + soft)
                .filter(|k| (k + seed as usize).is_multiple_of(11))
                .collect();
            (seed, h, q, rows, warm)
        })
    }

    #[test]
    fn skipping_rows_chooses_what_a_full_pass_chooses() {
        // Same iterations, same active set, the same minimiser to the bit, cold and warm.
        let (mut solved, mut stepped, mut skipped) = (0, 0, 0);
        for (seed, h, q, rows, warm) in cases() {
            for w in [&[][..], &warm[..]] {
                let skipping = solve(Mode::Deadlines, &h, &q, &rows, w);
                let full = solve(Mode::Full, &h, &q, &rows, w);
                let strip = |a: Answer| a.map(|(x, it, act, _)| (x, it, act));
                if let Ok((.., k)) = skipping {
                    skipped += k;
                }
                if let Ok((_, iterations, ..)) = full {
                    solved += 1;
                    stepped += (iterations > 3) as u32;
                }
                assert_eq!(strip(skipping), strip(full), "seed {seed}");
            }
        }
        assert!(
            solved > 300 && stepped > 100 && skipped > 10_000,
            "{solved} solved, {stepped} with > 3 steps, {skipped} rows skipped"
        );
    }

    #[test]
    fn the_shortlist_reaches_the_same_minimiser() {
        // The shortlist changes which violated row enters when, not the answer: the QP is
        // strictly convex, so the minimiser (and the slacks) agree to rounding, and
        // infeasible problems stay infeasible.
        let (mut solved, mut changed) = (0, 0);
        for (seed, h, q, rows, warm) in cases() {
            for w in [&[][..], &warm[..]] {
                let short = solve_with(Mode::Shortlist, &h, &q, &rows, w);
                let long = solve_with(Mode::Deadlines, &h, &q, &rows, w);
                match (short, long) {
                    (Ok((s, xs)), Ok((l, xl))) => {
                        let scale = 1.0 + xl.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                        let gap = xs
                            .iter()
                            .zip(&xl)
                            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                        assert!(
                            gap <= 1e-9 * scale,
                            "seed {seed}: answers differ by {gap:e}"
                        );
                        solved += 1;
                        changed += (s.1 != l.1 || s.0 != l.0) as u32;
                    }
                    (Err(a), Err(b)) => assert_eq!(a, b, "seed {seed}"),
                    (a, b) => panic!(
                        "seed {seed}: {:?} vs {:?}",
                        a.map(|r| r.0.1),
                        b.map(|r| r.0.1)
                    ),
                }
            }
        }
        assert!(solved > 300, "{solved} solved");
        // The shortlist is the path the solver takes: it must differ from a full pricing
        // somewhere, or this test checks nothing.
        assert!(changed > 20, "the shortlist changed {changed} paths only");
    }
}
