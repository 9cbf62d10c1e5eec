//! The processing loop's one place to sleep: an epoll set holding every open serial device
//! and an eventfd that the threaded sources (replay, BLE) write after queueing input.
//!
//! The loop reads the devices itself when epoll reports them readable, so a byte goes from
//! the kernel's tty buffer into the decoder with no thread hand-over, and one wake-up serves
//! every device that became readable meanwhile (see docs/performance.md, "The daemon's loop").
//!
//! A read budget ([`Poller::with_read_budget`]) trades latency for wake-ups: the loop then
//! wakes at most once per budget, and a byte can wait that much longer in the kernel. While
//! every device has bytes at each wake-up (a budget longer than the nodes' frame period), the
//! wait after the hold is skipped: asking epoll would cost a system call and a tty poll per
//! device only to hear what the reads learn anyway (the serial inputs tell the poller what
//! their reads found, [`Poller::note_read`]).

use std::cell::Cell;
use std::io;
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::sync::Arc;
use std::time::Duration;

use rustix::event::epoll::{self, CreateFlags, Event, EventData, EventFlags};
use rustix::event::{EventfdFlags, eventfd};

/// Token of the eventfd in the epoll set (wheel tokens are their slot numbers).
const WAKE_TOKEN: u64 = u64::MAX;
/// Events taken per wait; more ready descriptors stay ready for the next wait.
const EVENTS: usize = 16;

/// Wakes the loop from another thread (cloned into each source thread).
#[derive(Debug, Clone)]
pub struct Waker {
    fd: Arc<OwnedFd>,
}

impl Waker {
    /// Makes the loop's current or next wait return. One `write(2)` on an eventfd: it never
    /// blocks (the counter cannot overflow at any real rate) and never allocates.
    #[inline]
    pub fn wake(&self) {
        let _ = rustix::io::write(&*self.fd, &1u64.to_ne_bytes());
    }
}

/// What one [`Poller::wait`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// The descriptor registered under `token` has bytes, or (`hangup`) its other end is
    /// gone or it failed.
    Device {
        /// The token it was added with.
        token: u64,
        /// EPOLLHUP, EPOLLRDHUP or EPOLLERR was set.
        hangup: bool,
    },
    /// A source thread queued input.
    Woken,
    /// The read budget has passed and every device read since the last report had bytes:
    /// each open device is to be read (epoll was not asked; see [`Poller::note_read`]).
    AllDevices,
}

/// What the reads of reported devices found since the last report.
#[derive(Debug, Clone, Copy, Default)]
struct ReadTally {
    /// A read returned bytes.
    bytes: bool,
    /// A read found the device empty (or lost it).
    empty: bool,
}

/// The epoll set of the processing loop.
pub struct Poller {
    epoll: OwnedFd,
    waker: Waker,
    events: [Event; EVENTS],
    /// Shortest time between the returns of two waits that saw input (zero: none).
    read_budget: Duration,
    /// How much longer than the budget the next hold lasts ([`Poller::set_lead`]).
    lead: Duration,
    /// When the last wait that saw input returned ([`crate::monotonic_ns`]).
    last_input_ns: Option<u64>,
    /// What the reads since the last report found (a `Cell`: the inputs note their reads
    /// through the shared reference they are polled with).
    reads: Cell<ReadTally>,
    /// The last report was [`Readiness::AllDevices`].
    swept: bool,
}

impl std::fmt::Debug for Poller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Poller")
            .field("epoll", &self.epoll)
            .field("read_budget", &self.read_budget)
            .finish()
    }
}

impl Poller {
    /// An epoll set with the waker's eventfd in it (start-up: may allocate).
    pub fn new() -> io::Result<Self> {
        let epoll = epoll::create(CreateFlags::CLOEXEC)?;
        let fd = eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        epoll::add(&epoll, &fd, EventData::new_u64(WAKE_TOKEN), EventFlags::IN)?;
        let empty = Event {
            flags: EventFlags::empty(),
            data: EventData::new_u64(0),
        };
        Ok(Self {
            epoll,
            waker: Waker { fd: Arc::new(fd) },
            events: [empty; EVENTS],
            read_budget: Duration::ZERO,
            lead: Duration::ZERO,
            last_input_ns: None,
            reads: Cell::new(ReadTally::default()),
            swept: false,
        })
    }

