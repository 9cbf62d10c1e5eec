//! JSON records for MCAP channels of features and estimates (plottable in Foxglove).
//!
//! Plain serde structs, built in one place ([`RecordedEstimate::records`]) by every producer
//! (`tire sim --out`, the daemon's `--record`), so that one schema has one meaning: `time_s`
//! is always the pass's contact-patch entry on the stream's sample clock (the node's sample
//! counter divided by the sample rate), in both records. When the estimate became available
//! is the MCAP `log_time` the producer writes with. Field names carry units; the JSON Schemas
//! ([`FEATURES_JSON_SCHEMA`], [`ESTIMATE_JSON_SCHEMA`]) name the paper's symbols (`V`,
//! `eps_peak`, `W`, `A_pp`, `sigma`) and the units in each description.

use serde::{Deserialize, Serialize};
use tire_dsp::FeatureVector;

use crate::protocol::WheelPosition;

/// The five features of one contact-patch pass (`docs/method.md`), in network input order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FeatureRecord {
    /// Wheel position (`0` FL, `1` FR, `2` RL, `3` RR).
    pub wheel: u8,
    /// Node id of the stream the pass came from.
    pub node_id: u16,
    /// Contact-patch entry of the pass, s on the stream's sample clock.
    pub time_s: f64,
    /// `V`: vehicle speed, m/s.
    pub speed_mps: f32,
    /// `eps_peak`: peak |strain| of the pass, µε.
    pub strain_peak_ue: f32,
    /// `W`: contact-patch length, m.
    pub contact_length_m: f32,
    /// `A_pp`: peak-to-peak smoothed radial acceleration over the pass window, m/s².
    pub accel_pp_mps2: f32,
    /// `sigma`: standard deviation of the high-frequency residual, m/s².
    pub sigma_mps2: f32,
    /// Flag bits of the estimate made from these features (the same bits as
    /// [`EstimateRecord::flags`]).
    pub flags: u32,
}

/// One friction estimate (one per revolution and wheel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateRecord {
    /// Wheel position (`0` FL, `1` FR, `2` RL, `3` RR).
    pub wheel: u8,
    /// Node id of the stream.
    pub node_id: u16,
    /// Contact-patch entry of the pass the estimate was made from, s on the stream's sample
    /// clock (the same as `features.time_s`).
    pub time_s: f64,
    /// Estimated friction coefficient μ, 0..1.
    pub mu: f32,
    /// Confidence, 0..1.
    pub confidence: f32,
    /// Estimate flags as raw bits: tire-nn `EstimateFlags` in the low 16 bits, and the
    /// daemon's source conditions above them when the daemon recorded it (as published).
    pub flags: u32,
    /// Names of the set flags, for people reading the recording.
    pub flag_names: Vec<String>,
    /// The features the estimate was made from.
    pub features: FeatureRecord,
}

/// What one estimate is recorded from, filled by each producer from its own types; the one
/// place the feature and estimate records are built.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedEstimate<'a> {
    /// Wheel of the stream.
    pub wheel: WheelPosition,
    /// Node id of the stream.
    pub node_id: u16,
    /// Contact-patch entry of the pass, s on the stream's sample clock (the node's sample
    /// counter divided by the sample rate).
    pub entry_s: f64,
    /// The pass's features as the network saw them (before clamping).
    pub features: &'a FeatureVector,
    /// Estimated μ.
    pub mu: f32,
    /// Confidence.
    pub confidence: f32,
    /// Flag bits, as [`EstimateRecord::flags`] describes.
    pub flags: u32,
    /// Names of the set flags, from the flag type that defines `flags`.
    pub flag_names: Vec<String>,
}

impl RecordedEstimate<'_> {
    /// The feature record and the estimate record (which embeds the former).
    pub fn records(self) -> (FeatureRecord, EstimateRecord) {
        let f = self.features;
        let features = FeatureRecord {
            wheel: self.wheel.0,
            node_id: self.node_id,
            time_s: self.entry_s,
            speed_mps: f.speed_mps,
            strain_peak_ue: f.strain_peak_ue,
            contact_length_m: f.contact_length_m,
            accel_pp_mps2: f.accel_pp_mps2,
            sigma_mps2: f.sigma_mps2,
            flags: self.flags,
        };
        let estimate = EstimateRecord {
            wheel: self.wheel.0,
            node_id: self.node_id,
            time_s: self.entry_s,
            mu: self.mu,
            confidence: self.confidence,
            flags: self.flags,
            flag_names: self.flag_names,
            features,
        };
        (features, estimate)
    }
}

/// A record field that is NaN or infinite (JSON has no such numbers; serde_json would write
/// `null`, which a plot cannot tell from a missing value).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NonFinite {
    /// Name of the offending field.
    pub field: &'static str,
}

impl core::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "field `{}` is not a finite number", self.field)
    }
}

impl std::error::Error for NonFinite {}

fn finite(field: &'static str, x: f64) -> Result<(), NonFinite> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(NonFinite { field })
    }
}

