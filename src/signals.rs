//! Graceful stop on SIGINT, SIGTERM and SIGHUP.
//!
//! A terminal's Ctrl-C, a cluster's preemption (Slurm, Kubernetes, `docker stop` and systemd
//! send SIGTERM) and a closed terminal (SIGHUP) all reach the same path: the first signal sets
//! [`stop_flag`], the run stops at its next tick, the recordings and the summary are finished,
//! and the process exits with `128 + signal` ([`exit_code`]).
//!
//! A second signal forces an exit only once the first one has been acknowledged for
//! [`ACKNOWLEDGE_NS`]: a doubled delivery (GNU `timeout` forwards a signal to the child *and*
//! to its process group, so the child sees two within microseconds) does not skip the graceful
//! stop. A forced exit leaves the recordings as the writer threads last flushed them (the MCAP
//! writer closes a chunk at least every 0.5 s of wall time) and says so on stderr.
#![expect(
    unsafe_code,
    reason = "signal handlers and the monotonic clock through libc"
)]

use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};

/// How long after the first signal a second one forces the exit \[ns\].
pub const ACKNOWLEDGE_NS: u64 = 1_000_000_000;

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// Monotonic time of the first signal \[ns\], 0 before it (stored as at least 1).
static FIRST_NS: AtomicU64 = AtomicU64::new(0);

/// What a signal that arrives at `now_ns` does, given the first one's time (0: none yet).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalAction {
    /// The first signal: stop gracefully at the next tick.
    Stop,
    /// A repeat within [`ACKNOWLEDGE_NS`] of the first: the same stop, nothing more.
    Ignore,
    /// A repeat after the first was acknowledged: the user insists, exit now.
    ForceExit,
}

/// The decision rule, kept pure so that it is tested without sending signals.
pub fn decide(first_ns: u64, now_ns: u64) -> SignalAction {
    if first_ns == 0 {
        SignalAction::Stop
    } else if now_ns.saturating_sub(first_ns) > ACKNOWLEDGE_NS {
        SignalAction::ForceExit
    } else {
        SignalAction::Ignore
    }
}

/// The flag the run polls between ticks; set by the first stop signal.
pub fn stop_flag() -> &'static AtomicBool {
    &STOP
}

/// The first stop signal received, if any (`libc::SIGINT`, ...).
pub fn received() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The shell's exit code for a run stopped by `signal`: 128 + its number (130 for SIGINT,
/// 143 for SIGTERM, 129 for SIGHUP).
pub fn exit_code(signal: i32) -> u8 {
    u8::try_from(128 + signal.clamp(0, 127)).unwrap_or(255)
}

/// The signal's name, for messages.
pub fn name(signal: i32) -> &'static str {
    #[cfg(unix)]
    {
        match signal {
            libc::SIGINT => "SIGINT",
            libc::SIGTERM => "SIGTERM",
            libc::SIGHUP => "SIGHUP",
            _ => "signal",
        }
    }
    #[cfg(not(unix))]
    {
        let _ = signal;
        "signal"
    }
}

#[cfg(unix)]
fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; it is async-signal-safe.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
        .max(1)
}

#[cfg(unix)]
const FORCED: &[u8] =
    b"\nquadswarm: second stop signal, exiting without finishing the recordings; \
the MCAP file is readable up to its last flushed chunk (stream it; no summary section) and the \
.rrd up to its last flushed message\n";

/// Runs in signal context: only atomics, clock_gettime, write and _exit.
#[cfg(unix)]
extern "C" fn on_signal(signal: libc::c_int) {
    let now = monotonic_ns();
    match FIRST_NS.compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst) {
        Ok(_) => {
            SIGNAL.store(signal, Ordering::SeqCst);
            STOP.store(true, Ordering::SeqCst);
        }
        Err(first) => {
            if decide(first, now) == SignalAction::ForceExit {
                // SAFETY: write(2) and _exit(2) are async-signal-safe; the buffer is static.
                unsafe {
                    libc::write(2, FORCED.as_ptr().cast(), FORCED.len());
                    libc::_exit(i32::from(exit_code(signal)));
                }
            }
        }
    }
}

/// Installs the handler for SIGINT, SIGTERM and SIGHUP (each blocks the others while it
/// runs). Returns the stop flag. Safe to call more than once.
pub fn install() -> &'static AtomicBool {
    #[cfg(unix)]
    // SAFETY: sigaction with a handler that only touches atomics and async-signal-safe calls;
    // the sigaction struct is zeroed and then filled as POSIX describes.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
        action.sa_flags = libc::SA_RESTART;
        libc::sigemptyset(&mut action.sa_mask);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut action.sa_mask, s);
        }
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaction(s, &action, std::ptr::null_mut());
        }
    }
    &STOP
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubled_delivery_is_ignored_and_a_late_repeat_forces() {
        assert_eq!(decide(0, 5), SignalAction::Stop);
        assert_eq!(decide(10, 10), SignalAction::Ignore);
        assert_eq!(decide(10, 10 + 1_000_000), SignalAction::Ignore);
        assert_eq!(decide(10, 10 + ACKNOWLEDGE_NS), SignalAction::Ignore);
        assert_eq!(decide(10, 11 + ACKNOWLEDGE_NS), SignalAction::ForceExit);
        // A clock that went backwards never forces.
        assert_eq!(decide(10, 5), SignalAction::Ignore);
    }

    #[cfg(unix)]
    #[test]
    fn exit_codes_follow_the_shell() {
        assert_eq!(exit_code(libc::SIGINT), 130);
        assert_eq!(exit_code(libc::SIGTERM), 143);
        assert_eq!(exit_code(libc::SIGHUP), 129);
        assert_eq!(name(libc::SIGTERM), "SIGTERM");
    }
}
