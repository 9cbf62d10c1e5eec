//! The processing loop: take what every source has, push it through the wheels, publish
//! the status when due, feed systemd's watchdog, sleep in the poller.

use std::time::Duration;

use super::{Daemon, IDLE_WAKE, MAX_INPUTS_PER_WHEEL, Sinks};
use crate::config::Config;
use crate::notify;
use crate::payload::{DaemonStatus, MAX_WHEELS, SourceState};
use crate::poller::Readiness;
use crate::source::{Input, WheelInput};
use crate::sys;
use crate::wheel::{WheelEvent, WheelProcessor};
use tire_io::Frame;

/// The loop's timed duties, as `CLOCK_MONOTONIC` deadlines (ns).
pub(super) struct Schedule {
    start_ns: u64,
    deadline_ns: Option<u64>,
    status_period_ns: u64,
    next_status_ns: u64,
    /// How long a due status may wait for a wake-up that comes anyway: zero, or with a read
    /// budget the longest hold (the budget and its [`BudgetLead`]).
    status_slack_ns: u64,
    /// Half the systemd watchdog period, when systemd asks for keep-alives.
    watchdog_ns: Option<u64>,
    next_watchdog_ns: u64,
    /// Termination requests are read from iceoryx2 at least this often.
    next_signal_check_ns: u64,
    /// Longest sleep without a timed duty: [`IDLE_WAKE`], or the read budget when longer.
    idle_wake_ns: u64,
}

impl Schedule {
    /// The duties of a loop starting at `start_ns`: the first status and keep-alive at once,
    /// the deadline `duration` later, keep-alives at half systemd's watchdog period.
    ///
    /// A read budget longer than [`IDLE_WAKE`] lengthens the idle sleep to the longest hold
    /// (the budget and its [`BudgetLead`]): the poller's hold would otherwise end at every
    /// IDLE_WAKE and the loop would wake 1000/IDLE_WAKE_ms times a second whatever the
    /// budget. A stale wheel is then noticed up to that hold late, as a byte is read up to
    /// that hold late.
    ///
    /// With a read budget, a periodic status is published at the first wake-up after it is due
    /// and the loop wakes for it only when no wake-up came within the longest hold: otherwise
    /// each status would end a hold early and add a wake-up (ten a second at the default
    /// period, a sixth of the loop's at a 14 ms budget). A status is then up to three budgets
    /// late (42 ms at the largest); its period holds on average, as the next one is due a
    /// period after the last one was due.
    pub(super) fn new(
        start_ns: u64,
        duration: Option<Duration>,
        status_period_ms: u64,
        notifier: Option<&notify::Notifier>,
        read_budget: Duration,
    ) -> Self {
        Self {
            start_ns,
            deadline_ns: duration.map(|d| start_ns.saturating_add(d.as_nanos() as u64)),
            status_period_ns: status_period_ms * 1_000_000,
            next_status_ns: start_ns,
            status_slack_ns: longest_hold(read_budget).as_nanos() as u64,
            watchdog_ns: notifier
                .and_then(|n| n.watchdog_period())
                .map(|p| p.as_nanos() as u64 / 2),
            next_watchdog_ns: start_ns,
            next_signal_check_ns: start_ns,
            idle_wake_ns: IDLE_WAKE.max(longest_hold(read_budget)).as_nanos() as u64,
        }
    }

    /// How long the loop may sleep at `now_ns`: until the next timed duty (a status up to its
    /// slack late), at most [`IDLE_WAKE`] (or the longer read budget), and never past a serial
    /// device's next reopen attempt (`reopen`).
    fn sleep_for(&self, now_ns: u64, reopen: Option<std::time::Instant>) -> Duration {
        let mut due_ns = now_ns.saturating_add(self.idle_wake_ns);
        due_ns = due_ns.min(
            self.next_status_ns
                .saturating_add(self.status_slack_ns)
                .max(now_ns),
        );
        if self.watchdog_ns.is_some() {
            due_ns = due_ns.min(self.next_watchdog_ns.max(now_ns));
        }
        if let Some(d) = self.deadline_ns {
            due_ns = due_ns.min(d.max(now_ns));
        }
        let sleep = Duration::from_nanos(due_ns - now_ns);
        match reopen {
            Some(t) => sleep.min(t.saturating_duration_since(std::time::Instant::now())),
            None => sleep,
        }
    }
}

