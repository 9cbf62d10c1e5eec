#![doc = include_str!("../README.md")]
#![cfg_attr(not(any(test, feature = "std")), no_std)]
// Unsafe code only in `isa`: calls of the kernels' AVX2 copies, guarded by CPU detection.
#![deny(unsafe_code)]

pub mod chain;
pub mod edges;
pub mod error;
pub mod features;
pub mod history;
pub mod isa;
pub mod moments;
pub mod period;
pub mod real;
pub mod savgol;

pub use chain::{
    BLOCK_SAMPLES, ChainConfig, FeatureChain, IMPOSSIBLE_CLIP_FACTOR, Pass, PassFlags,
    STANDARD_GRAVITY_MPS2, Sample, Samples, Values,
};
pub use edges::{ContactPatch, DetectedPass, EdgeConfig, EdgeDetector, MAX_EDGE_WINDOW};
pub use error::ConfigError;
pub use features::{FEATURE_COUNT, FEATURE_NAMES, FEATURE_UNITS, FeatureExtractor, FeatureVector};
pub use history::{HISTORY_SAMPLES, History};
pub use moments::{
    IntSavGolCoeffs, IntSmoothed, MAX_INT_ORDER, Ratio, SlidingSavGol, SlidingSavGolCoeffs,
};
pub use period::{MAX_ACCEL_G, PeriodCheck, PeriodVerdict};
pub use real::Real;
pub use savgol::{DEFAULT_MAX_WINDOW, SavGol, SavGolCoeffs};
