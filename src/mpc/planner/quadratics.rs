//! The planner Hessian's sum, kept from one QP to the next while the quadratic costs asked
//! for are the same.
//!
//! A quadratic cost `w·(dirᵀq − target)²` on a quantity at step s adds `2w·ggᵀ` to P, where g
//! depends on the quantity, s and dir alone (the target moves only q and the constant). The
//! planner's terms ask for the same quadratics in the same order tick after tick (tracking
//! and effort weights are constant), so P is the same sum every time. [`Quadratics`] records
//! the calls of one QP and adds their `2w·ggᵀ` into P only when [`Quadratics::settle`] is
//! called, and only the calls that differ from those P already holds: P is then the sum a
//! fresh pass over this QP's calls, in their order from zero, gives, to the bit.

use glam::DVec3;

use super::builder::Quantity;
use super::prediction::Prediction;
use crate::mpc::dense::Mat;

/// One quadratic cost as far as P is concerned: what g is made of, and the weight.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Quadratic {
    pub quantity: Quantity,
    pub s: usize,
    pub dir: DVec3,
    pub weight: f64,
}

impl Quadratic {
    /// Whether both add the same `2w·ggᵀ`, bit for bit.
    fn same(&self, other: &Quadratic) -> bool {
        let bits = |v: DVec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        self.quantity == other.quantity
            && self.s == other.s
            && bits(self.dir) == bits(other.dir)
            && self.weight.to_bits() == other.weight.to_bits()
    }
}

/// The quadratic costs of the QP being built, and how much of them P holds.
#[derive(Debug, Clone, Default)]
pub(crate) struct Quadratics {
    /// This QP's calls (`..len`), then calls of an earlier QP that P may still hold.
    calls: Vec<Quadratic>,
    /// How many calls this QP made so far.
    len: usize,
    /// P holds the sum of `calls[..summed]`, from zero, in order.
    summed: usize,
    /// Whether a call P holds was replaced: P must be summed again from zero.
    stale: bool,
    /// Scratch for g.
    g: Vec<f64>,
    /// Scratch for g's nonzero indices.
    nonzero: Vec<usize>,
    /// P's nonzero entries, row by row: row i's columns are `cols[starts[i]..starts[i + 1]]`
    /// (formed when `settle` changes P).
    cols: Vec<u32>,
    starts: Vec<u32>,
}

impl Quadratics {
    /// A new QP: no call yet (P keeps what it holds until [`Quadratics::settle`]).
    pub fn begin(&mut self) {
        self.len = 0;
    }

    /// Records one quadratic cost of this QP.
    pub fn push(&mut self, call: Quadratic) {
        match self.calls.get(self.len) {
            Some(old) if old.same(&call) => {}
            _ => {
                self.stale |= self.len < self.summed;
                self.calls.truncate(self.len);
                self.calls.push(call);
            }
        }
        self.len += 1;
    }

    /// Whether P holds exactly this QP's calls.
    pub fn settled(&self) -> bool {
        !self.stale && self.summed == self.len
    }

    /// Makes P the sum of this QP's calls: adds the calls it lacks, or sums again from zero
    /// when it holds a call this QP did not make.
    pub fn settle(&mut self, pred: &Prediction, p: &mut Mat) {
        let mut changed = self.starts.len() != p.rows + 1;
        if self.stale || self.summed > self.len {
            p.data.fill(0.0);
            self.summed = 0;
            self.stale = false;
            changed = true;
        }
        changed |= self.summed != self.len;
        for k in self.summed..self.len {
            let call = self.calls[k];
            add_outer(pred, call, p, &mut self.g, &mut self.nonzero);
        }
        self.summed = self.len;
        if changed {
            self.cols.clear();
            self.starts.clear();
            self.starts.push(0);
            for row in p.data.chunks_exact(p.cols) {
                let nonzero = row.iter().enumerate().filter(|(_, v)| **v != 0.0);
                self.cols.extend(nonzero.map(|(j, _)| j as u32));
                self.starts.push(self.cols.len() as u32);
            }
        }
    }

    /// Row i's nonzero columns of P as the last [`Quadratics::settle`] left it.
    pub fn nonzero_columns(&self, i: usize) -> &[u32] {
        &self.cols[self.starts[i] as usize..self.starts[i + 1] as usize]
    }
}

