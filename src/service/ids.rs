//! Ids and content hashes.

use sha2::{Digest, Sha256};

/// A new opaque id: `prefix_` + the 32 hex digits of a random (v4) UUID, drawn from the operating
/// system's randomness. Unique without coordination, and unguessable: an id reveals neither
/// counts nor its neighbours. Paging never relies on id order (it uses the rows' `seq`).
pub fn new_id(prefix: &str) -> String {
    format!("{prefix}_{}", uuid::Uuid::new_v4().simple())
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
    fn ids_are_prefixed_random_hex() {
        let a = new_id("cal");
        let b = new_id("cal");
        assert_ne!(a, b);
        assert_eq!(a.len(), 4 + 32);
        let hex = a.strip_prefix("cal_").unwrap();
        assert!(
            hex.bytes()
                .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        );
        // v4: the version nibble is 4.
        assert_eq!(&hex[12..13], "4");
    }

    #[test]
    fn sha256_of_abc() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
