//! Four simulated sensor nodes on four pseudo-terminals, for `daemon_load.py`: the daemon
//! reads the pty slaves with `--serial`, exactly as it reads a BLE dongle or UART bridge, and
//! the simulation runs in *this* process so the daemon's CPU and memory are its own.
//!
//! Prints one slave path per line, then `ready`; streams after a line arrives on stdin (so
//! the pty buffers do not fill before the daemon reads them). Each wheel: tire-sim at a
//! constant speed on a road with a 5 m fresh-snow patch every 40 m (all data simulated),
//! framed by `tire_io::Encoder` (27 samples per frame), written at sensor pace (one frame
//! every 27 / 8000 s, absolute schedule, so a late write is caught up, not accumulated).

#[path = "../../benches/common/mod.rs"]
mod common;

use std::io::{BufRead, Write};
use std::time::{Duration, Instant};

use clap::Parser;
use serialport::{SerialPort, TTYPort};
use tire_io::WheelPosition;

/// Simulated sensor nodes on ptys.
#[derive(Debug, Parser)]
struct Args {
    /// Wheels (one pty each).
    #[arg(long, default_value_t = 4)]
    wheels: u8,
    /// Constant speed, km/h.
    #[arg(long, default_value_t = 50.0)]
    speed_kmh: f64,
    /// Seconds of signal per wheel.
    #[arg(long, default_value_t = 75.0)]
    duration_s: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let mut nodes = Vec::new();
    for k in 0..args.wheels {
        let counts = common::simulated_counts(args.speed_kmh, args.duration_s, 200 + u64::from(k));
        let frames = common::encode(&counts, u16::from(k) + 1, WheelPosition(k));
        let (master, slave) = TTYPort::pair()?;
        println!("{}", slave.name().ok_or("pty slave without a name")?);
        nodes.push((master, slave, frames));
    }
    println!("ready");
    std::io::stdout().flush()?;
    let mut go = String::new();
    std::io::stdin().lock().read_line(&mut go)?;

    let frame_s = 27.0 / common::SAMPLE_RATE_HZ;
    let start = Instant::now();
    let threads: Vec<_> = nodes
        .into_iter()
        .map(|(mut master, slave, frames)| {
            std::thread::spawn(move || {
                let _keep_open = slave;
                let mut late = 0u64;
                for (j, f) in frames.iter().enumerate() {
                    let due = start + Duration::from_secs_f64((j + 1) as f64 * frame_s);
                    let now = Instant::now();
                    if due > now {
                        std::thread::sleep(due - now);
                    } else if now - due > Duration::from_millis(5) {
                        late += 1;
                    }
                    if master.write_all(f).is_err() {
                        break;
                    }
                }
                late
            })
        })
        .collect();
    let late: u64 = threads.into_iter().map(|t| t.join().unwrap_or(0)).sum();
    eprintln!("sensor_feeder: done, {late} frames written more than 5 ms late");
    Ok(())
}
