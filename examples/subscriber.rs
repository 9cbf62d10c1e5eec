//! Prints every friction estimate `tire-daemon` publishes, one line per wheel and revolution,
//! and a line whenever the status says a wheel turned stale or recovered.
//!
//! Terminal 1: `cargo run -p tire-daemon -- --demo --quiet`
//! Terminal 2: `cargo run --example subscriber [SERVICE]`
//!
//! It sleeps on the daemon's event service and wakes when an estimate is published; the
//! service settings come from `tire_daemon::payload::qos`, identical to the daemon's.

use core::time::Duration;

use iceoryx2::prelude::*;
use tire_daemon::payload::{SERVICE_NAME, STATUS_SERVICE_NAME, flags};
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let service = std::env::args()
        .nth(1)
        .unwrap_or_else(|| SERVICE_NAME.to_owned());
    let status_service = if service == SERVICE_NAME {
        STATUS_SERVICE_NAME.to_owned()
    } else {
        format!("{service}/status")
    };
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let estimates = EstimateSubscriber::new(&node, &service)?;
    let status = StatusSubscriber::new(&node, &status_service)?;
    println!("waiting for estimates on {service:?} (Ctrl-C to stop)");

    let mut stale = [false; 4];
    while node.wait(Duration::ZERO).is_ok() {
        for e in estimates.wait_and_receive(Duration::from_millis(500)) {
            let names: Vec<&str> = flags::names(e.flags).collect();
            println!(
                "wheel {} #{:<5} t {:8.3} s  {:5.1} km/h  μ {:.3}  conf {:.2}  {}",
                e.wheel,
                e.sequence,
                e.sensor_time_s(),
                e.speed_mps * 3.6,
                e.mu,
                e.confidence,
                names.join(",")
            );
        }
        if let Some(s) = status.latest() {
            for (i, w) in s.wheels.iter().enumerate() {
                if w.configured != 0 && (w.stale != 0) != stale[i] {
                    stale[i] = w.stale != 0;
                    println!(
                        "wheel {i}: {} (frames {}, CRC errors {}, gaps {})",
                        if stale[i] { "STALE" } else { "streaming" },
                        w.frames,
                        w.crc_errors,
                        w.gaps
                    );
                }
            }
        }
    }
    Ok(())
}
