//! Planner terms written in Python: an object with a `name` and `add_to(ctx, qp)` becomes a
//! `PlannerTerm`. `ctx` is a snapshot of the Rust `TermContext` (positions, plans, role,
//! parameters); `qp` forwards the `QpBuilder` calls and is valid only during the call. The
//! GIL serialises these calls: it is the prototyping path (docs/python.md has its cost).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use glam::DVec3;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use quadswarm::mpc::planner::{PlannerRole, PlannerTerm, QpBuilder, Quantity, TermContext};

fn vec3(v: Vec<f64>, what: &str) -> PyResult<DVec3> {
    <[f64; 3]>::try_from(v.as_slice())
        .map(DVec3::from_array)
        .map_err(|_| {
            crate::bad(format!(
                "{what} must be 3 numbers [x, y, z], got {} numbers",
                v.len()
            ))
        })
}

fn quantity(q: &str) -> PyResult<Quantity> {
    match q {
        "position" => Ok(Quantity::Position),
        "velocity" => Ok(Quantity::Velocity),
        "acceleration" => Ok(Quantity::Acceleration),
        other => Err(crate::bad(format!(
            "quantity must be \"position\", \"velocity\" or \"acceleration\", got {other:?}"
        ))),
    }
}

fn xyz(v: &[DVec3]) -> Vec<[f64; 3]> {
    v.iter().map(|p| p.to_array()).collect()
}

/// What a term sees on one planner tick (a copy: it stays valid after the call).
#[pyclass(name = "TermContext", module = "quadswarm", frozen, get_all)]
pub struct PyTermContext {
    /// This vehicle's index on the plan board.
    me: usize,
    /// "leader" or "follower".
    role: String,
    /// A follower's slot offset from its leader [m] (None for a leader).
    slot_offset: Option<[f64; 3]>,
    /// Measured position and velocity.
    position: [f64; 3],
    velocity: [f64; 3],
    /// The leader's reference r(t_k + sΔt), s = 1..N (empty for a follower).
    reference: Vec<[f64; 3]>,
    /// The leader's predicted positions (a leader's: its own shifted plan).
    leader_plan: Vec<[f64; 3]>,
    /// The linearisation point: this vehicle's shifted previous plan.
    linearization: Vec<[f64; 3]>,
    /// Each neighbour's measured position and plan, in the same order.
    neighbour_positions: Vec<[f64; 3]>,
    neighbour_plans: Vec<Vec<[f64; 3]>>,
    /// Obstacles as (centre, radius).
    obstacles: Vec<([f64; 3], f64)>,
    /// Planner step Δt [s] and horizon N.
    dt_s: f64,
    horizon: usize,
}

impl PyTermContext {
    fn snapshot(ctx: &TermContext<'_>) -> Self {
        let n = ctx.params.horizon;
        let (role, slot_offset) = match ctx.role {
            PlannerRole::Leader => ("leader".to_string(), None),
            PlannerRole::Follower { offset } => ("follower".to_string(), Some(offset.to_array())),
        };
        Self {
            me: ctx.me,
            role,
            slot_offset,
            position: ctx.position.to_array(),
            velocity: ctx.velocity.to_array(),
            reference: xyz(ctx.reference),
            leader_plan: xyz(ctx.leader_plan),
            linearization: xyz(ctx.linearization),
            neighbour_positions: ctx
                .neighbours
                .iter()
                .map(|&j| ctx.board.entries[j].position.to_array())
                .collect(),
            neighbour_plans: (0..ctx.neighbours.len())
                .map(|k| xyz(&ctx.neighbour_plans[k * n..(k + 1) * n]))
                .collect(),
            obstacles: ctx
                .obstacles
                .iter()
                .map(|o| (o.center.to_array(), o.radius))
                .collect(),
            dt_s: ctx.params.dt_s,
            horizon: n,
        }
    }
}

/// The vehicle's QP, for the length of one `add_to` call.
#[pyclass(name = "QpBuilder", module = "quadswarm", frozen)]
pub struct PyQp {
    /// The builder's address, only dereferenced while `valid` is set (during the call, on
    /// the thread that made the call, under the GIL).
    ptr: usize,
    valid: Arc<AtomicBool>,
    horizon: usize,
}

impl PyQp {
    #[expect(
        unsafe_code,
        reason = "the builder behind the address, during the call that lent it"
    )]
    fn with<R>(&self, s: usize, f: impl FnOnce(&mut QpBuilder) -> R) -> PyResult<R> {
        if !self.valid.load(Ordering::SeqCst) {
            return Err(PyRuntimeError::new_err(
                "this QpBuilder belongs to a finished add_to call; do not keep it",
            ));
        }
        if !(1..=self.horizon).contains(&s) {
            return Err(crate::bad(format!(
                "s must be in 1..={}, got {s}",
                self.horizon
            )));
        }
        // SAFETY: `valid` is set only while the `add_to` call that owns the exclusive borrow
        // of this builder runs; Python code runs under the GIL on that same call stack, and
        // `frozen` methods take `&self`, so no second mutable path exists meanwhile.
        Ok(f(unsafe { &mut *(self.ptr as *mut QpBuilder) }))
    }
}

