//! A small fork-join pool for the per-tick, per-vehicle stages.
//!
//! Those stages run every 2 ms tick and take tens of microseconds; on a virtual machine a
//! dispatch on bevy's compute pool wakes parked threads and costs about as much as the work
//! (measured: BENCHMARKS.md). Here the workers stay awake, spinning, for a short while after
//! each job, so the next stage of the same tick starts on them within a fraction of a
//! microsecond; then they park and cost nothing. Parts are claimed from one atomic word, the
//! caller included: when a worker's core is taken by another thread (a recording writer), the
//! caller runs that part itself rather than spin until the worker gets the core back.
//!
//! [`VehiclePool::split`] cuts `0..n` into one contiguous range per thread. Results do not
//! depend on the split as long as each item's work is independent of the others (what the
//! vehicle stages guarantee), so runs stay identical for every thread count. A call made
//! while the pool is busy (another simulation on another thread, or a nested call) runs on
//! the calling thread instead of waiting, and so does every call in a forked child process.
#![expect(
    unsafe_code,
    reason = "the pool shares a job (a closure behind a raw pointer) with its parked threads"
)]

use std::any::Any;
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

/// The claim word: the job's epoch (upper 32 bits), its number of parts (16 bits) and the
/// next part nobody has claimed yet (low 16 bits). One atomic word, so a thread that claims
/// a part also learns which job the part belongs to.
fn pack(epoch: u64, parts: usize, next: usize) -> u64 {
    (epoch << 32) | ((parts as u64) << 16) | next as u64
}

fn unpack(word: u64) -> (u64, usize, usize) {
    (
        word >> 32,
        ((word >> 16) & 0xffff) as usize,
        (word & 0xffff) as usize,
    )
}

struct Shared {
    /// [`pack`]ed epoch, parts and next part; a part is claimed by bumping it.
    claim: AtomicU64,
    /// Written only by the submitter, before publishing a new epoch in `claim`, while every
    /// part of the previous job has finished.
    job: UnsafeCell<Job>,
    /// Parts of the current job that have finished.
    done: AtomicUsize,
    /// The first panic of the current job's parts, raised again by the submitter.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    sleeping: Vec<AtomicBool>,
}

// SAFETY: `job` is written only while no part of the previous job runs (`done == parts`,
// under the submit lock) and read by a thread only after it claimed a part of the job that
// the write published; the submitter waits for every part before it writes again.
unsafe impl Sync for Shared {}
// SAFETY: the raw pointer in `job` is only dereferenced during the submitting call, which
// waits for every part before it returns.
unsafe impl Send for Shared {}

/// Persistent workers (threads − 1 of them) and a lock that admits one job at a time.
pub struct VehiclePool {
    shared: Arc<Shared>,
    workers: Vec<Thread>,
    submit: Mutex<()>,
    /// The process's [`forks`] count when the workers started: a forked child (Python's
    /// `multiprocessing`) has none of them, and runs every call serially.
    forks_at_start: u64,
}

/// How many forks lie between this process and the one whose first pool registered the
/// counting (a `pthread_atfork` handler adds one in each child). A split compares it with
/// the count its pool started under instead of asking for the process id: `getpid` is a
/// system call, measured at ~450 ns on this project's virtual machines, most of what a
/// split cost.
static FORKS: AtomicU64 = AtomicU64::new(0);

#[cfg(unix)]
extern "C" fn count_fork_in_child() {
    // Async-signal-safe: one atomic add.
    FORKS.fetch_add(1, Ordering::SeqCst);
}

