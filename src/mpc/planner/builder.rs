//! The planner QP being assembled for one vehicle and one tick, in the terms a cost term
//! thinks in: quadratic and linear costs on predicted positions, velocities and accelerations
//! at horizon steps, and linear inequality rows on them, hard or with slack.
//!
//! Cost convention: the QP minimises `½xᵀPx + qᵀx` over the accelerations x (axis-major, see
//! [`Prediction`]). A row is `gᵀx ≤ h`; a soft row gets its own slack σ ≥ 0 (`gᵀx − σ ≤ h`),
//! priced `ρσ + ½σ²` (an exact penalty: σ = 0 whenever the row can hold).

use glam::DVec3;

use super::prediction::Prediction;
use super::quadratics::{Quadratic, Quadratics};
use crate::mpc::dense::Mat;

/// One inequality row `gᵀx ≤ h` (dense over the accelerations).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Coefficients on the accelerations.
    pub g: Vec<f64>,
    /// Right-hand side.
    pub h: f64,
    /// Slack price ρ of a soft row (`None`: the planner's `slack_weight`); unused for hard rows.
    pub price: Option<f64>,
    /// Who added the row ([`QpBuilder::set_tag`]): the planner's term index, or
    /// [`TAG_COMMON`] for the rows every QP has.
    pub tag: u16,
    /// ‖dir‖ of the row `dirᵀq ≥ bound`: a violation gᵀx − h divided by it is in the
    /// quantity's unit (metres for position rows).
    pub dir_norm: f64,
    /// Who the row is about, stable from tick to tick: its term's tag, the subject the term
    /// named ([`QpBuilder::set_subject`]: a neighbour, an obstacle) and its place among the
    /// rows requested for that subject (rows left out as redundant count too). The active-set
    /// warm start finds last tick's tight rows by it, so a neighbour coming into range does
    /// not renumber the rows of the others.
    pub key: u64,
    /// The row of [`QpBuilder::bases`] that g lies along: g's block for axis k (its entries
    /// k·N..(k + 1)·N) is `along[k]` times that row.
    pub basis: usize,
    /// g's direction over the axes (see [`Row::basis`]).
    pub along: DVec3,
}

/// The subject of rows added before any [`QpBuilder::set_subject`] call of their term.
pub const NO_SUBJECT: u32 = u32::MAX;

/// The tag of the common rows of §3.8 (acceleration box, velocity bound, soft ground).
pub const TAG_COMMON: u16 = u16::MAX;

impl Row {
    /// How far `x` violates the row, in the quantity's unit (0 when it holds).
    pub fn violation(&self, x: &[f64]) -> f64 {
        let lhs: f64 = self.g.iter().zip(x).map(|(g, x)| g * x).sum();
        ((lhs - self.h) / self.dir_norm.max(1e-300)).max(0.0)
    }
}

/// Accumulates P, q and the rows of one planner QP. Buffers are reused across ticks.
#[derive(Debug, Clone)]
pub struct QpBuilder {
    pred: Prediction,
    p0: DVec3,
    v0: DVec3,
    /// Hessian on the accelerations (3N×3N, symmetric): the sum of the quadratic costs
    /// [`QpBuilder::settle`] last made it ([`QpBuilder::hessian`]).
    hessian: Mat,
    /// The quadratic costs of this QP, and how many of them `hessian` holds.
    quadratics: Quadratics,
    /// Linear term on the accelerations (3N).
    pub linear: Vec<f64>,
    /// Constant part of the cost (does not move the optimum; makes term costs meaningful).
    pub constant: f64,
    /// Hard rows (`..hard_len`; the rest are slots kept from earlier QPs).
    hard: Vec<Row>,
    /// Soft rows (one slack each; `..soft_len`, as `hard`).
    soft: Vec<Row>,
    hard_len: usize,
    soft_len: usize,
    /// One row's coefficients while a term is added (3N; reused, so nothing is zeroed per row
    /// beyond the 3N entries `affine` clears).
    scratch: Vec<f64>,
    /// Tag of the rows being added.
    tag: u16,
    /// Tag and subject bits of the next row's key ([`Row::key`]).
    key_base: u64,
    /// Rows requested for the current subject so far, per quantity and step (slot 3s + q,
    /// wrapping past step 20: keys may then repeat, which costs iterations, never answers).
    key_count: [u8; KEY_SLOTS],
    /// When set (the box |xᵢ| ≤ a_max will be enforced), rows that clearly hold for every x
    /// in the box are not stored (see [`QpBuilder::skip_redundant_rows`]).
    skip_a_max: Option<f64>,
    /// Whether a soft row was left out (as redundant, or every row: `costs_only`) since
    /// `reset` (see [`QpBuilder::value`]).
    skipped_soft: bool,
    /// When set, no row is stored: the builder keeps only the costs ([`QpBuilder::costs_only`]).
    costs_only: bool,
    /// The rows of Γ, of Λ and of the identity (see [`QpBuilder::bases`]).
    bases: Mat,
    /// Each basis row's ‖·‖₁: ‖g‖₁ of a row is ‖dir‖₁ times its basis row's.
    basis_l1: Vec<f64>,
    /// The basis rows' inner products with each axis's block of an x (`rows_hold`).
    basis_x: Vec<f64>,
}

