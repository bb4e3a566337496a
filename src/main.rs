//! The `quadswarm` command line: run, validate and benchmark scenarios.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
use quadswarm::prelude::*;

/// Cooperative formation flight of quadrotor swarms under hierarchical MPC.
#[derive(Parser, Debug)]
#[command(name = "quadswarm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario and print (or write) its summary.
    Run {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Override the simulated time [s].
        #[arg(long, allow_negative_numbers = true)]
        duration_s: Option<f64>,
        /// Write the JSON summary to PATH ("-" for standard output).
        #[arg(long, value_name = "PATH|-")]
        summary: Option<String>,
        /// No progress bar and no table.
        #[arg(long)]
        quiet: bool,
        /// Worker threads for the per-vehicle loops (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        #[command(flatten)]
        record: RecordArgs,
    },
    /// Run a scenario over seeds and parameter values in parallel; one CSV row per run.
    Sweep(cli::sweep::SweepArgs),
    /// Draw the figures (PNG and SVG) from an MCAP recording made with `run --mcap`, or the
    /// sweep summary from a CSV written by `sweep`.
    Plot {
        /// The recording (.mcap) or sweep table (.csv).
        recording: PathBuf,
        /// Folder for the figures (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Figure size in pixels.
        #[arg(long, value_name = "WxH", default_value = "1280x800")]
        figure_size: String,
        /// PNG only.
        #[arg(long)]
        no_svg: bool,
    },
    /// Check a scenario file and report the first problem.
    Validate {
        /// Scenario file (TOML).
        scenario: PathBuf,
    },
    /// Measure real-time factor and per-layer cost per vehicle.
    Bench(cli::bench::BenchArgs),
    /// Write a dense-swarm benchmark scenario (circle swap, random transitions, crossing).
    Generate(cli::generate::GenerateArgs),
}

/// Recording options of `run`.
#[derive(clap::Args, Debug)]
struct RecordArgs {
    /// Write a rerun recording (.rrd) to PATH.
    #[arg(long, value_name = "PATH")]
    rrd: Option<PathBuf>,
    /// Start a rerun viewer (if one is installed) and stream to it.
    #[arg(long)]
    spawn: bool,
    /// Stream to a running rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "ADDR")]
    connect: Option<String>,
    /// Write an MCAP file (protobuf, Foxglove schemas for the scene) to PATH.
    #[arg(long, value_name = "PATH")]
    mcap: Option<PathBuf>,
    /// Serve the run live to the Foxglove app (WebSocket) on ADDR [default: 127.0.0.1:8765;
    /// port 0: any free port]. Put it after the scenario, or write --foxglove=ADDR.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = quadswarm::recording::FOXGLOVE_DEFAULT_ADDR
    )]
    foxglove: Option<std::net::SocketAddr>,
    /// Pace the run to real time (for a live view); default: as fast as possible.
    #[arg(long)]
    realtime: bool,
    /// Samples per simulated second for the recordings.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 50.0,
        allow_negative_numbers = true
    )]
    record_hz: f64,
    /// Leave the obstacles' danger shells out of the recordings.
    #[arg(long)]
    no_danger_shells: bool,
    /// Write the figures (Figs. 3-5, formation error, solve times; PNG and SVG) into DIR when
    /// the run ends.
    #[arg(long, value_name = "DIR")]
    figures: Option<PathBuf>,
    /// Figure size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1280x800")]
    figure_size: String,
}

impl RecordArgs {
    fn options(&self) -> Result<quadswarm::recording::RecordOptions, String> {
        Ok(quadswarm::recording::RecordOptions {
            rrd: self.rrd.clone(),
            spawn: self.spawn,
            connect: self.connect.clone(),
            mcap: self.mcap.clone(),
            foxglove: self.foxglove,
            realtime: self.realtime,
            hz: self.record_hz,
            danger_shells: !self.no_danger_shells,
            figures: self.figures.clone(),
            figure_size: figure_size(&self.figure_size)?,
        })
    }
}

#[cfg(feature = "figures")]
fn figure_size(s: &str) -> Result<(u32, u32), String> {
    quadswarm::figures::parse_size(s)
}

#[cfg(not(feature = "figures"))]
fn figure_size(_: &str) -> Result<(u32, u32), String> {
    Ok((1280, 800))
}

