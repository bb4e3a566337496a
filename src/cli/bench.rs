//! `quadswarm bench`: the speed cases, the scaling cases (one child process each, so peak RSS
//! is per case), the dense-swarm suite.

use std::path::PathBuf;
use std::process::ExitCode;

use quadswarm::bench;

use super::args;
use super::error::bad_input;

/// Options of `bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Simulated seconds per case.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = args::duration_s)]
    pub duration_s: f64,
    /// Vehicle counts of the lower-layer-only cases.
    #[arg(long, value_delimiter = ',', default_value = "3,50")]
    pub vehicles: Vec<usize>,
    /// Also run the paper scenario files (both formulations), from this folder.
    #[arg(long, value_name = "DIR")]
    pub paper: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = args::threads)]
    pub threads: Option<usize>,
    /// Full-stack scaling cases (vehicle counts), each in its own process so peak RSS is
    /// per case; replaces the lower-layer and paper cases.
    #[arg(long, value_delimiter = ',')]
    pub scaling: Vec<usize>,
    /// Internal: run one scaling case in this process and print it as JSON.
    #[arg(long, hide = true)]
    pub case: Option<usize>,
    /// Runs of each scaling case; the table shows the median run and the RTF range.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Vehicle counts from which the cheap stages, the lower-layer MPCs and the planner run
    /// in parallel, as CHEAP,MPC[,PLANNER] (default: the measured thresholds, 24,24,8).
    #[arg(long, value_delimiter = ',', value_name = "CHEAP,MPC[,PLANNER]")]
    pub parallel_min: Vec<usize>,
    /// Print the scaling scenario for this many vehicles as TOML and exit.
    #[arg(long, value_name = "N")]
    pub write_scenario: Option<usize>,
    #[command(flatten)]
    pub dense: super::dense::DenseArgs,
}

/// `--parallel-min CHEAP,MPC[,PLANNER]` (none: the defaults).
fn parse_parallel_min(v: &[usize]) -> Result<Option<quadswarm::resources::Parallelism>, String> {
    let planner = quadswarm::resources::PLANNER_MIN;
    let (cheap_min, mpc_min, planner_min) = match *v {
        [] => return Ok(None),
        [cheap, mpc] => (cheap, mpc, planner),
        [cheap, mpc, planner] => (cheap, mpc, planner),
        _ => (0, 0, 0),
    };
    if cheap_min == 0 || mpc_min == 0 || planner_min == 0 {
        return Err(format!(
            "--parallel-min must be two or three vehicle counts of at least 1 (CHEAP,MPC[,PLANNER]), got {v:?}"
        ));
    }
    Ok(Some(quadswarm::resources::Parallelism {
        cheap_min,
        mpc_min,
        planner_min,
    }))
}

/// Runs `bench`.
pub fn bench(args: BenchArgs) -> ExitCode {
    let BenchArgs {
        duration_s,
        vehicles,
        paper,
        threads,
        scaling,
        case,
        repeat,
        write_scenario,
        dense,
        parallel_min,
    } = args;
    let parallelism = match parse_parallel_min(&parallel_min) {
        Ok(p) => p,
        Err(msg) => return bad_input(msg),
    };
    if dense.dense {
        return super::dense::dense(&dense, threads);
    }
    if let Some(n) = write_scenario {
        if n == 0 || n > 100_000 {
            return bad_input(format!(
                "--write-scenario must be between 1 and 100000, got {n}"
            ));
        }
        print!("{}", bench::swarm_scenario_toml(n, duration_s));
        return ExitCode::SUCCESS;
    }
    if let Some(bad) = scaling
        .iter()
        .chain(case.iter())
        .find(|n| **n == 0 || **n > 100_000)
    {
        return bad_input(format!(
            "--scaling must list vehicle counts between 1 and 100000, got {bad}"
        ));
    }
    if let Some(n) = case {
        return match bench::scaling_case(n, duration_s, threads, parallelism) {
            Ok(row) => {
                println!("{}", serde_json::to_string(&row).expect("row serialises"));
                ExitCode::SUCCESS
            }
            Err(e) => bad_input(e),
        };
    }
    if !scaling.is_empty() {
        if repeat == 0 || repeat > 100 {
            return bad_input(format!("--repeat must be between 1 and 100, got {repeat}"));
        }
        return run_scaling(&scaling, duration_s, threads, repeat, &parallel_min);
    }
    if let Some(bad) = vehicles.iter().find(|n| **n == 0 || **n > 100_000) {
        return bad_input(format!(
            "--vehicles must be between 1 and 100000, got {bad}"
        ));
    }
    match bench::run(&bench::BenchOptions {
        duration_s,
        vehicles,
        paper_dir: paper,
        threads,
    }) {
        Ok(report) => {
            println!("{report}");
            ExitCode::SUCCESS
        }
        Err(e) => bad_input(e),
    }
}

/// Runs each scaling case in a child process (peak RSS per case) and prints the table.
fn run_scaling(
    counts: &[usize],
    duration_s: f64,
    threads: Option<usize>,
    repeat: usize,
    parallel_min: &[usize],
) -> ExitCode {
    let Ok(exe) = std::env::current_exe() else {
        eprintln!("error: cannot find this executable to run the cases");
        return ExitCode::from(1);
    };
    let mut rows = Vec::new();
    let mut ranges = Vec::new();
    for n in counts {
        let mut runs: Vec<bench::ScalingRow> = Vec::new();
        for _ in 0..repeat {
            let mut cmd = std::process::Command::new(&exe);
            cmd.args([
                "bench",
                "--case",
                &n.to_string(),
                "--duration-s",
                &duration_s.to_string(),
            ]);
            if let Some(t) = threads {
                cmd.args(["--threads", &t.to_string()]);
            }
            if !parallel_min.is_empty() {
                let list: Vec<String> = parallel_min.iter().map(|n| n.to_string()).collect();
                cmd.args(["--parallel-min", &list.join(",")]);
            }
            eprintln!("running {n} vehicles for {duration_s} s ...");
            let out = match cmd.output() {
                Ok(o) if o.status.success() => o,
                Ok(o) => {
                    eprintln!(
                        "error: case {n} failed: {}",
                        String::from_utf8_lossy(&o.stderr)
                    );
                    return ExitCode::from(1);
                }
                Err(e) => {
                    eprintln!("error: case {n}: {e}");
                    return ExitCode::from(1);
                }
            };
            match serde_json::from_slice::<bench::ScalingRow>(&out.stdout) {
                Ok(row) => runs.push(row),
                Err(e) => {
                    eprintln!("error: case {n} printed no result: {e}");
                    return ExitCode::from(1);
                }
            }
        }
        runs.sort_by(|a, b| a.wall_time_s.total_cmp(&b.wall_time_s));
        ranges.push((
            *n,
            runs.last().map_or(0.0, |r| r.real_time_factor),
            runs.first().map_or(0.0, |r| r.real_time_factor),
        ));
        rows.push(runs.swap_remove(runs.len() / 2));
    }
    println!("{}", bench::scaling_table(&rows));
    println!("Median of {repeat} runs per row. Real-time factor range over the runs:");
    for (n, lo, hi) in ranges {
        println!("- {n} vehicles: {lo:.1} to {hi:.1}");
    }
    ExitCode::SUCCESS
}
