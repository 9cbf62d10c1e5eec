//! The serial source on real pseudo-terminal pairs (`serialport::TTYPort::pair()`).
//!
//! Unplug is dropping the pty master (the reader sees a hang-up). Replug uses a path that
//! outlives the device, as a udev symlink does for a USB dongle: the source opens
//! `<tmp>/tty`, a symlink to the pty slave; the test creates a new pty pair and atomically
//! repoints the symlink (rename over it), and the source's reopen-with-backoff finds it.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use tire_io::node::{Pacing, SensorNode};
use tire_io::serial::{OnFull, SerialConfig, SerialSource, SourceEvent, SourceMessage};
use tire_io::{Continuity, Decoder, Encoder, EncoderConfig, RawSample, WheelPosition};

const DEADLINE: Duration = Duration::from_secs(30);

fn pty() -> (TTYPort, TTYPort, PathBuf) {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    // Let the writer wait for a busy reader instead of timing out after 100 ms.
    master.set_timeout(Duration::from_secs(20)).unwrap();
    let path = PathBuf::from(slave.name().expect("slave has a path"));
    (master, slave, path)
}

fn point(link: &Path, target: &Path) {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
}

fn config(path: &Path) -> SerialConfig {
    SerialConfig {
        backoff_initial: Duration::from_millis(10),
        backoff_max: Duration::from_millis(100),
        read_timeout: Duration::from_millis(20),
        ..SerialConfig::new(path)
    }
}

fn sample(wheel: u8, i: u32) -> RawSample {
    let x = i.wrapping_mul(2_654_435_761) ^ u32::from(wheel) << 29;
    RawSample {
        accel_counts: [
            (x % 4001) as i16 - 2000,
            ((x >> 11) % 4001) as i16 - 2000,
            ((x >> 5) % 2001) as i16,
        ],
        strain_counts: (x >> 9) as i16,
    }
}

/// Waits for an event matching `want`, feeding data chunks to `on_data` meanwhile.
fn wait_event(
    source: &SerialSource,
    mut on_data: impl FnMut(&[u8]),
    want: impl Fn(&SourceEvent) -> bool,
) -> SourceEvent {
    let t0 = Instant::now();
    while t0.elapsed() < DEADLINE {
        match source.recv_timeout(Duration::from_millis(50)) {
            Some(SourceMessage::Data(chunk)) => on_data(&chunk),
            Some(SourceMessage::Event(e)) if want(&e) => return e,
            _ => {}
        }
    }
    panic!("no matching event within {DEADLINE:?}");
}

#[test]
fn sixty_seconds_of_four_wheels_arrive_complete() {
    const SECONDS: u32 = 60;
    const RATE: u32 = 8000;
    let total = SECONDS * RATE;
    let (master, _slave, path) = pty();
    let source = SerialSource::spawn(SerialConfig {
        on_full: OnFull::Block,
        ..config(&path)
    })
    .unwrap();
    wait_event(
        &source,
        |_| {},
        |e| matches!(e, SourceEvent::Connected { .. }),
    );

    // One pty carries all four wheels, interleaved as a BLE dongle would forward them;
    // unpaced, so the minute of data takes as long as the pty and reader take.
    // The writer hands the master back: closing it would hang up the pty and discard bytes
    // the reader has not read yet.
    let writer = std::thread::spawn(move || {
        let mut master = master;
        let mut node = SensorNode::new(&mut master, Pacing::Unpaced);
        for wheel in 0..4u8 {
            let samples = Box::new((0..total).map(move |i| sample(wheel, i)))
                as Box<dyn Iterator<Item = RawSample> + Send>;
            node = node
                .stream(
                    EncoderConfig {
                        wheel: WheelPosition(wheel),
                        node_id: 0x100 + u16::from(wheel),
                        ..EncoderConfig::default()
                    },
                    samples,
                )
                .unwrap();
        }
        (node.run(None).unwrap(), master)
    });

    let mut decoder = Decoder::default();
    let mut next_sample = [0u32; 4];
    let mut bad_samples = 0u64;
    let t0 = Instant::now();
    while next_sample.iter().any(|&n| n < total) && t0.elapsed() < Duration::from_secs(120) {
        let Some(SourceMessage::Data(chunk)) = source.recv_timeout(Duration::from_millis(100))
        else {
            continue;
        };
        for item in decoder.feed(&chunk) {
            let d = item.expect("no corrupt frame on a clean pty");
            let w = usize::from(d.frame.header.wheel.0);
            assert_eq!(d.frame.header.first_sample, next_sample[w], "wheel {w}");
            assert!(matches!(
                d.continuity,
                Continuity::First | Continuity::InOrder
            ));
            for (j, s) in d.frame.samples().iter().enumerate() {
                if *s != sample(w as u8, next_sample[w] + j as u32) {
                    bad_samples += 1;
                }
            }
            next_sample[w] += d.frame.samples().len() as u32;
        }
    }
    let elapsed = t0.elapsed();
    let (node_stats, _master) = writer.join().unwrap();
    eprintln!(
        "60 s of 4-wheel data ({} bytes) through one pty in {elapsed:?}",
        node_stats.bytes_written
    );
    assert_eq!(
        next_sample, [total; 4],
        "every sample of every wheel arrived"
    );
    assert_eq!(bad_samples, 0);
    let frames_per_wheel = u64::from(total.div_ceil(27));
    assert_eq!(node_stats.frames_written, 4 * frames_per_wheel);
    assert_eq!(node_stats.frames_dropped, 0);
    let s = decoder.stats();
    assert_eq!(s.frames, 4 * frames_per_wheel);
    assert_eq!(
        (s.gaps, s.crc_errors, s.resyncs, s.duplicates, s.reordered),
        (0, 0, 0, 0, 0)
    );
    assert_eq!(source.stats().dropped_bytes(), 0);
    assert_eq!(source.stats().bytes_read(), node_stats.bytes_written);
}

