//! The scenario file: schema, parsing with clear errors, validation into run data.

pub mod error;
pub mod schema;
pub mod shapes;
pub mod validate;

pub use error::ScenarioError;
pub use schema::*;
pub use validate::{Rates, ResolvedFormation, ValidScenario};

/// Largest scenario file accepted [bytes].
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

impl Scenario {
    /// Parses TOML text.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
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
