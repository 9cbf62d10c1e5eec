//! The three operating-system calls the daemon needs that neither std nor iceoryx2 wraps:
//! the monotonic clock in nanoseconds (shared with subscribers, so latency can be computed
//! across processes), `SCHED_FIFO`, and `mlockall`. The clock and `mlockall` go through
//! rustix's safe wrappers; `sched_setscheduler` has none there, so its one `unsafe` call is
//! the crate's only `unsafe` code.

use std::io;

/// `CLOCK_MONOTONIC` in nanoseconds: the clock of [`crate::payload::EstimatePayload::monotonic_ns`].
/// Python's `time.monotonic_ns()` reads the same clock on Linux.
pub fn monotonic_ns() -> u64 {
    let ts = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Converts [`std::time::Instant`]s (taken by threads that know nothing of the daemon's
/// clock, e.g. the BLE thread's receive time) to [`monotonic_ns`]. On Linux `Instant` *is*
/// `CLOCK_MONOTONIC`; std only hides the raw value, so one pair of readings taken back to back
/// anchors the two (offset error: the few tens of nanoseconds between the two reads).
#[derive(Debug, Clone, Copy)]
pub struct InstantClock {
    instant: std::time::Instant,
    ns: u64,
}

impl InstantClock {
    /// Anchors the clocks now.
    pub fn new() -> Self {
        let instant = std::time::Instant::now();
        let ns = monotonic_ns();
        Self { instant, ns }
    }

    /// `t` on the [`monotonic_ns`] clock.
    #[inline]
    pub fn ns(&self, t: std::time::Instant) -> u64 {
        match t.checked_duration_since(self.instant) {
            Some(d) => self.ns.saturating_add(d.as_nanos() as u64),
            None => self
                .ns
                .saturating_sub(self.instant.duration_since(t).as_nanos() as u64),
        }
    }
}

impl Default for InstantClock {
    fn default() -> Self {
        Self::new()
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority`.
#[allow(unsafe_code)]
pub fn set_fifo_priority(priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 means the calling thread; `param` is a valid sched_param for the call.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Locks all current and future pages in RAM, so the per-sample path never page-faults.
pub fn lock_all_memory() -> io::Result<()> {
    use rustix::mm::{MlockAllFlags, mlockall};
    mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE).map_err(io::Error::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_monotonic_clock_does_not_go_backwards() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