/// The longest hold of a read budget `budget`: the budget and its longest lead.
fn longest_hold(budget: Duration) -> Duration {
    budget * (1 + MAX_LEAD_BUDGETS)
}

/// The longest lead a read budget's hold gets, in budgets: a byte that cannot complete a pass
/// waits at most `1 + MAX_LEAD_BUDGETS` budgets in the kernel (42 ms at the largest budget,
/// well inside the 4 KiB a tty buffers for a reader: about 60 ms of a full-layout node).
pub(super) const MAX_LEAD_BUDGETS: u32 = 2;

/// With a read budget (`[input] read_budget_ms`), the hold after a wake-up is lengthened by
/// the time no wheel can complete a pass: the fewest samples any wheel's chain can still take
/// before a push may complete one ([`WheelProcessor::samples_to_pass`]), less one frame of the
/// longest layout (a frame's samples can be in hand at once), at the sample rate, at most
/// [`MAX_LEAD_BUDGETS`] budgets. The bytes that complete a pass still wait at most the budget
/// in the kernel; the others wait longer, and the loop wakes less between passes. A wheel that
/// cannot tell (start, gap: no patch seen) gives no lead, and there is none when a source is
/// not paced at the sample rate (a replay or simulation run as fast as possible), where a
/// count of samples says nothing about time.
#[derive(Debug, Clone, Copy)]
pub(super) struct BudgetLead {
    sample_rate_hz: f64,
    max: Duration,
}

impl BudgetLead {
    /// The lead for a read budget of `budget` (none when zero) at `sample_rate_hz`.
    pub(super) fn new(budget: Duration, sample_rate_hz: f32) -> Option<Self> {
        (!budget.is_zero()).then(|| Self {
            sample_rate_hz: sample_rate_hz as f64,
            max: budget * MAX_LEAD_BUDGETS,
        })
    }

    /// The lead when the wheels' chains say `to_pass`. Never allocates or panics.
    pub(super) fn lead(&self, to_pass: impl Iterator<Item = Option<u64>>) -> Duration {
        let mut fewest = u64::MAX;
        for s in to_pass {
            match s {
                Some(s) => fewest = fewest.min(s),
                None => return Duration::ZERO,
            }
        }
        if fewest == u64::MAX {
            return Duration::ZERO;
        }
        let samples = fewest.saturating_sub(tire_io::MAX_SAMPLES_PER_FRAME as u64);
        Duration::try_from_secs_f64(samples as f64 / self.sample_rate_hz)
            .map_or(self.max, |d| d.min(self.max))
    }
}

/// The idle hold (`[input] idle_hold_ms`): serial wheels with no pass near are taken out of
/// the poller's reports and read together once per hold (a sweep).
pub(super) struct IdleHold {
    period_ns: u64,
    /// A wheel is held while its chain can take more than this many samples before a pass
    /// may complete: the hold's samples and one frame of the longest layout, so the frame
    /// that completes a pass never arrives while its wheel is held.
    lead_samples: u64,
    next_sweep_ns: u64,
}

impl IdleHold {
    /// The hold of `hold` (none when zero) for wheels sampled at `sample_rate_hz`.
    pub(super) fn new(hold: Duration, sample_rate_hz: f32, now_ns: u64) -> Option<Self> {
        if hold.is_zero() {
            return None;
        }
        let samples = (hold.as_secs_f64() * sample_rate_hz as f64).ceil() as u64;
        Some(Self {
            period_ns: hold.as_nanos() as u64,
            lead_samples: samples + tire_io::MAX_SAMPLES_PER_FRAME as u64,
            next_sweep_ns: now_ns,
        })
    }

