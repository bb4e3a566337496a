//! Errors a scenario file can have. Each names the key path and the offending value.

/// A scenario that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for the schema (syntax, wrong type, unknown key).
    #[error("{0}")]
    Parse(String),
    /// A value is out of range or inconsistent.
    #[error("{key} {message}")]
    Invalid {
        /// Key path, e.g. `obstacles[1].radius_m`.
        key: String,
        /// What is wrong, with the value, e.g. `must be > 0, got -3`.
        message: String,
    },
}

impl ScenarioError {
    /// An `Invalid` error.
    pub fn invalid(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            key: key.into(),
            message: message.into(),
        }
    }
}
