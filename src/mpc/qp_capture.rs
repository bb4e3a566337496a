//! Recorded QPs: a plain copy of one problem as the solvers saw it, both solvers' answers for
//! it, and a process-wide capture switch the reference tests use to collect the QPs of real
//! runs. Capturing is off unless [`start`] was called; then it costs one atomic load per QP.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};

use super::active_set::{ActiveSet, ActiveSetFailure};
use super::dense::Mat;
use super::qp::{self, QpFailure};

/// Where a recorded QP came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpOrigin {
    /// A planner QP (soft rows possible).
    Planner,
    /// A lower-layer box QP (z or attitude loop).
    LowerBox,
}

/// One QP: `min ½xᵀHx + qᵀx + Σ(ρσ + ½σ²)` s.t. hard rows `cᵀx ≤ d`, soft rows
/// `cᵀx − σ ≤ d`, `σ ≥ 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSnapshot {
    /// Who asked.
    pub origin: QpOrigin,
    /// H (n×n, positive definite).
    pub hessian: Mat,
    /// q.
    pub linear: Vec<f64>,
    /// Hard rows (c, d).
    pub hard: Vec<(Vec<f64>, f64)>,
    /// Soft rows (c, d, ρ).
    pub soft: Vec<(Vec<f64>, f64, f64)>,
    /// The active-set warm start the run used (row numbering of
    /// [`super::active_set::slack_row`]).
    pub warm: Vec<usize>,
    /// The soft rows whose slacks the run's warm start freed (see
    /// [`ActiveSet::solve_warm`]).
    pub warm_free: Vec<usize>,
    /// How the rows lie along basis vectors, when the run pushed them so (the planner's:
    /// [`ActiveSet::use_blocks`]); loading then pushes them the same way.
    pub along: Option<Along>,
}

/// Every row of a [`QpSnapshot`] as a direction times a basis vector
/// ([`ActiveSet::push_hard_along`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Along {
    /// Blocks of H (the direction's length).
    pub blocks: usize,
    /// The basis vectors, one per row.
    pub bases: Mat,
    /// Per row, hard rows then soft ones: its basis vector and direction.
    pub rows: Vec<(usize, Vec<f64>)>,
}

impl QpSnapshot {
    /// Loads this problem into an active-set workspace.
    pub fn load(&self, s: &mut ActiveSet) -> Result<(), ActiveSetFailure> {
        s.reset(&self.hessian, &self.linear)?;
        if let Some(al) = &self.along
            && s.use_blocks(al.blocks, &al.bases)
        {
            let (hard, soft) = al.rows.split_at(self.hard.len());
            for ((b, dir), (_, d)) in hard.iter().zip(&self.hard) {
                s.push_hard_along(*b, dir, *d);
            }
            for ((b, dir), (_, d, rho)) in soft.iter().zip(&self.soft) {
                s.push_soft_along(*b, dir, *d, *rho);
            }
            return Ok(());
        }
        for (c, d) in &self.hard {
            s.push_hard(c, *d);
        }
        for (c, d, rho) in &self.soft {
            s.push_soft(c, *d, *rho);
        }
        Ok(())
    }

    /// The active-set minimiser (dense part, then slacks), from the rows `warm`.
    pub fn solve_active_set(&self, warm: &[usize]) -> Result<Vec<f64>, ActiveSetFailure> {
        self.solve_active_set_from(warm, &[])
    }

    /// The active-set minimiser warm-started as in the run (rows and free slacks).
    pub fn solve_active_set_as_run(&self) -> Result<Vec<f64>, ActiveSetFailure> {
        self.solve_active_set_from(&self.warm, &self.warm_free)
    }

    /// The active-set minimiser from the rows `warm` with the slacks of the soft rows `free`
    /// starting free ([`ActiveSet::solve_warm`]).
    pub fn solve_active_set_from(
        &self,
        warm: &[usize],
        free: &[usize],
    ) -> Result<Vec<f64>, ActiveSetFailure> {
        let mut s = ActiveSet::default();
        self.load(&mut s)?;
        s.solve_warm(warm, free)?;
        Ok(s.x().iter().chain(s.slacks()).copied().collect())
    }

    /// Clarabel's minimiser of the same problem (dense part, then slacks), with `settings`.
    pub fn solve_clarabel(&self, settings: DefaultSettings<f64>) -> Result<Vec<f64>, QpFailure> {
        let (nx, nh, ns) = (self.hessian.rows, self.hard.len(), self.soft.len());
        let n = nx + ns;
        let m = nh + 2 * ns;
        // Sparse columns (structural nonzeros only): the swaps' QPs have hundreds of rows.
        let mut p = CscBuilder::new(n);
        for c in 0..nx {
            for r in 0..=c {
                p.push(r, self.hessian[(r, c)]);
            }
            p.end_column();
        }
        for j in 0..ns {
            p.push(nx + j, 1.0);
            p.end_column();
        }
        let mut a = CscBuilder::new(m);
        for c in 0..nx {
            for (i, (row, _)) in self.hard.iter().enumerate() {
                a.push(i, row[c]);
            }
            for (j, (row, _, _)) in self.soft.iter().enumerate() {
                a.push(nh + j, row[c]);
            }
            a.end_column();
        }
        for j in 0..ns {
            a.push(nh + j, -1.0);
            a.push(nh + ns + j, -1.0);
            a.end_column();
        }
        let mut q = self.linear.clone();
        q.extend(self.soft.iter().map(|s| s.2));
        let mut b: Vec<f64> = self.hard.iter().map(|h| h.1).collect();
        b.extend(self.soft.iter().map(|s| s.1));
        b.extend(std::iter::repeat_n(0.0, ns));
        let (pm, am) = (p.finish(n), a.finish(n));
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let mut solver =
            DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).map_err(|_| QpFailure::Setup)?;
        solver.solve();
        if !qp::accepted(solver.solution.status) {
            return Err(QpFailure::Status(solver.solution.status));
        }
        Ok(solver.solution.x.clone())
    }
}

