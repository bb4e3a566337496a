//! `quadswarm._quadswarm`: the engine for Python (pyo3). The pure-Python package
//! `quadswarm` (python/quadswarm/__init__.py) wraps it with numpy arrays and docs.
//!
//! The same engine as the command line, not a second one: scenarios are validated by
//! `quadswarm::scenario`, runs are `quadswarm::sim::Simulation`, sweeps are
//! `quadswarm::sweep::run_sweep`. The GIL is released while the engine steps.

use std::path::PathBuf;

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use quadswarm::prelude::*;
use quadswarm::recording::RecordOptions;
use quadswarm::scenario::validate::MAX_DURATION_S;

mod terms;

create_exception!(
    _quadswarm,
    ScenarioError,
    PyValueError,
    "A bad scenario, option or argument; the message names the key and the value."
);

fn bad(e: impl std::fmt::Display) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

/// A validated scenario.
#[pyclass(name = "Scenario", module = "quadswarm", frozen)]
struct PyScenario {
    inner: ValidScenario,
}

#[pymethods]
impl PyScenario {
    /// Parses and validates scenario text (TOML).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        let inner = Scenario::from_toml(text)
            .and_then(|s| s.validate())
            .map_err(bad)?;
        Ok(Self { inner })
    }

    /// The scenario's name ("unnamed" when it has none).
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Vehicles in all formations.
    #[getter]
    fn vehicles(&self) -> usize {
        self.inner.formations.iter().map(|f| f.offsets.len()).sum()
    }

    /// Simulated time [s].
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s
    }

    /// The scenario as TOML (defaults filled in).
    fn to_toml(&self) -> PyResult<String> {
        toml_text(&self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, vehicles={}, duration_s={})",
            self.name(),
            self.vehicles(),
            self.duration_s()
        )
    }
}

fn toml_text(v: &ValidScenario) -> PyResult<String> {
    toml::to_string(v.source()).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Loads and validates a scenario file.
#[pyfunction]
fn load(path: PathBuf) -> PyResult<PyScenario> {
    let inner = Scenario::load(&path)
        .and_then(|s| s.validate())
        .map_err(bad)?;
    Ok(PyScenario { inner })
}

fn check_options(duration_s: Option<f64>, threads: Option<usize>) -> PyResult<()> {
    if let Some(d) = duration_s
        && !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S)
    {
        return Err(bad(format!(
            "duration_s must be a number in (0, {MAX_DURATION_S}], got {d}"
        )));
    }
    if let Some(t) = threads
        && (t == 0 || t > 1024)
    {
        return Err(bad(format!("threads must be between 1 and 1024, got {t}")));
    }
    Ok(())
}

/// The engine stepping one scenario; one per Python object, used from the thread that made
/// it (the ECS world is not shared between Python threads).
#[pyclass(name = "Simulation", module = "quadswarm", unsendable, subclass)]
struct PySimulation {
    sim: Simulation,
    dt: f64,
    /// The error slots of the Python terms added with `add_term`.
    py_terms: Vec<std::sync::Arc<std::sync::Mutex<(Option<PyErr>, u64)>>>,
}

/// Lets the engine step with the GIL released. The closure runs on the calling thread;
/// only the `Send` bound of `detach` is asserted, nothing crosses threads.
struct OnThisThread<'a>(&'a mut Simulation);
#[expect(
    unsafe_code,
    reason = "pyo3's detach asks for Send; nothing crosses threads"
)]
// SAFETY: `Python::detach` runs its closure synchronously on the current thread, so the
// simulation is never touched by another thread; the object is `unsendable` besides.
unsafe impl Send for OnThisThread<'_> {}

impl OnThisThread<'_> {
    fn steps(self, n: u64) {
        self.0.step_n(n);
    }
}

