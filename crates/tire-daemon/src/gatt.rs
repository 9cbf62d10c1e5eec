//! The nodes' GATT profile (normative in `docs/protocol.md`, section 9) and what the BLE
//! source hands the processing loop. Compiled in every build, so the profile's constants and
//! identity layout are tested without BlueZ; the BLE source itself is the `ble`
//! module (cargo feature `ble`).

use std::time::Instant;

use crate::payload::SourceState;

/// Primary service every node advertises: `ca790001-1fb2-4ba1-8318-5824c67bcd15`.
pub const SERVICE_UUID: u128 = 0xca79_0001_1fb2_4ba1_8318_5824_c67b_cd15;
/// Frame characteristic (notify): each notification is one COBS-encoded frame with its
/// trailing `0x00`. `ca790002-1fb2-4ba1-8318-5824c67bcd15`.
pub const FRAMES_UUID: u128 = 0xca79_0002_1fb2_4ba1_8318_5824_c67b_cd15;
/// Identity characteristic (read): [`NodeIdentity`]. `ca790003-1fb2-4ba1-8318-5824c67bcd15`.
pub const IDENTITY_UUID: u128 = 0xca79_0003_1fb2_4ba1_8318_5824_c67b_cd15;

/// Longest notification value accepted: the longest ATT attribute value (512 bytes). Longer
/// ones cannot come from a conforming stack; they are dropped and counted. Anything up to
/// this goes to the decoder whole, whatever frame layout it carries.
pub const MAX_NOTIFICATION: usize = 512;

/// Version of the identity layout this daemon reads (byte 0 of the identity value).
pub const IDENTITY_VERSION: u8 = 1;
/// Length of an identity value of version 1; later versions may append fields.
pub const IDENTITY_LEN: usize = 10;

/// What a node says about itself in the identity characteristic. Layout (little-endian):
/// `version` u8 (1), `wheel` u8, `node_id` u16, `sample_rate_hz` u16, firmware `major` u8,
/// `minor` u8, `patch` u16 — 10 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NodeIdentity {
    /// The node id its frames carry.
    pub node_id: u16,
    /// The wheel position its frames carry (255 = not assigned).
    pub wheel: u8,
    /// Per-channel sample rate, Hz.
    pub sample_rate_hz: u16,
    /// Firmware version (major, minor, patch).
    pub firmware: (u8, u8, u16),
}

/// An identity value that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IdentityError {
    /// Shorter than version 1's layout.
    #[error("{0} bytes, need at least {len}", len = IDENTITY_LEN)]
    Short(usize),
    /// A layout version this daemon does not know.
    #[error("layout version {0}, this daemon reads version {v}", v = IDENTITY_VERSION)]
    Version(u8),
}

impl NodeIdentity {
    /// Parses an identity value; bytes after the version-1 fields are ignored.
    pub fn parse(bytes: &[u8]) -> Result<Self, IdentityError> {
        if bytes.len() < IDENTITY_LEN {
            return Err(IdentityError::Short(bytes.len()));
        }
        if bytes[0] != IDENTITY_VERSION {
            return Err(IdentityError::Version(bytes[0]));
        }
        let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        Ok(Self {
            wheel: bytes[1],
            node_id: u16_at(2),
            sample_rate_hz: u16_at(4),
            firmware: (bytes[6], bytes[7], u16_at(8)),
        })
    }

    /// The value a node serves.
    pub fn to_bytes(&self) -> [u8; IDENTITY_LEN] {
        let mut b = [0u8; IDENTITY_LEN];
        b[0] = IDENTITY_VERSION;
        b[1] = self.wheel;
        b[2..4].copy_from_slice(&self.node_id.to_le_bytes());
        b[4..6].copy_from_slice(&self.sample_rate_hz.to_le_bytes());
        b[6] = self.firmware.0;
        b[7] = self.firmware.1;
        b[8..10].copy_from_slice(&self.firmware.2.to_le_bytes());
        b
    }
}

