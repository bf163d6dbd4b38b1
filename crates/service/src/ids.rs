//! Ids and content hashes.

use sha2::{Digest, Sha256};

/// A new opaque id: `prefix_` + the 32 hex digits of a time-ordered (v7) UUID: its first 48 bits
/// the Unix time in milliseconds, the other 74 (past the version and variant) random, drawn from
/// the operating system's randomness with no counter (`NoContext`), so that no id tells its
/// neighbour's. Unique without coordination and unguessable; the time it reveals is the row's
/// creation time, which its body states anyway. Time-ordered, a new row's id lands at the end of
/// each id index (one hot page per table) instead of on a random page of it: the pages a commit
/// dirties, and so the WAL written per estimate, drop (docs/measurements.md). Paging never relies on id
/// order (it uses the rows' `seq`).
pub fn new_id(prefix: &str) -> String {
    let id = uuid::Uuid::new_v7(uuid::Timestamp::now(uuid::NoContext));
    format!("{prefix}_{}", id.simple())
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_prefixed_time_ordered_hex() {
        let a = new_id("cal");
        let b = new_id("cal");
        assert_ne!(a, b);
        assert_eq!(a.len(), 4 + 32);
        let hex = a.strip_prefix("cal_").unwrap();
        assert!(
            hex.bytes()
                .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        );
        // v7: the version nibble is 7, and the first 48 bits are now in Unix milliseconds.
        assert_eq!(&hex[12..13], "7");
        let ms = u64::from_str_radix(&hex[..12], 16).unwrap();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis() as u64;
        assert!(ms <= now && now - ms < 60_000, "{ms} vs {now}");
    }

    #[test]
    fn sha256_of_abc() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