    /// Whether a wheel whose chain says `samples_to_pass` is to be held.
    fn holds(&self, samples_to_pass: Option<u64>) -> bool {
        samples_to_pass.is_some_and(|s| s > self.lead_samples)
    }
}

impl Daemon {
    /// Holds the serial wheels with no pass near and watches the others again (idle hold).
    fn update_holds(&mut self) {
        let Some(hold) = &self.idle_hold else {
            return;
        };
        for (wheel, input) in self.wheels.iter().zip(self.inputs.iter_mut()) {
            input.hold(&self.poller, hold.holds(wheel.samples_to_pass()));
        }
    }

    /// The sweep of the held wheels when it is due at `now_ns`: each is marked to be read.
    fn sweep_if_due(&mut self, now_ns: u64) {
        let Some(hold) = &mut self.idle_hold else {
            return;
        };
        if now_ns < hold.next_sweep_ns {
            return;
        }
        hold.next_sweep_ns = now_ns + hold.period_ns;
        for input in &mut self.inputs {
            input.sweep(now_ns);
        }
    }

    /// The processing loop; returns why it ended. Each pass: take what the sources have,
    /// publish status when due, keep systemd's watchdog fed, then sleep in the poller until
    /// a device is readable, a source thread wakes it, or the next duty is due.
    pub(super) fn serve(&mut self) -> &'static str {
        loop {
            let now_ns = sys::monotonic_ns();
            if self.schedule.deadline_ns.is_some_and(|d| now_ns >= d) {
                return "duration elapsed";
            }
            let more = self.take_inputs();
            self.update_holds();
            let now_ns = sys::monotonic_ns();
            self.publish_status_if_due(now_ns);
            self.feed_watchdog(now_ns);
            if self.inputs.iter().all(|i| matches!(i, WheelInput::Done)) {
                return "all sources finished";
            }
            if let Some(lead) = &self.budget_lead {
                self.poller
                    .set_lead(lead.lead(self.wheels.iter().map(WheelProcessor::samples_to_pass)));
            }
            // The next estimate's sample is loaned here, off the estimates' path.
            self.sinks.publisher.prepare_estimate();
            // A wheel that hit its per-pass limit has more: only look for new readiness.
            let sleep = if more {
                Duration::ZERO
            } else {
                let reopen = self.inputs.iter().filter_map(WheelInput::open_due).min();
                let sleep = self.schedule.sleep_for(now_ns, reopen);
                match &self.idle_hold {
                    Some(h) if self.inputs.iter().any(WheelInput::is_held) => {
                        sleep.min(Duration::from_nanos(h.next_sweep_ns.saturating_sub(now_ns)))
                    }
                    _ => sleep,
                }
            };
            let inputs = &mut self.inputs;
            let uninterrupted = self
                .poller
                .wait(sleep, |readiness, woke_ns| match readiness {
                    Readiness::Device { token, hangup } => {
                        if let Some(input) = inputs.get_mut(token as usize) {
                            input.mark_ready(token, hangup, woke_ns);
                        }
                    }
                    // A wheel's token is its slot.
                    Readiness::AllDevices => {
                        for (slot, input) in inputs.iter_mut().enumerate() {
                            input.mark_ready(slot as u64, false, woke_ns);
                        }
                    }
                    Readiness::Woken => {}
                });
            // iceoryx2 records SIGINT/SIGTERM; a signal also cuts the wait short. Reading the
            // flag takes iceoryx2's process-wide signal-handler lock (no system call: strace of
            // the loop shows none), so it is read on a signal and every IDLE_WAKE only.
            let now_ns = sys::monotonic_ns();
            self.sweep_if_due(now_ns);
            if !uninterrupted || now_ns >= self.schedule.next_signal_check_ns {
                self.schedule.next_signal_check_ns = now_ns + IDLE_WAKE.as_nanos() as u64;
                if self.node.wait(Duration::ZERO).is_err() {
                    return "signal";
                }
            }
        }
    }

    /// Takes up to [`MAX_INPUTS_PER_WHEEL`] inputs from every wheel's source and pushes them
    /// through the wheel; returns whether a wheel may have more.
    fn take_inputs(&mut self) -> bool {
        let Self {
            config,
            wheels,
            inputs,
            poller,
            sinks,
            instant_clock,
            ..
        } = self;
        let mut more = false;
        let (order, count) = service_order(wheels.iter().map(WheelProcessor::samples_to_pass));
        for &slot in &order[..count] {
            let (Some(wheel), Some(input)) = (wheels.get_mut(slot), inputs.get_mut(slot)) else {
                continue;
            };
            let mut taken = 0;
            while taken < MAX_INPUTS_PER_WHEEL {
                let Some(item) = input.poll(poller) else {
                    break;
                };
                taken += 1;
                take_input(wheel, item, sinks, instant_clock, config);
            }
            more |= taken == MAX_INPUTS_PER_WHEEL;
        }
        more
    }

    /// The status of every wheel at `now_ns`; `finished` reports a still-streaming source as
    /// finished (the last status, at shutdown).
    pub(super) fn status(&self, now_ns: u64, finished: bool) -> DaemonStatus {
        let mut status = DaemonStatus {
            monotonic_ns: now_ns,
            sequence: self.status_sequence,
            uptime_ns: now_ns - self.schedule.start_ns,
            wheel_count: self.wheels.len() as u32,
            ..DaemonStatus::default()
        };
        for w in &self.wheels {
            let mut s = w.status(now_ns);
            if finished && s.source_state == SourceState::Streaming as u32 {
                s.source_state = SourceState::Finished as u32;
            }
            status.wheels[w.index() as usize % MAX_WHEELS] = s;
        }
        status
    }

    /// Publishes the status on its period, and at once when a wheel turns stale or recovers,
    /// so a consumer learns of a dead wheel within the stale timeout plus one cycle.
    fn publish_status_if_due(&mut self, now_ns: u64) {
        let mut changed = false;
        for w in &self.wheels {
            let slot = w.index() as usize % MAX_WHEELS;
            let stale = w.is_stale(now_ns);
            changed |= stale != self.was_stale[slot];
            self.was_stale[slot] = stale;
        }
        let period_due = now_ns >= self.schedule.next_status_ns;
        if !changed && !period_due {
            return;
        }
        let status = self.status(now_ns, false);
        if self.sinks.publisher.publish_status(&status).is_err() {
            self.sinks.summary.send_failures += 1;
        }
        self.status_sequence += 1;
        if period_due {
            let s = &mut self.schedule;
            s.next_status_ns += s.status_period_ns;
            if s.next_status_ns < now_ns {
                s.next_status_ns = now_ns + s.status_period_ns;
            }
        }
    }

    fn feed_watchdog(&mut self, now_ns: u64) {
        if let (Some(n), Some(period)) = (&self.notifier, self.schedule.watchdog_ns)
            && now_ns >= self.schedule.next_watchdog_ns
        {
            let _ = n.watchdog();
            self.schedule.next_watchdog_ns = now_ns + period;
        }
    }
}