impl QpBuilder {
    /// An empty builder for this prediction model.
    pub fn new(pred: Prediction) -> Self {
        let n = pred.vars();
        let h = pred.horizon;
        let mut bases = Mat::zeros(3 * h, h);
        for s in 0..h {
            for m in 0..h {
                bases[(s, m)] = pred.gamma[(s, m)];
                bases[(h + s, m)] = pred.lambda[(s, m)];
            }
            bases[(2 * h + s, s)] = 1.0;
        }
        Self {
            pred,
            p0: DVec3::ZERO,
            v0: DVec3::ZERO,
            hessian: Mat::zeros(n, n),
            quadratics: Quadratics::default(),
            linear: vec![0.0; n],
            constant: 0.0,
            hard: Vec::new(),
            soft: Vec::new(),
            hard_len: 0,
            soft_len: 0,
            scratch: vec![0.0; n],
            tag: 0,
            key_base: 0,
            key_count: [0; KEY_SLOTS],
            skip_a_max: None,
            skipped_soft: false,
            costs_only: false,
            basis_l1: bases
                .data
                .chunks_exact(h)
                .map(|r| r.iter().map(|v| v.abs()).sum())
                .collect(),
            basis_x: vec![0.0; 3 * bases.rows],
            bases,
        }
    }

    /// Every row's coefficients are a direction times one of these (see [`Row::basis`]):
    /// rows 0..N are Γ's (positions at steps 1..N), N..2N Λ's (velocities), 2N..3N the
    /// identity's (accelerations).
    pub fn bases(&self) -> &Mat {
        &self.bases
    }

    /// Leaves out, as they are added, the rows [`QpBuilder::prune_redundant`] would drop for
    /// this `a_max`: most avoidance rows of a dense swarm hold for every acceleration in the
    /// box, and building them costs more than the test. The test here bounds ‖g‖₁ in O(1)
    /// and keeps a 1e-10 relative margin, so a row in doubt is still built and judged by
    /// `prune_redundant`: the QP is exactly the one building and pruning every row gives.
    pub fn skip_redundant_rows(&mut self, a_max: f64) {
        self.skip_a_max = Some(a_max);
    }

    /// Stores no rows from now on (`true`) or every row again: for pricing a term whose rows
    /// another builder already holds ([`QpBuilder::value_with_rows_of`]).
    pub fn costs_only(&mut self, on: bool) {
        self.costs_only = on;
    }

    /// Whether rows added are stored. When not ([`QpBuilder::costs_only`]: the term is being
    /// priced and its rows are priced from another builder), a term may skip computing its
    /// rows — but must still add every cost, as always.
    pub fn stores_rows(&self) -> bool {
        !self.costs_only
    }

    /// Builds every row again (undoes [`QpBuilder::skip_redundant_rows`]).
    pub fn keep_every_row(&mut self) {
        self.skip_a_max = None;
    }

    /// The box |xᵢ| ≤ a_max whose redundant rows are left out, if any.
    pub fn skips_redundant_rows(&self) -> Option<f64> {
        self.skip_a_max
    }

    /// Whether the row `dirᵀq ≥ bound` surely holds for every x in the box.
    /// `h`: the row's right side c − bound (c exactly as `affine` computes it).
    fn surely_redundant(&self, basis: usize, dir: DVec3, h: f64) -> bool {
        let Some(a_max) = self.skip_a_max else {
            return false;
        };
        let g_l1 = l1(dir) * self.basis_l1[basis];
        a_max * g_l1 * (1.0 + 1e-10) < h - 1e-9 - 1e-10 * h.abs()
    }

    /// Marks the rows added from now on as coming from `tag` (the planner sets its term index
    /// before each term, so that the summary can say which kind of row needed slack).
    pub fn set_tag(&mut self, tag: u16) {
        self.tag = tag;
        self.set_subject(NO_SUBJECT);
    }

    /// Marks the rows added from now on as being about `subject` (a term looping over
    /// neighbours passes each one's board index, over obstacles each one's index), until the
    /// next call or the next term. Only the active-set warm start reads it ([`Row::key`]):
    /// rows keep their keys however many other subjects come and go. Terms that never call
    /// it get keys by their place in the term's own rows.
    pub fn set_subject(&mut self, subject: u32) {
        self.key_base = (self.tag as u64) << 48 | (subject as u64) << 16;
        self.key_count = [0; KEY_SLOTS];
    }

