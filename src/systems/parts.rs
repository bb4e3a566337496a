//! The vehicle pool's parts of a query: contiguous runs of its items, one per thread, each
//! made on the calling thread and handed to the thread that claims it. One of the few
//! modules where `unsafe` is allowed (Cargo.toml denies it everywhere else).
#![expect(
    unsafe_code,
    reason = "query iterators handed to other threads, unchecked over disjoint parts"
)]

use std::iter::Take;
use std::ops::Range;
use std::sync::Mutex;

use bevy_ecs::query::{IterQueryData, QueryFilter, QueryIter};
use bevy_ecs::system::Query;

/// A part of a query's items: a contiguous run, in the query's order.
pub(crate) type Part<'a, 's, D, F> = Take<QueryIter<'a, 's, D, F>>;

/// A part's iterator, made (and moved to its first item) on the calling thread and handed
/// to whichever thread claims the part.
struct Handoff<'a, 's, D: IterQueryData, F: QueryFilter> {
    range: Range<usize>,
    items: Mutex<Option<Part<'a, 's, D, F>>>,
}

// SAFETY: a `QueryIter` over component references (what the stages pass here: `&T`,
// `&mut T`, `Option`s of them) is not `Send` only because its fetches hold raw pointers into
// the world's tables. The tables stay put for the whole call (`query` is borrowed mutably, so
// no entity or component changes), the pointers are valid on any thread, and the iterator
// is used by one thread only: the one that takes it out of the mutex.
unsafe impl<D: IterQueryData, F: QueryFilter> Send for Handoff<'_, '_, D, F> {}
// SAFETY: the only shared access is through the mutex; see `Send` above.
unsafe impl<D: IterQueryData, F: QueryFilter> Sync for Handoff<'_, '_, D, F> {}

/// Calls `part` once per thread of the [`crate::parallel::VehiclePool`] with contiguous,
/// disjoint runs of `query`'s items that together cover it once, in parallel. Each item is
/// reached by one thread only, so `part` may write it.
///
/// Each part's iterator is moved to its first item on the calling thread *before* any part
/// runs: stepping past items fetches them, and a thread that fetched the items another
/// thread is writing would hold a second `&mut` to them. Here every item fetched to step
/// past it is dropped before the parts start, so no item is ever borrowed twice at once.
pub(crate) fn for_each_part<D: IterQueryData, F: QueryFilter>(
    query: &mut Query<'_, '_, D, F>,
    part: impl for<'a> Fn(Part<'a, '_, D, F>) + Sync,
) where
    for<'a, 's> Query<'a, 's, D, F>: Sync,
{
    let n = query.iter().count();
    let query = &*query;
    let pool = crate::parallel::VehiclePool::global(None);
    let handoffs: Vec<Handoff<'_, '_, D, F>> = pool
        .parts(n)
        .map(|range| {
            // SAFETY: no part runs yet, so the items fetched (and dropped) while stepping
            // to `range.start` alias nothing; `query` is borrowed mutably for the whole call.
            let mut items = unsafe { query.iter_unsafe() };
            items.by_ref().take(range.start).for_each(drop);
            let items = Mutex::new(Some(items.take(range.len())));
            Handoff { range, items }
        })
        .collect();
    pool.split(n, |range| {
        let made = handoffs.iter().find(|h| h.range == range);
        let items = made.and_then(|h| h.items.lock().ok()?.take());
        match items {
            Some(items) => part(items),
            // The pool ran the whole query on this thread (busy, or serial), or an empty
            // part whose twin took the iterator first.
            // SAFETY: the whole query is then this thread's only part (the other iterators
            // fetch nothing more), and an empty part fetches no item.
            None => part(unsafe { query.iter_unsafe() }.take(range.len())),
        }
    });
}

#[cfg(test)]
mod tests {
    use bevy_ecs::prelude::*;
    use bevy_ecs::system::RunSystemOnce;

    #[derive(Component)]
    struct Visits(u32, usize);

    /// Every item is reached once, by one part, and each part is a run of consecutive items
    /// in the query's order, whatever the pool does with the split.
    #[test]
    fn parts_reach_every_item_once_in_runs() {
        for n in [0, 1, 2, 3, 7, 64, 1001] {
            let mut world = World::new();
            world.spawn_batch((0..n).map(|i| Visits(0, i)));
            world
                .run_system_once(|mut q: Query<&mut Visits>| {
                    super::for_each_part(&mut q, |items| {
                        let mut last = None;
                        for mut v in items {
                            v.0 += 1;
                            if let Some(l) = last {
                                assert_eq!(v.1, l + 1, "a part skipped an item");
                            }
                            last = Some(v.1);
                        }
                    });
                })
                .unwrap();
            let mut q = world.query::<&Visits>();
            assert_eq!(q.iter(&world).count(), n);
            assert!(q.iter(&world).all(|v| v.0 == 1), "n = {n}");
        }
    }
}
