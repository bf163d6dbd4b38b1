//! Parsed documents that never change once stored (a succeeded calibration's result, a
//! simulation's passage), kept by id so that a hot estimate neither re-reads nor re-parses them.
//!
//! Only immutable rows are cached, so a replica's copy is never stale and nothing a request's
//! correctness needs lives only in one process: a miss reads the store, as every other replica
//! does. A deleted simulation is forgotten by the replica that deletes it; another replica may
//! weigh it from its copy (the same data) until that copy is forgotten. The bound is crude: at [`MAX_ENTRIES`] the map is forgotten whole (a re-read is cheap;
//! few documents are hot at once).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// The most documents one cache keeps before it starts again.
pub const MAX_ENTRIES: usize = 256;

/// Immutable documents by id.
#[derive(Debug)]
pub struct DocumentCache<T> {
    map: Mutex<HashMap<String, Arc<T>>>,
}

impl<T> Default for DocumentCache<T> {
    fn default() -> Self {
        Self {
            map: Mutex::new(HashMap::new()),
        }
    }
}

impl<T> DocumentCache<T> {
    pub fn get(&self, id: &str) -> Option<Arc<T>> {
        self.map.lock().ok().and_then(|m| m.get(id).cloned())
    }

    /// Forgets the document `id` (it was deleted).
    pub fn remove(&self, id: &str) {
        if let Ok(mut m) = self.map.lock() {
            m.remove(id);
        }
    }

    /// Keeps `doc` under `id` and hands it back.
    pub fn insert(&self, id: &str, doc: T) -> Arc<T> {
        let doc = Arc::new(doc);
        if let Ok(mut m) = self.map.lock() {
            if m.len() >= MAX_ENTRIES {
                m.clear();
            }
            m.insert(id.to_string(), doc.clone());
        }
        doc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_cache_starts_again_and_keeps_the_newest() {
        let c = DocumentCache::default();
        for i in 0..MAX_ENTRIES {
            c.insert(&format!("d{i}"), i);
        }
        assert_eq!(c.get("d0").as_deref(), Some(&0));
        c.insert("new", 7);
        assert_eq!(c.get("d0"), None);
        assert_eq!(c.get("new").as_deref(), Some(&7));
    }
}
