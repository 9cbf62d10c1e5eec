//! `tire sim --pty`: the emulator prints a pty path and streams real-time frames into it;
//! the tire-io serial source and decoder read them complete. (Simulated data.)

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tire_io::serial::{SerialConfig, SerialSource, SourceMessage};
use tire_io::{Continuity, Decoder};

#[test]
fn pty_mode_streams_four_wheels_in_real_time() {
    let duration_s = 1.5;
    let mut child = Command::new(env!("CARGO_BIN_EXE_tire"))
        .args(["sim", "--pty", "--wheels", "4", "--speed-kmh", "40"])
        .args(["--duration-s", &duration_s.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tire sim starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let path = line.trim().to_string();
    assert!(path.starts_with("/dev/pts/"), "{path:?}");
    let t0 = Instant::now();
    let source = SerialSource::spawn(SerialConfig::new(&path)).unwrap();
    let mut decoder = Decoder::default();
    let mut samples = [0u64; 4];
    let expected = (duration_s * 8000.0) as u64;
    while samples.iter().any(|&n| n < expected) && t0.elapsed() < Duration::from_secs(30) {
        if let Some(SourceMessage::Data(chunk)) = source.recv_timeout(Duration::from_millis(50)) {
            for item in decoder.feed(&chunk) {
                let d = item.expect("clean pty");
                assert!(matches!(
                    d.continuity,
                    Continuity::First | Continuity::InOrder
                ));
                samples[usize::from(d.frame.header.wheel.0)] += d.frame.samples().len() as u64;
            }
        }
    }
    let elapsed = t0.elapsed();
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(status.success(), "{stderr}");
    assert_eq!(samples, [expected; 4], "{stderr}");
    // Paced like a node: 1.5 s of data cannot all have arrived much sooner than 1.5 s after
    // the path was printed (the reader attached within milliseconds of it).
    assert!(
        elapsed >= Duration::from_secs_f64(duration_s * 0.9),
        "{elapsed:?}"
    );
    assert_eq!(decoder.stats().gaps, 0);
}
