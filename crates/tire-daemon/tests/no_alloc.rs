//! The per-sample path allocates nothing after start-up: bytes → decoder (including a CRC
//! error and a lost frame) → gap handling → estimator → payload, plus the status snapshot,
//! under a counting global allocator. Publishing through iceoryx2 0.10 is measured apart:
//! its `loan` allocates (and `send` frees) one small block per sample, which this test pins.
//! An estimate's sample is loaned ahead (`DaemonPublisher::prepare_estimate`, as the daemon
//! does before each wait), so publishing an estimate allocates nothing either.

mod common;

use std::alloc::System;

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, Stats, StatsAlloc};
use tire_daemon::payload::{DaemonStatus, EstimatePayload, MAX_WHEELS, flags};
use tire_daemon::publish::{DaemonPublisher, EstimateSubscriber};
use tire_daemon::wheel::{WheelEvent, WheelProcessor};
use tire_dsp::ChainConfig;
use tire_io::sim::raw_sample;
use tire_io::{Decoder, Encoder, EncoderConfig, Layout};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

fn add(total: &mut Stats, d: Stats) {
    total.allocations += d.allocations;
    total.deallocations += d.deallocations;
    total.reallocations += d.reallocations;
    total.bytes_allocated += d.bytes_allocated;
    total.bytes_deallocated += d.bytes_deallocated;
    total.bytes_reallocated += d.bytes_reallocated;
}

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

// Runs without the libtest harness (`harness = false`): the harness's own threads allocate
// now and then (output capture, timers), which a global counter cannot tell from ours.
fn main() {
    the_processing_loop_body_allocates_nothing_after_start_up();
    println!("1 passed, 0 failed");
}