/// [`FORKS`], after registering the handler that counts them (once, when the first pool
/// starts, before its workers).
fn forks() -> u64 {
    #[cfg(unix)]
    {
        static REGISTER: std::sync::Once = std::sync::Once::new();
        REGISTER.call_once(|| {
            // SAFETY: the handler only does an atomic add, which is safe in a forked child.
            // It fails only without memory for the entry. A child that cannot be told from
            // its parent still ends every split: nobody else claims a part there, so its
            // caller runs them all, one after the other.
            let _ = unsafe { libc::pthread_atfork(None, None, Some(count_fork_in_child)) };
        });
    }
    FORKS.load(Ordering::SeqCst)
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

/// Claims and runs parts of the job published in `claim` until none is left; returns the
/// job's epoch. A part that panics counts as finished and sets `panicked`.
fn run_parts(s: &Shared) -> u64 {
    loop {
        let word = s.claim.load(Ordering::Acquire);
        let (epoch, parts, next) = unpack(word);
        if next >= parts {
            return epoch;
        }
        if s.claim
            .compare_exchange_weak(word, word + 1, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            continue;
        }
        // SAFETY: part `next` of this epoch is ours and unfinished, so the submitter keeps
        // the job it published before this epoch alive and unchanged until `done` counts it.
        let job = unsafe { *s.job.get() };
        // SAFETY: `job.data` points to the submitter's live closure (see above).
        if let Err(p) = catch_unwind(AssertUnwindSafe(|| unsafe { (job.call)(job.data, next) })) {
            let mut first = s.panic.lock().unwrap_or_else(|e| e.into_inner());
            first.get_or_insert(p);
        }
        s.done.fetch_add(1, Ordering::Release);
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
        let threads = threads.min(0xffff);
        // Before the workers start, so that a fork after them is counted.
        let forks_at_start = forks();
        let shared = Arc::new(Shared {
            claim: AtomicU64::new(0),
            job: UnsafeCell::new(Job {
                data: std::ptr::null(),
                call: trampoline::<fn(usize)>,
            }),
            done: AtomicUsize::new(0),
            panic: Mutex::new(None),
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
            forks_at_start,
        }
    }

    /// Threads in all, the caller's included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// The ranges a [`split`](Self::split) of `0..n` over every thread hands out, in order
    /// (when the pool is free; a busy or serial pool hands out `0..n` instead).
    pub fn parts(&self, n: usize) -> impl Iterator<Item = Range<usize>> {
        let parts = self.threads();
        (0..parts).map(move |k| part_range(k, parts, n))
    }

    /// Calls `f` once per thread with contiguous, disjoint ranges covering `0..n`, and
    /// returns when all have finished. Parts are claimed, not assigned: the caller works
    /// too, and takes the parts of a worker that has not woken (its core busy with another
    /// thread, a recording writer say) instead of waiting for it. The ranges do not depend
    /// on who runs them. A panic in any part is raised here after every part has ended.
    pub fn split(&self, n: usize, f: impl Fn(Range<usize>) + Sync) {
        let parts = self.threads();
        let guard = match self.submit.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return f(0..n),
        };
        if parts == 1 || n < parts || FORKS.load(Ordering::Relaxed) != self.forks_at_start {
            drop(guard);
            return f(0..n);
        }
        let body = |k: usize| f(part_range(k, parts, n));
        let s = &*self.shared;
        // SAFETY: every part of the last job has finished (that call waited for `done`), so
        // no thread reads `job`; `body` outlives every use: this call waits for all parts.
        unsafe {
            *s.job.get() = job_of(&body);
        }
        s.done.store(0, Ordering::SeqCst);
        let epoch = (unpack(s.claim.load(Ordering::SeqCst)).0 + 1) & 0xffff_ffff;
        s.claim.store(pack(epoch, parts, 0), Ordering::SeqCst);
        for (w, t) in self.workers.iter().enumerate() {
            if s.sleeping[w].load(Ordering::SeqCst) {
                t.unpark();
            }
        }
        run_parts(s);
        let mut spins = 0u32;
        while s.done.load(Ordering::Acquire) != parts {
            if spins < 1 << 16 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                thread::yield_now();
            }
        }
        let panic = s.panic.lock().unwrap_or_else(|e| e.into_inner()).take();
        drop(guard);
        if let Some(p) = panic {
            resume_unwind(p);
        }
    }
}

/// Part `k` of `0..n` cut into `parts` contiguous ranges.
fn part_range(k: usize, parts: usize, n: usize) -> Range<usize> {
    k * n / parts..(k + 1) * n / parts
}

/// A worker's loop: wait for a new epoch (spinning for [`SPIN`], yielding to other threads
/// now and then, then parked), claim and run parts while there are any.
fn work(s: &Shared, index: usize) {
    let mut seen = 0u64;
    loop {
        let mut idle_since = Instant::now();
        let mut spins = 0u32;
        while unpack(s.claim.load(Ordering::Acquire)).0 == seen {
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
            let sleeping = &s.sleeping[index - 1];
            sleeping.store(true, Ordering::SeqCst);
            if unpack(s.claim.load(Ordering::SeqCst)).0 == seen {
                thread::park();
            }
            sleeping.store(false, Ordering::SeqCst);
            idle_since = Instant::now();
        }
        seen = run_parts(s);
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