    /// Clears the QP and sets the measured initial state.
    pub fn reset(&mut self, p0: DVec3, v0: DVec3) {
        self.tag = 0;
        self.p0 = p0;
        self.v0 = v0;
        self.quadratics.begin();
        self.linear.fill(0.0);
        self.constant = 0.0;
        self.hard_len = 0;
        self.soft_len = 0;
        self.skipped_soft = false;
        self.set_subject(NO_SUBJECT);
    }

    /// Whether `other` builds the same QPs from the same terms: the same prediction model and
    /// the same rows left out.
    pub fn same_configuration(&self, other: &QpBuilder) -> bool {
        self.pred == other.pred
            && self.skip_a_max == other.skip_a_max
            && self.costs_only == other.costs_only
    }

    /// The prediction model.
    pub fn prediction(&self) -> &Prediction {
        &self.pred
    }

    /// Horizon N.
    pub fn horizon(&self) -> usize {
        self.pred.horizon
    }

    /// Measured initial position.
    pub fn initial_position(&self) -> DVec3 {
        self.p0
    }

    /// Measured initial velocity.
    pub fn initial_velocity(&self) -> DVec3 {
        self.v0
    }

    /// The hard rows added this tick.
    pub fn hard_rows(&self) -> &[Row] {
        &self.hard[..self.hard_len]
    }

    /// The soft rows added this tick.
    pub fn soft_rows(&self) -> &[Row] {
        &self.soft[..self.soft_len]
    }

    /// Affine map of one predicted quantity along `dir`: `dirᵀ·quantity = c + gᵀx`, with
    /// `which` = position or velocity at step s (1-based), written into `g`; returns `c`.
    fn affine(&self, quantity: Quantity, s: usize, dir: DVec3, g: &mut [f64]) -> f64 {
        affine_into::<false>(&self.pred, self.p0, self.v0, quantity, s, dir, g)
    }

    /// Adds `weight·‖q − target‖²` for the quantity at step s (accelerations: s = m + 1).
    pub fn add_tracking(&mut self, quantity: Quantity, s: usize, weight: f64, target: DVec3) {
        for axis in 0..3 {
            self.add_quadratic(quantity, s, DVec3::AXES[axis], weight, target[axis]);
        }
    }

    /// Adds `weight·(dirᵀq − target)²` for the quantity at step s.
    pub fn add_quadratic(
        &mut self,
        quantity: Quantity,
        s: usize,
        dir: DVec3,
        weight: f64,
        target: f64,
    ) {
        let n = self.pred.horizon;
        let c = self.free_value(quantity, s, dir) - target;
        // weight (c + gᵀx)² = weight xᵀggᵀx + 2 weight c gᵀx + weight c²
        self.constant += weight * c * c;
        // Only g's nonzero coefficients, formed as `affine` forms them (a step's row of Γ or
        // Λ along dir: at most 3s of the 3N), so every entry of q gets the sum a full pass
        // gives. The 2·weight·ggᵀ on P is added when P is read (`settle`), and only when
        // the quadratics differ from those P already holds.
        let k = 2.0 * weight * c;
        let linear = &mut self.linear;
        let mut add = |i: usize, g: f64| {
            if g != 0.0 {
                linear[i] += k * g;
            }
        };
        let row = match quantity {
            Quantity::Position => self.pred.gamma.row(s - 1),
            Quantity::Velocity => self.pred.lambda.row(s - 1),
            Quantity::Acceleration => {
                for axis in 0..3 {
                    add(axis * n + (s - 1), dir[axis]);
                }
                &[]
            }
        };
        for (m, &coef) in row.iter().enumerate().take(s.min(n)) {
            if coef != 0.0 {
                for axis in 0..3 {
                    add(axis * n + m, coef * dir[axis]);
                }
            }
        }
        self.quadratics.push(Quadratic {
            quantity,
            s,
            dir,
            weight,
        });
    }

    /// `dirᵀ` of the quantity at step s with every acceleration zero: the c of
    /// `dirᵀ·quantity = c + gᵀx`, exactly as `affine` computes it.
    fn free_value(&self, quantity: Quantity, s: usize, dir: DVec3) -> f64 {
        match quantity {
            Quantity::Position => dir.dot(self.pred.free_position(self.p0, self.v0, s)),
            Quantity::Velocity => dir.dot(self.v0),
            Quantity::Acceleration => 0.0,
        }
    }

    /// Makes [`QpBuilder::hessian`] the sum of this QP's quadratic costs, in the order they
    /// were added (the sum a pass over them from zero gives, to the bit). Cheap when they
    /// are the ones P already holds, as from one planner tick to the next.
    pub fn settle(&mut self) {
        self.quadratics.settle(&self.pred, &mut self.hessian);
    }

    /// Hessian P on the accelerations (3N×3N, symmetric), as [`QpBuilder::settle`] made it.
    ///
    /// # Panics
    /// If this QP's quadratic costs so far are not the ones P holds (the QP was reset, or a
    /// cost added, since the last `settle`, and they differ): P would be another QP's.
    pub fn hessian(&self) -> &Mat {
        assert!(
            self.quadratics.settled(),
            "QpBuilder::hessian read before QpBuilder::settle"
        );
        &self.hessian
    }

