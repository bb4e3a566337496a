//! Plain data attached to entities: vehicles, formations, obstacles, plans and set-points.

mod control;
mod faults;
mod formation;
mod obstacle;
mod plan;
mod vehicle;

pub use control::*;
pub use faults::*;
pub use formation::*;
pub use obstacle::*;
pub use plan::*;
pub use vehicle::*;