/// `quadswarm plot`: the figures from an MCAP recording.
#[cfg(all(feature = "figures", feature = "mcap"))]
fn plot(recording: PathBuf, out: PathBuf, size: String, no_svg: bool) -> ExitCode {
    use quadswarm::figures;
    let size = match figures::parse_size(&size) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    let mut head = [0u8; 16];
    let n = match std::fs::File::open(&recording).and_then(|mut f| {
        use std::io::Read;
        f.read(&mut head)
    }) {
        Ok(n) => n,
        Err(e) => return bad_input(format!("{}: cannot read: {e}", recording.display())),
    };
    if let Err(e) = std::fs::create_dir_all(&out) {
        return bad_input(format!(
            "--out {}: cannot create the folder: {e}",
            out.display()
        ));
    }
    let opts = figures::FigureOptions { size, svg: !no_svg };
    if figures::looks_like_sweep(&head[..n]) {
        return plot_sweep(&recording, &out, &opts);
    }
    let read = match figures::read_mcap(&recording) {
        Ok(r) => r,
        Err(e) => return bad_input(e),
    };
    if let Some(why) = &read.truncated {
        eprintln!(
            "warning: {}: {why}; plotting what was read",
            recording.display()
        );
    }
    written(figures::render(&read.data, &out, &opts))
}

/// `quadswarm plot results.csv`: the sweep summary.
#[cfg(all(feature = "figures", feature = "mcap"))]
fn plot_sweep(
    csv: &std::path::Path,
    out: &std::path::Path,
    opts: &quadswarm::figures::FigureOptions,
) -> ExitCode {
    use quadswarm::figures;
    let text = match std::fs::read_to_string(csv) {
        Ok(t) => t,
        Err(e) => return bad_input(format!("{}: cannot read: {e}", csv.display())),
    };
    let table = match figures::parse_sweep(&text) {
        Ok(t) => t,
        Err(e) => return bad_input(format!("{}: {e}", csv.display())),
    };
    if table.cut_last_row {
        eprintln!(
            "warning: {}: the last line is cut short (a sweep still running?); left out",
            csv.display()
        );
    }
    let name = csv
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().to_string());
    written(figures::render_sweep(&table, &name, out, opts))
}

/// Prints the files written, or the error (exit 1).
#[cfg(all(feature = "figures", feature = "mcap"))]
fn written(r: Result<Vec<PathBuf>, quadswarm::figures::FigureError>) -> ExitCode {
    match r {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(not(all(feature = "figures", feature = "mcap")))]
fn plot(_: PathBuf, _: PathBuf, _: String, _: bool) -> ExitCode {
    bad_input("this build has no `plot` (built without the `figures` and `mcap` features)")
}

/// Bad input: the message names the field and the value.
fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(2)
}

fn load(path: &PathBuf) -> Result<ValidScenario, ScenarioError> {
    Scenario::load(path)?.validate()
}

fn check_duration(d: Option<f64>) -> Result<(), String> {
    match d {
        Some(v)
            if !(v.is_finite()
                && v > 0.0
                && v <= quadswarm::scenario::validate::MAX_DURATION_S) =>
        {
            Err(format!(
                "--duration-s must be a number in (0, {}], got {v}",
                quadswarm::scenario::validate::MAX_DURATION_S
            ))
        }
        _ => Ok(()),
    }
}

fn check_threads(t: Option<usize>) -> Result<(), String> {
    match t {
        Some(n) if n == 0 || n > 1024 => {
            Err(format!("--threads must be between 1 and 1024, got {n}"))
        }
        _ => Ok(()),
    }
}

