//! The human-readable printout of `--demo` / `--print`: an ordinary iceoryx2 subscriber on its
//! own thread and node, so what a person sees is exactly what any subscriber receives.
//!
//! One line per estimate (sensor time, wheel, speed, μ, confidence, flags). When a wheel's
//! valid μ falls from high grip (≥ 0.5) to low grip (< 0.4) a banner line marks the moment;
//! with colour, μ is green on high grip, yellow in between, red on low grip.

use std::fmt::Write as _;
use std::io::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::prelude::*;

use crate::daemon::DaemonError;
use crate::payload::{DaemonStatus, EstimatePayload, MAX_WHEELS, SourceState, flags};
use crate::publish::{EstimateSubscriber, StatusSubscriber};

/// μ at or above which a surface reads as high grip.
pub const HIGH_GRIP_MU: f32 = 0.5;
/// μ below which a surface reads as low grip (snow, ice).
pub const LOW_GRIP_MU: f32 = 0.4;

const RED: &str = "\x1b[1;31m";
const YELLOW: &str = "\x1b[33m";
const GREEN: &str = "\x1b[32m";
const DIM: &str = "\x1b[2m";
const REVERSE_RED: &str = "\x1b[1;37;41m";
const RESET: &str = "\x1b[0m";

/// Formats and remembers per-wheel grip for the printout.
#[derive(Debug, Clone)]
pub struct Printer {
    names: [String; MAX_WHEELS],
    colour: bool,
    high_grip: [Option<bool>; MAX_WHEELS],
    stale: [bool; MAX_WHEELS],
}

impl Printer {
    /// A printer for the wheel names by slot.
    pub fn new(names: [String; MAX_WHEELS], colour: bool) -> Self {
        Self {
            names,
            colour,
            high_grip: [None; MAX_WHEELS],
            stale: [false; MAX_WHEELS],
        }
    }

    fn paint(&self, out: &mut String, code: &str, text: &str) {
        if self.colour {
            let _ = write!(out, "{code}{text}{RESET}");
        } else {
            out.push_str(text);
        }
    }

    /// The lines for one estimate: possibly a banner, then the estimate line.
    pub fn estimate_lines(&mut self, e: &EstimatePayload) -> String {
        let slot = e.wheel as usize % MAX_WHEELS;
        let name = self.names[slot].as_str();
        let mut out = String::new();
        let valid = e.is_valid();
        if valid {
            let now_high = if e.mu >= HIGH_GRIP_MU {
                Some(true)
            } else if e.mu < LOW_GRIP_MU {
                Some(false)
            } else {
                None
            };
            if let Some(high) = now_high {
                let before = self.high_grip[slot].replace(high);
                if before == Some(true) && !high {
                    let banner = format!(
                        ">>> {name}: LOW GRIP  μ {:.2}  at {:.3} s — the tire is on a \
                         low-friction surface <<<",
                        e.mu,
                        e.sensor_time_s()
                    );
                    self.paint(&mut out, REVERSE_RED, &banner);
                    out.push('\n');
                } else if before == Some(false) && high {
                    let banner = format!(
                        ">>> {name}: grip back  μ {:.2}  at {:.3} s <<<",
                        e.mu,
                        e.sensor_time_s()
                    );
                    self.paint(&mut out, GREEN, &banner);
                    out.push('\n');
                }
            }
        }
        let _ = write!(
            out,
            "{:9.3} s  {name:<4} #{:<5} {:5.1} km/h  μ ",
            e.sensor_time_s(),
            e.sequence,
            e.speed_mps * 3.6
        );
        let mu = format!("{:.3}", e.mu);
        let code = if !valid {
            DIM
        } else if e.mu >= HIGH_GRIP_MU {
            GREEN
        } else if e.mu < LOW_GRIP_MU {
            RED
        } else {
            YELLOW
        };
        self.paint(&mut out, code, &mu);
        let _ = write!(out, "  conf {:.2}  ", e.confidence);
        let mut first = true;
        for flag in flags::names(e.flags) {
            if !first {
                out.push(',');
            }
            out.push_str(flag);
            first = false;
        }
        if first {
            out.push_str("not valid");
        }
        if valid && e.mu < LOW_GRIP_MU {
            out.push_str("   ");
            self.paint(&mut out, RED, "<< LOW GRIP");
        }
        out.push('\n');
        out
    }