    /// Batches reads: after a wait that saw input, the next wait first sleeps until `budget`
    /// has passed since that one returned, so the loop wakes at most once per `budget` while
    /// input flows and reads what arrived meanwhile in one go. A byte can then wait up to
    /// `budget` longer in the kernel; an idle loop still wakes at once. Zero (the default)
    /// waits for input as it comes.
    pub fn with_read_budget(mut self, budget: Duration) -> Self {
        self.read_budget = budget;
        self
    }

    /// With a read budget: the next hold lasts `lead` longer than the budget, because no
    /// byte that can complete a pass arrives sooner (the loop works it out from its wheels'
    /// chains, `serve::BudgetLead`). Zero, the default, holds for the budget alone.
    pub fn set_lead(&mut self, lead: Duration) {
        self.lead = lead;
    }

    /// Notes what a read of a device found: bytes (`true`) or nothing (`false`, also a lost
    /// device). With a read budget, when every read since the last report found bytes, the
    /// next wait reports [`Readiness::AllDevices`] once the budget has passed instead of
    /// asking epoll; one empty read sends the next wait to epoll.
    #[inline]
    pub fn note_read(&self, found_bytes: bool) {
        let mut t = self.reads.get();
        if found_bytes {
            t.bytes = true;
        } else {
            t.empty = true;
        }
        self.reads.set(t);
    }

    /// A handle that wakes this poller.
    pub fn waker(&self) -> Waker {
        self.waker.clone()
    }

    /// Watches `fd` for input under `token`, edge-triggered: a wait reports the device when
    /// bytes arrive, and the caller reads until a read comes back short (bytes left behind
    /// are not reported again). Level-triggered, every wait after a read would poll the
    /// device once more only to find it empty. A closed descriptor leaves the set by itself.
    pub fn add(&self, fd: BorrowedFd<'_>, token: u64) -> io::Result<()> {
        epoll::add(
            &self.epoll,
            fd,
            EventData::new_u64(token),
            EventFlags::IN | EventFlags::RDHUP | EventFlags::ET,
        )
        .map_err(io::Error::from)
    }

    /// Stops (`watched` false) or resumes reporting the device added under `token` (one
    /// `epoll_ctl`, no allocation). An unwatched device does not wake the loop when bytes
    /// arrive; its caller reads it on its own schedule (the idle hold's sweeps). Resuming
    /// reports it at the next wait if bytes are already there. Hang-ups and errors are
    /// reported either way.
    pub fn watch(&self, fd: BorrowedFd<'_>, token: u64, watched: bool) -> io::Result<()> {
        let flags = if watched {
            EventFlags::IN | EventFlags::RDHUP | EventFlags::ET
        } else {
            EventFlags::ET
        };
        epoll::modify(&self.epoll, fd, EventData::new_u64(token), flags).map_err(io::Error::from)
    }

