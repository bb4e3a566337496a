//! One file per stage of the loop; each system does one thing.

use std::iter::{Skip, Take};

use bevy_ecs::query::{IterQueryData, QueryFilter, QueryIter};
use bevy_ecs::system::Query;

/// A part of a query's items: a contiguous run, in the query's order.
pub(crate) type Part<'a, 's, D, F> = Take<Skip<QueryIter<'a, 's, D, F>>>;

/// Calls `part` once per thread of the [`crate::parallel::VehiclePool`] with contiguous,
/// disjoint runs of `query`'s items that together cover it once, in parallel. Each item is
/// reached by one thread only, so `part` may write it.
pub(crate) fn for_each_part<D: IterQueryData, F: QueryFilter>(
    query: &mut Query<'_, '_, D, F>,
    part: impl for<'a> Fn(Part<'a, '_, D, F>) + Sync,
) where
    for<'a, 's> Query<'a, 's, D, F>: Sync,
{
    let n = query.iter().count();
    let query = &*query;
    crate::parallel::VehiclePool::global(None).split(n, |range| {
        // SAFETY: the runs are disjoint, so no item (and no component of one) is borrowed
        // from two threads; `query` is borrowed mutably for the whole call, so nothing else
        // reaches these components, and no entity changes meanwhile (same order every time).
        let items = unsafe { query.iter_unsafe() };
        part(items.skip(range.start).take(range.len()));
    });
}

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
