//! BLE airtime of the sensor frames: how long one notification occupies the radio, what share
//! of an adapter's time one wheel needs, and how many wheels fit one adapter.
//!
//! The arithmetic behind the budget table of `docs/protocol.md` (which a test regenerates
//! from [`budget_markdown`], so the page cannot drift from it). Model: an unencrypted LE
//! connection with data length extension; every notification is one link-layer data packet
//! from the node, answered T_IFS later by the central's empty packet (its acknowledgement),
//! then T_IFS before the next exchange. Retransmissions, advertising and the controller's
//! guard time between connection events are not modelled; they are what the margin
//! ([`AIRTIME_MARGIN`]) is kept for.
//!
//! Overheads, from the Bluetooth Core Specification (v5.x):
//!
//! | constant | bytes | where |
//! |---|---:|---|
//! | preamble | 1 (LE 1M), 2 (LE 2M) | Vol 6, Part B, §2.1.1 |
//! | access address | 4 | Vol 6, Part B, §2.1.2 |
//! | data PDU header | 2 | Vol 6, Part B, §2.4 |
//! | MIC | 0 (4 on an encrypted link) | Vol 6, Part B, §2.4 |
//! | CRC | 3 | Vol 6, Part B, §2.1.4 |
//! | L2CAP basic header | 4 | Vol 3, Part A, §3.1 |
//! | ATT notification header (opcode + handle) | 3 | Vol 3, Part F, §3.4.7.1 |
//! | largest data PDU payload (data length extension) | 251 | Vol 6, Part B, §2.4 and §4.5.10 (data PDU length management) |
//! | T_IFS | 150 µs | Vol 6, Part B, §4.1.1 |
//! | symbol rate | 1 Msym/s (LE 1M), 2 Msym/s (LE 2M) | Vol 6, Part A, §3 |

use crate::protocol::Layout;

/// Access address, bytes.
pub const ACCESS_ADDRESS_LEN: usize = 4;
/// Link-layer data PDU header, bytes.
pub const LL_HEADER_LEN: usize = 2;
/// Link-layer CRC, bytes.
pub const LL_CRC_LEN: usize = 3;
/// Message integrity check of an encrypted link, bytes (0 on an unencrypted one).
pub const MIC_LEN: usize = 4;
/// L2CAP basic header (length, channel id), bytes.
pub const L2CAP_HEADER_LEN: usize = 4;
/// ATT Handle Value Notification header (opcode, attribute handle), bytes.
pub const ATT_NOTIFY_HEADER_LEN: usize = 3;
/// Largest link-layer data PDU payload with data length extension, bytes.
pub const LL_MAX_PAYLOAD: usize = 251;
/// Largest notification value: 251 − 4 (L2CAP) − 3 (ATT), i.e. ATT_MTU 247 − 3.
pub const MAX_NOTIFICATION_VALUE: usize = LL_MAX_PAYLOAD - L2CAP_HEADER_LEN - ATT_NOTIFY_HEADER_LEN;
/// Inter-frame space between two packets of a connection event, µs.
pub const T_IFS_US: f64 = 150.0;
/// Share of an adapter's airtime the budget may fill; the rest is kept for retransmissions,
/// scheduling guard times and other traffic.
pub const AIRTIME_MARGIN: f64 = 0.70;
/// Connection intervals are multiples of this, ms.
pub const CONNECTION_INTERVAL_UNIT_MS: f64 = 1.25;

/// An LE uncoded PHY.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phy {
    /// LE 1M: 1 Msym/s, 1-byte preamble.
    Le1M,
    /// LE 2M: 2 Msym/s, 2-byte preamble.
    Le2M,
}

impl Phy {
    /// Both PHYs.
    pub const ALL: [Self; 2] = [Self::Le1M, Self::Le2M];

    /// Time on air of one byte, µs.
    pub const fn us_per_byte(self) -> f64 {
        match self {
            Self::Le1M => 8.0,
            Self::Le2M => 4.0,
        }
    }

    /// Preamble length, bytes.
    pub const fn preamble_len(self) -> usize {
        match self {
            Self::Le1M => 1,
            Self::Le2M => 2,
        }
    }