    /// Sleeps until a registered device is readable, a source thread wakes the loop, or
    /// `timeout` passes (zero: only looks), and calls `ready` for each with the time the wait
    /// returned ([`crate::monotonic_ns`]); returns `false` when a signal cut the wait short.
    /// Never allocates.
    pub fn wait(&mut self, mut timeout: Duration, mut ready: impl FnMut(Readiness, u64)) -> bool {
        let reads = self.reads.get();
        if self.swept && reads.empty && !reads.bytes {
            // The devices read after the last sweep were all empty: it saw no input.
            self.last_input_ns = None;
        }
        if let Some(last) = self.last_input_ns {
            let since = Duration::from_nanos(crate::monotonic_ns().saturating_sub(last));
            let remaining = (self.read_budget + self.lead).saturating_sub(since);
            let hold = remaining.min(timeout);
            if !hold.is_zero() {
                std::thread::sleep(hold);
                timeout -= hold;
            }
            // A duty due before the budget ends the hold early; epoll then says what is there,
            // so that wake-up reads it too.
            if reads.bytes && !reads.empty && hold == remaining {
                let now_ns = crate::monotonic_ns();
                self.last_input_ns = Some(now_ns);
                self.reads.take();
                self.swept = true;
                ready(Readiness::AllDevices, now_ns);
                return true;
            }
        }
        let ts = rustix::time::Timespec {
            tv_sec: timeout.as_secs() as _,
            tv_nsec: timeout.subsec_nanos() as _,
        };
        let n = match epoll::wait(&self.epoll, &mut self.events, Some(&ts)) {
            Ok(n) => n,
            Err(rustix::io::Errno::INTR) => return false,
            // No other error is possible on a valid epoll descriptor with a valid buffer.
            Err(_) => return true,
        };
        let woke_ns = crate::monotonic_ns();
        if n > 0 {
            self.reads.take();
            self.swept = false;
            if !self.read_budget.is_zero() {
                self.last_input_ns = Some(woke_ns);
            }
        }
        for e in &self.events[..n] {
            // The kernel's epoll_event is packed: copy the fields out before using them.
            let (flags, data) = (e.flags, e.data);
            let token = data.u64();
            if token == WAKE_TOKEN {
                let mut counter = [0u8; 8];
                let _ = rustix::io::read(self.waker.fd.as_fd(), &mut counter);
                ready(Readiness::Woken, woke_ns);
            } else {
                let hangup =
                    flags.intersects(EventFlags::HUP | EventFlags::RDHUP | EventFlags::ERR);
                ready(Readiness::Device { token, hangup }, woke_ns);
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn a_wake_from_another_thread_ends_the_wait_and_is_consumed() {
        let mut p = Poller::new().unwrap();
        let w = p.waker();
        std::thread::spawn(move || w.wake()).join().unwrap();
        let mut seen = Vec::new();
        assert!(p.wait(Duration::from_secs(5), |r, _| seen.push(r)));
        assert_eq!(seen, [Readiness::Woken]);
        seen.clear();
        let t0 = std::time::Instant::now();
        assert!(p.wait(Duration::from_millis(20), |r, _| seen.push(r)));
        assert!(seen.is_empty(), "the eventfd was reset by the first wait");
        assert!(t0.elapsed() >= Duration::from_millis(15));
    }

    #[test]
    fn a_read_budget_holds_the_next_wait_until_it_has_passed() {
        let budget = Duration::from_millis(30);
        let mut p = Poller::new().unwrap().with_read_budget(budget);
        let w = p.waker();
        w.wake();
        let mut seen = 0;
        assert!(p.wait(Duration::from_secs(5), |_, _| seen += 1));
        let first = Instant::now();
        // Input that is already there does not end the hold: it is read once the budget is up.
        w.wake();
        assert!(p.wait(Duration::from_secs(5), |_, _| seen += 1));
        assert_eq!(seen, 2);
        assert!(
            first.elapsed() >= budget,
            "woke after {:?}",
            first.elapsed()
        );
        // The hold never outlasts the caller's timeout.
        let t0 = Instant::now();
        assert!(p.wait(Duration::from_millis(1), |_, _| seen += 1));
        assert!(t0.elapsed() < budget, "held {:?}", t0.elapsed());
    }

    #[test]
    fn a_lead_lengthens_the_budget_hold_by_itself_only() {
        let (budget, lead) = (Duration::from_millis(20), Duration::from_millis(40));
        let mut p = Poller::new().unwrap().with_read_budget(budget);
        let w = p.waker();
        w.wake();
        assert!(p.wait(Duration::from_secs(5), |_, _| {}));
        let first = Instant::now();
        p.set_lead(lead);
        w.wake();
        assert!(p.wait(Duration::from_secs(5), |_, _| {}));
        assert!(
            first.elapsed() >= budget + lead,
            "woke after {:?}",
            first.elapsed()
        );
        // Back to no lead: the next hold is the budget alone.
        let second = Instant::now();
        p.set_lead(Duration::ZERO);
        w.wake();
        assert!(p.wait(Duration::from_secs(5), |_, _| {}));
        let held = second.elapsed();
        assert!(held >= budget && held < budget + lead, "held {held:?}");
    }

    #[test]
    fn without_a_budget_input_that_is_there_is_read_at_once() {
        let mut p = Poller::new().unwrap();
        let w = p.waker();
        w.wake();
        assert!(p.wait(Duration::from_secs(5), |_, _| ()));
        w.wake();
        let t0 = Instant::now();
        let mut seen = 0;
        assert!(p.wait(Duration::from_secs(5), |_, _| seen += 1));
        assert_eq!(seen, 1);
        assert!(t0.elapsed() < Duration::from_millis(500));
    }

    /// A readable descriptor standing in for a serial device: an eventfd holding a count.
    fn device_with_bytes() -> OwnedFd {
        let fd = eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK).unwrap();
        more_bytes(&fd);
        fd
    }

    /// New input on a stand-in device (an edge for the edge-triggered set).
    fn more_bytes(device: &OwnedFd) {
        rustix::io::write(device, &1u64.to_ne_bytes()).unwrap();
    }

    /// A poller with `budget` watching a stand-in device (token 0) that holds bytes.
    fn budgeted_with_a_device(budget: Duration) -> (Poller, OwnedFd) {
        let p = Poller::new().unwrap().with_read_budget(budget);
        let device = device_with_bytes();
        p.add(device.as_fd(), 0).unwrap();
        (p, device)
    }

    /// What one wait of at most `timeout` reported.
    fn reports(p: &mut Poller, timeout: Duration) -> Vec<Readiness> {
        let mut seen = Vec::new();
        assert!(p.wait(timeout, |r, _| seen.push(r)));
        seen
    }

    const DEVICE_0: Readiness = Readiness::Device {
        token: 0,
        hangup: false,
    };
    const LONG: Duration = Duration::from_secs(5);

    #[test]
    fn with_a_budget_reads_that_all_found_bytes_let_the_next_wait_report_every_device_without_epoll()
     {
        let budget = Duration::from_millis(30);
        let (mut p, device) = budgeted_with_a_device(budget);
        assert_eq!(reports(&mut p, LONG), [DEVICE_0]);
        let first = Instant::now();
        p.note_read(true);
        assert_eq!(reports(&mut p, LONG), [Readiness::AllDevices]);
        assert!(first.elapsed() >= budget, "after {:?}", first.elapsed());

        // A duty due before the budget ends the hold early: epoll says what is there.
        p.note_read(true);
        more_bytes(&device);
        assert_eq!(reports(&mut p, Duration::from_millis(1)), [DEVICE_0]);
    }

    #[test]
    fn one_empty_read_sends_the_next_wait_to_epoll_and_a_sweep_that_found_nothing_holds_nothing() {
        let budget = Duration::from_millis(30);
        let (mut p, device) = budgeted_with_a_device(budget);
        assert_eq!(reports(&mut p, LONG), [DEVICE_0]);
        p.note_read(true);
        p.note_read(false);
        more_bytes(&device);
        assert_eq!(reports(&mut p, LONG), [DEVICE_0], "epoll answered");

        p.note_read(true);
        assert_eq!(reports(&mut p, LONG), [Readiness::AllDevices]);
        // Every read after the sweep was empty: the next wait asks epoll at once.
        let mut counter = [0u8; 8];
        rustix::io::read(&device, &mut counter).unwrap();
        p.note_read(false);
        let t0 = Instant::now();
        assert!(reports(&mut p, Duration::from_millis(1)).is_empty());
        assert!(t0.elapsed() < budget, "held {:?}", t0.elapsed());
    }

    #[test]
    fn an_unwatched_device_does_not_wake_the_wait_and_is_reported_once_watched_again() {
        let (mut p, device) = budgeted_with_a_device(Duration::ZERO);
        assert_eq!(reports(&mut p, LONG), [DEVICE_0]);
        p.watch(device.as_fd(), 0, false).unwrap();
        more_bytes(&device);
        let t0 = Instant::now();
        assert!(reports(&mut p, Duration::from_millis(30)).is_empty());
        assert!(
            t0.elapsed() >= Duration::from_millis(25),
            "woke after {:?}",
            t0.elapsed()
        );
        p.watch(device.as_fd(), 0, true).unwrap();
        assert_eq!(reports(&mut p, LONG), [DEVICE_0], "bytes already there");
    }

    #[test]
    fn a_device_is_reported_when_bytes_arrive_not_again_for_bytes_left_unread() {
        let (mut p, device) = budgeted_with_a_device(Duration::ZERO);
        assert_eq!(reports(&mut p, LONG), [DEVICE_0]);
        assert!(
            reports(&mut p, Duration::from_millis(20)).is_empty(),
            "the unread count was reported once"
        );
        more_bytes(&device);
        assert_eq!(reports(&mut p, LONG), [DEVICE_0]);
    }
}
