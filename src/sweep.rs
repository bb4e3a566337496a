//! Seed and parameter sweeps: every combination of seeds and `--set key=v1,v2,..` values runs
//! as its own simulation, in parallel over `jobs` worker threads; each run becomes one CSV row
//! (its error, if it failed). `--shard K/N` takes every N-th combination from the K-th, so N
//! machines share one sweep and their rows together are the single-machine table.

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::scenario::{Scenario, ScenarioError};
use crate::sim::{SimOptions, Simulation};
use crate::summary::Summary;

/// One `--set key=v1,v2,...`.
#[derive(Debug, Clone, PartialEq)]
pub struct SetSpec {
    /// Dotted key path, e.g. `planner.max_speed_mps`.
    pub key: String,
    /// The values, as TOML literals.
    pub values: Vec<String>,
}

/// What to sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// Seeds, inclusive range.
    pub seeds: (u64, u64),
    /// Parameter axes.
    pub sets: Vec<SetSpec>,
    /// Shard (1-based index, count).
    pub shard: (usize, usize),
}

/// Parses `A..B` (inclusive) or a single seed.
pub fn parse_seeds(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("--seeds must be A..B (inclusive) or one seed, got {s:?}");
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (
            a.trim().parse::<u64>().map_err(|_| bad())?,
            b.trim().parse::<u64>().map_err(|_| bad())?,
        ),
        None => {
            let v = s.trim().parse::<u64>().map_err(|_| bad())?;
            (v, v)
        }
    };
    if a > b || b - a >= 1_000_000 {
        return Err(format!(
            "--seeds must run low..high over at most 1000000 seeds, got {s:?}"
        ));
    }
    Ok((a, b))
}

/// Parses `key=v1,v2,...`.
pub fn parse_set(s: &str) -> Result<SetSpec, String> {
    let Some((key, values)) = s.split_once('=') else {
        return Err(format!("--set must be key=v1,v2,..., got {s:?}"));
    };
    let values: Vec<String> = values
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
    if key.trim().is_empty() || values.is_empty() {
        return Err(format!("--set must be key=v1,v2,..., got {s:?}"));
    }
    Ok(SetSpec {
        key: key.trim().to_string(),
        values,
    })
}

/// Parses `K/N` (1 ≤ K ≤ N).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard must be K/N with 1 <= K <= N, got {s:?}");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n) = (
        k.trim().parse::<usize>().map_err(|_| bad())?,
        n.trim().parse::<usize>().map_err(|_| bad())?,
    );
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// One combination: its index in the full sweep, its seed and its set values.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Index in the unsharded sweep.
    pub index: usize,
    /// Seed.
    pub seed: u64,
    /// One value per `--set`, in order.
    pub values: Vec<String>,
}

impl SweepSpec {
    /// The combinations this shard runs, in index order (seeds vary fastest).
    pub fn runs(&self) -> Vec<Run> {
        let n_seeds = (self.seeds.1 - self.seeds.0 + 1) as usize;
        let total = self
            .sets
            .iter()
            .fold(n_seeds, |acc, s| acc.saturating_mul(s.values.len()));
        let (k, n) = self.shard;
        (0..total)
            .filter(|i| i % n == k - 1)
            .map(|index| {
                let mut rest = index / n_seeds;
                let seed = self.seeds.0 + (index % n_seeds) as u64;
                let values = self
                    .sets
                    .iter()
                    .map(|s| {
                        let v = s.values[rest % s.values.len()].clone();
                        rest /= s.values.len();
                        v
                    })
                    .collect();
                Run {
                    index,
                    seed,
                    values,
                }
            })
            .collect()
    }
}