#[test]
fn unplug_and_replug_reconnects_and_reports_each_state_change() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let (mut master, slave, slave_path) = pty();
    point(&link, &slave_path);
    let source = SerialSource::spawn(config(&link)).unwrap();
    let connected = wait_event(
        &source,
        |_| {},
        |e| matches!(e, SourceEvent::Connected { .. }),
    );
    assert!(matches!(
        connected,
        SourceEvent::Connected { reconnects: 0, .. }
    ));

    let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
    let push_frames = |out: &mut dyn std::io::Write, n: usize, enc: &mut Encoder| {
        let mut sent = 0;
        let mut i = enc.next_sample_counter();
        while sent < n {
            if let Some(f) = enc.push(sample(0, i)) {
                out.write_all(f.as_bytes()).unwrap();
                sent += 1;
            }
            i += 1;
        }
    };
    push_frames(&mut master, 10, &mut enc);
    // Half a frame, then the unplug: the reader must not glue it to what follows.
    let partial = enc.clone().push_n_partial();
    master.write_all(&partial).unwrap();

    let mut decoder = Decoder::default();
    let mut frames = Vec::new();
    let t0 = Instant::now();
    while frames.len() < 10 && t0.elapsed() < DEADLINE {
        if let Some(SourceMessage::Data(chunk)) = source.recv_timeout(Duration::from_millis(50)) {
            frames.extend(decoder.feed(&chunk).map(Result::unwrap));
        }
    }
    assert_eq!(frames.len(), 10);

    // Unplug.
    drop(master);
    drop(slave);
    wait_event(
        &source,
        |c| frames.extend(decoder.feed(c).filter_map(Result::ok)),
        |e| matches!(e, SourceEvent::Disconnected { .. }),
    );
    decoder.discard_partial();
    wait_event(
        &source,
        |_| {},
        |e| matches!(e, SourceEvent::OpenFailed { .. }),
    );

    // Five frames are lost while unplugged; the node keeps counting.
    for _ in 0..5 * 27 {
        let _ = enc.push(RawSample::default());
    }
    // Replug: a new pty at the same path.
    let (mut master2, _slave2, slave2_path) = pty();
    point(&link, &slave2_path);
    let connected = wait_event(
        &source,
        |_| {},
        |e| matches!(e, SourceEvent::Connected { .. }),
    );
    assert!(matches!(
        connected,
        SourceEvent::Connected { reconnects: 1, .. }
    ));
    push_frames(&mut master2, 10, &mut enc);
    let mut after = Vec::new();
    let t0 = Instant::now();
    while after.len() < 10 && t0.elapsed() < DEADLINE {
        if let Some(SourceMessage::Data(chunk)) = source.recv_timeout(Duration::from_millis(50)) {
            after.extend(decoder.feed(&chunk).map(Result::unwrap));
        }
    }
    assert_eq!(after.len(), 10);
    assert_eq!(
        after[0].continuity,
        Continuity::Gap {
            missing_samples: 5 * 27,
            missing_frames: 5
        }
    );
    assert!(
        after[1..]
            .iter()
            .all(|d| d.continuity == Continuity::InOrder)
    );
    assert_eq!(source.stats().connects(), 2);
    assert_eq!(source.stats().disconnects(), 1);
}

