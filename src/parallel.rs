//! A small fork-join pool for the per-tick, per-vehicle stages.
//!
//! Those stages run every 2 ms tick and take tens of microseconds; on a virtual machine a
//! dispatch on bevy's compute pool wakes parked threads and costs about as much as the work
//! (measured: BENCHMARKS.md). Here the workers stay awake, spinning, for a short while after
//! each job, so the next stage of the same tick starts on them within a fraction of a
//! microsecond; then they park and cost nothing. The caller works on the first part itself.
//!
//! [`VehiclePool::split`] cuts `0..n` into one contiguous range per thread. Results do not
//! depend on the split as long as each item's work is independent of the others (what the
//! vehicle stages guarantee), so runs stay identical for every thread count. A call made
//! while the pool is busy (another simulation on another thread, or a nested call) runs on
//! the calling thread instead of waiting, and so does every call in a forked child process.

use std::cell::UnsafeCell;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock, TryLockError};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

/// How long an idle worker spins before it parks.
pub const SPIN: Duration = Duration::from_micros(100);

/// The type-erased job: a pointer to the caller's closure and how to call it with a part.
#[derive(Clone, Copy)]
struct Job {
    data: *const (),
    call: unsafe fn(*const (), usize),
}

struct Shared {
    /// Bumped once per job; a worker runs a job when it sees a new value.
    epoch: AtomicU64,
    /// Written only by the submitter, before bumping `epoch`, while no worker runs a job.
    job: UnsafeCell<Job>,
    /// Workers still running the current job.
    pending: AtomicUsize,
    panicked: AtomicBool,
    sleeping: Vec<AtomicBool>,
}

// SAFETY: `job` is written only while every worker is idle (`pending == 0`, under the
// submit lock) and read by workers only after the `epoch` bump that publishes it.
unsafe impl Sync for Shared {}
// SAFETY: the raw pointer in `job` is only dereferenced during the submitting call, which
// waits for every worker before it returns.
unsafe impl Send for Shared {}

/// Persistent workers (threads − 1 of them) and a lock that admits one job at a time.
pub struct VehiclePool {
    shared: Arc<Shared>,
    workers: Vec<Thread>,
    submit: Mutex<()>,
    /// The process that started the workers: a forked child (Python's `multiprocessing`)
    /// has none of them, and runs every call serially.
    pid: u32,
}

static POOL: OnceLock<VehiclePool> = OnceLock::new();

/// Calls the closure behind `data` with `part`.
///
/// # Safety
/// `data` must point to a live `F`.
unsafe fn trampoline<F: Fn(usize) + Sync>(data: *const (), part: usize) {
    // SAFETY: guaranteed by the caller.
    let f = unsafe { &*data.cast::<F>() };
    f(part);
}

/// The job that calls `f`.
fn job_of<F: Fn(usize) + Sync>(f: &F) -> Job {
    Job {
        data: (f as *const F).cast(),
        call: trampoline::<F>,
    }
}

impl VehiclePool {
    /// The process-wide pool, created with `threads` threads in all (default: all cores) on
    /// first use; later calls return it as it is.
    pub fn global(threads: Option<usize>) -> &'static VehiclePool {
        POOL.get_or_init(|| {
            let n = threads
                .unwrap_or_else(|| thread::available_parallelism().map_or(1, |n| n.get()))
                .max(1);
            VehiclePool::new(n)
        })
    }

    fn new(threads: usize) -> Self {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: UnsafeCell::new(Job {
                data: std::ptr::null(),
                call: trampoline::<fn(usize)>,
            }),
            pending: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            sleeping: (1..threads).map(|_| AtomicBool::new(false)).collect(),
        });
        let workers = (1..threads)
            .map(|part| {
                let s = Arc::clone(&shared);
                thread::Builder::new()
                    .name(format!("quadswarm-vehicles-{part}"))
                    .spawn(move || work(&s, part))
                    .expect("spawning a vehicle-pool thread")
                    .thread()
                    .clone()
            })
            .collect();
        Self {
            shared,
            workers,
            submit: Mutex::new(()),
            pid: std::process::id(),
        }
    }

    /// Threads in all, the caller's included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Calls `f` once per thread with contiguous, disjoint ranges covering `0..n` (the
    /// caller takes the first), and returns when all have finished. A panic in any part is
    /// raised here after every part has ended.
    pub fn split(&self, n: usize, f: impl Fn(Range<usize>) + Sync) {
        let parts = self.threads();
        let guard = match self.submit.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return f(0..n),
        };
        if parts == 1 || n < parts || std::process::id() != self.pid {
            drop(guard);
            return f(0..n);
        }
        let body = |k: usize| f(k * n / parts..(k + 1) * n / parts);
        let s = &*self.shared;
        // SAFETY: no worker runs a job now (the last call waited for `pending == 0`), and
        // `body` outlives every use: this call waits for all workers below.
        unsafe {
            *s.job.get() = job_of(&body);
        }
        s.pending.store(parts - 1, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        for (w, t) in self.workers.iter().enumerate() {
            if s.sleeping[w].load(Ordering::SeqCst) {
                t.unpark();
            }
        }
        let mine = catch_unwind(AssertUnwindSafe(|| body(0)));
        let mut spins = 0u32;
        while s.pending.load(Ordering::Acquire) != 0 {
            if spins < 1 << 16 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                thread::yield_now();
            }
        }
        let worker_panicked = s.panicked.swap(false, Ordering::SeqCst);
        drop(guard);
        if let Err(p) = mine {
            resume_unwind(p);
        }
        assert!(!worker_panicked, "a vehicle-pool worker panicked");
    }
}

