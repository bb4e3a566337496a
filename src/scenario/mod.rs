//! The scenario file: schema, parsing with clear errors, validation into run data.

pub mod error;
pub mod schema;
pub mod shapes;
mod triple;
pub mod validate;

pub use error::ScenarioError;
pub use schema::*;
pub use validate::{Rates, ResolvedFormation, ValidScenario};

/// Deepest nesting of arrays and inline tables accepted.
pub const MAX_NESTING: usize = 32;

/// Refuses arrays / inline tables nested deeper than [`MAX_NESTING`], so a hostile file cannot
/// exhaust the parser's stack. Strings and comments are skipped.
fn check_nesting(text: &str) -> Result<(), ScenarioError> {
    let (mut depth, mut line) = (0usize, 1usize);
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\n' => line += 1,
            '#' => {
                while chars.peek().is_some_and(|c| *c != '\n') {
                    chars.next();
                }
            }
            '"' | '\'' => {
                let quote = c;
                while let Some(d) = chars.next() {
                    if d == '\\' && quote == '"' {
                        chars.next();
                    } else if d == quote {
                        break;
                    } else if d == '\n' {
                        line += 1;
                    }
                }
            }
            '[' | '{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(ScenarioError::Parse(format!(
                        "invalid scenario: line {line}: arrays or tables nested deeper than {MAX_NESTING} levels"
                    )));
                }
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

/// The first `[[faults]]` value of the wrong type, named by its key (`faults[1].vehicle`).
fn fault_type_error(text: &str) -> Option<ScenarioError> {
    let table: toml::Table = text.parse().ok()?;
    let faults = table.get("faults")?.as_array()?;
    for (i, f) in faults.iter().enumerate() {
        let Some(t) = f.as_table() else {
            return Some(ScenarioError::invalid(
                format!("faults[{i}]"),
                "must be a table",
            ));
        };
        for (k, v) in t {
            let key = format!("faults[{i}].{k}");
            let bad = match k.as_str() {
                "vehicle" | "rotor" | "delay_ticks" => (!v
                    .as_integer()
                    .is_some_and(|n| (0..=i64::from(u32::MAX)).contains(&n)))
                .then_some("must be an integer in 0..=4294967295"),
                "velocity_mps" => (!v.as_array().is_some_and(|a| {
                    a.len() == 3 && a.iter().all(|x| x.is_float() || x.is_integer())
                }))
                .then_some("must be 3 numbers [x, y, z]"),
                "kind" => (!v.is_str()).then_some("must be a string"),
                "region" => (!v.is_table()).then_some("must be a table { min_m, max_m }"),
                _ => (!(v.is_float() || v.is_integer())).then_some("must be a number"),
            };
            if let Some(what) = bad {
                return Some(ScenarioError::invalid(key, format!("{what}, got {v}")));
            }
        }
    }
    None
}

/// Largest scenario file accepted \[bytes\].
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

impl Scenario {
    /// Parses TOML text (nesting deeper than [`MAX_NESTING`] is refused before parsing).
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        check_nesting(text)?;
        toml::from_str(text).map_err(|e| {
            // serde reads `[[faults]]` (tagged by `kind`) through a buffer that loses the key
            // of a mistyped value; name it ourselves.
            fault_type_error(text).unwrap_or_else(|| {
                ScenarioError::Parse(format!("invalid scenario: {}", e.to_string().trim_end()))
            })
        })
    }

    /// Reads and parses a file (at most [`MAX_FILE_BYTES`]).
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let io = |source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if meta.len() > MAX_FILE_BYTES {
            return Err(ScenarioError::Parse(format!(
                "{} is {} bytes; scenario files are limited to {MAX_FILE_BYTES}",
                path.display(),
                meta.len()
            )));
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        Self::from_toml(&text)
    }
}
