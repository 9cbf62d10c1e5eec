//! Where a wheel's events go: the publisher, the recorder's queue, the log and the run's
//! counters.

use std::sync::mpsc::SyncSender;

use super::RunSummary;
use crate::payload::MAX_WHEELS;
use crate::publish::DaemonPublisher;
use crate::recorder::RecordMessage;
use crate::sys;
use crate::wheel::{Rejection, WheelEvent};

/// Where the loop's results go: the iceoryx2 publisher, the recorder's queue, the log queue
/// and the run's counters. Apart from the wheels so one wheel's events can be handled while
/// the loop holds that wheel.
pub(super) struct Sinks {
    pub(super) publisher: DaemonPublisher,
    pub(super) record_tx: Option<SyncSender<RecordMessage>>,
    pub(super) log: SyncSender<String>,
    pub(super) summary: RunSummary,
    /// A wheel's rejected frames are logged once (the count is in the status): a
    /// mis-configured node would otherwise flood the log at its frame rate.
    pub(super) rejection_logged: [bool; MAX_WHEELS],
    pub(super) chain_rate_hz: f32,
}

impl Sinks {
    /// Hands one wheel event on. `receive_ns` is the host receive time of the bytes (`None`
    /// for replayed frames, which have none), `taken_ns` when the loop took them.
    pub(super) fn on_event(
        &mut self,
        wheel: usize,
        event: WheelEvent<'_>,
        received_ns: u64,
        receive_ns: Option<u64>,
        taken_ns: u64,
        held: bool,
    ) {
        match event {
            WheelEvent::Frame(frame) => self.record(|| RecordMessage::Frame {
                log_time_ns: received_ns,
                frame: *frame,
            }),
            WheelEvent::Estimate {
                published,
                chain,
                node_id,
            } => {
                let publishing_ns = sys::monotonic_ns();
                if self.publisher.publish_estimate(published).is_err() {
                    self.summary.send_failures += 1;
                } else if let Some(receive_ns) = receive_ns {
                    self.summary.latency.record(
                        receive_ns,
                        taken_ns,
                        publishing_ns,
                        sys::monotonic_ns(),
                    );
                    self.summary.latency.from_held_reads += u64::from(held);
                }
                self.summary.estimates[published.wheel as usize % MAX_WHEELS] += 1;
                self.record(|| RecordMessage::Estimate {
                    log_time_ns: received_ns,
                    node_id,
                    chain: *chain,
                    published: *published,
                });
            }
            WheelEvent::Rejected { node_id, reason } => {
                let logged = &mut self.rejection_logged[wheel % MAX_WHEELS];
                if !*logged {
                    *logged = true;
                    let _ = self.log.try_send(format!(
                        "wheel {wheel}: frames of node {node_id} rejected ({}); counted in the \
                         status as rejected_frames",
                        rejection_text(reason, self.chain_rate_hz)
                    ));
                }
            }
            WheelEvent::Restart | WheelEvent::ForeignStream { .. } => {}
        }
    }

    /// Queues the record `message` makes without waiting; a full queue drops it (counted).
    /// Without a recorder the message is never made (a frame's is a 600-byte copy).
    #[inline]
    fn record(&mut self, message: impl FnOnce() -> RecordMessage) {
        if let Some(tx) = &self.record_tx
            && tx.try_send(message()).is_err()
        {
            self.summary.records_dropped += 1;
        }
    }
}

/// Log text for a rejected frame.
fn rejection_text(reason: Rejection, chain_rate_hz: f32) -> String {
    match reason {
        Rejection::SampleRate { header_hz } => {
            format!(
                "the node samples at {header_hz} Hz, the chain is configured for {chain_rate_hz} Hz"
            )
        }
        Rejection::WheelPosition { header, expected } => {
            format!("the node says it is wheel {header}, this slot expects wheel {expected}")
        }
    }
}
