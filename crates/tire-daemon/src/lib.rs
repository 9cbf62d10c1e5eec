//! # tire-daemon — sensor frames in, road friction μ out over iceoryx2 shared memory
//!
//! The service that runs on the vehicle's Linux box. Per wheel (up to four): a source thread
//! (serial device, BLE node through BlueZ with the cargo feature `ble`, MCAP replay, or the
//! built-in simulated sensor node on a pseudo-terminal)
//! → [`tire_io::Decoder`] (CRC, resync, gaps) → [`tire_nn::Estimator`] (smoothing → contact
//! patch → five features → 5-7-1 net) → one [`payload::EstimatePayload`] per revolution,
//! published on the iceoryx2 service `tire/friction` with an event service of the same name
//! so subscribers sleep until an estimate arrives. A status service (`tire/friction/status`,
//! about 10 Hz and on every change) tells per wheel what arrived, what was lost, and whether
//! the wheel is stale.
//!
//! Modules, in data-flow order: [`config`] (TOML + validation) → [`source`] (threads) →
//! [`wheel`] (the allocation-free per-sample path) → [`publish`] (iceoryx2) → [`daemon`]
//! (start-up, loop, shutdown). The wire contract shared with subscribers — [`payload`] and
//! [`publish`] — lives in the `tire-bus` crate, which subscribers depend on instead of this
//! one (mirrored by `python/tirefriction/ipc.py`, documented in `docs/ipc.md`); it is
//! re-exported here.

#[cfg(feature = "ble")]
pub mod ble;
pub mod config;
pub mod daemon;
pub mod gatt;
pub mod latency;
pub mod notify;
pub mod poller;
pub mod print;
mod recorder;
pub mod source;
mod sys;
pub mod wheel;

pub use config::{Config, ConfigFileError};
pub use daemon::{DaemonError, RunOptions, RunSummary, prepare, run};
pub use sys::monotonic_ns;
pub use tire_bus::{
    DaemonStatus, EstimatePayload, SERVICE_NAME, STATUS_SERVICE_NAME, WheelStatus, payload, publish,
};