    /// Adds the linear cost `gradᵀ q` for the quantity at step s.
    pub fn add_linear(&mut self, quantity: Quantity, s: usize, grad: DVec3) {
        let n = self.pred.horizon;
        let len = grad.length();
        if len == 0.0 {
            return;
        }
        let mut g = std::mem::take(&mut self.scratch);
        let c = self.affine(quantity, s, grad / len, &mut g[..3 * n]);
        self.constant += len * c;
        for i in 0..3 * n {
            self.linear[i] += len * g[i];
        }
        self.scratch = g;
    }

    /// Adds the row `dirᵀ q ≥ bound` for the quantity at step s, hard, or soft at the
    /// planner's slack price.
    pub fn add_lower_bound(
        &mut self,
        quantity: Quantity,
        s: usize,
        dir: DVec3,
        bound: f64,
        soft: bool,
    ) {
        self.push_row(quantity, s, dir, bound, soft, None);
    }

    /// Adds the row `dirᵀ q ≤ bound`, hard or soft at the planner's slack price.
    pub fn add_upper_bound(
        &mut self,
        quantity: Quantity,
        s: usize,
        dir: DVec3,
        bound: f64,
        soft: bool,
    ) {
        self.push_row(quantity, s, -dir, -bound, soft, None);
    }

    /// Adds the soft row `dirᵀ q ≥ bound` whose violation σ costs `price·σ + ½σ²`.
    pub fn add_soft_lower_bound(
        &mut self,
        quantity: Quantity,
        s: usize,
        dir: DVec3,
        bound: f64,
        price: f64,
    ) {
        self.push_row(quantity, s, dir, bound, true, Some(price));
    }

    /// The key of a row on `quantity` at step `s` for the current subject: tag, subject, step,
    /// quantity, and how many such rows the subject requested before (see [`row_key`]).
    fn next_key(&mut self, quantity: Quantity, s: usize) -> u64 {
        let slot = (3 * s + quantity as usize) % KEY_SLOTS;
        let count = self.key_count[slot];
        self.key_count[slot] = count.wrapping_add(1);
        row_key(self.key_base, quantity, s, count)
    }

    fn push_row(
        &mut self,
        quantity: Quantity,
        s: usize,
        dir: DVec3,
        bound: f64,
        soft: bool,
        price: Option<f64>,
    ) {
        let key = self.next_key(quantity, s);
        let basis = self.basis_of(quantity, s);
        // dirᵀq = c + gᵀx ≥ bound  ⇔  −gᵀx ≤ c − bound
        let c = (!self.costs_only).then(|| self.free_value(quantity, s, dir));
        let Some(c) = c.filter(|c| !self.surely_redundant(basis, dir, c - bound)) else {
            // Not stored: every row when only costs are kept, or a surely redundant one.
            self.skipped_soft |= soft;
            return;
        };
        let n = self.pred.horizon;
        let (rows, len) = if soft {
            (&mut self.soft, &mut self.soft_len)
        } else {
            (&mut self.hard, &mut self.hard_len)
        };
        if rows.len() <= *len {
            rows.push(Row {
                g: vec![0.0; 3 * n],
                h: 0.0,
                price: None,
                tag: 0,
                dir_norm: 1.0,
                key: 0,
                // No row's: the slot's g is written below.
                basis: usize::MAX,
                along: DVec3::ZERO,
            });
        }
        let row = &mut rows[*len];
        let along = -dir;
        // g depends on the basis row and the direction alone: a slot that held a row along
        // the same ones (the acceleration box, every tick) holds this g already.
        if row.basis != basis || !same_bits(row.along, along) {
            let g = &mut row.g[..3 * n];
            affine_into::<true>(&self.pred, self.p0, self.v0, quantity, s, dir, g);
        }
        row.h = c - bound;
        row.price = price;
        row.tag = self.tag;
        row.dir_norm = dir.length();
        row.key = key;
        row.basis = basis;
        row.along = along;
        *len += 1;
    }

    /// The row of [`QpBuilder::bases`] a row on `quantity` at step `s` lies along.
    fn basis_of(&self, quantity: Quantity, s: usize) -> usize {
        quantity as usize * self.pred.horizon + (s - 1)
    }