#[test]
fn a_stalled_consumer_loses_counted_bytes_not_the_reader() {
    let (mut master, _slave, path) = pty();
    let source = SerialSource::spawn(SerialConfig {
        queue_chunks: 2,
        chunk_bytes: 256,
        on_full: OnFull::DropNewest,
        ..config(&path)
    })
    .unwrap();
    wait_event(
        &source,
        |_| {},
        |e| matches!(e, SourceEvent::Connected { .. }),
    );
    // Hold both buffers, then write more than they can take.
    let mut held = Vec::new();
    master.write_all(&[1u8; 256]).unwrap();
    let t0 = Instant::now();
    while held.len() < 2 && t0.elapsed() < DEADLINE {
        if let Some(SourceMessage::Data(c)) = source.recv_timeout(Duration::from_millis(50)) {
            held.push(c);
        }
        if held.len() == 1 {
            master.write_all(&[2u8; 256]).unwrap();
        }
    }
    master.write_all(&[3u8; 10_000]).unwrap();
    let t0 = Instant::now();
    while source.stats().bytes_read() < 10_512 && t0.elapsed() < DEADLINE {
        std::thread::sleep(Duration::from_millis(5));
    }
    let held_bytes: usize = held.iter().map(|c| c.len()).sum();
    assert_eq!(
        source.stats().dropped_bytes() + held_bytes as u64,
        source.stats().bytes_read()
    );
    assert!(source.stats().dropped_bytes() >= 10_000);
    // Returning the buffers lets data flow again.
    drop(held);
    master.write_all(&[4u8; 100]).unwrap();
    let got = wait_data(&source);
    assert!(got.iter().all(|&b| b == 4));
}

fn wait_data(source: &SerialSource) -> Vec<u8> {
    let t0 = Instant::now();
    while t0.elapsed() < DEADLINE {
        if let Some(SourceMessage::Data(c)) = source.recv_timeout(Duration::from_millis(50)) {
            return c.to_vec();
        }
    }
    panic!("no data");
}

#[test]
fn a_missing_device_is_retried_with_growing_backoff() {
    let dir = tempfile::tempdir().unwrap();
    let source = SerialSource::spawn(config(&dir.path().join("absent"))).unwrap();
    let mut delays = Vec::new();
    while delays.len() < 5 {
        if let SourceEvent::OpenFailed {
            attempt, retry_in, ..
        } = wait_event(
            &source,
            |_| {},
            |e| matches!(e, SourceEvent::OpenFailed { .. }),
        ) {
            assert_eq!(attempt as usize, delays.len() + 1);
            delays.push(retry_in);
        }
    }
    assert_eq!(
        delays,
        [10, 20, 40, 80, 100].map(Duration::from_millis).to_vec()
    );
    source.stop();
}

trait Partial {
    fn push_n_partial(self) -> Vec<u8>;
}

impl Partial for Encoder {
    /// The first half of the wire bytes of this encoder's next frame.
    fn push_n_partial(mut self) -> Vec<u8> {
        let mut i = 0;
        loop {
            if let Some(f) = self.push(sample(9, i)) {
                let b = f.as_bytes();
                return b[..b.len() / 2].to_vec();
            }
            i += 1;
        }
    }
}

#[test]
fn a_parked_consumer_is_woken_per_chunk_and_chunks_carry_their_receive_time() {
    let (mut master, _slave, path) = pty();
    let source = SerialSource::spawn(SerialConfig {
        wake: Some(std::thread::current()),
        ..config(&path)
    })
    .unwrap();
    // The Connected event alone wakes us: park until it is there (never polling on a timer;
    // the 10 s bound only keeps a broken wake-up from hanging the test).
    let t0 = Instant::now();
    loop {
        match source.try_recv() {
            Some(SourceMessage::Event(SourceEvent::Connected { .. })) => break,
            Some(_) => {}
            None => {
                assert!(t0.elapsed() < DEADLINE, "never woken for Connected");
                std::thread::park_timeout(Duration::from_secs(10));
            }
        }
    }
    for round in 0..5u8 {
        let before = Instant::now();
        master.write_all(&[round + 1; 100]).unwrap();
        master.flush().unwrap();
        let mut got = 0usize;
        while got < 100 {
            match source.try_recv() {
                Some(SourceMessage::Data(chunk)) => {
                    // Read after the write began, and before we took it off the queue.
                    assert!(chunk.received_at() >= before);
                    assert!(chunk.received_at() <= Instant::now());
                    assert!(chunk.iter().all(|&b| b == round + 1));
                    got += chunk.len();
                }
                Some(SourceMessage::Event(e)) => panic!("unexpected event {e:?}"),
                None => {
                    // A park without a wake-up would sleep the full 10 s and fail below.
                    let parked = Instant::now();
                    std::thread::park_timeout(Duration::from_secs(10));
                    assert!(
                        parked.elapsed() < Duration::from_secs(9),
                        "round {round}: the reader did not unpark the consumer"
                    );
                }
            }
        }
        assert_eq!(got, 100);
    }
    source.stop();
}
