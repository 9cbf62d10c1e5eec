//! [`Config::validate`]: every value that parsed but may still be unusable, named by its
//! path. One step per section; the first fault found stops start-up.

use super::{
    ChainSettings, Config, ConfigFileError, InputConfig, MAX_READ_BUDGET_MS, Origin, PublishConfig,
    RealtimeConfig, SourceConfig, WheelConfig,
};
use crate::payload::MAX_WHEELS;

impl Config {
    /// Checks every value that parsed but may still be unusable.
    pub fn validate(&self, origin: &Origin) -> Result<(), ConfigFileError> {
        let check = Check { origin };
        check.chain(&self.chain)?;
        check.publish(&self.publish)?;
        check.realtime(&self.realtime)?;
        check.input(&self.input)?;
        check.wheel_count(self.wheels.len())?;
        for (i, w) in self.wheels.iter().enumerate() {
            check.wheel(i, w, &self.wheels[..i])?;
        }
        Ok(())
    }
}

/// The checks of one validation, all naming the same origin.
struct Check<'a> {
    origin: &'a Origin,
}

impl Check<'_> {
    fn bad(&self, field: &str, reason: String) -> ConfigFileError {
        ConfigFileError::Invalid {
            origin: self.origin.clone(),
            field: field.to_owned(),
            reason,
        }
    }

    fn chain(&self, c: &ChainSettings) -> Result<(), ConfigFileError> {
        // The frame header carries the rate as u16 Hz; below 1 kHz a contact patch at 50 km/h
        // (7 ms) spans a handful of samples and cannot be timed.
        if !(c.sample_rate_hz.is_finite() && (1000.0..=65535.0).contains(&c.sample_rate_hz)) {
            return Err(self.bad(
                "chain.sample_rate_hz",
                format!(
                    "must be within 1000..=65535 Hz (a rate a sensor frame can carry), got {}",
                    c.sample_rate_hz
                ),
            ));
        }
        // Every other field is the chain's to judge, named by its path under `chain.`.
        tire_dsp::ChainConfig::from(*c)
            .validate()
            .map_err(|e| self.bad(&format!("chain.{}", e.field()), e.to_string()))
    }

    fn publish(&self, p: &PublishConfig) -> Result<(), ConfigFileError> {
        for (field, name) in [
            ("publish.service", &p.service),
            ("publish.status_service", &p.status_service),
        ] {
            if let Err(e) = iceoryx2::prelude::ServiceName::new(name) {
                return Err(self.bad(field, format!("not a valid iceoryx2 service name: {e:?}")));
            }
        }
        if p.service == p.status_service {
            return Err(self.bad(
                "publish.status_service",
                "must differ from publish.service".to_owned(),
            ));
        }
        if !(10..=10_000).contains(&p.status_period_ms) {
            return Err(self.bad(
                "publish.status_period_ms",
                format!("must be within 10..=10000 ms, got {}", p.status_period_ms),
            ));
        }
        if !(10..=60_000).contains(&p.stale_after_ms) {
            return Err(self.bad(
                "publish.stale_after_ms",
                format!("must be within 10..=60000 ms, got {}", p.stale_after_ms),
            ));
        }
        Ok(())
    }

    fn realtime(&self, r: &RealtimeConfig) -> Result<(), ConfigFileError> {
        if !(1..=99).contains(&r.priority) {
            return Err(self.bad(
                "realtime.priority",
                format!("SCHED_FIFO priority must be 1..=99, got {}", r.priority),
            ));
        }
        Ok(())
    }

    fn input(&self, i: &InputConfig) -> Result<(), ConfigFileError> {
        for (field, ms) in [
            ("input.read_budget_ms", i.read_budget_ms),
            ("input.idle_hold_ms", i.idle_hold_ms),
        ] {
            if !(0.0..=MAX_READ_BUDGET_MS).contains(&ms) {
                return Err(self.bad(
                    field,
                    format!(
                        "must be within 0..={MAX_READ_BUDGET_MS} ms (a tenth of a revolution at 50 km/h), got {ms}"
                    ),
                ));
            }
        }
        if i.idle_hold_ms > 0.0 && i.read_budget_ms > 0.0 {
            return Err(self.bad(
                "input.idle_hold_ms",
                "cannot be combined with input.read_budget_ms (the budget holds every wheel, \
                 the idle hold only wheels between passes): set one of them"
                    .to_owned(),
            ));
        }
        Ok(())
    }

    fn wheel_count(&self, count: usize) -> Result<(), ConfigFileError> {
        if count == 0 {
            return Err(self.bad(
                "wheel",
                "no [[wheel]] configured (use --demo for simulated wheels)".to_owned(),
            ));
        }
        if count > MAX_WHEELS {
            return Err(self.bad("wheel", format!("at most {MAX_WHEELS} wheels, got {count}")));
        }
        Ok(())
    }

    /// `wheel[i]`, against the wheels before it (`earlier`) for what must not repeat.
    fn wheel(
        &self,
        i: usize,
        w: &WheelConfig,
        earlier: &[WheelConfig],
    ) -> Result<(), ConfigFileError> {
        if w.index as usize >= MAX_WHEELS {
            return Err(self.bad(
                &format!("wheel[{i}].index"),
                format!("must be 0..{MAX_WHEELS}, got {}", w.index),
            ));
        }
        if let Some(j) = earlier.iter().position(|o| o.index == w.index) {
            return Err(self.bad(
                &format!("wheel[{i}].index"),
                format!("index {} already used by wheel[{j}]", w.index),
            ));
        }
        if w.name.is_empty() || w.name.len() > 8 {
            return Err(self.bad(
                &format!("wheel[{i}].name"),
                format!("must be 1..=8 characters, got {:?}", w.name),
            ));
        }
        self.source(i, &w.source, earlier)
    }

    fn source(
        &self,
        i: usize,
        source: &SourceConfig,
        earlier: &[WheelConfig],
    ) -> Result<(), ConfigFileError> {
        let field = |f: &str| format!("wheel[{i}].source.{f}");
        match source {
            SourceConfig::Serial { baud_rate, .. } if *baud_rate == 0 => {
                Err(self.bad(&field("baud_rate"), "must be positive".to_owned()))
            }
            SourceConfig::Mcap {
                recorded_wheel: Some(r),
                ..
            } if *r as usize >= MAX_WHEELS => Err(self.bad(
                &field("recorded_wheel"),
                format!("must be 0..{MAX_WHEELS}, got {r}"),
            )),
            SourceConfig::Ble {
                address,
                node_id,
                adapter,
            } => self.ble(i, address.as_deref(), *node_id, adapter, earlier),
            SourceConfig::Sim {
                speed_kmh,
                axle_offset_m,
                layout,
                ..
            } => {
                if tire_io::Layout::from_data_id(*layout).is_none() {
                    return Err(self.bad(&field("layout"), format!("must be 1 or 2, got {layout}")));
                }
                if !(speed_kmh.is_finite() && (5.0..=120.0).contains(speed_kmh)) {
                    return Err(self.bad(
                        &field("speed_kmh"),
                        format!("must be within 5..=120 km/h, got {speed_kmh}"),
                    ));
                }
                if !(axle_offset_m.is_finite() && (0.0..=10.0).contains(axle_offset_m)) {
                    return Err(self.bad(
                        &field("axle_offset_m"),
                        format!("must be within 0..=10 m, got {axle_offset_m}"),
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    fn ble(
        &self,
        i: usize,
        address: Option<&str>,
        node_id: Option<u16>,
        adapter: &str,
        earlier: &[WheelConfig],
    ) -> Result<(), ConfigFileError> {
        let field = |f: &str| format!("wheel[{i}].source.{f}");
        match (address, node_id) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(self.bad(
                    &field("address"),
                    "give exactly one of `address` and `node_id`".to_owned(),
                ));
            }
            (Some(a), None) if !is_bluetooth_address(a) => {
                return Err(self.bad(
                    &field("address"),
                    format!("must look like AA:BB:CC:DD:EE:FF, got {a:?}"),
                ));
            }
            _ => {}
        }
        if adapter.is_empty()
            || adapter.len() > 16
            || !adapter.bytes().all(|b| b.is_ascii_alphanumeric())
        {
            return Err(self.bad(
                &field("adapter"),
                format!("must be a BlueZ adapter name such as \"hci0\", got {adapter:?}"),
            ));
        }
        if !cfg!(feature = "ble") {
            return Err(self.bad(
                &field("kind"),
                "\"ble\" needs a tire-daemon built with the cargo feature `ble`".to_owned(),
            ));
        }
        let same = |o: &WheelConfig| match &o.source {
            // One node is one node, whichever adapter reaches it.
            SourceConfig::Ble {
                address: a2,
                node_id: n2,
                ..
            } => {
                (address.is_some()
                    && a2.as_deref().map(str::to_ascii_uppercase)
                        == address.map(str::to_ascii_uppercase))
                    || (node_id.is_some() && *n2 == node_id)
            }
            _ => false,
        };
        if let Some(j) = earlier.iter().position(same) {
            return Err(self.bad(
                &field(if address.is_some() {
                    "address"
                } else {
                    "node_id"
                }),
                format!("the same node is already read by wheel[{j}]"),
            ));
        }
        Ok(())
    }
}

/// `AA:BB:CC:DD:EE:FF` (either case).
fn is_bluetooth_address(text: &str) -> bool {
    let parts: Vec<&str> = text.split(':').collect();
    parts.len() == 6
        && parts
            .iter()
            .all(|p| p.len() == 2 && p.bytes().all(|b| b.is_ascii_hexdigit()))
}
