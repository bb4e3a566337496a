//! `quadswarm sweep`: rows are written and flushed as runs finish, so a sweep stopped by a
//! signal (SIGTERM from a cluster, Ctrl-C) keeps every finished row, ends on a complete row,
//! and `--resume` carries on where it stopped.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use quadswarm::sweep::*;

use super::error::bad_input;

/// The sweep's command-line options.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Seeds, A..B inclusive (each also perturbs starts by `sim.perturbation_m`).
    #[arg(long, default_value = "0")]
    seeds: String,
    /// A swept key and its values, e.g. planner.max_speed_mps=1,2,3 (repeatable).
    #[arg(long = "set", value_name = "KEY=V1,V2,..")]
    sets: Vec<String>,
    /// The CSV file ("-" for standard output).
    #[arg(long, default_value = "-")]
    out: String,
    /// Parallel runs (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only the K-th of N disjoint slices (1-based), for a cluster.
    #[arg(long, default_value = "1/1")]
    shard: String,
    /// Leave out the header line (for shards after the first).
    #[arg(long)]
    no_header: bool,
    /// Keep the rows already in --out (an earlier sweep that was stopped) and run only the
    /// missing indices, appending their rows.
    #[arg(long)]
    resume: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn spec(a: &SweepArgs) -> Result<SweepSpec, String> {
    let seeds = parse_seeds(&a.seeds)?;
    let sets = a
        .sets
        .iter()
        .map(|s| parse_set(s))
        .collect::<Result<Vec<_>, _>>()?;
    let shard = parse_shard(&a.shard)?;
    if let Some(j) = a.jobs.filter(|j| *j == 0 || *j > 1024) {
        return Err(format!("--jobs must be between 1 and 1024, got {j}"));
    }
    if a.resume && a.out == "-" {
        return Err("--resume needs --out FILE (the CSV to continue), got --out -".into());
    }
    Ok(SweepSpec { seeds, sets, shard })
}

/// Opens the output: a fresh file (or standard output) with the header, or for `--resume`
/// the earlier file cut to its last complete row, with the indices it already holds.
fn open_out(
    a: &SweepArgs,
    header_line: &str,
) -> Result<
    (
        Box<dyn Write + Send>,
        std::collections::BTreeSet<usize>,
        bool,
    ),
    String,
> {
    let cannot = |e: std::io::Error| format!("cannot write {}: {e}", a.out);
    if a.out == "-" {
        return Ok((
            Box::new(std::io::stdout()),
            Default::default(),
            !a.no_header,
        ));
    }
    if a.resume
        && let Ok(text) = std::fs::read_to_string(&a.out)
    {
        let (done, complete) = completed_rows(&text, header_line)?;
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(&a.out)
            .map_err(cannot)?;
        file.set_len(complete as u64).map_err(cannot)?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&a.out)
            .map_err(cannot)?;
        return Ok((Box::new(file), done, complete == 0 && !a.no_header));
    }
    let file = std::fs::File::create(&a.out).map_err(cannot)?;
    Ok((Box::new(file), Default::default(), !a.no_header))
}

/// Runs the sweep command.
pub fn sweep(a: SweepArgs) -> ExitCode {
    let spec = match spec(&a) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    // The file itself must be good before anything is written.
    if let Err(e) = quadswarm::scenario::Scenario::load(&a.scenario).and_then(|s| s.validate()) {
        return bad_input(e);
    }
    let header_line = header(&spec);
    let (out, skip, write_header) = match open_out(&a, &header_line) {
        Ok(o) => o,
        Err(e) if e.starts_with("--resume") => return bad_input(e),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let todo = spec
        .runs()
        .iter()
        .filter(|r| !skip.contains(&r.index))
        .count();
    let bar = progress_bar(todo, a.quiet);
    let rows = Mutex::new(OrderedRows::new(out));
    let write_error: Mutex<Option<std::io::Error>> = Mutex::new(None);
    if write_header {
        let mut r = rows.lock().unwrap_or_else(|p| p.into_inner());
        if let Err(e) = r.header(&header_line) {
            eprintln!("error: cannot write {}: {e}", a.out);
            return ExitCode::from(1);
        }
    }
    let opts = SweepOptions {
        jobs,
        stop: Some(quadswarm::signals::install()),
        skip,
    };
    let result = run_sweep(&a.scenario, &spec, &opts, &|finished, done| {
        bar.set_position(done as u64);
        let mut rows = rows.lock().unwrap_or_else(|p| p.into_inner());
        if let Err(e) = rows.push(finished) {
            write_error
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .get_or_insert(e);
        }
    });
    bar.finish_and_clear();
    let interrupted = match result {
        Ok(i) => i,
        Err(e) => return bad_input(e),
    };
    let mut rows = rows.into_inner().unwrap_or_else(|p| p.into_inner());
    let flushed = rows.flush_all();
    if let Some(e) = write_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        eprintln!("error: cannot write {}: {e}", a.out);
        return ExitCode::from(1);
    }
    if let Err(e) = flushed {
        eprintln!("error: cannot write {}: {e}", a.out);
        return ExitCode::from(1);
    }
    if !a.quiet {
        eprintln!("{} runs, {} failed", rows.written, rows.failed);
    }
    stopped_or_done(interrupted, rows.written, todo)
}

/// The progress bar over `todo` runs (hidden when quiet or not on a terminal).
fn progress_bar(todo: usize, quiet: bool) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(todo as u64);
    if quiet || !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    } else {
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} runs, eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
    }
    bar
}

/// Success, or the signal's exit code with how far the sweep got.
fn stopped_or_done(interrupted: bool, written: usize, todo: usize) -> ExitCode {
    match quadswarm::signals::received().filter(|_| interrupted) {
        Some(sig) => {
            eprintln!(
                "stopped by {}: {} of {} runs finished and written; rerun with --resume to finish",
                quadswarm::signals::name(sig),
                written,
                todo
            );
            ExitCode::from(quadswarm::signals::exit_code(sig))
        }
        None => ExitCode::SUCCESS,
    }
}
