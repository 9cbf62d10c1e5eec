//! The creation time written into model and calibration files.

use std::ops::RangeInclusive;

use time::UtcDateTime;
use time::format_description::well_known::Rfc3339;

/// Unix times RFC 3339 can write: 0000-01-01T00:00:00Z to 9999-12-31T23:59:59Z.
const WRITABLE_SECS: RangeInclusive<i64> = -62_167_219_200..=253_402_300_799;

/// Current UTC time as RFC 3339 (seconds), or `SOURCE_DATE_EPOCH` when set, so that a
/// reproducible build can pin the provenance date.
pub fn utc_timestamp() -> String {
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse::<i64>().ok())
        .unwrap_or_else(|| UtcDateTime::now().unix_timestamp());
    rfc3339_utc(secs)
}

/// RFC 3339 UTC text (whole seconds, `Z`) of a Unix time. Times before year 0 or after
/// year 9999, which RFC 3339 has no text for, are written as the nearest year it has.
pub fn rfc3339_utc(secs: i64) -> String {
    let secs = secs.clamp(*WRITABLE_SECS.start(), *WRITABLE_SECS.end());
    UtcDateTime::from_unix_timestamp(secs)
        .ok()
        .and_then(|t| t.format(&Rfc3339).ok())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_of_known_instants() {
        assert_eq!(rfc3339_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339_utc(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(rfc3339_utc(-1), "1969-12-31T23:59:59Z");
    }

    #[test]
    fn instants_outside_rfc3339_years_take_the_nearest_writable_second() {
        assert_eq!(rfc3339_utc(i64::MIN), "0000-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(i64::MAX), "9999-12-31T23:59:59Z");
    }
}