fn set_key(table: &mut toml::Table, key: &str, literal: &str) -> Result<(), String> {
    let value: toml::Value = match format!("v = {literal}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed above"),
        Err(_) => toml::Value::String(literal.to_string()),
    };
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts
        .pop()
        .ok_or_else(|| format!("--set key {key:?} is empty"))?;
    let mut t = table;
    for p in parts {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("--set {key}: {p} is not a table"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// Builds one run's scenario from the file text: seed and set values applied, validated.
pub fn run_scenario(
    text: &str,
    spec: &SweepSpec,
    run: &Run,
) -> Result<crate::scenario::ValidScenario, String> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
    set_key(&mut table, "sim.seed", &run.seed.to_string())?;
    for (s, v) in spec.sets.iter().zip(&run.values) {
        set_key(&mut table, &s.key, v)?;
    }
    let text = toml::to_string(&table).map_err(|e| e.to_string())?;
    Scenario::from_toml(&text)
        .and_then(|s| s.validate())
        .map_err(|e| e.to_string())
}

/// The CSV columns after the run's own.
pub const SUMMARY_COLUMNS: [&str; 19] = [
    "vehicles",
    "sim_time_s",
    "wall_time_s",
    "real_time_factor",
    "collisions_vehicle_vehicle",
    "collisions_vehicle_obstacle",
    "min_vehicle_distance_m",
    "min_obstacle_clearance_m",
    "formation_error_rms_m",
    "formation_error_free_rms_m",
    "formation_error_max_m",
    "goal_error_max_m",
    "goal_reached",
    "time_to_goal_s",
    "max_tilt_deg",
    "nonfinite_states",
    "planner_solves",
    "planner_failures",
    "planner_fallbacks",
];

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}

/// The CSV header.
pub fn header(spec: &SweepSpec) -> String {
    header_fields(spec)
        .iter()
        .map(|c| csv_field(c))
        .collect::<Vec<_>>()
        .join(",")
}

/// The column names, unquoted.
pub fn header_fields(spec: &SweepSpec) -> Vec<String> {
    let mut cols = vec!["index".to_string(), "seed".into()];
    cols.extend(spec.sets.iter().map(|s| s.key.clone()));
    cols.push("status".into());
    cols.push("error".into());
    cols.extend(SUMMARY_COLUMNS.iter().map(|c| c.to_string()));
    cols
}

/// One CSV row.
pub fn row(run: &Run, result: &Result<Summary, String>) -> String {
    row_fields(run, result)
        .iter()
        .map(|c| csv_field(c))
        .collect::<Vec<_>>()
        .join(",")
}

/// One row's fields, unquoted (the Python package turns them into a dict).
pub fn row_fields(run: &Run, result: &Result<Summary, String>) -> Vec<String> {
    let mut cols = vec![run.index.to_string(), run.seed.to_string()];
    cols.extend(run.values.iter().cloned());
    match result {
        Err(e) => {
            cols.push("error".into());
            cols.push(e.clone());
            cols.extend(std::iter::repeat_n(String::new(), SUMMARY_COLUMNS.len()));
        }
        Ok(s) => {
            cols.push("ok".into());
            cols.push(String::new());
            cols.extend([
                s.vehicles.to_string(),
                s.sim_time_s.to_string(),
                s.wall_time_s.to_string(),
                s.real_time_factor.to_string(),
                s.collisions.vehicle_vehicle.to_string(),
                s.collisions.vehicle_obstacle.to_string(),
                opt(s.min_vehicle_distance_m),
                opt(s.min_obstacle_clearance_m),
                s.formation_error_rms_m.to_string(),
                s.formation_error_free_rms_m.to_string(),
                s.formation_error_max_m.to_string(),
                s.goal_error_max_m.to_string(),
                s.goal_reached.to_string(),
                opt(s.time_to_goal_s),
                s.max_tilt_deg.to_string(),
                s.nonfinite_states.to_string(),
                s.planner.solves.to_string(),
                s.planner.failures.to_string(),
                s.planner.fallbacks.to_string(),
            ]);
        }
    }
    cols
}

/// How a sweep runs: worker threads, the stop flag it polls, indices already done.
#[derive(Debug, Default)]
pub struct SweepOptions<'a> {
    /// Parallel runs (each simulation single-threaded); 0 counts as 1.
    pub jobs: usize,
    /// Set by a stop signal: runs in flight stop at their next tick and leave no row, no
    /// new run starts.
    pub stop: Option<&'a AtomicBool>,
    /// Indices to skip (rows already in the output of an earlier, stopped sweep).
    pub skip: BTreeSet<usize>,
}

/// A finished run: its place in [`SweepSpec::runs`] (after skipping), the run and its result.
pub type FinishedRun = (usize, Run, Result<Summary, String>);

