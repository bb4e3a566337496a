//! A forked child (Python's `multiprocessing` on Linux) has none of its parent's vehicle-pool
//! threads: every split there runs on the calling thread, in one part, and ends.
//! Its own test binary, so that no other test's threads are running when it forks.
#![cfg(unix)]
#![expect(unsafe_code, reason = "fork, alarm, waitpid and _exit from libc")]

use std::sync::Mutex;

use quadswarm::parallel::VehiclePool;

#[test]
fn a_forked_child_splits_serially_and_finishes() {
    let pool = VehiclePool::global(Some(2));
    assert_eq!(pool.threads(), 2);
    // The parent splits over both threads, so its workers have started.
    let parts = Mutex::new(Vec::new());
    pool.split(10, |r| parts.lock().unwrap().push(r));
    assert_eq!(parts.lock().unwrap().len(), 2);

    // SAFETY: the child only runs the split below (atomics, an uncontended mutex, a small
    // allocation; glibc's allocator is fork-safe) and leaves with `_exit`.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork failed");
    if pid == 0 {
        // SAFETY: plain libc calls in the child; a hang ends in SIGALRM after 10 s.
        unsafe { libc::alarm(10) };
        let parts = Mutex::new(Vec::new());
        pool.split(10, |r| parts.lock().unwrap().push(r));
        let got = parts.lock().unwrap();
        let serial = got.len() == 1 && got[0] == (0..10);
        // SAFETY: ends the child without running the parent's atexit handlers or tests.
        unsafe { libc::_exit(if serial { 0 } else { 3 }) };
    }
    let mut status = 0;
    // SAFETY: waits for the child just forked.
    let waited = unsafe { libc::waitpid(pid, &mut status, 0) };
    assert_eq!(waited, pid);
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "child status {status:#x} (exit 3: not one serial part; a signal: it hung)"
    );
    // The parent's pool still splits over both threads.
    let parts = Mutex::new(Vec::new());
    pool.split(10, |r| parts.lock().unwrap().push(r));
    assert_eq!(parts.lock().unwrap().len(), 2);
}
