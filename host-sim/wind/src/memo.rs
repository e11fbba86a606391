//! A small process-wide memo of expensive, deterministic set-up results (issue 16): a batch
//! (`reproduce`, `sweep`, campaigns) builds hundreds of plants whose turbulence field and
//! irregularity spectrum depend only on their config and seed, not on the speed or the run's
//! length, so each is computed once and shared. A value is looked up by an exact key (the
//! config's `Debug` form — shortest round-trip floats — plus the seed and other inputs), so a
//! hit returns exactly what a fresh computation would. At most [`Memo::CAPACITY`] values are
//! kept (the least recently used goes first): memory stays bounded whatever the batch.

use std::sync::{Arc, Mutex, PoisonError};

/// Values by exact key, least recently used first.
pub struct Memo<V> {
    entries: Mutex<Vec<(String, Arc<V>)>>,
}

impl<V> Memo<V> {
    /// Values kept at most.
    pub const CAPACITY: usize = 4;

    /// An empty memo (usable in a `static`).
    pub const fn new() -> Self {
        Self {
            entries: Mutex::new(Vec::new()),
        }
    }

    /// The value for `key`: the stored one, or `make()` stored (errors are not stored). Two
    /// threads missing the same key at once both compute it; either result is the same value.
    pub fn get_or_try<E>(
        &self,
        key: String,
        make: impl FnOnce() -> Result<V, E>,
    ) -> Result<Arc<V>, E> {
        if let Some(v) = self.take(&key) {
            return Ok(v);
        }
        let v = Arc::new(make()?);
        self.put(key, v.clone());
        Ok(v)
    }

    /// The stored value for `key`, marked most recently used.
    pub fn take(&self, key: &str) -> Option<Arc<V>> {
        let mut e = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        let i = e.iter().position(|(k, _)| k == key)?;
        let hit = e.remove(i);
        let v = hit.1.clone();
        e.push(hit);
        Some(v)
    }

    /// Store `value` for `key` (replacing an older one), evicting the least recently used.
    pub fn put(&self, key: String, value: Arc<V>) {
        let mut e = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        e.retain(|(k, _)| *k != key);
        if e.len() >= Self::CAPACITY {
            e.remove(0);
        }
        e.push((key, value));
    }
}

impl<V> Default for Memo<V> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_return_the_stored_value_and_the_oldest_goes_first() {
        let m: Memo<u32> = Memo::new();
        let mut calls = 0;
        for _ in 0..3 {
            let v = m
                .get_or_try("a".into(), || -> Result<u32, ()> {
                    calls += 1;
                    Ok(7)
                })
                .unwrap();
            assert_eq!(*v, 7);
        }
        assert_eq!(calls, 1);
        assert!(m.get_or_try("e".into(), || Err::<u32, &str>("no")).is_err());
        assert!(m.take("e").is_none(), "errors are not stored");
        for (i, k) in ["b", "c", "d", "f"].iter().enumerate() {
            m.put((*k).into(), Arc::new(i as u32));
        }
        assert!(m.take("a").is_none(), "least recently used evicted");
        assert_eq!(m.take("f").as_deref(), Some(&3));
    }
}
