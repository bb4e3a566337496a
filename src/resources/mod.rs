//! Scenario-level settings and shared, per-tick data.

mod clock;
mod config;
mod events;
mod exchange;
mod faults;
mod metrics;
mod parallelism;

pub use clock::*;
pub use config::*;
pub use events::*;
pub use exchange::*;
pub use faults::*;
pub use metrics::*;
pub use parallelism::*;