/// A worker's loop: wait for a new epoch (spinning for [`SPIN`], yielding to other threads
/// now and then, then parked), run its part.
fn work(s: &Shared, part: usize) {
    let mut seen = 0u64;
    loop {
        let mut idle_since = Instant::now();
        let mut spins = 0u32;
        while s.epoch.load(Ordering::Acquire) == seen {
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(64) {
                std::hint::spin_loop();
                continue;
            }
            if idle_since.elapsed() < SPIN {
                // Lets a runnable thread of this core (a recording writer) go first.
                thread::yield_now();
                continue;
            }
            let sleeping = &s.sleeping[part - 1];
            sleeping.store(true, Ordering::SeqCst);
            if s.epoch.load(Ordering::SeqCst) == seen {
                thread::park();
            }
            sleeping.store(false, Ordering::SeqCst);
            idle_since = Instant::now();
        }
        seen = s.epoch.load(Ordering::Acquire);
        // SAFETY: published by the epoch bump just observed; the submitter keeps it alive
        // until `pending` reaches zero.
        let job = unsafe { *s.job.get() };
        // SAFETY: `job.data` points to the submitter's live closure (see above).
        if catch_unwind(AssertUnwindSafe(|| unsafe { (job.call)(job.data, part) })).is_err() {
            s.panicked.store(true, Ordering::SeqCst);
        }
        s.pending.fetch_sub(1, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_cover_every_item_once() {
        let pool = VehiclePool::new(3);
        for n in [0, 1, 2, 3, 7, 1000] {
            let hits: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
            pool.split(n, |r| {
                for i in r {
                    hits[i].fetch_add(1, Ordering::Relaxed);
                }
            });
            assert!(
                hits.iter().all(|h| h.load(Ordering::Relaxed) == 1),
                "n = {n}"
            );
        }
    }

    #[test]
    fn many_jobs_in_a_row_and_after_parking() {
        let pool = VehiclePool::new(2);
        let total = AtomicUsize::new(0);
        for round in 0..2000 {
            if round % 500 == 0 {
                thread::sleep(SPIN * 3);
            }
            pool.split(10, |r| {
                total.fetch_add(r.len(), Ordering::Relaxed);
            });
        }
        assert_eq!(total.load(Ordering::Relaxed), 20_000);
    }

    #[test]
    fn a_panicking_part_is_raised_in_the_caller_and_the_pool_still_works() {
        let pool = VehiclePool::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| {
            pool.split(10, |r| assert!(r.start == 0, "worker part"));
        }));
        assert!(r.is_err());
        let total = AtomicUsize::new(0);
        pool.split(10, |r| {
            total.fetch_add(r.len(), Ordering::Relaxed);
        });
        assert_eq!(total.load(Ordering::Relaxed), 10);
    }

    #[test]
    fn a_nested_call_runs_on_the_calling_thread() {
        let pool = VehiclePool::new(2);
        let total = AtomicUsize::new(0);
        pool.split(4, |outer| {
            pool.split(outer.len(), |inner| {
                total.fetch_add(inner.len(), Ordering::Relaxed);
            });
        });
        assert_eq!(total.load(Ordering::Relaxed), 4);
    }
}
