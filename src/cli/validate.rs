//! `quadswarm validate`: check a scenario file (and that its simulation builds).

use std::path::PathBuf;

use quadswarm::prelude::*;

use super::args;
use super::error::CliError;

/// Arguments of `validate`.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
}

/// Prints "ok" with the scenario's size, or the first problem (exit 2).
pub fn validate(a: ValidateArgs) -> Result<(), CliError> {
    let v = args::load(&a.scenario).map_err(CliError::bad)?;
    Simulation::new(&v, &SimOptions::default()).map_err(CliError::bad)?;
    let n: usize = v.formations.iter().map(|f| f.offsets.len()).sum();
    println!(
        "{}: ok ({} vehicles, {} obstacles, {} ticks)",
        a.scenario.display(),
        n,
        v.obstacles.len(),
        v.rates.total_ticks
    );
    Ok(())
}
