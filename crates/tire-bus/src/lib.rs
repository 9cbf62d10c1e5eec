//! # tire-bus — the friction estimates on iceoryx2 shared memory, as subscribers see them
//!
//! The contract between `tire-daemon` and every process that reads its estimates: the
//! `#[repr(C)]` payloads with their versioned type names ([`payload`]), the quality-of-service
//! values every process must open the services with ([`payload::qos`]), and the service
//! builders, publisher and subscribers ([`publish`]). A subscriber depends on this crate alone —
//! not on the daemon, its simulator or its serial stack. The Python mirror is
//! `python/tirefriction/ipc.py`; the layout is documented in `docs/ipc.md`.
//!
//! ```no_run
//! use core::time::Duration;
//! use iceoryx2::prelude::*;
//! use tire_bus::payload::SERVICE_NAME;
//! use tire_bus::publish::EstimateSubscriber;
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

pub mod payload;
pub mod publish;

pub use payload::{DaemonStatus, EstimatePayload, SERVICE_NAME, STATUS_SERVICE_NAME, WheelStatus};
