//! One file per stage of the loop; each system does one thing.

pub mod clock;
pub mod dynamics;
pub mod exchange;
pub mod lower_layer;
pub mod monitor;
pub mod planner;
pub mod reference;
