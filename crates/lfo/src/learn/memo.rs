//! A model's memory of values it computed, shared by the threads that use the model.

use super::automata::counts::FxHashMap;
use std::fmt;
use std::hash::Hash;
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Values a model computes from a key, kept so that the next caller with the same key reads them
/// instead: a trace meets a few hundred contexts over and over, and what the model computes for one
/// (k-NN's distribution is a pass over every training row, the context learner's back-off a walk
/// of its lattice) costs far more than a lookup. The value must be a pure function of the key and
/// the model, so that what is remembered is what would be computed, whatever the thread or the
/// order of the calls. At most [`CAPACITY`] values are kept (the rest are computed each time;
/// with keys and values of a few hundred bytes, a few MB), and a copy of the model starts with an
/// empty memory.
pub(crate) struct SharedMemo<K, V> {
    values: Mutex<FxHashMap<K, V>>,
    capacity: usize,
}

/// The most values a [`SharedMemo`] keeps.
pub(crate) const CAPACITY: usize = 1 << 16;

impl<K: Hash + Eq, V: Clone> SharedMemo<K, V> {
    /// An empty memory of [`CAPACITY`] values.
    pub(crate) fn new() -> Self {
        Self::with_capacity(CAPACITY)
    }

    pub(crate) fn with_capacity(capacity: usize) -> Self {
        SharedMemo {
            values: Mutex::default(),
            capacity,
        }
    }

    /// The value of `key`, computed by `compute` if it is not kept.
    pub(crate) fn get_or(&self, key: K, compute: impl FnOnce() -> V) -> V {
        if let Some(v) = self.lock().get(&key) {
            return v.clone();
        }
        // Computed outside the lock: another thread may compute the same value, and it is equal.
        let v = compute();
        let mut values = self.lock();
        if values.len() < self.capacity {
            values.insert(key, v.clone());
        }
        v
    }

    /// The number of values kept.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.lock().len()
    }

    fn lock(&self) -> MutexGuard<'_, FxHashMap<K, V>> {
        // An insert is the only change: a panic elsewhere leaves the map whole.
        self.values.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl<K: Hash + Eq, V: Clone> Clone for SharedMemo<K, V> {
    fn clone(&self) -> Self {
        SharedMemo::with_capacity(self.capacity)
    }
}

impl<K, V> fmt::Debug for SharedMemo<K, V> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SharedMemo")
            .field("capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn a_value_is_computed_once_up_to_the_capacity() {
        let memo: SharedMemo<u32, u64> = SharedMemo::with_capacity(2);
        let calls = Cell::new(0);
        let square = |k: u32| {
            calls.set(calls.get() + 1);
            u64::from(k) * u64::from(k)
        };
        assert_eq!(memo.get_or(3, || square(3)), 9);
        assert_eq!(memo.get_or(3, || square(3)), 9);
        assert_eq!(calls.get(), 1);
        assert_eq!(memo.get_or(4, || square(4)), 16);
        // Full: a third key is computed every time, the kept ones are still read.
        assert_eq!(memo.get_or(5, || square(5)), 25);
        assert_eq!(memo.get_or(5, || square(5)), 25);
        assert_eq!(calls.get(), 4);
        assert_eq!(memo.get_or(4, || square(4)), 16);
        assert_eq!(calls.get(), 4);
        assert_eq!(memo.len(), 2);
        // A copy starts empty.
        assert_eq!(memo.clone().len(), 0);
    }
}