fn run(
    path: PathBuf,
    duration_s: Option<f64>,
    summary: Option<String>,
    quiet: bool,
    threads: Option<usize>,
    record: RecordArgs,
) -> ExitCode {
    if let Err(e) = check_duration(duration_s).and(check_threads(threads)) {
        return bad_input(e);
    }
    let scenario = match load(&path) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    // SIGINT, SIGTERM and SIGHUP stop the run at the next tick (src/signals.rs).
    let stop = quadswarm::signals::install();
    let mut sim = match Simulation::new(
        &scenario,
        &SimOptions {
            duration_s,
            threads,
            ..Default::default()
        },
    ) {
        Ok(sim) => sim,
        Err(e) => return bad_input(e),
    };
    let options = match record.options() {
        Ok(o) => o,
        Err(e) => return bad_input(e),
    };
    if let Err(e) = sim.record(&options) {
        return match e {
            quadswarm::recording::RecordError::Option(_)
            | quadswarm::recording::RecordError::Live { .. } => bad_input(e),
            other => {
                eprintln!("error: {other}");
                ExitCode::from(1)
            }
        };
    }
    if let Some(addr) = sim.live_addr() {
        // Always printed: with port 0 it is how a client learns the port.
        eprintln!(
            "foxglove: live view on ws://{addr} (Foxglove app: Open connection, Foxglove WebSocket)"
        );
    }
    let show_bar = !quiet && std::io::stderr().is_terminal();
    let bar = indicatif::ProgressBar::new(sim.total_ticks());
    if show_bar {
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent:>3}% sim {msg} eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let dt = scenario.scenario.sim.dt_s;
    let started = std::time::Instant::now();
    let stopped = sim.run(Some(stop), |done, _| {
        // Show the bar only for runs that last more than ~2 s of wall time.
        if show_bar && started.elapsed().as_secs_f64() > 2.0 {
            bar.set_position(done);
            bar.set_message(format!("{:.1} s", done as f64 * dt));
        }
    });
    bar.finish_and_clear();
    if stopped {
        let by = quadswarm::signals::received().map_or("signal", quadswarm::signals::name);
        eprintln!(
            "interrupted ({by}) at t = {:.3} s; finishing the recordings; summary of the run so far:",
            sim.tick() as f64 * dt
        );
    }
    let (s, record_errors) = sim.finish();
    for e in &record_errors {
        eprintln!("error: recording: {e}");
    }
    if !quiet {
        eprint!("{}", s.table());
    }
    match summary.as_deref() {
        None => {}
        Some("-") => {
            let text = serde_json::to_string_pretty(&s).expect("summary serialises");
            let mut out = std::io::stdout().lock();
            if writeln!(out, "{text}").is_err() {
                return ExitCode::from(1);
            }
        }
        Some(file) => {
            let text = serde_json::to_string_pretty(&s).expect("summary serialises");
            if let Err(e) = std::fs::write(file, text + "\n") {
                eprintln!("error: cannot write summary to {file}: {e}");
                return ExitCode::from(1);
            }
        }
    }
    if s.nonfinite_states > 0 {
        eprintln!("error: the run produced non-finite states");
        return ExitCode::from(1);
    }
    let nonfinite = s.nonfinite_fields();
    if !nonfinite.is_empty() {
        eprintln!(
            "error: non-finite summary values (null in JSON): {}",
            nonfinite.join(", ")
        );
        return ExitCode::from(1);
    }
    if !record_errors.is_empty() {
        return ExitCode::from(1);
    }
    if stopped {
        interrupted_code()
    } else {
        ExitCode::SUCCESS
    }
}

/// 130 / 143 / 129 for a run stopped by SIGINT / SIGTERM / SIGHUP.
fn interrupted_code() -> ExitCode {
    ExitCode::from(quadswarm::signals::received().map_or(130, quadswarm::signals::exit_code))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            duration_s,
            summary,
            quiet,
            threads,
            record,
        } => run(scenario, duration_s, summary, quiet, threads, record),
        Command::Sweep(args) => cli::sweep::sweep(args),
        Command::Generate(args) => cli::generate::generate(args),
        Command::Plot {
            recording,
            out,
            figure_size,
            no_svg,
        } => plot(recording, out, figure_size, no_svg),
        Command::Validate { scenario } => match load(&scenario)
            .and_then(|v| Simulation::new(&v, &SimOptions::default()).map(|_| v))
        {
            Ok(v) => {
                let n: usize = v.formations.iter().map(|f| f.offsets.len()).sum();
                println!(
                    "{}: ok ({} vehicles, {} obstacles, {} ticks)",
                    scenario.display(),
                    n,
                    v.obstacles.len(),
                    v.rates.total_ticks
                );
                ExitCode::SUCCESS
            }
            Err(e) => bad_input(e),
        },
        Command::Bench(args) => cli::bench::bench(args),
    }
}