/// The order in which [`Daemon::take_inputs`] serves the wheels, as slots: the nearest pass
/// first (fewest [`samples_to_pass`](WheelProcessor::samples_to_pass), a wheel that cannot
/// tell last), ties in configured order. The bytes completing a pass then wait behind no other
/// wheel's work in the same wake-up; every wheel is still served on every pass of the loop.
/// At most [`MAX_WHEELS`] wheels (the configuration's limit); no allocation.
fn service_order(to_pass: impl Iterator<Item = Option<u64>>) -> ([usize; MAX_WHEELS], usize) {
    let mut keys = [(u64::MAX, 0usize); MAX_WHEELS];
    let mut count = 0;
    for (slot, s) in to_pass.take(MAX_WHEELS).enumerate() {
        keys[slot] = (s.unwrap_or(u64::MAX), slot);
        count = slot + 1;
    }
    keys[..count].sort_unstable();
    let mut order = [0usize; MAX_WHEELS];
    for (o, &(_, slot)) in order.iter_mut().zip(&keys[..count]) {
        *o = slot;
    }
    (order, count)
}

/// One input of a wheel's source: bytes and recorded frames go through the wheel, a state
/// change or a line from the source is logged under the wheel's name.
fn take_input(
    wheel: &mut WheelProcessor,
    item: Input<'_>,
    sinks: &mut Sinks,
    instant_clock: &sys::InstantClock,
    config: &Config,
) {
    let taken_ns = sys::monotonic_ns();
    // The host time of the bytes: when the poller reported the device readable (serial) or
    // the BLE thread received the notification; replayed frames have none and take the
    // loop's time. Estimates, staleness and lateness run on it.
    let held = matches!(item, Input::Bytes { held: true, .. });
    let receive_ns = match &item {
        Input::Bytes { ready_ns, .. } => Some(*ready_ns),
        Input::Notification(n) => Some(instant_clock.ns(n.received_at())),
        Input::Frame(_) | Input::State(..) | Input::Log(_) => None,
    };
    let times = InputTimes {
        received_ns: receive_ns.unwrap_or(taken_ns),
        receive_ns,
        taken_ns,
        held,
    };
    let line = match item {
        Input::Bytes { bytes, .. } => {
            return process_guarded(wheel, Data::Bytes(bytes), sinks, times);
        }
        Input::Notification(n) => {
            return process_guarded(wheel, Data::Bytes(n.bytes()), sinks, times);
        }
        Input::Frame(frame) => return process_guarded(wheel, Data::Frame(&frame), sinks, times),
        Input::State(state, line) => {
            wheel.set_state(state);
            line
        }
        Input::Log(line) => line,
    };
    let name = config
        .wheels
        .iter()
        .find(|w| w.index == wheel.index())
        .map_or("?", |w| w.name.as_str());
    let _ = sinks.log.try_send(format!("wheel {name}: {line}"));
}