    /// Whether every stored row holds at `x` within `tol` (`gᵀx ≤ h + tol`), each row's
    /// left side formed from its direction and its basis row's products with x's blocks.
    pub fn rows_hold(&mut self, x: &[f64], tol: f64) -> bool {
        let n = self.pred.horizon;
        for (b, out) in self
            .bases
            .data
            .chunks_exact(n)
            .zip(self.basis_x.chunks_exact_mut(3))
        {
            for (axis, o) in out.iter_mut().enumerate() {
                *o = b
                    .iter()
                    .zip(&x[axis * n..(axis + 1) * n])
                    .map(|(b, x)| b * x)
                    .sum();
            }
        }
        let bx = &self.basis_x;
        let holds = |r: &Row| {
            let p = &bx[3 * r.basis..3 * r.basis + 3];
            r.along.x * p[0] + r.along.y * p[1] + r.along.z * p[2] <= r.h + tol
        };
        self.hard_rows().iter().all(holds) && self.soft_rows().iter().all(holds)
    }

    /// Drops every row that holds for all accelerations in the box |xᵢ| ≤ `a_max` (its largest
    /// left side, `a_max·‖g‖₁`, is below the bound by more than 1e-9). The box rows themselves
    /// sit exactly at the bound and stay. With the box enforced, the QP is unchanged; returns
    /// how many rows were dropped.
    pub fn prune_redundant(&mut self, a_max: f64) -> usize {
        // ‖g‖₁ from the row's direction and basis row, as `surely_redundant` forms it.
        let l1_of = &self.basis_l1;
        let redundant = |r: &Row| a_max * (l1(r.along) * l1_of[r.basis]) < r.h - 1e-9;
        let mut dropped = 0;
        for (rows, len) in [
            (&mut self.hard, &mut self.hard_len),
            (&mut self.soft, &mut self.soft_len),
        ] {
            let mut keep = 0;
            for i in 0..*len {
                if !redundant(&rows[i]) {
                    // Rows before the first dropped one stay where they are.
                    if keep != i {
                        rows.swap(keep, i);
                    }
                    keep += 1;
                }
            }
            dropped += *len - keep;
            *len = keep;
        }
        dropped
    }

    /// The smooth part of the cost at `x`: `½xᵀPx + qᵀx + constant`.
    pub fn cost(&mut self, x: &[f64]) -> f64 {
        self.settle();
        let n = x.len();
        let mut v = self.constant;
        // P's zero entries add ±0 (x finite), which leaves any sum but −0 as it is, and a sum
        // that is not −0 never becomes −0 (under rounding to nearest, only −0 + −0 is): from
        // a constant that is not −0 they can be left out, and the value is the full pass's.
        let sparse = n == self.hessian.rows
            && !(v == 0.0 && v.is_sign_negative())
            && x.iter().all(|v| v.is_finite());
        for i in 0..n {
            v += self.linear[i] * x[i];
            if sparse {
                for &j in self.quadratics.nonzero_columns(i) {
                    let j = j as usize;
                    v += 0.5 * x[i] * self.hessian[(i, j)] * x[j];
                }
            } else {
                for j in 0..n {
                    v += 0.5 * x[i] * self.hessian[(i, j)] * x[j];
                }
            }
        }
        v
    }

    /// The whole cost at `x` with the slacks at their optimum: the smooth part plus
    /// `ρσ + ½σ²` for each soft row violated by σ = max(0, gᵀx − h). Soft rows left out as
    /// redundant ([`QpBuilder::skip_redundant_rows`]) hold at every `x` in the box, where
    /// each would add exactly +0: the value is then the one every row gives, to the bit.
    pub fn value(&mut self, x: &[f64], default_price: f64) -> f64 {
        let slack = slack_value(self.soft_rows().iter(), x, default_price);
        self.value_plus(slack, x)
    }

    /// [`QpBuilder::value`] of a term added to this builder with [`QpBuilder::costs_only`],
    /// its soft rows taken from `rows` — the builder the same term filled, about the same
    /// state and linearisation and with the same redundant rows left out — under `tag`. The
    /// rows `rows` pruned as redundant in the box hold at `x` (in the box) and add +0, so the
    /// value is the one building the term's rows here gives, to the bit.
    pub fn value_with_rows_of(
        &mut self,
        rows: &QpBuilder,
        tag: u16,
        x: &[f64],
        default_price: f64,
    ) -> f64 {
        let mine = rows.soft_rows().iter().filter(|r| r.tag == tag);
        self.value_plus(slack_value(mine, x, default_price), x)
    }

    /// The smooth part plus `slack`, the slack costs of the rows built.
    fn value_plus(&mut self, slack: f64, x: &[f64]) -> f64 {
        // The rows left out add +0 (a sum of none is −0, and −0 + 0 = +0).
        let slack = if self.skipped_soft {
            slack + 0.0
        } else {
            slack
        };
        self.cost(x) + slack
    }

    /// Gradient of [`QpBuilder::value`] (where it is differentiable): `Px + q` plus
    /// `(ρ + σ)·g` for every violated soft row.
    pub fn value_gradient(&mut self, x: &[f64], default_price: f64, out: &mut [f64]) {
        self.gradient(x, out);
        for r in self.soft_rows() {
            let sigma = r.g.iter().zip(x).map(|(g, x)| g * x).sum::<f64>() - r.h;
            if sigma > 0.0 {
                let k = r.price.unwrap_or(default_price) + sigma;
                for (o, g) in out.iter_mut().zip(&r.g) {
                    *o += k * g;
                }
            }
        }
    }