    /// Lines for wheels that turned stale or recovered.
    pub fn status_lines(&mut self, s: &DaemonStatus) -> String {
        let mut out = String::new();
        for (slot, w) in s.wheels.iter().enumerate() {
            if w.configured == 0 {
                continue;
            }
            let stale = w.stale != 0;
            if stale != self.stale[slot] {
                self.stale[slot] = stale;
                let state = SourceState::from_u32(w.source_state).map_or("?", |s| s.name());
                let line = if stale {
                    format!(
                        "--- {}: STALE (no data; source {state}); its last μ must not be used",
                        self.names[slot]
                    )
                } else {
                    format!("--- {}: data flowing (source {state})", self.names[slot])
                };
                self.paint(&mut out, YELLOW, &line);
                out.push('\n');
            }
        }
        out
    }
}

/// Starts the printer thread.
pub fn spawn(
    service: String,
    status_service: String,
    names: [String; MAX_WHEELS],
    colour: bool,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, DaemonError> {
    // The thread opens its own node and ports (iceoryx2 ports stay on their thread); estimates
    // published before it connected arrive through the service history.
    std::thread::Builder::new()
        .name("printer".to_owned())
        .spawn(move || {
            let node = match NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
            {
                Ok(n) => n,
                Err(e) => {
                    eprintln!("tire-daemon: printer: cannot create node: {e}");
                    return;
                }
            };
            let estimates = match EstimateSubscriber::new(&node, &service) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("tire-daemon: printer: {e}");
                    return;
                }
            };
            let status = StatusSubscriber::new(&node, &status_service).ok();
            let mut printer = Printer::new(names, colour);
            let stdout = std::io::stdout();
            println!(
                "{:>9}    {:<4} {:<6} {:>10}  {:<7}  {:<10}  flags",
                "sensor t", "whl", "seq", "speed", "μ", "conf"
            );
            loop {
                let batch = estimates.wait_and_receive(Duration::from_millis(50));
                let mut text = String::new();
                for e in &batch {
                    text.push_str(&printer.estimate_lines(e));
                }
                if let Some(s) = status.as_ref().and_then(|s| s.latest()) {
                    text.push_str(&printer.status_lines(&s));
                }
                if !text.is_empty() {
                    let mut lock = stdout.lock();
                    let _ = lock.write_all(text.as_bytes());
                    let _ = lock.flush();
                }
                if stop.load(Ordering::Relaxed) && batch.is_empty() {
                    break;
                }
            }
        })
        .map_err(|source| DaemonError::Spawn {
            name: "printer",
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate(mu: f32, valid: bool) -> EstimatePayload {
        EstimatePayload {
            mu,
            confidence: 0.9,
            flags: if valid { flags::VALID } else { flags::GAP },
            speed_mps: 9.0,
            ..EstimatePayload::default()
        }
    }

    fn printer() -> Printer {
        Printer::new(["FL".into(), "FR".into(), "RL".into(), "RR".into()], false)
    }

    #[test]
    fn a_drop_from_high_to_low_grip_prints_one_banner() {
        let mut p = printer();
        assert!(!p.estimate_lines(&estimate(0.75, true)).contains(">>>"));
        let snow = p.estimate_lines(&estimate(0.23, true));
        assert!(snow.contains(">>> FL: LOW GRIP"), "{snow}");
        assert!(snow.contains("<< LOW GRIP"));
        assert!(!p.estimate_lines(&estimate(0.24, true)).contains(">>>"));
        assert!(
            p.estimate_lines(&estimate(0.74, true))
                .contains("grip back")
        );
    }

    #[test]
    fn an_invalid_estimate_never_triggers_the_banner() {
        let mut p = printer();
        p.estimate_lines(&estimate(0.75, true));
        let line = p.estimate_lines(&estimate(0.2, false));
        assert!(
            !line.contains(">>>") && !line.contains("LOW GRIP"),
            "{line}"
        );
        assert!(line.contains("GAP"));
    }
}