#[pymethods]
impl PyQp {
    /// Horizon N: steps s run from 1 to N.
    fn horizon(&self) -> usize {
        self.horizon
    }

    /// Adds `gradᵀ q(s)` to the cost.
    fn add_linear(&self, quantity: &str, s: usize, grad: Vec<f64>) -> PyResult<()> {
        let (q, g) = (self::quantity(quantity)?, vec3(grad, "grad")?);
        self.with(s, |b| b.add_linear(q, s, g))
    }

    /// Adds `weight·‖q(s) − target‖²` to the cost.
    fn add_tracking(
        &self,
        quantity: &str,
        s: usize,
        weight: f64,
        target: Vec<f64>,
    ) -> PyResult<()> {
        let (q, t) = (self::quantity(quantity)?, vec3(target, "target")?);
        finite(weight, "weight")?;
        self.with(s, |b| b.add_tracking(q, s, weight, t))
    }

    /// Adds the row `dirᵀ q(s) ≥ bound`, hard or soft at the planner's slack price.
    #[pyo3(signature = (quantity, s, dir, bound, soft=true))]
    fn add_lower_bound(
        &self,
        quantity: &str,
        s: usize,
        dir: Vec<f64>,
        bound: f64,
        soft: bool,
    ) -> PyResult<()> {
        let (q, d) = (self::quantity(quantity)?, vec3(dir, "dir")?);
        finite(bound, "bound")?;
        self.with(s, |b| b.add_lower_bound(q, s, d, bound, soft))
    }

    /// Adds the row `dirᵀ q(s) ≤ bound`.
    #[pyo3(signature = (quantity, s, dir, bound, soft=true))]
    fn add_upper_bound(
        &self,
        quantity: &str,
        s: usize,
        dir: Vec<f64>,
        bound: f64,
        soft: bool,
    ) -> PyResult<()> {
        let (q, d) = (self::quantity(quantity)?, vec3(dir, "dir")?);
        finite(bound, "bound")?;
        self.with(s, |b| b.add_upper_bound(q, s, d, bound, soft))
    }

    /// Adds the soft row `dirᵀ q(s) ≥ bound` whose violation σ costs `price·σ + ½σ²`.
    fn add_soft_lower_bound(
        &self,
        quantity: &str,
        s: usize,
        dir: Vec<f64>,
        bound: f64,
        price: f64,
    ) -> PyResult<()> {
        let (q, d) = (self::quantity(quantity)?, vec3(dir, "dir")?);
        finite(bound, "bound")?;
        finite(price, "price")?;
        self.with(s, |b| b.add_soft_lower_bound(q, s, d, bound, price))
    }
}

fn finite(v: f64, what: &str) -> PyResult<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(crate::bad(format!(
            "{what} must be a finite number, got {v}"
        )))
    }
}

/// A Python object as a planner term. The first exception it raises is kept and raised by
/// the simulation's next `step`; the term adds nothing on the ticks it fails.
pub struct PyTerm {
    name: String,
    obj: Py<PyAny>,
    /// The first exception and how many calls failed.
    pub error: Arc<Mutex<(Option<PyErr>, u64)>>,
}

impl PyTerm {
    /// Checks the object's `name` and `add_to`.
    pub fn new(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        let name: String = obj
            .getattr("name")
            .and_then(|n| n.extract())
            .map_err(|_| crate::bad("a planner term needs a `name` attribute (a string)"))?;
        if !obj.getattr("add_to").is_ok_and(|f| f.is_callable()) {
            return Err(crate::bad(format!(
                "planner term {name:?} needs a method add_to(ctx, qp)"
            )));
        }
        Ok(Self {
            name,
            obj: obj.clone().unbind(),
            error: Arc::new(Mutex::new((None, 0))),
        })
    }
}

impl PlannerTerm for PyTerm {
    fn name(&self) -> &str {
        &self.name
    }

    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        let horizon = qp.horizon();
        let ptr = qp as *mut QpBuilder as usize;
        let valid = Arc::new(AtomicBool::new(true));
        Python::attach(|py| {
            let call = || -> PyResult<()> {
                let c = Bound::new(py, PyTermContext::snapshot(ctx))?;
                let q = Bound::new(
                    py,
                    PyQp {
                        ptr,
                        valid: valid.clone(),
                        horizon,
                    },
                )?;
                self.obj.call_method1(py, "add_to", (c, q))?;
                Ok(())
            };
            let result = call();
            valid.store(false, Ordering::SeqCst);
            if let Err(e) = result {
                let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
                slot.1 += 1;
                slot.0.get_or_insert(e);
            }
        });
    }
}
