//! Shared helpers for the integration tests.
#![allow(dead_code, reason = "each test file uses a different subset")]

use quadswarm::prelude::*;

/// Parses and validates a scenario written inline.
pub fn scenario(toml: &str) -> ValidScenario {
    Scenario::from_toml(toml).expect("test scenario parses").validate().expect("test scenario validates")
}

/// Loads a scenario file of the repository.
pub fn scenario_file(name: &str) -> ValidScenario {
    let path = format!("{}/scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path).expect("scenario file parses").validate().expect("scenario file validates")
}

/// Runs a scenario to its end and returns the summary.
pub fn run(v: &ValidScenario) -> Summary {
    let mut sim = Simulation::new(v, &SimOptions::default());
    sim.run(None, |_, _| {});
    sim.summary()
}

/// The path of the built `quadswarm` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_quadswarm"))
}
