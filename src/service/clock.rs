//! The service's clock: Unix milliseconds for the store, RFC 3339 for the resources.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_millis()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

/// Unix milliseconds as RFC 3339 UTC with millisecond precision (`2026-12-14T03:00:00.000Z`).
/// Instants before 1970 (never written by the service) read as the epoch.
pub fn rfc3339(ms: i64) -> String {
    let t = UNIX_EPOCH + Duration::from_millis(u64::try_from(ms).unwrap_or(0));
    humantime::format_rfc3339_millis(t).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_known_instants() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(rfc3339(951_782_400_123), "2000-02-29T00:00:00.123Z");
        assert_eq!(rfc3339(1_797_217_200_000), "2026-12-14T03:00:00.000Z");
        // Round trip through humantime's parser: the text names the same millisecond.
        let ms = 1_797_217_326_470;
        let back = humantime::parse_rfc3339(&rfc3339(ms)).unwrap();
        assert_eq!(
            back.duration_since(UNIX_EPOCH).unwrap().as_millis(),
            1_797_217_326_470
        );
    }
}