/// Column-by-column CSC assembly that keeps only nonzeros (and diagonal entries).
struct CscBuilder {
    rows: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
}

impl CscBuilder {
    fn new(rows: usize) -> Self {
        Self {
            rows,
            colptr: vec![0],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    fn push(&mut self, r: usize, v: f64) {
        if v != 0.0 || r + 1 == self.colptr.len() {
            self.rowval.push(r);
            self.nzval.push(v);
        }
    }

    fn end_column(&mut self) {
        self.colptr.push(self.rowval.len());
    }

    fn finish(self, cols: usize) -> CscMatrix<f64> {
        CscMatrix::new(self.rows, cols, self.colptr, self.rowval, self.nzval)
    }
}

impl QpSnapshot {
    /// The objective at `z` (dense part, then slacks).
    pub fn objective(&self, z: &[f64]) -> f64 {
        let n = self.hessian.rows;
        let (x, sigma) = z.split_at(n);
        let mut v = 0.0;
        for i in 0..n {
            v += self.linear[i] * x[i];
            for j in 0..n {
                v += 0.5 * x[i] * self.hessian[(i, j)] * x[j];
            }
        }
        for ((_, _, rho), s) in self.soft.iter().zip(sigma) {
            v += rho * s + 0.5 * s * s;
        }
        v
    }

    /// The objective at the dense part of `z` with every slack at its optimum for it,
    /// σⱼ = max(0, cⱼᵀx − dⱼ): slacks at rounding level (priced ρ ~ 1e4) do not count.
    pub fn objective_of_x(&self, z: &[f64]) -> f64 {
        let n = self.hessian.rows;
        let x = &z[..n];
        let sigma: Vec<f64> = self
            .soft
            .iter()
            .map(|(c, d, _)| (c.iter().zip(x).map(|(c, x)| c * x).sum::<f64>() - d).max(0.0))
            .collect();
        let full: Vec<f64> = x.iter().chain(&sigma).copied().collect();
        self.objective(&full)
    }

    /// The largest row violation at `z`, relative to 1 + |d| (0 when every row holds).
    pub fn max_violation(&self, z: &[f64]) -> f64 {
        let n = self.hessian.rows;
        let (x, sigma) = z.split_at(n);
        let dot = |c: &[f64]| c.iter().zip(x).map(|(c, x)| c * x).sum::<f64>();
        let hard = self
            .hard
            .iter()
            .map(|(c, d)| (dot(c) - d) / (1.0 + d.abs()));
        let soft = self
            .soft
            .iter()
            .zip(sigma)
            .map(|((c, d, _), s)| ((dot(c) - s - d) / (1.0 + d.abs())).max(-s));
        hard.chain(soft).fold(0.0, f64::max)
    }
}

/// Clarabel settings for reference answers: tolerances two orders below the defaults.
pub fn reference_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        tol_gap_abs: 1e-11,
        tol_gap_rel: 1e-11,
        tol_feas: 1e-11,
        tol_ktratio: 1e-9,
        max_iter: 400,
        ..qp::settings()
    }
}

/// One tilt-cone QP of the xy loop (the problem of [`qp::solve_pair_norm`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ConeSnapshot {
    /// H of one axis.
    pub hessian: Mat,
    /// Linear terms of the two axes.
    pub gx: Vec<f64>,
    /// See `gx`.
    pub gy: Vec<f64>,
    /// Feed-forward (fx, fy).
    pub feed_forward: (f64, f64),
    /// sin θ_max.
    pub limit: f64,
}

static CAPTURING: AtomicBool = AtomicBool::new(false);
static CAPTURED: Mutex<Vec<QpSnapshot>> = Mutex::new(Vec::new());
static CAPTURED_CONES: Mutex<Vec<ConeSnapshot>> = Mutex::new(Vec::new());

/// Starts collecting every QP handed to the active-set path, process-wide.
pub fn start() {
    CAPTURED.lock().unwrap_or_else(|e| e.into_inner()).clear();
    CAPTURED_CONES
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clear();
    CAPTURING.store(true, Ordering::SeqCst);
}

/// Stops collecting and returns what was collected: the QPs with linear rows, and the
/// tilt-cone QPs.
pub fn take() -> (Vec<QpSnapshot>, Vec<ConeSnapshot>) {
    CAPTURING.store(false, Ordering::SeqCst);
    (
        std::mem::take(&mut *CAPTURED.lock().unwrap_or_else(|e| e.into_inner())),
        std::mem::take(&mut *CAPTURED_CONES.lock().unwrap_or_else(|e| e.into_inner())),
    )
}

/// Whether [`start`] is in effect.
pub fn capturing() -> bool {
    CAPTURING.load(Ordering::Relaxed)
}

/// Records a QP when capturing (`make` runs only then).
pub fn record(make: impl FnOnce() -> QpSnapshot) {
    if capturing() {
        let snap = make();
        CAPTURED
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(snap);
    }
}

/// Records a tilt-cone QP when capturing.
pub fn record_cone(make: impl FnOnce() -> ConeSnapshot) {
    if capturing() {
        let snap = make();
        CAPTURED_CONES
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(snap);
    }
}