    /// Gradient of the smooth part, `Px + q`.
    pub fn gradient(&mut self, x: &[f64], out: &mut [f64]) {
        self.settle();
        self.hessian.mul_vec(x, out);
        for (o, q) in out.iter_mut().zip(&self.linear) {
            *o += q;
        }
    }
}

/// `ρσ + ½σ²` summed over `rows` at `x`, σ = max(0, gᵀx − h) (in the rows' order).
fn slack_value<'a>(rows: impl Iterator<Item = &'a Row>, x: &[f64], default_price: f64) -> f64 {
    rows.map(|r| {
        let sigma = (r.g.iter().zip(x).map(|(g, x)| g * x).sum::<f64>() - r.h).max(0.0);
        r.price.unwrap_or(default_price) * sigma + 0.5 * sigma * sigma
    })
    .sum()
}

/// Whether `a` and `b` are the same to the bit.
fn same_bits(a: DVec3, b: DVec3) -> bool {
    a.x.to_bits() == b.x.to_bits()
        && a.y.to_bits() == b.y.to_bits()
        && a.z.to_bits() == b.z.to_bits()
}

/// ‖v‖₁.
fn l1(v: DVec3) -> f64 {
    v.x.abs() + v.y.abs() + v.z.abs()
}

/// [`QpBuilder`]'s affine map, `dirᵀ·quantity = c + gᵀx` at step s, written into `g`
/// (negated when `NEGATE`: the row form `−gᵀx ≤ c − bound` written in place); returns `c`.
/// Γ and Λ are lower triangular (row s − 1 is zero from column s on), so only columns
/// below s are visited; zero coefficients leave `g` at (signed) zero as a full pass would.
/// The coefficients g of `dirᵀ·quantity = c + gᵀx` at step s, into `g` (3N).
pub(super) fn coefficients(
    pred: &Prediction,
    quantity: Quantity,
    s: usize,
    dir: DVec3,
    g: &mut [f64],
) {
    affine_into::<false>(pred, DVec3::ZERO, DVec3::ZERO, quantity, s, dir, g);
}

fn affine_into<const NEGATE: bool>(
    pred: &Prediction,
    p0: DVec3,
    v0: DVec3,
    quantity: Quantity,
    s: usize,
    dir: DVec3,
    g: &mut [f64],
) -> f64 {
    let n = pred.horizon;
    let sign = |v: f64| if NEGATE { -v } else { v };
    g.fill(sign(0.0));
    let (mat, c) = match quantity {
        Quantity::Position => (&pred.gamma, pred.free_position(p0, v0, s)),
        Quantity::Velocity => (&pred.lambda, v0),
        Quantity::Acceleration => {
            for axis in 0..3 {
                g[axis * n + (s - 1)] = sign(dir[axis]);
            }
            return 0.0;
        }
    };
    for m in 0..s.min(n) {
        let coef = mat[(s - 1, m)];
        if coef != 0.0 {
            for axis in 0..3 {
                g[axis * n + m] = sign(coef * dir[axis]);
            }
        }
    }
    dir.dot(c)
}

/// Which predicted quantity a term or row speaks about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Position p(k+s), s = 1..N.
    Position,
    /// Velocity v(k+s), s = 1..N.
    Velocity,
    /// Acceleration a(k+s−1), s = 1..N.
    Acceleration,
}

/// Bits of a [`Row::key`] below the tag (16) and subject (32): the step (7 bits), the
/// quantity (2) and the count of earlier rows on the same quantity and step for the same
/// subject (7). Past 127 steps or rows the bits wrap: keys may then repeat, which costs the
/// warm start iterations, never an answer.
const STEP_SHIFT: u32 = 9;
const KEY_SLOTS: usize = 64;
const STEP_MASK: u64 = 0x7f << STEP_SHIFT;

fn row_key(base: u64, quantity: Quantity, s: usize, count: u8) -> u64 {
    base | ((s as u64) << STEP_SHIFT & STEP_MASK) | (quantity as u64) << 7 | (count as u64 & 0x7f)
}

