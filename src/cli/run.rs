//! `quadswarm run`: one scenario, its summary, its recordings; Ctrl-C, SIGTERM and SIGHUP end
//! it early with everything written.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use quadswarm::prelude::*;
use quadswarm::recording::RecordError;

use super::args;
use super::error::CliError;

/// Arguments of `run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Override the simulated time [s].
    #[arg(long, allow_negative_numbers = true, value_parser = args::duration_s)]
    duration_s: Option<f64>,
    /// Write the JSON summary to PATH ("-" for standard output).
    #[arg(long, value_name = "PATH|-")]
    summary: Option<String>,
    /// No progress bar and no table.
    #[arg(long)]
    quiet: bool,
    /// Worker threads for the per-vehicle loops (default: all cores).
    #[arg(long, value_parser = args::threads)]
    threads: Option<usize>,
    #[command(flatten)]
    record: RecordArgs,
}

/// Runs the scenario to its end (or a signal), prints and writes the summary, finishes the
/// recordings.
pub fn run(a: RunArgs) -> Result<(), CliError> {
    let RunArgs {
        scenario: path,
        duration_s,
        summary,
        quiet,
        threads,
        record,
    } = a;
    let scenario = args::load(&path).map_err(CliError::bad)?;
    // SIGINT, SIGTERM and SIGHUP stop the run at the next tick (src/signals.rs).
    let stop = quadswarm::signals::install();
    let options = SimOptions {
        duration_s,
        threads,
        ..Default::default()
    };
    let mut sim = Simulation::new(&scenario, &options).map_err(CliError::bad)?;
    let options = record.options().map_err(CliError::bad)?;
    sim.record(&options).map_err(|e| match e {
        RecordError::Option(_) | RecordError::Live { .. } => CliError::bad(e),
        other => CliError::failed(other),
    })?;
    if let Some(addr) = sim.live_addr() {
        // Always printed: with port 0 it is how a client learns the port.
        eprintln!(
            "foxglove: live view on ws://{addr} (Foxglove app: Open connection, Foxglove WebSocket)"
        );
    }
    let show_bar = !quiet && std::io::stderr().is_terminal();
    let bar = progress_bar(sim.total_ticks(), show_bar);
    let dt = scenario.dt_s;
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
    write_summary(&s, summary.as_deref())?;
    check_finite(&s)?;
    if !record_errors.is_empty() {
        return Err(CliError::Failed(None));
    }
    if stopped {
        Err(CliError::Interrupted)
    } else {
        Ok(())
    }
}

/// The progress bar over `ticks` (hidden unless `show`).
fn progress_bar(ticks: u64, show: bool) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(ticks);
    if show {
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent:>3}% sim {msg} eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}

/// A run that produced non-finite states, or a summary with non-finite values, failed.
fn check_finite(s: &quadswarm::summary::Summary) -> Result<(), CliError> {
    if s.nonfinite_states > 0 {
        return Err(CliError::failed("the run produced non-finite states"));
    }
    let nonfinite = s.nonfinite_fields();
    if !nonfinite.is_empty() {
        return Err(CliError::failed(format!(
            "non-finite summary values (null in JSON): {}",
            nonfinite.join(", ")
        )));
    }
    Ok(())
}

/// The JSON summary to standard output (`-`) or a file.
fn write_summary(s: &Summary, to: Option<&str>) -> Result<(), CliError> {
    let Some(to) = to else { return Ok(()) };
    let text = serde_json::to_string_pretty(s).expect("summary serialises");
    if to == "-" {
        let mut out = std::io::stdout().lock();
        writeln!(out, "{text}").map_err(|_| CliError::Failed(None))
    } else {
        std::fs::write(to, text + "\n")
            .map_err(|e| CliError::failed(format!("cannot write summary to {to}: {e}")))
    }
}

/// Recording options of `run`.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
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
