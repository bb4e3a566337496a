//! Value parsers for flags shared by several subcommands: clap reports a bad value with the
//! flag's name, the value and the reason, and exits with 2.

use std::path::Path;

use quadswarm::prelude::*;
use quadswarm::scenario::validate::MAX_DURATION_S;

/// `--duration-s`: a number in (0, MAX_DURATION_S].
pub fn duration_s(s: &str) -> Result<f64, String> {
    let bad = || format!("must be a number in (0, {MAX_DURATION_S}], got {s}");
    let v: f64 = s.trim().parse().map_err(|_| bad())?;
    if v.is_finite() && v > 0.0 && v <= MAX_DURATION_S {
        Ok(v)
    } else {
        Err(bad())
    }
}

/// `--threads`: 1 to 1024.
pub fn threads(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=1024).contains(&n) => Ok(n),
        _ => Err(format!("must be between 1 and 1024, got {s}")),
    }
}

/// A scenario file, loaded and validated.
pub fn load(path: &Path) -> Result<ValidScenario, ScenarioError> {
    Scenario::load(path)?.validate()
}