/// Last tick's keys as guesses for this tick's: the horizon moved one step, so a row tight at
/// step s may now be tight at s − 1 (what it spoke about is one step closer), or still at s
/// (a situation that holds, like a vehicle pressed against its neighbour at every step). Both
/// are kept: `keys` gains each key moved one step earlier (step 1's rows are past). Sorted,
/// without repeats. Measured against either alone, on the active-set iterations of the ready
/// scenarios and the 64-swap: docs/solvers.md.
pub fn carry_keys(keys: &mut Vec<u64>) {
    let n = keys.len();
    for k in 0..n {
        let key = keys[k];
        let step = (key & STEP_MASK) >> STEP_SHIFT;
        if step >= 2 {
            keys.push(key & !STEP_MASK | (step - 1) << STEP_SHIFT);
        }
    }
    keys.sort_unstable();
    keys.dedup();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_keys_name_step_and_subject_and_carry_one_step_earlier() {
        let mut b = QpBuilder::new(Prediction::new(0.35, 5));
        b.reset(DVec3::ZERO, DVec3::ZERO);
        b.set_tag(3);
        b.set_subject(7);
        // A neighbour's rows: position at steps 1..5, one more at step 2 (a segment row).
        for s in 1..=5 {
            b.add_lower_bound(Quantity::Position, s, DVec3::X, -100.0, true);
        }
        b.add_lower_bound(Quantity::Position, 2, DVec3::Y, -100.0, true);
        let keys: Vec<u64> = b.soft_rows().iter().map(|r| r.key).collect();
        let base = 3u64 << 48 | 7u64 << 16;
        let at = |s: usize, count: u8| row_key(base, Quantity::Position, s, count);
        let want: Vec<u64> = (1..=5).map(|s| at(s, 0)).chain([at(2, 1)]).collect();
        assert_eq!(keys, want);
        // Another subject's rows do not renumber these.
        b.set_subject(9);
        b.add_lower_bound(Quantity::Position, 1, DVec3::X, -100.0, true);
        assert_eq!(
            b.soft_rows().last().map(|r| r.key >> 16 & 0xffff_ffff),
            Some(9)
        );
        // Tight at steps 1, 3 and 5 (and the segment row at 2) last tick: this tick's guess
        // keeps them and adds each one step earlier.
        let mut tight = vec![at(1, 0), at(3, 0), at(5, 0), at(2, 1)];
        carry_keys(&mut tight);
        let mut want = vec![
            at(1, 0),
            at(3, 0),
            at(5, 0),
            at(2, 1),
            at(2, 0),
            at(4, 0),
            at(1, 1),
        ];
        want.sort_unstable();
        assert_eq!(tight, want);
    }

    #[test]
    fn affine_rows_match_a_full_pass_bit_for_bit() {
        // The triangular walk against the plain definition g[axis·N + m] = M[s−1, m]·dir[axis]
        // over every column, negated or not, signed zeros included.
        let pred = Prediction::new(0.35, 7);
        let (p0, v0) = (DVec3::new(1.0, -2.0, 3.0), DVec3::new(0.5, 0.25, -1.5));
        let dir = DVec3::new(0.6, -0.8, 0.0);
        let n = pred.horizon;
        for quantity in [Quantity::Position, Quantity::Velocity] {
            let mat = match quantity {
                Quantity::Position => &pred.gamma,
                _ => &pred.lambda,
            };
            for s in 1..=n {
                let mut full = vec![0.0; 3 * n];
                for m in 0..n {
                    let coef = mat[(s - 1, m)];
                    if coef != 0.0 {
                        for axis in 0..3 {
                            full[axis * n + m] = coef * dir[axis];
                        }
                    }
                }
                let (mut g, mut neg) = (vec![7.0; 3 * n], vec![7.0; 3 * n]);
                let c = affine_into::<false>(&pred, p0, v0, quantity, s, dir, &mut g);
                let cn = affine_into::<true>(&pred, p0, v0, quantity, s, dir, &mut neg);
                assert_eq!(c.to_bits(), cn.to_bits());
                for i in 0..3 * n {
                    assert_eq!(g[i].to_bits(), full[i].to_bits(), "s {s} i {i}");
                    assert_eq!(neg[i].to_bits(), (-full[i]).to_bits(), "s {s} i {i}");
                }
            }
        }
    }

    #[test]
    fn reused_row_slots_hold_the_rows_a_fresh_builder_builds() {
        // Row slots keep g from the last QP when basis and direction are the same: rows that
        // repeat (the box), rows that change direction, basis or sign of zero, and pruning
        // in between (it moves rows between slots) must leave every row as a fresh builder's.
        let pred = Prediction::new(0.35, 5);
        let mut next = crate::mpc::active_set::test_numbers(0x6a09_e667_f3bc_c908);
        let quantities = [
            Quantity::Position,
            Quantity::Velocity,
            Quantity::Acceleration,
        ];
        let mut reused = QpBuilder::new(pred.clone());
        for tick in 0..12 {
            let (p0, v0) = (
                DVec3::new(next(), next(), 1.0),
                DVec3::new(next(), 0.0, next()),
            );
            let mut fresh = QpBuilder::new(pred.clone());
            for b in [&mut reused, &mut fresh] {
                b.reset(p0, v0);
            }
            for k in 0..40 {
                let (q, s) = (quantities[(k + tick % 2) % 3], 1 + (k + tick / 3) % 5);
                let dir = match k % 4 {
                    0 => DVec3::AXES[k % 3],
                    1 => DVec3::new(next(), next(), next()),
                    2 if tick % 2 == 0 => DVec3::new(0.0, -0.0, 1.0),
                    2 => DVec3::new(-0.0, 0.0, 1.0),
                    _ => -DVec3::AXES[(k + tick) % 3],
                };
                let bound = next() * 5.0 - if k % 3 == 0 { 50.0 } else { 0.0 };
                for b in [&mut reused, &mut fresh] {
                    b.add_lower_bound(q, s, dir, bound, k % 2 == 0);
                }
            }
            let rows = |b: &QpBuilder| {
                let f = |r: &Row| {
                    let g: Vec<u64> = r.g.iter().map(|v| v.to_bits()).collect();
                    (g, r.h.to_bits(), r.key, r.basis)
                };
                let hard: Vec<_> = b.hard_rows().iter().map(f).collect();
                let soft: Vec<_> = b.soft_rows().iter().map(f).collect();
                (hard, soft)
            };
            assert_eq!(rows(&reused), rows(&fresh), "tick {tick}");
            reused.prune_redundant(2.0);
        }
    }

    #[test]
    fn skipping_redundant_rows_gives_the_pruned_qp() {
        // Random rows of every kind, most of them far from binding: building them all and
        // pruning must leave exactly the rows the skipping builder keeps.
        let pred = Prediction::new(0.35, 5);
        let a_max = 2.0;
        let (mut all, mut skip) = (QpBuilder::new(pred.clone()), QpBuilder::new(pred));
        skip.skip_redundant_rows(a_max);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for tick in 0..20 {
            let (p0, v0) = (
                DVec3::new(rnd(), rnd(), rnd()) * 10.0,
                DVec3::new(rnd(), rnd(), rnd()) * 2.0,
            );
            all.reset(p0, v0);
            skip.reset(p0, v0);
            for k in 0..200 {
                let q = [
                    Quantity::Position,
                    Quantity::Velocity,
                    Quantity::Acceleration,
                ][k % 3];
                let s = 1 + k % 5;
                let dir = DVec3::new(rnd(), rnd(), rnd()).normalize_or(DVec3::X);
                let bound = rnd() * 30.0 - 5.0 * tick as f64 * rnd().abs();
                let soft = k % 2 == 0;
                all.add_lower_bound(q, s, dir, bound, soft);
                skip.add_lower_bound(q, s, dir, bound, soft);
            }
            let stored = skip.hard_rows().len() + skip.soft_rows().len();
            let dropped = all.prune_redundant(a_max);
            assert!(
                dropped > 0 && stored < 200,
                "tick {tick}: {dropped} dropped, {stored} stored"
            );
            skip.prune_redundant(a_max);
            let rows = |b: &QpBuilder| {
                let f = |r: &Row| (r.g.clone(), r.h.to_bits(), r.price);
                let hard: Vec<_> = b.hard_rows().iter().map(f).collect();
                let soft: Vec<_> = b.soft_rows().iter().map(f).collect();
                (hard, soft)
            };
            assert_eq!(rows(&all), rows(&skip), "tick {tick}");
            assert!(!all.hard_rows().is_empty() && !all.soft_rows().is_empty());
        }
    }

    #[test]
    fn tracking_hessian_matches_gamma_form() {
        let pred = Prediction::new(0.35, 5);
        let mut b = QpBuilder::new(pred.clone());
        b.reset(DVec3::ZERO, DVec3::ZERO);
        for s in 1..=5 {
            b.add_tracking(Quantity::Position, s, 10.0, DVec3::X);
        }
        b.settle();
        // P_J = 2 Q_t ΓᵀΓ per axis.
        let gtg = pred.gamma.t().mul(&pred.gamma);
        for i in 0..5 {
            for j in 0..5 {
                assert!((b.hessian()[(i, j)] - 20.0 * gtg[(i, j)]).abs() < 1e-12);
                assert!((b.hessian()[(10 + i, 10 + j)] - 20.0 * gtg[(i, j)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn lower_bound_row_holds_exactly_at_the_boundary() {
        let pred = Prediction::new(0.35, 5);
        let mut b = QpBuilder::new(pred.clone());
        let (p0, v0) = (DVec3::new(1.0, 0.0, 2.0), DVec3::new(0.3, 0.1, 0.0));
        b.reset(p0, v0);
        let dir = DVec3::new(0.6, 0.8, 0.0);
        b.add_lower_bound(Quantity::Position, 4, dir, 1.5, false);
        let x: Vec<f64> = (0..15).map(|i| 0.1 * i as f64 - 0.4).collect();
        let row = &b.hard_rows()[0];
        let lhs: f64 = row.g.iter().zip(&x).map(|(g, x)| g * x).sum();
        let value = dir.dot(pred.position(p0, v0, &x, 4));
        // gᵀx ≤ h ⇔ value ≥ 1.5: the slack h − gᵀx equals value − 1.5.
        assert!(((row.h - lhs) - (value - 1.5)).abs() < 1e-12);
    }
}
