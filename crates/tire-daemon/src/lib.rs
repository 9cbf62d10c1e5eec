//! # tire-daemon — sensor frames in, road friction μ out over iceoryx2 shared memory
//!
//! The service that runs on the vehicle's Linux box. Per wheel (up to four): a source thread
//! (serial device, BLE node through BlueZ with the cargo feature `ble`, MCAP replay, or the
//! built-in simulated sensor node on a pseudo-terminal)
//! → [`tire_io::Decoder`] (CRC, resync, gaps) → [`tire_nn::Estimator`] (smoothing → contact
//! patch → five features → 5-7-1 net) → one [`payload::FrictionEstimate`] per revolution,
//! published on the iceoryx2 service `tire/friction` with an event service of the same name
//! so subscribers sleep until an estimate arrives. A status service (`tire/friction/status`,
//! about 10 Hz and on every change) tells per wheel what arrived, what was lost, and whether
//! the wheel is stale.
//!
//! Modules, in data-flow order: [`config`] (TOML + validation) → [`source`] (threads) →
//! [`wheel`] (the allocation-free per-sample path) → [`publish`] (iceoryx2) → [`daemon`]
//! (start-up, loop, shutdown); [`payload`] is the wire contract shared with subscribers
//! (mirrored by `python/tirefriction/ipc.py`, documented in `docs/ipc.md`).
//!
//! A subscriber in Rust:
//!
//! ```no_run
//! use core::time::Duration;
//! use iceoryx2::prelude::*;
//! use tire_daemon::payload::SERVICE_NAME;
//! use tire_daemon::publish::EstimateSubscriber;
//!
//! let node = NodeBuilder::new().create::<ipc::Service>()?;
//! let sub = EstimateSubscriber::new(&node, SERVICE_NAME)?;
//! while node.wait(Duration::ZERO).is_ok() {
//!     for e in sub.wait_and_receive(Duration::from_millis(500)) {
//!         println!("wheel {} μ {:.2} valid {}", e.wheel, e.mu, e.is_valid());
//!     }
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "ble")]
pub mod ble;
pub mod config;
pub mod daemon;
pub mod gatt;
pub mod latency;
pub mod notify;
pub mod payload;
pub mod print;
pub mod publish;
pub mod source;
mod sys;
pub mod wheel;

pub use config::{Config, ConfigError};
pub use daemon::{DaemonError, RunOptions, RunSummary, prepare, run};
pub use payload::{DaemonStatus, FrictionEstimate, SERVICE_NAME, STATUS_SERVICE_NAME, WheelStatus};
pub use sys::monotonic_ns;