/// Steps in chunks so that Ctrl-C (KeyboardInterrupt) is seen between them.
const CHUNK_TICKS: u64 = 500;

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (scenario, threads=None, duration_s=None))]
    fn new(
        scenario: &PyScenario,
        threads: Option<usize>,
        duration_s: Option<f64>,
    ) -> PyResult<Self> {
        check_options(duration_s, threads)?;
        let sim = Simulation::new(
            &scenario.inner,
            &SimOptions {
                duration_s,
                threads,
                ..Default::default()
            },
        )
        .map_err(bad)?;
        Ok(Self {
            dt: scenario.inner.dt_s,
            sim,
            py_terms: Vec::new(),
        })
    }

    /// Adds a planner term written in Python (an object with `name` and `add_to(ctx, qp)`),
    /// after the scenario's terms; before the first step.
    fn add_term(&mut self, term: &Bound<'_, PyAny>) -> PyResult<()> {
        if self.sim.tick() > 0 {
            return Err(bad("planner terms must be added before the first step"));
        }
        let t = terms::PyTerm::new(term)?;
        self.py_terms.push(t.error.clone());
        self.sim
            .app_mut()
            .world_mut()
            .resource_mut::<quadswarm::resources::PlannerTerms>()
            .0
            .push(Box::new(t));
        Ok(())
    }

    /// Advances `n` base ticks (default 1), stopping at the end of the run.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut left = n.min(self.sim.total_ticks().saturating_sub(self.sim.tick()));
        while left > 0 {
            let k = left.min(CHUNK_TICKS);
            let sim = OnThisThread(&mut self.sim);
            py.detach(move || sim.steps(k));
            left -= k;
            self.raise_term_error()?;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Runs to the end.
    fn run(&mut self, py: Python<'_>) -> PyResult<()> {
        let n = self.sim.total_ticks().saturating_sub(self.sim.tick());
        self.step(py, n)
    }

    /// Simulated time [s].
    #[getter]
    fn time_s(&self) -> f64 {
        self.sim.tick() as f64 * self.dt
    }

    /// Whether the run reached its end.
    #[getter]
    fn done(&self) -> bool {
        self.sim.tick() >= self.sim.total_ticks()
    }

    /// Base ticks done.
    #[getter]
    fn tick(&self) -> u64 {
        self.sim.tick()
    }

    /// Vehicle ids in the order of `states()` and `plans()`.
    fn vehicle_ids(&mut self) -> Vec<u32> {
        self.rows().into_iter().map(|r| r.0).collect()
    }

    /// Every vehicle's state, flat (N × 12): x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r.
    fn _states(&mut self) -> Vec<f64> {
        let mut out = Vec::new();
        for (_, s, _) in self.rows() {
            for v in [s.position, s.velocity, s.attitude, s.rates] {
                out.extend(v.to_array());
            }
        }
        out
    }

    /// Every vehicle's planned positions, flat (N × horizon × 3; NaN for a vehicle with no
    /// plan), and the horizon.
    fn _plans(&mut self) -> (Vec<f64>, usize) {
        let n = self.sim.scenario().planner.horizon;
        let mut out = Vec::new();
        for (_, _, plan) in self.rows() {
            match plan.filter(|p| p.len() == n) {
                Some(p) => out.extend(p.iter().flat_map(|v| v.to_array())),
                None => out.extend(std::iter::repeat_n(f64::NAN, 3 * n)),
            }
        }
        (out, n)
    }

    /// The summary so far, as the JSON text `quadswarm run --summary` writes.
    fn _summary_json(&mut self) -> PyResult<String> {
        serde_json::to_string(&self.sim.summary())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
}

type VehicleRow = (
    u32,
    quadswarm::mpc::quadrotor::QuadState,
    Option<Vec<glam::DVec3>>,
);

impl PySimulation {
    /// Raises the first exception a Python term raised (once).
    fn raise_term_error(&self) -> PyResult<()> {
        for slot in &self.py_terms {
            let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(e) = s.0.take() {
                return Err(e);
            }
        }
        Ok(())
    }

    fn rows(&mut self) -> Vec<VehicleRow> {
        let world = self.sim.app_mut().world_mut();
        let mut q = world.query::<(&VehicleId, &RigidBody, Option<&Plan>)>();
        let mut rows: Vec<VehicleRow> = q
            .iter(world)
            .map(|(id, b, p)| {
                (
                    id.0,
                    b.0,
                    p.filter(|p| p.tick.is_some()).map(|p| p.positions.clone()),
                )
            })
            .collect();
        rows.sort_unstable_by_key(|r| r.0);
        rows
    }
}

/// Runs a scenario to its end (recordings written as on the command line) and returns the
/// summary's JSON text.
#[pyfunction]
#[pyo3(signature = (scenario, duration_s=None, threads=None, rrd=None, mcap=None))]
fn _run(
    py: Python<'_>,
    scenario: &PyScenario,
    duration_s: Option<f64>,
    threads: Option<usize>,
    rrd: Option<PathBuf>,
    mcap: Option<PathBuf>,
) -> PyResult<String> {
    let mut sim = PySimulation::new(scenario, threads, duration_s)?;
    let options = RecordOptions {
        rrd,
        mcap,
        ..Default::default()
    };
    sim.sim.record(&options).map_err(|e| match e {
        quadswarm::recording::RecordError::Option(_) => bad(e),
        other => PyRuntimeError::new_err(other.to_string()),
    })?;
    let stepped = sim.run(py);
    // Finish the recordings on every path, an interrupted run included.
    let (summary, errors) = sim.sim.finish();
    stepped?;
    if let Some(e) = errors.first() {
        return Err(PyRuntimeError::new_err(format!("recording: {e}")));
    }
    serde_json::to_string(&summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Runs a sweep; returns the header and every row's fields (strings, as in the CSV), in
/// index order.
#[pyfunction]
#[pyo3(signature = (path, seeds, sets, jobs=None))]
fn _sweep(
    py: Python<'_>,
    path: PathBuf,
    seeds: (u64, u64),
    sets: Vec<(String, Vec<String>)>,
    jobs: Option<usize>,
) -> PyResult<(Vec<String>, Vec<Vec<String>>)> {
    use quadswarm::sweep::*;
    if seeds.0 > seeds.1 {
        return Err(bad(format!(
            "seeds must be increasing, got {}..{}",
            seeds.0, seeds.1
        )));
    }
    if let Some(j) = jobs.filter(|j| *j == 0 || *j > 1024) {
        return Err(bad(format!("jobs must be between 1 and 1024, got {j}")));
    }
    let sets = sets
        .into_iter()
        .map(|(key, values)| {
            if values.is_empty() {
                Err(bad(format!("set[{key:?}] needs at least one value")))
            } else {
                Ok(SetSpec { key, values })
            }
        })
        .collect::<PyResult<Vec<_>>>()?;
    let spec = SweepSpec {
        seeds,
        sets,
        shard: (1, 1),
    };
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let header = header_fields(&spec);
    let rows = std::sync::Mutex::new(Vec::new());
    let opts = SweepOptions {
        jobs,
        stop: None,
        skip: Default::default(),
    };
    let result = py.detach(|| {
        run_sweep(&path, &spec, &opts, &|(_, run, result), _| {
            rows.lock()
                .unwrap_or_else(|p| p.into_inner())
                .push((run.index, row_fields(&run, &result)));
        })
    });
    result.map_err(bad)?;
    let mut rows = rows.into_inner().unwrap_or_else(|p| p.into_inner());
    rows.sort_by_key(|r| r.0);
    Ok((header, rows.into_iter().map(|r| r.1).collect()))
}

#[pymodule]
fn _quadswarm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<terms::PyTermContext>()?;
    m.add_class::<terms::PyQp>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    m.add_function(wrap_pyfunction!(_sweep, m)?)?;
    Ok(())
}