    /// Name as the specification writes it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Le1M => "LE 1M",
            Self::Le2M => "LE 2M",
        }
    }
}

/// Bytes on air of one data packet with `payload_len` bytes of PDU payload (MIC included in
/// `mic_len`): preamble, access address, header, payload, MIC, CRC.
pub const fn packet_len(phy: Phy, payload_len: usize, mic_len: usize) -> usize {
    phy.preamble_len() + ACCESS_ADDRESS_LEN + LL_HEADER_LEN + payload_len + mic_len + LL_CRC_LEN
}

/// Radio time of one notification carrying `value_len` bytes, µs: the node's packet, T_IFS,
/// the central's empty acknowledgement, T_IFS.
pub fn notification_us(phy: Phy, value_len: usize, encrypted: bool) -> f64 {
    let mic = if encrypted { MIC_LEN } else { 0 };
    let data = packet_len(
        phy,
        L2CAP_HEADER_LEN + ATT_NOTIFY_HEADER_LEN + value_len,
        mic,
    );
    let ack = packet_len(phy, 0, mic);
    (data + ack) as f64 * phy.us_per_byte() + 2.0 * T_IFS_US
}

/// Bytes of one full frame of `layout` on the wire (one notification value): the raw frame,
/// COBS (one code byte per started 254 bytes) and the `0x00` delimiter.
pub const fn wire_len(layout: Layout) -> usize {
    let raw = layout.frame_len(layout.max_samples());
    raw + raw.div_ceil(254) + 1
}

/// One layout's cost on one PHY, frames full.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// The layout.
    pub layout: Layout,
    /// The PHY.
    pub phy: Phy,
    /// Samples per frame (the layout's maximum).
    pub samples_per_frame: usize,
    /// Notification value, bytes (the encoded frame with its delimiter).
    pub wire_len: usize,
    /// Notifications per second per wheel.
    pub notifications_per_s: f64,
    /// Radio time of one notification, µs.
    pub notification_us: f64,
    /// Share of the adapter's time one wheel needs (0..1).
    pub wheel_share: f64,
    /// Wheels one adapter carries within [`AIRTIME_MARGIN`].
    pub wheels_per_adapter: u32,
}

/// The budget of `layout` on `phy` at `sample_rate_hz`.
pub fn budget(layout: Layout, phy: Phy, sample_rate_hz: f64, encrypted: bool) -> Budget {
    let samples_per_frame = layout.max_samples();
    let wire_len = wire_len(layout);
    let notifications_per_s = sample_rate_hz / samples_per_frame as f64;
    let notification_us = notification_us(phy, wire_len, encrypted);
    let wheel_share = notifications_per_s * notification_us * 1e-6;
    Budget {
        layout,
        phy,
        samples_per_frame,
        wire_len,
        notifications_per_s,
        notification_us,
        wheel_share,
        wheels_per_adapter: libm::floor(AIRTIME_MARGIN / wheel_share) as u32,
    }
}

/// Most samples per notification and the LE 2M share of one wheel for a hypothetical packing
/// of `bits_per_sample` bits (the header, CRC and framing of the protocol; the samples padded
/// to whole bytes): how the candidate packings of layout 2 compare.
pub fn packing_share(bits_per_sample: usize, phy: Phy, sample_rate_hz: f64) -> (usize, usize, f64) {
    let wire = |n: usize| {
        let raw = crate::protocol::HEADER_LEN
            + (n * bits_per_sample).div_ceil(8)
            + crate::protocol::CRC_LEN;
        raw + raw.div_ceil(254) + 1
    };
    let mut n = 1;
    while wire(n + 1) <= MAX_NOTIFICATION_VALUE {
        n += 1;
    }
    let share = sample_rate_hz / n as f64 * notification_us(phy, wire(n), false) * 1e-6;
    (n, wire(n), share)
}