/// `P += 2w·ggᵀ` for one call, over g's nonzero entries in increasing order (as a full pass
/// over every entry sums them).
fn add_outer(
    pred: &Prediction,
    call: Quadratic,
    p: &mut Mat,
    g: &mut Vec<f64>,
    nz: &mut Vec<usize>,
) {
    let n = pred.vars();
    g.clear();
    g.resize(n, 0.0);
    super::builder::coefficients(pred, call.quantity, call.s, call.dir, g);
    nz.clear();
    nz.extend((0..n).filter(|&i| g[i] != 0.0));
    let w = call.weight;
    for &i in nz.iter() {
        for &j in nz.iter() {
            p[(i, j)] += 2.0 * w * g[i] * g[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use crate::mpc::planner::{Prediction, QpBuilder, Quantity};

    type Call = (Quantity, usize, DVec3, f64);

    fn add(b: &mut QpBuilder, calls: &[Call]) {
        b.reset(DVec3::new(0.3, -1.0, 2.0), DVec3::new(0.5, 0.1, -0.2));
        for &(q, s, dir, w) in calls {
            b.add_quadratic(q, s, dir, w, 0.7);
        }
        b.settle();
    }

    fn bits(b: &QpBuilder) -> Vec<u64> {
        b.hessian().data.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn hessian_is_the_fresh_sum_whatever_the_builder_held_before() {
        let pred = Prediction::new(0.35, 5);
        let mut next = crate::mpc::active_set::test_numbers(0x51ed_270b_2736_9a4f);
        let quantities = [
            Quantity::Position,
            Quantity::Velocity,
            Quantity::Acceleration,
        ];
        let full: Vec<Call> = (0..24)
            .map(|k| {
                let dir = DVec3::new(next(), next(), next());
                (quantities[k % 3], 1 + k % 5, dir, 1.0 + next().abs() * 10.0)
            })
            .collect();
        let mut heavier = full.clone();
        heavier[9].3 *= 1.5;
        let mut turned = full.clone();
        turned[3].2 = -turned[3].2;
        let mut longer = full.clone();
        longer.extend_from_slice(&full[..7]);
        let qps: Vec<Vec<Call>> = vec![
            full.clone(),
            full.clone(),
            full[..10].to_vec(),
            full.clone(),
            heavier,
            full.clone(),
            turned,
            longer.clone(),
            longer,
            Vec::new(),
            full[..1].to_vec(),
            full,
        ];
        let mut reused = QpBuilder::new(pred.clone());
        for (k, calls) in qps.iter().enumerate() {
            add(&mut reused, calls);
            let mut fresh = QpBuilder::new(pred.clone());
            add(&mut fresh, calls);
            assert_eq!(bits(&reused), bits(&fresh), "QP {k}");
            assert_eq!(reused.linear, fresh.linear, "QP {k}");
            // The cost over P's nonzero entries is the full pass's, to the bit.
            let x: Vec<f64> = (0..reused.linear.len()).map(|_| next()).collect();
            let (p, q, n) = (reused.hessian(), &reused.linear, x.len());
            let mut full = reused.constant;
            for i in 0..n {
                full += q[i] * x[i];
                for j in 0..n {
                    full += 0.5 * x[i] * p[(i, j)] * x[j];
                }
            }
            assert_eq!(reused.cost(&x).to_bits(), full.to_bits(), "QP {k}");
            assert_eq!(fresh.cost(&x).to_bits(), full.to_bits(), "QP {k}");
        }
    }

    #[test]
    #[should_panic(expected = "before QpBuilder::settle")]
    fn hessian_is_not_read_before_settle() {
        let mut b = QpBuilder::new(Prediction::new(0.35, 5));
        add(&mut b, &[(Quantity::Position, 2, DVec3::X, 3.0)]);
        // The same call again leaves P right; another weight does not (until `settle`).
        b.reset(DVec3::ZERO, DVec3::ZERO);
        b.add_quadratic(Quantity::Position, 2, DVec3::X, 3.0, 0.0);
        b.hessian();
        b.reset(DVec3::ZERO, DVec3::ZERO);
        b.add_quadratic(Quantity::Position, 2, DVec3::X, 4.0, 0.0);
        b.hessian();
    }
}
