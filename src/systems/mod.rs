//! One file per stage of the loop; each system does one thing.

pub mod clock;
pub mod dynamics;
pub mod exchange;
pub mod lower_layer;
pub mod monitor;
pub mod planner;
#[cfg(feature = "mcap")]
pub mod record_mcap;
#[cfg(feature = "rerun")]
pub mod record_rerun;
pub mod reference;
