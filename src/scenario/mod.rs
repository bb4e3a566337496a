//! The scenario file: schema, parsing with clear errors, validation into run data.

pub mod error;
pub mod schema;
pub mod shapes;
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

/// Largest scenario file accepted [bytes].
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

impl Scenario {
    /// Parses TOML text (nesting deeper than [`MAX_NESTING`] is refused before parsing).
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        check_nesting(text)?;
        toml::from_str(text).map_err(|e| {
            ScenarioError::Parse(format!("invalid scenario: {}", e.to_string().trim_end()))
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