/// Runs every combination of this shard that `opts.skip` leaves, on `opts.jobs` threads, and
/// hands each finished run to `on_row` as soon as it ends (from the worker thread, one at a
/// time). Returns whether the sweep was stopped before every run finished.
pub fn run_sweep(
    path: &Path,
    spec: &SweepSpec,
    opts: &SweepOptions<'_>,
    on_row: &(dyn Fn(FinishedRun, usize) + Sync),
) -> Result<bool, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.display().to_string(),
        source,
    })?;
    // The file itself must be good; a bad swept value only fails its own rows.
    Scenario::from_toml(&text)?.validate()?;
    crate::sim::init_task_pool(Some(1));
    let runs: Vec<Run> = spec
        .runs()
        .into_iter()
        .filter(|r| !opts.skip.contains(&r.index))
        .collect();
    let stopped = || opts.stop.is_some_and(|s| s.load(Ordering::Relaxed));
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let report = Mutex::new(());
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1).min(runs.len().max(1)) {
            scope.spawn(|| {
                while !stopped() {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(run) = runs.get(i) else { break };
                    let result = run_scenario(&text, spec, run).and_then(|v| {
                        let mut sim = Simulation::new(
                            &v,
                            &SimOptions {
                                duration_s: None,
                                threads: Some(1),
                                ..Default::default()
                            },
                        )
                        .map_err(|e| e.to_string())?;
                        Ok((!sim.run(opts.stop, |_, _| {})).then(|| sim.finish().0))
                    });
                    // A run the stop cut short is not a row.
                    let result = match result {
                        Ok(None) => break,
                        Ok(Some(s)) => Ok(s),
                        Err(e) => Err(e),
                    };
                    let _guard = report.lock().unwrap_or_else(|p| p.into_inner());
                    let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
                    on_row((i, run.clone(), result), done);
                }
            });
        }
    });
    Ok(finished.load(Ordering::Relaxed) < runs.len())
}

/// Writes rows in run order as far as they are contiguous, holding back the few that finish
/// early; [`OrderedRows::flush_all`] writes those too (a stopped sweep keeps every finished
/// row). Each row is written whole and flushed, so the file always ends on a complete row.
#[derive(Debug)]
pub struct OrderedRows<W: std::io::Write> {
    out: W,
    next: usize,
    pending: std::collections::BTreeMap<usize, String>,
    /// Rows written.
    pub written: usize,
    /// Failed rows written.
    pub failed: usize,
}

impl<W: std::io::Write> OrderedRows<W> {
    /// Rows go to `out`.
    pub fn new(out: W) -> Self {
        Self {
            out,
            next: 0,
            pending: Default::default(),
            written: 0,
            failed: 0,
        }
    }

    /// Queues a finished run's row and writes whatever is now in order.
    pub fn push(&mut self, (pos, run, result): FinishedRun) -> std::io::Result<()> {
        self.failed += usize::from(result.is_err());
        self.pending.insert(pos, row(&run, &result) + "\n");
        while let Some(line) = self.pending.remove(&self.next) {
            self.write_line(&line)?;
            self.written += 1;
            self.next += 1;
        }
        Ok(())
    }

    /// Writes the held-back rows (a stopped sweep's out-of-order finishes).
    pub fn flush_all(&mut self) -> std::io::Result<()> {
        for (_, line) in std::mem::take(&mut self.pending) {
            self.write_line(&line)?;
            self.written += 1;
        }
        Ok(())
    }

    /// Writes the header line.
    pub fn header(&mut self, header: &str) -> std::io::Result<()> {
        self.write_line(&format!("{header}\n"))
    }

    /// Writes one line whole and flushes it.
    fn write_line(&mut self, line: &str) -> std::io::Result<()> {
        self.out.write_all(line.as_bytes())?;
        self.out.flush()
    }
}

/// For `--resume`: the indices of the complete rows of an earlier sweep's CSV, and the length
/// of its text up to the last complete line (a cut last line is dropped). The header, if any,
/// must equal `header`.
pub fn completed_rows(text: &str, header: &str) -> Result<(BTreeSet<usize>, usize), String> {
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let mut done = BTreeSet::new();
    for (n, line) in text[..complete].lines().enumerate() {
        if n == 0 && line.starts_with("index,") {
            if line != header {
                return Err(format!(
                    "--resume: the file's header differs from this sweep's ({line:?} vs {header:?})"
                ));
            }
            continue;
        }
        let first = line.split(',').next().unwrap_or("");
        let index = first.parse::<usize>().map_err(|_| {
            format!(
                "--resume: line {} does not start with a row index: {first:?}",
                n + 1
            )
        })?;
        done.insert(index);
    }
    Ok((done, complete))
}