/// How a connection interval serves `wheels` nodes of one layout on one adapter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalPlan {
    /// Connection interval, ms (a multiple of [`CONNECTION_INTERVAL_UNIT_MS`]).
    pub interval_ms: f64,
    /// Frames a node has ready per connection event, on average.
    pub frames_per_event: f64,
    /// Notifications a connection event must have room for: the average rounded up, plus
    /// one so that a backlog (a missed event, a retransmission) drains.
    pub event_notifications: u32,
    /// Radio time of such an event, ms.
    pub event_ms: f64,
    /// The interval divided among the wheels, ms: each wheel's event must fit its slot.
    pub slot_ms: f64,
}

impl IntervalPlan {
    /// The plan for `b` at `interval_ms` with `wheels` nodes sharing the adapter.
    pub fn new(b: &Budget, sample_rate_hz: f64, interval_ms: f64, wheels: u32) -> Self {
        let frame_period_ms = 1e3 * b.samples_per_frame as f64 / sample_rate_hz;
        let frames_per_event = interval_ms / frame_period_ms;
        let event_notifications = libm::ceil(frames_per_event) as u32 + 1;
        Self {
            interval_ms,
            frames_per_event,
            event_notifications,
            event_ms: f64::from(event_notifications) * b.notification_us * 1e-3,
            slot_ms: interval_ms / f64::from(wheels.max(1)),
        }
    }

    /// True when every wheel's connection event fits its share of the interval.
    pub fn fits(&self) -> bool {
        self.event_ms <= self.slot_ms
    }
}

