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

/// An RFC 3339 date and time (`2026-12-23T10:00:00Z`, `2026-12-23T11:00:00.5+01:00`, a `t` or `z`
/// in either case) as Unix milliseconds; `None` when it is not one, or before 1970. The offset is
/// applied here; humantime reads the UTC part.
pub fn parse_rfc3339_ms(text: &str) -> Option<i64> {
    let t = text.trim();
    // The offset: `Z`, or `±HH:MM` after the seconds (whose `-` is never the date's).
    let (utc, offset_min) = if let Some(rest) = t.strip_suffix(['Z', 'z']) {
        (rest.to_string(), 0i64)
    } else {
        let at = t.len().checked_sub(6)?;
        let (rest, off) = (t.get(..at)?, t.get(at..)?);
        let sign = match off.as_bytes().first()? {
            b'+' => 1,
            b'-' => -1,
            _ => return None,
        };
        let (h, m) = off.get(1..)?.split_once(':')?;
        if h.len() != 2 || m.len() != 2 {
            return None;
        }
        let (h, m): (i64, i64) = (h.parse().ok()?, m.parse().ok()?);
        if h > 23 || m > 59 {
            return None;
        }
        (rest.to_string(), sign * (h * 60 + m))
    };
    if !utc.get(10..11)?.eq_ignore_ascii_case("t") {
        return None;
    }
    let utc = format!("{}T{}Z", &utc[..10], &utc[11..]);
    let t = humantime::parse_rfc3339(&utc).ok()?;
    let ms = i64::try_from(t.duration_since(UNIX_EPOCH).ok()?.as_millis()).ok()?;
    ms.checked_sub(offset_min * 60_000)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_with_offsets() {
        let z = parse_rfc3339_ms("2026-12-14T03:00:00Z");
        assert_eq!(z, Some(1_797_217_200_000));
        assert_eq!(parse_rfc3339_ms("2026-12-14T04:00:00+01:00"), z);
        assert_eq!(parse_rfc3339_ms("2026-12-13T22:30:00-04:30"), z);
        assert_eq!(parse_rfc3339_ms("2026-12-14t03:00:00z"), z);
        assert_eq!(
            parse_rfc3339_ms("2026-12-14T03:00:00.123Z"),
            Some(1_797_217_200_123)
        );
        for bad in [
            "2026-12-14",
            "2026-12-14 03:00:00Z",
            "2026-12-14T03:00:00",
            "2026-12-14T03:00:00+1:00",
            "2026-12-14T03:00:00+24:00",
            "2026-13-14T03:00:00Z",
            "yesterday",
            "",
            "1969-12-31T23:59:59Z",
            "é",
        ] {
            assert_eq!(parse_rfc3339_ms(bad), None, "{bad}");
        }
    }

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
