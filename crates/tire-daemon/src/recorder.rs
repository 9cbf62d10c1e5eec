//! The MCAP recorder thread: frames and estimates reach it through a bounded queue, so the
//! processing loop never writes a file itself.

use std::sync::mpsc::{self, SyncSender};
use std::thread::JoinHandle;

use tire_io::record::{RecordError, Recorder, RecorderStats};
use tire_io::records::RecordedEstimate;
use tire_io::{Frame, WheelPosition};
use tire_nn::FrictionEstimate;

use crate::daemon::DaemonError;
use crate::payload::{EstimatePayload, flags};

/// Messages queued for the recorder thread; beyond that records are dropped and counted.
const RECORD_QUEUE: usize = 8192;

#[allow(
    clippy::large_enum_variant,
    reason = "sent through a bounded channel; boxing the frame would allocate per frame on the processing thread"
)]
pub(crate) enum RecordMessage {
    Frame {
        log_time_ns: u64,
        frame: Frame,
    },
    Estimate {
        log_time_ns: u64,
        node_id: u16,
        chain: FrictionEstimate,
        published: EstimatePayload,
    },
}

pub(crate) fn spawn_recorder(
    mut recorder: Recorder<std::io::BufWriter<std::fs::File>>,
) -> Result<(SyncSender<RecordMessage>, JoinHandle<Option<RecorderStats>>), DaemonError> {
    let (tx, rx) = mpsc::sync_channel::<RecordMessage>(RECORD_QUEUE);
    let handle = std::thread::Builder::new()
        .name("mcap recorder".to_owned())
        .spawn(move || {
            for msg in rx {
                let result = match msg {
                    RecordMessage::Frame { log_time_ns, frame } => {
                        recorder.write_frame(log_time_ns, &frame)
                    }
                    RecordMessage::Estimate {
                        log_time_ns,
                        node_id,
                        chain,
                        published,
                    } => {
                        let (features, estimate) = RecordedEstimate {
                            wheel: WheelPosition(published.wheel as u8),
                            node_id,
                            entry_s: published.sensor_time_s(),
                            features: &chain.features,
                            mu: published.mu,
                            confidence: published.confidence,
                            flags: published.flags,
                            flag_names: flags::names(published.flags).map(str::to_owned).collect(),
                        }
                        .records();
                        // Features of a degenerate pass can be non-finite; the recorder
                        // refuses and counts them, which is what we want.
                        let _ = recorder.write_features(log_time_ns, &features);
                        recorder.write_estimate(log_time_ns, &estimate)
                    }
                };
                if let Err(e) = result
                    && !matches!(e, RecordError::NonFinite { .. })
                {
                    eprintln!("tire-daemon: recording: {e}");
                }
            }
            match recorder.finish() {
                Ok(stats) => Some(stats),
                Err(e) => {
                    eprintln!("tire-daemon: closing the recording failed: {e}");
                    None
                }
            }
        })
        .map_err(|source| DaemonError::Spawn {
            name: "mcap recorder",
            source,
        })?;
    Ok((tx, handle))
}