/// When an input's data arrived and was taken ([`Sinks::on_event`] has the meaning of each).
#[derive(Clone, Copy)]
struct InputTimes {
    received_ns: u64,
    receive_ns: Option<u64>,
    taken_ns: u64,
    /// Read at a sweep of a held wheel.
    held: bool,
}

/// What a wheel is fed.
enum Data<'a> {
    Bytes(&'a [u8]),
    Frame(&'a Frame),
}

/// Feeds `data` through the wheel. A panic inside one wheel's chain (a bug: the chain is
/// written not to panic on any input) must not stop the other wheels: it is caught, that
/// wheel's chain starts afresh, and the next estimate carries GAP.
fn process_guarded(wheel: &mut WheelProcessor, data: Data<'_>, sinks: &mut Sinks, t: InputTimes) {
    if matches!(data, Data::Bytes(b) if b.is_empty()) {
        return;
    }
    let index = wheel.index() as usize;
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut on_event = |event: WheelEvent<'_>| {
            sinks.on_event(
                index,
                event,
                t.received_ns,
                t.receive_ns,
                t.taken_ns,
                t.held,
            )
        };
        match data {
            Data::Frame(frame) => wheel.process_recorded_frame(frame, t.received_ns, &mut on_event),
            Data::Bytes(bytes) => wheel.process_bytes(bytes, t.received_ns, &mut on_event),
        }
    }));
    if result.is_err() {
        wheel.reset_after_fault();
        let _ = sinks.log.try_send(format!(
            "wheel {}: the chain panicked on its input and was reset (fault {})",
            wheel.index(),
            wheel.counters().faults
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wheel_nearest_its_pass_is_served_first() {
        let order = |keys: &[Option<u64>]| {
            let (o, n) = service_order(keys.iter().copied());
            o[..n].to_vec()
        };
        assert_eq!(
            order(&[Some(900), Some(40), None, Some(40)]),
            vec![1, 3, 0, 2]
        );
        assert_eq!(order(&[None, None, None]), vec![0, 1, 2]);
        assert_eq!(order(&[Some(0)]), vec![0]);
        assert!(order(&[]).is_empty());
        // More than the configuration allows: the first MAX_WHEELS, each once.
        let many = vec![Some(5); MAX_WHEELS + 2];
        assert_eq!(order(&many), (0..MAX_WHEELS).collect::<Vec<_>>());
    }

    #[test]
    fn an_idle_sleep_lasts_idle_wake_or_a_longer_read_budget() {
        let sleep = |budget| {
            let mut s = Schedule::new(0, None, 1000, None, budget);
            s.next_status_ns = u64::MAX;
            s.sleep_for(1, None)
        };
        assert_eq!(sleep(Duration::ZERO), IDLE_WAKE);
        assert_eq!(sleep(Duration::from_millis(1)), IDLE_WAKE);
        // The budget and its longest lead.
        assert_eq!(sleep(Duration::from_millis(2)), Duration::from_millis(6));
        assert_eq!(sleep(Duration::from_millis(10)), Duration::from_millis(30));
    }

    #[test]
    fn a_due_status_waits_for_a_wake_up_within_the_longest_hold_only_with_a_budget() {
        let ms = |v: u64| v * 1_000_000;
        let sleep = |budget: u64, status_in_ms: u64| {
            let mut s = Schedule::new(0, None, 100, None, Duration::from_millis(budget));
            s.next_status_ns = ms(1) + ms(status_in_ms);
            s.sleep_for(ms(1), None)
        };
        // Without a budget the status ends the sleep when due.
        assert_eq!(sleep(0, 3), Duration::from_millis(3));
        // With one, the loop sleeps its longest hold (budget and lead) when the status is due
        // within it, and wakes for the status at most that hold late.
        assert_eq!(sleep(10, 3), Duration::from_millis(30));
        assert_eq!(sleep(10, 0), Duration::from_millis(30));
        assert_eq!(sleep(5, 1), Duration::from_millis(15));
        // A status overdue by more than the slack (the loop slept through it) is published at once.
        let mut s = Schedule::new(0, None, 100, None, Duration::from_millis(10));
        s.next_status_ns = ms(1);
        assert_eq!(s.sleep_for(ms(40), None), Duration::ZERO);
    }

    #[test]
    fn a_budget_lead_is_the_time_no_wheel_can_complete_a_pass() {
        let budget = Duration::from_millis(10);
        assert!(BudgetLead::new(Duration::ZERO, 8000.0).is_none());
        let lead = BudgetLead::new(budget, 8000.0).unwrap();
        let frame = tire_io::MAX_SAMPLES_PER_FRAME as u64;
        let at = |keys: &[Option<u64>]| lead.lead(keys.iter().copied());
        // The wheel nearest its pass sets it, less one frame, at 8 kHz.
        assert_eq!(
            at(&[Some(900), Some(frame + 80), Some(5000)]),
            Duration::from_millis(10)
        );
        assert_eq!(at(&[Some(frame + 8)]), Duration::from_millis(1));
        // A pass within a frame, or a wheel that cannot tell: no lead.
        assert_eq!(at(&[Some(3), Some(900)]), Duration::ZERO);
        assert_eq!(at(&[Some(900), None]), Duration::ZERO);
        assert_eq!(at(&[]), Duration::ZERO);
        // At most MAX_LEAD_BUDGETS budgets, also when no pass is in sight for long.
        assert_eq!(at(&[Some(u64::MAX - 1)]), budget * MAX_LEAD_BUDGETS);
        assert_eq!(at(&[Some(8000)]), budget * MAX_LEAD_BUDGETS);
    }
}
