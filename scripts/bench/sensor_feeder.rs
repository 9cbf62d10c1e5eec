//! Four simulated sensor nodes on four pseudo-terminals, for `daemon_load.py`: the daemon
//! reads the pty slaves with `--serial`, exactly as it reads a BLE dongle or UART bridge, and
//! the simulation runs in *this* process so the daemon's CPU and memory are its own.
//!
//! Prints one slave path per line, then `ready`; streams after a line arrives on stdin (so
//! the pty buffers do not fill before the daemon reads them). Each wheel: tire-sim at a
//! constant speed on a road with a 10 m fresh-snow patch every 40 m (all data simulated),
//! through a `tire_io::node::SensorNode` on a `tire_io::serial::Pty` (27 samples per frame,
//! layout 1), written at sensor pace (each frame when its last sample would have been
//! acquired, on an absolute schedule, so a late write is caught up, not accumulated).
//!
//! The signals are simulated before `ready` and only encoded and written while streaming: in
//! a car the nodes are microcontrollers of their own, and a simulation running beside the
//! daemon on the same cores would take its caches and bill the daemon for the misses.
//! `--live` simulates while streaming instead (the node behaviour of
//! `tire_io::sim::SimulatedNode`), to measure what that costs the daemon.

#[path = "../../benches/common/mod.rs"]
mod common;

use std::io::{BufRead, Write};
use std::time::Duration;

use clap::Parser;
use tire_io::node::{Pacing, SensorNode};
use tire_io::serial::Pty;
use tire_io::sim::WireSamples;
use tire_io::{EncoderConfig, RawSample, WheelPosition};
use tire_sim::{Scenario, Simulator, kmh_to_mps};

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
    /// Simulate while streaming (beside the daemon) instead of before.
    #[arg(long)]
    live: bool,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let v = kmh_to_mps(args.speed_kmh);
    let mut nodes = Vec::new();
    for k in 0..args.wheels {
        let road = common::patchy_road(v * args.duration_s);
        let scenario = Scenario::constant(v, road, args.duration_s, 200 + u64::from(k));
        let sim = Simulator::new(&scenario)?;
        let config = EncoderConfig {
            node_id: u16::from(k) + 1,
            wheel: WheelPosition(k),
            ..EncoderConfig::default()
        };
        let samples = WireSamples::new(sim, config.layout);
        let samples: Box<dyn Iterator<Item = RawSample> + Send> = if args.live {
            Box::new(samples)
        } else {
            Box::new(samples.collect::<Vec<_>>().into_iter())
        };
        // A frame the daemon does not take within a second is dropped and counted.
        let pty = Pty::create(Duration::from_secs(1))?;
        println!("{}", pty.path().display());
        nodes.push((pty, config, samples));
    }
    println!("ready");
    std::io::stdout().flush()?;
    let mut go = String::new();
    std::io::stdin().lock().read_line(&mut go)?;

    let threads: Vec<_> = nodes
        .into_iter()
        .map(|(mut pty, config, samples)| {
            std::thread::spawn(move || {
                SensorNode::new(&mut pty.master, Pacing::RealTime)
                    .stream(config, samples)?
                    .run(None)
            })
        })
        .collect();
    let mut dropped = 0;
    for t in threads {
        if let Ok(Ok(stats)) = t.join() {
            dropped += stats.frames_dropped;
        }
    }
    eprintln!("sensor_feeder: done, {dropped} frames dropped (the reader did not drain)");
    Ok(())
}