impl FeatureRecord {
    /// Checks that every number is finite.
    pub fn validate(&self) -> Result<(), NonFinite> {
        finite("time_s", self.time_s)?;
        finite("speed_mps", f64::from(self.speed_mps))?;
        finite("strain_peak_ue", f64::from(self.strain_peak_ue))?;
        finite("contact_length_m", f64::from(self.contact_length_m))?;
        finite("accel_pp_mps2", f64::from(self.accel_pp_mps2))?;
        finite("sigma_mps2", f64::from(self.sigma_mps2))
    }

    /// The features in network input order (`V`, `eps_peak`, `W`, `A_pp`, `sigma`).
    pub fn to_array(&self) -> [f32; 5] {
        [
            self.speed_mps,
            self.strain_peak_ue,
            self.contact_length_m,
            self.accel_pp_mps2,
            self.sigma_mps2,
        ]
    }
}

impl EstimateRecord {
    /// Checks that every number is finite.
    pub fn validate(&self) -> Result<(), NonFinite> {
        finite("time_s", self.time_s)?;
        finite("mu", f64::from(self.mu))?;
        finite("confidence", f64::from(self.confidence))?;
        self.features.validate().map_err(|e| NonFinite {
            field: match e.field {
                "time_s" => "features.time_s",
                "speed_mps" => "features.speed_mps",
                "strain_peak_ue" => "features.strain_peak_ue",
                "contact_length_m" => "features.contact_length_m",
                "accel_pp_mps2" => "features.accel_pp_mps2",
                _ => "features.sigma_mps2",
            },
        })
    }
}

/// MCAP schema name of [`FeatureRecord`].
pub const FEATURES_SCHEMA_NAME: &str = "tire_io.FeatureRecord";
/// MCAP schema name of [`EstimateRecord`].
pub const ESTIMATE_SCHEMA_NAME: &str = "tire_io.EstimateRecord";

macro_rules! feature_properties {
    () => {
        r#""wheel": { "type": "integer", "minimum": 0, "maximum": 255, "description": "wheel position: 0 FL, 1 FR, 2 RL, 3 RR" },
    "node_id": { "type": "integer", "minimum": 0, "maximum": 65535, "description": "sensor node id" },
    "time_s": { "type": "number", "description": "contact-patch entry of the pass on the stream's sample clock, s" },
    "speed_mps": { "type": "number", "description": "V: vehicle speed, m/s" },
    "strain_peak_ue": { "type": "number", "description": "eps_peak: peak absolute strain of the pass, microstrain" },
    "contact_length_m": { "type": "number", "description": "W: contact-patch length along the rolling direction, m" },
    "accel_pp_mps2": { "type": "number", "description": "A_pp: peak-to-peak smoothed radial acceleration over the pass window, m/s^2" },
    "sigma_mps2": { "type": "number", "description": "sigma: standard deviation of raw minus smoothed radial acceleration, m/s^2" },
    "flags": { "type": "integer", "minimum": 0, "description": "flag bits of the estimate made from these features" }"#
    };
}

macro_rules! feature_required {
    () => {
        r#"["wheel", "node_id", "time_s", "speed_mps", "strain_peak_ue", "contact_length_m", "accel_pp_mps2", "sigma_mps2", "flags"]"#
    };
}

/// The object schema of a [`FeatureRecord`] from `"type"` to its `"required"` list, for the
/// record alone and nested in the estimate: `$indent` is the indentation of its keys there.
macro_rules! feature_object {
    ($indent:literal) => {
        concat!(
            "\"type\": \"object\",\n",
            $indent,
            "\"properties\": {\n    ",
            feature_properties!(),
            "\n",
            $indent,
            "},\n",
            $indent,
            "\"required\": ",
            feature_required!(),
        )
    };
}

/// JSON Schema (draft 2020-12) of [`FeatureRecord`].
pub const FEATURES_JSON_SCHEMA: &str = concat!(
    r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "tire_io.FeatureRecord",
  "description": "The five features of one contact-patch pass (one per tire revolution)",
  "#,
    feature_object!("  "),
    r#"
}"#
);

/// JSON Schema (draft 2020-12) of [`EstimateRecord`].
pub const ESTIMATE_JSON_SCHEMA: &str = concat!(
    r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "tire_io.EstimateRecord",
  "description": "One road-friction estimate per revolution and wheel",
  "type": "object",
  "properties": {
    "wheel": { "type": "integer", "minimum": 0, "maximum": 255, "description": "wheel position: 0 FL, 1 FR, 2 RL, 3 RR" },
    "node_id": { "type": "integer", "minimum": 0, "maximum": 65535, "description": "sensor node id" },
    "time_s": { "type": "number", "description": "contact-patch entry of the pass the estimate was made from, on the stream's sample clock, s" },
    "mu": { "type": "number", "minimum": 0, "maximum": 1, "description": "estimated friction coefficient" },
    "confidence": { "type": "number", "minimum": 0, "maximum": 1, "description": "confidence of the estimate" },
    "flags": { "type": "integer", "minimum": 0, "description": "estimate flag bits" },
    "flag_names": { "type": "array", "items": { "type": "string" }, "description": "names of the set flags" },
    "features": {
      "#,
    feature_object!("      "),
    r#"
    }
  },
  "required": ["wheel", "node_id", "time_s", "mu", "confidence", "flags", "flag_names", "features"]
}"#
);
