//! One file per stage of the loop; each system does one thing.

/// Runs `f` over every item of `query`, in parallel on the compute pool once the query holds
/// at least `min_parallel` items; below that, dispatching tasks costs more than the work, and
/// the loop runs on the calling thread (thresholds: [`crate::resources::Parallelism`]). The
/// results are the same either way.
macro_rules! for_each_vehicle {
    ($query:expr, $min_parallel:expr, $f:expr) => {{
        if $query.iter().len() < $min_parallel {
            $query.iter_mut().for_each($f)
        } else {
            $query.par_iter_mut().for_each($f)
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
