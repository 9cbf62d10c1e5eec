//! Streaming, allocation-free signal chain for an in-tire sensor (SPEC §3).
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![forbid(unsafe_code)]

pub mod features;

pub use features::{FeatureVector, FEATURE_COUNT, FEATURE_NAMES, FEATURE_UNITS};