/// One notification's value with its receive time, carried by value (no allocation on the
/// loop's side).
#[derive(Clone)]
pub struct Notification {
    len: u16,
    buf: [u8; MAX_NOTIFICATION + 1],
    received_at: Instant,
}

impl Notification {
    /// Copies `value` (at most [`MAX_NOTIFICATION`] bytes; longer is cut); with `delimit`, a
    /// `0x00` is appended so the next notification starts a fresh block in the decoder.
    pub fn new(value: &[u8], delimit: bool, received_at: Instant) -> Self {
        let n = value.len().min(MAX_NOTIFICATION);
        let mut buf = [0u8; MAX_NOTIFICATION + 1];
        buf[..n].copy_from_slice(&value[..n]);
        let len = if delimit { n + 1 } else { n };
        Self {
            len: len as u16,
            buf,
            received_at,
        }
    }

    /// The bytes for the decoder.
    pub fn bytes(&self) -> &[u8] {
        &self.buf[..usize::from(self.len)]
    }

    /// When the BLE thread received it.
    pub fn received_at(&self) -> Instant {
        self.received_at
    }
}

impl std::fmt::Debug for Notification {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Notification")
            .field("len", &self.len)
            .field("received_at", &self.received_at)
            .finish()
    }
}

/// What the BLE thread sends the loop for one wheel.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum BleMessage {
    /// A notification.
    Data(Notification),
    /// A state change, with a line for the log.
    State(SourceState, String),
    /// A line for the log; the state is unchanged.
    Log(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_identity_example_parses_and_round_trips() {
        // docs/protocol.md section 9: node 0x1234, front left, 8000 Hz, firmware 1.2.3.
        let bytes = [0x01, 0x00, 0x34, 0x12, 0x40, 0x1f, 0x01, 0x02, 0x03, 0x00];
        let id = NodeIdentity::parse(&bytes).unwrap();
        assert_eq!(
            id,
            NodeIdentity {
                node_id: 0x1234,
                wheel: 0,
                sample_rate_hz: 8000,
                firmware: (1, 2, 3),
            }
        );
        assert_eq!(id.to_bytes(), bytes);
        // Fields a later layout appends are ignored.
        let mut longer = bytes.to_vec();
        longer.extend([0xAA, 0xBB]);
        assert_eq!(NodeIdentity::parse(&longer).unwrap(), id);
    }

    #[test]
    fn a_short_or_unknown_identity_is_refused() {
        assert_eq!(NodeIdentity::parse(&[1; 9]), Err(IdentityError::Short(9)));
        let mut v2 = [0u8; IDENTITY_LEN];
        v2[0] = 2;
        assert_eq!(NodeIdentity::parse(&v2), Err(IdentityError::Version(2)));
    }

    #[test]
    fn the_uuids_are_the_documented_ones() {
        let text = |u: u128| {
            let h = format!("{u:032x}");
            format!(
                "{}-{}-{}-{}-{}",
                &h[..8],
                &h[8..12],
                &h[12..16],
                &h[16..20],
                &h[20..]
            )
        };
        assert_eq!(text(SERVICE_UUID), "ca790001-1fb2-4ba1-8318-5824c67bcd15");
        assert_eq!(text(FRAMES_UUID), "ca790002-1fb2-4ba1-8318-5824c67bcd15");
        assert_eq!(text(IDENTITY_UUID), "ca790003-1fb2-4ba1-8318-5824c67bcd15");
    }

    #[test]
    fn a_notification_keeps_its_bytes_and_can_be_delimited() {
        let t = Instant::now();
        let n = Notification::new(&[1, 2, 3], false, t);
        assert_eq!(n.bytes(), &[1, 2, 3]);
        assert_eq!(
            Notification::new(&[1, 2, 3], true, t).bytes(),
            &[1, 2, 3, 0]
        );
        let full = vec![7u8; MAX_NOTIFICATION];
        assert_eq!(
            Notification::new(&full, true, t).bytes().len(),
            MAX_NOTIFICATION + 1
        );
    }
}