fn the_processing_loop_body_allocates_nothing_after_start_up() {
    // Start-up: allocate freely.
    let model = tire_nn::Model::load(common::any_model()).unwrap();
    let mut wheel =
        WheelProcessor::new(0, model.network, &ChainConfig::default(), 100_000_000).unwrap();
    let service = common::unique_service("noalloc");
    let node = common::test_node();
    let status_service = format!("{service}/status");
    let publisher = DaemonPublisher::new(&node, &service, &status_service).unwrap();
    let subscriber = EstimateSubscriber::new(&node, &service).unwrap();

    // 4 s of cement at 30 km/h (16 revolutions) on the wire. The frame holding the patch
    // entry of pass 7 loses a byte to corruption (CRC error) and the one holding the entry of
    // pass 11 is lost altogether: two gaps, each inside a pass window (simulator truth).
    let scenario = Scenario::constant(30.0 / 3.6, Road::uniform(SurfaceKind::Cement), 4.0, 5);
    let mut sim = Simulator::new(&scenario).unwrap();
    let samples: Vec<_> = sim.by_ref().collect();
    let passes = sim.take_passes();
    let frame_of = |pass: usize| (passes[pass].entry_s * 8000.0) as usize / 27;
    let (corrupt, lose) = (frame_of(7), frame_of(11));
    let mut encoder = Encoder::new(EncoderConfig::default()).unwrap();
    let mut wire = Vec::new();
    let mut frame_index = 0;
    for s in samples {
        let raw = raw_sample(&s, Layout::Full);
        if let Some(frame) = encoder.push(raw) {
            let mut bytes = frame.as_bytes().to_vec();
            if frame_index == corrupt {
                // Flip a payload byte (not a COBS code byte): the first flip that a fresh
                // decoder rejects with a CRC error.
                let original = bytes.clone();
                for at in 20..bytes.len() - 1 {
                    bytes = original.clone();
                    bytes[at] ^= 0x01;
                    let mut probe = Decoder::default();
                    let _ = probe.feed(&bytes).count();
                    if bytes[at] != 0 && probe.stats().crc_errors == 1 {
                        break;
                    }
                }
            }
            if frame_index != lose {
                wire.extend_from_slice(&bytes);
            }
            frame_index += 1;
        }
    }
    let warm_up = wire.len() / 6;

    // Estimates of one chunk are buffered in a fixed array, so processing and publishing can
    // be measured apart.
    let mut pending = [EstimatePayload::default(); 64];
    let process =
        |wheel: &mut WheelProcessor, bytes: &[u8], pending: &mut [EstimatePayload; 64]| {
            let now = tire_daemon::monotonic_ns();
            let mut n = 0;
            wheel.process_bytes(bytes, now, &mut |event| {
                if let WheelEvent::Estimate { published: e, .. } = event {
                    pending[n % 64] = *e;
                    n += 1;
                }
            });
            let mut status = DaemonStatus {
                monotonic_ns: now,
                wheel_count: 1,
                ..DaemonStatus::default()
            };
            status.wheels[wheel.index() as usize % MAX_WHEELS] = wheel.status(now);
            let _ = wheel.is_stale(now);
            (n.min(64), status)
        };
    // Each estimate's sample is loaned ahead, outside the regions, as the daemon loans it
    // before each wait; the status loans its own.
    let publish = |estimates: &[EstimatePayload],
                   status: &DaemonStatus,
                   publishing: &mut Stats,
                   status_publishing: &mut Stats| {
        for e in estimates {
            publisher.prepare_estimate();
            let region = Region::new(GLOBAL);
            publisher.publish_estimate(e).unwrap();
            add(publishing, region.change());
        }
        let region = Region::new(GLOBAL);
        publisher.publish_status(status).unwrap();
        add(status_publishing, region.change());
    };

    // Warm-up pass: iceoryx2 connects the subscriber on the first sends.
    let mut ignored = (Stats::default(), Stats::default());
    for chunk in wire[..warm_up].chunks(4096) {
        let (n, status) = process(&mut wheel, chunk, &mut pending);
        publish(&pending[..n], &status, &mut ignored.0, &mut ignored.1);
    }
    // A second preparation keeps the sample already held: it loans (and allocates) nothing.
    publisher.prepare_estimate();
    let region = Region::new(GLOBAL);
    publisher.prepare_estimate();
    let again = region.change();
    assert_eq!(
        (again.allocations, again.deallocations),
        (0, 0),
        "{again:?}"
    );

    let mut processing = Stats::default();
    let mut publishing = Stats::default();
    let mut status_publishing = Stats::default();
    let mut estimates = 0usize;
    let mut gap_flagged = 0usize;
    let mut valid = 0usize;
    let mut status_sends = 0usize;
    for chunk in wire[warm_up..].chunks(4096) {
        let region = Region::new(GLOBAL);
        let (n, status) = process(&mut wheel, chunk, &mut pending);
        add(&mut processing, region.change());
        publish(
            &pending[..n],
            &status,
            &mut publishing,
            &mut status_publishing,
        );
        status_sends += 1;
        estimates += n;
        gap_flagged += pending[..n]
            .iter()
            .filter(|e| e.flags & flags::GAP != 0)
            .count();
        valid += pending[..n].iter().filter(|e| e.is_valid()).count();
        // A gapped revolution yields no estimate; none may pretend to be near one.
        for e in &pending[..n] {
            for gapped in [7, 11] {
                assert!((e.sensor_time_s() - passes[gapped].entry_s).abs() > 0.05);
            }
        }
    }

    // Our path: nothing at all.
    assert_eq!(
        (
            processing.allocations,
            processing.reallocations,
            processing.bytes_allocated
        ),
        (0, 0, 0),
        "processing: {processing:?}"
    );
    // An estimate with its sample loaned ahead: no allocation; its send frees the block
    // iceoryx2 0.10's loan allocated (a reference-counted ChunkMutSharedState).
    assert_eq!(publishing.allocations, 0, "publishing: {publishing:?}");
    assert_eq!(
        publishing.deallocations, estimates,
        "publishing: {publishing:?}"
    );
    // The status loans in the call: one small block per send, pinned so a change shows up.
    assert_eq!(
        status_publishing.allocations, status_sends,
        "status: {status_publishing:?}"
    );
    assert_eq!(
        status_publishing.deallocations, status_sends,
        "status: {status_publishing:?}"
    );
    assert!(
        status_publishing.bytes_allocated <= 64 * status_sends,
        "status: {status_publishing:?}"
    );
    eprintln!(
        "{estimates} estimates, {status_sends} status sends; processing {processing:?}; \
         publishing {publishing:?}; status {status_publishing:?}"
    );

    // The paths that matter were exercised inside the regions.
    let stats = *wheel.decoder_stats();
    assert!(estimates >= 10, "estimates in region: {estimates}");
    assert_eq!(stats.crc_errors, 1, "{stats:?}");
    // The corrupted frame and the lost frame are both gaps of one frame (27 samples) each; only
    // the revolutions they touch are flagged.
    assert_eq!((stats.gaps, stats.missing_samples), (2, 54), "{stats:?}");
    // The chain drops each gapped revolution; the next estimate carries GAP (and is not
    // VALID: its period spans the gap); every other one is clean.
    assert_eq!(gap_flagged, 2, "gap-flagged estimates");
    assert_eq!(valid, estimates - 2, "valid estimates");
    assert!(
        !subscriber
            .wait_and_receive(core::time::Duration::ZERO)
            .is_empty()
    );
}