/// The budget tables of `docs/protocol.md` (section "BLE airtime budget"), at 8 kHz.
#[cfg(feature = "std")]
pub fn budget_markdown() -> String {
    use std::fmt::Write;
    const RATE_HZ: f64 = 8000.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| layout | bytes/sample | samples/frame | value bytes | notifications/s/wheel | PHY | packet + ACK bytes | µs/notification | airtime/wheel | wheels within {:.0} % |",
        AIRTIME_MARGIN * 100.0
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---|---|---:|---:|---:|");
    for layout in Layout::ALL {
        for phy in Phy::ALL {
            let b = budget(layout, phy, RATE_HZ, false);
            let data = packet_len(
                phy,
                L2CAP_HEADER_LEN + ATT_NOTIFY_HEADER_LEN + b.wire_len,
                0,
            );
            let ack = packet_len(phy, 0, 0);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | 8000/{} = {:.1} | {} | ({}+4+2+4+3+{}+3) + ({}+4+2+3) = {} + {} | {data}×{} + {ack}×{} + 2×150 = {:.0} | {:.1}×{:.0} µs = {:.1} % | {} |",
                layout.data_id(),
                layout.sample_len(),
                b.samples_per_frame,
                b.wire_len,
                b.samples_per_frame,
                b.notifications_per_s,
                phy.name(),
                phy.preamble_len(),
                b.wire_len,
                phy.preamble_len(),
                data,
                ack,
                phy.us_per_byte(),
                phy.us_per_byte(),
                b.notification_us,
                b.notifications_per_s,
                b.notification_us,
                100.0 * b.wheel_share,
                b.wheels_per_adapter,
            );
        }
    }
    let _ = writeln!(s);
    let enc = budget(Layout::Compact, Phy::Le2M, RATE_HZ, true);
    let _ = writeln!(
        s,
        "Four wheels of layout 2 on LE 2M: 4 × {:.1} % = {:.1} %; of layout 1: 4 × {:.1} % = {:.1} %. \
         On an encrypted link (MIC, 4 more bytes in each packet) layout 2 on LE 2M takes {:.0} µs per \
         notification, {:.1} % per wheel, {:.1} % for four.",
        100.0 * budget(Layout::Compact, Phy::Le2M, RATE_HZ, false).wheel_share,
        400.0 * budget(Layout::Compact, Phy::Le2M, RATE_HZ, false).wheel_share,
        100.0 * budget(Layout::Full, Phy::Le2M, RATE_HZ, false).wheel_share,
        400.0 * budget(Layout::Full, Phy::Le2M, RATE_HZ, false).wheel_share,
        enc.notification_us,
        100.0 * enc.wheel_share,
        400.0 * enc.wheel_share,
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Packings considered for layout 2 (radial 12 bits; strain 12 or 16 bits, or both as i16), LE 2M:"
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| packing | bits/sample | samples/frame | value bytes | airtime/wheel | four wheels |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for (name, bits) in [
        ("radial 12 + strain 12 (layout 2)", 24),
        ("radial 12 + strain 16", 28),
        ("radial i16 + strain i16", 32),
        ("x, y, z, strain i16 (layout 1)", 64),
    ] {
        let (n, wire, share) = packing_share(bits, Phy::Le2M, RATE_HZ);
        let _ = writeln!(
            s,
            "| {name} | {bits} | {n} | {wire} | {:.1} % | {:.1} % |",
            100.0 * share,
            400.0 * share
        );
    }
    let _ = writeln!(s);
    for layout in Layout::ALL {
        let b = budget(layout, Phy::Le2M, RATE_HZ, false);
        let bytes_per_s = b.notifications_per_s * b.wire_len as f64;
        let _ = writeln!(
            s,
            "Over a UART bridge (8N1, 10 bits per byte), four wheels of layout {} need 4 × {:.1} × {} bytes/s = {:.1} kB/s = {:.2} Mbit/s.",
            layout.data_id(),
            b.notifications_per_s,
            b.wire_len,
            4.0 * bytes_per_s / 1e3,
            4.0 * bytes_per_s * 10.0 / 1e6,
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Connection interval: each wheel's connection event must have room for the frames that \
         accumulate in one interval, rounded up, plus one (so a backlog drains), within its share \
         of the interval:"
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| layout, PHY, wheels | interval | frames/event (mean) | room per event | event time | slot (interval / wheels) | fits |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---|");
    for (layout, phy, wheels) in [
        (Layout::Compact, Phy::Le2M, 4),
        (Layout::Compact, Phy::Le1M, 2),
        (Layout::Full, Phy::Le2M, 1),
    ] {
        let b = budget(layout, phy, RATE_HZ, false);
        for units in [6u32, 12, 18, 24] {
            let interval_ms = f64::from(units) * CONNECTION_INTERVAL_UNIT_MS;
            let p = IntervalPlan::new(&b, RATE_HZ, interval_ms, wheels);
            let _ = writeln!(
                s,
                "| {}, {}, {wheels} | {:.1} ms | {:.2} | {} | {:.2} ms | {:.2} ms | {} |",
                layout.data_id(),
                phy.name(),
                p.interval_ms,
                p.frames_per_event,
                p.event_notifications,
                p.event_ms,
                p.slot_ms,
                if p.fits() { "yes" } else { "no" },
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_frame_of_each_layout_fills_at_most_one_notification() {
        for layout in Layout::ALL {
            assert!(wire_len(layout) <= MAX_NOTIFICATION_VALUE, "{layout}");
            // One more sample would not fit.
            let raw = layout.frame_len(layout.max_samples() + 1);
            assert!(raw + 2 > MAX_NOTIFICATION_VALUE, "{layout}");
        }
        assert_eq!(MAX_NOTIFICATION_VALUE, crate::protocol::BLE_MAX_PAYLOAD);
    }

    #[test]
    fn notification_time_matches_a_hand_count() {
        // LE 2M, 238-byte value: 2+4+2+(4+3+238)+3 = 256 bytes and a 11-byte ACK at 4 µs,
        // plus two inter-frame spaces.
        assert_eq!(
            notification_us(Phy::Le2M, 238, false),
            256.0 * 4.0 + 44.0 + 300.0
        );
        // LE 1M, 244-byte value: 1+4+2+251+3 = 261 bytes and a 10-byte ACK at 8 µs.
        assert_eq!(
            notification_us(Phy::Le1M, 244, false),
            261.0 * 8.0 + 80.0 + 300.0
        );
    }

    #[test]
    fn layout_2_fits_four_wheels_on_le_2m_and_layout_1_does_not() {
        let two = budget(Layout::Compact, Phy::Le2M, 8000.0, false);
        let one = budget(Layout::Full, Phy::Le2M, 8000.0, false);
        assert_eq!(two.wheels_per_adapter, 4);
        assert_eq!(one.wheels_per_adapter, 1);
        assert!(4.0 * two.wheel_share <= AIRTIME_MARGIN);
        assert!(4.0 * one.wheel_share > 1.0);
    }
}
