//! The `quadswarm` command line: run, validate, plot and benchmark scenarios. One module per
//! subcommand in `src/cli/`; errors map to exit codes in `cli::error`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;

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
    Run(cli::run::RunArgs),
    /// Run a scenario over seeds and parameter values in parallel; one CSV row per run.
    Sweep(cli::sweep::SweepArgs),
    /// Draw the figures (PNG and SVG) from an MCAP recording made with `run --mcap`, or the
    /// sweep summary from a CSV written by `sweep`.
    Plot(cli::plot::PlotArgs),
    /// Check a scenario file and report the first problem.
    Validate(cli::validate::ValidateArgs),
    /// Measure real-time factor and per-layer cost per vehicle.
    Bench(cli::bench::BenchArgs),
    /// Write a dense-swarm benchmark scenario (circle swap, random transitions, crossing).
    Generate(cli::generate::GenerateArgs),
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Run(a) => cli::error::exit(cli::run::run(a)),
        Command::Sweep(a) => cli::sweep::sweep(a),
        Command::Plot(a) => cli::plot::plot(a),
        Command::Validate(a) => cli::error::exit(cli::validate::validate(a)),
        Command::Bench(a) => cli::bench::bench(a),
        Command::Generate(a) => cli::generate::generate(a),
    }
}
