//! Physics-based simulator of an in-tire sensor node: a tri-axial MEMS accelerometer
//! (ADXL372-like) and a strain gauge on the inner liner at the tread centre, sampled at
//! 8 kHz (a parameter), with ground truth for every sample and every contact-patch pass.
//!
//! All data it produces are simulated. The model (docs/simulator.md has every equation and
//! parameter): a wheel rolls without slip along a road made of surface segments at a constant
//! speed or braking at μ·g of the surface under the tire; the sensor meets every surface
//! change at whatever wheel phase it is in. The radial channel is the liner curvature profile
//! times `ω² r` (≈ +v²/r off the patch, near 0 in a flattened patch, edge pulses that return
//! the missing curvature), plus ±1 g gravity turning once per revolution, tread-block and
//! texture vibration that grows with speed and is damped on snow, sensor noise, 100 mg/LSB
//! quantisation and ±200 g clipping.
//!
//! ```
//! use tire_sim::{Scenario, Simulator};
//!
//! // 20 km/h over the paper's site (cement, 5 m of fresh snow, cement), nominal tire.
//! let scenario = Scenario::paper_constant(20.0, 7).without_nuisance();
//! let mut sim = Simulator::new(&scenario)?;
//! let mut samples = 0;
//! for sample in sim.by_ref() {
//!     samples += 1;
//!     assert!(sample.accel_counts[2].abs() <= 2000);
//! }
//! let passes = sim.take_passes();
//! assert!(samples > 8000 && passes.len() >= 9);
//! # Ok::<(), tire_sim::SimError>(())
//! ```

//!
//! Interface: [`Scenario`] (with
//! [`Scenario::paper_constant`], [`Scenario::paper_braking`], [`Scenario::without_nuisance`]),
//! the streaming [`Simulator`] (`Iterator<Item = SimSample>`; completed passes through
//! [`Simulator::pop_pass`], [`Simulator::take_passes`] and [`Simulator::pending_passes`], the
//! passes completed so far), and [`simulate`] → [`SimRun`]
//! (columns + passes). [`SimSample`] also carries `radial_clean_mps2` (the
//! noise-free radial truth) and `in_patch`, and [`PassTruth`] carries `index`, `footprint_m`
//! and `load_n`. Entry/exit truth is defined in docs/simulator.md §4.

mod error;
mod installation;
mod road;
mod scenario;
mod shape;
mod sim;
mod surface;

pub use error::SimError;
pub use installation::{Installation, InstallationSpread};
pub use road::{PAPER_SNOW_LENGTH_M, PAPER_SNOW_START_M, Road, RoadSegment};
pub use scenario::{
    BrakeStart, Nuisance, STANDARD_GRAVITY_MPS2, Scenario, SensorParams, SpeedProfile,
    StopBehaviour, StrainParams, TireParams, VehicleParams, VibrationParams, kmh_to_mps,
};
pub use sim::{PassTruth, RunParams, SimRun, SimSample, Simulator, simulate};
pub use surface::{BUILTIN_SURFACES_TOML, SurfaceKind, SurfaceParams, SurfaceTable};
