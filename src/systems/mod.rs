//! One file per stage of the loop; each system does one thing.

mod parts;
pub(crate) use parts::for_each_part;

/// Runs `f` over every item of `query`: on the calling thread below `min_parallel` items
/// (thresholds: [`crate::resources::Parallelism`]), else split over the threads of the
/// vehicle pool ([`for_each_part`]). The results are the same either way.
macro_rules! for_each_vehicle {
    ($query:expr, $min_parallel:expr, $f:expr) => {{
        if $query.iter().len() < $min_parallel {
            $query.iter_mut().for_each($f)
        } else {
            super::for_each_part(&mut $query, |items| items.for_each($f));
        }
    }};
}
pub(crate) use for_each_vehicle;

pub mod clock;
pub mod dynamics;
pub mod events;
pub mod exchange;
pub mod faults;
pub mod formation;
pub mod lower_layer;
pub mod monitor;
pub mod pace;
pub mod planner;
pub mod record;
pub mod reference;
pub mod slack;
